#!/usr/bin/env bash
# test_farm.sh: the farm end to end, with real processes, sockets and cache files.
#  - the bunny through 2 workers, 1 worker and 128-vertex jobs: one digest;
#  - the same command again: a cache hit (reused_jobs = jobs, no ray cast);
#  - kill -9 of a local worker mid-bake: the bake completes, same digest (and `status`
#    reports the bake meanwhile);
#  - kill -9 of the coordinator mid-bake: its workers exit; the same command resumes
#    (reused_jobs > 0), same digest;
#  - garbage, truncated, oversized and lying frames on a bound TCP port (raw ZMTP 3.0 from
#    python3's socket module): the coordinator stays up, the bake completes, same digest;
#  - a worker of another protocol version is refused, with a message on both sides;
#  - a remote worker outlives a killed coordinator and registers with the next one;
#  - CURVE: keygen; a worker whose key is not in --curve-allow (or with no CURVE) gets no
#    job, an allowed one completes the bake; a non-loopback bind without CURVE is refused.
# Usage: test_farm.sh BUILD_DIR (PRT_DATA_DIR in the environment).
set -u
BIN=${1:?usage: test_farm.sh BUILD_DIR}
DATA=${PRT_DATA_DIR:?PRT_DATA_DIR is not set}
C="$BIN/prt-coordinator"
W="$BIN/prt-worker"
BUNNY="$DATA/bunny00.off"
DRAGON="$DATA/ChineseDragon-10kv.off"
. "$(dirname "$0")/shell_lib.sh" test_farm  # TMPDIR: the coordinators' ipc folders too
digest() { "$C" cache digest --cache "$1" --mesh "$2" 2>&1; }
# Waits (up to 120 s) until the cache file holds at least $2 chunks, or process $3 ends.
wait_chunks() {
    for _ in $(seq 1 1200); do
        [ "$(chunks "$1")" -ge "$2" ] && return 0
        kill -0 "$3" 2>/dev/null || return 1
        sleep 0.1
    done
    return 1
}

# --- digests of the bunny: 2 workers, 1 worker, 128-vertex jobs ---------------------------
timeout 300 "$C" bake --mesh "$BUNNY" --cache "$T/b2.db" --workers 2 --quiet >"$T/b2.out" 2>"$T/b2.err"
check "bunny bake, 2 workers, exit code" "$?" 0
timeout 300 "$C" bake --mesh "$BUNNY" --cache "$T/b1.db" --workers 1 --quiet >"$T/b1.out" 2>"$T/b1.err"
check "bunny bake, 1 worker, exit code" "$?" 0
timeout 300 "$C" bake --mesh "$BUNNY" --cache "$T/b128.db" --workers 2 --job-vertices 128 --quiet \
    >"$T/b128.out" 2>"$T/b128.err"
check "bunny bake, 128-vertex jobs, exit code" "$?" 0
D2=$(digest "$T/b2.db" "$BUNNY")
echo "$D2"
check "bunny digest has two artifacts" "$(echo "$D2" | grep -cE '^(occlusion|transfer) +[0-9a-f]{64} [0-9a-f]{64}$')" 2
check "bunny digest: 1 worker = 2 workers" "$(digest "$T/b1.db" "$BUNNY")" "$D2"
check "bunny digest: 128-vertex jobs = 512" "$(digest "$T/b128.db" "$BUNNY")" "$D2"
check "bunny: vertices" "$(field "$T/b2.out" vertices)" 37706
check "bunny: jobs of 512" "$(field "$T/b2.out" jobs)" 74
check "bunny: jobs of 128" "$(field "$T/b128.out" jobs)" 295
check "bunny: workers" "$(field "$T/b2.out" workers)" 2

