/* fuzz_png.c: libFuzzer target for the PNG reader. Each input is written to the private
 * folder as input.png and read (prt_png_read_rgb8); whatever the bytes, the read gives an
 * RGB image or an error naming the file with nothing allocated, no crash, leak or hang.
 * Built and run by tests/fuzz.cmake. */
#include "fuzz_util.h"
#include "png_io.h"

#include <stdlib.h>
#include <string.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char path[512];
    strcpy(path, fuzz_write("input.png", data, size));
    int w = -1, h = -1;
    uint8_t *rgb = NULL;
    prt_err_t err = {0};
    prt_rc_t rc = prt_png_read_rgb8(path, &w, &h, &rgb, &err);
    if (rc == PRT_OK) {
        fuzz_check(rgb && w >= 1 && h >= 1 && w <= PRT_PNG_MAX_SIDE && h <= PRT_PNG_MAX_SIDE,
                   "a read PNG has pixels and a size within the limits");
        volatile uint8_t sum = 0; /* every byte is readable (ASan checks the reads) */
        for (size_t i = 0; i < (size_t)w * (size_t)h * 3; i++) sum += rgb[i];
        (void)sum;
    } else {
        fuzz_check(!rgb && w == 0 && h == 0 && fuzz_msg_names(err.msg, path),
                   "a failed read leaves nothing and names the file");
    }
    free(rgb);
    return 0;
}
