/* occluder_bounds.c - clusters of triangles in boxes, a tree over them, and
 * the cells of a point's hemisphere that those boxes can reach.
 *
 * Everything here is conservative: a cell is left open only if no ray of it
 * can hit a triangle, so an open cell's light is known exactly.  The boxes
 * are padded for the rounding between these bounds and what Embree traces. */
#include "occluder_bounds.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Triangles per cluster: small enough that a cluster next to a point (a wall
 * under the eaves) bounds little more than itself. */
#define LEAF_TRIANGLES 16
/* A subtree seen under a cone narrower than this is marked as one cone. */
#define GROUP_SIN 0.2
/* A cluster seen under a wider cone is marked triangle by triangle. */
#define NEAR_ALPHA (20 * M_PI / 180)
/* Float directions and origins: a margin on every cone (radians). */
#define DIRECTION_MARGIN 1e-6

typedef struct leaf {
    uint32_t placement; /* whose transform places the triangles */
    uint32_t first, count; /* the cluster: order[first .. first + count) of the placement's mesh */
    double pad;         /* the traced triangles lie within pad of these (float rounding) */
} leaf;

typedef struct node {
    double lo[3], hi[3];
    uint32_t child[2]; /* internal: the two children; a leaf: child[0] is its cluster, child[1] UINT32_MAX */
} node;

typedef struct placed_mesh {
    pv_bounds_mesh mesh;
    uint32_t *order;          /* the mesh's triangles, cluster by cluster */
    int8_t *partner;          /* per place in order: how far on in its cluster the triangle that makes a planar
                                 convex quad with it lies (sharing an edge's two vertices), or 0 */
    uint8_t (*folds)[3];      /* per place in order: how far on in its cluster each later triangle lies that
                                 shares one of its edges' two end points (by position: a wall's corner), other
                                 than its partner, or 0 */
    uint32_t *cluster_first;  /* cluster_count + 1 */
    uint32_t cluster_count;
} placed_mesh;

struct pv_occluder_bounds {
    placed_mesh *meshes;
    uint32_t mesh_count;
    double (*transforms)[12]; /* per placement, translation relative to the scene centre */
    uint32_t *placement_mesh;
    uint32_t placement_count;
    leaf *leaves;
    uint32_t leaf_count;
    node *nodes;
    uint32_t node_count;
};

