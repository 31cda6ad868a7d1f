/* test_chunks.c: the cache's fixed chunks gathered from vertex ranges (coordinator/chunks.h):
 * whole chunks passed on in place, shared ones gathered, a vertex that comes again replacing
 * its bytes without completing a chunk early, and a chunk forgotten to be gathered again
 * (a wrong result computed again), lists of vertices in any order scattered to their
 * chunks, each with exact bytes. 10 vertices of 1 byte, chunks of
 * 4: [0, 4), [4, 8), [8, 10). */
#include "testutil.h"

#include "chunks.h"

#include <string.h>

static void test_gather_and_repeat(void **state)
{
    (void)state;
    chunks_t *ch = chunks_new(10, 4, 1, NULL);
    assert_non_null(ch);
    prt_cache_chunk_t out[4];
    size_t n = 9;
    prt_err_t err = {0};
    const uint8_t wrong[3] = {90, 91, 92}, right[3] = {0, 1, 2}, mid[3] = {3, 4, 5};
    assert_int_equal(chunks_add(ch, 0, 3, wrong, out, &n, &err), PRT_OK);
    assert_int_equal(n, 0);
    assert_int_equal(chunks_add(ch, 0, 3, right, out, &n, &err), PRT_OK); /* again: replaces */
    assert_int_equal(n, 0);
    assert_int_equal(chunks_add(ch, 3, 6, mid, out, &n, &err), PRT_OK);
    assert_int_equal(n, 1);
    assert_int_equal(out[0].index, 0);
    assert_int_equal(out[0].length, 4);
    const uint8_t want[4] = {0, 1, 2, 3};
    assert_memory_equal(out[0].data, want, 4);
    assert_true(chunks_held(ch, 0));
    assert_false(chunks_held(ch, 1));
    chunks_release(ch);
    chunks_destroy(&ch);
    chunks_destroy(&ch);
}

static void test_forget(void **state)
{
    (void)state;
    const uint8_t present[3] = {0, 0, 1};
    chunks_t *ch = chunks_new(10, 4, 1, present);
    prt_cache_chunk_t out[4];
    size_t n = 9;
    prt_err_t err = {0};
    const uint8_t all[10] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9};
    assert_int_equal(chunks_add(ch, 0, 6, all, out, &n, &err), PRT_OK);
    assert_int_equal(n, 1); /* chunk 0 whole, chunk 1 half gathered */
    chunks_release(ch);
    assert_false(chunks_forget(ch, 2)); /* present from the start */
    assert_true(chunks_forget(ch, 0));  /* completed: absent again */
    assert_false(chunks_held(ch, 0));
    assert_false(chunks_forget(ch, 0));
    assert_true(chunks_forget(ch, 1));  /* being gathered: from nothing */
    assert_false(chunks_forget(ch, 1));
    assert_false(chunks_forget(ch, 7)); /* no such chunk */
    assert_int_equal(chunks_add(ch, 6, 8, all + 6, out, &n, &err), PRT_OK);
    assert_int_equal(n, 0); /* vertices 4 and 5 were forgotten with chunk 1 */
    assert_int_equal(chunks_add(ch, 0, 6, all, out, &n, &err), PRT_OK);
    assert_int_equal(n, 2);
    assert_int_equal(out[0].index, 0);
    assert_int_equal(out[1].index, 1);
    assert_memory_equal(out[1].data, all + 4, 4);
    assert_int_equal(chunks_add(ch, 8, 10, all + 8, out, &n, &err), PRT_OK);
    assert_int_equal(n, 0); /* held: ignored */
    chunks_release(ch);
    chunks_destroy(&ch);
}

static void test_lists(void **state)
{
    (void)state;
    const uint8_t present[3] = {0, 0, 1};
    chunks_t *ch = chunks_new(10, 4, 1, present);
    assert_non_null(ch);
    prt_cache_chunk_t out[4];
    size_t n = 9;
    prt_err_t err = {0};
    /* Rows of vertices 5, 0, 9 (chunk 2: held, ignored), 3, 0 again (replaces), 7. */
    const uint32_t first[6] = {5, 0, 9, 3, 0, 7};
    const uint8_t rows1[6] = {105, 90, 109, 103, 100, 107};
    assert_int_equal(chunks_add_list(ch, first, 6, rows1, out, &n, &err), PRT_OK);
    assert_int_equal(n, 0);
    const uint32_t second[4] = {2, 6, 1, 4};
    const uint8_t rows2[4] = {102, 106, 101, 104};
    assert_int_equal(chunks_add_list(ch, second, 4, rows2, out, &n, &err), PRT_OK);
    assert_int_equal(n, 2); /* each completed by its last vertex, in the list's order */
    assert_int_equal(out[0].index, 0); /* by vertex 1 */
    assert_int_equal(out[1].index, 1); /* by vertex 4 */
    const uint8_t want0[4] = {100, 101, 102, 103}, want1[4] = {104, 105, 106, 107};
    assert_memory_equal(out[0].data, want0, 4);
    assert_memory_equal(out[1].data, want1, 4);
    assert_true(chunks_held(ch, 0) && chunks_held(ch, 1));
    chunks_release(ch);
    /* A range and a list fill one chunk together. */
    assert_true(chunks_forget(ch, 1));
    const uint8_t all[10] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9};
    assert_int_equal(chunks_add(ch, 4, 6, all + 4, out, &n, &err), PRT_OK);
    assert_int_equal(n, 0);
    const uint32_t rest[2] = {7, 6};
    const uint8_t rows3[2] = {7, 6};
    assert_int_equal(chunks_add_list(ch, rest, 2, rows3, out, &n, &err), PRT_OK);
    assert_int_equal(n, 1);
    assert_memory_equal(out[0].data, all + 4, 4);
    chunks_release(ch);
    chunks_destroy(&ch);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_lists),
        cmocka_unit_test(test_gather_and_repeat),
        cmocka_unit_test(test_forget),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
