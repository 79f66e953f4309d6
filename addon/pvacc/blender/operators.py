"""Operators: PV cell marking, the bake (modal with progress and Esc, or
synchronous), export and preview."""
import json
import re
import time

import bpy
import numpy as np
from bpy.props import BoolProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ExportHelper

from ..core import engine, stats_io
from . import bake

ATTRIBUTE = bake.ATTRIBUTE


# ------------------------------------------------------------- cell helpers

def cell_attribute(me, create=False):
    attr = me.attributes.get(ATTRIBUTE)
    if attr is not None and (attr.domain != 'FACE' or attr.data_type != 'INT'):
        raise ValueError("mesh %r: attribute %r exists but is %s on %s, expected an INT face "
                         "attribute" % (me.name, ATTRIBUTE, attr.data_type, attr.domain))
    if attr is None and create:
        attr = me.attributes.new(ATTRIBUTE, 'INT', 'FACE')
    return attr


def read_cells(me):
    attr = cell_attribute(me)
    return bake.face_cells(me) if attr is not None else np.zeros(len(me.polygons), np.int32)


def write_cells(me, cells):
    attr = cell_attribute(me, create=True)
    attr.data.foreach_set("value", np.ascontiguousarray(cells, dtype=np.int32))
    me.update()


def selected_faces(me):
    sel = np.zeros(len(me.polygons), dtype=bool)
    me.polygons.foreach_get("select", sel)
    return sel


def select_faces(me, face_mask, extend=False):
    """Selects faces (and their vertices and edges) with numpy."""
    if extend:
        face_mask = face_mask | selected_faces(me)
    me.polygons.foreach_set("select", face_mask)
    loop_start = np.zeros(len(me.polygons), dtype=np.int32)
    loop_total = np.zeros(len(me.polygons), dtype=np.int32)
    me.polygons.foreach_get("loop_start", loop_start)
    me.polygons.foreach_get("loop_total", loop_total)
    loop_vert = np.zeros(len(me.loops), dtype=np.int32)
    loop_edge = np.zeros(len(me.loops), dtype=np.int32)
    me.loops.foreach_get("vertex_index", loop_vert)
    me.loops.foreach_get("edge_index", loop_edge)
    loop_sel = np.repeat(face_mask, loop_total)
    order = np.repeat(loop_start, loop_total) + (
        np.arange(len(me.loops)) - np.repeat(np.cumsum(loop_total) - loop_total, loop_total))
    vsel = np.zeros(len(me.vertices), dtype=bool)
    esel = np.zeros(len(me.edges), dtype=bool)
    vsel[loop_vert[order[loop_sel]]] = True
    esel[loop_edge[order[loop_sel]]] = True
    me.vertices.foreach_set("select", vsel)
    me.edges.foreach_set("select", esel)
    me.update()


def target_objects(context):
    if context.mode == 'EDIT_MESH':
        return [ob for ob in context.objects_in_mode_unique_data if ob.type == 'MESH']
    obs = [ob for ob in context.selected_objects if ob.type == 'MESH']
    ob = context.active_object
    if ob is not None and ob.type == 'MESH' and ob not in obs:
        obs.append(ob)
    return obs


class _CellOperator:
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return any(ob.type == 'MESH' for ob in (context.selected_objects or [])) or (
            context.active_object is not None and context.active_object.type == 'MESH')

    def execute(self, context):
        objs = target_objects(context)
        edit = context.mode == 'EDIT_MESH'
        if edit:
            bpy.ops.object.mode_set(mode='OBJECT')
        messages = []
        try:
            for ob in objs:
                msg = self.apply(ob)
                if msg:
                    messages.append(msg)
        except ValueError as e:
            self.report({'ERROR'}, str(e))
            return {'CANCELLED'}
        finally:
            if edit:
                bpy.ops.object.mode_set(mode='EDIT')
        if not messages:
            self.report({'WARNING'}, "no faces selected")
            return {'CANCELLED'}
        self.report({'INFO'}, "; ".join(messages))
        return {'FINISHED'}


class PVACC_OT_cell_mark_new(_CellOperator, bpy.types.Operator):
    """Mark the selected faces as a new PV cell"""
    bl_idname = "pvacc.cell_mark_new"
    bl_label = "Mark as New Cell"

    def apply(self, ob):
        me = ob.data
        sel = selected_faces(me)
        if not sel.any():
            return None
        cells = read_cells(me)
        new = int(cells.max(initial=0)) + 1
        cells[sel] = new
        write_cells(me, cells)
        ob.pvacc.active_cell = new
        return "%s: %d faces are cell %d" % (ob.name, int(sel.sum()), new)


