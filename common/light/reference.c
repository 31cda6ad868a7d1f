/* reference.c: the reference renderer (reference.h).
 *
 * Estimator, at a hit with shading normal n and mirror direction r: for each sample
 * k < spp three directions are drawn, one from each strategy,
 *     w_e from the environment (envsample.h),       density p_e,
 *     w_c from the cosine lobe about n,              density p_c = max(0, w . n) / pi,
 *     w_s from the Phong lobe about r,               density p_s = (s+1)/(2 pi) max(0, w . r)^s,
 * and, with the balance heuristic and spp samples of each strategy,
 *     diffuse  = 1/spp sum_k [ f_d(w_e) / (p_e + p_c)(w_e) + f_d(w_c) / (p_e + p_c)(w_c) ],
 *     specular = 1/spp sum_k [ f_s(w_e) / (p_e + p_s)(w_e) + f_s(w_s) / (p_e + p_s)(w_s) ],
 * f_d = E V max(0, w . n), f_s = E V max(0, w . r)^s (per channel; the pdfs are scalars).
 * The environment sample is shared by the two layers: 3 spp directions and at most 3 spp
 * shadow rays a pixel (a direction on or below the tangent plane, or carrying no light, casts
 * none). Shadow rays leave p + eps n (n the shading normal, as the occlusion bake offsets
 * along the vertex normal), tnear 0, unbounded, cast as fans (prt_accel_occluded_fan).
 *
 * Random numbers: u = mix(mix(mix(seed) ^ pixel) ^ (6 k + d)) for dimension d < 6 (env 0,1;
 * cosine 2,3; Phong 4,5), mix the SplitMix64 finaliser, 53 bits to [0, 1). With
 * PRT_REFERENCE_OWEN_SOBOL each strategy's pair is instead point k of Sobol's first two
 * dimensions, each Owen-scrambled (a random flip a node of the binary tree of its first
 * ceil(log2 spp) bits, random bits below) with a key of its own from the pixel's stream: every
 * point is uniform (unbiased), the spp points of a strategy are stratified, and the three
 * strategies' sums are independent; the map's pair is drawn by inversion
 * (prt_envsample_draw_inverse), which keeps the stratification. Sums are in double in sample order, so a pixel's bits
 * depend only on its inputs. */
#include "reference.h"

#include "parallel.h"
#include "rng.h"

#include <math.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>

static const double PI = 3.14159265358979323846;

#define REF_MAX_THREADS 64
#define REF_CHUNK 128 /* samples k a fan batch (3 directions each) */


/* An orthonormal basis (t, b) completing unit z (Duff et al. 2017). */
static void onb(const double z[3], double t[3], double b[3])
{
    double sign = copysign(1.0, z[2]);
    double a = -1.0 / (sign + z[2]);
    double c = z[0] * z[1] * a;
    t[0] = 1 + sign * z[0] * z[0] * a, t[1] = sign * c, t[2] = -sign * z[0];
    b[0] = c, b[1] = sign + z[1] * z[1] * a, b[2] = -z[1];
}

