# cmake --install into a temporary prefix, then use it from outside the source tree: the
# installed vibro renders a PNG, man -l reads the page, pkg-config compiles and links a C
# program against libvibro, the Python module imports from the prefix, completion completes.
if(NOT TARGET vibro_shared OR NOT TARGET vibro OR NOT TARGET vb_render)
  return()
endif()
add_test(NAME install.prefix
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh ${PROJECT_BINARY_DIR} ${VIBRO_PYTHON} ${CMAKE_C_COMPILER})
set_tests_properties(install.prefix PROPERTIES LABELS install TIMEOUT 600)
