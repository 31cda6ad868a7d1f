#!/usr/bin/env bash
# test_slurm.sh: deploy/slurm/prt-bake.sbatch, unmodified, on a one-node Slurm cluster
# started by the test itself on this machine:
#  - installs slurm-wlm and munge (apt-get --no-install-recommends) when missing;
#  - writes a private slurm.conf (state, spool, pid and log files in the test's folder, free
#    ports), starts munged (unless one answers already), slurmctld and slurmd;
#  - CURVE keys with prt-coordinator keygen; submits the bake of the bunny with 2 tasks;
#    its digest must equal a local bake's (prt-coordinator bake --workers 2);
#  - submits it again: a cache hit (reused_jobs = jobs, no ray cast);
#  - a third job on a new cache, requeued (scontrol requeue, as on preemption) mid-bake:
#    the rerun (restart 1) resumes from the cache, same digest;
#  - a fourth with PRT_MANIFEST (the bunny and the dragon): the bunny reused, the dragon's
#    digest equal to its local bake's;
#  - no job, worker or step daemon left behind.
# Prints slurm_bake_seconds=... local_bake_seconds=... lines (slurm_bake_seconds: submission
# to the job's end, scheduling included). PRT_TEST_KEEP=1 keeps the test's folder.
# Needs root (else skipped: exit 77); skipped too when the packages cannot be installed or
# the data is missing. Stops every daemon it started, also on failure.
# Usage: test_slurm.sh BUILD_DIR (PRT_DATA_DIR, PRT_SOURCE_DIR in the environment).
set -u
BIN=$(cd "${1:?usage: test_slurm.sh BUILD_DIR}" && pwd)
SRC=${PRT_SOURCE_DIR:-$(cd "$(dirname "$0")/.." && pwd)}
DATA=${PRT_DATA_DIR:-$SRC/data}
C="$BIN/prt-coordinator"
BUNNY="$DATA/bunny00.off"
SBATCH_SCRIPT="$SRC/deploy/slurm/prt-bake.sbatch"
# Settings of both bakes (the script's defaults; PRT_DIRECTIONS/PRT_ORDER override).
DIRS=${PRT_TEST_DIRECTIONS:-1000}
ORDER=${PRT_TEST_ORDER:-7}
TASKS=2

skip() { echo "skipped: $*"; exit 77; }
[ "$(id -u)" -eq 0 ] || skip "needs root (to install and run Slurm and munge)"
[ -r "$BUNNY" ] || skip "$BUNNY is missing (deploy/fetch-data.sh)"
{ [ -x "$C" ] && [ -x "$BIN/prt-worker" ]; } || skip "no prt-coordinator / prt-worker in $BIN"
[ -r "$SBATCH_SCRIPT" ] || { echo "FAILED: $SBATCH_SCRIPT is missing"; exit 1; }

installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }
if ! installed slurm-wlm || ! installed munge; then
    echo "installing slurm-wlm munge"
    export DEBIAN_FRONTEND=noninteractive
    APTLOG=$(mktemp "${TMPDIR:-/tmp}/test_slurm.apt.XXXXXX")
    if ! { timeout 120 apt-get install -y -q --no-install-recommends slurm-wlm munge ||
           { timeout 120 apt-get update -q &&
             timeout 120 apt-get install -y -q --no-install-recommends slurm-wlm munge; }; } >"$APTLOG" 2>&1; then
        tail -n 5 "$APTLOG"
        rm -f "$APTLOG"
        skip "cannot install slurm-wlm munge (offline?)"
    fi
    rm -f "$APTLOG"
fi
for p in slurmctld slurmd munged sbatch scontrol sinfo squeue scancel; do
    command -v "$p" >/dev/null || skip "$p is not installed"
done

T=$(mktemp -d "${TMPDIR:-/tmp}/test_slurm.XXXXXX")
chmod 755 "$T"   # slurmstepd and the job read and write here
PASS=0
FAIL=0
DAEMONS=()   # pids of the daemons this test started (our children: wait reaps them)
MUNGED=""

