#!/usr/bin/env bash
# demo.sh: the main job on real data. Installs what is missing, fetches the meshes and world
# maps into data/, builds a Release, and runs the spherical-harmonic error study on a real
# HDR environment map (courtyard.exr from Debian's blender-data): how closely each sampling
# pattern and projection method reproduces the map's luminance, degree by degree, next to
# the best any method can reach. Output also goes to out/.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"

deploy/setup.sh
deploy/fetch-data.sh

build=build-release
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j"$(nproc)" >/dev/null
mkdir -p out

env_map="data/courtyard.exr"
for pattern in zp elat uni fibonacci mc elon; do
  echo
  "$build/prt-coordinator" sh-error --function "env:$env_map" --pattern "$pattern" \
      --samples 4096 --methods quad,qr --degrees 2-12 --dominance | tee "out/sh-error-$pattern.txt"
done
echo
echo "demo: tables written to out/sh-error-*.txt"
