/* proto.h: the wire format between coordinator and workers: encoders into a growable buffer
 * of frames and decoders that validate every byte before use. Pure C over byte buffers (no
 * ZeroMQ). Decoders never read outside their frames nor allocate more than those justify, and
 * refuse anything out of range (PRT_ERR_PROTOCOL, one line; the output holds nothing to free);
 * encoders refuse the same (PRT_ERR_ARG). docs/protocol.md has every frame's layout. */
#ifndef PRT_PROTO_H
#define PRT_PROTO_H

#include "camera.h"
#include "degree.h"
#include "prt_error.h"

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define PRT_PROTO_VERSION 6              /* the protocol version this program speaks
                                            (docs/protocol.md has the history) */
#define PRT_PROTO_HEADER_SIZE 32         /* bytes in the header frame */
#define PRT_PROTO_MAX_FRAMES 16          /* most frames in a message, header included */
#define PRT_PROTO_HASH_SIZE 32           /* bytes in a scene hash (SHA-256) */
#define PRT_PROTO_MAX_VERTICES (1u << 28)  /* most vertices of a scene */
#define PRT_PROTO_MAX_TRIANGLES (1u << 29) /* most triangles of a scene */
#define PRT_PROTO_MAX_DIRECTIONS 1000000 /* most directions of a scene's set */
#define PRT_PROTO_MAX_THREADS 4096       /* most threads a worker announces */
#define PRT_PROTO_MAX_CREDIT 65536       /* most jobs a worker may hold */
#define PRT_PROTO_HOSTNAME_MAX 255       /* longest host name, bytes */
#define PRT_PROTO_TEXT_MAX 511           /* longest error message, bytes */
#define PRT_PROTO_ACCEL_MAX 31           /* longest acceleration backend name, bytes */
#define PRT_PROTO_MAX_PARTS 8            /* most data parts of a RESULT */
#define PRT_PROTO_MAX_IMAGE 65536        /* most columns / rows of an image; a tile lies
                                            inside [0, 65536)^2 */
#define PRT_PROTO_TRACE_PIXEL_SIZE 28    /* bytes of one pixel of a trace RESULT */
#define PRT_PROTO_REFERENCE_PIXEL_SIZE 24 /* bytes of one pixel of a reference RESULT */
#define PRT_PROTO_MAX_ENV_SIDE 32768     /* most columns / rows of an ENVMAP image */
#define PRT_PROTO_MAX_ENV_PIXELS (1u << 27) /* most pixels of an ENVMAP image */
#define PRT_PROTO_MAX_SHININESS 1e6      /* largest Phong exponent of a reference job */
#define PRT_PROTO_MAX_SPP 1048576        /* most samples a pixel of a reference job (the
                                            reference kernel's PRT_REFERENCE_MAX_SPP) */
#define PRT_PROTO_MAX_SAMPLER 1          /* the largest sampler of a reference job (the
                                            reference kernel's prt_reference_sampler_t) */
#define PRT_PROTO_ENV_LATLONG 0          /* ENVMAP mapping values (envmap.h's         */
#define PRT_PROTO_ENV_PROBE 1            /* PRT_ENV_LATLONG and PRT_ENV_PROBE)         */
#define PRT_PROTO_MAX_JOB_BITS (64u << 20) /* most bytes of occlusion bits a COEFFS job carries */

/* Message types, with their wire values. */
typedef enum prt_msg_type {
    PRT_MSG_READY = 1,     /* worker -> coordinator: I am here, this many threads and credit */
    PRT_MSG_SCENE = 2,     /* coordinator -> worker: mesh, directions, settings */
    PRT_MSG_JOB = 3,       /* coordinator -> worker: compute this range */
    PRT_MSG_RESULT = 4,    /* worker -> coordinator: the bytes of a job */
    PRT_MSG_HEARTBEAT = 5, /* both ways: still alive */
    PRT_MSG_ERROR = 6,     /* both ways: a code and a message (a job failed, a refusal) */
    PRT_MSG_STOP = 7,      /* coordinator -> worker: exit */
    PRT_MSG_ENVMAP = 8     /* coordinator -> worker: an environment map (after SCENE, to workers
                              that run reference jobs) */
} prt_msg_type_t;

