#!/usr/bin/env bash
# test_cache_heal.sh: a plain bake heals a damaged cache, with real processes and SQLite files.
#  - a byte flipped inside a stored chunk's blob (occlusion bits, then coefficients): the
#    next bake exits 0, names the bad chunk on stderr, computes its job again (not counted as
#    reused), and the cache's digest is the clean bake's; `render` works from it;
#  - a cache file overwritten with garbage, cut to half its length, or an SQLite file of
#    another schema: set aside as FILE.corrupt-N with a one-line message, a new bake, the
#    clean digest;
#  - a page of the file damaged (the chunk table's interior root, a leaf, a freelist page that
#    only a write reads): the file is set aside with a message, the chunks that still read
#    sound are copied into the new cache (reused), the rest computed: the clean digest;
#  - a cache of schema version 2 is still refused ("re-bake"), and left where it is.
# Usage: test_cache_heal.sh BUILD_DIR (PRT_DATA_DIR in the environment).
set -u
BIN=${1:?usage: test_cache_heal.sh BUILD_DIR}
DATA=${PRT_DATA_DIR:?PRT_DATA_DIR is not set}
C="$BIN/prt-coordinator"
MESH="$DATA/bunny00.off"
[ -f "$MESH" ] || { echo "skip: $MESH missing"; exit 77; }
. "$(dirname "$0")/shell_lib.sh" test_cache_heal
SET=(--mesh "$MESH" --directions 128 --degree 3)
bake() { timeout 300 "$C" bake "${SET[@]}" --cache "$1" --workers 2 --quiet >"$2.out" 2>"$2.err"; }
digest() { "$C" cache digest "${SET[@]}" --cache "$1" 2>&1; }

bake "$T/clean.db" "$T/clean"
check "clean bake: exit code" "$?" 0
REF=$(digest "$T/clean.db")
JOBS=$(field "$T/clean.out" jobs)
case "$REF" in *[0-9a-f][0-9a-f][0-9a-f][0-9a-f][0-9a-f][0-9a-f][0-9a-f]*) ok "clean digest: $REF" ;;
    *) bad "clean digest: $REF" ;; esac

# --- a flipped byte in a chunk: named, computed again, the clean digest --------------------
for kind in occlusion transfer; do
    cp "$T/clean.db" "$T/$kind.db"
    flip "$T/$kind.db" "$kind" 5
    bake "$T/$kind.db" "$T/$kind"
    check "$kind chunk flipped: bake exit code" "$?" 0
    has "$kind chunk flipped: the bad chunk named" "$T/$kind.err" "chunk 5 of artifact .* is corrupt"
    check "$kind chunk flipped: one job computed again" "$(field "$T/$kind.out" reused_jobs)" \
        "$((JOBS - 1))"
    check "$kind chunk flipped: digest of the clean bake" "$(digest "$T/$kind.db")" "$REF"
done
timeout 300 "$C" render --mesh "$MESH" --directions 128 --order 3 --cache "$T/transfer.db" \
    --workers 2 --quiet --env "$DATA/courtyard.exr" --width 32 --height 32 \
    --out "$T/r.exr" >"$T/r.out" 2>"$T/r.err"
check "render from the healed cache: exit code" "$?" 0
[ -s "$T/r.exr" ] && ok "render from the healed cache: an image" || bad "render: no image"

# --- a malformed file: set aside, a new bake ------------------------------------------------
head -c 200000 /dev/urandom >"$T/garbage.db"
cp "$T/clean.db" "$T/cut.db"
truncate -s $(($(stat -c %s "$T/clean.db") / 2)) "$T/cut.db"
python3 -c 'import sqlite3, sys
db = sqlite3.connect(sys.argv[1]); db.execute("create table notes (x)"); db.commit()' \
    "$T/other.db"
for name in garbage cut other; do
    bake "$T/$name.db" "$T/$name"
    check "$name cache file: bake exit code" "$?" 0
    has "$name cache file: set aside with a message" "$T/$name.err" \
        "set aside as $T/$name.db.corrupt-1, a new cache started"
    [ -f "$T/$name.db.corrupt-1" ] && ok "$name cache file: kept aside" || bad "$name: not kept"
    check "$name cache file: one line on stderr" "$(wc -l <"$T/$name.err")" 1
    check "$name cache file: digest of the clean bake" "$(digest "$T/$name.db")" "$REF"
