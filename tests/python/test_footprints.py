"""Texel footprints (issue 7): every point of a PV surface is counted exactly
once whatever the texel grid, and a cell mean is an unbiased estimate of the
cell's true area mean at any texel size, coarse or fine, aligned with the
faces or not.  Closed forms: Hottel's parallel squares (DESIGN.md 5.2) and a
horizontal strip beside a long wall, with the wall's sun shadow line crossing
the cell (5.3 with a beam).  Runs without Blender (numpy + the library)."""
import math
import os
import sys

import numpy as np
import pytest

from pvacc.core import engine, geometry, quality

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
                                "bench"))
import calibration  # noqa: E402  (the closed-form view factors of the calibration bench)


# ------------------------------------------------------------------ layouts

def quad_mesh(xs, ys, flip_diagonal=False):
    """A flat grid of quads with lines at xs, ys (z = 0), each quad split into
    two triangles along one diagonal or the other."""
    X, Y = np.meshgrid(xs, ys)
    verts = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], 1)
    idx = np.arange(X.size).reshape(len(ys), len(xs))
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    if flip_diagonal:
        tris = np.concatenate([np.stack([a, b, d], 1), np.stack([b, c, d], 1)])
    else:
        tris = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    nq = len(a)
    poly = np.concatenate([np.arange(nq), np.arange(nq)])
    loops = np.arange(3 * len(tris)).reshape(-1, 3)
    return verts, tris, loops, poly, nq


def uv_of(verts, tris, transform):
    """Per-loop UVs: transform((N, 2) world xy) -> (N, 2) uv."""
    return transform(verts[tris.ravel(), :2])


def plan_with_coverage(verts, tris, loops, poly, cells, uv, texel):
    plan = geometry.plan_object("P", verts, tris, loops, poly, cells, uv, "UVMap", texel, margin=0)
    # the UV area of each fragment, in texels: its share of its triangle's UV area
    # (in float32, as the library receives them)
    uv_tris = np.asarray(uv, dtype=np.float32).astype(np.float64).reshape(-1, 2)[
        loops[np.flatnonzero(cells[poly] > 0)]]
    frags = engine.fragments(plan.width, plan.height, uv_tris)
    tri_uv = geometry.uv_triangle_areas(uv_tris) * plan.width * plan.height
    cover = np.bincount(frags["texel"].astype(np.int64),
                        weights=frags["area_fraction"] * tri_uv[frags["triangle"]],
                        minlength=plan.width * plan.height)
    return plan, cover


LAYOUTS = {
    # name: (xs, ys, flip, uv transform of world xy in [0, 1]^2, texel size)
    "diagonal a": (np.linspace(0, 1, 11), np.linspace(0, 1, 11), False, lambda p: p, 0.02),
    "diagonal b": (np.linspace(0, 1, 11), np.linspace(0, 1, 11), True, lambda p: p, 0.02),
    # 50 x 50 faces on a 50 x 50 texel grid: every face edge on a texel edge
    "texel-aligned 50x50": (np.linspace(0, 1, 51), np.linspace(0, 1, 51), False, lambda p: p, 0.02),
    # texel centres exactly on face edges and diagonals
    "centres on edges": (np.linspace(0, 1, 11), np.linspace(0, 1, 11), False,
                         lambda p: p * 0.98 + 0.01, 0.02),
    "rotated 30 deg": (np.linspace(0, 1, 7), np.linspace(0, 1, 5), False,
                       lambda p: 0.5 + 0.6 * (p - 0.5) @ np.array([[math.cos(0.52), math.sin(0.52)],
                                                                  [-math.sin(0.52), math.cos(0.52)]]), 0.013),
    "mirrored": (np.linspace(0, 1, 6), np.linspace(0, 1, 6), False,
                 lambda p: np.stack([0.9 - 0.8 * p[:, 0], 0.1 + 0.8 * p[:, 1]], 1), 0.017),
    # a 1 x 1 m face mapped to 0.25 x 0.9 of the image
    "non-uniform scale": (np.array([0.0, 1.0]), np.array([0.0, 1.0]), False,
                          lambda p: np.stack([0.05 + 0.25 * p[:, 0], 0.05 + 0.9 * p[:, 1]], 1), 0.01),
    "coarse 2 m texels": (np.linspace(0, 1, 9), np.linspace(0, 1, 9), True, lambda p: p, 2.0),
}


