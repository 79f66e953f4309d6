"""The designer's path from a model to numbers without hand work (issue 10):
cut faces into a grid of cells, a UV map for the PV faces, a texel size from
a budget, and the faces an error names selected."""
import math

import bpy
import numpy as np
import pytest

from conftest import open_fixture
from test_extremes import add_quad
from test_bake import _overlap_curved
from pvacc.blender import bake
from pvacc.core.options import BakeOptions


def _select_all_faces(ob):
    me = ob.data
    me.polygons.foreach_set("select", np.ones(len(me.polygons), bool))
    me.update()
    for o in bpy.context.view_layer.objects:
        o.select_set(o == ob)
    bpy.context.view_layer.objects.active = ob


def _cell_areas(ob):
    me = ob.data
    arr = bake.mesh_arrays(me)
    cells = bake.face_cells(me)
    co = arr["co"].astype(np.float64)
    t = arr["tri_verts"]
    a = 0.5 * np.linalg.norm(np.cross(co[t[:, 1]] - co[t[:, 0]], co[t[:, 2]] - co[t[:, 0]]), axis=1)
    out = {}
    for c, area in zip(cells[arr["tri_poly"]], a):
        out[int(c)] = out.get(int(c), 0.0) + area
    return out


def _plate(width, height, tilt_deg=0.0):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    c, s = math.cos(math.radians(tilt_deg)), math.sin(math.radians(tilt_deg))
    verts = [(0, 0, 0), (width, 0, 0), (width, height * c, height * s), (0, height * c, height * s)]
    return add_quad("Roof", verts)


def test_grid_by_count_cuts_equal_cells():
    ob = _plate(2.0, 1.0, tilt_deg=30.0)
    _select_all_faces(ob)
    assert bpy.ops.pvacc.cell_grid(mode="COUNT", columns=4, rows=2) == {'FINISHED'}
    areas = _cell_areas(ob)
    assert sorted(areas) == list(range(1, 9))
    assert all(a == pytest.approx(0.25, rel=1e-5) for a in areas.values())
    # rows run along the slope's contour lines: cells 1..4 share the low edge
    me = ob.data
    cells = bake.face_cells(me)
    z = np.array([p.center.z for p in me.polygons])
    assert z[cells <= 4].max() < z[cells > 4].min()


def test_grid_by_cell_size_lays_out_pv_cells():
    ob = _plate(1.0, 0.5)
    _select_all_faces(ob)
    assert bpy.ops.pvacc.cell_grid(mode="SIZE", size_u=0.3, size_v=0.3) == {'FINISHED'}
    areas = _cell_areas(ob)
    assert len(areas) == 8                       # ceil(1/0.3) x ceil(0.5/0.3)
    assert sum(areas.values()) == pytest.approx(0.5, rel=1e-6)
    assert max(areas.values()) == pytest.approx(0.09, rel=1e-5)
    assert min(areas.values()) == pytest.approx(0.1 * 0.2, rel=1e-5)   # the corner remainder


def test_uv_map_for_pv_faces_then_a_texel_size_from_a_budget_then_bake():
    ob = _plate(2.0, 1.0, tilt_deg=20.0)
    _select_all_faces(ob)
    assert bpy.ops.pvacc.cell_grid(mode="COUNT", columns=3, rows=2) == {'FINISHED'}
    assert len(ob.data.uv_layers) == 0
    assert bpy.ops.pvacc.uv_for_pv() == {'FINISHED'}
    layer = ob.data.uv_layers["PV Bake"]
    assert layer.active_render
    assert bpy.ops.pvacc.suggest_texel_size(budget=20000) == {'FINISHED'}
    texel = bpy.context.scene.pvacc.texel_size
    assert texel == pytest.approx(math.sqrt(2.0 / 20000), rel=0.1)
    report, _ = bake.run_sync(bpy.context, BakeOptions(samples=8, texel_size=texel))
    assert len(report["cells"]) == 6
    assert sum(c["area"] for c in report["cells"]) == pytest.approx(2.0, rel=1e-6)
    n = report["modelled"]["texels_traced"]
    print("budget 20000 texels: texel %.4g m, %d texels traced" % (texel, n))
    assert 0.7 * 20000 < n <= 20000 * 1.05     # Lightmap Pack leaves margins between islands


def test_the_faces_an_error_names_can_be_selected():
    scene = open_fixture("curved")
    scene.pvacc.quality = 'samples'
    scene.pvacc.samples = 8
    _overlap_curved()
    with pytest.raises(RuntimeError, match="overlapping UVs"):
        bpy.ops.pvacc.bake()
    props = scene.pvacc
    assert props.last_error.startswith("object 'CurvedPV': overlapping UVs")
    assert (props.last_error_object, props.last_error_faces) == ("CurvedPV", "0 1")
    assert bpy.ops.pvacc.select_faces(object_name=props.last_error_object,
                                      faces=props.last_error_faces) == {'FINISHED'}
    ob = bpy.data.objects["CurvedPV"]
    assert ob.mode == 'EDIT'
    bpy.ops.object.mode_set(mode='OBJECT')
    sel = np.empty(len(ob.data.polygons), bool)
    ob.data.polygons.foreach_get("select", sel)
    assert list(np.flatnonzero(sel)) == [0, 1]
    # a good bake clears it
    bpy.ops.wm.open_mainfile(filepath=bpy.data.filepath)
    bpy.context.scene.pvacc.quality = 'samples'
    assert bpy.ops.pvacc.bake() == {'FINISHED'}
    assert bpy.context.scene.pvacc.last_error == ""
