# Interoperability with other programs' readers (label interop): MDAnalysis loads vibro's H5MD
# trajectories; LAMMPS reads what `vibro export` writes and `run.init` reads what LAMMPS writes.
# Each test exits 77 (skipped, with the reason) where the other program is not installed:
# ./setup.sh test installs python3-mdanalysis and lammps.
if(NOT TARGET vibro)
  return()
endif()
add_test(NAME interop.h5md_mdanalysis
         COMMAND ${VIBRO_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/h5md_mdanalysis.py)
add_test(NAME interop.lammps_roundtrip
         COMMAND ${VIBRO_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/lammps_roundtrip.py)
set_tests_properties(interop.h5md_mdanalysis interop.lammps_roundtrip PROPERTIES
  LABELS interop TIMEOUT 600 SKIP_RETURN_CODE 77
  ENVIRONMENT "VIBRO_BIN=$<TARGET_FILE:vibro>;VIBRO_SCENES=${PROJECT_SOURCE_DIR}/scenes")
