"""Mesh arrays -> texel grids and sample points (pure numpy + the texel functions
of the native library; no bpy).

A PV object is described by plain arrays (what bpy's foreach_get gives):
vertices (V, 3) in world space, loop triangles (T, 3) of vertex indices and
(T, 3) of loop indices, the polygon of each triangle (T,), the pv_cell value of
each polygon (P,) and the UV of each loop (L, 2).
"""
import math

import numpy as np

from . import engine

DEFAULT_MAX_SIDE = 8192
MIN_SIDE = 8


class BakeInputError(ValueError):
    """Bad input, with a message that names the object, face or value."""


class ObjectPlan:
    """What one PV object contributes: its image grid and its sample points."""

    def __init__(self, **kw):
        self.__dict__.update(kw)


def triangle_areas_normals(vertices, tri_verts):
    p0 = vertices[tri_verts[:, 0]]
    p1 = vertices[tri_verts[:, 1]]
    p2 = vertices[tri_verts[:, 2]]
    cross = np.cross(p1 - p0, p2 - p0)
    area2 = np.linalg.norm(cross, axis=1)
    return 0.5 * area2, cross


def uv_triangle_areas(uv_tris):
    a = uv_tris[:, 1] - uv_tris[:, 0]
    b = uv_tris[:, 2] - uv_tris[:, 0]
    return 0.5 * np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])


def image_side(world_area, uv_area, texel_size):
    """Side of a square image whose texels stand for texel_size x texel_size of
    world area on the PV faces."""
    if not texel_size > 0 or not math.isfinite(texel_size):
        raise BakeInputError("texel size %r: must be a positive length in metres" % texel_size)
    n = math.sqrt(world_area / uv_area) / texel_size
    # an exact fit is not rounded up; vertices and transforms are float32 in Blender
    # (relative error ~1e-7), so a fit to within 1e-6 is exact (the same scene scaled
    # by 1e-3 with the texel size scaled alike gets the same image)
    k = round(n)
    if k >= 1 and abs(n - k) <= 1e-6 * n:
        return int(k)
    return int(math.ceil(n))


def check_vertices(name, vertices):
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise BakeInputError("object %r: vertex %d is not finite (%s)"
                             % (name, i, ", ".join("%g" % x for x in vertices[i])))


def plan_object(name, vertices, tri_verts, tri_loops, tri_poly, poly_cell, uv, uv_name,
                texel_size, margin=2, max_side=DEFAULT_MAX_SIDE, side=None):
    """Rasterizes the PV faces of one object and makes its sample points.
    Returns an ObjectPlan, or None if the object has no PV faces."""
    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    tri_verts = np.asarray(tri_verts, dtype=np.int64).reshape(-1, 3)
    tri_loops = np.asarray(tri_loops, dtype=np.int64).reshape(-1, 3)
    tri_poly = np.asarray(tri_poly, dtype=np.int64).reshape(-1)
    poly_cell = np.asarray(poly_cell, dtype=np.int64).reshape(-1)

    neg = poly_cell < 0
    if neg.any():
        f = int(np.flatnonzero(neg)[0])
        raise BakeInputError("object %r: face %d has pv_cell %d (must be 0 or positive)"
                             % (name, f, poly_cell[f]))
    pv_tri = poly_cell[tri_poly] > 0 if len(tri_poly) else np.zeros(0, dtype=bool)
    if not pv_tri.any():
        return None
    check_vertices(name, vertices)
    if uv is None:
        raise BakeInputError("object %r has PV faces but no UV map%s"
                             % (name, "" if not uv_name else " named %r" % uv_name))
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    if not np.isfinite(uv).all():
        loop = int(np.flatnonzero(~np.isfinite(uv).all(axis=1))[0])
        raise BakeInputError("object %r: UV map %r has a non-finite UV at loop %d"
                             % (name, uv_name, loop))

    tris = np.flatnonzero(pv_tri)
    tv = tri_verts[tris]
    tp = tri_poly[tris]
    uv_tris = uv[tri_loops[tris]]                      # (T, 3, 2)
    area, cross = triangle_areas_normals(vertices, tv)
    uv_area = uv_triangle_areas(uv_tris)

    pv_polys, face_group = np.unique(tp, return_inverse=True)  # group = PV face
    face_area = np.bincount(face_group, weights=area, minlength=len(pv_polys))
    total_area = float(area.sum())
    total_uv = float(uv_area.sum())
    if not total_area > 0:
        raise BakeInputError("object %r: the PV faces have zero area" % name)
    if not total_uv > 0:
        raise BakeInputError("object %r: UV map %r has zero area on the PV faces"
                             % (name, uv_name))
    if side is None:
        side = max(MIN_SIDE, image_side(total_area, total_uv, texel_size))
    if side > max_side:
        raise BakeInputError(
            "object %r: texel size %g m needs a %dx%d image for UV map %r (limit %dx%d); "
            "use a larger texel size" % (name, texel_size, side, side, uv_name, max_side, max_side))
    width = height = int(side)

    texel_tri, bary, overlap = engine.rasterize(width, height, uv_tris)
    if overlap["texels"] > 0:
        fa = int(tp[overlap["first_triangle"]])
        fb = int(tp[overlap["second_triangle"]])
        raise BakeInputError(
            "object %r: overlapping UVs within PV faces in UV map %r: faces %d and %d "
            "(%d texels claimed twice)" % (name, uv_name, fa, fb, overlap["texels"]))
    group_texels, etri, ebary, etex = engine.extra_samples(
        width, height, uv_tris, texel_tri, face_group, len(pv_polys))

    covered = np.flatnonzero(texel_tri.reshape(-1) >= 0)
    pt_tri = np.concatenate([texel_tri.reshape(-1)[covered], etri.astype(np.int64)])
    pt_bary = np.concatenate([bary.reshape(-1, 3)[covered], ebary]).astype(np.float64)
    pt_texel = np.concatenate([covered, etex.astype(np.int64)])
    pt_extra = np.concatenate([np.zeros(len(covered), bool), np.ones(len(etri), bool)])

    corners = vertices[tv[pt_tri]]                     # (N, 3, 3)
    # relative to the first corner: the float32 barycentrics' rounding then
    # scales with the triangle, not with its distance from the world origin
    # (b0 c0 + b1 c1 + b2 c2 puts points ~1 mm off their face 1e4 m away)
    positions = corners[:, 0] + np.einsum("nk,nkc->nc", pt_bary[:, 1:],
                                          corners[:, 1:] - corners[:, :1])
    nrm = cross[pt_tri]
    nlen = np.linalg.norm(nrm, axis=1)
    ok = nlen > 0
    normals = np.zeros_like(nrm)
    normals[ok] = nrm[ok] / nlen[ok, None]
    # a degenerate triangle's point takes the normal of its face's largest triangle
    if not ok.all():
        best = np.full(len(pv_polys), -1)
        order = np.argsort(area)
        best[face_group[order]] = order
        fb = best[face_group[pt_tri[~ok]]]
        fn = cross[fb]
        fl = np.linalg.norm(fn, axis=1)
        if (fl == 0).any():
            f = int(tp[pt_tri[~ok][np.flatnonzero(fl == 0)[0]]])
            raise BakeInputError("object %r: PV face %d has zero area" % (name, f))
        normals[~ok] = fn / fl[:, None]
    pt_group = face_group[pt_tri]
    n_per_face = np.bincount(pt_group, minlength=len(pv_polys))
    weights = face_area[pt_group] / n_per_face[pt_group]
    edges = np.stack([corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 1],
                      corners[:, 0] - corners[:, 2]], axis=1)
    sizes = np.linalg.norm(edges, axis=2).max(axis=1)
    sizes = np.where(sizes > 0, sizes, texel_size)
    pt_cell_value = poly_cell[tp[pt_tri]]

    return ObjectPlan(
        name=name, uv_name=uv_name, width=width, height=height,
        texel_triangle=texel_tri, covered=covered,
        positions=positions, normals=normals, weights=weights, sizes=sizes,
        cell_values=pt_cell_value, texel=pt_texel, extra=pt_extra,
        face_of_point=tp[pt_tri],
        pv_faces=pv_polys, face_area=face_area, face_cell=poly_cell[pv_polys],
        face_texels=group_texels, total_area=total_area, texel_size=texel_size,
        margin=int(margin))


