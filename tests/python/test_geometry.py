"""Pure-Python tests of the add-on's logic (no Blender): texel planning, sample
points, images, false colour, export.  Run: /usr/bin/python3 -m pytest tests/python"""
import csv
import io
import json
import math

import numpy as np
import pytest

from pvacc.core import engine, falsecolor, geometry, stats_io
from pvacc.core.geometry import BakeInputError
from pvacc.core.options import BakeOptions


def quad_grid(nx, ny, sx=1.0, sy=1.0, uv_scale=1.0, uv_offset=(0.0, 0.0)):
    """A flat nx x ny grid of quads in z = 0 as loop triangles, with planar UVs."""
    xs, ys = np.linspace(0, sx, nx + 1), np.linspace(0, sy, ny + 1)
    X, Y = np.meshgrid(xs, ys)
    verts = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], 1)
    idx = np.arange(X.size).reshape(ny + 1, nx + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    tri_verts = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    nq = len(a)
    tri_poly = np.concatenate([np.arange(nq), np.arange(nq)])
    tri_loops = np.arange(3 * len(tri_verts)).reshape(-1, 3)   # one loop per triangle corner
    uv = verts[tri_verts.ravel(), :2] * uv_scale / max(sx, sy) + np.asarray(uv_offset)
    return verts, tri_verts, tri_loops, tri_poly, uv, nq


def test_plan_weights_positions_and_cells():
    verts, tv, tl, tp, uv, nq = quad_grid(4, 2, sx=2.0, sy=1.0)
    cells = np.zeros(nq, dtype=np.int64)
    cells[:4] = 1          # bottom row
    cells[4:6] = 2
    plan = geometry.plan_object("Plane", verts, tv, tl, tp, cells, uv, "UVMap",
                                texel_size=0.05, margin=2)
    assert plan.width == plan.height == math.ceil(math.sqrt(1.5 / (0.75 * 0.5)) / 0.05)
    # weights are world area: each cell's points add up to the cell's area
    for c, area in ((1, 2.0 * 0.5), (2, 1.0 * 0.5)):
        assert plan.weights[plan.cell_values == c].sum() == pytest.approx(area, rel=1e-12)
    assert set(np.unique(plan.cell_values)) == {1, 2}
    # points lie on the PV faces they belong to, normals are +z
    assert np.all(plan.positions[:, 2] == 0)
    assert np.allclose(plan.normals, [0, 0, 1])
    pv_x = plan.positions[plan.cell_values == 2][:, 0]
    assert pv_x.min() >= 0.0 and pv_x.max() <= 1.0
    # every footprint lies inside its texel's square (UV = world / 2 here)
    first = plan.footprint_first.astype(np.int64)
    for k in range(0, len(plan.texel), 7):
        i, j = plan.texel[k] % plan.width, plan.texel[k] // plan.width
        tri = plan.footprint_triangles[first[k]:first[k + 1]].reshape(-1, 3)
        u, v = tri[:, 0] / 2.0 * plan.width, tri[:, 1] / 2.0 * plan.height
        assert np.all((u >= i - 1e-9) & (u <= i + 1 + 1e-9) & (v >= j - 1e-9) & (v <= j + 1 + 1e-9))
    # one point per texel and cell on a flat face: the diagonal does not split texels
    assert len(np.unique(plan.texel * 10 + plan.cell_values)) == len(plan.texel)


def test_faces_smaller_than_a_texel_still_count():
    verts, tv, tl, tp, uv, nq = quad_grid(40, 40, sx=1.0, sy=1.0)
    cells = np.ones(nq, dtype=np.int64)
    plan = geometry.plan_object("Fine", verts, tv, tl, tp, cells, uv, "UVMap",
                                texel_size=0.1, margin=0)   # 10 texels for 40 faces a side
    assert plan.width == plan.height == 10
    faces_with_points = np.unique(plan.fragment_face)
    assert len(faces_with_points) == nq
    assert plan.weights.sum() == pytest.approx(1.0, rel=1e-12)
    # every face is counted with exactly its own area, not a texel's
    per_face = np.bincount(plan.fragment_face, weights=plan.fragment_weight, minlength=nq)
    assert np.allclose(per_face, 1.0 / nq, rtol=1e-9)


def test_no_pv_faces_returns_none():
    verts, tv, tl, tp, uv, nq = quad_grid(2, 2)
    assert geometry.plan_object("P", verts, tv, tl, tp, np.zeros(nq), uv, "UVMap", 0.1) is None


@pytest.mark.parametrize("case", ["nan", "no_uv", "overlap", "enormous", "negative_cell",
                                  "zero_uv"])
def test_bad_input_names_object_and_value(case):
    verts, tv, tl, tp, uv, nq = quad_grid(2, 1)
    cells = np.ones(nq, dtype=np.int64)
    texel = 0.1
    expect = {"nan": r"vertex 4 is not finite \(nan", "no_uv": "no UV map",
              "overlap": "overlapping UVs within PV faces .* faces 0 and 1",
              "enormous": "needs a 1000000x1000000 image", "negative_cell": "face 1 has pv_cell -3",
              "zero_uv": "zero area"}[case]
    if case == "nan":
        verts = verts.copy()
        verts[4, 0] = np.nan
    elif case == "no_uv":
        uv = None
    elif case == "overlap":
        uv = uv.copy()
        # face 1 (triangles 1 and 3) gets the UVs of face 0
        uv[3:6] = uv[0:3]
        uv[9:12] = uv[6:9]
    elif case == "enormous":
        texel = 1e-6
    elif case == "negative_cell":
        cells[1] = -3
    elif case == "zero_uv":
        uv = np.zeros_like(uv)
    with pytest.raises(BakeInputError, match="'Obj'.*" + expect if case != "negative_cell"
                       else expect):
        geometry.plan_object("Obj", verts, tv, tl, tp, cells, uv, "UVMap", texel)


def test_texel_image_written_only_on_pv_plus_margin():
    verts, tv, tl, tp, uv, nq = quad_grid(2, 1, sx=1.0, sy=0.5, uv_scale=0.5,
                                          uv_offset=(0.25, 0.25))
    cells = np.ones(nq, dtype=np.int64)
    plan = geometry.plan_object("P", verts, tv, tl, tp, cells, uv, "UVMap", 1 / 40.0, margin=3)
    values = np.linspace(0.2, 0.8, len(plan.positions))
    img, written = geometry.texel_image(plan, values)
    h, w = img.shape[:2]
    jj, ii = np.mgrid[0:h, 0:w]
    u, v = (ii + 0.5) / w, (jj + 0.5) / h
    inside = (u > 0.25) & (u < 0.75) & (v > 0.25) & (v < 0.5)
    outside_pv = (u < 0.25) | (u > 0.75) | (v < 0.25) | (v > 0.5)
    assert np.all(written[inside])
    assert not np.any(written[outside_pv])
    # margin: texels within 3 texels of the island are filled, further ones empty
    d_i = np.maximum(np.maximum(0.25 * w - (ii + 0.5), (ii + 0.5) - 0.75 * w), 0)
    d_j = np.maximum(np.maximum(0.25 * h - (jj + 0.5), (jj + 0.5) - 0.5 * h), 0)
    cheb = np.maximum(np.ceil(d_i), np.ceil(d_j))
    assert np.all(img[cheb <= 3, 3] == 1.0)
    assert np.all(img[cheb > 4, 3] == 0.0)
    assert np.all(img[cheb > 4, 0] == 0.0)
    # written texels carry the area mean of their fragments' values
    area = np.bincount(plan.texel, weights=plan.weights, minlength=h * w)
    mean = np.bincount(plan.texel, weights=plan.weights * values, minlength=h * w)
    t = np.unique(plan.texel)
    assert np.allclose(img.reshape(-1, 4)[t, 0], (mean[t] / area[t]).astype(np.float32))


def test_assemble_points_numbers_cells_globally():
    a = geometry.plan_object("A", *quad_grid(2, 1)[:4], np.array([2, 5]), quad_grid(2, 1)[4],
                             "UVMap", 0.1)
    b = geometry.plan_object("B", *quad_grid(2, 1)[:4], np.array([1, 1]), quad_grid(2, 1)[4],
                             "UVMap", 0.1)
    arrays, keys = geometry.assemble_points([a, b])
    assert keys == [("A", 2), ("A", 5), ("B", 1)]
    n_a = len(a.positions)
    assert set(arrays["cells"][:n_a]) == {0, 1}
    assert set(arrays["cells"][n_a:]) == {2}
    faces, area = geometry.cell_geometry([a, b], keys)
    assert list(faces) == [1, 1, 2]
    assert area == pytest.approx([0.5, 0.5, 1.0])


def test_open_tilted_plane_matches_closed_form():
    """End to end through the library: an unobstructed plane tilted by beta under
    the uniform sky has Acc = (1 + cos beta) / 2."""
    beta = math.radians(60)
    verts, tv, tl, tp, uv, nq = quad_grid(1, 1)
    R = np.array([[1, 0, 0], [0, math.cos(beta), -math.sin(beta)], [0, math.sin(beta), math.cos(beta)]])
    world = verts @ R.T
    plan = geometry.plan_object("T", world, tv, tl, tp, np.ones(nq), uv, "UVMap", 0.1)
    arrays, keys = geometry.assemble_points([plan])
    ctx = engine.Context()
    scene = engine.Scene(ctx)
    m = scene.add_mesh("T", world, tv)
    scene.add_instance(m)
    scene.commit()
    sky = engine.Sky(ctx, "uniform")
    job = engine.Job(ctx, scene, sky, arrays["positions"], arrays["normals"], arrays["weights"],
                     arrays["cells"], len(keys), arrays["sizes"], engine.Settings(samples=256))
    job.run()
    cell = job.cell_results()[0]
    expected = (1 + math.cos(beta)) / 2
    assert abs(cell["acc_mean"] - expected) <= 4 * cell["acc_mean_stderr"] + 1e-3
    assert cell["weight"] == pytest.approx(1.0)
    job.close()


def test_sky_names_and_options():
    assert engine.parse_sky("CIE:12") == "cie:12"
    for bad in ("cie:0", "cie:16", "cie:x", "perez"):
        with pytest.raises(ValueError):
            engine.parse_sky(bad)
    with pytest.raises(ValueError, match="albedo"):
        BakeOptions(albedo=1.5).validate()
    with pytest.raises(ValueError, match="quality"):
        BakeOptions(quality="ultra").validate()
    s = BakeOptions(quality="final").settings().describe()
    assert s["mode"] == "adaptive" and s["target_stderr"] == engine.QUALITY_PRESETS["final"]["target_stderr"]
    s = BakeOptions(samples=33).settings().describe()
    assert s == dict(s, mode="fixed", samples=33)


def test_false_colour_and_legend():
    c = falsecolor.colormap(np.array([0.0, 1.0, 2.0, -1.0]))
    assert np.allclose(c[0], falsecolor._STOPS[0]) and np.allclose(c[1], falsecolor._STOPS[-1])
    assert np.allclose(c[2], c[1]) and np.allclose(c[3], c[0])
    lum = falsecolor.colormap(np.linspace(0, 1, 50)) @ [0.2126, 0.7152, 0.0722]
    assert np.all(np.diff(lum) > 0)           # perceptually ordered: brighter = more light
    leg = falsecolor.legend()
    assert leg.shape == (320, 96, 4)
    # the bar's bottom is the colour of 0, its top the colour of 1
    assert np.allclose(leg[12, 20, :3], falsecolor.colormap(0.0), atol=0.02)
    assert np.allclose(leg[307, 20, :3], falsecolor.colormap(1.0), atol=0.02)


def test_csv_json_export_round_trip():
    cells = [{"object": "Roof", "cell": 3, "faces": 2, "area": 3.5, "acc_mean": 0.81,
              "acc_mean_stderr": 0.001, "acc_min": 0.7, "acc_max": 0.9,
              "acc_min_over_max": 0.7 / 0.9, "mad_g": 2.5, "sf_mean": 0.93}]
    rows = list(csv.DictReader(io.StringIO(stats_io.cells_to_csv(cells))))
    assert rows[0]["object"] == "Roof" and float(rows[0]["acc_min_over_max"]) == 0.7 / 0.9
    assert tuple(rows[0].keys()) == stats_io.CELL_FIELDS
    text = stats_io.to_json({"cells": cells, "x": float("nan")})
    back = json.loads(text)
    assert back["cells"] == cells and back["x"] is None
    table = stats_io.format_table(cells)
    assert "Roof" in table and "0.8100" in table


@pytest.mark.parametrize("field, value, message", [
    ("samples", 2 ** 32, "samples 4294967296: must be an integer in 0..1073741824"),
    ("samples", -1, "samples -1"),
    ("margin", 2 ** 32 + 1, "margin 4294967297"),
    ("seed", 2 ** 64, "seed 18446744073709551616"),
    ("threads", -2, "threads -2"),
    ("max_image_side", 0, "max image side 0"),
    ("target_stderr", float("nan"), "target stderr nan"),
    ("texel_size", float("inf"), "texel size inf"),
])
def test_options_refuse_values_that_would_wrap(field, value, message):
    """Numbers that the library holds in fixed-width integers are refused with
    the value named, before any work starts (issue 11)."""
    opts = BakeOptions(**{field: value})
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(".", r"\.")):
        opts.validate()