/* Job kinds, with their wire values. */
typedef enum prt_job_kind {
    PRT_JOB_OCCLUSION = 1,          /* a vertex range: occlusion bits and their coefficients
                                       (RESULT: 2 parts, bits and coefficients) */
    PRT_JOB_TRACE_TILE = 2,         /* an image tile: primary rays (RESULT: 1 part of
                                       w * h * PRT_PROTO_TRACE_PIXEL_SIZE bytes, below) */
                                    /* 3: unused (docs/protocol.md) */
    PRT_JOB_REFERENCE_TILE = 4,     /* an image tile: the reference renderer (reference.h) on
                                       an ENVMAP (RESULT: 1 part of w * h *
                                       PRT_PROTO_REFERENCE_PIXEL_SIZE bytes, below) */
    PRT_JOB_COEFFS = 5,             /* a vertex range and its occlusion bits (a second JOB
                                       frame): the coefficients only, no ray cast (RESULT: 1
                                       part) */
    PRT_JOB_OCCLUSION_LIST = 6      /* listed vertices (a second JOB frame): as OCCLUSION, a
                                       row a listed vertex in the list's order (RESULT: 2
                                       parts) */
} prt_job_kind_t;

/* One frame of a message: a view of bytes owned by someone else. */
typedef struct prt_frame {
    const void *data; /* its bytes (may be NULL when len is 0) */
    size_t len;       /* how many */
} prt_frame_t;

/* A growable buffer that encoders fill with a message's frames, back to back. Zero-initialise
 * it ({0}); an encoder replaces its content and keeps its memory for the next message;
 * release it with prt_buf_free. */
typedef struct prt_buf {
    uint8_t *data;                            /* the frames' bytes */
    size_t len;                               /* bytes used */
    size_t cap;                               /* bytes allocated */
    size_t frame_count;                       /* frames encoded */
    size_t frame_end[PRT_PROTO_MAX_FRAMES];   /* end offset in data of each frame */
} prt_buf_t;

/* Frees the buffer's memory and zeroes it. Safe twice. This function can't fail. */
void prt_buf_free(prt_buf_t *buf);

/* Fills frames[0 .. n-1] with views of the buffer's frames and returns n (frames must hold
 * PRT_PROTO_MAX_FRAMES). The views are valid until the buffer is next encoded into or freed.
 * This function can't fail. */
size_t prt_buf_frames(const prt_buf_t *buf, prt_frame_t frames[PRT_PROTO_MAX_FRAMES]);

/* The header frame, decoded. */
typedef struct prt_proto_header {
    uint16_t version;        /* protocol version of the sender */
    uint16_t type;           /* a prt_msg_type_t value */
    uint64_t job_id;         /* the job (JOB, RESULT, ERROR), else 0 */
    uint64_t payload_length; /* sum of the sizes of the frames after the header */
    uint16_t frame_count;    /* frames after the header */
    uint16_t flags;          /* reserved, 0 */
} prt_proto_header_t;

/* READY: a worker announces itself (its protocol version is the header's). */
typedef struct prt_msg_ready {
    uint32_t threads;                            /* compute threads, 1..PRT_PROTO_MAX_THREADS */
    uint32_t credit;                             /* most jobs it holds, 1..PRT_PROTO_MAX_CREDIT */
    uint32_t pid;                                /* its process id (for logs), any */
    char hostname[PRT_PROTO_HOSTNAME_MAX + 1];   /* 1..255 printable ASCII, NUL-terminated */
} prt_msg_ready_t;

/* SCENE: everything a worker needs to run jobs. Decoded arrays are malloc'd by the decoder
 * (prt_msg_clear frees them); for encoding they are the caller's. */
