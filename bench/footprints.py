"""Texel footprints against texel centres (issue 7), on closed forms.

Before: a texel was its centre point and a face's area was shared equally by
the texel centres inside it (a midpoint rule, v0.1).  Now: a texel is the part
of the surface it covers (its square clipped to the triangles), sampled over
that area with the directions, and weighed by its exact world area.  For each
case and texel size this measures, in one run, both planners on the same
engine, scene, sky and sample count: the cell-mean error against the closed
form, the reported sigma, their ratio, the engine's time and the rays traced;
then, over many seeds, how often the footprint estimates of the cell mean and
of the cell's extremes (the extreme texel's footprint mean) lie within 2
reported sigma of the exact value.  No Blender needed:

    /usr/bin/python3 bench/footprints.py [--seeds 50] [--out docs]

Writes docs/footprints.md and docs/footprints.png.
"""
import argparse
import math
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path[:0] = [os.path.join(ROOT, "addon"), os.path.join(ROOT, "tests", "python")]
from pvacc.core import engine, geometry  # noqa: E402
from pvacc.core.quality import EXTREME_BUDGET, PAIR_FACTOR, QUALITY_PRESETS, batch_count, point_targets  # noqa: E402
import test_footprints as cases  # noqa: E402  (the closed forms and layouts of the tests)


def centre_plan(verts, tris, loops, poly, cells, uv, texel, side=None):
    """The v0.1 planner, kept here only to measure against: one point at each
    texel centre inside a PV triangle, each face's area shared equally by its
    points, and one extra point at the centroid of a face that owns no centre."""
    plan = geometry.plan_object("P", verts, tris, loops, poly, cells, uv, "UVMap", texel, margin=0, side=side)
    w, h = plan.width, plan.height
    pv = np.flatnonzero(cells[poly] > 0)
    uv_tris = np.asarray(uv, dtype=np.float64).reshape(-1, 2)[loops[pv]]
    tri, bary, _ = engine.rasterize(w, h, uv_tris)
    faces, group = np.unique(poly[pv], return_inverse=True)
    _, etri, ebary, _ = engine.extra_samples(w, h, uv_tris, tri, group, len(faces))
    covered = np.flatnonzero(tri.reshape(-1) >= 0)
    pt = np.concatenate([tri.reshape(-1)[covered], etri.astype(np.int64)])
    b = np.concatenate([bary.reshape(-1, 3)[covered], ebary]).astype(np.float64)
    corners = verts[tris[pv][pt]]
    pos = np.einsum("nk,nkc->nc", b, corners)
    area, cross = geometry.triangle_areas_normals(verts, tris[pv])
    face_area = np.bincount(group, weights=area)
    g = group[pt]
    weights = face_area[g] / np.bincount(g, minlength=len(faces))[g]
    nrm = cross[pt] / np.linalg.norm(cross[pt], axis=1)[:, None]
    values = cells[poly[pv][pt]]
    keys = sorted(set(values.tolist()))
    return dict(positions=pos, normals=nrm, weights=weights,
                cells=np.searchsorted(keys, values).astype(np.uint32), keys=keys,
                sizes=np.full(len(pos), 1.0))


def run_centres(ctx, scene, sky, p, samples, seed):
    job = engine.Job(ctx, scene, sky, p["positions"], p["normals"], p["weights"], p["cells"],
                     len(p["keys"]), p["sizes"], engine.Settings(samples=samples, seed=seed))
    t0 = time.perf_counter()
    job.run()
    seconds = time.perf_counter() - t0
    out = {k: c for k, c in zip(p["keys"], job.cell_results())}
    rays = job.stats()
    job.close()
    return out, seconds, rays["sky_rays"] + rays["sun_rays"] + rays["ground_rays"]


