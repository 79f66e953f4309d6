"""pvacc: accessibility of light (Acc) on PV cells, baked into UV textures.

Pure logic (engine, geometry, falsecolor, stats_io, options) works without bpy;
the Blender glue (props, operators, ui, bake) is imported only inside Blender.
"""
bl_info = {
    "name": "PV Accessibility (pvacc)",
    "author": "pvacc developers",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "3D Viewport > Sidebar > PV Acc; Properties > Render > PV Accessibility",
    "description": "Sky-weighted ambient occlusion (accessibility of light) on PV cells, "
                   "baked into float images, with per-cell statistics",
    "category": "Render",
    "support": "COMMUNITY",
}

try:
    import bpy  # noqa: F401
    _HAVE_BPY = True
except ImportError:
    _HAVE_BPY = False

if _HAVE_BPY:
    if "props" in locals():
        import importlib
        for _m in (engine, geometry, falsecolor, stats_io, options, compat, bake, props,  # noqa: F821
                   operators, layout_ops, overlay, ui):  # noqa: F821
            importlib.reload(_m)
    from . import (engine, geometry, falsecolor, stats_io, options, compat, bake, props, operators,
                   layout_ops, overlay, ui)


def register():
    props.register()
    operators.register()
    layout_ops.register()
    ui.register()
    overlay.register()


def unregister():
    overlay.unregister()
    ui.unregister()
    layout_ops.unregister()
    operators.unregister()
    props.unregister()
