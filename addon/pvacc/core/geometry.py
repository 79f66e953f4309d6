"""Mesh arrays -> texel grids and sample points (pure numpy + the texel functions
of the native library; no bpy).

A PV object is described by plain arrays (what bpy's foreach_get gives):
vertices (V, 3) in world space, loop triangles (T, 3) of vertex indices and
(T, 3) of loop indices, the polygon of each triangle (T,), the pv_cell value of
each polygon (P,) and the UV of each loop (L, 2).
"""
import math

import numpy as np

from . import engine, memory

DEFAULT_MAX_SIDE = 8192
MIN_SIDE = 8


class BakeInputError(ValueError):
    """Bad input, with a message that names the object, face or value."""


class ObjectPlan:
    """What one PV object contributes: its image grid and its sample points."""

    # what only the native job needs: it copies them (release_job_inputs)
    JOB_INPUTS = ("positions", "normals", "sizes", "footprint_first", "footprint_triangles", "face_of_point")

    def __init__(self, **kw):
        self.__dict__.update(kw)

    def release_job_inputs(self):
        """Once the job has its copies: frees the arrays that only it needs
        (about 200 bytes a point), for the rest of the bake."""
        for name in self.JOB_INPUTS:
            setattr(self, name, None)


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


def check_image_fits(name, uv_name, world_area, uv_area, texel_size, max_side, reach=None):
    """Refuses, before any allocation, an image side above max_side, naming
    the texel size that would fit (and, for absurd sizes, the geometry)."""
    n = math.sqrt(world_area / uv_area) / texel_size
    if n > max_side:
        fit = math.sqrt(world_area / uv_area) / max_side
        need = "%d" % math.ceil(n) if n < 1e7 else "%.3g" % n
        where = ("; the PV faces cover %.3g m2 (vertices up to %.3g m from the origin)"
                 % (world_area, reach) if n >= 1e7 and reach is not None else "")
        if uv_area < 0.05 and not where:
            # the image is as large as it is because the UVs leave it nearly empty
            where = ("; the PV faces use only %.2g %% of the UV square: this is a UV layout "
                     "problem, pack their UVs to fill it (UV Map for PV Faces) and the image side "
                     "shrinks about %.0fx" % (100 * uv_area, math.sqrt(0.7 / uv_area)))
        raise BakeInputError(
            "object %r: texel size %g m needs a %sx%s image for UV map %r (limit %dx%d, "
            "--max-image-side); a texel size of %.3g m or more fits%s" % (
                name, texel_size, need, need, uv_name, max_side, max_side, fit * (1 + 1e-6), where))


def check_vertices(name, vertices):
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise BakeInputError("object %r: vertex %d is not finite (%s)"
                             % (name, i, ", ".join("%g" % x for x in vertices[i])))


