"""The speed/accuracy trade of every sampler and preset, on every fixture.

For each fixture of blend_fixtures/ and each sampler (independent cosine,
stratified cosine, sky importance): a sweep of fixed sample counts (for the
convergence slope) and the quality presets (what users pick).  Each run
records the engine's wall time, the rays traced, the RMS error over texels and
the error of each cell mean, against the closed form where one exists (the
well: differential-element view factor; the curved element: (1 + n_z)/2 at
every texel, it is convex and alone) and otherwise against a reference run of
the same points with an independent seed.  The noise of that reference is
removed from the mean squared error (E[(a - r)^2] = MSE(a) + var(r) for
independent a and r), so its own error does not pollute the figure.

    blender -b --factory-startup --python-exit-code 1 -P bench/accuracy.py -- [--out docs] [--quick]

Writes docs/accuracy.md and docs/accuracy.png.
"""
import argparse
import math
import os
import statistics
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "addon"))

import bpy  # noqa: E402

import pvacc  # noqa: E402
from pvacc.core import geometry
from pvacc.blender import bake  # noqa: E402
from pvacc.core.options import BakeOptions  # noqa: E402
from pvacc.core.quality import QUALITY_PRESETS  # noqa: E402

SAMPLERS = ["cosine", "cosine-stratified", "sky-importance"]
PRESETS = ["draft", "preview", "final"]


def corner_view_factor(a, b, c):
    x, y = a / c, b / c
    sx, sy = np.sqrt(1 + x * x), np.sqrt(1 + y * y)
    return (x / sx * np.arctan(y / sx) + y / sy * np.arctan(x / sy)) / (2 * math.pi)


def recess_exact(pos, x0, x1, y0, y1, depth):
    """Floor point of a rectangular recess [x0, x1] x [y0, y1], depth deep, in a
    black body (DESIGN.md 5.2, four sub-rectangles)."""
    x, y = pos[:, 0], pos[:, 1]
    total = np.zeros(len(pos))
    for w in (x - x0, x1 - x):
        for h in (y - y0, y1 - y):
            ok = (w > 0) & (h > 0)
            total[ok] += corner_view_factor(w[ok], h[ok], depth)
    return total


def well_exact(pos, nrm):
    """1 x 1 x 1 well with its floor on [0, 1]^2 at z = 0 (make_fixtures.well)."""
    return recess_exact(pos, 0, 1, 0, 1, 1.0)


def calculator_exact(pos, nrm):
    """The calculator's cell is the floor of a 60 x 18 x 1 mm recess in the
    casing's flat top; its keys stand 2 mm high but 12 mm and more beyond the
    rim, where no direction that clears the 1 mm rim can meet them (a bake with
    the keys hidden is bit-identical, docs/cycles.md).  Bounds and depth are
    read from the fixture's own mesh."""
    ob = bpy.data.objects["Calculator"]
    m = np.array(ob.matrix_world)
    co = np.array([v.co[:] for v in ob.data.vertices]) @ m[:3, :3].T + m[:3, 3]
    cell_z = float(np.min(pos[:, 2]))
    floor = co[np.abs(co[:, 2] - cell_z) < 1e-7]
    return recess_exact(pos, floor[:, 0].min(), floor[:, 0].max(), floor[:, 1].min(), floor[:, 1].max(),
                        float(co[:, 2].max()) - cell_z)


def curved_exact(pos, nrm):
    n = nrm / np.linalg.norm(nrm, axis=1)[:, None]
    return 0.5 * (1 + n[:, 2])


EXACT = {"well": well_exact, "curved": curved_exact, "calculator": calculator_exact}

# Degree-2 rule on a triangle (barycentric, equal weights), applied to its 4
# midpoint children: 12 nodes per footprint triangle.
_RULE = np.array([[2 / 3, 1 / 6, 1 / 6], [1 / 6, 2 / 3, 1 / 6], [1 / 6, 1 / 6, 2 / 3]])
_CHILDREN = np.array([[[1, 0, 0], [.5, .5, 0], [.5, 0, .5]], [[0, 1, 0], [.5, .5, 0], [0, .5, .5]],
                      [[0, 0, 1], [.5, 0, .5], [0, .5, .5]], [[.5, .5, 0], [0, .5, .5], [.5, 0, .5]]])
