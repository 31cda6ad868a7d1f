#!/usr/bin/env bash
# bench_scale.sh: figures of bakes and renders at scale (prints them; never passes or fails on
# time). For each mesh, on a fresh cache: a bake (2 local workers, order 7, the default 1000
# directions), a render at 512 x 512 under one map (the bake a cache hit, the trace computed),
# and a relight under another (bake and trace hits). Each line `scale:` holds
#   vertices, bake_s (the bake line's seconds), bake_wall_us_per_vertex, workers_cpu_us_per_vertex
#   (the local workers' CPU, which the coordinator reaps), coordinator_cpu_s and
#   coordinator_peak_rss_mb (its own, not its workers': bench/scale_run.py) and
#   coordinator_farm_rss_mb (the most it held while the workers ran), cache_bytes,
#   render_s and render_peak_rss_mb, relight_s and relight_peak_rss_mb, relight_load_s (the
#   relight's stage `load`: the mesh parsed, directions, camera), relight_light_s and
#   relight_check_s (its stages `light` and `bake+trace`: the check that both are cached),
#   render_light_s (the render's `light`, which also keeps the seen rows where that pays:
#   seen_store.h) and the load average.
# The machine's load sets the wall times: compare meshes within one run, as ratios.
# Meshes: data/bunny00.off and bench-subdivide's levels (bench/bench_subdivide.c).
# Usage: bench/bench_scale.sh BUILD_DIR MESH...
#   (env: DEGREE=7 WORKERS=2 SIZE=512 ENV1=data/courtyard.exr ENV2=data/forest.exr KEEP=)
set -eu
HERE=$(cd "$(dirname "$0")/.." && pwd)
BIN=${1:?usage: bench_scale.sh BUILD_DIR MESH...}
shift
[ $# -gt 0 ] || { echo "usage: bench_scale.sh BUILD_DIR MESH..." >&2; exit 2; }
DEGREE=${DEGREE:-7}
WORKERS=${WORKERS:-2}
SIZE=${SIZE:-512}
DATA=${PRT_DATA_DIR:-$HERE/data}
ENV1=${ENV1:-$DATA/courtyard.exr}
ENV2=${ENV2:-$DATA/forest.exr}
C="$BIN/prt-coordinator"
RUN="python3 $HERE/bench/scale_run.py"
T=$(mktemp -d "${TMPDIR:-/tmp}/bench_scale.XXXXXX")
[ -n "${KEEP:-}" ] || trap 'rm -rf "$T"' EXIT
export TMPDIR="$T"
field() { sed -n "s/^$2: .*\b$3=\([^ ]*\).*/\1/p" "$1" | tail -1; }
stage() { sed -n "s/^render: stage $2 seconds=\([^ ]*\).*/\1/p" "$1" | tail -1; }
load() { cut -d' ' -f1 /proc/loadavg; }

for mesh in "$@"; do
    rm -f "$T"/c.db*
    L0=$(load)
    $RUN "$C" bake --mesh "$mesh" --degree "$DEGREE" --workers "$WORKERS" --cache "$T/c.db" \
        --quiet >"$T/bake.out"
    bytes=$(stat -c %s "$T/c.db")
    for wal in "$T/c.db-wal"; do [ -f "$wal" ] && bytes=$((bytes + $(stat -c %s "$wal"))); done
    image=(--mesh "$mesh" --degree "$DEGREE" --workers "$WORKERS" --cache "$T/c.db" --quiet
           --width "$SIZE" --height "$SIZE")
    $RUN "$C" render "${image[@]}" --env "$ENV1" --out "$T/r1.exr" >"$T/render.out"
    $RUN "$C" render "${image[@]}" --env "$ENV2" --out "$T/r2.exr" >"$T/relight.out"
    V=$(field "$T/bake.out" bake vertices)
    S=$(field "$T/bake.out" bake seconds)
    W=$(field "$T/bake.out" run workers_cpu_s)
    echo "scale: mesh=$(basename "$mesh") vertices=$V degree=$DEGREE workers=$WORKERS" \
         "bake_s=$S bake_wall_us_per_vertex=$(python3 -c "print(round($S * 1e6 / $V, 1))")" \
         "workers_cpu_us_per_vertex=$(python3 -c "print(round($W * 1e6 / $V, 1))")" \
         "coordinator_cpu_s=$(field "$T/bake.out" run coordinator_cpu_s)" \
         "coordinator_peak_rss_mb=$(field "$T/bake.out" run coordinator_peak_rss_mb)" \
         "coordinator_farm_rss_mb=$(field "$T/bake.out" run coordinator_farm_rss_mb)" \
         "cache_bytes=$bytes" \
         "render_s=$(field "$T/render.out" render seconds)" \
         "render_peak_rss_mb=$(field "$T/render.out" run coordinator_peak_rss_mb)" \
         "relight_s=$(field "$T/relight.out" render seconds)" \
         "relight_peak_rss_mb=$(field "$T/relight.out" run coordinator_peak_rss_mb)" \
         "relight_load_s=$(stage "$T/relight.out" load)" \
         "relight_light_s=$(stage "$T/relight.out" light)" \
         "relight_check_s=$(stage "$T/relight.out" bake+trace)" \
         "render_light_s=$(stage "$T/render.out" light)" \
         "load_avg=$L0,$(load)"
    rm -f "$T"/c.db* "$T"/r*.exr
done