static double dot(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

static double norm(const double a[3]) { return sqrt(dot(a, a)); }

static void vertex(const pv_bounds_mesh *m, uint32_t triangle, int k, double out[3])
{
    const float *p = m->vertices + 3 * (size_t)m->triangles[3 * (size_t)triangle + k];
    out[0] = p[0], out[1] = p[1], out[2] = p[2];
}

static void place(const double m[12], const double p[3], double out[3])
{
    for (int r = 0; r < 3; ++r) out[r] = m[4 * r] * p[0] + m[4 * r + 1] * p[1] + m[4 * r + 2] * p[2] + m[4 * r + 3];
}

/* ---- clusters of one mesh, in object space ---- */

/* Orders tris[lo, hi) so that the element at mid is where it would be if
 * sorted by centroid coordinate axis (Hoare's selection). */
static void select_by(uint32_t *tris, uint32_t lo, uint32_t hi, uint32_t mid, const double *centroids, int axis)
{
    while (hi - lo > 1) {
        double pivot = centroids[3 * (size_t)tris[lo + (hi - lo) / 2] + axis];
        uint32_t i = lo, j = hi - 1;
        while (i <= j) {
            while (centroids[3 * (size_t)tris[i] + axis] < pivot) i++;
            while (centroids[3 * (size_t)tris[j] + axis] > pivot) j--;
            if (i <= j) {
                uint32_t s = tris[i];
                tris[i] = tris[j], tris[j] = s;
                i++;
                if (j == 0) break;
                j--;
            }
        }
        if (mid <= j) hi = j + 1;
        else if (mid >= i) lo = i;
        else return;
    }
}

static int split_clusters(uint32_t *tris, uint32_t lo, uint32_t hi, const double *centroids, placed_mesh *out,
                          uint32_t *capacity)
{
    if (hi - lo <= LEAF_TRIANGLES) {
        if (out->cluster_count + 1 >= *capacity) {
            uint32_t grown = *capacity ? 2 * *capacity : 64;
            uint32_t *first = realloc(out->cluster_first, grown * sizeof *first);
            if (!first) return 0;
            out->cluster_first = first, *capacity = grown;
        }
        out->cluster_first[out->cluster_count++] = lo;
        out->cluster_first[out->cluster_count] = hi;
        return 1;
    }
    double bl[3] = {INFINITY, INFINITY, INFINITY}, bh[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (uint32_t i = lo; i < hi; ++i)
        for (int k = 0; k < 3; ++k) {
            double x = centroids[3 * (size_t)tris[i] + k];
            bl[k] = fmin(bl[k], x), bh[k] = fmax(bh[k], x);
        }
    int axis = 0;
    for (int k = 1; k < 3; ++k)
        if (bh[k] - bl[k] > bh[axis] - bl[axis]) axis = k;
    uint32_t mid = lo + (hi - lo) / 2;
    select_by(tris, lo, hi, mid, centroids, axis);
    return split_clusters(tris, lo, mid, centroids, out, capacity) &&
           split_clusters(tris, mid, hi, centroids, out, capacity);
}

static void cross(const double a[3], const double b[3], double out[3])
{
    out[0] = a[1] * b[2] - a[2] * b[1], out[1] = a[2] * b[0] - a[0] * b[2], out[2] = a[0] * b[1] - a[1] * b[0];
}

/* Whether triangles a and b (vertex indices) share an edge: two of a's
 * corners are b's, and each keeps a corner of its own, its index in
 * *lone_a, *lone_b.  (A triangle with a repeated index can share two
 * indices yet have no corner of its own: no edge.) */
static int lone_corners(const uint32_t a[3], const uint32_t b[3], int *lone_a, int *lone_b)
{
    int shared = 0;
    *lone_a = *lone_b = -1;
    for (int i = 0; i < 3; ++i) {
        const int in_b = a[i] == b[0] || a[i] == b[1] || a[i] == b[2];
        shared += in_b;
        if (!in_b) *lone_a = i;
        if (b[i] != a[0] && b[i] != a[1] && b[i] != a[2]) *lone_b = i;
    }
    return shared == 2 && *lone_a >= 0 && *lone_b >= 0;
}

/* Whether triangles p and q of a mesh share an edge (two vertex indices) and
 * make a planar convex quad: the fourth corner within 1e-7 of the quad's
 * size of the first triangle's plane, and the diagonal between the two lone
 * corners crossing the shared edge strictly inside both. */
static int makes_quad(const pv_bounds_mesh *m, uint32_t p, uint32_t q)
{
    int lone_a, lone_b;
    if (!lone_corners(m->triangles + 3 * (size_t)p, m->triangles + 3 * (size_t)q, &lone_a, &lone_b)) return 0;
    double x[3], e0[3], e1[3], y[3];
    vertex(m, p, lone_a, x);
    vertex(m, p, (lone_a + 1) % 3, e0);
    vertex(m, p, (lone_a + 2) % 3, e1);
    vertex(m, q, lone_b, y);
    double to0[3], to1[3], diagonal[3], edge[3], from_x[3], from_y[3], normal[3], c[4][3];
    for (int k = 0; k < 3; ++k) {
        to0[k] = e0[k] - x[k], to1[k] = e1[k] - x[k], diagonal[k] = y[k] - x[k];
        edge[k] = e1[k] - e0[k], from_x[k] = x[k] - e0[k], from_y[k] = y[k] - e0[k];
    }
    cross(to0, to1, normal);
    const double area2 = norm(normal), size = fmax(fmax(norm(to0), norm(to1)), norm(diagonal));
    if (!(area2 > 0) || !(fabs(dot(normal, diagonal)) / area2 <= 1e-7 * size)) return 0;
    cross(diagonal, to0, c[0]), cross(diagonal, to1, c[1]); /* the edge's ends on either side of the diagonal */
    cross(edge, from_x, c[2]), cross(edge, from_y, c[3]);   /* the lone corners on either side of the edge */
    return dot(c[0], normal) * dot(c[1], normal) < 0 && dot(c[2], normal) * dot(c[3], normal) < 0;
}

/* Pairs the triangles of one cluster, order[first, end), into quads (partner). */
static void pair_quads(placed_mesh *out, uint32_t first, uint32_t end)
{
    unsigned char paired[LEAF_TRIANGLES] = {0};
    if (end - first > LEAF_TRIANGLES) return;
    for (uint32_t i = first; i < end; ++i) {
        if (paired[i - first]) continue;
        for (uint32_t j = i + 1; j < end; ++j)
            if (!paired[j - first] && makes_quad(&out->mesh, out->order[i], out->order[j])) {
                out->partner[i] = (int8_t)(j - i);
                paired[i - first] = paired[j - first] = 1;
                break;
            }
    }
}

/* Whether triangles p and q of a mesh share exactly one edge by the
 * positions of its two ends (in either direction), each keeping a corner of
 * its own elsewhere: if so, which of their edges it is (edge k runs from
 * corner k to corner k + 1). */
static int shared_edge(const pv_bounds_mesh *m, uint32_t p, uint32_t q, int *kp, int *kq)
{
    const float *a[3], *b[3];
    for (int k = 0; k < 3; ++k) {
        a[k] = m->vertices + 3 * (size_t)m->triangles[3 * (size_t)p + k];
        b[k] = m->vertices + 3 * (size_t)m->triangles[3 * (size_t)q + k];
    }
    int found = 0;
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
            const float *a0 = a[i], *a1 = a[(i + 1) % 3], *b0 = b[j], *b1 = b[(j + 1) % 3];
            const int same = !memcmp(a0, b0, 3 * sizeof(float)) && !memcmp(a1, b1, 3 * sizeof(float));
            const int swapped = !memcmp(a0, b1, 3 * sizeof(float)) && !memcmp(a1, b0, 3 * sizeof(float));
            if (same || swapped) found++, *kp = i, *kq = j;
        }
    return found == 1 && memcmp(a[(*kp + 2) % 3], b[(*kq + 2) % 3], 3 * sizeof(float)) != 0;
}

/* Finds the folds of one cluster, order[first, end): its pairs of
 * triangles that share an edge's end points but are not a quad (at most
 * three per triangle, one per edge). */
static void pair_folds(placed_mesh *out, uint32_t first, uint32_t end)
{
    if (end - first > LEAF_TRIANGLES) return;
    for (uint32_t i = first; i < end; ++i) {
        int slot = 0;
        for (uint32_t j = i + 1; j < end && slot < 3; ++j) {
            int ki, kj;
            if (out->partner[i] == (int8_t)(j - i)) continue; /* a quad: proven as one */
            if (shared_edge(&out->mesh, out->order[i], out->order[j], &ki, &kj))
                out->folds[i][slot++] = (uint8_t)(j - i);
        }
    }
}

/* Median splits of the triangles' centroids down to clusters of a few. */
static int cluster_mesh(placed_mesh *out)
{
    const pv_bounds_mesh *m = &out->mesh;
    if (!m->triangle_count) return 1;
    out->order = malloc(sizeof *out->order * m->triangle_count);
    double *centroids = malloc(sizeof *centroids * 3 * (size_t)m->triangle_count);
    int ok = out->order && centroids;
    if (ok) {
        for (uint32_t i = 0; i < m->triangle_count; ++i) {
            out->order[i] = i;
            for (int k = 0; k < 3; ++k) centroids[3 * (size_t)i + k] = 0;
            for (int v = 0; v < 3; ++v) {
                double p[3];
                vertex(m, i, v, p);
                for (int k = 0; k < 3; ++k) centroids[3 * (size_t)i + k] += p[k] / 3;
            }
        }
        uint32_t capacity = 0;
        ok = split_clusters(out->order, 0, m->triangle_count, centroids, out, &capacity);
    }
    free(centroids);
    if (ok) {
        out->partner = calloc(m->triangle_count, 1);
        out->folds = calloc(m->triangle_count, sizeof *out->folds);
        ok = out->partner && out->folds;
        for (uint32_t c = 0; ok && c < out->cluster_count; ++c) {
            pair_quads(out, out->cluster_first[c], out->cluster_first[c + 1]);
            pair_folds(out, out->cluster_first[c], out->cluster_first[c + 1]);
        }
    }
    return ok;
}

/* ---- the tree over all placed clusters ---- */

/* The placed vertex k of triangle `triangle` of a leaf, relative to the scene centre. */
static void leaf_vertex(const pv_occluder_bounds *b, const leaf *f, uint32_t i, int k, double out[3])
{
    const placed_mesh *pm = &b->meshes[b->placement_mesh[f->placement]];
    double p[3];
    vertex(&pm->mesh, pm->order[f->first + i], k, p);
    place(b->transforms[f->placement], p, out);
}

static void leaf_bounds(const pv_occluder_bounds *b, const leaf *f, double lo[3], double hi[3])
{
    for (int k = 0; k < 3; ++k) lo[k] = INFINITY, hi[k] = -INFINITY;
    for (uint32_t i = 0; i < f->count; ++i)
        for (int v = 0; v < 3; ++v) {
            double p[3];
            leaf_vertex(b, f, i, v, p);
            for (int k = 0; k < 3; ++k) lo[k] = fmin(lo[k], p[k] - f->pad), hi[k] = fmax(hi[k], p[k] + f->pad);
        }
}

typedef struct build_item {
    uint32_t leaf;
    double centre[3];
} build_item;

/* Hoare's selection on the items' centres along axis (as select_by). */
static void select_items(build_item *items, uint32_t lo, uint32_t hi, uint32_t mid, int axis)
{
    while (hi - lo > 1) {
        double pivot = items[lo + (hi - lo) / 2].centre[axis];
        uint32_t i = lo, j = hi - 1;
        while (i <= j) {
            while (items[i].centre[axis] < pivot) i++;
            while (items[j].centre[axis] > pivot) j--;
            if (i <= j) {
                build_item s = items[i];
                items[i] = items[j], items[j] = s;
                i++;
                if (j == 0) break;
                j--;
            }
        }
        if (mid <= j) hi = j + 1;
        else if (mid >= i) lo = i;
        else return;
    }
}

/* Median split along the longest axis of the centres; returns the node.
 * bounds->nodes holds the leaves' boxes in lo/hi of a scratch copy. */
static uint32_t build_tree(pv_occluder_bounds *bounds, const node *boxes, build_item *items, uint32_t count)
{
    uint32_t index = bounds->node_count++;
    node *nd = &bounds->nodes[index];
    double cl[3] = {INFINITY, INFINITY, INFINITY}, ch[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (int k = 0; k < 3; ++k) nd->lo[k] = INFINITY, nd->hi[k] = -INFINITY;
    for (uint32_t i = 0; i < count; ++i) {
        const node *box = &boxes[items[i].leaf];
        for (int k = 0; k < 3; ++k) {
            nd->lo[k] = fmin(nd->lo[k], box->lo[k]), nd->hi[k] = fmax(nd->hi[k], box->hi[k]);
            cl[k] = fmin(cl[k], items[i].centre[k]), ch[k] = fmax(ch[k], items[i].centre[k]);
        }
    }
    if (count == 1) {
        nd->child[0] = items[0].leaf, nd->child[1] = UINT32_MAX;
        return index;
    }
    int axis = 0;
    for (int k = 1; k < 3; ++k)
        if (ch[k] - cl[k] > ch[axis] - cl[axis]) axis = k;
    uint32_t half = count / 2;
    select_items(items, 0, count, half, axis);
    uint32_t left = build_tree(bounds, boxes, items, half);
    uint32_t right = build_tree(bounds, boxes, items + half, count - half);
    bounds->nodes[index].child[0] = left, bounds->nodes[index].child[1] = right; /* preallocated: nd did not move */
    return index;
}

void pv_occluder_bounds_destroy(pv_occluder_bounds *bounds)
{
    if (!bounds) return;
    for (uint32_t i = 0; bounds->meshes && i < bounds->mesh_count; ++i) {
        free(bounds->meshes[i].order);
        free(bounds->meshes[i].partner);
        free(bounds->meshes[i].folds);
        free(bounds->meshes[i].cluster_first);
    }
    free(bounds->meshes);
    free(bounds->transforms);
    free(bounds->placement_mesh);
    free(bounds->leaves);
    free(bounds->nodes);
    free(bounds);
}

pv_occluder_bounds *pv_occluder_bounds_build(const pv_bounds_mesh *meshes, const pv_bounds_placement *placements,
                                             uint32_t placement_count, const double center[3])
{
    pv_occluder_bounds *bounds = calloc(1, sizeof *bounds);
    if (!bounds) return NULL;
    uint32_t mesh_count = 0;
    for (uint32_t i = 0; i < placement_count; ++i)
        if (placements[i].mesh + 1 > mesh_count) mesh_count = placements[i].mesh + 1;
    bounds->mesh_count = mesh_count;
    bounds->meshes = calloc(mesh_count ? mesh_count : 1, sizeof *bounds->meshes);
    bounds->transforms = malloc(sizeof *bounds->transforms * (placement_count ? placement_count : 1));
    bounds->placement_mesh = malloc(sizeof *bounds->placement_mesh * (placement_count ? placement_count : 1));
    bounds->placement_count = placement_count;
    char *done = calloc(mesh_count ? mesh_count : 1, 1);
    int ok = bounds->meshes && bounds->transforms && bounds->placement_mesh && done;
    uint64_t total = 0;
    for (uint32_t i = 0; ok && i < placement_count; ++i) {
        uint32_t m = placements[i].mesh;
        if (!done[m]) {
            bounds->meshes[m].mesh = meshes[m];
            ok = cluster_mesh(&bounds->meshes[m]);
            done[m] = 1;
        }
        total += bounds->meshes[m].cluster_count;
        bounds->placement_mesh[i] = m;
        memcpy(bounds->transforms[i], placements[i].transform, sizeof bounds->transforms[i]);
        for (int r = 0; r < 3; ++r) bounds->transforms[i][4 * r + 3] -= center[r];
    }
    free(done);
    if (ok && total >= UINT32_MAX / 2) ok = 0;
    node *boxes = NULL;
    build_item *items = NULL;
    if (ok && total) {
        bounds->leaves = malloc(sizeof *bounds->leaves * total);
        bounds->nodes = malloc(sizeof *bounds->nodes * (2 * total - 1));
        boxes = malloc(sizeof *boxes * total);
        items = malloc(sizeof *items * total);
        ok = bounds->leaves && bounds->nodes && boxes && items;
    }
    double *condition = ok ? malloc(sizeof *condition * (placement_count ? placement_count : 1)) : NULL;
    if (!condition) ok = 0;
    for (uint32_t i = 0; ok && i < placement_count; ++i) {
        /* ||M||_F ||M^-1||_F / 3: 1 for a rotation with uniform scale */
        const double *m = placements[i].transform;
        double cof[3][3], det = 0, f2 = 0, c2 = 0;
        for (int r = 0; r < 3; ++r) {
            const double *a = m + 4 * ((r + 1) % 3), *b = m + 4 * ((r + 2) % 3);
            cof[r][0] = a[1] * b[2] - a[2] * b[1], cof[r][1] = a[2] * b[0] - a[0] * b[2];
            cof[r][2] = a[0] * b[1] - a[1] * b[0];
            for (int k = 0; k < 3; ++k) f2 += m[4 * r + k] * m[4 * r + k], c2 += cof[r][k] * cof[r][k];
        }
        for (int k = 0; k < 3; ++k) det += m[k] * cof[0][k];
        double kappa = fabs(det) > 0 ? sqrt(f2) * sqrt(c2) / fabs(det) / 3 : INFINITY;
        condition[i] = isfinite(kappa) && kappa > 1 ? kappa : (isfinite(kappa) ? 1.0 : 1e30);
    }
    for (uint32_t i = 0; ok && i < placement_count; ++i) {
        const placed_mesh *pm = &bounds->meshes[placements[i].mesh];
        for (uint32_t c = 0; c < pm->cluster_count; ++c) {
            uint32_t index = bounds->leaf_count++;
            leaf *f = &bounds->leaves[index];
            f->placement = i;
            f->first = pm->cluster_first[c];
            f->count = pm->cluster_first[c + 1] - pm->cluster_first[c];
            f->pad = 0;
            leaf_bounds(bounds, f, boxes[index].lo, boxes[index].hi);
            double magnitude = 0;
            for (int k = 0; k < 3; ++k) magnitude = fmax(magnitude, fmax(fabs(boxes[index].lo[k]), fabs(boxes[index].hi[k])));
            /* Embree holds flattened vertices in float (half an ulp, 2^-24
             * of the coordinates, each) and intersects with a few ulps of
             * slack; an instance is traced through its float transform,
             * whose rounding grows with the transform's condition number.
             * 2^-21 (4 ulps) of the coordinates, times that number for an
             * instance, covers both, and stays below the clearance that ray
             * origins keep above their own face (16 ulps less rounding,
             * csrc/ray_origin.c): a PV face's own cluster, flattened or
             * instanced without shear, never counts as above it, and the two
             * give the same bounds. */
            f->pad = magnitude * 0x1p-21 * (placements[i].exact ? 1.0 : condition[i]);
            for (int k = 0; k < 3; ++k) {
                boxes[index].lo[k] -= f->pad, boxes[index].hi[k] += f->pad;
                items[index].centre[k] = 0.5 * (boxes[index].lo[k] + boxes[index].hi[k]);
            }
            items[index].leaf = index;
        }
    }
    if (ok && bounds->leaf_count) build_tree(bounds, boxes, items, bounds->leaf_count);
    free(condition);
    free(boxes);
    free(items);
    if (!ok) {
        pv_occluder_bounds_destroy(bounds);
        return NULL;
    }
    return bounds;
}

size_t pv_occluder_bounds_bytes(const pv_occluder_bounds *bounds)
{
    if (!bounds) return 0;
    size_t bytes = sizeof *bounds + sizeof(leaf) * (size_t)bounds->leaf_count +
                   sizeof(node) * (size_t)bounds->node_count +
                   (sizeof(double) * 12 + sizeof(uint32_t)) * (size_t)bounds->placement_count;
    for (uint32_t i = 0; i < bounds->mesh_count; ++i)
        bytes += sizeof(uint32_t) * ((size_t)bounds->meshes[i].mesh.triangle_count + bounds->meshes[i].cluster_count + 1);
    for (uint32_t i = 0; i < bounds->mesh_count; ++i) /* partners and folds */
        bytes += (1 + sizeof *bounds->meshes[i].folds) * (size_t)bounds->meshes[i].mesh.triangle_count;
    return bytes;
}

uint32_t pv_occluder_bounds_leaf_count(const pv_occluder_bounds *bounds) { return bounds ? bounds->leaf_count : 0; }

/* ---- the grid and the query ---- */

void pv_open_grid_init(pv_open_grid *grid)
{
    enum { R = PV_OPEN_RINGS, S = PV_OPEN_SECTORS };
    for (int i = 0; i <= R; ++i) grid->ring_theta[i] = asin(sqrt((double)i / R));
    grid->sector_tangent[0] = 0;
    for (int k = 1; k < S / 4; ++k) grid->sector_tangent[k] = tan(2 * M_PI * k / S);
    for (int j = 0; j < S; ++j) {
        grid->centre_cos[j] = cos(2 * M_PI * (j + 0.5) / S);
        grid->centre_sin[j] = sin(2 * M_PI * (j + 0.5) / S);
    }
    for (int k = 0; k < S / 2; ++k) {
        grid->step_cos[k] = cos(2 * M_PI * k / S);
        grid->step_sin[k] = sin(2 * M_PI * k / S);
    }
    double widest = 0;
    for (int i = 0; i < R; ++i) {
        double lo = grid->ring_theta[i], hi = grid->ring_theta[i + 1], mid = 0.5 * (lo + hi);
        /* from the centre: along the meridian at most half the ring's height,
         * then along the parallel at most sin(theta) times half a sector */
        grid->ring_radius[i] = 0.5 * (hi - lo) + sin(hi) * M_PI / S + 1e-9;
        grid->ring_cos[i] = cos(grid->ring_radius[i]);
        grid->ring_sin[i] = sin(grid->ring_radius[i]);
        grid->ring_mid_cos[i] = cos(mid), grid->ring_mid_sin[i] = sin(mid);
        widest = fmax(widest, grid->ring_radius[i]);
        for (int j = 0; j < S; ++j) {
            double phi = 2 * M_PI * (j + 0.5) / S;
            double *c = grid->centre[i * S + j];
            c[0] = sin(mid) * cos(phi), c[1] = sin(mid) * sin(phi), c[2] = cos(mid);
        }
    }
    grid->widest_cos2 = cos(2 * widest);
}

/* One half space of directions {d : w . d >= level} (w in the point's frame)
 * seen by a ring: the centre of sector j, at polar angle m and azimuth
 * phi_j, gives w . c = A + B cos(phi_j - psi), A = w_z cos m,
 * B = sin m |w_xy|, so the sectors in it form one run of azimuths around
 * psi.  Once per plane: the sectors on either side of psi (sector `last`
 * just before it, last + 1 just after), and the cos and sin of their
 * distances to psi; the k-th sector further on each side is then k sectors
 * further, cos(delta + k s) by the sum formula: a few multiplications per
 * ring instead of a dot product per cell. */
typedef struct ring_plane {
    double z, xy;       /* w_z, |w_xy| */
    int last;           /* the sector whose centre is the last at or before psi */
    double after[2];    /* cos, sin of the distance from psi to the next centre (sector last + 1) */
    double before[2];   /* the same back to the centre of sector last */
} ring_plane;

static ring_plane ring_plane_of(const pv_open_grid *grid, const double w[3])
{
    enum { S = PV_OPEN_SECTORS };
    ring_plane p = {w[2], sqrt(w[0] * w[0] + w[1] * w[1]), 0, {1, 0}, {1, 0}};
    if (!(p.xy > 0)) return p; /* every centre at the same w . c: the ring is all in or all out */
    const double cx = w[0] / p.xy, cy = w[1] / p.xy;
    /* the sector that holds psi, and the centre at or before psi: a rounding
     * may move it by one, the distances below stay exact and in order */
    const int j = pv_open_grid_sector(grid, cx, cy);
    const int past = cy * grid->centre_cos[j] - cx * grid->centre_sin[j] >= 0; /* sin(psi - centre j) */
    p.last = past ? j : (j + S - 1) % S;
    const int next = (p.last + 1) % S;
    p.after[0] = grid->centre_cos[next] * cx + grid->centre_sin[next] * cy;
    p.after[1] = grid->centre_sin[next] * cx - grid->centre_cos[next] * cy;
    p.before[0] = cx * grid->centre_cos[p.last] + cy * grid->centre_sin[p.last];
    p.before[1] = cy * grid->centre_cos[p.last] - cx * grid->centre_sin[p.last];
    return p;
}

/* acos within 7e-5 rad (Abramowitz and Stegun 4.4.45): only a guess. */
static double acos_guess(double x)
{
    const double a = fabs(x), r = sqrt(1 - a) * (1.5707288 + a * (-0.2121144 + a * (0.0742610 - 0.0187293 * a)));
    return x >= 0 ? r : M_PI - r;
}

/* How many sectors in a row, from the one at distance delta (cos, sin) on,
 * k sectors further each, have B cos(delta + k s) >= need: a prefix, as the
 * cosine falls over [0, pi] (at most half the ring).  The count is guessed
 * from half, about acos(need / B), and delta, less than a sector and so
 * within 2e-4 of its sine; then settled by the exact test of the sectors at
 * its end: the guess only saves steps. */
static int side_count(const pv_open_grid *grid, const double delta[2], double b, double need, double half)
{
    enum { H = PV_OPEN_SECTORS / 2 };
#define PV_IN(k) (b * (delta[0] * grid->step_cos[k] - delta[1] * grid->step_sin[k]) >= need)
    const double guess = (half - delta[1]) * (PV_OPEN_SECTORS / (2 * M_PI)) + 1; /* sectors within half */
    int n = guess < 0 ? 0 : guess > H ? H : (int)guess;
    while (n < H && PV_IN(n)) n++;
    while (n > 0 && !PV_IN(n - 1)) n--;
    return n;
#undef PV_IN
}

/* Far beyond the rounding of a dot product of unit vectors (1e-16) and far
 * below the margins the levels carry (DIRECTION_MARGIN, the ring radius'
 * 1e-9): a sector whose centre is this close to the level counts as in
 * (wide, closing cells) or out (narrow, proving cells blocked). */
#define LEVEL_SLACK 1e-12

/* The sectors of ring i whose centres satisfy w . c >= level, widened
 * (wide = 1: every such sector and perhaps a few within LEVEL_SLACK) or
 * narrowed (wide = 0: only such sectors). */
static uint64_t ring_sectors(const pv_open_grid *grid, int i, const ring_plane *p, double level, int wide)
{
    enum { S = PV_OPEN_SECTORS };
    const double a = p->z * grid->ring_mid_cos[i], bxy = grid->ring_mid_sin[i] * p->xy;
    level += wide ? -LEVEL_SLACK : LEVEL_SLACK;
    if (a - bxy >= level) return ~0ull; /* the whole ring */
    if (a + bxy < level) return 0;
    /* here bxy > LEVEL_SLACK / 2 > 0: the sectors with bxy cos(phi - psi) >= level - a */
    const double need = level - a, q = need / bxy, half = acos_guess(q < -1 ? -1 : q > 1 ? 1 : q);
    const int after = side_count(grid, p->after, bxy, need, half);
    const int before = side_count(grid, p->before, bxy, need, half);
    const int count = after + before;
    if (count >= S) return ~0ull;
    if (!count) return 0;
    const int first = (p->last - before + 1 + S) % S;
    uint64_t run = (1ull << count) - 1;
    return first ? (run << first) | (run >> (S - first)) : run;
}

void pv_open_grid_half_space(const pv_open_grid *grid, const double w[3], const double level[PV_OPEN_RINGS], int wide,
                             uint64_t out[PV_OPEN_RINGS])
{
    const ring_plane p = ring_plane_of(grid, w);
    for (int i = 0; i < PV_OPEN_RINGS; ++i) out[i] = ring_sectors(grid, i, &p, level[i], wide);
}

/* Closes every cell that meets the cone of half angle alpha around the unit
 * world direction axis. */
/* Optional: the cone's directions are also confined to a spherical triangle
 * (within delta of it): its three edge planes' unit inward normals, world
 * space; a cell is then closed only if it meets all three half spaces too. */
/* The most edges a spherical polygon has here. */
#define PV_POLYGON_EDGES 4
typedef struct pv_spherical_polygon {
    double edge[PV_POLYGON_EDGES][3];
    double delta;
    int edges; /* 3, or 4 for a quad (spherical_quad) or a fold (spherical_fold) */
} pv_spherical_polygon;

/* With a triangle and blocked not NULL, also marks in blocked the cells that
 * lie wholly inside the spherical triangle shrunk by delta: from any origin
 * within the spread of the point, every direction of such a cell meets the
 * triangle (the boundary of its spherical triangle moves by at most delta as
 * the origin moves, so it cannot cross a cell that far inside).
 * A cell meets the cone if its centre is within alpha + its ring's radius of
 * the axis, and an edge's half space if its centre is within the ring's
 * radius (and delta) of it; it is wholly inside an edge's half space if its
 * centre is that far inside. */
/* closing 0: only proves cells blocked, closing none but those (a quad's or
 * a fold's triangles have closed, each in its own cone, every cell they can
 * reach).  proved (if not NULL): set to whether any cell it can reach is
 * proven blocked, by it or before.  Returns the ring queries it made (its work, WORK_* below). */
static uint32_t mark_cone(const pv_open_grid *grid, const double axis[3], double alpha, const double t[3],
                          const double b[3], const double n[3], const pv_spherical_polygon *triangle,
                          uint64_t closed[PV_OPEN_RINGS], uint64_t blocked[PV_OPEN_RINGS], int closing, int *proved)
{
    enum { R = PV_OPEN_RINGS };
    uint32_t queries = 0;
    if (proved) *proved = 0;
    alpha += DIRECTION_MARGIN;
    const double a[3] = {dot(axis, t), dot(axis, b), dot(axis, n)};
    const ring_plane cone = ring_plane_of(grid, a);
    ring_plane edge[PV_POLYGON_EDGES];
    if (triangle)
        for (int k = 0; k < triangle->edges; ++k) {
            const double e[3] = {dot(triangle->edge[k], t), dot(triangle->edge[k], b), dot(triangle->edge[k], n)};
            edge[k] = ring_plane_of(grid, e);
        }
    const double theta = acos(fmax(-1.0, fmin(1.0, a[2])));
    const double cos_alpha = cos(alpha), sin_alpha = sin(alpha);
    for (int i = 0; i < R; ++i) {
        /* the angle between two directions is at least the difference of their polar angles */
        if (grid->ring_theta[i] > theta + alpha || grid->ring_theta[i + 1] < theta - alpha) continue;
        if (alpha + grid->ring_radius[i] >= M_PI) {
            if (closing) closed[i] = ~0ull;
            continue;
        }
        /* cos of alpha + the ring's radius, by the sum formula */
        const double threshold = cos_alpha * grid->ring_cos[i] - sin_alpha * grid->ring_sin[i];
        const uint64_t near = ring_sectors(grid, i, &cone, threshold, 1);
        uint64_t bits = near;
        queries++;
        /* outside an edge's half space by more than the cell's radius (and delta): misses the triangle */
        const int edges = triangle && grid->ring_radius[i] + triangle->delta + DIRECTION_MARGIN < M_PI / 2;
        if (edges) {
            const double side = -sin(grid->ring_radius[i] + triangle->delta + DIRECTION_MARGIN);
            for (int k = 0; closing && k < triangle->edges && bits; ++k, ++queries)
                bits &= ring_sectors(grid, i, &edge[k], side, 1);
            if (blocked) { /* inside every edge's half space by more than the cell's radius and delta (and
                            * not proven yet: those need no second proof) */
                uint64_t inside = bits & ~blocked[i];
                if (proved && (bits & blocked[i])) *proved = 1;
                for (int k = 0; k < triangle->edges && inside; ++k, ++queries)
                    inside &= ring_sectors(grid, i, &edge[k], -side, 0);
                blocked[i] |= inside;
                closed[i] |= inside;
                if (proved && inside) *proved = 1;
            }
        }
        if (closing) closed[i] |= bits;
    }
    return queries;
}

/* The half space of directions towards the plane of triangle i of a leaf:
 * a ray can only reach the triangle by moving towards its plane.  Returns 0
 * if an origin can be that close to the plane. */
static int triangle_side(const pv_occluder_bounds *bounds, const leaf *f, uint32_t i, const double point[3],
                         double rho, double axis[3])
{
    double v[3][3], e1[3], e2[3], m[3];
    for (int k = 0; k < 3; ++k) {
        leaf_vertex(bounds, f, i, k, v[k]);
        for (int c = 0; c < 3; ++c) v[k][c] -= point[c];
    }
    for (int c = 0; c < 3; ++c) e1[c] = v[1][c] - v[0][c], e2[c] = v[2][c] - v[0][c];
    m[0] = e1[1] * e2[2] - e1[2] * e2[1], m[1] = e1[2] * e2[0] - e1[0] * e2[2], m[2] = e1[0] * e2[1] - e1[1] * e2[0];
    double lm = norm(m);
    if (!(lm > 0)) return 0;
    double height = -dot(m, v[0]) / lm; /* of the point over the plane, along m */
    if (!(fabs(height) > rho + f->pad)) return 0;
    for (int c = 0; c < 3; ++c) axis[c] = (height > 0 ? -m[c] : m[c]) / lm;
    return 1;
}

static double distance_to_triangle(const double a[3], const double b[3], const double c[3]);

/* The spherical triangle of directions from the point to triangle i of a
 * leaf: its edge planes through the point, normals pointing inwards, and
 * delta, how far an origin within spread of the point turns a direction to
 * it; v: the triangle's corners relative to the point.  Returns 0 when the
 * point is (nearly) in the triangle's plane or too close to it for delta. */
static int spherical_triangle(const pv_occluder_bounds *bounds, const leaf *f, uint32_t i, const double point[3],
                              double spread, pv_spherical_polygon *out, double v[3][3])
{
    for (int k = 0; k < 3; ++k) {
        leaf_vertex(bounds, f, i, k, v[k]);
        for (int c = 0; c < 3; ++c) v[k][c] -= point[c];
    }
    double gap = distance_to_triangle(v[0], v[1], v[2]);
    if (!(gap > spread)) return 0;
    out->delta = asin(spread / gap);
    out->edges = 3;
    for (int k = 0; k < 3; ++k) {
        const double *p = v[k], *q = v[(k + 1) % 3], *other = v[(k + 2) % 3];
        double *m = out->edge[k];
        cross(p, q, m);
        double lm = norm(m), side = dot(m, other);
        /* the third corner must lie clearly on one side (not edge-on) */
        if (!(lm > 0) || !(fabs(side) > 1e-9 * lm * norm(other))) return 0;
        for (int c = 0; c < 3; ++c) m[c] = (side > 0 ? m[c] : -m[c]) / lm;
    }
    return 1;
}

/* In a proof of blocked cells, the edges that lie in or below the point's
 * plane (a wall's foot on the face: the lowest ring of a well's floor).  A
 * ray from an origin at least clearance above that plane that leaves above it
 * (every cell's directions do) never comes down to such an edge's height
 * again; so, once it meets ahead the plane of a triangle rising from that
 * edge (its third corner higher than both ends), it can have missed the
 * triangle only across the triangle's other edges.  Where the edge's own
 * plane through the point lies within twice the widest cell of the point's
 * plane, which it then keeps the cells along the horizon out of, it is
 * replaced by the half space towards the triangle's plane (no origin within
 * spread of the point crosses that plane).  That half space holds every
 * direction to the triangle, so the polygon still bounds what the triangle
 * can block, and close.  corner: the polygon's corners relative to the
 * point, edge k from corner k to k + 1 (pad: how far the traced triangles may
 * lie from these); towards[k]: the third corner of the triangle edge k
 * belongs to. */
static void ground_edges(pv_spherical_polygon *polygon, const double *const *corner, const double *const *towards,
                         const double n[3], double clearance, double pad, double spread, const pv_open_grid *grid)
{
    for (int k = 0; k < polygon->edges; ++k) {
        const double *p = corner[k], *q = corner[(k + 1) % polygon->edges], *c = towards[k];
        const double top = fmax(dot(n, p), dot(n, q));
        if (!(top + pad < clearance) || !(dot(n, c) - pad > top + pad)) continue;
        if (!(dot(polygon->edge[k], n) > grid->widest_cos2)) continue; /* far below the horizon: it keeps no cell out */
        double along[3], up[3], m[3];
        for (int i = 0; i < 3; ++i) along[i] = q[i] - p[i], up[i] = c[i] - p[i];
        cross(along, up, m);
        const double lm = norm(m), distance = lm > 0 ? dot(m, p) / lm : 0; /* of the plane, along m */
        if (!(fabs(distance) > spread)) continue;
        for (int i = 0; i < 3; ++i) polygon->edge[k][i] = (distance > 0 ? m[i] : -m[i]) / lm;
    }
}

/* What a polygon seen from the point looks like, for polygon_cone. */
typedef struct polygon_view {
    double length[PV_POLYGON_EDGES], depth[PV_POLYGON_EDGES]; /* each corner's distance; how far each edge's
                                                                 plane reaches into the polygon (a sine) */
    double sum[3], ls; /* the corners' unit directions summed, and the sum's length */
    double cell;       /* the radius of the cells where the polygon lies */
} polygon_view;

/* The view of a polygon whose edge planes (through the point, normals
 * inwards) are set, from its corners (relative to the point): 0 if it is too
 * narrow to hold a cell, that is, not deeper from every edge's plane than
 * twice the ring radius of the cells at its corners' mean direction (a
 * wall's top seen from afar proves nothing, and costs no distances). */
static int polygon_view_of(const double *const *corner, int count, const pv_spherical_polygon *polygon,
                           const double n[3], const pv_open_grid *grid, polygon_view *view)
{
    for (int c = 0; c < 3; ++c) view->sum[c] = 0;
    for (int k = 0; k < count; ++k) {
        view->length[k] = norm(corner[k]);
        for (int c = 0; c < 3; ++c) view->sum[c] += corner[k][c] / view->length[k];
    }
    /* the cells there: those of the ring that holds the corners' mean direction */
    view->ls = norm(view->sum);
    const double up = view->ls > 0 ? dot(view->sum, n) / view->ls : 0, u = 1 - up * up;
    const int ring = u < 1 ? (int)(u * PV_OPEN_RINGS) : PV_OPEN_RINGS - 1;
    view->cell = grid->ring_radius[ring < 0 ? 0 : ring];
    for (int k = 0; k < polygon->edges; ++k) {
        view->depth[k] = 0;
        for (int c = 0; c < count; ++c)
            view->depth[k] = fmax(view->depth[k], dot(polygon->edge[k], corner[c]) / view->length[c]);
        if (view->depth[k] <= sin(fmin(M_PI / 2, 2 * view->cell))) return 0;
    }
    return 1;
}

/* With delta set (how far an origin within the ball turns a direction to
 * the polygon): 0 if the polygon is too narrow to hold a cell delta inside
 * its edges; else the cone around its corners (axis, alpha), or -1 if they
 * are spread wider than a hemisphere. */
static int polygon_cone(const double *const *corner, int count, const polygon_view *view,
                        const pv_spherical_polygon *polygon, double axis[3], double *alpha)
{
    const double need = sin(fmin(M_PI / 2, 2 * (polygon->delta + view->cell)));
    for (int k = 0; k < polygon->edges; ++k)
        if (view->depth[k] <= need) return 0;
    double cos_min = 1;
    for (int k = 0; k < count && view->ls > 0; ++k)
        cos_min = fmin(cos_min, dot(view->sum, corner[k]) / (view->ls * view->length[k]));
    if (!(view->ls > 0) || !(cos_min > 0)) return -1;
    for (int c = 0; c < 3; ++c) axis[c] = view->sum[c] / view->ls;
    *alpha = acos(fmin(1.0, cos_min)) + polygon->delta;
    return 1;
}

/* Triangles i and j of a leaf, their corners relative to the point. */
static void leaf_pair(const pv_occluder_bounds *bounds, const leaf *f, uint32_t i, uint32_t j, const double point[3],
                      double v[2][3][3])
{
    for (int k = 0; k < 3; ++k) {
        leaf_vertex(bounds, f, i, k, v[0][k]), leaf_vertex(bounds, f, j, k, v[1][k]);
        for (int c = 0; c < 3; ++c) v[0][k][c] -= point[c], v[1][k][c] -= point[c];
    }
}

/* delta for two triangles (leaf_pair) as spherical_triangle's for one, from
 * the nearer: 0 when the point is within spread of either. */
static int pair_delta(const double v[2][3][3], double spread, double *delta)
{
    const double gap =
        fmin(distance_to_triangle(v[0][0], v[0][1], v[0][2]), distance_to_triangle(v[1][0], v[1][1], v[1][2]));
    if (!(gap > spread)) return 0;
    *delta = asin(spread / gap);
    return 1;
}

/* The spherical quad of directions from the point to the quad that
 * triangle i of a leaf makes with its partner (placed_mesh.partner): its
 * four edge planes through the point, normals inwards, and delta as for
 * spherical_triangle.  Every direction inside it, from every origin within
 * spread of the point (delta inside its edges), meets one of the two
 * triangles, which share their edge's two vertices (Embree's robust mode is
 * watertight there).  Returns 0 when the point is too close to either
 * triangle or the quad, seen from the point, is not clearly convex. */
static int spherical_quad(const pv_occluder_bounds *bounds, const leaf *f, uint32_t i, uint32_t j,
                          const double point[3], const double n[3], double spread, double clearance,
                          const pv_open_grid *grid, pv_spherical_polygon *out, double axis[3], double *alpha)
{
    const placed_mesh *pm = &bounds->meshes[bounds->placement_mesh[f->placement]];
    const uint32_t *ta = pm->mesh.triangles + 3 * (size_t)pm->order[f->first + i];
    const uint32_t *tb = pm->mesh.triangles + 3 * (size_t)pm->order[f->first + j];
    double v[2][3][3];
    leaf_pair(bounds, f, i, j, point, v);
    /* the corners in turn: i's lone corner, the shared edge's first end, j's lone corner, the other end
     * (partners passed makes_quad: both lone corners exist) */
    int lone_a, lone_b;
    lone_corners(ta, tb, &lone_a, &lone_b);
    const double *corner[4] = {v[0][lone_a], v[0][(lone_a + 1) % 3], v[1][lone_b], v[0][(lone_a + 2) % 3]};
    out->edges = 4;
    for (int k = 0; k < 4; ++k) {
        const double *p = corner[k], *q = corner[(k + 1) % 4];
        double *m = out->edge[k];
        cross(p, q, m);
        const double lm = norm(m), side2 = dot(m, corner[(k + 2) % 4]), side3 = dot(m, corner[(k + 3) % 4]);
        /* both other corners clearly on one side: convex, not edge-on */
        if (!(lm > 0) || !(side2 * side3 > 0) || !(fabs(side2) > 1e-9 * lm * norm(corner[(k + 2) % 4])) ||
            !(fabs(side3) > 1e-9 * lm * norm(corner[(k + 3) % 4])))
            return 0;
        for (int c = 0; c < 3; ++c) m[c] = (side2 > 0 ? m[c] : -m[c]) / lm;
    }
    const double *towards[4] = {corner[3], corner[3], corner[1], corner[1]}; /* each edge's triangle's third corner */
    ground_edges(out, corner, towards, n, clearance, f->pad, spread, grid);
    polygon_view view;
    if (!polygon_view_of(corner, 4, out, n, grid, &view)) return 0;
    if (!pair_delta(v, spread, &out->delta)) return 0;
    const int cone = polygon_cone(corner, 4, &view, out, axis, alpha);
    if (cone >= 0) return cone;
    /* wider than a hemisphere: the half space towards the plane */
    if (!triangle_side(bounds, f, i, point, spread - f->pad, axis)) return 0;
    *alpha = M_PI / 2;
    return 1;
}

/* The directions from the point to a fold: triangle i of a leaf and a
 * later one j that shares an edge's end points with it (placed_mesh.folds),
 * in any dihedral (a wall's corner, a roof's ridge).  Seen from an origin
 * that their planes keep on opposite sides of the shared edge's lone
 * corners (A of i, B of j), a direction on i's side of the plane through
 * the origin and that edge and inside i's two other edge planes meets i,
 * one on the other side and inside j's two other edge planes meets j; so
 * every direction inside all four outer edge planes meets one of them
 * (Embree's robust mode is watertight along an edge of the same two float
 * positions).  That holds from every origin within spread when the point is
 * farther than spread from both planes and the two lone corners lie on
 * opposite sides.  The directions that meet the fold are then bounded by the
 * four outer edges' arcs, each of which moves by at most delta as the origin
 * moves (its segment is at least gap away); a cell that far inside every
 * arc's great circle is that far inside every arc, so the margins hold even
 * where the fold, seen from the point, is not convex.  Returns 0 where this does not hold,
 * the fold seen from the point is too narrow to hold a cell, or its corners
 * are spread wider than a hemisphere. */
static int spherical_fold(const pv_occluder_bounds *bounds, const leaf *f, uint32_t i, uint32_t j,
                          const double point[3], const double t[3], const double b[3], const double n[3],
                          double spread, double clearance, const pv_open_grid *grid,
                          const uint64_t blocked[PV_OPEN_RINGS], pv_spherical_polygon *out, double axis[3],
                          double *alpha)
{
    const placed_mesh *pm = &bounds->meshes[bounds->placement_mesh[f->placement]];
    int ki, kj;
    if (!shared_edge(&pm->mesh, pm->order[f->first + i], pm->order[f->first + j], &ki, &kj)) return 0;
    double v[2][3][3];
    leaf_pair(bounds, f, i, j, point, v);
    const double *e1 = v[0][ki], *e2 = v[0][(ki + 1) % 3], *a = v[0][(ki + 2) % 3], *lone = v[1][(kj + 2) % 3];
    /* the cell of the edge's midpoint already proven (the triangles around it a flat piece of a wall that
     * other proofs cover): most likely nothing to add, and the ring queries are saved */
    const double mid[3] = {0.5 * (e1[0] + e2[0]), 0.5 * (e1[1] + e2[1]), 0.5 * (e1[2] + e2[2])}, length = norm(mid);
    if (length > 0 && dot(mid, n) > 0) {
        const double x = dot(mid, t) / length, y = dot(mid, b) / length;
        const int ring = (int)fmin(PV_OPEN_RINGS - 1, (x * x + y * y) * PV_OPEN_RINGS);
        if ((blocked[ring] >> pv_open_grid_sector(grid, x, y)) & 1) return 0;
    }
    double edge[3], to_a[3], to_b[3], na[3], nb[3];
    for (int c = 0; c < 3; ++c) edge[c] = e2[c] - e1[c], to_a[c] = a[c] - e1[c], to_b[c] = lone[c] - e1[c];
    cross(edge, to_a, na), cross(edge, to_b, nb);
    /* n_X . (o - e1) for the origin o: the side of X of the plane through o and the edge, negated */
    const double sa = -dot(na, e1), sb = -dot(nb, e1);
    if (!(sa * sb < 0) || !(fabs(sa) > spread * norm(na)) || !(fabs(sb) > spread * norm(nb))) return 0;
    /* the outer edges in turn (a e1, e1 b, b e2, e2 a), each plane's normal towards its own triangle */
    const double *corner[4] = {a, e1, lone, e2}, *towards[4] = {e2, e2, e1, e1};
    out->edges = 4;
    for (int k = 0; k < 4; ++k) {
        double *m = out->edge[k];
        cross(corner[k], corner[(k + 1) % 4], m);
        const double lm = norm(m), side = dot(m, towards[k]);
        if (!(lm > 0) || !(fabs(side) > 1e-9 * lm * norm(towards[k]))) return 0; /* seen edge-on */
        for (int c = 0; c < 3; ++c) m[c] = (side > 0 ? m[c] : -m[c]) / lm;
    }
    ground_edges(out, corner, towards, n, clearance, f->pad, spread, grid);
    polygon_view view;
    if (!polygon_view_of(corner, 4, out, n, grid, &view)) return 0;
    if (!pair_delta(v, spread, &out->delta)) return 0;
    return polygon_cone(corner, 4, &view, out, axis, alpha) > 0;
}

/* Distance from the origin to triangle abc (Ericson, Real-Time Collision
 * Detection, 5.1.5, with the point at the origin). */
static double distance_to_triangle(const double a[3], const double b[3], const double c[3])
{
    double ab[3], ac[3], ap[3], bp[3], cp[3], closest[3];
    for (int k = 0; k < 3; ++k) ab[k] = b[k] - a[k], ac[k] = c[k] - a[k], ap[k] = -a[k], bp[k] = -b[k], cp[k] = -c[k];
    double d1 = dot(ab, ap), d2 = dot(ac, ap);
    if (d1 <= 0 && d2 <= 0) return norm(a);
    double d3 = dot(ab, bp), d4 = dot(ac, bp);
    if (d3 >= 0 && d4 <= d3) return norm(b);
    double vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) {
        double v = d1 / (d1 - d3);
        for (int k = 0; k < 3; ++k) closest[k] = a[k] + v * ab[k];
        return norm(closest);
    }
    double d5 = dot(ab, cp), d6 = dot(ac, cp);
    if (d6 >= 0 && d5 <= d6) return norm(c);
    double vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) {
        double w = d2 / (d2 - d6);
        for (int k = 0; k < 3; ++k) closest[k] = a[k] + w * ac[k];
        return norm(closest);
    }
    double va = d3 * d6 - d5 * d4;
    if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0) {
        double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        for (int k = 0; k < 3; ++k) closest[k] = b[k] + w * (c[k] - b[k]);
        return norm(closest);
    }
    double denominator = 1 / (va + vb + vc), v = vb * denominator, w = vc * denominator;
    for (int k = 0; k < 3; ++k) closest[k] = a[k] + ab[k] * v + ac[k] * w;
    return norm(closest);
}

