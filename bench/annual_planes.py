"""Unobstructed planes under a weather file's year and June (issue 8): pvacc's
Monte Carlo bake against a deterministic quadrature of the same model hour by
hour (each hour's Perez sky, its sun, the ground), in one run.  Plain Python:

    PYTHONPATH=addon /usr/bin/python3 bench/annual_planes.py [--epw FILE] [--samples 4096] [--out docs]
    .venv/reference/bin/python bench/annual_planes.py --climate greensboro|sand_point --out docs

Writes docs/annual_planes.md (and prints it) for chicago.epw; with --epw, the
page is named after the file (docs/annual_planes_<name>.md); --climate takes
one of the TMY3 files pvlib ships, as EPW (bench/annual_radiance.py
tmy3_epw; needs pvlib, in the reference venv).
tests/reference/test_annual_planes_climates.py runs the same comparison on
climates pvacc was not developed with.
"""
import argparse
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "addon"))
from pvacc.core import engine, irradiation  # noqa: E402

EPW = os.path.join(ROOT, "tests", "data", "chicago.epw")
PLANES = [("horizontal", 0, 180), ("south 30", 30, 180), ("south 60", 60, 180), ("vertical S", 90, 180),
          ("vertical E", 90, 90), ("vertical W", 90, 270), ("vertical N", 90, 0)]


def plane_normals(planes=PLANES):
    tilt = np.radians([p[1] for p in planes])
    facing = np.radians([p[2] for p in planes])
    return np.stack([np.sin(tilt) * np.sin(facing), np.sin(tilt) * np.cos(facing), np.cos(tilt)], axis=1)


def quadrature(ctx, weather, normals, albedo):
    """Wh/m2 of each plane in each hour (planes x hours): each hour's own Perez
    sky by the library's open-plane rule, its sun, and the ground."""
    hours = weather.hours()
    alt, az = weather.sun()
    doy = np.array([(np.datetime64("2001-%02d-%02d" % (m, d)) - np.datetime64("2001-01-01")).astype(int) + 1
                    for m, d in zip(hours["month"], hours["day"])])
    quad = np.zeros((len(normals), len(alt)))
    for i in range(len(alt)):
        ground = albedo * hours["ghi"][i] * 0.5 * (1 - normals[:, 2])
        try:
            s = engine.PerezSky(ctx, alt[i], az[i], hours["dhi"][i], hours["dni"][i], doy[i])
        except engine.PvaccError:   # no light
            quad[:, i] = ground
            continue
        e = s.reference_irradiance()
        quad[:, i] = [s.open_accessibility(n) * e for n in normals] + ground
        s.close()
    return quad


def run_plane_job(ctx, scene, sky, positions, normals, samples, seed):
    """One point per plane, each its own cell, with cell tallies: the job
    after its run, and the run's seconds."""
    job = engine.Job(ctx, scene, sky, positions, normals, cells=np.arange(len(normals), dtype=np.uint32),
                     cell_count=len(normals), settings=engine.Settings(samples=samples, seed=seed))
    job.enable_cell_tallies()
    t0 = time.perf_counter()
    job.run()
    return job, time.perf_counter() - t0


def bake(ctx, weather, period, normals, samples, seed, albedo):
    """One bake of the planes on the period's cumulative sky: the period's
    kWh/m2 and its sigma per plane, the hourly series (planes x the period's
    hours, W/m2), the records' first index and the bake's seconds."""
    hours = weather.hours()
    first, count = irradiation.period_records(hours["month"], period)
    sky = engine.WeatherSky(ctx, weather, first, count, albedo=albedo)
    href = sky.info["reference_wh_m2"]
    scene = engine.Scene(ctx)
    scene.commit()
    pos = np.arange(len(normals))[:, None] * np.array([10.0, 0, 0])
    job, seconds = run_plane_job(ctx, scene, sky, pos, normals, samples, seed)
    pts = job.point_results()
    suns, _ = job.cell_suns(32)
    hourly = irradiation.hourly_irradiance(job.cell_tallies(), sky.patch_shares(), sky.sun_hours(), href, suns)
    out = dict(kwh=pts["acc"] * href / 1000, sigma=pts["acc_stderr"] * href / 1000, hourly=hourly,
               first=first, count=count, href=href, seconds=seconds)
    job.close(), sky.close(), scene.close()
    return out


