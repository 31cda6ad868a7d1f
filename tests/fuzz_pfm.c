/* fuzz_pfm.c: libFuzzer target for the Portable Float Map (.pfm) reader, on each input in
 * memory (prt_pfm_read_stream): whatever the bytes, a grey or RGB image of finite values or
 * an error naming the input, no crash, leak or hang. Built and run by tests/fuzz.cmake. */
#include "fuzz_image.h"
#include "pfm_io.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fuzz_image_stream(data, size, prt_pfm_read_stream, "input.pfm", 0, false);
    return 0;
}
