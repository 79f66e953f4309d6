"""Calibration of the reported standard errors (issue 4, item 2).

Over many independent seeds, on cases with an exact answer, counts how often
an estimate lies within 2 reported sigma of the exact value, per point and per
cell mean, for each sampler and quality preset, with the add-on's paired tiles
(quality.PAIR_FACTOR; --paired-tiles 0: off).  Writes docs/calibration.md and
docs/calibration.png.  Runs without Blender (ctypes + numpy):

    /usr/bin/python3 bench/calibration.py [--seeds 50] [--out docs]
"""
import argparse
import math
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "addon"))
from pvacc.core import engine  # noqa: E402
from pvacc.core.quality import batch_count, pair_factor  # noqa: E402

GRID = 8  # points per side on each PV surface
DENSE_GRID = 64  # ... and on the well whose runs are sized by their neighbours


def disc_directions(alt, az, n=64):
    """Equal-solid-angle directions over the 0.533 deg solar disc."""
    half = math.radians(0.533 / 2)
    s = np.array([math.cos(alt) * math.sin(az), math.cos(alt) * math.cos(az), math.sin(alt)])
    t = np.cross(s, [0, 0, 1.0])
    t /= np.linalg.norm(t)
    b = np.cross(s, t)
    ci = 1 - (np.arange(n) + 0.5) / n * (1 - math.cos(half))
    phi = 2 * math.pi * (np.arange(2 * n) + 0.5) / (2 * n)
    C, P = np.meshgrid(ci, phi, indexing="ij")
    S = np.sqrt(1 - C * C)
    d = C[..., None] * s + S[..., None] * (np.cos(P)[..., None] * t + np.sin(P)[..., None] * b)
    return d.reshape(-1, 3)


def corner_view_factor(a, b, c):
    x, y = a / c, b / c
    sx, sy = math.sqrt(1 + x * x), math.sqrt(1 + y * y)
    return (x / sx * math.atan(y / sx) + y / sy * math.atan(x / sy)) / (2 * math.pi)


def parallel_rectangles_view_factor(a, b, c):
    """Hottel: view factor between directly opposed parallel a x b rectangles at c."""
    x, y = a / c, b / c
    return 2 / (math.pi * x * y) * (
        math.log(math.sqrt((1 + x * x) * (1 + y * y) / (1 + x * x + y * y)))
        + x * math.sqrt(1 + y * y) * math.atan(x / math.sqrt(1 + y * y))
        + y * math.sqrt(1 + x * x) * math.atan(y / math.sqrt(1 + x * x))
        - x * math.atan(x) - y * math.atan(y))


def point_view_factor(x, y, c):
    return sum(corner_view_factor(w, h, c) for w in (x, 1 - x) for h in (y, 1 - y) if w > 0 and h > 0)


def cie_radiance(params, sun, d):
    """ISO 15469 relative luminance, written again here (independent of csrc)."""
    a, b, c, dd, e = params
    cz = d[..., 2]
    chi = np.arccos(np.clip(d @ sun, -1, 1))
    zs = math.acos(sun[2])
    f = lambda x: 1 + c * (np.exp(dd * x) - math.exp(dd * math.pi / 2)) + e * np.cos(x) ** 2
    return f(chi) * (1 + a * np.exp(b / cz)) / (f(zs) * (1 + a * math.exp(b)))


def well_floor_under_sky(x, y, depth, radiance, order=96):
    """E at floor point (x, y) of a 1 x 1 x depth well: integral over the opening
    of L(w) cos^2 / r^2 dA = L depth^2 / r^4 dA (Gauss-Legendre)."""
    g, w = np.polynomial.legendre.leggauss(order)
    u, wu = 0.5 * (g + 1), 0.5 * w
    qx, qy = np.meshgrid(u, u, indexing="ij")
    wx = np.outer(wu, wu)
    vx, vy = qx - x, qy - y
    r2 = vx * vx + vy * vy + depth * depth
    d = np.stack([vx, vy, np.full_like(vx, depth)], axis=-1) / np.sqrt(r2)[..., None]
    return float(np.sum(wx * radiance(d) * depth * depth / (r2 * r2)))


