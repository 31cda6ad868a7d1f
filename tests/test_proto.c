/* test_proto.c: the wire format: a round trip of every message, exact refusals (truncation
 * at every length, magic, version, sizes, counts, indices, texts), and a seeded loop of
 * random frames and mutations of valid ones that must never crash and never be accepted
 * unless they are a valid message (checked independently, and by re-encoding to the very
 * same bytes). Every frame under test lives in a heap block of its exact size, so that the
 * sanitizers see any read past its end. */
#include "testutil.h"

#include "proto.h"
#include "sha256.h"
#include "trace.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* A message as owned frames, each in its own heap block of exactly its size. */
typedef struct frames {
    size_t n;                           /* frame count */
    uint8_t *d[PRT_PROTO_MAX_FRAMES + 2]; /* each frame's bytes (malloc, exact size) */
    size_t len[PRT_PROTO_MAX_FRAMES + 2]; /* each frame's size */
} frames_t;

static void frames_free(frames_t *f)
{
    for (size_t i = 0; i < f->n; i++) free(f->d[i]);
    memset(f, 0, sizeof *f);
}

static uint8_t *dup_bytes(const void *p, size_t n)
{
    uint8_t *d = malloc(n ? n : 1);
    assert_non_null(d);
    if (n) memcpy(d, p, n);
    return d;
}

static void frames_from_buf(const prt_buf_t *buf, frames_t *f)
{
    prt_frame_t v[PRT_PROTO_MAX_FRAMES];
    memset(f, 0, sizeof *f);
    f->n = prt_buf_frames(buf, v);
    for (size_t i = 0; i < f->n; i++) {
        f->d[i] = dup_bytes(v[i].data, v[i].len);
        f->len[i] = v[i].len;
    }
}

static void frames_copy(const frames_t *src, frames_t *dst)
{
    memset(dst, 0, sizeof *dst);
    dst->n = src->n;
    for (size_t i = 0; i < src->n; i++) {
        dst->d[i] = dup_bytes(src->d[i], src->len[i]);
        dst->len[i] = src->len[i];
    }
}

static prt_rc_t decode(const frames_t *f, prt_msg_t *msg, prt_err_t *err)
{
    prt_frame_t v[PRT_PROTO_MAX_FRAMES + 2];
    for (size_t i = 0; i < f->n; i++) {
        v[i].data = f->d[i];
        v[i].len = f->len[i];
    }
    return prt_proto_decode(v, f->n, msg, err);
}

/* Decodes f and expects a refusal whose message contains `part` (NULL: any message). */
static void expect_refused(const frames_t *f, const char *part)
{
    prt_msg_t msg;
    prt_err_t err = {0};
    prt_rc_t rc = decode(f, &msg, &err);
    if (rc == PRT_OK) {
        prt_msg_clear(&msg);
        fail_msg("accepted, expected a refusal containing '%s'", part ? part : "");
    }
    assert_int_equal(rc, PRT_ERR_PROTOCOL);
    assert_true(err.msg[0] != '\0');
    if (part && !strstr(err.msg, part)) fail_msg("message '%s' lacks '%s'", err.msg, part);
    assert_int_equal(msg.type, 0);
    assert_null(msg.u.scene.positions);
    assert_null(msg.u.envmap.pixels);
}

static void put16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static void put32(uint8_t *p, uint32_t v) { for (int i = 0; i < 4; i++) p[i] = (uint8_t)(v >> (8 * i)); }
/* Not inlined: at -O3 gcc 12 turns the inlined loop into a memset it then misjudges as out of
 * bounds of the exact-size frame copies (-Warray-bounds, a false positive). */
__attribute__((noinline)) static void put64(uint8_t *p, uint64_t v) { for (int i = 0; i < 8; i++) p[i] = (uint8_t)(v >> (8 * i)); }
static uint32_t get32(const uint8_t *p) { return p[0] | (p[1] << 8) | (p[2] << 16) | ((uint32_t)p[3] << 24); }
static uint64_t get64(const uint8_t *p) { return get32(p) | ((uint64_t)get32(p + 4) << 32); }
static double getf64(const uint8_t *p)
{
    uint64_t b = get64(p);
    double d;
    memcpy(&d, &b, sizeof d);
    return d;
}
static float getf32(const uint8_t *p)
{
    uint32_t b = get32(p);
    float f;
    memcpy(&f, &b, sizeof f);
    return f;
}
static void putf64(uint8_t *p, double d)
{
    uint64_t b;
    memcpy(&b, &d, sizeof b);
    put64(p, b);
}

/* ---------------------------------------------------------------------------------------- */
/* Valid messages. */

/* A regular tetrahedron with unit normals (its corners' directions) and the six axis
 * directions. */
static float tet_pos[12] = {1, 1, 1, 1, -1, -1, -1, 1, -1, -1, -1, 1};
static float tet_nrm[12];
static uint32_t tet_tri[12] = {0, 1, 2, 0, 3, 1, 0, 2, 3, 1, 3, 2};
static double axis_dirs[18] = {1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1};
static double axis_w[6];

static prt_msg_scene_t make_scene(void)
{
    for (int i = 0; i < 12; i++) tet_nrm[i] = tet_pos[i] / sqrtf(3.0f);
    for (int i = 0; i < 6; i++) axis_w[i] = 4 * 3.14159265358979323846 / 6;
    prt_msg_scene_t s;
    memset(&s, 0, sizeof s);
    s.vertex_count = 4;
    s.triangle_count = 4;
    s.dir_count = 6;
    s.degree = 7;
    s.eps = 1e-4f;
    snprintf(s.accel, sizeof s.accel, "embree");
    s.positions = tet_pos;
    s.normals = tet_nrm;
    s.triangles = tet_tri;
    s.dirs = axis_dirs;
    s.weights = axis_w;
    return s;
}

static const uint8_t part_a[5] = {1, 2, 3, 4, 5};
static const uint8_t part_b[3] = {9, 8, 7};

/* A 640x480 camera on the z axis looking at the origin. */
static prt_camera_t make_camera(void)
{
    prt_camera_t c = {.eye = {0, 0.5, 5}, .look_at = {0, 0, 0}, .up = {0, 1, 0},
                      .fov_y_deg = 45, .width = 640, .height = 480};
    return c;
}

/* Two pixels of a trace result: a hit and a miss. */
static prt_trace_pixel_t trace_px[2] = {
    {.triangle = 7, .u = 0.25f, .v = 0.5f, .t = 3.5f, .dir = {0.0f, -0.6f, -0.8f}},
    {.triangle = PRT_NO_HIT, .u = 0, .v = 0, .t = INFINITY, .dir = {0.6f, 0.0f, -0.8f}}};

/* A 4x2 lat-long map (a zero, a -0.0 and large values: all >= 0) and a 3x3 probe. */
static float env_latlong[24] = {0.5f, 1, 2, 0, -0.0f, 3e38f, 1e-30f, 7, 8, 9, 10, 11,
                                12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 0.25f};
static float env_probe[27] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 1, 2, 3, 4, 5, 6, 7, 8, 9,
                              1, 2, 3, 4, 5, 6, 7, 8, 9};

static prt_msg_envmap_t make_envmap(void)
{
    prt_msg_envmap_t e = {.width = 4, .height = 2, .mapping = 0, .ypr_deg = {30, -10.5, 1e-3},
                          .pixels = env_latlong};
    return e;
}

/* A reference tile of the 640x480 camera. */
static prt_msg_job_t make_reference_job(void)
{
    prt_msg_job_t j = {.job_id = 77, .kind = PRT_JOB_REFERENCE_TILE,
                       .tile = {.x0 = 8, .y0 = 4, .w = 16, .h = 8}, .camera = make_camera(),
                       .spp = 256, .shininess = 32.5, .seed = 0x0123456789abcdefull,
                       .sampler = 1};
    memset(j.scene_hash, 0x11, sizeof j.scene_hash);
    memset(j.env_hash, 0x3c, sizeof j.env_hash);
    j.env_hash[0] = 0;
    return j;
}

/* Two pixels of a reference result: diffuse RGB, specular RGB each. */
static float reference_px[12] = {0.1f, 0.2f, 0.3f, 1, 2, 3, 0, 0, 0, 0, 0, 0};

/* The occlusion bits of a COEFFS job: 3 vertices of 2 words. */
static const uint64_t coeffs_bits[6] = {1, 0x8000000000000000ull, 0, 3, 0xffffffffffffffffull, 5};

/* Two vertices of coefficients of degree 1 (4 floats each). */
static const float coeffs_px[8] = {0.5f, -0.25f, 0, 1e-3f, 1, 2, 3, 4};
/* An occlusion-list job's vertices (little-endian u32) and its result's two parts. */
static const uint8_t list_vertices[12] = {7, 0, 0, 0, 0, 1, 0, 0, 0xff, 0xff, 0xff, 0x0f};
static const uint64_t list_bits[3] = {0x11, 0x22, 0x33};
static const float list_coeffs[3] = {0.25f, -1, 2};

enum { N_VALID = 19 };

