# Compile options shared by every tilf target. Warnings apply to project code only: imported
# targets' include directories are SYSTEM, so dependency headers stay quiet.
add_library(tilf_options INTERFACE)
target_compile_options(tilf_options INTERFACE -Wall -Wextra -Wpedantic -Wshadow
                                              -Wnon-virtual-dtor -Wno-missing-field-initializers)
target_compile_definitions(tilf_options INTERFACE GLM_ENABLE_EXPERIMENTAL)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  set(tilf_cpu_level ${TILF_CPU})
  if(TILF_CPU STREQUAL "auto")
    include(CheckCXXSourceRuns)
    check_cxx_source_runs([[
      int main() {
        return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") &&
               __builtin_cpu_supports("bmi2") ? 0 : 1;
      }]] TILF_HOST_HAS_X86_64_V3)
    if(TILF_HOST_HAS_X86_64_V3)
      set(tilf_cpu_level x86-64-v3)
    else()
      set(tilf_cpu_level x86-64)
    endif()
  endif()
  # No contraction into FMAs: an expression inlined in two places would otherwise round
  # differently in each, and the renderers promise equal answers from their batch and
  # one-by-one forms and from differential renders.
  target_compile_options(tilf_options INTERFACE -march=${tilf_cpu_level} -ffp-contract=off)
endif()
if(TILF_WERROR)
  target_compile_options(tilf_options INTERFACE -Werror)
endif()
# The heaviest headers almost every file includes, precompiled: the test command builds
# everything twice on two cores. Each library has its own (the fuzz build instruments them
# with other flags); every executable reuses one (tilf_reuse_pch), which saves compiling it
# some twenty times.
set(TILF_PCH_HEADERS <nlohmann/json.hpp> <glm/glm.hpp> <vector> <string> <memory> <algorithm>
                     <functional>)
add_library(tilf_executable_pch OBJECT ${PROJECT_SOURCE_DIR}/cmake/pch.cpp)
target_link_libraries(tilf_executable_pch PRIVATE tilf_options nlohmann_json::nlohmann_json glm::glm)
target_precompile_headers(tilf_executable_pch PRIVATE ${TILF_PCH_HEADERS})
function(tilf_reuse_pch target)
  target_precompile_headers(${target} REUSE_FROM tilf_executable_pch)
endfunction()
# Unit tests spend their time in the libraries, not in their own code: in Release they compile
# at -O1 (about half the compile time of -O3), with a header of their own because GCC takes a
# precompiled header only at the -O level it was made with. GCC 12 at -O1 warns falsely that
# std::optional<std::string> members may be used uninitialised; the libraries, at -O3, keep
# the warning.
if(CMAKE_BUILD_TYPE STREQUAL "Release")
  add_library(tilf_unit_test_pch OBJECT ${PROJECT_SOURCE_DIR}/cmake/pch.cpp)
  target_link_libraries(tilf_unit_test_pch PRIVATE tilf_options nlohmann_json::nlohmann_json
                                                   glm::glm)
  target_compile_options(tilf_unit_test_pch PRIVATE -O1)
  target_precompile_headers(tilf_unit_test_pch PRIVATE ${TILF_PCH_HEADERS})
endif()
function(tilf_unit_test_options target)
  if(TARGET tilf_unit_test_pch)
    target_compile_options(${target} PRIVATE -O1 -Wno-maybe-uninitialized)
    target_precompile_headers(${target} REUSE_FROM tilf_unit_test_pch)
  else()
    tilf_reuse_pch(${target})
  endif()
endfunction()
if(TILF_SANITIZE)
  target_compile_options(tilf_options INTERFACE -fsanitize=address,undefined
                                                -fno-omit-frame-pointer -fno-sanitize-recover=all)
  # GCC drops its default --as-needed with -fsanitize; without it every test process loads
  # all of OpenCV's and libcamera's dependencies, which ASan makes slow to start.
  target_link_options(tilf_options INTERFACE -fsanitize=address,undefined -Wl,--as-needed)
endif()
if(TILF_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang" OR NOT TILF_SANITIZE)
    message(FATAL_ERROR "TILF_FUZZ needs clang (libFuzzer) and TILF_SANITIZE=ON")
  endif()
endif()

# tilf_module(NAME folder SOURCES ... PUBLIC_DEPS ... PRIVATE_DEPS ...)
# One library per module folder, public headers under <folder>/include/tilf/<folder>/.
function(tilf_module name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(tilf_${name} STATIC ${ARG_SOURCES})
  add_library(tilf::${name} ALIAS tilf_${name})
  target_include_directories(tilf_${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(tilf_${name} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE tilf_options ${ARG_PRIVATE_DEPS})
  target_precompile_headers(tilf_${name} PRIVATE ${TILF_PCH_HEADERS})
  if(TILF_FUZZ)
    # libFuzzer's coverage feedback in the libraries only (the fuzz targets link libFuzzer; the
    # unit tests link the same libraries, the sanitizer runtime stubs the coverage hooks).
    target_compile_options(tilf_${name} PRIVATE -fsanitize=fuzzer-no-link)
  endif()
endfunction()
