/* proto.c: encoders and validating decoders of the wire format (docs/protocol.md). */
#include "proto.h"

#include "sha256.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static const uint8_t MAGIC[4] = {'P', 'R', 'T', 'F'};

/* Payload sizes (bytes) of the fixed parts of each message. */
enum {
    READY_FIXED = 14,        /* threads, credit, pid, hostname length */
    ERROR_FIXED = 6,         /* code, message length */
    JOB_SIZE = 200,          /* kind, reserved, scene hash, range, camera, reference fields */
    JOB_CAMERA = 56,         /* offset of the camera in a JOB payload */
    JOB_REFERENCE = 144,     /* offset of the reference fields (env hash, spp, sampler,
                                shininess, seed) in a JOB payload */
    RESULT_FIXED = 48,       /* kind, part count, reserved, scene hash, rays */
    SCENE_META_SIZE = 88,    /* hash, counts, order, reserved, eps, accel name, reserved */
    SCENE_FRAMES = 6,        /* settings, positions, normals, triangles, dirs, weights */
    ENVMAP_META_SIZE = 72,   /* hash, width, height, mapping, reserved, rotation */
    ENVMAP_FRAMES = 2        /* settings, pixels */
};

/* ------------------------------------------------------------------------------------ */
/* Little-endian bytes. */

static uint16_t get16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }

static uint32_t get32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static uint64_t get64(const uint8_t *p) { return get32(p) | ((uint64_t)get32(p + 4) << 32); }

static float getf32(const uint8_t *p)
{
    uint32_t b = get32(p);
    float f;
    memcpy(&f, &b, sizeof f);
    return f;
}

static double getf64(const uint8_t *p)
{
    uint64_t b = get64(p);
    double d;
    memcpy(&d, &b, sizeof d);
    return d;
}

static void set16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}

static void set32(uint8_t *p, uint32_t v)
{
    for (int i = 0; i < 4; i++) p[i] = (uint8_t)(v >> (8 * i));
}

static void set64(uint8_t *p, uint64_t v)
{
    for (int i = 0; i < 8; i++) p[i] = (uint8_t)(v >> (8 * i));
}

/* ------------------------------------------------------------------------------------ */
/* The buffer. The encoders reserve the whole message first, so the writes cannot fail. */

void prt_buf_free(prt_buf_t *buf)
{
    if (!buf) return;
    free(buf->data);
    memset(buf, 0, sizeof *buf);
}

size_t prt_buf_frames(const prt_buf_t *buf, prt_frame_t frames[PRT_PROTO_MAX_FRAMES])
{
    size_t start = 0;
    for (size_t i = 0; i < buf->frame_count; i++) {
        frames[i].data = buf->data + start;
        frames[i].len = buf->frame_end[i] - start;
        start = buf->frame_end[i];
    }
    return buf->frame_count;
}

/* Empties buf and makes room for total bytes. */
static prt_rc_t buf_start(prt_buf_t *buf, size_t total, prt_err_t *err)
{
    buf->len = 0;
    buf->frame_count = 0;
    if (total > buf->cap) {
        uint8_t *p = realloc(buf->data, total);
        if (!p) return prt_err_set(err, PRT_ERR_NOMEM, "protocol: out of memory for %zu bytes", total);
        buf->data = p;
        buf->cap = total;
    }
    return PRT_OK;
}

/* The place of the next n bytes of the current frame. */
static uint8_t *buf_take(prt_buf_t *buf, size_t n)
{
    uint8_t *p = buf->data + buf->len;
    buf->len += n;
    return p;
}

static void buf_end_frame(prt_buf_t *buf)
{
    buf->frame_end[buf->frame_count++] = buf->len;
}

/* A frame of n floats (n doubles), each little-endian by its bits. */
static void put_f32_frame(prt_buf_t *buf, const float *v, size_t n)
{
    uint8_t *p = buf_take(buf, 4 * n);
    for (size_t i = 0; i < n; i++) {
        uint32_t bits;
        memcpy(&bits, &v[i], sizeof bits);
        set32(p + 4 * i, bits);
    }
    buf_end_frame(buf);
}

static void put_f64_frame(prt_buf_t *buf, const double *v, size_t n)
{
    uint8_t *p = buf_take(buf, 8 * n);
    for (size_t i = 0; i < n; i++) {
        uint64_t bits;
        memcpy(&bits, &v[i], sizeof bits);
        set64(p + 8 * i, bits);
    }
    buf_end_frame(buf);
}

/* The content hash at meta_at: of everything after itself, its settings frame to the end. */
static void seal_hash(prt_buf_t *buf, size_t meta_at)
{
    uint8_t *meta = buf->data + meta_at;
    prt_sha256(meta + PRT_PROTO_HASH_SIZE, buf->len - meta_at - PRT_PROTO_HASH_SIZE, meta);
}

static void put_header(prt_buf_t *buf, prt_msg_type_t type, uint64_t job_id, uint64_t payload,
                       uint16_t frames)
{
    uint8_t *p = buf_take(buf, PRT_PROTO_HEADER_SIZE);
    memcpy(p, MAGIC, 4);
    set16(p + 4, PRT_PROTO_VERSION);
    set16(p + 6, (uint16_t)type);
    set64(p + 8, job_id);
    set64(p + 16, payload);
    set16(p + 24, frames);
    set16(p + 26, 0);
    set32(p + 28, 0);
    buf_end_frame(buf);
}

/* ------------------------------------------------------------------------------------ */
/* Names and field checks shared by encoders (code PRT_ERR_ARG) and decoders
 * (PRT_ERR_PROTOCOL). */

const char *prt_proto_type_name(unsigned type)
{
    switch (type) {
    case PRT_MSG_READY: return "READY";
    case PRT_MSG_SCENE: return "SCENE";
    case PRT_MSG_JOB: return "JOB";
    case PRT_MSG_RESULT: return "RESULT";
    case PRT_MSG_HEARTBEAT: return "HEARTBEAT";
    case PRT_MSG_ERROR: return "ERROR";
    case PRT_MSG_STOP: return "STOP";
    case PRT_MSG_ENVMAP: return "ENVMAP";
    default: return "unknown";
    }
}

const char *prt_proto_job_kind_name(unsigned kind)
{
    switch (kind) {
    case PRT_JOB_OCCLUSION: return "occlusion";
    case PRT_JOB_COEFFS: return "coeffs";
    case PRT_JOB_OCCLUSION_LIST: return "occlusion-list";
    case PRT_JOB_TRACE_TILE: return "trace";
    case PRT_JOB_REFERENCE_TILE: return "reference";
    default: return "unknown";
    }
}

static bool printable(const char *s, size_t n)
{
    for (size_t i = 0; i < n; i++)
        if (s[i] < 0x20 || s[i] > 0x7e) return false;
    return true;
}

static bool accel_name_ok(const char *s, size_t n)
{
    if (n < 1 || n > PRT_PROTO_ACCEL_MAX) return false;
    for (size_t i = 0; i < n; i++) {
        char c = s[i];
        if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '-'))
            return false;
    }
    return true;
}