/* Encodes valid message number i (0 .. N_VALID-1) into f. */
static void encode_valid(int i, frames_t *f)
{
    prt_buf_t buf = {0};
    prt_err_t err = {0};
    prt_rc_t rc = PRT_ERR_INTERNAL;
    switch (i) {
    case 0: {
        prt_msg_ready_t r = {.threads = 2, .credit = 4, .pid = 4242};
        snprintf(r.hostname, sizeof r.hostname, "node-07.cluster");
        rc = prt_proto_encode_ready(&buf, &r, &err);
        break;
    }
    case 1: {
        prt_msg_scene_t s = make_scene();
        rc = prt_proto_encode_scene(&buf, &s, &err);
        break;
    }
    case 2: {
        prt_msg_job_t j = {.job_id = 17, .kind = PRT_JOB_OCCLUSION, .vertex_begin = 512,
                           .vertex_end = 1024};
        memset(j.scene_hash, 0xab, sizeof j.scene_hash);
        rc = prt_proto_encode_job(&buf, &j, &err);
        break;
    }
    case 3: {
        prt_msg_job_t j = {.job_id = UINT64_MAX, .kind = PRT_JOB_TRACE_TILE,
                           .tile = {.x0 = 64, .y0 = 32, .w = 32, .h = 16}, .camera = make_camera()};
        rc = prt_proto_encode_job(&buf, &j, &err);
        break;
    }
    case 4: {
        prt_msg_result_t r = {.job_id = 17, .kind = PRT_JOB_OCCLUSION, .rays = 123456789,
                              .part_count = 2, .parts = {part_a, part_b}, .part_len = {5, 3}};
        memset(r.scene_hash, 0xab, sizeof r.scene_hash);
        rc = prt_proto_encode_result(&buf, &r, &err);
        break;
    }
    case 5: rc = prt_proto_encode_heartbeat(&buf, &err); break;
    case 6: {
        prt_msg_error_t e = {.job_id = 17, .code = PRT_ERR_NUMERIC};
        snprintf(e.message, sizeof e.message, "job 17: singular system at vertex 600");
        rc = prt_proto_encode_error(&buf, &e, &err);
        break;
    }
    case 7: rc = prt_proto_encode_stop(&buf, &err); break;
    case 8: {
        prt_msg_result_t r = {.job_id = 3, .kind = PRT_JOB_COEFFS, .part_count = 1,
                              .parts = {NULL}, .part_len = {0}};
        rc = prt_proto_encode_result(&buf, &r, &err);
        break;
    }
    case 9: {
        prt_msg_result_t r = {.job_id = 99, .kind = PRT_JOB_TRACE_TILE, .rays = 2, .part_count = 1,
                              .parts = {(const uint8_t *)trace_px}, .part_len = {sizeof trace_px}};
        memset(r.scene_hash, 0xcd, sizeof r.scene_hash);
        rc = prt_proto_encode_result(&buf, &r, &err);
        break;
    }
    case 10: { /* the whole image of a small camera, odd values */
        prt_msg_job_t j = {.job_id = 5, .kind = PRT_JOB_TRACE_TILE,
                           .tile = {.x0 = 0, .y0 = 0, .w = 3, .h = 2},
                           .camera = {.eye = {-1e3, 2.5, 1e-300}, .look_at = {7, -8, 9},
                                      .up = {0, 0, -1}, .fov_y_deg = 179.5, .width = 3,
                                      .height = 2}};
        memset(j.scene_hash, 0x5a, sizeof j.scene_hash);
        rc = prt_proto_encode_job(&buf, &j, &err);
        break;
    }
    case 11: {
        prt_msg_envmap_t e = make_envmap();
        memset(e.env_hash, 0xee, sizeof e.env_hash); /* ignored: the encoder computes it */
        rc = prt_proto_encode_envmap(&buf, &e, &err);
        break;
    }
    case 12: {
        prt_msg_envmap_t e = {.width = 3, .height = 3, .mapping = 1, .pixels = env_probe};
        rc = prt_proto_encode_envmap(&buf, &e, &err);
        break;
    }
    case 13: {
        prt_msg_job_t j = make_reference_job();
        rc = prt_proto_encode_job(&buf, &j, &err);
        break;
    }
    case 14: {
        prt_msg_result_t r = {.job_id = 78, .kind = PRT_JOB_REFERENCE_TILE, .rays = 12345,
                              .part_count = 1, .parts = {(const uint8_t *)reference_px},
                              .part_len = {sizeof reference_px}};
        memset(r.scene_hash, 0x11, sizeof r.scene_hash);
        rc = prt_proto_encode_result(&buf, &r, &err);
        break;
    }
    case 15: {
        prt_msg_job_t j = {.job_id = 21, .kind = PRT_JOB_COEFFS, .vertex_begin = 97,
                           .vertex_end = 100, .bits = (const uint8_t *)coeffs_bits,
                           .bits_len = sizeof coeffs_bits};
        memset(j.scene_hash, 0x42, sizeof j.scene_hash);
        rc = prt_proto_encode_job(&buf, &j, &err);
        break;
    }
    case 16: {
        prt_msg_result_t r = {.job_id = 21, .kind = PRT_JOB_COEFFS, .part_count = 1,
                              .parts = {(const uint8_t *)coeffs_px},
                              .part_len = {sizeof coeffs_px}};
        memset(r.scene_hash, 0x42, sizeof r.scene_hash);
        rc = prt_proto_encode_result(&buf, &r, &err);
        break;
    }
    case 17: {
        prt_msg_job_t j = {.job_id = 22, .kind = PRT_JOB_OCCLUSION_LIST, .vertex_begin = 64,
                           .vertex_end = 67, .vertices = list_vertices,
                           .vertices_len = sizeof list_vertices};
        memset(j.scene_hash, 0x43, sizeof j.scene_hash);
        rc = prt_proto_encode_job(&buf, &j, &err);
        break;
    }
    case 18: {
        prt_msg_result_t r = {.job_id = 22, .kind = PRT_JOB_OCCLUSION_LIST, .rays = 9,
                              .part_count = 2,
                              .parts = {(const uint8_t *)list_bits, (const uint8_t *)list_coeffs},
                              .part_len = {sizeof list_bits, sizeof list_coeffs}};
        memset(r.scene_hash, 0x43, sizeof r.scene_hash);
        rc = prt_proto_encode_result(&buf, &r, &err);
        break;
    }
    }
    if (rc != PRT_OK) fail_msg("encode %d: %s", i, err.msg);
    frames_from_buf(&buf, f);
    prt_buf_free(&buf);
    prt_buf_free(&buf);
}

/* Re-encodes a decoded message. */
static void encode_msg(const prt_msg_t *m, frames_t *f)
{
    prt_buf_t buf = {0};
    prt_err_t err = {0};
    prt_rc_t rc = PRT_ERR_INTERNAL;
    switch (m->type) {
    case PRT_MSG_READY: rc = prt_proto_encode_ready(&buf, &m->u.ready, &err); break;
    case PRT_MSG_SCENE: rc = prt_proto_encode_scene(&buf, &m->u.scene, &err); break;
    case PRT_MSG_JOB: rc = prt_proto_encode_job(&buf, &m->u.job, &err); break;
    case PRT_MSG_RESULT: rc = prt_proto_encode_result(&buf, &m->u.result, &err); break;
    case PRT_MSG_HEARTBEAT: rc = prt_proto_encode_heartbeat(&buf, &err); break;
    case PRT_MSG_ERROR: rc = prt_proto_encode_error(&buf, &m->u.error, &err); break;
    case PRT_MSG_STOP: rc = prt_proto_encode_stop(&buf, &err); break;
    case PRT_MSG_ENVMAP: rc = prt_proto_encode_envmap(&buf, &m->u.envmap, &err); break;
    }
    if (rc != PRT_OK) fail_msg("re-encode of an accepted %s failed: %s",
                               prt_proto_type_name(m->type), err.msg);
    frames_from_buf(&buf, f);
    prt_buf_free(&buf);
}

static bool frames_equal(const frames_t *a, const frames_t *b)
{
    if (a->n != b->n) return false;
    for (size_t i = 0; i < a->n; i++)
        if (a->len[i] != b->len[i] || (a->len[i] && memcmp(a->d[i], b->d[i], a->len[i]) != 0))
            return false;
    return true;
}

static bool text_ok(const char *s, size_t min, size_t max)
{
    size_t n = strlen(s);
    if (n < min || n > max) return false;
    for (size_t i = 0; i < n; i++)
        if (s[i] < 0x20 || s[i] > 0x7e) return false;
    return true;
}

/* The test's own statement of the limits of docs/protocol.md. */
static bool independently_valid(const prt_msg_t *m)
{
    switch (m->type) {
    case PRT_MSG_READY: {
        const prt_msg_ready_t *r = &m->u.ready;
        return r->threads >= 1 && r->threads <= 4096 && r->credit >= 1 && r->credit <= 65536 &&
               text_ok(r->hostname, 1, 255);
    }
    case PRT_MSG_SCENE: {
        const prt_msg_scene_t *s = &m->u.scene;
        if (s->vertex_count < 1 || s->vertex_count > (1u << 28) || s->triangle_count < 1 ||
            s->triangle_count > (1u << 29) || s->dir_count < 1 || s->dir_count > 1000000 ||
            s->degree > 16 || !(s->eps > 0) || !isfinite(s->eps))
            return false;
        size_t n = strlen(s->accel);
        if (n < 1 || n > 31 || strspn(s->accel, "abcdefghijklmnopqrstuvwxyz0123456789_-") != n)
            return false;
        for (size_t i = 0; i < 3 * (size_t)s->triangle_count; i++)
            if (s->triangles[i] >= s->vertex_count) return false;
        for (size_t i = 0; i < 3 * (size_t)s->vertex_count; i++)
            if (!isfinite(s->positions[i]) || !isfinite(s->normals[i])) return false;
        for (size_t i = 0; i < s->dir_count; i++)
            if (!isfinite(s->dirs[3 * i]) || !(s->weights[i] > 0) || !isfinite(s->weights[i]))
                return false;
        return true;
    }
    case PRT_MSG_JOB: {
        const prt_msg_job_t *j = &m->u.job;
        const prt_camera_t *c = &j->camera;
        static const prt_camera_t zero_camera;
        static const uint8_t zero_hash[32];
        uint64_t shininess_bits;
        memcpy(&shininess_bits, &j->shininess, sizeof shininess_bits);
        if (j->job_id == 0) return false;
        if (j->kind == 4) {
            if (j->spp < 1 || j->spp > 1048576 || !isfinite(j->shininess) ||
                !(j->shininess >= 0 && j->shininess <= 1e6) || j->sampler > 1)
                return false;
        } else if (j->spp != 0 || shininess_bits != 0 || j->seed != 0 || j->sampler != 0 ||
                   memcmp(j->env_hash, zero_hash, 32) != 0) {
            return false;
        }
        if ((j->kind == 5) != (j->bits_len != 0)) return false;
        if (j->kind == 5 && (!j->bits || j->bits_len % (8 * (j->vertex_end - j->vertex_begin))))
            return false;
        if ((j->kind == 6) != (j->vertices_len != 0)) return false;
        if (j->kind == 6) {
            if (!j->vertices || j->vertices_len != 4 * (j->vertex_end - j->vertex_begin))
                return false;
            for (uint64_t i = 0; i < j->vertices_len / 4; i++)
                if (get32(j->vertices + 4 * i) >= (1u << 28)) return false;
        }
        if (j->kind == 1 || j->kind == 5 || j->kind == 6)
            return j->vertex_begin < j->vertex_end && j->vertex_end <= (1u << 28) &&
                   !memcmp(c, &zero_camera, sizeof *c) && j->tile.w == 0 && j->tile.h == 0 &&
                   j->tile.x0 == 0 && j->tile.y0 == 0;
        if (j->kind != 2 && j->kind != 4) return false;
        if (j->vertex_begin || j->vertex_end) return false;
        if (c->width < 1 || c->width > 65536 || c->height < 1 || c->height > 65536) return false;
        if (!(j->tile.w >= 1 && j->tile.h >= 1 && (uint64_t)j->tile.x0 + j->tile.w <= c->width &&
              (uint64_t)j->tile.y0 + j->tile.h <= c->height))
            return false;
        for (int k = 0; k < 3; k++)
            if (!isfinite(c->eye[k]) || !isfinite(c->look_at[k]) || !isfinite(c->up[k]))
                return false;
        if (!(c->fov_y_deg > 0 && c->fov_y_deg < 180)) return false;
        if (c->eye[0] == c->look_at[0] && c->eye[1] == c->look_at[1] && c->eye[2] == c->look_at[2])
            return false;
        prt_camera_frame_t frame; /* up not parallel to the view: camera.h's contract */
        return prt_camera_frame(c, &frame, NULL) == PRT_OK;
    }
    case PRT_MSG_RESULT: {
        const prt_msg_result_t *r = &m->u.result;
        if (r->kind == 2 && (r->part_count != 1 || r->part_len[0] == 0 ||
                             r->part_len[0] % 28 != 0 || r->rays != r->part_len[0] / 28))
            return false;
        if (r->kind == 4 && (r->part_count != 1 || r->part_len[0] == 0 || r->part_len[0] % 24 != 0))
            return false;
        if (((r->kind == 1 || r->kind == 6) && r->part_count != 2) ||
            (r->kind == 5 && r->part_count != 1))
            return false;
        return r->job_id != 0 && r->kind >= 1 && r->kind <= 6 && r->kind != 3 && r->part_count >= 1 &&
               r->part_count <= 8;
    }
    case PRT_MSG_ENVMAP: {
        const prt_msg_envmap_t *e = &m->u.envmap;
        if (e->width < 1 || e->width > 32768 || e->height < 1 || e->height > 32768 ||
            (uint64_t)e->width * e->height > (1u << 27) || e->mapping > 1 ||
            (e->mapping == 1 && e->width != e->height))
            return false;
        for (int k = 0; k < 3; k++)
            if (!isfinite(e->ypr_deg[k])) return false;
        for (size_t i = 0; i < 3 * (size_t)e->width * e->height; i++)
            if (!isfinite(e->pixels[i]) || e->pixels[i] < 0) return false;
        return true;
    }
    case PRT_MSG_ERROR:
        return m->u.error.code >= 1 && m->u.error.code <= 255 && text_ok(m->u.error.message, 0, 511);
    case PRT_MSG_HEARTBEAT:
    case PRT_MSG_STOP:
        return true;
    }
    return false;
}