class PVACC_OT_cell_add(_CellOperator, bpy.types.Operator):
    """Add the selected faces to the active PV cell (or the given cell)"""
    bl_idname = "pvacc.cell_add"
    bl_label = "Add to Active Cell"
    cell: IntProperty(name="Cell", min=0, default=0, description="0 = the object's active cell")

    def apply(self, ob):
        me = ob.data
        sel = selected_faces(me)
        if not sel.any():
            return None
        cell = self.cell or ob.pvacc.active_cell
        if cell <= 0:
            raise ValueError("object %r has no active cell: mark a new cell first" % ob.name)
        cells = read_cells(me)
        cells[sel] = cell
        write_cells(me, cells)
        ob.pvacc.active_cell = cell
        return "%s: %d faces added to cell %d" % (ob.name, int(sel.sum()), cell)


class PVACC_OT_cell_clear(_CellOperator, bpy.types.Operator):
    """Remove the selected faces from their PV cells"""
    bl_idname = "pvacc.cell_clear"
    bl_label = "Clear Cell"

    def apply(self, ob):
        me = ob.data
        sel = selected_faces(me)
        if not sel.any() or cell_attribute(me) is None:
            return None
        cells = read_cells(me)
        cells[sel] = 0
        write_cells(me, cells)
        return "%s: %d faces are no longer PV" % (ob.name, int(sel.sum()))


class PVACC_OT_cell_select(_CellOperator, bpy.types.Operator):
    """Select the faces of the active PV cell (or the given cell)"""
    bl_idname = "pvacc.cell_select"
    bl_label = "Select Cell"
    cell: IntProperty(name="Cell", min=0, default=0, description="0 = the object's active cell")
    extend: BoolProperty(name="Extend", default=False)

    def apply(self, ob):
        me = ob.data
        cell = self.cell or ob.pvacc.active_cell
        if cell <= 0:
            raise ValueError("object %r has no active cell" % ob.name)
        mask = read_cells(me) == cell
        select_faces(me, mask, self.extend)
        return "%s: %d faces of cell %d selected" % (ob.name, int(mask.sum()), cell)


# ------------------------------------------------------------------- bake

_FACES_AT_FAULT = re.compile(r"object '([^']+)'.*?\bfaces? (\d+)(?: and (\d+))?")


def remember_error(context, message):
    """Keeps the last refusal on the panel (with the faces it names, when they
    are faces of the mesh as the user edits it), or clears it (message None)."""
    props = getattr(context.scene, "pvacc", None)
    if props is None:
        return
    props.last_error = message or ""
    m = _FACES_AT_FAULT.search(message or "")
    after_modifiers = "after its modifiers" in (message or "")
    props.last_error_object = m.group(1) if m and not after_modifiers else ""
    props.last_error_faces = " ".join(g for g in m.groups()[1:] if g) if m and not after_modifiers else ""


def bake_error_message(e):
    """The one line the status bar shows for a failed bake (the CLI prints the same)."""
    if isinstance(e, MemoryError):
        return "out of memory: use a larger texel size (or fewer PV faces)"
    if isinstance(e, (bake.BakeError, engine.PvaccError, ValueError, OSError)):
        return " ".join(str(e).split())
    return "internal error (%s: %s); please report it" % (type(e).__name__, e)


_running = []   # the modal bake in progress (at most one)


def bake_running():
    return bool(_running)


