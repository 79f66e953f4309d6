/* fragments.c - texel footprints: every texel square of the image clipped to
 * every UV triangle it overlaps (pvacc_texels.h).
 *
 * Texel space: x = u * width, y = v * height, texel (i, j) is the unit square
 * [i, i+1] x [j, j+1].  A triangle is clipped to each row slab it crosses and
 * each row piece to each column slab (Sutherland-Hodgman against axis lines,
 * intersections put exactly on the line), so the fragments of a triangle tile
 * it with no gap and no overlap whatever the grid: one owner for every point
 * of the surface. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "pvacc_texels.h"

#define MAX_POLY 12 /* a triangle clipped by 4 lines has at most 7 vertices */

typedef struct poly {
    int n;
    double x[MAX_POLY], y[MAX_POLY];
} poly;

struct pvacc_texel_fragments {
    uint64_t count, vertex_count, capacity, vertex_capacity;
    uint32_t *texel, *triangle;
    double *area_fraction, *area; /* area: in texel units (texel = 1) */
    uint64_t *first_vertex;       /* count + 1 */
    double *xy;                   /* 2 per vertex, texel space */
    double *bary;                 /* 3 per vertex */
    pvacc_texel_fragments_info info;
};

/* Keeps the part of p with sign * (coordinate axis - value) >= 0. */
static void clip_axis(const poly *p, int axis, double value, double sign, poly *out)
{
    out->n = 0;
    for (int k = 0; k < p->n; ++k) {
        int l = (k + 1) % p->n;
        double ck = axis ? p->y[k] : p->x[k], cl = axis ? p->y[l] : p->x[l];
        double dk = sign * (ck - value), dl = sign * (cl - value);
        if (dk >= 0) {
            out->x[out->n] = p->x[k], out->y[out->n] = p->y[k], out->n++;
        }
        if ((dk > 0 && dl < 0) || (dk < 0 && dl > 0)) {
            double t = dk / (dk - dl);
            if (axis) {
                out->x[out->n] = p->x[k] + t * (p->x[l] - p->x[k]);
                out->y[out->n] = value;
            } else {
                out->x[out->n] = value;
                out->y[out->n] = p->y[k] + t * (p->y[l] - p->y[k]);
            }
            out->n++;
        }
    }
}

/* Keeps the part of p left of (or on) the directed line a->b. */
static void clip_line(const poly *p, double ax, double ay, double bx, double by, poly *out)
{
    out->n = 0;
    for (int k = 0; k < p->n; ++k) {
        int l = (k + 1) % p->n;
        double dk = (bx - ax) * (p->y[k] - ay) - (by - ay) * (p->x[k] - ax);
        double dl = (bx - ax) * (p->y[l] - ay) - (by - ay) * (p->x[l] - ax);
        if (dk >= 0) {
            out->x[out->n] = p->x[k], out->y[out->n] = p->y[k], out->n++;
        }
        if ((dk > 0 && dl < 0) || (dk < 0 && dl > 0)) {
            double t = dk / (dk - dl);
            out->x[out->n] = p->x[k] + t * (p->x[l] - p->x[k]);
            out->y[out->n] = p->y[k] + t * (p->y[l] - p->y[k]);
            out->n++;
        }
    }
}

/* Signed, counter-clockwise positive; relative to vertex 0, so the rounding
 * scales with the polygon, not with its distance from texel (0, 0). */
static double poly_area(const poly *p)
{
    double s = 0;
    for (int k = 1; k + 1 < p->n; ++k) {
        double ax = p->x[k] - p->x[0], ay = p->y[k] - p->y[0];
        double bx = p->x[k + 1] - p->x[0], by = p->y[k + 1] - p->y[0];
        s += ax * by - ay * bx;
    }
    return 0.5 * s;
}

