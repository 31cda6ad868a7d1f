#!/usr/bin/env bash
# test_chaos.sh: a local bake under steady abuse of its workers.
#  - the dragon through 3 local workers (1 thread each), 128-vertex jobs, a 2 s lease;
#  - every 2 s a random worker is killed with SIGKILL (the coordinator starts another), and
#    all along another is SIGSTOPped for 2.3 s (longer than its lease) then SIGCONTed: its
#    jobs go back to the queue, and what two workers did is dropped the second time;
#    near the end (10 jobs or fewer queued) a busy worker is stopped, so that its jobs are
#    likely done twice (the figure is reported, not checked: it is a race);
#  - `status` during the chaos shows the workers' states (printed once);
#  - the bake completes with the digest of an undisturbed bake of the same settings.
# Prints figures as key=value lines: kills, stops, jobs done twice (the coordinator's stderr
# summary), the bake's seconds against the undisturbed one's.
# Usage: test_chaos.sh BUILD_DIR (PRT_DATA_DIR in the environment, else SOURCE/data).
set -u
BIN=$(cd "${1:?usage: test_chaos.sh BUILD_DIR}" && pwd)
SRC=$(cd "$(dirname "$0")/.." && pwd)
DATA=${PRT_DATA_DIR:-$SRC/data}
C="$BIN/prt-coordinator"
DRAGON="$DATA/ChineseDragon-10kv.off"
[ -f "$DRAGON" ] || { echo "skipped: $DRAGON missing (deploy/fetch-data.sh)"; exit 77; }
T=$(mktemp -d "${TMPDIR:-/tmp}/test_chaos.XXXXXX")
export TMPDIR="$T"   # the coordinators' private ipc folders go there too
PASS=0
FAIL=0
PIDS=()
STOPPED=""

cleanup() {
    [ -n "$STOPPED" ] && kill -CONT "$STOPPED" 2>/dev/null
    for p in "${PIDS[@]}"; do
        pkill -9 -P "$p" 2>/dev/null   # its workers (the coordinator's children), then it
        kill -9 "$p" 2>/dev/null
    done
    for p in "${PIDS[@]}"; do wait "$p" 2>/dev/null; done
    rm -rf "$T"
}
trap cleanup EXIT
trap 'exit 1' INT TERM

