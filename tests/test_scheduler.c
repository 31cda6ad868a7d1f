/* test_scheduler.c: the bake's scheduler (farm.h, "Scheduler") driven without sockets or
 * processes: worker identities are made-up bytes, READY messages are filled structs and time
 * is the now_ms each call is given. Dispatch by credit and queue order, resume from a partial
 * cache, what becomes of answers, leases, heartbeats, lost and dropped workers, ERRORs and
 * the end of the bake, each with exact expected values. */
#include "testutil.h"

#include "farm.h"

#include <stdio.h>
#include <string.h>

#define NO_HEARTBEAT_MS 1000000000 /* a heartbeat interval no test reaches */
#define NO_LEASE_MS 1000000000     /* a lease no test reaches */

/* The log lines farm_tick gave, in order. */
typedef struct log_capture {
    int count;            /* lines logged */
    char lines[16][512];  /* the first 16 of them */
} log_capture_t;

static void capture(void *ctx, const char *line)
{
    log_capture_t *c = ctx;
    if (c->count < 16) snprintf(c->lines[c->count], sizeof c->lines[0], "%s", line);
    c->count++;
}

/* Registers worker `name` (its identity is the name's bytes) with this credit, pid and host,
 * 2 threads, at now_ms; fails the test if the scheduler refuses it. */
static int add_worker(farm_t *f, const char *name, uint32_t credit, uint32_t pid,
                      const char *host, int64_t now_ms)
{
    prt_msg_ready_t r = {0};
    r.threads = 2;
    r.credit = credit;
    r.pid = pid;
    snprintf(r.hostname, sizeof r.hostname, "%s", host);
    int w = farm_worker_add(f, name, strlen(name), &r, now_ms);
    assert_true(w >= 0);
    return w;
}

/* Dispatches one job and checks it is job `job` for worker `worker`. */
static void expect_dispatch(farm_t *f, int64_t now_ms, int worker, size_t job)
{
    int w = -1;
    size_t j = (size_t)-1;
    assert_true(farm_dispatch(f, now_ms, &w, &j));
    assert_int_equal(w, worker);
    assert_int_equal(j, job);
}

static void expect_no_dispatch(farm_t *f, int64_t now_ms)
{
    int w = -1;
    size_t j = (size_t)-1;
    assert_false(farm_dispatch(f, now_ms, &w, &j));
}

static farm_worker_info_t info_of(const farm_t *f, int w)
{
    farm_worker_info_t i;
    farm_worker_get(f, w, &i);
    return i;
}

/* Answers job j from worker w: accepted and stored. */
static void finish(farm_t *f, int w, size_t j)
{
    assert_int_equal(farm_result(f, w, j), FARM_ACCEPT);
    farm_job_done(f, j);
}

static void expect_failed(const farm_t *f, const char *message)
{
    const char *why = NULL;
    assert_true(farm_failed(f, &why));
    assert_string_equal(why, message);
}

/* ---------------------------------------------------------------------------------------
 * Dispatch. */

/* A worker of credit 2 holds at most 2 jobs, and gets the next one once it answers. */
static void test_credit_limits_a_worker(void **state)
{
    (void)state;
    farm_t *f = farm_new(5, NULL, NO_LEASE_MS, NO_HEARTBEAT_MS, 4);
    assert_non_null(f);
    assert_int_equal(farm_job_count(f), 5);
    assert_int_equal(farm_jobs_queued(f), 5);
    assert_int_equal(farm_jobs_done(f), 0);
    assert_int_equal(farm_workers_alive(f), 0);
    expect_no_dispatch(f, 0); /* no worker yet */

    int a = add_worker(f, "A", 2, 11, "hostA", 0);
    assert_int_equal(a, 0);
    assert_int_equal(farm_workers_alive(f), 1);
    assert_int_equal(farm_worker_slots(f), 1);
    farm_worker_info_t i = info_of(f, a);
    assert_int_equal(i.pid, 11);
    assert_string_equal(i.hostname, "hostA");
    assert_int_equal(i.threads, 2);
    assert_int_equal(i.credit, 2);
    assert_int_equal(i.held, 0);
    assert_int_equal(i.done, 0);
    assert_true(i.alive);

    expect_dispatch(f, 0, a, 0);
    expect_dispatch(f, 0, a, 1);
    expect_no_dispatch(f, 0); /* credit spent */
    assert_int_equal(info_of(f, a).held, 2);
    assert_int_equal(farm_jobs_queued(f), 3);

    finish(f, a, 0);
    assert_int_equal(info_of(f, a).held, 1);
    assert_int_equal(info_of(f, a).done, 1);
    assert_int_equal(farm_jobs_done(f), 1);
    expect_dispatch(f, 1, a, 2);
    expect_no_dispatch(f, 1);
    assert_int_equal(farm_jobs_queued(f), 2);
    farm_destroy(&f);
    assert_null(f);
    farm_destroy(&f); /* safe twice */
}

/* Two workers share the queue: each job goes to the worker with the most free credit (the
 * first slot on a tie), in queue order. */
static void test_workers_share_in_queue_order(void **state)
{
    (void)state;
    farm_t *f = farm_new(6, NULL, NO_LEASE_MS, NO_HEARTBEAT_MS, 4);
    int a = add_worker(f, "A", 2, 11, "hostA", 0);
    int b = add_worker(f, "B", 3, 12, "hostB", 0);
    assert_int_equal(b, 1);
    expect_dispatch(f, 0, b, 0); /* free: A 2, B 3 */
    expect_dispatch(f, 0, a, 1); /* A 2, B 2: the first slot */
    expect_dispatch(f, 0, b, 2); /* A 1, B 2 */
    expect_dispatch(f, 0, a, 3); /* A 1, B 1 */
    expect_dispatch(f, 0, b, 4); /* A 0, B 1 */
    expect_no_dispatch(f, 0);    /* A 0, B 0 */
    assert_int_equal(info_of(f, a).held, 2);
    assert_int_equal(info_of(f, b).held, 3);
    assert_int_equal(farm_jobs_queued(f), 1);

    finish(f, a, 3);
    expect_dispatch(f, 0, a, 5);
    assert_int_equal(farm_jobs_queued(f), 0);
    expect_no_dispatch(f, 0); /* credit left on nobody, nothing queued */
    finish(f, b, 4);
    expect_no_dispatch(f, 0); /* credit on B, nothing queued */
    farm_destroy(&f);
}

/* done[j] marks jobs already in the cache: counted done and reused, never dispatched. */
static void test_resume_from_partial_cache(void **state)
{
    (void)state;
    const uint8_t done[5] = {1, 0, 1, 0, 0};
    farm_t *f = farm_new(5, done, NO_LEASE_MS, NO_HEARTBEAT_MS, 4);
    assert_int_equal(farm_jobs_reused(f), 2);
    assert_int_equal(farm_jobs_done(f), 2);
    assert_int_equal(farm_jobs_queued(f), 3);
    assert_false(farm_finished(f));

    int a = add_worker(f, "A", 8, 11, "hostA", 0);
    expect_dispatch(f, 0, a, 1);
    expect_dispatch(f, 0, a, 3);
    expect_dispatch(f, 0, a, 4);
    expect_no_dispatch(f, 0);
    /* A reused job cannot be answered: nobody holds it. */
    assert_int_equal(farm_result(f, a, 0), FARM_NOT_HELD);
    finish(f, a, 1);
    finish(f, a, 3);
    assert_false(farm_finished(f));
    finish(f, a, 4);
    assert_true(farm_finished(f));
    assert_int_equal(farm_jobs_done(f), 5);
    assert_int_equal(farm_jobs_reused(f), 2);
    assert_int_equal(info_of(f, a).done, 3);
    farm_destroy(&f);

    /* Everything cached: finished before any worker. */
    const uint8_t all[3] = {1, 1, 1};
    f = farm_new(3, all, NO_LEASE_MS, NO_HEARTBEAT_MS, 4);
    assert_true(farm_finished(f));
    assert_int_equal(farm_jobs_reused(f), 3);
    assert_int_equal(farm_jobs_queued(f), 0);
    add_worker(f, "A", 8, 11, "hostA", 0);
    expect_no_dispatch(f, 0);
    farm_destroy(&f);
}