static prt_rc_t check_ready(const prt_msg_ready_t *r, prt_rc_t code, prt_err_t *err)
{
    if (r->threads < 1 || r->threads > PRT_PROTO_MAX_THREADS)
        return prt_err_set(err, code, "protocol: READY threads %u outside 1..%d", r->threads,
                           PRT_PROTO_MAX_THREADS);
    if (r->credit < 1 || r->credit > PRT_PROTO_MAX_CREDIT)
        return prt_err_set(err, code, "protocol: READY credit %u outside 1..%d", r->credit,
                           PRT_PROTO_MAX_CREDIT);
    size_t n = strnlen(r->hostname, sizeof r->hostname);
    if (n < 1 || n > PRT_PROTO_HOSTNAME_MAX || !printable(r->hostname, n))
        return prt_err_set(err, code, "protocol: READY host name must be 1..%d printable bytes",
                           PRT_PROTO_HOSTNAME_MAX);
    return PRT_OK;
}

/* The doubles of a camera, in wire order. */
static void camera_doubles(const prt_camera_t *c, double d[10])
{
    for (int i = 0; i < 3; i++) {
        d[i] = c->eye[i];
        d[3 + i] = c->look_at[i];
        d[6 + i] = c->up[i];
    }
    d[9] = c->fov_y_deg;
}

/* Whether every bit of the camera is 0 (a -0.0 is not). */
static bool camera_zero(const prt_camera_t *c)
{
    double d[10];
    camera_doubles(c, d);
    for (int i = 0; i < 10; i++) {
        uint64_t b;
        memcpy(&b, &d[i], sizeof b);
        if (b != 0) return false;
    }
    return c->width == 0 && c->height == 0;
}

static prt_rc_t check_camera(const prt_msg_job_t *j, prt_rc_t code, prt_err_t *err)
{
    const prt_camera_t *c = &j->camera;
    unsigned long long id = (unsigned long long)j->job_id;
    if (c->width < 1 || c->width > PRT_PROTO_MAX_IMAGE || c->height < 1 ||
        c->height > PRT_PROTO_MAX_IMAGE)
        return prt_err_set(err, code, "protocol: JOB %llu image %ux%u outside 1..%d x 1..%d", id,
                           c->width, c->height, PRT_PROTO_MAX_IMAGE, PRT_PROTO_MAX_IMAGE);
    double d[10];
    camera_doubles(c, d);
    for (int i = 0; i < 10; i++)
        if (!isfinite(d[i]))
            return prt_err_set(err, code, "protocol: JOB %llu camera has a value that is not "
                               "finite", id);
    if (!(c->fov_y_deg > 0 && c->fov_y_deg < 180))
        return prt_err_set(err, code, "protocol: JOB %llu camera field of view %g degrees is "
                           "outside (0, 180)", id, c->fov_y_deg);
    prt_camera_frame_t frame;
    prt_err_t e = {0};
    if (prt_camera_frame(c, &frame, &e) != PRT_OK)
        return prt_err_set(err, code, "protocol: JOB %llu %s", id, e.msg);
    return PRT_OK;
}

/* Whether every bit of a job's reference fields is 0 (a -0.0 shininess is not). */
static bool reference_zero(const prt_msg_job_t *j)
{
    uint64_t b;
    memcpy(&b, &j->shininess, sizeof b);
    for (size_t i = 0; i < PRT_PROTO_HASH_SIZE; i++)
        if (j->env_hash[i]) return false;
    return j->spp == 0 && b == 0 && j->seed == 0 && j->sampler == 0;
}

/* An OCCLUSION_LIST job's vertices: exactly V of them, each below PRT_PROTO_MAX_VERTICES. */
static prt_rc_t check_vertex_list(const prt_msg_job_t *j, uint64_t V, prt_rc_t code,
                                  prt_err_t *err)
{
    unsigned long long id = (unsigned long long)j->job_id;
    if (!j->vertices || j->vertices_len != 4 * V || j->vertices_len > PRT_PROTO_MAX_JOB_BITS)
        return prt_err_set(err, code, "protocol: JOB %llu of kind occlusion-list with %llu bytes "
                           "of vertices for %llu (4 bytes a vertex, at most %u bytes)", id,
                           (unsigned long long)j->vertices_len, (unsigned long long)V,
                           PRT_PROTO_MAX_JOB_BITS);
    for (uint64_t i = 0; i < V; i++)
        if (get32(j->vertices + 4 * i) >= PRT_PROTO_MAX_VERTICES)
            return prt_err_set(err, code, "protocol: JOB %llu lists vertex %u, beyond %u", id,
                               get32(j->vertices + 4 * i), PRT_PROTO_MAX_VERTICES);
    return PRT_OK;
}

static prt_rc_t check_job(const prt_msg_job_t *j, prt_rc_t code, prt_err_t *err)
{
    if (j->job_id == 0) return prt_err_set(err, code, "protocol: JOB with job id 0");
    unsigned long long id = (unsigned long long)j->job_id;
    if (j->kind != PRT_JOB_REFERENCE_TILE && !reference_zero(j))
        return prt_err_set(err, code, "protocol: JOB %llu of kind %s with reference fields (env "
                           "hash, spp, sampler, shininess, seed: their bytes must be 0)", id,
                           prt_proto_job_kind_name(j->kind));
    if (j->kind != PRT_JOB_COEFFS && (j->bits || j->bits_len))
        return prt_err_set(err, code, "protocol: JOB %llu of kind %s with occlusion bits", id,
                           prt_proto_job_kind_name(j->kind));
    if (j->kind != PRT_JOB_OCCLUSION_LIST && (j->vertices || j->vertices_len))
        return prt_err_set(err, code, "protocol: JOB %llu of kind %s with a vertex list", id,
                           prt_proto_job_kind_name(j->kind));
    switch (j->kind) {
    case PRT_JOB_OCCLUSION:
    case PRT_JOB_OCCLUSION_LIST:
    case PRT_JOB_COEFFS: {
        if (j->vertex_begin >= j->vertex_end || j->vertex_end > PRT_PROTO_MAX_VERTICES)
            return prt_err_set(err, code, "protocol: JOB %llu vertex range [%llu, %llu) is empty "
                               "or beyond %u", id, (unsigned long long)j->vertex_begin,
                               (unsigned long long)j->vertex_end, PRT_PROTO_MAX_VERTICES);
        const prt_msg_tile_t *t = &j->tile;
        if (t->x0 || t->y0 || t->w || t->h)
            return prt_err_set(err, code, "protocol: JOB %llu of kind %s with a tile", id,
                               prt_proto_job_kind_name(j->kind));
        if (!camera_zero(&j->camera))
            return prt_err_set(err, code, "protocol: JOB %llu of kind %s with a camera (its bytes "
                               "must be 0)", id, prt_proto_job_kind_name(j->kind));
        uint64_t V = j->vertex_end - j->vertex_begin;
        if (j->kind == PRT_JOB_OCCLUSION_LIST) return check_vertex_list(j, V, code, err);
        if (j->kind != PRT_JOB_COEFFS) break;
        if (!j->bits || j->bits_len == 0 || j->bits_len % (8 * V) != 0 ||
            j->bits_len > PRT_PROTO_MAX_JOB_BITS ||
            j->bits_len / (8 * V) > (PRT_PROTO_MAX_DIRECTIONS + 63) / 64)
            return prt_err_set(err, code, "protocol: JOB %llu of kind coeffs with %llu bytes of "
                               "bits for %llu vertices (whole words a vertex, at most %u bytes)",
                               id, (unsigned long long)j->bits_len, (unsigned long long)V,
                               PRT_PROTO_MAX_JOB_BITS);
        break;
    }
    case PRT_JOB_TRACE_TILE:
    case PRT_JOB_REFERENCE_TILE: {
        const prt_msg_tile_t *t = &j->tile;
        if (j->vertex_begin || j->vertex_end)
            return prt_err_set(err, code, "protocol: JOB %llu of kind %s with a vertex range", id,
                               prt_proto_job_kind_name(j->kind));
        if (t->w < 1 || t->h < 1 || (uint64_t)t->x0 + t->w > PRT_PROTO_MAX_IMAGE ||
            (uint64_t)t->y0 + t->h > PRT_PROTO_MAX_IMAGE)
            return prt_err_set(err, code, "protocol: JOB %llu tile %ux%u at (%u, %u) is empty or "
                               "beyond %d", id, t->w, t->h, t->x0, t->y0, PRT_PROTO_MAX_IMAGE);
        prt_rc_t rc = check_camera(j, code, err);
        if (rc != PRT_OK) return rc;
        const prt_camera_t *c = &j->camera;
        if ((uint64_t)t->x0 + t->w > c->width || (uint64_t)t->y0 + t->h > c->height)
            return prt_err_set(err, code, "protocol: JOB %llu tile %ux%u at (%u, %u) is outside "
                               "the %ux%u image", id, t->w, t->h, t->x0, t->y0, c->width,
                               c->height);
        if (j->kind != PRT_JOB_REFERENCE_TILE) break;
        if (j->spp < 1 || j->spp > PRT_PROTO_MAX_SPP)
            return prt_err_set(err, code, "protocol: JOB %llu spp %u outside 1..%d", id, j->spp,
                               PRT_PROTO_MAX_SPP);
        if (!isfinite(j->shininess) || !(j->shininess >= 0) ||
            !(j->shininess <= PRT_PROTO_MAX_SHININESS))
            return prt_err_set(err, code, "protocol: JOB %llu shininess %g is not finite in "
                               "0..%g", id, j->shininess, PRT_PROTO_MAX_SHININESS);
        if (j->sampler > PRT_PROTO_MAX_SAMPLER)
            return prt_err_set(err, code, "protocol: JOB %llu of unknown sampler %u", id,
                               j->sampler);
        break;
    }
    default:
        return prt_err_set(err, code, "protocol: JOB %llu of unknown kind %u", id, j->kind);
    }
    return PRT_OK;
}

