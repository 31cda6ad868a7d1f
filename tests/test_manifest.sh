#!/usr/bin/env bash
# test_manifest.sh: bake --manifest, a batch of assets through one farm and one cache:
#  - the three real meshes and one written here (one line with settings of its own, the
#    others with the command line's): bake: lines largest first, each asset's digest equal
#    to its own single bake's, a batch: line that sums them;
#  - the same batch again: every asset a cache hit;
#  - with slow jobs, a remote worker and a local one: `status` shows "asset 2 of 4" and the
#    remote worker registered once (still the same connection on the second asset); kill -9
#    of the coordinator there, the same command again: the first asset reused whole, the
#    interrupted one resumed from its chunks, every digest equal;
#  - assets of equal vertex counts go in the manifest's order;
#  - bad manifests (unknown key, missing mesh, bad value, a key of the whole batch, no
#    mesh): exit code 2 and one line naming the file and the line, before any work.
# Usage: test_manifest.sh BUILD_DIR (PRT_DATA_DIR in the environment).
set -u
BIN=${1:?usage: test_manifest.sh BUILD_DIR}
DATA=${PRT_DATA_DIR:?PRT_DATA_DIR is not set}
. "$(dirname "$0")/shell_lib.sh" test_manifest
C="$BIN/prt-coordinator"
W="$BIN/prt-worker"
for m in bunny00.off armadillo.off ChineseDragon-10kv.off; do
    [ -r "$DATA/$m" ] || { echo "skipped: $DATA/$m is missing"; exit 77; }
done
SET=(--directions 128 --degree 3)
digest() { "$C" cache digest --cache "$1" --mesh "$2" "${@:3}" 2>&1; }
# The field $2 of the bake: line of asset mesh $3 in output $1.
afield() { grep "^bake: .* mesh=$3\$" "$1" | sed -n "s/^bake: .*\b$2=\([^ ]*\).*/\1/p" | tail -1; }

# A small mesh of our own: a bumpy 15 x 15 height field (225 vertices).
mkdir -p "$T/assets"
python3 - "$T/assets/bumps.off" <<'EOF'
import math, sys
N = 15
v = [(x / 7.0 - 1, 0.3 * math.sin(3.0 * x / 7.0) * math.cos(2.0 * z / 7.0), z / 7.0 - 1)
     for z in range(N) for x in range(N)]
f = []
for z in range(N - 1):
    for x in range(N - 1):
        a = z * N + x
        f += [(a, a + N, a + 1), (a + 1, a + N, a + N + 1)]
with open(sys.argv[1], "w") as out:
    out.write("OFF\n%d %d 0\n" % (len(v), len(f)))
    out.writelines("%.6f %.6f %.6f\n" % p for p in v)
    out.writelines("3 %d %d %d\n" % t for t in f)
EOF
BUMPS="$T/assets/bumps.off"
BUNNY="$DATA/bunny00.off"
ARMA="$DATA/armadillo.off"
DRAGON="$DATA/ChineseDragon-10kv.off"
DRAGON_SET=(--directions 64 --degree 2)
cat >"$T/assets/batch.txt" <<EOF
# the batch of this test: the command line gives --directions 128 --degree 3
mesh=bumps.off                       # relative to this file's folder
mesh=$DRAGON directions=64 order=2  # settings of its own

mesh=$BUNNY
  mesh=$ARMA
EOF
MANIFEST="$T/assets/batch.txt"

# --- each asset alone: the digests to match ----------------------------------------------
declare -A REF
for m in "$BUMPS" "$DRAGON" "$BUNNY" "$ARMA"; do
    s=("${SET[@]}")
    [ "$m" = "$DRAGON" ] && s=("${DRAGON_SET[@]}")
    "$C" bake --mesh "$m" --cache "$T/single.db" "${s[@]}" --workers 2 --quiet >"$T/single.out" 2>&1
    check "single bake of $(basename "$m"): exit code" "$?" 0
    REF[$m]=$(digest "$T/single.db" "$m" "${s[@]}")
done
check "single digests: two artifacts each" \
    "$(for m in "${!REF[@]}"; do echo "${REF[$m]}"; done | grep -cE '^(occlusion|transfer) +[0-9a-f]{64} [0-9a-f]{64}$')" 8

