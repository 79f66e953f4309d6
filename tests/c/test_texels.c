/* test_texels.c - texel rasterization and dilation (pvacc_texels.h). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "pvacc_texels.h"

/* Is the point inside the triangle, by a plain half-plane test with a margin:
 * +1 clearly inside, -1 clearly outside, 0 too close to an edge to say. */
static int classify(const float *t, double u, double v, double eps)
{
    double s = 0.0;
    int sign = 0;
    double w[3];
    for (int e = 0; e < 3; e++) {
        const float *a = t + 2 * e, *b = t + 2 * ((e + 1) % 3);
        w[e] = ((double)b[0] - a[0]) * (v - a[1]) - ((double)b[1] - a[1]) * (u - a[0]);
        s += fabs(w[e]);
    }
    (void)s;
    int pos = 0, neg = 0, near = 0;
    for (int e = 0; e < 3; e++) {
        if (fabs(w[e]) < eps)
            near++;
        else if (w[e] > 0)
            pos++;
        else
            neg++;
    }
    if (near)
        sign = (pos && neg) ? -1 : 0;
    else
        sign = (pos == 3 || neg == 3) ? 1 : -1;
    return sign;
}

static void test_full_square_two_triangles(void **state)
{
    (void)state;
    const uint32_t W = 7, H = 5;
    const float uvs[12] = {0, 0, 1, 0, 1, 1, /* */ 0, 0, 1, 1, 0, 1};
    int32_t tri[35];
    float bary[35 * 3];
    pvacc_texel_overlap ov;
    assert_int_equal(pvacc_texels_rasterize(W, H, uvs, 2, tri, bary, &ov), PVACC_OK);
    assert_int_equal(ov.texels, 0);
    for (uint32_t j = 0; j < H; j++)
        for (uint32_t i = 0; i < W; i++) {
            size_t k = j * W + i;
            double u = (i + 0.5) / W, v = (j + 0.5) / H;
            assert_true(tri[k] == 0 || tri[k] == 1);
            int c = classify(uvs + 6 * tri[k], u, v, 1e-9);
            assert_true(c >= 0);
            /* barycentric coordinates reproduce the texel centre */
            const float *t = uvs + 6 * tri[k];
            double bu = bary[3 * k] * t[0] + bary[3 * k + 1] * t[2] + bary[3 * k + 2] * t[4];
            double bv = bary[3 * k] * t[1] + bary[3 * k + 1] * t[3] + bary[3 * k + 2] * t[5];
            assert_true(fabs(bu - u) < 1e-6);
            assert_true(fabs(bv - v) < 1e-6);
            assert_true(fabs(bary[3 * k] + bary[3 * k + 1] + bary[3 * k + 2] - 1.0) < 1e-6);
        }
}

/* A fan of triangles around the image centre whose edges pass exactly through
 * texel centres: every centre is owned by exactly one triangle. */
static void test_shared_edges_exactly_on_centres(void **state)
{
    (void)state;
    const uint32_t W = 8, H = 8;
    /* centre (0.5625, 0.5625) is texel (4,4)'s centre; corners and edge midpoints */
    const float c = 4.5f / 8.0f;
    const float ring[8][2] = {{0, 0}, {c, 0}, {1, 0}, {1, c}, {1, 1}, {c, 1}, {0, 1}, {0, c}};
    float uvs[8 * 6];
    for (int k = 0; k < 8; k++) {
        const float *a = ring[k], *b = ring[(k + 1) % 8];
        float t[6] = {c, c, a[0], a[1], b[0], b[1]};
        if (k % 2) { /* mixed windings */
            t[2] = b[0];
            t[3] = b[1];
            t[4] = a[0];
            t[5] = a[1];
        }
        memcpy(uvs + 6 * k, t, sizeof t);
    }
    int32_t tri[64];
    pvacc_texel_overlap ov;
    assert_int_equal(pvacc_texels_rasterize(W, H, uvs, 8, tri, NULL, &ov), PVACC_OK);
    assert_int_equal(ov.texels, 0);
    for (int k = 0; k < 64; k++)
        assert_true(tri[k] >= 0 && tri[k] < 8);
    /* a texel clearly inside triangle 0 (the bottom-left one) */
    assert_int_equal(tri[0 * W + 2], 0);
}

