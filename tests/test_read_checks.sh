#!/usr/bin/env bash
# test_read_checks.sh: the commands that read the coefficients after their bake (render,
# export) find a corrupt chunk where they read it, with real workers and SQLite files:
#  - their reuse check only lists the chunks of complete coefficients; a byte flipped inside
#    one that the command then reads is named, every chunk is checked, the corrupt one
#    computed again, and the output is the clean cache's, byte for byte;
#  - --verify checks every chunk before the read, as a bake does;
#  - a render that sees few of the mesh's vertices keeps their coefficients as one `seen`
#    artifact and the next render of that camera reads only it, with the same image; a
#    corrupt seen chunk is named, the rows read from the mesh's chunks again and the chunk
#    put again; coefficient chunks damaged after that are not read by such a relight;
#  - `cache rm --kind KIND | KEY` deletes artifacts (checked first: a key must name one), and
#    the next render computes them again, with the same image.
# Usage: test_read_checks.sh BUILD_DIR (PRT_DATA_DIR in the environment).
set -u
BIN=${1:?usage: test_read_checks.sh BUILD_DIR}
DATA=${PRT_DATA_DIR:?PRT_DATA_DIR is not set}
C="$BIN/prt-coordinator"
MESH="$DATA/bunny00.off"
[ -f "$MESH" ] || { echo "skip: $MESH missing"; exit 77; }
. "$(dirname "$0")/shell_lib.sh" test_read_checks
hasnt() { if grep -q -- "$3" "$2"; then bad "$1 ('$3' in $2)"; else ok "$1"; fi; }
SET=(--mesh "$MESH" --directions 128 --degree 3 --workers 2 --quiet)
# render CACHE OUT ENV SIZE [options]: its stdout and stderr beside OUT.
render() {
    local db=$1 out=$2 env=$3 size=$4
    shift 4
    timeout 300 "$C" render "${SET[@]}" --cache "$db" --env "$DATA/$env.exr" --width "$size" \
        --height "$size" --out "$out.exr" "$@" >"$out.out" 2>"$out.err"
}
digest() { "$C" cache digest "${SET[@]}" --cache "$1" 2>&1; }
same() { if cmp -s "$2" "$3"; then ok "$1"; else bad "$1 ($2 and $3 differ)"; fi; }

timeout 300 "$C" bake "${SET[@]}" --cache "$T/clean.db" >"$T/bake.out" 2>&1
check "clean bake: exit code" "$?" 0
REF=$(digest "$T/clean.db")
JOBS=$(field "$T/bake.out" jobs)

# --- a render at 512 x 512 (it sees 40% of the vertices, in every chunk) ------------------
cp "$T/clean.db" "$T/r.db"
render "$T/r.db" "$T/clean" forest 512
check "clean render: exit code" "$?" 0
has "clean render: bake reused" "$T/clean.out" "stage bake+trace .* reused_jobs=$JOBS "
hasnt "clean render: no seen artifact where it does not pay" "$T/clean.out" "seen artifact"
cp "$T/r.db" "$T/flip.db"
flip "$T/flip.db" transfer 5
render "$T/flip.db" "$T/flip" forest 512
check "corrupt chunk read by render: exit code" "$?" 0
has "corrupt chunk read by render: named where it is read" "$T/flip.err" \
    "render: .*chunk 5 of artifact .* is corrupt.*; checking every chunk of the bake"
has "corrupt chunk read by render: computed again" "$T/flip.err" \
    "chunk 5 of artifact .* is corrupt (.*); computing it again"
has "corrupt chunk read by render: one job computed" "$T/flip.out" \
    "stage bake+trace .* reused_jobs=$((JOBS - 1)) "
same "corrupt chunk read by render: the clean image" "$T/clean.exr" "$T/flip.exr"
check "corrupt chunk read by render: the clean digest" "$(digest "$T/flip.db")" "$REF"
cp "$T/r.db" "$T/verify.db"
flip "$T/verify.db" transfer 9
render "$T/verify.db" "$T/verify" forest 512 --verify
check "render --verify: exit code" "$?" 0
has "render --verify: the chunk found by the reuse check" "$T/verify.err" \
    "chunk 9 of artifact .* is corrupt (.*); computing it again"
hasnt "render --verify: not by the read" "$T/verify.err" "checking every chunk"
same "render --verify: the clean image" "$T/clean.exr" "$T/verify.exr"

# --- export reads every chunk ---------------------------------------------------------------
EXPORT=(--format ply --env "$DATA/courtyard.exr")
mkdir "$T/e1" "$T/e2" # one file name: the .ply names its sidecar
timeout 300 "$C" export "${SET[@]}" "${EXPORT[@]}" --cache "$T/clean.db" --out "$T/e1/d.ply" \
    >"$T/export.out" 2>&1
check "clean export: exit code" "$?" 0
cp "$T/clean.db" "$T/export.db"
flip "$T/export.db" transfer 300
timeout 300 "$C" export "${SET[@]}" "${EXPORT[@]}" --cache "$T/export.db" --out "$T/e2/d.ply" \
    >"$T/export2.out" 2>"$T/export2.err"