# True while process $1 runs (a zombie does not count: PID 1 here does not reap).
alive() { case "$(ps -o stat= -p "$1" 2>/dev/null)" in "" | Z*) return 1 ;; *) return 0 ;; esac; }
stop_pid() {
    kill -TERM "$1" 2>/dev/null
    for _ in $(seq 1 50); do alive "$1" || break; sleep 0.1; done
    alive "$1" && kill -KILL "$1" 2>/dev/null
    wait "$1" 2>/dev/null
}
# Live processes of this test's jobs: slurmstepd and prt-* whose command line or
# environment names this test's folder.
ours() {
    for p in $(pgrep -f 'slurmstepd|prt-worker|prt-coordinator' 2>/dev/null); do
        [ "$p" = "$$" ] && continue
        grep -qsF "$T" "/proc/$p/cmdline" "/proc/$p/environ" && alive "$p" && echo "$p"
    done
}
cleanup() {
    trap - EXIT INT TERM
    if [ -n "${SLURM_CONF:-}" ] && [ -n "${DAEMONS[*]}" ]; then
        timeout 10 scancel --quiet --user=root 2>/dev/null
    fi
    for p in "${DAEMONS[@]}"; do stop_pid "$p"; done
    # slurmstepd and job processes (workers) of this test's cluster, if any lingered: only
    # those that name this test's folder (other tests may run workers of $BIN meanwhile).
    for p in $(ours); do kill -KILL "$p" 2>/dev/null; done
    [ -n "$MUNGED" ] && stop_pid "$MUNGED"
    [ -n "${PRT_TEST_KEEP:-}" ] || rm -rf "$T"
}
trap cleanup EXIT
trap 'exit 1' INT TERM

ok() { PASS=$((PASS + 1)); echo "ok: $1"; }
bad() { FAIL=$((FAIL + 1)); echo "FAILED: $1"; }
check() { if [ "$2" = "$3" ]; then ok "$1"; else bad "$1 (got '$2', expected '$3')"; fi; }
field() { grep '^bake: ' "$1" | tail -1 | sed -n "s/.*\b$2=\([^ ]*\).*/\1/p"; }
free_port() {
    python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}
now() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.2f", b - a }'; }
fail_logs() {
    for f in "$T"/*.log "$T"/*.out; do [ -f "$f" ] && { echo "--- $f"; tail -n 30 "$f"; }; done
}

# --- munge ------------------------------------------------------------------------------
if timeout 5 munge -n 2>/dev/null | timeout 5 unmunge >/dev/null 2>&1; then
    echo "munged already running: using it"
else
    [ -r /etc/munge/munge.key ] || skip "no /etc/munge/munge.key"
    mkdir -p /run/munge /var/lib/munge /var/log/munge
    chown munge:munge /run/munge /var/lib/munge /var/log/munge
    chmod 755 /run/munge
    # setpriv execs munged itself (no fork): $! is munged's pid; -F keeps it in the foreground.
    setpriv --reuid=munge --regid=munge --clear-groups munged -F >"$T/munged.log" 2>&1 &
    MUNGED=$!
    for _ in $(seq 1 50); do
        timeout 5 munge -n 2>/dev/null | timeout 5 unmunge >/dev/null 2>&1 && break
        alive "$MUNGED" || break
        sleep 0.1
    done
    timeout 5 munge -n 2>/dev/null | timeout 5 unmunge >/dev/null 2>&1 ||
        { cat "$T/munged.log"; echo "FAILED: munged does not answer"; exit 1; }
fi

# --- a one-node cluster -----------------------------------------------------------------
CPUS=$(nproc)
[ "$CPUS" -ge "$TASKS" ] || skip "needs $TASKS CPUs"
mkdir -p "$T/state" "$T/spool"
export SLURM_CONF="$T/slurm.conf"
cat >"$SLURM_CONF" <<EOF
ClusterName=prttest
SlurmctldHost=localhost(127.0.0.1)
SlurmctldPort=$(free_port)
SlurmdPort=$(free_port)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
StateSaveLocation=$T/state
SlurmdSpoolDir=$T/spool
SlurmctldPidFile=$T/slurmctld.pid
SlurmdPidFile=$T/slurmd.pid
SlurmctldLogFile=$T/slurmctld.log
SlurmdLogFile=$T/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
SchedulerType=sched/backfill
SchedulerParameters=bf_interval=1,sched_interval=1
EnforcePartLimits=ALL
ReturnToService=2
SlurmdTimeout=60
InactiveLimit=0
KillWait=5
AuthInfo=cred_expire=5
NodeName=prtnode NodeHostname=localhost NodeAddr=127.0.0.1 CPUs=$CPUS State=UNKNOWN
PartitionName=prt Nodes=prtnode Default=YES MaxTime=INFINITE State=UP
EOF
slurmctld -D -c -f "$SLURM_CONF" >"$T/slurmctld.stderr.log" 2>&1 &
DAEMONS+=($!)
slurmd -D -N prtnode -f "$SLURM_CONF" >"$T/slurmd.stderr.log" 2>&1 &
DAEMONS+=($!)
UP=""
for _ in $(seq 1 300); do
    if timeout 5 scontrol ping 2>/dev/null | grep -q 'is UP' &&
        [ "$(timeout 5 sinfo -h -o %t 2>/dev/null)" = "idle" ]; then
        UP=yes
        break
    fi
    for p in "${DAEMONS[@]}"; do alive "$p" || break 2; done
    sleep 0.1
done
if [ -z "$UP" ]; then
    fail_logs
    echo "FAILED: the cluster did not come up"
    exit 1
fi
ok "cluster up: $(sinfo -h -o '%P %D %t %c')"

# --- keys -------------------------------------------------------------------------------
KEYS="$T/keys"
mkdir -p "$KEYS/allow"
( cd "$KEYS" && "$C" keygen coordinator >/dev/null && "$C" keygen worker >/dev/null && cp worker allow/ )
check "keygen: key folder" "$(cd "$KEYS" && ls -d coordinator coordinator_secret worker worker_secret allow/worker | tr '\n' ' ')" \
    "allow/worker coordinator coordinator_secret worker worker_secret "

# --- the bake through Slurm -------------------------------------------------------------
PORT=$(free_port)
job_field() { timeout 5 scontrol -o show job "$1" 2>/dev/null | tr ' ' '\n' | sed -n "s/^$2=//p" | head -n 1; }
# Submits the script (unmodified) with 2 tasks on cache $2, output to $1, of the bunny (or
# of $3: PRT_MANIFEST=FILE); prints the job id.
submit_only() {
    local id
    id=$(timeout 30 sbatch --parsable -n "$TASKS" -D "$T" -o "$1" -J prt-test \
        --export=ALL,PRT_BIN="$BIN","${3:-PRT_MESH=$BUNNY}",PRT_CACHE="$2",PRT_KEYS="$KEYS",PRT_PORT="$PORT",PRT_DIRECTIONS="$DIRS",PRT_ORDER="$ORDER",PRT_STOP_SECONDS=10 \
        "$SBATCH_SCRIPT") && echo "${id%%;*}"
}
# Waits (up to $2 s) until job $1 has ended, every step included; prints "STATE EXIT_CODE".
# Polls scontrol every 0.1 s rather than sbatch --wait, whose polls grow to ~30 s apart (the
# figures would be its polling, not the job).
wait_job() {
    local state="" i n=$(($2 * 10)) code
    for i in $(seq 1 "$n"); do
        state=$(job_field "$1" JobState)
        case "$state" in "" | PENDING | CONFIGURING | RUNNING | COMPLETING | REQUEUED | RESIZING | SUSPENDED) ;;
        *) break ;; esac
        sleep 0.1
    done
    if [ "$i" -eq "$n" ]; then
        timeout 10 scancel "$1"
        echo "TIMEOUT($state) -"
        return
    fi
    code=$(job_field "$1" ExitCode)
    echo "$state ${code%%:*}"
}
submit() {
    local id
    id=$(submit_only "$1" "$2" "${3:-}") || { echo "SUBMIT-FAILED -"; return; }
    wait_job "$id" 150
}
chunks() {
    python3 -c 'import sqlite3,sys
try:
    c = sqlite3.connect("file:%s?mode=ro" % sys.argv[1], uri=True, timeout=5)
    print(c.execute("select count(*) from chunk").fetchone()[0])
except Exception:
    print(0)' "$1"
}
t0=$(now)
R=$(submit "$T/job1.out" "$T/slurm.db")
check "slurm bake: job state and exit code" "$R" "COMPLETED 0"
t1=$(now)
SLURM_S=$(elapsed "$t0" "$t1")
check "slurm bake: vertices" "$(field "$T/job1.out" vertices)" 37706
check "slurm bake: every job computed" "$(field "$T/job1.out" reused_jobs)" 0
check "slurm bake: the workers were remote, one a task" "$(field "$T/job1.out" workers)" "$TASKS"
check "slurm bake: coordinator exit logged" "$(grep -c '^prt-bake: coordinator exited with 0' "$T/job1.out")" 1
[ "$FAIL" -eq 0 ] || fail_logs

# --- the same bake, local ---------------------------------------------------------------
t0=$(now)
timeout 300 "$C" bake --mesh "$BUNNY" --cache "$T/local.db" --directions "$DIRS" --order "$ORDER" \
    --workers "$TASKS" --quiet >"$T/local.out" 2>"$T/local.err"
check "local bake: exit code" "$?" 0
t1=$(now)
LOCAL_S=$(elapsed "$t0" "$t1")
digest() { "$C" cache digest --cache "$1" --mesh "$BUNNY" --directions "$DIRS" --order "$ORDER" 2>&1; }
DL=$(digest "$T/local.db")
echo "$DL"
check "local digest: two artifacts" "$(echo "$DL" | grep -cE '^(occlusion|transfer) +[0-9a-f]{64} [0-9a-f]{64}$')" 2
check "slurm digest = local digest" "$(digest "$T/slurm.db")" "$DL"
echo "slurm_bake_seconds=$SLURM_S"
echo "local_bake_seconds=$LOCAL_S"
echo "slurm_coordinator_seconds=$(field "$T/job1.out" seconds)"
echo "local_coordinator_seconds=$(field "$T/local.out" seconds)"

# --- again: a cache hit -----------------------------------------------------------------
t0=$(now)
R=$(submit "$T/job2.out" "$T/slurm.db")
check "cache hit: job state and exit code" "$R" "COMPLETED 0"
echo "slurm_hit_seconds=$(elapsed "$t0" "$(now)")"
check "cache hit: reused_jobs = jobs" "$(field "$T/job2.out" reused_jobs)" "$(field "$T/job2.out" jobs)"
check "cache hit: no ray cast" "$(field "$T/job2.out" rays)" 0
check "cache hit: digest unchanged" "$(digest "$T/slurm.db")" "$DL"

# --- requeued in the middle (as a preempted job is): the rerun resumes from the cache ------
t0=$(now)
ID=$(submit_only "$T/job3.out" "$T/requeue.db")
for _ in $(seq 1 600); do
    [ "$(chunks "$T/requeue.db")" -ge 40 ] && break
    [ "$(job_field "$ID" JobState)" = RUNNING ] || [ "$(job_field "$ID" JobState)" = PENDING ] || break
    sleep 0.1
done
timeout 10 scontrol requeue "$ID"
check "requeue: accepted" "$?" 0
R=$(wait_job "$ID" 150)
check "requeue: the rerun completes" "$R" "COMPLETED 0"
echo "slurm_requeued_bake_seconds=$(elapsed "$t0" "$(now)")"
sed 's/^/job3.out: /' "$T/job3.out"
check "requeue: Slurm counts one restart" "$(job_field "$ID" Restarts)" 1
check "requeue: the rerun knows it" "$(grep -c "^prt-bake: job $ID restart 1:" "$T/job3.out")" 1
check "requeue: the first run was stopped" "$(grep -c '^prt-bake: signal received' "$T/job3.out")" 1
REUSED=$(field "$T/job3.out" reused_jobs)
check "requeue: the rerun resumed (0 < reused_jobs < jobs)" \
    "$([ "${REUSED:-0}" -gt 0 ] && [ "$REUSED" -lt "$(field "$T/job3.out" jobs)" ] && echo yes)" yes
check "requeue: digest unchanged" "$(digest "$T/requeue.db")" "$DL"

# --- a manifest: the bunny (in the cache already) and the dragon, one job --------------------
DRAGON="$DATA/ChineseDragon-10kv.off"
printf 'mesh=%s\nmesh=%s  # 10000 vertices: second\n' "$DRAGON" "$BUNNY" >"$T/assets.txt"
R=$(submit "$T/job4.out" "$T/slurm.db" "PRT_MANIFEST=$T/assets.txt")
check "manifest: job state and exit code" "$R" "COMPLETED 0"
check "manifest: a bake: line an asset, largest first" \
    "$(sed -n 's/^bake: .* mesh=\(.*\)$/\1/p' "$T/job4.out" | tr '\n' ' ')" "$BUNNY $DRAGON "
check "manifest: the batch line" "$(grep -c '^batch: assets=2 baked=2 ' "$T/job4.out")" 1
check "manifest: the bunny reused whole" "$(grep "mesh=$BUNNY\$" "$T/job4.out" | grep -c ' rays=0 ')" 1
timeout 300 "$C" bake --mesh "$DRAGON" --cache "$T/dragon.db" --directions "$DIRS" --order "$ORDER" \
    --workers "$TASKS" --quiet >"$T/dragon.out" 2>&1
check "manifest: the dragon's local bake" "$?" 0
ddigest() { "$C" cache digest --cache "$1" --mesh "$DRAGON" --directions "$DIRS" --order "$ORDER" 2>&1; }
check "manifest: the dragon's digest = its local bake's" "$(ddigest "$T/slurm.db")" "$(ddigest "$T/dragon.db")"
check "manifest: the bunny's digest unchanged" "$(digest "$T/slurm.db")" "$DL"

# --- nothing left behind: no job, no worker ---------------------------------------------
check "no job left in the queue" "$(timeout 5 squeue -h | wc -l)" 0
for _ in $(seq 1 50); do [ -z "$(ours)" ] && break; sleep 0.1; done   # the step daemons end
check "no worker, coordinator or slurmstepd of the jobs left running" "$(ours | wc -l)" 0
check "the workers were stopped by the script" "$(grep -c '^prt-bake: workers still running' "$T"/job*.out | awk -F: '{ s += $2 } END { print s }')" 0

[ "$FAIL" -eq 0 ] || fail_logs
echo "$PASS passed, $FAIL failed"
[ "$FAIL" -eq 0 ]
