#!/usr/bin/env bash
# prt-bake.sbatch: one Slurm job that bakes a mesh with prtfarm: the coordinator on the
# first allocated node, one prt-worker on every allocated CPU (of every allocated node).
#
#   sbatch -n 64 --export=ALL,PRT_MESH=/shared/bunny.off,PRT_CACHE=/shared/bunny.db \
#          deploy/slurm/prt-bake.sbatch
#   sbatch -n 64 --export=ALL,PRT_MANIFEST=/shared/assets.txt,PRT_CACHE=/shared/assets.db \
#          deploy/slurm/prt-bake.sbatch      (a batch: bake --manifest, one set of workers)
#
# Mechanism, and why: the batch script itself runs the coordinator (Slurm runs a batch
# script on the first node of the allocation), and one `srun` step runs the workers, one
# task per allocated CPU, in the background. Not a heterogeneous job: that needs at least
# two nodes (on one node both components stay pending forever) and only starts through the
# backfill scheduler. Not `srun --multi-prog` / branching on SLURM_PROCID: that would spend
# a whole task slot (a CPU) on the coordinator, which mostly waits, and would make the
# coordinator's end depend on a step's other tasks. This way the coordinator's exit code is
# the job's exit code, and the workers are one step the script can stop as a whole.
#
# Stopping the workers: the coordinator sends STOP only to the workers of its own local
# pool; remote workers would keep reconnecting (with backoff) after it exits. So when the
# coordinator returns, the script sends SIGTERM to the worker step's srun, which cancels the
# step ("srun: forcing job termination": Slurm kills every task; workers are stateless, so
# nothing is lost), waits up to PRT_STOP_SECONDS for srun to end, then SIGKILLs it. Last
# resort: the batch script's exit ends the job, and Slurm kills every step still running.
# Nothing depends on the workers noticing anything by themselves. A cancelled, preempted
# or requeued job gets SIGTERM on every process (workers exit at once, the coordinator
# stops after committing what it has); the trap below passes it on, and the script ends.
#
# Resuming: `#SBATCH --requeue` lets Slurm requeue a preempted job or a failed node's job;
# the rerun (SLURM_RESTART_COUNT=1, 2, ...) runs the same bake on the same cache, and a bake
# computes only what the cache does not hold yet. The output file is appended to.
#
# Settings (environment variables; pass them with sbatch --export=ALL,NAME=VALUE,... or set
# them before sbatch, which exports the environment by default):
#   PRT_BIN         folder of prt-coordinator and prt-worker (default: the folder of
#                   prt-coordinator on PATH)
#   PRT_MESH        the mesh (on a file system every node sees) ...
#   PRT_MANIFEST    ... or a manifest of meshes (bake --manifest, docs/operations.md); one
#                   of the two is required
#   PRT_CACHE       the SQLite cache (default: prt-cache.db in the submission folder);
#                   on a file system the coordinator's node sees, the same across reruns
#   PRT_KEYS        the CURVE key folder on a shared file system (default: ~/.prtfarm/keys)
#   PRT_PORT        TCP port the coordinator binds (default: 20000 + job id % 10000, so
#                   that two jobs on one node do not clash)
#   PRT_HOST        address the workers connect to (default: the NodeAddr Slurm has for
#                   the first node, else its host name)
#   PRT_DIRECTIONS  size of the direction set (default 1000; a manifest's lines may differ)
#   PRT_ORDER       SH degree L (default 7; the coefficients go to 2L; likewise)
#   PRT_EXTRA       more bake flags, split on blanks (e.g. "--job-vertices 256 --verify")
#   PRT_STOP_SECONDS how long workers get to exit after the coordinator (default 10)
#
# Key folder PRT_KEYS, made once (prt-coordinator keygen NAME writes NAME, the public key,
# and NAME_secret, mode 0600):
#   mkdir -p "$PRT_KEYS/allow" && cd "$PRT_KEYS" && prt-coordinator keygen coordinator \
#     && prt-coordinator keygen worker && cp worker allow/ && chmod 700 "$PRT_KEYS"
# giving
#   coordinator         the coordinator's public key    (workers: --curve-server)
#   coordinator_secret  the coordinator's key pair      (coordinator: --curve-secret)
#   worker              the workers' public key
#   worker_secret       the workers' key pair (all workers share it; --curve-secret)
#   allow/worker        public keys admitted            (coordinator: --curve-allow)
# The bind is CURVE encrypted and authenticated: only a worker holding a key pair whose
# public key is in allow/ gets the scene and jobs.
#
# The coordinator binds tcp://0.0.0.0:PRT_PORT (all IPv4 interfaces of its node); CURVE
# keeps it closed to anyone without an allowed key.
#
# The coordinator's last line of output (bake: vertices=... jobs=J reused_jobs=U ...; with a
# manifest a bake: line an asset, then batch: assets=N ...) is in the job's output file;
# workers' messages go there too, marked "prt-worker".
#
#SBATCH --job-name=prt-bake
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=prt-bake-%j.out
set -uo pipefail

say() { echo "prt-bake: $*"; }
die() { echo "prt-bake: $*" >&2; exit 2; }

if [ -z "${PRT_BIN:-}" ]; then
    c=$(command -v prt-coordinator) || die "PRT_BIN is not set and prt-coordinator is not on PATH"
    PRT_BIN=$(dirname "$c")
