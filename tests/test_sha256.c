/* test_sha256.c: SHA-256 against the FIPS 180-4 / NIST example vectors, incremental feeding
 * in every split and in pieces from unaligned addresses, a forked state, and the hex form. */
#include "testutil.h"

#include "sha256.h"

#include <stdlib.h>
#include <string.h>

static void expect_hex(const uint8_t d[32], const char *hex)
{
    char got[65];
    prt_sha256_hex(d, got);
    assert_string_equal(got, hex);
}

static void test_empty(void **state)
{
    (void)state;
    uint8_t d[32];
    prt_sha256(NULL, 0, d);
    expect_hex(d, "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
}

static void test_abc(void **state)
{
    (void)state;
    uint8_t d[32];
    prt_sha256("abc", 3, d);
    expect_hex(d, "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
}

static const char *MSG448 = "abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq";
static const char *HEX448 = "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1";

static void test_448_bits(void **state)
{
    (void)state;
    uint8_t d[32];
    assert_int_equal(strlen(MSG448), 56);
    prt_sha256(MSG448, 56, d);
    expect_hex(d, HEX448);
}

/* The 896-bit message of FIPS 180-2 appendix B (two blocks after padding). */
static void test_896_bits(void **state)
{
    (void)state;
    const char *m = "abcdefghbcdefghicdefghijdefghijkefghijklfghijklmghijklmnhijklmno"
                    "ijklmnopjklmnopqklmnopqrlmnopqrsmnopqrstnopqrstu";
    uint8_t d[32];
    prt_sha256(m, strlen(m), d);
    expect_hex(d, "cf5b16a778af8380036ce59e7b0492370b249b11e8f07a51afac45037afee9d1");
}

static void test_million_a(void **state)
{
    (void)state;
    size_t n = 1000000;
    char *a = malloc(n);
    assert_non_null(a);
    memset(a, 'a', n);
    uint8_t d[32];
    prt_sha256(a, n, d);
    expect_hex(d, "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
    /* The same in uneven pieces (1, 2, ..., 999 bytes): exercises partial blocks. */
    prt_sha256_t ctx;
    prt_sha256_init(&ctx);
    size_t done = 0, piece = 1;
    while (done < n) {
        size_t k = piece < n - done ? piece : n - done;
        prt_sha256_update(&ctx, a + done, k);
        done += k;
        piece = piece % 999 + 1;
    }
    prt_sha256_final(&ctx, d);
    expect_hex(d, "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
    free(a);
}

/* Every split point of the 448-bit message gives the same digest. */
static void test_every_split(void **state)
{
    (void)state;
    for (size_t cut = 0; cut <= 56; cut++) {
        prt_sha256_t ctx;
        uint8_t d[32];
        prt_sha256_init(&ctx);
        prt_sha256_update(&ctx, MSG448, cut);
        prt_sha256_update(&ctx, MSG448 + cut, 56 - cut);
        prt_sha256_final(&ctx, d);
        expect_hex(d, HEX448);
    }
}

/* Lengths around the padding boundary (55, 56, 63, 64, 65 bytes) against known digests of
 * runs of 'a'. */
static void test_padding_boundaries(void **state)
{
    (void)state;
    static const struct { size_t n; const char *hex; } cases[] = {
        {55, "9f4390f8d30c2dd92ec9f095b65e2b9ae9b0a925a5258e241c9f1e910f734318"},
        {56, "b35439a4ac6f0948b6d6f9e3c6af0f5f590ce20f1bde7090ef7970686ec6738a"},
        {63, "7d3e74a05d7db15bce4ad9ec0658ea98e3f06eeecf16b4c6fff2da457ddc2f34"},
        {64, "ffe054fe7ae0cb6dc65c3af9b61d5209f439851db43d0ba5997337df154668eb"},
        {65, "635361c48bb9eab14198e76ea8ab7f1a41685d6ad62aa9146d301d4f17eb0ae0"},
    };
    char a[65];
    memset(a, 'a', sizeof a);
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        uint8_t d[32];
        prt_sha256(a, cases[i].n, d);
        expect_hex(d, cases[i].hex);
    }
}

/* len bytes of seeded xorshift noise, the caller frees them. */
static uint8_t *seeded_bytes(size_t len)
{
    uint8_t *buf = malloc(len);
    assert_non_null(buf);
    uint64_t x = 0x9e3779b97f4a7c15u;
    for (size_t i = 0; i < len; i++) {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        buf[i] = (uint8_t)(x >> 24);
    }
    return buf;
}

/* The digest of len bytes at data, fed in pieces of piece bytes. */
static void digest_in_pieces(const uint8_t *data, size_t len, size_t piece, uint8_t d[32])
{
    prt_sha256_t ctx;
    prt_sha256_init(&ctx);
    for (size_t done = 0; done < len; done += piece)
        prt_sha256_update(&ctx, data + done, piece < len - done ? piece : len - done);
    prt_sha256_final(&ctx, d);
}

/* A megabyte of seeded bytes has the digest sha256sum gives it; fed in pieces from unaligned
 * addresses, every length up to 300 and lengths of many blocks give the one-shot digest. */
static void test_pieces_agree(void **state)
{
    (void)state;
    size_t n = (1 << 20) + 7;
    uint8_t *buf = seeded_bytes(n);
    uint8_t a[32], b[32];
    prt_sha256(buf, n, a);
    expect_hex(a, "ae7c5dfeca9f0733febd3fc1817c6e424a79edf4863c7f4c35d182ee2381de5f");
    for (size_t len = 0; len <= 300; len++) {
        prt_sha256(buf + 1, len, a);
        digest_in_pieces(buf + 1, len, 1, b);
        assert_memory_equal(a, b, 32);
    }
    static const size_t pieces[] = {1, 63, 64, 65, 4096, 1 << 20};
    for (size_t off = 0; off < 4; off++)
        for (size_t i = 0; i < sizeof pieces / sizeof pieces[0]; i++) {
            size_t len = n - 4 - 3 * i;
            prt_sha256(buf + off, len, a);
            digest_in_pieces(buf + off, len, pieces[i], b);
            assert_memory_equal(a, b, 32);
        }
    free(buf);
}

/* A copied state forks the hash: each copy goes on from the common prefix on its own. */
static void test_fork(void **state)
{
    (void)state;
    prt_sha256_t ctx, fork;
    uint8_t d[32];
    prt_sha256_init(&ctx);
    prt_sha256_update(&ctx, MSG448, 30);
    fork = ctx;
    prt_sha256_update(&ctx, MSG448 + 30, 56 - 30);
    prt_sha256_final(&ctx, d);
    expect_hex(d, HEX448);
    prt_sha256_final(&fork, d);
    uint8_t want[32];
    prt_sha256(MSG448, 30, want);
    assert_memory_equal(d, want, 32);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_empty),          cmocka_unit_test(test_abc),
        cmocka_unit_test(test_448_bits),       cmocka_unit_test(test_896_bits),
        cmocka_unit_test(test_million_a),      cmocka_unit_test(test_every_split),
        cmocka_unit_test(test_padding_boundaries), cmocka_unit_test(test_pieces_agree),
        cmocka_unit_test(test_fork),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
