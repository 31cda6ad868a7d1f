/* prt-worker: connects a DEALER socket to a coordinator, announces itself (READY), keeps the
 * scene and the environment map (ENVMAP) it is sent and runs its jobs on compute threads (jobloop.h), heartbeating all the
 * while; reconnects with backoff (1 s doubling to 32 s) when the coordinator goes away; exits
 * on STOP, on a refusal, or when the process given by --parent-pid dies. */
#include "jobloop.h"
#include "cli.h"
#include "clock.h"

#include "proto.h"
#include "zmq_parts.h"

#include <czmq.h>
#include <errno.h>
#include <signal.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <time.h>
#include <unistd.h>

#define RESULTS_ENDPOINT "inproc://prt-worker-results"
#define HEARTBEAT_MS 1000     /* interval of heartbeats, both ways */
#define SILENT_LIMIT 3        /* heartbeats missed before the coordinator counts as gone */
#define BACKOFF_FIRST_MS 1000 /* first wait before a reconnection */
#define BACKOFF_MAX_MS 32000  /* longest wait */

/* What the worker was told on its command line. */
typedef struct worker_opts {
    const char *endpoint; /* --connect */
    long threads;         /* --threads */
    long credit;          /* --credit (hidden; default 2 per thread) */
    long parent_pid;      /* --parent-pid, 0 if none */
    long version;         /* --protocol-version (hidden, for tests of the refusal) */
    long job_delay_ms;    /* PRT_WORKER_JOB_DELAY_MS (testing aid) */
    long lie_every;       /* PRT_WORKER_LIE_EVERY (testing aid): corrupt every N-th RESULT */
    bool simulate;        /* --simulate (testing aid): answer at once, no rays (simulate.h) */
    const char *curve_secret; /* --curve-secret FILE: this worker's key pair */
    const char *curve_server; /* --curve-server FILE: the coordinator's public key */
} worker_opts_t;

static volatile sig_atomic_t interrupted = 0;

static void on_signal(int sig)
{
    (void)sig;
    interrupted = 1;
}

static void usage(FILE *out)
{
    fprintf(out,
            "usage: prt-worker --connect ENDPOINT [--threads T] [--parent-pid PID] [--simulate]\n"
            "       prt-worker --version\n"
            "Computes occlusion, coefficient, trace and reference jobs for a prt-coordinator.\n"
            "  --connect ENDPOINT  the coordinator, e.g. tcp://host:5555 or ipc:///path\n"
            "  --threads T         compute threads (default: one per core)\n"
            "  --parent-pid PID    exit when process PID dies (set by a local pool)\n"
            "  --curve-secret FILE this worker's key pair (NAME_secret of prt-coordinator keygen)\n"
            "  --curve-server FILE the coordinator's public key: both make the connection CURVE\n"
            "                      encrypted and authenticated\n"
            "  --simulate          testing aid for measuring a coordinator: answer every job at\n"
            "                      once with zeros of the right shape, casting no ray; the results\n"
            "                      are not the scene's, so the bake needs a throw-away cache\n"
            "                      (bench/bench_capacity.sh)\n");
}