/* ---------------------------------------------------------------------------------------- */

static void test_round_trip(void **state)
{
    (void)state;
    static const prt_msg_type_t types[N_VALID] = {
        PRT_MSG_READY, PRT_MSG_SCENE, PRT_MSG_JOB, PRT_MSG_JOB, PRT_MSG_RESULT,
        PRT_MSG_HEARTBEAT, PRT_MSG_ERROR, PRT_MSG_STOP, PRT_MSG_RESULT, PRT_MSG_RESULT,
        PRT_MSG_JOB, PRT_MSG_ENVMAP, PRT_MSG_ENVMAP, PRT_MSG_JOB, PRT_MSG_RESULT, PRT_MSG_JOB,
        PRT_MSG_RESULT, PRT_MSG_JOB, PRT_MSG_RESULT};
    static const size_t frame_counts[N_VALID] = {2, 7, 2, 2, 4, 1, 2, 1, 3, 3, 2, 3, 3, 2, 3, 3, 3,
                                                 3, 4};
    for (int i = 0; i < N_VALID; i++) {
        frames_t f, g;
        encode_valid(i, &f);
        assert_int_equal(f.n, frame_counts[i]);
        assert_int_equal(f.len[0], PRT_PROTO_HEADER_SIZE);
        assert_memory_equal(f.d[0], "PRTF\x06\x00", 6);
        prt_msg_t m;
        prt_err_t err = {0};
        if (decode(&f, &m, &err) != PRT_OK) fail_msg("decode %d: %s", i, err.msg);
        assert_int_equal(m.type, types[i]);
        assert_true(independently_valid(&m));
        encode_msg(&m, &g);
        assert_true(frames_equal(&f, &g));
        frames_free(&g);

        switch (i) {
        case 0:
            assert_int_equal(m.u.ready.threads, 2);
            assert_int_equal(m.u.ready.credit, 4);
            assert_int_equal(m.u.ready.pid, 4242);
            assert_string_equal(m.u.ready.hostname, "node-07.cluster");
            break;
        case 1: {
            const prt_msg_scene_t *s = &m.u.scene;
            prt_msg_scene_t want = make_scene();
            assert_int_equal(s->vertex_count, 4);
            assert_int_equal(s->triangle_count, 4);
            assert_int_equal(s->dir_count, 6);
            assert_int_equal(s->degree, 7);
            assert_true(s->eps == 1e-4f);
            assert_string_equal(s->accel, "embree");
            assert_memory_equal(s->positions, want.positions, 12 * sizeof(float));
            assert_memory_equal(s->normals, want.normals, 12 * sizeof(float));
            assert_memory_equal(s->triangles, want.triangles, 12 * sizeof(uint32_t));
            assert_memory_equal(s->dirs, want.dirs, 18 * sizeof(double));
            assert_memory_equal(s->weights, want.weights, 6 * sizeof(double));
            /* The hash is the SHA-256 of everything after it, and prt_proto_scene_hash
             * gives it without a buffer. */
            uint8_t h[32], h2[32];
            prt_sha256_t sha;
            prt_sha256_init(&sha);
            prt_sha256_update(&sha, f.d[1] + 32, f.len[1] - 32);
            for (int k = 2; k < 7; k++) prt_sha256_update(&sha, f.d[k], f.len[k]);
            prt_sha256_final(&sha, h);
            assert_memory_equal(s->scene_hash, h, 32);
            assert_int_equal(prt_proto_scene_hash(&want, h2, &err), PRT_OK);
            assert_memory_equal(h2, h, 32);
            break;
        }
        case 2:
            assert_int_equal(m.u.job.job_id, 17);
            assert_int_equal(m.u.job.kind, PRT_JOB_OCCLUSION);
            assert_int_equal(m.u.job.vertex_begin, 512);
            assert_int_equal(m.u.job.vertex_end, 1024);
            assert_int_equal(m.u.job.scene_hash[31], 0xab);
            assert_int_equal(m.u.job.tile.w, 0);
            assert_int_equal(m.u.job.camera.width, 0);
            assert_true(m.u.job.camera.fov_y_deg == 0);
            assert_int_equal(f.len[1], 200);
            for (size_t k = 56; k < 200; k++) assert_int_equal(f.d[1][k], 0);
            break;
        case 3:
            assert_true(m.u.job.job_id == UINT64_MAX);
            assert_int_equal(m.u.job.kind, PRT_JOB_TRACE_TILE);
            assert_int_equal(m.u.job.tile.x0, 64);
            assert_int_equal(m.u.job.tile.y0, 32);
            assert_int_equal(m.u.job.tile.w, 32);
            assert_int_equal(m.u.job.tile.h, 16);
            assert_int_equal(m.u.job.vertex_end, 0);
            {
                prt_camera_t want = make_camera();
                assert_memory_equal(&m.u.job.camera, &want, sizeof want);
            }
            /* The byte offsets of docs/protocol.md. */
            assert_int_equal(f.len[1], 200);
            for (size_t k = 144; k < 200; k++) assert_int_equal(f.d[1][k], 0);
            assert_int_equal(f.d[1][0], PRT_JOB_TRACE_TILE);
            assert_int_equal(get32(f.d[1] + 40), 64);
            assert_int_equal(get32(f.d[1] + 44), 32);
            assert_int_equal(get32(f.d[1] + 48), 32);
            assert_int_equal(get32(f.d[1] + 52), 16);
            assert_true(getf64(f.d[1] + 56) == 0 && getf64(f.d[1] + 64) == 0.5 &&
                        getf64(f.d[1] + 72) == 5);
            assert_true(getf64(f.d[1] + 80) == 0 && getf64(f.d[1] + 88) == 0 &&
                        getf64(f.d[1] + 96) == 0);
            assert_true(getf64(f.d[1] + 104) == 0 && getf64(f.d[1] + 112) == 1 &&
                        getf64(f.d[1] + 120) == 0);
            assert_true(getf64(f.d[1] + 128) == 45);
            assert_int_equal(get32(f.d[1] + 136), 640);
            assert_int_equal(get32(f.d[1] + 140), 480);
            break;
        case 4:
            assert_int_equal(m.u.result.job_id, 17);
            assert_int_equal(m.u.result.rays, 123456789);
            assert_int_equal(m.u.result.part_count, 2);
            assert_int_equal(m.u.result.part_len[0], 5);
            assert_int_equal(m.u.result.part_len[1], 3);
            assert_memory_equal(m.u.result.parts[0], part_a, 5);
            assert_memory_equal(m.u.result.parts[1], part_b, 3);
            assert_ptr_equal(m.u.result.parts[0], f.d[2]); /* a view, not a copy */
            break;
        case 6:
            assert_int_equal(m.u.error.job_id, 17);
            assert_int_equal(m.u.error.code, PRT_ERR_NUMERIC);
            assert_string_equal(m.u.error.message, "job 17: singular system at vertex 600");
            break;
        case 8:
            assert_int_equal(m.u.result.part_count, 1);
            assert_int_equal(m.u.result.part_len[0], 0);
            assert_null(m.u.result.parts[0]);
            break;
        case 9: {
            const prt_msg_result_t *r = &m.u.result;
            assert_int_equal(r->job_id, 99);
            assert_int_equal(r->kind, PRT_JOB_TRACE_TILE);
            assert_int_equal(r->rays, 2);
            assert_int_equal(r->part_count, 1);
            assert_int_equal(r->part_len[0], 56);
            assert_int_equal(r->scene_hash[0], 0xcd);
            /* The layout of docs/protocol.md, field by field... */
            const uint8_t *p = r->parts[0];
            assert_int_equal(get32(p), 7);
            assert_true(getf32(p + 4) == 0.25f && getf32(p + 8) == 0.5f && getf32(p + 12) == 3.5f);
            assert_true(getf32(p + 16) == 0.0f && getf32(p + 20) == -0.6f &&
                        getf32(p + 24) == -0.8f);
            assert_int_equal(get32(p + 28), 0xffffffffu);
            assert_true(getf32(p + 28 + 12) == INFINITY && getf32(p + 28 + 16) == 0.6f);
            /* ... which is the memory of a prt_trace_pixel_t array on this host. */
            assert_int_equal(sizeof(prt_trace_pixel_t), PRT_PROTO_TRACE_PIXEL_SIZE);
            prt_trace_pixel_t px[2];
            memcpy(px, p, sizeof px);
            assert_memory_equal(px, trace_px, sizeof px);
            break;
        }
        case 10: {
            const prt_camera_t *c = &m.u.job.camera;
            assert_true(c->eye[0] == -1e3 && c->eye[1] == 2.5 && c->eye[2] == 1e-300);
            assert_true(c->look_at[0] == 7 && c->look_at[1] == -8 && c->look_at[2] == 9);
            assert_true(c->up[2] == -1 && c->fov_y_deg == 179.5);
            assert_int_equal(c->width, 3);
            assert_int_equal(c->height, 2);
            assert_int_equal(m.u.job.tile.w, 3);
            break;
        }
        case 11: {
            const prt_msg_envmap_t *e = &m.u.envmap;
            assert_int_equal(e->width, 4);
            assert_int_equal(e->height, 2);
            assert_int_equal(e->mapping, 0);
            assert_true(e->ypr_deg[0] == 30 && e->ypr_deg[1] == -10.5 && e->ypr_deg[2] == 1e-3);
            assert_memory_equal(e->pixels, env_latlong, sizeof env_latlong);
            /* The byte offsets of docs/protocol.md. */
            assert_int_equal(f.len[1], 72);
            assert_int_equal(get32(f.d[1] + 32), 4);
            assert_int_equal(get32(f.d[1] + 36), 2);
            assert_int_equal(f.d[1][40] | f.d[1][41] << 8, 0);
            for (size_t k = 42; k < 48; k++) assert_int_equal(f.d[1][k], 0);
            assert_true(getf64(f.d[1] + 48) == 30 && getf64(f.d[1] + 56) == -10.5 &&
                        getf64(f.d[1] + 64) == 1e-3);
            assert_int_equal(f.len[2], 4 * 24);
            assert_true(getf32(f.d[2]) == 0.5f && getf32(f.d[2] + 4 * 23) == 0.25f);
            /* The hash: SHA-256 of everything after it; prt_proto_envmap_hash gives it. */
            uint8_t h[32], h2[32];
            prt_sha256_t sha;
            prt_sha256_init(&sha);
            prt_sha256_update(&sha, f.d[1] + 32, 40);
            prt_sha256_update(&sha, f.d[2], f.len[2]);
            prt_sha256_final(&sha, h);
            assert_memory_equal(e->env_hash, h, 32);
            assert_memory_equal(f.d[1], h, 32);
            prt_msg_envmap_t want = make_envmap();
            assert_int_equal(prt_proto_envmap_hash(&want, h2, &err), PRT_OK);
            assert_memory_equal(h2, h, 32);
            break;
        }
        case 12:
            assert_int_equal(m.u.envmap.mapping, 1);
            assert_int_equal(m.u.envmap.width, 3);
            assert_memory_equal(m.u.envmap.pixels, env_probe, sizeof env_probe);
            break;
        case 13: {
            const prt_msg_job_t *j = &m.u.job;
            prt_msg_job_t want = make_reference_job();
            assert_int_equal(j->kind, PRT_JOB_REFERENCE_TILE);
            assert_int_equal(j->job_id, 77);
            assert_memory_equal(&j->tile, &want.tile, sizeof want.tile);
            assert_memory_equal(&j->camera, &want.camera, sizeof want.camera);
            assert_memory_equal(j->scene_hash, want.scene_hash, 32);
            assert_memory_equal(j->env_hash, want.env_hash, 32);
            assert_int_equal(j->spp, 256);
            assert_true(j->shininess == 32.5);
            assert_true(j->seed == 0x0123456789abcdefull);
            assert_int_equal(j->sampler, 1);
            /* The byte offsets of docs/protocol.md. */
            assert_int_equal(f.len[1], 200);
            assert_int_equal(f.d[1][0], PRT_JOB_REFERENCE_TILE);
            assert_int_equal(get32(f.d[1] + 40), 8);
            assert_int_equal(get32(f.d[1] + 52), 8);
            assert_int_equal(get32(f.d[1] + 136), 640);
            assert_memory_equal(f.d[1] + 144, want.env_hash, 32);
            assert_int_equal(get32(f.d[1] + 176), 256);
            assert_int_equal(get32(f.d[1] + 180), 1);
            assert_true(getf64(f.d[1] + 184) == 32.5);
            assert_true(get64(f.d[1] + 192) == 0x0123456789abcdefull);
            break;
        }
        case 14: {
            const prt_msg_result_t *r = &m.u.result;
            assert_int_equal(r->kind, PRT_JOB_REFERENCE_TILE);
            assert_int_equal(r->rays, 12345);
            assert_int_equal(r->part_count, 1);
            assert_int_equal(r->part_len[0], 48);
            const uint8_t *p = r->parts[0];
            assert_true(getf32(p) == 0.1f && getf32(p + 8) == 0.3f && getf32(p + 12) == 1 &&
                        getf32(p + 20) == 3 && getf32(p + 24) == 0);
            break;
        }
        case 15: {
            const prt_msg_job_t *j = &m.u.job;
            assert_int_equal(j->kind, PRT_JOB_COEFFS);
            assert_int_equal(j->vertex_begin, 97);
            assert_int_equal(j->vertex_end, 100);
            assert_int_equal(j->bits_len, sizeof coeffs_bits);
            assert_memory_equal(j->bits, coeffs_bits, sizeof coeffs_bits);
            /* The bits are the JOB's second frame, after the 200-byte payload. */
            assert_int_equal(f.len[1], 200);
            assert_int_equal(f.len[2], sizeof coeffs_bits);
            assert_true(get64(f.d[2] + 8) == 0x8000000000000000ull);
            assert_true(get64(f.d[1] + 40) == 97 && get64(f.d[1] + 48) == 100);
            break;
        }
        case 16:
            assert_int_equal(m.u.result.kind, PRT_JOB_COEFFS);
            assert_int_equal(m.u.result.part_count, 1);
            assert_memory_equal(m.u.result.parts[0], coeffs_px, sizeof coeffs_px);
            break;
        case 17: {
            const prt_msg_job_t *j = &m.u.job;
            assert_int_equal(j->kind, PRT_JOB_OCCLUSION_LIST);
            assert_int_equal(j->vertex_begin, 64);
            assert_int_equal(j->vertex_end, 67);
            assert_int_equal(j->vertices_len, sizeof list_vertices);
            assert_memory_equal(j->vertices, list_vertices, sizeof list_vertices);
            assert_null(j->bits);
            /* The vertices are the JOB's second frame, after the 200-byte payload. */
            assert_int_equal(f.len[1], 200);
            assert_int_equal(f.len[2], 12);
            assert_true(get32(f.d[2] + 4) == 256 && get32(f.d[2] + 8) == (1u << 28) - 1);
            assert_true(get64(f.d[1] + 40) == 64 && get64(f.d[1] + 48) == 67);
            break;
        }
        case 18:
            assert_int_equal(m.u.result.kind, PRT_JOB_OCCLUSION_LIST);
            assert_int_equal(m.u.result.part_count, 2);
            assert_int_equal(m.u.result.rays, 9);
            assert_memory_equal(m.u.result.parts[0], list_bits, sizeof list_bits);
            assert_memory_equal(m.u.result.parts[1], list_coeffs, sizeof list_coeffs);
            break;
        }
        prt_msg_clear(&m);
        prt_msg_clear(&m);
        frames_free(&f);
    }
}

