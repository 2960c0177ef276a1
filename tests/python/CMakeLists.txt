# The Python module's pytest suite (python/tests) against this build's libvibro and vibro.
# Debian: python3-numpy, python3-pytest, python3-h5py, python3-matplotlib (setup.sh installs them).
if(NOT TARGET vibro_shared OR NOT TARGET vibro)
  return()
endif()
execute_process(COMMAND ${VIBRO_PYTHON} -c "import numpy, pytest, h5py, matplotlib"
                RESULT_VARIABLE py_ok OUTPUT_QUIET ERROR_QUIET)
if(NOT py_ok EQUAL 0)
  message(FATAL_ERROR "${VIBRO_PYTHON} lacks numpy, pytest, h5py or matplotlib: install the Debian packages "
                      "'python3-numpy python3-pytest python3-h5py python3-matplotlib'")
endif()
add_test(NAME python.pytest
         COMMAND ${VIBRO_PYTHON} -m pytest -q -p no:cacheprovider ${PROJECT_SOURCE_DIR}/python/tests)
set_tests_properties(python.pytest PROPERTIES LABELS python TIMEOUT 900
  ENVIRONMENT "VIBRO_LIBRARY=$<TARGET_FILE:vibro_shared>;VIBRO_BIN=$<TARGET_FILE:vibro>;PYTHONPATH=${PROJECT_SOURCE_DIR}/python")