static int grow(pvacc_texel_fragments *f, int vertices)
{
    if (f->count + 1 >= f->capacity) {
        uint64_t c = f->capacity ? 2 * f->capacity : 1024;
        uint32_t *texel = realloc(f->texel, c * sizeof *texel);
        if (texel) f->texel = texel;
        uint32_t *triangle = realloc(f->triangle, c * sizeof *triangle);
        if (triangle) f->triangle = triangle;
        double *fraction = realloc(f->area_fraction, c * sizeof *fraction);
        if (fraction) f->area_fraction = fraction;
        double *area = realloc(f->area, c * sizeof *area);
        if (area) f->area = area;
        uint64_t *first = realloc(f->first_vertex, (c + 1) * sizeof *first);
        if (first) f->first_vertex = first;
        if (!texel || !triangle || !fraction || !area || !first) return 0;
        f->capacity = c;
    }
    if (f->vertex_count + (uint64_t)vertices > f->vertex_capacity) {
        uint64_t c = f->vertex_capacity ? 2 * f->vertex_capacity : 4096;
        while (c < f->vertex_count + (uint64_t)vertices) c *= 2;
        double *xy = realloc(f->xy, c * 2 * sizeof *xy);
        if (xy) f->xy = xy;
        double *bary = realloc(f->bary, c * 3 * sizeof *bary);
        if (bary) f->bary = bary;
        if (!xy || !bary) return 0;
        f->vertex_capacity = c;
    }
    return 1;
}

static int add_fragment(pvacc_texel_fragments *f, const poly *p, uint32_t texel, uint32_t triangle, double area,
                        double fraction, const double v[3][2], double signed_area2)
{
    if (!grow(f, p->n)) return 0;
    uint64_t k = f->count++;
    f->texel[k] = texel;
    f->triangle[k] = triangle;
    f->area[k] = area;
    f->area_fraction[k] = fraction;
    f->first_vertex[k] = f->vertex_count;
    for (int m = 0; m < p->n; ++m) {
        uint64_t q = f->vertex_count++;
        double qx = p->x[m] - v[0][0], qy = p->y[m] - v[0][1];
        double e1x = v[1][0] - v[0][0], e1y = v[1][1] - v[0][1];
        double e2x = v[2][0] - v[0][0], e2y = v[2][1] - v[0][1];
        double b1 = (qx * e2y - qy * e2x) / signed_area2;
        double b2 = (e1x * qy - e1y * qx) / signed_area2;
        f->xy[2 * q] = p->x[m], f->xy[2 * q + 1] = p->y[m];
        f->bary[3 * q] = 1 - b1 - b2, f->bary[3 * q + 1] = b1, f->bary[3 * q + 2] = b2;
    }
    f->first_vertex[f->count] = f->vertex_count;
    return 1;
}

static void fragment_poly(const pvacc_texel_fragments *f, uint64_t k, poly *p)
{
    uint64_t a = f->first_vertex[k], b = f->first_vertex[k + 1];
    p->n = (int)(b - a);
    for (int m = 0; m < p->n; ++m) p->x[m] = f->xy[2 * (a + m)], p->y[m] = f->xy[2 * (a + m) + 1];
}

/* Area of the intersection of two convex counter-clockwise polygons. */
static double intersection_area(const poly *a, const poly *b)
{
    poly cur = *a, next;
    for (int k = 0; k < b->n && cur.n >= 3; ++k) {
        int l = (k + 1) % b->n;
        clip_line(&cur, b->x[k], b->y[k], b->x[l], b->y[l], &next);
        cur = next;
    }
    return cur.n >= 3 ? fabs(poly_area(&cur)) : 0.0;
}

typedef struct order_key {
    uint32_t texel;
    double xmin;
    uint64_t fragment;
} order_key;

static int by_texel_then_x(const void *pa, const void *pb)
{
    const order_key *a = pa, *b = pb;
    if (a->texel != b->texel) return a->texel < b->texel ? -1 : 1;
    if (a->xmin != b->xmin) return a->xmin < b->xmin ? -1 : 1;
    return (a->fragment > b->fragment) - (a->fragment < b->fragment);
}

/* Overlapping UVs: two triangles whose fragments in one texel intersect with
 * positive area (a shared edge intersects with zero area).  A sweep over x
 * inside each texel keeps this near-linear for many tiny triangles. */
