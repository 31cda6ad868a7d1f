#!/usr/bin/env bash
# test_study.sh: prt-coordinator study end to end (real coordinator, real local workers): a
# sphere under a real world map, degrees 1-4: a row a degree, the diffuse error net of the
# reference's noise falling from degree 1 to 4, the noise measured, the plot written.
# Usage: tests/test_study.sh BUILD_DIR
set -u
BIN=$(cd "$1" && pwd)
C="$BIN/prt-coordinator"
DATA=${PRT_DATA_DIR:-$(cd "$(dirname "$0")/.." && pwd)/data}
[ -f "$DATA/courtyard.exr" ] || { echo "skipped: no $DATA/courtyard.exr"; exit 77; }
T=$(mktemp -d "${TMPDIR:-/tmp}/test_study.XXXXXX")
trap 'rm -rf "$T"' EXIT
fails=0
check() { # name, got, want
    if [ "$2" = "$3" ]; then echo "ok   $1"; else echo "FAIL $1: got '$2', want '$3'"; fails=$((fails + 1)); fi
}

python3 - "$T/sphere.off" <<'PY'
import math, sys
rings, segs = 24, 48
v = [(0.0, 0.0, 1.0)]
for i in range(1, rings):
    t = math.pi * i / rings
    for j in range(segs):
        p = 2 * math.pi * j / segs
        v.append((math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t)))
v.append((0.0, 0.0, -1.0))
f = []
for j in range(segs):
    f.append((0, 1 + j, 1 + (j + 1) % segs))
for i in range(rings - 2):
    for j in range(segs):
        a, b = 1 + i * segs + j, 1 + i * segs + (j + 1) % segs
        f.append((a, a + segs, b + segs)); f.append((a, b + segs, b))
last = len(v) - 1
for j in range(segs):
    a, b = 1 + (rings - 2) * segs + j, 1 + (rings - 2) * segs + (j + 1) % segs
    f.append((a, last, b))
with open(sys.argv[1], "w") as o:
    o.write("OFF\n%d %d 0\n" % (len(v), len(f)))
    for x in v: o.write("%.9g %.9g %.9g\n" % x)
    for x in f: o.write("3 %d %d %d\n" % x)
PY

cd "$T" || exit 1
timeout 600 "$C" study --mesh sphere.off --env "$DATA/courtyard.exr" --env-rotate 0,0,-90 \
    --orders 1-4 --spp 64 --directions 400 --width 40 --height 40 --eye 0,0,4 --fov 35 \
    --workers 2 --cache s.db --plot study.png --quiet >study.out 2>study.err
check "study exits 0" "$?" 0
cat study.out
check "a row a degree" "$(grep -cE '^[1-4] +(4|9|16|25) ' study.out)" 4
last=$(tail -1 study.out)
check "last line" "$(echo "$last" | grep -cE '^study: degrees=1-4 spp=64 diffuse_noise=[0-9.]+ specular_noise=[0-9.]+ floor_degree=[0-4] rise_degree=[0-4] seconds=[0-9.]+$')" 1
# Where the raw diffuse error meets the noise, and whether it falls up to there, recomputed
# from the printed table and noise (the rows' raw errors and the noise are printed to 6
# digits, so a tie at the sqrt(2) bound would be ambiguous: none is near it here).
check "floor and rise degrees follow from the table" \
    "$(echo "$last" | sed 's/.*\(floor_degree=[0-9]* rise_degree=[0-9]*\).*/\1/')" \
    "$(awk -v n="$(echo "$last" | sed 's/.*diffuse_noise=\([0-9.]*\).*/\1/')" '
        $1 ~ /^[1-4]$/ && !floor {
            if (prev != "" && !rise && !($3 < prev)) rise = $1
            if ($3 <= sqrt(2) * n) floor = $1
            prev = $3
        }
        END { printf "floor_degree=%d rise_degree=%d", floor, rise }' study.out)"
check "the table says where the error meets the noise" \
    "$(grep -cE "^study: the diffuse error (meets the reference's noise at degree [1-4]|stays above the reference's noise to degree 4)" study.out)" 1
net1=$(awk '$1 == 1 {print $5}' study.out)
net4=$(awk '$1 == 4 {print $5}' study.out)
check "diffuse error net of the noise falls from degree 1 to 4" \
    "$(python3 -c "print(int($net4 < $net1 and $net1 > 0))")" 1
noise=$(echo "$last" | sed 's/.*diffuse_noise=\([0-9.]*\).*/\1/')
check "the reference's noise is measured (0 < noise < 0.5)" "$(python3 -c "print(int(0 < $noise < 0.5))")" 1
check "plot is a 900x600 PNG" "$(python3 - study.png <<'PY'
import struct, sys
d = open(sys.argv[1], "rb").read(24)
print("%dx%d" % struct.unpack(">II", d[16:24]) if d[:8] == b"\x89PNG\r\n\x1a\n" else "not a PNG")
PY
)" 900x600
# The same command again: the references and every degree's bake come from the cache.
timeout 600 "$C" study --mesh sphere.off --env "$DATA/courtyard.exr" --env-rotate 0,0,-90 \
    --orders 1-4 --spp 64 --directions 400 --width 40 --height 40 --eye 0,0,4 --fov 35 \
    --workers 2 --cache s.db --quiet >again.out 2>again.err
check "again exits 0" "$?" 0
check "again: the references cached" "$(grep -c '(cached)' again.out)" 2
check "again: the same table" "$(awk '$1 ~ /^[1-4]$/ {print $1, $3, $4}' again.out)" \
    "$(awk '$1 ~ /^[1-4]$/ {print $1, $3, $4}' study.out)"
# Bad command lines.
"$C" study --mesh sphere.off --env "$DATA/courtyard.exr" --orders 0-3 --quiet >/dev/null 2>bad.err
check "orders 0 refused" "$?" 2
"$C" study --mesh sphere.off --env "$DATA/courtyard.exr" --out x.exr --quiet >/dev/null 2>bad.err
check "--out refused" "$?" 2
[ "$fails" -eq 0 ] && echo "test_study: all passed" || { echo "test_study: $fails failed"; exit 1; }
