"""The street canyon that bench/annual_radiance.py, bench/cie_radiance.py and
bench/blender_radiance.py bake with pvacc and with Radiance: two black walls,
five planes in their shade and a two-cell PV panel (bench/canyon_scene.py
saves it as a .blend), and what both tools need of it (the walls as pvacc's
triangles and as Radiance's polygons, the pyradiance wheel's binaries).
+x east, +y north, +z up, metres."""
import os
import subprocess

import numpy as np

# black boxes (corner, opposite corner), metres; +x east, +y north, +z up
WALLS = [((-10.0, -6.0, 0.0), (10.0, -5.5, 6.0)),   # to the south, 6 m high
         ((4.0, -5.5, 0.0), (4.5, 6.0, 4.0))]       # to the east, 4 m high


def _tilted(tilt_deg, facing_deg):
    t, f = np.radians(tilt_deg), np.radians(facing_deg)
    return (np.sin(t) * np.sin(f), np.sin(t) * np.cos(f), np.cos(t))


PLANES = [("south 30°, 5 m north of the 6 m wall", (0.0, 0.0, 0.5), _tilted(30, 180)),
          ("horizontal, in the canyon", (-3.0, 2.0, 0.2), (0.0, 0.0, 1.0)),
          ("vertical W, on the east wall", (3.9, 0.0, 1.5), (-1.0, 0.0, 0.0)),
          ("vertical N, on the south wall", (0.0, -5.45, 3.0), (0.0, 1.0, 0.0)),
          ("south 60°, at the canyon's west end", (-8.0, 3.0, 1.0), _tilted(60, 180))]
def box(lo, hi):
    """A box's 8 corners and its 6 faces (corner indices, counter-clockwise from outside)."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]], float)
    return v, [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]


def radiance_env():
    import pyradiance  # the reference venv's (tools/reference_requirements.txt)
    base = os.path.dirname(pyradiance.__file__)
    return dict(os.environ, PATH=os.path.join(base, "bin") + os.pathsep + os.environ.get("PATH", ""),
                RAYPATH=os.path.join(base, "lib"))


def run(env, cmd, stdin=b""):
    r = subprocess.run(cmd, input=stdin, capture_output=True, env=env)
    if r.returncode:
        raise RuntimeError("%s failed: %s" % (" ".join(cmd), r.stderr.decode(errors="replace")[-800:]))
    return r.stdout



def sun_direction(altitude, azimuth):
    """Unit vector(s) towards a sun at altitude and azimuth (degrees,
    clockwise from north; arrays give one row per sun)."""
    a, z = np.radians(altitude), np.radians(azimuth)
    return np.stack([np.cos(a) * np.sin(z), np.cos(a) * np.cos(z), np.sin(a)], axis=-1)


def pvacc_scene(engine, ctx, walls):
    """A committed pvacc scene of the walls (black boxes)."""
    scene = engine.Scene(ctx)
    for lo, hi in walls:
        v, faces = box(lo, hi)
        scene.add_instance(scene.add_mesh("wall", v, [(f[0], f[1], f[2]) for f in faces] +
                                          [(f[0], f[2], f[3]) for f in faces]))
    scene.commit()
    return scene


def radiance_octree(env, tmp, walls, sky_lines, name="scene"):
    """An octree of the sky's lines and the walls (black polygons); its path."""
    lines = list(sky_lines) + ["void plastic black 0 0 5 0 0 0 0 0"]
    for b, (lo, hi) in enumerate(walls):
        v, faces = box(lo, hi)
        for k, face in enumerate(faces):
            lines.append("black polygon wall%d_%d 0 0 12 %s" % (
                b, k, " ".join("%.9g %.9g %.9g" % tuple(v[i]) for i in face)))
    rad, octree = os.path.join(tmp, name + ".rad"), os.path.join(tmp, name + ".oct")
    with open(rad, "w") as f:
        f.write("\n".join(lines) + "\n")
    with open(octree, "wb") as f:
        f.write(run(env, ["oconv", rad]))
    return octree


def sensors(planes=None):
    """rtrace / rcontrib input lines of the planes: position and normal."""
    return "".join("%.9g %.9g %.9g %.9g %.9g %.9g\n" % (*p, *n) for _, p, n in (planes or PLANES)).encode()


# A PV panel for the add-on's bake (bench/canyon_scene.py): 2 m across, 1 m up its slope, tilted
# 30 degrees to the south with its centre 1 m high, two 1 x 1 m cells side by side (cell 0 west).
PANEL = {"width": 2.0, "height": 1.0, "location": (0.0, 0.0, 1.0), "tilt": 30.0}


def panel_points(cell, n):
    """An n x n grid of cell centres over one of the panel's cells (world
    coordinates, each standing for an equal share of its area) and the
    panel's normal."""
    t = np.radians(PANEL["tilt"])
    x0 = -PANEL["width"] / 2 + cell * PANEL["width"] / 2
    s = (np.arange(n) + 0.5) / n
    x, y = np.meshgrid(x0 + s * PANEL["width"] / 2, (s - 0.5) * PANEL["height"])
    local = np.stack([x.ravel(), y.ravel()], axis=1)
    world = np.stack([local[:, 0], local[:, 1] * np.cos(t), local[:, 1] * np.sin(t)], axis=1)
    return world + np.asarray(PANEL["location"]), np.array([0.0, -np.sin(t), np.cos(t)])


def write_page(out_dir, name, lines):
    """Prints a page's lines and writes them to out_dir/name."""
    text = "\n".join(lines) + "\n"
    print(text)
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, name), "w") as f:
        f.write(text)