# --- the same command again: a cache hit ---------------------------------------------------
timeout 60 "$C" bake --mesh "$BUNNY" --cache "$T/b2.db" --workers 2 --quiet >"$T/hit.out" 2>&1
check "cache hit: exit code" "$?" 0
check "cache hit: reused_jobs = jobs" "$(field "$T/hit.out" reused_jobs)" "$(field "$T/hit.out" jobs)"
check "cache hit: no ray cast" "$(field "$T/hit.out" rays)" 0
"$C" cache verify --cache "$T/b2.db" >"$T/verify.out" 2>&1
check "cache verify: exit code" "$?" 0
check "cache verify: no bad chunk" "$(grep -c 'bad=0 missing=0' "$T/verify.out")" 3
check "cache ls: two artifacts" "$("$C" cache ls --cache "$T/b2.db" | grep -cE '^(occlusion|transfer) ')" 2

# --- the dragon: the reference for the fault tests -----------------------------------------
timeout 300 "$C" bake --mesh "$DRAGON" --cache "$T/ref.db" --workers 2 --quiet >"$T/ref.out" 2>&1
check "dragon reference bake: exit code" "$?" 0
DREF=$(digest "$T/ref.db" "$DRAGON")

# Jobs sleep 150 ms in the fault tests, so that the bakes last long enough to be hit.
SLOW="PRT_WORKER_JOB_DELAY_MS=150"

# --- kill -9 a local worker in the middle ---------------------------------------------------
env $SLOW timeout 300 "$C" bake --mesh "$DRAGON" --cache "$T/kw.db" --workers 2 --job-vertices 128 \
    --status "ipc://$T/status" --quiet >"$T/kw.out" 2>"$T/kw.err" &
CP=$!
PIDS+=("$CP")
if wait_chunks "$T/kw.db" 20 "$CP"; then
    "$C" status --connect "ipc://$T/status" >"$T/status.out" 2>&1
    check "status: answers" "$?" 0
    check "status: stage" "$(grep -c '^stage: baking' "$T/status.out")" 1
    check "status: two workers listed" "$(grep -c '^  worker .* alive$' "$T/status.out")" 2
    VICTIM=$(pgrep -P "$(pgrep -P "$CP" -f prt-coordinator | head -1)" -f prt-worker | head -1)
    [ -n "$VICTIM" ] && kill -9 "$VICTIM"
    check "kill -9 worker: a worker was killed" "$([ -n "$VICTIM" ] && echo yes)" yes
else
    bad "kill -9 worker: the bake did not start"
fi
wait "$CP"
check "kill -9 worker: the bake completes" "$?" 0
check "kill -9 worker: the death was noticed" "$(grep -c 'killed by signal 9' "$T/kw.err")" 1
check "kill -9 worker: digest unchanged" "$(digest "$T/kw.db" "$DRAGON")" "$DREF"

# --- kill -9 the coordinator in the middle, then resume -------------------------------------
env $SLOW timeout 300 "$C" bake --mesh "$DRAGON" --cache "$T/kc.db" --workers 2 --job-vertices 128 \
    --quiet >"$T/kc.out" 2>"$T/kc.err" &
CP=$!
PIDS+=("$CP")
if wait_chunks "$T/kc.db" 20 "$CP"; then
    COORD=$(pgrep -P "$CP" -f prt-coordinator | head -1)
    [ -z "$COORD" ] && COORD=$CP
    KIDS=$(pgrep -P "$COORD" -f prt-worker)
    kill -9 "$COORD"
    wait "$CP" 2>/dev/null
    for _ in $(seq 1 100); do
        LEFT=0
        for k in $KIDS; do
            # alive, and not a zombie waiting for its new parent to reap it
            case "$(ps -o stat= -p "$k" 2>/dev/null)" in ""|Z*) ;; *) LEFT=$((LEFT + 1)) ;; esac
        done
        [ "$LEFT" -eq 0 ] && break
        sleep 0.1
    done
    check "kill -9 coordinator: it had workers" "$([ -n "$KIDS" ] && echo yes)" yes
    check "kill -9 coordinator: no orphan worker" "$LEFT" 0
else
    bad "kill -9 coordinator: the bake did not start"
fi
timeout 300 "$C" bake --mesh "$DRAGON" --cache "$T/kc.db" --workers 2 --job-vertices 128 --quiet \
    >"$T/kc2.out" 2>"$T/kc2.err"
