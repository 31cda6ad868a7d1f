/* npy_io.h: NumPy .npy files (format 1.0) of little-endian float32 matrices, rows x cols,
 * C order: the header, for writers that stream the rows, and a whole matrix at once. */
#ifndef PRT_NPY_IO_H
#define PRT_NPY_IO_H

#include "prt_error.h"

#include <stdint.h>
#include <stdio.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Writes the header of a (rows, cols) '<f4' array to f, padded to 64 bytes; the rows follow.
 * Returns PRT_OK, or PRT_ERR_IO with err naming path. */
prt_rc_t prt_npy_write_header(FILE *f, const char *path, uint64_t rows, uint64_t cols,
                              prt_err_t *err);

/* Writes rows x cols floats of data (row-major) as path. Returns PRT_OK, or PRT_ERR_IO
 * with path removed. */
prt_rc_t prt_npy_write_f32(const char *path, const float *data, uint64_t rows, uint64_t cols,
                           prt_err_t *err);

#ifdef __cplusplus
}
#endif

#endif
