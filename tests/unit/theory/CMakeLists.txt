vibro_test_exe(test_theory test_theory.c)
target_link_libraries(test_theory PRIVATE vb_theory)
vibro_add_cases(test_theory unit closed_form_vs_bracket brs_limit sign_change_at_roots stability_matches_slope
                no_missed_roots phi_c_solves_mfp phi_star_is_saddle_node table_layout tightest_tolerance_converges elastic_runaway
                validation_errors building_blocks)

# Command-line tests of vibro theory / vibro sweep (need the vibro executable).
if(TARGET vibro)
  foreach(c theory_tsv theory_json theory_hdf5 theory_bad_options sweep_theory sweep_bad sweep_interrupt)
    add_test(NAME cli_theory.${c} COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_theory_test.sh $<TARGET_FILE:vibro> ${c})
    set_tests_properties(cli_theory.${c} PROPERTIES LABELS cli TIMEOUT 300)
  endforeach()
endif()