def plan_object(name, vertices, tri_verts, tri_loops, tri_poly, poly_cell, uv, uv_name,
                texel_size, margin=2, max_side=DEFAULT_MAX_SIDE, side=None, memory_budget=None):
    """Clips the PV faces of one object to its texel grid and makes its sample
    points: one per fragment (a texel's part of one triangle), weighed by its
    exact world area, sampled over that area.  Returns an ObjectPlan, or None
    if the object has no PV faces.  With memory_budget (bytes), refuses before
    any large allocation a plan whose bake would need more (memory.py)."""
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
    tri_centre = vertices[tv].mean(axis=1)
    face_moment = np.stack([np.bincount(face_group, weights=area * tri_centre[:, k],
                                        minlength=len(pv_polys)) for k in range(3)], axis=1)
    total_area = float(area.sum())
    total_uv = float(uv_area.sum())
    if not total_area > 0:
        raise BakeInputError("object %r: the PV faces have zero area" % name)
    if not total_uv > 0:
        raise BakeInputError("object %r: UV map %r has zero area on the PV faces"
                             % (name, uv_name))
    if not math.isfinite(total_area):
        raise BakeInputError("object %r: the PV faces' area overflows (vertices up to %.3g m from "
                             "the origin)" % (name, float(np.abs(vertices[tv]).max())))
    if side is None:
        check_image_fits(name, uv_name, total_area, total_uv, texel_size, max_side,
                         float(np.abs(vertices[tv]).max()))
        side = max(MIN_SIDE, image_side(total_area, total_uv, texel_size))
    width = height = int(side)
    memory_needed = memory.estimate(total_uv * width * height, width * height)
    if memory_budget is not None and memory_needed > memory_budget:
        raise BakeInputError(
            "object %r: baking it at texel size %g m (%.3g million texels) needs about %s of "
            "memory and %s is available; a texel size of %.3g m or more fits" % (
                name, texel_size, total_uv * width * height / 1e6, memory.gigabytes(memory_needed),
                memory.gigabytes(memory_budget),
                memory.fitting_texel_size(texel_size, memory_needed, memory_budget)))

    # Every texel square clipped to every PV triangle it overlaps: the
    # fragments tile the surface exactly, whatever the grid, and each is one
    # sample point standing for its exact area.
    frags = engine.fragments(width, height, uv_tris)
    overlap = frags["overlap"]
    if overlap["texels"] > 0:
        fa = int(tp[overlap["first_triangle"]])
        fb = int(tp[overlap["second_triangle"]])
        raise BakeInputError(
            "object %r: overlapping UVs within PV faces in UV map %r: faces %d and %d "
            "(%d texels covered twice)" % (name, uv_name, fa, fb, overlap["texels"]))
    if frags["outside_fraction_max"] > 1e-6:
        f = int(tp[frags["outside_triangle"]])
        lo, hi = uv_tris.reshape(-1, 2).min(axis=0), uv_tris.reshape(-1, 2).max(axis=0)
        raise BakeInputError(
            "object %r: UV map %r puts %.3g %% of PV face %d outside the 0..1 UV square (the PV "
            "faces' UVs span u %.3g..%.3g, v %.3g..%.3g); move them inside it (UDIM tiles are "
            "not baked)" % (name, uv_name, 100 * frags["outside_fraction_max"], f,
                            lo[0], hi[0], lo[1], hi[1]))
    zero = face_area <= 0
    if zero.any():
        raise BakeInputError("object %r: PV face %d has zero area"
                             % (name, int(pv_polys[np.flatnonzero(zero)[0]])))

    points = fragment_points(frags, vertices, tv, cross, area, uv_area * width * height,
                             poly_cell[tp], texel_size, max(width, height))
    pt_cell_value = points["cell_value"]
    covered = np.unique(points["texel"])
    group_texels = np.bincount(face_group[points["fragment_triangle"]], minlength=len(pv_polys))

    return ObjectPlan(
        name=name, uv_name=uv_name, width=width, height=height, covered=covered,
        positions=points["position"], normals=points["normal"], weights=points["weight"],
        sizes=points["size"], footprint_first=points["first_triangle"],
        footprint_triangles=points["triangles"], cell_values=pt_cell_value, texel=points["texel"],
        face_of_point=tp[points["triangle"]],
        fragment_face=tp[points["fragment_triangle"]], fragment_weight=points["fragment_weight"],
        pv_faces=pv_polys, face_area=face_area, face_cell=poly_cell[pv_polys],
        face_texels=group_texels, face_moment=face_moment, total_area=total_area,
        texel_size=texel_size,
        margin=int(margin), memory_needed=memory_needed)


def sliver_area(side):
    """Fragments below this (in texels) are rounding slivers: a UV edge that
    float32 rounding (2^-23 of the UV range, i.e. side * 2^-23 texels) puts
    just past a texel line makes a strip that thin.  Their samples would sit on
    the face's edge, where a wall's foot can hide the ray origin in the wall."""
    return max(1e-6, 8.0 * side * 2.0 ** -23)


# Fragments whose polygons are made at a time: the per-vertex arrays (world
# corners, fan triangles) exist for one chunk only, so planning costs about
# what its results weigh (docs/addon.md, "Memory").
FRAGMENT_CHUNK = 1 << 16


