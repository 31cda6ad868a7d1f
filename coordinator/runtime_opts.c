/* runtime_opts.c: the command line of a farm run (the settings of the result, then the
 * farm's own options), shared by bake, render, reference and study. */
#include "runtime_impl.h"

#include "cli.h"

#include <dirent.h>
#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static const char FARM_USAGE[] =
    "  --job-vertices K    vertices a job, 1 or more (default 512); the cache keeps its own\n"
    "                      chunks, so any job size gives the same bytes\n"
    "  --order-window N    on a mesh of more than N vertices, cast the rays of each N\n"
    "                      vertices of its order in spatial (Morton) order, which is\n"
    "                      faster; the coordinator then holds about 1 KB a vertex of two\n"
    "                      windows (default 65536, a multiple of 64; 0: the mesh's order)\n"
    "  --workers N         local prt-worker processes (default: one per core; 0: only\n"
    "                      remote workers through --bind)\n"
    "  --worker-threads T  compute threads of each local worker (default 1)\n"
    "  --bind ENDPOINT     also accept remote workers there (e.g. tcp://0.0.0.0:5555);\n"
    "                      a TCP endpoint beyond loopback needs CURVE or --insecure\n"
    "  --insecure          allow --bind to a non-loopback TCP endpoint without encryption\n"
    "  --curve-secret FILE encrypt the --bind endpoints with CURVE, with this key pair\n"
    "                      (the NAME_secret file of prt-coordinator keygen NAME) ...\n"
    "  --curve-allow DIR   ... and admit only workers whose public key file is in DIR\n"
    "                      (local pool workers use the private ipc endpoint)\n"
    "  --lease-seconds S   a job not answered in S seconds goes back to the queue\n"
    "                      (default 120)\n"
    "  --verify            accepted for old scripts: every bake checks the checksum of\n"
    "                      each chunk it reuses and computes a corrupt one again\n"
    "  --verify-fraction F share of jobs, 0..1, computed again by another worker before\n"
    "                      they count (default 0.02; 1: every job, 0: none); two results\n"
    "                      that differ go to a third worker, and the one that disagrees\n"
    "                      with the other two is quarantined and all it gave recomputed\n"
    "  --status ENDPOINT   answer prt-coordinator status --connect ENDPOINT there\n"
    "                      (e.g. ipc:///tmp/bake.status or tcp://127.0.0.1:5556)\n"
    "  --quiet             no progress line\n";

const char *bake_opts_usage(void)
{
    static char text[sizeof FARM_USAGE + 4096];
    if (!text[0]) snprintf(text, sizeof text, "%s%s", farm_settings_usage(), FARM_USAGE);
    return text;
}


/* True for tcp:// endpoints whose host is not a loopback address. */
bool tcp_beyond_loopback(const char *ep)
{
    if (strncmp(ep, "tcp://", 6)) return false;
    const char *host = ep + 6;
    return strncmp(host, "127.", 4) && strncmp(host, "localhost:", 10) && strncmp(host, "[::1]:", 6);
}

/* True when path is a regular file holding a CURVE public key as keygen writes it
 * (public-key = "40 Z85 characters" of a key not all zero). This function can't fail. */
static bool curve_public_file(const char *path)
{
    struct stat st;
    char text[4096], z85[41];
    uint8_t key[32];
    static const uint8_t zero[32] = {0};
    FILE *f = stat(path, &st) == 0 && S_ISREG(st.st_mode) ? fopen(path, "r") : NULL;
    if (!f) return false;
    size_t n = fread(text, 1, sizeof text - 1, f);
    fclose(f);
    text[n] = '\0';
    const char *p = strstr(text, "public-key = \"");
    if (!p || strnlen(p + 14, 41) < 41 || p[54] != '"') return false;
    memcpy(z85, p + 14, 40);
    z85[40] = '\0';
    return zmq_z85_decode(key, z85) && memcmp(key, zero, sizeof zero);
}

/* PRT_OK when dir is a folder holding a public key file (the NAME of keygen NAME); else
 * PRT_ERR_ARG naming --curve-allow. */
static prt_rc_t check_curve_allow(const char *dir, prt_err_t *err)
{
    DIR *d = opendir(dir);
    if (!d)
        return prt_err_set(err, PRT_ERR_ARG, "--curve-allow %s: not a folder of public keys (%s)",
                           dir, strerror(errno));
    bool found = false;
    struct dirent *e;
    while (!found && (e = readdir(d))) {
        char path[4096];
        found = e->d_name[0] != '.' &&
                snprintf(path, sizeof path, "%s/%s", dir, e->d_name) < (int)sizeof path &&
                curve_public_file(path);
    }
    closedir(d);
    if (!found)
        return prt_err_set(err, PRT_ERR_ARG, "--curve-allow %s: the folder holds no public key "
                           "file (the NAME file of prt-coordinator keygen NAME)", dir);
    return PRT_OK;
}

