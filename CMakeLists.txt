cmake_minimum_required(VERSION 3.25)
project(vibro VERSION 0.1.0 LANGUAGES C)

option(VIBRO_WERROR "Treat warnings as errors" OFF)
option(VIBRO_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(VIBRO_RENDER "Build the OSMesa renderer and video output" ON)
option(VIBRO_BENCH "Build the benchmark programs" ON)
option(VIBRO_TESTS "Build the tests" ON)
option(VIBRO_FUZZ "Build the libFuzzer targets (clang only)" OFF)
# The sanitizers of the fuzz build (tests/fuzz/README.md: "undefined" alone runs the HDF5 targets
# several times faster, for long campaigns).
set(VIBRO_FUZZ_SANITIZE "address,undefined" CACHE STRING "Sanitizers of the fuzz build")
# Code generation for the processor of the build machine (as GROMACS picks its SIMD level at
# configure time): 10-15 % faster event-driven runs. Floating-point contraction stays off, so the
# numbers are bit-identical to a portable build; OFF builds binaries that run on any x86-64.
option(VIBRO_NATIVE "Optimise for the build machine's processor (-march=native)" ON)
# Sweeps over MPI ranks: `mpirun -np K vibro sweep ... --mpi` (Debian: libopenmpi-dev, openmpi-bin).
option(VIBRO_MPI "Sweeps over MPI ranks (vibro sweep --mpi)" ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(GNUInstallDirs)
include(VibroWarnings)
include(VibroDeps)

add_subdirectory(src/engine)
add_subdirectory(src/io)
if(VIBRO_RENDER)
  add_subdirectory(src/render)
endif()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/src/cli/main.c)
  add_subdirectory(src/cli)
endif()
add_subdirectory(src/api)
# cmake --install: binary, shared library, headers, pkg-config, man page, completion, Python module
include(VibroInstall)

if(VIBRO_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(VIBRO_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
if(VIBRO_BENCH)
  add_subdirectory(tests/bench)
endif()
