"""The result over the 3D view (bpy glue): a legend of the false-colour scale
and each cell's mean Acc at its centre, drawn with Blender's gpu and blf
modules after every redraw while Scene.pvacc.show_overlay is on.  Nothing is
drawn without results, and nothing at all headless (no redraws)."""
import blf
import bpy
import gpu
from bpy_extras.view3d_utils import location_3d_to_region_2d
from gpu_extras.batch import batch_for_shader

from ..core import falsecolor
from . import compat

_handle = None
FONT = 0


def _rect(shader, x0, y0, x1, y1, colour):
    batch = batch_for_shader(shader, 'TRIS', {"pos": [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]},
                             indices=[(0, 1, 2), (0, 2, 3)])
    shader.uniform_float("color", colour)
    batch.draw(shader)


def _text(x, y, text, size=13, colour=(1, 1, 1, 1)):
    compat.blf_size(FONT, size)
    blf.color(FONT, 0, 0, 0, 0.85)
    blf.position(FONT, x + 1, y - 1, 0)
    blf.draw(FONT, text)
    blf.color(FONT, *colour)
    blf.position(FONT, x, y, 0)
    blf.draw(FONT, text)


def visible_right_edge(area, region):
    """x (in the region) where the sidebar starts: with region overlap (the
    default) the 3D view's WINDOW region runs on under the sidebar, which
    would hide a legend drawn at the region's own right edge."""
    right = region.width
    for r in (area.regions if area else ()):
        if r.type == 'UI' and r.width > 1 and r.x > region.x:
            right = min(right, r.x - region.x)
    return right


def label_fits(box, placed):
    """True when the box (x0, y0, x1, y1) overlaps none of those placed."""
    return all(box[2] <= b[0] or b[2] <= box[0] or box[3] <= b[1] or b[3] <= box[1] for b in placed)


def draw_legend(shader, region, right, steps=32, top=1.0, unit="Acc"):
    x0, y0, w, h = right - 90, 40, 18, min(240, region.height - 120)
    if h < 60:
        return
    _rect(shader, x0 - 8, y0 - 22, x0 + 78, y0 + h + 26, (0.1, 0.1, 0.1, 0.75))
    for k in range(steps):
        v = (k + 0.5) / steps
        r, g, b = (float(c) for c in falsecolor.colormap(v, 0.0, 1.0))
        _rect(shader, x0, y0 + h * k / steps, x0 + w, y0 + h * (k + 1) / steps, (r, g, b, 1.0))
    for k in range(5):
        f = k / 4
        _text(x0 + w + 6, y0 + h * f - 5, ("%.0f" if top >= 10 else "%.2f") % (f * top), size=12)
    _text(x0 - 4, y0 + h + 10, unit, size=13)


def draw(context=None):
    context = context or bpy.context
    scene = context.scene
    props = getattr(scene, "pvacc", None)
    if props is None or not props.show_overlay or not len(props.results):
        return
    region, rv3d = context.region, context.region_data
    if region is None or rv3d is None:
        return
    shader = compat.builtin_shader("UNIFORM_COLOR")
    gpu.state.blend_set('ALPHA')
    draw_legend(shader, region, visible_right_edge(context.area, region), top=props.legend_max,
                unit=props.legend_unit)
    placed = []
    for row in props.results:
        p = location_3d_to_region_2d(region, rv3d, row.centre)
        if p is None:
            continue
        label = "%.0f kWh/m²" % row.irradiation_kwh_m2 if row.irradiation_kwh_m2 >= 0 else "%.3f" % row.acc_mean
        compat.blf_size(FONT, 14)
        w, h = blf.dimensions(FONT, label)
        box = (p.x - w / 2 - 4, p.y - 5, p.x + w / 2 + 4, p.y + h + 3)
        if not label_fits(box, placed):
            continue       # over another cell's label: unreadable both; zoom in or pick it in the list
        placed.append(box)
        _rect(shader, *box, (0.05, 0.05, 0.05, 0.6))
        _text(p.x - w / 2, p.y, label, size=14)
    gpu.state.blend_set('NONE')


def register():
    global _handle
    if _handle is None and not bpy.app.background:
        _handle = bpy.types.SpaceView3D.draw_handler_add(draw, (), 'WINDOW', 'POST_PIXEL')


def unregister():
    global _handle
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, 'WINDOW')
        _handle = None
