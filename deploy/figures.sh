#!/usr/bin/env bash
# figures.sh: the README's pictures of the method, into docs/figures/: the SH basis, two bunny
# vertices' occlusion by degree, forest.exr and courtyard.exr by degree (with sh-error's
# errors), and the study of the bunny under each map. docs/figures.md describes them.
# Usage: deploy/figures.sh [BUILD_DIR]   (default build-release, built when missing; data/
# as deploy/fetch-data.sh makes it). About a minute on 2 cores.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
build="${1:-build-release}"
if [ ! -x "$build/prt-coordinator" ] || [ ! -x "$build/prt-worker" ]; then
  cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
  cmake --build "$build" -j"$(nproc)" --target prt-coordinator prt-worker >/dev/null
fi
C="$build/prt-coordinator"
out=docs/figures
tmp=$(mktemp -d "${TMPDIR:-/tmp}/figures.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
mkdir -p "$out"

for map in forest courtyard; do
  "$C" figures --only env --env "data/$map.exr" --panel-width 160 --out "$tmp"
  mv "$tmp/env.png" "$out/env-$map.png"
  # The world maps have +z up, the bunny +y: --env-rotate 0,0,-90 turns the sky to +y.
  "$C" study --mesh data/bunny00.off --env "data/$map.exr" --env-rotate 0,0,-90 \
      --degrees 1-8 --spp 256 --width 112 --height 112 --cache "$tmp/prt-cache.db" \
      --figure "$out/study-$map.png" --quiet | tail -3
done
# After the studies' bake: the vertices' bits drawn are checked against the cached ones.
"$C" figures --only basis,occlusion --mesh data/bunny00.off --panel-width 160 \
    --cache "$tmp/prt-cache.db" --check-cache --out "$tmp"
mv "$tmp/basis.png" "$out/basis.png"
mv "$tmp/occlusion.png" "$out/occlusion-bunny.png"
ls -l "$out"