/* Every frame cut at every shorter length, a frame too many, a frame too few, a byte too
 * many: all refused. */
static void test_truncation(void **state)
{
    (void)state;
    for (int i = 0; i < N_VALID; i++) {
        frames_t f;
        encode_valid(i, &f);
        for (size_t k = 0; k < f.n; k++) {
            for (size_t len = 0; len < f.len[k]; len++) {
                frames_t g;
                frames_copy(&f, &g);
                free(g.d[k]);
                g.d[k] = dup_bytes(f.d[k], len);
                g.len[k] = len;
                expect_refused(&g, NULL);
                frames_free(&g);
            }
            frames_t g;
            frames_copy(&f, &g);
            free(g.d[k]);
            g.d[k] = malloc(f.len[k] + 1);
            memcpy(g.d[k], f.d[k], f.len[k]);
            g.d[k][f.len[k]] = 0;
            g.len[k] = f.len[k] + 1;
            expect_refused(&g, NULL);
            frames_free(&g);
        }
        for (size_t n = 0; n < f.n; n++) { /* fewer frames */
            frames_t g;
            frames_copy(&f, &g);
            for (size_t k = n; k < g.n; k++) free(g.d[k]);
            g.n = n;
            expect_refused(&g, n == 0 ? "without frames" : "frames");
            frames_free(&g);
        }
        frames_t g; /* one empty frame more */
        frames_copy(&f, &g);
        g.d[g.n] = dup_bytes("", 0);
        g.len[g.n++] = 0;
        expect_refused(&g, "its header announces");
        frames_free(&g);
        frames_free(&f);
    }
}

/* Applies fn to a copy of valid message i's frames and expects a refusal with `part`. */
typedef void (mutate_fn)(frames_t *f);

static void refuse_mutated(int i, mutate_fn *fn, const char *part)
{
    frames_t f, g;
    encode_valid(i, &f);
    frames_copy(&f, &g);
    fn(&g);
    expect_refused(&g, part);
    frames_free(&g);
    frames_free(&f);
}

static void m_magic(frames_t *f) { f->d[0][0] = 'Q'; }
static void m_version1(frames_t *f) { put16(f->d[0] + 4, 1); }
static void m_version0(frames_t *f) { put16(f->d[0] + 4, 0); }
static void m_type0(frames_t *f) { put16(f->d[0] + 6, 0); }
static void m_type9(frames_t *f) { put16(f->d[0] + 6, 9); }
static void m_type_envmap(frames_t *f) { put16(f->d[0] + 6, PRT_MSG_ENVMAP); }
static void m_type_stop(frames_t *f) { put16(f->d[0] + 6, PRT_MSG_STOP); }
static void m_flags(frames_t *f) { f->d[0][26] = 1; }
static void m_reserved(frames_t *f) { f->d[0][31] = 0x80; }
static void m_frames16(frames_t *f) { put16(f->d[0] + 24, 16); }
static void m_payload_plus(frames_t *f) { put64(f->d[0] + 16, get32(f->d[0] + 16) + 1u); }
static void m_payload_minus(frames_t *f) { put64(f->d[0] + 16, get32(f->d[0] + 16) - 1u); }
static void m_job_id_1(frames_t *f) { put64(f->d[0] + 8, 1); }
static void m_job_id_0(frames_t *f) { put64(f->d[0] + 8, 0); }

static void test_header_refusals(void **state)
{
    (void)state;
    refuse_mutated(0, m_magic, "bad magic");
    refuse_mutated(0, m_version1, "protocol version 1, expected 6");
    refuse_mutated(2, m_version1, "protocol version 1, expected 6");
    refuse_mutated(3, m_version1, "protocol version 1, expected 6");
    refuse_mutated(9, m_version1, "protocol version 1, expected 6");
    refuse_mutated(1, m_version0, "protocol version 0, expected 6");
    refuse_mutated(0, m_type0, "unknown message type 0");
    refuse_mutated(2, m_type9, "unknown message type 9");
    refuse_mutated(2, m_type_envmap, "ENVMAP with job id 17");
    refuse_mutated(11, m_job_id_1, "ENVMAP with job id 1");
    refuse_mutated(11, m_version1, "protocol version 1, expected 6");
    refuse_mutated(2, m_type_stop, "STOP with job id 17");
    refuse_mutated(5, m_flags, "reserved bits");
    refuse_mutated(7, m_reserved, "reserved bits");
    refuse_mutated(0, m_frames16, "announces 16 frames");
    refuse_mutated(4, m_payload_plus, "its header announces");
    refuse_mutated(6, m_payload_minus, "its header announces");
    refuse_mutated(5, m_job_id_1, "HEARTBEAT with job id 1");
    refuse_mutated(0, m_job_id_1, "READY with job id 1");
    refuse_mutated(1, m_job_id_1, "SCENE with job id 1");
    refuse_mutated(2, m_job_id_0, "JOB with job id 0");
    refuse_mutated(4, m_job_id_0, "RESULT with job id 0");

    /* The version refusal still tells who spoke: version and type are filled. */
    frames_t f;
    encode_valid(0, &f);
    put16(f.d[0] + 4, 7);
    prt_proto_header_t h;
    prt_err_t err = {0};
    assert_int_equal(prt_proto_header_decode(f.d[0], f.len[0], &h, &err), PRT_ERR_PROTOCOL);
    assert_string_equal(err.msg, "protocol version 7, expected 6");
    assert_int_equal(h.version, 7);
    assert_int_equal(h.type, PRT_MSG_READY);
    /* A longer header of another version is that version, not a size error. */
    uint8_t longer[40] = {'P', 'R', 'T', 'F', 1, 0, 1, 0};
    assert_int_equal(prt_proto_header_decode(longer, sizeof longer, &h, &err), PRT_ERR_PROTOCOL);
    assert_string_equal(err.msg, "protocol version 1, expected 6");
    assert_int_equal(h.version, 1);
    /* A version 1 JOB (56-byte payload, no camera) is refused by its version, not its size. */
    uint8_t v1_header[32] = {'P', 'R', 'T', 'F', 1, 0, PRT_MSG_JOB, 0, 17};
    uint8_t v1_job[56] = {PRT_JOB_OCCLUSION};
    put64(v1_header + 16, sizeof v1_job);
    put16(v1_header + 24, 1);
    put64(v1_job + 48, 1);
    frames_t v1 = {.n = 2, .d = {dup_bytes(v1_header, 32), dup_bytes(v1_job, 56)},
                   .len = {32, 56}};
    expect_refused(&v1, "protocol version 1, expected 6");
    frames_free(&v1);
    /* So is a version 2 JOB (144-byte payload, no reference fields). */
    uint8_t v2_header[32] = {'P', 'R', 'T', 'F', 2, 0, PRT_MSG_JOB, 0, 17};
    uint8_t v2_job[144] = {PRT_JOB_OCCLUSION};
    put64(v2_header + 16, sizeof v2_job);
    put16(v2_header + 24, 1);
    put64(v2_job + 48, 1);
    frames_t v2 = {.n = 2, .d = {dup_bytes(v2_header, 32), dup_bytes(v2_job, 144)},
                   .len = {32, 144}};
    expect_refused(&v2, "protocol version 2, expected 6");
    frames_free(&v2);
    assert_int_equal(prt_proto_header_decode(NULL, 0, &h, &err), PRT_ERR_PROTOCOL);
    frames_free(&f);
}

/* READY, ERROR and JOB payloads written by hand. */
static void set_payload(frames_t *f, const uint8_t *p, size_t n)
{
    free(f->d[1]);
    f->d[1] = dup_bytes(p, n);
    f->len[1] = n;
    put64(f->d[0] + 16, n);
}

