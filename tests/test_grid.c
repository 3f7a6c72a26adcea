/* SPDX-License-Identifier: MIT */
/* The spatial hash grid finds exactly the brute-force neighbour sets: random
 * clouds, all particles in one cell, clouds built to collide in the hash
 * table, and clouds far from the origin, in 2D and 3D. */
#include "test_util.h"

#include <math.h>

#include "sph_internal.h"

static const sph_allocator heap = {NULL, NULL, NULL};

static uint32_t rng_state = 12345u;
static float frand(void) /* xorshift32 in [0, 1) */
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 17;
    rng_state ^= rng_state << 5;
    return (float)(rng_state >> 8) / 16777216.0f;
}

/* Checks grid neighbours of every point against brute force. */
static void check_against_brute_force(int dim, const float *x, uint32_t n, float h)
{
    sph_grid g;
    assert_int_equal(sph_grid_init(&g, &heap, dim, h, n), SPH_OK);
    sph_grid_build(&g, x, n);
    /* sorted copy, as the world keeps it */
    float *xs = malloc(sizeof(float) * (size_t)dim * n);
    unsigned char *seen = calloc(n, 1);
    for (uint32_t k = 0; k < n; ++k) memcpy(xs + dim * k, x + dim * g.perm[k], sizeof(float) * dim);
    const float h2 = h * h;
    uint64_t total = 0;
    for (uint32_t k = 0; k < n; ++k) {
        const float *p = xs + dim * k;
        memset(seen, 0, n);
        uint32_t found = 0;
        SPH_FOR_NEIGHBORS(&g, xs, p, h2, {
            uint32_t orig = g.perm[j];
            if (seen[orig]) fail_msg("point %u: neighbour %u reported twice", (unsigned)k, (unsigned)orig);
            seen[orig] = 1;
            ++found;
        });
        uint32_t expected = 0;
        for (uint32_t j = 0; j < n; ++j) {
            float r2 = 0.0f;
            for (int d = 0; d < dim; ++d) {
                float dd = p[d] - x[dim * j + d];
                r2 += dd * dd;
            }
            int in = r2 < h2;
            expected += (uint32_t)in;
            if (in != seen[j])
                fail_msg("point %u: neighbour %u %s", (unsigned)k, (unsigned)j, in ? "missed" : "spurious");
        }
        assert_int_equal(found, expected);
        total += found;
    }
    assert_true(total >= n); /* every point finds itself */
    free(xs);
    free(seen);
    sph_grid_free(&g, &heap);
}

static void random_cloud(int dim, float *x, uint32_t n, float extent, float offset)
{
    for (uint32_t i = 0; i < n * (uint32_t)dim; ++i) x[i] = offset + extent * frand();
}

static void test_random_cloud_2d(void **state)
{
    (void)state;
    float x[2 * 1500];
    random_cloud(2, x, 1500, 1.0f, -0.5f);
    check_against_brute_force(2, x, 1500, 0.05f);
}

static void test_random_cloud_3d(void **state)
{
    (void)state;
    float x[3 * 1500];
    random_cloud(3, x, 1500, 0.5f, -0.25f);
    check_against_brute_force(3, x, 1500, 0.06f);
}

static void test_all_in_one_cell(void **state)
{
    (void)state;
    for (int dim = 2; dim <= 3; ++dim) {
        float x[3 * 800];
        random_cloud(dim, x, 800, 0.0999f, 0.30001f); /* inside cell [0.3, 0.4) for h = 0.1 */
        sph_grid g;
        assert_int_equal(sph_grid_init(&g, &heap, dim, 0.1f, 800), SPH_OK);
        sph_grid_build(&g, x, 800);
        sph_i32 c0[3];
        sph_grid_cell_of(&g, x, c0);
        for (uint32_t k = 0; k < 800; ++k)
            for (int d = 0; d < dim; ++d) assert_int_equal(g.cell[3 * k + d], c0[d]);
        sph_grid_free(&g, &heap);
        check_against_brute_force(dim, x, 800, 0.1f);
    }
}

