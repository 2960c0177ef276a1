# vb_io: scenes (libconfig) and HDF5 / H5MD output. Depends on vb_engine's public headers.
add_library(vb_io STATIC scene.c scene_params.c h5out.c h5read.c init.c)
target_include_directories(vb_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include ${HDF5_INCLUDE_DIRS})
target_compile_definitions(vb_io PUBLIC ${HDF5_DEFINITIONS})
target_link_libraries(vb_io PUBLIC vb_cg vb_dem vb_theory vb_core ${HDF5_C_LIBRARIES} PRIVATE PkgConfig::LIBCONFIG PkgConfig::ZLIB)
vibro_target_defaults(vb_io)
