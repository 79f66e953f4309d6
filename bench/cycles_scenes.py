"""Cycles' AO bake and pvacc on scenes without a closed form (issue 12): the
dwelling's roof and a courtyard, in one Blender run.

docs/cycles.md compares the two engines where every texel has an exact value
(the well, the calculator).  Buildings have none, so here every run is scored
against a reference: a pvacc run of --reference-samples stratified samples
per texel with an independent seed, whose own variance is subtracted; Cycles
at 1024 samples with two seeds checks that reference independently (the two
engines must agree to their noise, or the comparison is void).

Both scenes are closed below the horizon, so that Cycles' AO (every direction
of the face's hemisphere that meets nothing counts as open) is Acc under the
uniform sky over a black ground (DESIGN.md 1):

- dwelling: blend_fixtures/dwelling.blend, its 35 degree south roof (8 PV
  modules) over a 200 x 200 km ground plane added for both engines (the
  horizon's gap below it, at most 1e-4 rad, changes a tilted face's AO by
  at most 1e-4);
- courtyard: generated here, a 12 x 12 m horizontal floor in 4 PV cells,
  closed by blocks 6-12 m high with a 3 m passage, and a free-standing wall
  in the court (a shadow edge across two cells).

For each: Cycles 16/64/256/1024 samples, pvacc (`auto` sampler) at the same
fixed counts and its presets, both CPU, 2 threads; the RMS texel error and the
worst cell-mean error against the reference; pvacc's speed-up at equal error
of each kind (log-log interpolation of CPU time against error).

    blender -b --factory-startup --python-exit-code 1 -P bench/cycles_scenes.py -- [--out docs]
    bench/run_cycles_compare.sh [--out docs]        (builds the library, runs this after cycles_compare.py)

Writes docs/cycles_scenes.md and docs/cycles_scenes.png.  Never saves a .blend file.
"""
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import cycles_compare as cc  # noqa: E402  (its helpers; its main() runs only as a script)

import bpy  # noqa: E402

from pvacc.blender import bake  # noqa: E402
from pvacc.core import engine  # noqa: E402

SAMPLER = "auto"
PAIR_FACTOR = 4            # paired tiles' reference factor (pvacc_job_set_paired_tiles), as docs/performance.md
RMS_LEVELS = (0.02, 0.01, 0.005, 0.003, 0.002)
CELL_LEVELS = (0.003, 0.001, 0.0005, 0.0003, 0.0002)
GROUND_HALF_SIDE = 1.0e5   # m: the dwelling's ground plane
AO_DISTANCE = 1.0e6        # m: beyond the ground plane's edge


# ------------------------------------------------------------------ scenes

def mesh_object(name, verts, faces, cells=None, uv=None):
    me = bpy.data.meshes.new(name)
    me.from_pydata([tuple(v) for v in verts], [], [tuple(f) for f in faces])
    if cells is not None:
        me.attributes.new("pv_cell", 'INT', 'FACE').data.foreach_set("value", [int(c) for c in cells])
    if uv is not None:
        layer = me.uv_layers.new(name="UVMap")
        loops = np.array([v for f in faces for v in f])
        layer.data.foreach_set("uv", np.asarray(uv, dtype=np.float64)[loops].ravel())
    me.update()
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def box(name, x0, x1, y0, y1, z0, z1):
    v = [(x, y, z) for z in (z0, z1) for y in (y0, y1) for x in (x0, x1)]
    f = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    return mesh_object(name, v, f)


def ground_plane(z=0.0):
    h = GROUND_HALF_SIDE
    return mesh_object("Ground", [(-h, -h, z), (h, -h, z), (h, h, z), (-h, h, z)], [(0, 1, 2, 3)])


def dwelling_scene():
    cc.open_fixture("dwelling")
    ground_plane(0.0)   # the walls stand on z = 0
    return "Roof"


