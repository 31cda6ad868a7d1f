#!/usr/bin/env bash
# bench_reference_farm.sh: the converged reference through the farm (prints figures; never
# passes or fails on time). For each map, `prt-coordinator reference --noise` on the bunny at
# 512 x 512 (map turned z-up to y-up, as the demo's renders), its default sampler, SPP
# samples (default 768), 2 local workers of 1 thread, a new cache: the first seed's wall
# seconds (its trace+integrate stage: what a user waits for one reference), the CPU seconds
# of the whole command (both seeds, workers included: / 2 for one seed on 2 free cores) and
# the noise of the two seeds. Lines:
#   map=NAME spp=K reference_s=S cpu_s=C noise_diffuse=D noise_specular=P load1=L
# Usage: bench/bench_reference_farm.sh [BUILD_DIR (default build-rel)] [DATA_DIR (default data)]
set -eu
HERE=$(cd "$(dirname "$0")/.." && pwd)
BIN=${1:-$HERE/build-rel}
DATA=${2:-${PRT_DATA_DIR:-$HERE/data}}
SPP=${SPP:-768}
T=$(mktemp -d "${TMPDIR:-/tmp}/bench_reference_farm.XXXXXX")
trap 'rm -rf "$T"' EXIT
for map in ${MAPS:-forest courtyard city}; do
    load=$(cut -d' ' -f1 /proc/loadavg)
    /usr/bin/time -f '%U %S' -o "$T/time" "$BIN/prt-coordinator" reference \
        --mesh "$DATA/bunny00.off" --env "$DATA/$map.exr" --env-rotate 0,0,-90 --width 512 \
        --height 512 --spp "$SPP" --noise --workers 2 --cache "$T/$map.db" --out "$T/$map.exr" \
        --quiet >"$T/out" 2>"$T/err" || { cat "$T/err" >&2; exit 1; }
    s=$(sed -n 's/^reference: stage trace+integrate seconds=\([0-9.]*\) .*/\1/p' "$T/out")
    noise=$(sed -n 's/^reference: noise diffuse=\([0-9.]*\) specular=\([0-9.]*\)$/\1 \2/p' "$T/out")
    cpu=$(awk '{printf "%.1f", $1 + $2}' "$T/time")
    echo "map=$map spp=$SPP reference_s=$s cpu_s=$cpu noise_diffuse=${noise% *}" \
         "noise_specular=${noise#* } load1=$load"
    rm -f "$T/$map.db" "$T/$map.exr"*
done