done
head -c 1000 /dev/urandom >"$T/garbage.db"
bake "$T/garbage.db" "$T/garbage2"
has "a second damaged file: the next free name" "$T/garbage2.err" "set aside as .*garbage.db.corrupt-2"

# --- a damaged B-tree page, found while reading or writing: set aside, what reads kept ------
# The chunk table's root (an interior page) and its middle leaf, as SQLite's dbstat sees them.
pages() {
    python3 - "$1" <<'EOF'
import sqlite3, sys
db = sqlite3.connect(sys.argv[1])
inner = db.execute("select min(pageno) from dbstat where name = 'chunk' and pagetype = 'internal'").fetchone()[0]
leaves = [r[0] for r in db.execute("select pageno from dbstat where name = 'chunk' and pagetype = 'leaf' order by pageno")]
print(inner, leaves[len(leaves) // 2])
EOF
}
# Writes 0xff over the first 64 bytes of page PAGE (the file's 8 KiB pages, from 1).
smash() { python3 -c 'import sys
f = open(sys.argv[1], "r+b"); f.seek((int(sys.argv[2]) - 1) * 8192); f.write(b"\xff" * 64)' "$1" "$2"; }
read -r INNER LEAF <<<"$(pages "$T/clean.db")"
cp "$T/clean.db" "$T/inner.db"
smash "$T/inner.db" "$INNER"
cp "$T/clean.db" "$T/leaf.db"
smash "$T/leaf.db" "$LEAF"
# A freelist trunk page damaged: the reads pass, the first write of a recomputed chunk fails.
cp "$T/clean.db" "$T/free.db"
python3 - "$T/free.db" <<'EOF'
import sqlite3, struct, sys
db = sqlite3.connect(sys.argv[1])
db.execute("delete from chunk where idx >= 50")
db.commit()
db.close()
f = open(sys.argv[1], "r+b")
f.seek(32)
trunk = struct.unpack(">I", f.read(4))[0]
f.seek((trunk - 1) * 8192)
f.write(b"\xff" * 8)
EOF
for name in inner leaf free; do
    bake "$T/$name.db" "$T/$name"
    check "$name page damaged: bake exit code" "$?" 0
    has "$name page damaged: set aside with a message" "$T/$name.err" \
        "$T/$name.db is malformed (.*database disk image is malformed); set aside as $T/$name.db.corrupt-1, a new cache started"
    [ -f "$T/$name.db.corrupt-1" ] && ok "$name page damaged: kept aside" || bad "$name: not kept"
    check "$name page damaged: digest of the clean bake" "$(digest "$T/$name.db")" "$REF"
done
check "interior page: nothing read, every job computed" "$(field "$T/inner.out" reused_jobs)" 0
has "leaf page: the sound chunks copied" "$T/leaf.err" "a new cache started with the [0-9]* sound chunks it held"
R=$(field "$T/leaf.out" reused_jobs)
[ "${R:-0}" -gt 0 ] && [ "${R:-0}" -lt "$JOBS" ] && ok "leaf page: $R of $JOBS jobs reused" ||
    bad "leaf page: reused_jobs=$R of $JOBS"
has "freelist page: found by a write" "$T/free.err" "(cannot store a chunk: database disk image is malformed)"
R=$(field "$T/free.out" reused_jobs)
[ "${R:-0}" -gt 0 ] && [ "${R:-0}" -lt "$JOBS" ] && ok "freelist page: $R of $JOBS jobs reused" ||
    bad "freelist page: reused_jobs=$R of $JOBS"

# --- an older schema is refused, not set aside ----------------------------------------------
python3 -c 'import sqlite3, sys
db = sqlite3.connect(sys.argv[1])
db.execute("create table meta (name text primary key not null, value text not null)")
db.execute("insert into meta values (\"format\", \"prtfarm cache\"), (\"schema_version\", \"2\")")
db.commit()' "$T/v2.db"
bake "$T/v2.db" "$T/v2"
check "schema 2: bake exit code" "$?" 1
has "schema 2: refused with the advice" "$T/v2.err" "re-bake"
[ ! -e "$T/v2.db.corrupt-1" ] && ok "schema 2: left where it is" || bad "schema 2: set aside"

echo "$PASS passed, $FAIL failed"
[ "$FAIL" -eq 0 ]
