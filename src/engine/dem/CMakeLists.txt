# DEM engine: soft frictional spheres between vibrating plates (DESIGN.md section 3).
add_library(vb_dem STATIC dem.c dem_params.c dem_contact.c dem_neighbour.c dem_step.c dem_threads.c dem_freeflight.c dem_init.c dem_obs.c dem_set.c)
target_include_directories(vb_dem PUBLIC ${PROJECT_SOURCE_DIR}/src/engine/include)
target_link_libraries(vb_dem PUBLIC vb_core PkgConfig::GSL OpenMP::OpenMP_C)
vibro_target_defaults(vb_dem)
