/* peers.c: what a farm run grants the peers of its ROUTER sockets, and no more
 * (docs/operations.md, "Limits"): registrations in total and per network address, one SCENE
 * a registration, bad messages a worker may send before it is cut off, the socket queues
 * sized in bytes, and the SCENE and ENVMAP sent from one shared copy (never copied per peer). */
#include "runtime_impl.h"

#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---------------------------------------------------------------------------------------
 * A message sent to many peers from one copy. */

struct shared_msg {
    atomic_long refs; /* the run's own reference, plus one a frame ZeroMQ still holds */
    prt_buf_t buf;    /* the encoded message */
};

shared_msg_t *shared_msg_new(prt_buf_t *buf)
{
    shared_msg_t *s = calloc(1, sizeof *s);
    if (!s) return NULL;
    atomic_init(&s->refs, 1);
    s->buf = *buf;
    memset(buf, 0, sizeof *buf);
    return s;
}

void shared_msg_release(shared_msg_t **self_p)
{
    if (!self_p || !*self_p) return;
    shared_msg_t *s = *self_p;
    *self_p = NULL;
    if (atomic_fetch_sub(&s->refs, 1) == 1) {
        prt_buf_free(&s->buf);
        free(s);
    }
}

/* ZeroMQ is done with one frame of s (called from any thread). */
static void shared_frame_free(void *data, void *hint)
{
    (void)data;
    shared_msg_t *s = hint;
    shared_msg_release(&s);
}

void send_shared(bake_t *b, const void *identity, size_t len, shared_msg_t *s)
{
    const uint8_t *id = identity;
    if (!s || len < 2 || id[0] > 1 || !b->socks[id[0]]) return;
    void *sock = b->socks[id[0]];
    prt_frame_t frames[PRT_PROTO_MAX_FRAMES];
    size_t n = prt_buf_frames(&s->buf, frames);
    if (zmq_send(sock, id + 1, len - 1, ZMQ_SNDMORE | ZMQ_DONTWAIT) < 0) return;
    for (size_t i = 0; i < n; i++) {
        zmq_msg_t m;
        atomic_fetch_add(&s->refs, 1);
        if (zmq_msg_init_data(&m, (void *)frames[i].data, frames[i].len, shared_frame_free, s)) {
            atomic_fetch_sub(&s->refs, 1);
            zmq_msg_init(&m); /* ends the message: an empty frame the worker drops */
        }
        if (zmq_msg_send(&m, sock, ZMQ_DONTWAIT | (i + 1 < n ? ZMQ_SNDMORE : 0)) < 0)
            zmq_msg_close(&m);
    }
}

/* ---------------------------------------------------------------------------------------
 * Registrations. */

void peer_address(int si, zmq_msg_t *frame, char *out, size_t cap)
{
    const char *a = si == 0 ? NULL : zmq_msg_gets(frame, "Peer-Address");
    snprintf(out, cap, "%s", a && a[0] ? a : "local");
}

/* Counts the live registrations, in all (*total) and from addr (*same). */
static void count_peers(const bake_t *b, const char *addr, int *total, int *same)
{
    *total = *same = 0;
    for (int w = 0; w < farm_worker_slots(b->farm) && w < b->peer_cap; w++) {
        farm_worker_info_t info;
        farm_worker_get(b->farm, w, &info);
        if (!info.alive) continue;
        (*total)++;
        *same += !strcmp(b->peers[w].addr, addr);
    }
}

bool peer_admit(bake_t *b, const void *id, size_t idlen, const char *addr, const char *who)
{
    char why[1200];
    int total, same;
    if (farm_worker_find(b->farm, id, idlen) >= 0) {
        snprintf(why, sizeof why, "%s: READY again on a registered connection (no second SCENE)", who);
        log_drop(b, why);
        return false;
    }
    if (farm_worker_was_cut_off(b->farm, id, idlen)) {
        snprintf(why, sizeof why, "%s: READY from a connection that was cut off", who);
        log_drop(b, why);
        return false;
    }
    count_peers(b, addr, &total, &same);
    if (total >= PEERS_MAX || same >= PEERS_PER_HOST) {
        if (total >= PEERS_MAX)
            snprintf(why, sizeof why, "%s: READY refused: %d workers registered, the most a "
                     "coordinator takes", who, total);
        else
            snprintf(why, sizeof why, "%s: READY refused: %d workers registered from %s, the "
                     "most from one address", who, same, addr);
        log_drop(b, why);
        return false;
    }
    return true;
}

bool peer_registered(bake_t *b, int w, const char *addr)
{
    if (w >= b->peer_cap) {
        int cap = b->peer_cap ? b->peer_cap : 8;
        while (cap <= w) cap *= 2;
        peer_t *p = realloc(b->peers, (size_t)cap * sizeof *p);
        if (!p) return false;
        memset(p + b->peer_cap, 0, (size_t)(cap - b->peer_cap) * sizeof *p);
        b->peers = p;
        b->peer_cap = cap;
    }
    snprintf(b->peers[w].addr, sizeof b->peers[w].addr, "%s", addr);
    b->peers[w].drops = 0;
    return true;
}

void peer_dropped(bake_t *b, int w, uint64_t count)
{
    if (w < 0 || w >= b->peer_cap || count == 0) return;
    farm_worker_info_t info;
    farm_worker_get(b->farm, w, &info);
    if (!info.alive) return;
    b->peers[w].drops += count;
    if (b->peers[w].drops < PEER_MAX_DROPS) return;
    logf_line(b, "worker %u@%s cut off: %u bad messages; it gets no more jobs", info.pid,
              info.hostname, b->peers[w].drops);
    farm_worker_drop(b->farm, w, "sent too many bad messages");
}

void peer_set_hwm(bake_t *b, int si, int64_t max_frame)
{
    /* Sent to one connection: at most a window of JOBs (credit), the shared SCENE and
     * ENVMAP, heartbeats and a STOP; received: a byte budget of the largest frames. */
    zsock_set_sndhwm(b->routers[si], PEER_SNDHWM);
    int64_t msgs = (int64_t)PEER_RECV_BYTES / (max_frame > 0 ? max_frame : 1);
    zsock_set_rcvhwm(b->routers[si], msgs < 4 ? 4 : msgs > 1000 ? 1000 : (int)msgs);
}

int peers_cut_off(const bake_t *b)
{
    int n = 0;
    for (int w = 0; b->farm && w < farm_worker_slots(b->farm); w++) {
        farm_worker_info_t info;
        farm_worker_get(b->farm, w, &info);
        n += info.cut_off;
    }
    return n;
}
