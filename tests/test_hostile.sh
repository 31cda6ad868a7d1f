#!/usr/bin/env bash
# test_hostile.sh: hostile peers on a coordinator's loopback --bind (tests/hostile_peer.py,
# pyzmq) while two honest prt-workers bake the dragon (79 jobs, 2 s lease):
#  - errors: READY with credit 1, then ERRORs for every job it does not hold;
#  - held: 5 connections one after another, each answering every JOB it holds with an ERROR;
#  - hoard: READY with credit 65536 and heartbeats, never answering;
#  - flood: 8 connections sending 1,200 READYs each, never reading;
#  - many: 300 connections from 127.0.0.1, a READY each (the local pool bakes): 256 register.
# Each bake exits 0 with the `cache digest` of a clean one; in the first three the
# coordinator's peak RSS (wait4) stays within the clean bake's + PEAK_MARGIN_MB
# (docs/operations.md, "Limits"), the attacker is cut off (logged once) and the honest
# workers did its jobs.
# Skipped (77) when pyzmq cannot be imported. Usage: test_hostile.sh BUILD_DIR.
set -u
BIN=$(cd "${1:?usage: test_hostile.sh BUILD_DIR}" && pwd)
SRC=$(cd "$(dirname "$0")/.." && pwd)
DATA=${PRT_DATA_DIR:-$SRC/data}
C="$BIN/prt-coordinator"
W="$BIN/prt-worker"
PEER="$SRC/tests/hostile_peer.py"
DRAGON="$DATA/ChineseDragon-10kv.off"
PEAK_MARGIN_MB=64
[ -f "$DRAGON" ] || { echo "skipped: $DRAGON missing (deploy/fetch-data.sh)"; exit 77; }
PY=""
for p in python3 /usr/bin/python3; do
    if "$p" -c 'import zmq' 2>/dev/null; then PY=$p; break; fi
done
[ -n "$PY" ] || { echo "skipped: pyzmq (python3-zmq) cannot be imported"; exit 77; }
. "$(dirname "$0")/shell_lib.sh" test_hostile
# ASan keeps freed memory in quarantine (256 MB by default): keep it small, so that the peak
# RSS measures what the coordinator holds.
export ASAN_OPTIONS="${ASAN_OPTIONS:+$ASAN_OPTIONS:}quarantine_size_mb=16"

digest() { "$C" cache digest --cache "$1" --mesh "$DRAGON" --directions 256 2>&1; }
# Waits (up to 120 s) until file $1 holds a line $2, or process $3 ends.
wait_line() {
    for _ in $(seq 1 1200); do
        grep -qx "$2" "$1" 2>/dev/null && return 0
        kill -0 "$3" 2>/dev/null || return 1
        sleep 0.1
    done
    return 1
}
stop_all() {
    for p in "${PIDS[@]}"; do kill -9 "$p" 2>/dev/null; done
    for p in "${PIDS[@]}"; do wait "$p" 2>/dev/null; done
    PIDS=()
}

SET=(--mesh "$DRAGON" --directions 256 --job-vertices 128 --lease-seconds 2 --workers 0)

