# Stress tests of the DEM engine (included by tests/stress/CMakeLists.txt).
vibro_test_exe(stress_dem ${CMAKE_CURRENT_LIST_DIR}/stress_dem.c)
target_link_libraries(stress_dem PRIVATE vb_dem)
vibro_add_cases(stress_dem stress restitution_sweep threads_long_run absorbing_low_phi)