# Checks every asset's digest in cache $1 against its single bake's ($2 names the case).
check_digests() {
    for m in "$BUMPS" "$DRAGON" "$BUNNY" "$ARMA"; do
        s=("${SET[@]}")
        [ "$m" = "$DRAGON" ] && s=("${DRAGON_SET[@]}")
        check "$2: digest of $(basename "$m") = its single bake's" "$(digest "$1" "$m" "${s[@]}")" "${REF[$m]}"
    done
}

# --- the batch through one farm -------------------------------------------------------------
"$C" bake --manifest "$MANIFEST" --cache "$T/batch.db" "${SET[@]}" --workers 2 --quiet \
    >"$T/batch.out" 2>"$T/batch.err"
check "batch: exit code" "$?" 0
check "batch: a bake: line per asset" "$(grep -c '^bake: ' "$T/batch.out")" 4
check "batch: largest first" "$(sed -n 's/^bake: .* mesh=\(.*\)$/\1/p' "$T/batch.out" | xargs -n1 basename | tr '\n' ' ')" \
    "bunny00.off armadillo.off ChineseDragon-10kv.off bumps.off "
check "batch: assets numbered" "$(sed -n 's/^bake: .* asset=\([0-9]*\) .*/\1/p' "$T/batch.out" | tr '\n' ' ')" "1 2 3 4 "
check "batch: the batch: line last" "$(tail -1 "$T/batch.out" | cut -d' ' -f1-3)" "batch: assets=4 baked=4"
check "batch: vertices summed" "$(sed -n 's/^batch: .*\bvertices=\([0-9]*\).*/\1/p' "$T/batch.out")" \
    "$((37706 + 26002 + 10000 + 225))"
JOBS=0
for m in "$BUNNY" "$ARMA" "$DRAGON" "$BUMPS"; do JOBS=$((JOBS + $(afield "$T/batch.out" jobs "$m"))); done
check "batch: jobs summed" "$(sed -n 's/^batch: .*\bjobs=\([0-9]*\).*/\1/p' "$T/batch.out")" "$JOBS"
check "batch: nothing reused" "$(sed -n 's/^batch: .*\breused_jobs=\([0-9]*\).*/\1/p' "$T/batch.out")" 0
check "batch: the workers of the first asset serve the last" "$(afield "$T/batch.out" workers "$BUMPS")" 2
check_digests "$T/batch.db" "batch"

"$C" bake --manifest "$MANIFEST" --cache "$T/batch.db" "${SET[@]}" --workers 2 --quiet \
    >"$T/again.out" 2>"$T/again.err"
check "batch again: exit code" "$?" 0
check "batch again: every job reused" \
    "$(sed -n 's/^batch: .*\breused_jobs=\([0-9]*\).*/\1/p' "$T/again.out")" "$JOBS"
check "batch again: no ray cast" "$(sed -n 's/^batch: .*\brays=\([0-9]*\).*/\1/p' "$T/again.out")" 0

# --- slow jobs, a remote worker; status mid-batch; kill -9 of the coordinator; resume ----
PORT=$(free_port)
RUN=(bake --manifest "$MANIFEST" --cache "$T/kill.db" "${SET[@]}" --workers 1
     --bind "tcp://127.0.0.1:$PORT" --status "ipc://$T/status")
PRT_WORKER_JOB_DELAY_MS=100 "$W" --connect "tcp://127.0.0.1:$PORT" --threads 1 2>"$T/remote.err" &
RW=$!
PIDS+=("$RW")
PRT_WORKER_JOB_DELAY_MS=100 "$C" "${RUN[@]}" >"$T/kill.out" 2>"$T/kill.err" &
CP=$!
PIDS+=("$CP")
# Waits until status shows the second asset with 10 of its jobs done (SEEN=yes).
SEEN=""
for _ in $(seq 1 1200); do
    "$C" status --connect "ipc://$T/status" >"$T/status.out" 2>/dev/null
    DONE=$(sed -n 's/^jobs: \([0-9]*\)\/.*/\1/p' "$T/status.out")
    grep -q '^batch: asset 2 of 4: ' "$T/status.out" && [ "${DONE:-0}" -ge 10 ] && { SEEN=yes; break; }
    kill -0 "$CP" 2>/dev/null || break
    sleep 0.1