/* ---------------------------------------------------------------------------------------
 * Answers and ids. */

static void test_result_answers(void **state)
{
    (void)state;
    farm_t *f = farm_new(3, NULL, NO_LEASE_MS, NO_HEARTBEAT_MS, 4);
    int a = add_worker(f, "A", 1, 11, "hostA", 0);
    int b = add_worker(f, "B", 1, 12, "hostB", 0);
    expect_dispatch(f, 0, a, 0);
    expect_dispatch(f, 0, b, 1);

    assert_int_equal(farm_result(f, b, 0), FARM_NOT_HELD); /* A's job */
    assert_int_equal(farm_result(f, a, 2), FARM_NOT_HELD); /* queued, nobody's */
    assert_int_equal(farm_result(f, a, 3), FARM_NOT_HELD); /* no such job */
    assert_int_equal(farm_result(f, a, (size_t)-1), FARM_NOT_HELD);
    assert_int_equal(farm_result(f, -1, 0), FARM_NOT_HELD);  /* no such worker */
    assert_int_equal(farm_result(f, 7, 0), FARM_NOT_HELD);
    assert_int_equal(info_of(f, a).held, 1); /* none of these released A's hold */

    assert_int_equal(farm_result(f, a, 0), FARM_ACCEPT);
    assert_int_equal(info_of(f, a).held, 0);
    assert_int_equal(info_of(f, a).done, 1);
    farm_job_done(f, 0);
    farm_job_done(f, 0); /* twice: counted once */
    assert_int_equal(farm_jobs_done(f), 1);
    assert_int_equal(farm_result(f, a, 0), FARM_NOT_HELD); /* answered already */
    assert_int_equal(info_of(f, a).done, 1);
    farm_destroy(&f);
}

/* A lease moves after it expires; the late answer of the first holder is a duplicate when the
 * new holder answered first, and accepted (first result wins) when it comes first. */
static void test_late_answer_after_lease_moved(void **state)
{
    (void)state;
    log_capture_t log = {0};
    farm_t *f = farm_new(1, NULL, 1000, NO_HEARTBEAT_MS, 4);
    int a = add_worker(f, "A", 1, 11, "hostA", 0);
    expect_dispatch(f, 0, a, 0);
    farm_tick(f, 1001, capture, &log);
    assert_int_equal(log.count, 1);
    int b = add_worker(f, "B", 1, 12, "hostB", 1001);
    expect_dispatch(f, 1001, b, 0);
    finish(f, b, 0);
    assert_true(farm_finished(f));
    assert_int_equal(info_of(f, a).held, 1); /* A still works on it */
    assert_int_equal(farm_result(f, a, 0), FARM_DUPLICATE);
    assert_int_equal(info_of(f, a).held, 0);
    assert_int_equal(info_of(f, a).done, 0);
    assert_int_equal(farm_jobs_done(f), 1);
    farm_destroy(&f);

    f = farm_new(1, NULL, 1000, NO_HEARTBEAT_MS, 4);
    a = add_worker(f, "A", 1, 11, "hostA", 0);
    expect_dispatch(f, 0, a, 0);
    farm_tick(f, 1001, NULL, NULL);
    b = add_worker(f, "B", 1, 12, "hostB", 1001);
    expect_dispatch(f, 1001, b, 0);
    finish(f, a, 0); /* the first holder answers first */
    assert_true(farm_finished(f));
    assert_int_equal(farm_result(f, b, 0), FARM_DUPLICATE);
    assert_int_equal(info_of(f, a).done, 1);
    assert_int_equal(info_of(f, b).done, 0);
    assert_int_equal(info_of(f, b).held, 0);
    farm_destroy(&f);
}

static void test_job_ids(void **state)
{
    (void)state;
    farm_t *f = farm_new(4, NULL, NO_LEASE_MS, NO_HEARTBEAT_MS, 4);
    uint64_t nonce = farm_job_id(f, 0) >> 32;
    assert_true(nonce >= 1 && nonce <= 0x7fffffffu);
    for (size_t j = 0; j < 4; j++) {
        uint64_t id = farm_job_id(f, j);
        assert_int_equal(id >> 32, nonce);
        assert_int_equal(id & 0xffffffffu, j + 1);
        size_t back = (size_t)-1;
        assert_true(farm_job_lookup(f, id, &back));
        assert_int_equal(back, j);
    }
    size_t j = 99;
    assert_false(farm_job_lookup(f, 0, &j));
    assert_false(farm_job_lookup(f, nonce << 32, &j));             /* low part 0 */
    assert_false(farm_job_lookup(f, (nonce << 32) | 5, &j));       /* job 4 of 4 */
    assert_false(farm_job_lookup(f, (nonce << 32) | 0xffffffffu, &j));
    assert_false(farm_job_lookup(f, farm_job_id(f, 0) ^ (1ull << 32), &j)); /* other nonce */
    assert_false(farm_job_lookup(f, farm_job_id(f, 0) | (1ull << 63), &j));
    assert_int_equal(j, 99); /* untouched on a miss */

    /* Another farm (another run) draws another nonce; its ids are unknown here. Nonces are
     * random 31-bit numbers: draw again on the rare equal one. */
    farm_t *g = NULL;
    for (int tries = 0; tries < 8; tries++) {
        g = farm_new(4, NULL, NO_LEASE_MS, NO_HEARTBEAT_MS, 4);
        if (farm_job_id(g, 0) >> 32 != nonce) break;
        farm_destroy(&g);
    }
    assert_non_null(g);
    for (size_t k = 0; k < 4; k++) {
        assert_false(farm_job_lookup(f, farm_job_id(g, k), &j));
        assert_false(farm_job_lookup(g, farm_job_id(f, k), &j));
    }
    farm_destroy(&g);
    farm_destroy(&f);
}

/* ---------------------------------------------------------------------------------------
 * Leases. */

