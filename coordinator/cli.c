/* cli.c: command-line value parsing. */
#include "cli.h"

#include <errno.h>
#include <stdbool.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

prt_rc_t cli_parse_long(const char *opt, const char *s, long lo, long hi, long *out, prt_err_t *err)
{
    char *end;
    errno = 0;
    long v = strtol(s, &end, 10);
    if (end == s || *end || errno)
        return prt_err_set(err, PRT_ERR_ARG, "%s: '%s' is not an integer", opt, s);
    if (v < lo || v > hi)
        return prt_err_set(err, PRT_ERR_ARG, "%s: %ld is out of range %ld..%ld", opt, v, lo, hi);
    *out = v;
    return PRT_OK;
}

prt_rc_t cli_parse_u64(const char *opt, const char *s, uint64_t *out, prt_err_t *err)
{
    char *end;
    errno = 0;
    if (*s == '-' || *s == '\0')
        return prt_err_set(err, PRT_ERR_ARG, "%s: '%s' is not a non-negative integer", opt, s);
    unsigned long long v = strtoull(s, &end, 10);
    if (*end || errno)
        return prt_err_set(err, PRT_ERR_ARG, "%s: '%s' is not a non-negative integer", opt, s);
    *out = (uint64_t)v;
    return PRT_OK;
}

prt_rc_t cli_parse_double(const char *opt, const char *s, double lo, double hi, double *out,
                          prt_err_t *err)
{
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (end == s || *end || errno || !isfinite(v))
        return prt_err_set(err, PRT_ERR_ARG, "%s: '%s' is not a finite number", opt, s);
    if (v < lo || v > hi)
        return prt_err_set(err, PRT_ERR_ARG, "%s: %g is out of range %g..%g", opt, v, lo, hi);
    *out = v;
    return PRT_OK;
}

prt_rc_t cli_parse_vec(const char *opt, const char *s, int n, double lo, double hi, double *out,
                       prt_err_t *err)
{
    const char *p = s;
    double v[16];
    if (n < 1 || n > 16) return prt_err_set(err, PRT_ERR_ARG, "%s: bad vector size", opt);
    for (int k = 0; k < n; k++) {
        char *end;
        errno = 0;
        v[k] = strtod(p, &end);
        bool last = k == n - 1;
        if (end == p || errno || !isfinite(v[k]) || (last ? *end != '\0' : *end != ','))
            return prt_err_set(err, PRT_ERR_ARG, "%s: '%s' needs %d comma-separated finite numbers",
                               opt, s, n);
        if (v[k] < lo || v[k] > hi)
            return prt_err_set(err, PRT_ERR_ARG, "%s: %g is out of range %g..%g", opt, v[k], lo, hi);
        p = end + 1;
    }
    for (int k = 0; k < n; k++) out[k] = v[k];
    return PRT_OK;
}

prt_rc_t cli_parse_range(const char *opt, const char *s, long lo, long hi, long *a, long *b,
                         prt_err_t *err)
{
    char buf[64];
    if (strlen(s) >= sizeof buf)
        return prt_err_set(err, PRT_ERR_ARG, "%s: '%s' is not a range A-B", opt, s);
    strcpy(buf, s);
    char *dash = strchr(buf + 1, '-'); /* a leading '-' is a sign, reported as out of range */
    if (dash) *dash = '\0';
    prt_rc_t rc = cli_parse_long(opt, buf, lo, hi, a, err);
    if (rc) return rc;
    if (!dash) {
        *b = *a;
        return PRT_OK;
    }
    rc = cli_parse_long(opt, dash + 1, lo, hi, b, err);
    if (rc) return rc;
    if (*b < *a)
        return prt_err_set(err, PRT_ERR_ARG, "%s: range '%s' ends before it starts", opt, s);
    return PRT_OK;
}

prt_rc_t cli_check_endpoint(const char *opt, const char *ep, prt_err_t *err)
{
    if (strncmp(ep, "tcp://", 6)) return PRT_OK;
    const char *colon = strrchr(ep + 6, ':');
    if (!colon || colon == ep + 6)
        return prt_err_set(err, PRT_ERR_ARG, "%s: '%s' is not tcp://HOST:PORT", opt, ep);
    const char *port = colon + 1;
    size_t digits = strspn(port, "0123456789");
    long v = digits >= 1 && digits <= 5 && !port[digits] ? strtol(port, NULL, 10) : 0;
    if (v < 1 || v > 65535)
        return prt_err_set(err, PRT_ERR_ARG, "%s: '%s': the port is not in 1..65535", opt, ep);
    return PRT_OK;
}

const char *cli_value(int argc, char **argv, int *i, prt_err_t *err)
{
    if (*i + 1 >= argc) {
        prt_err_set(err, PRT_ERR_ARG, "%s needs a value", argv[*i]);
        return NULL;
    }
    (*i)++;
    return argv[*i];
}
