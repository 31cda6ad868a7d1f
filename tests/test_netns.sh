#!/usr/bin/env bash
# test_netns.sh: a bake across three "hosts" (network namespaces joined by a bridge), with
# CURVE, and a network split in the middle.
#  - hosts: coordinator 10.77.0.1 (bridge), workers 10.77.0.2 (worker-a) and 10.77.0.3
#    (worker-b), each on a veth pair into the coordinator's namespace;
#  - the workers are started by deploy/systemd/prt-worker@.service AS WRITTEN: its ExecStart
#    line, with %i and ${VAR} substituted from deploy/systemd/prt-worker.env.example (values
#    set for the test) the way systemd does, in a clean environment;
#  - the dragon baked with --workers 0 --bind tcp://10.77.0.1:PORT, CURVE keys;
#  - mid-bake worker-a's link is cut for longer than the heartbeat timeout: `status` shows
#    it lost with its jobs taken back, worker-b does the rest, the digest equals a local
#    bake's; the link restored, worker-a (same pid, never restarted) registers again.
# Prints figures as key=value lines. Skips (77) unless root with `ip` and network
# namespaces, or without the data.
# Usage: test_netns.sh BUILD_DIR (PRT_DATA_DIR in the environment, else SOURCE/data).
set -u
BIN=$(cd "${1:?usage: test_netns.sh BUILD_DIR}" && pwd)
SRC=$(cd "$(dirname "$0")/.." && pwd)
DATA=${PRT_DATA_DIR:-$SRC/data}
C="$BIN/prt-coordinator"
UNIT="$SRC/deploy/systemd/prt-worker@.service"
ENVEX="$SRC/deploy/systemd/prt-worker.env.example"
DRAGON="$DATA/ChineseDragon-10kv.off"

[ "$(id -u)" -eq 0 ] || { echo "skipped: not root"; exit 77; }
command -v ip >/dev/null || { echo "skipped: no ip command"; exit 77; }
[ -f "$DRAGON" ] || { echo "skipped: $DRAGON missing (deploy/fetch-data.sh)"; exit 77; }

T=$(mktemp -d "${TMPDIR:-/tmp}/test_netns.XXXXXX")
export TMPDIR="$T"
TAG=$$
NSC="prtc$TAG" NSA="prta$TAG" NSB="prtb$TAG"
PASS=0
FAIL=0
PIDS=()

cleanup() {
    for p in "${PIDS[@]}"; do kill -CONT "$p" 2>/dev/null; kill -9 "$p" 2>/dev/null; done
    for p in "${PIDS[@]}"; do wait "$p" 2>/dev/null; done
    for n in "$NSC" "$NSA" "$NSB"; do ip netns del "$n" 2>/dev/null; done
    for l in "pc${TAG}a" "pc${TAG}b" "pw${TAG}a" "pw${TAG}b"; do ip link del "$l" 2>/dev/null; done
    rm -rf "$T"
}
trap cleanup EXIT
trap 'exit 1' INT TERM

ok() { PASS=$((PASS + 1)); echo "ok: $1"; }
bad() { FAIL=$((FAIL + 1)); echo "FAILED: $1"; }
check() { if [ "$2" = "$3" ]; then ok "$1"; else bad "$1 (got '$2', expected '$3')"; fi; }
digest() { "$C" cache digest --cache "$1" --mesh "$2" 2>&1; }
now() { date +%s.%N; }
since() { python3 -c 'import sys; print("%.2f" % (float(sys.argv[2]) - float(sys.argv[1])))' "$1" "$2"; }
chunks() {
    python3 -c 'import sqlite3,sys
try:
    c = sqlite3.connect("file:%s?mode=ro" % sys.argv[1], uri=True, timeout=5)
    print(c.execute("select count(*) from chunk").fetchone()[0])
except Exception:
    print(0)' "$1"
}
# Waits (up to 60 s) until the cache file holds at least $2 chunks, or process $3 ends.
wait_chunks() {
    for _ in $(seq 1 600); do
        [ "$(chunks "$1")" -ge "$2" ] && return 0
        kill -0 "$3" 2>/dev/null || return 1
        sleep 0.1
    done
    return 1
}
# Waits (up to $2 s) for process $1, a child of this shell, to end; returns its code.
wait_bounded() {
    local end=$((SECONDS + $2))
    while kill -0 "$1" 2>/dev/null && [ "$SECONDS" -lt "$end" ]; do sleep 0.2; done
    kill -0 "$1" 2>/dev/null && { kill -9 "$1"; echo "timed out after $2 s: pid $1" >&2; }
    wait "$1"
}
status() { ip netns exec "$NSC" "$C" status --connect "ipc://$T/status" 2>&1; }
# The status line of the live worker of pid $2 in status text $1 (empty if none).
live_line() { echo "$1" | grep -E "^  worker .* pid=$2 state=(busy|idle) .* alive$" | tail -1; }
wfield() { echo "$1" | sed -n "s/.* $2=\([^ ]*\).*/\1/p" | tail -1; }