static prt_rc_t check_result(const prt_msg_result_t *r, prt_rc_t code, prt_err_t *err)
{
    if (r->job_id == 0) return prt_err_set(err, code, "protocol: RESULT with job id 0");
    if (r->kind < PRT_JOB_OCCLUSION || r->kind > PRT_JOB_OCCLUSION_LIST || r->kind == 3)
        return prt_err_set(err, code, "protocol: RESULT of unknown job kind %u", r->kind);
    if (r->part_count < 1 || r->part_count > PRT_PROTO_MAX_PARTS)
        return prt_err_set(err, code, "protocol: RESULT part count %u outside 1..%d",
                           r->part_count, PRT_PROTO_MAX_PARTS);
    for (unsigned i = 0; i < r->part_count; i++)
        if (r->part_len[i] > 0 && !r->parts[i])
            return prt_err_set(err, code, "protocol: RESULT part %u has no data", i);
    bool two = r->kind == PRT_JOB_OCCLUSION || r->kind == PRT_JOB_OCCLUSION_LIST;
    if ((two && r->part_count != 2) || (r->kind == PRT_JOB_COEFFS && r->part_count != 1))
        return prt_err_set(err, code, "protocol: %s RESULT of %u parts, expected %d",
                           prt_proto_job_kind_name(r->kind), r->part_count, two ? 2 : 1);
    if (r->kind == PRT_JOB_TRACE_TILE) {
        /* The shape of a trace result; its size against the tile is the receiver's check. */
        uint64_t n = r->part_len[0];
        if (r->part_count != 1 || n == 0 || n % PRT_PROTO_TRACE_PIXEL_SIZE != 0 ||
            r->rays != n / PRT_PROTO_TRACE_PIXEL_SIZE)
            return prt_err_set(err, code, "protocol: trace RESULT of %u parts, %llu bytes and %llu "
                               "rays, expected 1 part of %d bytes a ray", r->part_count,
                               (unsigned long long)n, (unsigned long long)r->rays,
                               PRT_PROTO_TRACE_PIXEL_SIZE);
    }
    if (r->kind == PRT_JOB_REFERENCE_TILE) {
        /* The shape of a reference result; its size against the tile is the receiver's. */
        uint64_t n = r->part_len[0];
        if (r->part_count != 1 || n == 0 || n % PRT_PROTO_REFERENCE_PIXEL_SIZE != 0)
            return prt_err_set(err, code, "protocol: reference RESULT of %u parts and %llu bytes, "
                               "expected 1 part of %d bytes a pixel", r->part_count,
                               (unsigned long long)n, PRT_PROTO_REFERENCE_PIXEL_SIZE);
    }
    return PRT_OK;
}

static prt_rc_t check_error(const prt_msg_error_t *e, prt_rc_t code, prt_err_t *err)
{
    if (e->code < 1 || e->code > 255)
        return prt_err_set(err, code, "protocol: ERROR code %u outside 1..255", e->code);
    size_t n = strnlen(e->message, sizeof e->message);
    if (n > PRT_PROTO_TEXT_MAX || !printable(e->message, n))
        return prt_err_set(err, code, "protocol: ERROR message must be 0..%d printable bytes",
                           PRT_PROTO_TEXT_MAX);
    return PRT_OK;
}

