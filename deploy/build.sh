#!/usr/bin/env bash
# deploy/build.sh [release|asan] [TARGET...]: configure and build tilf (everything, or the
# targets named) into build/<kind>.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
kind=${1:-release}
targets=("${@:2}")
case "$kind" in
  release) flags=(-DCMAKE_BUILD_TYPE=Release) ;;
  # Benchmarks and accuracy tests are not run under the sanitizers, so that build skips them.
  # -O1 -g1: about half the compile time of -O2 -g, still line numbers in every report.
  asan) flags=(-DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1 -DNDEBUG"
               -DTILF_SANITIZE=ON -DTILF_BUILD_BENCHMARKS=OFF -DTILF_BUILD_ACCURACY_TESTS=OFF) ;;
  *) echo "build.sh: unknown build kind '$kind' (release|asan)" >&2; exit 2 ;;
esac
# Unity builds (16 sources per compiler run): the heavy headers (JSON, CLI11, GoogleTest,
# OpenCV) are parsed and their inline code compiled once per batch instead of once per file,
# which roughly halves the test command's build time. File-local names must therefore be
# distinct within a target; a plain `cmake -S . -B build` builds file by file.
flags+=(-DCMAKE_UNITY_BUILD=ON -DCMAKE_UNITY_BUILD_BATCH_SIZE=16)
jobs=$(nproc)
cmake -S "$root" -B "$root/build/$kind" -G Ninja "${flags[@]}" >/dev/null
cmake --build "$root/build/$kind" -j "$jobs" ${targets[@]:+--target "${targets[@]}"}
