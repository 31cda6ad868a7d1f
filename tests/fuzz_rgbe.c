/* fuzz_rgbe.c: libFuzzer target for the Radiance RGBE (.hdr) reader, on each input in memory
 * (prt_rgbe_read_stream): whatever the bytes, an RGB image of finite values >= 0 or an error
 * naming the input, no crash, leak or hang. Built and run by tests/fuzz.cmake. */
#include "fuzz_image.h"
#include "rgbe_io.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fuzz_image_stream(data, size, prt_rgbe_read_stream, "input.hdr", 3, true);
    return 0;
}
