#!/usr/bin/env bash
# test_cli_guard.sh: command lines a careless user gives are refused at start with a one-line
# error, and nothing half-written is left behind:
#  - render/reference: an --out or --png that cannot be written, or both naming one file
#    (the same name, ./name, a symlink), exit 2 before any work and leave no file; an
#    existing output is replaced whole (written beside it, then moved into place), also when
#    two renders write it at once;
#  - a tcp:// endpoint of --bind, --status, prt-worker --connect or status --connect whose
#    port is not 1..65535 (99999, -1, 5x, 0, *) is refused naming the option; ipc:// pass;
#  - --curve-allow that is a file, an empty folder or a folder with no public key is refused;
#  - keygen "" leaves no file;
#  - --lease-seconds takes only positive finite numbers, and 0.1 is logged as "0.1 s".
# Usage: test_cli_guard.sh BUILD_DIR (PRT_DATA_DIR in the environment).
set -u
BIN=$(cd "${1:?usage: test_cli_guard.sh BUILD_DIR}" && pwd)
DATA=${PRT_DATA_DIR:?PRT_DATA_DIR is not set}
C="$BIN/prt-coordinator"
W="$BIN/prt-worker"
BUNNY="$DATA/bunny00.off"
DRAGON="$DATA/ChineseDragon-10kv.off"
ENV="$DATA/courtyard.exr"
[ -f "$BUNNY" ] && [ -f "$DRAGON" ] && [ -f "$ENV" ] || { echo "skip: data missing"; exit 77; }
T=$(mktemp -d "${TMPDIR:-/tmp}/test_cli_guard.XXXXXX")
export TMPDIR="$T"
PASS=0
FAIL=0
trap 'rm -rf "$T"' EXIT

ok() { PASS=$((PASS + 1)); echo "ok: $1"; }
bad() { FAIL=$((FAIL + 1)); echo "FAILED: $1"; }
check() { if [ "$2" = "$3" ]; then ok "$1"; else bad "$1 (got '$2', expected '$3')"; fi; }
# refused NAME TEXT CMD...: CMD exits 2 at once with one stderr line holding TEXT.
refused() {
    local name=$1 pattern=$2
    shift 2
    timeout 20 "$@" >"$T/out" 2>"$T/err"
    local rc=$?
    check "$name: exit 2" "$rc" 2
    check "$name: one line naming the problem" "$(wc -l <"$T/err") $(grep -cF -- "$pattern" "$T/err")" "1 1"
}
files() { ls -A "$1" | tr '\n' ' '; }

# --- outputs ---------------------------------------------------------------------------------
mkdir "$T/o" && cd "$T/o" || exit 1
IMG=(--mesh "$BUNNY" --cache "$T/c.db" --env "$ENV" --width 32 --height 32 --workers 1 --quiet)
refused "render, unwritable --png" "prt-coordinator render: --png /nonexistent/x.png: cannot be written" \
    "$C" render "${IMG[@]}" --out o.exr --png /nonexistent/x.png
check "render, unwritable --png: no o.exr, no cache" "$(files .)$(ls "$T" | grep -c c.db)" "0"
refused "render, unwritable --out" "prt-coordinator render: --out /nonexistent/o.exr: cannot be written" \
    "$C" render "${IMG[@]}" --out /nonexistent/o.exr --png x.png
mkdir d
refused "render, --out a folder" "prt-coordinator render: --out d: is a folder" \
    "$C" render "${IMG[@]}" --out d
rmdir d
refused "render, --out b.exr --png b.exr" "render: --out b.exr and --png b.exr are the same file" \
    "$C" render "${IMG[@]}" --out b.exr --png b.exr
refused "render, --out b.exr --png ./b.exr" "render: --out b.exr and --png ./b.exr are the same file" \
    "$C" render "${IMG[@]}" --out b.exr --png ./b.exr
mkdir sub
refused "render, --out b.exr --png sub/../b.exr" "are the same file" \
    "$C" render "${IMG[@]}" --out b.exr --png sub/../b.exr
echo old >b.exr
ln -s b.exr link.png
refused "render, --png a symlink to --out" "render: --out b.exr and --png link.png are the same file" \
    "$C" render "${IMG[@]}" --out b.exr --png link.png
check "render, same file: b.exr untouched" "$(head -c 3 b.exr | tr -cd a-z)" old
refused "reference, --out b.exr --png ./b.exr" "reference: --out b.exr and --png ./b.exr are the same file" \
    "$C" reference "${IMG[@]}" --out b.exr --png ./b.exr
check "outputs: nothing written" "$(files .)" "b.exr link.png sub "
cd "$T" || exit 1

# --- outputs are written beside their name and moved into place -------------------------------
# An existing output is replaced, not written in place: a hard link to the old file keeps the
# old bytes (a reader holding it never sees a half-written file), a symbolic link is kept and
# its target replaced, and no temporary is left. Two renders of one output at once: each
# finishes, and the file is whole, the bytes of one of them.
mkdir "$T/w" && cd "$T/w" || exit 1
DIMG=(--mesh "$DRAGON" --cache "$T/w.db" --env "$ENV" --height 24 --workers 1 --quiet)
"$C" render "${DIMG[@]}" --width 24 --out solo24.exr --png solo24.png >/dev/null 2>&1
"$C" render "${DIMG[@]}" --width 40 --out solo40.exr --png solo40.png >/dev/null 2>&1
echo old >o.exr
ln o.exr held.exr
echo old >target.png
ln -s target.png link.png
"$C" render "${DIMG[@]}" --width 24 --out o.exr --png link.png >/dev/null 2>&1
check "replaced output: exit code" "$?" 0
check "replaced output: the new image" "$(cmp -s o.exr solo24.exr && echo same)" same
check "replaced output: a hard link keeps the old bytes" "$(head -c 3 held.exr | tr -cd a-z)" old
check "replaced output: the symbolic link kept, its target replaced" \
    "$([ -L link.png ] && cmp -s target.png solo24.png && echo yes)" yes
