#!/usr/bin/env bash
# bench_export.sh: figures of `export` (prints them; never passes or fails on time): the bunny
# baked at degree 7 (1000 directions, 2 local workers, not timed), then exported from the cache
# as glb, as ply, and as glb with the coefficients c_v, each run three times; per format the
# fastest run's wall seconds (the whole command: the cache check, reading c_v, t_v, writing),
# the least CPU seconds of the process (user + system: what a loaded machine does not
# stretch) and the file's size.
# Usage: bench/bench_export.sh [BUILD_DIR (default build-rel)] [DATA_DIR (default data)]
set -eu
HERE=$(cd "$(dirname "$0")/.." && pwd)
BIN=${1:-$HERE/build-rel}
DATA=${2:-${PRT_DATA_DIR:-$HERE/data}}
C="$BIN/prt-coordinator"
T=$(mktemp -d "${TMPDIR:-/tmp}/bench_export.XXXXXX")
trap 'rm -rf "$T"' EXIT
SET=(--mesh "$DATA/bunny00.off" --degree 7 --workers 2 --cache "$T/cache.db" --quiet)

"$C" bake "${SET[@]}" >/dev/null
TIMEFORMAT='%3U %3S'
run() { # label, format, then export's own flags
    local label=$1 format=$2 best="" cpu_best="" s cpu line
    shift 2
    for _ in 1 2 3; do
        cpu=$( { time "$C" export "${SET[@]}" --format "$format" --out "$T/out.$format" "$@" \
                 | tail -1 >"$T/line"; } 2>&1 | awk '{print $1 + $2}')
        line=$(cat "$T/line")
        s=$(echo "$line" | sed 's/.* seconds=\([0-9.]*\) .*/\1/')
        best=$(awk -v a="$s" -v b="${best:-1e9}" 'BEGIN{print (a < b) ? a : b}')
        cpu_best=$(awk -v a="$cpu" -v b="${cpu_best:-1e9}" 'BEGIN{print (a < b) ? a : b}')
    done
    echo "$label seconds=$best cpu_seconds=$cpu_best bytes=$(stat -c %s "$T/out.$format")" \
         "| ${line#export: }"
}
run glb glb
run ply ply
run glb_with_coefficients glb --with-coefficients
