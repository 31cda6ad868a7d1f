/* fuzz_seeds.c: writes the seeds of the fuzz targets that the project's own writers and
 * encoders make (docs/fuzzing.md): `fuzz-seeds DIR` fills DIR/exr, DIR/rgbe, DIR/pfm,
 * DIR/png, DIR/proto and DIR/cache with small valid inputs (tests/fuzz-corpus/ holds what it
 * wrote, next to hand-made seeds and the inputs of fixed bugs). Exits 1 with a message on
 * any failure. */
#include "cache.h"
#include "mesh_store.h"
#include "exr_io.h"
#include "png_io.h"
#include "proto.h"

#include <sqlite3.h>

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static const char *out_dir; /* DIR of the command line */

static void die(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fputs("fuzz-seeds: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
    exit(1);
}

/* DIR/sub/name into buf (and DIR/sub made). */
static const char *seed_path(char *buf, size_t cap, const char *sub, const char *name)
{
    snprintf(buf, cap, "%s/%s", out_dir, sub);
    if (mkdir(buf, 0777) != 0 && errno != EEXIST) die("%s: %s", buf, strerror(errno));
    snprintf(buf, cap, "%s/%s/%s", out_dir, sub, name);
    return buf;
}

static void write_seed(const char *sub, const char *name, const void *data, size_t len)
{
    char path[4096];
    FILE *f = fopen(seed_path(path, sizeof path, sub, name), "wb");
    if (!f || (len && fwrite(data, 1, len, f) != len) || fclose(f) != 0)
        die("%s: cannot write", path);
}

/* ---- EXR: a 5x3 RGB image (and its G alone, as Y) in several layouts. */
static void exr_seeds(void)
{
    enum { W = 5, H = 3 };
    static float r[W * H], g[W * H], b[W * H];
    for (int i = 0; i < W * H; i++) {
        r[i] = 0.25f * (float)i;
        g[i] = 1.0f / (float)(i + 1);
        b[i] = (i % 3) ? 2.5f : 0.0f;
    }
    const float *rgb[3] = {r, g, b};
    static const char *const names[3] = {"R", "G", "B"};
    static const char *const y_name[1] = {"Y"};
    struct { const char *file; prt_exr_write_opts_t o; size_t n; } v[] = {
        {"rgb-zip.exr", {.compression = PRT_EXR_ZIP}, 3},
        {"rgb-none.exr", {.compression = PRT_EXR_NONE}, 3},
        {"rgb-piz-half.exr", {.pixel_type = PRT_EXR_PIXEL_HALF, .compression = PRT_EXR_PIZ}, 3},
        {"rgb-dwaa-half.exr", {.pixel_type = PRT_EXR_PIXEL_HALF, .compression = PRT_EXR_DWAA}, 3},
        {"rgb-rle.exr", {.compression = PRT_EXR_RLE}, 3},
        {"rgb-pxr24.exr", {.compression = PRT_EXR_PXR24}, 3},
        {"rgb-b44-half.exr", {.pixel_type = PRT_EXR_PIXEL_HALF, .compression = PRT_EXR_B44}, 3},
        {"rgb-zips-uint.exr", {.pixel_type = PRT_EXR_PIXEL_UINT, .compression = PRT_EXR_ZIPS}, 3},
        {"rgb-tiled.exr", {.compression = PRT_EXR_ZIP, .tile_width = 2, .tile_height = 2}, 3},
        {"rgb-origin.exr", {.compression = PRT_EXR_NONE, .origin_x = -2, .origin_y = 7}, 3},
        {"y-zip.exr", {.compression = PRT_EXR_ZIP}, 1},
    };
    for (size_t i = 0; i < sizeof v / sizeof *v; i++) {
        char path[4096];
        prt_err_t err = {0};
        seed_path(path, sizeof path, "exr", v[i].file);
        const float *const *planes = v[i].n == 3 ? rgb : rgb + 1;
        if (prt_exr_write_ex(path, W, H, v[i].n, v[i].n == 3 ? names : y_name, planes, &v[i].o,
                             &err) != PRT_OK)
            die("%s", err.msg);
    }
}

/* ---- Radiance RGBE: a flat 3x2 file and a run-length encoded 9x2 one. */
static void rgbe_seeds(void)
{
    static const char head[] = "#?RADIANCE\n# a comment\nFORMAT=32-bit_rle_rgbe\nEXPOSURE=1\n\n";
    uint8_t buf[512];
    size_t n = (size_t)snprintf((char *)buf, sizeof buf, "%s-Y 2 +X 3\n", head);
    for (int i = 0; i < 6; i++) {
        uint8_t px[4] = {(uint8_t)(40 * i), 128, (uint8_t)(255 - i), (uint8_t)(i ? 128 + i : 0)};
        memcpy(buf + n, px, 4);
        n += 4;
    }
    write_seed("rgbe", "flat.hdr", buf, n);

    n = (size_t)snprintf((char *)buf, sizeof buf, "%s+Y 2 +X 9\n", head);
    for (int y = 0; y < 2; y++) {
        static const uint8_t marker[4] = {2, 2, 0, 9};
        memcpy(buf + n, marker, 4);
        n += 4;
        for (int c = 0; c < 4; c++) {
            /* a run of 5, then 4 literal bytes */
            uint8_t comp[7] = {128 + 5, (uint8_t)(c == 3 ? 130 : 60 + y), 4, 1, 2, 3,
                               (uint8_t)(c == 3 ? 129 : 4)};
            memcpy(buf + n, comp, sizeof comp);
            n += sizeof comp;
        }
    }
    write_seed("rgbe", "rle.hdr", buf, n);
}

/* ---- PFM: RGB little-endian 3x2 and grey big-endian 2x2. */
static void pfm_seeds(void)
{
    uint8_t buf[256];
    size_t n = (size_t)snprintf((char *)buf, sizeof buf, "PF\n3 2\n-1.0\n");
    for (int i = 0; i < 18; i++) {
        float v = (float)i * 0.5f - 2.0f;
        uint32_t u;
        memcpy(&u, &v, 4);
        for (int k = 0; k < 4; k++) buf[n++] = (uint8_t)(u >> (8 * k));
    }
    write_seed("pfm", "rgb-le.pfm", buf, n);
    n = (size_t)snprintf((char *)buf, sizeof buf, "Pf\n2 2\n1.0\n");
    for (int i = 0; i < 4; i++) {
        float v = 1e-3f * (float)(i + 1);
        uint32_t u;
        memcpy(&u, &v, 4);
        for (int k = 3; k >= 0; k--) buf[n++] = (uint8_t)(u >> (8 * k));
    }
    write_seed("pfm", "grey-be.pfm", buf, n);
}

/* ---- PNG: a 4x3 RGB image from the project's writer. */
static void png_seeds(void)
{
    uint8_t rgb[4 * 3 * 3];
    for (size_t i = 0; i < sizeof rgb; i++) rgb[i] = (uint8_t)(i * 37);
    char path[4096];
    prt_err_t err = {0};
    if (prt_png_write_rgb8(seed_path(path, sizeof path, "png", "rgb.png"), 4, 3, rgb, &err) !=
        PRT_OK)
        die("%s", err.msg);
}

/* ---- Protocol: one message of each type and job kind, framed as fuzz_proto.c reads it. */
static void write_message(const char *name, const prt_buf_t *buf)
{
    prt_frame_t f[PRT_PROTO_MAX_FRAMES];
    size_t count = prt_buf_frames(buf, f);
    size_t total = 1 + 4 * (count - 1);
    for (size_t i = 0; i < count; i++) total += f[i].len;
    uint8_t *out = malloc(total);
    if (!out) die("out of memory");
    size_t at = 0;
    out[at++] = (uint8_t)(count - 1);
    for (size_t i = 0; i + 1 < count; i++)
        for (int k = 0; k < 4; k++) out[at++] = (uint8_t)(f[i].len >> (8 * k));
    for (size_t i = 0; i < count; i++) {
        if (f[i].len) memcpy(out + at, f[i].data, f[i].len);
        at += f[i].len;
    }
    write_seed("proto", name, out, total);
    free(out);
}

/* A scene of one triangle in the z = 0 plane and two directions. */
static float tri_pos[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
static float tri_nrm[9] = {0, 0, 1, 0, 0, 1, 0, 0, 1};
static uint32_t tri_idx[3] = {0, 1, 2};
static double two_dirs[6] = {0, 0, 1, 0, 0, -1};
static double two_weights[2] = {6.283185307179586, 6.283185307179586};

static prt_msg_scene_t seed_scene(void)
{
    prt_msg_scene_t s = {.vertex_count = 3, .triangle_count = 1, .dir_count = 2, .degree = 2,
                         .eps = 1e-3f, .positions = tri_pos, .normals = tri_nrm,
                         .triangles = tri_idx, .dirs = two_dirs, .weights = two_weights};
    snprintf(s.accel, sizeof s.accel, "grid");
    return s;
}

static prt_msg_job_t seed_tile_job(uint16_t kind)
{
    prt_msg_job_t j = {.job_id = 9, .kind = kind, .tile = {.x0 = 2, .y0 = 1, .w = 2, .h = 1},
                       .camera = {.eye = {0.2, 0.3, 4}, .look_at = {0.2, 0.3, 0},
                                  .up = {0, 1, 0}, .fov_y_deg = 30, .width = 8, .height = 4}};
    memset(j.scene_hash, 0xa5, sizeof j.scene_hash);
    if (kind == PRT_JOB_REFERENCE_TILE) {
        j.spp = 4;
        j.sampler = 1;
        j.shininess = 8;
        j.seed = 12345;
        memset(j.env_hash, 0x5a, sizeof j.env_hash);
    }
    return j;
}

static prt_rc_t encode_jobs(prt_buf_t *buf, prt_err_t *err)
{
    static const uint64_t bits[2] = {0x5, 0xfffffffffull};
    prt_msg_job_t occl = {.job_id = 3, .kind = PRT_JOB_OCCLUSION, .vertex_begin = 0,
                          .vertex_end = 3};
    memset(occl.scene_hash, 0xa5, sizeof occl.scene_hash);
    prt_msg_job_t coeffs = occl;
    coeffs.kind = PRT_JOB_COEFFS;
    coeffs.vertex_end = 2;
    coeffs.bits = (const uint8_t *)bits;
    coeffs.bits_len = sizeof bits;
    static const uint8_t vertices[12] = {2, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0};
    prt_msg_job_t list = occl;
    list.kind = PRT_JOB_OCCLUSION_LIST;
    list.vertices = vertices;
    list.vertices_len = sizeof vertices;
    prt_msg_job_t trace = seed_tile_job(PRT_JOB_TRACE_TILE);
    prt_msg_job_t ref = seed_tile_job(PRT_JOB_REFERENCE_TILE);
    const struct { const char *name; const prt_msg_job_t *job; } jobs[] = {
        {"job-occlusion", &occl}, {"job-coeffs", &coeffs}, {"job-occlusion-list", &list},
        {"job-trace", &trace}, {"job-reference", &ref}};
    for (size_t i = 0; i < sizeof jobs / sizeof *jobs; i++) {
        prt_rc_t rc = prt_proto_encode_job(buf, jobs[i].job, err);
        if (rc != PRT_OK) return rc;
        write_message(jobs[i].name, buf);
    }
    return PRT_OK;
}

static prt_rc_t encode_results(prt_buf_t *buf, prt_err_t *err)
{
    static const uint8_t bits[16] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16};
    static const uint8_t coeffs[8] = {0, 0, 128, 63, 0, 0, 0, 191};
    static const uint8_t pixels[2 * PRT_PROTO_TRACE_PIXEL_SIZE] = {7, 0, 0, 0, 1, 2, 3};
    static const uint8_t ref_px[PRT_PROTO_REFERENCE_PIXEL_SIZE] = {0, 0, 128, 62};
    const struct { const char *name; prt_msg_result_t r; } results[] = {
        {"result-occlusion", {.job_id = 3, .kind = PRT_JOB_OCCLUSION, .rays = 6,
                              .part_count = 2, .parts = {bits, coeffs},
                              .part_len = {sizeof bits, sizeof coeffs}}},
        {"result-occlusion-list", {.job_id = 5, .kind = PRT_JOB_OCCLUSION_LIST, .rays = 6,
                                   .part_count = 2, .parts = {bits, coeffs},
                                   .part_len = {sizeof bits, sizeof coeffs}}},
        {"result-coeffs", {.job_id = 4, .kind = PRT_JOB_COEFFS, .part_count = 1,
                           .parts = {coeffs}, .part_len = {sizeof coeffs}}},
        {"result-trace", {.job_id = 9, .kind = PRT_JOB_TRACE_TILE, .rays = 2,
                          .part_count = 1, .parts = {pixels}, .part_len = {sizeof pixels}}},
        {"result-reference", {.job_id = 10, .kind = PRT_JOB_REFERENCE_TILE, .rays = 4,
                              .part_count = 1, .parts = {ref_px}, .part_len = {sizeof ref_px}}},
    };
    for (size_t i = 0; i < sizeof results / sizeof *results; i++) {
        prt_msg_result_t r = results[i].r;
        memset(r.scene_hash, 0xa5, sizeof r.scene_hash);
        prt_rc_t rc = prt_proto_encode_result(buf, &r, err);
        if (rc != PRT_OK) return rc;
        write_message(results[i].name, buf);
    }
    return PRT_OK;
}

static prt_rc_t encode_others(prt_buf_t *buf, prt_err_t *err)
{
    prt_msg_ready_t ready = {.threads = 2, .credit = 4, .pid = 4242};
    snprintf(ready.hostname, sizeof ready.hostname, "node-1.example");
    prt_msg_scene_t scene = seed_scene();
    static float px[2 * 1 * 3] = {0.5f, 1, 2, 0, 0.25f, 8};
    static float probe[2 * 2 * 3] = {1, 1, 1, 2, 2, 2, 3, 3, 3, 4, 4, 4};
    prt_msg_envmap_t latlong = {.width = 2, .height = 1, .mapping = PRT_PROTO_ENV_LATLONG,
                                .ypr_deg = {90, 0, -5}, .pixels = px};
    prt_msg_envmap_t probe_map = {.width = 2, .height = 2, .mapping = PRT_PROTO_ENV_PROBE,
                                  .pixels = probe};
    prt_msg_error_t error = {.job_id = 3, .code = PRT_ERR_NUMERIC};
    snprintf(error.message, sizeof error.message, "job 3: vertex 2 has a NaN normal");
    prt_rc_t rc;
    if ((rc = prt_proto_encode_ready(buf, &ready, err)) != PRT_OK) return rc;
    write_message("ready", buf);
    if ((rc = prt_proto_encode_scene(buf, &scene, err)) != PRT_OK) return rc;
    write_message("scene", buf);
    if ((rc = prt_proto_encode_envmap(buf, &latlong, err)) != PRT_OK) return rc;
    write_message("envmap-latlong", buf);
    if ((rc = prt_proto_encode_envmap(buf, &probe_map, err)) != PRT_OK) return rc;
    write_message("envmap-probe", buf);
    if ((rc = prt_proto_encode_error(buf, &error, err)) != PRT_OK) return rc;
    write_message("error", buf);
    if ((rc = prt_proto_encode_heartbeat(buf, err)) != PRT_OK) return rc;
    write_message("heartbeat", buf);
    if ((rc = prt_proto_encode_stop(buf, err)) != PRT_OK) return rc;
    write_message("stop", buf);
    return PRT_OK;
}

static void proto_seeds(void)
{
    prt_buf_t buf = {0};
    prt_err_t err = {0};
    if (encode_others(&buf, &err) != PRT_OK || encode_jobs(&buf, &err) != PRT_OK ||
        encode_results(&buf, &err) != PRT_OK)
        die("%s", err.msg);
    prt_buf_free(&buf);
}

/* ---- Cache: two artifacts (one complete, one with a chunk missing), written by the cache,
 * then rewritten by SQLite itself as one small file (rollback journal, 512-byte pages) so
 * that a read-only open needs no -wal or -shm beside it. */
static void cache_fill(const char *path)
{
    prt_cache_t *c = NULL;
    prt_err_t err = {0};
    if (prt_cache_open(path, PRT_CACHE_CREATE, &c, &err) != PRT_OK) die("%s", err.msg);
    uint8_t key_a[PRT_CACHE_KEY_SIZE], key_b[PRT_CACHE_KEY_SIZE];
    memset(key_a, 0x11, sizeof key_a);
    memset(key_b, 0x22, sizeof key_b);
    static const char text[] = "occlusion bits of vertices 0..63";
    static const uint8_t small[3] = {1, 2, 3};
    prt_cache_chunk_t a[2] = {{0, text, sizeof text}, {1, small, sizeof small}};
    prt_cache_chunk_t b[1] = {{2, small, sizeof small}};
    prt_cache_batch_t batches[2] = {{key_a, a, 2}, {key_b, b, 1}};
    if (prt_cache_artifact_put(c, key_a, "occlusion", "degree=2 dirs=2", 2, NULL) != PRT_OK ||
        prt_cache_artifact_put(c, key_b, "transfer", "", 3, NULL) != PRT_OK ||
        prt_cache_put_batch(c, batches, 2, NULL) != PRT_OK)
        die("%s: %s", path, prt_cache_errmsg(c));
    prt_cache_close(&c);
}

/* A tetrahedron as the commands store a mesh (coordinator/mesh_store.h), key 0x33... */
static void mesh_fill(const char *path)
{
    static const float p[12] = {1, 1, 1, 1, -1, -1, -1, 1, -1, -1, -1, 1};
    static const uint32_t t[12] = {0, 1, 2, 0, 3, 1, 0, 2, 3, 1, 3, 2};
    prt_cache_t *c = NULL;
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    uint8_t key[PRT_CACHE_KEY_SIZE];
    memset(key, 0x33, sizeof key);
    if (prt_cache_open(path, PRT_CACHE_CREATE, &c, &err) != PRT_OK ||
        prt_mesh_from_arrays("tetrahedron", p, 4, t, 4, NULL, &m, &err) != PRT_OK ||
        mesh_store_put(c, key, "mesh=tetrahedron", m, &err) != PRT_OK)
        die("%s: %s", path, err.msg);
    prt_mesh_destroy(&m);
    prt_cache_close(&c);
}

static void cache_seed(const char *name, void (*fill)(const char *path))
{
    char path[4096];
    seed_path(path, sizeof path, "cache", name);
    unlink(path);
    fill(path);
    sqlite3 *db = NULL;
    if (sqlite3_open(path, &db) != SQLITE_OK ||
        sqlite3_exec(db, "PRAGMA journal_mode = DELETE; PRAGMA page_size = 512; VACUUM", NULL,
                     NULL, NULL) != SQLITE_OK)
        die("%s: cannot rewrite: %s", path, sqlite3_errmsg(db));
    sqlite3_close(db);
}

static void cache_seeds(void)
{
    cache_seed("two-artifacts.db", cache_fill);
    cache_seed("mesh.db", mesh_fill);
}

int main(int argc, char **argv)
{
    if (argc != 2) die("usage: fuzz-seeds DIR");
    out_dir = argv[1];
    if (mkdir(out_dir, 0777) != 0 && errno != EEXIST) die("%s: %s", out_dir, strerror(errno));
    exr_seeds();
    rgbe_seeds();
    pfm_seeds();
    png_seeds();
    proto_seeds();
    cache_seeds();
    return 0;
}
