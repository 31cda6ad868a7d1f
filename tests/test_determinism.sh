#!/usr/bin/env bash
# test_determinism.sh: a bake is the same bytes however and wherever it is computed.
#  - the bunny's cache digest (occlusion bits and their coefficients) is one value for
#    --workers 1|2|3, --job-vertices 64|97|512|1000, --worker-threads 1|2, every SIMD path
#    of the coefficient kernel (PRT_SIMD) and every OpenBLAS kernel (OPENBLAS_CORETYPE, read
#    by OpenBLAS when a program loads: nothing stored may depend on it);
#  - a bake of a higher order serves a lower one (reused, no ray cast), and one of a lower
#    order gives a higher one its bits: only the coefficients are computed (no ray cast),
#    to the same digest as a bake from nothing;
#  - a render of order 5 from that order-7 bake equals, byte for byte, one from an order-5
#    bake;
#  - a PNG's automatic exposure is the EV its write line names;
#  - export-matrices writes the transfer matrices of a vertex range as .npy.
# Usage: test_determinism.sh BUILD_DIR (PRT_DATA_DIR in the environment).
set -u
BIN=${1:?usage: test_determinism.sh BUILD_DIR}
DATA=${PRT_DATA_DIR:?PRT_DATA_DIR is not set}
C="$BIN/prt-coordinator"
BUNNY="$DATA/bunny00.off"
T=$(mktemp -d "${TMPDIR:-/tmp}/test_determinism.XXXXXX")
export TMPDIR="$T"
PASS=0
FAIL=0
trap 'rm -rf "$T"' EXIT

ok() { PASS=$((PASS + 1)); echo "ok: $1"; }
bad() { FAIL=$((FAIL + 1)); echo "FAILED: $1"; }
check() { if [ "$2" = "$3" ]; then ok "$1"; else bad "$1 (got '$2', expected '$3')"; fi; }
field() { sed -n "s/^bake: .*\b$2=\([^ ]*\).*/\1/p" "$1" | tail -1; }
digest() { "$C" cache digest --cache "$1" --mesh "$BUNNY" "${@:2}" 2>&1; }

# bake NAME [env VAR=VALUE ...] -- [flags]: a bunny bake into its own cache; prints its digest.
bake() {
    local name=$1
    shift
    local envs=()
    while [ "$1" != "--" ]; do envs+=("$1"); shift; done
    shift
    env "${envs[@]}" timeout 600 "$C" bake --mesh "$BUNNY" --cache "$T/$name.db" --quiet "$@" \
        >"$T/$name.out" 2>"$T/$name.err"
    check "bake $name: exit code" "$?" 0
}

bake ref -- --workers 2
REF=$(digest "$T/ref.db")
echo "$REF"
check "the digest names both artifacts" \
    "$(echo "$REF" | grep -cE '^(occlusion|transfer) +[0-9a-f]{64} [0-9a-f]{64}$')" 2

for w in 1 3; do
    bake "w$w" -- --workers "$w"
    check "--workers $w: same digest" "$(digest "$T/w$w.db")" "$REF"
done
for k in 64 97 1000; do
    bake "k$k" -- --workers 2 --job-vertices "$k"
    check "--job-vertices $k: same digest" "$(digest "$T/k$k.db")" "$REF"
    check "--job-vertices $k: jobs" "$(field "$T/k$k.out" jobs)" $(((37706 + k - 1) / k))
done
bake t2 -- --workers 1 --worker-threads 2
check "--worker-threads 2: same digest" "$(digest "$T/t2.db")" "$REF"
for s in scalar sse2 avx2; do
    if [ "$s" = avx2 ] && ! grep -qw avx2 /proc/cpuinfo; then
        echo "skip: PRT_SIMD=avx2 (this processor has no AVX2)"
        continue
    fi
    bake "simd-$s" PRT_SIMD="$s" -- --workers 2
    check "PRT_SIMD=$s: same digest" "$(digest "$T/simd-$s.db")" "$REF"
done
for core in Prescott SandyBridge Haswell Zen; do
    bake "blas-$core" OPENBLAS_CORETYPE="$core" -- --workers 2
    check "OPENBLAS_CORETYPE=$core: same digest" "$(digest "$T/blas-$core.db")" "$REF"
done

# --- orders: one bake serves every lower order; a higher one needs only coefficients -----
timeout 600 "$C" bake --mesh "$BUNNY" --cache "$T/ref.db" --order 5 --workers 2 --quiet \
    >"$T/o5.out" 2>"$T/o5.err"
check "order 5 after order 7: exit code" "$?" 0
check "order 5 after order 7: every job reused" "$(field "$T/o5.out" reused_jobs)" \
    "$(field "$T/o5.out" jobs)"
