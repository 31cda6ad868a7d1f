#!/usr/bin/env bash
# bench_capacity.sh: what one coordinator can feed (prints figures; never passes or fails on
# time). One `prt-coordinator bake --workers 0 --bind tcp://127.0.0.1:PORT` and N worker
# processes of 1 thread started with `prt-worker --simulate` (each job answered at once with
# zeros of the right shape, no ray cast, so the coordinator is what is measured; every bake
# goes to a throw-away cache in a temporary directory). Before each busy bake a first
# coordinator on the same port keeps the workers busy while they start, until all are
# registered; it is then ended and the workers find the measured one in its place (they all
# connect again 4 s later, together). For
# each N of WORKERS, three bakes of the bunny (37,706 vertices, 1000 directions):
#  1. small_jobs: order 7, 1 vertex a job (37,706 jobs of 1 kB of results): jobs/s;
#  2. large_jobs: order 15, 32 vertices a job (1,179 jobs of 127 kB): result MB/s;
#  3. idle: order 7, 32 vertices a job, each worker sleeping 60 s on its jobs
#     (PRT_WORKER_JOB_DELAY_MS): the coordinator's CPU a second for N workers that only
#     heartbeat and hold leased jobs (2 each), over 10 s: the overhead per worker.
# A busy bake prints one line: capacity: workers= alive=FEWEST..MOST (registered during the
# steady part: from 10% to 90% of the vertices done, read from `status` every 0.25 s; on a
# small machine the last workers register late) phase= jobs= job_vertices= kb_per_job=
# jobs_per_s= result_mb_per_s= (both over the steady part) seconds= (the bake's own line,
# workers' registration included) coordinator_cpu_s= (all of the bake, loading included)
# coordinator_cpu_share= (its CPU seconds a wall second over the steady part: near 1.0 it
# saturates one core) coordinator_cpu_us_per_job= (its CPU over the jobs of the steady part:
# 1e6 / it is what one core of it can take) coordinator_peak_rss_mb= workers_cpu_s=
# workers_cpu_share= (the workers' CPU a wall second, steady part) heartbeats_per_s= (one a
# second from each worker, by the protocol; the coordinator answers them). The idle line:
# coordinator_cpu_ms_per_s= cpu_us_per_s_per_worker= heartbeats_per_s=.
# Workers connect from 127.0.0.2..127.0.0.5 (ZeroMQ's source address, tcp://SRC:0;DST:PORT)
# so that no address comes near the limit of 256 registrations from one (docs/operations.md).
# Usage: bench/bench_capacity.sh BUILD_DIR [DATA_DIR] (WORKERS="64 256" by default, RUNS=1:
# each N that many times).
set -eu
HERE=$(cd "$(dirname "$0")/.." && pwd)
BIN=${1:?usage: bench_capacity.sh BUILD_DIR [DATA_DIR]}
DATA=${2:-${PRT_DATA_DIR:-$HERE/data}}
MESH="$DATA/bunny00.off"
[ -f "$MESH" ] || { echo "bench_capacity.sh: $MESH is missing" >&2; exit 1; }
T=$(mktemp -d "${TMPDIR:-/tmp}/bench_capacity.XXXXXX")
trap 'rm -rf "$T"' EXIT
export TMPDIR="$T"
echo "machine: cores=$(nproc) (the workers and the coordinator share them)"
for run in $(seq "${RUNS:-1}"); do
    for n in ${WORKERS:-64 256}; do
        python3 "$HERE/bench/capacity_run.py" "$BIN" "$MESH" "$T" "$n"
    done
done