/* Checks every field and array element of a scene. */
static prt_rc_t check_scene(const prt_msg_scene_t *s, prt_rc_t code, prt_err_t *err)
{
    if (s->vertex_count < 1 || s->vertex_count > PRT_PROTO_MAX_VERTICES)
        return prt_err_set(err, code, "protocol: SCENE vertex count %u outside 1..%u",
                           s->vertex_count, PRT_PROTO_MAX_VERTICES);
    if (s->triangle_count < 1 || s->triangle_count > PRT_PROTO_MAX_TRIANGLES)
        return prt_err_set(err, code, "protocol: SCENE triangle count %u outside 1..%u",
                           s->triangle_count, PRT_PROTO_MAX_TRIANGLES);
    if (s->dir_count < 1 || s->dir_count > PRT_PROTO_MAX_DIRECTIONS)
        return prt_err_set(err, code, "protocol: SCENE direction count %u outside 1..%d",
                           s->dir_count, PRT_PROTO_MAX_DIRECTIONS);
    if (s->degree > PRT_MAX_DEGREE)
        return prt_err_set(err, code, "protocol: SCENE degree %u above %d", s->degree,
                           PRT_MAX_DEGREE);
    if (!isfinite(s->eps) || !(s->eps > 0))
        return prt_err_set(err, code, "protocol: SCENE eps %g is not finite and > 0", (double)s->eps);
    if (!accel_name_ok(s->accel, strnlen(s->accel, sizeof s->accel)))
        return prt_err_set(err, code, "protocol: SCENE backend name must be 1..%d of [a-z0-9_-]",
                           PRT_PROTO_ACCEL_MAX);
    if (!s->positions || !s->normals || !s->triangles || !s->dirs || !s->weights)
        return prt_err_set(err, code, "protocol: SCENE without its arrays");
    for (size_t i = 0; i < 3 * (size_t)s->vertex_count; i++)
        if (!isfinite(s->positions[i]))
            return prt_err_set(err, code, "protocol: SCENE vertex %zu is not finite", i / 3);
    for (size_t v = 0; v < s->vertex_count; v++) {
        const float *n = s->normals + 3 * v;
        double l2 = (double)n[0] * n[0] + (double)n[1] * n[1] + (double)n[2] * n[2];
        if (!(fabs(l2 - 1) <= 2e-3))
            return prt_err_set(err, code, "protocol: SCENE normal %zu is not unit length", v);
    }
    for (size_t i = 0; i < 3 * (size_t)s->triangle_count; i++)
        if (s->triangles[i] >= s->vertex_count)
            return prt_err_set(err, code, "protocol: SCENE triangle %zu has vertex index %u >= %u "
                               "vertices", i / 3, s->triangles[i], s->vertex_count);
    for (size_t j = 0; j < s->dir_count; j++) {
        const double *d = s->dirs + 3 * j;
        double l2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        if (!(fabs(l2 - 1) <= 2e-9))
            return prt_err_set(err, code, "protocol: SCENE direction %zu is not unit length", j);
        if (!isfinite(s->weights[j]) || !(s->weights[j] > 0))
            return prt_err_set(err, code, "protocol: SCENE weight %zu is not finite and > 0", j);
    }
    return PRT_OK;
}

/* Checks an ENVMAP's settings (not its pixels). */
static prt_rc_t check_envmap_settings(const prt_msg_envmap_t *e, prt_rc_t code, prt_err_t *err)
{
    if (e->width < 1 || e->width > PRT_PROTO_MAX_ENV_SIDE || e->height < 1 ||
        e->height > PRT_PROTO_MAX_ENV_SIDE ||
        (uint64_t)e->width * e->height > PRT_PROTO_MAX_ENV_PIXELS)
        return prt_err_set(err, code, "protocol: ENVMAP image %ux%u outside 1..%d x 1..%d or "
                           "beyond %u pixels", e->width, e->height, PRT_PROTO_MAX_ENV_SIDE,
                           PRT_PROTO_MAX_ENV_SIDE, PRT_PROTO_MAX_ENV_PIXELS);
    if (e->mapping != PRT_PROTO_ENV_LATLONG && e->mapping != PRT_PROTO_ENV_PROBE)
        return prt_err_set(err, code, "protocol: ENVMAP of unknown mapping %u", e->mapping);
    if (e->mapping == PRT_PROTO_ENV_PROBE && e->width != e->height)
        return prt_err_set(err, code, "protocol: ENVMAP probe image %ux%u is not square",
                           e->width, e->height);
    for (int i = 0; i < 3; i++)
        if (!isfinite(e->ypr_deg[i]))
            return prt_err_set(err, code, "protocol: ENVMAP rotation angle %d is not finite", i);
    return PRT_OK;
}

/* Checks an ENVMAP's pixels: each value finite and >= 0. */
static prt_rc_t check_envmap_pixels(const prt_msg_envmap_t *e, prt_rc_t code, prt_err_t *err)
{
    if (!e->pixels) return prt_err_set(err, code, "protocol: ENVMAP without its pixels");
    size_t n = 3 * (size_t)e->width * e->height;
    for (size_t i = 0; i < n; i++) {
        float v = e->pixels[i];
        if (!isfinite(v) || !(v >= 0)) {
            size_t px = i / 3;
            return prt_err_set(err, code, "protocol: ENVMAP pixel (%zu, %zu) channel %c is %s",
                               px % e->width, px / e->width, "RGB"[i % 3],
                               isnan(v) ? "NaN" : !isfinite(v) ? "infinite" : "negative");
        }
    }
    return PRT_OK;
}

/* Writes bytes 32.. of an ENVMAP settings frame (the hash's 32 bytes are zeroed). */
static void envmap_settings(uint8_t p[ENVMAP_META_SIZE], const prt_msg_envmap_t *e)
{
    memset(p, 0, ENVMAP_META_SIZE);
    set32(p + 32, e->width);
    set32(p + 36, e->height);
    set16(p + 40, e->mapping);
    for (int i = 0; i < 3; i++) {
        uint64_t b;
        memcpy(&b, &e->ypr_deg[i], sizeof b);
        set64(p + 48 + 8 * i, b);
    }
}

/* Copies text into a field of cap bytes (cap - 1 at most), every byte outside printable
 * ASCII as '?'. */
static void sanitize(char *dst, size_t cap, const char *src)
{
    size_t n = 0;
    for (; src[n] && n + 1 < cap; n++) {
        char c = src[n];
        dst[n] = (c >= 0x20 && c <= 0x7e) ? c : '?';
    }
    dst[n] = '\0';
}

/* ------------------------------------------------------------------------------------ */
/* Encoders. */

prt_rc_t prt_proto_encode_ready(prt_buf_t *buf, const prt_msg_ready_t *ready, prt_err_t *err)
{
    prt_msg_ready_t r = *ready;
    buf->len = buf->frame_count = 0;
    sanitize(r.hostname, sizeof r.hostname, ready->hostname);
    prt_rc_t rc = check_ready(&r, PRT_ERR_ARG, err);
    if (rc != PRT_OK) return rc;
    size_t n = strlen(r.hostname);
    rc = buf_start(buf, PRT_PROTO_HEADER_SIZE + READY_FIXED + n, err);
    if (rc != PRT_OK) return rc;
    put_header(buf, PRT_MSG_READY, 0, READY_FIXED + n, 1);
    uint8_t *p = buf_take(buf, READY_FIXED + n);
    set32(p, r.threads);
    set32(p + 4, r.credit);
    set32(p + 8, r.pid);
    set16(p + 12, (uint16_t)n);
    memcpy(p + 14, r.hostname, n);
    buf_end_frame(buf);
    return PRT_OK;
}

prt_rc_t prt_proto_encode_scene(prt_buf_t *buf, const prt_msg_scene_t *scene, prt_err_t *err)
{
    buf->len = buf->frame_count = 0;
    prt_rc_t rc = check_scene(scene, PRT_ERR_ARG, err);
    if (rc != PRT_OK) return rc;
    size_t V = scene->vertex_count, T = scene->triangle_count, D = scene->dir_count;
    size_t payload = SCENE_META_SIZE + 24 * V + 12 * T + 32 * D;
    rc = buf_start(buf, PRT_PROTO_HEADER_SIZE + payload, err);
    if (rc != PRT_OK) return rc;
    put_header(buf, PRT_MSG_SCENE, 0, payload, SCENE_FRAMES);

    size_t meta_at = buf->len;
    uint8_t *p = buf_take(buf, SCENE_META_SIZE);
    memset(p, 0, SCENE_META_SIZE);
    set32(p + 32, scene->vertex_count);
    set32(p + 36, scene->triangle_count);
    set32(p + 40, scene->dir_count);
    set16(p + 44, scene->degree);
    uint32_t bits;
    memcpy(&bits, &scene->eps, sizeof bits);
    set32(p + 48, bits);
    memcpy(p + 52, scene->accel, strnlen(scene->accel, sizeof scene->accel));
    buf_end_frame(buf);

    put_f32_frame(buf, scene->positions, 3 * V);
    put_f32_frame(buf, scene->normals, 3 * V);
    p = buf_take(buf, 12 * T);
    for (size_t i = 0; i < 3 * T; i++) set32(p + 4 * i, scene->triangles[i]);
    buf_end_frame(buf);
    put_f64_frame(buf, scene->dirs, 3 * D);
    put_f64_frame(buf, scene->weights, D);
    seal_hash(buf, meta_at);
    return PRT_OK;
}

