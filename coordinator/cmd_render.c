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

#include "cache.h"
#include "camera.h"
#include "envmap.h"
#include "exr_io.h"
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
            "%s%s"
            "\n"
            "composite = kd * albedo * diffuse + ks * specular, where diffuse is the irradiance\n"
            "(integral of the shadowed light times the clamped cosine: pi under a unit sky) and\n"
            "specular the same with the Phong lobe about the mirror direction.\n"
            "The last line printed is always\n"
            "  render: width=W height=H stages_reused=LIST seconds=S\n",
            image_opts_usage(), bake_opts_usage());
}

int cmd_render(int argc, char **argv)
{
    image_opts_t r;
    image_opts_init(&r);
    bake_opts_t o;
    bake_opts_init(&o);
    prt_err_t err = {0};
    int parsed = image_command_parse("render", argc, argv, usage, NULL, NULL, &r, &o);
    if (parsed >= 0) return parsed;

    int code = 1;
    double t0 = prt_clock_s(), t;
    farm_plan_t plan = {0};
    farm_trace_t trace;
    prt_envmap_t *env = NULL;
    prt_cache_t *cache = NULL;
    prt_shade_ctx_t *ctx = NULL;
    prt_relight_t *relight = NULL;
    prt_shade_layers_t lay = {0};
    float *light = NULL, *rgba = NULL;
    double *coeffs = NULL;
    prt_trace_pixel_t *pixels = NULL;
    bake_report_t rep = {0};
    const int L = (int)o.set.degree;
    const size_t N = (size_t)(L + 1) * (size_t)(L + 1);

    /* The environment first: a bad map fails before any baking. */
    if (prt_envmap_load(r.env_path, r.mapping, &env, &err)) goto fail;
    prt_envmap_set_rotation(env, r.rotate[0], r.rotate[1], r.rotate[2]);
    coeffs = malloc(3 * N * sizeof *coeffs);
    if (!coeffs) {
        prt_err_set(&err, PRT_ERR_NOMEM, "out of memory");
        goto fail;
    }
    if (prt_envmap_project_auto(env, L, coeffs, &err)) goto fail;
    if (!(relight = prt_relight_new(L, coeffs, &err))) goto fail;
    double t_env = prt_clock_s() - t0;

    t = prt_clock_s();
    if (farm_plan_make(&o.set, &plan, &err)) goto fail;
    prt_camera_t cam;
    if (image_opts_camera(&r, plan.mesh, &cam, &err)) goto fail;
    if (farm_trace_make(&plan, &o.set, &cam, &trace, &err)) goto fail;
    double t_load = prt_clock_s() - t;

    t = prt_clock_s();
    if (bake_run("render", &o, &plan, true, &trace, NULL, &rep, &err)) goto fail;
    double t_farm = prt_clock_s() - t;
    bool bake_reused = rep.reused_jobs == rep.jobs, trace_reused = rep.trace_reused == rep.trace_jobs;

    t = prt_clock_s();
    size_t V = plan.mesh->vertex_count, P = (size_t)cam.width * cam.height;
    pixels = malloc(P * sizeof *pixels);
    light = malloc(V * 3 * N * sizeof(float));
    rgba = malloc(P * 4 * sizeof(float));
    if (!pixels || !light || !rgba) {
        prt_err_set(&err, PRT_ERR_NOMEM, "out of memory for %zu vertices and %zu pixels", V, P);
        goto fail;
    }
    if (prt_cache_open(o.set.cache_path, PRT_CACHE_READONLY, &cache, &err)) goto fail;
    if (prt_cache_read_all(cache, trace.key, pixels,
                           (size_t)cam.width * FARM_TRACE_ROWS * sizeof *pixels, P * sizeof *pixels)) {
        prt_err_set(&err, PRT_ERR_CACHE, "%s", prt_cache_errmsg(cache));
        goto fail;
    }
    double t_read = prt_clock_s() - t;

    t = prt_clock_s();
    if (image_vertex_light(cache, &plan, relight, (int)r.threads, light, &err)) goto fail;
    prt_cache_close(&cache);
    double t_light = prt_clock_s() - t;

    t = prt_clock_s();
    if (!(ctx = prt_shade_ctx_new(L, r.shininess, &err))) goto fail;
    if (prt_shade_layers_alloc(&lay, cam.width, cam.height, &err)) goto fail;
    if (prt_shade_tile(ctx, plan.mesh, light, pixels, (int)r.threads, &lay, &err)) goto fail;
    prt_composite_t comp = {(float)r.kd, (float)r.ks,
                            {(float)r.albedo[0], (float)r.albedo[1], (float)r.albedo[2]},
                            {(float)r.background[0], (float)r.background[1], (float)r.background[2]}};
    if (prt_shade_composite(&lay, pixels, r.flat_background ? NULL : env, &comp, rgba, &err))
        goto fail;
    double t_shade = prt_clock_s() - t;

    t = prt_clock_s();
    if (image_write_outputs(&r, &lay, rgba, &err)) goto fail;
    double t_write = prt_clock_s() - t;

    char reused[32];
    snprintf(reused, sizeof reused, "%s", bake_reused && trace_reused ? "bake,trace"
                                          : bake_reused                 ? "bake"
                                          : trace_reused                ? "trace"
                                                                        : "none");
    printf("render: stage env seconds=%.3f (load, project to degree %d, A(e))\n", t_env, L);
    printf("render: stage load seconds=%.3f (mesh, directions, camera)\n", t_load);
    printf("render: stage bake+trace seconds=%.3f jobs=%zu reused_jobs=%zu trace_jobs=%zu "
           "reused_trace_jobs=%zu workers=%zu rays=%llu%s\n",
           t_farm, rep.jobs, rep.reused_jobs, rep.trace_jobs, rep.trace_reused, rep.workers,
           (unsigned long long)rep.rays, bake_reused && trace_reused ? " (all reused)" : "");
    printf("render: stage read seconds=%.3f (the trace from the cache)\n", t_read);
    printf("render: stage light seconds=%.3f (L_v = A(e) c_v, %zu vertices, the coefficients "
           "read from the cache chunk by chunk)\n", t_light, V);
    printf("render: stage shade seconds=%.3f (%zu pixels, diffuse, specular, composite)\n",
           t_shade, P);
    printf("render: stage write seconds=%.3f (%s%s%s)\n", t_write, r.out_path,
           r.png_path ? ", " : "", r.png_path ? r.png_path : "");
    printf("render: width=%u height=%u stages_reused=%s seconds=%.3f\n", cam.width, cam.height,
           reused, prt_clock_s() - t0);
    fflush(stdout);
    code = 0;
fail:
    if (code) fprintf(stderr, "prt-coordinator render: %s\n", err.msg);
    prt_cache_close(&cache);
    prt_shade_ctx_destroy(&ctx);
    prt_relight_destroy(&relight);
    prt_shade_layers_free(&lay);
    prt_envmap_destroy(&env);
    farm_plan_clear(&plan);
    free(light);
    free(rgba);
    free(pixels);
    free(coeffs);
    return code;
}
