"""Bakes against closed forms, image layout, cancel/failure leave everything as it was."""
import hashlib
import math

import bpy
import numpy as np
import pytest

import calibration  # noqa: E402  (bench/: the closed forms the benchmarks use)
from conftest import open_fixture
from pvacc.core import engine
from pvacc.blender import bake, operators
from pvacc.core.options import BakeOptions


# ------------------------------------------------------------ closed forms

def hottel_opposed_rectangles(a, b, c):
    """View factor between directly opposed parallel a x b rectangles at distance c."""
    return calibration.parallel_rectangles_view_factor(a, b, c)


def corner_factor(w, h, c):
    """Differential element below one corner of a parallel w x h rectangle at height c."""
    X, Y = np.asarray(w) / c, np.asarray(h) / c
    sx, sy = np.sqrt(1 + X * X), np.sqrt(1 + Y * Y)
    return (X / sx * np.arctan(Y / sx) + Y / sy * np.arctan(X / sy)) / (2 * math.pi)


def point_factor(x, y, a, b, c):
    return (corner_factor(x, y, c) + corner_factor(a - x, y, c) +
            corner_factor(x, b - y, c) + corner_factor(a - x, b - y, c))


def image_pixels(name):
    im = bpy.data.images[name]
    px = np.empty(len(im.pixels), dtype=np.float32)
    im.pixels.foreach_get(px)
    return px.reshape(im.size[1], im.size[0], 4)


def test_well_against_closed_form():
    scene = open_fixture("well")
    opts = BakeOptions(samples=512, texel_size=scene.pvacc.texel_size, seed=7)
    report, images = bake.run_sync(bpy.context, opts)
    (cell,) = report["cells"]
    F = hottel_opposed_rectangles(1.0, 1.0, 1.0)
    assert F == pytest.approx(0.199825, abs=1e-6)
    # the discretisation: the same texel centres through the pointwise closed form
    w = images[0]["width"]
    c = (np.arange(w) + 0.5) / w
    X, Y = np.meshgrid(c, c)
    F_texels = point_factor(X, Y, 1.0, 1.0, 1.0)
    discretisation = abs(F_texels.mean() - F)
    assert discretisation < 2e-4, "stated discretisation budget of a %d^2 grid" % w
    sigma = cell["acc_mean_stderr"]
    assert 0 < sigma < 0.002
    assert abs(cell["acc_mean"] - F_texels.mean()) <= 4 * sigma
    assert abs(cell["acc_mean"] - F) <= 4 * sigma + discretisation
    assert cell["area"] == pytest.approx(1.0) and cell["faces"] == 1
    # pointwise: the image agrees with the closed form texel by texel
    acc = images[0]["acc"][..., 0]
    written = images[0]["written"]
    assert written.all()
    pts_err = np.abs(acc - F_texels)
    assert pts_err.mean() < 0.01
    # max near the centre, min at the corners
    assert abs(cell["acc_max"] - F_texels.max()) < 0.03
    assert abs(cell["acc_min"] - F_texels.min()) < 0.03
    assert cell["acc_max"] < 1.0 and cell["acc_min"] > 0.05


def test_curved_element_min_max_follow_tilt():
    scene = open_fixture("curved")
    opts = BakeOptions(samples=1024, texel_size=scene.pvacc.texel_size)
    prepared = bake.gather(bpy.context, opts)
    run = bake.BakeRun(prepared, opts)
    try:
        run.start()
        run.wait()
        report, _ = run.results()
        pts = run.job.point_results()
    finally:
        run.close()
    plan = prepared.plans[0]
    tilt = np.degrees(np.arccos(np.clip(plan.normals[:, 2], -1, 1)))
    expected = (1 + plan.normals[:, 2]) / 2           # (1 + cos beta) / 2 per point
    assert len(report["cells"]) == 2
    for row in report["cells"]:
        sel = plan.cell_values == row["cell"]
        steep = sel & (tilt >= tilt[sel].max() - 1e-6)
        flat = sel & (tilt <= tilt[sel].min() + 1e-6)
        assert tilt[steep][0] > 85 and tilt[flat][0] < 3
        s_steep = pts["acc_stderr"][steep].max()
        s_flat = pts["acc_stderr"][flat].max()
        assert abs(row["acc_min"] - expected[steep][0]) <= 5 * s_steep + 1e-9
        assert abs(row["acc_max"] - expected[flat][0]) <= 5 * s_flat + 1e-9
        # every facet's mean follows the closed form (convex: no self-shading)
        for f in np.unique(plan.face_of_point[sel]):
            fs = plan.face_of_point == f
            err = pts["acc_stderr"][fs].mean() / math.sqrt(fs.sum())
            assert abs(pts["acc"][fs].mean() - expected[fs][0]) <= 5 * err + 1e-4
        ratio = row["acc_min_over_max"]
        assert ratio == pytest.approx(row["acc_min"] / row["acc_max"], rel=1e-9)
        assert abs(ratio - expected[steep][0] / expected[flat][0]) < 0.02