# --- three hosts --------------------------------------------------------------------------
if ! ip netns add "$NSC" 2>"$T/netns.err"; then
    echo "skipped: cannot create a network namespace: $(cat "$T/netns.err")"
    exit 77
fi
ip netns add "$NSA" && ip netns add "$NSB" || { bad "namespaces"; exit 1; }
ip -n "$NSC" link set lo up
ip -n "$NSC" link add br0 type bridge forward_delay 0
ip -n "$NSC" addr add 10.77.0.1/24 dev br0
ip -n "$NSC" link set br0 up
ADDR_a=10.77.0.2 ADDR_b=10.77.0.3
for k in a b; do
    ns=$([ "$k" = a ] && echo "$NSA" || echo "$NSB")
    addr=$([ "$k" = a ] && echo "$ADDR_a" || echo "$ADDR_b")
    ip link add "pc$TAG$k" type veth peer name "pw$TAG$k" &&
        ip link set "pc$TAG$k" netns "$NSC" && ip link set "pw$TAG$k" netns "$ns" &&
        ip -n "$NSC" link set "pc$TAG$k" name "vc$k" && ip -n "$NSC" link set "vc$k" master br0 &&
        ip -n "$NSC" link set "vc$k" up &&
        ip -n "$ns" link set "pw$TAG$k" name eth0 && ip -n "$ns" addr add "$addr/24" dev eth0 &&
        ip -n "$ns" link set eth0 up && ip -n "$ns" link set lo up
    check "host worker-$k: link up" "$?" 0
done
for k in a b; do
    ns=$([ "$k" = a ] && echo "$NSA" || echo "$NSB")
    R=1
    for _ in $(seq 1 50); do
        ip netns exec "$ns" ping -c 1 -W 1 10.77.0.1 >/dev/null 2>&1 && { R=0; break; }
        sleep 0.1
    done
    if ! command -v ping >/dev/null; then R=0; fi
    check "host worker-$k reaches the coordinator" "$R" 0
done

# --- keys and the reference ----------------------------------------------------------------
mkdir -p "$T/keys/allow"
( cd "$T/keys" && "$C" keygen coordinator >/dev/null && "$C" keygen worker-a >/dev/null &&
    "$C" keygen worker-b >/dev/null )
check "keygen" "$?" 0
cp "$T/keys/worker-a" "$T/keys/worker-b" "$T/keys/allow/"
timeout 120 "$C" bake --mesh "$DRAGON" --cache "$T/ref.db" --workers 2 --job-vertices 128 --quiet \
    >"$T/ref.out" 2>&1
check "local reference bake" "$?" 0
DREF=$(digest "$T/ref.db" "$DRAGON")

