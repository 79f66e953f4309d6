"""PV cell marking operators (object mode, edit mode, scripts), persistence."""
import bmesh
import bpy
import numpy as np
import pytest

from pvacc.blender import operators


def grid_object(name="Panel", nx=4, ny=2):
    me = bpy.data.meshes.new(name)
    bm = bmesh.new()
    bmesh.ops.create_grid(bm, x_segments=nx, y_segments=ny, size=1.0)
    bm.to_mesh(me)
    bm.free()
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    for o in bpy.context.scene.objects:
        o.select_set(False)
    ob.select_set(True)
    bpy.context.view_layer.objects.active = ob
    return ob


def select(ob, faces):
    mask = np.zeros(len(ob.data.polygons), dtype=bool)
    mask[list(faces)] = True
    operators.select_faces(ob.data, mask)


def cells(ob):
    return operators.read_cells(ob.data)


def test_mark_add_clear_select_object_mode(empty_scene):
    ob = grid_object()
    n = len(ob.data.polygons)
    assert n == 8
    assert ob.data.attributes.get("pv_cell") is None
    select(ob, [0, 1, 2])
    assert bpy.ops.pvacc.cell_mark_new() == {'FINISHED'}
    attr = ob.data.attributes["pv_cell"]
    assert (attr.domain, attr.data_type) == ('FACE', 'INT')
    assert list(cells(ob)) == [1, 1, 1, 0, 0, 0, 0, 0]
    assert ob.pvacc.active_cell == 1
    select(ob, [4, 5])
    bpy.ops.pvacc.cell_mark_new()
    assert ob.pvacc.active_cell == 2
    select(ob, [6])
    bpy.ops.pvacc.cell_add()                  # active cell: 2
    select(ob, [7])
    bpy.ops.pvacc.cell_add(cell=1)
    assert list(cells(ob)) == [1, 1, 1, 0, 2, 2, 2, 1]
    select(ob, [0, 4])
    bpy.ops.pvacc.cell_clear()
    assert list(cells(ob)) == [0, 1, 1, 0, 0, 2, 2, 1]
    select(ob, [3])
    assert bpy.ops.pvacc.cell_select(cell=2) == {'FINISHED'}
    sel = operators.selected_faces(ob.data)
    assert list(np.flatnonzero(sel)) == [5, 6]
    vsel = np.zeros(len(ob.data.vertices), dtype=bool)
    ob.data.vertices.foreach_get("select", vsel)
    face_verts = {v for f in (5, 6) for v in ob.data.polygons[f].vertices}
    assert set(np.flatnonzero(vsel)) == face_verts
    bpy.ops.pvacc.cell_select(cell=1, extend=True)
    assert list(np.flatnonzero(operators.selected_faces(ob.data))) == [1, 2, 5, 6, 7]


def test_add_without_active_cell_is_an_error(empty_scene):
    ob = grid_object()
    select(ob, [0])
    with pytest.raises(RuntimeError, match="'Panel' has no active cell"):
        bpy.ops.pvacc.cell_add()
    assert ob.data.attributes.get("pv_cell") is None


def test_edit_mode_marking(empty_scene):
    ob = grid_object()
    bpy.ops.object.mode_set(mode='EDIT')
    bm = bmesh.from_edit_mesh(ob.data)
    bm.faces.ensure_lookup_table()
    for f in bm.faces:
        f.select_set(f.index in (2, 3))
    bmesh.update_edit_mesh(ob.data)
    assert bpy.ops.pvacc.cell_mark_new() == {'FINISHED'}
    assert bpy.context.mode == 'EDIT_MESH'          # the user stays in Edit Mode
    bm = bmesh.from_edit_mesh(ob.data)
    layer = bm.faces.layers.int.get("pv_cell")
    assert layer is not None
    assert [f[layer] for f in bm.faces] == [0, 0, 1, 1, 0, 0, 0, 0]
    bpy.ops.pvacc.cell_select(cell=1)
    bpy.ops.object.mode_set(mode='OBJECT')
    assert list(cells(ob)) == [0, 0, 1, 1, 0, 0, 0, 0]
    assert list(np.flatnonzero(operators.selected_faces(ob.data))) == [2, 3]


def test_cells_survive_save_load_and_modifiers(empty_scene, tmp_path):
    ob = grid_object()
    select(ob, [0, 1])
    bpy.ops.pvacc.cell_mark_new()
    select(ob, [7])
    bpy.ops.pvacc.cell_mark_new()
    mod = ob.modifiers.new("Subdivision", 'SUBSURF')
    mod.levels = 1
    path = str(tmp_path / "cells.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    ob = bpy.data.objects["Panel"]
    assert list(cells(ob)) == [1, 1, 0, 0, 0, 0, 0, 2]
    ev = ob.evaluated_get(bpy.context.evaluated_depsgraph_get())
    me = ev.to_mesh()
    try:
        c = operators.read_cells(me)
        assert len(c) == 32                      # each quad split into 4
        assert np.bincount(c, minlength=3).tolist() == [20, 8, 4]
    finally:
        ev.to_mesh_clear()