static void test_partial_triangle_matches_brute_force(void **state)
{
    (void)state;
    const uint32_t W = 33, H = 17;
    const float uvs[6] = {0.1f, 0.12f, 0.93f, 0.3f, 0.41f, 0.88f};
    int32_t *tri = malloc(W * H * sizeof *tri);
    assert_non_null(tri);
    assert_int_equal(pvacc_texels_rasterize(W, H, uvs, 1, tri, NULL, NULL), PVACC_OK);
    int inside = 0;
    for (uint32_t j = 0; j < H; j++)
        for (uint32_t i = 0; i < W; i++) {
            int c = classify(uvs, (i + 0.5) / W, (j + 0.5) / H, 1e-9);
            if (c > 0) {
                assert_int_equal(tri[j * W + i], 0);
                inside++;
            } else if (c < 0) {
                assert_int_equal(tri[j * W + i], -1);
            }
        }
    assert_true(inside > 100);
    free(tri);
}

static void test_overlap_reported_last_wins(void **state)
{
    (void)state;
    const uint32_t W = 10, H = 10;
    const float uvs[18] = {0, 0, 0.5f, 0, 0, 0.5f,           /* 0 */
                           0.6f, 0.6f, 1, 0.6f, 0.6f, 1,    /* 1: separate */
                           0, 0, 0, 0.5f, 0.5f, 0};         /* 2: = 0 mirrored */
    int32_t tri[100];
    pvacc_texel_overlap ov;
    assert_int_equal(pvacc_texels_rasterize(W, H, uvs, 3, tri, NULL, &ov), PVACC_OK);
    assert_true(ov.texels > 0);
    assert_int_equal(ov.first_triangle, 0);
    assert_int_equal(ov.second_triangle, 2);
    for (int k = 0; k < 100; k++)
        assert_true(tri[k] != 0); /* triangle 2 won everywhere triangle 0 was */
    assert_int_equal(tri[0], 2);
    /* without triangle 2: no overlap */
    assert_int_equal(pvacc_texels_rasterize(W, H, uvs, 2, tri, NULL, &ov), PVACC_OK);
    assert_int_equal(ov.texels, 0);
    assert_int_equal(tri[0], 0);
}

static void test_extra_samples_for_tiny_faces(void **state)
{
    (void)state;
    const uint32_t W = 4, H = 4;
    /* face 0: big triangle; face 1: two tiny triangles inside texel (3,3),
     * away from its centre; face 2: a degenerate triangle only */
    const float uvs[24] = {0, 0, 0.7f, 0, 0, 0.7f,
                           0.76f, 0.76f, 0.78f, 0.76f, 0.76f, 0.78f,
                           0.76f, 0.76f, 0.79f, 0.76f, 0.76f, 0.79f,
                           0.1f, 0.9f, 0.1f, 0.9f, 0.1f, 0.9f};
    const uint32_t group[4] = {0, 1, 1, 2};
    int32_t tri[16];
    assert_int_equal(pvacc_texels_rasterize(W, H, uvs, 4, tri, NULL, NULL), PVACC_OK);
    uint32_t texels[3], etri[3], etex[3];
    float ebary[9];
    size_t count = 99;
    assert_int_equal(pvacc_texels_extra_samples(W, H, uvs, 4, group, 3, tri, texels, etri,
                                                ebary, etex, &count),
                     PVACC_OK);
    assert_true(texels[0] > 0);
    assert_int_equal(texels[1], 0);
    assert_int_equal(texels[2], 0);
    assert_int_equal(count, 2);
    assert_int_equal(etri[0], 2); /* the larger of face 1's triangles */
    assert_int_equal(etex[0], 3 * W + 3);
    assert_int_equal(etri[1], 3);
    assert_int_equal(etex[1], 3 * W + 0);
    assert_true(fabs(ebary[0] - 1.0 / 3.0) < 1e-7);
    /* each triangle its own group */
    assert_int_equal(pvacc_texels_extra_samples(W, H, uvs, 4, NULL, 4, tri, NULL, NULL, NULL,
                                                NULL, &count),
                     PVACC_OK);
    assert_int_equal(count, 3);
    assert_int_equal(pvacc_texels_extra_samples(W, H, uvs, 4, NULL, 3, tri, NULL, NULL, NULL,
                                                NULL, &count),
                     PVACC_ERROR_INVALID_ARGUMENT);
}

