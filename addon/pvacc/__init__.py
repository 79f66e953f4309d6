"""pvacc: accessibility of light (Acc) on PV cells, baked into UV textures.

Layout (as glTF-Blender-IO does it): core/ is the Blender-free logic (numpy,
ctypes: the native library's bindings, texel planning, options, outputs,
statistics I/O), tested without Blender; blender/ is the thin bpy glue
(scene reading, properties, operators, panels, viewport drawing), imported
only inside Blender.  cli.py is the headless command line.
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
    from .core import engine, geometry, falsecolor, stats_io, options
    from .blender import compat, bake, props, operators, layout_ops, overlay, ui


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
