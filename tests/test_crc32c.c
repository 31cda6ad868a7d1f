/* test_crc32c.c: CRC-32C against its published check values, the hardware route against the
 * portable one over every alignment and length, and chaining. */
#include "testutil.h"

#include "crc32c.h"
#include "rng.h"

#include <string.h>

static void test_check_values(void **state)
{
    (void)state;
    /* The standard check value, and the iSCSI test vectors of RFC 3720 section B.4. */
    assert_int_equal(prt_crc32c(0, "123456789", 9), 0xE3069283u);
    assert_int_equal(prt_crc32c_portable(0, "123456789", 9), 0xE3069283u);
    uint8_t buf[32];
    memset(buf, 0, sizeof buf);
    assert_int_equal(prt_crc32c(0, buf, 32), 0x8A9136AAu);
    memset(buf, 0xFF, sizeof buf);
    assert_int_equal(prt_crc32c(0, buf, 32), 0x62A8AB43u);
    for (int i = 0; i < 32; i++) buf[i] = (uint8_t)i;
    assert_int_equal(prt_crc32c(0, buf, 32), 0x46DD794Eu);
    for (int i = 0; i < 32; i++) buf[i] = (uint8_t)(31 - i);
    assert_int_equal(prt_crc32c(0, buf, 32), 0x113FDB5Cu);
    assert_int_equal(prt_crc32c(0, NULL, 0), 0);
    assert_int_equal(prt_crc32c(0x1234, NULL, 0), 0x1234);
}

static void test_routes_agree_and_chain(void **state)
{
    (void)state;
    enum { N = 4096 };
    static uint8_t data[N + 8];
    prt_rng_t rng;
    prt_rng_seed(&rng, 7);
    for (size_t i = 0; i < sizeof data; i++) data[i] = (uint8_t)prt_rng_next(&rng);
    for (size_t off = 0; off < 8; off++)
        for (size_t len = 0; len < 300; len++)
            assert_int_equal(prt_crc32c(0, data + off, len), prt_crc32c_portable(0, data + off, len));
    uint32_t whole = prt_crc32c(0, data, N);
    assert_int_equal(whole, prt_crc32c_portable(0, data, N));
    for (size_t cut = 0; cut <= N; cut += 333) {
        assert_int_equal(prt_crc32c(prt_crc32c(0, data, cut), data + cut, N - cut), whole);
        assert_int_equal(prt_crc32c_portable(prt_crc32c_portable(0, data, cut), data + cut, N - cut),
                         whole);
    }
    /* A single flipped bit anywhere changes the value. */
    for (size_t bit = 0; bit < 8 * 64; bit++) {
        data[bit / 8] ^= (uint8_t)(1u << (bit % 8));
        assert_int_not_equal(prt_crc32c(0, data, N), whole);
        data[bit / 8] ^= (uint8_t)(1u << (bit % 8));
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_check_values),
        cmocka_unit_test(test_routes_agree_and_chain),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
