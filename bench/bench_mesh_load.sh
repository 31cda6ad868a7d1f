#!/usr/bin/env bash
# bench_mesh_load.sh: figures of mesh loading (prints key=value lines; never passes or fails
# on time).
#  1. parse rates of OpenMesh's OFF reader and of ours (bench-mesh, the same hash checked) on
#     the bunny and on its 1:4 subdivisions in BIG_DIR (bunny-l1/2/3.off: 150,818, 603,266 and
#     2,413,058 vertices, made there by bench-subdivide when missing);
#  2. OpenMesh's PLY and OBJ readers on the same mesh (the largest below 60 MB) as ASCII PLY
#     and OBJ;
#  3. the load of the largest mesh stored in a cache (coordinator/mesh_store.h), in a fresh
#     process as a command does;
#  4. with RELIGHT=1 (the default), the relight of the largest at 512x512: a render whose bake
#     (order 3, 256 directions: minutes at 2.4 M vertices) is already in the cache, its
#     stages, and the same with the stored mesh (RELIGHT_CACHE=FILE: a cache that holds the
#     bake already).
# Usage: bench/bench_mesh_load.sh [BUILD_DIR (build-rel)] [BIG_DIR (out/big)] [DATA_DIR (data)]
set -eu
HERE=$(cd "$(dirname "$0")/.." && pwd)
BIN=${1:-$HERE/build-rel}
BIG=${2:-$HERE/out/big}
DATA=${3:-${PRT_DATA_DIR:-$HERE/data}}
C="$BIN/prt-coordinator"
T=$(mktemp -d "${TMPDIR:-/tmp}/bench_mesh_load.XXXXXX")
trap 'rm -rf "$T"' EXIT

field() { sed -n "s/^$2=//p" "$1"; }

meshes=("$DATA/bunny00.off")
mkdir -p "$BIG"
for l in 1 2 3; do
    [ -r "$BIG/bunny-l$l.off" ] || "$BIN/bench-subdivide" "$DATA/bunny00.off" $l "$BIG/bunny-l$l.off" >/dev/null
    meshes+=("$BIG/bunny-l$l.off")
done
largest=${meshes[${#meshes[@]}-1]}

# 1. OFF: OpenMesh's reader and ours.
for m in "${meshes[@]}"; do
    "$BIN/bench-mesh" "$m" >"$T/m.out"
    echo "off mesh=$(basename "$m") bytes=$(field "$T/m.out" bytes) vertices=$(field "$T/m.out" vertices)" \
         "openmesh_mb_per_s=$(field "$T/m.out" openmesh_mb_per_s) ours_mb_per_s=$(field "$T/m.out" load_mb_per_s)" \
         "openmesh_seconds=$(field "$T/m.out" openmesh_seconds) ours_seconds=$(field "$T/m.out" load_seconds)" \
         "same_hash=$(field "$T/m.out" same_hash)"
done

# 2. PLY and OBJ (OpenMesh's readers) of the largest mesh under 60 MB, written from its OFF.
mid=${meshes[0]}
for m in "${meshes[@]}"; do [ "$(stat -c %s "$m")" -lt 60000000 ] && mid=$m; done
# (OFF records: the header, the counts, the vertices, the faces; blank lines skipped.)
off_to() { # obj|ply, the OFF file
    awk -v fmt="$1" 'NF == 0 { next }
        n == 0 { n = 1; next }
        n == 1 { nv = $1; nf = $2; n = 2
                 if (fmt == "ply") {
                     print "ply\nformat ascii 1.0\nelement vertex " nv
                     print "property float x\nproperty float y\nproperty float z"
                     print "element face " nf "\nproperty list uchar int vertex_indices\nend_header"
                 }
                 next }
        vi < nv { vi++; print (fmt == "obj" ? "v " : "") $1, $2, $3; next }
        fmt == "obj" { print "f", $2 + 1, $3 + 1, $4 + 1; next }
        { print $1, $2, $3, $4 }' "$2"
}
off_to obj "$mid" >"$T/mesh.obj"
off_to ply "$mid" >"$T/mesh.ply"
for f in "$T/mesh.ply" "$T/mesh.obj"; do
    "$BIN/bench-mesh" "$f" >"$T/m.out"
    echo "${f##*.} mesh=$(basename "$mid") bytes=$(field "$T/m.out" bytes)" \
         "openmesh_mb_per_s=$(field "$T/m.out" openmesh_mb_per_s)" \
         "openmesh_seconds=$(field "$T/m.out" openmesh_seconds) same_hash_as_off=$([ \
         "$(field "$T/m.out" mesh_hash)" = "$("$BIN/bench-mesh" "$mid" | sed -n 's/^mesh_hash=//p')" ] \
         && echo yes || echo no)"
done

# 3. The largest mesh through a cache: a process that parses and stores it, then one that
#    reads it back (its first load is a command's), and 3 more loads in that process.
"$BIN/bench-mesh" "$largest" 0 "$T/meshes.db" >"$T/c1.out"
"$BIN/bench-mesh" "$largest" 3 "$T/meshes.db" >"$T/c2.out"
echo "cached mesh=$(basename "$largest") vertices=$(field "$T/c1.out" vertices)" \
     "store_source=$(field "$T/c1.out" first_source) parse_and_store_seconds=$(field "$T/c1.out" first_seconds)" \
     "load_source=$(field "$T/c2.out" first_source) load_seconds=$(field "$T/c2.out" first_seconds)" \
     "again_seconds=$(field "$T/c2.out" again_seconds)" \
     "same_hash=$([ "$(field "$T/c1.out" mesh_hash)" = "$(field "$T/c2.out" mesh_hash)" ] && echo yes || echo no)"

# 4. The relight at 512x512: bake and trace in the cache, another map.
[ "${RELIGHT:-1}" = 1 ] || exit 0
render() { # label, env map
    if ! /usr/bin/time -f "%e %M" -o "$T/time" timeout "${RELIGHT_TIMEOUT:-1800}" "$C" render \
        --mesh "$largest" --env "$DATA/$2" --degree 3 --directions 256 --width 512 --height 512 \
        --workers 2 --cache "${RELIGHT_CACHE:-$T/bake.db}" --quiet --out "$T/out.exr" >"$T/$1.out" 2>"$T/$1.err"; then
        echo "render $1 mesh=$(basename "$largest") failed: $(tail -1 "$T/$1.err")"
        exit 1
    fi
    read -r wall rss <"$T/time"
    stages=$(sed -n 's/^render: stage \([a-z+]*\) seconds=\([0-9.]*\).*/\1=\2/p' "$T/$1.out" | tr '\n' ' ')
    echo "render $1 mesh=$(basename "$largest") wall_seconds=$wall max_rss_kb=$rss | stages: $stages"
}
# With a new cache: the first bakes and traces (the mesh parsed: there was no cache file), the
# second parses the mesh again and stores it, the third reads it back. With RELIGHT_CACHE, each
# is a relight and reads back what an earlier command stored.
render courtyard courtyard.exr
render city city.exr
render forest forest.exr
