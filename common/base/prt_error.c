/* prt_error.c: result-code names and the error record. */
#include "prt_error.h"

#include <stdarg.h>
#include <stdio.h>

const char *prt_rc_name(prt_rc_t rc)
{
    switch (rc) {
    case PRT_OK: return "ok";
    case PRT_ERR_ARG: return "bad argument";
    case PRT_ERR_IO: return "i/o error";
    case PRT_ERR_FORMAT: return "malformed input";
    case PRT_ERR_NOMEM: return "out of memory";
    case PRT_ERR_UNSUPPORTED: return "unsupported";
    case PRT_ERR_NUMERIC: return "numerical failure";
    case PRT_ERR_INTERNAL: return "internal error";
    case PRT_ERR_PROTOCOL: return "protocol error";
    case PRT_ERR_CACHE: return "cache error";
    }
    return "unknown error";
}

prt_rc_t prt_err_set(prt_err_t *err, prt_rc_t rc, const char *fmt, ...)
{
    if (err) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(err->msg, sizeof err->msg, fmt, ap);
        va_end(ap);
        err->rc = rc;
    }
    return rc;
}

void prt_err_clear(prt_err_t *err)
{
    if (err) {
        err->rc = PRT_OK;
        err->msg[0] = '\0';
    }
}
