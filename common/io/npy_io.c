/* npy_io.c: NumPy .npy float32 matrices (see npy_io.h). */
#include "npy_io.h"
#include "partial_file.h"

#if __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "npy_io.c writes the host's floats as '<f4'"
#endif

prt_rc_t prt_npy_write_header(FILE *f, const char *path, uint64_t rows, uint64_t cols,
                              prt_err_t *err)
{
    char dict[128];
    int n = snprintf(dict, sizeof dict, "{'descr': '<f4', 'fortran_order': False, 'shape': "
                     "(%llu, %llu), }", (unsigned long long)rows, (unsigned long long)cols);
    size_t total = 10 + (size_t)n + 1, pad = (64 - total % 64) % 64;
    size_t hlen = (size_t)n + pad + 1;
    unsigned char pre[10] = {0x93, 'N', 'U', 'M', 'P', 'Y', 1, 0, (unsigned char)(hlen & 0xff),
                             (unsigned char)(hlen >> 8)};
    int bad = fwrite(pre, 1, sizeof pre, f) != sizeof pre || fwrite(dict, 1, (size_t)n, f) != (size_t)n;
    for (size_t i = 0; i < pad && !bad; i++) bad = fputc(' ', f) == EOF;
    if (bad || fputc('\n', f) == EOF) return prt_err_set(err, PRT_ERR_IO, "%s: cannot write", path);
    return PRT_OK;
}

prt_rc_t prt_npy_write_f32(const char *path, const float *data, uint64_t rows, uint64_t cols,
                           prt_err_t *err)
{
    FILE *f = fopen(path, "wb");
    if (!f) return prt_err_set(err, PRT_ERR_IO, "%s: cannot write", path);
    int bad = prt_npy_write_header(f, path, rows, cols, err) != PRT_OK ||
              fwrite(data, sizeof *data, rows * cols, f) != rows * cols;
    if (fclose(f) != 0 || bad) {
        prt_remove_partial(path);
        return prt_err_set(err, PRT_ERR_IO, "%s: cannot write", path);
    }
    return PRT_OK;
}