def run_footprints(ctx, scene, sky, plan, samples, seed, quality=None, extreme_budget=EXTREME_BUDGET, k_out=None):
    """One bake of the plan's footprints: samples per point, or (samples None)
    a quality preset with the add-on's per-point targets; error bars pooled
    and extremes capped as the add-on does (extreme_budget 0: uncapped, 16x).
    k_out, a dict: each cell's extremes' multiplier."""
    arrays, keys = geometry.assemble_points([plan])
    settings = engine.Settings(seed=seed, **({"quality": quality} if samples is None else {"samples": samples}))
    job = engine.Job(ctx, scene, sky, arrays["positions"], arrays["normals"], arrays["weights"],
                     arrays["cells"], len(keys), arrays["sizes"], settings)
    job.set_point_footprints(arrays["footprint_first"], arrays["footprint_triangles"])
    if samples is None:
        p = QUALITY_PRESETS[quality]
        job.set_point_targets(point_targets(arrays["weights"], arrays["cells"], len(keys), p["target_stderr"],
                                            p["cell_target_stderr"], texel_groups=arrays["texel_groups"]))
        # the presets' paired tiles, as the add-on sets them (pvacc.blender.bake.BakeRun)
        job.set_paired_tiles(PAIR_FACTOR)
        _, group, size = np.unique(arrays["texel_groups"], return_inverse=True, return_counts=True)
        job.set_point_pairing(size[group] == 1)
        job.set_cell_targets(np.full(len(keys), p["cell_target_stderr"]))
    job.set_stderr_pooling(True)
    job.set_batches(batch_count())  # as the add-on bakes
    job.set_extreme_budget(extreme_budget)
    t0 = time.perf_counter()
    job.run()
    seconds = time.perf_counter() - t0
    out = {k[1]: c for k, c in zip(keys, job.cell_results())}
    if k_out is not None:
        k_out.update({k[1]: int(m) for k, m in zip(keys, job.cell_extreme_refinement())})
    rays = job.stats()
    job.close()
    return out, seconds, rays["sky_rays"] + rays["sun_rays"] + rays["ground_rays"]


# ------------------------------------------------------------------- cases

def well_case(ctx, with_centre=True):
    depth, e = 0.25, 0.01
    scene = engine.Scene(ctx)
    v = np.array([[-.5, -.5, 0], [.5, -.5, 0], [.5, .5, 0], [-.5, .5, 0],
                  [-.5, -.5, depth], [.5, -.5, depth], [.5, .5, depth], [-.5, .5, depth]], dtype=np.float32)
    walls = np.array([[0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6],
                      [3, 0, 4], [3, 4, 7]], dtype=np.uint32)
    scene.add_instance(scene.add_mesh("walls", v, walls))
    scene.commit()
    lines = np.array([-0.5, -e, e, 0.5]) if with_centre else np.array([-0.5, 0.5])
    verts, tris, loops, poly, nq = cases.quad_mesh(lines, lines)
    cells = np.ones(nq, dtype=np.int64)
    if with_centre:
        cells[4] = 2
    uv = cases.uv_of(verts, tris, lambda p: p + 0.5)
    vf = lambda x, y: cases.point_vf(x + 0.5, y + 0.5, depth)  # noqa: E731
    centre = cases.gauss_mean(vf, -e, e, -e, e)
    total = cases.hottel_parallel(1, 1, depth)
    exact = {1: (total - centre * (2 * e) ** 2) / (1 - (2 * e) ** 2), 2: centre} if with_centre else {1: total}
    return scene, engine.Sky(ctx, "uniform"), (verts, tris, loops, poly, cells, uv), exact, vf


