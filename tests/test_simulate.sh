#!/usr/bin/env bash
# test_simulate.sh: prt-worker --simulate (the testing aid of bench/bench_capacity.sh).
#  - a coordinator with --workers 0 bound on ipc and 2 simulated workers bakes the dragon
#    (10,000 vertices, 64 directions, order 3, 500 vertices a job) with --verify-fraction 1:
#    it completes (exit 0), the last line counts all 20 jobs done, no ray cast (rays=0), every
#    job verified (two workers' simulated answers are the same), no mismatch, no quarantine;
#  - `status` during the same bake with each job slowed by 100 ms (PRT_WORKER_JOB_DELAY_MS)
#    shows jobs done and both workers;
#  - each worker says on stderr that its results are not computed;
#  - the simulated cache's digest differs from a real bake's (zeros, not the occlusion);
#  - `prt-worker --simulate` needs --connect like any worker (exit 2).
# Usage: test_simulate.sh BUILD_DIR (PRT_DATA_DIR in the environment).
set -u
BIN=${1:?usage: test_simulate.sh BUILD_DIR}
DATA=${PRT_DATA_DIR:?PRT_DATA_DIR is not set}
C="$BIN/prt-coordinator"
W="$BIN/prt-worker"
DRAGON="$DATA/ChineseDragon-10kv.off"
[ -f "$DRAGON" ] || { echo "skip: $DRAGON missing"; exit 77; }
. "$(dirname "$0")/shell_lib.sh" test_simulate
SET=(--mesh "$DRAGON" --directions 64 --degree 3)

digest() { "$C" cache digest --cache "$1" "${SET[@]}" 2>&1; }

# One bake $1 of 500-vertex jobs through 2 simulated workers on ipc; with a delay $2 (ms a
# job), the status is read into $1.status.txt until it shows jobs done. The workers are
# ended after.
sim_bake() {
    local name=$1 ipc="ipc://$T/$1.ipc" wp=()
    for k in 1 2; do
        PRT_WORKER_JOB_DELAY_MS=${2:-0} "$W" --connect "$ipc" --threads 1 --simulate \
            2>"$T/$name.w$k.err" &
        wp+=($!)
    done
    PIDS+=("${wp[@]}")
    timeout 120 "$C" bake "${SET[@]}" --cache "$T/$name.db" --workers 0 --bind "$ipc" \
        --job-vertices 500 --verify-fraction 1 --quiet --status "ipc://$T/$name.status" \
        >"$T/$name.out" 2>"$T/$name.err" &
    local cp=$!
    PIDS+=("$cp")
    : >"$T/$name.status.txt"
    while [ -n "${2:-}" ] && kill -0 "$cp" 2>/dev/null &&
          ! grep -qE '^jobs: [1-9][0-9]*/20 done' "$T/$name.status.txt"; do
        "$C" status --connect "ipc://$T/$name.status" >"$T/$name.status.txt" 2>/dev/null
        sleep 0.1
    done
    wait "$cp"
    echo $? >"$T/$name.rc"
    for p in "${wp[@]}"; do kill "$p" 2>/dev/null; done
    wait "${wp[@]}" 2>/dev/null
}

sim_bake s
check "simulated bake: exit code" "$(cat "$T/s.rc")" 0
check "simulated bake: all jobs done" "$(field "$T/s.out" jobs)/$(field "$T/s.out" vertices)" 20/10000
check "simulated bake: no ray cast" "$(field "$T/s.out" rays)" 0
check "simulated bake: every job verified" \
    "$([ "$(field "$T/s.out" verified_jobs)" -ge 20 ] && echo yes)" yes
check "simulated bake: no mismatch, no quarantine" \
    "$(field "$T/s.out" mismatches)/$(field "$T/s.out" quarantined)" 0/0
check "simulated bake: no malformed result" "$(grep -c 'malformed' "$T/s.err")" 0
check "each worker says its results are not computed" \
    "$(cat "$T"/s.w*.err | grep -c -- '--simulate (testing aid): results are zeros, not computed')" 2

sim_bake st 100
check "slowed jobs: exit code" "$(cat "$T/st.rc")" 0
check "slowed jobs: all done" "$(field "$T/st.out" jobs)" 20
check "status shows jobs done" "$(grep -cE '^jobs: [1-9][0-9]*/20 done' "$T/st.status.txt")" 1
check "status shows both workers" "$(grep -c '^  worker .* state=' "$T/st.status.txt")" 2

timeout 120 "$C" bake "${SET[@]}" --cache "$T/real.db" --workers 2 --job-vertices 500 --quiet \
    >"$T/real.out" 2>"$T/real.err"
check "real bake: exit code" "$?" 0
REAL=$(digest "$T/real.db")
SIM=$(digest "$T/s.db")
check "both caches have a digest of two artifacts" \
    "$(printf '%s\n%s\n' "$REAL" "$SIM" | grep -cE '^(occlusion|transfer) +[0-9a-f]{64} [0-9a-f]{64}')" 4
check "the simulated digest differs from the real one" "$([ "$REAL" != "$SIM" ] && echo yes)" yes

"$W" --simulate >/dev/null 2>"$T/noconnect.err"
check "--simulate without --connect: exit code" "$?" 2
check "--simulate without --connect: the message" \
    "$(grep -c -- '--connect ENDPOINT is required' "$T/noconnect.err")" 1

echo "passed $PASS, failed $FAIL"
[ "$FAIL" -eq 0 ]