prt_rc_t prt_proto_scene_hash(const prt_msg_scene_t *scene, uint8_t hash[PRT_PROTO_HASH_SIZE],
                              prt_err_t *err)
{
    prt_buf_t buf = {0};
    prt_rc_t rc = prt_proto_encode_scene(&buf, scene, err);
    if (rc == PRT_OK) memcpy(hash, buf.data + PRT_PROTO_HEADER_SIZE, PRT_PROTO_HASH_SIZE);
    prt_buf_free(&buf);
    return rc;
}

prt_rc_t prt_proto_encode_envmap(prt_buf_t *buf, const prt_msg_envmap_t *envmap, prt_err_t *err)
{
    buf->len = buf->frame_count = 0;
    prt_rc_t rc = check_envmap_settings(envmap, PRT_ERR_ARG, err);
    if (rc == PRT_OK) rc = check_envmap_pixels(envmap, PRT_ERR_ARG, err);
    if (rc != PRT_OK) return rc;
    size_t n = 3 * (size_t)envmap->width * envmap->height;
    size_t payload = ENVMAP_META_SIZE + 4 * n;
    rc = buf_start(buf, PRT_PROTO_HEADER_SIZE + payload, err);
    if (rc != PRT_OK) return rc;
    put_header(buf, PRT_MSG_ENVMAP, 0, payload, ENVMAP_FRAMES);
    size_t meta_at = buf->len;
    envmap_settings(buf_take(buf, ENVMAP_META_SIZE), envmap);
    buf_end_frame(buf);
    put_f32_frame(buf, envmap->pixels, n);
    seal_hash(buf, meta_at);
    return PRT_OK;
}

prt_rc_t prt_proto_envmap_hash(const prt_msg_envmap_t *envmap,
                               uint8_t hash[PRT_PROTO_HASH_SIZE], prt_err_t *err)
{
    prt_rc_t rc = check_envmap_settings(envmap, PRT_ERR_ARG, err);
    if (rc == PRT_OK) rc = check_envmap_pixels(envmap, PRT_ERR_ARG, err);
    if (rc != PRT_OK) return rc;
    uint8_t meta[ENVMAP_META_SIZE];
    envmap_settings(meta, envmap);
    prt_sha256_t sha;
    prt_sha256_init(&sha);
    prt_sha256_update(&sha, meta + PRT_PROTO_HASH_SIZE, ENVMAP_META_SIZE - PRT_PROTO_HASH_SIZE);
    /* The pixels' wire bytes, a block at a time. */
    uint8_t block[4096];
    size_t n = 3 * (size_t)envmap->width * envmap->height;
    for (size_t i = 0; i < n;) {
        size_t k = 0;
        for (; k < sizeof block / 4 && i < n; k++, i++) {
            uint32_t bits;
            memcpy(&bits, &envmap->pixels[i], sizeof bits);
            set32(block + 4 * k, bits);
        }
        prt_sha256_update(&sha, block, 4 * k);
    }
    prt_sha256_final(&sha, hash);
    return PRT_OK;
}

prt_rc_t prt_proto_encode_job(prt_buf_t *buf, const prt_msg_job_t *job, prt_err_t *err)
{
    buf->len = buf->frame_count = 0;
    prt_rc_t rc = check_job(job, PRT_ERR_ARG, err);
    if (rc != PRT_OK) return rc;
    /* The second frame: a COEFFS job's bits or an OCCLUSION_LIST job's vertices. */
    const uint8_t *extra = job->bits ? job->bits : job->vertices;
    size_t extra_len = (size_t)(job->bits ? job->bits_len : job->vertices_len);
    rc = buf_start(buf, PRT_PROTO_HEADER_SIZE + JOB_SIZE + extra_len, err);
    if (rc != PRT_OK) return rc;
    put_header(buf, PRT_MSG_JOB, job->job_id, JOB_SIZE + extra_len, extra_len ? 2 : 1);
    uint8_t *p = buf_take(buf, JOB_SIZE);
    memset(p, 0, JOB_SIZE);
    set16(p, job->kind);
    memcpy(p + 8, job->scene_hash, PRT_PROTO_HASH_SIZE);
    if (job->kind == PRT_JOB_OCCLUSION || job->kind == PRT_JOB_COEFFS ||
        job->kind == PRT_JOB_OCCLUSION_LIST) {
        set64(p + 40, job->vertex_begin);
        set64(p + 48, job->vertex_end);
    } else {
        set32(p + 40, job->tile.x0);
        set32(p + 44, job->tile.y0);
        set32(p + 48, job->tile.w);
        set32(p + 52, job->tile.h);
    }
    /* The camera (all zero bits for an occlusion job, checked above). */
    double d[10];
    camera_doubles(&job->camera, d);
    for (int i = 0; i < 10; i++) {
        uint64_t b;
        memcpy(&b, &d[i], sizeof b);
        set64(p + JOB_CAMERA + 8 * i, b);
    }
    set32(p + JOB_CAMERA + 80, job->camera.width);
    set32(p + JOB_CAMERA + 84, job->camera.height);
    /* The reference fields (all zero bits for other kinds, checked above). */
    uint8_t *q = p + JOB_REFERENCE;
    memcpy(q, job->env_hash, PRT_PROTO_HASH_SIZE);
    set32(q + 32, job->spp);
    set32(q + 36, job->sampler);
    uint64_t b;
    memcpy(&b, &job->shininess, sizeof b);
    set64(q + 40, b);
    set64(q + 48, job->seed);
    buf_end_frame(buf);
    if (extra_len) {
        memcpy(buf_take(buf, extra_len), extra, extra_len);
        buf_end_frame(buf);
    }
    return PRT_OK;
}

prt_rc_t prt_proto_encode_result(prt_buf_t *buf, const prt_msg_result_t *result, prt_err_t *err)
{
    buf->len = buf->frame_count = 0;
    prt_rc_t rc = check_result(result, PRT_ERR_ARG, err);
    if (rc != PRT_OK) return rc;
    unsigned n = result->part_count;
    uint64_t payload = RESULT_FIXED + 8 * (uint64_t)n;
    for (unsigned i = 0; i < n; i++) {
        if (result->part_len[i] > SIZE_MAX / 2 || payload > SIZE_MAX / 2)
            return prt_err_set(err, PRT_ERR_ARG, "protocol: RESULT part %u too large", i);
        payload += result->part_len[i];
    }
    rc = buf_start(buf, PRT_PROTO_HEADER_SIZE + (size_t)payload, err);
    if (rc != PRT_OK) return rc;
    put_header(buf, PRT_MSG_RESULT, result->job_id, payload, (uint16_t)(1 + n));
    uint8_t *p = buf_take(buf, RESULT_FIXED + 8 * n);
    memset(p, 0, RESULT_FIXED);
    set16(p, result->kind);
    set16(p + 2, (uint16_t)n);
    memcpy(p + 8, result->scene_hash, PRT_PROTO_HASH_SIZE);
    set64(p + 40, result->rays);
    for (unsigned i = 0; i < n; i++) set64(p + RESULT_FIXED + 8 * i, result->part_len[i]);
    buf_end_frame(buf);
    for (unsigned i = 0; i < n; i++) {
        p = buf_take(buf, (size_t)result->part_len[i]);
        if (result->part_len[i]) memcpy(p, result->parts[i], (size_t)result->part_len[i]);
        buf_end_frame(buf);
    }
    return PRT_OK;
}

