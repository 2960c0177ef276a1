# Fuzz targets (need clang: -DCMAKE_C_COMPILER=clang -DVIBRO_FUZZ=ON); see README.md here.
set(VIBRO_FUZZ_FLAGS -fsanitize=fuzzer,${VIBRO_FUZZ_SANITIZE})

# the scene parser
add_executable(fuzz_scene fuzz_scene.c)
vibro_target_defaults(fuzz_scene)
target_compile_options(fuzz_scene PRIVATE ${VIBRO_FUZZ_FLAGS})
target_link_options(fuzz_scene PRIVATE ${VIBRO_FUZZ_FLAGS})
target_link_libraries(fuzz_scene PRIVATE vb_io)

# the trajectory reader of `vibro render`, on HDF5 files built from recipes
add_executable(fuzz_traj fuzz_traj.c h5recipe.c)
vibro_target_defaults(fuzz_traj)
target_compile_options(fuzz_traj PRIVATE ${VIBRO_FUZZ_FLAGS})
target_link_options(fuzz_traj PRIVATE ${VIBRO_FUZZ_FLAGS})
target_link_libraries(fuzz_traj PRIVATE vb_io)

# the checkpoint reader of `vibro run --resume`, with the engines' runners of the executable
set(cli ${PROJECT_SOURCE_DIR}/src/cli)
add_executable(fuzz_checkpoint fuzz_checkpoint.c h5recipe.c ${cli}/run_cg.c ${cli}/run_dem.c ${cli}/drive.c ${cli}/outpath.c ${cli}/util.c)
vibro_target_defaults(fuzz_checkpoint)
target_include_directories(fuzz_checkpoint PRIVATE ${cli})
target_compile_definitions(fuzz_checkpoint PRIVATE VIBRO_HAVE_RUN_CG VIBRO_HAVE_RUN_DEM)
# (drive.c without the frame sink leaves its sink variable unused)
target_compile_options(fuzz_checkpoint PRIVATE -Wno-unused-variable)
target_compile_options(fuzz_checkpoint PRIVATE ${VIBRO_FUZZ_FLAGS})
target_link_options(fuzz_checkpoint PRIVATE ${VIBRO_FUZZ_FLAGS})
target_link_libraries(fuzz_checkpoint PRIVATE vb_io vb_engine PkgConfig::CJSON)
