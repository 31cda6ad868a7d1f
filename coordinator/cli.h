/* cli.h: parsing of command-line values with one-line errors that name the option. */
#ifndef PRT_CLI_H
#define PRT_CLI_H

#include "prt_error.h"

#include <stddef.h>
#include <stdint.h>

/* Parses a whole decimal integer in [lo, hi] for option `opt`. Returns PRT_OK, or
 * PRT_ERR_ARG with a message such as "--samples: 'abc' is not an integer". */
prt_rc_t cli_parse_long(const char *opt, const char *s, long lo, long hi, long *out, prt_err_t *err);

/* Parses an unsigned 64-bit integer (decimal) for option `opt`. */
prt_rc_t cli_parse_u64(const char *opt, const char *s, uint64_t *out, prt_err_t *err);

/* Parses a finite real number in [lo, hi]. */
prt_rc_t cli_parse_double(const char *opt, const char *s, double lo, double hi, double *out,
                          prt_err_t *err);

/* Parses "A-B" or "A" (then B = A) with lo <= A <= B <= hi. */
prt_rc_t cli_parse_range(const char *opt, const char *s, long lo, long hi, long *a, long *b,
                         prt_err_t *err);

/* Parses n comma-separated finite reals ("1,0.5,2") into out[0 .. n-1], each in [lo, hi].
 * Returns PRT_OK, or PRT_ERR_ARG ("--eye: '1,2' needs 3 comma-separated numbers"). */
prt_rc_t cli_parse_vec(const char *opt, const char *s, int n, double lo, double hi, double *out,
                       prt_err_t *err);

/* Checks endpoint ep of option opt: a tcp:// one needs HOST:PORT, PORT a decimal 1..65535
 * (0 and "*" would be a port no one learns); other transports are left to ZeroMQ. PRT_OK
 * or PRT_ERR_ARG ("--bind: 'tcp://127.0.0.1:99999': the port is not in 1..65535"). */
prt_rc_t cli_check_endpoint(const char *opt, const char *ep, prt_err_t *err);

/* Returns the value after argv[*i] for option argv[*i] and advances *i, or NULL (with err
 * set to "OPT needs a value") when it is the last argument. */
const char *cli_value(int argc, char **argv, int *i, prt_err_t *err);

#endif
