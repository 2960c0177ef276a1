# Kinetic theory module. Define here:
#   add_library(vb_theory STATIC ...)  target_link_libraries(vb_theory PUBLIC vb_core PkgConfig::GSL)
#   vibro_target_defaults(vb_theory)
