/* cmd_render.c: `prt-coordinator render`: bakes what the cache lacks and traces the image
 * through the farm (bake.h), then projects the environment, computes each vertex's light
 * L_v = A(e) c_v, shades the diffuse and specular layers, composites them and writes the
 * layered EXR and the tone-mapped PNG (METHOD.md section 7). The occlusion, its coefficients
 * (of this order or any higher one) and the trace come from the cache, so another environment, material or rotation of the
 * same mesh and camera traces and bakes nothing. */
#include "runtime.h"
#include "clock.h"
#include "commands.h"
#include "farm.h"
#include "image_opts.h"
#include "vertex_light.h"
#include "cli.h"
#include "env_load.h"

#include "cache.h"
#include "sh.h"
#include "camera.h"
#include "envmap.h"
#include "exr_io.h"
#include "npy_io.h"
#include "shade.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>


static void usage(FILE *out)
{
    fprintf(out,
            "usage: prt-coordinator render --mesh FILE --env FILE --out FILE.exr [options]\n"
            "\n"
            "Renders FILE lit by the environment map with self-shadowing: bakes the occlusion\n"
            "and its coefficients where the cache lacks them (a bake of a higher degree serves),\n"
            "traces the image through workers, shades diffuse and Phong specular layers from\n"
            "the vertices' light L_v = A(e) c_v and writes a layered\n"
            "EXR (R G B A, diffuse.R/G/B, specular.R/G/B, depth.Z, normal.X/Y/Z) and a PNG.\n"
            "Another --env, --env-rotate or material reuses bake and trace from the cache.\n"
            "\n"
            "%s"
            "  --vertex-diffuse F  also the diffuse layer at every vertex (its own light and\n"
            "                      normal: the image's value at a triangle's corner), a NumPy\n"
            "                      .npy of float32, shape (vertices, 3), RGB\n"
            "%s"
            "\n"
            "composite = kd * albedo * diffuse + ks * specular, where diffuse is the irradiance\n"
            "(integral of the shadowed light times the clamped cosine: pi under a unit sky) and\n"
            "specular the same with the Phong lobe about the mirror direction.\n"
            "The last line printed is always\n"
            "  render: width=W height=H stages_reused=LIST seconds=S\n",
            image_opts_usage(), bake_opts_usage());
}

/* The seconds of each stage of a render. */
typedef struct render_times {
    double env, load, farm, read, light, shade, write; /* the stages, in order */
} render_times_t;

/* The map of --env, turned, projected to degree L, and its relight matrix A(e). A bad map
 * fails here, before any baking. */
static prt_rc_t render_env(const image_opts_t *r, int L, prt_envmap_t **env,
                           prt_relight_t **relight, prt_err_t *err)
{
    double *coeffs = NULL;
    prt_rc_t rc = env_load(r->env_path, r->mapping, env, err);
    if (rc) return rc;
    prt_envmap_set_rotation(*env, r->rotate[0], r->rotate[1], r->rotate[2]);
    if (!(coeffs = malloc(3 * prt_sh_count(L) * sizeof *coeffs)))
        return prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
    if (!(rc = prt_envmap_project_auto(*env, L, coeffs, err)) &&
        !(*relight = prt_relight_new(L, coeffs, err)))
        rc = err->rc;
    free(coeffs);
    return rc;
}

/* The layers of the image from the trace and the vertex light, and their composite. */
static prt_rc_t render_shade(const image_opts_t *r, int L, const prt_mesh_t *mesh,
                             const prt_camera_t *cam, const float *light,
                             const prt_trace_pixel_t *pixels, const prt_envmap_t *env,
                             prt_shade_layers_t *lay, float *rgba, prt_err_t *err)
{
    prt_shade_ctx_t *ctx = prt_shade_ctx_new(L, r->shininess, err);
    prt_rc_t rc = ctx ? PRT_OK : err->rc;
    if (!rc) rc = prt_shade_layers_alloc(lay, cam->width, cam->height, err);
    if (!rc) rc = prt_shade_tile(ctx, mesh, light, pixels, (int)r->threads, lay, err);
    if (!rc) rc = image_composite(r, lay, pixels, env, rgba, err);
    prt_shade_ctx_destroy(&ctx);
    return rc;
}

/* The light of the vertices the image sees (seen->vertices) into *light (malloc'd), their
 * rows kept in the cache at keep when that pays (image_vertex_light). */
static prt_rc_t render_light(prt_cache_t *cache, image_keep_t *keep, const farm_plan_t *plan,
                             const prt_relight_t *relight, int threads,
                             const image_visible_t *seen, float **light, prt_err_t *err)
{
    size_t n = seen->mesh.vertex_count;
    if (!(*light = malloc((n + 1) * 3 * prt_sh_count(prt_relight_degree(relight)) * sizeof(float))))
        return prt_err_set(err, PRT_ERR_NOMEM, "out of memory for the light of %zu vertices", n);
    return image_vertex_light(cache, plan, relight, threads, seen->vertices, n, keep, *light, err);
}