prt_rc_t prt_proto_encode_error(prt_buf_t *buf, const prt_msg_error_t *error, prt_err_t *err)
{
    prt_msg_error_t e = *error;
    buf->len = buf->frame_count = 0;
    sanitize(e.message, sizeof e.message, error->message);
    prt_rc_t rc = check_error(&e, PRT_ERR_ARG, err);
    if (rc != PRT_OK) return rc;
    size_t n = strlen(e.message);
    rc = buf_start(buf, PRT_PROTO_HEADER_SIZE + ERROR_FIXED + n, err);
    if (rc != PRT_OK) return rc;
    put_header(buf, PRT_MSG_ERROR, e.job_id, ERROR_FIXED + n, 1);
    uint8_t *p = buf_take(buf, ERROR_FIXED + n);
    set32(p, e.code);
    set16(p + 4, (uint16_t)n);
    memcpy(p + 6, e.message, n);
    buf_end_frame(buf);
    return PRT_OK;
}

static prt_rc_t encode_bare(prt_buf_t *buf, prt_msg_type_t type, prt_err_t *err)
{
    buf->len = buf->frame_count = 0;
    prt_rc_t rc = buf_start(buf, PRT_PROTO_HEADER_SIZE, err);
    if (rc != PRT_OK) return rc;
    put_header(buf, type, 0, 0, 0);
    return PRT_OK;
}

prt_rc_t prt_proto_encode_heartbeat(prt_buf_t *buf, prt_err_t *err)
{
    return encode_bare(buf, PRT_MSG_HEARTBEAT, err);
}

prt_rc_t prt_proto_encode_stop(prt_buf_t *buf, prt_err_t *err)
{
    return encode_bare(buf, PRT_MSG_STOP, err);
}

/* ------------------------------------------------------------------------------------ */
/* Decoders. */

prt_rc_t prt_proto_header_decode(const void *data, size_t len, prt_proto_header_t *hdr,
                                 prt_err_t *err)
{
    const uint8_t *p = data;
    memset(hdr, 0, sizeof *hdr);
    if (len < 4 || !p)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: header frame of %zu bytes, "
                           "expected %d", p ? len : 0, PRT_PROTO_HEADER_SIZE);
    if (memcmp(p, MAGIC, 4) != 0)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: bad magic %02x%02x%02x%02x, "
                           "expected \"PRTF\"", p[0], p[1], p[2], p[3]);
    if (len < 8)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: header frame of %zu bytes, "
                           "expected %d", len, PRT_PROTO_HEADER_SIZE);
    hdr->version = get16(p + 4);
    hdr->type = get16(p + 6);
    if (hdr->version != PRT_PROTO_VERSION)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol version %u, expected %d",
                           hdr->version, PRT_PROTO_VERSION);
    if (len != PRT_PROTO_HEADER_SIZE)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: header frame of %zu bytes, "
                           "expected %d", len, PRT_PROTO_HEADER_SIZE);
    hdr->job_id = get64(p + 8);
    hdr->payload_length = get64(p + 16);
    hdr->frame_count = get16(p + 24);
    hdr->flags = get16(p + 26);
    if (hdr->type < PRT_MSG_READY || hdr->type > PRT_MSG_ENVMAP)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: unknown message type %u", hdr->type);
    if (hdr->flags != 0 || get32(p + 28) != 0)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: %s header with reserved bits set",
                           prt_proto_type_name(hdr->type));
    if (hdr->frame_count > PRT_PROTO_MAX_FRAMES - 1)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: %s header announces %u frames, "
                           "at most %d", prt_proto_type_name(hdr->type), hdr->frame_count,
                           PRT_PROTO_MAX_FRAMES - 1);
    return PRT_OK;
}

/* Fails unless frame f of a message of type `type` is exactly want bytes. */
static prt_rc_t want_size(const prt_frame_t *frames, size_t f, uint64_t want, unsigned type,
                          const char *what, prt_err_t *err)
{
    if ((uint64_t)frames[f].len != want)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: %s %s frame of %zu bytes, expected "
                           "%llu", prt_proto_type_name(type), what, frames[f].len,
                           (unsigned long long)want);
    return PRT_OK;
}

static prt_rc_t want_frames(const prt_proto_header_t *h, unsigned want, prt_err_t *err)
{
    if (h->frame_count != want)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: %s with %u payload frames, expected %u",
                           prt_proto_type_name(h->type), h->frame_count, want);
    return PRT_OK;
}

/* Copies n text bytes into dst (cap >= n + 1) if they are printable. */
static bool take_text(char *dst, const uint8_t *src, size_t n)
{
    memcpy(dst, src, n);
    dst[n] = '\0';
    return printable(dst, n);
}

static prt_rc_t decode_ready(const prt_frame_t *f, prt_msg_ready_t *r, prt_err_t *err)
{
    const uint8_t *p = f[1].data;
    if (f[1].len < READY_FIXED)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: READY payload of %zu bytes, expected "
                           "at least %d", f[1].len, READY_FIXED);
    size_t n = get16(p + 12);
    prt_rc_t rc = want_size(f, 1, READY_FIXED + n, PRT_MSG_READY, "payload", err);
    if (rc != PRT_OK) return rc;
    if (n < 1 || n > PRT_PROTO_HOSTNAME_MAX || !take_text(r->hostname, p + 14, n))
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: READY host name must be 1..%d "
                           "printable bytes", PRT_PROTO_HOSTNAME_MAX);
    r->threads = get32(p);
    r->credit = get32(p + 4);
    r->pid = get32(p + 8);
    return check_ready(r, PRT_ERR_PROTOCOL, err);
}

static prt_rc_t decode_error(const prt_frame_t *f, uint64_t job_id, prt_msg_error_t *e,
                             prt_err_t *err)
{
    const uint8_t *p = f[1].data;
    if (f[1].len < ERROR_FIXED)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: ERROR payload of %zu bytes, expected "
                           "at least %d", f[1].len, ERROR_FIXED);
    size_t n = get16(p + 4);
    prt_rc_t rc = want_size(f, 1, ERROR_FIXED + n, PRT_MSG_ERROR, "payload", err);
    if (rc != PRT_OK) return rc;
    if (n > PRT_PROTO_TEXT_MAX || !take_text(e->message, p + 6, n))
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: ERROR message must be 0..%d "
                           "printable bytes", PRT_PROTO_TEXT_MAX);
    e->job_id = job_id;
    e->code = get32(p);
    return check_error(e, PRT_ERR_PROTOCOL, err);
}

