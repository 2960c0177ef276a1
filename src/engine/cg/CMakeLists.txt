# Event-driven engine of the coarse-grained model (DESIGN.md section 4).
add_library(vb_cg STATIC cg.c cg_api.c cg_init.c)
target_include_directories(vb_cg PUBLIC ${PROJECT_SOURCE_DIR}/src/engine/include)
target_link_libraries(vb_cg PUBLIC vb_core PkgConfig::GSL)
vibro_target_defaults(vb_cg)
