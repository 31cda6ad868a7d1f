#!/usr/bin/env bash
# test_reference_noise.sh: `prt-coordinator reference --noise` end to end (real coordinator,
# real local workers, real EXRs): the printed noise equals the one computed from the two
# seeds' EXRs (compare's relative L2 of the diffuse and specular layers over the covered
# pixels, over sqrt(2)) and the study's for the same settings; 1 worker gives the bytes of 2;
# the second seed's render is the cache's; with --sampler random the noise falls as 1/sqrt(spp) (from spp 16 to 64 by 2
# within the bound below); the default sampler (Owen-scrambled Sobol) falls at least as fast,
# has less noise at the same spp and is cached apart from random.
# Usage: tests/test_reference_noise.sh BUILD_DIR
set -u
BIN=$(cd "$1" && pwd)
C="$BIN/prt-coordinator"
DATA=${PRT_DATA_DIR:-$(cd "$(dirname "$0")/.." && pwd)/data}
[ -f "$DATA/forest.exr" ] && [ -f "$DATA/bunny00.off" ] || { echo "skipped: no data in $DATA"; exit 77; }
T=$(mktemp -d "${TMPDIR:-/tmp}/test_reference_noise.XXXXXX")
trap 'rm -rf "$T"' EXIT
fails=0
check() { # name, got, want
    if [ "$2" = "$3" ]; then echo "ok   $1"; else echo "FAIL $1: got '$2', want '$3'"; fails=$((fails + 1)); fi
}
cd "$T" || exit 1
IMG=(--mesh "$DATA/bunny00.off" --env "$DATA/forest.exr" --env-rotate 0,0,-90 --width 64
     --height 64 --workers 2 --cache r.db --quiet)

check "--help names --noise" "$("$C" reference --help | grep -c -- '--noise')" 1
timeout 600 "$C" reference "${IMG[@]}" --spp 16 --seed 5 --noise --out a.exr >a.out 2>a.err
check "reference --noise exits 0" "$?" 0
cat a.out
check "the noise line" "$(grep -cE '^reference: noise diffuse=[0-9.]+ specular=[0-9.]+$' a.out)" 1
check "the last line is still the report" "$(tail -1 a.out | grep -c '^reference: width=64 height=64 spp=16 sampler=sobol ')" 1
timeout 600 "$C" reference "${IMG[@]}" --spp 16 --seed 6 --out b.exr >b.out 2>b.err
check "seed + 1 exits 0" "$?" 0
check "seed + 1 comes from the cache" "$(tail -1 b.out | grep -c 'stages_reused=trace,reference ')" 1
# The bits do not depend on the farm: 1 worker of 2 threads, a new cache, the same file.
ONE=("${IMG[@]/r.db/one.db}")
timeout 600 "$C" reference "${ONE[@]}" --workers 1 --worker-threads 2 --spp 16 --seed 5 \
    --out one.exr >one.out 2>one.err
check "1 worker of 2 threads exits 0" "$?" 0
check "1 worker of 2 threads: the same EXR bytes as 2 workers" "$(cmp -s one.exr a.exr && echo same)" same
for layer in diffuse specular; do
    printed=$(sed -n "s/^reference: noise .*$layer=\([0-9.]*\).*/\1/p" a.out)
    relerr=$("$C" compare b.exr a.exr --layer "$layer" | sed -n 's/^compare: relerr=\([^ ]*\) .*/\1/p')
    check "$layer noise = compare's relerr / sqrt(2) ($printed vs $relerr)" \
        "$(python3 -c "import math; print(int(abs($printed - $relerr / math.sqrt(2)) <= 1e-6))")" 1
done
# The study of the same settings reports the same noise (its references come from the cache).
timeout 600 "$C" study "${IMG[@]}" --spp 16 --seed 5 --degrees 1-1 --directions 64 >s.out 2>s.err
check "study exits 0" "$?" 0
check "the study's noise is reference --noise's" \
    "$(tail -1 s.out | sed 's/.*diffuse_noise=\([0-9.]*\) specular_noise=\([0-9.]*\).*/\1 \2/')" \
    "$(sed -n 's/^reference: noise diffuse=\([0-9.]*\) specular=\([0-9.]*\)$/\1 \2/p' a.out)"
noise_of() { sed -n 's/^reference: noise diffuse=\([0-9.]*\).*/\1/p' "$1"; }
timeout 600 "$C" reference "${IMG[@]}" --spp 64 --seed 5 --noise --out c.exr >c.out 2>c.err
check "spp 64 exits 0" "$?" 0
for spp in 16 64; do
    timeout 600 "$C" reference "${IMG[@]}" --spp $spp --seed 5 --noise --sampler random \
        --out r$spp.exr >r$spp.out 2>r$spp.err
    check "random spp $spp exits 0" "$?" 0
    check "random spp $spp is not the cached sobol" \
        "$(tail -1 r$spp.out | grep -c 'sampler=random stages_reused=trace ')" 1
done
n16=$(noise_of r16.out)
n64=$(noise_of r64.out)
s16=$(noise_of a.out)
s64=$(noise_of c.out)
# Independent samples: the expected squared noise falls as 1/spp, so the ratio is sqrt(4) = 2.
# The noise is itself an estimate over the N ~ 1000 covered pixels (the 50,032 rays at spp 16
# are at most 3 x 16 a pixel; a pixel's channels move together): its relative sd is
# sqrt((kurtosis - 1) / N) / 2, 4.7% for a kurtosis of 10 (3 for a normal), 6.7% for the ratio
# of two, so 2 / 1.2 .. 2 x 1.2 is 3 sd.
check "random: noise falls as 1/sqrt(spp): 16 -> 64 ($n16 -> $n64)" \
    "$(python3 -c "r = $n16 / $n64; print(int(2 / 1.2 < r < 2 * 1.2))")" 1
# Stratified points converge at least at the Monte Carlo rate (the same 3 sd bound, one-sided;
# measured 2.35) and with less noise at equal spp (measured 1.8 and 2.2 times less).
check "sobol: noise falls at least as 1/sqrt(spp): 16 -> 64 ($s16 -> $s64)" \
    "$(python3 -c "print(int($s16 / $s64 > 2 / 1.2))")" 1
check "sobol has less noise than random at spp 16 ($s16 < $n16) and 64 ($s64 < $n64)" \
    "$(python3 -c "print(int($s16 < $n16 / 1.2 and $s64 < $n64 / 1.2))")" 1
"$C" reference "${IMG[@]}" --sampler halton --out e.exr >/dev/null 2>bad2.err
check "an unknown sampler exits 2" "$?" 2
check "... and says what it takes" "$(grep -c -- '--sampler halton: sobol or random' bad2.err)" 1
# A black map (one negative value, the rest 0) renders, with the warning render prints.
python3 -c "import struct, sys; sys.stdout.buffer.write(b'PF\n4 2\n-1.0\n' + struct.pack('<24f', -2, *[0] * 23))" >black.pfm
timeout 600 "$C" reference --mesh "$DATA/bunny00.off" --env black.pfm --width 32 --height 32 \
    --workers 1 --cache k.db --quiet --spp 1 --out k.exr >k.out 2>k.err
check "a black map: reference exits 0" "$?" 0
check "a black map: the warning" "$(grep -c "^warning: black.pfm: every value is 0 (1 negative ones set to 0): the light is black$" k.err)" 1
"$C" reference "${IMG[@]}" --noise=1 --out d.exr >/dev/null 2>bad.err
check "--noise takes no value" "$?" 2
[ "$fails" -eq 0 ] && echo "test_reference_noise: all passed" || { echo "test_reference_noise: $fails failed"; exit 1; }
