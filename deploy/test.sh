#!/usr/bin/env bash
# The README's test command: installs what is missing, checks every C++ file's formatting,
# builds, runs the whole CTest suite in Release (GCC), then builds again with clang-14 under
# AddressSanitizer + UndefinedBehaviorSanitizer and runs the unit tests there, with every
# libFuzzer target for a few seconds (label fuzz, tests/fuzz). Exits non-zero on any failure,
# a compiler warning in project code included (deploy/build.sh builds with TILF_WERROR).
# Prints each step's duration.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
start=$SECONDS
step=$SECONDS
took() { echo "== $1 took $((SECONDS - step)) s"; step=$SECONDS; }
"$root/deploy/setup.sh"

echo "== format (clang-format --dry-run -Werror, the repository's .clang-format)"
(cd "$root" && git ls-files -z '*.cpp' '*.hpp' '*.h' | xargs -0 clang-format --dry-run -Werror)
took "Format check"

"$root/deploy/build.sh" release
took "Release build"
echo "== ctest (Release, all tests)"
(cd "$root/build/release" && ctest --output-on-failure -j "$(nproc)") | tee "$root/build/release-ctest.log"
took "Release tests"

"$root/deploy/build.sh" asan
took "ASan+UBSan build (clang-14, with the fuzz targets)"
echo "== ctest (ASan+UBSan, unit tests and fuzz targets)"
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
export LSAN_OPTIONS=suppressions=$root/deploy/lsan.supp
(cd "$root/build/asan" && ctest --output-on-failure -j "$(nproc)" -L 'unit|fuzz') | tee "$root/build/asan-ctest.log"
took "ASan+UBSan tests"

echo "== summary"
echo "Release:   $(grep -E 'tests passed' "$root/build/release-ctest.log")"
echo "ASan+UBSan: $(grep -E 'tests passed' "$root/build/asan-ctest.log")"
echo "test command took $((SECONDS - start)) s"