# --- the workers' command line, from the unit as written -------------------------------------
PORT=$(ip netns exec "$NSC" python3 -c 'import socket; s = socket.socket(); s.bind(("10.77.0.1", 0)); print(s.getsockname()[1])')
# unit_command UNIT ENVFILE INSTANCE: ExecStart's words, NUL-separated, with %i, %I, %% and
# ${VAR} / $VAR (from ENVFILE) substituted as systemd does: ${VAR} stays one word, $VAR
# splits on white space, an unset variable is empty.
unit_command() {
    python3 - "$@" <<'EOF'
import re, shlex, sys
unit, envfile, inst = sys.argv[1:4]
env = {}
for line in open(envfile):
    line = line.strip()
    if not line or line[0] in "#;":
        continue
    k, _, v = line.partition("=")
    v = v.strip()
    if len(v) >= 2 and v[0] == v[-1] and v[0] in "'\"":
        v = v[1:-1]
    env[k.strip()] = v
text, execs, section = open(unit).read().replace("\\\n", " "), [], None
for line in text.splitlines():
    s = line.strip()
    if s.startswith("["):
        section = s
    elif section == "[Service]" and s.startswith("ExecStart="):
        execs.append(s[len("ExecStart="):])
if len(execs) != 1:
    sys.exit("expected one ExecStart= in [Service], found %d" % len(execs))
cmd = execs[0].lstrip("-@:+!")
def spec(w):
    return re.sub(r"%(.)", lambda m: {"i": inst, "I": inst, "%": "%"}.get(m.group(1)) or
                  sys.exit("specifier %%%s is not handled by this test" % m.group(1)), w)
out = []
for w in shlex.split(cmd):
    w = spec(w)
    m = re.fullmatch(r"\$([A-Za-z_][A-Za-z0-9_]*)", w)
    if m:
        out += env.get(m.group(1), "").split()
        continue
    out.append(re.sub(r"\$\{([A-Za-z_][A-Za-z0-9_]*)\}", lambda m: env.get(m.group(1), ""), w))
sys.stdout.write("\0".join(out) + "\0")
EOF
}
# The example env file with this test's values: every key must exist in the example.
make_env() { # make_env NAME OUT
    cp "$ENVEX" "$2"
    for kv in "PRT_PORT=$PORT" "PRT_THREADS=1" "PRT_CURVE_SECRET=$T/keys/worker-$1_secret" \
        "PRT_CURVE_SERVER=$T/keys/coordinator"; do
        k=${kv%%=*}
        grep -q "^$k=" "$2" || bad "env example has no $k="
        sed -i "s|^$k=.*|$kv|" "$2"
    done
}
start_worker() { # start_worker NAME NS: sets WPID
    make_env "$1" "$T/worker-$1.env"
    local -a cmd envv=()
    mapfile -d '' cmd < <(unit_command "$UNIT" "$T/worker-$1.env" 10.77.0.1)
    [ "$(basename "${cmd[0]:-}")" = prt-worker ] || bad "ExecStart runs ${cmd[0]:-nothing}, not prt-worker"
    echo "worker-$1 ExecStart: ${cmd[*]}"
    cmd[0]="$BIN/prt-worker"
    while IFS= read -r line; do
        case "$line" in ''|'#'*) ;; *=*) envv+=("$line") ;; esac
    done <"$T/worker-$1.env"
    # systemd's clean environment, the EnvironmentFile, and the test's job delay; the host
    # gets its own name (a UTS namespace) when unshare allows it.
    local -a pre=()
    unshare --uts true 2>/dev/null && pre=(unshare --uts sh -c 'hostname "$0" && exec "$@"' "worker-$1")
    ip netns exec "$2" "${pre[@]}" env -i PATH=/usr/sbin:/usr/bin:/sbin:/bin "${envv[@]}" \
        PRT_WORKER_JOB_DELAY_MS=400 "${cmd[@]}" 2>"$T/worker-$1.err" &
    WPID=$!
    PIDS+=("$WPID")
}

# --- the bake ---------------------------------------------------------------------------------
ip netns exec "$NSC" "$C" bake --mesh "$DRAGON" --cache "$T/n.db" --workers 0 \
    --bind "tcp://10.77.0.1:$PORT" --curve-secret "$T/keys/coordinator_secret" \
    --curve-allow "$T/keys/allow" --job-vertices 128 --status "ipc://$T/status" \
    >"$T/c.out" 2>"$T/c.err" &
CP=$!
PIDS+=("$CP")
start_worker a "$NSA"
PA=$WPID
start_worker b "$NSB"
PB=$WPID
if ! wait_chunks "$T/n.db" 16 "$CP"; then
    bad "the bake did not start"
    cat "$T/c.err" "$T/worker-a.err" "$T/worker-b.err"
    exit 1
fi
S=$(status)
echo "$S"
check "status: two workers alive" "$(echo "$S" | grep -c '^workers: 2 alive$')" 1
LA=$(live_line "$S" "$PA")
LB=$(live_line "$S" "$PB")
check "status: worker-a listed alive, with its pid" "$([ -n "$LA" ] && echo yes)" yes
check "status: worker-b listed alive, with its pid" "$([ -n "$LB" ] && echo yes)" yes
if unshare --uts true 2>/dev/null; then
    check "status: worker-a's host" "$(wfield "$LA" host)" worker-a
    check "status: worker-b's host" "$(wfield "$LB" host)" worker-b
fi

# --- cut worker-a's link ------------------------------------------------------------------
HELD=$(wfield "$LA" held)
T_CUT=$(now)
ip -n "$NSC" link set vca down
check "cut: link down" "$?" 0
T_LOST=""
for _ in $(seq 1 100); do   # up to about 20 s
    S=$(status)
    if echo "$S" | grep -qE "^  worker .* pid=$PA state=lost .* held=0 .* gone$" &&
        [ -z "$(live_line "$S" "$PA")" ]; then
        T_LOST=$(now)
        break
    fi
    sleep 0.2