done
check "status: shows asset 2 of 4 while it bakes" "$SEEN" yes
check "status: its stage" "$(grep -c '^stage: baking' "$T/status.out")" 1
check "status: the second asset is the armadillo" "$(grep -c "^batch: asset 2 of 4: $ARMA\$" "$T/status.out")" 1
check "status: two workers, both alive" "$(grep -c '^  worker ' "$T/status.out")/$(grep -c '^  worker .* alive$' "$T/status.out")" 2/2
check "status: the remote worker still on its first connection" "$(grep -c "^  worker $RW@.* alive\$" "$T/status.out")" 1
kill -9 "$CP"
wait "$CP" 2>/dev/null
check "kill -9: the first asset was done, the second begun" "$(grep -c '^bake: ' "$T/kill.out")" 1
"$C" "${RUN[@]}" --quiet >"$T/resume.out" 2>"$T/resume.err"
check "resume: exit code" "$?" 0
check "resume: the first asset reused whole" "$(afield "$T/resume.out" reused_jobs "$BUNNY")" \
    "$(afield "$T/resume.out" jobs "$BUNNY")"
R2=$(afield "$T/resume.out" reused_jobs "$ARMA")
check "resume: the interrupted asset resumed from its chunks" \
    "$([ "${R2:-0}" -gt 0 ] && [ "${R2:-0}" -lt "$(afield "$T/resume.out" jobs "$ARMA")" ] && echo yes)" yes
check "resume: the others baked" "$(afield "$T/resume.out" reused_jobs "$BUMPS")" 0
check_digests "$T/kill.db" "resume"
kill "$RW" 2>/dev/null
wait "$RW" 2>/dev/null

# --- equal vertex counts: the manifest's order ---------------------------------------------
cp "$BUMPS" "$T/assets/bumps2.off"
printf 'mesh=bumps2.off\nmesh=bumps.off directions=32\n' >"$T/assets/tie.txt"
"$C" bake --manifest "$T/assets/tie.txt" --cache "$T/tie.db" "${SET[@]}" --workers 1 --quiet >"$T/tie.out" 2>&1
check "ties: exit code" "$?" 0
check "ties: the manifest's order" "$(sed -n 's/^bake: .* mesh=.*\/\(.*\)$/\1/p' "$T/tie.out" | tr '\n' ' ')" "bumps2.off bumps.off "

# --- bad manifests: one line naming the file and the line, exit 2, no work -----------------
bad_manifest() { # name, manifest text, expected message (grep -F)
    printf '%s\n' "$2" >"$T/assets/bad.txt"
    rm -f "$T/bad.db"
    "$C" bake --manifest "$T/assets/bad.txt" --cache "$T/bad.db" --workers 1 >"$T/bad.out" 2>"$T/bad.err"
    check "$1: exit code" "$?" 2
    check "$1: one line" "$(wc -l <"$T/bad.err")" 1
    check "$1: the message" "$(grep -cF "prt-coordinator bake: $T/assets/bad.txt:$3" "$T/bad.err")" 1
    check "$1: no work (no cache file)" "$([ -e "$T/bad.db" ] && echo made || echo none)" none
}
bad_manifest "unknown key" "mesh=bumps.off
mesh=bumps.off oder=3" "2: unknown key 'oder'"
bad_manifest "missing mesh" "mesh=bumps.off
# a comment

mesh=nothing.off" "4: mesh=$T/assets/nothing.off: No such file or directory"
bad_manifest "bad value" "mesh=bumps.off directions=many" "1: directions: 'many' is not an integer"
bad_manifest "out of range" "mesh=bumps.off degree=99" "1: degree: 99 is out of range"
bad_manifest "a key of the whole batch" "mesh=bumps.off cache=x.db" "1: cache is the whole batch's"
bad_manifest "no mesh" "directions=64" "1: no mesh=PATH"
bad_manifest "not key=value" "mesh=bumps.off fast" "1: 'fast' is not key=value"
printf 'OFF\n3 1 0\n0 0 0\n' >"$T/assets/broken.off"
bad_manifest "a mesh that does not load" "mesh=bumps.off
mesh=broken.off" "2: "
printf '# nothing\n' >"$T/assets/empty.txt"
"$C" bake --manifest "$T/assets/empty.txt" --cache "$T/bad.db" >/dev/null 2>"$T/bad.err"
check "empty manifest: exit code" "$?" 2
check "empty manifest: the message" "$(grep -c 'empty.txt: no asset' "$T/bad.err")" 1
"$C" bake --manifest "$MANIFEST" --mesh "$BUMPS" >/dev/null 2>"$T/bad.err"
check "--mesh with --manifest: exit code" "$?" 2

echo "test_manifest: $PASS passed, $FAIL failed"
[ "$FAIL" -eq 0 ]