static double dot3(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

typedef struct ref_shared {
    const prt_mesh_t *mesh;
    const prt_accel_t *accel;
    const prt_envmap_t *env;
    const prt_envsample_t *sampler;
    const prt_reference_params_t *params;
    const prt_tile_t *tile;
    const prt_trace_pixel_t *pixels;
    float *out;
    atomic_uint next_row; /* next tile row to take */
    atomic_int failed;    /* an allocation failed */
} ref_shared_t;

/* A drawn direction waiting for its light: its map record is being fetched meanwhile. */
typedef struct ref_candidate {
    double w[3]; /* the direction */
    double pe;   /* its environment density, -1 if not known yet */
    size_t cell; /* prt_envsample_locate's */
    int strat;   /* its strategy */
} ref_candidate_t;

/* Per-thread scratch: REF_CHUNK * 3 candidate directions. */
typedef struct ref_scratch {
    float *dirs;     /* 3 floats a candidate, those cast */
    double *cd;      /* 3 a candidate: diffuse contribution per channel (before V) */
    double *cs;      /* 3 a candidate: specular contribution per channel (before V) */
    uint8_t *occ;    /* fan result */
    ref_candidate_t *cand; /* the candidates above the horizon, in draw order */
} ref_scratch_t;

/* What a pixel's samples share: the hit's frame and the lobes' constants. */
typedef struct ref_frame {
    double n[3];         /* unit shading normal (interpolated; the face's when that vanishes) */
    double r[3];         /* unit mirror direction of the view ray about n */
    double nt[3], nb[3]; /* the basis completing n */
    double rt[3], rb[3]; /* the basis completing r */
    float org[3];        /* the shadow rays' origin, p + eps n */
    double s;            /* the Phong exponent (shininess) */
    double ps_norm;      /* (s + 1) / (2 pi): the Phong density's factor */
    double inv_s1;       /* 1 / (s + 1): the exponent that draws cos from the Phong lobe */
} ref_frame_t;

/* The unit shading normal at barycentrics (b0, b1, b2) of the triangle P0 P1 P2 with vertex
 * normals N0 N1 N2: interpolated, or the face normal where that vanishes (+z for a
 * degenerate face). This function can't fail. */
static void shading_normal(const float *P0, const float *P1, const float *P2, const float *N0,
                           const float *N1, const float *N2, double b0, double b1, double b2,
                           double n[3])
{
    for (int i = 0; i < 3; i++) n[i] = b0 * N0[i] + b1 * N1[i] + b2 * N2[i];
    double nl = sqrt(dot3(n, n));
    if (nl < 1e-12) {
        double e1[3], e2[3];
        for (int i = 0; i < 3; i++) e1[i] = P1[i] - P0[i], e2[i] = P2[i] - P0[i];
        n[0] = e1[1] * e2[2] - e1[2] * e2[1];
        n[1] = e1[2] * e2[0] - e1[0] * e2[2];
        n[2] = e1[0] * e2[1] - e1[1] * e2[0];
        nl = sqrt(dot3(n, n));
        if (!(nl > 0)) n[0] = n[1] = 0, n[2] = 1, nl = 1;
    }
    for (int i = 0; i < 3; i++) n[i] /= nl;
}

/* The frame of the hit px: point, normal, mirror direction, their bases, the shadow rays'
 * origin and the lobes' constants. This function can't fail. */
static void hit_frame(const ref_shared_t *sh, const prt_trace_pixel_t *px, ref_frame_t *f)
{
    const prt_mesh_t *m = sh->mesh;
    const uint32_t *tri = m->triangles + 3 * (size_t)px->triangle;
    const float *P0 = m->positions + 3 * (size_t)tri[0], *P1 = m->positions + 3 * (size_t)tri[1],
                *P2 = m->positions + 3 * (size_t)tri[2];
    const float *N0 = m->normals + 3 * (size_t)tri[0], *N1 = m->normals + 3 * (size_t)tri[1],
                *N2 = m->normals + 3 * (size_t)tri[2];
    double b1 = px->u, b2 = px->v, b0 = 1 - b1 - b2;
    double p[3], d[3];
    double *n = f->n, *r = f->r;
    for (int i = 0; i < 3; i++) {
        p[i] = b0 * P0[i] + b1 * P1[i] + b2 * P2[i];
        d[i] = px->dir[i];
    }
    shading_normal(P0, P1, P2, N0, N1, N2, b0, b1, b2, n);
    double dl = sqrt(dot3(d, d));
    if (dl > 0)
        for (int i = 0; i < 3; i++) d[i] /= dl;
    double dn = dot3(d, n);
    for (int i = 0; i < 3; i++) r[i] = d[i] - 2 * dn * n[i];
    double rl = sqrt(dot3(r, r));
    if (rl > 0)
        for (int i = 0; i < 3; i++) r[i] /= rl;

    f->s = sh->params->shininess;
    f->ps_norm = (f->s + 1) / (2 * PI);
    f->inv_s1 = 1 / (f->s + 1);
    onb(n, f->nt, f->nb);
    onb(r, f->rt, f->rb);
    const float eps = sh->params->eps;
    f->org[0] = (float)(p[0] + eps * n[0]);
    f->org[1] = (float)(p[1] + eps * n[1]);
    f->org[2] = (float)(p[2] + eps * n[2]);
}

/* The direction w of strategy strat (0: the environment, 1: the cosine lobe about n, 2: the
 * Phong lobe about r) from the sample's numbers u, and *pe its environment density (-1 for a
 * lobe's direction: looked up only when needed). This function can't fail. */
static void draw_strategy(const ref_shared_t *sh, const ref_frame_t *f, int strat,
                          const double u[6], double w[3], double *pe)
{
    if (strat == 0) {
        if (sh->params->sampler == PRT_REFERENCE_OWEN_SOBOL)
            prt_envsample_draw_inverse(sh->sampler, u[0], u[1], w, pe);
        else
            prt_envsample_draw(sh->sampler, u[0], u[1], w, pe);
        return;
    }
    double ct, phi = 2 * PI * u[2 * strat + 1];
    const double *az, *ax, *ay;
    if (strat == 1) {
        ct = sqrt(1 - u[2]); /* 1 - u in (0, 1]: never exactly the horizon */
        az = f->n, ax = f->nt, ay = f->nb;
    } else {
        ct = pow(1 - u[4], f->inv_s1);
        az = f->r, ax = f->rt, ay = f->rb;
    }
    double st = sqrt(fmax(0.0, 1 - ct * ct));
    double cp = st * cos(phi), sp = st * sin(phi);
    for (int i = 0; i < 3; i++) w[i] = cp * ax[i] + sp * ay[i] + ct * az[i];
    *pe = -1; /* looked up by the caller, only when needed */
}

/* Weighs candidate c (above the horizon) and, when it carries light, writes its diffuse and
 * specular contributions and its direction to slot m of the scratch and returns 1; else
 * returns 0. This function can't fail. */
static int weigh_candidate(const ref_shared_t *sh, const ref_frame_t *f,
                           const ref_candidate_t *c, ref_scratch_t *sc, size_t m)
{
    const double *w = c->w;
    const int strat = c->strat;
    double pe = c->pe;
    double cn = dot3(w, f->n);
    if (!(cn > 0)) return 0;
    double cr = dot3(w, f->r);
    double fd = 0, fs = 0;
    double lobe = cr > 0 ? pow(cr, f->s) : 0;
    if (strat == 2 && !(lobe > 0)) return 0;
    float rgb[3];
    double pl = prt_envsample_lookup_at(sh->sampler, c->cell, w, rgb);
    if (pe < 0) pe = pl;
    if (strat != 2) fd = cn / (pe + cn / PI);
    if (strat != 1 && lobe > 0) fs = lobe / (pe + f->ps_norm * lobe);
    if (!(fd > 0) && !(fs > 0)) return 0;
    if (rgb[0] == 0 && rgb[1] == 0 && rgb[2] == 0) return 0;
    for (int c = 0; c < 3; c++) {
        sc->cd[3 * m + c] = fd * rgb[c];
        sc->cs[3 * m + c] = fs * rgb[c];
    }
    for (int i = 0; i < 3; i++) sc->dirs[3 * m + i] = (float)w[i];
    return 1;
}

/* Point k of Sobol's first dimension (the van der Corput sequence: k's bits reversed) and of
 * its second (generator columns v_0 = 2^31, v_j = v_(j-1) ^ (v_(j-1) >> 1)), as 32-bit
 * fractions. These functions can't fail. */
static uint32_t sobol_dim0(uint32_t k)
{
    uint32_t x = 0;
    for (int j = 0; j < 32; j++, k >>= 1) x |= (k & 1u) << (31 - j);
    return x;
}

static uint32_t sobol_dim1(uint32_t k)
{
    uint32_t x = 0;
    for (uint32_t v = 0x80000000u; k; k >>= 1, v ^= v >> 1)
        if (k & 1u) x ^= v;
    return x;
}

/* The Owen scramble under key of the 32-bit fraction x, as a 53-bit number in [0, 1): bit b <
 * depth (from the top) flips by a random bit of the node its b higher bits name; the bits
 * below depth are random bits of the node of the top depth (<= 32) bits. Can't fail. */
static double owen_u01(uint32_t x, uint64_t key, int depth)
{
    const uint64_t v = (uint64_t)x << 21;
    uint64_t flips = 0;
    for (int b = 0; b < depth; b++)
        flips |= (prt_mix64(key ^ ((uint64_t)b << 56) ^ (v >> (53 - b))) >> 63) << (52 - b);
    const uint64_t low = (1ull << (53 - depth)) - 1;
    uint64_t fill = prt_mix64(key ^ (63ull << 56) ^ (v >> (53 - depth))) & low;
    return (double)(((v ^ flips) & ~low) | fill) * (1.0 / 9007199254740992.0);
}

/* The six numbers of sample k (ref_frame's strategies' pairs) of the pixel whose stream is
 * base, by params' sampler; depth = ceil(log2 spp). This function can't fail. */
static void sample_numbers(prt_reference_sampler_t sampler, uint64_t base, int depth,
                           uint32_t k, double u[6])
{
    if (sampler == PRT_REFERENCE_RANDOM) {
        uint64_t kb = (uint64_t)k * 6;
        for (int j = 0; j < 6; j++) u[j] = prt_u01(prt_mix64(base ^ (kb + (uint64_t)j)));
        return;
    }
    const uint32_t x[2] = {sobol_dim0(k), sobol_dim1(k)};
    for (int j = 0; j < 6; j++)
        u[j] = owen_u01(x[j & 1], prt_mix64(base ^ (0x8000000000000000ull | (uint64_t)j)), depth);
}

/* Draws samples k0 .. k1-1 of the pixel whose random stream is base, three candidates each,
 * into the scratch; returns how many are to be cast. This function can't fail. */
static size_t draw_samples(const ref_shared_t *sh, const ref_frame_t *f, uint64_t base,
                           uint32_t k0, uint32_t k1, ref_scratch_t *sc)
{
    int depth = 0;
    while (depth < 32 && (1ull << depth) < sh->params->spp) depth++;
    /* All the directions first, each asking for its map record, then their light: the
     * records' memory reads overlap instead of waiting one after another. */
    size_t n = 0, m_cast = 0;
    for (uint32_t k = k0; k < k1; k++) {
        double u[6];
        sample_numbers(sh->params->sampler, base, depth, k, u);
        for (int strat = 0; strat < 3; strat++) {
            ref_candidate_t *c = sc->cand + n;
            draw_strategy(sh, f, strat, u, c->w, &c->pe);
            if (!(dot3(c->w, f->n) > 0)) continue; /* below the horizon: no light */
            c->strat = strat;
            c->cell = prt_envsample_locate(sh->sampler, c->w);
            n++;
        }
    }
    for (size_t j = 0; j < n; j++) m_cast += (size_t)weigh_candidate(sh, f, sc->cand + j, sc, m_cast);
    return m_cast;
}

static void shade_pixel(const ref_shared_t *sh, ref_scratch_t *sc, uint64_t pix,
                        const prt_trace_pixel_t *px, float out[6])
{
    ref_frame_t f;
    hit_frame(sh, px, &f);
    const uint64_t base = prt_mix64(prt_mix64(sh->params->seed) ^ pix);
    const uint32_t spp = sh->params->spp;
    double accd[3] = {0, 0, 0}, accs[3] = {0, 0, 0};

    for (uint32_t k0 = 0; k0 < spp; k0 += REF_CHUNK) {
        uint32_t k1 = spp - k0 < REF_CHUNK ? spp : k0 + REF_CHUNK;
        size_t m_cast = draw_samples(sh, &f, base, k0, k1, sc);
        if (m_cast == 0) continue;
        prt_accel_occluded_fan(sh->accel, f.org, 0.0f, INFINITY, sc->dirs, m_cast, sc->occ);
        for (size_t j = 0; j < m_cast; j++) {
            if (sc->occ[j]) continue;
            for (int c = 0; c < 3; c++) {
                accd[c] += sc->cd[3 * j + c];
                accs[c] += sc->cs[3 * j + c];
            }
        }
    }
    for (int c = 0; c < 3; c++) {
        out[c] = (float)(accd[c] / spp);
        out[3 + c] = (float)(accs[c] / spp);
    }
}

static void *ref_worker(void *arg);

/* One slot of the fan-out (parallel.h): a worker on the shared row counter. */
static void ref_slot(void *ctx, size_t begin, size_t end, int slot)
{
    (void)begin, (void)end, (void)slot;
    ref_worker(ctx);
}

static void *ref_worker(void *arg)
{
    ref_shared_t *sh = arg;
    ref_scratch_t sc;
    const size_t cap = 3 * (size_t)REF_CHUNK;
    sc.dirs = malloc(3 * cap * sizeof *sc.dirs);
    sc.cd = malloc(3 * cap * sizeof *sc.cd);
    sc.cs = malloc(3 * cap * sizeof *sc.cs);
    sc.occ = malloc(cap);
    sc.cand = malloc(cap * sizeof *sc.cand);
    if (!sc.dirs || !sc.cd || !sc.cs || !sc.occ || !sc.cand) {
        atomic_store(&sh->failed, 1);
        goto done;
    }
    const prt_tile_t *t = sh->tile;
    for (;;) {
        unsigned row = atomic_fetch_add(&sh->next_row, 1u);
        if (row >= t->h || atomic_load_explicit(&sh->failed, memory_order_relaxed)) break;
        for (uint32_t x = 0; x < t->w; x++) {
            size_t i = (size_t)row * t->w + x;
            const prt_trace_pixel_t *px = sh->pixels + i;
            float *o = sh->out + 6 * i;
            if (px->triangle == PRT_NO_HIT) {
                memset(o, 0, 6 * sizeof *o);
                continue;
            }
            uint64_t pix = (uint64_t)(t->y0 + row) * sh->params->width + (t->x0 + x);
            shade_pixel(sh, &sc, pix, px, o);
        }
    }
done:
    free(sc.dirs);
    free(sc.cd);
    free(sc.cs);
    free(sc.occ);
    free(sc.cand);
    return NULL;
}

prt_rc_t prt_reference_tile(const prt_mesh_t *mesh, const prt_accel_t *accel,
                            const prt_envmap_t *env, const prt_envsample_t *sampler,
                            const prt_reference_params_t *params, const prt_tile_t *tile,
                            const prt_trace_pixel_t *pixels, int threads, float *out,
                            prt_err_t *err)
{
    if (!mesh || !accel || !env || !sampler || !params || !tile || !pixels || !out)
        return prt_err_set(err, PRT_ERR_ARG, "reference: NULL argument");
    if (prt_envsample_envmap(sampler) != env)
        return prt_err_set(err, PRT_ERR_ARG, "reference: the sampler was not built from env");
    if (params->sampler != PRT_REFERENCE_RANDOM && params->sampler != PRT_REFERENCE_OWEN_SOBOL)
        return prt_err_set(err, PRT_ERR_ARG, "reference: unknown sampler %d",
                           (int)params->sampler);
    if (params->spp < 1 || params->spp > PRT_REFERENCE_MAX_SPP)
        return prt_err_set(err, PRT_ERR_ARG, "reference: spp %u not in 1 .. %u", params->spp,
                           (unsigned)PRT_REFERENCE_MAX_SPP);
    if (!isfinite(params->shininess) || params->shininess < 0)
        return prt_err_set(err, PRT_ERR_ARG, "reference: shininess %g not finite and >= 0",
                           params->shininess);
    if (!isfinite(params->eps) || params->eps < 0)
        return prt_err_set(err, PRT_ERR_ARG, "reference: eps %g not finite and >= 0",
                           (double)params->eps);
    if (tile->w == 0 || tile->h == 0)
        return prt_err_set(err, PRT_ERR_ARG, "reference: empty tile %ux%u", tile->w, tile->h);
    if (params->width == 0 || (uint64_t)tile->x0 + tile->w > params->width)
        return prt_err_set(err, PRT_ERR_ARG,
                           "reference: tile columns %u .. %u outside the image width %u",
                           tile->x0, tile->x0 + tile->w, params->width);
    if (threads < 1)
        return prt_err_set(err, PRT_ERR_ARG, "reference: threads %d < 1", threads);
    if (!mesh->positions || !mesh->normals || !mesh->triangles)
        return prt_err_set(err, PRT_ERR_ARG, "reference: mesh without arrays");
    const size_t npx = (size_t)tile->w * tile->h;
    for (size_t i = 0; i < npx; i++) {
        const prt_trace_pixel_t *px = pixels + i;
        if (px->triangle == PRT_NO_HIT) continue;
        if (px->triangle >= mesh->triangle_count)
            return prt_err_set(err, PRT_ERR_ARG,
                               "reference: pixel %zu (%zu, %zu of the tile) names triangle %u "
                               "of a mesh of %zu",
                               i, i % tile->w, i / tile->w, px->triangle, mesh->triangle_count);
        if (!isfinite(px->u) || !isfinite(px->v) || !isfinite(px->t) || !isfinite(px->dir[0]) ||
            !isfinite(px->dir[1]) || !isfinite(px->dir[2]))
            return prt_err_set(err, PRT_ERR_ARG,
                               "reference: pixel %zu (%zu, %zu of the tile) holds a non-finite "
                               "value",
                               i, i % tile->w, i / tile->w);
    }

    ref_shared_t sh = {.mesh = mesh, .accel = accel, .env = env, .sampler = sampler,
                       .params = params, .tile = tile, .pixels = pixels, .out = out};
    atomic_init(&sh.next_row, 0u);
    atomic_init(&sh.failed, 0);
    /* Every slot takes rows from the shared counter until none is left. */
    int slots = prt_parallel_slots(threads > REF_MAX_THREADS ? REF_MAX_THREADS : threads, tile->h);
    prt_parallel_for(slots, (size_t)slots, ref_slot, &sh);
    if (atomic_load(&sh.failed))
        return prt_err_set(err, PRT_ERR_NOMEM, "reference: out of memory");
    return PRT_OK;
}

double prt_reference_relerr(const float *a, int a_stride, int a_off, const float *b, int layer,
                            const float *coverage, size_t P)
{
    double d2 = 0, b2 = 0;
    for (size_t i = 0; i < P; i++) {
        if (!(coverage[i] > 0.5f)) continue;
        for (int c = 0; c < 3; c++) {
            double x = a[(size_t)a_stride * i + (size_t)a_off + (size_t)c];
            double y = b[6 * i + 3 * (size_t)layer + (size_t)c];
            d2 += (x - y) * (x - y);
            b2 += y * y;
        }
    }
    return b2 > 0 ? sqrt(d2 / b2) : (d2 > 0 ? INFINITY : 0);
}

/* Two seeds' images each differ from the integral by independent noise of one variance, so
 * their difference has twice it. */
void prt_reference_noise(const float *r0, const float *r1, const float *coverage, size_t P,
                         double noise[2])
{
    for (int layer = 0; layer < 2; layer++)
        noise[layer] = prt_reference_relerr(r1, 6, 3 * layer, r0, layer, coverage, P) / sqrt(2.0);
}