def test_options_refuse_a_bad_beam_ratio():
    with pytest.raises(ValueError, match="sun beam ratio -1"):
        BakeOptions(sun_beam=True, sun_beam_ratio=-1.0).validate()
    BakeOptions(sun_beam=False, sun_beam_ratio=-1.0).validate()   # no beam: the ratio is unused


def test_image_too_large_because_of_a_nearly_empty_uv_layout_says_so():
    """0.026 % of the UV square used (seen on an IFC import after Smart UV
    Project): the refusal points at the UV layout, not only the texel size."""
    import pytest
    from pvacc.core import geometry
    with pytest.raises(geometry.BakeInputError,
                       match=r"use only 0\.026 % of the UV square: this is a UV layout problem.*"
                             r"shrinks about 52x"):
        geometry.check_image_fits("Roof", "UVMap", 40.0, 0.00026, 0.01, 8192)


def _wavy_plan(chunk, monkeypatch):
    """A curved 40 x 30 quad grid, its UVs rotated, planned at a texel much
    smaller than its faces, with fragments made `chunk` at a time."""
    verts, tv, tl, tp, uv, nq = quad_grid(40, 30, sx=2.0, sy=1.5, uv_scale=0.7, uv_offset=(0.15, 0.15))
    verts[:, 2] = 0.2 * np.sin(3 * verts[:, 0]) * np.cos(2 * verts[:, 1])
    c, s = math.cos(0.3), math.sin(0.3)
    uv = (uv - 0.5) @ np.array([[c, -s], [s, c]]) * 0.9 + 0.5
    cells = 1 + np.arange(nq) * 5 // nq
    monkeypatch.setattr(geometry, "FRAGMENT_CHUNK", chunk)
    return geometry.plan_object("Wavy", verts, tv, tl, tp, cells, uv, "UVMap", texel_size=0.004)


