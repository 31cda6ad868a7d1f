#!/usr/bin/env bash
# bench_outputs.sh: the fingerprints of the main job's outputs, to compare two builds (a
# restructuring must leave them unchanged): the bunny bake's cache digest, the SHA-256 of the
# demo render's EXR and of its PNG's decoded pixels (the PNG file's bytes may change with the
# library that writes it; its pixels may not). Prints key=value lines; never fails on values.
# Usage: bench/bench_outputs.sh [BUILD_DIR (default build-rel)] [DATA_DIR (default data)]
set -eu
HERE=$(cd "$(dirname "$0")/.." && pwd)
BIN=${1:-$HERE/build-rel}
DATA=${2:-${PRT_DATA_DIR:-$HERE/data}}
C="$BIN/prt-coordinator"
T=$(mktemp -d "${TMPDIR:-/tmp}/bench_outputs.XXXXXX")
trap 'rm -rf "$T"' EXIT
export TMPDIR="$T"

"$C" bake --mesh "$DATA/bunny00.off" --cache "$T/c.db" --workers 2 --quiet >/dev/null
"$C" cache digest --cache "$T/c.db" --mesh "$DATA/bunny00.off" |
    while read -r kind key digest; do echo "bake_digest_$kind=$digest"; done
"$C" render --mesh "$DATA/bunny00.off" --cache "$T/c.db" --workers 2 --quiet \
    --env "$DATA/courtyard.exr" --env-rotate 0,0,-90 --kd 0.3 --ks 0.3 --shininess 20 \
    --exposure 0 --out "$T/r.exr" --png "$T/r.png" >/dev/null
echo "render_exr_sha256=$(sha256sum "$T/r.exr" | cut -d' ' -f1)"
python3 - "$T/r.png" <<'PY'
# The PNG's pixels, decoded here (8-bit, non-interlaced, any filter), hashed with its size.
import hashlib, struct, sys, zlib
data = open(sys.argv[1], "rb").read()
assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
pos, idat, w = 8, b"", 0
while pos < len(data):
    n, kind = struct.unpack(">I4s", data[pos:pos + 8])
    body = data[pos + 8:pos + 8 + n]
    if kind == b"IHDR":
        w, h, depth, ctype, _, _, interlace = struct.unpack(">IIBBBBB", body)
        assert depth == 8 and interlace == 0, "only 8-bit non-interlaced"
        bpp = {0: 1, 2: 3, 4: 2, 6: 4}[ctype]
    elif kind == b"IDAT":
        idat += body
    pos += 12 + n
raw, stride, rows, prev = zlib.decompress(idat), w * bpp, [], bytearray(w * bpp)
for y in range(h):
    f, line = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
    for i in range(stride):
        a = line[i - bpp] if i >= bpp else 0
        b, c = prev[i], prev[i - bpp] if i >= bpp else 0
        if f == 1: line[i] = (line[i] + a) & 255
        elif f == 2: line[i] = (line[i] + b) & 255
        elif f == 3: line[i] = (line[i] + (a + b) // 2) & 255
        elif f == 4:
            p = a + b - c
            pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
            line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
    rows.append(bytes(line))
    prev = line
print("render_png_pixels_sha256=%s (%dx%d, %d channels)" %
      (hashlib.sha256(struct.pack("<II", w, h) + b"".join(rows)).hexdigest(), w, h, bpp))
PY
