#!/usr/bin/env bash
# bench_reference_noise.sh: the reference's noise against time for each sampler (prints
# figures; never passes or fails on time): bench-reference --noise on the bunny at 512 x 512
# (map turned z-up to y-up, as the demo's renders) under forest.exr, courtyard.exr and
# city.exr, seeds 1 and 2, the independent sampler and the Owen-scrambled Sobol nets, at each
# spp of SPP (default 16,64,256). Lines: map=NAME then bench-reference's key=value line.
# Usage: bench/bench_reference_noise.sh [BUILD_DIR (default build-rel)] [DATA_DIR (default data)]
set -eu
HERE=$(cd "$(dirname "$0")/.." && pwd)
BIN=${1:-$HERE/build-rel}
DATA=${2:-${PRT_DATA_DIR:-$HERE/data}}
for map in forest courtyard city; do
    "$BIN/bench-reference" --mesh "$DATA/bunny00.off" --env "$DATA/$map.exr" --env-rotate 0,0,-90 \
        --size 512 --threads 2 --spp "${SPP:-16,64,256}" --noise --sampler both |
        sed -n "s/^sampler=/map=$map sampler=/p"
done