/* What render reads after the farm: the trace, the part of the mesh it sees and that part's
 * light (bake_run_read's reader: run again if a chunk read corrupt). */
typedef struct render_read {
    const farm_plan_t *plan;
    const char *cache_path;
    const farm_trace_t *trace;
    const prt_camera_t *cam;
    const prt_relight_t *relight;
    int threads;
    prt_trace_pixel_t *pixels;  /* the trace, its triangles renumbered to seen's */
    image_visible_t seen;       /* the part of the mesh the image sees */
    float *light;               /* seen's vertex light */
    image_keep_t keep;          /* seen's rows kept in the cache */
    double read_s, light_s;     /* the stages' seconds */
} render_read_t;

static prt_rc_t render_read(void *ctx, prt_err_t *err)
{
    render_read_t *rr = ctx;
    prt_cache_t *cache = NULL;
    image_visible_free(&rr->seen);
    free(rr->light);
    rr->light = NULL;
    rr->keep = (image_keep_t){rr->cache_path, false, false};
    double t = prt_clock_s();
    size_t P = (size_t)rr->cam->width * rr->cam->height;
    prt_rc_t rc = prt_cache_open(rr->cache_path, PRT_CACHE_READONLY, &cache, err);
    if (!rc)
        rc = image_read_bands(cache, rr->trace->key, rr->cam, sizeof *rr->pixels, rr->pixels, err);
    if (!rc) rc = image_visible_make(rr->plan->mesh, rr->pixels, P, &rr->seen, err);
    rr->read_s = prt_clock_s() - t;
    if (!rc)
        rc = render_light(cache, &rr->keep, rr->plan, rr->relight, rr->threads, &rr->seen,
                          &rr->light, err);
    rr->light_s = prt_clock_s() - t - rr->read_s;
    prt_cache_close(&cache);
    return rc;
}

/* render's own option: --vertex-diffuse FILE (ctx: the path's slot). */
static int render_own(void *ctx, int argc, char **argv, int *i, prt_err_t *err)
{
    if (strcmp(argv[*i], "--vertex-diffuse")) return 0;
    return (*(const char **)ctx = cli_value(argc, argv, i, err)) ? 1 : -1;
}

/* The diffuse layer at every vertex, prt_shade_point at its light and normal, a group of
 * vertices at a time as the light walk hands them over. */
typedef struct vertex_diffuse {
    prt_shade_ctx_t *ctx;       /* degree L, shininess 1 */
    const prt_mesh_t *mesh;     /* the normals */
    size_t N;                   /* light coefficients a colour */
    float *dif;                 /* V x 3, filled */
} vertex_diffuse_t;

static prt_rc_t diffuse_group(void *ctx, uint64_t v0, size_t n, const float *light)
{
    vertex_diffuse_t *d = ctx;
    float spe[3];
    for (size_t i = 0; i < n; i++) {
        const float *nv = d->mesh->normals + 3 * (v0 + i);
        double nrm[3] = {nv[0], nv[1], nv[2]};
        prt_shade_point(d->ctx, light + i * 3 * d->N, nrm, nrm, d->dif + 3 * (v0 + i), spe);
    }
    return PRT_OK;
}

/* Writes the diffuse layer of every vertex to path (a second walk of the coefficients: the
 * image's own light holds only the vertices it sees). */
static prt_rc_t render_vertex_diffuse(const char *path, const char *cache_path, int threads,
                                      const farm_plan_t *plan, const prt_relight_t *relight,
                                      prt_err_t *err)
{
    size_t V = plan->mesh->vertex_count;
    prt_cache_t *cache = NULL;
    int L = prt_relight_degree(relight);
    vertex_diffuse_t d = {prt_shade_ctx_new(L, 1.0, err), plan->mesh, prt_sh_count(L),
                          malloc(V * 3 * sizeof(float))};
    prt_rc_t rc = d.ctx ? PRT_OK : err->rc;
    if (!rc && !d.dif) rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory for %zu vertices", V);
    if (!rc) rc = prt_cache_open(cache_path, PRT_CACHE_READONLY, &cache, err);
    if (!rc) rc = image_vertex_light_each(cache, plan, relight, threads, diffuse_group, &d, err);
    if (!rc) rc = prt_npy_write_f32(path, d.dif, V, 3, err);
    prt_cache_close(&cache);
    free(d.dif);
    prt_shade_ctx_destroy(&d.ctx);
    return rc;
}

