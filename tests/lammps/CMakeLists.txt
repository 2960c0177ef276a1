# Comparisons with Debian's LAMMPS (/usr/bin/lmp): label lammps; a case exits 77 (skipped) where
# lmp is not installed.
vibro_test_exe(test_lammps test_lammps.c)
target_link_libraries(test_lammps PRIVATE vb_dem)
target_compile_definitions(test_lammps PRIVATE VB_LAMMPS_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
                           VB_LAMMPS_MODEL="${PROJECT_SOURCE_DIR}/tests/bench/lammps/model.lmp")
vibro_add_cases(test_lammps lammps trajectory kept_fraction pipeline)
foreach(c trajectory kept_fraction pipeline)
  set_tests_properties(test_lammps.${c} PROPERTIES SKIP_RETURN_CODE 77)
endforeach()
