/* texels.c - texel rasterization of UV triangles and margin dilation
 * (pvacc_texels.h). */
#include "pvacc_texels.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static int size_ok(uint32_t width, uint32_t height)
{
    return width > 0 && height > 0 && width <= PVACC_TEXELS_MAX_SIDE &&
           height <= PVACC_TEXELS_MAX_SIDE &&
           (uint64_t)width * height <= (uint64_t)SIZE_MAX / (3 * sizeof(float));
}

/* Edge function of point p against the edge a-b, computed exactly
 * antisymmetrically: edge(a, b, p) == -edge(b, a, p) bit for bit, because the
 * arithmetic is always done from the lexicographically smaller endpoint. */
static double edge_value(const double a[2], const double b[2], const double p[2])
{
    int swap = (b[0] < a[0]) || (b[0] == a[0] && b[1] < a[1]);
    const double *s = swap ? b : a;
    const double *e = swap ? a : b;
    double w = (e[0] - s[0]) * (p[1] - s[1]) - (e[1] - s[1]) * (p[0] - s[0]);
    return swap ? -w : w;
}

/* Tie rule for centres exactly on an edge a->b of a counter-clockwise
 * triangle: the same edge traversed the other way by the neighbour gets the
 * opposite answer, so exactly one of the two owns the centre. */
static int edge_owns_ties(const double a[2], const double b[2])
{
    double dx = b[0] - a[0], dy = b[1] - a[1];
    return dy < 0.0 || (dy == 0.0 && dx > 0.0);
}

static int inside_edge(double w, int owns_ties)
{
    return w > 0.0 || (w == 0.0 && owns_ties);
}

static double uv_area2(const float *t)
{
    return ((double)t[2] - t[0]) * ((double)t[5] - t[1]) -
           ((double)t[3] - t[1]) * ((double)t[4] - t[0]);
}

pvacc_status pvacc_texels_rasterize(uint32_t width, uint32_t height, const float *uvs,
                                    uint32_t triangle_count, int32_t *out_triangle,
                                    float *out_bary, pvacc_texel_overlap *out_overlap)
{
    if (!size_ok(width, height) || (!uvs && triangle_count > 0) || !out_triangle ||
        triangle_count > (uint32_t)INT32_MAX)
        return PVACC_ERROR_INVALID_ARGUMENT;
    for (uint64_t k = 0; k < (uint64_t)triangle_count * 6; k++)
        if (!isfinite(uvs[k]))
            return PVACC_ERROR_INVALID_ARGUMENT;

    size_t n = (size_t)width * height;
    for (size_t k = 0; k < n; k++)
        out_triangle[k] = -1;
    if (out_bary)
        memset(out_bary, 0, n * 3 * sizeof(float));
    pvacc_texel_overlap overlap = {0, 0, 0};

    for (uint32_t t = 0; t < triangle_count; t++) {
        const float *uv = uvs + (size_t)t * 6;
        /* texel space: texel centres at integer coordinates */
        double v[3][2];
        for (int c = 0; c < 3; c++) {
            v[c][0] = (double)uv[2 * c] * width - 0.5;
            v[c][1] = (double)uv[2 * c + 1] * height - 0.5;
        }
        /* counter-clockwise order o[], remembering original vertex numbers */
        int o[3] = {0, 1, 2};
        double area = edge_value(v[0], v[1], v[2]);
        if (area == 0.0)
            continue;
        if (area < 0.0) {
            o[1] = 2;
            o[2] = 1;
            area = -area;
        }
        const double *p0 = v[o[0]], *p1 = v[o[1]], *p2 = v[o[2]];
        int tie0 = edge_owns_ties(p1, p2); /* edge opposite p0 */
        int tie1 = edge_owns_ties(p2, p0);
        int tie2 = edge_owns_ties(p0, p1);

        double xmin = fmin(p0[0], fmin(p1[0], p2[0]));
        double xmax = fmax(p0[0], fmax(p1[0], p2[0]));
        double ymin = fmin(p0[1], fmin(p1[1], p2[1]));
        double ymax = fmax(p0[1], fmax(p1[1], p2[1]));
        if (xmax < 0.0 || ymax < 0.0 || xmin > (double)width - 1 || ymin > (double)height - 1)
            continue;
        long i0 = (long)ceil(fmax(xmin, 0.0));
        long i1 = (long)floor(fmin(xmax, (double)width - 1));
        long j0 = (long)ceil(fmax(ymin, 0.0));
        long j1 = (long)floor(fmin(ymax, (double)height - 1));

        for (long j = j0; j <= j1; j++) {
            for (long i = i0; i <= i1; i++) {
                double p[2] = {(double)i, (double)j};
                double w0 = edge_value(p1, p2, p);
                if (!inside_edge(w0, tie0))
                    continue;
                double w1 = edge_value(p2, p0, p);
                if (!inside_edge(w1, tie1))
                    continue;
                double w2 = edge_value(p0, p1, p);
                if (!inside_edge(w2, tie2))
                    continue;
                size_t idx = (size_t)j * width + (size_t)i;
                int32_t previous = out_triangle[idx];
                if (previous >= 0) {
                    if (overlap.texels == 0) {
                        overlap.first_triangle = (uint32_t)previous;
                        overlap.second_triangle = t;
                    }
                    overlap.texels++;
                }
                out_triangle[idx] = (int32_t)t;
                if (out_bary) {
                    double b[3];
                    b[o[0]] = w0 / area;
                    b[o[1]] = w1 / area;
                    b[o[2]] = w2 / area;
                    double s = b[0] + b[1] + b[2];
                    for (int c = 0; c < 3; c++)
                        out_bary[idx * 3 + (size_t)c] = (float)(b[c] / s);
                }
            }
        }
    }
    if (out_overlap)
        *out_overlap = overlap;
    return PVACC_OK;
}