/* The cone of directions in which a ray from within rho of the point can hit
 * the part of a leaf's triangles above height `level` over the point's plane:
 * the clipped triangles' corners all lie in a cone narrower than a
 * hemisphere around their mean direction, which then holds every direction
 * to them (the cone is convex), widened by what an origin rho away and the
 * padding can turn.  Returns -1 if nothing is above, 0 if no such cone, 1 with
 * axis and alpha set. */
static int leaf_cone(const pv_occluder_bounds *bounds, const leaf *f, uint32_t first, uint32_t end,
                     const double point[3], const double n[3], double level, double rho, double axis[3],
                     double *alpha, double *out_gap)
{
    double sum[3] = {0, 0, 0}, gap = INFINITY;
    enum { MAX_CORNERS = 4 * LEAF_TRIANGLES };
    double corners[MAX_CORNERS][3];
    int count = 0, above_any = 0;
    level -= f->pad;
    for (uint32_t i = first; i < end; ++i) {
        double v[3][3], h[3];
        int above = 0;
        for (int k = 0; k < 3; ++k) {
            leaf_vertex(bounds, f, i, k, v[k]);
            for (int m = 0; m < 3; ++m) v[k][m] -= point[m];
            h[k] = dot(n, v[k]);
            above += h[k] > level;
        }
        if (!above) continue;
        above_any = 1;
        double distance = distance_to_triangle(v[0], v[1], v[2]);
        gap = distance >= 0 ? fmin(gap, distance) : 0; /* NaN (a degenerate triangle): no cone */
        /* the triangle clipped to the part above level: its corners above and
         * the crossings of its edges */
        for (int k = 0; k < 3; ++k) {
            const double *p = v[k], *q = v[(k + 1) % 3];
            double hp = h[k], hq = h[(k + 1) % 3];
            if (hp > level) memcpy(corners[count++], p, sizeof corners[0]);
            if ((hp > level) != (hq > level)) {
                double s = (level - hp) / (hq - hp);
                for (int m = 0; m < 3; ++m) corners[count][m] = p[m] + s * (q[m] - p[m]);
                count++;
            }
        }
    }
    if (!above_any) return -1;
    double spread = rho + f->pad;
    *out_gap = gap;
    if (!(gap > spread)) return 0;
    double length[MAX_CORNERS];
    for (int q = 0; q < count; ++q) {
        length[q] = norm(corners[q]);
        if (!(length[q] > 0)) return 0;
        for (int m = 0; m < 3; ++m) sum[m] += corners[q][m] / length[q];
    }
    double ls = norm(sum);
    if (!(ls > 0)) return 0;
    double cos_min = 1;
    for (int q = 0; q < count; ++q) cos_min = fmin(cos_min, dot(sum, corners[q]) / (ls * length[q]));
    if (!(cos_min > 0)) return 0;
    for (int m = 0; m < 3; ++m) axis[m] = sum[m] / ls;
    *alpha = acos(fmin(1.0, cos_min)) + asin(spread / gap);
    return 1;
}

