"""The designer's path from a model to PV cells (bpy glue): cut faces into a
grid of cells, give the PV faces a UV map of their own, suggest a texel size
from a texel budget, and select the faces an error names."""
import math

import bmesh
import bpy
import numpy as np
from bpy.props import EnumProperty, FloatProperty, IntProperty, StringProperty
from mathutils import Vector

from . import bake

UV_MAP_NAME = "PV Bake"


def _plane_axes(normal):
    """Two axes in the plane of the faces: u horizontal where the plane is
    tilted (rows of cells run along the slope's contour lines), else world x."""
    n = normal.normalized()
    u = Vector((0.0, 0.0, 1.0)).cross(n)
    if u.length < 1e-6:
        u = Vector((1.0, 0.0, 0.0))
    u.normalize()
    return u, n.cross(u).normalized()


class _OnActiveMesh:
    @classmethod
    def poll(cls, context):
        ob = context.active_object
        return ob is not None and ob.type == 'MESH'


class PVACC_OT_cell_grid(_OnActiveMesh, bpy.types.Operator):
    """Cut the selected faces into a grid of PV cells (by count or by cell size) and mark each as a new cell"""
    bl_idname = "pvacc.cell_grid"
    bl_label = "Split into Cell Grid"
    bl_options = {'REGISTER', 'UNDO'}

    mode: EnumProperty(name="By", items=[("COUNT", "Count", "n x m cells over the selection"),
                                         ("SIZE", "Cell Size", "cells of a given size, as PV cells are laid out")],
                       default="COUNT")
    columns: IntProperty(name="Columns", min=1, max=1000, default=4)
    rows: IntProperty(name="Rows", min=1, max=1000, default=2)
    size_u: FloatProperty(name="Cell Width", min=1e-4, default=0.156, unit='LENGTH')
    size_v: FloatProperty(name="Cell Height", min=1e-4, default=0.156, unit='LENGTH')

    def execute(self, context):
        ob = context.active_object
        edit = ob.mode == 'EDIT'
        if edit:
            bpy.ops.object.mode_set(mode='OBJECT')
        try:
            n = self._split(ob)
        finally:
            if edit:
                bpy.ops.object.mode_set(mode='EDIT')
        if n is None:
            self.report({'WARNING'}, "no faces selected")
            return {'CANCELLED'}
        self.report({'INFO'}, "%s: %d new cells" % (ob.name, n))
        return {'FINISHED'}

    def _split(self, ob):
        me = ob.data
        bm = bmesh.new()
        bm.from_mesh(me)
        # the layer first: adding one invalidates the Python references to faces
        layer = bm.faces.layers.int.get(bake.ATTRIBUTE) or bm.faces.layers.int.new(bake.ATTRIBUTE)
        faces = [f for f in bm.faces if f.select]
        if not faces:
            bm.free()
            return None
        normal = sum((f.normal * f.calc_area() for f in faces), Vector())
        u, v = _plane_axes(normal if normal.length > 0 else faces[0].normal)
        verts = {vert for f in faces for vert in f.verts}
        pu = [vert.co.dot(u) for vert in verts]
        pv = [vert.co.dot(v) for vert in verts]
        u0, u1, v0, v1 = min(pu), max(pu), min(pv), max(pv)
        if self.mode == "COUNT":
            nu, nv = self.columns, self.rows
            du, dv = (u1 - u0) / nu, (v1 - v0) / nv
        else:
            du, dv = self.size_u, self.size_v
            nu, nv = max(1, math.ceil((u1 - u0) / du - 1e-9)), max(1, math.ceil((v1 - v0) / dv - 1e-9))
        # cut along the inner grid lines, only through the selected faces
        for axis, origin, step, count in ((u, u0, du, nu), (v, v0, dv, nv)):
            for k in range(1, count):
                geom = list({e for f in faces for e in f.edges}) + faces + list({x for f in faces for x in f.verts})
                res = bmesh.ops.bisect_plane(bm, geom=geom, plane_co=axis * (origin + k * step),
                                             plane_no=axis)
                # the cut's output holds both halves (the new half is not selected)
                faces = [g for g in res["geom"] if isinstance(g, bmesh.types.BMFace) and g.is_valid]
                for f in faces:
                    f.select = True
        first = 1 + max((f[layer] for f in bm.faces), default=0)
        used = set()
        for f in faces:
            c = f.calc_center_median()
            i = min(nu - 1, max(0, int((c.dot(u) - u0) / du)))
            j = min(nv - 1, max(0, int((c.dot(v) - v0) / dv)))
            f[layer] = first + j * nu + i
            used.add(f[layer])
        bm.to_mesh(me)
        bm.free()
        me.update()
        # renumber so the new cells are consecutive (empty grid cells get none)
        cells = bake.face_cells(me)
        mapping = {old: first + k for k, old in enumerate(sorted(used))}
        remapped = np.array([mapping.get(int(c), int(c)) for c in cells], np.int32)
        me.attributes[bake.ATTRIBUTE].data.foreach_set("value", remapped)
        me.update()
        ob.pvacc.active_cell = first
        return len(used)


