vibro_test_exe(test_io test_io.c)
target_link_libraries(test_io PRIVATE vb_io)
vibro_add_cases(test_io unit scene_valid scene_errors_all_reported scene_dem_ranges scene_set_overrides
                scene_combinations scene_roundtrip h5_atomic_and_scene scene_panels
                scene_int64 scene_messages scene_file_limits)