/* The stage lines and the last line. */
static void print_report(const image_opts_t *r, const prt_camera_t *cam, int L, size_t V,
                         size_t seen, const image_keep_t *keep, const bake_report_t *rep, const render_times_t *t, double ev, double total)
{
    bool bake_reused = rep->reused_jobs == rep->jobs, trace_reused = rep->trace_reused == rep->trace_jobs;
    size_t P = (size_t)cam->width * cam->height;
    image_print_stage("render", "env", t->env, " (load, project to degree %d, A(e))\n", L);
    image_print_stage("render", "load", t->load, " (mesh, directions, camera)\n");
    image_print_stage("render", "bake+trace", t->farm, " jobs=%zu reused_jobs=%zu trace_jobs=%zu "
                      "reused_trace_jobs=%zu workers=%zu rays=%llu%s\n",
                      rep->jobs, rep->reused_jobs, rep->trace_jobs, rep->trace_reused,
                      rep->workers, (unsigned long long)rep->rays,
                      bake_reused && trace_reused ? " (all reused)" : "");
    image_print_stage("render", "read", t->read, " (the trace from the cache)\n");
    image_print_stage("render", "light", t->light, " (L_v = A(e) c_v of the %zu of %zu vertices "
                      "the image sees, their coefficients %s)\n", seen, V,
                      keep->read   ? "read from the cache as one seen artifact"
                      : keep->kept ? "read from the cache chunk by chunk and kept as one seen "
                                     "artifact"
                                   : "read from the cache chunk by chunk");
    image_print_stage("render", "shade", t->shade, " (%zu pixels, diffuse, specular, composite)\n",
                      P);
    image_print_stage("render", "write", t->write, " (%s", r->out_path);
    image_print_png(r, ev);
    image_print_last("render", cam, "", "bake", bake_reused, "trace", trace_reused, total);
}

int cmd_render(int argc, char **argv)
{
    image_opts_t r;
    image_opts_init(&r);
    bake_opts_t o;
    bake_opts_init(&o);
    prt_err_t err = {0};
    const char *vertex_diffuse = NULL;
    int code = image_command_parse("render", argc, argv, usage, render_own, &vertex_diffuse, &r,
                                   &o);
    if (code >= 0) return code;
    code = 1;
    double t0 = prt_clock_s(), t = t0;
    render_times_t times = {0};
    farm_plan_t plan = {0};
    farm_trace_t trace;
    prt_envmap_t *env = NULL;
    prt_relight_t *relight = NULL;
    prt_shade_layers_t lay = {0};
    float *rgba = NULL;
    bake_report_t rep = {0};
    const int L = (int)o.set.degree;
    prt_camera_t cam;
    render_read_t rr = {.plan = &plan, .cache_path = o.set.cache_path, .trace = &trace, .cam = &cam,
                        .threads = (int)r.threads};
#define STAGE(field) (times.field = prt_clock_s() - t, t = prt_clock_s())

    if (render_env(&r, L, &env, &relight, &err)) goto fail;
    rr.relight = relight;
    STAGE(env);
    if (farm_plan_make(&o.set, &plan, &err) || image_opts_camera(&r, plan.mesh, &cam, &err) ||
        farm_trace_make(&plan, &o.set, &cam, &trace, &err))
        goto fail;
    STAGE(load);
    size_t V = plan.mesh->vertex_count, P = (size_t)cam.width * cam.height;
    rr.pixels = malloc(P * sizeof *rr.pixels);
    rgba = malloc(P * 4 * sizeof(float));
    if (!rr.pixels || !rgba) {
        prt_err_set(&err, PRT_ERR_NOMEM, "out of memory for %zu pixels", P);
        goto fail;
    }
    if (bake_run_read("render", &o, &plan, &trace, &rep, render_read, &rr, &err)) goto fail;
    STAGE(farm);
    times.read = rr.read_s;
    times.light = rr.light_s;
    times.farm -= rr.read_s + rr.light_s;
    if (render_shade(&r, L, &rr.seen.mesh, &cam, rr.light, rr.pixels, env, &lay, rgba, &err))
        goto fail;
    STAGE(shade);
    double ev = 0;
    if (image_write_outputs(&r, &lay, rgba, &ev, &err) ||
        (vertex_diffuse && render_vertex_diffuse(vertex_diffuse, o.set.cache_path,
                                                 (int)r.threads, &plan, relight, &err)))
        goto fail;
    STAGE(write);
#undef STAGE
    print_report(&r, &cam, L, V, rr.seen.mesh.vertex_count, &rr.keep, &rep, &times, ev,
                 prt_clock_s() - t0);
    code = 0;
fail:
    if (code) fprintf(stderr, "prt-coordinator render: %s\n", err.msg);
    prt_relight_destroy(&relight);
    prt_shade_layers_free(&lay);
    prt_envmap_destroy(&env);
    farm_plan_clear(&plan);
    image_visible_free(&rr.seen);
    free(rr.light);
    free(rgba);
    free(rr.pixels);
    return code;
}
