"""Issue 12: a building-scale job - a district of 2 M occluder triangles and
1 M PV texels - at `--quality final`, with the occluder bounds (open sky
integrated exactly, rays only where something can be in the way) against
tracing every ray, in one run.  No Blender: the scene is generated here with
numpy and handed to the library as the add-on would (flat mesh arrays,
instanced trees), the points are the PV texel centres of the south roof
slopes, and the per-point targets are the add-on's (quality.point_targets).

    PVACC_LIBRARY=build/libpvacc.so python3 bench/district.py --out docs

Writes docs/performance.md (and prints it).  The baseline (every ray
traced) runs on the texels of every 10th PV roof (--baseline-every) and so
does the bounded run, so the speed-up is a ratio of two runs over the same
texels, each with the target it has in the whole job; the full job runs with
the bounds only, unless --full-baseline.  Memory is the process's peak RSS
over the run, next to the Embree scene's and the bounds' own figures.
"""
import argparse
import ctypes
import datetime
import os
import resource
import sys
import threading
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "addon"))
from pvacc.core import engine  # noqa: E402
from pvacc.core.quality import EXTREME_BUDGET, QUALITY_PRESETS, batch_count, point_targets  # noqa: E402


def grid_quads(origin, du, dv, nu, nv):
    """A planar grid of nu x nv quads (two triangles each): vertices, triangles."""
    i, j = np.meshgrid(np.arange(nu + 1), np.arange(nv + 1), indexing="ij")
    v = (np.asarray(origin)[None, :] + (i.reshape(-1, 1) / nu) * np.asarray(du)[None, :]
         + (j.reshape(-1, 1) / nv) * np.asarray(dv)[None, :])
    a = (i[:-1, :-1] * (nv + 1) + j[:-1, :-1]).ravel()
    b, c, d = a + (nv + 1), a + (nv + 2), a + 1
    t = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return v, t


def box(lo, hi):
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    v = np.array([[x, y, z] for z in (z0, z1) for y in (y0, y1) for x in (x0, x1)], dtype=float)
    t = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                  [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]])
    return v, t


class MeshBuilder:
    def __init__(self):
        self.v, self.t, self.n = [], [], 0

    def add(self, v, t):
        self.v.append(np.asarray(v, dtype=float))
        self.t.append(np.asarray(t) + self.n)
        self.n += len(v)

    def arrays(self):
        return np.concatenate(self.v), np.concatenate(self.t)


def building(rng, x, y, width, depth, eave, pitch_deg, step):
    """Walls (a 1 m grid), a gable roof whose two slopes are step-sized grids
    (the ridge along x), two chimneys and a dormer.  Returns the mesh and the
    south slope (origin, along-x, up-slope vectors)."""
    m = MeshBuilder()
    rise = depth / 2 * np.tan(np.radians(pitch_deg))
    for (o, du) in (((x, y, 0), (width, 0, 0)), ((x + width, y, 0), (0, depth, 0)),
                    ((x + width, y + depth, 0), (-width, 0, 0)), ((x, y + depth, 0), (0, -depth, 0))):
        m.add(*grid_quads(o, du, (0, 0, eave), int(np.ceil(np.linalg.norm(du))), int(np.ceil(eave))))
    # gable ends: triangles
    for gx in (x, x + width):
        m.add([[gx, y, eave], [gx, y + depth, eave], [gx, y + depth / 2, eave + rise]], [[0, 1, 2]])
    slope = np.hypot(depth / 2, rise)
    south = ((x, y, eave), (width, 0, 0), (0, depth / 2, rise))
    north = ((x, y + depth, eave), (width, 0, 0), (0, -depth / 2, rise))
    for o, du, dv in (south, north):
        m.add(*grid_quads(o, du, dv, int(np.ceil(width / step)), int(np.ceil(slope / step))))
    for k in range(2):
        cx = x + width * rng.uniform(0.15, 0.85)
        cy = y + depth * (0.5 + 0.35 * (k - 0.5))
        m.add(*box((cx, cy, eave), (cx + 0.6, cy + 0.6, eave + rise + 1.2)))
    dx = x + width * rng.uniform(0.2, 0.6)
    m.add(*box((dx, y + depth * 0.18, eave), (dx + 1.8, y + depth * 0.4, eave + rise * 0.75)))
    return m.arrays(), south


def tree_mesh(subdivisions):
    """A trunk (a box) and a crown: an icosphere of 20 * 4^subdivisions triangles."""
    p = (1 + 5 ** 0.5) / 2
    v = np.array([[-1, p, 0], [1, p, 0], [-1, -p, 0], [1, -p, 0], [0, -1, p], [0, 1, p], [0, -1, -p], [0, 1, -p],
                  [p, 0, -1], [p, 0, 1], [-p, 0, -1], [-p, 0, 1]], dtype=float)
    t = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
                  [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5],
                  [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]])
    for _ in range(subdivisions):
        verts, cache, tris = list(v), {}, []

        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in cache:
                cache[key] = len(verts)
                verts.append((verts[a] + verts[b]) / 2)
            return cache[key]
        for a, b, c in t:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            tris += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        v, t = np.array(verts), np.array(tris)
    v = v / np.linalg.norm(v, axis=1, keepdims=True) * 2.5 + [0, 0, 5]
    m = MeshBuilder()
    m.add(v, t)
    m.add(*box((-0.2, -0.2, 0), (0.2, 0.2, 3)))
    return m.arrays()