check "order 5 after order 7: no ray cast" "$(field "$T/o5.out" rays)" 0

bake low -- --workers 2 --order 3
timeout 600 "$C" bake --mesh "$BUNNY" --cache "$T/low.db" --order 7 --workers 2 --quiet \
    >"$T/up.out" 2>"$T/up.err"
check "order 7 after order 3: exit code" "$?" 0
check "order 7 after order 3: no ray cast (coefficients from the cached bits)" \
    "$(field "$T/up.out" rays)" 0
check "order 7 after order 3: nothing reused" "$(field "$T/up.out" reused_jobs)" 0
check "order 7 from cached bits: same digest as from nothing" "$(digest "$T/low.db")" "$REF"

# --- a render of order 5 from the order-7 bake is the render of an order-5 bake, to the bit --
MAP="$DATA/courtyard.exr"
render() { # cache, out: a small order-5 render of the bunny
    timeout 600 "$C" render --mesh "$BUNNY" --cache "$1" --order 5 --workers 2 --quiet \
        --env "$MAP" --env-rotate 0,0,-90 --width 96 --height 96 --out "$2" >"$2.out" 2>"$2.err"
}
render "$T/ref.db" "$T/r75.exr"
check "order-5 render from the order-7 bake: exit code" "$?" 0
check "order-5 render from the order-7 bake: the bake reused" \
    "$(sed -n 's/^render: .*stages_reused=\([^ ]*\).*/\1/p' "$T/r75.exr.out")" bake
render "$T/fresh5.db" "$T/r5.exr"
check "order-5 render from its own bake: exit code" "$?" 0
check "order-5 render: the same EXR bytes from either bake" \
    "$(cmp "$T/r75.exr" "$T/r5.exr" >/dev/null 2>&1 && echo same || echo differ)" same

# --- the PNG's automatic exposure is the one it names: --exposure at that EV gives its bits ---
png() { # out.png, extra flags: the order-5 render above, with a PNG
    timeout 600 "$C" render --mesh "$BUNNY" --cache "$T/ref.db" --order 5 --workers 2 --quiet \
        --env "$MAP" --env-rotate 0,0,-90 --width 96 --height 96 --out "$1.exr" --png "$1" \
        "${@:2}" >"$1.out" 2>"$1.err"
}
png "$T/auto.png"
check "render, automatic exposure: exit code" "$?" 0
EV=$(sed -n 's/^render: stage write .* at exposure \([-+0-9.]*\) EV (auto))$/\1/p' "$T/auto.png.out")
check "render, automatic exposure: named on the write line" "$([ -n "$EV" ] && echo named)" named
png "$T/given.png" --exposure "$EV"
check "render --exposure EV: the line says EV without (auto)" \
    "$(grep -c "at exposure $EV EV)\$" "$T/given.png.out")" 1
check "render --exposure at the automatic EV: the same PNG bytes" \
    "$(cmp "$T/auto.png" "$T/given.png" >/dev/null 2>&1 && echo same || echo differ)" same
png "$T/zero.png" --exposure 0
check "render --exposure 0: another PNG (courtyard's EV is not 0)" \
    "$(cmp "$T/auto.png" "$T/zero.png" >/dev/null 2>&1 && echo same || echo differ)" differ

# --- export-matrices ------------------------------------------------------------------------
"$C" export-matrices --mesh "$BUNNY" --cache "$T/ref.db" --order 2 --vertices 100-163 \
    --out "$T/m.npy" >"$T/m.out" 2>"$T/m.err"
check "export-matrices: exit code" "$?" 0
check "export-matrices: summary" "$(tail -1 "$T/m.out")" \
    "export-matrices: vertices=100-163 degree=2 values_per_vertex=45 bytes=11520 out=$T/m.npy"
check "export-matrices: the .npy header" "$(head -c 80 "$T/m.npy" | tail -c +11 | tr -d '\n' | sed 's/ *$//')" \
    "{'descr': '<f4', 'fortran_order': False, 'shape': (64, 45), }"
check "export-matrices: file size" "$(stat -c %s "$T/m.npy")" $((128 + 11520))
"$C" export-matrices --mesh "$BUNNY" --cache "$T/none.db" --out "$T/x.npy" >/dev/null 2>"$T/x.err"
check "export-matrices without a cache: exit code" "$?" 1
check "export-matrices without a cache: no file left" "$([ -e "$T/x.npy" ] && echo left || echo none)" none
"$C" export-matrices --mesh "$BUNNY" --cache "$T/ref.db" --vertices 5-99999999 --out "$T/x.npy" \
    >/dev/null 2>"$T/x.err"
check "export-matrices, range beyond the mesh: exit code" "$?" 2

echo "$PASS passed, $FAIL failed"
[ "$FAIL" -eq 0 ]