/* The work of a classification, in units of one ring query (mark_cone's
 * ring_sectors: about 30 ns here); measured on the terrain of
 * bench/bench_engine.c, a node visited costs about two, a triangle examined
 * about four. */
#define WORK_NODE 2
#define WORK_TRIANGLE 4

/* Every cell closed and none blocked: nothing proven. */
static void close_all(uint64_t closed[PV_OPEN_RINGS], uint64_t blocked[PV_OPEN_RINGS])
{
    for (int i = 0; i < PV_OPEN_RINGS; ++i) closed[i] = ~0ull;
    if (blocked) memset(blocked, 0, sizeof(uint64_t) * PV_OPEN_RINGS);
}

/* A node's box seen from the point: 0 if it lies wholly below the plane
 * n . x = level (the tangent plane raised by the clearance); else its centre
 * relative to the point and the radius of its bounding sphere. */
static int node_sphere(const node *nd, const double point[3], const double n[3], double level, double centre[3],
                       double *radius)
{
    double support = 0, r2 = 0;
    for (int k = 0; k < 3; ++k) {
        support += n[k] * (n[k] > 0 ? nd->hi[k] : nd->lo[k]);
        centre[k] = 0.5 * (nd->lo[k] + nd->hi[k]) - point[k];
        r2 += 0.25 * (nd->hi[k] - nd->lo[k]) * (nd->hi[k] - nd->lo[k]);
    }
    *radius = sqrt(r2);
    return !(support <= level);
}

