#!/usr/bin/env bash
# fetch-data.sh: put real meshes and HDR world maps into data/ from Debian packages.
# Uses apt-get download + dpkg-deb, so it works where /usr/share/doc is excluded from installs.
# Idempotent: files already in data/ are kept.
set -euo pipefail

root="$(cd "$(dirname "$0")/.." && pwd)"
data="$root/data"
mkdir -p "$data"

MESHES=(bunny00.off armadillo.off ChineseDragon-10kv.off)
MAPS=(city courtyard forest interior night studio sunrise sunset)

need=0
for m in "${MESHES[@]}"; do [ -s "$data/$m" ] || need=1; done
for w in "${MAPS[@]}"; do [ -s "$data/$w.exr" ] || need=1; done
if [ "$need" -eq 0 ]; then echo "fetch-data: data/ complete"; exit 0; fi

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
chmod 0777 "$work"   # apt-get download runs as _apt where it can

cd "$work"
if ! apt-get download libcgal-demo blender-data >download.log 2>&1; then
  if [ "$(id -u)" -eq 0 ]; then apt-get update -q >/dev/null; else sudo apt-get update -q >/dev/null; fi
  apt-get download libcgal-demo blender-data >download.log 2>&1 || {
    echo "fetch-data: apt-get download failed:"; tail -3 download.log; exit 1; } >&2
fi

dpkg-deb -x libcgal-demo_*.deb cgal
tar -xzf cgal/usr/share/doc/libcgal-dev/data.tar.gz -C "$work" \
    $(for m in "${MESHES[@]}"; do echo "data/meshes/$m"; done)
for m in "${MESHES[@]}"; do cp "$work/data/meshes/$m" "$data/$m"; done

dpkg-deb -x blender-data_*.deb blender
for w in "${MAPS[@]}"; do
  cp "blender/usr/share/blender/datafiles/studiolights/world/$w.exr" "$data/$w.exr"
done
cp blender/usr/share/blender/datafiles/studiolights/world/license.txt "$data/world-maps-license.txt"

echo "fetch-data: data/ has ${#MESHES[@]} meshes and ${#MAPS[@]} world maps"
