# vb_theory: kinetic theory of the coarse-grained model (paper eq. 5-8, DESIGN.md section 5).
add_library(vb_theory STATIC theory.c)
target_link_libraries(vb_theory PUBLIC vb_core PkgConfig::GSL)
vibro_target_defaults(vb_theory)