typedef struct prt_msg_scene {
    uint8_t scene_hash[PRT_PROTO_HASH_SIZE]; /* SHA-256 of the scene's wire bytes (decoded:
                                                verified; ignored by the encoder, which
                                                computes it: see prt_proto_scene_hash) */
    uint32_t vertex_count;                   /* 1..PRT_PROTO_MAX_VERTICES */
    uint32_t triangle_count;                 /* 1..PRT_PROTO_MAX_TRIANGLES */
    uint32_t dir_count;                      /* 1..PRT_PROTO_MAX_DIRECTIONS */
    uint16_t degree;                         /* SH degree L of the bake, 0..PRT_MAX_DEGREE:
                                                jobs compute coefficients to degree 2L */
    float eps;                               /* ray offset along the normal, finite, > 0 */
    char accel[PRT_PROTO_ACCEL_MAX + 1];     /* backend name: 1..31 of [a-z0-9_-], NUL-terminated */
    float *positions;                        /* 3 * vertex_count finite coordinates */
    float *normals;                          /* 3 * vertex_count, unit length within 1e-3 */
    uint32_t *triangles;                     /* 3 * triangle_count indices < vertex_count */
    double *dirs;                            /* 3 * dir_count, unit length within 1e-9 */
    double *weights;                         /* dir_count quadrature weights, finite, > 0 */
} prt_msg_scene_t;

/* A tile of an image: columns [x0, x0 + w), rows [y0, y0 + h). */
typedef struct prt_msg_tile {
    uint32_t x0; /* first column */
    uint32_t y0; /* first row */
    uint32_t w;  /* columns, >= 1, x0 + w <= PRT_PROTO_MAX_IMAGE */
    uint32_t h;  /* rows, >= 1, y0 + h <= PRT_PROTO_MAX_IMAGE */
} prt_msg_tile_t;

/* JOB: one unit of work on a scene. Fields a kind does not use are all zero (all bits: a
 * -0.0 is not zero here); encoder and decoder refuse anything else. */
typedef struct prt_msg_job {
    uint64_t job_id;                         /* the coordinator's id, != 0 */
    uint16_t kind;                           /* a prt_job_kind_t value */
    uint8_t scene_hash[PRT_PROTO_HASH_SIZE]; /* the scene it runs on */
    uint64_t vertex_begin;                   /* OCCLUSION, COEFFS: first vertex ... */
    uint64_t vertex_end;                     /* ... one past the last: begin < end <= 2^28
                                                (both 0 for a tile); OCCLUSION_LIST: the
                                                list's place in the coordinator's order,
                                                end - begin vertices */
    prt_msg_tile_t tile;                     /* TRACE_TILE, REFERENCE_TILE: the
                                                tile, inside [0, width) x [0, height) of the
                                                camera's image (zero else) */
    prt_camera_t camera;                     /* TRACE_TILE, REFERENCE_TILE: the
                                                camera: width and height
                                                1..PRT_PROTO_MAX_IMAGE, every double finite,
                                                fov_y_deg in (0, 180), accepted by
                                                prt_camera_frame (eye != look_at, up not
                                                parallel to the view); zero else */
    uint8_t env_hash[PRT_PROTO_HASH_SIZE];   /* REFERENCE_TILE: the ENVMAP it runs on (any
                                                bytes); zero else */
    uint32_t spp;                            /* REFERENCE_TILE: samples a pixel and layer,
                                                1..PRT_PROTO_MAX_SPP; 0 else */
    double shininess;                        /* REFERENCE_TILE: Phong exponent, finite,
                                                0..PRT_PROTO_MAX_SHININESS; zero bits else */
    uint64_t seed;                           /* REFERENCE_TILE: the random numbers' key, any;
                                                0 else */
    uint32_t sampler;                        /* REFERENCE_TILE: how samples are drawn, a
                                                prt_reference_sampler_t value (0 random,
                                                1 Owen-scrambled Sobol); 0 else */
    const uint8_t *bits;                     /* COEFFS: the range's occlusion bits, whole
                                                64-bit words a vertex (occlusion.h's layout,
                                                little-endian), the JOB's second frame:
                                                decoded, it points into that frame; NULL
                                                else */
    uint64_t bits_len;                       /* COEFFS: their bytes, a nonzero multiple of
                                                8 (end - begin), at most
                                                PRT_PROTO_MAX_JOB_BITS; 0 else */
    const uint8_t *vertices;                 /* OCCLUSION_LIST: end - begin vertex indices,
                                                each a little-endian u32 below
                                                PRT_PROTO_MAX_VERTICES, the JOB's second
                                                frame (decoded: points into it); NULL else */
    uint64_t vertices_len;                   /* OCCLUSION_LIST: their bytes, 4 (end - begin),
                                                at most PRT_PROTO_MAX_JOB_BITS; 0 else */
} prt_msg_job_t;