def fragment_points(frags, vertices, tri_verts, cross, world_area, uv_texels, tri_cell, texel_size,
                    side):
    """Sample points from fragments: the fragments of one texel that lie in one
    plane and one cell become one point whose footprint is their union (so a
    texel cut by a diagonal or a face edge is still one point, and a cell's
    extremes are texel values); a point's weight is the exact world area of its
    footprint.  Slivers (an edge a rounding error past a texel line) are not
    points: their area goes to the largest fragment of their triangle, so every
    triangle keeps exactly its own area."""
    ftri = frags["triangle"].astype(np.int64)
    first = frags["first_vertex"].astype(np.int64)
    nverts = np.diff(first)
    weight = frags["area_fraction"] * world_area[ftri]
    texel_area = frags["area_fraction"] * uv_texels[ftri]
    # the largest fragment of each triangle
    order = np.lexsort((texel_area, ftri))
    largest = np.full(len(world_area), -1, dtype=np.int64)
    largest[ftri[order]] = order
    del order
    sliver = (texel_area < sliver_area(side)) & (np.arange(len(ftri)) != largest[ftri])
    if sliver.any():
        np.add.at(weight, largest[ftri[sliver]], weight[sliver])
    kept = np.flatnonzero(~sliver & (weight > 0))      # zero-area triangles stand for no surface
    del sliver, texel_area, largest
    # group: texel, cell, plane (normal to ~1e-9), numbered in the order of
    # those keys (lexicographic, as np.unique over the rows would number them)
    unit = cross[ftri[kept]] / np.linalg.norm(cross[ftri[kept]], axis=1)[:, None]
    rounded = np.round(unit * 2.0 ** 30).astype(np.int64)
    columns = (frags["texel"][kept].astype(np.int64), tri_cell[ftri[kept]].astype(np.int64),
               rounded[:, 0], rounded[:, 1], rounded[:, 2])
    by_key = np.lexsort(columns[::-1])
    new_group = np.zeros(len(kept), dtype=bool)
    if len(kept):
        new_group[0] = True
        for col in columns:
            new_group[1:] |= col[by_key[1:]] != col[by_key[:-1]]
    group = np.empty(len(kept), dtype=np.int64)
    group[by_key] = np.cumsum(new_group) - 1
    del columns, rounded, by_key, new_group
    n = int(group.max()) + 1 if len(group) else 0
    w = weight[kept]
    gw = np.bincount(group, weights=w, minlength=n)
    normal = np.stack([np.bincount(group, weights=w * unit[:, k], minlength=n) for k in range(3)], 1)
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    del unit
    # per triangle: its first corner, its two edges from there, its longest edge
    corners = vertices[tri_verts]                                   # (T, 3, 3)
    spans = corners[:, 1:] - corners[:, :1]
    edges = np.stack([corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 1],
                      corners[:, 0] - corners[:, 2]], axis=1)
    tri_size = np.linalg.norm(edges, axis=2).max(axis=1)
    del edges
    # footprint triangles: each kept fragment fanned from its first vertex,
    # grouped by point (a point's fragments in their order): where each
    # fragment's fan starts in the output
    fan = nverts[kept] - 2
    by_point = np.argsort(group, kind="stable")
    counts = np.bincount(group, weights=fan, minlength=n).astype(np.int64)
    fan_start = np.empty(len(kept), dtype=np.int64)
    fan_start[by_point] = np.cumsum(fan[by_point]) - fan[by_point]
    del by_point
    triangles = np.empty((int(fan.sum()), 9))
    # world polygon vertices, relative to the triangle's first corner (the
    # rounding then scales with the triangle, not its distance from the
    # origin), one chunk of fragments at a time
    centroid = np.zeros((len(kept), 3))
    bary = frags["bary"]
    for a in range(0, len(kept), FRAGMENT_CHUNK):
        frag = kept[a:a + FRAGMENT_CHUNK]
        nv = nverts[frag]
        vertex = np.repeat(first[frag], nv) + (np.arange(int(nv.sum())) - np.repeat(np.cumsum(nv) - nv, nv))
        t = np.repeat(ftri[frag], nv)
        poly = corners[t, 0] + np.einsum("vk,vkc->vc", bary[vertex, 1:], spans[t])
        local = np.repeat(np.arange(len(frag)), nv)
        np.add.at(centroid, a + local, poly)
        f_fan = fan[a:a + len(frag)]
        tfrag = np.repeat(np.arange(len(frag)), f_fan)
        k = np.arange(len(tfrag)) - np.repeat(np.cumsum(f_fan) - f_fan, f_fan) + 1
        base = (np.cumsum(nv) - nv)[tfrag]
        dest = fan_start[a + tfrag] + k - 1
        triangles[dest, 0:3] = poly[base]
        triangles[dest, 3:6] = poly[base + k]
        triangles[dest, 6:9] = poly[base + k + 1]
    centroid /= np.maximum(nverts[kept], 1)[:, None]
    position = np.stack([np.bincount(group, weights=w * centroid[:, k], minlength=n)
                         for k in range(3)], 1) / gw[:, None]
    del centroid
    size = np.zeros(n)
    np.maximum.at(size, group, tri_size[ftri[kept]])
    size = np.where(size > 0, size, texel_size)
    big = np.zeros(n, dtype=np.int64)   # the largest fragment of each point names its triangle
    o = np.lexsort((w, group))
    big[group[o]] = kept[o]
    return {
        "weight": gw, "normal": normal, "position": position, "size": size,
        "texel": frags["texel"][big].astype(np.int64),
        "cell_value": tri_cell[ftri[big]], "triangle": ftri[big],
        "first_triangle": np.concatenate([[0], np.cumsum(counts)]).astype(np.uint64),
        "triangles": triangles,
        "fragment_triangle": ftri[kept], "fragment_weight": w,
    }


