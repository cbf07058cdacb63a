#!/usr/bin/env bash
# deploy/build.sh [release|asan]: configure and build tilf into build/<kind>.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
kind=${1:-release}
case "$kind" in
  release) flags=(-DCMAKE_BUILD_TYPE=Release) ;;
  # Benchmarks and accuracy tests are not run under the sanitizers, so that build skips them.
  # -O1 -g1: about half the compile time of -O2 -g, still line numbers in every report.
  asan) flags=(-DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1 -DNDEBUG"
               -DTILF_SANITIZE=ON -DTILF_BUILD_BENCHMARKS=OFF -DTILF_BUILD_ACCURACY_TESTS=OFF) ;;
  *) echo "build.sh: unknown build kind '$kind' (release|asan)" >&2; exit 2 ;;
esac
jobs=$(nproc)
cmake -S "$root" -B "$root/build/$kind" -G Ninja "${flags[@]}" >/dev/null
cmake --build "$root/build/$kind" -j "$jobs"