static void test_lease_expires(void **state)
{
    (void)state;
    log_capture_t log = {0};
    farm_t *f = farm_new(3, NULL, 5000, NO_HEARTBEAT_MS, 4);
    int a = add_worker(f, "A", 2, 101, "hostA", 0);
    expect_dispatch(f, 0, a, 0);
    expect_dispatch(f, 1000, a, 1);
    assert_int_equal(farm_jobs_queued(f), 1);

    farm_tick(f, 5000, capture, &log); /* job 0 is exactly lease_ms old: kept */
    assert_int_equal(log.count, 0);
    assert_int_equal(farm_jobs_queued(f), 1);

    farm_tick(f, 5001, capture, &log);
    assert_int_equal(log.count, 1);
    assert_string_equal(log.lines[0], "job 0: lease of 5 s expired on worker 101@hostA");
    assert_int_equal(farm_jobs_queued(f), 2);
    assert_false(farm_failed(f, NULL));
    assert_true(info_of(f, a).alive);

    farm_tick(f, 6001, capture, &log);
    assert_int_equal(log.count, 2);
    assert_string_equal(log.lines[1], "job 1: lease of 5 s expired on worker 101@hostA");
    assert_int_equal(farm_jobs_queued(f), 3);
    farm_tick(f, 6001, capture, &log); /* nothing more to expire */
    assert_int_equal(log.count, 2);

    /* The requeued jobs go to the back of the queue. */
    int b = add_worker(f, "B", 3, 102, "hostB", 6001);
    expect_dispatch(f, 6001, b, 2);
    expect_dispatch(f, 6001, b, 0);
    expect_dispatch(f, 6001, b, 1);
    farm_destroy(&f);
}

/* A result accepted but not yet stored (the batch waits up to 50 ms) has no lease to expire
 * and no worker to lose: neither requeues it nor counts a failure; a late answer of another
 * holder is a duplicate; an unusable one still goes back to the queue. */
static void test_accepted_result_is_in_hand(void **state)
{
    (void)state;
    log_capture_t log = {0};
    farm_t *f = farm_new(2, NULL, 5000, 1000, 1);
    int a = add_worker(f, "A", 2, 101, "hostA", 0);
    expect_dispatch(f, 0, a, 0);
    expect_dispatch(f, 0, a, 1);
    assert_int_equal(farm_result(f, a, 0), FARM_ACCEPT);
    farm_tick(f, 5001, capture, &log); /* the worker is lost (silent 5 s): job 1 goes back */
    assert_int_equal(log.count, 1);
    assert_string_equal(log.lines[0], "worker 101@hostA lost: no message for 5.0 s");
    assert_int_equal(farm_jobs_queued(f), 1); /* job 0 is in hand */
    expect_failed(f, "job 1 failed 1 times; last: worker 101@hostA stopped answering");
    farm_destroy(&f);

    f = farm_new(2, NULL, 5000, NO_HEARTBEAT_MS, 4);
    a = add_worker(f, "A", 2, 101, "hostA", 0);
    expect_dispatch(f, 0, a, 0);
    expect_dispatch(f, 0, a, 1);
    assert_int_equal(farm_result(f, a, 0), FARM_ACCEPT);
    farm_tick(f, 9000, NULL, NULL);
    assert_int_equal(farm_jobs_queued(f), 1); /* only job 1 */
    assert_int_equal(farm_worker_lost_pid(f, 101, "hostA", "exited"), 1);
    assert_int_equal(farm_jobs_queued(f), 1); /* job 0 still in hand */
    int b = add_worker(f, "B", 2, 102, "hostB", 9000);
    expect_dispatch(f, 9000, b, 1);
    expect_no_dispatch(f, 9000);
    farm_job_done(f, 0);
    assert_int_equal(farm_jobs_done(f), 1);
    /* A result in hand that cannot be stored goes back. */
    assert_int_equal(farm_result(f, b, 1), FARM_ACCEPT);
    farm_job_failed(f, -1, 1, "could not be stored");
    assert_int_equal(farm_jobs_queued(f), 1);
    expect_dispatch(f, 9000, b, 1);
    assert_int_equal(farm_result(f, b, 1), FARM_ACCEPT);
    farm_job_done(f, 1);
    assert_true(farm_finished(f));
    assert_false(farm_failed(f, NULL));
    farm_destroy(&f);
}

/* A job whose lease expires max_failures times on workers that answered other jobs fails
 * the bake, with the last failure's message; a failed bake dispatches nothing more. */
static void test_lease_failures_fail_the_bake(void **state)
{
    (void)state;
    log_capture_t log = {0};
    farm_t *f = farm_new(4, NULL, 2000, NO_HEARTBEAT_MS, 3);
    int ws[3];
    for (int k = 0; k < 3; k++) { /* three workers, each answering a job first */
        char name[8];
        snprintf(name, sizeof name, "w%d", k + 1);
        ws[k] = add_worker(f, name, 1, (uint32_t)k + 1, "host", 0);
    }
    for (int k = 0; k < 3; k++) expect_dispatch(f, 0, ws[k], (size_t)k);
    for (int k = 0; k < 3; k++) finish(f, ws[k], (size_t)k);
    int64_t t = 0;
    for (int attempt = 1; attempt <= 3; attempt++) {
        expect_dispatch(f, t, ws[attempt - 1], 3); /* the others' credit is taken by it */
        assert_false(farm_failed(f, NULL));
        t += 2001;
        farm_tick(f, t, capture, &log);
        assert_int_equal(log.count, attempt);
    }
    assert_string_equal(log.lines[2], "job 3: lease of 2 s expired on worker 3@host");
    expect_failed(f, "job 3 failed 3 times; last: job 3: lease of 2 s expired on worker 3@host");
    assert_false(farm_finished(f));
    int w = add_worker(f, "w4", 4, 4, "host", t);
    assert_true(w >= 0);
    assert_int_equal(farm_jobs_queued(f), 1);
    expect_no_dispatch(f, t); /* job 3 is queued, but the bake has failed */
    farm_destroy(&f);
}

/* ---------------------------------------------------------------------------------------
 * Heartbeats and lost workers. */

static void test_silent_worker_is_lost(void **state)
{
    (void)state;
    log_capture_t log = {0};
    farm_t *f = farm_new(4, NULL, NO_LEASE_MS, 1000, 4);
    int a = add_worker(f, "A", 2, 1, "hostA", 0);
    int b = add_worker(f, "B", 2, 2, "hostB", 0);
    expect_dispatch(f, 0, a, 0);
    expect_dispatch(f, 0, b, 1);
    expect_dispatch(f, 0, a, 2);
    expect_dispatch(f, 0, b, 3);
    for (int64_t t = 1000; t <= 3000; t += 1000) {
        farm_worker_seen(f, b, t);
        farm_tick(f, t, capture, &log);
    }
    assert_int_equal(log.count, 0); /* A: exactly 3 intervals, not more */
    assert_int_equal(farm_workers_alive(f), 2);

    farm_tick(f, 3001, capture, &log);
    assert_int_equal(log.count, 1);
    assert_string_equal(log.lines[0], "worker 1@hostA lost: no message for 3.0 s");
    assert_int_equal(farm_workers_alive(f), 1);
    assert_int_equal(farm_worker_slots(f), 2);
    farm_worker_info_t ia = info_of(f, a);
    assert_false(ia.alive);
    assert_int_equal(ia.held, 0);
    assert_true(info_of(f, b).alive);
    assert_int_equal(info_of(f, b).held, 2);
    assert_int_equal(farm_jobs_queued(f), 2);
    assert_int_equal(farm_worker_find(f, "A", 1), -1);
    assert_int_equal(farm_worker_find(f, "B", 1), b);
    assert_int_equal(farm_result(f, a, 0), FARM_NOT_HELD); /* a lost worker holds nothing */

    /* B keeps talking: never lost. */
    for (int64_t t = 4000; t <= 20000; t += 1000) {
        farm_worker_seen(f, b, t);
        farm_tick(f, t + 999, capture, &log);
    }
    assert_int_equal(log.count, 1);
    assert_int_equal(farm_workers_alive(f), 1);

    /* A comes back (READY, same identity): a new slot, and A's old jobs in queue order. */
    int a2 = add_worker(f, "A", 2, 1, "hostA", 20000);
    assert_int_equal(a2, 2);
    assert_int_equal(farm_worker_find(f, "A", 1), a2);
    assert_int_equal(farm_workers_alive(f), 2);
    expect_dispatch(f, 20000, a2, 0);
    expect_dispatch(f, 20000, a2, 2);
    expect_no_dispatch(f, 20000);
    farm_destroy(&f);
}