def well_case(ctx, depth, grid=GRID):
    s = engine.Scene(ctx)
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                  [0, 0, depth], [1, 0, depth], [1, 1, depth], [0, 1, depth]], dtype=np.float32)
    t = np.array([[0, 1, 2], [0, 2, 3], [0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5],
                  [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]], dtype=np.uint32)
    s.add_instance(s.add_mesh("well", v, t))
    s.commit()
    c = (np.arange(grid) + 0.5) / grid
    xx, yy = np.meshgrid(c, c, indexing="ij")
    pos = np.stack([xx.ravel(), yy.ravel(), np.zeros(grid * grid)], axis=1)
    nrm = np.tile([0.0, 0.0, 1.0], (grid * grid, 1))
    return s, pos, nrm


def plane_case(ctx, tilt_deg):
    b = math.radians(tilt_deg)
    n = np.array([0, -math.sin(b), math.cos(b)])
    t = np.array([1.0, 0, 0])
    bb = np.cross(n, t)
    corners = np.array([-t - bb, t - bb, t + bb, -t + bb], dtype=np.float32)
    s = engine.Scene(ctx)
    s.add_instance(s.add_mesh("plane", corners, np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32)))
    s.commit()
    c = np.linspace(-0.8, 0.8, GRID)
    uu, vv = np.meshgrid(c, c, indexing="ij")
    pos = uu.ravel()[:, None] * t + vv.ravel()[:, None] * bb
    return s, pos, np.tile(n, (GRID * GRID, 1))


CIE_12 = (-1.0, -0.32, 10, -3.0, 0.45)
SUN_BEAM = 4.0                          # DNI / DHI


def well_floor_sun(x, y, depth, disc):
    """Mean over the disc of V cos for floor point (x, y): a direction is clear
    if it leaves through the 1 x 1 opening at height depth."""
    t = depth / disc[:, 2]
    ox, oy = x + disc[:, 0] * t, y + disc[:, 1] * t
    clear = (ox >= 0) & (ox <= 1) & (oy >= 0) & (oy <= 1)
    return float(np.mean(clear * disc[:, 2]))


