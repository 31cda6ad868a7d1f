#!/usr/bin/env bash
# bench_verify.sh: how often --verify-fraction catches a lying worker (prints figures; never
# passes or fails). BAKES bakes of the dragon (default settings, 64-vertex jobs: 157 jobs),
# each into a new cache through a coordinator with --workers 0 bound on ipc and three
# external workers of 1 thread, one of them with PRT_WORKER_LIE_EVERY=10 (a flipped bit in
# every 10th result it sends). Measured: the share of bakes in which the liar was
# quarantined. Computed (docs/operations.md, "Verified results"): 1 - (1 - q)^k with
# q = 2F / (1 + F) and k = floor(n / 10) for the liar's expected results n = J (1 + F) / 3;
# also with n the mean of what the liar sent in the bakes where it was not caught (its
# whole share).
# Usage: bench/bench_verify.sh [BUILD_DIR (default build-rel)] [DATA_DIR (default data)]
#        [BAKES (default 20)] [FRACTION (default 0.1)]
set -eu
HERE=$(cd "$(dirname "$0")/.." && pwd)
BIN=${1:-$HERE/build-rel}
DATA=${2:-${PRT_DATA_DIR:-$HERE/data}}
BAKES=${3:-20}
F=${4:-0.1}
EVERY=10
C="$BIN/prt-coordinator"
W="$BIN/prt-worker"
DRAGON="$DATA/ChineseDragon-10kv.off"
T=$(mktemp -d "${TMPDIR:-/tmp}/bench_verify.XXXXXX")
PIDS=()
trap 'for p in "${PIDS[@]}"; do kill -9 "$p" 2>/dev/null; done; rm -rf "$T"' EXIT
export TMPDIR="$T"
field() { sed -n "s/^bake: .*\b$2=\([^ ]*\).*/\1/p" "$1" | tail -1; }

caught=0 jobs=0 lies_total=0 uncaught_results=0 uncaught=0 mismatches=0 seconds=0
for b in $(seq 1 "$BAKES"); do
    ep="ipc://$T/farm$b.ipc"
    PRT_WORKER_LIE_EVERY=$EVERY "$W" --connect "$ep" --threads 1 2>"$T/liar$b.err" &
    wp=($!)
    "$W" --connect "$ep" --threads 1 2>/dev/null &
    wp+=($!)
    "$W" --connect "$ep" --threads 1 2>/dev/null &
    wp+=($!)
    PIDS+=("${wp[@]}")
    "$C" bake --mesh "$DRAGON" --cache "$T/b$b.db" --workers 0 --bind "$ep" --job-vertices 64 \
        --verify-fraction "$F" --quiet >"$T/b$b.out" 2>"$T/b$b.err"
    kill -TERM "${wp[@]}" 2>/dev/null || true
    wait "${wp[@]}" 2>/dev/null || true
    q=$(field "$T/b$b.out" quarantined)
    sent=$(sed -n 's/.*testing aid): \([0-9]*\) results sent$/\1/p' "$T/liar$b.err" | tail -1)
    lies=$(grep -c 'corrupted result' "$T/liar$b.err" || true)
    echo "bake=$b quarantined=$q liar_results=${sent:-0} liar_corrupted=$lies mismatches=$(field "$T/b$b.out" mismatches) verified_jobs=$(field "$T/b$b.out" verified_jobs) seconds=$(field "$T/b$b.out" seconds)"
    caught=$((caught + q))
    jobs=$(field "$T/b$b.out" jobs)
    lies_total=$((lies_total + lies))
    mismatches=$((mismatches + $(field "$T/b$b.out" mismatches)))
    seconds=$(python3 -c "print($seconds + $(field "$T/b$b.out" seconds))")
    if [ "$q" = 0 ]; then
        uncaught=$((uncaught + 1))
        uncaught_results=$((uncaught_results + ${sent:-0}))
    fi
    rm -f "$T/b$b.db"*
done
python3 - "$BAKES" "$F" "$EVERY" "$jobs" "$caught" "$uncaught" "$uncaught_results" \
    "$lies_total" "$mismatches" "$seconds" <<'PY'
import math, sys
bakes, F, N, J, caught, uncaught, uncaught_results, lies, mism, secs = sys.argv[1:]
bakes, F, N, J, caught, uncaught = int(bakes), float(F), int(N), int(J), int(caught), int(uncaught)
q = 2 * F / (1 + F)
n_expected = J * (1 + F) / 3
rate = lambda n: 1 - (1 - q) ** math.floor(n / N)
print("bakes=%d" % bakes)
print("verify_fraction=%g" % F)
print("jobs_per_bake=%d" % J)
print("lie_every=%d" % N)
print("q_share_of_results_on_checked_jobs=%.4f" % q)
print("liar_results_expected=%.1f" % n_expected)
print("catch_rate_measured=%.3f" % (caught / bakes))
print("catch_rate_computed=%.3f" % rate(n_expected))
if uncaught:
    n_seen = int(uncaught_results) / uncaught
    print("liar_results_mean_uncaught=%.1f" % n_seen)
    print("catch_rate_computed_from_uncaught_share=%.3f" % rate(n_seen))
print("catch_rate_stderr=%.3f" % math.sqrt(max(caught / bakes * (1 - caught / bakes), 1e-12) / bakes))
print("liar_corrupted_results_total=%s" % lies)
print("mismatches_total=%s" % mism)
print("seconds_per_bake=%.2f" % (float(secs) / bakes))
PY
