# libvibro: the shared library of the whole project (engines, scenes and HDF5, renderer) plus
# the flat API of vibro/api.h that foreign-function interfaces call (the Python module). The
# module libraries are static and position-independent; their objects are linked in whole, so
# every public vb_* function of the installed headers is exported.
set(VIBRO_LIB_MODULES vb_core vb_theory vb_cg vb_dem vb_io)
if(TARGET vb_syncmap)
  list(APPEND VIBRO_LIB_MODULES vb_syncmap)
endif()
if(TARGET vb_render)
  list(APPEND VIBRO_LIB_MODULES vb_render)
endif()
set(objs)
foreach(m ${VIBRO_LIB_MODULES})
  list(APPEND objs $<TARGET_OBJECTS:${m}>)
endforeach()
add_library(vibro_shared SHARED api.c ${objs})
set_target_properties(vibro_shared PROPERTIES OUTPUT_NAME vibro VERSION ${PROJECT_VERSION}
                                              SOVERSION ${PROJECT_VERSION_MAJOR})
target_include_directories(vibro_shared PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(vibro_shared PRIVATE ${VIBRO_LIB_MODULES})
if(TARGET vb_render)
  target_compile_definitions(vibro_shared PRIVATE VIBRO_API_RENDER=1)
endif()
if(NOT VIBRO_SANITIZE AND NOT VIBRO_FUZZ) # sanitizer runtimes resolve at load time
  target_link_options(vibro_shared PRIVATE -Wl,--no-undefined)
endif()
vibro_target_defaults(vibro_shared)