check "resume: exit code" "$?" 0
REUSED=$(field "$T/kc2.out" reused_jobs)
check "resume: reused_jobs > 0" "$([ "${REUSED:-0}" -gt 0 ] && echo yes)" yes
check "resume: not everything reused" "$([ "${REUSED:-0}" -lt "$(field "$T/kc2.out" jobs)" ] && echo yes)" yes
check "resume: digest unchanged" "$(digest "$T/kc.db" "$DRAGON")" "$DREF"

# --- a worker of another protocol version ---------------------------------------------------
PORT=$(free_port)
timeout 300 "$C" bake --mesh "$DRAGON" --cache "$T/g.db" --workers 0 --bind "tcp://127.0.0.1:$PORT" \
    --quiet >"$T/g.out" 2>"$T/g.err" &
CP=$!
PIDS+=("$CP")
sleep 1
timeout 30 "$W" --connect "tcp://127.0.0.1:$PORT" --threads 1 --protocol-version 1 2>"$T/v1.err"
check "other version: the worker exits with 1" "$?" 1
check "other version: the worker says why" \
    "$(grep -c 'refused: the coordinator speaks protocol version 6, this worker 1' "$T/v1.err")" 1
check "other version: the coordinator says why" \
    "$(grep -c 'it speaks protocol version 1, this coordinator 6' "$T/g.err")" 1

# --- garbage on the bound port ---------------------------------------------------------------
python3 - "$PORT" >"$T/garbage.out" 2>&1 <<'EOF'
# Speaks raw ZMTP 3.0 (NULL mechanism) to the coordinator's ROUTER and sends it what no
# worker would: random bytes, truncated and lying headers, too many frames, an oversized
# frame, a READY that then answers its job with results of the wrong shape.
import os, random, socket, struct, sys, time
port = int(sys.argv[1])
rng = random.Random(20261212)

def recvn(s, n):
    b = b""
    while len(b) < n:
        c = s.recv(n - len(b))
        if not c:
            raise EOFError("peer closed")
        b += c
    return b

def frame(data, more=False, command=False):
    flags = (1 if more else 0) | (4 if command else 0)
    if len(data) > 255:
        return bytes([flags | 2]) + struct.pack(">Q", len(data)) + data
    return bytes([flags, len(data)]) + data

def read_frame(s):
    flags = recvn(s, 1)[0]
    size = struct.unpack(">Q", recvn(s, 8))[0] if flags & 2 else recvn(s, 1)[0]
    return flags, recvn(s, size)

def read_message(s):
    parts = []
    while True:
        flags, data = read_frame(s)
        if flags & 4:
            continue
        parts.append(data)
        if not flags & 1:
            return parts

def connect():
    s = socket.create_connection(("127.0.0.1", port), timeout=10)
    s.sendall(b"\xff" + b"\0" * 8 + b"\x7f" + bytes([3, 0]) + b"NULL".ljust(20, b"\0") + b"\0" * 32)
    recvn(s, 64)
    body = b"\x05READY" + b"\x0bSocket-Type" + struct.pack(">I", 6) + b"DEALER"
    s.sendall(frame(body, command=True))
    flags, _ = read_frame(s)
    assert flags & 4, "no READY command from the peer"
    return s

def send(s, parts):
    s.sendall(b"".join(frame(p, i + 1 < len(parts)) for i, p in enumerate(parts)))

def header(mtype, job=0, payload=0, count=0, version=6, flags=0):
    return b"PRTF" + struct.pack("<HHQQHHI", version, mtype, job, payload, count, flags, 0)

def ready(credit=1, host=b"garbage"):
    p = struct.pack("<IIIH", 1, credit, os.getpid(), len(host)) + host
    return [header(1, payload=len(p), count=1), p]

# 1. Not ZMTP at all.
s = socket.create_connection(("127.0.0.1", port), timeout=10)
s.sendall(bytes(rng.getrandbits(8) for _ in range(4096)))
s.close()

