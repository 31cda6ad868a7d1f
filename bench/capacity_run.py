#!/usr/bin/env python3
"""capacity_run.py: one round of bench_capacity.sh (which says what is measured) with N
simulated workers: the small_jobs, large_jobs and idle bakes, one `capacity:` line each.
Usage: capacity_run.py BUILD_DIR MESH TMP_DIR N"""
import os
import re
import signal
import socket
import subprocess
import sys
import time

BIN, MESH, TMP, N = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
C = os.path.join(BIN, "prt-coordinator")
W = os.path.join(BIN, "prt-worker")
TICK = os.sysconf("SC_CLK_TCK")
DIRECTIONS = 1000
SOURCES = 4  # loopback source addresses the workers are spread over


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def cpu_s(pid):
    """User plus system CPU seconds of a live process (0 once it is gone)."""
    try:
        with open("/proc/%d/stat" % pid) as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / TICK
    except OSError:
        return 0.0


def status(endpoint):
    """(jobs done, vertices done, vertices, workers alive, workers holding jobs) or None."""
    try:
        out = subprocess.run([C, "status", "--connect", endpoint], capture_output=True,
                             text=True, timeout=10).stdout
    except subprocess.TimeoutExpired:
        return None
    m = re.search(r"^jobs: (\d+)/(\d+) done", out, re.M)
    v = re.search(r"^vertices: (\d+)/(\d+)", out, re.M)
    a = re.search(r"^workers: (\d+) alive", out, re.M)
    if not (m and v and a):
        return None
    held = len(re.findall(r"state=busy", out))
    return int(m.group(1)), int(v.group(1)), int(v.group(2)), int(a.group(1)), held


def coordinator(name, settings, port):
    """The coordinator of bake `name` on port, with a throw-away cache, and its status
    endpoint."""
    st = "ipc://%s/%s.status" % (TMP, name)
    for suffix in (".db", ".db-wal", ".db-shm"):  # an earlier round's cache would be a hit
        if os.path.exists(os.path.join(TMP, name + suffix)):
            os.remove(os.path.join(TMP, name + suffix))
    out = open(os.path.join(TMP, name + ".out"), "w")
    err = open(os.path.join(TMP, name + ".err"), "w")
    return subprocess.Popen([C, "bake", "--mesh", MESH, "--directions", str(DIRECTIONS)] +
                            settings + ["--cache", os.path.join(TMP, name + ".db"), "--workers",
                                        "0", "--bind", "tcp://127.0.0.1:%d" % port, "--status",
                                        st, "--quiet"], stdout=out, stderr=err), st


def start(name, settings, delay_ms=None, warm=True):
    """A coordinator, then N simulated workers; returns both and the status endpoint. The N
    workers take seconds to start on a small machine: with warm, a first coordinator
    (1-vertex jobs, every job verified: a long bake) keeps them busy until all are
    registered and is then ended; the workers hear it no more, connect again together after
    3 s and a backoff of 1 s, and find the coordinator of `name`, started then, in its
    place."""
    port = free_port()
    coord, st = coordinator(name + "-warm" if warm else name, ["--degree", "7",
                            "--job-vertices", "1", "--verify-fraction", "1"] if warm else
                            settings, port)
    env = dict(os.environ)
    if delay_ms:
        env["PRT_WORKER_JOB_DELAY_MS"] = str(delay_ms)
    werr = open(os.path.join(TMP, name + ".workers.err"), "w")
    workers = []
    for i in range(N):
        ep = "tcp://127.0.0.%d:0;127.0.0.1:%d" % (2 + i % SOURCES, port)
        workers.append(subprocess.Popen([W, "--connect", ep, "--threads", "1", "--simulate"],
                                        stdout=subprocess.DEVNULL, stderr=werr, env=env))
    if not warm:
        return coord, workers, st
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not reap(coord, False):
        s = status(st)
        if s and s[3] == N:
            break
        time.sleep(0.25)
    if coord.returncode is None:
        coord.send_signal(signal.SIGTERM)
        reap(coord)
    # ZeroMQ would connect the old sockets to the new coordinator at once, which drops their
    # heartbeats (no READY on them) until the worker gives up on them: start it when every
    # worker has (3 s of silence, then 1 s of backoff) and is connecting with a new READY.
    time.sleep(4.3)
    coord, st = coordinator(name, settings, port)
    return coord, workers, st


def reap(p, block=True):
    """Waits for p (or, with block False, looks whether it ended): (CPU seconds, peak RSS in
    MB), or None while it runs."""
    pid, _, ru = os.wait4(p.pid, 0 if block else os.WNOHANG)
    if not pid:
        return None
    p.returncode = 0
    return ru.ru_utime + ru.ru_stime, ru.ru_maxrss / 1024.0


