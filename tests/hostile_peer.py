#!/usr/bin/env python3
"""hostile_peer.py: peers that attack a coordinator over its --bind endpoint, speaking the
wire protocol of docs/protocol.md (version 6) with pyzmq, for tests/test_hostile.sh.

  hostile_peer.py errors ENDPOINT JOBS OUT  READY with credit 1; once a JOB names the run's
      ids, ERRORs for every other job id (JOBS jobs), five rounds; heartbeats, never answers
  hostile_peer.py hoard ENDPOINT OUT        READY with credit 65536, heartbeats every 0.5 s,
      reads and counts JOBs, never answers
  hostile_peer.py flood ENDPOINT N READIES OUT  N connections, each sending READIES READYs
      (credit 65536) and never reading (receive queue of one message, small kernel buffer)
  hostile_peer.py held ENDPOINT N OUT       N connections one after another, each a READY
      (credit 4) answering every JOB it gets with an ERROR for that job (one it holds), until
      the coordinator has been silent on it for 1 s; writes errors_sent and connections
  hostile_peer.py many ENDPOINT N OUT       N connections, a READY (credit 1) each, then
      heartbeats, never answering; writes answered=the connections that heard anything
  hostile_peer.py rss OUT CMD...            runs CMD, writes its peak RSS in kB (wait4) to
      OUT, exits with its code

The first three write "registered" to OUT once the coordinator answered (errors, hoard) or
the READYs are sent (flood), then run until the coordinator has been silent for 3 s after it
spoke (it cut them off or the bake ended), and write key=value figures to OUT.
"""
import os
import struct
import subprocess
import sys
import time

MAGIC = b"PRTF"
VERSION = 6
READY, SCENE, JOB, RESULT, HEARTBEAT, ERROR = 1, 2, 3, 4, 5, 6


def header(msg_type, job_id, frames):
    payload = sum(len(f) for f in frames)
    return struct.pack("<4sHHQQHHI", MAGIC, VERSION, msg_type, job_id, payload, len(frames), 0, 0)


def message(msg_type, job_id=0, frames=()):
    return [header(msg_type, job_id, frames)] + list(frames)


def ready(credit, threads=1, host=b"hostile"):
    return message(READY, 0, [struct.pack("<IIIH", threads, credit, os.getpid(), len(host)) + host])


def error(job_id, text=b"not mine"):
    return message(ERROR, job_id, [struct.pack("<IH", 9, len(text)) + text])


def silent(last_heard, start):
    """The coordinator has been silent 3 s since it last spoke, or 120 s since the start
    when it never did (a coordinator still planning its bake is not silent)."""
    now = time.monotonic()
    return now - last_heard > 3.0 if last_heard else now - start > 120.0


def write(path, text):
    with open(path, "a") as f:
        f.write(text + "\n")


def dealer(ctx, endpoint, rcvhwm=1000):
    import zmq
    s = ctx.socket(zmq.DEALER)
    s.setsockopt(zmq.LINGER, 0)
    s.setsockopt(zmq.SNDHWM, 0)
    s.setsockopt(zmq.RCVHWM, rcvhwm)
    s.connect(endpoint)
    return s


def serve(endpoint, credit, job_count, out):
    """READY, heartbeats, reads; ERRORs for others' jobs when job_count > 0. Until 3 s of
    silence."""
    import zmq
    ctx = zmq.Context()
    s = dealer(ctx, endpoint)
    s.send_multipart(ready(credit, threads=4096 if credit > 1 else 1))
    jobs, errors, held, registered = 0, 0, set(), False
    start, last_heard = time.monotonic(), None
    next_beat = 0.0
    while not silent(last_heard, start):
        if s.poll(100):
            parts = s.recv_multipart()
            last_heard = time.monotonic()
            if len(parts[0]) != 32 or parts[0][:4] != MAGIC:
                continue
            msg_type, job_id = struct.unpack_from("<HQ", parts[0], 6)
            if not registered:
                registered = True
                write(out, "registered")
            if msg_type == JOB:
                jobs += 1
                held.add(job_id)
                if job_count and jobs == 1:
                    nonce = job_id >> 32
                    for _ in range(5):
                        for k in range(1, job_count + 1):
                            other = (nonce << 32) | k
                            if other not in held:
                                s.send_multipart(error(other))
                                errors += 1
        now = time.monotonic()
        if now >= next_beat:
            s.send_multipart(message(HEARTBEAT))
            next_beat = now + 0.5
    write(out, "jobs_received=%d" % jobs)
    write(out, "errors_sent=%d" % errors)
    ctx.destroy(linger=0)


