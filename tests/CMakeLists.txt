# vibro tests. Each module has one test executable; each case is its own ctest test with a label
# (unit, golden, stress, cli, python, install, interop).
#   vibro_add_cases(<exe> <label> <case>...) registers "<exe>.<case>" tests.
function(vibro_add_cases exe label)
  foreach(c ${ARGN})
    add_test(NAME ${exe}.${c} COMMAND ${exe} ${c})
    set_tests_properties(${exe}.${c} PROPERTIES LABELS ${label} TIMEOUT 900)
  endforeach()
endfunction()
function(vibro_test_exe name)
  add_executable(${name} ${ARGN})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  vibro_target_defaults(${name})
endfunction()

foreach(d unit/core unit/theory unit/io unit/cg unit/dem unit/syncmap unit/transition golden cli stress lammps python install interop)
  if(d STREQUAL "golden" AND NOT TARGET vb_render)
    continue()
  endif()
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${d}/CMakeLists.txt)
    add_subdirectory(${d})
  endif()
endforeach()
