#!/usr/bin/env bash
# deploy/fuzz.sh [--no-build] [SECONDS] [TARGET...]: builds the libFuzzer targets (they live in
# the clang ASan+UBSan build, build/asan) and runs each for SECONDS (default 60) from its seeds
# in tests/fuzz/corpus/<target>/, as many at once as there are cores (TILF_FUZZ_JOBS).
# TARGETs (default: all): light_state scene objects tracking_config calibration_files
# probe_manifest frame_source_uri tilf capture_views http. TILF_FUZZ_RUNS=N: stop each after N inputs
# instead.
# Inputs the fuzzer adds go to <dir>/corpus/<target>/ (kept across runs, never into the seeds),
# a crash to <dir>/crash/<target>/, where <dir> is TILF_FUZZ_DIR (default build/asan/tests/fuzz);
# reproduce one with <dir>/fuzz_<target> FILE. Prints per target the inputs run and the crash;
# exits non-zero if any target crashed. The test command runs it through CTest (label fuzz,
# --no-build, a few seconds per target: tests/fuzz/CMakeLists.txt).
set -uo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=1
if [[ ${1:-} == --no-build ]]; then build=0; shift; fi
seconds=60
if [[ ${1:-} =~ ^[0-9]+$ ]]; then seconds=$1; shift; fi
targets=("$@")
[[ ${#targets[@]} -gt 0 ]] ||
  targets=(light_state scene objects tracking_config calibration_files probe_manifest
    frame_source_uri tilf capture_views http)
dir=${TILF_FUZZ_DIR:-$root/build/asan/tests/fuzz}
if [[ $build -eq 1 ]]; then "$root/deploy/build.sh" asan "${targets[@]/#/fuzz_}" || exit; fi

limit=(-max_total_time="$seconds")
[[ -z ${TILF_FUZZ_RUNS:-} ]] || limit=(-runs="$TILF_FUZZ_RUNS")
export ASAN_OPTIONS=${ASAN_OPTIONS:-abort_on_error=1} UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1}
run() {
  local t=$1 dict=()
  case $t in
    frame_source_uri | tilf | capture_views) ;;  # not JSON
    *) dict=(-dict="$root/tests/fuzz/json.dict") ;;
  esac
  mkdir -p "$dir/corpus/$t" "$dir/crash/$t"
  # -timeout: an input taking 10 s is a hang; -rss_limit_mb: one needing 2 GB is a bug too.
  "$dir/fuzz_$t" "${limit[@]}" "${dict[@]}" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
    -artifact_prefix="$dir/crash/$t/" "$dir/corpus/$t" "$root/tests/fuzz/corpus/$t" \
    >"$dir/fuzz_$t.log" 2>&1
  echo $? >"$dir/fuzz_$t.rc"
}
jobs=${TILF_FUZZ_JOBS:-$(nproc)}
for t in "${targets[@]}"; do
  while [[ $(jobs -rp | wc -l) -ge $jobs ]]; do wait -n; done
  run "$t" &
done
wait
status=0
for t in "${targets[@]}"; do
  log="$dir/fuzz_$t.log"
  stat() { grep -o "stat::$1:[[:space:]]*[0-9]*" "$log" | grep -o '[0-9]*$' || echo "?"; }
  if [[ $(cat "$dir/fuzz_$t.rc") -ne 0 ]]; then
    status=1
    crash=$(grep -o "Test unit written to .*" "$log" | sed 's/Test unit written to //')
    echo "fuzz_$t: CRASHED after $(stat number_of_executed_units) inputs: ${crash:-see $log}"
    grep -m1 -A12 -E "^==[0-9]+==ERROR|runtime error|deadly signal|timeout after|out-of-memory" \
      "$log" || true
  else
    echo "fuzz_$t: $(stat number_of_executed_units) inputs in $(stat average_exec_per_sec)/s," \
         "no crash (log $log)"
  fi
done
exit $status