ok() { PASS=$((PASS + 1)); echo "ok: $1"; }
bad() { FAIL=$((FAIL + 1)); echo "FAILED: $1"; }
check() { if [ "$2" = "$3" ]; then ok "$1"; else bad "$1 (got '$2', expected '$3')"; fi; }
field() { sed -n "s/^bake: .*\b$2=\([^ ]*\).*/\1/p" "$1" | tail -1; }
digest() { "$C" cache digest --cache "$1" --mesh "$2" 2>&1; }
# The coordinator's live (not zombie, not already killed) prt-worker children.
workers_of() {
    for k in $(pgrep -P "$1" -f prt-worker); do
        case "$(ps -o stat= -p "$k" 2>/dev/null)" in ""|Z*) ;; *) echo "$k" ;; esac
    done
}
pick() { # pick LIST EXCEPT: sets V to a random word of LIST other than EXCEPT, or ""
    local -a c=()
    local p
    for p in $1; do [ "$p" != "$2" ] && c+=("$p"); done
    V=""
    [ "${#c[@]}" -gt 0 ] && V=${c[RANDOM % ${#c[@]}]}
}

# Jobs sleep 250 ms, so that the bakes last long enough to be hit; the lease is 2 s, well
# above a job's time (two jobs queue in a worker of 1 thread: credit 2).
export PRT_WORKER_JOB_DELAY_MS=250
BAKE=(bake --mesh "$DRAGON" --workers 3 --worker-threads 1 --job-vertices 128 --lease-seconds 2)
STOP_MS=2300   # longer than the lease, shorter than 3 heartbeats: usually not lost
MAX_KILLS=12   # the pool replaces a worker at most 3 * 4 + 4 = 16 times

# --- undisturbed --------------------------------------------------------------------------
timeout 120 "$C" "${BAKE[@]}" --cache "$T/ref.db" >"$T/ref.out" 2>"$T/ref.err"
check "undisturbed bake: exit code" "$?" 0
DREF=$(digest "$T/ref.db" "$DRAGON")
SREF=$(field "$T/ref.out" seconds)

# --- with chaos ---------------------------------------------------------------------------
RANDOM=20261212
"$C" "${BAKE[@]}" --cache "$T/chaos.db" --status "ipc://$T/status" >"$T/chaos.out" 2>"$T/chaos.err" &
CP=$!
PIDS+=("$CP")
ms() { local t=${EPOCHREALTIME/./}; echo $((t / 1000)); }
KILLS=0 STOPS=0 STOP_AT=0 SHOWN=0 TAIL=0 ALL_STATES=""
T0=$(ms)
NEXT_KILL=$((T0 + 2000)) NEXT_STOP=$((T0 + 500)) NEXT_STATUS=$T0
END=$((SECONDS + 100))
while kill -0 "$CP" 2>/dev/null && [ "$SECONDS" -lt "$END" ]; do
    sleep 0.1
    NOW=$(ms)
    # the stopped one: continue it after STOP_MS
    if [ -n "$STOPPED" ] && [ $((NOW - STOP_AT)) -ge "$STOP_MS" ]; then
        kill -CONT "$STOPPED" 2>/dev/null
        echo "$(((NOW - T0) / 100))" "cont $STOPPED" >>"$T/events"
        STOPPED="" NEXT_STOP=$((NOW + 300))
    fi
    if [ "$NOW" -ge "$NEXT_KILL" ] || { [ -z "$STOPPED" ] && [ "$NOW" -ge "$NEXT_STOP" ]; }; then
        WS=$(workers_of "$CP" | tr '\n' ' ')
    fi
    # every 2 s: kill one (not the stopped one)
    if [ "$NOW" -ge "$NEXT_KILL" ]; then
        NEXT_KILL=$((NEXT_KILL + 2000))
        V=""
        [ "$KILLS" -lt "$MAX_KILLS" ] && pick "$WS" "$STOPPED"
        if [ -n "$V" ] && kill -9 "$V" 2>/dev/null; then
            KILLS=$((KILLS + 1))
            echo "$(((NOW - T0) / 100))" "kill $V" >>"$T/events"
            WS=$(echo " $WS " | sed "s/ $V / /")
        fi
    fi
    # and keep another stopped
    if [ -z "$STOPPED" ] && [ "$NOW" -ge "$NEXT_STOP" ] && [ "$TAIL" -eq 0 ]; then
        pick "$WS" ""
        if [ -n "$V" ] && kill -STOP "$V" 2>/dev/null; then
            STOPPED=$V STOP_AT=$NOW STOPS=$((STOPS + 1))
            echo "$(((NOW - T0) / 100))" "stop $V" >>"$T/events"
        fi
    fi
    [ "$NOW" -lt "$NEXT_STATUS" ] && continue
    NEXT_STATUS=$((NOW + 500))
    S=$(timeout 3 "$C" status --connect "ipc://$T/status" 2>/dev/null)
    ALL_STATES="$ALL_STATES $(echo "$S" | sed -n 's/^  worker .* state=\([a-z]*\) .*/\1/p' | tr '\n' ' ')"
    # print it once, when it shows a lost worker next to live ones
    if [ "$SHOWN" -eq 0 ] && echo "$S" | grep -q 'state=lost' && echo "$S" | grep -qE 'state=(busy|idle)'; then
        echo "$S"
        SHOWN=1
    fi
    # Near the end (10 jobs or fewer queued) the expired jobs of a stopped worker are leased
    # again at once to the others, so both do them: stop a busy worker there, once; then no
    # more stops (a stopped worker would only hold up the end).
    Q=$(echo "$S" | sed -n 's/^jobs: .*, \([0-9]*\) queued)$/\1/p')
    if [ "$TAIL" -eq 0 ] && [ -n "$Q" ] && [ "$Q" -le 10 ]; then
        TAIL=1
        B=$(echo "$S" | sed -n 's/^  worker .* pid=\([0-9]*\) state=busy .*/\1/p' | grep -vx "${STOPPED:-none}" | head -1)
        if [ -n "$B" ] && kill -STOP "$B" 2>/dev/null; then
            if [ -n "$STOPPED" ]; then
                kill -CONT "$STOPPED" 2>/dev/null
                echo "$(((NOW - T0) / 100))" "cont $STOPPED" >>"$T/events"
            fi
            STOPPED=$B STOP_AT=$NOW STOPS=$((STOPS + 1))
            echo "$(((NOW - T0) / 100))" "stop $B (near the end)" >>"$T/events"
        fi
    fi
done
[ -n "$STOPPED" ] && kill -CONT "$STOPPED" 2>/dev/null
STOPPED=""
if kill -0 "$CP" 2>/dev/null; then
    bad "the bake under chaos did not end in 100 s"
    kill -9 "$CP"
fi
wait "$CP"
check "bake under chaos: exit code" "$?" 0
tail -1 "$T/chaos.out"
check "bake under chaos: digest unchanged" "$(digest "$T/chaos.db" "$DRAGON")" "$DREF"
check "chaos: workers were killed" "$([ "$KILLS" -ge 3 ] && echo yes)" yes
check "chaos: workers were stopped" "$([ "$STOPS" -ge 2 ] && echo yes)" yes
check "chaos: the kills were noticed" \
    "$([ "$(grep -c 'killed by signal 9; starting another' "$T/chaos.err")" -ge 3 ] && echo yes)" yes
check "chaos: leases expired on stopped workers" \
    "$([ "$(grep -c 'lease of 2 s expired' "$T/chaos.err")" -ge 1 ] && echo yes)" yes
check "status: showed a lost worker" "$SHOWN" 1
check "status: showed busy workers" "$(echo "$ALL_STATES" | grep -c busy)" 1
DUP=$(sed -n 's/.*: \([0-9]*\) results\{0,1\} came twice (jobs done twice), dropped$/\1/p' "$T/chaos.err" | tail -1)
LOST=$(grep -c 'lost: no message for' "$T/chaos.err")
LEASES=$(grep -c 'lease of 2 s expired' "$T/chaos.err")
tr '\n' ';' <"$T/events" | sed 's/^/events (tenths of a second): /; s/;$/\n/'
grep -vE 'lease of|starting another|lost: no message|came twice' "$T/chaos.err" | head -5 | sed 's/^/log: /'

echo "chaos_kills=$KILLS"
echo "chaos_stops=$STOPS"
echo "chaos_workers_lost_silent=$LOST"
echo "chaos_leases_expired=$LEASES"
echo "chaos_jobs_done_twice=${DUP:-0}"
echo "chaos_bake_seconds=$(field "$T/chaos.out" seconds)"
echo "undisturbed_bake_seconds=$SREF"
echo "undisturbed_jobs_done_twice=$(sed -n 's/.*: \([0-9]*\) results\{0,1\} came twice.*/\1/p' "$T/ref.err" | tail -1 | grep . || echo 0)"
echo "$PASS passed, $FAIL failed"
[ "$FAIL" -eq 0 ]
