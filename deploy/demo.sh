#!/usr/bin/env bash
# demo.sh: the main job on real data. Installs what is missing, fetches the meshes and world
# maps into data/, builds a Release, then
#  1. bakes the Stanford bunny (37,706 vertices, 1000 directions, order 7): occlusion bits and
#     their SH coefficients to degree 14 (from which the transfer matrices follow) through a
#     local pool of workers into the cache out/prt-cache.db, and runs the same command again,
#     which is a cache hit;
#  2. renders the bunny at 1024x1024 lit by a real HDR world map (courtyard.exr, Debian's
#     blender-data) with self-shadowing: the bake comes from the cache, the image is traced
#     through the workers, shaded from the vertices' light A(e) c_v and written as a layered EXR and
#     a PNG; then relights it under another map (city.exr) with nothing baked or traced again;
#  3. runs the spherical-harmonic error study on a real HDR environment map (courtyard.exr
#     from Debian's blender-data): how closely each sampling pattern and projection method
#     reproduces the map's luminance, degree by degree, next to the best any method can reach.
# Output also goes to out/.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"

deploy/setup.sh
deploy/fetch-data.sh

build=build-release
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j"$(nproc)" >/dev/null
mkdir -p out

echo "== bake: data/bunny00.off through a local worker pool"
rm -f out/prt-cache.db out/prt-cache.db-wal out/prt-cache.db-shm
"$build/prt-coordinator" bake --mesh data/bunny00.off --cache out/prt-cache.db
echo "== the same bake again: a cache hit"
"$build/prt-coordinator" bake --mesh data/bunny00.off --cache out/prt-cache.db
"$build/prt-coordinator" cache digest --cache out/prt-cache.db --mesh data/bunny00.off | tee out/bake-digest.txt

# The world maps have +z up, the bunny +y: --env-rotate 0,0,-90 turns the sky to +y.
for map in courtyard city; do
  echo
  echo "== render: the bunny under data/$map.exr"
  "$build/prt-coordinator" render --mesh data/bunny00.off --cache out/prt-cache.db \
      --env "data/$map.exr" --env-rotate 0,0,-90 --kd 0.3 --ks 0.3 --shininess 20 \
      --out "out/bunny-$map.exr" --png "out/bunny-$map.png"
done

env_map="data/courtyard.exr"
for pattern in zp elat uni fibonacci mc elon; do
  echo
  "$build/prt-coordinator" sh-error --function "env:$env_map" --pattern "$pattern" \
      --samples 4096 --methods quad,qr --degrees 2-12 --dominance | tee "out/sh-error-$pattern.txt"
done
echo
echo "demo: cache out/prt-cache.db, digest out/bake-digest.txt, renders out/bunny-*.exr and"
echo "      out/bunny-*.png, tables out/sh-error-*.txt"
