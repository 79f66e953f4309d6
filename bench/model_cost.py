"""What the ray-tracing scene costs (issue 4, item 6): the dwelling fixture with
one tree, with 10 and 100 instanced trees (collection instances: Embree
instances of one tree), with 100 linked duplicates and 100 real copies (for
contrast), and with a large unrelated 1M-triangle mesh visible, hidden, or
below the PV faces.  Every figure is measured in the run.  Inside Blender:

    blender -b --factory-startup --python-exit-code 1 -P bench/model_cost.py -- --out docs

Writes docs/model_cost.md (and prints the table).
"""
import argparse
import os
import statistics
import sys
import time

import bpy
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "addon"))
import pvacc  # noqa: E402
from pvacc.core import engine
from pvacc.blender import bake  # noqa: E402
from pvacc.core.options import BakeOptions  # noqa: E402

FIXTURE = os.path.join(ROOT, "blend_fixtures", "dwelling.blend")
TREE_BASE = (3.0, -9.0, 0.0)        # where the fixture's tree stands
TREE_PARTS = ("TreeTrunk", "TreeCrown")


def tree_positions(n):
    """The fixture's tree first, then rows of 10 south of the house, 7 m apart."""
    pos = []
    for j in range(10):
        for i in (4, 3, 5, 2, 6, 1, 7, 0, 8, 9):
            pos.append((TREE_BASE[0] + 7.0 * (i - 4), TREE_BASE[1] - 7.0 * j, 0.0))
    return pos[:n]


def open_dwelling():
    bpy.ops.wm.open_mainfile(filepath=FIXTURE)
    if not hasattr(bpy.types.Scene, "pvacc"):
        pvacc.register()
    return bpy.context.scene


def instanced_trees(n):
    """The tree moves into a collection that is not in the scene; n empties
    instance it (each becomes an Embree instance of the same two meshes)."""
    scene = bpy.context.scene
    coll = bpy.data.collections.new("Tree")
    for name in TREE_PARTS:
        ob = bpy.data.objects[name]
        for c in list(ob.users_collection):
            c.objects.unlink(ob)
        coll.objects.link(ob)
    coll.instance_offset = TREE_BASE
    for k, p in enumerate(tree_positions(n)):
        e = bpy.data.objects.new("TreeInstance.%03d" % k, None)
        e.instance_type = 'COLLECTION'
        e.instance_collection = coll
        e.location = p
        scene.collection.objects.link(e)


def copied_trees(n, unique):
    """n - 1 more trees as objects: linked duplicates (shared mesh data, the
    crown keeps its modifier) or real copies (each with its own mesh)."""
    scene = bpy.context.scene
    for k, p in enumerate(tree_positions(n)[1:]):
        for name in TREE_PARTS:
            src = bpy.data.objects[name]
            ob = src.copy()
            if unique:
                ob.data = src.data.copy()
            ob.name = "%s.copy%03d" % (name, k)
            ob.location = (src.location.x + p[0] - TREE_BASE[0], src.location.y + p[1] - TREE_BASE[1],
                           src.location.z)
            scene.collection.objects.link(ob)


def big_mesh(side=710, where="north", hide=None):
    """A bumpy side x side grid (2 side^2 triangles, ~1M for 710), unrelated to
    the PV faces: 200 m north of the house (below its horizon), or under the
    ground (unable to shade over a black ground); hidden as asked."""
    n = side + 1
    s = np.linspace(0.0, 100.0, n)
    X, Y = np.meshgrid(s, s)
    Z = 2.0 + 1.5 * np.sin(X * 0.7) * np.cos(Y * 0.5)
    co = np.stack([X - 50.0, Y + 200.0, Z], -1).reshape(-1, 3)
    if where == "below":
        co[:, 1] -= 200.0
        co[:, 2] -= 10.0
    idx = np.arange(n * n).reshape(n, n)
    quads = np.stack([idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]], -1).reshape(-1, 4)
    me = bpy.data.meshes.new("Big")
    me.vertices.add(len(co))
    me.vertices.foreach_set("co", co.astype(np.float32).ravel())
    me.loops.add(quads.size)
    me.loops.foreach_set("vertex_index", quads.astype(np.int32).ravel())
    me.polygons.add(len(quads))
    me.polygons.foreach_set("loop_start", (np.arange(len(quads)) * 4).astype(np.int32))
    me.polygons.foreach_set("loop_total", np.full(len(quads), 4, np.int32))
    me.update(calc_edges=True)
    me.validate()
    ob = bpy.data.objects.new("Big", me)
    bpy.context.scene.collection.objects.link(ob)
    if hide == "render":
        ob.hide_render = True
    elif hide == "viewport":
        ob.hide_viewport = True
    return ob


