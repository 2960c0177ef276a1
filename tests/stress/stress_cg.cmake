# Stress tests of the coarse-grained engine (included by tests/stress/CMakeLists.txt).
vibro_test_exe(stress_cg ${CMAKE_CURRENT_LIST_DIR}/stress_cg.c)
target_link_libraries(stress_cg PRIVATE vb_cg)
vibro_add_cases(stress_cg stress elastic_1e7_cells elastic_1e7_nlist henderson_eos active_steady_state)