def compare(epw, samples=4096, seed=5, albedo=0.2, periods=("annual", "month:6")):
    """Per period: the bake and the quadrature (kWh/m2 per plane), the
    bake's sigma, the largest relative monthly deviation and the hours' RMS
    deviation (W/m2) of each plane; and the quadrature's seconds."""
    normals = plane_normals()
    with engine.Context() as ctx, engine.Weather(ctx, epw) as w:
        t0 = time.perf_counter()
        quad = quadrature(ctx, w, normals, albedo)
        result = {"quadrature_seconds": time.perf_counter() - t0, "periods": {}}
        months_all = w.hours()["month"]
        for period in periods:
            b = bake(ctx, w, period, normals, samples, seed, albedo)
            q = quad[:, b["first"]:b["first"] + b["count"]]
            months = months_all[b["first"]:b["first"] + b["count"]]
            mq, mh = irradiation.monthly_kwh(q, months), irradiation.monthly_kwh(b["hourly"], months)
            lit = mq > 1e-9
            month_dev = np.array([np.max(np.abs(mh[k][lit[k]] - mq[k][lit[k]]) / mq[k][lit[k]])
                                  for k in range(len(normals))])
            result["periods"][period] = dict(
                bake=b["kwh"], sigma=b["sigma"], series=b["hourly"].sum(1) / 1000, quadrature=q.sum(1) / 1000,
                month_dev=month_dev, hour_rms=np.sqrt(np.mean((b["hourly"] - q) ** 2, axis=1)), hours=b["count"],
                href=b["href"], seconds=b["seconds"])
    return result


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--epw", default=EPW)
    ap.add_argument("--climate", default="", help="greensboro or sand_point: pvlib's TMY3 file as EPW")
    ap.add_argument("--samples", type=int, default=4096)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--albedo", type=float, default=0.2)
    ap.add_argument("--out", default=os.path.join(ROOT, "docs"))
    args = ap.parse_args()
    if args.climate:
        import tempfile
        import annual_radiance
        args.epw = annual_radiance.tmy3_epw(annual_radiance.pvlib_tmy3(annual_radiance.OTHER_CLIMATES[args.climate]),
                                            os.path.join(tempfile.mkdtemp(), args.climate + ".epw"))
    r = compare(args.epw, args.samples, args.seed, args.albedo)
    name = os.path.basename(args.epw)
    lines = ["# Unobstructed planes under %s (measured by `bench/annual_planes.py`)" % name, "",
             "pvacc: one bake of %d directions per point on the period's cumulative sky (seed %d), "
             "albedo %.1f; its hourly series from the cell tallies and a sun pass of 32 rays per hour.  "
             "Quadrature: the same model hour by hour (each hour's Perez sky by the library's open-plane "
             "rule, its sun as a disc, the ground), %.1f s for 8760 hours.  kWh/m2." % (
                 args.samples, args.seed, args.albedo, r["quadrature_seconds"]), ""]
    for period, p in r["periods"].items():
        lines += ["## %s (%d hours, H_ref %.2f kWh/m2, bake %.2f s)" % (period, p["hours"], p["href"] / 1000,
                                                                       p["seconds"]), "",
                  "| plane | pvacc bake | ± σ | series total | quadrature | bake − quadrature | in σ "
                  "| months: max rel. dev. | hours: RMS dev. W/m2 |",
                  "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for k, (plane, _, _) in enumerate(PLANES):
            h, e, qq = p["bake"][k], p["sigma"][k], p["quadrature"][k]
            lines.append("| %s | %.2f | %.2f | %.2f | %.2f | %+.2f (%+.3f %%) | %.2f | %.4f | %.2f |" % (
                plane, h, e, p["series"][k], qq, h - qq, 100 * (h / qq - 1), (h - qq) / e, p["month_dev"][k],
                p["hour_rms"][k]))
        lines.append("")
    text = "\n".join(lines) + "\n"
    print(text)
    os.makedirs(args.out, exist_ok=True)
    page = "annual_planes.md" if os.path.abspath(args.epw) == EPW else "annual_planes_%s.md" % (
        os.path.splitext(name)[0])
    with open(os.path.join(args.out, page), "w") as f:
        f.write(text)


if __name__ == "__main__":
    main()
