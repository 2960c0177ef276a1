# The protocol of vibro transition (src/cli/transition.c) on synthetic outcome functions.
vibro_test_exe(test_transition test_transition.c ${PROJECT_SOURCE_DIR}/src/cli/transition.c)
target_include_directories(test_transition PRIVATE ${PROJECT_SOURCE_DIR}/src/cli)
target_link_libraries(test_transition PRIVATE m)
vibro_add_cases(test_transition unit fisher continuous mean_field_onset hysteresis jump reverse random_and_none)