/* A worker given quiet time (checking the SCENE it was sent) is lost only three heartbeat
 * intervals after it ends, however early its last message came. */
static void test_quiet_worker_is_not_lost(void **state)
{
    (void)state;
    log_capture_t log = {0};
    farm_t *f = farm_new(2, NULL, NO_LEASE_MS, 1000, 4);
    int a = add_worker(f, "A", 2, 1, "hostA", 0);
    farm_worker_seen(f, a, 500);
    farm_worker_quiet(f, a, 10000);
    for (int64_t t = 1000; t <= 13000; t += 1000) farm_tick(f, t, capture, &log);
    assert_int_equal(log.count, 0);
    assert_true(info_of(f, a).alive);
    farm_tick(f, 13001, capture, &log);
    assert_int_equal(log.count, 1);
    assert_string_equal(log.lines[0], "worker 1@hostA lost: no message for 12.5 s");
    assert_false(info_of(f, a).alive);
    farm_destroy(&f);
}

/* A lost worker's jobs count a failure each (here the only attempt allowed) once it had a
 * result accepted; before that, its loss tells nothing about the jobs and counts nothing. */
static void test_silent_worker_counts_failures(void **state)
{
    (void)state;
    farm_t *f = farm_new(3, NULL, NO_LEASE_MS, 1000, 1);
    int a = add_worker(f, "A", 2, 1, "hostA", 0);
    expect_dispatch(f, 0, a, 0);
    expect_dispatch(f, 0, a, 1);
    finish(f, a, 0);
    expect_dispatch(f, 0, a, 2);
    farm_tick(f, 3001, NULL, NULL);
    assert_int_equal(farm_workers_alive(f), 0);
    expect_failed(f, "job 1 failed 1 times; last: worker 1@hostA stopped answering");
    farm_destroy(&f);

    f = farm_new(2, NULL, NO_LEASE_MS, 1000, 1);
    a = add_worker(f, "A", 2, 1, "hostA", 0);
    expect_dispatch(f, 0, a, 0);
    expect_dispatch(f, 0, a, 1);
    farm_tick(f, 3001, NULL, NULL);
    assert_int_equal(farm_workers_alive(f), 0);
    assert_false(farm_failed(f, NULL));
    assert_int_equal(farm_jobs_queued(f), 2);
    farm_destroy(&f);
}

/* Slow start: a worker of credit 8 holds 4 jobs until it answers, one more for each result
 * accepted up to its credit, and half as many after an expired lease. */
static void test_window_slow_start(void **state)
{
    (void)state;
    farm_t *f = farm_new(20, NULL, 1000, NO_HEARTBEAT_MS, 4);
    int a = add_worker(f, "A", 8, 1, "hostA", 0);
    assert_int_equal(info_of(f, a).window, FARM_FIRST_WINDOW);
    for (size_t j = 0; j < 4; j++) expect_dispatch(f, 0, a, j);
    expect_no_dispatch(f, 0);
    finish(f, a, 0); /* window 5, held 3 */
    expect_dispatch(f, 0, a, 4);
    expect_dispatch(f, 0, a, 5);
    expect_no_dispatch(f, 0);
    for (size_t j = 1; j <= 5; j++) finish(f, a, j); /* window 8 (its credit), held 0 */
    assert_int_equal(info_of(f, a).window, 8);
    for (size_t j = 6; j < 14; j++) expect_dispatch(f, 10, a, j);
    expect_no_dispatch(f, 10);
    farm_tick(f, 1011, NULL, NULL); /* 8 expiries with no answer: cut off at the third */
    assert_true(info_of(f, a).cut_off);
    assert_false(info_of(f, a).alive);
    assert_false(farm_failed(f, NULL)); /* its expiries are its own failure: none counted */
    assert_int_equal(farm_jobs_queued(f), 14);

    /* A worker that answered: an expiry halves its window (5 to 2), its late answer is
     * accepted and widens it again. */
    int b = add_worker(f, "B", 8, 2, "hostB", 2000);
    expect_dispatch(f, 2000, b, 14);
    finish(f, b, 14);
    assert_int_equal(info_of(f, b).window, 5);
    expect_dispatch(f, 2000, b, 15);
    farm_tick(f, 3001, NULL, NULL);
    assert_int_equal(info_of(f, b).window, 2);
    assert_true(info_of(f, b).alive);
    finish(f, b, 15);
    assert_int_equal(info_of(f, b).window, 3);
    assert_false(farm_failed(f, NULL));
    farm_destroy(&f);
}

/* A hoarder (credit 256, heartbeats, never answers) holds FARM_FIRST_WINDOW jobs, is cut off
 * at its third expiry (logged once) and its identity refused; one fresh hoarder after
 * another on the same job never fails the bake; the honest worker does every job. */
static void test_hoarder_is_starved(void **state)
{
    (void)state;
    log_capture_t log = {0};
    farm_t *f = farm_new(12, NULL, 1000, NO_HEARTBEAT_MS, 2);
    int h = add_worker(f, "H", 256, 66, "evil", 0);
    add_worker(f, "A", 2, 1, "hostA", 0);
    int got[2] = {0, 0};
    for (int k = 0; k < 6; k++) {
        int w = -1;
        size_t j;
        assert_true(farm_dispatch(f, 0, &w, &j));
        got[w == h ? 0 : 1]++;
    }
    expect_no_dispatch(f, 0);
    assert_int_equal(got[0], FARM_FIRST_WINDOW);
    assert_int_equal(got[1], 2);
    farm_tick(f, 1001, capture, &log);
    assert_int_equal(log.count, 2 + 3 + 1); /* 6 expiries, and the cut-off after H's third */
    assert_string_equal(log.lines[3], "worker 66@evil cut off: 3 leases expired with no answer; "
                                      "it gets no more jobs");
    assert_false(farm_failed(f, NULL));
    assert_true(farm_worker_was_cut_off(f, "H", 1));
    assert_false(farm_worker_was_cut_off(f, "A", 1));
    assert_int_equal(farm_worker_find(f, "H", 1), -1);

    /* Fresh hoarders, one after the other, each holding the first queued job past its lease. */
    int64_t t = 1001;
    for (int k = 0; k < 6; k++) {
        char name[8];
        snprintf(name, sizeof name, "H%d", k);
        int hk = add_worker(f, name, 1, 67, "evil", t);
        int w = -1;
        size_t j;
        assert_true(farm_dispatch(f, t, &w, &j));
        assert_int_equal(w, hk);
        t += 1001;
        farm_tick(f, t, NULL, NULL);
        assert_false(farm_failed(f, NULL));
    }
    farm_destroy(&f);
}