check "corrupt chunk read by export: exit code" "$?" 0
has "corrupt chunk read by export: named, computed again" "$T/export2.err" \
    "chunk 300 of artifact .* is corrupt (.*); computing it again"
same "corrupt chunk read by export: the clean file" "$T/e1/d.ply" "$T/e2/d.ply"
same "corrupt chunk read by export: the clean sidecar" "$T/e1/d.ply.json" "$T/e2/d.ply.json"

# --- a render at 32 x 32 sees 2% of the vertices: their rows kept as one artifact ---------
cp "$T/clean.db" "$T/seen.db"
render "$T/seen.db" "$T/s1" forest 32
check "small render: exit code" "$?" 0
has "small render: the seen rows kept" "$T/s1.out" "read from the cache chunk by chunk and kept as one seen artifact"
"$C" cache ls --cache "$T/seen.db" >"$T/ls.out" 2>&1
has "small render: a complete seen artifact" "$T/ls.out" "^seen .* chunks=\([0-9]*\)/\1 "
render "$T/seen.db" "$T/s2" city 32
check "relight: exit code" "$?" 0
has "relight: the seen artifact read" "$T/s2.out" "read from the cache as one seen artifact"
render "$T/clean.db" "$T/s2ref" city 32 # no seen artifact: from the chunks
same "relight from the seen artifact: the image from the chunks" "$T/s2ref.exr" "$T/s2.exr"
cp "$T/seen.db" "$T/seenflip.db"
flip "$T/seenflip.db" seen 0
render "$T/seenflip.db" "$T/s3" city 32
check "corrupt seen chunk: exit code" "$?" 0
has "corrupt seen chunk: named" "$T/s3.err" \
    "render: the seen vertices' coefficients: .*chunk 0 .*; reading them from the mesh's chunks"
same "corrupt seen chunk: the same image" "$T/s2ref.exr" "$T/s3.exr"
render "$T/seenflip.db" "$T/s4" city 32
has "corrupt seen chunk: put again, read next time" "$T/s4.out" "read from the cache as one seen artifact"
hasnt "corrupt seen chunk: no message next time" "$T/s4.err" "seen"
for i in 0 100 200 300 400 500; do flip "$T/seen.db" transfer $i; done
render "$T/seen.db" "$T/s5" city 32
check "relight over damaged coefficient chunks: exit code" "$?" 0
same "relight over damaged coefficient chunks: only the seen artifact read" "$T/s2ref.exr" \
    "$T/s5.exr"
check "relight over damaged coefficient chunks: nothing on stderr" "$(wc -c <"$T/s5.err")" 0

# --- cache rm: the seen rows (or any artifact) deleted, computed again when needed ---------
n_before=$("$C" cache ls --cache "$T/seenflip.db" | wc -l)
"$C" cache rm --cache "$T/seenflip.db" >"$T/rm0.out" 2>"$T/rm0.err"
check "cache rm without a selector: exit code" "$?" 2
has "cache rm without a selector: says what to name" "$T/rm0.err" "name what to delete"
"$C" cache rm --cache "$T/seenflip.db" xyz >"$T/rm0.out" 2>"$T/rm0.err"
check "cache rm of a word that is not a key: exit code" "$?" 2
"$C" cache rm --cache "$T/seenflip.db" --kind seen 00000000 >"$T/rm1.out" 2>"$T/rm1.err"
check "cache rm of a key that names nothing: exit code" "$?" 1
has "cache rm of a key that names nothing: said" "$T/rm1.err" "key 00000000 matches 0 artifacts, not one (nothing deleted)"
check "cache rm of a key that names nothing: nothing deleted" \
    "$("$C" cache ls --cache "$T/seenflip.db" | wc -l)" "$n_before"
"$C" cache rm --cache "$T/seenflip.db" --kind seen >"$T/rm2.out" 2>&1
check "cache rm --kind seen: exit code" "$?" 0
has "cache rm --kind seen: the artifact named" "$T/rm2.out" "^rm: seen [0-9a-f]\{64\} chunks=[1-9][0-9]* bytes="
has "cache rm --kind seen: the total" "$T/rm2.out" "^rm: artifacts=1 chunks="
"$C" cache ls --cache "$T/seenflip.db" >"$T/ls2.out" 2>&1
hasnt "cache rm --kind seen: gone from ls" "$T/ls2.out" "^seen "
TRACE=$(sed -n 's/^trace *\([0-9a-f]\{12\}\).* size=32x32 .*/\1/p' "$T/ls2.out")
"$C" cache rm --cache "$T/seenflip.db" "$TRACE" >"$T/rm3.out" 2>&1
check "cache rm KEY: exit code" "$?" 0
has "cache rm KEY: the trace named" "$T/rm3.out" "^rm: trace $TRACE"
render "$T/seenflip.db" "$T/s6" city 32
check "render after cache rm: exit code" "$?" 0
has "render after cache rm: the trace computed again" "$T/s6.out" "reused_trace_jobs=0 "
has "render after cache rm: the seen rows kept again" "$T/s6.out" "kept as one seen artifact"
same "render after cache rm: the same image" "$T/s2ref.exr" "$T/s6.exr"

echo "passed=$PASS failed=$FAIL"
[ "$FAIL" -eq 0 ]
