vibro_test_exe(test_syncmap test_syncmap.c)
target_link_libraries(test_syncmap PRIVATE vb_syncmap)
vibro_add_cases(test_syncmap unit
  impact_restitution_contact_time resting_static_overlap flight_is_ballistic matches_one_grain_dem
  liftoff_threshold period1_orbit thread_determinism fast_forward_matches_integration measure_protocol
  validation_errors dt_convergence)
# isolated-grain map against full low-phi DEM runs (tens of seconds each)
vibro_add_cases(test_syncmap stress dem_validation_sync dem_validation_async)