static int find_overlaps(pvacc_texel_fragments *f)
{
    pvacc_texel_overlap *o = &f->info.overlap;
    memset(o, 0, sizeof *o);
    if (f->count < 2) return 1;
    order_key *keys = malloc(f->count * sizeof *keys);
    double *xmax = malloc(f->count * sizeof *xmax), *ymin = malloc(f->count * sizeof *ymin),
           *ymax = malloc(f->count * sizeof *ymax);
    if (!keys || !xmax || !ymin || !ymax) {
        free(keys), free(xmax), free(ymin), free(ymax);
        return 0;
    }
    for (uint64_t k = 0; k < f->count; ++k) {
        double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
        for (uint64_t m = f->first_vertex[k]; m < f->first_vertex[k + 1]; ++m) {
            x0 = fmin(x0, f->xy[2 * m]), x1 = fmax(x1, f->xy[2 * m]);
            y0 = fmin(y0, f->xy[2 * m + 1]), y1 = fmax(y1, f->xy[2 * m + 1]);
        }
        keys[k] = (order_key){f->texel[k], x0, k};
        xmax[k] = x1, ymin[k] = y0, ymax[k] = y1;
    }
    qsort(keys, f->count, sizeof *keys, by_texel_then_x);
    uint64_t start = 0;
    uint32_t last_counted = UINT32_MAX;
    for (uint64_t k = 0; k < f->count; ++k) {
        if (k > 0 && keys[k].texel != keys[k - 1].texel) start = k;
        uint64_t fa = keys[k].fragment;
        for (uint64_t m = start; m < k; ++m) {
            uint64_t fb = keys[m].fragment;
            if (xmax[fb] <= keys[k].xmin || ymax[fb] <= ymin[fa] || ymax[fa] <= ymin[fb]) continue;
            if (f->triangle[fa] == f->triangle[fb]) continue;
            poly pa, pb;
            fragment_poly(f, fa, &pa);
            fragment_poly(f, fb, &pb);
            double common = intersection_area(&pa, &pb);
            if (!(common > 1e-6 * fmin(f->area[fa], f->area[fb]) && common > 1e-12)) continue;
            if (keys[k].texel != last_counted) {
                if (o->texels == 0) {
                    uint32_t ta = f->triangle[fa], tb = f->triangle[fb];
                    o->first_triangle = ta < tb ? ta : tb;
                    o->second_triangle = ta < tb ? tb : ta;
                }
                o->texels++;
                last_counted = keys[k].texel;
            }
            break;
        }
    }
    free(keys), free(xmax), free(ymin), free(ymax);
    return 1;
}

/* floor(x) clamped to [low, high]: UVs far outside the image (1e37) must not
 * overflow the index */
static long texel_index(double x, long low, long high)
{
    double f = floor(x);
    return f < (double)low ? low : f > (double)high ? high : (long)f;
}