static void test_dilate_margin(void **state)
{
    (void)state;
    const uint32_t W = 9, H = 9;
    float px[81 * 2];
    uint8_t mask[81];
    memset(mask, 0, sizeof mask);
    for (int k = 0; k < 81 * 2; k++)
        px[k] = -1.0f;
    mask[4 * W + 4] = 1;
    px[(4 * W + 4) * 2] = 0.25f;
    px[(4 * W + 4) * 2 + 1] = 2.0f;
    mask[4 * W + 5] = 7; /* any nonzero counts as filled */
    px[(4 * W + 5) * 2] = 0.75f;
    px[(4 * W + 5) * 2 + 1] = 2.0f;
    assert_int_equal(pvacc_texels_dilate(W, H, 2, px, mask, 2), PVACC_OK);
    for (uint32_t j = 0; j < H; j++)
        for (uint32_t i = 0; i < W; i++) {
            size_t k = j * W + i;
            int dj = abs((int)j - 4);
            int di = (int)i < 4 ? 4 - (int)i : ((int)i > 5 ? (int)i - 5 : 0);
            int within = (di > dj ? di : dj) <= 2;
            assert_int_equal(mask[k], within ? 1 : 0);
            if (!within) {
                assert_true(px[2 * k] == -1.0f);
            } else {
                assert_true(px[2 * k] >= 0.25f && px[2 * k] <= 0.75f);
                assert_true(px[2 * k + 1] == 2.0f);
            }
        }
    /* originals untouched; the texel left of the pair sees only the 0.25 one */
    assert_true(px[(4 * W + 4) * 2] == 0.25f);
    assert_true(px[(4 * W + 3) * 2] == 0.25f);
    assert_true(fabs(px[(3 * W + 4) * 2] - 0.5f) < 1e-7);
    /* margin 0 leaves everything */
    float before[81 * 2];
    memcpy(before, px, sizeof px);
    assert_int_equal(pvacc_texels_dilate(W, H, 2, px, mask, 0), PVACC_OK);
    assert_memory_equal(before, px, sizeof px);
}

static void test_invalid_arguments(void **state)
{
    (void)state;
    int32_t tri[4];
    const float uvs[6] = {0, 0, 1, 0, 0, NAN};
    assert_int_equal(pvacc_texels_rasterize(0, 2, uvs, 0, tri, NULL, NULL),
                     PVACC_ERROR_INVALID_ARGUMENT);
    assert_int_equal(pvacc_texels_rasterize(2, 2, uvs, 1, tri, NULL, NULL),
                     PVACC_ERROR_INVALID_ARGUMENT);
    assert_int_equal(pvacc_texels_rasterize(2, 2, NULL, 1, tri, NULL, NULL),
                     PVACC_ERROR_INVALID_ARGUMENT);
    assert_int_equal(pvacc_texels_rasterize(PVACC_TEXELS_MAX_SIDE + 1, 1, uvs, 0, tri, NULL, NULL),
                     PVACC_ERROR_INVALID_ARGUMENT);
    assert_int_equal(pvacc_texels_rasterize(2, 2, uvs, 0, tri, NULL, NULL), PVACC_OK);
    for (int k = 0; k < 4; k++)
        assert_int_equal(tri[k], -1);
    float px[4];
    uint8_t mask[4] = {0};
    assert_int_equal(pvacc_texels_dilate(2, 2, 0, px, mask, 1), PVACC_ERROR_INVALID_ARGUMENT);
    assert_int_equal(pvacc_texels_dilate(2, 2, 1, NULL, mask, 1), PVACC_ERROR_INVALID_ARGUMENT);
}