class PVACC_OT_uv_for_pv(_OnActiveMesh, bpy.types.Operator):
    """Give the PV faces a UV map of their own for baking ("PV Bake", Lightmap Pack: fast on large models) and make it the render UV map"""
    bl_idname = "pvacc.uv_for_pv"
    bl_label = "UV Map for PV Faces"
    bl_options = {'REGISTER', 'UNDO'}

    margin: FloatProperty(name="Margin", min=0.0, max=1.0, default=0.1,
                          description="Space between islands, as Lightmap Pack's margin")

    def execute(self, context):
        ob = context.active_object
        me = ob.data
        pv = bake.face_cells(me) > 0
        if not pv.any():
            self.report({'WARNING'}, "%s has no PV faces: mark cells first" % ob.name)
            return {'CANCELLED'}
        was_edit = ob.mode == 'EDIT'
        if was_edit:
            bpy.ops.object.mode_set(mode='OBJECT')
        selected = np.empty(len(me.polygons), bool)
        me.polygons.foreach_get("select", selected)
        # by name: references to UV layers go stale when one is added
        active_before = me.uv_layers.active.name if len(me.uv_layers) and me.uv_layers.active else ""
        layer = me.uv_layers.get(UV_MAP_NAME) or me.uv_layers.new(name=UV_MAP_NAME)
        me.uv_layers.active = layer
        me.polygons.foreach_set("select", pv)
        me.update()
        bpy.ops.object.mode_set(mode='EDIT')
        try:
            bpy.ops.mesh.select_mode(type='FACE')
            bpy.ops.uv.lightmap_pack(PREF_CONTEXT='SEL_FACES', PREF_PACK_IN_ONE=True,
                                     PREF_MARGIN_DIV=self.margin)
        finally:
            bpy.ops.object.mode_set(mode='OBJECT')
        me.polygons.foreach_set("select", selected)
        me.uv_layers[UV_MAP_NAME].active_render = True
        if active_before and active_before != UV_MAP_NAME and active_before in me.uv_layers:
            me.uv_layers.active = me.uv_layers[active_before]
        me.update()
        if was_edit:
            bpy.ops.object.mode_set(mode='EDIT')
        context.scene.pvacc.uv_map = ""      # each object's render UV map: this one
        self.report({'INFO'}, "%s: %d PV faces packed into UV map %r (render UV map)"
                    % (ob.name, int(pv.sum()), UV_MAP_NAME))
        return {'FINISHED'}