def make_district(seed=12, blocks=10, trees=1400, texel=0.05, pv_buildings=40, step=0.5):
    rng = np.random.default_rng(seed)
    meshes, placements, slopes = [], [], []
    spacing = 26.0
    for i in range(blocks):
        for j in range(blocks):
            w, d = rng.uniform(9, 14), rng.uniform(8, 12)
            x, y = i * spacing + rng.uniform(0, 4), j * spacing + rng.uniform(0, 4)
            (v, t), south = building(rng, x, y, w, d, rng.uniform(5, 16), rng.uniform(25, 40), step)
            meshes.append(("building_%d_%d" % (i, j), v, t))
            placements.append((len(meshes) - 1, None))
            slopes.append(south)
    tv, tt = tree_mesh(3)
    meshes.append(("tree", tv, tt))
    tree_id = len(meshes) - 1
    placed = 0
    extent = blocks * spacing
    while placed < trees:
        x, y = rng.uniform(-10, extent + 10, 2)
        # keep trees out of the building plots (each plot's corner at multiples of spacing)
        if (x % spacing) < 18.5 and (y % spacing) < 16.5 and 0 <= x < extent and 0 <= y < extent:
            continue
        s, a = rng.uniform(0.7, 1.5), rng.uniform(0, 2 * np.pi)
        m = np.array([[s * np.cos(a), -s * np.sin(a), 0, x], [s * np.sin(a), s * np.cos(a), 0, y],
                      [0, 0, s * rng.uniform(0.8, 1.3), 0]])
        placements.append((tree_id, m))
        placed += 1
    gv, gt = grid_quads((-60, -60, 0), (extent + 120, 0, 0), (0, extent + 120, 0), 8, 8)
    meshes.append(("ground", gv, gt))
    placements.append((len(meshes) - 1, None))
    # PV texels: the south slopes of the first pv_buildings buildings, modules of 1 x 1.7 m as cells
    chosen = rng.choice(len(slopes), size=pv_buildings, replace=False)
    positions, normals, weights, cells, sizes, roofs = [], [], [], [], [], []
    cell = 0
    for roof, k in enumerate(chosen):
        o, du, dv = (np.asarray(a, dtype=float) for a in slopes[k])
        lu, lv = np.linalg.norm(du), np.linalg.norm(dv)
        nu, nv = int(lu // texel), int(lv // texel)
        n = np.cross(du, dv)
        n /= np.linalg.norm(n)
        i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
        s, t = (i.ravel() + 0.5) * texel / lu, (j.ravel() + 0.5) * texel / lv
        positions.append(o + s[:, None] * du + t[:, None] * dv)
        normals.append(np.tile(n, (len(s), 1)))
        weights.append(np.full(len(s), texel * texel))
        mu, mv = int(np.ceil(lu / 1.0)), int(np.ceil(lv / 1.7))
        cells.append(cell + np.minimum((s * lu // 1.0).astype(int), mu - 1) * mv
                     + np.minimum((t * lv // 1.7).astype(int), mv - 1))
        cell += mu * mv
        sizes.append(np.full(len(s), max(lu, lv)))
        roofs.append(np.full(len(s), roof))
    points = dict(positions=np.concatenate(positions), normals=np.concatenate(normals),
                  weights=np.concatenate(weights), cells=np.concatenate(cells).astype(np.uint32),
                  sizes=np.concatenate(sizes), cell_count=cell, roof=np.concatenate(roofs))
    return meshes, placements, points


def build_scene(ctx, meshes, placements, bounds):
    scene = engine.Scene(ctx, occluder_bounds=bounds)
    ids = [scene.add_mesh(name, v, t) for name, v, t in meshes]
    for mesh, m in placements:
        scene.add_instance(ids[mesh], m)
    start = time.perf_counter()
    scene.commit()
    return scene, time.perf_counter() - start


def run(ctx, scene, sky, points, index, quality, threads, extreme_budget=EXTREME_BUDGET, seed=1, pair_factor=0):
    """The job over points[index], each point with the target it has in the
    whole job (so that a sample of the points costs what it costs there), the
    extremes capped as the add-on caps them (extreme_budget 0: no cap) and
    the error bars pooled with the neighbours' as the add-on pools them;
    pair_factor > 0: paired tiles, the cells' covariance within their target
    as the add-on sets it (--paired-tiles)."""
    preset = QUALITY_PRESETS[quality]
    targets = point_targets(points["weights"], points["cells"], points["cell_count"], preset["target_stderr"],
                            preset["cell_target_stderr"])[index]
    settings = engine.Settings(quality=quality, threads=threads, seed=seed)
    p = {k: (v[index] if isinstance(v, np.ndarray) else v) for k, v in points.items()}
    # the job's memory: the resident peak while it exists, less the resident memory just before (the
    # caller's arrays, these copies of them included, are already there: what is measured is the job's)
    release_freed_memory()   # so that what the job allocates shows as resident growth
    before = resident_mb()
    highest = [before]
    done = threading.Event()

    def watch():
        while not done.wait(0.01):
            highest[0] = max(highest[0], resident_mb())
    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    job = engine.Job(ctx, scene, sky, p["positions"], p["normals"], p["weights"], p["cells"], p["cell_count"],
                     p["sizes"], settings)
    job.set_point_targets(targets)
    job.set_extreme_budget(extreme_budget)
    job.set_stderr_pooling(True)  # as the add-on bakes (BakeOptions.pooled_stderr)
    job.set_batches(batch_count())
    if pair_factor:
        job.set_paired_tiles(pair_factor)
        job.set_cell_targets(np.full(points["cell_count"], preset["cell_target_stderr"]))
    start = time.perf_counter()
    job.run()
    seconds = time.perf_counter() - start
    r = job.point_results()
    stats = job.stats()
    cells = job.cell_results()
    k = job.cell_extreme_refinement()
    highest[0] = max(highest[0], resident_mb())
    job.close()
    done.set()
    watcher.join()
    used = np.unique(p["cells"])
    return dict(seconds=seconds, acc=r["acc"], se=r["acc_stderr"], samples=r["samples"], stats=stats, used=used,
                cell=np.array([cells[c]["acc_mean"] for c in used]),
                cell_se=np.array([cells[c]["acc_mean_stderr"] for c in used]),
                bytes_per_texel=(highest[0] - before) * 1024 * 1024 / max(1, len(index)),
                refinement=k[used], extremes=np.array([[cells[c]["acc_min"], cells[c]["acc_min_stderr"],
                                                         cells[c]["acc_max"], cells[c]["acc_max_stderr"]]
                                                        for c in used]))


def run_fixed(ctx, scene, sky, points, index, samples, seed, factor, threads):
    """points[index] at a fixed sample count, paired tiles of reference factor `factor` (0: off): texel and
    cell results (the job's cell means and their error bars, which count the tiles' covariance)."""
    p = {k: (v[index] if isinstance(v, np.ndarray) else v) for k, v in points.items()}
    settings = engine.Settings(samples=samples, threads=threads, seed=seed)
    job = engine.Job(ctx, scene, sky, p["positions"], p["normals"], p["weights"], p["cells"], p["cell_count"],
                     p["sizes"], settings)
    job.set_batches(batch_count())
    if factor:
        job.set_paired_tiles(factor)
    start = time.perf_counter()
    job.run()
    seconds = time.perf_counter() - start
    r, cells = job.point_results(), job.cell_results()
    used = np.unique(p["cells"])
    out = dict(seconds=seconds, rays=rays(job.stats()), acc=r["acc"], se=r["acc_stderr"],
               cell=np.array([cells[c]["acc_mean"] for c in used]),
               cell_se=np.array([cells[c]["acc_mean_stderr"] for c in used]))
    job.close()
    return out


def paired_study(ctx, scene, sky, points, index, counts, factor, threads):
    """Paired tiles against every point on its own, at fixed sample counts: two seeds of each, whose
    difference measures the error of one (RMS difference / sqrt 2) and checks the error bars (RMS z)."""
    rows = []
    for samples in counts:
        for f in (0, factor):
            a, b = (run_fixed(ctx, scene, sky, points, index, samples, seed, f, threads) for seed in (1, 2))
            texel_z = (a["acc"] - b["acc"]) / np.sqrt(a["se"] ** 2 + b["se"] ** 2 + 1e-300)
            cell_z = (a["cell"] - b["cell"]) / np.sqrt(a["cell_se"] ** 2 + b["cell_se"] ** 2 + 1e-300)
            rows.append(dict(samples=samples, factor=f, seconds=(a["seconds"] + b["seconds"]) / 2,
                             rays=(a["rays"] + b["rays"]) / 2,
                             texel_error=float(np.sqrt(np.mean((a["acc"] - b["acc"]) ** 2) / 2)),
                             cell_error=float(np.sqrt(np.mean((a["cell"] - b["cell"]) ** 2) / 2)),
                             texel_se=float(np.sqrt(np.mean(a["se"] ** 2))),
                             cell_se=float(np.sqrt(np.mean(a["cell_se"] ** 2))),
                             texel_z=float(np.sqrt(np.mean(texel_z ** 2))),
                             cell_z=float(np.sqrt(np.mean(cell_z ** 2)))))
            print("paired tiles: %d samples, factor %d: %.2f s, texel error %.5f, cell error %.6f" % (
                samples, f, rows[-1]["seconds"], rows[-1]["texel_error"], rows[-1]["cell_error"]), flush=True)
    return rows


def preset_paired_study(ctx, scene, sky, points, index, quality, factor, threads, plain_first, args_texel):
    """The preset with paired tiles against without, two seeds each on the same texels: one bake's error
    (RMS difference / sqrt 2), the error bars' RMS z, the cells' error bars against their target, and the
    texels above 1.5 x theirs.  plain_first: the plain run of seed 1, already made."""
    preset = QUALITY_PRESETS[quality]
    targets = point_targets(points["weights"], points["cells"], points["cell_count"], preset["target_stderr"],
                            preset["cell_target_stderr"])[index]
    rows = []
    for f in (0, factor):
        a = plain_first if f == 0 else run(ctx, scene, sky, points, index, quality, threads, pair_factor=f)
        b = run(ctx, scene, sky, points, index, quality, threads, seed=2, pair_factor=f)
        d, sz = a["acc"] - b["acc"], np.sqrt(a["se"] ** 2 + b["se"] ** 2)
        z = d[sz > 0] / sz[sz > 0]
        cz = (a["cell"] - b["cell"]) / np.sqrt(a["cell_se"] ** 2 + b["cell_se"] ** 2 + 1e-300)
        # how alike neighbours' errors are: the seeds' differences at texels next in the order, one spacing apart
        pos = points["positions"][index]
        gap = np.linalg.norm(pos[1:] - pos[:-1], axis=1)
        near = (gap < 1.5 * args_texel) & (points["cells"][index][1:] == points["cells"][index][:-1])
        rows_corr = float(np.corrcoef(d[:-1][near], d[1:][near])[0, 1])
        rows.append(dict(factor=f, seconds=(a["seconds"] + b["seconds"]) / 2, neighbour_corr=rows_corr,
                         rays=(rays(a["stats"]) + rays(b["stats"])) / 2,
                         samples=(np.sum(a["samples"]) + np.sum(b["samples"])) / 2 / len(index),
                         texel_error=float(np.sqrt(np.mean(d ** 2) / 2)), texel_se=float(np.sqrt(np.mean(a["se"] ** 2))),
                         texel_z=float(np.sqrt(np.mean(z ** 2))), over=float(np.mean(a["se"] > 1.5 * targets)),
                         cell_error=float(np.sqrt(np.mean((a["cell"] - b["cell"]) ** 2) / 2)),
                         cell_se=float(np.sqrt(np.mean(a["cell_se"] ** 2))),
                         cell_max=float(np.max(np.maximum(a["cell_se"], b["cell_se"]))),
                         cell_z=float(np.sqrt(np.mean(cz ** 2)))))
        print("preset %s, paired tiles %d: %.2f s, %.3g rays, texel error %.5f, cell error %.6f" % (
            quality, f, rows[-1]["seconds"], rows[-1]["rays"], rows[-1]["texel_error"], rows[-1]["cell_error"]),
            flush=True)
    return rows


def preset_paired_lines(args, rows, texels, full_on, full_paired, n):
    if not rows:
        return []
    preset = QUALITY_PRESETS[args.quality]
    lines = ["## Paired tiles in the presets (`--paired-tiles %d`)" % args.pair_factor, "",
             "The same %d texels at `--quality %s`, without and with paired tiles (adaptive: each tile's "
             "reference sized for its members' paired variance as the chunk's tiles before measured it, its "
             "members sharing its run without a pilot; the cells' covariance within their target %.4g), seeds 1 "
             "and 2 of each, extremes and pooling as the add-on does them." % (texels, args.quality,
                                                                               preset["cell_target_stderr"]), "",
             "| tiles | wall s | rays | samples per texel | texel error | texel sigma | texel RMS z | texels above "
             "1.5x target | neighbours' error correlation | cell error | cell sigma (largest) | cell RMS z |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append("| %s | %.2f | %.3g | %.0f | %.5f | %.5f | %.2f | %.1f %% | %.2f | %.6f | %.6f (%.6f) | %.2f |" % (
            "factor %d" % r["factor"] if r["factor"] else "off", r["seconds"], r["rays"], r["samples"],
            r["texel_error"], r["texel_se"], r["texel_z"], 100 * r["over"], r["neighbour_corr"], r["cell_error"],
            r["cell_se"], r["cell_max"], r["cell_z"]))
    plain, tiled = rows
    texel = (plain["texel_error"] ** 2 * plain["rays"]) / (tiled["texel_error"] ** 2 * tiled["rays"])
    wall = (plain["texel_error"] ** 2 * plain["seconds"]) / (tiled["texel_error"] ** 2 * tiled["seconds"])
    lines += ["", "- *Neighbours' error correlation*: that of the two seeds' differences at texels next to each "
              "other (one spacing apart, the same cell): paired tiles share part of a tile's error among its texels.",
              "- With paired tiles: %.2fx the rays and %.2fx the wall time of the plain preset for %.2fx its "
              "texel error; at equal texel error %.2fx fewer rays (%.2fx less wall time). Cells keep their "
              "target: the largest cell sigma %.6f against %.6f without." % (
                  tiled["rays"] / plain["rays"], tiled["seconds"] / plain["seconds"],
                  tiled["texel_error"] / plain["texel_error"], texel, wall, tiled["cell_max"], plain["cell_max"])]
    if full_on is not None and full_paired is not None:
        lines.append("- All %d texels at `--quality %s`: **%.1f s with paired tiles against %.1f s without** "
                     "(%.2fx), %.3g rays against %.3g; the job's memory %.0f bytes per texel against %.0f." % (
                         n, args.quality, full_paired["seconds"], full_on["seconds"],
                         full_on["seconds"] / full_paired["seconds"], rays(full_paired["stats"]),
                         rays(full_on["stats"]), full_paired["bytes_per_texel"], full_on["bytes_per_texel"]))
    lines.append("")
    return lines


def cell_means(r, points, index):
    w, c = points["weights"][index], points["cells"][index]
    total = np.bincount(c, weights=w, minlength=points["cell_count"])
    mean = np.bincount(c, weights=w * r["acc"], minlength=points["cell_count"])
    var = np.bincount(c, weights=(w * r["se"]) ** 2, minlength=points["cell_count"])
    used = total > 0
    return mean[used] / total[used], np.sqrt(var[used]) / total[used]


def rays(stats):
    return stats["sky_rays"] + stats["ground_rays"] + stats["sun_rays"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "docs"))
    ap.add_argument("--quality", default="final")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--baseline-every", type=int, default=10,
                    help="the baseline runs on the texels of every K-th PV roof (whole roofs: neighbours stay "
                         "neighbours)")
    ap.add_argument("--full-baseline", action="store_true", help="also trace every ray for all texels")
    ap.add_argument("--sample-only", action="store_true",
                    help="only the comparison on the sampled roofs (the whole job's time is extrapolated)")
    ap.add_argument("--texel", type=float, default=0.05)
    ap.add_argument("--paired-samples", default="256,1024",
                    help="fixed sample counts of the paired-tiles study on the sampled roofs ('' skips it)")
    ap.add_argument("--pair-factor", type=int, default=4, help="the paired tiles' reference factor")
    ap.add_argument("--paired-full", action="store_true",
                    help="also bake all texels at the preset with paired tiles (--pair-factor)")
    args = ap.parse_args()
    started = time.perf_counter()
    meshes, placements, points = make_district(texel=args.texel)
    n = len(points["positions"])
    ctx = engine.Context()
    sky = engine.Sky(ctx, "uniform")
    with_bounds, build_on = build_scene(ctx, meshes, placements, True)
    without, build_off = build_scene(ctx, meshes, placements, False)
    info_on = with_bounds.info()
    print("scene: %d world triangles (%d stored), %d PV texels, %d cells; commit %.2f s with bounds, %.2f s "
          "without" % (info_on["world_triangle_count"], info_on["stored_triangle_count"], n, points["cell_count"],
                       build_on, build_off), flush=True)
    sample = np.flatnonzero(points["roof"] % args.baseline_every == 0)
    # the levers on the same texels: occluder bounds, the extremes' budget, both, neither
    sub_off = run(ctx, without, sky, points, sample, args.quality, args.threads)
    sub_on = run(ctx, with_bounds, sky, points, sample, args.quality, args.threads)
    sub_uncapped = run(ctx, with_bounds, sky, points, sample, args.quality, args.threads, extreme_budget=0)
    sub_neither = run(ctx, without, sky, points, sample, args.quality, args.threads, extreme_budget=0)
    print("%d texels of every %d-th roof: %.2f s with bounds, %.2f s tracing every ray; extremes uncapped: "
          "%.2f s with bounds, %.2f s tracing every ray" % (
              len(sample), args.baseline_every, sub_on["seconds"], sub_off["seconds"], sub_uncapped["seconds"],
              sub_neither["seconds"]), flush=True)
    counts = [int(c) for c in args.paired_samples.split(",") if c.strip()]
    paired = paired_study(ctx, with_bounds, sky, points, sample, counts, args.pair_factor, args.threads)
    preset_paired = preset_paired_study(ctx, with_bounds, sky, points, sample, args.quality, args.pair_factor,
                                        args.threads, sub_on, args.texel) if args.pair_factor else []
    full_on = full_paired = None
    if not args.sample_only:
        full_on = run(ctx, with_bounds, sky, points, np.arange(n), args.quality, args.threads)
        print("all %d texels with bounds: %.2f s" % (n, full_on["seconds"]), flush=True)
        if args.paired_full:
            full_paired = run(ctx, with_bounds, sky, points, np.arange(n), args.quality, args.threads,
                              pair_factor=args.pair_factor)
            print("all %d texels with bounds and paired tiles: %.2f s" % (n, full_paired["seconds"]), flush=True)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    full_off = None
    if args.full_baseline:
        full_off = run(ctx, without, sky, points, np.arange(n), args.quality, args.threads)
        print("all %d texels tracing every ray: %.2f s" % (n, full_off["seconds"]), flush=True)
    # agreement on the sample: cell means and texels, against each other's error bars
    m_on, s_on = cell_means(sub_on, points, sample)
    m_off, s_off = cell_means(sub_off, points, sample)
    spread = np.sqrt(s_on ** 2 + s_off ** 2)
    z_cells = (m_on - m_off)[spread > 0] / spread[spread > 0]
    d = sub_on["acc"] - sub_off["acc"]
    both = np.sqrt(sub_on["se"] ** 2 + sub_off["se"] ** 2)
    z_texels = d[both > 0] / both[both > 0]
    write_report(args, info_on, n, points, sample, build_on, build_off, sub_on, sub_off, full_on, full_off, peak,
                 z_cells, z_texels, time.perf_counter() - started, sub_uncapped, sub_neither, paired,
                 preset_paired_lines(args, preset_paired, len(sample), full_on, full_paired, n))


def release_freed_memory():
    """glibc keeps freed memory for reuse, which would hide a new job's growth: hand it back (malloc_trim)."""
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass


def resident_mb():
    """The process's resident memory now (Linux), MB."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / (1024.0 * 1024.0)


def extremes_agreement(a, b):
    """Cell extremes of two runs: z of min and max against their combined sigma."""
    z = []
    for m, s in ((0, 1), (2, 3)):
        spread = np.sqrt(a["extremes"][:, s] ** 2 + b["extremes"][:, s] ** 2)
        ok = spread > 0
        z.append((a["extremes"][ok, m] - b["extremes"][ok, m]) / spread[ok])
    return np.concatenate(z)


def paired_lines(args, rows, texels):
    """The paired-tiles study as a table and, per sample count, the ratios at equal error."""
    if not rows:
        return []
    lines = ["## Paired tiles (`pvacc_job_set_paired_tiles`, fixed sample counts)", "",
             "The same %d texels at fixed sample counts (%d batches), each setting baked with seeds 1 and 2: the "
             "RMS of their difference / sqrt 2 is one bake's error, RMS z checks the error bars. Tiles of at most "
             "16 neighbours of one normal; the reference takes (1 + %d) x the samples, the others pair with it "
             "(include/pvacc.h)." % (texels, batch_count(), args.pair_factor), "",
             "| samples | tiles | wall s | rays | texel error | texel sigma | texel RMS z | cell error | "
             "cell sigma | cell RMS z |", "|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append("| %d | %s | %.2f | %.3g | %.5f | %.5f | %.2f | %.6f | %.6f | %.2f |" % (
            r["samples"], "factor %d" % r["factor"] if r["factor"] else "off", r["seconds"], r["rays"],
            r["texel_error"], r["texel_se"], r["texel_z"], r["cell_error"], r["cell_se"], r["cell_z"]))
    lines.append("")
    for plain, tiled in zip(rows[0::2], rows[1::2]):
        # error^2 x cost is what a fixed count keeps (error falls as 1 / sqrt(rays)): its ratio is the speed-up
        texel = (plain["texel_error"] ** 2 * plain["rays"]) / (tiled["texel_error"] ** 2 * tiled["rays"])
        texel_wall = (plain["texel_error"] ** 2 * plain["seconds"]) / (tiled["texel_error"] ** 2 * tiled["seconds"])
        cell = (plain["cell_error"] ** 2 * plain["rays"]) / (tiled["cell_error"] ** 2 * tiled["rays"])
        lines.append("- %d samples: at equal texel error, paired tiles need %.2fx fewer rays (%.2fx less wall "
                     "time); at equal cell-mean error, %.2fx %s rays." % (
                         plain["samples"], texel, texel_wall, cell if cell >= 1 else 1 / cell,
                         "fewer" if cell >= 1 else "more"))
    lines += ["- So paired tiles serve texel images (a texel's error falls; cell means lose: what neighbours "
              "share is known only to the reference's precision, and a cell's texels no longer average it "
              "away). In the presets (next section) each tile's run is sized for the texel target and the "
              "cells' covariance kept within theirs.", ""]
    return lines


def write_report(args, info, n, points, sample, build_on, build_off, sub_on, sub_off, full_on, full_off, peak,
                 z_cells, z_texels, seconds, sub_uncapped, sub_neither, paired=(), preset_paired=()):
    ratio = sub_off["seconds"] / sub_on["seconds"]
    lines = [
        "# Performance on a district: 2 M occluder triangles, 1 M PV texels", "",
        "Generated by `PVACC_LIBRARY=build/libpvacc.so python3 bench/district.py %s` (issue 12) on %s, "
        "%d threads, pvacc %s; every figure below was measured in the run that wrote this file (%.0f s in all)."
        % (" ".join(sys.argv[1:]), datetime.datetime.now().strftime("%Y-%m-%d %H:%M"), args.threads,
           engine.version(), seconds), "",
        "## The scene (generated by the script, seed 12)", "",
        "- 100 buildings on a 10 x 10 grid, 26 m apart: walls on a 1 m grid, gable roofs (25-40 deg) on a 0.5 m "
        "grid, two chimneys and a dormer each; 1400 trees (an icosphere crown and a trunk, 1292 triangles, "
        "Embree instances, rotated and scaled); a ground plane.",
        "- %d world triangles (%d stored); Embree scene %.0f MB; occluder bounds %.1f MB; commit %.2f s with "
        "the bounds, %.2f s without." % (info["world_triangle_count"], info["stored_triangle_count"],
                                          info["embree_bytes"] / 1e6, info["occluder_bounds_bytes"] / 1e6,
                                          build_on, build_off),
        "- PV: the south slopes of 40 buildings, texels of %.2f m: **%d texels**, in %d cells (1 x 1.7 m "
        "modules); uniform sky, black ground; `--quality %s` (per-texel target %.4g, per-cell %.4g, the add-on's "
        "point targets), extremes refined as the add-on does." % (
            args.texel, n, points["cell_count"], args.quality, QUALITY_PRESETS[args.quality]["target_stderr"],
            QUALITY_PRESETS[args.quality]["cell_target_stderr"]), "",
        "## Time", "",
        "| run | texels | wall s | rays | hemisphere samples | samples per texel | rays per texel |",
        "|---|---:|---:|---:|---:|---:|---:|"]

    def row(name, r, count):
        st = r["stats"]
        lines.append("| %s | %d | %.2f | %.3g | %.3g | %.0f | %.0f |" % (
            name, count, r["seconds"], rays(st), st["hemisphere_samples"], st["hemisphere_samples"] / count,
            rays(st) / count))
    row("every %d-th roof, every ray traced, extremes uncapped" % args.baseline_every, sub_neither, len(sample))
    row("every %d-th roof, occluder bounds, extremes uncapped (before)" % args.baseline_every, sub_uncapped,
        len(sample))
    row("every %d-th roof, every ray traced, extremes capped" % args.baseline_every, sub_off, len(sample))
    row("every %d-th roof, occluder bounds, extremes capped (now)" % args.baseline_every, sub_on, len(sample))
    if full_on is not None:
        row("all roofs, occluder bounds (now)", full_on, n)
    if full_off is not None:
        row("all roofs, every ray traced (before)", full_off, n)
    main = float(np.sum(sub_on["samples"]))
    k = sub_on["refinement"]
    z_ext = extremes_agreement(sub_on, sub_uncapped)
    lines += [
        "",
        "- **Now against before (the extremes' budget), same texels, same run: %.2fx** (wall time), %.2fx fewer "
        "rays; against neither lever %.2fx." % (
            sub_uncapped["seconds"] / sub_on["seconds"],
            rays(sub_uncapped["stats"]) / max(1, rays(sub_on["stats"])),
            sub_neither["seconds"] / sub_on["seconds"]),
        "- **The occluder bounds alone** (both runs capped): %.2fx (wall time); %.2fx fewer rays, %.2fx fewer "
        "samples."
        % (ratio, rays(sub_off["stats"]) / max(1, rays(sub_on["stats"])),
           sub_off["stats"]["hemisphere_samples"] / max(1, sub_on["stats"]["hemisphere_samples"])),
        "- **The extremes' budget alone** (both with the bounds): %.2fx (wall time). Uncapped, the extremes (up "
        "to 32 candidates per end of each cell, each again with 16x its samples, and the two winners once more) "
        "took %.0f %% of the samples (%.3g of %.3g); capped at %g x each cell's main pass, %.0f %%. Multipliers "
        "of the %d cells: %s; their extremes' error bars are about sqrt(16 / k) x the uncapped ones, each "
        "with what its choice may cost (median sigma of min and max %.5f capped, %.5f uncapped); capped against "
        "uncapped, min and max agree with RMS z %.2f "
        "(largest |z| %.2f, share within 2 sigma %.3f)." % (
            sub_uncapped["seconds"] / sub_on["seconds"],
            100 * (1 - main / sub_uncapped["stats"]["hemisphere_samples"]),
            sub_uncapped["stats"]["hemisphere_samples"] - main, sub_uncapped["stats"]["hemisphere_samples"],
            EXTREME_BUDGET, 100 * (1 - main / sub_on["stats"]["hemisphere_samples"]), len(k),
            ", ".join("k = %d: %d" % (v, int(np.sum(k == v))) for v in np.unique(k)),
            float(np.median(sub_on["extremes"][:, [1, 3]])), float(np.median(sub_uncapped["extremes"][:, [1, 3]])),
            float(np.sqrt(np.mean(z_ext ** 2))), float(np.max(np.abs(z_ext))), float(np.mean(np.abs(z_ext) <= 2))),
        ("- All %d texels with the bounds: **%.1f s**%s." % (
            n, full_on["seconds"],
            "; every ray traced: %.1f s (%.2fx)" % (full_off["seconds"], full_off["seconds"] / full_on["seconds"])
            if full_off is not None else
            "; every ray traced, extrapolated from the roofs above: %.0f s" % (
                sub_off["seconds"] * n / len(sample)))) if full_on is not None else
        ("- All %d texels were not run (`--sample-only`); extrapolated from the roofs above: %.0f s with the "
         "bounds, %.0f s tracing every ray." % (n, sub_on["seconds"] * n / len(sample),
                                                 sub_off["seconds"] * n / len(sample))),
        "- Texels with nothing above their plane cost no sample: %d of %d (%.1f %%)." % (
            int(np.sum(sub_on["samples"] == 0)), len(sample), 100.0 * np.mean(sub_on["samples"] == 0)),
        "- Peak resident memory of the whole run (both scenes, numpy arrays of the generator and of the "
        "results included): %.0f MB." % peak] + ([
        "- Memory of the job over all texels (the process's resident peak while the job exists, sampled every 10 "
        "ms, less its resident memory just before, per texel: the job's own arrays, its copies of the inputs "
        "and the results read back, together; the caller's arrays exist before and are not counted): "
        "**%.0f bytes per texel**, against the goal of 32 (issue 12); the Embree scene and the bounds are the "
        "%.0f and %.1f MB above. What the job holds per point (csrc/job.c): its copies of the position and "
        "normal (48 bytes), weight and size (16), cell (4), its order (8) and target (8); Acc, its error and the "
        "open value (24) and the samples (4); while the main pass runs, the parts of each error bar that the "
        "pooling reads (40), and while it pools, its grid and prior (24) and the pooled variance (8). The "
        "extremes' arrays are per candidate (at most 64 a cell), the shading factor is derived." % (
            full_on["bytes_per_texel"], info["embree_bytes"] / 1e6, info["occluder_bounds_bytes"] / 1e6)]
        if full_on is not None and full_on.get("bytes_per_texel") else []) + ["",
        "## The answers agree", "",
        "On the roofs of the comparison, the two runs are independent estimates of the same values (different "
        "estimators, seed 1 each):", "",
        "- cell means: %d cells, RMS of (with - without) / combined sigma = %.2f (ideal 1), largest |z| %.2f, "
        "share within 2 sigma %.3f;" % (len(z_cells), float(np.sqrt(np.mean(z_cells ** 2))),
                                          float(np.max(np.abs(z_cells))), float(np.mean(np.abs(z_cells) <= 2))),
        "- texels: RMS z %.2f, share within 2 sigma %.3f; RMS reported sigma %.5f with the bounds, %.5f without."
        % (float(np.sqrt(np.mean(z_texels ** 2))), float(np.mean(np.abs(z_texels) <= 2)),
           float(np.sqrt(np.mean(sub_on["se"] ** 2))), float(np.sqrt(np.mean(sub_off["se"] ** 2)))), "",
        "## What the bounds do (csrc/occluder_bounds.c, csrc/estimator.c)", "",
        "At commit the scene's triangles are split into clusters of at most 16 (median splits), under a tree of "
        "boxes. For each texel (reused by its neighbours on the same plane within a few texel spacings, in a "
        "Morton order), the tree is walked: a box wholly below the texel's plane cannot block it; a far, small "
        "subtree closes one cone; a near cluster closes the cone around its triangles' parts above the plane "
        "(or, triangle by triangle, the half space towards each plane). The cones are rasterised onto 32 x 64 "
        "cells of the cosine-warped square. Cells left open need no ray; under this piecewise-uniform sky an "
        "open cell's light is exact (pi L / 2048 / E_ref), and that of a cell in which every ray from every "
        "origin of the texel hits one near triangle, one of the two triangles of a planar convex quad (the "
        "wall and roof grids' squares: their shared diagonal), one of two near triangles that share an edge "
        "(a fold: a grid line, a box's corner), or a wall standing on the texel's plane (down to the horizon "
        "under its foot: a chimney on the roof), is zero, and the samples, pilot included, go "
        "to the other cells only. `pvacc_scene_set_occluder_bounds(scene, 0)` traces every ray as before.", "",
        "## What the extremes' budget does (csrc/job.c, `pvacc_job_set_extreme_budget`)", "",
        "A cell's min and max are those of its texels' true values: the texels that could hold them (within 3 "
        "sigma of the extreme, at most 32 per end) are estimated again, independently, and the one chosen (by "
        "that estimate and the main pass's, combined) a third time; its error bar adds what the choice may "
        "cost where candidates are tied within their noise (a bootstrap of the choice, csrc/extremes.c). At "
        "16x samples each, a module whose texels are a few hundred, a third of them candidates, spends several "
        "times its main pass on them. Under a budget b each cell's multiplier is the largest k <= 16 (at least "
        "1) at which candidates and winners cost at most b x the cell's main pass: the add-on's b = %g keeps "
        "k = 16 for cells of thousands of texels; a module of 0.1 m texels (170) gets 1, of 0.05 m texels "
        "(680) 1-16 by how many of its texels are candidates (the list above). Their extremes' error bars are "
        "then sqrt(16 / k) x wider, up to a texel's own, as reported; their coverage of the exact extreme texel "
        "over seeds is in `docs/footprints.md`." % EXTREME_BUDGET, ""] + paired_lines(args, paired, len(sample)) + \
        list(preset_paired)
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "performance.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
