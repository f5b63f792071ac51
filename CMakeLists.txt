cmake_minimum_required(VERSION 3.25)
project(caustica VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(CAUSTICA_BUILD_TESTS "Build the GoogleTest suite" ON)
option(CAUSTICA_BUILD_BENCHMARKS "Build the Google Benchmarks" ON)
option(CAUSTICA_SANITIZE "Build everything with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(CAUSTICA_FUZZ "Build the libFuzzer targets (needs clang; implies CAUSTICA_SANITIZE)" OFF)

if(CAUSTICA_SANITIZE OR CAUSTICA_FUZZ)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(CAUSTICA_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link)  # coverage feedback from the library too
endif()

# g++ 12.2's basic-block (SLP) vectoriser drops the float32 rounding of a struct's fields in a
# loop: `for (Vec3& v : m) { v.x = float(v.x); v.y = float(v.y); v.z = float(v.z); }` at -O2
# rounds z alone (Mesh.RoundToFloatRoundsEveryCoordinate). The mesh checked by CGAL must be
# the one the STL holds, so that pass is off.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  add_compile_options(-fno-tree-slp-vectorize)
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(CausticaDependencies)

# Warnings live in one interface target (every project target links it).
add_library(caustica_warnings INTERFACE)
target_compile_options(caustica_warnings INTERFACE -Wall -Wextra -Wpedantic -Wno-unused-parameter)

add_subdirectory(src)
add_subdirectory(apps)

if(CAUSTICA_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(CAUSTICA_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