static void ready_case(uint32_t threads, uint32_t credit, const char *host, size_t hostlen,
                       const char *part)
{
    uint8_t p[14 + 300];
    put32(p, threads);
    put32(p + 4, credit);
    put32(p + 8, 1);
    put16(p + 12, (uint16_t)hostlen);
    memcpy(p + 14, host, hostlen);
    frames_t f;
    encode_valid(0, &f);
    set_payload(&f, p, 14 + hostlen);
    expect_refused(&f, part);
    frames_free(&f);
}

static void error_case(uint32_t code, const char *text, size_t n, const char *part)
{
    uint8_t p[6 + 600];
    put32(p, code);
    put16(p + 4, (uint16_t)n);
    memcpy(p + 6, text, n);
    frames_t f;
    encode_valid(6, &f);
    set_payload(&f, p, 6 + n);
    expect_refused(&f, part);
    frames_free(&f);
}

/* Writes a JOB payload (200 bytes) by hand: the tile t if given, else the vertex range
 * [a, b); the camera cam if given, else zero bytes; the reference fields zero. */
static void job_payload(uint8_t p[200], uint16_t kind, uint64_t a, uint64_t b, const uint32_t t[4],
                        const prt_camera_t *cam)
{
    memset(p, 0, 200);
    put16(p, kind);
    if (t) {
        for (int i = 0; i < 4; i++) put32(p + 40 + 4 * i, t[i]);
    } else {
        put64(p + 40, a);
        put64(p + 48, b);
    }
    if (cam) {
        for (int i = 0; i < 3; i++) {
            putf64(p + 56 + 8 * i, cam->eye[i]);
            putf64(p + 80 + 8 * i, cam->look_at[i]);
            putf64(p + 104 + 8 * i, cam->up[i]);
        }
        putf64(p + 128, cam->fov_y_deg);
        put32(p + 136, cam->width);
        put32(p + 140, cam->height);
    }
}

static void payload_refused(const uint8_t p[200], const char *part)
{
    frames_t f;
    encode_valid(2, &f);
    set_payload(&f, p, 200);
    expect_refused(&f, part);
    frames_free(&f);
}

static void payload_accepted(const uint8_t p[200])
{
    frames_t f;
    encode_valid(2, &f);
    set_payload(&f, p, 200);
    prt_msg_t m;
    prt_err_t err = {0};
    if (decode(&f, &m, &err) != PRT_OK) fail_msg("refused: %s", err.msg);
    assert_true(independently_valid(&m));
    prt_msg_clear(&m);
    frames_free(&f);
}

static void job_case(uint16_t kind, uint64_t a, uint64_t b, uint32_t t[4], uint8_t reserved,
                     const char *part)
{
    uint8_t p[200];
    prt_camera_t cam = make_camera();
    job_payload(p, kind, a, b, t, t ? &cam : NULL);
    p[5] = reserved;
    payload_refused(p, part);
}

/* A trace tile t of camera cam, refused with part (the encoder too, with PRT_ERR_ARG). */
static void trace_case(const uint32_t t[4], const prt_camera_t *cam, const char *part)
{
    uint8_t p[200];
    job_payload(p, PRT_JOB_TRACE_TILE, 0, 0, t, cam);
    payload_refused(p, part);
    prt_msg_job_t j = {.job_id = 1, .kind = PRT_JOB_TRACE_TILE, .tile = {t[0], t[1], t[2], t[3]},
                       .camera = *cam};
    prt_buf_t buf = {0};
    prt_err_t err = {0};
    assert_int_equal(prt_proto_encode_job(&buf, &j, &err), PRT_ERR_ARG);
    if (!strstr(err.msg, part)) fail_msg("encoder message '%s' lacks '%s'", err.msg, part);
    assert_int_equal(buf.frame_count, 0);
    prt_buf_free(&buf);
}

static void test_trace_job_refusals(void **state)
{
    (void)state;
    const uint32_t tile[4] = {64, 32, 32, 16};
    const prt_camera_t good = make_camera();
    uint8_t p[200];

    /* The hand-written payload is the encoder's. */
    job_payload(p, PRT_JOB_TRACE_TILE, 0, 0, tile, &good);
    payload_accepted(p);
    /* The whole image, and the last pixel alone, are inside it. */
    const uint32_t whole[4] = {0, 0, 640, 480}, last[4] = {639, 479, 1, 1};
    job_payload(p, PRT_JOB_TRACE_TILE, 0, 0, whole, &good);
    payload_accepted(p);
    job_payload(p, PRT_JOB_TRACE_TILE, 0, 0, last, &good);
    payload_accepted(p);
    /* Kind 3 (a shade tile of version 3) is unknown now. */
    job_payload(p, 3, 0, 0, tile, &good);
    payload_refused(p, "unknown kind 3");

    /* An occlusion job: every camera byte 0. */
    job_payload(p, PRT_JOB_OCCLUSION, 0, 8, NULL, &good);
    payload_refused(p, "occlusion with a camera");
    for (size_t k = 56; k < 144; k += 11) {
        job_payload(p, PRT_JOB_OCCLUSION, 0, 8, NULL, NULL);
        p[k] = 1;
        payload_refused(p, "with a camera");
    }
    job_payload(p, PRT_JOB_OCCLUSION, 0, 8, NULL, NULL);
    putf64(p + 128, -0.0); /* equal to 0, but not zero bytes */
    payload_refused(p, "with a camera");

    /* A trace tile: inside the image, the image inside the limits. */
    const uint32_t right[4] = {600, 0, 41, 1}, below[4] = {0, 470, 1, 11},
                   beyond[4] = {640, 0, 1, 1};
    trace_case(right, &good, "tile 41x1 at (600, 0) is outside the 640x480 image");
    trace_case(below, &good, "is outside the 640x480 image");
    trace_case(beyond, &good, "is outside the 640x480 image");
    const uint32_t empty[4] = {0, 0, 0, 1};
    trace_case(empty, &good, "tile 0x1");
    prt_camera_t c = good;
    c.width = 0;
    trace_case(tile, &c, "image 0x480");
    c = good;
    c.height = 0;
    trace_case(tile, &c, "image 640x0");
    c = good;
    c.width = 65537;
    trace_case(tile, &c, "image 65537x480");
    /* The camera's doubles. */
    c = good;
    c.eye[0] = NAN;
    trace_case(tile, &c, "not finite");
    c = good;
    c.look_at[2] = INFINITY;
    trace_case(tile, &c, "not finite");
    c = good;
    c.up[1] = -INFINITY;
    trace_case(tile, &c, "not finite");
    c = good;
    c.fov_y_deg = NAN;
    trace_case(tile, &c, "not finite");
    c = good;
    c.fov_y_deg = 0;
    trace_case(tile, &c, "field of view 0 degrees");
    c.fov_y_deg = 180;
    trace_case(tile, &c, "field of view 180 degrees");
    c.fov_y_deg = -10;
    trace_case(tile, &c, "field of view -10 degrees");
    /* What prt_camera_frame refuses. */
    c = good;
    memcpy(c.look_at, c.eye, sizeof c.eye);
    trace_case(tile, &c, "the eye is at the look-at point");
    c = good;
    c.up[0] = 0, c.up[1] = 0.5, c.up[2] = 5; /* along the view direction */
    trace_case(tile, &c, "parallel to the view direction");
    c = good;
    c.up[1] = 0;
    trace_case(tile, &c, "up (0, 0, 0) is zero");

    /* The encoder refuses what cannot be sent: a vertex range on a tile, a tile or a camera
     * on a vertex range. */
    prt_buf_t buf = {0};
    prt_err_t err = {0};
    prt_msg_job_t j = {.job_id = 1, .kind = PRT_JOB_TRACE_TILE, .tile = {0, 0, 1, 1},
                       .camera = good, .vertex_end = 1};
    assert_int_equal(prt_proto_encode_job(&buf, &j, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "with a vertex range"));
    prt_msg_job_t o = {.job_id = 1, .kind = PRT_JOB_OCCLUSION, .vertex_end = 1,
                       .camera = good};
    assert_int_equal(prt_proto_encode_job(&buf, &o, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "with a camera"));
    memset(&o.camera, 0, sizeof o.camera);
    o.camera.eye[1] = -0.0;
    assert_int_equal(prt_proto_encode_job(&buf, &o, &err), PRT_ERR_ARG);
    o.camera.eye[1] = 0;
    o.tile.h = 1;
    assert_int_equal(prt_proto_encode_job(&buf, &o, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "with a tile"));
    o.tile.h = 0;
    assert_int_equal(prt_proto_encode_job(&buf, &o, &err), PRT_OK);
    prt_buf_free(&buf);

    /* A trace RESULT: 1 part, a multiple of 28 bytes, one ray a pixel. */
    frames_t f;
    encode_valid(9, &f);
    put64(f.d[1] + 40, 3);
    expect_refused(&f, "trace RESULT of 1 parts, 56 bytes and 3 rays");
    frames_free(&f);
    static const uint8_t odd[27];
    prt_msg_result_t r = {.job_id = 4, .kind = PRT_JOB_TRACE_TILE, .rays = 1, .part_count = 1,
                          .parts = {odd}, .part_len = {27}};
    assert_int_equal(prt_proto_encode_result(&buf, &r, &err), PRT_ERR_ARG);
    r.part_len[0] = 0;
    r.rays = 0;
    assert_int_equal(prt_proto_encode_result(&buf, &r, &err), PRT_ERR_ARG);
    r.part_count = 2;
    r.parts[0] = r.parts[1] = (const uint8_t *)trace_px;
    r.part_len[0] = r.part_len[1] = 28;
    r.rays = 1;
    assert_int_equal(prt_proto_encode_result(&buf, &r, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "trace RESULT of 2 parts"));
    prt_buf_free(&buf);
}

static void test_field_refusals(void **state)
{
    (void)state;
    char big[600];
    memset(big, 'a', sizeof big);
    ready_case(0, 4, "h", 1, "threads 0");
    ready_case(4097, 4, "h", 1, "threads 4097");
    ready_case(2, 0, "h", 1, "credit 0");
    ready_case(2, 65537, "h", 1, "credit 65537");
    ready_case(2, 4, "", 0, "host name");
    ready_case(2, 4, big, 256, "host name");
    ready_case(2, 4, "a\0b", 3, "host name");
    ready_case(2, 4, "a\x1b[2Jb", 6, "host name");

    error_case(0, "x", 1, "code 0");
    error_case(256, "x", 1, "code 256");
    error_case(9, big, 512, "0..511 printable");
    error_case(9, "bad\0text", 8, "printable");
    error_case(9, "bad\ntext", 8, "printable");

    job_case(0, 0, 1, NULL, 0, "unknown kind 0");
    job_case(7, 0, 1, NULL, 0, "unknown kind 7");
    job_case(4, 0, 1, NULL, 0, "tile 1x0"); /* kind 4 is a tile: these bytes are one */
    job_case(1, 5, 5, NULL, 0, "vertex range [5, 5)");
    job_case(1, 6, 5, NULL, 0, "vertex range");
    job_case(1, 0, (1u << 28) + 1, NULL, 0, "vertex range");
    job_case(1, 0, 1, NULL, 1, "reserved");
    uint32_t t1[4] = {0, 0, 0, 5}, t2[4] = {65535, 0, 2, 1}, t3[4] = {0, 0xffffffffu, 1, 2};
    job_case(2, 0, 0, t1, 0, "tile 0x5");
    job_case(4, 0, 0, t2, 0, "tile 2x1");
    job_case(2, 0, 0, t3, 0, "tile");

    /* RESULT: part counts and lengths. */
    frames_t f;
    encode_valid(4, &f);
    put16(f.d[1] + 2, 0);
    expect_refused(&f, "part count 0");
    put16(f.d[1] + 2, 9);
    expect_refused(&f, "part count 9");
    put16(f.d[1] + 2, 2);
    put64(f.d[1] + 48, 4); /* part 0 claims 4 bytes, its frame has 5 */
    expect_refused(&f, "RESULT part frame of 5 bytes, expected 4");
    put64(f.d[1] + 48, 5);
    put16(f.d[1], 0);
    expect_refused(&f, "unknown job kind 0");
    frames_free(&f);

    /* Encoders refuse what decoders would. */
    prt_buf_t buf = {0};
    prt_err_t err = {0};
    prt_msg_ready_t r = {.threads = 0, .credit = 1, .pid = 1, .hostname = "h"};
    assert_int_equal(prt_proto_encode_ready(&buf, &r, &err), PRT_ERR_ARG);
    assert_int_equal(buf.frame_count, 0);
    r.threads = 1;
    r.hostname[0] = '\0';
    assert_int_equal(prt_proto_encode_ready(&buf, &r, &err), PRT_ERR_ARG);
    prt_msg_job_t j = {.job_id = 0, .kind = 1, .vertex_begin = 0, .vertex_end = 1};
    assert_int_equal(prt_proto_encode_job(&buf, &j, &err), PRT_ERR_ARG);
    prt_msg_error_t e = {.job_id = 0, .code = 2};
    snprintf(e.message, sizeof e.message, "caf\xc3\xa9 \x1b bad");
    assert_int_equal(prt_proto_encode_error(&buf, &e, &err), PRT_OK); /* sanitised */
    frames_from_buf(&buf, &f);
    prt_msg_t m;
    assert_int_equal(decode(&f, &m, &err), PRT_OK);
    assert_string_equal(m.u.error.message, "caf?? ? bad");
    prt_msg_clear(&m);
    frames_free(&f);
    prt_buf_free(&buf);
}

