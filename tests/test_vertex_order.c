/* test_vertex_order.c: the cast order of vertex_order.h: every vertex once, each window of
 * the mesh's order whole and in place, Morton codes increasing inside it (ties by index),
 * and the codes themselves at points of known cells. */
#include "testutil.h"

#include "mesh.h"
#include "vertex_order.h"

#include <stdlib.h>
#include <string.h>

static void test_morton_codes(void **state)
{
    (void)state;
    const float lo[3] = {-1, 0, 2}, hi[3] = {1, 4, 3};
    const float p_lo[3] = {-1, 0, 2}, p_hi[3] = {1, 4, 3}, p_x[3] = {1, 0, 2};
    const float p_mid[3] = {0, 2, 2.5f}, p_out[3] = {-5, 9, 2};
    assert_int_equal(prt_morton3(p_lo, lo, hi), 0);
    assert_true(prt_morton3(p_hi, lo, hi) == (UINT64_C(1) << 63) - 1);
    assert_true(prt_morton3(p_x, lo, hi) == UINT64_C(0x1249249249249249));
    /* The box's centre: cell 2^20 on each axis, bit 20 of each, at 60, 61, 62. */
    assert_true(prt_morton3(p_mid, lo, hi) == (UINT64_C(7) << 60));
    /* Outside: clamped (x to the low end, y to the high end). */
    assert_true(prt_morton3(p_out, lo, hi) == UINT64_C(0x1249249249249249) << 1);
}

static void check_order(const prt_mesh_t *m, uint32_t window)
{
    prt_err_t err = {0};
    size_t V = m->vertex_count;
    uint32_t *order = malloc(V * sizeof *order);
    uint8_t *seen = calloc(V, 1);
    assert_true(order && seen);
    assert_int_equal(prt_vertex_order(m, window, order, &err), PRT_OK);
    for (size_t i = 0; i < V; i++) {
        assert_true(order[i] < V);
        assert_int_equal(seen[order[i]], 0);
        seen[order[i]] = 1;
        assert_int_equal(order[i] / window, i / window); /* in its own window */
        if (i % window == 0) continue;
        uint64_t a = prt_morton3(m->positions + 3 * order[i - 1], m->bounds_min, m->bounds_max);
        uint64_t b = prt_morton3(m->positions + 3 * order[i], m->bounds_min, m->bounds_max);
        assert_true(a < b || (a == b && order[i - 1] < order[i]));
    }
    free(order);
    free(seen);
}

static void test_windows(void **state)
{
    (void)state;
    prt_mesh_t *m = NULL;
    prt_err_t err = {0};
    assert_int_equal(prt_mesh_torus(40, 20, 1.0, 0.45, &m, &err), PRT_OK);
    assert_int_equal(m->vertex_count, 800);
    check_order(m, 64);
    check_order(m, 100); /* the last window shorter */
    check_order(m, 800);
    check_order(m, 1u << 20); /* one window, larger than the mesh */
    /* The whole mesh in one window is not the mesh's own order (the torus is laid out ring
     * by ring): the test above checks a real sort. */
    uint32_t *order = malloc(800 * sizeof *order);
    assert_non_null(order);
    assert_int_equal(prt_vertex_order(m, 800, order, &err), PRT_OK);
    size_t moved = 0;
    for (uint32_t i = 0; i < 800; i++) moved += order[i] != i;
    assert_true(moved > 400);
    assert_int_equal(prt_vertex_order(m, 0, order, &err), PRT_ERR_ARG);
    assert_non_null(strstr(err.msg, "window of 0"));
    free(order);
    prt_mesh_destroy(&m);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_morton_codes),
        cmocka_unit_test(test_windows),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
