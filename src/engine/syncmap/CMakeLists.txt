# Synchronization map from isolated-grain dynamics (DESIGN.md section 3.4): the DEM engine's
# grain-plate contact law for one grain between the vibrating plates, many grains in parallel.
add_library(vb_syncmap STATIC iso.c syncmap.c)
target_include_directories(vb_syncmap PUBLIC ${PROJECT_SOURCE_DIR}/src/engine/include)
target_link_libraries(vb_syncmap PUBLIC vb_dem vb_core PkgConfig::GSL OpenMP::OpenMP_C)
vibro_target_defaults(vb_syncmap)