/* Footprints: the fragments of every triangle tile it (area shares sum to 1)
 * and no texel is covered more than once, for random triangles and for a
 * texel-aligned quad split along its diagonal; overlaps and UVs outside the
 * image are reported. */
static void test_fragments_tile_triangles(void **state)
{
    (void)state;
    enum { T = 64, W = 19, H = 13 };
    float uvs[6 * T];
    srand(7);
    for (int k = 0; k < 6 * T; ++k) uvs[k] = 0.02f + 0.96f * (float)rand() / (float)RAND_MAX;
    pvacc_texel_fragments *f;
    assert_int_equal(pvacc_texels_fragments_create(W, H, uvs, T, &f), PVACC_OK);
    pvacc_texel_fragments_info info;
    assert_int_equal(pvacc_texels_fragments_get_info(f, &info), PVACC_OK);
    uint32_t *tri = malloc(info.fragment_count * sizeof *tri);
    double *share = malloc(info.fragment_count * sizeof *share);
    assert_int_equal(pvacc_texels_fragments_get(f, NULL, tri, share, NULL, NULL), PVACC_OK);
    double sum[T] = {0};
    for (uint64_t k = 0; k < info.fragment_count; ++k) sum[tri[k]] += share[k];
    for (int t = 0; t < T; ++t) assert_true(fabs(sum[t] - 1) < 1e-9);
    assert_true(info.outside_fraction_max < 1e-9);
    assert_true(info.overlap.texels > 0); /* random triangles overlap */
    free(tri), free(share);
    pvacc_texels_fragments_destroy(f);

    /* one texel-aligned quad (texels 2..5 x 1..3 of an 8 x 4 grid), two triangles */
    const float quad[12] = {0.25f, 0.25f, 0.75f, 0.25f, 0.75f, 1.0f, 0.25f, 0.25f, 0.75f, 1.0f, 0.25f, 1.0f};
    assert_int_equal(pvacc_texels_fragments_create(8, 4, quad, 2, &f), PVACC_OK);
    assert_int_equal(pvacc_texels_fragments_get_info(f, &info), PVACC_OK);
    assert_int_equal(info.overlap.texels, 0);
    uint32_t texel[64];
    double frac[64];
    assert_true(info.fragment_count <= 64);
    assert_int_equal(pvacc_texels_fragments_get(f, texel, tri = (uint32_t[64]){0}, frac, NULL, NULL), PVACC_OK);
    double cover[32] = {0};
    for (uint64_t k = 0; k < info.fragment_count; ++k) cover[texel[k]] += frac[k] * 6.0; /* a triangle is 6 texels */
    for (int j = 0; j < 4; ++j)
        for (int i = 0; i < 8; ++i) {
            int inside = i >= 2 && i < 6 && j >= 1;
            assert_true(fabs(cover[j * 8 + i] - (inside ? 1.0 : 0.0)) < 1e-9);
        }
    pvacc_texels_fragments_destroy(f);

    /* a quarter of a triangle outside the image (u > 1) */
    const float outside[6] = {0.5f, 0.2f, 1.5f, 0.2f, 0.5f, 0.8f};
    assert_int_equal(pvacc_texels_fragments_create(8, 8, outside, 1, &f), PVACC_OK);
    assert_int_equal(pvacc_texels_fragments_get_info(f, &info), PVACC_OK);
    assert_true(fabs(info.outside_fraction_max - 0.25) < 1e-6 && info.outside_triangle == 0);
    pvacc_texels_fragments_destroy(f);
    assert_int_equal(pvacc_texels_fragments_create(0, 8, outside, 1, &f), PVACC_ERROR_INVALID_ARGUMENT);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_full_square_two_triangles),
        cmocka_unit_test(test_shared_edges_exactly_on_centres),
        cmocka_unit_test(test_partial_triangle_matches_brute_force),
        cmocka_unit_test(test_overlap_reported_last_wins),
        cmocka_unit_test(test_extra_samples_for_tiny_faces),
        cmocka_unit_test(test_dilate_margin),
        cmocka_unit_test(test_invalid_arguments),
        cmocka_unit_test(test_fragments_tile_triangles),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