# 2. ZMTP, garbage inside.
s = connect()
good = ready()
cases = [
    [bytes(rng.getrandbits(8) for _ in range(100))],          # random bytes
    [header(5)[:10]],                                          # truncated header
    [b"XXXX" + header(5)[4:]],                                 # bad magic
    [header(5, count=3)],                                      # lying frame count
    [header(4, job=12345, payload=48, count=1), b"\0" * 48],   # result of no job
    [good[0], good[1][:7]],                                    # truncated READY
    [header(1, payload=14 + 3, count=1),
     struct.pack("<IIIH", 1, 1, 1, 3) + b"\x01\x02\x03"],      # unprintable host name
    [header(5)] * 20,                                          # too many frames
    [header(5, flags=1)],                                      # reserved flags
    [header(9)],                                               # unknown type
    [header(5)],                                               # heartbeat, no READY
    [b""],                                                     # empty frame
]
for c in cases:
    send(s, c)
for _ in range(200):                                           # seeded mutations of READY
    b = bytearray(b"".join(good))
    for _ in range(rng.randint(1, 4)):
        b[rng.randrange(len(b))] = rng.getrandbits(8)
    cut = len(good[0])
    send(s, [bytes(b[:cut]), bytes(b[cut:rng.randint(cut, len(b))])])
s.close()

# 3. An oversized frame: only its length is sent; the coordinator must hang up.
s = connect()
s.sendall(bytes([2]) + struct.pack(">Q", 1 << 40) + b"\0" * 1024)
try:
    s.settimeout(10)
    while s.recv(65536):
        pass
    print("oversized: disconnected")
except (socket.timeout, ConnectionError) as e:
    print("oversized: %r" % e)
s.close()

# 4. A peer that says READY, takes its job and answers it with lies.
s = connect()
send(s, ready())
job = None
deadline = time.time() + 20
while job is None and time.time() < deadline:
    parts = read_message(s)
    if len(parts[0]) == 32 and parts[0][:4] == b"PRTF" and struct.unpack("<H", parts[0][6:8])[0] == 3:
        job = parts
if job is None:
    print("no job received")
    sys.exit(1)
job_id = struct.unpack("<Q", job[0][8:16])[0]
scene = job[1][8:40]
def result(kind, scene_hash, lens):
    f1 = struct.pack("<HHI", kind, len(lens), 0) + scene_hash + struct.pack("<Q", 0)
    f1 += b"".join(struct.pack("<Q", n) for n in lens)
    parts = [f1] + [b"\0" * n for n in lens]
    return [header(4, job=job_id, payload=sum(map(len, parts)), count=len(parts))] + parts
send(s, result(1, scene, [16, 16]))            # wrong sizes
send(s, result(1, b"\x55" * 32, [16, 16]))     # wrong scene
send(s, result(2, scene, [16]))                # wrong kind
time.sleep(0.5)
s.close()
print("garbage sent; job %d answered with lies" % job_id)
EOF
check "garbage: the sender ran" "$?" 0
cat "$T/garbage.out"
check "garbage: coordinator still up" "$(kill -0 "$CP" 2>/dev/null && echo yes)" yes
timeout 200 "$W" --connect "tcp://127.0.0.1:$PORT" --threads 2 2>"$T/gw.err" &
WP=$!
PIDS+=("$WP")
wait "$CP"
check "garbage: the bake completes" "$?" 0
kill "$WP" 2>/dev/null
wait "$WP" 2>/dev/null
check "garbage: bad messages were logged" "$([ "$(grep -c 'dropped a message' "$T/g.err")" -ge 10 ] && echo yes)" yes
check "garbage: the lying peer was dropped" "$(grep -c 'sent a malformed result' "$T/g.err")" 1
check "garbage: digest unchanged" "$(digest "$T/g.db" "$DRAGON")" "$DREF"

