"""Numerical stability at the extremes (issue 4, item 5): the same fixtures at
1e-3 and 1e4 scale and 1e6 m from the origin, every CIE sky type with the sun
from the horizon to the zenith, coplanar duplicates and a cover glass just
above the PV face, texel sizes from a tenth of the smallest face to larger than
the whole object, and 1 sample per texel.  Every check compares finite results
with a unit-scale (or closed-form) case within the reported error bars:
|a - b| <= 4 sqrt(sa^2 + sb^2) (+ a discretisation budget where one is stated)."""
import math

import bpy
import numpy as np
import pytest
from mathutils import Matrix, Vector

from conftest import open_fixture
from test_bake import hottel_opposed_rectangles, point_factor
from pvacc.blender import bake
from pvacc.core.options import BakeOptions

K = 4.0   # error bars: |a - b| <= K * combined sigma


def combined(a, b):
    return math.sqrt(a["acc_mean_stderr"] ** 2 + b["acc_mean_stderr"] ** 2)


def run_points(opts):
    """A bake through gather/BakeRun: (report, prepared, point results)."""
    opts.validate()
    prepared = bake.gather(bpy.context, opts)
    run = bake.BakeRun(prepared, opts)
    try:
        run.start()
        run.wait()
        report, _ = run.results()
        pts = run.job.point_results()
    finally:
        run.close()
    return report, prepared, pts


def assert_finite(report, pts=None):
    for c in report["cells"]:
        for k in ("acc_mean", "acc_mean_stderr", "acc_min", "acc_max", "sf_mean"):
            assert math.isfinite(c[k]), (c["object"], c["cell"], k, c[k])
        assert c["acc_min"] >= 0.0 and c["acc_mean_stderr"] >= 0.0
    if pts is not None:
        for k in ("acc", "acc_stderr", "sf"):
            assert np.isfinite(pts[k]).all(), k
        assert (pts["acc"] >= 0).all() and (pts["acc_stderr"] >= 0).all()


def cells_by_key(report):
    return {(c["object"], c["cell"]): c for c in report["cells"]}


def transform_scene(m):
    """Applies the world-space transform m to every root object."""
    for ob in bpy.data.objects:
        if ob.parent is None:
            ob.matrix_world = m @ ob.matrix_world
    bpy.context.view_layer.update()


def scale_data(s):
    """Scales the mesh data (object space) and the objects' locations by s."""
    for me in bpy.data.meshes:
        co = np.empty(len(me.vertices) * 3, np.float32)
        me.vertices.foreach_get("co", co)
        me.vertices.foreach_set("co", co * np.float32(s))
        me.update()
    for ob in bpy.data.objects:
        if ob.parent is None:
            ob.location = ob.location * s
    bpy.context.view_layer.update()


def add_plate(name, size, z, cell=0, centre=(0.0, 0.0)):
    """A horizontal square (one quad, front face up), optionally a PV cell."""
    h = size / 2
    cx, cy = centre
    verts = [(cx - h, cy - h, z), (cx + h, cy - h, z), (cx + h, cy + h, z), (cx - h, cy + h, z)]
    return add_quad(name, verts, cell)


def add_quad(name, verts, cell=0):
    me = bpy.data.meshes.new(name)
    me.from_pydata([tuple(v) for v in verts], [], [(0, 1, 2, 3)])
    me.update()
    if cell:
        attr = me.attributes.new("pv_cell", 'INT', 'FACE')
        attr.data.foreach_set("value", np.array([cell], np.int32))
        layer = me.uv_layers.new(name="UVMap")
        layer.data.foreach_set("uv", np.array([0, 0, 1, 0, 1, 1, 0, 1], np.float32))
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    bpy.context.view_layer.update()
    return ob


# ------------------------------------------------ scale and distance from the origin

# fixture -> (texel size at unit scale, samples); coarse texels keep this cheap
SCALE_FIXTURES = {"well": (1.0 / 32, 128), "curved": (0.004, 128),
                  "calculator": (0.001, 128), "dwelling": (0.25, 64)}
