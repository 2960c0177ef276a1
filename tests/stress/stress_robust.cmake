# Robustness under stress of the cg and DEM engines (included by tests/stress/CMakeLists.txt).
# Label stress: runs in CI. Label stress-known-failure: cases that expose an engine defect; they
# are registered only with -DVIBRO_KNOWN_FAILURES=ON (so the default ctest run, which CI uses,
# leaves them out) and move to the stress label once the engine passes them
# (docs/accuracy.md, "Stress suite"). Run them: ctest -L stress-known-failure
#   stress_robust_cg.n2              disks of N <= 4 pass through each other (cells and lists)
vibro_test_exe(stress_robust_cg ${CMAKE_CURRENT_LIST_DIR}/stress_robust_cg.c)
target_link_libraries(stress_robust_cg PRIVATE vb_cg)
vibro_add_cases(stress_robust_cg stress phi_08 alpha_range collapse_tc collapse_no_tc gamma_extremes tau_s_range n1e6
                touching)
option(VIBRO_KNOWN_FAILURES "Register the stress cases that expose known engine defects" OFF)
if(VIBRO_KNOWN_FAILURES)
  vibro_add_cases(stress_robust_cg stress-known-failure n2)
endif()
vibro_test_exe(stress_robust_dem ${CMAKE_CURRENT_LIST_DIR}/stress_robust_dem.c)
target_link_libraries(stress_robust_dem PRIVATE vb_dem)
vibro_add_cases(stress_robust_dem stress dt_limit fast_impacts_degrade fast_impacts_guard high_amplitude gap_extremes
                dense_phi08 initial_overlap long_run_energy nan_injection overflow_horizontal coincident_grains)