def reap_workers(workers):
    """Ends the workers (SIGTERM: a coordinator stops only the workers it started): their
    total CPU seconds."""
    for w in workers:
        w.send_signal(signal.SIGTERM)
    return sum(reap(w)[0] for w in workers)


def steady(samples):
    """Rates over the samples from 10% to 90% of the vertices done: (vertices a second,
    coordinator CPU seconds a second, jobs a second, coordinator CPU microseconds a job, the
    workers' CPU seconds a second, fewest and most workers alive), or None with fewer than
    two such samples."""
    if not samples:
        return None
    total = samples[-1][3]
    mid = [s for s in samples if 0.1 * total <= s[2] <= 0.9 * total]
    if len(mid) < 2 or mid[-1][1] == mid[0][1]:
        return None
    (t0, j0, v0, _, _, c0, w0), (t1, j1, v1, _, _, c1, w1) = mid[0], mid[-1]
    dt = t1 - t0
    return ((v1 - v0) / dt, (c1 - c0) / dt, (j1 - j0) / dt, (c1 - c0) * 1e6 / (j1 - j0),
            (w1 - w0) / dt, min(s[4] for s in mid), max(s[4] for s in mid))


def busy(phase, degree, job_vertices):
    name = "%s-%d" % (phase, N)
    coord, workers, st = start(name, ["--degree", str(degree), "--job-vertices",
                                      str(job_vertices)])
    samples = []
    while True:
        usage = reap(coord, False)
        if usage:
            break
        s = status(st)
        if s:
            samples.append((time.monotonic(), s[0], s[1], s[2], s[3], cpu_s(coord.pid),
                            sum(cpu_s(w.pid) for w in workers)))
        time.sleep(0.25)
    ccpu, crss = usage
    wcpu = reap_workers(workers)
    with open(os.path.join(TMP, name + ".out")) as f:
        lines = f.read().strip().splitlines()
    line = lines[-1] if lines else ""
    jobs = re.search(r"\bjobs=(\d+)", line)
    secs = re.search(r"\bseconds=([0-9.]+)", line)
    kb = job_vertices * (8 * ((DIRECTIONS + 63) // 64) + 4 * (2 * degree + 1) ** 2) / 1e3
    rates = steady(samples)
    vps, share, jps, us, wshare, lo, hi = rates if rates else (0, 0, 0, 0, 0, 0, 0)
    bpv = kb * 1e3 / job_vertices
    print("capacity: workers=%d alive=%d..%d phase=%s jobs=%s job_vertices=%d kb_per_job=%.1f "
          "jobs_per_s=%.0f result_mb_per_s=%.1f seconds=%s coordinator_cpu_s=%.2f "
          "coordinator_cpu_share=%.2f coordinator_cpu_us_per_job=%.0f "
          "coordinator_peak_rss_mb=%.0f workers_cpu_s=%.2f workers_cpu_share=%.2f "
          "heartbeats_per_s=%d%s" %
          (N, lo, hi, phase, jobs.group(1) if jobs else "?", job_vertices, kb, jps, vps * bpv / 1e6,
           secs.group(1) if secs else "?", ccpu, share, us, crss, wcpu, wshare, N,
           "" if rates else " (no steady part: too few status samples)"), flush=True)


def idle():
    name = "idle-%d" % N
    coord, workers, st = start(name, ["--degree", "7", "--job-vertices", "32"], 60000, False)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        s = status(st)
        if s and s[3] == N and s[4] == N:
            break
        time.sleep(0.5)
    time.sleep(1)
    t0, c0 = time.monotonic(), cpu_s(coord.pid)
    time.sleep(10)
    t1, c1 = time.monotonic(), cpu_s(coord.pid)
    rss = 0
    with open("/proc/%d/status" % coord.pid) as f:
        m = re.search(r"^VmHWM:\s+(\d+)", f.read(), re.M)
        rss = int(m.group(1)) / 1024.0 if m else 0
    coord.send_signal(signal.SIGTERM)
    reap_workers(workers)
    reap(coord)
    per_s = (c1 - c0) / (t1 - t0)
    print("capacity: workers=%d phase=idle jobs_held=%d coordinator_cpu_ms_per_s=%.1f "
          "cpu_us_per_s_per_worker=%.0f coordinator_peak_rss_mb=%.0f heartbeats_per_s=%d" %
          (N, 2 * N, per_s * 1e3, per_s * 1e6 / N, rss, N), flush=True)


busy("small_jobs", 7, 1)
busy("large_jobs", 15, 32)
idle()
