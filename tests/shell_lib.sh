# shell_lib.sh: what the farm's shell tests share, sourced after `set -u` with the test's
# name: a private temporary folder $T (also TMPDIR, removed at exit), the processes in PIDS
# killed at exit, the checks (ok, bad, check, has; PASS and FAIL count them), a field of the
# `bake:` line, a free loopback TCP port, the chunks a cache file holds (chunks) and a byte
# flipped inside a cached chunk (flip).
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
has() { if grep -q -- "$3" "$2"; then ok "$1"; else bad "$1 ('$3' not in: $(head -c 400 "$2"))"; fi; }
field() { sed -n "s/^bake: .*\b$2=\([^ ]*\).*/\1/p" "$1" | tail -1; }
free_port() {
    python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}
# The chunks cache file FILE holds (0 when it cannot be read yet).
chunks() {
    python3 -c 'import sqlite3,sys
try:
    c = sqlite3.connect("file:%s?mode=ro" % sys.argv[1], uri=True, timeout=5)
    print(c.execute("select count(*) from chunk").fetchone()[0])
except Exception:
    print(0)' "$1"
}
# Flips one byte in the middle of chunk IDX of the artifact of KIND in CACHE; prints nothing.
flip() { # cache, kind, idx
    python3 - "$1" "$2" "$3" <<'EOF'
import sqlite3, sys
db = sqlite3.connect(sys.argv[1])
row = db.execute("select chunk.rowid, data from chunk join artifact on artifact.id = chunk.artifact"
                 " where kind = ? and idx = ?", (sys.argv[2], int(sys.argv[3]))).fetchone()
data = bytearray(row[1])
data[len(data) // 2] ^= 0x10
db.execute("update chunk set data = ? where rowid = ?", (bytes(data), row[0]))
db.commit()
db.close()
EOF
}