static void test_coincident_points(void **state)
{
    (void)state;
    float x[2 * 300];
    for (int i = 0; i < 600; ++i) x[i] = 0.25f; /* 300 particles at one point */
    check_against_brute_force(2, x, 300, 0.1f);
}

/* Cells far apart that share one bucket: a grid that compared only hash keys
 * would report particles of one as neighbours of the other. */
static void test_hash_collisions(void **state)
{
    (void)state;
    for (int dim = 2; dim <= 3; ++dim) {
        const uint32_t n = 600;
        const float h = 0.1f;
        sph_grid g;
        assert_int_equal(sph_grid_init(&g, &heap, dim, h, n), SPH_OK);
        const uint32_t target = sph_cell_hash(0, 0, 0, g.table_mask, dim);
        sph_i32 cells[64][3];
        int nc = 0;
        for (sph_i32 cz = dim == 3 ? -40 : 0; cz <= (dim == 3 ? 40 : 0) && nc < 64; ++cz)
            for (sph_i32 cy = -400; cy <= 400 && nc < 64; ++cy)
                for (sph_i32 cx = -400; cx <= 400 && nc < 64; ++cx)
                    if (sph_cell_hash(cx, cy, cz, g.table_mask, dim) == target) {
                        cells[nc][0] = cx;
                        cells[nc][1] = cy;
                        cells[nc][2] = cz;
                        ++nc;
                    }
        sph_grid_free(&g, &heap);
        assert_true(nc >= 8); /* enough colliding cells were found */
        float x[3 * 600];
        for (uint32_t i = 0; i < n; ++i) {
            const sph_i32 *c = cells[i % (uint32_t)nc];
            for (int d = 0; d < dim; ++d) x[dim * i + d] = ((float)c[d] + frand()) * h;
        }
        check_against_brute_force(dim, x, n, h);
        /* and check the collisions really happen in this cloud's grid */
        assert_int_equal(sph_grid_init(&g, &heap, dim, h, n), SPH_OK);
        sph_grid_build(&g, x, n);
        uint32_t bucket_size = g.cell_start[target + 1] - g.cell_start[target];
        assert_true(bucket_size >= n / 2);
        sph_grid_free(&g, &heap);
    }
}

static void test_far_from_origin_and_negative(void **state)
{
    (void)state;
    float x[2 * 1000];
    random_cloud(2, x, 500, 0.5f, 3000.0f);
    random_cloud(2, x + 1000, 500, 0.5f, -3000.5f);
    check_against_brute_force(2, x, 1000, 0.05f);
}

static void test_counting_sort_is_stable_and_complete(void **state)
{
    (void)state;
    float x[2 * 2000];
    random_cloud(2, x, 2000, 2.0f, -1.0f);
    sph_grid g;
    assert_int_equal(sph_grid_init(&g, &heap, 2, 0.05f, 2000), SPH_OK);
    sph_grid_build(&g, x, 2000);
    unsigned char seen[2000] = {0};
    for (uint32_t k = 0; k < 2000; ++k) {
        assert_true(g.perm[k] < 2000);
        assert_false(seen[g.perm[k]]);
        seen[g.perm[k]] = 1;
    }
    assert_int_equal(g.cell_start[g.table_mask + 1], 2000);
    for (uint32_t b = 0; b <= g.table_mask; ++b) {
        assert_true(g.cell_start[b] <= g.cell_start[b + 1]);
        for (uint32_t k = g.cell_start[b]; k + 1 < g.cell_start[b + 1]; ++k)
            assert_true(g.perm[k] < g.perm[k + 1]);
    }
    sph_grid_free(&g, &heap);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_random_cloud_2d),
        cmocka_unit_test(test_random_cloud_3d),
        cmocka_unit_test(test_all_in_one_cell),
        cmocka_unit_test(test_coincident_points),
        cmocka_unit_test(test_hash_collisions),
        cmocka_unit_test(test_far_from_origin_and_negative),
        cmocka_unit_test(test_counting_sort_is_stable_and_complete),
    };
    return cmocka_run_group_tests_name("grid", tests, NULL, NULL);
}
