#!/usr/bin/env bash
# bench_fuzz.sh: the long fuzzing campaign (docs/fuzzing.md): each libFuzzer target of
# tests/fuzz.cmake runs RUNS inputs (default 10^6) on a copy of its seeds
# (tests/fuzz-corpus/NAME), one target after the other, and prints per target:
#   fuzz_NAME_execs, _seconds (wall clock), _execs_per_s, _cov and _ft (libFuzzer's coverage counters at the end),
#   _corpus (inputs in the corpus at the end) and _crashes (inputs saved as a crash, leak,
#   timeout or out-of-memory: libFuzzer stops at the first; they are kept in
#   BUILD_DIR/tests/fuzz/artifacts/ and the script exits 1).
# Usage: bench/bench_fuzz.sh BUILD_DIR [RUNS]; PRT_FUZZ_TARGETS="mesh exr" runs only those.
# The targets need clang + libFuzzer (deploy/setup.sh); a build without them has none here.
set -eu
HERE=$(cd "$(dirname "$0")/.." && pwd)
BIN=${1:?usage: bench/bench_fuzz.sh BUILD_DIR [RUNS]}
RUNS=${2:-1000000}
TARGETS=${PRT_FUZZ_TARGETS:-mesh exr rgbe pfm png proto cache}
ART="$BIN/tests/fuzz/artifacts"
export ASAN_OPTIONS=${ASAN_OPTIONS:-quarantine_size_mb=2:max_malloc_fill_size=0}
T=$(mktemp -d "${TMPDIR:-/tmp}/bench_fuzz.XXXXXX")
trap 'rm -rf "$T"' EXIT
mkdir -p "$ART"

failed=0
for name in $TARGETS; do
  fuzzer="$BIN/tests/fuzz/fuzz_$name"
  if [ ! -x "$fuzzer" ]; then
    echo "fuzz_${name}=missing ($fuzzer: build with clang + libFuzzer installed)"
    failed=1
    continue
  fi
  mkdir -p "$T/$name/corpus" "$T/$name/art"
  cp "$HERE/tests/fuzz-corpus/$name"/* "$T/$name/corpus/"
  start=$(date +%s%N)
  set +e
  "$fuzzer" -runs="$RUNS" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
    -artifact_prefix="$T/$name/art/" "$T/$name/corpus" >"$T/$name/log" 2>&1
  rc=$?
  set -e
  ns=$(( $(date +%s%N) - start ))
  log="$T/$name/log"
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  last=$(grep -E '^#[0-9]+' "$log" | grep ' cov: ' | tail -1)
  cov=$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$last")
  ft=$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$last")
  crashes=$(find "$T/$name/art" -type f | wc -l)
  for f in "$T/$name/art"/*; do
    [ -e "$f" ] && cp "$f" "$ART/fuzz_${name}-$(basename "$f")"
  done
  echo "fuzz_${name}_execs=${execs:-0}"
  echo "fuzz_${name}_seconds=$(( ns / 1000000000 ))"
  echo "fuzz_${name}_execs_per_s=$(( ${execs:-0} * 1000000000 / (ns > 0 ? ns : 1) ))"
  echo "fuzz_${name}_cov=${cov:-0}"
  echo "fuzz_${name}_ft=${ft:-0}"
  echo "fuzz_${name}_corpus=$(find "$T/$name/corpus" -type f | wc -l)"
  echo "fuzz_${name}_crashes=$crashes"
  if [ "$rc" -ne 0 ] || [ "$crashes" -ne 0 ]; then
    echo "fuzz_${name}: libFuzzer exited $rc; its last lines:" >&2
    tail -40 "$log" >&2
    failed=1
  fi
done
exit $failed