def _uv_inside(uv_faces, w, h, tol):
    """Texels whose centre is inside one of the convex UV polygons, by at least
    tol (strict) or by at most tol outside (loose)."""
    jj, ii = np.mgrid[0:h, 0:w]
    p = np.stack([(ii + 0.5) / w, (jj + 0.5) / h], -1)
    strict = np.zeros((h, w), bool)
    loose = np.zeros((h, w), bool)
    for poly in uv_faces:
        area = 0.5 * np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
        s = np.sign(area)
        d = []
        for k in range(len(poly)):
            a, b = poly[k], poly[(k + 1) % len(poly)]
            e = b - a
            d.append(s * (e[0] * (p[..., 1] - a[1]) - e[1] * (p[..., 0] - a[0])) / np.hypot(*e))
        d = np.min(d, axis=0)
        strict |= d > tol
        loose |= d > -tol
    return strict, loose


def _dilate(mask, n):
    out = mask.copy()
    for _ in range(n):
        m = out.copy()
        for dj in (-1, 0, 1):
            for di in (-1, 0, 1):
                sh = np.zeros_like(out)
                sh[max(dj, 0):out.shape[0] + min(dj, 0), max(di, 0):out.shape[1] + min(di, 0)] = \
                    out[max(-dj, 0):out.shape[0] + min(-dj, 0), max(-di, 0):out.shape[1] + min(-di, 0)]
                m |= sh
        out = m
    return out


def test_images_line_up_with_uv_islands():
    scene = open_fixture("dwelling")
    scene.pvacc.quality = 'samples'
    scene.pvacc.samples = 16
    scene.pvacc.margin = 3
    assert bpy.ops.pvacc.bake() == {'FINISHED'}
    for obj in ("Roof", "Walls"):
        acc_name, col_name = bake.image_names(obj, "UVMap")
        px = image_pixels(acc_name)
        im = bpy.data.images[acc_name]
        assert im.colorspace_settings.name == 'Non-Color' and im.is_float
        h, w = px.shape[:2]
        me = bpy.data.objects[obj].data
        cells = operators.read_cells(me)
        uv = np.empty(len(me.loops) * 2, np.float32)
        me.uv_layers["UVMap"].data.foreach_get("uv", uv)
        uv = uv.reshape(-1, 2).astype(np.float64)
        polys = [uv[p.loop_start:p.loop_start + p.loop_total]
                 for p in me.polygons if cells[p.index] > 0]
        strict, loose = _uv_inside(polys, w, h, 1e-3 / w)
        alpha = px[..., 3]
        # every texel whose centre is in a PV face is written
        assert np.all(alpha[strict] == 1.0)
        acc = px[strict, 0]
        assert np.all(np.isfinite(acc) & (acc >= 0.0) & (acc <= 1.0))
        assert np.all(px[strict, 0] == px[strict, 1])
        # margin: 3 texels of dilation around the islands
        assert np.all(alpha[_dilate(strict, 3)] == 1.0)
        assert np.any(alpha[~loose] == 1.0)
        # nothing written beyond the PV faces plus the margin: a texel whose
        # square the face covers in part is written (its footprint's mean),
        # so one texel beyond the centres, then 3 of margin
        far = ~_dilate(loose, 4)
        assert far.any()
        assert np.all(alpha[far] == 0.0) and np.all(px[far, :3] == 0.0)
        # the false-colour view exists, and the preview material uses it
        assert bpy.data.images[col_name].size[:] == im.size[:]
        mat = bpy.data.materials["PVACC Preview %s" % obj]
        assert any(n.type == 'TEX_IMAGE' and n.image.name == col_name for n in mat.node_tree.nodes)
    # one result row per (object, cell)
    rows = [(r.object, r.cell) for r in scene.pvacc.results]
    assert sorted(rows) == sorted([("Walls", c) for c in (1, 2, 3)] + [("Roof", c) for c in range(1, 9)])


# ------------------------------------------------ nothing lost on failure

