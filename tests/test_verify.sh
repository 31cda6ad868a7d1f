#!/usr/bin/env bash
# test_verify.sh: verified results (bake --verify-fraction) against a worker that lies.
#  - a clean bake of the dragon (64 directions, 64-vertex jobs) gives the reference digest
#    (the same for any job size: the runs below use 128 and 100);
#  - three runs of a coordinator with --workers 0 bound on ipc and tcp loopback and three
#    external workers, one of them with PRT_WORKER_LIE_EVERY=10 (a flipped bit in every
#    10th result it sends), with --verify-fraction 1: in every run the liar is quarantined
#    (quarantined=1, the log line, status says so while it runs) and the digest equals the
#    clean one;
#  - the same with --verify-fraction 0: the corruption reaches the cache (the digest differs:
#    the test can fail);
#  - --workers 1 with --verify-fraction 1: no second worker, the bake does not wait for one:
#    it completes, every job counted unverified, the digest is the clean one;
#  - --verify-fraction outside 0..1 or not a number: exit 2 with a message.
# Usage: test_verify.sh BUILD_DIR (PRT_DATA_DIR in the environment).
set -u
BIN=${1:?usage: test_verify.sh BUILD_DIR}
DATA=${PRT_DATA_DIR:?PRT_DATA_DIR is not set}
C="$BIN/prt-coordinator"
W="$BIN/prt-worker"
DRAGON="$DATA/ChineseDragon-10kv.off"
[ -f "$DRAGON" ] || { echo "skip: $DRAGON missing"; exit 77; }
. "$(dirname "$0")/shell_lib.sh" test_verify
SET=(--mesh "$DRAGON" --directions 64 --degree 3)

digest() { "$C" cache digest --cache "$1" "${SET[@]}" 2>&1; }

timeout 300 "$C" bake "${SET[@]}" --cache "$T/clean.db" --workers 2 --job-vertices 64 \
    --verify-fraction 0 --quiet >"$T/clean.out" 2>"$T/clean.err"
check "clean bake: exit code" "$?" 0
CLEAN=$(digest "$T/clean.db")
check "clean bake: a digest of two artifacts" "$(echo "$CLEAN" | grep -cE '^(occlusion|transfer) +[0-9a-f]{64} [0-9a-f]{64}$')" 2
check "clean bake: no check made" "$(field "$T/clean.out" verified_jobs)/$(field "$T/clean.out" quarantined)" 0/0

# One farm run: three workers started first (the liar on tcp, the others on ipc and tcp, each
# job of theirs slowed by $4 ms, default 10), then the coordinator with --verify-fraction $2
# and jobs of $3 vertices (default 128) into cache $1; the workers are killed after it.
farm_run() {
    local name=$1 fraction=$2 jv=${3:-128} delay=${4:-10} port ipc="ipc://$T/$1.ipc"
    port=$(free_port)
    local tcp="tcp://127.0.0.1:$port" wp=()
    PRT_WORKER_LIE_EVERY=10 "$W" --connect "$tcp" --threads 1 2>"$T/$name.liar.err" &
    wp+=($!)
    echo $! >"$T/$name.liar.pid"
    PRT_WORKER_JOB_DELAY_MS=$delay "$W" --connect "$ipc" --threads 1 2>"$T/$name.w1.err" &
    wp+=($!)
    PRT_WORKER_JOB_DELAY_MS=$delay "$W" --connect "$tcp" --threads 1 2>"$T/$name.w2.err" &
    wp+=($!)
    PIDS+=("${wp[@]}")
    timeout 300 "$C" bake "${SET[@]}" --cache "$T/$name.db" --workers 0 --bind "$ipc" \
        --bind "$tcp" --job-vertices "$jv" --verify-fraction "$fraction" --quiet \
        --status "ipc://$T/$name.status" >"$T/$name.out" 2>"$T/$name.err" &
    local cp=$!
    PIDS+=("$cp")
    : >"$T/$name.status.txt"
    while kill -0 "$cp" 2>/dev/null && ! [ -s "$T/$name.status.txt" ]; do
        "$C" status --connect "ipc://$T/$name.status" >>"$T/$name.status.txt" 2>/dev/null
        sleep 0.2
    done
    wait "$cp"
    echo $? >"$T/$name.rc"
    for p in "${wp[@]}"; do kill "$p" 2>/dev/null; done
    wait "${wp[@]}" 2>/dev/null
}