def assemble_points(plans, release_job_inputs=False):
    """Concatenates the points of several objects; cells are numbered globally
    over (object, pv_cell value).  Returns (arrays dict, cell keys list).
    release_job_inputs: each plan's arrays that only the job needs are freed
    as soon as they are concatenated (ObjectPlan.release_job_inputs), so
    that they do not exist twice."""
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
    if not plans:
        return None, keys

    def cat(attr):  # one object: its arrays as they are (the job copies them)
        joined = getattr(plans[0], attr) if len(plans) == 1 else np.concatenate([getattr(p, attr) for p in plans])
        if release_job_inputs and attr in ObjectPlan.JOB_INPUTS:
            for p in plans:
                setattr(p, attr, None)
        return joined
    arrays = {"weights": cat("weights"), "cells": np.concatenate(cells).astype(np.uint32)}
    # footprint offsets run on over the objects; texel groups are global too
    firsts, groups, vertex_base, texel_base = [np.zeros(1, dtype=np.uint64)], [], 0, 0
    for p in plans:
        firsts.append(p.footprint_first[1:] + np.uint64(vertex_base))
        vertex_base += int(p.footprint_first[-1])
        groups.append(p.texel + texel_base)
        texel_base += p.width * p.height
    arrays["footprint_first"] = np.concatenate(firsts)
    arrays["texel_groups"] = np.concatenate(groups)
    if release_job_inputs:
        for p in plans:
            p.footprint_first = None
    for attr in ("positions", "normals", "sizes", "footprint_triangles"):
        arrays[attr] = cat(attr)
    if release_job_inputs:
        for p in plans:
            p.release_job_inputs()
    return arrays, keys


def _cell_faces(plans, keys):
    """(global cell index, plan, mask of the plan's PV faces in that cell)."""
    index = {k: i for i, k in enumerate(keys)}
    for p in plans:
        for v in np.unique(p.face_cell):
            yield index[(p.name, int(v))], p, p.face_cell == v


def cell_geometry(plans, keys):
    """Faces and world area per global cell (from the faces, not the texels)."""
    faces = np.zeros(len(keys), dtype=np.int64)
    area = np.zeros(len(keys))
    for i, p, sel in _cell_faces(plans, keys):
        faces[i] = int(sel.sum())
        area[i] = float(p.face_area[sel].sum())
    return faces, area


def cell_centres(plans, keys):
    """Area centroid (world) of each global cell: where its label is drawn."""
    moment = np.zeros((len(keys), 3))
    _, area = cell_geometry(plans, keys)
    for i, p, sel in _cell_faces(plans, keys):
        moment[i] = p.face_moment[sel].sum(axis=0)
    return moment / np.maximum(area, 1e-300)[:, None]


def texel_image(plan, values, fill=0.0):
    """Per-point (fragment) values -> (H, W, 4) float32 RGBA image: each texel
    the area mean of its fragments (a box filter over the PV surface it
    covers), A = 1 where written, dilated by plan.margin texels."""
    h, w = plan.height, plan.width
    img = np.zeros((h * w, 4), dtype=np.float32)
    img[:, :3] = fill
    values = np.asarray(values, dtype=np.float64)
    area = np.bincount(plan.texel, weights=plan.weights, minlength=h * w)
    total = np.bincount(plan.texel, weights=plan.weights * values, minlength=h * w)
    mask = np.zeros(h * w, dtype=bool)
    mask[plan.texel] = True
    t = np.flatnonzero(mask)
    img[t, :3] = (total[t] / area[t])[:, None]
    img[mask, 3] = 1.0
    written = mask.reshape(h, w).copy()
    img = np.ascontiguousarray(img.reshape(h, w, 4))
    if plan.margin > 0:
        img, _ = engine.dilate(img, written, plan.margin)
    return img, written