# bake NAME ATTACK...: a bake on a loopback --bind; ATTACK (a hostile_peer.py mode and its
# arguments, the endpoint and OUT added) starts first, the two honest workers once it says
# "registered". Sets RC and PEAK_KB; the coordinator's stderr is $T/NAME.err.
bake() {
    local name=$1 mode=${2:-} port ep apid=""
    shift
    [ $# -gt 0 ] && shift
    port=$(free_port)
    ep="tcp://127.0.0.1:$port"
    : >"$T/$name.peer"
    timeout 300 "$PY" "$PEER" rss "$T/$name.rss" "$C" bake "${SET[@]}" --cache "$T/$name.db" \
        --bind "$ep" --quiet >"$T/$name.out" 2>"$T/$name.err" &
    local cp=$!
    PIDS+=("$cp")
    if [ -n "$mode" ]; then
        "$PY" "$PEER" "$mode" "$ep" "$@" "$T/$name.peer" 2>"$T/$name.peer.err" &
        apid=$!
        PIDS+=("$apid")
        wait_line "$T/$name.peer" registered "$cp" || bad "$name: the attacker never got an answer"
    fi
    for k in 1 2; do
        "$W" --connect "$ep" --threads 1 >/dev/null 2>&1 &
        PIDS+=("$!")
    done
    wait "$cp"
    RC=$?
    PEAK_KB=$(cat "$T/$name.rss" 2>/dev/null || echo 0)
    # errors and hoard leave after 3 s of silence, writing their figures; flood never does.
    [ -n "$apid" ] && [ "$mode" != flood ] && wait "$apid"
    stop_all
    echo "$name: rc=$RC peak_rss_kb=$PEAK_KB $(tr '\n' ' ' <"$T/$name.peer")"
}
peer_field() { sed -n "s/^$2=//p" "$T/$1.peer" | tail -1; }
within_bound() { [ "$1" -gt 0 ] && [ "$1" -le $((CLEAN_KB + PEAK_MARGIN_MB * 1024)) ] && echo yes; }

# --- a clean bake: the digest and the peak RSS of reference ------------------------------------
bake clean
check "clean bake: exit code" "$RC" 0
CLEAN_KB=$PEAK_KB
DCLEAN=$(digest "$T/clean.db")
echo "$DCLEAN"
check "clean bake: digest of two complete artifacts" \
    "$(echo "$DCLEAN" | grep -cE '^(occlusion|transfer) +[0-9a-f]{64} [0-9a-f]{64}$')" 2
check "clean bake: jobs" "$(field "$T/clean.out" jobs)" 79

# --- (1) ERRORs for jobs the peer does not hold ---------------------------------------------
bake errors errors 79
check "errors: the bake completes" "$RC" 0
check "errors: digest of the clean bake" "$(digest "$T/errors.db")" "$DCLEAN"
check "errors: peak RSS within the clean bake's + $PEAK_MARGIN_MB MB" "$(within_bound "$PEAK_KB")" yes
check "errors: the ERRORs were sent" "$(peer_field errors errors_sent)" 390
check "errors: no job failed" "$(grep -c 'failed on peer\|failed on worker [0-9]*@hostile' "$T/errors.err")" 0
check "errors: the peer was cut off, once" "$(grep -c 'worker [0-9]*@hostile cut off: 64 bad messages' "$T/errors.err")" 1
check "errors: its one job went to the honest workers" "$(peer_field errors jobs_received)" 1

# --- (1b) ERRORs for the jobs the peer holds, from one new connection after another -------
bake held held 5
check "held: the bake completes" "$RC" 0
check "held: digest of the clean bake" "$(digest "$T/held.db")" "$DCLEAN"
check "held: no failure counted against a job" "$(grep -c 'failed [0-9]* times' "$T/held.err")" 0
check "held: its ERRORs were for jobs it held" \
    "$([ "$(grep -c 'failed on worker [0-9]*@hostile: cannot compute this job' "$T/held.err")" -ge 3 ] && echo yes)" yes
check "held: a connection cut off at its third" \
    "$([ "$(grep -c 'worker [0-9]*@hostile cut off: 3 failed jobs and no result' "$T/held.err")" -ge 1 ] && echo yes)" yes

# --- (2) a hoarder: READY with credit 65536, heartbeats, no answer ----------------------------
bake hoard hoard
check "hoard: the bake completes" "$RC" 0
check "hoard: digest of the clean bake" "$(digest "$T/hoard.db")" "$DCLEAN"
check "hoard: peak RSS within the clean bake's + $PEAK_MARGIN_MB MB" "$(within_bound "$PEAK_KB")" yes
check "hoard: it was given its first window only (4 of 79 jobs)" "$(peer_field hoard jobs_received)" 4
check "hoard: 3 of its leases expired (the fourth went back at the cut-off)" \
    "$(grep -c 'lease of 2 s expired on worker [0-9]*@hostile' "$T/hoard.err")" 3
check "hoard: cut off at its third expiry, once" \
    "$(grep -c 'worker [0-9]*@hostile cut off: 3 leases expired with no answer' "$T/hoard.err")" 1

# --- (3) 8 connections, 1,200 READYs each, never reading -----------------------------------
bake flood flood 8 1200
check "flood: the bake completes" "$RC" 0
check "flood: digest of the clean bake" "$(digest "$T/flood.db")" "$DCLEAN"
check "flood: peak RSS within the clean bake's + $PEAK_MARGIN_MB MB" "$(within_bound "$PEAK_KB")" yes
check "flood: each connection cut off, once" \
    "$(grep -c 'worker [0-9]*@hostile cut off: 64 bad messages' "$T/flood.err")" 8
check "flood: no second SCENE (repeated READYs dropped)" \
    "$([ "$(grep -c 'READY again on a registered connection' "$T/flood.err")" -ge 1 ] && echo yes)" yes

# --- (4) 300 connections from one address: 256 registered, the rest refused -----------------
# The honest workers are the local pool here (their address is "local", not 127.0.0.1).
PORT=$(free_port)
: >"$T/many.peer"
timeout 300 "$C" bake --mesh "$DRAGON" --directions 256 --job-vertices 128 --lease-seconds 2 \
    --workers 2 --cache "$T/many.db" --bind "tcp://127.0.0.1:$PORT" --quiet \
    >"$T/many.out" 2>"$T/many.err" &
CP=$!
PIDS+=("$CP")
"$PY" "$PEER" many "tcp://127.0.0.1:$PORT" 300 "$T/many.peer" 2>"$T/many.peer.err" &
AP=$!
PIDS+=("$AP")
wait "$CP"
check "300 connections: the bake completes" "$?" 0
wait "$AP"
check "300 connections: 256 registered (answered), the most from one address" \
    "$(peer_field many answered)" 256
check "300 connections: refusals logged" \
    "$([ "$(grep -c 'READY refused: 256 workers registered from 127.0.0.1' "$T/many.err")" -ge 1 ] && echo yes)" yes
check "300 connections: digest of the clean bake" "$(digest "$T/many.db")" "$DCLEAN"
stop_all

echo "peak_rss_kb clean=$CLEAN_KB errors=$(cat "$T/errors.rss" 2>/dev/null) hoard=$(cat "$T/hoard.rss" 2>/dev/null) flood=$(cat "$T/flood.rss" 2>/dev/null)"
echo "test_hostile: $PASS passed, $FAIL failed"
[ "$FAIL" -eq 0 ]