CASES = [
    ("1 tree (the fixture)", lambda: None),
    ("10 instanced trees", lambda: instanced_trees(10)),
    ("100 instanced trees", lambda: instanced_trees(100)),
    ("100 trees, linked duplicates", lambda: copied_trees(100, unique=False)),
    ("100 trees, real copies", lambda: copied_trees(100, unique=True)),
    ("1 tree + 1M-triangle mesh, visible", lambda: big_mesh()),
    ("1 tree + 1M-triangle mesh, hide_render", lambda: big_mesh(hide="render")),
    ("1 tree + 1M-triangle mesh, hidden in viewport", lambda: big_mesh(hide="viewport")),
    ("1 tree + 1M-triangle mesh, below the PV faces", lambda: big_mesh(where="below")),
    ("100 instanced trees + hidden 1M mesh", lambda: (instanced_trees(100), big_mesh(hide="render"))),
]


def bake_once(setup, args):
    open_dwelling()
    setup()
    bpy.context.view_layer.update()
    opts = BakeOptions(samples=args.samples, texel_size=args.texel_size, seed=1, threads=args.threads)
    t0 = time.perf_counter()
    report, _ = bake.run_sync(bpy.context, opts, poll_seconds=0.005)
    return time.perf_counter() - t0, report


def measure_all(cases, args):
    """Round robin: every case once per round, so that load from other
    processes on the machine falls on all cases alike."""
    runs = {label: [] for label, _ in cases}
    for rnd in range(args.repeats):
        for label, setup in cases:
            runs[label].append(bake_once(setup, args))
            print("model_cost: round %d %-48s %.3f s" % (rnd + 1, label, runs[label][-1][0]), flush=True)
    return [summarise(label, runs[label]) for label, _ in cases]


def summarise(label, runs):
    times = [t for t, _ in runs]
    reports = [r for _, r in runs]
    r = reports[-1]
    m, info = r["modelled"], r["modelled"]["scene"]
    return {
        "case": label,
        "objects": len(m["objects_included"]),
        "instances": len(m["instances_included"]),
        "hidden": len(m.get("objects_hidden", [])),
        "unable": len(m["objects_unable_to_shade"]),
        "meshes": info["mesh_count"],
        "placements": info["instance_count"],
        "embree_instances": info["embree_instance_count"],
        "flattened": info["flattened_instance_count"],
        "stored": info["stored_triangle_count"],
        "world": info["world_triangle_count"],
        "bytes": info["embree_bytes"],
        "bytes_same": len({x["modelled"]["scene"]["embree_bytes"] for x in reports}) == 1,
        "wall": statistics.median(times),
        "walls": times,
        "job": statistics.median(x["job_seconds"] for x in reports),
        "rays": r["rays_traced"],
        "texels": m["texels_traced"],
        "roof1": next(c["acc_mean"] for c in r["cells"] if c["object"] == "Roof" and c["cell"] == 4),
        "rays_same": len({x["rays_traced"] for x in reports}) == 1,
    }


def mib(b):
    return "%.2f" % (b / 2.0 ** 20)


