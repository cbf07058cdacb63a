#!/usr/bin/env bash
# deploy/build.sh [release|asan] [TARGET...]: configure and build tilf (everything, or the
# targets named) into build/<kind>.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
kind=${1:-release}
targets=("${@:2}")
# Warnings in project code fail the build (dependency headers are SYSTEM, CMakeLists.txt).
case "$kind" in
  release) flags=(-DCMAKE_BUILD_TYPE=Release -DTILF_WERROR=ON) ;;
  # Benchmarks and accuracy tests are not run under the sanitizers, so that build skips them.
  # -O1 -g1: about half the compile time of -O2 -g, still line numbers in every report.
  # clang-14, so that the same build also links the libFuzzer targets of tests/fuzz (a third
  # build would not fit the test command's time); the Release build stays GCC's.
  asan) flags=(-DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1 -DNDEBUG"
               -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 -DTILF_SANITIZE=ON
               -DTILF_FUZZ=ON -DTILF_BUILD_BENCHMARKS=OFF -DTILF_BUILD_ACCURACY_TESTS=OFF
               -DTILF_WERROR=ON) ;;
  *) echo "build.sh: unknown build kind '$kind' (release|asan)" >&2; exit 2 ;;
esac
# Unity builds are the CMake default (TILF_UNITY_BUILD, CMakeLists.txt).
jobs=$(nproc)
# CMake cannot switch a configured build folder to another compiler (build/asan was GCC's).
cache="$root/build/$kind/CMakeCache.txt"
if [[ $kind == asan && -f $cache ]] && ! grep -q '^CMAKE_CXX_COMPILER:.*clang++-14' "$cache"; then
  rm -rf "$root/build/$kind"
fi
# TILF_CPU (environment): the x86-64 level to compile for, auto by default (CMakeLists.txt).
cmake -S "$root" -B "$root/build/$kind" -G Ninja "${flags[@]}" "-DTILF_CPU=${TILF_CPU:-auto}" >/dev/null
cmake --build "$root/build/$kind" -j "$jobs" ${targets[@]:+--target "${targets[@]}"}
