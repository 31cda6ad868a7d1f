#!/usr/bin/env python3
"""scale_run.py: runs one coordinator command for bench_scale.sh and prints, after its own
output, `run:` with its wall seconds, its own CPU seconds, its children's (the local
workers', which it reaps) and its own peak RSS (VmHWM, read every 20 ms while it runs: the
workers' memory is not in it, as it would be in wait4's maxrss), and the most it held while
it had children (VmRSS while its local workers ran: the farm's part, after the mesh's load).
Usage: scale_run.py CMD..."""
import os
import subprocess
import sys
import time

TICK = os.sysconf("SC_CLK_TCK")


def status_kb(pid, key):
    """A kB figure of /proc/PID/status (VmHWM, VmRSS), 0 once its memory is gone."""
    try:
        with open("/proc/%d/status" % pid) as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1])
    except OSError:
        pass
    return 0


def has_children(pid):
    try:
        with open("/proc/%d/task/%d/children" % (pid, pid)) as f:
            return bool(f.read().split())
    except OSError:
        return False


def cpu(pid):
    """(own CPU s, reaped children's CPU s) of a live or exited, not yet reaped process."""
    with open("/proc/%d/stat" % pid) as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return ((int(fields[11]) + int(fields[12])) / TICK,
            (int(fields[13]) + int(fields[14])) / TICK)


def main(cmd):
    t0 = time.monotonic()
    p = subprocess.Popen(cmd)
    peak = farm = 0
    while True:
        peak = max(peak, status_kb(p.pid, "VmHWM"))
        if has_children(p.pid):
            farm = max(farm, status_kb(p.pid, "VmRSS"))
        # WNOWAIT leaves it a zombie, whose CPU times /proc still shows
        if os.waitid(os.P_PID, p.pid, os.WEXITED | os.WNOHANG | os.WNOWAIT):
            break
        time.sleep(0.02)
    wall = time.monotonic() - t0
    own, children = cpu(p.pid)
    rc = p.wait()
    print("run: rc=%d wall_s=%.3f coordinator_cpu_s=%.2f workers_cpu_s=%.2f "
          "coordinator_peak_rss_mb=%.1f coordinator_farm_rss_mb=%.1f" %
          (rc, wall, own, children, peak / 1024.0, farm / 1024.0))
    return rc


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