pvacc_status pvacc_texels_fragments_create(uint32_t width, uint32_t height, const float *uvs,
                                           uint32_t triangle_count, pvacc_texel_fragments **out)
{
    if (!out) return PVACC_ERROR_INVALID_ARGUMENT;
    *out = NULL;
    if (width == 0 || height == 0 || width > PVACC_TEXELS_MAX_SIDE || height > PVACC_TEXELS_MAX_SIDE ||
        (!uvs && triangle_count > 0) || triangle_count > (uint32_t)INT32_MAX)
        return PVACC_ERROR_INVALID_ARGUMENT;
    for (uint64_t k = 0; k < (uint64_t)triangle_count * 6; k++)
        if (!isfinite(uvs[k])) return PVACC_ERROR_INVALID_ARGUMENT;
    pvacc_texel_fragments *f = calloc(1, sizeof *f);
    if (!f) return PVACC_ERROR_OUT_OF_MEMORY;
    f->first_vertex = malloc(sizeof *f->first_vertex);
    if (!f->first_vertex) {
        free(f);
        return PVACC_ERROR_OUT_OF_MEMORY;
    }
    f->first_vertex[0] = 0;
    for (uint32_t t = 0; t < triangle_count; ++t) {
        const float *uv = uvs + (size_t)t * 6;
        double v[3][2];
        for (int c = 0; c < 3; ++c) v[c][0] = (double)uv[2 * c] * width, v[c][1] = (double)uv[2 * c + 1] * height;
        double area2 = (v[1][0] - v[0][0]) * (v[2][1] - v[0][1]) - (v[1][1] - v[0][1]) * (v[2][0] - v[0][0]);
        if (area2 == 0.0) continue; /* no UV area: covers nothing (its face's other triangles may) */
        double tri_area = 0.5 * fabs(area2);
        /* fragments below this are rounding slivers of an edge on a texel line */
        double drop = 1e-12 * fmin(tri_area, 1.0);
        poly tri;
        tri.n = 3;
        for (int c = 0; c < 3; ++c) { /* counter-clockwise */
            int src = area2 > 0 ? c : (3 - c) % 3;
            tri.x[c] = v[src][0], tri.y[c] = v[src][1];
        }
        double ymin = fmin(v[0][1], fmin(v[1][1], v[2][1])), ymax = fmax(v[0][1], fmax(v[1][1], v[2][1]));
        double xmin = fmin(v[0][0], fmin(v[1][0], v[2][0])), xmax = fmax(v[0][0], fmax(v[1][0], v[2][0]));
        double covered = 0;
        long j0 = texel_index(ymin, 0, height), j1 = texel_index(ymax, -1, (long)height - 1);
        long i0 = texel_index(xmin, 0, width), i1 = texel_index(xmax, -1, (long)width - 1);
        for (long j = j0; j <= j1; ++j) {
            poly a, row;
            clip_axis(&tri, 1, (double)j, 1.0, &a);
            clip_axis(&a, 1, (double)(j + 1), -1.0, &row);
            if (row.n < 3) continue;
            double rx0 = INFINITY, rx1 = -INFINITY;
            for (int m = 0; m < row.n; ++m) rx0 = fmin(rx0, row.x[m]), rx1 = fmax(rx1, row.x[m]);
            long c0 = texel_index(rx0, i0, i1 + 1), c1 = texel_index(rx1, i0 - 1, i1);
            for (long i = c0; i <= c1; ++i) {
                poly b, piece;
                clip_axis(&row, 0, (double)i, 1.0, &b);
                clip_axis(&b, 0, (double)(i + 1), -1.0, &piece);
                if (piece.n < 3) continue;
                double area = poly_area(&piece);
                if (!(area > drop)) continue;
                covered += area;
                if (!add_fragment(f, &piece, (uint32_t)((size_t)j * width + (size_t)i), t, area, area / tri_area, v,
                                  area2)) {
                    pvacc_texels_fragments_destroy(f);
                    return PVACC_ERROR_OUT_OF_MEMORY;
                }
            }
        }
        double outside = 1 - covered / tri_area;
        if (outside > f->info.outside_fraction_max) {
            f->info.outside_fraction_max = outside;
            f->info.outside_triangle = t;
        }
    }
    if (!find_overlaps(f)) {
        pvacc_texels_fragments_destroy(f);
        return PVACC_ERROR_OUT_OF_MEMORY;
    }
    f->info.fragment_count = f->count;
    f->info.vertex_count = f->vertex_count;
    *out = f;
    return PVACC_OK;
}

void pvacc_texels_fragments_destroy(pvacc_texel_fragments *f)
{
    if (!f) return;
    free(f->texel), free(f->triangle), free(f->area_fraction), free(f->area), free(f->first_vertex);
    free(f->xy), free(f->bary);
    free(f);
}

pvacc_status pvacc_texels_fragments_get_info(const pvacc_texel_fragments *f, pvacc_texel_fragments_info *out)
{
    if (!f || !out) return PVACC_ERROR_INVALID_ARGUMENT;
    *out = f->info;
    return PVACC_OK;
}

pvacc_status pvacc_texels_fragments_get(const pvacc_texel_fragments *f, uint32_t *out_texel,
                                        uint32_t *out_triangle, double *out_area_fraction,
                                        uint64_t *out_first_vertex, double *out_bary)
{
    if (!f) return PVACC_ERROR_INVALID_ARGUMENT;
    uint64_t n = f->count, v = f->vertex_count;
    if (out_texel && n) memcpy(out_texel, f->texel, n * sizeof *out_texel);
    if (out_triangle && n) memcpy(out_triangle, f->triangle, n * sizeof *out_triangle);
    if (out_area_fraction && n) memcpy(out_area_fraction, f->area_fraction, n * sizeof *out_area_fraction);
    if (out_first_vertex) memcpy(out_first_vertex, f->first_vertex, (n + 1) * sizeof *out_first_vertex);
    if (out_bary && v) memcpy(out_bary, f->bary, v * 3 * sizeof *out_bary);
    return PVACC_OK;
}
