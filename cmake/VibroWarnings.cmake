# vibro_target_defaults(<target>): C11, warnings, reproducible floating point, sanitizers.
function(vibro_target_defaults tgt)
  set_target_properties(${tgt} PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  target_compile_definitions(${tgt} PRIVATE _POSIX_C_SOURCE=200809L _DEFAULT_SOURCE)
  target_compile_options(${tgt} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wstrict-prototypes
                                        -ffp-contract=off -fno-math-errno)
  if(CMAKE_BUILD_TYPE MATCHES "Rel")
    target_compile_options(${tgt} PRIVATE -O3)
  endif()
  if(VIBRO_WERROR)
    target_compile_options(${tgt} PRIVATE -Werror)
  endif()
  if(VIBRO_SANITIZE)
    target_compile_options(${tgt} PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer
                                          -fno-sanitize-recover=undefined)
    target_link_options(${tgt} PRIVATE -fsanitize=address,undefined)
  endif()
endfunction()
