/*
 * pvacc_texels.h - texel rasterization of UV triangles and margin dilation,
 * the image side of baking Acc into UV textures.
 *
 * Image convention (Blender's bake convention, so results line up with Cycles
 * bakes): an image is width x height texels, row-major, row 0 at v = 0 (the
 * bottom, like bpy's Image.pixels).  Texel (i, j) - column i, row j, linear
 * index j * width + i - has its centre at UV ((i + 0.5) / width,
 * (j + 0.5) / height).  A texel belongs to the triangle whose UV triangle
 * contains its centre (not conservative rasterization).  Centres that lie
 * exactly on an edge shared by two triangles belong to exactly one of them
 * (a consistent tie rule), so the triangles of one face, and adjacent faces,
 * never both claim a texel.  When triangles truly overlap in UV space the last
 * triangle wins, like Blender; every texel claimed twice is counted so the
 * caller can refuse overlapping UVs.
 *
 * Triangles may be given in either winding (mirrored UV islands are fine);
 * degenerate (zero UV area) triangles cover no texel.
 *
 * pvacc_texels_rasterize and pvacc_texels_extra_samples are the texel-centre
 * (point-sampled) view of a UV layout; the bake uses the footprints below.
 *
 * These functions need no context: they return PVACC_OK or
 * PVACC_ERROR_INVALID_ARGUMENT (NULL array, zero or too large size, non-finite
 * UV, group index out of range) or PVACC_ERROR_OUT_OF_MEMORY.  They keep no
 * state and are safe to call from any thread on distinct arrays.
 */
#ifndef PVACC_TEXELS_H
#define PVACC_TEXELS_H

#include "pvacc.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Largest accepted side of an image, in texels. */
#define PVACC_TEXELS_MAX_SIDE 65536u

typedef struct pvacc_texel_overlap {
    uint64_t texels;          /* texels claimed by more than one triangle */
    uint32_t first_triangle;  /* the first overlapping pair found (valid if texels > 0): */
    uint32_t second_triangle; /*   first_triangle < second_triangle, the later one won */
} pvacc_texel_overlap;

/* Rasterizes triangle_count UV triangles into a width x height grid.
 *   uvs:          6 * triangle_count floats, (u0, v0, u1, v1, u2, v2) per triangle.
 *   out_triangle: width * height entries, overwritten: the triangle index owning
 *                 each texel, or -1 where no triangle covers the texel centre.
 *   out_bary:     NULL, or 3 * width * height floats: the barycentric
 *                 coordinates (weights of vertices 0, 1, 2 of the owning
 *                 triangle) of each texel centre; 0 where uncovered.
 *   out_overlap:  NULL, or receives the overlap report.
 * triangle_count must be < 2^31. */
PVACC_API pvacc_status pvacc_texels_rasterize(uint32_t width, uint32_t height, const float *uvs,
                                              uint32_t triangle_count, int32_t *out_triangle,
                                              float *out_bary, pvacc_texel_overlap *out_overlap);

/* Gives every group of triangles (e.g. a face, or each triangle) at least one
 * sample point, after pvacc_texels_rasterize filled texel_triangle.
 *   triangle_group: triangle_count group indices < group_count, or NULL (each
 *                   triangle is its own group; group_count must then equal
 *                   triangle_count).
 *   out_group_texels: NULL, or group_count counts: texels owned by each group.
 *   For each group that owns no texel (smaller than a texel, or squeezed
 *   between texel centres), one extra sample is written, in group order:
 *   out_triangle[k] = the group's triangle of largest UV area (its first if all
 *   are degenerate), out_bary[3k..3k+2] = 1/3 each (its UV centroid), and
 *   out_texel[k] = the linear index of the texel containing that centroid
 *   (clamped to the image), where the caller may write the value if that texel
 *   is uncovered.  The outputs must have room for group_count samples; any of
 *   out_triangle, out_bary, out_texel may be NULL.  *out_count receives the
 *   number of extra samples. */
PVACC_API pvacc_status pvacc_texels_extra_samples(uint32_t width, uint32_t height,
                                                  const float *uvs, uint32_t triangle_count,
                                                  const uint32_t *triangle_group,
                                                  uint32_t group_count,
                                                  const int32_t *texel_triangle,
                                                  uint32_t *out_group_texels,
                                                  uint32_t *out_triangle, float *out_bary,
                                                  uint32_t *out_texel, size_t *out_count);