static void test_lost_pid(void **state)
{
    (void)state;
    farm_t *f = farm_new(3, NULL, NO_LEASE_MS, NO_HEARTBEAT_MS, 2);
    int a = add_worker(f, "A", 1, 7, "hostA", 0);
    int b = add_worker(f, "B", 1, 7, "hostB", 0); /* same pid, another host */
    int c = add_worker(f, "C", 1, 8, "hostA", 0);
    expect_dispatch(f, 0, a, 0);
    expect_dispatch(f, 0, b, 1);
    expect_dispatch(f, 0, c, 2);

    assert_int_equal(farm_worker_lost_pid(f, 7, "hostA", "exited with status 1"), 1);
    assert_false(info_of(f, a).alive);
    assert_int_equal(info_of(f, a).held, 0);
    assert_true(info_of(f, b).alive);
    assert_true(info_of(f, c).alive);
    assert_int_equal(farm_workers_alive(f), 2);
    assert_int_equal(farm_jobs_queued(f), 1);
    assert_false(farm_failed(f, NULL));
    assert_int_equal(farm_worker_lost_pid(f, 7, "hostA", "exited with status 1"), 0);
    assert_int_equal(farm_worker_lost_pid(f, 9, "hostA", "exited"), 0);

    /* Job 0 goes to the next free worker; its second loss is its last attempt. */
    finish(f, c, 2);
    expect_dispatch(f, 0, c, 0);
    assert_int_equal(farm_worker_lost_pid(f, 8, "hostA", "killed by signal 9"), 1);
    expect_failed(f, "job 0 failed 2 times; last: worker 8@hostA killed by signal 9");
    farm_destroy(&f);
}

/* A dropped worker (malformed answer) gets no more jobs; its jobs go back to the queue
 * without counting failures, however often it happens. */
static void test_drop_counts_no_failure(void **state)
{
    (void)state;
    farm_t *f = farm_new(2, NULL, NO_LEASE_MS, NO_HEARTBEAT_MS, 1);
    int a = add_worker(f, "A", 2, 1, "hostA", 0);
    expect_dispatch(f, 0, a, 0);
    expect_dispatch(f, 0, a, 1);
    farm_worker_drop(f, a, "sent a malformed result");
    assert_false(farm_failed(f, NULL));
    assert_false(info_of(f, a).alive);
    assert_int_equal(info_of(f, a).held, 0);
    assert_int_equal(farm_workers_alive(f), 0);
    assert_int_equal(farm_jobs_queued(f), 2);
    assert_int_equal(farm_worker_find(f, "A", 1), -1);
    expect_no_dispatch(f, 0);
    assert_int_equal(farm_result(f, a, 0), FARM_NOT_HELD);
    farm_worker_drop(f, a, "again");  /* already dropped: nothing */
    farm_worker_drop(f, -1, "none");  /* no such worker: nothing */
    farm_worker_drop(f, 5, "none");

    /* A hostile peer registering again and again under new identities, each dropped while
     * holding both jobs (max_failures is 1): the bake never fails. */
    for (int k = 0; k < 10; k++) {
        char name[8];
        snprintf(name, sizeof name, "H%d", k);
        int h = add_worker(f, name, 2, 66, "evil", k);
        expect_dispatch(f, k, h, 0);
        expect_dispatch(f, k, h, 1);
        farm_worker_drop(f, h, "sent a malformed result");
        assert_false(farm_failed(f, NULL));
    }
    assert_int_equal(farm_jobs_queued(f), 2);

    int b = add_worker(f, "B", 2, 2, "hostB", 10);
    expect_dispatch(f, 10, b, 0);
    expect_dispatch(f, 10, b, 1);
    finish(f, b, 0);
    finish(f, b, 1);
    assert_true(farm_finished(f));
    assert_false(farm_failed(f, NULL));
    farm_destroy(&f);
}

/* ---------------------------------------------------------------------------------------
 * ERRORs. */

/* The holder's ERROR counts a failure and requeues the job; the last attempt fails the bake. */
static void test_error_from_holder(void **state)
{
    (void)state;
    farm_t *f = farm_new(2, NULL, NO_LEASE_MS, NO_HEARTBEAT_MS, 2);
    int a = add_worker(f, "A", 1, 1, "hostA", 0);
    farm_worker_trust(f, a); /* a local pool worker: its failures count from the first */
    expect_dispatch(f, 0, a, 0);
    assert_false(farm_job_failed(f, a, 0, "worker 1@hostA: out of memory"));
    assert_false(farm_failed(f, NULL));
    assert_int_equal(info_of(f, a).held, 0);
    assert_int_equal(farm_jobs_queued(f), 2);
    expect_dispatch(f, 0, a, 1); /* the failed job went to the back */
    finish(f, a, 1);
    expect_dispatch(f, 0, a, 0);
    farm_job_failed(f, a, 0, "worker 1@hostA: out of memory");
    expect_failed(f, "job 0 failed 2 times; last: worker 1@hostA: out of memory");
    expect_no_dispatch(f, 0);
    farm_destroy(&f);
}

/* ERRORs from a remote peer that never gave a result say nothing about the jobs: requeued
 * uncounted, and its third cuts it off; once a peer has had a result accepted, they count. */
static void test_error_from_unproven_peer(void **state)
{
    (void)state;
    farm_t *f = farm_new(8, NULL, NO_LEASE_MS, NO_HEARTBEAT_MS, 2);
    int p = add_worker(f, "P", 64, 7, "evil", 0);
    for (size_t j = 0; j < FARM_FIRST_WINDOW; j++) expect_dispatch(f, 0, p, j);
    assert_false(farm_job_failed(f, p, 0, "worker 7@evil: no"));
    assert_false(farm_job_failed(f, p, 1, "worker 7@evil: no"));
    assert_true(farm_job_failed(f, p, 2, "worker 7@evil: no")); /* the third: cut off */
    assert_true(farm_worker_was_cut_off(f, "P", 1));
    assert_int_equal(info_of(f, p).held, 0);
    assert_false(farm_failed(f, NULL));
    assert_int_equal(farm_jobs_queued(f), 8); /* job 3 went back with the cut-off */
    /* Fresh peers, one after another, each failing the queue's head until it is cut off:
     * 30 failures in all, none counted. */
    for (int k = 0; k < 10; k++) {
        char name[8];
        snprintf(name, sizeof name, "P%d", k);
        int pk = add_worker(f, name, 1, 8, "evil", 0);
        for (int n = 1; n <= FARM_PEER_EXPIRIES; n++) {
            int w = -1;
            size_t j;
            assert_true(farm_dispatch(f, 0, &w, &j));
            assert_int_equal(w, pk);
            assert_int_equal(farm_job_failed(f, pk, j, "worker 8@evil: no"), n == FARM_PEER_EXPIRIES);
            assert_false(farm_failed(f, NULL));
        }
    }
    /* A remote worker with a result accepted: its ERRORs count (max_failures 2). */
    int r = add_worker(f, "R", 1, 9, "hostR", 0);
    int w = -1;
    size_t j, failed;
    assert_true(farm_dispatch(f, 0, &w, &j));
    finish(f, r, j);
    assert_true(farm_dispatch(f, 0, &w, &failed));
    assert_false(farm_job_failed(f, r, failed, "worker 9@hostR: out of memory"));
    assert_false(farm_failed(f, NULL));
    while (farm_dispatch(f, 0, &w, &j) && j != failed) finish(f, r, j); /* it went to the back */
    assert_int_equal(j, failed);
    assert_false(farm_job_failed(f, r, failed, "worker 9@hostR: out of memory"));
    assert_true(farm_failed(f, NULL));
    farm_destroy(&f);
}

