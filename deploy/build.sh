#!/usr/bin/env bash
# deploy/build.sh [release|asan]: configure and build tilf into build/<kind>.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
kind=${1:-release}
case "$kind" in
  release) flags=(-DCMAKE_BUILD_TYPE=Release) ;;
  # Benchmarks are not run under the sanitizers, so that build skips them.
  asan) flags=(-DCMAKE_BUILD_TYPE=RelWithDebInfo -DTILF_SANITIZE=ON -DTILF_BUILD_BENCHMARKS=OFF) ;;
  *) echo "build.sh: unknown build kind '$kind' (release|asan)" >&2; exit 2 ;;
esac
jobs=$(nproc)
cmake -S "$root" -B "$root/build/$kind" -G Ninja "${flags[@]}" >/dev/null
cmake --build "$root/build/$kind" -j "$jobs"
