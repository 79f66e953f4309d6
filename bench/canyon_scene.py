"""Saves the street canyon of bench/radiance_canyon.py as a .blend for the
add-on: its two walls as Blender objects (one a unit cube scaled, so that the
export's transforms are exercised) and a 2 x 1 m PV panel tilted 30 degrees
to the south, its two 1 x 1 m cells the pv_cell face attribute, a UV map
over the panel.  Inside Blender:

    blender -b --factory-startup --python-exit-code 1 -P bench/canyon_scene.py -- OUT.blend

bench/blender_radiance.py bakes it with the add-on's command line and
compares the cells with Radiance.
"""
import math
import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from radiance_canyon import PANEL, WALLS  # noqa: E402


def box(name, lo, hi, scaled):
    """A box from corner lo to hi: a unit cube scaled and moved (scaled), or
    its corners in the mesh."""
    size = [b - a for a, b in zip(lo, hi)]
    centre = [(a + b) / 2 for a, b in zip(lo, hi)]
    if scaled:
        half = [0.5, 0.5, 0.5]
        location, scale = centre, size
    else:
        half = [s / 2 for s in size]
        location, scale = (0, 0, 0), (1, 1, 1)
    offset = [0, 0, 0] if scaled else centre
    corners = [(sx * half[0] + offset[0], sy * half[1] + offset[1], sz * half[2] + offset[2])
               for sz in (-1, 1) for sy in (-1, 1) for sx in (-1, 1)]
    faces = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    me = bpy.data.meshes.new(name)
    me.from_pydata(corners, [], faces)
    me.validate()
    ob = bpy.data.objects.new(name, me)
    ob.location, ob.scale = location, scale
    bpy.context.scene.collection.objects.link(ob)
    return ob


def panel():
    """The PV panel: local x across (2 m), y up the slope (1 m), +z its front;
    8 x 4 faces, cell 1 where x < 0 and cell 2 where x > 0."""
    width, height, nx, ny = PANEL["width"], PANEL["height"], 8, 4
    verts = [(-width / 2 + width * i / nx, -height / 2 + height * j / ny, 0.0)
             for j in range(ny + 1) for i in range(nx + 1)]
    faces = [(j * (nx + 1) + i, j * (nx + 1) + i + 1, (j + 1) * (nx + 1) + i + 1, (j + 1) * (nx + 1) + i)
             for j in range(ny) for i in range(nx)]
    me = bpy.data.meshes.new("Panel")
    me.from_pydata(verts, [], faces)
    me.validate()
    cells = me.attributes.new("pv_cell", 'INT', 'FACE')
    for k, (j, i) in enumerate((j, i) for j in range(ny) for i in range(nx)):
        cells.data[k].value = 1 if i < nx // 2 else 2   # 0 would be "not PV"
    uv = me.uv_layers.new(name="UVMap")
    for loop in me.loops:   # the panel's own coordinates, scaled into the unit square
        x, y, _ = verts[loop.vertex_index]
        uv.data[loop.index].uv = (x / width + 0.5, (y / height + 0.5) * height / width)
    ob = bpy.data.objects.new("Panel", me)
    ob.location = PANEL["location"]
    ob.rotation_euler = (math.radians(PANEL["tilt"]), 0, 0)   # +z turned towards -y: facing south
    bpy.context.scene.collection.objects.link(ob)
    return ob


def main():
    out = sys.argv[sys.argv.index("--") + 1]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    for k, (lo, hi) in enumerate(WALLS):
        box("Wall%d" % k, lo, hi, scaled=k == 1)
    panel()
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(out), check_existing=False)


main()
