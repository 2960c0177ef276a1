vibro_test_exe(test_theory test_theory.c)
target_link_libraries(test_theory PRIVATE vb_theory)
vibro_add_cases(test_theory unit closed_form_vs_bracket brs_limit sign_change_at_roots stability_matches_slope
                no_missed_roots phi_c_solves_mfp phi_star_is_saddle_node table_layout elastic_runaway
                validation_errors building_blocks)
