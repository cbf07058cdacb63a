cmake_minimum_required(VERSION 3.25)
project(tilf VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(TILF_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(TILF_BUILD_TESTS "Build the unit tests" ON)
option(TILF_BUILD_BENCHMARKS "Build the benchmarks under tests/bench" ON)
option(TILF_BUILD_ACCURACY_TESTS "Build the slow accuracy tests (CTest label accuracy)" ON)
option(TILF_FUZZ "Build the libFuzzer targets of tests/fuzz (clang, with TILF_SANITIZE)" OFF)
# deploy/build.sh turns it on: project code compiles without a warning under Debian 12's GCC 12
# and clang 14, and stays so.
option(TILF_WERROR "Treat warnings in project code as errors" OFF)
# The x86-64 level the code is compiled for. auto: x86-64-v3 (AVX2, FMA, BMI2) where the
# building machine has it, else the x86-64 baseline; an image to run on other machines names
# one (deploy/container/Containerfile). The path tracer takes about 3 % less CPU at v3.
set(TILF_CPU "auto" CACHE STRING "auto, x86-64, x86-64-v2, x86-64-v3 or x86-64-v4")
# Unity builds (16 sources per compiler run): the heavy headers (JSON, CLI11, GoogleTest,
# OpenCV) are parsed once per batch, which roughly halves the build; file-local names must be
# distinct within a target. A hand build compiles as CI does; OFF builds file by file.
option(TILF_UNITY_BUILD "Compile 16 sources per compiler run" ON)
set(CMAKE_UNITY_BUILD ${TILF_UNITY_BUILD})
set(CMAKE_UNITY_BUILD_BATCH_SIZE 16)

include(cmake/TilfDependencies.cmake)
include(cmake/TilfTargets.cmake)

# Module libraries; dependencies point one way (DESIGN.md §2):
#   render <- ilf <- server,  capture <- tracking <- server,  capture may use render.
add_subdirectory(render)
add_subdirectory(ilf)
add_subdirectory(capture)
add_subdirectory(tracking)
add_subdirectory(server)

if(TILF_BUILD_TESTS OR TILF_BUILD_BENCHMARKS)
  enable_testing()
  add_subdirectory(tests)
endif()