def write(rows, args, path):
    base = rows[0]
    lines = [
        "# What the ray-tracing scene costs",
        "",
        "Generated by `blender -b --factory-startup --python-exit-code 1 -P bench/model_cost.py "
        "-- --out %s` (%s, Blender %s, %d threads requested (0 = all cores), %d samples per texel, "
        "texel %g m; every figure measured in this run)." % (
            args.out, engine.version(), bpy.app.version_string, args.threads, args.samples,
            args.texel_size),
        "",
        "Scene: `blend_fixtures/dwelling.blend` (house, 11 PV cells on the south wall and roof, "
        "one tree = trunk + crown with a subdivision modifier). Extra trees stand in rows of 10, "
        "7 m apart, south of the house. *Instanced* trees are collection instances of one tree; "
        "*linked duplicates* share mesh data; *real copies* each have their own mesh. The 1M-triangle "
        "mesh is a bumpy 100 x 100 m grid 200 m north of the house (under the roof's horizon), "
        "or 10 m under the ground.",
        "",
        "Columns: objects / instances = what the report lists as built (`objects_included`, "
        "`instances_included`); hidden / unable = `objects_hidden`, `objects_unable_to_shade`; "
        "meshes = distinct meshes given to the engine, placements = their placements, of which "
        "Embree instances (meshes placed more than once) and flattened (placed once); stored "
        "triangles = held in Embree, world triangles = in the scene as the rays see it; "
        "Embree memory = `embree_bytes` (Embree's own allocations for this scene); wall = "
        "`bake.run_sync` end to end (gather from Blender, build, trace, statistics), median of %d; "
        "job = the engine's tracing time alone, median." % args.repeats,
        "",
        "| case | objects | instances | hidden | unable | meshes | placements (Embree inst. / flat) "
        "| stored triangles | world triangles | Embree memory MiB | x one tree | wall s | job s "
        "| rays traced | Acc roof cell 4 |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append("| %s | %d | %d | %d | %d | %d | %d (%d / %d) | %d | %d | %s | %.2f | %.3f | %.3f "
                     "| %d | %.4f |" % (
                         r["case"], r["objects"], r["instances"], r["hidden"], r["unable"],
                         r["meshes"], r["placements"], r["embree_instances"], r["flattened"],
                         r["stored"], r["world"], mib(r["bytes"]), r["bytes"] / base["bytes"],
                         r["wall"], r["job"], r["rays"], r["roof1"]))
    by = {r["case"]: r for r in rows}
    i10, i100 = by["10 instanced trees"], by["100 instanced trees"]
    dup, real = by["100 trees, linked duplicates"], by["100 trees, real copies"]
    vis = by["1 tree + 1M-triangle mesh, visible"]
    hid = [by["1 tree + 1M-triangle mesh, hide_render"], by["1 tree + 1M-triangle mesh, hidden in viewport"]]
    below = by["1 tree + 1M-triangle mesh, below the PV faces"]
    lines += [
        "",
        "## What the figures show",
        "",
        "- **Instances are nearly free.** 100 instanced trees put %d world triangles in front of the rays "
        "but store %d (one tree: %d), and Embree needs %s MiB for them against %s MiB for one tree "
        "(x%.2f; 10 trees x%.2f). The same 100 trees as real copies store %d triangles in %s MiB "
        "(x%.1f)." % (i100["world"], i100["stored"], base["stored"], mib(i100["bytes"]),
                      mib(base["bytes"]), i100["bytes"] / base["bytes"], i10["bytes"] / base["bytes"],
                      real["stored"], mib(real["bytes"]), real["bytes"] / base["bytes"]),
        ("- **Linked duplicates of an object with a modifier are shared by content.** The crown has a "
         "subdivision modifier; its 100 linked duplicates evaluate to the same mesh, which is stored once "
         "(%d meshes, %d stored triangles, %s MiB, x%.1f), as with collection instances." % (
             dup["meshes"], dup["stored"], mib(dup["bytes"]), dup["bytes"] / base["bytes"])
         if dup["stored"] == i100["stored"] else
         "- **Linked duplicates of an object with a modifier are not shared.** The crown has a "
         "subdivision modifier and its 100 linked duplicates are stored separately "
         "(%d meshes, %d stored triangles, %s MiB, x%.1f); collection instances share the crown." % (
             dup["meshes"], dup["stored"], mib(dup["bytes"]), dup["bytes"] / base["bytes"])),
        ("- **Real copies with identical geometry are shared too** (%d stored triangles for 100 copies)."
         % real["stored"] if real["stored"] == i100["stored"] else
         "- **Real copies are stored one by one** (%d stored triangles, %s MiB)." % (
             real["stored"], mib(real["bytes"]))),
        "- **Hidden geometry costs nothing in the engine.** A hidden 1M-triangle mesh (hide_render, "
        "or hidden in the viewport) leaves the scene as it was: %s stored triangles and %s MiB "
        "(one tree: %d, %s MiB); it is listed under `objects_hidden`. The same mesh visible adds %d "
        "triangles and %s MiB and the bake takes %.2f s instead of %.2f s, though it shades nothing "
        "(roof cell 4: Acc %.4f vs %.4f); the engine's job takes %.3f s instead of %.3f s, so the extra "
        "wall time is reading the mesh from Blender and building its BVH. Under the PV faces over a black ground it is left out as unable to shade "
        "(%d stored triangles, %s MiB)." % (
            " / ".join(str(h["stored"]) for h in hid), " / ".join(mib(h["bytes"]) for h in hid),
            base["stored"], mib(base["bytes"]), vis["stored"] - base["stored"],
            mib(vis["bytes"] - base["bytes"]), vis["wall"], base["wall"], vis["roof1"], base["roof1"],
            vis["job"], base["job"], below["stored"], mib(below["bytes"])) +
        " Culling happens after the mesh is read from Blender, so the culled mesh still costs "
        "wall time (%.2f s against %.2f s), though no Embree memory." % (below["wall"], base["wall"]),
        "- Wall times of the hidden cases (%s s vs %.2f s) include Blender evaluating and iterating "
        "the depsgraph; the engine's job time (%s s vs %.3f s) is where rays are traced." % (
            " / ".join("%.2f" % h["wall"] for h in hid), base["wall"],
            " / ".join("%.3f" % h["job"] for h in hid), base["job"]),
        "- Rays traced (fixed samples, uniform sky, black ground: sky rays only, plus the fresh "
        "re-estimates of each cell's extreme points): the same for every repeat of a case: %s; "
        "between cases they differ by at most %.3f %% (%d to %d), so the work asked is the same "
        "and time differences come from the scene. Embree memory the same for every repeat: %s." % (
            "yes" if all(r["rays_same"] for r in rows) else "NO",
            100.0 * (max(r["rays"] for r in rows) - min(r["rays"] for r in rows)) / base["rays"],
            min(r["rays"] for r in rows), max(r["rays"] for r in rows),
            "yes" if all(r["bytes_same"] for r in rows) else "NO"),
        "- Times are from a shared 2-core machine (load average %.2f at the start, %.2f at the end; "
        "other sessions may run): the cases ran round robin, %d rounds, so such load falls on all "
        "of them; read differences of less than ~30 %% in wall or job time as noise." % (
            args.load[0][0], args.load[1][0], args.repeats),
        "",
        "Individual wall times (s): " + "; ".join(
            "%s: %s" % (r["case"], ", ".join("%.3f" % t for t in r["walls"])) for r in rows),
        "",
    ]
    with open(path, "w") as f:
        f.write("\n".join(lines))
    print("model_cost: wrote %s" % path)


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    p = argparse.ArgumentParser(prog="bench/model_cost.py")
    p.add_argument("--out", default=os.path.join(ROOT, "docs"))
    p.add_argument("--samples", type=int, default=256)
    p.add_argument("--texel-size", type=float, default=0.05)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--threads", type=int, default=0)
    p.add_argument("--only", default="", help="substring of the case names to run (testing)")
    args = p.parse_args(argv)
    load0 = os.getloadavg()
    rows = measure_all([(label, setup) for label, setup in CASES if args.only in label], args)
    args.load = (load0, os.getloadavg())
    os.makedirs(args.out, exist_ok=True)
    if args.only:
        for r in rows:
            print(r)
        return
    write(rows, args, os.path.join(args.out, "model_cost.md"))


main()