def assemble_points(plans):
    """Concatenates the points of several objects; cells are numbered globally
    over (object, pv_cell value).  Returns (arrays dict, cell keys list)."""
    keys = []
    index = {}
    cells = []
    for p in plans:
        vals = np.unique(p.face_cell)
        for v in vals:
            index[(p.name, int(v))] = len(keys)
            keys.append((p.name, int(v)))
        lut = np.array([index[(p.name, int(v))] for v in vals], dtype=np.uint32)
        cells.append(lut[np.searchsorted(vals, p.cell_values)])
    cat = (lambda attr: np.concatenate([getattr(p, attr) for p in plans])) if plans else None
    if not plans:
        return None, keys
    arrays = {"positions": cat("positions"), "normals": cat("normals"),
              "weights": cat("weights"), "sizes": cat("sizes"),
              "cells": np.concatenate(cells).astype(np.uint32)}
    return arrays, keys


def cell_geometry(plans, keys):
    """Faces and world area per global cell (from the faces, not the texels)."""
    faces = np.zeros(len(keys), dtype=np.int64)
    area = np.zeros(len(keys))
    index = {k: i for i, k in enumerate(keys)}
    for p in plans:
        for v in np.unique(p.face_cell):
            sel = p.face_cell == v
            i = index[(p.name, int(v))]
            faces[i] = int(sel.sum())
            area[i] = float(p.face_area[sel].sum())
    return faces, area


def texel_image(plan, values, fill=0.0):
    """Per-point values -> (H, W, 4) float32 RGBA image (RGB = value, A = 1 where
    written), dilated by plan.margin texels.  Extra samples (faces smaller than a
    texel) write their texel only if no face owns it."""
    h, w = plan.height, plan.width
    img = np.zeros((h * w, 4), dtype=np.float32)
    img[:, :3] = fill
    mask = np.zeros(h * w, dtype=bool)
    values = np.asarray(values, dtype=np.float32)
    main = ~plan.extra
    img[plan.texel[main], :3] = values[main, None]
    mask[plan.texel[main]] = True
    ex = np.flatnonzero(plan.extra)
    if len(ex):
        free = ~mask[plan.texel[ex]]
        ex = ex[free]
        # several tiny faces in one free texel: their mean
        t = plan.texel[ex]
        s = np.bincount(t, weights=values[ex], minlength=h * w)
        c = np.bincount(t, minlength=h * w)
        tt = np.flatnonzero(c)
        img[tt, :3] = (s[tt] / c[tt])[:, None]
        mask[tt] = True
    img[mask, 3] = 1.0
    written = mask.reshape(h, w).copy()
    img = np.ascontiguousarray(img.reshape(h, w, 4))
    if plan.margin > 0:
        img, _ = engine.dilate(img, written, plan.margin)
    return img, written
