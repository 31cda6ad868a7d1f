#!/usr/bin/env bash
# test_cast_order.sh: vertex jobs in the cast order (--order-window: each window of the mesh's
# order cast in Morton order, sent as occlusion-list jobs; vertex_order.h) give the bytes of
# the mesh's order, with real workers and SQLite files:
#  - the bunny in windows of 4096 (10 windows), jobs of 97 vertices on 2 workers and of 512 on
#    1 worker of 2 threads: the bake line says order_window=4096, the digests are the
#    mesh-order bake's; the default window (65536) is larger than the bunny: the mesh's order;
#  - a cache missing 40 chunks of each artifact: the jobs holding their vertices are computed,
#    the rest reused, the same digest; a flipped chunk is named and computed again;
#  - the bits cached without the coefficients of a new degree: COEFFS jobs in the mesh's order
#    (no ray cast), the digest of a bake of that degree;
#  - every job computed twice (--verify-fraction 1): all confirmed, none differ;
#  - kill -9 of the coordinator mid-bake: the same command completes it, the same digest;
#  - --order-window 100 (not a multiple of 64) exits 2 naming it.
# Usage: test_cast_order.sh BUILD_DIR (PRT_DATA_DIR in the environment).
set -u
BIN=${1:?usage: test_cast_order.sh BUILD_DIR}
DATA=${PRT_DATA_DIR:?PRT_DATA_DIR is not set}
C="$BIN/prt-coordinator"
MESH="$DATA/bunny00.off"
[ -f "$MESH" ] || { echo "skip: $MESH missing"; exit 77; }
. "$(dirname "$0")/shell_lib.sh" test_cast_order
SET=(--mesh "$MESH" --directions 128 --degree 3)
bake() { # cache, output name, options...
    local db=$1 out=$2
    shift 2
    timeout 300 "$C" bake "${SET[@]}" --cache "$db" --quiet "$@" >"$T/$out.out" 2>"$T/$out.err"
}
digest() { "$C" cache digest "${SET[@]}" "${@:2}" --cache "$1" 2>&1; }

# --- the same bytes in any order ---------------------------------------------------------
bake "$T/mesh.db" mesh --workers 2 --order-window 0
check "mesh order: exit code" "$?" 0
check "mesh order: order_window=0" "$(field "$T/mesh.out" order_window)" 0
REF=$(digest "$T/mesh.db")
case "$REF" in *transfer*[0-9a-f][0-9a-f][0-9a-f][0-9a-f][0-9a-f][0-9a-f]*) ok "digest: ${REF:0:40}..." ;;
    *) bad "digest: $REF" ;; esac

bake "$T/cast.db" cast --workers 2 --order-window 4096 --job-vertices 97
check "cast order: exit code" "$?" 0
check "cast order: order_window=4096" "$(field "$T/cast.out" order_window)" 4096
check "cast order: jobs of 97" "$(field "$T/cast.out" jobs)" $(((37706 + 96) / 97))
check "cast order, jobs of 97, 2 workers: the mesh order's digest" "$(digest "$T/cast.db")" "$REF"

bake "$T/one.db" one --workers 1 --worker-threads 2 --order-window 4096 --job-vertices 512
check "cast order, 1 worker of 2 threads: exit code" "$?" 0
check "cast order, 1 worker of 2 threads: the mesh order's digest" "$(digest "$T/one.db")" "$REF"

bake "$T/default.db" default --workers 2
check "default window on the bunny: the mesh's order" "$(field "$T/default.out" order_window)" 0
check "default window: the digest" "$(digest "$T/default.db")" "$REF"

# --- a partial cache: what is missing is computed, the rest reused ----------------------
cp "$T/cast.db" "$T/part.db"
python3 - "$T/part.db" <<'PYEOF'
import sqlite3, sys
db = sqlite3.connect(sys.argv[1])
db.execute("delete from chunk where idx between 100 and 139")
db.commit()
PYEOF
check "partial cache: 80 chunks deleted" "$(chunks "$T/part.db")" $(( $(chunks "$T/cast.db") - 80 ))
bake "$T/part.db" part --workers 2 --order-window 4096 --job-vertices 97
check "partial cache: exit code" "$?" 0
R=$(field "$T/part.out" reused_jobs)
J=$(field "$T/part.out" jobs)
check "partial cache: some jobs reused, some computed" \
    "$([ "${R:-0}" -gt 0 ] && [ "${R:-0}" -lt "$J" ] && echo yes)" yes