def cases(ctx, dense=False):
    sun = np.array([0.0, -math.cos(math.radians(30)), math.sin(math.radians(30))])
    cie = lambda d: cie_radiance(CIE_12, sun, d)
    # E_ref of the CIE sky by the same opening quadrature on a very shallow, wide "well":
    # use the library-independent hemisphere rule instead: integrate over (cos Z, az).
    g, w = np.polynomial.legendre.leggauss(200)
    mu, wm = 0.5 * (g + 1), 0.5 * w
    az, wa = math.pi * (g + 1), math.pi * w
    M, A = np.meshgrid(mu, az, indexing="ij")
    S = np.sqrt(1 - M * M)
    d = np.stack([S * np.sin(A), S * np.cos(A), M], axis=-1)
    e_ref = float(np.sum(np.outer(wm, wa) * cie(d) * M))

    out = []
    scene, pos, nrm = well_case(ctx, 1.0)
    exact = np.array([point_view_factor(x, y, 1.0) for x, y, _ in pos])
    out.append(("well 1x1x1, uniform sky", scene, pos, nrm, engine.Sky(ctx, "uniform"), exact))
    scene2, pos2, nrm2 = well_case(ctx, 0.5)
    exact2 = np.array([well_floor_under_sky(x, y, 0.5, cie) for x, y, _ in pos2]) / e_ref
    out.append(("well 1x1x0.5, CIE 12 sun 30 deg S", scene2, pos2, nrm2,
                engine.Sky(ctx, "cie:12", sun_altitude=30, sun_azimuth=180), exact2))
    # the same well with a sun beam: exact = (E_sky + DNI <V cos>_disc) / (DHI + DNI <cos Z>_disc)
    disc = disc_directions(math.radians(30), math.radians(180), n=48)  # the sun above
    open_sun = float(np.mean(disc[:, 2]))
    sun_part = np.array([well_floor_sun(x, y, 0.5, disc) for x, y, _ in pos2])
    exact_sun = (exact2 + SUN_BEAM * sun_part) / (1 + SUN_BEAM * open_sun)
    out.append(("well 1x1x0.5, CIE 12 + sun beam (DNI = 4 DHI) 30 deg S", scene2, pos2, nrm2,
                engine.Sky(ctx, "cie:12", sun_altitude=30, sun_azimuth=180, sun_beam_ratio=SUN_BEAM), exact_sun))
    # The same well with points 1/64 apart: closer than the job's neighbourhood, so that every run
    # but the first of each chunk is sized by its neighbour's run, not by a pilot of its own
    # (estimator.c); the 8 x 8 points above are too far apart for that.  The default sampler only.
    if dense:
        scene4, pos4, nrm4 = well_case(ctx, 0.5, DENSE_GRID)
        sky_part = np.array([well_floor_under_sky(x, y, 0.5, cie) for x, y, _ in pos4]) / e_ref
        sun_part4 = np.array([well_floor_sun(x, y, 0.5, disc) for x, y, _ in pos4])
        out.append(("well 1x1x0.5, CIE 12 + sun beam, %d x %d points (sized by neighbours)" % (DENSE_GRID, DENSE_GRID),
                    scene4, pos4, nrm4,
                    engine.Sky(ctx, "cie:12", sun_altitude=30, sun_azimuth=180, sun_beam_ratio=SUN_BEAM),
                    (sky_part + SUN_BEAM * sun_part4) / (1 + SUN_BEAM * open_sun), ["sky-importance"]))
    scene3, pos3, nrm3 = plane_case(ctx, 60)
    exact3 = np.full(len(pos3), (1 + math.cos(math.radians(60))) / 2)
    out.append(("open plane tilted 60 deg, uniform", scene3, pos3, nrm3, engine.Sky(ctx, "uniform"), exact3))
    return out