def held(endpoint, connections, out):
    import zmq
    ctx = zmq.Context()
    errors, used = 0, 0
    for k in range(connections):
        s = dealer(ctx, endpoint)
        s.send_multipart(ready(4))
        start, last_heard, next_beat = time.monotonic(), None, 0.0
        while True:
            now = time.monotonic()
            if (last_heard and now - last_heard > 1.0) or (
                    not last_heard and now - start > (120.0 if k == 0 else 5.0)):
                break
            if now >= next_beat:
                s.send_multipart(message(HEARTBEAT))
                next_beat = now + 0.5
            if not s.poll(100):
                continue
            parts = s.recv_multipart()
            last_heard = time.monotonic()
            if len(parts[0]) != 32 or parts[0][:4] != MAGIC:
                continue
            if k == 0 and used == 0:
                write(out, "registered")
            used = k + 1
            msg_type, job_id = struct.unpack_from("<HQ", parts[0], 6)
            if msg_type == JOB:
                s.send_multipart(error(job_id, b"cannot compute this job"))
                errors += 1
        s.close(linger=0)
        if not last_heard:
            break  # the coordinator is gone: the bake ended
    write(out, "errors_sent=%d" % errors)
    write(out, "connections=%d" % used)
    ctx.destroy(linger=0)


def flood(endpoint, connections, readies, out):
    import zmq
    ctx = zmq.Context()
    socks = []
    for _ in range(connections):
        s = dealer(ctx, endpoint, rcvhwm=1)
        s.setsockopt(zmq.RCVBUF, 4096)
        socks.append(s)
    msg = ready(65536, threads=4096)
    for s in socks:
        for _ in range(readies):
            s.send_multipart(msg)
    write(out, "registered")
    while True:  # never reads; the test kills it
        time.sleep(1)


def many(endpoint, connections, out):
    """connections, a READY (credit 1) each, heartbeats, never answering; until 3 s of
    silence on all. Writes answered=the connections that heard anything."""
    import zmq
    ctx = zmq.Context()
    socks = [dealer(ctx, endpoint) for _ in range(connections)]
    for s in socks:
        s.send_multipart(ready(1))
    write(out, "registered")
    poller = zmq.Poller()
    for s in socks:
        poller.register(s, zmq.POLLIN)
    answered = set()
    start, last_heard = time.monotonic(), None
    next_beat = time.monotonic() + 0.5
    while not silent(last_heard, start):
        for s, _ in poller.poll(100):
            while s.poll(0):
                s.recv_multipart()
            answered.add(s)
            last_heard = time.monotonic()
        if time.monotonic() >= next_beat:
            for s in socks:
                s.send_multipart(message(HEARTBEAT))
            next_beat = time.monotonic() + 0.5
    write(out, "answered=%d" % len(answered))
    ctx.destroy(linger=0)


def rss(out, cmd):
    proc = subprocess.Popen(cmd)
    _, status, usage = os.wait4(proc.pid, 0)
    with open(out, "w") as f:
        f.write("%d\n" % usage.ru_maxrss)
    return os.waitstatus_to_exitcode(status)


def main(argv):
    mode = argv[1] if len(argv) > 1 else ""
    if mode == "rss" and len(argv) > 3:
        return rss(argv[2], argv[3:])
    if mode == "errors" and len(argv) == 5:
        serve(argv[2], 1, int(argv[3]), argv[4])
    elif mode == "hoard" and len(argv) == 4:
        serve(argv[2], 65536, 0, argv[3])
    elif mode == "held" and len(argv) == 5:
        held(argv[2], int(argv[3]), argv[4])
    elif mode == "many" and len(argv) == 5:
        many(argv[2], int(argv[3]), argv[4])
    elif mode == "flood" and len(argv) == 6:
        flood(argv[2], int(argv[3]), int(argv[4]), argv[5])
    else:
        sys.stderr.write(__doc__)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