def test_fragment_chunks_change_nothing(monkeypatch):
    """Fragments are turned into points a chunk at a time (FRAGMENT_CHUNK);
    chunks that end inside a point's fragments or a fragment's fan give the
    same points, footprints and weights, bitwise, as one chunk."""
    whole = _wavy_plan(1 << 30, monkeypatch)
    chunked = _wavy_plan(7, monkeypatch)
    assert len(whole.positions) > 100000
    for name in ("positions", "normals", "weights", "sizes", "footprint_first", "footprint_triangles",
                 "cell_values", "texel", "face_of_point", "fragment_face", "fragment_weight"):
        a, b = getattr(whole, name), getattr(chunked, name)
        assert a.dtype == b.dtype and np.array_equal(a, b), name


def test_planning_peak_memory_per_point(monkeypatch):
    """Planning a PV object's points costs about what its results weigh: the
    per-vertex arrays exist for one chunk of fragments at a time.  Its traced
    peak (numpy's allocations) stays under 900 bytes per point (650 measured
    with numpy 1.24; 1660 before the chunks; the plan itself keeps about 260)."""
    import tracemalloc
    verts, tv, tl, tp, uv, nq = quad_grid(40, 30, sx=2.0, sy=1.5, uv_scale=0.7, uv_offset=(0.15, 0.15))
    cells = 1 + np.arange(nq) * 5 // nq
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        plan = geometry.plan_object("Grid", verts, tv, tl, tp, cells, uv, "UVMap", texel_size=0.003)
        peak = tracemalloc.get_traced_memory()[1] - before
    finally:
        tracemalloc.stop()
    points = len(plan.positions)
    assert points > 200000
    assert peak / points < 900, "planning peak %.0f bytes per point" % (peak / points)