# --- a remote worker outlives its coordinator and registers with the next one ---------------
PORT=$(free_port)
env $SLOW timeout 200 "$W" --connect "tcp://127.0.0.1:$PORT" --threads 2 2>"$T/rw.err" &
WP=$!
PIDS+=("$WP")
timeout 300 "$C" bake --mesh "$DRAGON" --cache "$T/r.db" --workers 0 --bind "tcp://127.0.0.1:$PORT" \
    --job-vertices 128 --quiet >"$T/r1.out" 2>"$T/r1.err" &
CP=$!
PIDS+=("$CP")
if wait_chunks "$T/r.db" 20 "$CP"; then
    COORD=$(pgrep -P "$CP" -f prt-coordinator | head -1)
    kill -9 "${COORD:-$CP}"
    wait "$CP" 2>/dev/null
else
    bad "remote worker: the first bake did not start"
fi
timeout 300 "$C" bake --mesh "$DRAGON" --cache "$T/r.db" --workers 0 --bind "tcp://127.0.0.1:$PORT" \
    --job-vertices 128 --quiet >"$T/r2.out" 2>"$T/r2.err"
check "remote worker: the second coordinator completes" "$?" 0
check "remote worker: it resumed" "$([ "$(field "$T/r2.out" reused_jobs)" -gt 0 ] && echo yes)" yes
check "remote worker: it reconnected" "$([ "$(grep -c 'connecting again' "$T/rw.err")" -ge 1 ] && echo yes)" yes
check "remote worker: digest unchanged" "$(digest "$T/r.db" "$DRAGON")" "$DREF"
kill "$WP" 2>/dev/null
wait "$WP" 2>/dev/null

# --- CURVE: a worker whose key is not allowed gets no job; an allowed one finishes ----------
mkdir -p "$T/keys/allow"
( cd "$T/keys" && "$C" keygen server >/dev/null && "$C" keygen good >/dev/null && "$C" keygen evil >/dev/null )
check "keygen: key files written" "$(ls "$T/keys" | tr '\n' ' ')" "allow evil evil_secret good good_secret server server_secret "
check "keygen: secret file mode" "$(stat -c %a "$T/keys/good_secret")" 600
cp "$T/keys/good" "$T/keys/allow/"
PORT=$(free_port)
timeout 300 "$C" bake --mesh "$DRAGON" --cache "$T/cv.db" --workers 0 --bind "tcp://127.0.0.1:$PORT" \
    --curve-secret "$T/keys/server_secret" --curve-allow "$T/keys/allow" --quiet \
    >"$T/cv.out" 2>"$T/cv.err" &
CP=$!
PIDS+=("$CP")
timeout 5 "$W" --connect "tcp://127.0.0.1:$PORT" --threads 1 \
    --curve-secret "$T/keys/evil_secret" --curve-server "$T/keys/server" 2>"$T/evil.err"
check "CURVE: the unknown key got no job" "$(chunks "$T/cv.db")" 0
timeout 5 "$W" --connect "tcp://127.0.0.1:$PORT" --threads 1 2>"$T/plain.err"
check "CURVE: a worker without CURVE got no job" "$(chunks "$T/cv.db")" 0
timeout 200 "$W" --connect "tcp://127.0.0.1:$PORT" --threads 2 \
    --curve-secret "$T/keys/good_secret" --curve-server "$T/keys/server" 2>"$T/good.err" &
WP=$!
PIDS+=("$WP")
wait "$CP"
check "CURVE: the allowed key completes the bake" "$?" 0
check "CURVE: digest unchanged" "$(digest "$T/cv.db" "$DRAGON")" "$DREF"
kill "$WP" 2>/dev/null
wait "$WP" 2>/dev/null
"$C" bake --mesh "$DRAGON" --cache "$T/x.db" --workers 0 --bind tcp://0.0.0.0:1 --quiet >/dev/null 2>"$T/insecure.err"
check "a non-loopback bind without CURVE is refused" "$?" 2
check "... and says why" "$(grep -c 'add --insecure' "$T/insecure.err")" 1

echo "$PASS passed, $FAIL failed"
[ "$FAIL" -eq 0 ]
