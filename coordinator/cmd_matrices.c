/* cmd_matrices.c: `prt-coordinator export-matrices`: the transfer matrices M_v of a vertex
 * range, computed from the baked occlusion coefficients by fixed-order Gaunt sums
 * (transfer.h), written as a NumPy .npy file of float32 (vertices x packed upper triangle). */
#include "cli.h"
#include "commands.h"
#include "farm.h"

#include "cache.h"
#include "npy_io.h"
#include "sh.h"
#include "transfer.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>


static void usage(FILE *out)
{
    fprintf(out,
            "usage: prt-coordinator export-matrices --mesh FILE --out FILE.npy [--vertices A-B]\n"
            "                                       [bake settings]\n"
            "\n"
            "Writes the transfer matrices M_v (METHOD.md section 6) of vertices A..B (default:\n"
            "all) at --degree L, computed from the occlusion coefficients the cache holds (bake\n"
            "first; a bake of a higher degree serves) by M_jk = sum_i c_i G(i,j,k). The file is\n"
            "NumPy .npy, float32, shape (vertices, N (N + 1) / 2) with N = (L+1)^2: each row the\n"
            "packed upper triangle of M_v, row-major (j = 0 .. N-1, k = j .. N-1).\n"
            "\n"
            "  --vertices A-B      the vertex range, inclusive (default: every vertex)\n"
            "  --out FILE.npy      the output file\n"
            "\nbake settings:\n%s"
            "\nThe last line printed is always\n"
            "  export-matrices: vertices=A-B degree=L values_per_vertex=P bytes=B out=FILE\n",
            farm_settings_usage());
}

/* The matrices of [a, b] from the coefficients of key (degree K) into out. */
static prt_rc_t export_range(prt_cache_t *cache, const farm_plan_t *plan, const uint8_t *key,
                             int K, uint64_t a, uint64_t b, const char *out, prt_err_t *err)
{
    size_t stride = prt_sh_count(K);
    prt_transfer_t *tr = prt_transfer_new(plan->degree, err);
    float *M = NULL;
    void *data = NULL; /* the chunk in hand, as the cache returned it */
    FILE *f = NULL;
    prt_rc_t rc = tr ? PRT_OK : err->rc;
    if (rc) goto done;
    size_t P = prt_transfer_packed_count(tr);
    M = malloc(FARM_CHUNK_VERTICES * P * sizeof *M);
    if (!M) {
        rc = prt_err_set(err, PRT_ERR_NOMEM, "out of memory");
        goto done;
    }
    if (!(f = fopen(out, "wb"))) {
        rc = prt_err_set(err, PRT_ERR_IO, "%s: cannot write", out);
        goto done;
    }
    if ((rc = prt_npy_write_header(f, out, b - a + 1, P, err))) goto done;
    for (uint64_t ch = a / FARM_CHUNK_VERTICES; ch * FARM_CHUNK_VERTICES <= b; ch++) {
        size_t len = 0;
        free(data);
        data = NULL;
        uint64_t v0 = ch * FARM_CHUNK_VERTICES, V = plan->mesh->vertex_count;
        uint64_t n = V - v0 < FARM_CHUNK_VERTICES ? V - v0 : FARM_CHUNK_VERTICES;
        if (prt_cache_get(cache, key, ch, &data, &len, NULL)) {
            rc = prt_err_set(err, PRT_ERR_CACHE, "%s", prt_cache_errmsg(cache));
            goto done;
        }
        if (len != n * stride * sizeof(float)) {
            rc = prt_err_set(err, PRT_ERR_CACHE, "coefficient chunk %llu has %zu bytes, expected "
                             "%zu", (unsigned long long)ch, len, (size_t)n * stride * sizeof(float));
            goto done;
        }
        const float *c = data;
        uint64_t lo = v0 > a ? v0 : a, hi = v0 + n - 1 < b ? v0 + n - 1 : b;
        if ((rc = prt_transfer_from_coeffs(tr, c + (lo - v0) * stride, stride, hi - lo + 1, M, err)))
            goto done;
        if (fwrite(M, sizeof *M, (hi - lo + 1) * P, f) != (hi - lo + 1) * P) {
            rc = prt_err_set(err, PRT_ERR_IO, "%s: cannot write", out);
            goto done;
        }
    }
    if (fclose(f) != 0) {
        f = NULL;
        rc = prt_err_set(err, PRT_ERR_IO, "%s: cannot write", out);
        goto done;
    }
    f = NULL;
    printf("export-matrices: vertices=%llu-%llu degree=%d values_per_vertex=%zu bytes=%llu out=%s\n",
           (unsigned long long)a, (unsigned long long)b, plan->degree, P,
           (unsigned long long)((b - a + 1) * P * sizeof(float)), out);
done:
    if (f) {
        fclose(f);
        remove(out);
    } else if (rc) {
        remove(out);
    }
    free(data);
    free(M);
    prt_transfer_destroy(&tr);
    return rc;
}

int cmd_export_matrices(int argc, char **argv)
{
    farm_settings_t set;
    farm_plan_t plan = {0};
    prt_cache_t *cache = NULL;
    prt_err_t err = {0};
    const char *out = NULL, *range = NULL;
    farm_settings_init(&set);
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            usage(stdout);
            return 0;
        }
        int r = farm_settings_option(&set, argc, argv, &i, &err);
        if (r == 0 && (!strcmp(argv[i], "--out") || !strcmp(argv[i], "--vertices"))) {
            const char **dst = !strcmp(argv[i], "--out") ? &out : &range;
            r = (*dst = cli_value(argc, argv, &i, &err)) ? 1 : -1;
        }
        if (r == 0) prt_err_set(&err, PRT_ERR_ARG, "unknown option '%s' (try --help)", argv[i]);
        if (r <= 0) goto usage_fail;
    }
    if (!set.mesh_path || !out) {
        prt_err_set(&err, PRT_ERR_ARG, "%s is required (try --help)", set.mesh_path ? "--out FILE" : "--mesh FILE");
        goto usage_fail;
    }
    int code = 1;
    if (farm_plan_make(&set, &plan, &err)) goto fail;
    long a = 0, b = (long)plan.mesh->vertex_count - 1;
    if (range && cli_parse_range("--vertices", range, 0, b, &a, &b, &err)) {
        code = 2;
        goto fail;
    }
    if (prt_cache_open(set.cache_path, PRT_CACHE_READONLY, &cache, &err)) goto fail;
    int K;
    uint8_t key[PRT_CACHE_KEY_SIZE];
    if (farm_find_coeffs(&plan, cache, plan.degree, &K, key, &err)) goto fail;
    if (K < 0) {
        prt_err_set(&err, PRT_ERR_CACHE, "%s holds no complete occlusion coefficients of degree "
                    "%d or higher for this mesh and settings (bake first)", set.cache_path,
                    plan.degree);
        goto fail;
    }
    if (export_range(cache, &plan, key, K, (uint64_t)a, (uint64_t)b, out, &err)) goto fail;
    code = 0;
fail:
    if (code) fprintf(stderr, "prt-coordinator export-matrices: %s\n", err.msg);
    prt_cache_close(&cache);
    farm_plan_clear(&plan);
    return code;
usage_fail:
    fprintf(stderr, "prt-coordinator export-matrices: %s\n", err.msg);
    return 2;
}
