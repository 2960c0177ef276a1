add_library(vb_core STATIC common.c frame.c snap.c stats.c sync.c)
target_include_directories(vb_core PUBLIC ${PROJECT_SOURCE_DIR}/src/engine/include)
target_link_libraries(vb_core PUBLIC m Threads::Threads)
vibro_target_defaults(vb_core)