def snapshot():
    images = {}
    for im in bpy.data.images:
        px = np.empty(len(im.pixels), np.float32)
        im.pixels.foreach_get(px)
        images[im.name] = (tuple(im.size), hashlib.sha1(px.tobytes()).hexdigest())
    attrs = {me.name: operators.read_cells(me).tobytes() for me in bpy.data.meshes}
    results = [tuple(getattr(r, f) for f in ("object", "cell", "acc_mean", "acc_min"))
               for r in bpy.context.scene.pvacc.results]
    mats = sorted(m.name for m in bpy.data.materials)
    return images, attrs, results, mats, bpy.context.scene.pvacc.last_report


def baked_well():
    scene = open_fixture("well")
    scene.pvacc.quality = 'samples'
    scene.pvacc.samples = 16
    assert bpy.ops.pvacc.bake() == {'FINISHED'}
    before = snapshot()
    assert before[0] and before[2]
    return scene, before


def test_cancel_leaves_everything_unchanged():
    scene, before = baked_well()
    opts = scene.pvacc.to_options(bpy.context)
    opts.samples = 0
    opts.quality = "final"
    opts.texel_size = 1.0 / 512         # 262144 points: long enough to be cancelled
    opts.validate()
    run = bake.BakeRun(bake.gather(bpy.context, opts), opts)
    try:
        run.start()
        run.cancel()
        with pytest.raises(engine.CancelledError):
            run.wait()
        done, total = run.progress()
        assert done < total
    finally:
        run.close()
    assert snapshot() == before
    # through run_sync's progress callback, too
    with pytest.raises(engine.CancelledError):
        bake.run_sync(bpy.context, opts, progress=lambda d, t: False)
    assert snapshot() == before


def _nan_vertex(name):
    me = bpy.data.objects[name].data
    co = np.empty(len(me.vertices) * 3, np.float32)
    me.vertices.foreach_get("co", co)
    co[3 * 2] = np.nan
    me.vertices.foreach_set("co", co)
    me.update()


def _overlap_curved():
    me = bpy.data.objects["CurvedPV"].data
    uv = np.empty(len(me.loops) * 2, np.float32)
    layer = me.uv_layers["UVMap"]
    layer.data.foreach_get("uv", uv)
    uv = uv.reshape(-1, 2)
    uv[4:8] = uv[0:4]                    # face 1 onto face 0
    layer.data.foreach_set("uv", uv.ravel())
    me.update()