_NODES = np.einsum("qk,ckj->cqj", _RULE, _CHILDREN).reshape(-1, 3)  # 12 barycentric nodes, weight 1/12


def footprint_means(exact, arrays):
    """The exact value of each point as the engine estimates it: the mean of
    the closed form over the point's footprint (its part of the surface, the
    texel square clipped to the triangles), area-weighted over its triangles."""
    tris = np.asarray(arrays["footprint_triangles"], dtype=np.float64).reshape(-1, 3, 3)
    first = np.asarray(arrays["footprint_first"], dtype=np.int64)
    owner = np.repeat(np.arange(len(first) - 1), np.diff(first))
    area = 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1)
    nodes = np.einsum("qk,tkc->tqc", _NODES, tris).reshape(-1, 3)
    nrm = np.repeat(np.asarray(arrays["normals"], dtype=np.float64)[owner], len(_NODES), axis=0)
    values = exact(nodes, nrm).reshape(len(tris), len(_NODES)).mean(axis=1)
    n = len(first) - 1
    return np.bincount(owner, weights=area * values, minlength=n) / np.bincount(owner, weights=area, minlength=n)


def open_fixture(name):
    bpy.ops.wm.open_mainfile(filepath=os.path.join(ROOT, "blend_fixtures", name + ".blend"))
    if not hasattr(bpy.types.Scene, "pvacc"):
        pvacc.register()
    return bpy.context.scene.pvacc.texel_size


def run(prepared, opts):
    """One bake on prepared geometry: engine time (scene build + job), results."""
    t0 = time.perf_counter()
    r = bake.BakeRun(prepared, opts)
    try:
        r.start()
        r.wait()
        seconds = time.perf_counter() - t0
        pts = r.job.point_results()
        cells = r.job.cell_results()
        stats = r.job.stats()
    finally:
        r.close()
    return seconds, pts, cells, stats


def errors(pts, cells, weights, cell_of, truth, truth_var, truth_cells, truth_cells_var):
    e2 = (pts["acc"] - truth) ** 2 - truth_var
    rms = math.sqrt(max(float(np.mean(e2)), 0.0))
    ce = np.array([c["acc_mean"] for c in cells]) - truth_cells
    ce2 = ce ** 2 - truth_cells_var
    return rms, float(np.max(np.abs(ce))), math.sqrt(max(float(np.mean(ce2)), 0.0))