uint32_t pv_occluder_bounds_closed(const pv_occluder_bounds *bounds, const pv_open_grid *grid, const double point[3],
                                   const double t[3], const double b[3], const double n[3], double radius,
                                   double clearance, uint64_t closed[PV_OPEN_RINGS], uint64_t blocked[PV_OPEN_RINGS],
                                   int quads, uint64_t *work)
{
    enum { R = PV_OPEN_RINGS };
    memset(closed, 0, sizeof(uint64_t) * R);
    if (blocked) memset(blocked, 0, sizeof(uint64_t) * R);
    const uint64_t budget = *work;
    uint64_t spent = 0;
    if (bounds && bounds->node_count) {
        const double level = dot(n, point) + clearance;
        uint32_t stack[64], top = 0;
        stack[top++] = 0;
        while (top) {
            if (spent > budget) { /* costs more than it could save: nothing proven */
                close_all(closed, blocked);
                break;
            }
            const node *nd = &bounds->nodes[stack[--top]];
            spent += WORK_NODE;
            double centre[3], r;
            if (!node_sphere(nd, point, n, level, centre, &r)) continue; /* wholly below the plane */
            double d = norm(centre);
            r += radius;
            if (d > r && r < GROUP_SIN * d) { /* far and small: one cone for all of it */
                double axis[3] = {centre[0] / d, centre[1] / d, centre[2] / d};
                spent += mark_cone(grid, axis, asin(r / d), t, b, n, NULL, closed, NULL, 1, NULL);
                continue;
            }
            if (nd->child[1] == UINT32_MAX) {
                const leaf *f = &bounds->leaves[nd->child[0]];
                const double clearance_level = level - dot(n, point);
                double axis[3], alpha, gap;
                int cone = leaf_cone(bounds, f, 0, f->count, point, n, clearance_level, radius, axis, &alpha, &gap);
                spent += WORK_TRIANGLE * f->count;
                if (cone < 0) continue; /* nothing of it above the plane */
                if (cone && alpha < NEAR_ALPHA) {
                    spent += mark_cone(grid, axis, alpha, t, b, n, NULL, closed, NULL, 1, NULL);
                    continue;
                }
                spent += 2 * WORK_TRIANGLE * f->count; /* each triangle again, and its own triangle or side */
                /* wide (near, or a ground plane seen from above it): triangle by
                 * triangle, each within its own cone (or the half space towards
                 * its plane) and within its spherical triangle */
                const placed_mesh *pm = &bounds->meshes[bounds->placement_mesh[f->placement]];
                int failed = 0;
                for (uint32_t i = 0; i < f->count && !failed; ++i) {
                    cone = leaf_cone(bounds, f, i, i + 1, point, n, clearance_level, radius, axis, &alpha, &gap);
                    if (cone < 0) continue;
                    if (!cone) {
                        if (!triangle_side(bounds, f, i, point, radius, axis)) {
                            failed = 1;
                            break;
                        }
                        alpha = M_PI / 2;
                    }
                    pv_spherical_polygon st;
                    int proven = 0; /* cells this triangle reaches proven blocked, by it or before */
                    double v[3][3]; /* its corners, relative to the point */
                    if (spherical_triangle(bounds, f, i, point, radius + f->pad, &st, v)) {
                        if (blocked) { /* a foot on the face (ground_edges) */
                            const double *corner[3] = {v[0], v[1], v[2]}, *towards[3] = {v[2], v[0], v[1]};
                            ground_edges(&st, corner, towards, n, clearance_level, f->pad, radius + f->pad, grid);
                        }
                        spent += mark_cone(grid, axis, alpha, t, b, n, &st, closed, blocked, 1, &proven);
                    } else {
                        spent += mark_cone(grid, axis, alpha, t, b, n, NULL, closed, NULL, 1, NULL);
                    }
                    /* with its partner, a quad: cells along their shared edge blocked too */
                    const int8_t step = pm->partner[f->first + i];
                    if (blocked && quads && step && i + step < f->count &&
                        spherical_quad(bounds, f, i, i + step, point, n, radius + f->pad, clearance_level, grid, &st,
                                       axis, &alpha)) {
                        spent += WORK_TRIANGLE;
                        spent += mark_cone(grid, axis, alpha, t, b, n, &st, closed, blocked, 0, NULL);
                    }
                    /* with the triangles it shares an edge with at an angle: the cells across that edge (where no
                     * cell it reaches is proven, it is too small, seen from here, for a fold of it to hold one: on
                     * the calculator's keys nine tries in ten were of those, and cost a third of the work) */
                    for (int k = 0; proven && quads && k < 3 && pm->folds[f->first + i][k]; ++k) {
                        const uint32_t other = i + pm->folds[f->first + i][k];
                        if (other >= f->count) break;
                        spent += WORK_TRIANGLE;
                        if (spherical_fold(bounds, f, i, other, point, t, b, n, radius + f->pad, clearance_level, grid,
                                           blocked, &st, axis, &alpha))
                            spent += mark_cone(grid, axis, alpha, t, b, n, &st, closed, blocked, 0, NULL);
                    }
                }
                if (failed) {
                    close_all(closed, blocked);
                    break;
                }
                continue;
            }
            if (top + 2 > 64) { /* deeper than any median-split tree of < 2^32 leaves: cannot happen */
                close_all(closed, blocked);
                break;
            }
            stack[top++] = nd->child[0];
            stack[top++] = nd->child[1];
        }
    }
    *work = spent;
    uint32_t count = 0;
    for (int i = 0; i < R; ++i) count += (uint32_t)__builtin_popcountll(closed[i]);
    return count;
}