static void log_line(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
static void log_line(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    char line[1024];
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    fprintf(stderr, "prt-worker[%ld]: %s\n", (long)getpid(), line);
}

static bool parent_gone(const worker_opts_t *o)
{
    return o->parent_pid > 0 && getppid() != (pid_t)o->parent_pid;
}

/* Sends an encoded message on sock (never blocks: a full queue drops it). */
static void send_buf(void *sock, const prt_buf_t *buf)
{
    prt_frame_t frames[PRT_PROTO_MAX_FRAMES];
    size_t n = prt_buf_frames(buf, frames);
    for (size_t i = 0; i < n; i++)
        zmq_send(sock, frames[i].data, frames[i].len,
                 ZMQ_DONTWAIT | (i + 1 < n ? ZMQ_SNDMORE : 0));
}

/* The state of one connection. */
typedef struct session {
    void *sock;             /* the DEALER */
    uint64_t generation;    /* numbers answers of this connection */
    bool heard;             /* the coordinator has answered on it */
    bool stop;              /* STOP received */
    bool refused;           /* the coordinator refused this worker */
    long lie_every;         /* PRT_WORKER_LIE_EVERY, 0: never */
    uint64_t results;       /* RESULTs sent, every connection (what lie_every counts) */
} session_t;

/* Handles one message from the coordinator. */
static void handle(const worker_opts_t *o, jobloop_t *loop, session_t *ss, zmq_msg_t *parts, int n,
                   bool too_many)
{
    prt_frame_t frames[PRT_PROTO_MAX_FRAMES];
    prt_err_t err = {0};
    prt_msg_t msg = {0};
    if (too_many) {
        log_line("dropped a message of more than %d frames", PRT_PROTO_MAX_FRAMES);
        return;
    }
    for (int i = 0; i < n; i++) {
        frames[i].data = zmq_msg_data(&parts[i]);
        frames[i].len = zmq_msg_size(&parts[i]);
    }
    /* The magic and version keep their place in every version: a coordinator of another
     * version is recognised (and its refusal read when it speaks ours). */
    prt_proto_header_t h; /* its version is filled whenever the magic is there */
    prt_proto_header_decode(frames[0].data, frames[0].len, &h, NULL);
    unsigned version = h.version;
    if (version && version != (unsigned)o->version) {
        prt_msg_t m2 = {0};
        char text[PRT_PROTO_TEXT_MAX + 16] = "";
        if (prt_proto_decode(frames, (size_t)n, &m2, NULL) == PRT_OK && m2.type == PRT_MSG_ERROR)
            snprintf(text, sizeof text, " (it says: %s)", m2.u.error.message);
        prt_msg_clear(&m2);
        log_line("refused: the coordinator speaks protocol version %u, this worker %ld%s", version,
                 o->version, text);
        ss->refused = true;
        return;
    }
    if (prt_proto_decode(frames, (size_t)n, &msg, &err) != PRT_OK) {
        log_line("dropped a bad message: %s", err.msg);
        return;
    }
    ss->heard = true;
    switch (msg.type) {
    case PRT_MSG_SCENE:
        if (jobloop_scene(loop, &msg.u.scene) != PRT_OK) log_line("out of memory for a scene");
        break;
    case PRT_MSG_ENVMAP:
        /* Jobs on a map that could not be kept are answered "unknown environment map". */
        if (jobloop_envmap(loop, &msg.u.envmap, &err) != PRT_OK) log_line("%s", err.msg);
        break;
    case PRT_MSG_JOB:
        if (jobloop_job(loop, &msg.u.job, ss->generation) != PRT_OK) log_line("out of memory for a job");
        break;
    case PRT_MSG_HEARTBEAT:
        break;
    case PRT_MSG_STOP:
        ss->stop = true;
        break;
    case PRT_MSG_ERROR:
        if (msg.u.error.job_id == 0) {
            log_line("refused by the coordinator: %s", msg.u.error.message);
            ss->refused = true;
        } else {
            log_line("coordinator error on job %llu: %s", (unsigned long long)msg.u.error.job_id,
                     msg.u.error.message);
        }
        break;
    default:
        log_line("dropped an unexpected %s message", prt_proto_type_name(msg.type));
        break;
    }
    prt_msg_clear(&msg);
}

/* The testing aid PRT_WORKER_LIE_EVERY=N: in every N-th RESULT (frames, n of them) sent,
 * the lowest bit of one value is flipped, a float's last mantissa bit (trace: a direction's),
 * so that the result stays well-formed and only another worker's answer can tell. */
static void lie(session_t *ss, zmq_msg_t *frames, int n)
{
    prt_frame_t f[PRT_PROTO_MAX_FRAMES];
    prt_msg_t msg = {0};
    for (int i = 0; i < n && i < PRT_PROTO_MAX_FRAMES; i++) {
        f[i].data = zmq_msg_data(&frames[i]);
        f[i].len = zmq_msg_size(&frames[i]);
    }
    if (n > PRT_PROTO_MAX_FRAMES || prt_proto_decode(f, (size_t)n, &msg, NULL) != PRT_OK ||
        msg.type != PRT_MSG_RESULT || ++ss->results % (uint64_t)ss->lie_every)
        goto done;
    const prt_msg_result_t *r = &msg.u.result;
    unsigned last = r->part_count - 1;
    size_t at = r->kind == PRT_JOB_TRACE_TILE ? 16 : 0;
    if (r->parts[last] && r->part_len[last] > at) {
        ((uint8_t *)r->parts[last])[at] ^= 1; /* the part lies in the received frame */
        log_line("PRT_WORKER_LIE_EVERY=%ld (testing aid): corrupted result %llu (job %llu)",
                 ss->lie_every, (unsigned long long)ss->results,
                 (unsigned long long)r->job_id);
    }
done:
    prt_msg_clear(&msg);
}

/* Forwards one answer from the compute threads if it belongs to this connection. Returns
 * false when none was waiting. */
static bool forward(session_t *ss, void *results)
{
    zmq_msg_t parts[PRT_PROTO_MAX_FRAMES + 1];
    bool too_many;
    int n = prt_zmq_recv_parts(results, parts, PRT_PROTO_MAX_FRAMES + 1, &too_many);
    if (n < 0) return false;
    if (n < 2) {
        prt_zmq_close_parts(parts, n);
        return true;
    }
    uint64_t gen = 0;
    if (zmq_msg_size(&parts[0]) == 8) {
        const uint8_t *g = zmq_msg_data(&parts[0]);
        for (int i = 0; i < 8; i++) gen |= (uint64_t)g[i] << (8 * i);
    }
    if (gen == ss->generation && !too_many) {
        if (ss->lie_every > 0) lie(ss, parts + 1, n - 1);
        for (int i = 1; i < n; i++)
            zmq_msg_send(&parts[i], ss->sock, ZMQ_DONTWAIT | (i + 1 < n ? ZMQ_SNDMORE : 0));
    }
    prt_zmq_close_parts(parts, n);
    return true;
}

/* Encodes READY, with the header's version replaced when told to speak another one. */
static prt_rc_t encode_ready(const worker_opts_t *o, prt_buf_t *buf, prt_err_t *err)
{
    prt_msg_ready_t r = {0};
    r.threads = (uint32_t)o->threads;
    r.credit = (uint32_t)o->credit;
    r.pid = (uint32_t)getpid();
    if (gethostname(r.hostname, sizeof r.hostname - 1) != 0 || !r.hostname[0])
        snprintf(r.hostname, sizeof r.hostname, "localhost");
    prt_rc_t rc = prt_proto_encode_ready(buf, &r, err);
    if (rc == PRT_OK && o->version != PRT_PROTO_VERSION) {
        buf->data[4] = (uint8_t)(o->version & 0xff);
        buf->data[5] = (uint8_t)((o->version >> 8) & 0xff);
    }
    return rc;
}

/* One connection: runs until the coordinator goes silent (returns 0), STOP (1), a refusal
 * (2), the parent's death or a signal (3). */
static int run_session(const worker_opts_t *o, jobloop_t *loop, void *results, session_t *ss,
                       prt_buf_t *buf)
{
    prt_err_t err = {0};
    if (encode_ready(o, buf, &err) != PRT_OK) {
        log_line("%s", err.msg);
        return 2;
    }
    send_buf(ss->sock, buf);
    int64_t last_heard = prt_clock_ms(), next_heartbeat = prt_clock_ms() + HEARTBEAT_MS;
    while (!interrupted) {
        zmq_pollitem_t items[2] = {{ss->sock, 0, ZMQ_POLLIN, 0}, {results, 0, ZMQ_POLLIN, 0}};
        int rc = zmq_poll(items, 2, 100);
        if (rc < 0 && errno != EINTR) {
            log_line("poll: %s", zmq_strerror(errno));
            return 3;
        }
        if (rc > 0 && (items[0].revents & ZMQ_POLLIN)) {
            for (int k = 0; k < 64; k++) {
                zmq_msg_t parts[PRT_PROTO_MAX_FRAMES];
                bool too_many;
                int n = prt_zmq_recv_parts(ss->sock, parts, PRT_PROTO_MAX_FRAMES, &too_many);
                if (n < 0) break;
                handle(o, loop, ss, parts, n, too_many);
                last_heard = prt_clock_ms(); /* the time it took (a SCENE's check) is not silence */
                prt_zmq_close_parts(parts, n);
                if (ss->stop) return 1;
                if (ss->refused) return 2;
            }
        }
        if (rc > 0 && (items[1].revents & ZMQ_POLLIN)) {
            for (int k = 0; k < 64 && forward(ss, results); k++) continue;
        }
        int64_t now = prt_clock_ms();
        if (now >= next_heartbeat) {
            if (prt_proto_encode_heartbeat(buf, NULL) == PRT_OK) send_buf(ss->sock, buf);
            next_heartbeat = now + HEARTBEAT_MS;
        }
        if (parent_gone(o)) return 3;
        if (now - last_heard > SILENT_LIMIT * HEARTBEAT_MS) return 0;
    }
    return 3;
}

static int parse(int argc, char **argv, worker_opts_t *o)
{
    long cores = sysconf(_SC_NPROCESSORS_ONLN);
    o->threads = cores > 0 ? cores : 1;
    o->version = PRT_PROTO_VERSION;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--version")) {
            printf("prt-worker %s\n", PRT_VERSION);
            return 0;
        }
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            usage(stdout);
            return 0;
        }
        if (!strcmp(a, "--simulate")) {
            o->simulate = true;
            continue;
        }
        long *target = NULL, lo = 0, hi = 0;
        if (!strcmp(a, "--threads")) target = &o->threads, lo = 1, hi = PRT_PROTO_MAX_THREADS;
        else if (!strcmp(a, "--credit")) target = &o->credit, lo = 1, hi = PRT_PROTO_MAX_CREDIT;
        else if (!strcmp(a, "--parent-pid")) target = &o->parent_pid, lo = 1, hi = 0x7fffffff;
        else if (!strcmp(a, "--protocol-version")) target = &o->version, lo = 0, hi = 65535;
        else if (strcmp(a, "--connect") && strcmp(a, "--curve-secret") && strcmp(a, "--curve-server")) {
            fprintf(stderr, "prt-worker: unknown option '%s' (try --help)\n", a);
            return 2;
        }
        if (i + 1 >= argc) {
            fprintf(stderr, "prt-worker: %s needs a value\n", a);
            return 2;
        }
        const char *v = argv[++i];
        if (!target) {
            prt_err_t err = {0};
            if (!strcmp(a, "--connect") && cli_check_endpoint(a, v, &err)) {
                fprintf(stderr, "prt-worker: %s\n", err.msg);
                return 2;
            }
            if (!strcmp(a, "--connect")) o->endpoint = v;
            else if (!strcmp(a, "--curve-secret")) o->curve_secret = v;
            else o->curve_server = v;
            continue;
        }
        char *end;
        errno = 0;
        long x = strtol(v, &end, 10);
        if (end == v || *end || errno || x < lo || x > hi) {
            fprintf(stderr, "prt-worker: %s: '%s' is not an integer in %ld..%ld\n", a, v, lo, hi);
            return 2;
        }
        *target = x;
    }
    if (!o->endpoint) {
        fprintf(stderr, "prt-worker: --connect ENDPOINT is required (try --help)\n");
        return 2;
    }
    if (!o->curve_secret != !o->curve_server) {
        fprintf(stderr, "prt-worker: --curve-secret and --curve-server go together\n");
        return 2;
    }
    if (!o->credit) o->credit = 2 * o->threads > PRT_PROTO_MAX_CREDIT ? PRT_PROTO_MAX_CREDIT : 2 * o->threads;
    const char *delay = getenv("PRT_WORKER_JOB_DELAY_MS");
    if (delay && *delay) o->job_delay_ms = strtol(delay, NULL, 10);
    if (o->job_delay_ms < 0 || o->job_delay_ms > 60000) o->job_delay_ms = 0;
    const char *lie = getenv("PRT_WORKER_LIE_EVERY");
    if (lie && *lie) o->lie_every = strtol(lie, NULL, 10);
    if (o->lie_every < 0) o->lie_every = 0;
    return -1;
}

