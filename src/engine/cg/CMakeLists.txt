# Event-driven engine. Define here:
#   add_library(vb_cg STATIC ...)  target_link_libraries(vb_cg PUBLIC vb_core PkgConfig::GSL)
#   vibro_target_defaults(vb_cg)
