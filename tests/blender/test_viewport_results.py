"""Results a designer sees at once (issue 10): the bake puts its false colour
on the baked PV faces in the same undo step (an option turns it off), long
object names keep one preview material and one pair of images per object,
and Assign Preview finds them."""
import bpy
import numpy as np

from conftest import open_fixture
from pvacc.blender import bake


def _material_of_pv_faces(ob):
    """The materials the PV faces and the other faces show (Blender clamps an
    index past the last slot to the last slot; no slot shows none)."""
    me = ob.data
    idx = np.empty(len(me.polygons), np.int32)
    me.polygons.foreach_get("material_index", idx)
    cells = bake.face_cells(me)

    def shown(i):
        if not len(me.materials):
            return None
        m = me.materials[min(i, len(me.materials) - 1)]
        return m.name if m else None
    return {shown(i) for i in idx[cells > 0]}, {shown(i) for i in idx[cells == 0]}


def _bake(scene):
    scene.pvacc.quality = 'samples'
    scene.pvacc.samples = 8
    assert bpy.ops.pvacc.bake() == {'FINISHED'}


def test_bake_shows_the_result_on_the_pv_faces_at_once():
    scene = open_fixture("dwelling")
    roof = bpy.data.objects["Roof"]
    _, before_other = _material_of_pv_faces(roof)
    _bake(scene)
    pv, other = _material_of_pv_faces(roof)
    assert pv == {bake.preview_material_name("Roof")}
    assert other == before_other       # faces that are not PV keep their material


def test_the_option_off_leaves_materials_alone():
    scene = open_fixture("dwelling")
    scene.pvacc.show_preview = False
    roof = bpy.data.objects["Roof"]
    before = _material_of_pv_faces(roof)
    _bake(scene)
    assert _material_of_pv_faces(roof) == before
    bpy.ops.object.select_all(action='DESELECT')
    roof.select_set(True)
    bpy.context.view_layer.objects.active = roof
    assert bpy.ops.pvacc.assign_preview() == {'FINISHED'}
    assert _material_of_pv_faces(roof)[0] == {bake.preview_material_name("Roof")}


def test_long_object_names_keep_one_material_and_distinct_images():
    scene = open_fixture("well")
    long_a = "IfcCovering roof PV module, long name from IFC, part A"   # 54 characters: the
    long_b = "IfcCovering roof PV module, long name from IFC, part B"   # prefixed names do not fit
    cell = bpy.data.objects["WellCell"]
    twin = cell.copy()
    twin.data = cell.data.copy()
    twin.location.x += 3.0
    bpy.context.scene.collection.objects.link(twin)
    cell.name, twin.name = long_a, long_b
    assert (cell.name, twin.name) == (long_a, long_b)   # Blender kept them (under 64 bytes)
    for _ in range(2):
        _bake(scene)
    names = [m.name for m in bpy.data.materials if m.name.startswith("PVACC Preview")]
    assert len(names) == 2 and all(len(n.encode()) <= 63 for n in names)
    assert sorted(names) == sorted(bake.preview_material_name(n) for n in (long_a, long_b))
    acc = [bake.image_names(n, "UVMap")[0] for n in (long_a, long_b)]
    assert acc[0] != acc[1] and all(a in bpy.data.images for a in acc)
    assert not [m for m in bpy.data.materials if ".00" in m.name and m.name.startswith("PVACC")]
    bpy.ops.object.select_all(action='DESELECT')
    cell.select_set(True)
    bpy.context.view_layer.objects.active = cell
    assert bpy.ops.pvacc.assign_preview() == {'FINISHED'}


def test_cell_labels_sit_at_the_cells_area_centroids():
    """The overlay draws each cell's value at its area centroid (JSON: centre)."""
    scene = open_fixture("well")
    _bake(scene)
    me = bpy.data.objects["WellCell"].data
    co = np.array([v.co[:] for v in me.vertices])
    lo, hi = co.min(axis=0), co.max(axis=0)
    centre = np.array(scene.pvacc.results[0].centre[:])
    print("WellCell spans", lo, hi, "label at", centre)
    assert np.allclose(centre, (lo + hi) / 2, atol=1e-5)   # a rectangle: its middle


def test_the_legend_stays_left_of_the_sidebar_and_labels_never_overlap():
    from types import SimpleNamespace as NS
    from pvacc.blender import overlay
    window = NS(type='WINDOW', x=0, width=1300)
    # region overlap (the default): the sidebar is drawn over the view's right part
    overlapped = NS(regions=[window, NS(type='UI', x=1000, width=300)])
    assert overlay.visible_right_edge(overlapped, window) == 1000
    # sidebar closed (width 1) or without overlap (the view ends where it starts)
    assert overlay.visible_right_edge(NS(regions=[window, NS(type='UI', x=1299, width=1)]), window) == 1300
    narrow = NS(type='WINDOW', x=0, width=1000)
    assert overlay.visible_right_edge(NS(regions=[narrow, NS(type='UI', x=1000, width=300)]), narrow) == 1000
    placed = [(0, 0, 50, 20)]
    assert not overlay.label_fits((40, 10, 90, 30), placed)
    assert overlay.label_fits((50, 0, 100, 20), placed) and overlay.label_fits((0, 20, 50, 40), placed)