/* Exits with the parent (SIGTERM on its death) and turns SIGINT and SIGTERM into
 * `interrupted`. Returns false when the parent is gone already. */
static bool watch_signals(const worker_opts_t *o)
{
    if (o->parent_pid > 0) {
        prctl(PR_SET_PDEATHSIG, SIGTERM);
        if (parent_gone(o)) return false;
    }
    prt_zmq_catch_signals(on_signal);
    return true;
}

/* The key pair of --curve-secret and the coordinator's key of --curve-server, when given.
 * Returns false, the reason logged, when either is not a usable key file. */
static bool load_keys(const worker_opts_t *o, zcert_t **client, zcert_t **server)
{
    static const uint8_t zero[32] = {0};
    if (!o->curve_secret) return true;
    *client = zcert_load(o->curve_secret);
    *server = zcert_load(o->curve_server);
    if (!*client || !memcmp(zcert_secret_key(*client), zero, sizeof zero)) {
        log_line("--curve-secret %s: not a key file with a secret key", o->curve_secret);
        return false;
    }
    if (!*server) {
        log_line("--curve-server %s: not a readable key file", o->curve_server);
        return false;
    }
    return true;
}

/* A DEALER connected to --connect, CURVE when client is given. NULL with the reason logged
 * and *code set: 1 when no socket could be made, 2 when the endpoint is refused. */
