/* prt_error.h: the one result-code enum of prtfarm, and the error record that carries a message.
 *
 * Every function that can fail returns a prt_rc_t. Functions that take a `prt_err_t *err`
 * also fill it with a one-line human message naming the problem (file, element, value);
 * `err` may be NULL when the caller does not want the message. Stateful objects keep their
 * own prt_err_t and expose it (e.g. prt_cache_errmsg). Nothing here is global. */
#ifndef PRT_ERROR_H
#define PRT_ERROR_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef enum prt_rc {
    PRT_OK = 0,              /* success */
    PRT_ERR_ARG = 1,         /* a bad argument: unknown name, value out of range, bad syntax */
    PRT_ERR_IO = 2,          /* a file could not be opened, read or written */
    PRT_ERR_FORMAT = 3,      /* input is malformed: not the format it claims, truncated, corrupt */
    PRT_ERR_NOMEM = 4,       /* an allocation failed */
    PRT_ERR_UNSUPPORTED = 5, /* valid input of a kind this program does not handle */
    PRT_ERR_NUMERIC = 6,     /* a numerical failure: NaN/inf in input, singular system, no convergence */
    PRT_ERR_INTERNAL = 7,    /* a library call failed for a reason not covered above */
    PRT_ERR_PROTOCOL = 8,    /* a network frame broke the protocol */
    PRT_ERR_CACHE = 9        /* the cache database failed or held a corrupt row */
} prt_rc_t;

#define PRT_ERRMSG_MAX 512

/* An error record: the code and its one-line message. Zero-initialise it ({0}) before use. */
typedef struct prt_err {
    prt_rc_t rc;                /* the code of the last error, PRT_OK if none */
    char msg[PRT_ERRMSG_MAX];   /* one line, no trailing newline; "" if none */
} prt_err_t;

/* Returns a static name for rc ("ok", "bad argument", ...). This function can't fail. */
const char *prt_rc_name(prt_rc_t rc);

/* Sets err (if not NULL) to rc and the printf-formatted message, truncated to fit.
 * Returns rc, so a caller can write `return prt_err_set(err, PRT_ERR_IO, "...")`. */
prt_rc_t prt_err_set(prt_err_t *err, prt_rc_t rc, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* Clears err (if not NULL) to PRT_OK and an empty message. */
void prt_err_clear(prt_err_t *err);

#ifdef __cplusplus
}
#endif

#endif