check "partial cache: the digest" "$(digest "$T/part.db")" "$REF"
check "partial cache: every chunk back" "$(chunks "$T/part.db")" "$(chunks "$T/cast.db")"

cp "$T/cast.db" "$T/flip.db"
flip "$T/flip.db" occlusion 5
bake "$T/flip.db" flip --workers 2 --order-window 4096 --job-vertices 97
check "flipped chunk: exit code" "$?" 0
has "flipped chunk: named" "$T/flip.err" "chunk 5 of artifact .* is corrupt"
check "flipped chunk: computed again" \
    "$([ "$(field "$T/flip.out" reused_jobs)" -lt "$J" ] && echo yes)" yes
check "flipped chunk: the digest" "$(digest "$T/flip.db")" "$REF"

# --- cached bits, new coefficients: the mesh's order, no ray ----------------------------
bake "$T/mesh5.db" mesh5 --workers 2 --order-window 0 --degree 5
REF5=$(digest "$T/mesh5.db" --degree 5)
cp "$T/cast.db" "$T/up.db"
bake "$T/up.db" up --workers 2 --order-window 4096 --degree 5
check "degree 5 from cached bits: exit code" "$?" 0
check "degree 5 from cached bits: the mesh's order" "$(field "$T/up.out" order_window)" 0
check "degree 5 from cached bits: no ray cast" "$(field "$T/up.out" rays)" 0
check "degree 5 from cached bits: the digest" "$(digest "$T/up.db" --degree 5)" "$REF5"

# --- every job computed twice -------------------------------------------------------------
bake "$T/twice.db" twice --workers 2 --order-window 4096 --verify-fraction 1
check "verify every job: exit code" "$?" 0
check "verify every job: all confirmed" "$(field "$T/twice.out" verified_jobs)" \
    "$(field "$T/twice.out" jobs)"
check "verify every job: none differ" "$(field "$T/twice.out" mismatches)" 0
check "verify every job: the digest" "$(digest "$T/twice.db")" "$REF"

# --- kill -9 mid-bake, then the same command -----------------------------------------------
KSET=(--mesh "$MESH" --degree 3 --workers 2 --order-window 4096)
timeout 300 "$C" bake "${KSET[@]}" --order-window 0 --cache "$T/kref.db" --quiet >/dev/null 2>&1
KREF=$("$C" cache digest --mesh "$MESH" --degree 3 --cache "$T/kref.db" 2>&1)
"$C" bake "${KSET[@]}" --cache "$T/kill.db" --quiet >"$T/kill.out" 2>"$T/kill.err" &
CP=$!
PIDS+=("$CP")
STARTED=no
for _ in $(seq 1 1200); do
    [ "$(chunks "$T/kill.db")" -ge 1 ] && { STARTED=yes; break; }
    kill -0 "$CP" 2>/dev/null || break
    sleep 0.05
done
kill -9 "$CP" 2>/dev/null
wait "$CP" 2>/dev/null
check "kill -9 mid-bake: a window was written first" "$STARTED" yes
check "kill -9 mid-bake: before the end" "$(grep -c '^bake:' "$T/kill.out")" 0
timeout 300 "$C" bake "${KSET[@]}" --cache "$T/kill.db" --quiet >"$T/kill2.out" 2>"$T/kill2.err"
check "resume: exit code" "$?" 0
check "resume: the digest" "$("$C" cache digest --mesh "$MESH" --degree 3 --cache "$T/kill.db" 2>&1)" \
    "$KREF"

# --- a bad window ----------------------------------------------------------------------------
"$C" bake "${SET[@]}" --cache "$T/bad.db" --order-window 100 >"$T/bad.out" 2>"$T/bad.err"
check "--order-window 100: exit code" "$?" 2
has "--order-window 100: named" "$T/bad.err" "order-window 100: not a multiple of 64"

echo "test_cast_order: $PASS passed, $FAIL failed"
[ "$FAIL" -eq 0 ]