static zsock_t *connect_dealer(const worker_opts_t *o, zcert_t *client, zcert_t *server,
                               int *code)
{
    zsock_t *dealer = zsock_new(ZMQ_DEALER);
    if (!dealer) {
        log_line("cannot create a socket");
        *code = 1;
        return NULL;
    }
    zsock_set_linger(dealer, 0);
    zsock_set_sndhwm(dealer, 0);
    zsock_set_rcvhwm(dealer, 0);
    if (client) {
        zcert_apply(client, dealer);
        zsock_set_curve_serverkey(dealer, zcert_public_txt(server));
    }
    if (zsock_connect(dealer, "%s", o->endpoint) != 0) {
        log_line("cannot connect to '%s': %s", o->endpoint, zmq_strerror(errno));
        zsock_destroy(&dealer);
        *code = 2;
        return NULL;
    }
    return dealer;
}

/* Sleeps backoff_ms in steps of 0.1 s. Returns false when a signal or the parent's death
 * ended the wait. */
static bool wait_backoff(const worker_opts_t *o, int64_t backoff_ms)
{
    int64_t until = prt_clock_ms() + backoff_ms;
    while (prt_clock_ms() < until && !interrupted && !parent_gone(o)) {
        struct timespec ts = {0, 100 * 1000 * 1000};
        nanosleep(&ts, NULL);
    }
    return !interrupted && !parent_gone(o);
}