static prt_rc_t decode_job(const prt_frame_t *f, const prt_proto_header_t *h, prt_msg_job_t *j,
                           prt_err_t *err)
{
    if (h->frame_count < 1)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: JOB without payload frames");
    prt_rc_t rc = want_size(f, 1, JOB_SIZE, PRT_MSG_JOB, "payload", err);
    if (rc != PRT_OK) return rc;
    const uint8_t *p = f[1].data;
    uint64_t job_id = h->job_id;
    /* A COEFFS job carries its bits in a second frame, an OCCLUSION_LIST job its vertices;
     * every other kind has one. */
    unsigned kind = get16(p);
    bool extra = kind == PRT_JOB_COEFFS || kind == PRT_JOB_OCCLUSION_LIST;
    if ((rc = want_frames(h, extra ? 2 : 1, err)) != PRT_OK) return rc;
    if (kind == PRT_JOB_COEFFS) {
        j->bits = f[2].data;
        j->bits_len = f[2].len;
    } else if (kind == PRT_JOB_OCCLUSION_LIST) {
        j->vertices = f[2].data;
        j->vertices_len = f[2].len;
    }
    if (get16(p + 2) != 0 || get32(p + 4) != 0)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: JOB with reserved bytes set");
    j->job_id = job_id;
    j->kind = get16(p);
    memcpy(j->scene_hash, p + 8, PRT_PROTO_HASH_SIZE);
    if (j->kind == PRT_JOB_OCCLUSION || j->kind == PRT_JOB_COEFFS ||
        j->kind == PRT_JOB_OCCLUSION_LIST) {
        j->vertex_begin = get64(p + 40);
        j->vertex_end = get64(p + 48);
    } else {
        j->tile.x0 = get32(p + 40);
        j->tile.y0 = get32(p + 44);
        j->tile.w = get32(p + 48);
        j->tile.h = get32(p + 52);
    }
    /* Decoded whatever the kind: check_job requires all zero bits where it is not used. */
    prt_camera_t *c = &j->camera;
    const uint8_t *q = p + JOB_CAMERA;
    for (int i = 0; i < 3; i++) {
        c->eye[i] = getf64(q + 8 * i);
        c->look_at[i] = getf64(q + 24 + 8 * i);
        c->up[i] = getf64(q + 48 + 8 * i);
    }
    c->fov_y_deg = getf64(q + 72);
    c->width = get32(q + 80);
    c->height = get32(q + 84);
    /* The same for the reference fields. */
    q = p + JOB_REFERENCE;
    memcpy(j->env_hash, q, PRT_PROTO_HASH_SIZE);
    j->spp = get32(q + 32);
    j->sampler = get32(q + 36);
    j->shininess = getf64(q + 40);
    j->seed = get64(q + 48);
    return check_job(j, PRT_ERR_PROTOCOL, err);
}

static prt_rc_t decode_result(const prt_frame_t *f, const prt_proto_header_t *h,
                              prt_msg_result_t *r, prt_err_t *err)
{
    if (h->frame_count < 1)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: RESULT without payload frames");
    if (f[1].len < RESULT_FIXED)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: RESULT payload of %zu bytes, "
                           "expected at least %d", f[1].len, RESULT_FIXED);
    const uint8_t *p = f[1].data;
    r->job_id = h->job_id;
    r->kind = get16(p);
    r->part_count = get16(p + 2);
    if (get32(p + 4) != 0)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: RESULT with reserved bytes set");
    if (r->part_count < 1 || r->part_count > PRT_PROTO_MAX_PARTS)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: RESULT part count %u outside 1..%d",
                           r->part_count, PRT_PROTO_MAX_PARTS);
    prt_rc_t rc = want_frames(h, 1u + r->part_count, err);
    if (rc == PRT_OK)
        rc = want_size(f, 1, RESULT_FIXED + 8u * r->part_count, PRT_MSG_RESULT, "header", err);
    if (rc != PRT_OK) return rc;
    memcpy(r->scene_hash, p + 8, PRT_PROTO_HASH_SIZE);
    r->rays = get64(p + 40);
    for (unsigned i = 0; i < r->part_count; i++) {
        r->part_len[i] = get64(p + RESULT_FIXED + 8 * i);
        rc = want_size(f, 2 + i, r->part_len[i], PRT_MSG_RESULT, "part", err);
        if (rc != PRT_OK) return rc;
        r->parts[i] = f[2 + i].len ? f[2 + i].data : NULL;
    }
    return check_result(r, PRT_ERR_PROTOCOL, err);
}

static void scene_free(prt_msg_scene_t *s)
{
    free(s->positions);
    free(s->normals);
    free(s->triangles);
    free(s->dirs);
    free(s->weights);
    s->positions = s->normals = NULL;
    s->triangles = NULL;
    s->dirs = s->weights = NULL;
}

static prt_rc_t decode_scene(const prt_frame_t *f, prt_msg_scene_t *s, prt_err_t *err)
{
    prt_rc_t rc = want_size(f, 1, SCENE_META_SIZE, PRT_MSG_SCENE, "settings", err);
    if (rc != PRT_OK) return rc;
    const uint8_t *m = f[1].data;
    s->vertex_count = get32(m + 32);
    s->triangle_count = get32(m + 36);
    s->dir_count = get32(m + 40);
    s->degree = get16(m + 44);
    if (get16(m + 46) != 0)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: SCENE with reserved bytes set");
    s->eps = getf32(m + 48);
    const uint8_t *name = m + 52;
    size_t n = 0;
    while (n < PRT_PROTO_ACCEL_MAX + 1 && name[n]) n++;
    bool padded = n <= PRT_PROTO_ACCEL_MAX;
    for (size_t i = n; i < PRT_PROTO_ACCEL_MAX + 1 && padded; i++) padded = name[i] == 0;
    if (!padded || !accel_name_ok((const char *)name, n))
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: SCENE backend name must be 1..%d of "
                           "[a-z0-9_-], NUL-padded", PRT_PROTO_ACCEL_MAX);
    memcpy(s->accel, name, n);
    s->accel[n] = '\0';
    if (get32(m + 84) != 0)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: SCENE with reserved bytes set");

    /* Counts in range before any size is computed from them: the arrays are then checked
     * against the frames that carry them, so nothing is allocated beyond what arrived. */
    if (s->vertex_count < 1 || s->vertex_count > PRT_PROTO_MAX_VERTICES ||
        s->triangle_count < 1 || s->triangle_count > PRT_PROTO_MAX_TRIANGLES ||
        s->dir_count < 1 || s->dir_count > PRT_PROTO_MAX_DIRECTIONS)
        return check_scene(s, PRT_ERR_PROTOCOL, err);
    uint64_t V = s->vertex_count, T = s->triangle_count, D = s->dir_count;
    if ((rc = want_size(f, 2, 12 * V, PRT_MSG_SCENE, "positions", err)) != PRT_OK ||
        (rc = want_size(f, 3, 12 * V, PRT_MSG_SCENE, "normals", err)) != PRT_OK ||
        (rc = want_size(f, 4, 12 * T, PRT_MSG_SCENE, "triangles", err)) != PRT_OK ||
        (rc = want_size(f, 5, 24 * D, PRT_MSG_SCENE, "directions", err)) != PRT_OK ||
        (rc = want_size(f, 6, 8 * D, PRT_MSG_SCENE, "weights", err)) != PRT_OK)
        return rc;

    prt_sha256_t sha;
    prt_sha256_init(&sha);
    prt_sha256_update(&sha, m + PRT_PROTO_HASH_SIZE, SCENE_META_SIZE - PRT_PROTO_HASH_SIZE);
    for (int i = 2; i <= 6; i++) prt_sha256_update(&sha, f[i].data, f[i].len);
    prt_sha256_final(&sha, s->scene_hash);
    if (memcmp(s->scene_hash, m, PRT_PROTO_HASH_SIZE) != 0)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: SCENE hash does not match its content");

    s->positions = malloc(12 * V);
    s->normals = malloc(12 * V);
    s->triangles = malloc(12 * T);
    s->dirs = malloc(24 * D);
    s->weights = malloc(8 * D);
    if (!s->positions || !s->normals || !s->triangles || !s->dirs || !s->weights) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "protocol: out of memory for a SCENE");
        goto fail;
    }
    const uint8_t *pp = f[2].data, *np = f[3].data, *tp = f[4].data, *dp = f[5].data,
                  *wp = f[6].data;
    for (size_t i = 0; i < 3 * V; i++) {
        s->positions[i] = getf32(pp + 4 * i);
        s->normals[i] = getf32(np + 4 * i);
    }
    for (size_t i = 0; i < 3 * T; i++) s->triangles[i] = get32(tp + 4 * i);
    for (size_t i = 0; i < 3 * D; i++) s->dirs[i] = getf64(dp + 8 * i);
    for (size_t i = 0; i < D; i++) s->weights[i] = getf64(wp + 8 * i);
    rc = check_scene(s, PRT_ERR_PROTOCOL, err);
    if (rc != PRT_OK) goto fail;
    return PRT_OK;