def courtyard_scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if not hasattr(bpy.types.Scene, "pvacc"):
        cc.pvacc.register()
    n, side = 4, 12.0   # floor: 4 x 4 faces of 3 m, cells = the four 6 x 6 m quadrants
    xs = np.linspace(-side / 2, side / 2, n + 1)
    verts = [(x, y, 0.0) for y in xs for x in xs]
    faces = [(j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i)
             for j in range(n) for i in range(n)]
    cells = [1 + (i >= n // 2) + 2 * (j >= n // 2) for j in range(n) for i in range(n)]
    uv = [((x + side / 2) / side, (y + side / 2) / side) for x, y, _ in verts]
    mesh_object("Court", verts, faces, cells, uv)
    box("North", -9, 9, 6, 9, 0, 12)
    box("East", 6, 9, -6, 6, 0, 9)
    box("West", -9, -6, -6, 6, 0, 7.5)
    box("SouthW", -9, -1.5, -9, -6, 0, 6)     # a 3 m passage through the south block
    box("SouthE", 1.5, 9, -9, -6, 0, 6)
    box("Screen", -4, 1, 1.85, 2.15, 0, 2.5)  # a free-standing wall in the court
    return "Court"


SCENES = (("dwelling", dwelling_scene, 0.04), ("courtyard", courtyard_scene, 0.1))


# ------------------------------------------------------------------ scoring

def texel_cells(plan):
    """Per covered texel (plan.covered order): its area and the cell holding
    most of it (a texel on a cell boundary goes to one cell, the same for every
    engine)."""
    order = np.searchsorted(plan.covered, plan.texel)
    area = np.bincount(order, weights=plan.weights, minlength=len(plan.covered))
    cells = np.unique(plan.cell_values)
    share = np.stack([np.bincount(order, weights=plan.weights * (plan.cell_values == c),
                                  minlength=len(plan.covered)) for c in cells])
    return area, cells[np.argmax(share, axis=0)]


def cell_means(values, area, cell):
    keys = np.unique(cell)
    return np.array([np.sum(area[cell == k] * values[cell == k]) / np.sum(area[cell == k]) for k in keys])


def scorer(ref, ref_var, area, cell):
    ref_cells = cell_means(ref, area, cell)

    def score(values):
        raw = float(np.mean((values - ref) ** 2))
        e = cell_means(values, area, cell) - ref_cells
        return dict(rms=math.sqrt(max(raw - float(np.mean(ref_var)), 0.0)), rms_raw=math.sqrt(raw),
                    bias=float(np.mean(values - ref)), cell_worst=float(np.max(np.abs(e))),
                    cell_rms=cc.rms(e))
    return score


def study(name, make, texel, args, results):
    obj_name = make()
    scene = bpy.context.scene
    ob = bpy.data.objects[obj_name]
    prepared = bake.gather(bpy.context, cc.options(texel))
    plan = next(p for p in prepared.plans if p.name == obj_name)
    covered = plan.covered
    area, cell = texel_cells(plan)
    info = dict(fixture=name, object=obj_name, texel=texel, width=plan.width, height=plan.height,
                texels=len(covered), cells=int(len(np.unique(cell))),
                faces=sum(len(o.data.polygons) for o in bpy.data.objects if o.type == 'MESH'))
    cc.log("%s: %s, %dx%d image, %d PV texels in %d cells" % (name, obj_name, plan.width, plan.height,
                                                              len(covered), info["cells"]))

    # the reference: pvacc, stratified, many samples, an independent seed
    opts = cc.options(texel, sampler="cosine-stratified", samples=args.reference_samples,
                      seed=args.reference_seed)
    w0 = time.perf_counter()
    ref_prepared = bake.gather(bpy.context, opts)
    first = 0   # the object's points within the job (the plans' order, geometry.assemble_points)
    for p in ref_prepared.plans:
        if p.name == obj_name:
            break
        first += len(p.positions)
    run = bake.BakeRun(ref_prepared, opts)
    try:
        run.start()
        run.wait()
        pts = run.job.point_results()
        ref_report = run.job.stats()
    finally:
        run.close()
    # texel value = area mean of its points, sigma that of independent estimates
    order = np.searchsorted(covered, plan.texel)
    w = plan.weights
    ref = np.bincount(order, weights=w * pts["acc"][first:first + len(w)]) / area
    ref_var = np.bincount(order, weights=(w * pts["acc_stderr"][first:first + len(w)]) ** 2) / area ** 2
    info["reference"] = dict(samples=args.reference_samples, seed=args.reference_seed,
                             seconds=time.perf_counter() - w0, sigma=math.sqrt(float(np.mean(ref_var))),
                             rays=float(ref_report["sky_rays"] + ref_report["ground_rays"]),
                             cell_sigma=float(np.max([math.sqrt(np.sum((area[cell == k] ** 2) * ref_var[cell == k]))
                                                      / np.sum(area[cell == k]) for k in np.unique(cell)])),
                             mean=float(np.mean(ref)))
    cc.log("%s: reference %.1f s, texel sigma %.5f, worst cell sigma %.6f" % (
        name, info["reference"]["seconds"], info["reference"]["sigma"], info["reference"]["cell_sigma"]))
    score = scorer(ref, ref_var, area, cell)

    # Cycles: same image size and UV map; the check of the reference
    cc.setup_cycles(scene)
    scene.world.light_settings.distance = AO_DISTANCE
    _, _, cells_of_faces = cc.pv_triangles(ob, plan.uv_name)
    target = cc.cycles_target(ob, plan.width, plan.height, cells_of_faces)
    sentinel = -7.0
    px = cc.cycles_bake(scene, ob, target, 1, margin=0, clear=False, fill=sentinel, uv=plan.uv_name)
    baked = np.flatnonzero(px != sentinel)
    info["cycles_only"] = int(len(np.setdiff1d(baked, covered)))
    info["pvacc_not_cycles"] = int(len(np.setdiff1d(covered, baked)))
    info["cycles_1_sample"] = cc.timed(lambda: cc.cycles_bake(scene, ob, target, 1, uv=plan.uv_name),
                                       args.min_total, args.max_runs)[:2]
    rows = []
    for n in cc.SAMPLE_COUNTS:
        la = os.getloadavg()[0]
        wall, cpu, runs, px = cc.timed(lambda: cc.cycles_bake(scene, ob, target, n, seed=0, uv=plan.uv_name),
                                       args.min_total, args.max_runs)
        rows.append(dict(fixture=name, engine="Cycles", setting="%d samples" % n, kind="fixed", samples=float(n),
                         rays=float(n) * len(baked), wall=wall, cpu=cpu, runs=runs, load=la, **score(px[covered])))
        cc.log("%s Cycles %5d: %.3f s CPU, RMS %.5f, worst cell %.5f" % (name, n, cpu, rows[-1]["rms"],
                                                                        rows[-1]["cell_worst"]))
        if n == max(cc.SAMPLE_COUNTS):
            top = px[covered]
    second = cc.cycles_bake(scene, ob, target, max(cc.SAMPLE_COUNTS), seed=12345, uv=plan.uv_name)[covered]
    noise = cc.rms(top - second) / math.sqrt(2)
    d = top - ref
    expected = math.sqrt(noise ** 2 + float(np.mean(ref_var)))
    info["check"] = dict(samples=max(cc.SAMPLE_COUNTS), noise=noise, rms=cc.rms(d), expected=expected,
                         bias=float(np.mean(d)), bias_se=expected / math.sqrt(len(d)),
                         cell=(cell_means(top, area, cell) - cell_means(ref, area, cell)).tolist(),
                         cell_se=[noise * math.sqrt(np.sum(area[cell == k] ** 2)) / np.sum(area[cell == k])
                                  for k in np.unique(cell)])
    cc.log("%s: Cycles %d vs reference: RMS %.5f (noise alone %.5f), mean %+.6f +- %.6f" % (
        name, max(cc.SAMPLE_COUNTS), info["check"]["rms"], expected, info["check"]["bias"],
        info["check"]["bias_se"]))

    # pvacc: the same fixed counts and the presets, as a user bakes
    cc.pvacc_bake(cc.options(texel, samples=16), obj_name)   # warm-up
    settings = [("fixed", "%d samples" % n, dict(samples=n)) for n in cc.SAMPLE_COUNTS] + \
               [("paired", "%d samples, paired tiles" % n, dict(samples=n, paired_tiles=PAIR_FACTOR))
                for n in cc.SAMPLE_COUNTS] + \
               [("preset", p, dict(quality=p)) for p in cc.PRESETS]
    for kind, label, kw in settings:
        opts = cc.options(texel, sampler=SAMPLER, **kw)
        la = os.getloadavg()[0]
        wall, cpu, runs, (report, vals) = cc.timed(lambda: cc.pvacc_bake(opts, obj_name),
                                                   args.min_total, args.max_runs)
        rows.append(dict(fixture=name, engine="pvacc", setting=label, kind=kind,
                         samples=float(report["samples"]["mean_per_point"]), rays=float(report["rays_traced"]),
                         wall=wall, cpu=cpu, runs=runs, load=la, **score(vals[covered])))
        cc.log("%s pvacc %-12s: %.3f s CPU, %.0f spp, RMS %.5f, worst cell %.5f" % (
            name, label, cpu, rows[-1]["samples"], rows[-1]["rms"], rows[-1]["cell_worst"]))
    results["infos"].append(info)
    results["rows"] += rows


# ------------------------------------------------------------------ analysis

def sweep(rows, fixture, engine_name, key, err, kind="fixed"):
    pts = sorted((r for r in rows if r["fixture"] == fixture and r["engine"] == engine_name and r["kind"] == kind),
                 key=lambda r: r["samples"])
    return [(r[key], r[err]) for r in pts]


def speedups(rows, fixture, err, levels, key="cpu", kind="fixed"):
    """Cycles' time over pvacc's (its fixed counts; kind "paired": with paired tiles) at each error level,
    both interpolated on their sweeps."""
    cyc, pv = sweep(rows, fixture, "Cycles", key, err), sweep(rows, fixture, "pvacc", key, err, kind)
    out = []
    for lv in levels:
        tc, tp = cc.interp_time(cyc, lv), cc.interp_time(pv, lv)
        out.append(dict(level=lv, cycles=tc, pvacc=tp, speedup=(tc / tp) if (tc and tp) else None))
    return out


def bias_mark(info, err, level):
    """" (b)" where a worst cell-mean error level is within twice the largest
    cell difference between Cycles (1024 samples) and the reference."""
    floor = max(abs(x) for x in info["check"]["cell"])
    return " (b)" if err == "cell_worst" and level <= 2 * floor else ""


def write(args, results, seconds):
    rows, infos = results["rows"], results["infos"]
    L = ["# pvacc and Cycles' AO bake on buildings: the dwelling's roof and a courtyard", "",
         "Generated by `bench/run_cycles_compare.sh` (after docs/cycles.md: `PVACC_LIBRARY=build/libpvacc.so "
         "blender -b --factory-startup --python-exit-code 1 -P bench/cycles_scenes.py -- --out docs`). **Every "
         "figure on this page was measured in the run that wrote it** (%s, Blender %s, pvacc library %s, %d "
         "cores, whole run %.0f s)." % (time.strftime("%Y-%m-%d %H:%M"), bpy.app.version_string, engine.version(),
                                        os.cpu_count(), seconds), "",
         "These scenes have no closed form: every run is scored against a pvacc reference run (stratified, "
         "%d samples per texel, an independent seed; its variance subtracted from each mean squared error), "
         "and Cycles at %d samples with two seeds checks the reference. Set-up as in docs/cycles.md (both "
         "engines in one process, CPU, %d threads, the same image and UV map, Cycles' AO with distance %g m, "
         "denoising and adaptive sampling off; times are the least of up to %d calls; CPU = process time of "
         "all threads); pvacc runs the `%s` sampler with the occluder bounds, as a user bakes." % (
             args.reference_samples, max(cc.SAMPLE_COUNTS), cc.THREADS, AO_DISTANCE, args.max_runs, SAMPLER), "",
         "## Summary", ""]
    for i in infos:
        for kind, how in (("fixed", ""), ("paired", " with paired tiles (factor %d)" % PAIR_FACTOR)):
            for err, levels, what in (("rms", RMS_LEVELS, "RMS texel error"), ("cell_worst", CELL_LEVELS,
                                                                                "worst cell-mean error")):
                parts = ["%s at %.3g%s" % (cc.fmt(t["speedup"], "%.1fx"), t["level"], bias_mark(i, err, t["level"]))
                         for t in speedups(rows, i["fixture"], err, levels, kind=kind)]
                L.append("- %s: pvacc%s against Cycles at equal %s, by CPU time: %s." % (
                    i["fixture"], how, what, ", ".join(parts)))
    for i in infos:
        c = i["check"]
        L.append("- %s: Cycles at %d samples against the reference: RMS %.5f where the two noises alone give "
                 "%.5f; mean difference %+.6f +- %.6f; cell means within %s (their noise %.6f)." % (
                     i["fixture"], c["samples"], c["rms"], c["expected"], c["bias"], c["bias_se"],
                     ", ".join("%+.5f" % x for x in c["cell"]), max(c["cell_se"])))
    L += ["", "n/a: the error lies outside one engine's measured range (pvacc's lowest error below Cycles' at "
          "1024 samples, or the reverse). (b): a worst cell-mean error within twice the largest difference "
          "between Cycles' cell means at 1024 samples and the reference's (above): there Cycles' error is "
          "partly that difference (a definition or a bias of one engine, not noise), so the ratio says less.", "",
          "## Scenes", "",
          "| scene | PV object | texel | image | PV texels | cells | faces in the scene | Cycles texels: extra / "
          "missing | reference s | reference texel sigma | worst reference cell sigma |",
          "|---|---|---:|---|---:|---:|---:|---|---:|---:|---:|"]
    for i in infos:
        r = i["reference"]
        L.append("| %s | %s | %g m | %dx%d | %d | %d | %d | %d / %d | %.0f | %.5f | %.6f |" % (
            i["fixture"], i["object"], i["texel"], i["width"], i["height"], i["texels"], i["cells"], i["faces"],
            i["cycles_only"], i["pvacc_not_cycles"], r["seconds"], r["sigma"], r["cell_sigma"]))
    L += ["", "- dwelling: blend_fixtures/dwelling.blend (walls, a 35 deg roof with an overhang, a tree) and a "
          "%g x %g km ground plane added for both engines, so that Cycles' AO sees the ground as pvacc's black "
          "ground." % (2 * GROUND_HALF_SIDE / 1000, 2 * GROUND_HALF_SIDE / 1000),
          "- courtyard (generated by this script): a 12 x 12 m floor in four 6 x 6 m cells, blocks of 12 m "
          "(north), 9 m (east), 7.5 m (west) and 6 m (south, cut by a 3 m passage), 3 m deep, and a 5 x 0.3 x "
          "2.5 m free-standing wall in the court.", ""]
    for i in infos:
        name = i["fixture"]
        L += ["## %s: every run" % name, "",
              "| engine | setting | samples/texel | rays | wall s | CPU s | runs | load | RMS error | bias | worst "
              "cell-mean error | RMS cell-mean error |", "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for r in rows:
            if r["fixture"] == name:
                L.append("| %s | %s | %.0f | %.3g | %.3f | %.3f | %d | %.1f | %.5f | %+.5f | %.5f | %.5f |" % (
                    r["engine"], r["setting"], r["samples"], r["rays"], r["wall"], r["cpu"], r["runs"], r["load"],
                    r["rms"], r["bias"], r["cell_worst"], r["cell_rms"]))
        slopes = ", ".join("%s %.2f" % (e, cc.loglog_slope([r["samples"] for r in rs], [r["rms"] for r in rs]))
                           for e in ("Cycles", "pvacc")
                           for rs in [sorted((r for r in rows if r["fixture"] == name and r["engine"] == e
                                              and r["kind"] == "fixed"), key=lambda r: r["samples"])])
        L += ["", "Convergence slope of the RMS error against samples per texel (fixed counts): %s. Cycles' fixed "
              "cost per bake call (1 sample): %.3f s wall, %.3f s CPU." % ((slopes,) + tuple(i["cycles_1_sample"])),
              ""]
        for err, levels, what in (("rms", RMS_LEVELS, "RMS texel error"),
                                  ("cell_worst", CELL_LEVELS, "worst cell-mean error")):
            L += ["### %s: speed-up at equal %s (CPU time)" % (name, what), "",
                  "| %s | Cycles CPU s | pvacc CPU s | Cycles / pvacc | pvacc, paired tiles, CPU s | Cycles / "
                  "paired |" % what, "|---:|---:|---:|---:|---:|---:|"]
            for t, tp in zip(speedups(rows, name, err, levels), speedups(rows, name, err, levels, kind="paired")):
                L.append("| %.3g%s | %s | %s | %s | %s | %s |" % (
                    t["level"], bias_mark(i, err, t["level"]), cc.fmt(t["cycles"], "%.3f"),
                    cc.fmt(t["pvacc"], "%.3f"), cc.fmt(t["speedup"], "%.1fx"), cc.fmt(tp["pvacc"], "%.3f"),
                    cc.fmt(tp["speedup"], "%.1fx")))
            L.append("")
    L += ["![error against CPU time](cycles_scenes.png)", ""]
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "cycles_scenes.md")
    with open(path, "w") as f:
        f.write("\n".join(L))
    plot(args, results)
    return path


def plot(args, results):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows, infos = results["rows"], results["infos"]
    errs = (("rms", "RMS texel error"), ("cell_worst", "worst cell-mean error"))
    fig, axes = plt.subplots(len(errs), len(infos), figsize=(6.2 * len(infos), 4.8 * len(errs)), squeeze=False)
    for row_axes, (err, label) in zip(axes, errs):
        for ax, info in zip(row_axes, infos):
            name = info["fixture"]
            for e, colour in (("Cycles", "k"), ("pvacc", "tab:red")):
                s = sweep(rows, name, e, "cpu", err)
                ax.loglog([t for t, _ in s], [v for _, v in s], "-o", color=colour,
                          label="Cycles AO bake" if e == "Cycles" else "pvacc (%s), fixed counts" % SAMPLER)
                for (t, v), n in zip(s, cc.SAMPLE_COUNTS):
                    ax.annotate(str(n), (t, v), textcoords="offset points", xytext=(4, 4), fontsize=7, color=colour)
            s = sweep(rows, name, "pvacc", "cpu", err, "paired")
            ax.loglog([t for t, _ in s], [v for _, v in s], "--s", color="tab:blue", ms=4,
                      label="pvacc, fixed counts with paired tiles (factor %d)" % PAIR_FACTOR)
            for r in rows:
                if r["fixture"] == name and r["kind"] == "preset":
                    ax.loglog([r["cpu"]], [r[err]], "*", ms=11, color="tab:red", mec="k")
                    ax.annotate(r["setting"], (r["cpu"], r[err]), textcoords="offset points", xytext=(5, -9),
                                fontsize=7)
            ax.set_title("%s: %d PV texels, %d cells" % (name, info["texels"], info["cells"]))
            ax.set_xlabel("CPU time of the bake call (s, %d threads)" % cc.THREADS)
            ax.set_ylabel(label + " against the reference")
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=7)
    fig.suptitle("Cycles AO bake vs pvacc on buildings, uniform sky (numbers = samples per texel, stars = presets)")
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "cycles_scenes.png"), dpi=100)
    plt.close(fig)


def main():
    import argparse
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    ap = argparse.ArgumentParser(prog="bench/cycles_scenes.py")
    ap.add_argument("--out", default=os.path.join(cc.ROOT, "docs"))
    ap.add_argument("--scenes", default=",".join(s[0] for s in SCENES))
    ap.add_argument("--reference-samples", type=int, default=16384)
    ap.add_argument("--reference-seed", type=int, default=987654321)
    ap.add_argument("--min-total", type=float, default=2.0)
    ap.add_argument("--max-runs", type=int, default=3)
    args = ap.parse_args(argv)
    args.out = os.path.abspath(args.out)
    t0 = time.perf_counter()
    results = {"infos": [], "rows": []}
    wanted = args.scenes.split(",")
    for name, make, texel in SCENES:
        if name in wanted:
            study(name, make, texel, args, results)
    path = write(args, results, time.perf_counter() - t0)
    cc.log("wrote %s (%.0f s)" % (path, time.perf_counter() - t0))


main()