for run in 1 2 3; do
    farm_run "v$run" 1
    check "run $run, --verify-fraction 1: exit code" "$(cat "$T/v$run.rc")" 0
    check "run $run: the liar lied" "$([ "$(grep -c 'corrupted result' "$T/v$run.liar.err")" -ge 1 ] && echo yes)" yes
    check "run $run: quarantined=1" "$(field "$T/v$run.out" quarantined)" 1
    check "run $run: mismatches >= 1" "$([ "$(field "$T/v$run.out" mismatches)" -ge 1 ] && echo yes)" yes
    check "run $run: every job verified at least once" \
        "$([ "$(field "$T/v$run.out" verified_jobs)" -ge "$(field "$T/v$run.out" jobs)" ] && echo yes)" yes
    LIAR=$(grep -o 'worker [0-9]*@[^ ]* quarantined: its result of job [0-9]* differs from two other workers' "$T/v$run.err" | head -1)
    check "run $run: the log names the liar (its pid)" "$(echo "$LIAR" | grep -c "^worker $(cat "$T/v$run.liar.pid")@")" 1
    check "run $run: one worker quarantined in the log" "$(grep -c ' quarantined: its result of job ' "$T/v$run.err")" 1
    check "run $run: its results go to others" "$(grep -cE '[0-9]+ results of worker [0-9]+@.* go to other workers' "$T/v$run.err")" 1
    check "run $run: status reports the verification" \
        "$([ "$(grep -c '^verification: fraction 1, ' "$T/v$run.status.txt")" -ge 1 ] && echo yes)" yes
    check "run $run: digest equals the clean bake's" "$(digest "$T/v$run.db")" "$CLEAN"
done

# The honest workers slowed to 100 ms a job: the bake lasts at least 7 s after the catch (the
# liar answers at once and is caught at its 10th result; then some 148 computations at
# 100 ms on 2 workers), longer than the 3 s after which the silenced liar connects again:
# its READY is refused (its pid@host is quarantined), on both sides.
farm_run "vr" 1 128 100
check "slow honest workers: exit code" "$(cat "$T/vr.rc")" 0
check "slow honest workers: quarantined=1" "$(field "$T/vr.out" quarantined)" 1
check "the liar's new READY is refused and logged" \
    "$([ "$(grep -c "worker $(cat "$T/vr.liar.pid")@[^ ]*: READY refused: it is quarantined for wrong results" "$T/vr.err")" -ge 1 ] && echo yes)" yes
check "the liar is told why" \
    "$(grep -c 'refused by the coordinator: this worker is quarantined: its results were wrong' "$T/vr.liar.err")" 1
check "slow honest workers: digest equals the clean bake's" "$(digest "$T/vr.db")" "$CLEAN"

# Jobs of 100 vertices (chunks shared between jobs) and half the jobs checked: the liar's
# unchecked results before its catch were written; caught, they are replaced (chunks deleted
# and gathered again, with the neighbours' vertices): the digest is the clean one exactly
# when it was caught (which happens with odds 1 - (1/3)^k for k lies, docs/operations.md).
farm_run "vh" 0.5 100
check "--verify-fraction 0.5, 100-vertex jobs: exit code" "$(cat "$T/vh.rc")" 0
Q=$(field "$T/vh.out" quarantined)
DH=$(digest "$T/vh.db")
check "--verify-fraction 0.5: digest equals the clean one exactly when the liar was caught" \
    "$Q/$([ "$DH" = "$CLEAN" ] && echo 1 || echo 0)" "$Q/$Q"
echo "info: --verify-fraction 0.5 caught the liar: $Q; results recomputed: $(grep -oE '[0-9]+ results of worker' "$T/vh.err" | grep -oE '^[0-9]+')"

farm_run "v0" 0
check "--verify-fraction 0: exit code" "$(cat "$T/v0.rc")" 0
check "--verify-fraction 0: the liar lied" "$([ "$(grep -c 'corrupted result' "$T/v0.liar.err")" -ge 1 ] && echo yes)" yes
check "--verify-fraction 0: nothing checked, nobody quarantined" \
    "$(field "$T/v0.out" verified_jobs)/$(field "$T/v0.out" mismatches)/$(field "$T/v0.out" quarantined)" 0/0/0
D0=$(digest "$T/v0.db")
check "--verify-fraction 0: the corruption reached the cache (digest differs)" \
    "$([ "$D0" != "$CLEAN" ] && echo differs)" differs

timeout 300 "$C" bake "${SET[@]}" --cache "$T/one.db" --workers 1 --job-vertices 640 \
    --verify-fraction 1 >"$T/one.out" 2>"$T/one.err"
check "--workers 1, --verify-fraction 1: exit code (no wait for a second worker)" "$?" 0
check "--workers 1: every job counted unverified" \
    "$(grep -c "^prt-coordinator bake: $(field "$T/one.out" jobs) results drawn for a check stayed unverified" "$T/one.err")" 1
check "--workers 1: the log names an unverified job" "$([ "$(grep -c 'counted unverified' "$T/one.err")" -ge 1 ] && echo yes)" yes
check "--workers 1: nothing verified, all unverified" \
    "$(field "$T/one.out" verified_jobs)/$(field "$T/one.out" unverified_jobs)" "0/$(field "$T/one.out" jobs)"
check "--workers 1: digest equals the clean bake's" "$(digest "$T/one.db")" "$CLEAN"

for v in 1.5 -0.1 x nan; do
    "$C" bake "${SET[@]}" --cache "$T/bad.db" --verify-fraction "$v" >/dev/null 2>"$T/bad.err"
    check "--verify-fraction $v: exit 2" "$?" 2
    check "--verify-fraction $v: one message naming it" "$(grep -c '^prt-coordinator bake: --verify-fraction: ' "$T/bad.err")" 1
done

echo "passed=$PASS failed=$FAIL"
[ "$FAIL" -eq 0 ]