def pv_area(context):
    """World area of all PV faces of the scene's mesh objects, as evaluated."""
    depsgraph = context.evaluated_depsgraph_get()
    total = 0.0
    for ob in context.scene.objects:
        if ob.type != 'MESH' or ob.data.attributes.get(bake.ATTRIBUTE) is None:
            continue
        ev = ob.evaluated_get(depsgraph)
        me = ev.to_mesh()
        try:
            arr = bake.mesh_arrays(me)
            cells = bake.face_cells(me)
            m = bake.matrix_np(ob.matrix_world)
            world = arr["co"].astype(np.float64) @ m[:3, :3].T + m[:3, 3]
            t = arr["tri_verts"][cells[arr["tri_poly"]] > 0]
            if len(t):
                cross = np.cross(world[t[:, 1]] - world[t[:, 0]], world[t[:, 2]] - world[t[:, 0]])
                total += 0.5 * float(np.linalg.norm(cross, axis=1).sum())
        finally:
            ev.to_mesh_clear()
    return total


class PVACC_OT_suggest_texel_size(bpy.types.Operator):
    """Set the texel size so that the PV faces make about the given number of texels (the bake's cost grows with it)"""
    bl_idname = "pvacc.suggest_texel_size"
    bl_label = "Texel Size from Budget"
    bl_options = {'REGISTER', 'UNDO'}

    budget: IntProperty(name="Texels", min=100, default=250000,
                        description="About how many texels the PV faces should make")

    def execute(self, context):
        area = pv_area(context)
        if not area > 0:
            self.report({'WARNING'}, "no PV faces: mark cells first")
            return {'CANCELLED'}
        raw = math.sqrt(area / self.budget)
        digits = 10 ** math.floor(math.log10(raw))
        size = math.ceil(raw / digits * 10) / 10 * digits   # two significant digits, rounded up
        context.scene.pvacc.texel_size = size
        self.report({'INFO'}, "texel size %.3g m: about %d texels on %.4g m2 of PV faces"
                    % (size, round(area / size ** 2), area))
        return {'FINISHED'}


class PVACC_OT_select_faces(bpy.types.Operator):
    """Select the faces an error names, in Edit Mode, and show them"""
    bl_idname = "pvacc.select_faces"
    bl_label = "Select Faces"
    bl_options = {'REGISTER', 'UNDO'}

    object_name: StringProperty(name="Object")
    faces: StringProperty(name="Faces", description="Face indices, separated by spaces")

    def execute(self, context):
        ob = bpy.data.objects.get(self.object_name)
        if ob is None or ob.type != 'MESH':
            self.report({'ERROR'}, "no mesh object named %r" % self.object_name)
            return {'CANCELLED'}
        try:
            wanted = [int(x) for x in self.faces.replace(",", " ").split()]
        except ValueError:
            self.report({'ERROR'}, "faces %r: expected face numbers" % self.faces)
            return {'CANCELLED'}
        if context.object is not None and context.object.mode != 'OBJECT':
            bpy.ops.object.mode_set(mode='OBJECT')
        me = ob.data
        bad = [f for f in wanted if not 0 <= f < len(me.polygons)]
        if bad:
            self.report({'ERROR'}, "object %r has no face %d (it has %d)" % (ob.name, bad[0], len(me.polygons)))
            return {'CANCELLED'}
        mask = np.zeros(len(me.polygons), bool)
        mask[wanted] = True
        from .operators import select_faces
        select_faces(me, mask)
        for other in context.view_layer.objects:
            other.select_set(other == ob)
        context.view_layer.objects.active = ob
        bpy.ops.object.mode_set(mode='EDIT')
        if context.area is not None and context.area.type == 'VIEW_3D':
            bpy.ops.view3d.view_selected()
        self.report({'INFO'}, "%s: faces %s selected" % (ob.name, " ".join(map(str, wanted))))
        return {'FINISHED'}


classes = (PVACC_OT_cell_grid, PVACC_OT_uv_for_pv, PVACC_OT_suggest_texel_size, PVACC_OT_select_faces)


register, unregister = bpy.utils.register_classes_factory(classes)