@pytest.mark.parametrize("name", sorted(LAYOUTS))
def test_every_square_metre_counted_once(name):
    xs, ys, flip, transform, texel = LAYOUTS[name]
    verts, tris, loops, poly, nq = quad_mesh(xs, ys, flip)
    cells = np.ones(nq, dtype=np.int64)
    cells[: nq // 3] = 2                      # two cells, so a cell border runs through texels
    uv = uv_of(verts, tris, transform)
    plan, cover = plan_with_coverage(verts, tris, loops, poly, cells, uv, texel)
    face_area = (np.diff(xs)[None, :] * np.diff(ys)[:, None]).ravel()
    for c in (1, 2):
        exact = face_area[cells == c].sum()
        assert plan.weights[plan.cell_values == c].sum() == pytest.approx(exact, rel=1e-9)
    # per face as well: no face steals area from its neighbour
    per_face = np.bincount(plan.fragment_face, weights=plan.fragment_weight, minlength=nq)
    assert np.allclose(per_face, face_area, rtol=1e-9)
    # no texel is covered more than once, and every texel wholly inside the
    # island is covered exactly once
    assert cover.max() <= 1 + 1e-9
    full = cover > 1 - 1e-9
    assert full.sum() >= 0.5 * (cover > 0).sum() or texel >= 1.0


def test_islands_that_touch_share_texels_without_double_counting():
    """Two faces whose UV islands touch along a line through texel centres:
    the texels on that line are shared by area, not claimed twice."""
    verts, tris, loops, poly, nq = quad_mesh(np.array([0.0, 0.5, 1.0]), np.array([0.0, 1.0]))
    uv = uv_of(verts, tris, lambda p: p)
    # the right face's island is the left one moved: they touch at u = 0.5
    cells = np.array([1, 2])
    plan, cover = plan_with_coverage(verts, tris, loops, poly, cells, uv, 1 / 21)
    assert plan.width == 21       # u = 0.5 is the centre line of texel column 10
    assert cover.max() <= 1 + 1e-9
    col10 = plan.texel % plan.width == 10
    assert set(np.unique(plan.cell_values[col10])) == {1, 2}
    for c in (1, 2):
        assert plan.weights[plan.cell_values == c].sum() == pytest.approx(0.5, rel=1e-12)


def test_fragments_tile_each_triangle():
    rng = np.random.default_rng(3)
    uv = rng.uniform(0.02, 0.98, size=(200, 3, 2))
    frags = engine.fragments(37, 23, uv)
    total = np.bincount(frags["triangle"], weights=frags["area_fraction"], minlength=200)
    assert np.allclose(total, 1.0, atol=1e-9)
    assert frags["outside_fraction_max"] < 1e-9
    # the polygons' own areas agree with area_fraction
    first = frags["first_vertex"].astype(np.int64)
    k = 17
    b = frags["bary"][first[k]:first[k + 1]]
    t = uv[frags["triangle"][k]]
    p = b @ t
    x, y = p[:, 0] * 37, p[:, 1] * 23
    a = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    tri = 0.5 * abs(np.cross(t[1] - t[0], t[2] - t[0])) * 37 * 23
    assert a / tri == pytest.approx(frags["area_fraction"][k], rel=1e-9)


def test_uvs_outside_the_image_are_refused():
    verts, tris, loops, poly, nq = quad_mesh(np.array([0.0, 1.0]), np.array([0.0, 1.0]))
    uv = uv_of(verts, tris, lambda p: p + np.array([2.0, 0.0]))
    with pytest.raises(geometry.BakeInputError, match=r"'P'.*outside the 0\.\.1 UV square.*UDIM"):
        geometry.plan_object("P", verts, tris, loops, poly, np.ones(nq, dtype=np.int64), uv, "UVMap", 0.1)


def test_point_targets_meet_the_texel_target_on_the_texel_value():
    """Two halves of one texel may each be noisier than the texel target, as
    long as their area mean meets it."""
    w = np.array([0.5, 0.5, 1.0])
    groups = np.array([7, 7, 8])
    t = quality.point_targets(w, np.zeros(3, dtype=np.int64), 1, 0.01, 1.0, texel_groups=groups)
    assert t[0] == pytest.approx(0.01 * math.sqrt(2)) and t[2] == pytest.approx(0.01)
    texel_sigma = math.sqrt(0.25 * t[0] ** 2 + 0.25 * t[1] ** 2)
    assert texel_sigma == pytest.approx(0.01)


# ---------------------------------------------------------- closed forms

def hottel_parallel(a, b, c):
    """View factor between directly opposed parallel a x b rectangles at c."""
    return calibration.parallel_rectangles_view_factor(a, b, c)


def point_vf(x, y, c):
    """Floor point (x, y) in [0, 1]^2 of a 1 x 1 x c well: view factor to its opening."""
    return calibration.point_view_factor(x, y, c)


def gauss_mean(f, x0, x1, y0, y1, n=24):
    g, w = np.polynomial.legendre.leggauss(n)
    xs, ys = x0 + (x1 - x0) * (g + 1) / 2, y0 + (y1 - y0) * (g + 1) / 2
    return sum(wi * wj * f(xi, yj) for xi, wi in zip(xs, w) for yj, wj in zip(ys, w)) / 4


@pytest.fixture(scope="module")
def ctx():
    return engine.Context()


def bake(ctx, scene, sky, plan, samples, seed, cell_count=None):
    arrays, keys = geometry.assemble_points([plan])
    settings = engine.Settings(samples=samples, seed=seed)
    job = engine.Job(ctx, scene, sky, arrays["positions"], arrays["normals"], arrays["weights"],
                     arrays["cells"], len(keys), arrays["sizes"], settings)
    job.set_point_footprints(arrays["footprint_first"], arrays["footprint_triangles"])
    job.run()
    cells = job.cell_results()
    job.close()
    return {k[1]: c for k, c in zip(keys, cells)}


def test_hottel_closed_form_agrees_with_quadrature():
    # the reference itself, checked two ways (DESIGN.md: 0.199825 for a = b = c = 1)
    assert hottel_parallel(1, 1, 1) == pytest.approx(0.199825, abs=1e-6)
    assert gauss_mean(lambda x, y: point_vf(x, y, 0.25), 0, 1, 0, 1, n=64) == \
        pytest.approx(hottel_parallel(1, 1, 0.25), abs=2e-5)


@pytest.fixture(scope="module")
def well(ctx):
    """A black 1 x 1 x 0.25 m well; its floor in z = 0, x, y in [-0.5, 0.5]."""
    s = engine.Scene(ctx)
    h = 0.25
    v = np.array([[-.5, -.5, 0], [.5, -.5, 0], [.5, .5, 0], [-.5, .5, 0],
                  [-.5, -.5, h], [.5, -.5, h], [.5, .5, h], [-.5, .5, h]], dtype=np.float32)
    walls = np.array([[0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6],
                      [3, 0, 4], [3, 4, 7]], dtype=np.uint32)
    s.add_instance(s.add_mesh("walls", v, walls))
    s.commit()
    return s


# texel sizes above an eighth of the object give the add-on's smallest image
# (8 x 8); the image side is forced to show texels as large as the cell
@pytest.mark.parametrize("texel,side", [(0.02, None), (0.025, None), (0.01, None), (1 / 3, 3),
                                        (2.0, 1)])
def test_well_floor_cells_unbiased_at_every_texel_size(ctx, well, texel, side):
    """Issue 7's case: the floor of the well with a 0.02 x 0.02 m centre face
    as a second cell.  At 0.02 m texels the texel centres lie on the centre
    face's edges (the old midpoint rule read 0.6370 for 0.6320)."""
    depth = 0.25
    e = 0.01
    lines = np.array([-0.5, -e, e, 0.5])
    verts, tris, loops, poly, nq = quad_mesh(lines, lines)
    cells = np.ones(nq, dtype=np.int64)
    cells[4] = 2                                   # the centre quad
    uv = uv_of(verts, tris, lambda p: p + 0.5)
    plan = geometry.plan_object("Floor", verts, tris, loops, poly, cells, uv, "UVMap", texel, margin=0,
                                side=side)
    centre = gauss_mean(lambda x, y: point_vf(x + 0.5, y + 0.5, depth), -e, e, -e, e)
    total = hottel_parallel(1, 1, depth)
    exact = {2: centre, 1: (total - centre * (2 * e) ** 2) / (1 - (2 * e) ** 2)}
    sky = engine.Sky(ctx, "uniform")
    samples = 1024 if texel >= 0.3 else 128
    res = bake(ctx, well, sky, plan, samples, seed=7)
    for c in (1, 2):
        r = res[c]
        z = (r["acc_mean"] - exact[c]) / r["acc_mean_stderr"]
        print("texel %.4g cell %d: %.5f +- %.5f, exact %.5f (%+.2f sigma), %d points"
              % (texel, c, r["acc_mean"], r["acc_mean_stderr"], exact[c], z, r["point_count"]))
        assert abs(z) <= 4
        assert r["acc_mean_stderr"] < 0.01
    assert res[1]["weight"] == pytest.approx(1 - (2 * e) ** 2, rel=1e-9)


def wall_scene(ctx):
    """A long wall (height 1 m along y = 0), sun 30 deg high in the south with
    DNI = 3 DHI, and a 1 x 1 m horizontal strip y in [1.2, 2.2] north of it,
    which the wall's shadow line (y = 1.732 m) crosses.  Returns the scene,
    the sky, the strip's layout and band(a, b): the exact mean Acc over
    y in [a, b] - the diffuse part of DESIGN.md 5.3 integrated over y, plus the
    beam over the disc times each disc direction's lit share."""
    h, y0, y1, alt, ratio = 1.0, 1.2, 2.2, math.radians(30), 3.0
    scene = engine.Scene(ctx)
    L = 2000.0
    v = np.array([[-L, 0, 0], [L, 0, 0], [L, 0, h], [-L, 0, h]], dtype=np.float32)
    scene.add_instance(scene.add_mesh("wall", v, np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32)))
    scene.commit()
    sky = engine.Sky(ctx, "uniform", sun_altitude=30.0, sun_azimuth=180.0, sun_beam_ratio=ratio)
    verts, tris, loops, poly, nq = quad_mesh(np.linspace(-0.5, 0.5, 3), np.linspace(y0, y1, 3))
    uv = uv_of(verts, tris, lambda p: np.stack([p[:, 0] + 0.5, p[:, 1] - y0], 1))
    d = calibration.disc_directions(alt, math.radians(180.0))
    dni = ratio * math.pi       # uniform dome L = 1: DHI = pi
    reference = math.pi + dni * np.mean(d[:, 2])

    def band(a, b):
        diffuse = math.pi * (0.5 + (math.hypot(b, h) - math.hypot(a, h)) / (2 * (b - a)))
        lit = np.clip((b - h * (-d[:, 1]) / d[:, 2]) / (b - a), 0, 1)   # shadow line per disc direction
        return (diffuse + dni * np.mean(d[:, 2] * lit)) / reference

    layout = (verts, tris, loops, poly, np.ones(nq, dtype=np.int64), uv)
    return scene, sky, layout, band


@pytest.mark.parametrize("side", [1, 3, 8])
def test_cell_crossed_by_a_wall_shadow_edge(ctx, side):
    """The wall_scene strip at coarse texels: the cell mean within 4 sigma of
    its exact value, the maximum within what the geometry allows."""
    scene, sky, layout, band = wall_scene(ctx)
    plan = geometry.plan_object("Strip", *layout[:5], layout[5], "UVMap", 1.0 / side, margin=0, side=side)
    exact = band(1.2, 2.2)
    res = bake(ctx, scene, sky, plan, 1024, seed=11)[1]
    z = (res["acc_mean"] - exact) / res["acc_mean_stderr"]
    print("%d x %d texels: %.5f +- %.5f, exact %.5f (%+.2f sigma)"
          % (side, side, res["acc_mean"], res["acc_mean_stderr"], exact, z))
    assert abs(z) <= 4
    # the extremes stay within what the geometry allows: the farthest row at most
    assert res["acc_max"] <= sky.open_accessibility((0, 0, 1)) + 1e-12
    assert res["acc_max"] <= band(2.2 - 1e-9, 2.2) + 4 * res["acc_max_stderr"]