/* The angle between unit vectors a and b, in [0, pi]. */
static double angle_between(const double a[3], const double b[3])
{
    double c = dot(a, b);
    return acos(c > 1 ? 1 : c < -1 ? -1 : c);
}

/* Whether no ray from within rho of the point and within reach of the unit
 * direction axis can hit the part of triangle i of a leaf above `level`:
 * the cone misses the triangle's own cone, or lies wholly outside one edge
 * plane of its spherical triangle (widened by what an origin rho away turns),
 * or wholly on the far side of the triangle's plane. */
static int triangle_misses_cone(const pv_occluder_bounds *bounds, const leaf *f, uint32_t i, const double point[3],
                                const double n[3], double level, double rho, const double axis[3], double reach)
{
    double cone_axis[3], alpha, gap;
    int cone = leaf_cone(bounds, f, i, i + 1, point, n, level, rho, cone_axis, &alpha, &gap);
    if (cone < 0 || (cone && angle_between(axis, cone_axis) > alpha + reach)) return 1;
    pv_spherical_polygon st;
    double v[3][3];
    if (spherical_triangle(bounds, f, i, point, rho + f->pad, &st, v))
        for (int k = 0; k < 3; ++k)
            if (angle_between(axis, st.edge[k]) > M_PI / 2 + st.delta + reach) return 1;
    double side[3];
    return triangle_side(bounds, f, i, point, rho, side) && angle_between(axis, side) > M_PI / 2 + reach;
}