def study(name, texel_scale, sweep, repeats, reference_samples):
    texel = open_fixture(name) * texel_scale
    base = dict(texel_size=texel, threads=0)
    prepared = bake.gather(bpy.context, BakeOptions(**base).validate())
    arrays, keys = geometry.assemble_points(prepared.plans)
    pos, nrm, w, cell_of = arrays["positions"], arrays["normals"], arrays["weights"], arrays["cells"]
    ncell = len(keys)
    W = np.bincount(cell_of, weights=w, minlength=ncell)
    if name in EXACT:
        truth = footprint_means(EXACT[name], arrays)
        truth_var = np.zeros(len(pos))
        truth_cells = np.bincount(cell_of, weights=w * truth, minlength=ncell) / W
        truth_cells_var = np.zeros(ncell)
        centre = EXACT[name](pos, nrm)
        ref_note = ("closed form averaged over every texel's footprint (12 nodes per footprint triangle; "
                    "it differs from the closed form at the texel's point by %.2g RMS)"
                    % math.sqrt(float(np.mean((truth - centre) ** 2))))
    else:
        opts = BakeOptions(samples=reference_samples, sampler="cosine-stratified", seed=987654321,
                           **base).validate()
        seconds, pts, cells, _ = run(prepared, opts)
        truth, truth_var = pts["acc"], pts["acc_stderr"] ** 2
        truth_cells = np.array([c["acc_mean"] for c in cells])
        truth_cells_var = np.array([c["acc_mean_stderr"] for c in cells]) ** 2
        ref_note = ("reference run, %d stratified samples per texel (%.0f s; texel sigma %.5f RMS, 10x below "
                    "the final preset's target or less; cell sigma <= %.6f), its variance subtracted"
                    % (reference_samples, seconds, math.sqrt(float(np.mean(truth_var))),
                       math.sqrt(float(np.max(truth_cells_var)))))
    rows = []
    for sampler in SAMPLERS:
        for n in sweep:
            opts = BakeOptions(samples=n, sampler=sampler, seed=11, **base).validate()
            seconds, pts, cells, stats = run(prepared, opts)
            rms, cmax, crms = errors(pts, cells, w, cell_of, truth, truth_var, truth_cells, truth_cells_var)
            rows.append(dict(fixture=name, sampler=sampler, setting="%d samples" % n, kind="fixed",
                             samples=float(np.mean(pts["samples"])), seconds=seconds,
                             rays=stats["sky_rays"] + stats["ground_rays"] + stats["sun_rays"],
                             rms=rms, sigma=math.sqrt(float(np.mean(pts["acc_stderr"] ** 2))),
                             cell_max=cmax, cell_rms=crms,
                             cell_sigma=max(c["acc_mean_stderr"] for c in cells)))
            print("%-10s %-17s %-13s %8.0f spp %7.2fs rms %.5f cell max %.5f" % (
                name, sampler, rows[-1]["setting"], rows[-1]["samples"], seconds, rms, cmax), flush=True)
        for preset in PRESETS:
            runs = []
            for k in range(repeats):
                opts = BakeOptions(quality=preset, sampler=sampler, seed=101 + k, **base).validate()
                seconds, pts, cells, stats = run(prepared, opts)
                rms, cmax, crms = errors(pts, cells, w, cell_of, truth, truth_var, truth_cells,
                                         truth_cells_var)
                runs.append((seconds, pts, cells, stats, rms, cmax, crms))
            seconds = statistics.median(r[0] for r in runs)
            pts, cells, stats = runs[0][1], runs[0][2], runs[0][3]
            rows.append(dict(fixture=name, sampler=sampler, setting=preset, kind="preset",
                             samples=float(np.mean(pts["samples"])), seconds=seconds,
                             rays=stats["sky_rays"] + stats["ground_rays"] + stats["sun_rays"],
                             rms=statistics.median(r[4] for r in runs),
                             sigma=math.sqrt(float(np.mean(pts["acc_stderr"] ** 2))),
                             cell_max=max(r[5] for r in runs),
                             cell_rms=math.sqrt(statistics.mean(r[6] ** 2 for r in runs)),
                             cell_sigma=max(c["acc_mean_stderr"] for c in cells)))
            print("%-10s %-17s %-13s %8.0f spp %7.2fs rms %.5f cell max %.5f" % (
                name, sampler, preset, rows[-1]["samples"], seconds, rows[-1]["rms"], rows[-1]["cell_max"]),
                flush=True)
    info = dict(fixture=name, texels=len(pos), cells=ncell, texel=texel, reference=ref_note)
    return info, rows


