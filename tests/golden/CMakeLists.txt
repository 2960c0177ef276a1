# Renderer and video tests need vb_render (VIBRO_RENDER=ON).
if(NOT TARGET vb_render)
  return()
endif()
# Renderer and video tests: golden images (label golden) and unit cases (label unit).
# References live in tests/golden/ref/; they change only through the golden_update target.
vibro_test_exe(test_golden test_golden.c synth.c ${PROJECT_SOURCE_DIR}/src/cli/sink.c)
target_include_directories(test_golden PRIVATE ${PROJECT_SOURCE_DIR}/src/render ${PROJECT_SOURCE_DIR}/src/cli)
target_link_libraries(test_golden PRIVATE vb_render vb_io vb_core PkgConfig::CJSON PkgConfig::AVFORMAT
                                          PkgConfig::AVCODEC PkgConfig::SWSCALE PkgConfig::AVUTIL m)
target_compile_definitions(test_golden PRIVATE VIBRO_GOLDEN_REF="${CMAKE_CURRENT_SOURCE_DIR}/ref"
                                               VIBRO_GOLDEN_OUT="${CMAKE_CURRENT_BINARY_DIR}/out")
vibro_add_cases(test_golden golden
  top_energy_log_cg top_energy_linear_dem top_sync_cg top_phase_dem top_plain_no_overlay
  side_phase_dem side_phase_light top_energy_light side_energy_lab_window top_zoom_periodic oblique_energy_dem oblique_sync_cg two_panel_text
  shared_range render_errors mp4_roundtrip mp4_errors sink)
vibro_add_cases(test_golden unit colour_maps colour_blind_phase contrast png_roundtrip params_errors)
# Mesa's own small leaks must not fail sanitizer builds (tests/golden/lsan.supp).
get_property(vb_golden_tests DIRECTORY PROPERTY TESTS)
set_tests_properties(${vb_golden_tests} PROPERTIES
  ENVIRONMENT "LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/lsan.supp:print_suppressions=0")

# Regenerate the stored references (commit them with a message that says why they changed).
add_custom_target(golden_update
  COMMAND test_golden --update
  DEPENDS test_golden
  COMMENT "Rewriting tests/golden/ref/*.png from the current renderer"
  VERBATIM)