/* An accepted result that could not be used is the holder's failure: counted, requeued. */
static void test_unusable_result_counts(void **state)
{
    (void)state;
    farm_t *f = farm_new(1, NULL, NO_LEASE_MS, NO_HEARTBEAT_MS, 2);
    int a = add_worker(f, "A", 1, 1, "hostA", 0);
    expect_dispatch(f, 0, a, 0);
    assert_int_equal(farm_result(f, a, 0), FARM_ACCEPT);
    farm_job_failed(f, a, 0, "job 0: cannot store its result");
    assert_false(farm_failed(f, NULL));
    assert_int_equal(farm_jobs_queued(f), 1);
    assert_int_equal(farm_jobs_done(f), 0);
    expect_dispatch(f, 0, a, 0);
    assert_int_equal(farm_result(f, a, 0), FARM_ACCEPT);
    farm_job_failed(f, a, 0, "job 0: cannot store its result");
    expect_failed(f, "job 0 failed 2 times; last: job 0: cannot store its result");
    farm_destroy(&f);
}

/* A failure from no worker (w = -1) always counts; a lease another worker holds is kept. */
static void test_failure_without_worker(void **state)
{
    (void)state;
    farm_t *f = farm_new(2, NULL, NO_LEASE_MS, NO_HEARTBEAT_MS, 3);
    int a = add_worker(f, "A", 1, 1, "hostA", 0);
    expect_dispatch(f, 0, a, 0);
    farm_job_failed(f, -1, 0, "m1"); /* leased to A: counted, A keeps it */
    assert_int_equal(info_of(f, a).held, 1);
    assert_int_equal(farm_jobs_queued(f), 1);
    farm_job_failed(f, -1, 1, "m2"); /* queued: counted, still queued once */
    assert_int_equal(farm_jobs_queued(f), 1);
    farm_job_failed(f, -1, 0, "m3");
    assert_false(farm_failed(f, NULL));
    farm_job_failed(f, -1, 0, "m4");
    expect_failed(f, "job 0 failed 3 times; last: m4");
    farm_destroy(&f);
}

/* An ERROR from a worker that does not hold the job's lease is dropped: no failure counted,
 * the holder keeps its lease. (It used to count a failure, so that peers answering for jobs
 * they do not hold could fail the bake.) */
static void test_error_from_non_holder_is_dropped(void **state)
{
    (void)state;
    farm_t *f = farm_new(2, NULL, NO_LEASE_MS, NO_HEARTBEAT_MS, 1);
    int a = add_worker(f, "A", 1, 1, "hostA", 0);
    int b = add_worker(f, "B", 1, 2, "hostB", 0);
    expect_dispatch(f, 0, a, 0);
    farm_job_failed(f, b, 0, "worker 2@hostB: not mine"); /* leased to A */
    farm_job_failed(f, b, 1, "worker 2@hostB: not mine"); /* queued, nobody's */
    farm_job_failed(f, b, 2, "worker 2@hostB: no such job");
    farm_job_failed(f, b, (size_t)-1, "worker 2@hostB: no such job");
    assert_false(farm_failed(f, NULL));
    assert_int_equal(farm_jobs_queued(f), 1);
    assert_int_equal(info_of(f, a).held, 1);
    expect_dispatch(f, 0, b, 1);
    finish(f, a, 0);
    finish(f, b, 1);
    assert_true(farm_finished(f));
    farm_job_failed(f, a, 0, "worker 1@hostA: too late"); /* done already */
    assert_false(farm_failed(f, NULL));
    assert_int_equal(farm_jobs_done(f), 2);
    farm_destroy(&f);
}

/* The late ERROR of a holder whose lease expired is dropped too (the expiry counted that
 * attempt), whether the job moved to another worker or waits in the queue; it frees the
 * credit the job took. */
static void test_late_error_after_expiry_is_dropped(void **state)
{
    (void)state;
    farm_t *f = farm_new(1, NULL, 1000, NO_HEARTBEAT_MS, 2);
    int a = add_worker(f, "A", 1, 1, "hostA", 0);
    expect_dispatch(f, 0, a, 0);
    farm_tick(f, 1001, NULL, NULL); /* failure 1 of 2 */
    int b = add_worker(f, "B", 1, 2, "hostB", 1001);
    expect_dispatch(f, 1001, b, 0);
    farm_job_failed(f, a, 0, "worker 1@hostA: gave up");
    assert_false(farm_failed(f, NULL));
    assert_int_equal(info_of(f, a).held, 0);
    assert_int_equal(info_of(f, b).held, 1);
    assert_int_equal(farm_jobs_queued(f), 0);
    finish(f, b, 0);
    assert_true(farm_finished(f));
    farm_destroy(&f);

    f = farm_new(1, NULL, 1000, NO_HEARTBEAT_MS, 2);
    a = add_worker(f, "A", 1, 1, "hostA", 0);
    expect_dispatch(f, 0, a, 0);
    farm_tick(f, 1001, NULL, NULL); /* failure 1 of 2; job 0 queued */
    expect_no_dispatch(f, 1001);    /* A's credit is still taken by it */
    farm_job_failed(f, a, 0, "worker 1@hostA: gave up");
    assert_false(farm_failed(f, NULL));
    assert_int_equal(info_of(f, a).held, 0);
    assert_int_equal(farm_jobs_queued(f), 1);
    expect_dispatch(f, 1001, a, 0);
    finish(f, a, 0);
    assert_true(farm_finished(f));
    farm_destroy(&f);
}

/* ---------------------------------------------------------------------------------------
 * The end, and identities. */

static void test_finished(void **state)
{
    (void)state;
    farm_t *f = farm_new(3, NULL, NO_LEASE_MS, NO_HEARTBEAT_MS, 4);
    int a = add_worker(f, "A", 3, 1, "hostA", 0);
    for (size_t j = 0; j < 3; j++) expect_dispatch(f, 0, a, j);
    assert_int_equal(farm_result(f, a, 1), FARM_ACCEPT);
    assert_false(farm_finished(f)); /* accepted, not yet stored */
    farm_job_done(f, 1);
    finish(f, a, 2);
    assert_false(farm_finished(f));
    assert_int_equal(farm_jobs_done(f), 2);
    finish(f, a, 0);
    assert_true(farm_finished(f));
    assert_int_equal(farm_jobs_done(f), 3);
    assert_int_equal(farm_jobs_queued(f), 0);
    assert_int_equal(farm_jobs_reused(f), 0);
    assert_false(farm_failed(f, NULL));
    expect_no_dispatch(f, 0);
    farm_destroy(&f);

    f = farm_new(0, NULL, NO_LEASE_MS, NO_HEARTBEAT_MS, 4); /* nothing to do */
    assert_non_null(f);
    assert_true(farm_finished(f));
    add_worker(f, "A", 1, 1, "hostA", 0);
    expect_no_dispatch(f, 0);
    farm_tick(f, 10, NULL, NULL);
    farm_destroy(&f);
}

/* A READY from an identity already registered replaces it: its held jobs go back to the
 * queue (no failure counted) and the new registration gets them. */
