# shell_lib.sh: what the farm's shell tests share, sourced after `set -u` with the test's
# name: a private temporary folder $T (also TMPDIR, removed at exit), the processes in PIDS
# killed at exit, the checks (ok, bad, check; PASS and FAIL count them), a field of the
# `bake:` line and a free loopback TCP port.
# Usage: . "$(dirname "$0")/shell_lib.sh" NAME
T=$(mktemp -d "${TMPDIR:-/tmp}/$1.XXXXXX") || exit 1
export TMPDIR="$T"
PASS=0
FAIL=0
PIDS=()

shell_lib_cleanup() {
    for p in "${PIDS[@]}"; do kill -9 "$p" 2>/dev/null; done
    for p in "${PIDS[@]}"; do wait "$p" 2>/dev/null; done
    rm -rf "$T"
}
trap shell_lib_cleanup EXIT
trap 'exit 1' INT TERM

ok() { PASS=$((PASS + 1)); echo "ok: $1"; }
bad() { FAIL=$((FAIL + 1)); echo "FAILED: $1"; }
check() { if [ "$2" = "$3" ]; then ok "$1"; else bad "$1 (got '$2', expected '$3')"; fi; }
field() { sed -n "s/^bake: .*\b$2=\([^ ]*\).*/\1/p" "$1" | tail -1; }
free_port() {
    python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}
