/* cmd_view.c: `prt-coordinator view`: bakes what the cache lacks through the farm, then
 * serves on loopback the viewer page (web/viewer) and its data (view_data.h) over HTTP
 * (http_server.h) until SIGINT or SIGTERM: the browser relights the mesh live,
 * L_v = A(e) c_v, as `render` does (docs/viewer.md). */
#include "commands.h"
#include "cli.h"
#include "clock.h"
#include "http_server.h"
#include "runtime.h"
#include "sh.h"
#include "vertex_coeffs.h"
#include "view_data.h"

#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#ifndef PRT_WEB_DIR
#define PRT_WEB_DIR "web/viewer"
#endif

/* The command line of `view` beyond the farm's options. */
typedef struct view_opts {
    const char *env_paths[VIEW_MAX_MAPS]; /* --env FILE, in order */
    int env_count;                        /* how many */
    prt_env_mapping_t mapping;            /* --env-mapping, for every map */
    const char *bind;                     /* --bind HOST:PORT */
    bool allow_remote;                    /* --allow-remote */
    double serve_s;                       /* --serve-seconds (0: until a signal) */
    const char *web_dir;                  /* --web DIR */
} view_opts_t;

static volatile sig_atomic_t stop_serving = 0;

static void on_stop(int sig)
{
    (void)sig;
    stop_serving = 1;
}

static void usage(FILE *out)
{
    fprintf(out,
            "usage: prt-coordinator view --mesh FILE --env FILE [--env FILE ...] [options]\n"
            "\n"
            "Bakes the occlusion coefficients of FILE where the cache lacks them, then serves a\n"
            "WebGL2 page that relights the mesh live with self-shadowing, L_v = A(e) c_v, with\n"
            "the diffuse and Phong layers of render: drag to turn the map, orbit the camera,\n"
            "pick the map, the degree, the material, shadows on or off (docs/viewer.md).\n"
            "Prints the page's address and serves until SIGINT or SIGTERM (exit 0).\n"
            "\n"
            "  --env FILE          a map for the page's list (up to %d; EXR, .hdr, .pfm)\n"
            "  --env-mapping M     latlong (default) or probe, for every map\n"
            "  --bind HOST:PORT    where to serve (default 127.0.0.1:8090; port 0: any free)\n"
            "  --allow-remote      allow a HOST other than loopback; the address then carries\n"
            "                      a random access token every request must show\n"
            "  --serve-seconds S   stop after S seconds (default: at SIGINT or SIGTERM)\n"
            "  --web DIR           the page's files (default %s)\n"
            "  --farm-bind EP      the farm's --bind: accept remote workers there\n"
            "\n"
            "%s"
            "\n"
            "Prints\n"
            "  view: url=http://HOST:PORT/[?token=T]\n"
            "once serving, and last\n"
            "  view: served=REQUESTS seconds=S\n",
            VIEW_MAX_MAPS, PRT_WEB_DIR, bake_opts_usage());
}

/* view's own options: 1 when argv[*i] was one, 0 when not, -1 with err set. */
static int view_option(view_opts_t *v, bake_opts_t *o, int argc, char **argv, int *i,
                       prt_err_t *err)
{
    static const char *const with_value[] = {"--env", "--env-mapping", "--bind",
                                             "--serve-seconds", "--web", "--farm-bind"};
    const char *a = argv[*i], *val;
    if (!strcmp(a, "--allow-remote")) {
        v->allow_remote = true;
        return 1;
    }
    size_t k = 0, n = sizeof with_value / sizeof *with_value;
    while (k < n && strcmp(a, with_value[k])) k++;
    if (k == n) return 0;
    if (!(val = cli_value(argc, argv, i, err))) return -1;
    prt_rc_t rc = PRT_OK;
    if (!strcmp(a, "--env")) {
        if (v->env_count == VIEW_MAX_MAPS)
            rc = prt_err_set(err, PRT_ERR_ARG, "--env: at most %d maps", VIEW_MAX_MAPS);
        else v->env_paths[v->env_count++] = val;
    } else if (!strcmp(a, "--env-mapping")) rc = prt_envmap_parse_mapping(val, &v->mapping, err);
    else if (!strcmp(a, "--bind")) v->bind = val;
    else if (!strcmp(a, "--serve-seconds"))
        rc = cli_parse_double(a, val, 0, 1e9, &v->serve_s, err);
    else if (!strcmp(a, "--web")) v->web_dir = val;
    else {
        char *farm_argv[] = {"--bind", (char *)val};
        int j = 0;
        return bake_opts_option(o, 2, farm_argv, &j, err) == 1 ? 1 : -1;
    }
    return rc ? -1 : 1;
}

