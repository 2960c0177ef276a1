# vb_engine: physics that knows nothing of files, rendering or the command line.
# One static library per module, each defined in its own folder (vb_core <- vb_theory, vb_cg,
# vb_dem), gathered by the interface target vb_engine. C11 + libm + GSL (+ OpenMP for dem).
add_subdirectory(core)
add_subdirectory(theory)
add_subdirectory(cg)
add_subdirectory(dem)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/syncmap/CMakeLists.txt)
  add_subdirectory(syncmap)
endif()

add_library(vb_engine INTERFACE)
target_link_libraries(vb_engine INTERFACE $<TARGET_NAME_IF_EXISTS:vb_theory> $<TARGET_NAME_IF_EXISTS:vb_cg>
                                          $<TARGET_NAME_IF_EXISTS:vb_dem> $<TARGET_NAME_IF_EXISTS:vb_syncmap> vb_core)
