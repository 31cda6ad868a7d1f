#!/usr/bin/env bash
# bench_render.sh: figures of the renderer (prints them; never passes or fails on time).
#  1. the first render of the bunny at 1024x1024 through 2 local workers on an empty cache:
#     bake (order 7, 1000 directions) + trace + shade + EXR and PNG, and its stages;
#  2. relights with the bake and trace reused: another world map, the same map turned, and
#     another material; each with its stages.
# Usage: bench/bench_render.sh [BUILD_DIR (default build-rel)] [DATA_DIR (default data)]
set -eu
HERE=$(cd "$(dirname "$0")/.." && pwd)
BIN=${1:-$HERE/build-rel}
DATA=${2:-${PRT_DATA_DIR:-$HERE/data}}
C="$BIN/prt-coordinator"
T=$(mktemp -d "${TMPDIR:-/tmp}/bench_render.XXXXXX")
trap 'rm -rf "$T"' EXIT
export TMPDIR="$T"

run() { # label, then the render's own flags
    local label=$1
    shift
    "$C" render --mesh "$DATA/bunny00.off" --workers 2 --cache "$T/cache.db" --quiet \
        --width 1024 --height 1024 --kd 0.3 --out "$T/out.exr" --png "$T/out.png" "$@" >"$T/$label.out"
    local last stages
    last=$(tail -1 "$T/$label.out")
    stages=$(sed -n 's/^render: stage \([a-z+]*\) seconds=\([0-9.]*\).*/\1=\2/p' "$T/$label.out" | tr '\n' ' ')
    echo "$label: ${last#render: } | stages: $stages"
}

run first --env "$DATA/courtyard.exr" --env-rotate 0,0,-90
run relight_map --env "$DATA/city.exr" --env-rotate 0,0,-90
run relight_rotate --env "$DATA/city.exr" --env-rotate 60,0,-90
run relight_material --env "$DATA/city.exr" --env-rotate 60,0,-90 --kd 0.2 --ks 1 --shininess 40