def coverage(ctx, scene, sky, pos, nrm, exact, quality, sampler, seeds, pooled=True, paired=0):
    """Runs one case over seeds 1..seeds and compares with the exact values:
    the share of points (and of cell means) within 2 reported sigma, the RMS
    error and the RMS reported sigma, and the mean samples per point."""
    inside_p = inside_c = total_p = noisy_p = noisy_c = exact_p = 0
    err2 = sig2 = exact_error = 0.0
    samples = 0
    t0 = time.perf_counter()
    cell_err = []
    for seed in range(1, seeds + 1):
        job = engine.Job(ctx, scene, sky, pos, nrm,
                         settings=engine.Settings(quality=quality, seed=seed, sampler=sampler))
        job.set_stderr_pooling(pooled)
        job.set_batches(batch_count())   # as the add-on bakes
        if paired:   # --paired-tiles: the cell's covariance within its target, as the add-on sets it
            job.set_paired_tiles(paired)
            job.set_cell_targets([engine.QUALITY_PRESETS[quality]["cell_target_stderr"]])
        job.run()
        r = job.point_results()
        c = job.cell_results()[0]
        job.close()
        e = r["acc"] - exact
        # Points the occluder bounds solve exactly (nothing in view: no sample,
        # sigma 0) are counted apart: their error is rounding, shown as such.
        noisy = r["acc_stderr"] > 0
        inside_p += int(np.sum(np.abs(e[noisy]) <= 2 * r["acc_stderr"][noisy]))
        noisy_p += int(np.sum(noisy))
        exact_p += int(np.sum(~noisy))
        if np.any(~noisy):
            exact_error = max(exact_error, float(np.max(np.abs(e[~noisy]))))
        total_p += len(e)
        err2 += float(np.sum(e * e))
        sig2 += float(np.sum(r["acc_stderr"] ** 2))
        samples += int(np.sum(r["samples"]))
        ce = c["acc_mean"] - float(np.mean(exact))
        cell_err.append((ce, c["acc_mean_stderr"]))
        if c["acc_mean_stderr"] > 0:
            inside_c += abs(ce) <= 2 * c["acc_mean_stderr"]
            noisy_c += 1
        else:
            exact_error = max(exact_error, abs(ce))
    ce = np.array(cell_err)
    return dict(samples=samples / total_p, rms=math.sqrt(err2 / total_p), sigma=math.sqrt(sig2 / total_p),
                cover_p=inside_p / noisy_p if noisy_p else float("nan"),
                cell_rms=float(np.sqrt(np.mean(ce[:, 0] ** 2))),
                cell_sigma=float(np.sqrt(np.mean(ce[:, 1] ** 2))),
                cover_c=inside_c / noisy_c if noisy_c else float("nan"),
                exact_share=exact_p / total_p, exact_error=exact_error,
                seconds=time.perf_counter() - t0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--out", default=os.path.join(ROOT, "docs"))
    ap.add_argument("--presets", default=",".join(engine.QUALITY_PRESETS))
    ap.add_argument("--cases", default="", help="only the cases whose name contains this text")
    ap.add_argument("--paired-tiles", type=int, default=-1, metavar="F",
                    help="every run with paired tiles of reference factor F (default -1: the add-on's, "
                         "quality.PAIR_FACTOR; 0: off)")
    args = ap.parse_args()
    args.factor = pair_factor(args.paired_tiles, adaptive=True)
    ctx = engine.Context()
    samplers = ["cosine", "cosine-stratified", "sky-importance"]
    presets = args.presets.split(",")
    rows = []
    for name, scene, pos, nrm, sky, exact, *only in cases(ctx, dense=True):
        if args.cases not in name:
            continue
        for sampler in (only[0] if only else samplers):
            for preset in presets:
                row = coverage(ctx, scene, sky, pos, nrm, exact, preset, sampler, args.seeds,
                               paired=args.factor)
                own = coverage(ctx, scene, sky, pos, nrm, exact, preset, sampler, args.seeds, pooled=False,
                               paired=args.factor)
                rows.append(dict(row, case=name, sampler=sampler, preset=preset, own_cover_p=own["cover_p"],
                                 own_cover_c=own["cover_c"], own_sigma=own["sigma"],
                                 target=engine.QUALITY_PRESETS[preset]["target_stderr"]))
                r = rows[-1]
                print("%-34s %-10s %-8s samples %7.0f  rms %.4f sigma %.4f  2s-cover %.3f (own %.3f) | cell rms "
                      "%.5f sigma %.5f cover %.2f (own %.2f)  (%.1fs)" % (
                          name, sampler, preset, r["samples"], r["rms"], r["sigma"], r["cover_p"], r["own_cover_p"],
                          r["cell_rms"], r["cell_sigma"], r["cover_c"], r["own_cover_c"], r["seconds"]), flush=True)
    write_report(rows, args)


def write_report(rows, args):
    os.makedirs(args.out, exist_ok=True)
    name = "calibration"
    lines = ["# Calibration of the reported standard errors", "",
             "Generated by `/usr/bin/python3 bench/calibration.py --seeds %d --presets %s%s`; every figure was "
             "measured in the run that wrote this file. Each row: %d independent seeds x %d points per case (%d on "
             "the dense well, whose points are close enough for each run to be sized by its neighbour's); exact "
             "values from closed "
             "forms (well: differential-element view factor; open plane: (1 + cos b)/2) or, for the CIE sky in the "
             "well, a 96x96 Gauss-Legendre quadrature over the well's opening of an independent implementation of "
             "the CIE formula; with the sun beam, plus DNI times the disc's clear share of cos Z (a 48 x 96 grid "
             "over the 0.533 degree disc, each direction clear if it leaves through the opening), over "
             "DHI + DNI times the disc's mean cos Z. Every run as the add-on's presets bake: %s." % (
                 args.seeds, args.presets, " --paired-tiles %d" % args.paired_tiles if args.paired_tiles >= 0 else "",
                 args.seeds, GRID * GRID, DENSE_GRID * DENSE_GRID,
                 "paired tiles of factor %d, each cell's covariance within the preset's cell target "
                 "(`pvacc_job_set_cell_targets`): the 64-point cases' cells leave the tiles no room, so only the "
                 "dense well pairs" % args.factor if args.factor else "paired tiles off"), "",
             "- *2s cover (points)*: share of per-point estimates within 2 reported sigma of the exact value "
             "(ideal 0.954), the error bars pooled with the neighbours' as the add-on reports them "
             "(`pvacc_job_set_stderr_pooling`); *own*: the same estimates with each point's error bar from its "
             "own batches (`--own-stderr`), whose 15 or more degrees of freedom cover about 0.94.",
             "- *rms / sigma*: observed RMS error over the reported RMS sigma (ideal 1; pooled).",
             "- *cell*: the same for the cell mean (area-weighted mean of the points). With %d seeds a cell "
             "share has a binomial standard error of %.3f at the ideal 0.954 (a point share, over %d points, "
             "%.3f): cell shares from %.2f to 1 are within two of them." % (
                 args.seeds, math.sqrt(0.954 * 0.046 / args.seeds), args.seeds * GRID * GRID,
                 math.sqrt(0.954 * 0.046 / (args.seeds * GRID * GRID)),
                 0.954 - 2 * math.sqrt(0.954 * 0.046 / args.seeds)),
             "- *exact points*: share of points that the occluder bounds solve exactly (nothing can block any "
             "of their rays: no sample, sigma 0; `pvacc_scene_set_occluder_bounds`), and the largest error of those "
             "points (and of zero-sigma cell means) against the closed form: rounding only. The coverage columns "
             "count the other points and cells (n/a when there are none).", "",
             "| case | sampler | preset | target sigma | samples/point | rms error | reported sigma | rms/sigma | "
             "2s cover (points) | own | cell rms | cell sigma | 2s cover (cells) | own | exact points | "
             "their max error |",
             "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]

    def share(x):
        return "n/a" if x != x else "%.3f" % x
    for r in rows:
        lines.append("| %s | %s | %s | %.3g | %.0f | %.5f | %.5f | %s | %s | %s | %.6f | %.6f | %s | %s | %.3f "
                     "| %.1e |" % (
                         r["case"], r["sampler"], r["preset"], r["target"], r["samples"], r["rms"], r["sigma"],
                         "%.2f" % (r["rms"] / r["sigma"]) if r["sigma"] > 0 else "n/a", share(r["cover_p"]),
                         share(r["own_cover_p"]), r["cell_rms"], r["cell_sigma"], share(r["cover_c"]),
                         share(r["own_cover_c"]), r["exact_share"], r["exact_error"]))
    with open(os.path.join(args.out, name + ".md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fig, ax = plt.subplots(figsize=(10, 5))
    labels = ["%s\n%s" % (r["sampler"], r["preset"]) for r in rows if r["case"] == rows[0]["case"]]
    cases_ = list(dict.fromkeys(r["case"] for r in rows))
    width = 0.8 / len(cases_)
    for k, case in enumerate(cases_):
        vals = [r["cover_p"] for r in rows if r["case"] == case]
        ax.bar(np.arange(len(vals)) + k * width, vals, width, label=case)
    ax.axhline(0.954, color="k", lw=1, ls="--", label="ideal 0.954")
    ax.set_xticks(np.arange(len(labels)) + 0.4 - width / 2)
    ax.set_xticklabels(labels, fontsize=7, rotation=30, ha="right")
    ax.set_ylim(0.85, 1.0)
    ax.set_ylabel("share of points within 2 reported sigma")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.28), ncol=4)
    ax.set_title("Coverage of the reported standard error")
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, name + ".png"), dpi=120)


if __name__ == "__main__":
    main()