/* Recomputes a SCENE's or an ENVMAP's hash after a mutation, so that the field checks behind
 * it are seen. */
static void rehash(frames_t *f)
{
    if (f->n == 3 && f->len[1] == 72) { /* an ENVMAP */
        prt_sha256_t sha;
        prt_sha256_init(&sha);
        prt_sha256_update(&sha, f->d[1] + 32, 40);
        prt_sha256_update(&sha, f->d[2], f->len[2]);
        prt_sha256_final(&sha, f->d[1]);
        return;
    }
    if (f->n != 7 || f->len[1] != 88) return;
    prt_sha256_t sha;
    prt_sha256_init(&sha);
    prt_sha256_update(&sha, f->d[1] + 32, 56);
    for (int k = 2; k < 7; k++) prt_sha256_update(&sha, f->d[k], f->len[k]);
    prt_sha256_final(&sha, f->d[1]);
}

/* Replaces frame k by its first n bytes (n <= its size). */
static void resize_frame_to(frames_t *f, size_t k, size_t n)
{
    uint8_t *d = dup_bytes(f->d[k], n);
    free(f->d[k]);
    f->d[k] = d;
    f->len[k] = n;
}

static void scene_case(size_t frame, size_t offset, const void *bytes, size_t n, bool re,
                       const char *part)
{
    frames_t f;
    encode_valid(1, &f);
    memcpy(f.d[frame] + offset, bytes, n);
    if (re) rehash(&f);
    expect_refused(&f, part);
    frames_free(&f);
}

static void test_scene_refusals(void **state)
{
    (void)state;
    uint8_t b[8];
    /* Without a new hash, any change is caught by the hash. */
    put32(b, 0x40000000);
    scene_case(2, 0, b, 4, false, "hash does not match");
    /* With one: the checks behind it. */
    put32(b, (1u << 28) + 1);
    scene_case(1, 32, b, 4, true, "vertex count 268435457 outside 1..268435456");
    put32(b, 0);
    scene_case(1, 32, b, 4, true, "vertex count 0");
    put32(b, (1u << 29) + 1);
    scene_case(1, 36, b, 4, true, "triangle count");
    put32(b, 1000001);
    scene_case(1, 40, b, 4, true, "direction count 1000001 outside 1..1000000");
    put32(b, 5); /* in range but not what the frames hold */
    scene_case(1, 32, b, 4, true, "positions frame of 48 bytes, expected 60");
    put16(b, 17);
    scene_case(1, 44, b, 2, true, "degree 17 above 16");
    put16(b, 1);
    scene_case(1, 46, b, 2, true, "reserved bytes");
    put32(b, 0);
    scene_case(1, 48, b, 4, true, "eps 0");
    put32(b, 0x7fc00000); /* NaN */
    scene_case(1, 48, b, 4, true, "eps");
    put32(b, 0xbf800000); /* -1 */
    scene_case(1, 48, b, 4, true, "eps -1");
    scene_case(1, 52, "Embree", 6, true, "backend name");
    scene_case(1, 60, "x", 1, true, "backend name"); /* a byte after the NUL */
    memset(b, 'a', 8);
    frames_t f;
    encode_valid(1, &f);
    memset(f.d[1] + 52, 'a', 32); /* no NUL */
    rehash(&f);
    expect_refused(&f, "backend name");
    frames_free(&f);
    scene_case(1, 52, "", 1, true, "backend name"); /* empty */
    put32(b, 1);
    scene_case(1, 84, b, 4, true, "reserved");
    put32(b, 4);
    scene_case(4, 20, b, 4, true, "triangle 1 has vertex index 4 >= 4 vertices");
    put32(b, 0xffffffffu);
    scene_case(4, 44, b, 4, true, "triangle 3 has vertex index 4294967295");
    put32(b, 0x7f800000); /* inf */
    scene_case(2, 16, b, 4, true, "vertex 1 is not finite");
    put32(b, 0x3f800000); /* a normal component 1: length 1.63 */
    scene_case(3, 12, b, 4, true, "normal 1 is not unit length");
    double half = 0.5;
    memcpy(b, &half, 8);
    scene_case(5, 24, b, 8, true, "direction 1 is not unit length");
    double neg = -1;
    memcpy(b, &neg, 8);
    scene_case(6, 40, b, 8, true, "weight 5 is not finite and > 0");
}


/* ENVMAP: valid message 11 (4x2 lat-long) with bytes changed at (frame, offset), the hash
 * recomputed when re. */
static void envmap_case(size_t frame, size_t offset, const void *bytes, size_t n, bool re,
                        const char *part)
{
    frames_t f;
    encode_valid(11, &f);
    memcpy(f.d[frame] + offset, bytes, n);
    if (re) rehash(&f);
    expect_refused(&f, part);
    frames_free(&f);
}

/* The encoder refuses e with PRT_ERR_ARG and a message containing part; so does the hash. */
static void envmap_encode_refused(const prt_msg_envmap_t *e, const char *part)
{
    prt_buf_t buf = {0};
    prt_err_t err = {0};
    uint8_t h[32];
    assert_int_equal(prt_proto_encode_envmap(&buf, e, &err), PRT_ERR_ARG);
    if (!strstr(err.msg, part)) fail_msg("encoder message '%s' lacks '%s'", err.msg, part);
    assert_int_equal(buf.frame_count, 0);
    assert_int_equal(prt_proto_envmap_hash(e, h, &err), PRT_ERR_ARG);
    if (!strstr(err.msg, part)) fail_msg("hash message '%s' lacks '%s'", err.msg, part);
    prt_buf_free(&buf);
}

static void test_envmap_refusals(void **state)
{
    (void)state;
    uint8_t b[8];
    /* Sizes: checked before anything is computed from them. */
    put32(b, 0);
    envmap_case(1, 32, b, 4, false, "image 0x2 outside 1..32768 x 1..32768");
    envmap_case(1, 36, b, 4, false, "image 4x0");
    put32(b, 32769);
    envmap_case(1, 32, b, 4, false, "image 32769x2");
    put32(b, 0xffffffffu);
    envmap_case(1, 36, b, 4, false, "image 4x4294967295");
    frames_t f;
    encode_valid(11, &f);
    put32(f.d[1] + 32, 32768);
    put32(f.d[1] + 36, 4097); /* each side in range, 2^27 + 32768 pixels */
    expect_refused(&f, "beyond 134217728 pixels");
    put32(f.d[1] + 36, 4096); /* 2^27 pixels: in range, but not what the frame holds */
    expect_refused(&f, "ENVMAP pixels frame of 96 bytes, expected 1610612736");
    frames_free(&f);
    put32(b, 5); /* in range but not what the frame holds */
    envmap_case(1, 32, b, 4, false, "ENVMAP pixels frame of 96 bytes, expected 120");
    /* Mapping, reserved bytes and angles. */
    put16(b, 2);
    envmap_case(1, 40, b, 2, false, "unknown mapping 2");
    put16(b, 1);
    envmap_case(1, 40, b, 2, false, "probe image 4x2 is not square");
    put16(b, 1);
    envmap_case(1, 42, b, 2, false, "reserved");
    envmap_case(1, 47, b, 1, false, "reserved");
    putf64(b, NAN);
    envmap_case(1, 56, b, 8, false, "rotation angle 1 is not finite");
    putf64(b, -INFINITY);
    envmap_case(1, 64, b, 8, false, "rotation angle 2 is not finite");
    /* The hash: any change without a new one is caught. */
    put32(b, 0x3f800000); /* 1.0 */
    envmap_case(2, 16, b, 4, false, "ENVMAP hash does not match its content");
    envmap_case(1, 0, b, 1, false, "ENVMAP hash does not match its content");
    /* Pixels, behind a valid hash. */
    put32(b, 0x7fc00000); /* NaN at pixel 1, channel G */
    envmap_case(2, 16, b, 4, true, "pixel (1, 0) channel G is NaN");
    put32(b, 0xbf800000); /* -1 at pixel 6 (2, 1), channel B */
    envmap_case(2, 4 * 20, b, 4, true, "pixel (2, 1) channel B is negative");
    put32(b, 0x80000001); /* the smallest negative */
    envmap_case(2, 0, b, 4, true, "pixel (0, 0) channel R is negative");
    put32(b, 0x7f800000); /* +inf */
    envmap_case(2, 92, b, 4, true, "pixel (3, 1) channel B is infinite");
    /* Truncated pixels (with the header's payload length true to them): refused by size. */
    encode_valid(11, &f);
    resize_frame_to(&f, 2, 92);
    put64(f.d[0] + 16, 72 + 92);
    expect_refused(&f, "ENVMAP pixels frame of 92 bytes, expected 96");
    resize_frame_to(&f, 2, 0);
    put64(f.d[0] + 16, 72);
    expect_refused(&f, "ENVMAP pixels frame of 0 bytes, expected 96");
    frames_free(&f);
    /* Frame counts. */
    encode_valid(11, &f);
    put16(f.d[0] + 24, 1);
    put64(f.d[0] + 16, 72);
    free(f.d[2]);
    f.n = 2;
    expect_refused(&f, "ENVMAP with 1 payload frames, expected 2");
    frames_free(&f);

    /* The encoder refuses what the decoder would. */
    prt_msg_envmap_t e = make_envmap();
    float px[24];
    memcpy(px, env_latlong, sizeof px);
    e.pixels = px;
    px[4] = NAN;
    envmap_encode_refused(&e, "pixel (1, 0) channel G is NaN");
    px[4] = -1e-30f;
    envmap_encode_refused(&e, "pixel (1, 0) channel G is negative");
    px[4] = INFINITY;
    envmap_encode_refused(&e, "is infinite");
    px[4] = 1;
    e.mapping = 2;
    envmap_encode_refused(&e, "unknown mapping 2");
    e.mapping = 1;
    envmap_encode_refused(&e, "probe image 4x2 is not square");
    e.mapping = 0;
    e.ypr_deg[0] = NAN;
    envmap_encode_refused(&e, "rotation angle 0");
    e.ypr_deg[0] = 0;
    e.width = 0;
    envmap_encode_refused(&e, "image 0x2");
    e.width = 32768;
    e.height = 4097;
    envmap_encode_refused(&e, "beyond 134217728 pixels");
    e.width = 4;
    e.height = 2;
    e.pixels = NULL;
    envmap_encode_refused(&e, "without its pixels");
    /* ... and accepts what it would: a 1x1 probe, and 1 x 32768, every pixel 0. */
    float *zeros = calloc(3 * 32768, sizeof *zeros);
    assert_non_null(zeros);
    prt_msg_envmap_t edges[2] = {{.width = 1, .height = 1, .mapping = 1, .pixels = zeros},
                                 {.width = 1, .height = 32768, .pixels = zeros}};
    for (int k = 0; k < 2; k++) {
        prt_buf_t buf = {0};
        prt_err_t err = {0};
        assert_int_equal(prt_proto_encode_envmap(&buf, &edges[k], &err), PRT_OK);
        frames_from_buf(&buf, &f);
        prt_msg_t m;
        if (decode(&f, &m, &err) != PRT_OK) fail_msg("edge %d refused: %s", k, err.msg);
        assert_true(independently_valid(&m));
        uint8_t h[32];
        assert_int_equal(prt_proto_envmap_hash(&edges[k], h, &err), PRT_OK);
        assert_memory_equal(h, m.u.envmap.env_hash, 32);
        prt_msg_clear(&m);
        frames_free(&f);
        prt_buf_free(&buf);
    }
    free(zeros);
}

