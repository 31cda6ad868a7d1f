#!/usr/bin/env bash
# test_figures_cli.sh: prt-coordinator figures and study --figure end to end (the real programs,
# real maps and meshes): the map panel's errors are sh-error's numbers for the same map and
# degrees, character for character; every figure is a PNG; bad command lines exit 2.
# Usage: tests/test_figures_cli.sh BUILD_DIR
set -u
BIN=$(cd "$1" && pwd)
C="$BIN/prt-coordinator"
DATA=${PRT_DATA_DIR:-$(cd "$(dirname "$0")/.." && pwd)/data}
[ -f "$DATA/courtyard.exr" ] || { echo "skipped: no $DATA/courtyard.exr"; exit 77; }
T=$(mktemp -d "${TMPDIR:-/tmp}/test_figures_cli.XXXXXX")
trap 'rm -rf "$T"' EXIT
fails=0
check() { # name, got, want
    if [ "$2" = "$3" ]; then echo "ok   $1"; else echo "FAIL $1: got '$2', want '$3'"; fails=$((fails + 1)); fi
}
png_size() { # the WxH of a PNG file, or "not a PNG"
    python3 - "$1" <<'PY'
import struct, sys
try: d = open(sys.argv[1], "rb").read(24)
except OSError: d = b""
print("%dx%d" % struct.unpack(">II", d[16:24]) if d[:8] == b"\x89PNG\r\n\x1a\n" else "not a PNG")
PY
}
cd "$T" || exit 1

# The map panel against sh-error: the optimum row's csv values at the figure's degrees.
"$C" figures --only env --env "$DATA/courtyard.exr" --degrees 1,2,4,8,16 --out figs >fig.out 2>fig.err
check "figures --only env exits 0" "$?" 0
cat fig.out
"$C" sh-error --function "env:$DATA/courtyard.exr" --pattern zp --samples 200 --methods quad \
    --degrees 1-16 --format csv >sh.out 2>sh.err
check "sh-error exits 0" "$?" 0
want=$(awk -F, '$1 == "optimum" && ($2 == 1 || $2 == 2 || $2 == 4 || $2 == 8 || $2 == 16) {print $2, $3}' sh.out)
got=$(sed -n 's/^figures: env degree=\([0-9]*\) relerr=\(.*\)$/\1 \2/p' fig.out)
check "five errors printed" "$(echo "$got" | wc -l)" 5
check "the map panel's errors are sh-error's" "$got" "$want"
check "env.png" "$(png_size figs/env.png | grep -c x)" 1
# The labels are those numbers too: sh-error's text table has them to 6 decimals.
first=$(echo "$want" | head -1 | awk '{printf "%.4f", $2}')
check "an error below 1 at degree 1" "$(python3 -c "print(int(0 < $first < 1))")" 1

# The basis and the occlusion of two chosen vertices of a sphere-with-a-card mesh.
python3 - card.off <<'PY'
import sys
v, f = [], []
n = 6
for j in range(n + 1):
    for i in range(n + 1):
        v.append((-1 + 2 * i / n, -1 + 2 * j / n, 0.0))
for j in range(n):
    for i in range(n):
        a = j * (n + 1) + i
        f += [(a, a + 1, a + n + 2), (a, a + n + 2, a + n + 1)]
b = len(v)
v += [(-0.5, -0.5, 0.5), (0.5, -0.5, 0.5), (0.5, 0.5, 0.5), (-0.5, 0.5, 0.5)]
f += [(b, b + 2, b + 1), (b, b + 3, b + 2)]
with open(sys.argv[1], "w") as o:
    o.write("OFF\n%d %d 0\n" % (len(v), len(f)))
    for x in v: o.write("%.9g %.9g %.9g\n" % x)
    for x in f: o.write("3 %d %d %d\n" % x)
PY
"$C" figures --only basis,occlusion --mesh card.off --directions 300 --degree 3 \
    --occlusion-degrees 1,2,6 --out figs >occ.out 2>occ.err
check "figures --only basis,occlusion exits 0" "$?" 0
cat occ.out occ.err
check "basis.png" "$(png_size figs/basis.png | grep -c x)" 1
check "occlusion.png" "$(png_size figs/occlusion.png | grep -c x)" 1
check "an exposed and a half-occluded vertex" \
    "$(grep -cE '^figures: occlusion vertex=[0-9]+ why=(exposed|half-occluded) visible=' occ.out)" 2
check "the errors of 2 vertices at 3 degrees" "$(grep -c '^figures: occlusion vertex=.* degree=' occ.out)" 6
"$C" figures --only occlusion --mesh card.off --directions 300 --degree 3 --vertex 24 \
    --occlusion-degrees 1,6 --out figs >one.out 2>&1
check "--vertex 24" "$(grep -c '^figures: occlusion vertex=24 why=chosen' one.out)" 1

# The bits drawn are the bake's: a bake of the same settings, then --check-cache.
"$C" figures --only occlusion --mesh card.off --directions 300 --degree 3 --cache c.db \
    --check-cache --occlusion-degrees 1 --out figs >nobake.out 2>nobake.err
check "--check-cache before a bake: exit 1" "$?" 1
check "... says bake first" "$(grep -c 'bake first' nobake.err)" 1
"$C" bake --mesh card.off --directions 300 --degree 3 --cache c.db --workers 2 --quiet \
    >bake.out 2>&1
check "bake exits 0" "$?" 0
"$C" figures --only occlusion --mesh card.off --directions 300 --degree 3 --cache c.db \
    --check-cache --occlusion-degrees 1,6 --out figs >cached.out 2>&1
check "--check-cache after the bake exits 0" "$?" 0
check "both vertices' bits are the cache's" "$(grep -c ' bits=cache$' cached.out)" 2

# The study panel on a small image.
"$C" study --mesh card.off --env "$DATA/courtyard.exr" --degrees 1-3 --spp 16 --directions 300 \
    --width 48 --height 48 --workers 2 --cache s.db --figure figs/study.png --quiet \
    >study.out 2>study.err
check "study --figure exits 0" "$?" 0
check "study wrote the figure" "$(grep -c '^study: wrote figs/study.png' study.out)" 1
check "study.png" "$(png_size figs/study.png | grep -c x)" 1
tail -1 study.out | grep -q '^study: degrees=1-3 ' && check "study's last line" 1 1 || check "study's last line" 0 1

# Bad command lines: a one-line message and exit 2.
"$C" figures --env "$DATA/courtyard.exr" >/dev/null 2>bad.err
check "no --out: exit 2" "$?" 2
"$C" figures --out figs --only nothing >/dev/null 2>bad.err
check "--only nothing: exit 2" "$?" 2
"$C" figures --out figs --only env >/dev/null 2>bad.err
check "env without --env: exit 2" "$?" 2
"$C" figures --out figs --only env --env "$DATA/courtyard.exr" --degrees 1,x >/dev/null 2>bad.err
check "--degrees 1,x: exit 2" "$?" 2
"$C" figures --out figs --only occlusion --mesh card.off --vertex 999 >/dev/null 2>bad.err
check "--vertex out of range: exit 2" "$?" 2
check "... named" "$(grep -c 'vertex: 999' bad.err)" 1
[ "$fails" -eq 0 ] && echo "test_figures_cli: all passed" || { echo "test_figures_cli: $fails failed"; exit 1; }