check "replaced output: no temporary left" "$(ls | grep -c part-)" 0
"$C" render "${DIMG[@]}" --width 24 --out both.exr --png both.png >/dev/null 2>&1 &
"$C" render "${DIMG[@]}" --width 40 --out both.exr --png both.png >/dev/null 2>&1
R40=$?
wait $!
check "two renders of one output: both exit 0" "$? $R40" "0 0"
check "two renders of one output: the EXR whole, of one of them" \
    "$( (cmp -s both.exr solo24.exr || cmp -s both.exr solo40.exr) && echo whole)" whole
check "two renders of one output: the PNG whole, of one of them" \
    "$( (cmp -s both.png solo24.png || cmp -s both.png solo40.png) && echo whole)" whole
check "two renders of one output: no temporary left" "$(ls | grep -c part-)" 0
cd "$T" || exit 1

# --- ports -------------------------------------------------------------------------------------
for port in 99999 -1 5x 0 '*' ''; do
    ep="tcp://127.0.0.1:$port"
    refused "--bind $ep" "prt-coordinator bake: --bind: '$ep': the port is not in 1..65535" \
        "$C" bake --mesh "$BUNNY" --cache "$T/p.db" --workers 0 --bind "$ep"
    refused "--status $ep" "prt-coordinator bake: --status: '$ep': the port is not in 1..65535" \
        "$C" bake --mesh "$BUNNY" --cache "$T/p.db" --status "$ep"
    refused "prt-worker --connect $ep" "prt-worker: --connect: '$ep': the port is not in 1..65535" \
        "$W" --connect "$ep"
    refused "status --connect $ep" "prt-coordinator status: --connect: '$ep': the port is not in 1..65535" \
        "$C" status --connect "$ep"
done
refused "status --connect tcp://5555" "prt-coordinator status: --connect: 'tcp://5555' is not tcp://HOST:PORT" \
    "$C" status --connect tcp://5555
refused "--bind tcp://5555" "prt-coordinator bake: --bind: 'tcp://5555' is not tcp://HOST:PORT" \
    "$C" bake --mesh "$BUNNY" --cache "$T/p.db" --workers 0 --bind tcp://5555
# Valid endpoints pass the parse: the error is then the missing --mesh.
for ep in tcp://127.0.0.1:65535 "tcp://[::1]:1" "ipc://$T/x.ipc"; do
    refused "--bind $ep accepted" "prt-coordinator bake: --mesh FILE is required" \
        "$C" bake --cache "$T/p.db" --bind "$ep" --status "$ep"
done

# --- --curve-allow -----------------------------------------------------------------------------
mkdir -p "$T/k/empty" "$T/k/junk"
( cd "$T/k" && "$C" keygen server >/dev/null )
echo "not a key" >"$T/k/junk/x"
CURVE=(bake --mesh "$BUNNY" --cache "$T/cv.db" --workers 0 --bind tcp://127.0.0.1:5555
       --curve-secret "$T/k/server_secret" --curve-allow)
refused "--curve-allow a key file" "prt-coordinator bake: --curve-allow $T/k/server: not a folder of public keys" \
    "$C" "${CURVE[@]}" "$T/k/server"
refused "--curve-allow an empty folder" "prt-coordinator bake: --curve-allow $T/k/empty: the folder holds no public key" \
    "$C" "${CURVE[@]}" "$T/k/empty"
refused "--curve-allow a folder without keys" "prt-coordinator bake: --curve-allow $T/k/junk: the folder holds no public key" \
    "$C" "${CURVE[@]}" "$T/k/junk"
refused "--curve-allow a missing folder" "prt-coordinator bake: --curve-allow $T/k/none: not a folder of public keys" \
    "$C" "${CURVE[@]}" "$T/k/none"
check "--curve-allow refused: no cache made" "$(ls "$T" | grep -c cv.db)" 0

# --- keygen ------------------------------------------------------------------------------------
mkdir "$T/kg" && cd "$T/kg" || exit 1
"$C" keygen "" >/dev/null 2>"$T/err"
check "keygen \"\": exit 1" "$?" 1
check "keygen \"\": no file left" "$(files .)" ""
"$C" keygen "nofolder/x" >/dev/null 2>"$T/err"
check "keygen nofolder/x: exit 1" "$?" 1
check "keygen nofolder/x: no file left" "$(files .)" ""
cd "$T" || exit 1

# --- --lease-seconds ---------------------------------------------------------------------------
for s in 0 -1 nan inf 1e400 0.05 x; do
    refused "--lease-seconds $s" "prt-coordinator bake: --lease-seconds: " \
        "$C" bake --mesh "$BUNNY" --cache "$T/l.db" --lease-seconds "$s"
done
# The worker holds each job at least 0.4 s (its testing delay), so a lease of 0.1 s expires
# and is logged, whatever the machine's speed.
PRT_WORKER_JOB_DELAY_MS=400 timeout 300 "$C" bake --mesh "$DRAGON" --cache "$T/l.db" \
    --workers 1 --job-vertices 10000 --lease-seconds 0.1 --quiet >"$T/l.out" 2>"$T/l.err"
check "--lease-seconds 0.1: logged as given" "$(grep -c 'lease of 0.1 s expired' "$T/l.err" | sed 's/^[1-9][0-9]*$/some/')" some

echo "test_cli_guard: $PASS passed, $FAIL failed"
[ "$FAIL" -eq 0 ]