/* Parses the command line; -1 to go on, else the exit code (0 after --help, 2 when bad). */
static int view_parse(int argc, char **argv, view_opts_t *v, bake_opts_t *o, char host[16],
                      int *port, bool *loopback)
{
    prt_err_t err = {0};
    int k = 1;
    for (int i = 1; i < argc && k > 0; i++) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            usage(stdout);
            return 0;
        }
        k = view_option(v, o, argc, argv, &i, &err);
        if (k == 0) k = bake_opts_option(o, argc, argv, &i, &err);
        if (k == 0) prt_err_set(&err, PRT_ERR_ARG, "unknown option '%s' (try --help)", argv[i]);
    }
    prt_rc_t rc = k > 0 ? PRT_OK : PRT_ERR_ARG;
    if (!rc && !v->env_count)
        rc = prt_err_set(&err, PRT_ERR_ARG, "--env FILE is required (try --help)");
    if (!rc) rc = http_parse_bind(v->bind, host, port, loopback, &err);
    if (!rc && !*loopback && !v->allow_remote)
        rc = prt_err_set(&err, PRT_ERR_ARG, "--bind %s is not a loopback address: the page "
                         "would be open to the network; add --allow-remote to serve it there "
                         "behind a random token", v->bind);
    if (!rc) rc = bake_opts_finish(o, &err);
    if (!rc) return -1;
    fprintf(stderr, "prt-coordinator view: %s\n", err.msg);
    return 2;
}

/* The coefficients of view_prepare, as bake_run_read's reader. */
typedef struct view_read {
    const char *cache_path;
    const farm_plan_t *plan;
    float **coeffs;
} view_read_t;

static prt_rc_t view_read(void *ctx, prt_err_t *err)
{
    view_read_t *vr = ctx;
    prt_cache_t *cache = NULL;
    free(*vr->coeffs);
    *vr->coeffs = NULL;
    prt_rc_t rc = prt_cache_open(vr->cache_path, PRT_CACHE_READONLY, &cache, err);
    if (!rc) rc = farm_coeffs_read(cache, vr->plan, vr->plan->degree, vr->coeffs, err);
    prt_cache_close(&cache);
    return rc;
}

/* Bakes what the cache lacks and gathers everything served. */
static prt_rc_t view_prepare(const view_opts_t *v, const bake_opts_t *o, farm_plan_t *plan,
                             view_data_t *d, prt_err_t *err)
{
    const int L = (int)o->set.degree;
    bake_report_t rep = {0};
    float *coeffs = NULL;
    prt_rc_t rc = view_data_add_page(d, v->web_dir, err);
    for (int m = 0; !rc && m < v->env_count; m++)
        rc = view_data_add_map(d, m, v->env_paths[m], v->mapping, L, err);
    if (rc || (rc = farm_plan_make(&o->set, plan, err))) return rc;
    double t0 = prt_clock_s();
    view_read_t vr = {o->set.cache_path, plan, &coeffs};
    if ((rc = bake_run_read("view", o, plan, NULL, &rep, view_read, &vr, err))) {
        free(coeffs);
        return rc;
    }
    printf("view: bake jobs=%zu reused_jobs=%zu workers=%zu seconds=%.3f\n", rep.jobs,
           rep.reused_jobs, rep.workers, prt_clock_s() - t0);
    rc = view_data_add_mesh(d, plan->mesh, L, coeffs, prt_sh_count(2 * L), err);
    return rc;
}

/* Serves d until a signal or v->serve_s seconds. */
static prt_rc_t view_serve(const view_opts_t *v, const view_data_t *d, const char *host,
                           int port, bool loopback, prt_err_t *err)
{
    http_route_t routes[HTTP_MAX_ROUTES];
    size_t n = view_data_routes(d, routes);
    char token[HTTP_TOKEN_CHARS + 1] = "";
    if (!loopback && http_random_token(token, err)) return err->rc;
    http_server_t *server = http_server_new(host, port, routes, n, loopback ? NULL : token, err);
    if (!server) return err->rc;
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_stop;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    printf("view: url=http://%s:%d/%s%s\n", host, http_server_port(server), token[0] ? "?token=" : "",
           token);
    fflush(stdout);
    double t0 = prt_clock_s();
    while (!stop_serving && (v->serve_s <= 0 || prt_clock_s() - t0 < v->serve_s)) {
        struct timespec nap = {0, 50 * 1000 * 1000};
        nanosleep(&nap, NULL);
    }
    printf("view: served=%llu seconds=%.3f\n", (unsigned long long)http_server_served(server),
           prt_clock_s() - t0);
    fflush(stdout);
    http_server_destroy(&server);
    return PRT_OK;
}

int cmd_view(int argc, char **argv)
{
    view_opts_t v = {.mapping = PRT_ENV_LATLONG, .bind = "127.0.0.1:8090", .web_dir = PRT_WEB_DIR};
    bake_opts_t o;
    bake_opts_init(&o);
    char host[16];
    int port = 0;
    bool loopback = true;
    int code = view_parse(argc, argv, &v, &o, host, &port, &loopback);
    if (code >= 0) return code;
    prt_err_t err = {0};
    farm_plan_t plan = {0};
    view_data_t *d = calloc(1, sizeof *d);
    code = 1;
    if (!d) prt_err_set(&err, PRT_ERR_NOMEM, "out of memory");
    else if (!view_prepare(&v, &o, &plan, d, &err) && !view_serve(&v, d, host, port, loopback, &err))
        code = 0;
    if (code) fprintf(stderr, "prt-coordinator view: %s\n", err.msg);
    if (d) view_data_clear(d);
    free(d);
    farm_plan_clear(&plan);
    return code;
}