def well_extremes(vf, side):
    """The extreme texel values (footprint means) of the 1 x 1 floor on a side x side grid."""
    t = 1.0 / side
    low = cases.gauss_mean(vf, -0.5, -0.5 + t, -0.5, -0.5 + t, n=32)
    c0 = -0.5 + (side // 2) * t if side % 2 else -t
    high = cases.gauss_mean(vf, c0, c0 + t, c0, c0 + t, n=32)
    return low, high


def wall_case(ctx):
    scene, sky, layout, band = cases.wall_scene(ctx)
    return scene, sky, layout, {1: band(1.2, 2.2)}, band


# ------------------------------------------------------------------- study

def compare(ctx, samples):
    rows = []
    specs = [("well floor, 0.02 m centre cell", 0.02, None), ("well floor, 0.02 m centre cell", 0.025, None),
             ("well floor, 0.02 m centre cell", 0.01, None), ("well floor, 0.02 m centre cell", 1 / 3, 3),
             ("well floor, 0.02 m centre cell", 2.0, 1),
             ("strip crossed by a wall's shadow", 1 / 8, 8), ("strip crossed by a wall's shadow", 1 / 3, 3),
             ("strip crossed by a wall's shadow", 1.0, 1), ("strip crossed by a wall's shadow", 1 / 32, 32)]
    built = {}
    for name, texel, side in specs:
        if name not in built:
            built[name] = well_case(ctx) if name.startswith("well") else wall_case(ctx)
        scene, sky, layout, exact, _ = built[name]
        plan = geometry.plan_object("P", *layout[:5], layout[5], "UVMap", texel, margin=0, side=side)
        old = centre_plan(*layout, texel, side=side)
        for mode in ("texel centres (v0.1)", "footprints"):
            if mode == "footprints":
                res, seconds, rays = run_footprints(ctx, scene, sky, plan, samples, 7)
            else:
                res, seconds, rays = run_centres(ctx, scene, sky, old, samples, 7)
            for c in sorted(exact):
                r = res[c]
                err = r["acc_mean"] - exact[c]
                rows.append(dict(case=name, texel=texel, side=plan.width, mode=mode, cell=c, exact=exact[c],
                                 estimate=r["acc_mean"], sigma=r["acc_mean_stderr"], error=err,
                                 z=err / r["acc_mean_stderr"], seconds=seconds, rays=rays,
                                 points=r["point_count"]))
                print("%-34s texel %.4g %-21s cell %d: %.5f +- %.5f exact %.5f (%+.1f sigma) %.3f s"
                      % (name, texel, mode, c, r["acc_mean"], r["acc_mean_stderr"], exact[c], err / r["acc_mean_stderr"],
                         seconds), flush=True)
    return rows


def coverage(ctx, seeds, samples, quality=None, sides=((3, 8, 50), (3, 8, 32)), budgets=(EXTREME_BUDGET,)):
    rows = []
    scene, sky, layout, exact, vf = well_case(ctx, with_centre=False)
    for side in sides[0]:
        plan = geometry.plan_object("P", *layout[:5], layout[5], "UVMap", 1.0 / side, margin=0, side=side)
        low, high = well_extremes(vf, side)
        for b in budgets:
            rows.append(_cover(ctx, scene, sky, plan, "well floor", side, exact[1], low, high, seeds, samples,
                               quality, b))
    scene, sky, layout, exact, band = wall_case(ctx)
    for side in sides[1]:
        plan = geometry.plan_object("P", *layout[:5], layout[5], "UVMap", 1.0 / side, margin=0, side=side)
        y0, t = 1.2, 1.0 / side
        for b in budgets:
            rows.append(_cover(ctx, scene, sky, plan, "wall-shadow strip", side, exact[1], band(y0, y0 + t),
                               band(2.2 - t, 2.2), seeds, samples, quality, b))
    return rows


def _cover(ctx, scene, sky, plan, name, side, mean, low, high, seeds, samples, quality=None,
           extreme_budget=EXTREME_BUDGET):
    hits = {"mean": 0, "min": 0, "max": 0}
    z = {"mean": [], "min": [], "max": []}
    ks = []
    for seed in range(1, seeds + 1):
        k = {}
        r = run_footprints(ctx, scene, sky, plan, samples, 1000 + seed, quality, extreme_budget, k)[0][1]
        ks.append(k[1])
        for key, est, se, truth in (("mean", r["acc_mean"], r["acc_mean_stderr"], mean),
                                    ("min", r["acc_min"], r["acc_min_stderr"], low),
                                    ("max", r["acc_max"], r["acc_max_stderr"], high)):
            z[key].append((est - truth) / se if se > 0 else (0.0 if est == truth else math.inf))
            hits[key] += abs(est - truth) <= 2 * se
    row = dict(case=name, side=side, seeds=seeds, points=len(plan.positions),
               setting="%d samples" % samples if quality is None else "--quality " + quality,
               k="%d-%d" % (min(ks), max(ks)) if min(ks) != max(ks) else "%d" % ks[0],
               budget=extreme_budget)
    for key in hits:
        row[key] = hits[key] / seeds
        row[key + "_bias"] = float(np.mean(z[key]))
    print("%-18s %2dx%-2d %-16s budget %g (k %s): 2-sigma coverage mean %.2f min %.2f max %.2f; mean z %+.2f "
          "%+.2f %+.2f" % (name, side, side, row["setting"], extreme_budget, row["k"], row["mean"], row["min"],
                           row["max"], row["mean_bias"], row["min_bias"], row["max_bias"]), flush=True)
    return row


def cost(ctx, repeats=3):
    """Engine time of both planners on the same points under a canopy of
    300,000 small random triangles (rays cost what they cost in a real scene;
    on the bare well the per-sample position work shows, ~19 ns a ray)."""
    _, sky, layout, _, _ = well_case(ctx)
    rng = np.random.default_rng(1)
    n = 300000
    centre = rng.uniform([-3, -3, 0.3], [3, 3, 3], size=(n, 3))
    v = (centre[:, None, :] + rng.normal(0, 0.01, size=(n, 3, 3))).reshape(-1, 3).astype(np.float32)
    scene = engine.Scene(ctx)
    scene.add_instance(scene.add_mesh("canopy", v, np.arange(3 * n, dtype=np.uint32).reshape(-1, 3)))
    scene.commit()
    out = []
    for label, sc in (("bare well (8 triangles)", well_case(ctx)[0]), ("well under a 300k-triangle canopy", scene)):
        plan = geometry.plan_object("P", *layout[:5], layout[5], "UVMap", 0.01, margin=0)
        old = centre_plan(*layout, 0.01)
        ratios, fp_s, c_s = [], [], []
        for _ in range(repeats):
            a = run_footprints(ctx, sc, sky, plan, 256, 7)
            b = run_centres(ctx, sc, sky, old, 256, 7)
            fp_s.append(a[1]), c_s.append(b[1]), ratios.append(a[1] / b[1])
        out.append(dict(case=label, points=len(plan.positions), rays=a[2], rays_old=b[2],
                        footprints=float(np.median(fp_s)), centres=float(np.median(c_s)),
                        ratio=float(np.median(ratios))))
        print("%s: footprints %.3f s, centres %.3f s, ratio %.3f" % (label, out[-1]["footprints"],
                                                                    out[-1]["centres"], out[-1]["ratio"]), flush=True)
    return out


def write(out, rows, cover, costs, args):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    os.makedirs(out, exist_ok=True)
    L = ["# Texel footprints against texel centres", "",
         "Generated by `/usr/bin/python3 bench/footprints.py --seeds %d` on %d cores; every figure was measured in "
         "the run that wrote this file.  Both planners run on the same engine, scene, sky, seed and sample count "
         "(%d per point); *texel centres* is the v0.1 rule (a point at each texel centre inside a face, the face's "
         "area shared equally by its points), *footprints* the current one (each texel's part of the surface, "
         "sampled over its area, weighed by its exact area).  Exact values: Hottel's parallel squares minus the "
         "0.02 m centre face (DESIGN.md 5.2) for the well, the long-wall form of 5.3 integrated over the strip "
         "plus the sun beam (DNI = 3 DHI, 30 degrees, from behind the wall) times each disc direction's lit share "
         "for the strip." % (args.seeds, os.cpu_count(), args.samples), "",
         "| case | texel (image side) | planner | cell | exact | estimate | sigma | error / sigma | points | rays | "
         "engine s |", "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        L.append("| %s | %.4g m (%d) | %s | %d | %.5f | %.5f | %.5f | %+.1f | %d | %d | %.3f |"
                 % (r["case"], r["texel"], r["side"], r["mode"], r["cell"], r["exact"], r["estimate"], r["sigma"],
                    r["z"], r["points"], r["rays"], r["seconds"]))
    fp = [r for r in rows if r["mode"] == "footprints"]
    old = [r for r in rows if r["mode"] != "footprints"]
    L += ["", "Worst |error| / sigma: texel centres %.1f, footprints %.1f.  Rays: footprints / centres = %.3f "
          "(median over the rows), engine time ratio %.2f (median)."
          % (max(abs(r["z"]) for r in old), max(abs(r["z"]) for r in fp),
             float(np.median([a["rays"] / b["rays"] for a, b in zip(fp, old)])),
             float(np.median([a["seconds"] / b["seconds"] for a, b in zip(fp, old)]))), "",
          "## Calibration of footprint cell statistics over %d seeds" % args.seeds, "",
          "2-sigma coverage (share of seeds whose estimate lies within 2 reported sigma of the exact value; "
          "0.95 expected, binomial sd %.2f) and the mean of (estimate - exact) / sigma.  The extremes' exact "
          "values are the extreme texels' footprint means (corner and centre texel of the well floor; the rows "
          "nearest and farthest from the wall on the strip)." % math.sqrt(0.95 * 0.05 / args.seeds),
          "", "Every row runs as the add-on does: error bars pooled with the neighbours', extremes refined under "
          "the budget (`quality.EXTREME_BUDGET` = %g: a cell's extremes cost at most that share of its main pass; "
          "*k* is the multiplier of the cell's refinement over the seeds, 16 without a cap); rows with budget 0 "
          "are the same cases uncapped, as before the budget.  Rows with a quality preset run it as the add-on "
          "does: per-point targets from the texel and cell targets (`quality.point_targets`), two-stage adaptive "
          "sampling." % EXTREME_BUDGET, "",
          "| case | image side | setting | points | budget (k) | mean: coverage | bias | min: coverage | bias "
          "| max: coverage | bias |", "|---|---:|---|---:|---|---:|---:|---:|---:|---:|---:|"]
    for r in cover:
        L.append("| %s | %d | %s | %d | %g (%s) | %.2f | %+.2f | %.2f | %+.2f | %.2f | %+.2f |"
                 % (r["case"], r["side"], r["setting"], r["points"], r["budget"], r["k"], r["mean"], r["mean_bias"],
                    r["min"], r["min_bias"], r["max"], r["max_bias"]))
    L += ["", "## Cost", "",
          "Engine time (job run) of both planners on the same 0.01 m texels of the well floor, 256 samples, "
          "median of 3 runs each, interleaved; the ratio is the median of the per-run ratios.  Footprints trace "
          "the same rays (one position per direction); what they add is per-sample position work.", "",
          "| scene | points | rays (footprints / centres) | footprints s | centres s | ratio |",
          "|---|---:|---:|---:|---:|---:|"]
    for c in costs:
        L.append("| %s | %d | %d / %d | %.3f | %.3f | %.3f |" % (c["case"], c["points"], c["rays"], c["rays_old"],
                                                              c["footprints"], c["centres"], c["ratio"]))
    with open(os.path.join(out, "footprints.md"), "w") as f:
        f.write("\n".join(L) + "\n")
    fig, ax = plt.subplots(figsize=(8, 4))
    labels = ["%s\n%.3g m" % ("well" if r["case"].startswith("well") else "strip", r["texel"])
              for r in old if r["cell"] == 1]
    x = np.arange(len(labels))
    ax.bar(x - 0.2, [abs(r["z"]) for r in old if r["cell"] == 1], 0.4, label="texel centres (v0.1)")
    ax.bar(x + 0.2, [abs(r["z"]) for r in fp if r["cell"] == 1], 0.4, label="footprints")
    ax.axhline(4, color="k", lw=0.8, ls="--")
    ax.set_yscale("symlog", linthresh=4)
    ax.set_xticks(x)
    ax.set_xticklabels(labels, fontsize=7)
    ax.set_ylabel("|cell mean error| / reported sigma")
    ax.set_title("Cell mean against the closed form (%d samples per point)" % args.samples)
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(out, "footprints.png"), dpi=110)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--samples", type=int, default=1024)
    ap.add_argument("--out", default=os.path.join(ROOT, "docs"))
    ap.add_argument("--presets", default="draft,preview,final",
                    help="quality presets whose coverage is measured on the two coarsest grids")
    args = ap.parse_args()
    ctx = engine.Context()
    rows = compare(ctx, args.samples)
    cover = coverage(ctx, args.seeds, 256, budgets=(EXTREME_BUDGET, 0.0))
    for preset in filter(None, args.presets.split(",")):
        cover += coverage(ctx, args.seeds, None, preset, sides=((3, 8), (3, 8)))
    costs = cost(ctx)
    write(args.out, rows, cover, costs, args)


if __name__ == "__main__":
    main()