done
if [ -n "$T_LOST" ]; then
    ok "cut: status shows worker-a lost, holding nothing"
    echo "$S"
    CUT_TO_LOST=$(since "$T_CUT" "$T_LOST")
else
    bad "cut: worker-a never shown lost"
    CUT_TO_LOST=none
fi
check "cut: the coordinator logged the loss" \
    "$(grep -c "worker $PA@.* lost: no message for" "$T/c.err")" 1
SILENCE=$(sed -n "s/.*worker $PA@.* lost: no message for \([0-9.]*\) s.*/\1/p" "$T/c.err" | head -1)
DONE_B=$(wfield "$(live_line "$S" "$PB")" done)
# its jobs go to worker-b: worker-b's count grows while worker-a is away
T_REASSIGNED=""
for _ in $(seq 1 100); do
    S=$(status)
    D=$(wfield "$(live_line "$S" "$PB")" done)
    if [ "${D:-0}" -gt "${DONE_B:-0}" ] && [ -z "$(live_line "$S" "$PA")" ]; then
        T_REASSIGNED=$(now)
        break
    fi
    kill -0 "$CP" 2>/dev/null || break
    sleep 0.2
done
check "cut: worker-b goes on with the jobs" "$([ -n "$T_REASSIGNED" ] && echo yes)" yes
check "cut: worker-a still running" "$(kill -0 "$PA" 2>/dev/null && echo yes)" yes

# --- restore it: the same process registers again ----------------------------------------------
# Keep the link down 6 s in all, so that the worker's first reconnection also fails and its
# backoff plays a part.
for _ in $(seq 1 60); do
    [ "$(python3 -c 'import sys; print(int(float(sys.argv[2]) - float(sys.argv[1]) >= 6))' "$T_CUT" "$(now)")" = 1 ] && break
    sleep 0.1
done
T_UP=$(now)
ip -n "$NSC" link set vca up
check "restore: link up" "$?" 0
T_REG=""
for _ in $(seq 1 200); do   # up to about 40 s
    kill -0 "$CP" 2>/dev/null || break
    S=$(status)
    if [ -n "$(live_line "$S" "$PA")" ]; then
        T_REG=$(now)
        break
    fi
    sleep 0.2
done
if [ -n "$T_REG" ]; then
    ok "restore: worker-a registered again with the running bake"
    echo "$S"
    UP_TO_REG=$(since "$T_UP" "$T_REG")
else
    bad "restore: worker-a did not register again while the bake ran"
    UP_TO_REG=none
fi
check "restore: same process (pid $PA), never restarted" "$(kill -0 "$PA" 2>/dev/null && echo yes)" yes
check "restore: it reconnected" "$([ "$(grep -c 'connecting again' "$T/worker-a.err")" -ge 1 ] && echo yes)" yes

wait_bounded "$CP" 100
check "the bake completes" "$?" 0
tail -1 "$T/c.out"
check "last line" "$(tail -1 "$T/c.out" | grep -cE '^bake: vertices=10000 rays=[0-9]+ jobs=79 reused_jobs=0 workers=2 ')" 1
check "digest equals the local bake's" "$(digest "$T/n.db" "$DRAGON")" "$DREF"
REJOINED=$(grep -c "^  worker $PA@" <<<"$S")
grep -E 'lost|connecting again' "$T/c.err" "$T/worker-a.err" | sed 's/^/log: /'

echo "netns_cut_to_lost_s=$CUT_TO_LOST"
echo "netns_lost_after_silence_s=${SILENCE:-none}"
echo "netns_jobs_requeued=${HELD:-none}"
[ -n "$T_REASSIGNED" ] && echo "netns_cut_to_other_worker_result_s=$(since "$T_CUT" "$T_REASSIGNED")"
echo "netns_link_down_s=$(since "$T_CUT" "$T_UP")"
echo "netns_restore_to_register_s=$UP_TO_REG"
echo "netns_worker_a_entries=$REJOINED"
echo "netns_bake_seconds=$(sed -n 's/^bake: .*seconds=\([^ ]*\).*/\1/p' "$T/c.out")"

for p in "$PA" "$PB"; do kill "$p" 2>/dev/null; done
for p in "$PA" "$PB"; do wait_bounded "$p" 10 >/dev/null 2>&1; done
echo "$PASS passed, $FAIL failed"
[ "$FAIL" -eq 0 ]