fi
COORD="$PRT_BIN/prt-coordinator"
WORKER="$PRT_BIN/prt-worker"
[ -x "$COORD" ] || die "$COORD: not an executable"
[ -x "$WORKER" ] || die "$WORKER: not an executable"
if [ -n "${PRT_MANIFEST:-}" ]; then
    [ -z "${PRT_MESH:-}" ] || die "PRT_MESH and PRT_MANIFEST are both set: give one"
    [ -r "$PRT_MANIFEST" ] || die "PRT_MANIFEST=$PRT_MANIFEST: cannot read it"
    INPUT=(--manifest "$PRT_MANIFEST")
else
    [ -n "${PRT_MESH:-}" ] || die "PRT_MESH is not set (the mesh to bake), nor PRT_MANIFEST"
    [ -r "$PRT_MESH" ] || die "PRT_MESH=$PRT_MESH: cannot read it"
    INPUT=(--mesh "$PRT_MESH")
fi
PRT_CACHE=${PRT_CACHE:-${SLURM_SUBMIT_DIR:-$PWD}/prt-cache.db}
PRT_KEYS=${PRT_KEYS:-$HOME/.prtfarm/keys}
PRT_DIRECTIONS=${PRT_DIRECTIONS:-1000}
PRT_ORDER=${PRT_ORDER:-7}
PRT_EXTRA=${PRT_EXTRA:-}
PRT_STOP_SECONDS=${PRT_STOP_SECONDS:-10}
JOB=${SLURM_JOB_ID:-$$}
PRT_PORT=${PRT_PORT:-$((20000 + JOB % 10000))}
for f in coordinator coordinator_secret worker_secret allow; do
    [ -e "$PRT_KEYS/$f" ] || die "PRT_KEYS=$PRT_KEYS has no $f; make the keys once with: mkdir -p \"$PRT_KEYS/allow\" && cd \"$PRT_KEYS\" && prt-coordinator keygen coordinator && prt-coordinator keygen worker && cp worker allow/"
done

# The first node of the allocation (the one this script runs on) and its address.
NODE=$(scontrol show hostnames "${SLURM_JOB_NODELIST:-}" 2>/dev/null | head -n 1)
NODE=${NODE:-${SLURMD_NODENAME:-$(hostname)}}
if [ -z "${PRT_HOST:-}" ]; then
    PRT_HOST=$(scontrol -o show node "$NODE" 2>/dev/null | tr ' ' '\n' | sed -n 's/^NodeAddr=//p' | head -n 1)
    [ -n "$PRT_HOST" ] || PRT_HOST=$NODE
fi

# One worker a CPU: the job's tasks, or (no --ntasks given) its CPUs / CPUs a task.
CPT=${SLURM_CPUS_PER_TASK:-1}
TASKS=${SLURM_NTASKS:-}
if [ -z "$TASKS" ]; then
    TASKS=0
    for part in $(echo "${SLURM_JOB_CPUS_PER_NODE:-1}" | tr ',' ' '); do
        n=${part%%(*}
        r=1
        case "$part" in *"(x"*) r=${part#*(x}; r=${r%)} ;; esac
        TASKS=$((TASKS + n * r / CPT))
    done
    [ "$TASKS" -ge 1 ] || TASKS=1
fi

say "job $JOB restart ${SLURM_RESTART_COUNT:-0}: coordinator on $NODE, tcp://$PRT_HOST:$PRT_PORT," \
    "$TASKS workers of $CPT threads; ${INPUT[0]#--} ${INPUT[1]} cache $PRT_CACHE"

CPID=""
SPID=""
# shellcheck disable=SC2317  # invoked by the trap
on_signal() {
    say "signal received: stopping the bake (it resumes from the cache when run again)"
    [ -n "$CPID" ] && kill -TERM "$CPID" 2>/dev/null
    [ -n "$SPID" ] && kill -TERM "$SPID" 2>/dev/null
}
trap on_signal TERM INT

# shellcheck disable=SC2086  # PRT_EXTRA is a list of flags on purpose
"$COORD" bake "${INPUT[@]}" --cache "$PRT_CACHE" --directions "$PRT_DIRECTIONS" \
    --degree "$PRT_ORDER" --workers 0 --bind "tcp://0.0.0.0:$PRT_PORT" \
    --curve-secret "$PRT_KEYS/coordinator_secret" --curve-allow "$PRT_KEYS/allow" \
    --quiet $PRT_EXTRA &
CPID=$!

# The workers: one step, one task a CPU, in the background. --kill-on-bad-exit=0: a worker
# that dies costs only its job in hand, never the step. Workers started before the
# coordinator listens just retry.
srun --ntasks="$TASKS" --cpus-per-task="$CPT" --kill-on-bad-exit=0 --job-name=prt-worker \
    "$WORKER" --connect "tcp://$PRT_HOST:$PRT_PORT" --threads "$CPT" \
    --curve-secret "$PRT_KEYS/worker_secret" --curve-server "$PRT_KEYS/coordinator" &
SPID=$!

# wait returns early (above 128) when a trapped signal arrives; wait again until it ends.
code=0
while :; do
    wait "$CPID"
    code=$?
    kill -0 "$CPID" 2>/dev/null || break
done
CPID=""
say "coordinator exited with $code; stopping the workers"

kill -TERM "$SPID" 2>/dev/null
for _ in $(seq 1 $((PRT_STOP_SECONDS * 10))); do
    kill -0 "$SPID" 2>/dev/null || break
    sleep 0.1
done
if kill -0 "$SPID" 2>/dev/null; then
    say "workers still running after ${PRT_STOP_SECONDS} s: killing the step"
    kill -KILL "$SPID" 2>/dev/null
fi
wait "$SPID" 2>/dev/null
say "done, exit $code"
exit "$code"
