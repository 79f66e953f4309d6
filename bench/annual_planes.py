"""Unobstructed planes under a weather file's year and June (issue 8): pvacc's
Monte Carlo bake against a deterministic quadrature of the same model hour by
hour (each hour's Perez sky, its sun, the ground), in one run.  Plain Python:

    PYTHONPATH=addon /usr/bin/python3 bench/annual_planes.py [--samples 4096] [--out docs]

Writes docs/annual_planes.md (and prints it).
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


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=4096)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--albedo", type=float, default=0.2)
    ap.add_argument("--out", default=os.path.join(ROOT, "docs"))
    args = ap.parse_args()
    ctx = engine.Context()
    w = engine.Weather(ctx, EPW)
    hours = w.hours()
    alt, az = w.sun()
    tilt = np.radians([p[1] for p in PLANES])
    facing = np.radians([p[2] for p in PLANES])
    normals = np.stack([np.sin(tilt) * np.sin(facing), np.sin(tilt) * np.cos(facing), np.cos(tilt)], axis=1)
    doy = np.array([(np.datetime64("2001-%02d-%02d" % (m, d)) - np.datetime64("2001-01-01")).astype(int) + 1
                    for m, d in zip(hours["month"], hours["day"])])
    # the quadrature, hour by hour (each hour's own Perez sky object, its open-plane rule)
    t0 = time.perf_counter()
    quad = np.zeros((len(PLANES), len(alt)))
    for i in range(len(alt)):
        ground = args.albedo * hours["ghi"][i] * 0.5 * (1 - normals[:, 2])
        try:
            s = engine.PerezSky(ctx, alt[i], az[i], hours["dhi"][i], hours["dni"][i], doy[i])
        except engine.PvaccError:   # no light
            quad[:, i] = ground
            continue
        e = s.reference_irradiance()
        quad[:, i] = [s.open_accessibility(n) * e for n in normals] + ground
        s.close()
    quad_seconds = time.perf_counter() - t0
    scene = engine.Scene(ctx)
    scene.commit()
    lines = ["# Unobstructed planes under chicago.epw (measured by `bench/annual_planes.py`)", "",
             "pvacc: one bake of %d directions per point on the period's cumulative sky (seed %d), "
             "albedo %.1f; its hourly series from the cell tallies and a sun pass of 32 rays per hour.  "
             "Quadrature: the same model hour by hour (each hour's Perez sky by the library's open-plane "
             "rule, its sun as a disc, the ground), %.1f s for 8760 hours.  kWh/m2." % (
                 args.samples, args.seed, args.albedo, quad_seconds), ""]
    for period in ("annual", "month:6"):
        first, count = irradiation.period_records(hours["month"], period)
        sky = engine.WeatherSky(ctx, w, first, count, albedo=args.albedo)
        href = sky.info["reference_wh_m2"]
        pos = np.arange(len(PLANES))[:, None] * np.array([10.0, 0, 0])
        job = engine.Job(ctx, scene, sky, pos, normals, cells=np.arange(len(PLANES), dtype=np.uint32),
                         cell_count=len(PLANES), settings=engine.Settings(samples=args.samples, seed=args.seed))
        job.enable_cell_tallies()
        t0 = time.perf_counter()
        job.run()
        seconds = time.perf_counter() - t0
        pts = job.point_results()
        suns, _ = job.cell_suns(32)
        hourly = irradiation.hourly_irradiance(job.cell_tallies(), sky.patch_shares(), sky.sun_hours(), href, suns)
        q = quad[:, first:first + count]
        months = hours["month"][first:first + count]
        mq, mh = irradiation.monthly_kwh(q, months), irradiation.monthly_kwh(hourly, months)
        lit = mq > 1e-9
        lines += ["## %s (%d hours, H_ref %.2f kWh/m2, bake %.2f s)" % (period, count, href / 1000, seconds), "",
                  "| plane | pvacc bake | ± σ | series total | quadrature | bake − quadrature | in σ "
                  "| months: max rel. dev. | hours: RMS dev. W/m2 |",
                  "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for k, (name, _, _) in enumerate(PLANES):
            h, e, qq = pts["acc"][k] * href / 1000, pts["acc_stderr"][k] * href / 1000, q[k].sum() / 1000
            dev = np.max(np.abs(mh[k][lit[k]] - mq[k][lit[k]]) / mq[k][lit[k]])
            rms = np.sqrt(np.mean((hourly[k] - q[k]) ** 2))
            lines.append("| %s | %.2f | %.2f | %.2f | %.2f | %+.2f (%+.3f %%) | %.2f | %.4f | %.2f |" % (
                name, h, e, hourly[k].sum() / 1000, qq, h - qq, 100 * (h / qq - 1), (h - qq) / e, dev, rms))
        lines.append("")
        job.close(), sky.close()
    text = "\n".join(lines) + "\n"
    print(text)
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "annual_planes.md"), "w") as f:
        f.write(text)


main()
