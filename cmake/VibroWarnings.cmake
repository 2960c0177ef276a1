include(CheckCCompilerFlag)
check_c_compiler_flag(-march=native VIBRO_HAVE_MARCH_NATIVE)

# vibro_target_defaults(<target>): C11, warnings, reproducible floating point, sanitizers.
function(vibro_target_defaults tgt)
  set_target_properties(${tgt} PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  # The static module libraries are also linked whole into the shared libvibro (src/api), so
  # they are position-independent; -fno-semantic-interposition lets calls between the
  # functions of one file be inlined as in a non-PIC build (no measurable cost).
  get_target_property(kind ${tgt} TYPE)
  if(kind STREQUAL "STATIC_LIBRARY")
    set_target_properties(${tgt} PROPERTIES POSITION_INDEPENDENT_CODE ON)
    target_compile_options(${tgt} PRIVATE -fno-semantic-interposition)
  endif()
  target_compile_definitions(${tgt} PRIVATE _POSIX_C_SOURCE=200809L _DEFAULT_SOURCE)
  target_compile_options(${tgt} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wstrict-prototypes
                                        -ffp-contract=off -fno-math-errno)
  if(CMAKE_BUILD_TYPE MATCHES "Rel")
    target_compile_options(${tgt} PRIVATE -O3)
  endif()
  if(VIBRO_NATIVE AND VIBRO_HAVE_MARCH_NATIVE)
    target_compile_options(${tgt} PRIVATE -march=native)
  endif()
  if(VIBRO_WERROR)
    target_compile_options(${tgt} PRIVATE -Werror)
  endif()
  if(VIBRO_SANITIZE)
    target_compile_options(${tgt} PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer
                                          -fno-sanitize-recover=undefined)
    target_link_options(${tgt} PRIVATE -fsanitize=address,undefined)
  endif()
  if(VIBRO_FUZZ)
    target_compile_options(${tgt} PRIVATE -fsanitize=fuzzer-no-link,${VIBRO_FUZZ_SANITIZE} -fno-omit-frame-pointer)
    target_link_options(${tgt} PRIVATE -fsanitize=${VIBRO_FUZZ_SANITIZE})
  endif()
endfunction()
