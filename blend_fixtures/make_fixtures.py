"""Builds the pvacc fixture scenes with bpy and saves them next to this script.

    blender -b --python-exit-code 1 -P blend_fixtures/make_fixtures.py [-- NAME ...]

calculator.blend  pocket calculator 150 x 80 x 15 mm, PV cell sunken 1 mm (paper, 3.1)
curved.blend      curved PV element, constant bending radius, facing up (paper, 3.2)
dwelling.blend    house with a tree shading the south wall and roof, PV on both (paper, 3.3)
well.blend        1 x 1 m horizontal cell at the bottom of a black 1 x 1 x 1 m well
                  (closed form: mean Acc = Hottel's view factor of opposed squares)

Dimensions in metres, +Z up, +Y north.  Every PV face has a UV map (non-overlapping
within the PV faces); PV cells are the INT face attribute pv_cell.
"""
import math
import os
import sys

import bmesh
import bpy
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "addon"))


def reset():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    try:
        import pvacc
        if not hasattr(bpy.types.Scene, "pvacc"):
            pvacc.register()
    except Exception as e:  # noqa: BLE001 - the scenes do not need the add-on
        print("make_fixtures: add-on not registered (%s); scene settings not stored" % e)
    scene = bpy.context.scene
    scene.unit_settings.system = 'METRIC'
    return scene


def grid(origin, u, v, nu, nv):
    """Quads of a parallelogram grid: vertices (N, 3) and faces (M, 4), front = u x v."""
    o, u, v = (np.asarray(a, dtype=np.float64) for a in (origin, u, v))
    s = np.linspace(0, 1, nu + 1)
    t = np.linspace(0, 1, nv + 1)
    S, T = np.meshgrid(s, t)                       # (nv+1, nu+1)
    verts = o + S[..., None] * u + T[..., None] * v
    idx = np.arange((nu + 1) * (nv + 1)).reshape(nv + 1, nu + 1)
    faces = np.stack([idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]], axis=-1)
    return verts.reshape(-1, 3), faces.reshape(-1, 4)


class MeshBuilder:
    """Accumulates polygons (with per-face pv_cell and per-vertex UVs)."""

    def __init__(self):
        self.verts, self.faces, self.cells, self.uvs = [], [], [], []
        self.n = 0

    def add(self, verts, faces, cells=0, uv=None):
        verts = np.asarray(verts, dtype=np.float64)
        if uv is None:
            uv = np.zeros((len(verts), 2))
        cells = np.broadcast_to(np.asarray(cells, dtype=np.int32), (len(faces),))
        self.verts.append(verts)
        self.uvs.append(np.asarray(uv, dtype=np.float64))
        for f, c in zip(faces, cells):
            self.faces.append([int(i) + self.n for i in f])
            self.cells.append(int(c))
        self.n += len(verts)

    def build(self, name, recalc_normals=False):
        verts = np.concatenate(self.verts)
        uvs = np.concatenate(self.uvs)
        me = bpy.data.meshes.new(name)
        me.from_pydata(verts.tolist(), [], self.faces)
        if recalc_normals:
            bm = bmesh.new()
            bm.from_mesh(me)
            bmesh.ops.recalc_face_normals(bm, faces=bm.faces)
            bm.to_mesh(me)
            bm.free()
        me.validate()
        attr = me.attributes.new("pv_cell", 'INT', 'FACE')
        cells = np.zeros(len(me.polygons), dtype=np.int32)
        cells[:len(self.cells)] = self.cells
        attr.data.foreach_set("value", cells)
        layer = me.uv_layers.new(name="UVMap")
        lv = np.zeros(len(me.loops), dtype=np.int32)
        me.loops.foreach_get("vertex_index", lv)
        layer.data.foreach_set("uv", uvs[lv].astype(np.float32).ravel())
        me.update()
        return me


def add_object(name, me, location=(0, 0, 0), collection=None):
    ob = bpy.data.objects.new(name, me)
    ob.location = location
    (collection or bpy.context.scene.collection).objects.link(ob)
    return ob


def box_mesh(name, sx, sy, sz):
    b = MeshBuilder()
    x, y, z = sx / 2, sy / 2, sz
    v = [(-x, -y, 0), (x, -y, 0), (x, y, 0), (-x, y, 0), (-x, -y, z), (x, -y, z), (x, y, z), (-x, y, z)]
    f = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    b.add(v, f)
    return b.build(name)


def set_texel(scene, size):
    if hasattr(scene, "pvacc"):
        scene.pvacc.texel_size = size


def save(name):
    path = os.path.join(HERE, name + ".blend")
    bpy.ops.wm.save_as_mainfile(filepath=path, check_existing=False, compress=False)
    print("make_fixtures: wrote %s" % path)


# ------------------------------------------------------------- calculator

