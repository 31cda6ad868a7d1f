#!/usr/bin/env bash
# bench_farm.sh: figures of the farm (prints them; never passes or fails on time).
#  1. coordinator overhead: jobs per second through 2 local workers on near-empty jobs
#     (a 512 x 512 vertex grid, 1 direction, order 0, 64 vertices a job: 4,096 jobs, each
#     still decoded, checked and written to the cache), both net of mesh loading and net of
#     everything a bake costs once (the difference with the same grid in 64 jobs);
#  2. the bunny (order 7, 1000 directions): seconds and Mrays/s with 1 and 2 local workers,
#     and the parallel efficiency t1 / (2 t2);
#  3. the bunny's cache file size at order 7, and a bake at order 15 (seconds, size);
#  4. coefficients from cached bits: order 7 after an order-3 bake (no ray cast).
# Usage: bench/bench_farm.sh [BUILD_DIR (default build-rel)] [DATA_DIR (default data)]
set -eu
HERE=$(cd "$(dirname "$0")/.." && pwd)
BIN=${1:-$HERE/build-rel}
DATA=${2:-${PRT_DATA_DIR:-$HERE/data}}
C="$BIN/prt-coordinator"
T=$(mktemp -d "${TMPDIR:-/tmp}/bench_farm.XXXXXX")
trap 'rm -rf "$T"' EXIT
export TMPDIR="$T"
field() { sed -n "s/^bake: .*\b$2=\([^ ]*\).*/\1/p" "$1" | tail -1; }

python3 - "$T/grid.off" <<'PY'
import sys
n = 512
with open(sys.argv[1], "w") as f:
    f.write("OFF\n%d %d 0\n" % (n * n, 2 * (n - 1) * (n - 1)))
    for j in range(n):
        for i in range(n):
            f.write("%d %d 0\n" % (i, j))
    for j in range(n - 1):
        for i in range(n - 1):
            a = j * n + i
            f.write("3 %d %d %d\n3 %d %d %d\n" % (a, a + 1, a + n + 1, a, a + n + 1, a + n))
PY
"$C" bake --mesh "$T/grid.off" --directions 1 --degree 0 --job-vertices 64 --workers 2 \
    --cache "$T/empty.db" --quiet >"$T/empty.out"
# The same command again is a cache hit: it loads the mesh and reads the cache, and computes
# nothing; its time is taken off, so the figure is the farm's alone.
"$C" bake --mesh "$T/grid.off" --directions 1 --degree 0 --job-vertices 64 --workers 2 \
    --cache "$T/empty.db" --quiet >"$T/empty-hit.out"
J=$(field "$T/empty.out" jobs)
S=$(field "$T/empty.out" seconds)
H=$(field "$T/empty-hit.out" seconds)
echo "empty jobs: jobs=$J seconds=$S (of which $H loading and checking the cache)" \
     "jobs_per_s=$(python3 -c "print(round($J / max($S - $H, 1e-3)))")" \
     "(262,144-vertex grid, 1 direction, order 0, 64 vertices a job, 2 workers, cache writes included)"
# That figure still holds the workers' start, the SCENE and each worker's ray-casting build
# (a few tenths of a second on the grid). The same bake in 64 jobs of 4,096 vertices has all
# of these and the same vertices, so the difference of the two times is what the extra jobs
# cost: the farm's per-job overhead alone. A difference of two short times is noisy on a
# shared machine: each bake runs 5 times, interleaved, on fresh caches, and the fastest of
# each counts.
S=; SB=
for r in 1 2 3 4 5; do
    for k in 64 4096; do
        rm -f "$T"/rep.db*
        "$C" bake --mesh "$T/grid.off" --directions 1 --degree 0 --job-vertices $k --workers 2 \
            --cache "$T/rep.db" --quiet >"$T/rep.out"
        t=$(field "$T/rep.out" seconds)
        if [ $k = 64 ]; then S=$(python3 -c "print(min(${S:-1e9}, $t))"); JS=$(field "$T/rep.out" jobs)
        else SB=$(python3 -c "print(min(${SB:-1e9}, $t))"); JB=$(field "$T/rep.out" jobs); fi
    done
done
echo "empty jobs, per-job overhead: $JS jobs in $S s, $JB jobs in $SB s (fastest of 5 each):" \
     "jobs_per_s=$(python3 -c "print(round(($JS - $JB) / max($S - $SB, 1e-3)))")" \
     "(the extra jobs over the extra time; 64 vs 4,096 vertices a job, same grid)"

# Three bakes each with 1 and 2 workers, interleaved, on fresh caches; the fastest counts.
T1=; T2=
for r in 1 2 3; do
    for w in 1 2; do
        rm -f "$T/bunny$w.db"*
        "$C" bake --mesh "$DATA/bunny00.off" --workers "$w" --cache "$T/bunny$w.db" --quiet >"$T/bunny$w.out"
        echo "bunny, $w worker(s): $(tail -1 "$T/bunny$w.out")"
        t=$(field "$T/bunny$w.out" seconds)
        if [ $w = 1 ]; then T1=$(python3 -c "print(min(${T1:-1e9}, $t))")
        else T2=$(python3 -c "print(min(${T2:-1e9}, $t))"); fi
    done
done
echo "bunny parallel efficiency (t1 / (2 t2), fastest of 3 each: $T1 s, $T2 s):" \
     "$(python3 -c "print('%.2f' % ($T1 / (2 * $T2)))")"

size_mb() { python3 -c "import os,sys; print('%.1f' % (sum(os.path.getsize(f) for f in sys.argv[1:] if os.path.exists(f)) / 1e6))" "$@"; }
echo "bunny cache at order 7: file_mb=$(size_mb "$T/bunny2.db") (with its -wal: $(size_mb "$T/bunny2.db" "$T/bunny2.db-wal"))"

"$C" bake --mesh "$DATA/bunny00.off" --workers 2 --degree 15 --cache "$T/o15.db" --quiet >"$T/o15.out"
echo "bunny, order 15 (coefficients to degree 30, 961 a vertex), 2 workers: $(tail -1 "$T/o15.out") file_mb=$(size_mb "$T/o15.db")"

"$C" bake --mesh "$DATA/bunny00.off" --workers 2 --degree 3 --cache "$T/up.db" --quiet >"$T/up3.out"
"$C" bake --mesh "$DATA/bunny00.off" --workers 2 --degree 7 --cache "$T/up.db" --quiet >"$T/up7.out"
echo "bunny, order 7 from the bits of an order-3 bake (coefficients only), 2 workers: $(tail -1 "$T/up7.out")"
