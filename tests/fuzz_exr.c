/* fuzz_exr.c: libFuzzer target for the OpenEXR shim. Each input is written to the private
 * folder as input.exr and read twice: the colour (prt_exr_read) and two named channels
 * (prt_exr_read_channels); whatever the bytes, each read gives a finite image or an error
 * naming the file, no exception, crash, leak or hang. Built and run by tests/fuzz.cmake. */
#include "exr_io.h"
#include "fuzz_image.h"
#include "fuzz_util.h"

#include <stdint.h>
#include <string.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char path[512];
    strcpy(path, fuzz_write("input.exr", data, size));
    prt_image_t img = {0};
    prt_err_t err = {0};
    prt_rc_t rc = prt_exr_read(path, &img, &err);
    fuzz_image_check(rc, &img, &err, path, 0, false);

    static const char *const names[2] = {"G", "Y"};
    img = (prt_image_t){0};
    err = (prt_err_t){0};
    rc = prt_exr_read_channels(path, 2, names, &img, &err);
    fuzz_image_check(rc, &img, &err, path, 2, false);
    return 0;
}
