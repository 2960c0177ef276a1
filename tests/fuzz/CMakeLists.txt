# Fuzz target of the scene parser (needs clang: -DCMAKE_C_COMPILER=clang -DVIBRO_FUZZ=ON).
add_executable(fuzz_scene fuzz_scene.c)
vibro_target_defaults(fuzz_scene)
target_compile_options(fuzz_scene PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_options(fuzz_scene PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_libraries(fuzz_scene PRIVATE vb_io)