/* RESULT: the bytes a job produced, 1..PRT_PROTO_MAX_PARTS parts of one frame each; decoded
 * parts point into the received frames (valid as long as those are). The decoder checks each
 * kind's shape (TRACE_TILE: 1 part, a nonzero multiple of 28 bytes, rays = bytes / 28;
 * REFERENCE_TILE: 1 part, a nonzero multiple of 24), not the parts against the job: the
 * receiver does. docs/protocol.md has the pixel records. */
typedef struct prt_msg_result {
    uint64_t job_id;                         /* the job answered, != 0 */
    uint16_t kind;                           /* its prt_job_kind_t value */
    uint8_t scene_hash[PRT_PROTO_HASH_SIZE]; /* the scene it ran on */
    uint64_t rays;                           /* rays cast (for statistics) */
    uint16_t part_count;                     /* 1..PRT_PROTO_MAX_PARTS */
    const uint8_t *parts[PRT_PROTO_MAX_PARTS]; /* each part's bytes (NULL if empty) */
    uint64_t part_len[PRT_PROTO_MAX_PARTS];  /* each part's size */
} prt_msg_result_t;

/* ENVMAP: the environment map of reference jobs, an RGB float image and how its pixels map to
 * directions (envmap.h). Decoded pixels are malloc'd by the decoder (prt_msg_clear frees
 * them); for encoding they are the caller's. */
typedef struct prt_msg_envmap {
    uint8_t env_hash[PRT_PROTO_HASH_SIZE]; /* SHA-256 of the map's wire bytes (decoded:
                                              verified; ignored by the encoder, which computes
                                              it: see prt_proto_envmap_hash) */
    uint32_t width;                        /* 1..PRT_PROTO_MAX_ENV_SIDE */
    uint32_t height;                       /* 1..PRT_PROTO_MAX_ENV_SIDE, width * height <=
                                              PRT_PROTO_MAX_ENV_PIXELS */
    uint16_t mapping;                      /* a prt_env_mapping_t value (envmap.h): 0 latlong,
                                              1 probe (width == height) */
    double ypr_deg[3];                     /* the map's rotation, yaw, pitch, roll in degrees
                                              (prt_envmap_set_rotation), finite */
    float *pixels;                         /* width * height * 3 values, pixel (x, y) channel c
                                              at [(y * width + x) * 3 + c], row 0 at the top;
                                              each finite and >= 0 */
} prt_msg_envmap_t;

/* ERROR: a failure reported to the peer. */
typedef struct prt_msg_error {
    uint64_t job_id;                      /* the job that failed, 0 if none */
    uint32_t code;                        /* a prt_rc_t value, 1..255 */
    char message[PRT_PROTO_TEXT_MAX + 1]; /* 0..511 printable ASCII, NUL-terminated */
} prt_msg_error_t;

/* Any decoded message. */
typedef struct prt_msg {
    prt_msg_type_t type;         /* which member below is set (none for HEARTBEAT, STOP) */
    union {
        prt_msg_ready_t ready;   /* READY */
        prt_msg_scene_t scene;   /* SCENE (owns its arrays) */
        prt_msg_job_t job;       /* JOB */
        prt_msg_result_t result; /* RESULT (points into the frames) */
        prt_msg_error_t error;   /* ERROR */
        prt_msg_envmap_t envmap; /* ENVMAP (owns its pixels) */
    } u;
} prt_msg_t;

/* The name of a message type ("READY", ...), "unknown" for another value. Can't fail. */
const char *prt_proto_type_name(unsigned type);

/* The name of a job kind ("occlusion", "trace", "reference", "coeffs"), "unknown" for
 * another value. This function can't fail. */
const char *prt_proto_job_kind_name(unsigned kind);

/* Decodes a header frame. Returns PRT_OK, or PRT_ERR_PROTOCOL with a message: too short, bad
 * magic, another version ("protocol version 3, expected 4", with hdr->version and hdr->type
 * filled so the caller can log and answer), wrong size, unknown type, flags or reserved
 * bytes not 0, more frames than PRT_PROTO_MAX_FRAMES. */