/* A reference job j as a payload, refused with part, and refused by the encoder too. */
static void reference_case(const prt_msg_job_t *j, const char *part)
{
    prt_buf_t buf = {0};
    prt_err_t err = {0};
    assert_int_equal(prt_proto_encode_job(&buf, j, &err), PRT_ERR_ARG);
    if (!strstr(err.msg, part)) fail_msg("encoder message '%s' lacks '%s'", err.msg, part);
    assert_int_equal(buf.frame_count, 0);
    /* The same fields written by hand. */
    uint8_t p[200];
    const uint32_t t[4] = {j->tile.x0, j->tile.y0, j->tile.w, j->tile.h};
    static const prt_camera_t zero_camera;
    bool tile = j->kind != PRT_JOB_OCCLUSION && j->kind != PRT_JOB_COEFFS;
    job_payload(p, j->kind, j->vertex_begin, j->vertex_end, tile ? t : NULL,
                memcmp(&j->camera, &zero_camera, sizeof zero_camera) ? &j->camera : NULL);
    memcpy(p + 144, j->env_hash, 32);
    put32(p + 176, j->spp);
    put32(p + 180, j->sampler);
    putf64(p + 184, j->shininess);
    put64(p + 192, j->seed);
    payload_refused(p, part);
    prt_buf_free(&buf);
}

static void test_reference_job_refusals(void **state)
{
    (void)state;
    prt_msg_job_t j;
    /* The edges of the ranges are accepted. */
    const uint32_t spps[2] = {1, 1048576};
    const double shines[3] = {0, 1e6, -0.0};
    for (int a = 0; a < 2; a++) {
        for (int k = 0; k < 3; k++) {
            j = make_reference_job();
            j.spp = spps[a];
            j.shininess = shines[k];
            j.seed = a ? UINT64_MAX : 0;
            j.sampler = (uint32_t)a;
            memset(j.env_hash, a ? 0xff : 0, sizeof j.env_hash);
            prt_buf_t buf = {0};
            prt_err_t err = {0};
            if (prt_proto_encode_job(&buf, &j, &err) != PRT_OK) fail_msg("refused: %s", err.msg);
            frames_t f;
            frames_from_buf(&buf, &f);
            prt_msg_t m;
            if (decode(&f, &m, &err) != PRT_OK) fail_msg("refused: %s", err.msg);
            assert_true(independently_valid(&m));
            assert_int_equal(m.u.job.spp, spps[a]);
            assert_int_equal(m.u.job.sampler, a);
            assert_memory_equal(&m.u.job.shininess, &shines[k], sizeof(double));
            prt_msg_clear(&m);
            frames_free(&f);
            prt_buf_free(&buf);
        }
    }

    /* spp and shininess. */
    j = make_reference_job();
    j.spp = 0;
    reference_case(&j, "spp 0 outside 1..1048576");
    j.spp = 1048577;
    reference_case(&j, "spp 1048577 outside 1..1048576");
    j.spp = UINT32_MAX;
    reference_case(&j, "spp 4294967295");
    j = make_reference_job();
    j.shininess = NAN;
    reference_case(&j, "shininess nan is not finite in 0..1e+06");
    j.shininess = INFINITY;
    reference_case(&j, "shininess inf");
    j.shininess = -1e-300;
    reference_case(&j, "shininess -1e-300");
    j.shininess = 1000000.0000001;
    reference_case(&j, "shininess 1e+06");
    j = make_reference_job();
    j.sampler = 2;
    reference_case(&j, "of unknown sampler 2");
    j.sampler = UINT32_MAX;
    reference_case(&j, "of unknown sampler 4294967295");
    /* The tile and camera, by the rules of a trace tile. */
    j = make_reference_job();
    j.tile.x0 = 630;
    reference_case(&j, "tile 16x8 at (630, 4) is outside the 640x480 image");
    j = make_reference_job();
    j.camera.fov_y_deg = 180;
    reference_case(&j, "field of view 180 degrees");
    /* A vertex range on a tile cannot be written (bytes 40..55 are the tile): the encoder's. */
    j = make_reference_job();
    j.vertex_end = 1;
    {
        prt_buf_t buf = {0};
        prt_err_t err = {0};
        assert_int_equal(prt_proto_encode_job(&buf, &j, &err), PRT_ERR_ARG);
        assert_non_null(strstr(err.msg, "of kind reference with a vertex range"));
        prt_buf_free(&buf);
    }

    /* The reference fields on the other kinds: every byte 0. */
    const prt_msg_job_t others[3] = {
        {.job_id = 17, .kind = PRT_JOB_OCCLUSION, .vertex_begin = 0, .vertex_end = 8},
        {.job_id = 17, .kind = PRT_JOB_TRACE_TILE, .tile = {0, 0, 4, 4}, .camera = make_camera()},
        {.job_id = 17, .kind = PRT_JOB_TRACE_TILE, .tile = {1, 2, 3, 1}, .camera = make_camera()}};
    for (int k = 0; k < 3; k++) {
        j = others[k];
        j.spp = 1;
        reference_case(&j, "with reference fields");
        j = others[k];
        j.env_hash[31] = 1;
        reference_case(&j, "with reference fields");
        j = others[k];
        j.shininess = -0.0; /* equal to 0, but not zero bytes */
        reference_case(&j, "with reference fields");
        j = others[k];
        j.seed = 1ull << 63;
        reference_case(&j, "with reference fields");
        j = others[k];
        j.sampler = 1;
        reference_case(&j, "with reference fields");
    }
    /* Every byte of the reference fields of an occlusion job, one at a time. */
    uint8_t p[200];
    for (size_t k = 144; k < 200; k++) {
        job_payload(p, PRT_JOB_OCCLUSION, 0, 8, NULL, NULL);
        p[k] = 0x40;
        payload_refused(p, "with reference fields");
    }
    /* A reference job's sampler is a u32 at 180: any byte of a value past 1 is refused. */
    frames_t f;
    for (int k = 180; k < 184; k++) {
        encode_valid(13, &f);
        f.d[1][k] = 2;
        expect_refused(&f, "of unknown sampler");
        frames_free(&f);
    }

    /* A reference RESULT: 1 part, a nonzero multiple of 24 bytes, any ray count. */
    prt_buf_t buf = {0};
    prt_err_t err = {0};
    encode_valid(14, &f);
    put64(f.d[1] + 40, UINT64_MAX); /* rays: any */
    prt_msg_t m;
    assert_int_equal(decode(&f, &m, &err), PRT_OK);
    assert_true(m.u.result.rays == UINT64_MAX);
    prt_msg_clear(&m);
    put64(f.d[1] + 40, 0);
    assert_int_equal(decode(&f, &m, &err), PRT_OK);
    prt_msg_clear(&m);
    frames_free(&f);
    encode_valid(14, &f);
    resize_frame_to(&f, 2, 47);
    put64(f.d[1] + 48, 47);
    put64(f.d[0] + 16, 56 + 47);
    expect_refused(&f, "reference RESULT of 1 parts and 47 bytes, expected 1 part of 24 bytes");
    resize_frame_to(&f, 2, 0);
    put64(f.d[1] + 48, 0);
    put64(f.d[0] + 16, 56);
    expect_refused(&f, "reference RESULT of 1 parts and 0 bytes");
    frames_free(&f);
    encode_valid(4, &f); /* two parts, as an occlusion result */
    put16(f.d[1], PRT_JOB_REFERENCE_TILE);
    expect_refused(&f, "reference RESULT of 2 parts");
    frames_free(&f);
    prt_msg_result_t r = {.job_id = 4, .kind = PRT_JOB_REFERENCE_TILE, .rays = 1, .part_count = 1,
                          .parts = {(const uint8_t *)reference_px}, .part_len = {25}};
    assert_int_equal(prt_proto_encode_result(&buf, &r, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "reference RESULT of 1 parts and 25 bytes"));
    r.part_len[0] = 0;
    assert_int_equal(prt_proto_encode_result(&buf, &r, &err), PRT_ERR_ARG);
    r.part_count = 2;
    r.parts[1] = r.parts[0];
    r.part_len[0] = r.part_len[1] = 24;
    assert_int_equal(prt_proto_encode_result(&buf, &r, &err), PRT_ERR_ARG);
    r.part_count = 1;
    assert_int_equal(prt_proto_encode_result(&buf, &r, &err), PRT_OK);
    r.kind = 7;
    assert_int_equal(prt_proto_encode_result(&buf, &r, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "unknown job kind 7"));
    prt_buf_free(&buf);
    job_case(7, 0, 1, NULL, 0, "unknown kind 7");
}

/* ---------------------------------------------------------------------------------------- */
/* The seeded loop. */

static uint64_t rng_state = 0x9e3779b97f4a7c15ull;