TRANSFORMS = {
    "scale 1e-3": (Matrix.Diagonal((1e-3, 1e-3, 1e-3, 1.0)), 1e-3),
    "scale 1e4": (Matrix.Diagonal((1e4, 1e4, 1e4, 1.0)), 1e4),
    # every object location of these fixtures stays exact in Blender's float32
    # matrices at 1e6 m (multiples of 1/16 m) or the object stands alone
    "moved 1e6 m": (Matrix.Translation(Vector((1e6, -1e6, 1e6))), 1.0),
    "data 1e-3": ("data", 1e-3),
    "data 1e4": ("data", 1e4),
}
# The calculator's keys sit at millimetre offsets that Blender's float32 object
# matrices cannot hold 1e6 m from the origin (1/16 m steps there): not a pvacc limit.
SCALE_CASES = [(f, t) for f in SCALE_FIXTURES for t in TRANSFORMS
               if not (f == "calculator" and t == "moved 1e6 m")]

_unit_cache = {}


def _unit_case(fixture):
    if fixture not in _unit_cache:
        open_fixture(fixture)
        texel, samples = SCALE_FIXTURES[fixture]
        _unit_cache[fixture] = run_points(BakeOptions(samples=samples, texel_size=texel, seed=5))
    return _unit_cache[fixture]