pvacc_status pvacc_texels_extra_samples(uint32_t width, uint32_t height, const float *uvs,
                                        uint32_t triangle_count, const uint32_t *triangle_group,
                                        uint32_t group_count, const int32_t *texel_triangle,
                                        uint32_t *out_group_texels, uint32_t *out_triangle,
                                        float *out_bary, uint32_t *out_texel, size_t *out_count)
{
    if (!size_ok(width, height) || (!uvs && triangle_count > 0) || !texel_triangle || !out_count)
        return PVACC_ERROR_INVALID_ARGUMENT;
    if (!triangle_group && group_count != triangle_count)
        return PVACC_ERROR_INVALID_ARGUMENT;
    *out_count = 0;
    if (triangle_group)
        for (uint32_t t = 0; t < triangle_count; t++)
            if (triangle_group[t] >= group_count)
                return PVACC_ERROR_INVALID_ARGUMENT;
    if (group_count == 0)
        return PVACC_OK;

    uint32_t *texels = calloc(group_count, sizeof *texels);
    int64_t *best = malloc((size_t)group_count * sizeof *best);
    double *best_area = malloc((size_t)group_count * sizeof *best_area);
    if (!texels || !best || !best_area) {
        free(texels);
        free(best);
        free(best_area);
        return PVACC_ERROR_OUT_OF_MEMORY;
    }
    size_t n = (size_t)width * height;
    for (size_t k = 0; k < n; k++) {
        int32_t t = texel_triangle[k];
        if (t >= 0 && (uint32_t)t < triangle_count) {
            uint32_t g = triangle_group ? triangle_group[t] : (uint32_t)t;
            texels[g]++;
        }
    }
    for (uint32_t g = 0; g < group_count; g++) {
        best[g] = -1;
        best_area[g] = -1.0;
    }
    for (uint32_t t = 0; t < triangle_count; t++) {
        uint32_t g = triangle_group ? triangle_group[t] : t;
        double a = fabs(uv_area2(uvs + (size_t)t * 6));
        if (!isfinite(a))
            a = 0.0;
        if (a > best_area[g]) {
            best_area[g] = a;
            best[g] = t;
        }
    }
    size_t count = 0;
    for (uint32_t g = 0; g < group_count; g++) {
        if (texels[g] > 0 || best[g] < 0)
            continue;
        uint32_t t = (uint32_t)best[g];
        const float *uv = uvs + (size_t)t * 6;
        double cu = ((double)uv[0] + uv[2] + uv[4]) / 3.0;
        double cv = ((double)uv[1] + uv[3] + uv[5]) / 3.0;
        double fi = floor(cu * width), fj = floor(cv * height);
        long i = (long)fmin(fmax(fi, 0.0), (double)width - 1);
        long j = (long)fmin(fmax(fj, 0.0), (double)height - 1);
        if (out_triangle)
            out_triangle[count] = t;
        if (out_bary)
            for (int c = 0; c < 3; c++)
                out_bary[count * 3 + (size_t)c] = 1.0f / 3.0f;
        if (out_texel)
            out_texel[count] = (uint32_t)((size_t)j * width + (size_t)i);
        count++;
    }
    if (out_group_texels)
        memcpy(out_group_texels, texels, (size_t)group_count * sizeof *texels);
    free(texels);
    free(best);
    free(best_area);
    *out_count = count;
    return PVACC_OK;
}

pvacc_status pvacc_texels_dilate(uint32_t width, uint32_t height, uint32_t channels,
                                 float *pixels, uint8_t *mask, uint32_t margin)
{
    if (!size_ok(width, height) || channels == 0 || channels > 64 || !pixels || !mask)
        return PVACC_ERROR_INVALID_ARGUMENT;
    size_t n = (size_t)width * height;
    for (size_t k = 0; k < n; k++)
        mask[k] = mask[k] ? 1 : 0;
    double sum[64];
    for (uint32_t pass = 0; pass < margin; pass++) {
        size_t filled = 0;
        for (uint32_t j = 0; j < height; j++) {
            for (uint32_t i = 0; i < width; i++) {
                size_t idx = (size_t)j * width + i;
                if (mask[idx])
                    continue;
                unsigned count = 0;
                for (uint32_t c = 0; c < channels; c++)
                    sum[c] = 0.0;
                for (int dj = -1; dj <= 1; dj++) {
                    long jj = (long)j + dj;
                    if (jj < 0 || jj >= (long)height)
                        continue;
                    for (int di = -1; di <= 1; di++) {
                        long ii = (long)i + di;
                        if ((di == 0 && dj == 0) || ii < 0 || ii >= (long)width)
                            continue;
                        size_t nidx = (size_t)jj * width + (size_t)ii;
                        if (mask[nidx] != 1) /* 2 = filled in this pass: not a source yet */
                            continue;
                        count++;
                        for (uint32_t c = 0; c < channels; c++)
                            sum[c] += pixels[nidx * channels + c];
                    }
                }
                if (count == 0)
                    continue;
                for (uint32_t c = 0; c < channels; c++)
                    pixels[idx * channels + c] = (float)(sum[c] / count);
                mask[idx] = 2;
                filled++;
            }
        }
        for (size_t k = 0; k < n; k++)
            if (mask[k] == 2)
                mask[k] = 1;
        if (filled == 0)
            break;
    }
    return PVACC_OK;
}