static uint64_t rnd(void) /* splitmix64 */
{
    uint64_t z = (rng_state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

static size_t rnd_below(size_t n) { return n ? (size_t)(rnd() % n) : 0; }

/* Replaces frame k by a copy of n bytes of it (zero-filled past its old end). */
static void resize_frame(frames_t *f, size_t k, size_t n)
{
    uint8_t *d = calloc(n ? n : 1, 1);
    assert_non_null(d);
    memcpy(d, f->d[k], n < f->len[k] ? n : f->len[k]);
    free(f->d[k]);
    f->d[k] = d;
    f->len[k] = n;
}

static void mutate(frames_t *f)
{
    int steps = 1 + (int)rnd_below(4);
    for (int s = 0; s < steps; s++) {
        size_t k = rnd_below(f->n);
        switch (rnd_below(9)) {
        case 0: /* flip a bit */
        case 1:
            if (f->len[k]) f->d[k][rnd_below(f->len[k])] ^= (uint8_t)(1u << rnd_below(8));
            break;
        case 2: /* a random byte */
            if (f->len[k]) f->d[k][rnd_below(f->len[k])] = (uint8_t)rnd();
            break;
        case 3: /* a random 16-, 32- or 64-bit field at an aligned place */
            if (f->len[k] >= 8) {
                size_t at = rnd_below(f->len[k] / 2) * 2;
                size_t w = (size_t)2 << rnd_below(3);
                uint64_t v = rnd_below(2) ? rnd() : rnd_below(3) == 0 ? 0 : rnd_below(70000);
                for (size_t i = 0; i < w && at + i < f->len[k]; i++) f->d[k][at + i] = (uint8_t)(v >> (8 * i));
            }
            break;
        case 4: /* cut */
            resize_frame(f, k, rnd_below(f->len[k] + 1));
            break;
        case 5: /* grow */
            resize_frame(f, k, f->len[k] + 1 + rnd_below(16));
            break;
        case 6: /* drop a frame */
            if (f->n > 0) {
                free(f->d[k]);
                memmove(f->d + k, f->d + k + 1, (f->n - k - 1) * sizeof f->d[0]);
                memmove(f->len + k, f->len + k + 1, (f->n - k - 1) * sizeof f->len[0]);
                f->n--;
            }
            break;
        case 7: /* duplicate a frame */
            if (f->n > 0 && f->n < PRT_PROTO_MAX_FRAMES + 1) {
                f->d[f->n] = dup_bytes(f->d[k], f->len[k]);
                f->len[f->n] = f->len[k];
                f->n++;
            }
            break;
        case 8: /* swap two frames */
            if (f->n > 1) {
                size_t k2 = rnd_below(f->n);
                uint8_t *d = f->d[k];
                size_t l = f->len[k];
                f->d[k] = f->d[k2];
                f->len[k] = f->len[k2];
                f->d[k2] = d;
                f->len[k2] = l;
            }
            break;
        }
        if (f->n == 0) return;
    }
    if (rnd_below(3) == 0) rehash(f); /* let SCENE and ENVMAP mutations reach the checks after
                                         the hash */
}

/* Random frames: often with a valid magic and version so that the decoder goes deeper. */
static void random_frames(frames_t *f)
{
    memset(f, 0, sizeof *f);
    f->n = rnd_below(9);
    for (size_t k = 0; k < f->n; k++) {
        size_t n = k == 0 && rnd_below(2) ? 32 : rnd_below(120);
        f->d[k] = malloc(n ? n : 1);
        assert_non_null(f->d[k]);
        f->len[k] = n;
        for (size_t i = 0; i < n; i++) f->d[k][i] = (uint8_t)rnd();
    }
    if (f->n > 0 && f->len[0] >= 8 && rnd_below(4) != 0) {
        memcpy(f->d[0], "PRTF\x06\x00", 6);
        put16(f->d[0] + 6, (uint16_t)(1 + rnd_below(8)));
        if (f->len[0] == 32 && rnd_below(2)) {
            memset(f->d[0] + 24, 0, 8);
            put16(f->d[0] + 24, (uint16_t)(f->n - 1));
            uint64_t sum = 0;
            for (size_t k = 1; k < f->n; k++) sum += f->len[k];
            put64(f->d[0] + 16, sum);
            if (rnd_below(2)) put64(f->d[0] + 8, 0);
        }
    }
}

/* COEFFS jobs carry their bits in a second frame; no other kind carries any; RESULTs of the
 * vertex kinds have their part counts. */
static void test_coeffs_job_refusals(void **state)
{
    (void)state;
    prt_buf_t buf = {0};
    prt_err_t err = {0};
    prt_msg_job_t j = {.job_id = 21, .kind = PRT_JOB_COEFFS, .vertex_begin = 97,
                       .vertex_end = 100, .bits = (const uint8_t *)coeffs_bits,
                       .bits_len = sizeof coeffs_bits};
    /* Encoder: no bits, bits not whole words a vertex, bits on an occlusion job. */
    prt_msg_job_t k = j;
    k.bits = NULL;
    k.bits_len = 0;
    assert_int_equal(prt_proto_encode_job(&buf, &k, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "of kind coeffs with 0 bytes of bits for 3 vertices"));
    k = j;
    k.bits_len = 40;
    assert_int_equal(prt_proto_encode_job(&buf, &k, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "40 bytes of bits for 3 vertices"));
    k = j;
    k.kind = PRT_JOB_OCCLUSION;
    assert_int_equal(prt_proto_encode_job(&buf, &k, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "of kind occlusion with occlusion bits"));
    assert_int_equal(buf.frame_count, 0);

    /* Decoder: a COEFFS job without its bits frame, an occlusion job with one, bits of the
     * wrong length. */
    frames_t f;
    prt_msg_t m;
    encode_valid(15, &f);
    frames_t g = f;
    g.n = 2; /* the header still announces 2 payload frames */
    assert_int_equal(decode(&g, &m, &err), PRT_ERR_PROTOCOL);
    put16(f.d[0] + 24, 1);
    put64(f.d[0] + 16, 200);
    assert_int_equal(decode(&g, &m, &err), PRT_ERR_PROTOCOL);
    assert_non_null(strstr(err.msg, "JOB with 1 payload frames, expected 2"));
    put16(f.d[0] + 24, 2);
    put64(f.d[0] + 16, 200 + sizeof coeffs_bits);
    put16(f.d[1], PRT_JOB_OCCLUSION);
    assert_int_equal(decode(&f, &m, &err), PRT_ERR_PROTOCOL);
    assert_non_null(strstr(err.msg, "JOB with 2 payload frames, expected 1"));
    put16(f.d[1], PRT_JOB_COEFFS);
    f.len[2] = 40;
    put64(f.d[0] + 16, 240);
    assert_int_equal(decode(&f, &m, &err), PRT_ERR_PROTOCOL);
    assert_non_null(strstr(err.msg, "40 bytes of bits for 3 vertices"));
    f.len[2] = sizeof coeffs_bits;
    frames_free(&f);

    /* Results: an occlusion RESULT has 2 parts, a coeffs RESULT 1. */
    prt_msg_result_t r = {.job_id = 21, .kind = PRT_JOB_COEFFS, .part_count = 2,
                          .parts = {(const uint8_t *)coeffs_px, (const uint8_t *)coeffs_px},
                          .part_len = {8, 8}};
    assert_int_equal(prt_proto_encode_result(&buf, &r, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "coeffs RESULT of 2 parts, expected 1"));
    r.kind = PRT_JOB_OCCLUSION;
    r.part_count = 1;
    assert_int_equal(prt_proto_encode_result(&buf, &r, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "occlusion RESULT of 1 parts, expected 2"));
    prt_buf_free(&buf);
}

static void test_list_job_refusals(void **state)
{
    (void)state;
    prt_buf_t buf = {0};
    prt_err_t err = {0};
    prt_msg_job_t j = {.job_id = 22, .kind = PRT_JOB_OCCLUSION_LIST, .vertex_begin = 64,
                       .vertex_end = 67, .vertices = list_vertices,
                       .vertices_len = sizeof list_vertices};
    /* Encoder: no list, a list of another length, a vertex past 2^28, a list on another
     * kind, bits on a list job. */
    prt_msg_job_t k = j;
    k.vertices = NULL;
    k.vertices_len = 0;
    assert_int_equal(prt_proto_encode_job(&buf, &k, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "of kind occlusion-list with 0 bytes of vertices for 3"));
    k = j;
    k.vertices_len = 8;
    assert_int_equal(prt_proto_encode_job(&buf, &k, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "8 bytes of vertices for 3"));
    uint8_t far[12];
    memcpy(far, list_vertices, sizeof far);
    put32(far + 8, 1u << 28);
    k = j;
    k.vertices = far;
    assert_int_equal(prt_proto_encode_job(&buf, &k, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "lists vertex 268435456, beyond 268435456"));
    k = j;
    k.kind = PRT_JOB_OCCLUSION;
    assert_int_equal(prt_proto_encode_job(&buf, &k, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "of kind occlusion with a vertex list"));
    k = j;
    k.bits = (const uint8_t *)coeffs_bits;
    k.bits_len = 24;
    assert_int_equal(prt_proto_encode_job(&buf, &k, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "of kind occlusion-list with occlusion bits"));
    assert_int_equal(buf.frame_count, 0);

    /* Decoder: the list frame missing, of the wrong length, naming a vertex past 2^28. */
    frames_t f;
    prt_msg_t m;
    encode_valid(17, &f);
    frames_t g = f;
    g.n = 2;
    put16(g.d[0] + 24, 1);
    put64(g.d[0] + 16, 200);
    assert_int_equal(decode(&g, &m, &err), PRT_ERR_PROTOCOL);
    assert_non_null(strstr(err.msg, "JOB with 1 payload frames, expected 2"));
    put16(f.d[0] + 24, 2);
    put64(f.d[0] + 16, 200 + 8);
    f.len[2] = 8;
    assert_int_equal(decode(&f, &m, &err), PRT_ERR_PROTOCOL);
    assert_non_null(strstr(err.msg, "8 bytes of vertices for 3"));
    put64(f.d[0] + 16, 200 + 12);
    f.len[2] = 12;
    put32(f.d[2] + 4, 1u << 28);
    assert_int_equal(decode(&f, &m, &err), PRT_ERR_PROTOCOL);
    assert_non_null(strstr(err.msg, "lists vertex 268435456"));
    frames_free(&f);

    /* Results: an occlusion-list RESULT has 2 parts. */
    prt_msg_result_t r = {.job_id = 22, .kind = PRT_JOB_OCCLUSION_LIST, .part_count = 1,
                          .parts = {(const uint8_t *)list_bits}, .part_len = {24}};
    assert_int_equal(prt_proto_encode_result(&buf, &r, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "occlusion-list RESULT of 1 parts, expected 2"));
    prt_buf_free(&buf);
}

static void test_fuzz(void **state)
{
    (void)state;
    frames_t valid[N_VALID];
    for (int i = 0; i < N_VALID; i++) encode_valid(i, &valid[i]);
    size_t accepted = 0, accepted_mutants = 0;
    for (int it = 0; it < 100000; it++) {
        frames_t f;
        bool from_valid = it % 4 != 0;
        if (from_valid) {
            frames_copy(&valid[rnd_below(N_VALID)], &f);
            mutate(&f);
        } else {
            random_frames(&f);
        }
        prt_msg_t m;
        prt_err_t err = {0};
        prt_rc_t rc = decode(&f, &m, &err);
        if (rc == PRT_OK) {
            accepted++;
            accepted_mutants += from_valid;
            if (!independently_valid(&m)) fail_msg("iteration %d: accepted an invalid %s", it,
                                                   prt_proto_type_name(m.type));
            frames_t g;
            encode_msg(&m, &g);
            if (!frames_equal(&f, &g))
                fail_msg("iteration %d: accepted %s is not its own encoding", it,
                         prt_proto_type_name(m.type));
            frames_free(&g);
            prt_msg_clear(&m);
        } else {
            assert_int_equal(rc, PRT_ERR_PROTOCOL);
            assert_true(err.msg[0] != '\0');
            assert_int_equal(m.type, 0);
        }
        frames_free(&f);
    }
    /* Some mutants are valid messages (another thread count, a flipped hash byte of a JOB):
     * those were checked above. The loop is deterministic, so these counts are fixed. */
    print_message("fuzz: %zu of 100000 accepted (%zu mutants of valid messages)\n", accepted,
                  accepted_mutants);
    assert_true(accepted_mutants > 0);
    for (int i = 0; i < N_VALID; i++) frames_free(&valid[i]);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_round_trip),
        cmocka_unit_test(test_truncation),
        cmocka_unit_test(test_header_refusals),
        cmocka_unit_test(test_field_refusals),
        cmocka_unit_test(test_scene_refusals),
        cmocka_unit_test(test_trace_job_refusals),
        cmocka_unit_test(test_envmap_refusals),
        cmocka_unit_test(test_reference_job_refusals),
        cmocka_unit_test(test_coeffs_job_refusals),
        cmocka_unit_test(test_list_job_refusals),
        cmocka_unit_test(test_fuzz),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