prt_rc_t prt_proto_header_decode(const void *data, size_t len, prt_proto_header_t *hdr,
                                 prt_err_t *err);

/* Decodes and validates a whole message of count frames (header first) into *msg: the header,
 * the frame count and sizes, every count, range, index and text limit of the structs, the job
 * id (!= 0 for JOB and RESULT, 0 for READY, SCENE, ENVMAP, HEARTBEAT, STOP), reserved bytes,
 * a SCENE's or ENVMAP's hash. Returns PRT_OK (release *msg with prt_msg_clear), or
 * PRT_ERR_PROTOCOL with a message, or PRT_ERR_NOMEM; *msg then holds nothing to free. */
prt_rc_t prt_proto_decode(const prt_frame_t *frames, size_t count, prt_msg_t *msg,
                          prt_err_t *err);

/* Frees what a decoded message owns (a SCENE's arrays, an ENVMAP's pixels) and zeroes it.
 * Safe twice.
 * This function can't fail. */
void prt_msg_clear(prt_msg_t *msg);

/* Encoders: each replaces buf's content with the message's frames. They return PRT_OK,
 * PRT_ERR_ARG (with a message) for a field the decoder would refuse, or PRT_ERR_NOMEM; on
 * failure buf holds no frame. */

/* READY. Bytes of hostname outside printable ASCII are sent as '?' and a longer name is cut
 * at 255 bytes; an empty one is PRT_ERR_ARG. */
prt_rc_t prt_proto_encode_ready(prt_buf_t *buf, const prt_msg_ready_t *ready, prt_err_t *err);

/* SCENE: 7 frames (header, settings, positions, normals, triangles, directions, weights).
 * The scene hash is computed, not taken from scene->scene_hash. */
prt_rc_t prt_proto_encode_scene(prt_buf_t *buf, const prt_msg_scene_t *scene, prt_err_t *err);

/* The hash a SCENE encoding of scene carries (what JOBs on it must name). Returns PRT_OK,
 * PRT_ERR_ARG or PRT_ERR_NOMEM (it encodes the scene into a temporary buffer). */
prt_rc_t prt_proto_scene_hash(const prt_msg_scene_t *scene, uint8_t hash[PRT_PROTO_HASH_SIZE],
                              prt_err_t *err);

/* ENVMAP: 3 frames (header, settings, pixels). The hash is computed, not taken from
 * envmap->env_hash. */
prt_rc_t prt_proto_encode_envmap(prt_buf_t *buf, const prt_msg_envmap_t *envmap, prt_err_t *err);

/* The hash an ENVMAP encoding of envmap carries (what reference JOBs on it must name), without
 * encoding it (it streams the bytes through SHA-256). Returns PRT_OK or PRT_ERR_ARG. */
prt_rc_t prt_proto_envmap_hash(const prt_msg_envmap_t *envmap,
                               uint8_t hash[PRT_PROTO_HASH_SIZE], prt_err_t *err);

/* JOB: 2 frames (header, 200-byte payload), 3 for COEFFS (its bits after the payload) and
 * OCCLUSION_LIST (its vertices). */
prt_rc_t prt_proto_encode_job(prt_buf_t *buf, const prt_msg_job_t *job, prt_err_t *err);

/* RESULT: 2 + part_count frames. */
prt_rc_t prt_proto_encode_result(prt_buf_t *buf, const prt_msg_result_t *result, prt_err_t *err);

/* ERROR. Bytes of the message outside printable ASCII are sent as '?' and a longer message
 * is cut at PRT_PROTO_TEXT_MAX bytes. */
prt_rc_t prt_proto_encode_error(prt_buf_t *buf, const prt_msg_error_t *error, prt_err_t *err);

/* HEARTBEAT and STOP: a header alone. */
prt_rc_t prt_proto_encode_heartbeat(prt_buf_t *buf, prt_err_t *err);
prt_rc_t prt_proto_encode_stop(prt_buf_t *buf, prt_err_t *err);

#ifdef __cplusplus
}
#endif

#endif
