#!/usr/bin/env bash
# bench_batch.sh: a batch of four assets (the bunny, the armadillo, the dragon and the dragon
# split once by bench-subdivide) baked by one `bake --manifest` through one farm, against the
# four single bakes one after another (each its own pool). Every bake on a fresh cache,
# `--workers 2`; the times are wall seconds of the whole commands, the best of REPS runs.
# Prints key=value lines; never passes or fails on time.
# Usage: bench/bench_batch.sh [BUILD_DIR (default build-rel)] [DATA_DIR (default data)]
#        [DIRECTIONS (default 1000)] [DEGREE (default 7)] [REPS (default 3)]
set -eu
HERE=$(cd "$(dirname "$0")/.." && pwd)
BIN=${1:-$HERE/build-rel}
DATA=$(cd "${2:-${PRT_DATA_DIR:-$HERE/data}}" && pwd)  # absolute: the manifest's paths
DIRS=${3:-1000}
DEGREE=${4:-7}
REPS=${5:-3}
C="$BIN/prt-coordinator"
T=$(mktemp -d "${TMPDIR:-/tmp}/bench_batch.XXXXXX")
trap 'rm -rf "$T"' EXIT
export TMPDIR="$T"
SET=(--directions "$DIRS" --degree "$DEGREE" --workers 2 --quiet)
now() { date +%s.%N; }
secs() { python3 -c 'import sys; print("%.3f" % (float(sys.argv[2]) - float(sys.argv[1])))' "$1" "$2"; }
best() { python3 -c 'import sys; print("%.3f" % min(map(float, sys.argv[1:])))' "$@"; }

"$BIN/bench-subdivide" "$DATA/ChineseDragon-10kv.off" 1 "$T/dragon-x4.off" >/dev/null
MESHES=("$DATA/bunny00.off" "$DATA/armadillo.off" "$DATA/ChineseDragon-10kv.off" "$T/dragon-x4.off")
printf 'mesh=%s\n' "${MESHES[@]}" >"$T/batch.txt"

SINGLES=()
BATCHES=()
for r in $(seq 1 "$REPS"); do
    t0=$(now)
    for m in "${MESHES[@]}"; do
        "$C" bake --mesh "$m" --cache "$T/single-$r.db" "${SET[@]}" >"$T/single.out"
    done
    SINGLES+=("$(secs "$t0" "$(now)")")
    t0=$(now)
    "$C" bake --manifest "$T/batch.txt" --cache "$T/batch-$r.db" "${SET[@]}" >"$T/batch.out"
    BATCHES+=("$(secs "$t0" "$(now)")")
    rm -f "$T"/*.db
done
S=$(best "${SINGLES[@]}")
B=$(best "${BATCHES[@]}")
echo "assets=4 $(sed -n 's/^batch: assets=4 baked=[0-9]* \(vertices=[0-9]* jobs=[0-9]*\).*/\1/p' "$T/batch.out") directions=$DIRS degree=$DEGREE workers=2 reps=$REPS"
echo "single_bakes_seconds=$S (the four one after another; runs: ${SINGLES[*]})"
echo "batch_seconds=$B (one bake --manifest; runs: ${BATCHES[*]})"
python3 -c 'import sys; s, b = map(float, sys.argv[1:]); print("batch_over_singles=%.3f saved_seconds=%.3f" % (b / s, s - b))' "$S" "$B"