/* Connects, runs a session, and connects again with backoff while the coordinator is silent.
 * Returns the exit code: 0 on STOP or the parent's death while waiting, 1 on a refusal, 1 or
 * 2 when no connection can be made, 130 on a signal while waiting. A signal or the parent's
 * death during a session leaves the process at once. */
static int serve(const worker_opts_t *o, jobloop_t *loop, zsock_t *results, zcert_t *client,
                 zcert_t *server, prt_buf_t *buf)
{
    session_t ss = {0};
    ss.lie_every = o->lie_every;
    int64_t backoff = BACKOFF_FIRST_MS;
    for (;;) {
        int code = 1;
        zsock_t *dealer = connect_dealer(o, client, server, &code);
        if (!dealer) return code;
        ss.sock = zsock_resolve(dealer);
        ss.generation++;
        ss.heard = false;
        int end = run_session(o, loop, zsock_resolve(results), &ss, buf);
        zsock_destroy(&dealer);
        ss.sock = NULL;
        jobloop_drop(loop);
        if (end == 1) return 0;
        if (end == 2) return 1;
        if (end == 3) {
            /* A signal or the parent's death: the jobs in hand are worthless now, and waiting
             * for them would keep an orphan alive; leave at once. */
            if (ss.lie_every > 0)
                log_line("PRT_WORKER_LIE_EVERY=%ld (testing aid): %llu results sent",
                         ss.lie_every, (unsigned long long)ss.results);
            fflush(stderr);
            _exit(interrupted ? 130 : 0);
        }
        if (ss.heard) backoff = BACKOFF_FIRST_MS;
        log_line("coordinator at %s is not answering; connecting again in %lld s", o->endpoint,
                 (long long)(backoff / 1000));
        if (!wait_backoff(o, backoff)) return interrupted ? 130 : 0;
        backoff = backoff * 2 > BACKOFF_MAX_MS ? BACKOFF_MAX_MS : backoff * 2;
    }
}

int main(int argc, char **argv)
{
    worker_opts_t o = {0};
    int code = parse(argc, argv, &o);
    if (code >= 0) return code;
    if (!watch_signals(&o)) return 0;
    prt_err_t err = {0};
    prt_buf_t buf = {0};
    jobloop_t *loop = NULL;
    zcert_t *client = NULL, *server = NULL;
    code = 1;
    zsock_t *results = zsock_new_pull("@" RESULTS_ENDPOINT);
    if (!results) {
        log_line("cannot bind %s", RESULTS_ENDPOINT);
        goto done;
    }
    zsock_set_rcvhwm(results, 0);
    if (!load_keys(&o, &client, &server)) {
        code = 2;
        goto done;
    }
    loop = jobloop_new((int)o.threads, RESULTS_ENDPOINT, (int)o.job_delay_ms, &err);
    if (!loop) {
        log_line("%s", err.msg);
        goto done;
    }
    if (o.simulate) {
        jobloop_simulate(loop);
        log_line("--simulate (testing aid): results are zeros, not computed; use a throw-away "
                 "cache");
    }
    code = serve(&o, loop, results, client, server, &buf);
done:
    jobloop_destroy(&loop);
    zsock_destroy(&results);
    zcert_destroy(&client);
    zcert_destroy(&server);
    prt_buf_free(&buf);
    return code;
}