def slope(rows, fixture, sampler):
    pts = [(r["samples"], r["rms"]) for r in rows
           if r["fixture"] == fixture and r["sampler"] == sampler and r["kind"] == "fixed" and r["rms"] > 0]
    if len(pts) < 3:
        return float("nan")
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def write(out, infos, rows, args):
    os.makedirs(out, exist_ok=True)
    lines = ["# Speed and accuracy of every sampler and preset", "",
             "Generated by `bench/run_accuracy.sh` (`blender -b --factory-startup --python-exit-code 1 -P "
             "bench/accuracy.py --%s`); every figure was measured in the run that wrote this file, on %d cores. "
             "Times are the engine's (scene build + job), not Blender's start-up; preset rows are the median of %d "
             "seeds, their cell errors the worst of those seeds." % (" --quick" if args.quick else "",
                                                                     os.cpu_count(), args.repeats), "",
             "Uniform sky, black ground (the paper's luminous dome). Errors are in units of Acc.", "",
             "## Presets", "", "| preset | target sigma per texel | target sigma per cell mean | pilot | cap |",
             "|---|---:|---:|---:|---:|"]
    for p in PRESETS + ["reference"]:
        q = QUALITY_PRESETS[p]
        lines.append("| %s | %g | %g | %d | %d |" % (p, q["target_stderr"], q["cell_target_stderr"],
                                                     q["min_samples"], q["max_samples"]))
    lines += ["", "## Convergence slopes (log RMS error vs log samples per texel, fixed-count sweep)", "",
              "| fixture | " + " | ".join(SAMPLERS) + " |", "|---|" + "---:|" * len(SAMPLERS)]
    for info in infos:
        lines.append("| %s | %s |" % (info["fixture"], " | ".join("%.2f" % slope(rows, info["fixture"], s)
                                                                    for s in SAMPLERS)))
    lines += ["", "Independent Monte Carlo converges as N^-0.5; stratified sampling of a sharp-edged "
              "visibility integral can reach N^-0.75 per texel in 2-D.", ""]
    for info in infos:
        lines += ["## %s" % info["fixture"], "",
                  "%d sample points (texels and small-face points), %d cells, texel %.5g m; exact values: %s." % (
                      info["texels"], info["cells"], info["texel"], info["reference"]), "",
                  "| sampler | setting | samples/texel | seconds | rays | RMS error (texels) | RMS reported sigma | "
                  "max cell-mean error | RMS cell-mean error | max cell sigma |",
                  "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for r in rows:
            if r["fixture"] != info["fixture"]:
                continue
            lines.append("| %s | %s | %.0f | %.3f | %.3g | %.5f | %.5f | %.6f | %.6f | %.6f |" % (
                r["sampler"], r["setting"], r["samples"], r["seconds"], r["rays"], r["rms"], r["sigma"],
                r["cell_max"], r["cell_rms"], r["cell_sigma"]))
        lines.append("")
    lines += ["![error versus time](accuracy.png)", ""]
    with open(os.path.join(out, "accuracy.md"), "w") as f:
        f.write("\n".join(lines))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 2, figsize=(11, 8.5))
    colours = dict(zip(SAMPLERS, ["tab:blue", "tab:orange", "tab:green"]))
    markers = {"draft": "s", "preview": "D", "final": "*"}
    for ax, info in zip(axes.ravel(), infos):
        for s in SAMPLERS:
            fx = [r for r in rows if r["fixture"] == info["fixture"] and r["sampler"] == s and r["kind"] == "fixed"]
            ax.loglog([r["seconds"] for r in fx], [max(r["rms"], 1e-6) for r in fx], "-o", ms=3,
                      color=colours[s], label="%s (slope %.2f)" % (s, slope(rows, info["fixture"], s)))
            for r in rows:
                if r["fixture"] == info["fixture"] and r["sampler"] == s and r["kind"] == "preset":
                    ax.loglog([r["seconds"]], [max(r["rms"], 1e-6)], markers[r["setting"]], ms=9,
                              color=colours[s], mec="k")
        for p, m in markers.items():
            ax.plot([], [], m, color="grey", mec="k", label=p)
        ax.set_title("%s (%d texels)" % (info["fixture"], info["texels"]))
        ax.set_xlabel("engine wall time (s)")
        ax.set_ylabel("RMS error of Acc over texels")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("pvacc: error versus time, one line per sampler (fixed sample counts), presets marked")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "accuracy.png"), dpi=110)


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    ap = argparse.ArgumentParser(prog="bench/accuracy.py")
    ap.add_argument("--out", default=os.path.join(ROOT, "docs"))
    ap.add_argument("--quick", action="store_true", help="coarser texels, shorter sweep (a smoke run)")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    sweep = [16, 64, 256, 1024] if args.quick else [16, 64, 256, 1024, 4096]
    infos, rows = [], []
    for name in ["well", "curved", "calculator", "dwelling"]:
        scale = 2.0 if args.quick or name in ("calculator", "dwelling") else 1.0
        info, r = study(name, scale * (2.0 if args.quick else 1.0), sweep, 1 if args.quick else args.repeats,
                        4096 if args.quick else 262144)
        infos.append(info)
        rows += r
    write(args.out, infos, rows, args)
    print("pvacc: wrote %s" % os.path.join(args.out, "accuracy.md"))


main()