BAD = {
    "no PV faces": (lambda: bpy.data.objects["WellCell"].data.attributes.remove(
        bpy.data.objects["WellCell"].data.attributes["pv_cell"]), r"no PV faces"),
    "no UVs": (lambda: bpy.data.objects["WellCell"].data.uv_layers.remove(
        bpy.data.objects["WellCell"].data.uv_layers["UVMap"]),
        r"object 'WellCell' has PV faces but no UV map"),
    "NaN PV vertex": (lambda: _nan_vertex("WellCell"), r"object 'WellCell': vertex 2 is not finite \(nan"),
    "NaN occluder vertex": (lambda: _nan_vertex("WellWalls"), r"object 'WellWalls': vertex 2 is not finite"),
    "enormous texture": (lambda: setattr(bpy.context.scene.pvacc, "texel_size", 1e-6),
                         r"object 'WellCell': texel size 1e-06 m needs a 100000\dx100000\d image .*limit 8192x8192"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_is_refused_and_changes_nothing(case):
    scene, _ = baked_well()
    setup, message = BAD[case]
    setup()
    before = snapshot()
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.pvacc.bake()
    assert snapshot() == before


def test_overlapping_uvs_are_refused_and_change_nothing():
    scene = open_fixture("curved")
    scene.pvacc.quality = 'samples'
    scene.pvacc.samples = 8
    assert bpy.ops.pvacc.bake() == {'FINISHED'}
    _overlap_curved()
    before = snapshot()
    with pytest.raises(RuntimeError, match=r"object 'CurvedPV': overlapping UVs within PV faces "
                                           r"in UV map 'UVMap': faces 0 and 1"):
        bpy.ops.pvacc.bake()
    assert snapshot() == before


def test_instances_stay_instances_and_exclusion():
    scene = open_fixture("calculator")
    opts = BakeOptions(samples=16, texel_size=0.001)
    report, _ = bake.run_sync(bpy.context, opts)
    info = report["modelled"]["scene"]
    assert info["embree_instance_count"] == 20    # the 20 keys share one mesh
    assert "Key.00" in report["modelled"]["objects_included"]
    opts = BakeOptions(samples=16, texel_size=0.001, excluded=["Calculator"])
    report2, _ = bake.run_sync(bpy.context, opts)
    assert report2["modelled"]["objects_excluded"] == ["Calculator"]
    # without its own casing the sunken cell sees more sky; only the keys remain
    assert report2["cells"][0]["acc_mean"] > report["cells"][0]["acc_mean"] + 0.02
    assert report2["cells"][0]["acc_mean"] < 1.0
    # excluding the keys too leaves an open horizontal cell: Acc = 1 exactly
    opts.excluded = ["Calculator"] + ["Key.%d%d" % (i, j) for i in range(4) for j in range(5)]
    report3, _ = bake.run_sync(bpy.context, opts)
    assert report3["modelled"]["objects_included"] == []
    assert report3["cells"][0]["acc_mean"] == pytest.approx(1.0, abs=1e-12)


def test_mirrored_and_far_away_objects_keep_their_front_faces():
    """An open horizontal cell: Acc = 1 whatever its transform (mirrored, moved
    1e5 m, scaled) - the bake's normals follow the object's front faces."""
    scene = open_fixture("well")
    walls = bpy.data.objects["WellWalls"]
    walls.hide_render = True                     # not renderable: not an occluder
    cell = bpy.data.objects["WellCell"]
    values = []
    for scale, loc in [((1, 1, 1), (0, 0, 0)), ((-1, 1, 1), (3, 0, 0)),
                       ((2, -3, 1), (1e5, -2e5, 10)), ((1, 1, -1), (0, 0, 5))]:
        cell.scale, cell.location = scale, loc
        bpy.context.view_layer.update()
        report, _ = bake.run_sync(bpy.context, BakeOptions(samples=16, texel_size=0.05))
        assert report["modelled"]["objects_included"] == ["WellCell"]
        values.append(report["cells"][0]["acc_mean"])
    # z-mirrored: the front face points down, towards the black ground
    assert values[:3] == [pytest.approx(1.0, abs=1e-12)] * 3
    assert values[3] == pytest.approx(0.0, abs=1e-12)


def test_curved_element_adaptive_quality_errors_are_honest():
    """Adaptive sampling (the quality presets) reports errors that hold: every
    facet's mean is within 5 of its reported sigmas of the closed form."""
    scene = open_fixture("curved")
    opts = BakeOptions(quality="preview", texel_size=scene.pvacc.texel_size)
    prepared = bake.gather(bpy.context, opts)
    run = bake.BakeRun(prepared, opts)
    try:
        run.start()
        run.wait()
        pts = run.job.point_results()
    finally:
        run.close()
    plan = prepared.plans[0]
    expected = (1 + plan.normals[:, 2]) / 2
    z = []
    for f in np.unique(plan.face_of_point):
        s = plan.face_of_point == f
        err = math.sqrt(float(np.sum(pts["acc_stderr"][s] ** 2))) / s.sum()
        z.append((pts["acc"][s].mean() - expected[s][0]) / max(err, 1e-12))
    assert np.max(np.abs(z)) <= 5.0


def test_a_one_shot_bake_frees_as_it_goes_and_gives_the_same_results():
    """The add-on's own bakes (run_sync, the operator) hand the plans' job
    inputs over to the job and free the job and the scene once their results
    are read, before the images are made: nothing of that may change a
    result, and each freed array must really be gone."""
    open_fixture("dwelling")
    opts = BakeOptions(quality="draft", texel_size=0.05, seed=5, sky="cie:12", sun_beam=True).validate()
    outcomes = []
    for one_shot in (False, True):
        prepared = bake.gather(bpy.context, opts)
        run = bake.BakeRun(prepared, opts, one_shot=one_shot)
        try:
            run.start()
            run.wait()
            report, images = run.results()
            freed = (run.job is None, run.scene is None,
                     all(getattr(p, name) is None for p in prepared.plans for name in p.JOB_INPUTS))
        finally:
            run.close()
        outcomes.append((report, images, freed))
    (kept, kept_images, kept_freed), (lean, lean_images, lean_freed) = outcomes
    assert kept_freed == (False, False, False) and lean_freed == (True, True, True)
    assert lean["cells"] == kept["cells"] and lean["rays"] == kept["rays"]
    assert lean["modelled"]["scene"] == kept["modelled"]["scene"]
    for a, b in zip(kept_images, lean_images):
        assert np.array_equal(a["acc"], b["acc"]) and np.array_equal(a["colour"], b["colour"])
