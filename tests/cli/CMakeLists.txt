# Command-line tests (label cli): each case runs vibro in a fresh temporary directory.
foreach(c version usage small_things help_topics bad_scene bad_set syntax_error print_scene no_overwrite json_summary sigint_movie two_engine_movie failure_state resume startup_signal sweep_crash sweep_suspend full_disk movie_write_failure concurrent dem_startup_signal png_sequence output_dir resume_beside stop_absorbed syncmap_contact)
  add_test(NAME cli.${c} COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:vibro> ${c})
  set_tests_properties(cli.${c} PROPERTIES LABELS "cli;unit" TIMEOUT 300)
endforeach()

# the demo's synchronization movie (about 10 CPU-seconds: a 160-period DEM run per panel, rendered)
add_test(NAME cli.demo_sync COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:vibro> demo_sync)
set_tests_properties(cli.demo_sync PROPERTIES LABELS "cli" TIMEOUT 600)

# dem.skip against the stepped engine through the observables at three state points, 3 seeds
# (about 10 CPU-seconds: not in the fast unit label)
add_test(NAME cli.dem_skip_observables COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:vibro> dem_skip_observables)
set_tests_properties(cli.dem_skip_observables PROPERTIES LABELS "cli" TIMEOUT 600)

# vibro transition: bad input, the protocol on small cg cases, continuing an interrupted scan
foreach(c transition_bad transition_continuous transition_discontinuous transition_resume)
  add_test(NAME cli.${c} COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/transition_test.sh $<TARGET_FILE:vibro> ${c})
  # (transition_continuous / _discontinuous: about 50 CPU-seconds each, runs of up to 8000 tau-hat)
  set_tests_properties(cli.${c} PROPERTIES LABELS "cli" TIMEOUT 1500)
endforeach()

# the MPI sweep, when vibro is built with MPI and mpirun is there
find_program(VIBRO_MPIRUN mpirun)
if(VIBRO_MPI AND VIBRO_MPIRUN)
  add_test(NAME cli.sweep_mpi COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:vibro> sweep_mpi)
  set_tests_properties(cli.sweep_mpi PROPERTIES LABELS "cli" TIMEOUT 300)
  add_test(NAME cli.transition_mpi COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/transition_test.sh $<TARGET_FILE:vibro> transition_mpi)
  set_tests_properties(cli.transition_mpi PROPERTIES LABELS "cli" TIMEOUT 600)
endif()

# damaged, edited or foreign input files (render's trajectory, --resume's checkpoint)
foreach(c render resume)
  add_test(NAME cli.untrusted_${c} COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/untrusted_test.sh $<TARGET_FILE:vibro> ${c})
  set_tests_properties(cli.untrusted_${c} PROPERTIES LABELS "cli" TIMEOUT 300)
endforeach()

# scene loading and validation (tests/cli/scene_test.sh)
foreach(c int64 not_a_file engine_limits)
  add_test(NAME cli.scene_${c} COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/scene_test.sh $<TARGET_FILE:vibro> ${c})
  set_tests_properties(cli.scene_${c} PROPERTIES LABELS "cli" TIMEOUT 300)
endforeach()

# the portable checkpoint (tests/cli/portable_test.sh): its schema read by h5py, a big-endian
# rewrite of it, and (with the other of gcc / clang installed) a second build of vibro, by that
# compiler at -O0 without -march=native, that resumes this build's checkpoints and whose
# checkpoints this build resumes
foreach(c schema byteorder)
  add_test(NAME cli.portable_${c} COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/portable_test.sh $<TARGET_FILE:vibro> ${c})
  set_tests_properties(cli.portable_${c} PROPERTIES LABELS "cli" TIMEOUT 300)
endforeach()
if(CMAKE_C_COMPILER_ID STREQUAL "GNU")
  find_program(VIBRO_OTHER_CC NAMES clang)
else()
  find_program(VIBRO_OTHER_CC NAMES gcc)
endif()
if(VIBRO_OTHER_CC)
  set(b2 ${CMAKE_BINARY_DIR}/portable-build2)
  add_test(NAME cli.portable_build2
           COMMAND sh -c "CC='${VIBRO_OTHER_CC}' cmake -S '${PROJECT_SOURCE_DIR}' -B '${b2}' -DCMAKE_BUILD_TYPE=Debug -DVIBRO_NATIVE=OFF -DVIBRO_RENDER=OFF -DVIBRO_TESTS=OFF -DVIBRO_BENCH=OFF -DVIBRO_MPI=OFF > '${b2}.log' 2>&1 && cmake --build '${b2}' --target vibro -j2 >> '${b2}.log' 2>&1 || { tail -30 '${b2}.log'; exit 1; }")
  set_tests_properties(cli.portable_build2 PROPERTIES LABELS "cli" TIMEOUT 1200 FIXTURES_SETUP vibro_build2)
  add_test(NAME cli.portable_crossbuild COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/portable_test.sh $<TARGET_FILE:vibro> crossbuild
                                                ${b2}/src/cli/vibro)
  set_tests_properties(cli.portable_crossbuild PROPERTIES LABELS "cli" TIMEOUT 300 FIXTURES_REQUIRED vibro_build2)
endif()
