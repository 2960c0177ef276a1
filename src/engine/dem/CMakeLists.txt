# DEM engine. Define here:
#   add_library(vb_dem STATIC ...)  target_link_libraries(vb_dem PUBLIC vb_core PkgConfig::GSL OpenMP::OpenMP_C)
#   vibro_target_defaults(vb_dem)