int pv_occluder_bounds_cone_clear(const pv_occluder_bounds *bounds, const double point[3], const double n[3],
                                  double radius, double clearance, const double axis[3], double half_angle,
                                  uint64_t *work)
{
    const uint64_t budget = *work;
    uint64_t spent = 0;
    int clear = bounds != NULL;
    if (bounds && bounds->node_count) {
        const double level = dot(n, point) + clearance, reach = half_angle + DIRECTION_MARGIN;
        uint32_t stack[64], top = 0;
        stack[top++] = 0;
        while (top && clear) {
            if (spent > budget || top + 2 > 64) { /* out of work (or deeper than any such tree): not proven */
                clear = 0;
                break;
            }
            const node *nd = &bounds->nodes[stack[--top]];
            spent += WORK_NODE;
            double centre[3], r;
            if (!node_sphere(nd, point, n, level, centre, &r)) continue; /* wholly below the plane */
            double d = norm(centre);
            r += radius;
            if (d > r) { /* the box's bounding sphere, seen from the ball, lies within asin(r / d) of its centre */
                double towards[3] = {centre[0] / d, centre[1] / d, centre[2] / d};
                if (angle_between(axis, towards) > asin(r / d) + reach) continue;
            }
            if (nd->child[1] != UINT32_MAX) {
                stack[top++] = nd->child[0];
                stack[top++] = nd->child[1];
                continue;
            }
            /* a leaf in the way of the sphere test: its clipped triangles' cone, then each triangle's */
            const leaf *f = &bounds->leaves[nd->child[0]];
            const double clearance_level = level - dot(n, point);
            double cone_axis[3], alpha, gap;
            spent += WORK_TRIANGLE * f->count;
            int cone = leaf_cone(bounds, f, 0, f->count, point, n, clearance_level, radius, cone_axis, &alpha, &gap);
            if (cone < 0 || (cone && angle_between(axis, cone_axis) > alpha + reach)) continue;
            spent += WORK_TRIANGLE * f->count;
            for (uint32_t i = 0; i < f->count && clear; ++i)
                clear = triangle_misses_cone(bounds, f, i, point, n, clearance_level, radius, axis, reach);
        }
    }
    *work = spent;
    return clear;
}