fail:
    scene_free(s);
    return rc;
}

static prt_rc_t decode_envmap(const prt_frame_t *f, prt_msg_envmap_t *e, prt_err_t *err)
{
    prt_rc_t rc = want_size(f, 1, ENVMAP_META_SIZE, PRT_MSG_ENVMAP, "settings", err);
    if (rc != PRT_OK) return rc;
    const uint8_t *m = f[1].data;
    e->width = get32(m + 32);
    e->height = get32(m + 36);
    e->mapping = get16(m + 40);
    if (get16(m + 42) != 0 || get32(m + 44) != 0)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: ENVMAP with reserved bytes set");
    for (int i = 0; i < 3; i++) e->ypr_deg[i] = getf64(m + 48 + 8 * i);
    /* The settings before any size is computed from them, the size before the hash, the hash
     * before anything is allocated. */
    if ((rc = check_envmap_settings(e, PRT_ERR_PROTOCOL, err)) != PRT_OK) return rc;
    size_t n = 3 * (size_t)e->width * e->height;
    if ((rc = want_size(f, 2, 4 * (uint64_t)n, PRT_MSG_ENVMAP, "pixels", err)) != PRT_OK)
        return rc;
    prt_sha256_t sha;
    prt_sha256_init(&sha);
    prt_sha256_update(&sha, m + PRT_PROTO_HASH_SIZE, ENVMAP_META_SIZE - PRT_PROTO_HASH_SIZE);
    prt_sha256_update(&sha, f[2].data, f[2].len);
    prt_sha256_final(&sha, e->env_hash);
    if (memcmp(e->env_hash, m, PRT_PROTO_HASH_SIZE) != 0)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: ENVMAP hash does not match its content");
    e->pixels = malloc(4 * n);
    if (!e->pixels) return prt_err_set(err, PRT_ERR_NOMEM, "protocol: out of memory for an ENVMAP");
    const uint8_t *pp = f[2].data;
    for (size_t i = 0; i < n; i++) e->pixels[i] = getf32(pp + 4 * i);
    rc = check_envmap_pixels(e, PRT_ERR_PROTOCOL, err);
    if (rc != PRT_OK) {
        free(e->pixels);
        e->pixels = NULL;
    }
    return rc;
}

prt_rc_t prt_proto_decode(const prt_frame_t *frames, size_t count, prt_msg_t *msg,
                          prt_err_t *err)
{
    prt_proto_header_t h;
    memset(msg, 0, sizeof *msg);
    if (count < 1 || !frames)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: a message without frames");
    prt_rc_t rc = prt_proto_header_decode(frames[0].data, frames[0].len, &h, err);
    if (rc != PRT_OK) return rc;
    const char *name = prt_proto_type_name(h.type);
    if (count != 1u + h.frame_count)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: %s of %zu frames, its header "
                           "announces %u", name, count, 1u + h.frame_count);
    uint64_t sum = 0;
    for (size_t i = 1; i < count; i++) {
        if (frames[i].len > 0 && !frames[i].data)
            return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: %s frame %zu has no data", name, i);
        if ((uint64_t)frames[i].len > UINT64_MAX - sum)
            return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: %s frames too large", name);
        sum += frames[i].len;
    }
    if (sum != h.payload_length)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: %s payload of %llu bytes, its header "
                           "announces %llu", name, (unsigned long long)sum,
                           (unsigned long long)h.payload_length);
    bool job_type = h.type == PRT_MSG_JOB || h.type == PRT_MSG_RESULT || h.type == PRT_MSG_ERROR;
    if (!job_type && h.job_id != 0)
        return prt_err_set(err, PRT_ERR_PROTOCOL, "protocol: %s with job id %llu, expected 0",
                           name, (unsigned long long)h.job_id);

    msg->type = (prt_msg_type_t)h.type;
    switch (h.type) {
    case PRT_MSG_READY:
        rc = want_frames(&h, 1, err);
        if (rc == PRT_OK) rc = decode_ready(frames, &msg->u.ready, err);
        break;
    case PRT_MSG_SCENE:
        rc = want_frames(&h, SCENE_FRAMES, err);
        if (rc == PRT_OK) rc = decode_scene(frames, &msg->u.scene, err);
        break;
    case PRT_MSG_JOB:
        rc = decode_job(frames, &h, &msg->u.job, err);
        break;
    case PRT_MSG_RESULT:
        rc = decode_result(frames, &h, &msg->u.result, err);
        break;
    case PRT_MSG_ERROR:
        rc = want_frames(&h, 1, err);
        if (rc == PRT_OK) rc = decode_error(frames, h.job_id, &msg->u.error, err);
        break;
    case PRT_MSG_ENVMAP:
        rc = want_frames(&h, ENVMAP_FRAMES, err);
        if (rc == PRT_OK) rc = decode_envmap(frames, &msg->u.envmap, err);
        break;
    default: /* HEARTBEAT, STOP */
        rc = want_frames(&h, 0, err);
        break;
    }
    if (rc != PRT_OK) memset(msg, 0, sizeof *msg);
    return rc;
}

void prt_msg_clear(prt_msg_t *msg)
{
    if (!msg) return;
    if (msg->type == PRT_MSG_SCENE) scene_free(&msg->u.scene);
    if (msg->type == PRT_MSG_ENVMAP) free(msg->u.envmap.pixels);
    memset(msg, 0, sizeof *msg);
}