class PVACC_OT_bake(bpy.types.Operator):
    """Bake the accessibility of light (Acc) of the PV cells into float images"""
    bl_idname = "pvacc.bake"
    bl_label = "Bake PV Accessibility"
    bl_options = {'REGISTER', 'UNDO'}

    _timer = None
    _run = None

    @classmethod
    def poll(cls, context):
        return context.scene is not None and not bake_running()

    def _prepare(self, context):
        for ob in (context.objects_in_mode or []):
            ob.update_from_editmode()
        opts = context.scene.pvacc.to_options(context).validate()
        return opts

    def execute(self, context):
        try:
            opts = self._prepare(context)
            last = [0.0]

            def progress(done, total):
                now = time.monotonic()
                if now - last[0] > 2.0 or done >= total:
                    last[0] = now
                    print("pvacc: %d/%d points (%.0f%%)" % (done, total, 100.0 * done / max(total, 1)))
            report, images = bake.run_sync(context, opts, progress if bpy.app.background else None)
            bake.electrical_for_panel(context.scene.pvacc, report)
            bake.apply_results(context, report, images)
        except engine.CancelledError:
            self.report({'WARNING'}, "bake cancelled: nothing changed")
            return {'CANCELLED'}
        except Exception as e:  # noqa: BLE001 - every failure is one line in the status bar
            self._fail(context, e)
            return {'CANCELLED'}
        self._report_done(report)
        return {'FINISHED'}

    def _fail(self, context, e):
        message = bake_error_message(e)
        remember_error(context, message)
        self.report({'ERROR'}, message)

    def _report_done(self, report):
        remember_error(bpy.context, None)
        for note in report["modelled"].get("notes", ()):
            self.report({'WARNING'}, note)
        self.report({'INFO'}, "baked %d cells, %d texels in %.1f s"
                    % (len(report["cells"]), report["modelled"]["texels_traced"],
                       report["seconds"]))

    def invoke(self, context, event):
        if bpy.app.background:
            return self.execute(context)
        try:
            opts = self._prepare(context)
            bake.prefetch_weather_sky(opts)   # builds while the scene is read
            prepared = bake.gather(context, opts)
            self._run = bake.BakeRun(prepared, opts, one_shot=True)
            self._run.start()
        except Exception as e:  # noqa: BLE001
            if self._run is not None:
                self._run.close()
                self._run = None
            self._fail(context, e)
            return {'CANCELLED'}
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.2, window=context.window)
        wm.progress_begin(0, 100)
        wm.modal_handler_add(self)
        _running.append(self)
        return {'RUNNING_MODAL'}

    def _end(self, context):
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()
        context.workspace.status_text_set(None)
        if self._run is not None:
            self._run.close()
            self._run = None
        if self in _running:
            _running.remove(self)

    def modal(self, context, event):
        run = self._run
        if event.type == 'ESC':
            run.cancel()
            try:
                run.wait()
            except engine.PvaccError:
                pass
            self._end(context)  # joins a cancelled sun pass
            self.report({'WARNING'}, "bake cancelled: nothing changed")
            return {'CANCELLED'}
        if event.type != 'TIMER':
            return {'PASS_THROUGH'}
        done, total = run.progress()
        context.window_manager.progress_update(int(100 * done / max(total, 1)))
        if not run.series_started():
            context.workspace.status_text_set(
                "PV bake: %d / %d points (%.0f%%)   Esc: cancel" % (done, total, 100 * done / max(total, 1)))
        if done < total or run.series_running():
            return {'RUNNING_MODAL'}
        try:
            if not run.series_started():
                run.wait()
                if run.start_series():  # weather: the hourly sun pass, in a thread; Esc still cancels
                    context.workspace.status_text_set("PV bake: hourly sun pass of the weather series   Esc: cancel")
                    return {'RUNNING_MODAL'}
            report, images = run.results()
            bake.electrical_for_panel(context.scene.pvacc, report)
            bake.apply_results(context, report, images)
        except Exception as e:  # noqa: BLE001
            self._end(context)
            self._fail(context, e)
            return {'CANCELLED'}
        self._end(context)
        self._report_done(report)
        return {'FINISHED'}


# ------------------------------------------------------------ export etc.

WEATHER_FIELDS = ("irradiation_kwh_m2", "irradiation_kwh_m2_stderr", "irradiation_open_kwh_m2", "sf_period")


def _rows(scene):
    """The table's rows; a weather bake's also carry its irradiation."""
    return [dict({f: getattr(r, f) for f in stats_io.CELL_FIELDS},
                 **({f: getattr(r, f) for f in WEATHER_FIELDS} if r.irradiation_kwh_m2 >= 0 else {}))
            for r in scene.pvacc.results]


class PVACC_OT_export_csv(bpy.types.Operator, ExportHelper):
    """Export the per-cell results table as CSV"""
    bl_idname = "pvacc.export_csv"
    bl_label = "Export Cells (CSV)"
    filename_ext = ".csv"
    filter_glob: StringProperty(default="*.csv", options={'HIDDEN'})

    @classmethod
    def poll(cls, context):
        return len(context.scene.pvacc.results) > 0

    def execute(self, context):
        with open(self.filepath, "w", newline="") as f:
            stats_io.cells_to_csv(_rows(context.scene), f)
        self.report({'INFO'}, "wrote %s" % self.filepath)
        return {'FINISHED'}


class PVACC_OT_export_json(bpy.types.Operator, ExportHelper):
    """Export the per-cell results and the bake settings as JSON"""
    bl_idname = "pvacc.export_json"
    bl_label = "Export Cells (JSON)"
    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json", options={'HIDDEN'})

    @classmethod
    def poll(cls, context):
        return len(context.scene.pvacc.results) > 0

    def execute(self, context):
        report = json.loads(context.scene.pvacc.last_report or "{}")
        report["cells"] = _rows(context.scene)
        with open(self.filepath, "w") as f:
            stats_io.to_json(report, f)
        self.report({'INFO'}, "wrote %s" % self.filepath)
        return {'FINISHED'}


class PVACC_OT_assign_preview(bpy.types.Operator):
    """Show the false-colour result on the PV faces of the selected objects (adds the preview material)"""
    bl_idname = "pvacc.assign_preview"
    bl_label = "Assign Preview Material"
    bl_options = {'REGISTER', 'UNDO'}

    def execute(self, context):
        n = sum(bake.assign_preview(ob) for ob in target_objects(context))
        if not n:
            self.report({'WARNING'}, "no baked preview for the selected objects: bake first")
            return {'CANCELLED'}
        return {'FINISHED'}


classes = (PVACC_OT_cell_mark_new, PVACC_OT_cell_add, PVACC_OT_cell_clear, PVACC_OT_cell_select,
           PVACC_OT_bake, PVACC_OT_export_csv, PVACC_OT_export_json, PVACC_OT_assign_preview)


register, unregister = bpy.utils.register_classes_factory(classes)