/* ------------------------------------------------------------ footprints
 *
 * A texel stands for the part of the surface it covers: its square
 * [i, i+1] / width x [j, j+1] / height in UV space clipped to every UV
 * triangle it overlaps.  Each piece - a fragment: one texel, one triangle - is
 * a convex polygon, and the fragments of a triangle tile it exactly (no gap, no
 * overlap, whatever the grid: a texel centre on a shared edge, a grid aligned
 * with the faces, triangles far smaller than a texel), so every point of the
 * surface belongs to exactly one fragment.  The bake samples each fragment
 * over its area and weighs it by its exact world area; a texel's value is the
 * area mean of its fragments (a box filter).
 *
 * Fragments come in triangle order, and within a triangle row by row.  Pieces
 * of less than 1e-12 of min(triangle, texel) area (rounding slivers of an edge
 * lying on a texel line) are dropped.  Parts of a triangle outside the image
 * (UVs outside 0..1) make no fragment: info.outside_fraction_max tells. */
typedef struct pvacc_texel_fragments pvacc_texel_fragments;

typedef struct pvacc_texel_fragments_info {
    uint64_t fragment_count;
    uint64_t vertex_count;         /* polygon vertices over all fragments */
    double outside_fraction_max;   /* largest share of one triangle's UV area outside the image */
    uint32_t outside_triangle;     /* that triangle (if outside_fraction_max > 0) */
    pvacc_texel_overlap overlap;   /* texels in which two triangles overlap with positive area */
} pvacc_texel_fragments_info;

/* Clips triangle_count UV triangles (uvs as for pvacc_texels_rasterize) to the
 * width x height texel grid.  Either winding; zero-area UV triangles make no
 * fragment.  Returns PVACC_ERROR_INVALID_ARGUMENT (NULL, size, non-finite UV)
 * or PVACC_ERROR_OUT_OF_MEMORY without creating anything. */
PVACC_API pvacc_status pvacc_texels_fragments_create(uint32_t width, uint32_t height, const float *uvs,
                                                     uint32_t triangle_count,
                                                     pvacc_texel_fragments **out_fragments);
PVACC_API void pvacc_texels_fragments_destroy(pvacc_texel_fragments *fragments);
PVACC_API pvacc_status pvacc_texels_fragments_get_info(const pvacc_texel_fragments *fragments,
                                                       pvacc_texel_fragments_info *out_info);
/* Copies the fragments out; any pointer may be NULL.  F = fragment_count,
 * V = vertex_count:
 *   texel[F]          linear texel index (j * width + i)
 *   triangle[F]       the triangle it is part of
 *   area_fraction[F]  its share of that triangle's area (UV and world: the map is affine)
 *   first_vertex[F+1] its polygon is vertices first_vertex[k] .. first_vertex[k+1]-1
 *   bary[3V]          each vertex as barycentric coordinates (weights of the
 *                     triangle's vertices 0, 1, 2), counter-clockwise in UV */
PVACC_API pvacc_status pvacc_texels_fragments_get(const pvacc_texel_fragments *fragments,
                                                  uint32_t *out_texel, uint32_t *out_triangle,
                                                  double *out_area_fraction, uint64_t *out_first_vertex,
                                                  double *out_bary);

/* Dilates an image by margin texels, in place.
 *   pixels: width * height * channels floats (texel-major: channels of texel 0,
 *           then texel 1, ...).
 *   mask:   width * height bytes, nonzero = texel holds a value; updated: texels
 *           filled by the dilation become 1.
 * Each of the margin passes fills every empty texel that has at least one
 * filled 8-neighbour (filled before this pass) with the mean of those
 * neighbours, so values spread outwards from the islands one texel per pass and
 * never overwrite an existing value.  margin 0 does nothing. */
PVACC_API pvacc_status pvacc_texels_dilate(uint32_t width, uint32_t height, uint32_t channels,
                                           float *pixels, uint8_t *mask, uint32_t margin);

#ifdef __cplusplus
}
#endif

#endif /* PVACC_TEXELS_H */