def calculator():
    scene = reset()
    W, L, T = 0.080, 0.150, 0.015           # width (x), length (y), height (z)
    cx0, cx1, cy0, cy1 = 0.010, 0.070, 0.112, 0.130   # PV cell 60 x 18 mm
    depth = 0.001                            # sunken 1 mm
    xs, ys = [0.0, cx0, cx1, W], [0.0, cy0, cy1, L]
    top = [(x, y, T) for y in ys for x in xs]           # index = 4 * iy + ix
    rec = [(cx0, cy0, T - depth), (cx1, cy0, T - depth), (cx1, cy1, T - depth), (cx0, cy1, T - depth)]
    bot = [(0, 0, 0), (W, 0, 0), (W, L, 0), (0, L, 0)]
    v = top + rec + bot
    R, B = 16, 20
    t = lambda ix, iy: 4 * iy + ix  # noqa: E731
    faces = []
    for iy in range(3):
        for ix in range(3):
            if (ix, iy) != (1, 1):
                faces.append((t(ix, iy), t(ix + 1, iy), t(ix + 1, iy + 1), t(ix, iy + 1)))
    # recess walls and floor (the PV cell)
    faces += [(t(1, 1), R + 0, R + 1, t(2, 1)), (t(2, 1), R + 1, R + 2, t(2, 2)),
              (t(2, 2), R + 2, R + 3, t(1, 2)), (t(1, 2), R + 3, R + 0, t(1, 1))]
    pv = len(faces)
    faces.append((R + 0, R + 1, R + 2, R + 3))
    # sides (n-gons through the top grid's edge vertices) and bottom
    faces += [(B + 0, B + 1, t(3, 0), t(2, 0), t(1, 0), t(0, 0)),
              (B + 1, B + 2, t(3, 3), t(3, 2), t(3, 1), t(3, 0)),
              (B + 2, B + 3, t(0, 3), t(1, 3), t(2, 3), t(3, 3)),
              (B + 3, B + 0, t(0, 0), t(0, 1), t(0, 2), t(0, 3)),
              (B + 0, B + 3, B + 2, B + 1)]
    cells = np.zeros(len(faces), dtype=np.int32)
    cells[pv] = 1
    vv = np.array(v)
    side = max(cx1 - cx0, cy1 - cy0)
    uv = np.stack([(vv[:, 0] - cx0) / side, (vv[:, 1] - cy0) / side], axis=1)
    b = MeshBuilder()
    b.add(v, faces, cells, uv)
    me = b.build("Calculator", recalc_normals=True)
    add_object("Calculator", me, (-W / 2, -L / 2, 0))
    # 4 x 5 keys: linked duplicates of one mesh (instances in Embree)
    key = box_mesh("Key", 0.012, 0.008, 0.002)
    for i in range(4):
        for j in range(5):
            add_object("Key.%d%d" % (i, j), key,
                       (-W / 2 + 0.013 + i * 0.018, -L / 2 + 0.012 + j * 0.015, T))
    set_texel(scene, 0.00025)
    save("calculator")


# ----------------------------------------------------------------- curved

def curved():
    scene = reset()
    R = 0.15                # bending radius
    width = 0.10            # each of the two cells, along the axis (y)
    gap = 0.01
    n_arc = 24              # facets over the 90 degree arc
    phi = np.linspace(0.0, math.pi / 2, n_arc + 1)   # tilt from horizontal (top) to vertical
    b = MeshBuilder()
    for c, (y0, y1) in enumerate([(-gap / 2 - width, -gap / 2), (gap / 2, gap / 2 + width)]):
        xs, zs = R * np.sin(phi), R * np.cos(phi)
        v = np.concatenate([np.stack([xs, np.full_like(xs, y0), zs], 1),
                            np.stack([xs, np.full_like(xs, y1), zs], 1)])
        m = n_arc + 1
        # front faces point away from the bending axis (checked below)
        f = [(k, k + 1, m + k + 1, m + k) for k in range(n_arc)]
        s = R * phi                          # unrolled arc length
        L = R * math.pi / 2 * 1.02
        uv = np.concatenate([np.stack([s / L, np.full_like(s, 0.02 + 0.49 * c)], 1),
                             np.stack([s / L, np.full_like(s, 0.02 + 0.49 * c + width / L)], 1)])
        b.add(v, f, c + 1, uv)
    me = b.build("CurvedPV")
    # make sure the front faces point away from the axis (upwards)
    nz = np.zeros(len(me.polygons) * 3)
    me.polygons.foreach_get("normal", nz)
    if nz.reshape(-1, 3)[:, 2].mean() < 0:
        me.flip_normals()
    add_object("CurvedPV", me, (0, 0, 0.05))
    set_texel(scene, 0.002)
    save("curved")


# --------------------------------------------------------------- dwelling