@pytest.mark.parametrize("fixture, case", SCALE_CASES)
def test_scale_and_distance_from_origin(fixture, case):
    unit, unit_prep, unit_pts = _unit_case(fixture)
    m, s = TRANSFORMS[case]
    open_fixture(fixture)
    if m == "data":
        scale_data(s)
    else:
        transform_scene(m)
    texel, samples = SCALE_FIXTURES[fixture]
    report, prep, pts = run_points(BakeOptions(samples=samples, texel_size=texel * s, seed=5))
    assert_finite(report, pts)
    assert report["modelled"]["texels_traced"] == unit["modelled"]["texels_traced"]
    assert report["modelled"]["objects_included"] == unit["modelled"]["objects_included"]
    a, b = cells_by_key(unit), cells_by_key(report)
    assert a.keys() == b.keys()
    worst = 0.0
    for key, ca in a.items():
        cb = b[key]
        assert cb["area"] == pytest.approx(ca["area"] * s * s, rel=1e-5)
        assert cb["faces"] == ca["faces"]
        sig = combined(ca, cb)
        assert sig > 0 or ca["acc_min"] == ca["acc_max"], key
        d = abs(cb["acc_mean"] - ca["acc_mean"])
        assert d <= K * sig + 1e-12, (key, ca["acc_mean"], cb["acc_mean"], sig)
        worst = max(worst, d / sig if sig else 0.0)
    # pointwise: no texel loses (false hits) or gains light beyond its own error bars
    dp = np.abs(pts["acc"] - unit_pts["acc"])
    sp = np.hypot(pts["acc_stderr"], unit_pts["acc_stderr"])
    bad = dp > K * sp + 1e-9
    print("%s %s: worst cell |d|/sigma %.3g, max texel |d| %.3g, %d texels beyond %g sigma"
          % (fixture, case, worst, dp.max(), bad.sum(), K))
    assert bad.sum() <= max(1, len(dp) // 1000), (bad.sum(), dp.max())


# ------------------------------------------------------------------ CIE skies

ALTITUDES = (0.0, 1.0, 45.0, 89.0, 90.0)


@pytest.mark.once
def test_cie_skies_every_type_and_sun_altitude():
    """75 skies on one small scene: the well (a shaded cell) and an open
    horizontal plate above everything; 16 samples against 1024."""
    open_fixture("well")
    add_plate("OpenPlate", 0.5, 1.5, cell=1, centre=(3.0, 0.5))
    prepared = bake.gather(bpy.context, BakeOptions(texel_size=1.0 / 8).validate())
    lo_z, hi_z, n = [], [], 0
    for cie in range(1, 16):
        for alt in ALTITUDES:
            res = {}
            for label, samples in (("low", 16), ("high", 1024)):
                opts = BakeOptions(sky="cie:%d" % cie, sun_altitude=alt, sun_azimuth=160.0,
                                   samples=samples, texel_size=1.0 / 8, seed=11).validate()
                run = bake.BakeRun(prepared, opts)
                try:
                    run.start()
                    run.wait()
                    report, _ = run.results()
                    pts = run.job.point_results()
                finally:
                    run.close()
                assert_finite(report, pts)
                res[label] = cells_by_key(report)
            for label in res:
                plate = res[label][("OpenPlate", 1)]
                # an unobstructed horizontal face: Acc = 1 (E_ref is its irradiance)
                z = abs(plate["acc_mean"] - 1.0)
                assert z <= K * plate["acc_mean_stderr"] + 1e-9, (cie, alt, label, plate)
                lo_z.append(z / max(plate["acc_mean_stderr"], 1e-300))
            a, b = res["low"][("WellCell", 1)], res["high"][("WellCell", 1)]
            assert a["acc_mean_stderr"] > 0 and b["acc_mean_stderr"] > 0
            assert 0 < a["acc_mean"] < 1 and 0 < b["acc_mean"] < 1
            zz = abs(a["acc_mean"] - b["acc_mean"]) / combined(a, b)
            assert zz <= K, (cie, alt, a["acc_mean"], b["acc_mean"], combined(a, b))
            hi_z.append(zz)
            n += 1
    assert n == 75
    print("CIE 1-15 x %s: open plate max |Acc-1|/sigma %.3g, well low-vs-high max z %.3g, "
          "mean z %.3g" % (ALTITUDES, max(lo_z), max(hi_z), float(np.mean(hi_z))))


@pytest.mark.parametrize("alt", ALTITUDES)
def test_sun_beam_at_every_altitude(alt):
    """With the beam on (CIE 12 and the uniform-independent CIE 1): still finite,
    the open plate still at Acc = 1 within its error bars."""
    open_fixture("well")
    add_plate("OpenPlate", 0.5, 1.5, cell=1, centre=(3.0, 0.5))
    for cie in (1, 12):
        report, _, pts = run_points(BakeOptions(sky="cie:%d" % cie, sun_altitude=alt,
                                                sun_azimuth=200.0, sun_beam=True,
                                                sun_beam_ratio=5.0, samples=64,
                                                texel_size=1.0 / 8, seed=2))
        assert_finite(report, pts)
        plate = cells_by_key(report)[("OpenPlate", 1)]
        assert abs(plate["acc_mean"] - 1.0) <= K * plate["acc_mean_stderr"] + 1e-9, (cie, alt, plate)
        assert report["rays"]["sun_rays"] > 0


# ----------------------------------------------- coplanar duplicate, cover glass

def _well_reference(**kw):
    return run_points(BakeOptions(samples=256, texel_size=1.0 / 32, seed=9, **kw))


@pytest.mark.parametrize("where", ["origin", "1e6 m"])
def test_coplanar_duplicate_face_does_not_shade(where):
    """A separate occluder object with a face identical to the PV face (both
    orientations), in the well and on an open plate: nothing changes."""
    results = {}
    for dup in (None, "same", "flipped"):
        open_fixture("well")
        add_plate("OpenPlate", 1.0, 1.5, cell=1, centre=(3.5, 0.5))
        if dup:
            for src in ("WellCell", "OpenPlate"):
                v = [tuple(bpy.data.objects[src].matrix_world @ x.co)
                     for x in bpy.data.objects[src].data.vertices]
                add_quad("Dup" + src, v if dup == "same" else v[::-1])
        if where == "1e6 m":
            transform_scene(Matrix.Translation(Vector((1e6, 1e6, 1e6))))
        results[dup] = _well_reference()
    base, _, base_pts = results[None]
    for dup in ("same", "flipped"):
        report, _, pts = results[dup]
        assert_finite(report, pts)
        assert {"DupWellCell", "DupOpenPlate"} <= set(report["modelled"]["objects_included"])
        a, b = cells_by_key(base), cells_by_key(report)
        for key in a:
            assert abs(a[key]["acc_mean"] - b[key]["acc_mean"]) <= K * combined(a[key], b[key]) + 1e-12
        # the open plate stays open: Acc = 1 at every texel (any false hit shows)
        plate = b[("OpenPlate", 1)]
        assert plate["acc_min"] == pytest.approx(1.0, abs=1e-9), (dup, where, plate)
        dp = np.abs(pts["acc"] - base_pts["acc"])
        assert (dp <= K * np.hypot(pts["acc_stderr"], base_pts["acc_stderr"]) + 1e-9).all(), dp.max()
        print("coplanar %s at %s: well %.6f vs %.6f, max texel |d| %.3g"
              % (dup, where, b[("WellCell", 1)]["acc_mean"], a[("WellCell", 1)]["acc_mean"], dp.max()))


@pytest.mark.parametrize("how", ["option", "object property"])
def test_excluded_cover_glass_changes_nothing(how):
    """A cover glass 0.1 mm above the PV face: excluded by the user, Acc is as
    without it; not excluded, it blocks nearly all light (so the exclusion is
    what keeps Acc)."""
    open_fixture("well")
    without, _, without_pts = _well_reference()
    for gap in (1e-4,):
        open_fixture("well")
        add_plate("CoverGlass", 1.0, gap, cell=0, centre=(0.5, 0.5))
        blocked, _, _ = _well_reference()
        if how == "option":
            kept, _, kept_pts = _well_reference(excluded=["CoverGlass"])
        else:
            bpy.data.objects["CoverGlass"].pvacc.exclude = True
            kept, _, kept_pts = _well_reference()
        assert kept["modelled"]["objects_excluded"] == ["CoverGlass"]
        assert "CoverGlass" in blocked["modelled"]["objects_included"]
        a, b, c = without["cells"][0], kept["cells"][0], blocked["cells"][0]
        assert_finite(kept, kept_pts)
        assert abs(a["acc_mean"] - b["acc_mean"]) <= K * combined(a, b) + 1e-12
        assert np.array_equal(kept_pts["acc"], without_pts["acc"]) or \
            (np.abs(kept_pts["acc"] - without_pts["acc"]) <=
             K * np.hypot(kept_pts["acc_stderr"], without_pts["acc_stderr"]) + 1e-9).all()
        # the glass itself, if it were an occluder: almost no light reaches the cell
        assert c["acc_mean"] < 0.01 and c["acc_max"] < 0.05, c
        print("cover glass %g m (%s): without %.6f, excluded %.6f, as occluder %.3g"
              % (gap, how, a["acc_mean"], b["acc_mean"], c["acc_mean"]))


# ----------------------------------------------------------------- texel sizes

def test_texel_sizes_curved_element():
    """Flat facets of a convex element: every facet's Acc is (1 + cos beta)/2,
    so the area-weighted cell mean is exact whatever the texel size - as long as
    every facet (even one smaller than a texel) is counted with its area."""
    open_fixture("curved")
    me = bpy.data.objects["CurvedPV"].data
    widths = [min((me.vertices[a].co - me.vertices[b].co).length
                  for a, b in zip(p.vertices, list(p.vertices[1:]) + [p.vertices[0]]))
              for p in me.polygons]
    smallest = min(widths)
    whole = max(bpy.data.objects["CurvedPV"].dimensions)
    sizes = [smallest / 10, smallest / 3, smallest, 3 * smallest, whole, 10 * whole]
    means = {}
    for texel in sizes:
        report, prep, pts = run_points(BakeOptions(samples=256, texel_size=texel, seed=4))
        assert_finite(report, pts)
        plan = prep.plans[0]
        # every PV face has sample points, and weights add up to its area
        assert set(np.unique(plan.face_of_point)) == set(plan.pv_faces)
        w = np.bincount(np.searchsorted(plan.pv_faces, plan.face_of_point),
                        weights=plan.weights, minlength=len(plan.pv_faces))
        assert np.allclose(w, plan.face_area, rtol=1e-9)
        exact_pt = (1 + plan.normals[:, 2]) / 2
        for row in report["cells"]:
            sel = plan.cell_values == row["cell"]
            exact = float(np.sum(plan.weights[sel] * exact_pt[sel]) / plan.weights[sel].sum())
            assert abs(row["acc_mean"] - exact) <= K * row["acc_mean_stderr"] + 1e-12, \
                (texel, row["cell"], row["acc_mean"], exact, row["acc_mean_stderr"])
            means[(texel, row["cell"])] = row
        if texel >= 3 * smallest:     # facets narrower than a texel get their own points
            assert report["modelled"]["extra_points"] > 0
        print("texel %.4g m: %dx%d image, %d texels + %d extra points, cells %s"
              % (texel, plan.width, plan.height, report["modelled"]["texels_traced"],
                 report["modelled"]["extra_points"],
                 ", ".join("%.5f+-%.5f" % (r["acc_mean"], r["acc_mean_stderr"])
                           for r in report["cells"])))
    # against the unit case (the fixture's own texel size)
    unit, _, _ = run_points(BakeOptions(samples=256, texel_size=bpy.context.scene.pvacc.texel_size,
                                        seed=4))
    for row in unit["cells"]:
        for texel in sizes:
            other = means[(texel, row["cell"])]
            assert abs(other["acc_mean"] - row["acc_mean"]) <= K * combined(other, row) + 1e-12


def test_texel_sizes_well():
    """The well's cell: the closed form at the actual sample points is the
    discretisation budget; from a tenth of the face to twice the whole object."""
    open_fixture("well")
    F = hottel_opposed_rectangles(1, 1, 1)
    rows = {}
    for texel in (0.1, 0.25, 1.0, 2.0, 1.0 / 64):
        report, prep, pts = run_points(BakeOptions(samples=256, texel_size=texel, seed=6))
        assert_finite(report, pts)
        plan = prep.plans[0]
        p = plan.positions
        f_pts = point_factor(p[:, 0], p[:, 1], 1.0, 1.0, 1.0)
        discrete = float(np.sum(plan.weights * f_pts) / plan.weights.sum())
        (c,) = report["cells"]
        assert c["area"] == pytest.approx(1.0)
        assert abs(c["acc_mean"] - discrete) <= K * c["acc_mean_stderr"], (texel, c, discrete)
        rows[texel] = (c, abs(discrete - F))
        print("well texel %g: %d points, Acc %.5f +- %.5f, closed form at points %.5f, exact %.5f"
              % (texel, len(p), c["acc_mean"], c["acc_mean_stderr"], discrete, F))
    unit, budget_unit = rows[1.0 / 64]
    for texel, (c, budget) in rows.items():
        assert abs(c["acc_mean"] - unit["acc_mean"]) <= K * combined(c, unit) + budget + budget_unit


def test_faces_smaller_than_a_texel_are_counted():
    """A PV plate cut into 40 x 40 faces, baked with texels ten times larger than
    a face: every face is counted with exactly its own area, a texel's faces
    (all in one plane) make one point sampled over the whole texel, and the
    cell mean is unbiased for the exact area mean (not a midpoint rule)."""
    open_fixture("well")
    me = bpy.data.objects["WellCell"].data
    bpy.context.view_layer.objects.active = bpy.data.objects["WellCell"]
    import bmesh
    bm = bmesh.new()
    bm.from_mesh(me)
    bmesh.ops.subdivide_edges(bm, edges=bm.edges[:], cuts=39, use_grid_fill=True)
    bm.to_mesh(me)
    bm.free()
    me.update()
    assert len(me.polygons) == 1600
    report, prep, pts = run_points(BakeOptions(samples=64, texel_size=0.25, seed=3))
    assert_finite(report, pts)
    plan = prep.plans[0]
    (c,) = report["cells"]
    assert c["faces"] == 1600 and c["area"] == pytest.approx(1.0)
    per_face = np.bincount(plan.fragment_face, weights=plan.fragment_weight, minlength=1600)
    assert np.allclose(per_face, 1.0 / 1600, rtol=1e-6)
    assert report["modelled"]["extra_points"] == 0
    assert len(plan.positions) == report["modelled"]["texels_traced"]
    F = hottel_opposed_rectangles(1, 1, 1)
    assert abs(c["acc_mean"] - F) <= K * c["acc_mean_stderr"]
    print("1600 faces, texel 0.25 m (%dx%d): %d points, Acc %.5f +- %.5f, exact %.5f"
          % (plan.width, plan.height, len(plan.positions), c["acc_mean"], c["acc_mean_stderr"], F))


# ------------------------------------------------------------- 1 sample per texel

@pytest.mark.parametrize("sky", ["uniform", "cie:12"])
def test_one_sample_per_texel(sky):
    open_fixture("well")
    add_plate("OpenPlate", 0.5, 1.5, cell=1, centre=(3.0, 0.5))
    one, _, pts = run_points(BakeOptions(sky=sky, sun_altitude=30.0, samples=1,
                                         texel_size=1.0 / 64, seed=8))
    assert_finite(one, pts)
    ref, _, _ = run_points(BakeOptions(sky=sky, sun_altitude=30.0, samples=256,
                                       texel_size=1.0 / 64, seed=9))
    assert one["samples"]["samples"] == 1 and one["samples"]["mode"] == "fixed"
    assert np.median(pts["samples"]) == 1
    a, b = cells_by_key(one), cells_by_key(ref)
    well = a[("WellCell", 1)]
    # error bars present: every shaded texel and the cell mean carry one
    assert well["acc_mean_stderr"] > 0
    n = len(pts["acc"])
    assert (pts["acc_stderr"] > 0).sum() >= n // 2
    for key in a:
        assert abs(a[key]["acc_mean"] - b[key]["acc_mean"]) <= K * combined(a[key], b[key]) + 1e-9, \
            (key, a[key], b[key])
    print("1 sample/texel %s: well %.4f +- %.4f vs 256 samples %.4f +- %.4f"
          % (sky, well["acc_mean"], well["acc_mean_stderr"], b[("WellCell", 1)]["acc_mean"],
             b[("WellCell", 1)]["acc_mean_stderr"]))