static void test_replace_identity(void **state)
{
    (void)state;
    farm_t *f = farm_new(3, NULL, NO_LEASE_MS, NO_HEARTBEAT_MS, 1);
    int a = add_worker(f, "A", 2, 1, "hostA", 0);
    int b = add_worker(f, "B", 1, 2, "hostB", 0);
    expect_dispatch(f, 0, a, 0);
    expect_dispatch(f, 0, a, 1);
    expect_dispatch(f, 0, b, 2);

    int a2 = add_worker(f, "A", 3, 3, "hostA", 10); /* restarted: new pid and credit */
    assert_int_equal(a2, 2);
    assert_false(info_of(f, a).alive);
    assert_int_equal(info_of(f, a).held, 0);
    assert_int_equal(farm_worker_find(f, "A", 1), a2);
    assert_int_equal(info_of(f, a2).pid, 3);
    assert_int_equal(info_of(f, a2).credit, 3);
    assert_int_equal(farm_workers_alive(f), 2);
    assert_int_equal(farm_worker_slots(f), 3);
    assert_int_equal(farm_jobs_queued(f), 2);
    assert_false(farm_failed(f, NULL));
    assert_int_equal(farm_result(f, a, 0), FARM_NOT_HELD); /* the old registration's answer */

    expect_dispatch(f, 10, a2, 0);
    expect_dispatch(f, 10, a2, 1);
    expect_no_dispatch(f, 10);
    finish(f, a2, 0);
    finish(f, a2, 1);
    finish(f, b, 2);
    assert_true(farm_finished(f));
    farm_destroy(&f);
}

/* Identities are byte strings of 1..256 bytes (cmd_bake.c's socket byte and a ZeroMQ routing
 * id of up to 255), compared by length and every byte. */
static void test_identities(void **state)
{
    (void)state;
    farm_t *f = farm_new(1, NULL, NO_LEASE_MS, NO_HEARTBEAT_MS, 4);
    prt_msg_ready_t r = {.threads = 1, .credit = 1, .pid = 5, .hostname = "h"};
    const uint8_t id1[3] = {0, 1, 0}, id2[3] = {0, 2, 0};
    uint8_t long_id[257];
    memset(long_id, 0xab, sizeof long_id);
    assert_int_equal(farm_worker_add(f, id1, 0, &r, 0), -1);
    assert_int_equal(farm_worker_add(f, long_id, 257, &r, 0), -1);
    assert_int_equal(farm_worker_slots(f), 0);

    assert_int_equal(farm_worker_add(f, id1, 3, &r, 0), 0);
    assert_int_equal(farm_worker_add(f, id2, 3, &r, 0), 1);
    assert_int_equal(farm_worker_add(f, id1, 2, &r, 0), 2);       /* a prefix: another one */
    assert_int_equal(farm_worker_add(f, long_id, 256, &r, 0), 3);
    assert_int_equal(farm_workers_alive(f), 4);
    assert_int_equal(farm_worker_find(f, id1, 3), 0);
    assert_int_equal(farm_worker_find(f, id2, 3), 1);
    assert_int_equal(farm_worker_find(f, id1, 2), 2);
    assert_int_equal(farm_worker_find(f, long_id, 256), 3);
    assert_int_equal(farm_worker_find(f, long_id, 255), -1);
    assert_int_equal(farm_worker_find(f, id1, 1), -1);
    size_t len = 0;
    const void *p = farm_worker_identity(f, 1, &len);
    assert_int_equal(len, 3);
    assert_memory_equal(p, id2, 3);
    p = farm_worker_identity(f, 3, &len);
    assert_int_equal(len, 256);
    assert_memory_equal(p, long_id, 256);

    /* More workers than the first allocation of slots. */
    for (int k = 0; k < 20; k++) {
        uint8_t id[2] = {1, (uint8_t)k};
        assert_int_equal(farm_worker_add(f, id, 2, &r, 0), 4 + k);
    }
    assert_int_equal(farm_workers_alive(f), 24);
    uint8_t last[2] = {1, 19};
    assert_int_equal(farm_worker_find(f, last, 2), 23);
    farm_destroy(&f);
}

/* ---- verification: checks by another worker, quarantine -------------------------------- */

static void expect_check_lease(farm_t *f, int64_t now_ms, int worker, size_t job)
{
    int w = -1;
    size_t j = (size_t)-1;
    assert_true(farm_dispatch_check(f, now_ms, &w, &j));
    assert_int_equal(w, worker);
    assert_int_equal(j, job);
}

/* A job sent back for a check goes to another worker, before the queue, even when the one
 * that answered has more free credit; a second answer of the first worker is dropped. */
static void test_check_goes_to_another_worker(void **state)
{
    (void)state;
    farm_t *f = farm_new(3, NULL, NO_LEASE_MS, NO_HEARTBEAT_MS, 4);
    int a = add_worker(f, "a", 4, 10, "h", 0);
    int b = add_worker(f, "b", 1, 11, "h", 0);
    expect_dispatch(f, 0, a, 0);
    expect_dispatch(f, 0, a, 1);
    assert_int_equal(farm_result(f, a, 0), FARM_ACCEPT);
    farm_job_recheck(f, 0, a);
    assert_int_equal(farm_jobs_queued(f), 2); /* job 0 for a check, job 2 */
    assert_int_equal(farm_job_checker(f, 0, 0), a);
    assert_int_equal(farm_job_checker(f, 0, 1), -1);
    expect_check_lease(f, 0, b, 0);
    int w;
    size_t j;
    assert_false(farm_dispatch_check(f, 0, &w, &j));
    expect_dispatch(f, 0, a, 2); /* the queue goes on, b's credit is used */
    assert_int_equal(farm_result(f, b, 0), FARM_ACCEPT);
    farm_job_done(f, 0);
    assert_int_equal(farm_job_checker(f, 0, 0), -1);
    assert_true(farm_job_is_done(f, 0));
    size_t n;
    const size_t *ans = farm_worker_answered(f, b, &n);
    assert_int_equal(n, 1);
    assert_int_equal(ans[0], 0);
    farm_destroy(&f);
}

/* A check whose worker is lost goes back to the check list, not to the worker that answered;
 * with no other worker it waits, and is "stuck" only once nothing else is in flight. */
static void test_check_requeued_and_stuck(void **state)
{
    (void)state;
    farm_t *f = farm_new(2, NULL, NO_LEASE_MS, NO_HEARTBEAT_MS, 4);
    int a = add_worker(f, "a", 2, 10, "h", 0);
    int b = add_worker(f, "b", 1, 11, "h", 0);
    expect_dispatch(f, 0, a, 0);
    expect_dispatch(f, 0, a, 1);
    assert_int_equal(farm_result(f, a, 0), FARM_ACCEPT);
    farm_job_recheck(f, 0, a);
    expect_check_lease(f, 0, b, 0);
    farm_worker_drop(f, b, "gone");
    int w;
    size_t j = 99;
    assert_false(farm_dispatch_check(f, 0, &w, &j)); /* a answered it: never a's */
    assert_false(farm_check_stuck(f, &j));            /* job 1 is leased to a */
    finish(f, a, 1);
    assert_true(farm_check_stuck(f, &j));
    assert_int_equal(j, 0);
    int c = add_worker(f, "c", 1, 12, "h", 0);
    assert_false(farm_check_stuck(f, &j)); /* c may take it */
    expect_check_lease(f, 0, c, 0);
    assert_int_equal(farm_result(f, a, 0), FARM_NOT_HELD);
    assert_int_equal(farm_result(f, c, 0), FARM_ACCEPT);
    farm_job_recheck(f, 0, c); /* they differed: a third, neither a nor c */
    assert_int_equal(farm_job_checker(f, 0, 1), c);
    assert_false(farm_dispatch_check(f, 0, &w, &j));
    assert_true(farm_check_stuck(f, &j));
    farm_destroy(&f);
}

