#!/usr/bin/env bash
# test_coeffs_isa.sh: the coefficient table (weights times SH values) and the kernel's output
# on every SIMD path are the same bytes when built for baseline x86-64 (SSE2, no FMA) and for
# Haswell (AVX2 and FMA open to the compiler), on the bunny's real occlusion bits (every 16th
# vertex, 1000 Fibonacci directions). The Haswell half is skipped on a processor without
# AVX2 and FMA; the whole test on anything but x86-64.
# Usage: test_coeffs_isa.sh BUILD_DIR (PRT_DATA_DIR in the environment).
set -u
BIN=${1:?usage: test_coeffs_isa.sh BUILD_DIR}
DATA=${PRT_DATA_DIR:?PRT_DATA_DIR is not set}
BUNNY="$DATA/bunny00.off"
PASS=0
FAIL=0
ok() { PASS=$((PASS + 1)); echo "ok: $1"; }
bad() { FAIL=$((FAIL + 1)); echo "FAILED: $1"; }
check() { if [ "$2" = "$3" ]; then ok "$1"; else bad "$1 (got '$2', expected '$3')"; fi; }

if [ "$(uname -m)" != x86_64 ]; then
    echo "skipped: the ISA build test is for x86-64 only (this is $(uname -m))"
    exit 0
fi
if [ ! -r "$BUNNY" ]; then
    echo "skipped: $BUNNY is missing"
    exit 0
fi
T=$(mktemp -d "${TMPDIR:-/tmp}/test_coeffs_isa.XXXXXX")
trap 'rm -rf "$T"' EXIT

"$BIN/coeffs-gen" "$BUNNY" "$T/in.bin" >"$T/gen.log" 2>&1
check "coeffs-gen: exit code" "$?" 0
"$BIN/coeffs-dump-base" "$T/in.bin" "$T/base.bin" >"$T/base.log" 2>&1
check "coeffs-dump-base: exit code (every path the bytes of scalar)" "$?" 0
PATHS=2 # scalar and sse2, and avx2 when the processor has it
grep -qw avx2 /proc/cpuinfo && PATHS=3
check "coeffs-dump-base: 3 degrees times $PATHS paths written" \
    "$(grep -c '^coeffs-dump: degree' "$T/base.log")" "$((3 * PATHS))"

if grep -qw avx2 /proc/cpuinfo && grep -qw fma /proc/cpuinfo; then
    "$BIN/coeffs-dump-haswell" "$T/in.bin" "$T/haswell.bin" >"$T/haswell.log" 2>&1
    check "coeffs-dump-haswell: exit code" "$?" 0
    check "the two logs list the same degrees and paths" \
        "$(cmp -s "$T/base.log" "$T/haswell.log"; echo $?)" 0
    cmp "$T/base.bin" "$T/haswell.bin"
    check "baseline and Haswell builds: table and coefficients, byte for byte" "$?" 0
else
    echo "skipped: this processor lacks AVX2 or FMA, the Haswell build cannot run"
fi

echo "$PASS passed, $FAIL failed"
[ "$FAIL" -eq 0 ]
