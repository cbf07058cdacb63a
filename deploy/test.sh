#!/usr/bin/env bash
# The README's test command: installs what is missing, builds, runs the whole CTest suite in
# Release, then the unit tests again under AddressSanitizer + UndefinedBehaviorSanitizer.
# Exits non-zero on any failure.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
start=$SECONDS
"$root/deploy/setup.sh"

"$root/deploy/build.sh" release
echo "== ctest (Release, all tests)"
(cd "$root/build/release" && ctest --output-on-failure -j "$(nproc)") | tee "$root/build/release-ctest.log"

"$root/deploy/build.sh" asan
echo "== ctest (ASan+UBSan, unit tests)"
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
export LSAN_OPTIONS=suppressions=$root/deploy/lsan.supp
(cd "$root/build/asan" && ctest --output-on-failure -j "$(nproc)" -L unit) | tee "$root/build/asan-ctest.log"

echo "== summary"
echo "Release:   $(grep -E 'tests passed' "$root/build/release-ctest.log")"
echo "ASan+UBSan: $(grep -E 'tests passed' "$root/build/asan-ctest.log")"
echo "test command took $((SECONDS - start)) s"