/* A quarantined worker is dropped with every slot of its pid@host, refused under its
 * identity or pid@host, and the jobs it answered are handed back once; a restarted done job
 * is queued again. */
static void test_quarantine(void **state)
{
    (void)state;
    farm_t *f = farm_new(3, NULL, NO_LEASE_MS, NO_HEARTBEAT_MS, 4);
    int a = add_worker(f, "a", 2, 10, "h", 0);
    int b = add_worker(f, "b", 2, 11, "h", 0);
    expect_dispatch(f, 0, a, 0);
    expect_dispatch(f, 0, b, 1);
    expect_dispatch(f, 0, a, 2);
    finish(f, a, 0);
    finish(f, b, 1);
    int a2 = add_worker(f, "a-again", 2, 10, "h", 0); /* the same process, a new identity */
    assert_int_equal(farm_worker_quarantine(f, a, "was quarantined"), 2);
    assert_int_equal(farm_worker_quarantine(f, a, "was quarantined"), 0);
    assert_true(info_of(f, a).quarantined);
    assert_true(info_of(f, a2).quarantined);
    assert_false(info_of(f, a).alive);
    assert_false(info_of(f, b).quarantined);
    assert_int_equal(farm_workers_alive(f), 1);
    assert_int_equal(farm_jobs_queued(f), 1); /* job 2 back, uncounted */
    prt_msg_ready_t r = {0};
    r.pid = 10;
    snprintf(r.hostname, sizeof r.hostname, "h");
    assert_true(farm_worker_refused(f, "a", 1, &r));
    assert_true(farm_worker_refused(f, "z", 1, &r)); /* same pid@host */
    r.pid = 12;
    assert_true(farm_worker_refused(f, "a", 1, &r)); /* same identity */
    assert_false(farm_worker_refused(f, "z", 1, &r));
    size_t n;
    const size_t *ans = farm_worker_take_answered(f, a, &n);
    assert_int_equal(n, 1);
    assert_int_equal(ans[0], 0);
    farm_worker_take_answered(f, a, &n);
    assert_int_equal(n, 0);
    assert_int_equal(farm_jobs_done(f), 2);
    farm_job_restart(f, 0);
    assert_int_equal(farm_jobs_done(f), 1);
    assert_false(farm_job_is_done(f, 0));
    expect_dispatch(f, 0, b, 2);
    expect_dispatch(f, 0, b, 0);
    assert_false(farm_failed(f, NULL));
    farm_destroy(&f);
}

/* A batch's next run on the same workers (farm_next_run): a new job table, resumed from a
 * partial cache like farm_new's; the workers keep their slots and windows, hold nothing, count
 * as seen at the new run's start; ids of the run before are unknown but recognised as late. */
static void test_next_run_keeps_the_workers(void **state)
{
    (void)state;
    farm_t *f = farm_new(2, NULL, NO_LEASE_MS, 1000, 4);
    int a = add_worker(f, "A", 8, 11, "hostA", 0);
    int b = add_worker(f, "B", 8, 12, "hostB", 0);
    expect_dispatch(f, 0, a, 0);
    expect_dispatch(f, 0, b, 1); /* b never answers it */
    uint64_t old_id = farm_job_id(f, 1);
    finish(f, a, 0);
    assert_int_equal(info_of(f, a).window, FARM_FIRST_WINDOW + 1);
    const uint8_t done[3] = {0, 1, 0};
    assert_true(farm_next_run(f, 3, done, NO_LEASE_MS, 10000));
    assert_int_equal(farm_job_count(f), 3);
    assert_int_equal(farm_jobs_done(f), 1);
    assert_int_equal(farm_jobs_reused(f), 1);
    assert_int_equal(farm_jobs_queued(f), 2);
    assert_int_equal(farm_worker_slots(f), 2);
    assert_int_equal(farm_workers_alive(f), 2);
    assert_int_equal(info_of(f, a).held, 0);
    assert_int_equal(info_of(f, b).held, 0);
    assert_int_equal(info_of(f, a).window, FARM_FIRST_WINDOW + 1);
    assert_int_equal(info_of(f, a).done, 1);
    assert_int_equal(farm_worker_find(f, "A", 1), a);
    size_t j = 0;
    assert_false(farm_job_lookup(f, old_id, &j));
    assert_true(farm_job_of_last_run(f, old_id));
    assert_false(farm_job_of_last_run(f, farm_job_id(f, 0)));
    /* Seen at 10000: not lost at 12000 (silent since 0 by the old run's clock). */
    log_capture_t log = {0};
    farm_tick(f, 12000, capture, &log);
    assert_int_equal(log.count, 0);
    assert_int_equal(farm_workers_alive(f), 2);
    expect_dispatch(f, 12000, a, 0); /* a's wider window, then a tie: the first slot */
    expect_dispatch(f, 12000, a, 2);
    finish(f, a, 0);
    finish(f, a, 2);
    assert_true(farm_finished(f));
    /* Everything cached: a run finished at once. */
    const uint8_t all[1] = {1};
    assert_true(farm_next_run(f, 1, all, NO_LEASE_MS, 20000));
    assert_true(farm_finished(f));
    assert_false(farm_job_of_last_run(f, old_id)); /* two runs ago */
    farm_destroy(&f);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_credit_limits_a_worker),
        cmocka_unit_test(test_workers_share_in_queue_order),
        cmocka_unit_test(test_resume_from_partial_cache),
        cmocka_unit_test(test_result_answers),
        cmocka_unit_test(test_late_answer_after_lease_moved),
        cmocka_unit_test(test_job_ids),
        cmocka_unit_test(test_lease_expires),
        cmocka_unit_test(test_lease_failures_fail_the_bake),
        cmocka_unit_test(test_accepted_result_is_in_hand),
        cmocka_unit_test(test_silent_worker_is_lost),
        cmocka_unit_test(test_quiet_worker_is_not_lost),
        cmocka_unit_test(test_silent_worker_counts_failures),
        cmocka_unit_test(test_window_slow_start),
        cmocka_unit_test(test_hoarder_is_starved),
        cmocka_unit_test(test_lost_pid),
        cmocka_unit_test(test_drop_counts_no_failure),
        cmocka_unit_test(test_error_from_holder),
        cmocka_unit_test(test_error_from_unproven_peer),
        cmocka_unit_test(test_unusable_result_counts),
        cmocka_unit_test(test_failure_without_worker),
        cmocka_unit_test(test_error_from_non_holder_is_dropped),
        cmocka_unit_test(test_late_error_after_expiry_is_dropped),
        cmocka_unit_test(test_finished),
        cmocka_unit_test(test_replace_identity),
        cmocka_unit_test(test_identities),
        cmocka_unit_test(test_check_goes_to_another_worker),
        cmocka_unit_test(test_check_requeued_and_stuck),
        cmocka_unit_test(test_quarantine),
        cmocka_unit_test(test_next_run_keeps_the_workers),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