def dwelling():
    scene = reset()
    X, Y, H = 10.0, 8.0, 6.0
    pitch = math.radians(35.0)
    ridge = H + (Y / 2) * math.tan(pitch)
    # walls: south wall holds 3 PV cells (2 x 2 m) in its middle row
    b = MeshBuilder()
    v, f = grid((-X / 2, -Y / 2, 0), (X, 0, 0), (0, 0, H), 5, 3)
    cells = np.zeros(len(f), dtype=np.int32)
    for k, col in enumerate((1, 2, 3)):
        cells[1 * 5 + col] = k + 1
    uv = np.stack([(v[:, 0] + X / 2) / X, v[:, 2] / X], 1)
    b.add(v, f, cells, uv)
    for o, u, w in [((X / 2, Y / 2, 0), (-X, 0, 0), (0, 0, H)),
                    ((X / 2, -Y / 2, 0), (0, Y, 0), (0, 0, H)),
                    ((-X / 2, Y / 2, 0), (0, -Y, 0), (0, 0, H))]:
        v, f = grid(o, u, w, 1, 1)
        b.add(v, f)
    b.add([(X / 2, -Y / 2, H), (X / 2, Y / 2, H), (X / 2, 0, ridge)], [(0, 1, 2)])
    b.add([(-X / 2, Y / 2, H), (-X / 2, -Y / 2, H), (-X / 2, 0, ridge)], [(0, 1, 2)])
    add_object("Walls", b.build("Walls"))

    # roof: south plane 6 x 3 faces, the middle 4 x 2 carry 8 PV modules
    over = 0.4
    eave_z = H - over * math.tan(pitch)
    b = MeshBuilder()
    u = (X + 2 * over, 0, 0)
    w = (0, Y / 2 + over, (Y / 2 + over) * math.tan(pitch))
    v, f = grid((-X / 2 - over, -Y / 2 - over, eave_z), u, w, 6, 3)
    cells = np.zeros(len(f), dtype=np.int32)
    n = 0
    for row in (0, 1):
        for col in (1, 2, 3, 4):
            n += 1
            cells[row * 6 + col] = n
    along = (v[:, 0] + X / 2 + over) / (X + 2 * over)
    up = np.hypot(v[:, 1] - v[0, 1], v[:, 2] - v[0, 2]) / (X + 2 * over)
    b.add(v, f, cells, np.stack([along, up], 1))
    v, f = grid((X / 2 + over, Y / 2 + over, eave_z), (-(X + 2 * over), 0, 0),
                (0, -(Y / 2 + over), (Y / 2 + over) * math.tan(pitch)), 1, 1)
    b.add(v, f)
    add_object("Roof", b.build("Roof"))

    # tree south-east of the house: trunk and a crown with a subdivision modifier
    trunk = bpy.data.meshes.new("Trunk")
    bm = bmesh.new()
    bmesh.ops.create_cone(bm, cap_ends=True, segments=12, radius1=0.25, radius2=0.2, depth=4.0)
    bmesh.ops.translate(bm, verts=bm.verts, vec=(0, 0, 2.0))
    bm.to_mesh(trunk)
    bm.free()
    add_object("TreeTrunk", trunk, (3.0, -9.0, 0.0))
    crown = bpy.data.meshes.new("Crown")
    bm = bmesh.new()
    bmesh.ops.create_icosphere(bm, subdivisions=2, radius=2.8)
    bm.to_mesh(crown)
    bm.free()
    ob = add_object("TreeCrown", crown, (3.0, -9.0, 6.5))
    ob.scale = (1.0, 1.0, 1.2)
    mod = ob.modifiers.new("Subdivision", 'SUBSURF')
    mod.levels = mod.render_levels = 1
    set_texel(scene, 0.05)
    save("dwelling")


# ------------------------------------------------------------------- well

def well():
    scene = reset()
    a = b_ = c = 1.0
    cell = MeshBuilder()
    v = [(0, 0, 0), (a, 0, 0), (a, b_, 0), (0, b_, 0)]
    cell.add(v, [(0, 1, 2, 3)], 1, np.array(v)[:, :2] / max(a, b_))
    add_object("WellCell", cell.build("WellCell"))
    walls = MeshBuilder()
    # inward-facing black walls, exactly around the cell
    for o, u, w in [((0, 0, 0), (0, 0, c), (a, 0, 0)), ((a, 0, 0), (0, 0, c), (0, b_, 0)),
                    ((a, b_, 0), (0, 0, c), (-a, 0, 0)), ((0, b_, 0), (0, 0, c), (0, -b_, 0))]:
        gv, gf = grid(o, u, w, 1, 1)
        walls.add(gv, gf)
    add_object("WellWalls", walls.build("WellWalls"))
    set_texel(scene, 1.0 / 64)
    save("well")


FIXTURES = {"calculator": calculator, "curved": curved, "dwelling": dwelling, "well": well}

if __name__ == "__main__":
    names = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else list(FIXTURES)
    for name in names:
        FIXTURES[name]()
