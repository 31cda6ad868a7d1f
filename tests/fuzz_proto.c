/* fuzz_proto.c: libFuzzer target for the protocol decoders. An input is one message: its
 * first byte gives the frame count (1 + byte % PRT_PROTO_MAX_FRAMES), then come the lengths
 * of all frames but the last (u32 little-endian each, cut to the bytes left), then the
 * frames' bytes back to back, the last frame taking the rest (docs/fuzzing.md). Each frame
 * is copied into a buffer of its own size, as a received frame is, so ASan sees any read
 * outside it. Unless the first byte's top bit is set, a SCENE's or ENVMAP's hash is made to
 * match its content, so that mutations reach the checks behind the hash. The header frame goes through prt_proto_header_decode and the message through
 * prt_proto_decode: either refuses with a message, or the message is accepted and encodes
 * back to the very same frames. Built and run by tests/fuzz.cmake. */
#include "fuzz_util.h"
#include "proto.h"
#include "sha256.h"

#include <stdlib.h>
#include <string.h>

typedef struct frames {
    size_t count;                            /* frames of the message */
    uint8_t *data[PRT_PROTO_MAX_FRAMES];     /* each frame's copy (NULL when empty) */
    prt_frame_t view[PRT_PROTO_MAX_FRAMES];  /* the views the decoder gets */
} frames_t;

static uint32_t get_le32(const uint8_t *p)
{
    return p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

/* Splits an input into frames as the file comment says. */
static void split(const uint8_t *data, size_t size, frames_t *f)
{
    memset(f, 0, sizeof *f);
    if (size == 0) return;
    f->count = 1 + data[0] % PRT_PROTO_MAX_FRAMES;
    size_t head = 1 + 4 * (f->count - 1);
    const uint8_t *lens = data + 1;
    size_t at = head < size ? head : size;
    for (size_t i = 0; i < f->count; i++) {
        size_t left = size - at;
        size_t n = left;
        if (i + 1 < f->count) {
            n = 1 + 4 * i + 4 <= size ? get_le32(lens + 4 * i) : 0;
            if (n > left) n = left;
        }
        if (n) {
            f->data[i] = malloc(n);
            fuzz_check(f->data[i] != NULL, "out of memory");
            memcpy(f->data[i], data + at, n);
        }
        f->view[i] = (prt_frame_t){f->data[i], n};
        at += n;
    }
}

/* Writes into a SCENE's (7 frames) or ENVMAP's (3 frames) settings frame the hash of its
 * content: the settings after the hash, then the frames after them. */
static void fix_hash(frames_t *f)
{
    if (f->count < 2 || f->view[0].len < 8 || f->view[1].len < PRT_PROTO_HASH_SIZE) return;
    unsigned type = f->data[0][6] | (unsigned)f->data[0][7] << 8;
    if (!(type == PRT_MSG_SCENE && f->count == 7) && !(type == PRT_MSG_ENVMAP && f->count == 3))
        return;
    prt_sha256_t sha;
    prt_sha256_init(&sha);
    prt_sha256_update(&sha, f->data[1] + PRT_PROTO_HASH_SIZE,
                      f->view[1].len - PRT_PROTO_HASH_SIZE);
    for (size_t i = 2; i < f->count; i++) prt_sha256_update(&sha, f->view[i].data, f->view[i].len);
    prt_sha256_final(&sha, f->data[1]);
}

static void frames_free(frames_t *f)
{
    for (size_t i = 0; i < f->count; i++) free(f->data[i]);
}

/* Encodes an accepted message again into buf. */
static prt_rc_t encode(const prt_msg_t *m, prt_buf_t *buf, prt_err_t *err)
{
    switch (m->type) {
    case PRT_MSG_READY: return prt_proto_encode_ready(buf, &m->u.ready, err);
    case PRT_MSG_SCENE: return prt_proto_encode_scene(buf, &m->u.scene, err);
    case PRT_MSG_JOB: return prt_proto_encode_job(buf, &m->u.job, err);
    case PRT_MSG_RESULT: return prt_proto_encode_result(buf, &m->u.result, err);
    case PRT_MSG_HEARTBEAT: return prt_proto_encode_heartbeat(buf, err);
    case PRT_MSG_ERROR: return prt_proto_encode_error(buf, &m->u.error, err);
    case PRT_MSG_STOP: return prt_proto_encode_stop(buf, err);
    case PRT_MSG_ENVMAP: return prt_proto_encode_envmap(buf, &m->u.envmap, err);
    }
    return PRT_ERR_INTERNAL;
}

/* An accepted message encodes back to the frames it was decoded from. */
static void check_round_trip(const prt_msg_t *m, const frames_t *f)
{
    prt_buf_t buf = {0};
    prt_err_t err = {0};
    fuzz_check(encode(m, &buf, &err) == PRT_OK, "an accepted message encodes again");
    prt_frame_t again[PRT_PROTO_MAX_FRAMES];
    size_t n = prt_buf_frames(&buf, again);
    fuzz_check(n == f->count, "an accepted message encodes to as many frames");
    for (size_t i = 0; i < n; i++)
        fuzz_check(again[i].len == f->view[i].len &&
                   (!again[i].len || memcmp(again[i].data, f->view[i].data, again[i].len) == 0),
                   "an accepted message encodes to the same bytes");
    prt_buf_free(&buf);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    frames_t f;
    split(data, size, &f);
    if (f.count == 0) return 0;
    if (!(data[0] & 0x80)) fix_hash(&f);
    prt_proto_header_t hdr;
    prt_err_t err = {0};
    prt_rc_t rc = prt_proto_header_decode(f.view[0].data, f.view[0].len, &hdr, &err);
    fuzz_check(rc == PRT_OK || (rc == PRT_ERR_PROTOCOL && err.msg[0]),
               "a refused header has a message");
    prt_msg_t msg;
    err = (prt_err_t){0};
    rc = prt_proto_decode(f.view, f.count, &msg, &err);
    if (rc == PRT_OK) {
        fuzz_check(msg.type == hdr.type, "the message has its header's type");
        check_round_trip(&msg, &f);
        prt_msg_clear(&msg);
        prt_msg_clear(&msg);
    } else {
        fuzz_check((rc == PRT_ERR_PROTOCOL || rc == PRT_ERR_NOMEM) && err.msg[0],
                   "a refused message has a message");
    }
    frames_free(&f);
    return 0;
}