void bake_opts_init(bake_opts_t *o)
{
    memset(o, 0, sizeof *o);
    farm_settings_init(&o->set);
    o->job_vertices = 512;
    o->order_window = BAKE_ORDER_WINDOW;
    o->workers = -1;
    o->threads = 1;
    o->lease_s = 120;
    o->verify_fraction = 0.02;
}

int bake_opts_option(bake_opts_t *o, int argc, char **argv, int *i, prt_err_t *err)
{
    int r = farm_settings_option(&o->set, argc, argv, i, err);
    if (r != 0) return r;
    const char *a = argv[*i], *v;
    if (!strcmp(a, "--quiet")) {
        o->quiet = true;
        return 1;
    }
    if (!strcmp(a, "--insecure")) {
        o->insecure = true;
        return 1;
    }
    if (!strcmp(a, "--verify")) {
        o->verify = true;
        return 1;
    }
    if (strcmp(a, "--job-vertices") && strcmp(a, "--order-window") && strcmp(a, "--workers") &&
        strcmp(a, "--worker-threads") &&
        strcmp(a, "--bind") && strcmp(a, "--lease-seconds") && strcmp(a, "--curve-secret") &&
        strcmp(a, "--curve-allow") && strcmp(a, "--status") && strcmp(a, "--verify-fraction"))
        return 0;
    if (!(v = cli_value(argc, argv, i, err))) return -1;
    prt_rc_t rc = PRT_OK;
    if (!strcmp(a, "--job-vertices")) {
        rc = cli_parse_long(a, v, 1, 1L << 20, &o->job_vertices, err);
    } else if (!strcmp(a, "--order-window")) {
        rc = cli_parse_long(a, v, 0, 1L << 28, &o->order_window, err);
        if (!rc && o->order_window % 64)
            rc = prt_err_set(err, PRT_ERR_ARG, "--order-window %ld: not a multiple of 64 (the "
                             "cache's chunk)", o->order_window);
    } else if (!strcmp(a, "--workers")) {
        rc = cli_parse_long(a, v, 0, 1024, &o->workers, err);
    } else if (!strcmp(a, "--worker-threads")) {
        rc = cli_parse_long(a, v, 1, PRT_PROTO_MAX_THREADS, &o->threads, err);
    } else if (!strcmp(a, "--curve-secret")) {
        o->curve_secret = v;
    } else if (!strcmp(a, "--curve-allow")) {
        o->curve_allow = v;
    } else if (!strcmp(a, "--status")) {
        rc = cli_check_endpoint(a, v, err);
        o->status = v;
    } else if (!strcmp(a, "--verify-fraction")) {
        rc = cli_parse_double(a, v, 0, 1, &o->verify_fraction, err);
    } else if (!strcmp(a, "--lease-seconds")) {
        rc = cli_parse_double(a, v, 0.1, 86400 * 7, &o->lease_s, err);
    } else if (o->bind_count == BAKE_MAX_BINDS) {
        rc = prt_err_set(err, PRT_ERR_ARG, "--bind: at most %d endpoints", BAKE_MAX_BINDS);
    } else if (!(rc = cli_check_endpoint(a, v, err))) {
        o->binds[o->bind_count++] = v;
    }
    return rc ? -1 : 1;
}

prt_rc_t bake_opts_finish(bake_opts_t *o, prt_err_t *err)
{
    if (!o->set.mesh_path && !o->manifest)
        return prt_err_set(err, PRT_ERR_ARG, "--mesh FILE is required (try --help)");
    if (o->workers < 0) {
        long cores = sysconf(_SC_NPROCESSORS_ONLN);
        o->workers = cores > 0 ? cores : 1;
    }
    if (o->workers == 0 && o->bind_count == 0)
        return prt_err_set(err, PRT_ERR_ARG, "--workers 0 needs --bind ENDPOINT for remote workers");
    if (!o->curve_secret != !o->curve_allow)
        return prt_err_set(err, PRT_ERR_ARG, "--curve-secret and --curve-allow go together");
    if (o->curve_secret && o->bind_count == 0)
        return prt_err_set(err, PRT_ERR_ARG, "--curve-secret needs --bind ENDPOINT");
    if (o->curve_allow && check_curve_allow(o->curve_allow, err)) return err->rc;
    for (int i = 0; i < o->bind_count; i++)
        if (tcp_beyond_loopback(o->binds[i]) && !o->insecure && !o->curve_secret)
            return prt_err_set(err, PRT_ERR_ARG, "--bind %s: a TCP endpoint beyond loopback would be "
                               "unencrypted and open to anyone; add --insecure to accept that",
                               o->binds[i]);
    return PRT_OK;
}

