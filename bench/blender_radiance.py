"""The add-on end to end against Radiance: the street canyon saved as a .blend
(bench/canyon_scene.py: the walls as Blender objects, a PV panel of two cells
with a UV map), baked by the headless command line as a user runs it, and
each cell's mean Acc from the JSON report compared with Radiance's mean over
the cell's area (rtrace -I at a grid of points, under ISO 15469's sky as in
bench/cie_radiance.py, over Radiance's own E_ref); and the same .blend's
--weather bake, each cell's year in kWh/m2 against Radiance's as in
bench/annual_radiance.py.  What this adds to the
library's checks: the export of objects, transforms and cells, the texels'
footprints and weights, and the cells' statistics.  In the reference venv,
with Debian's Blender on the PATH:

    .venv/reference/bin/python bench/blender_radiance.py [--out docs]

Writes docs/blender_radiance.md (and prints it); tests/reference/
test_radiance_blender.py asserts the same comparison.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(ROOT)
sys.path.insert(0, os.path.join(ROOT, "bench"))
import annual_radiance  # noqa: E402
from cie_radiance import cie_sky  # noqa: E402
from radiance_canyon import (WALLS, panel_points, radiance_env, radiance_octree, run, sun_direction,  # noqa: E402
                             write_page)

# (sky type, sun altitude, sun azimuth) baked and compared
SKIES = [(12, 40.0, 200.0), (1, 40.0, 200.0), (15, 8.0, 100.0)]
GRID = 8              # Radiance's points per side of a cell (the field is smooth at this scale)
RTRACE_I = ["rtrace", "-h", "-I+", "-ab", "1", "-aa", "0", "-faa", "-ov"]   # irradiance at sensors
AMBIENT_RAYS = 65536  # per point: rtrace -I on a tilted sensor errs high at fewer (the page's last table)


def blender_env():
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONHOME", "PYTHONPATH")}
    env.setdefault("PVACC_LIBRARY", os.path.join(ROOT, "build", "libpvacc.so"))
    return env


def blender(*args):
    cmd = [os.environ.get("BLENDER", "blender"), "-b"] + list(args)
    r = subprocess.run(cmd, capture_output=True, text=True, env=blender_env())
    if r.returncode:
        raise RuntimeError("%s failed:\n%s" % (" ".join(cmd), (r.stdout + r.stderr)[-3000:]))
    return r.stdout


def canyon_blend(tmp):
    """The canyon saved as a .blend by bench/canyon_scene.py; its path."""
    blend = os.path.join(tmp, "canyon.blend")
    blender("--factory-startup", "--python-exit-code", "1", "-P", os.path.join(ROOT, "bench", "canyon_scene.py"),
            "--", blend)
    return blend


def bake_panel(blend, tmp, *options):
    """One bake by the command line, as a user calls it (options, then
    --texel-size 0.05 and --json): the panel's cells from its report, in
    cell order."""
    out = os.path.join(tmp, "bake.json")
    blender(blend, "--factory-startup", "--python-exit-code", "1", "-P", os.path.join(ROOT, "addon", "pvacc", "cli.py"),
            "--", *[str(o) for o in options], "--texel-size", "0.05", "--json", out)
    with open(out) as f:
        report = json.load(f)
    return sorted((c for c in report["cells"] if c["object"] == "Panel"), key=lambda c: c["cell"])


def open_e_ref(env, tmp, sky):
    """Radiance's E_ref of a sky: rtrace -I at an open horizontal point."""
    octree = radiance_octree(env, tmp, [], sky, name="open")
    return float(run(env, RTRACE_I + ["-ad", "65536", "-lw", "1e-5", octree], b"0 0 0 0 0 1\n").split()[0])


def radiance_cells(env, tmp, kind, sun):
    """Radiance's mean Acc over each cell of the panel: E at GRID^2 points a
    cell, over E_ref at an open horizontal point."""
    sky = cie_sky(tmp, kind, sun)
    e_ref = open_e_ref(env, tmp, sky)
    octree = radiance_octree(env, tmp, WALLS, sky, name="canyon")
    means = []
    for cell in (0, 1):
        points, normal = panel_points(cell, GRID)
        lines = "".join("%.9g %.9g %.9g %.9g %.9g %.9g\n" % (*p, *normal) for p in points)
        e = np.array(run(env, RTRACE_I + ["-ad", str(AMBIENT_RAYS), "-lw", "%g" % (0.5 / AMBIENT_RAYS), octree],
                         lines.encode()).split(), dtype=float).reshape(-1, 3)[:, 0]
        means.append(e.mean() / e_ref)
    return np.array(means)


def radiance_open_error(env, tmp, kind, sun, normal, rays):
    """Radiance's own error on an open tilted plane: the mean of 64 rtrace -I
    sensors over E_ref, against the exact open value (pvacc's quadrature,
    sky.open_accessibility), and the standard error of that mean."""
    from pvacc.core import engine
    sky = cie_sky(tmp, kind, sun)
    e_ref = open_e_ref(env, tmp, sky)
    octree = radiance_octree(env, tmp, [], sky, name="open_tilted")
    lines = "".join("%g 0 0 %.12g %.12g %.12g\n" % (0.001 * i, *normal) for i in range(64)).encode()
    e = np.array(run(env, RTRACE_I + ["-ad", str(rays), "-lw", "%g" % (0.5 / rays), octree], lines).split(),
                 dtype=float).reshape(-1, 3)[:, 0] / e_ref
    alt = np.degrees(np.arcsin(sun[2]))
    az = np.degrees(np.arctan2(sun[0], sun[1])) % 360
    with engine.Context() as ctx, engine.Sky(ctx, "cie:%d" % kind, sun_altitude=alt, sun_azimuth=az) as s:
        exact = s.open_accessibility(normal)
    return e.mean() - exact, e.std() / np.sqrt(len(e))


def compare(quality="final", seeds=(3,), skies=tuple(SKIES)):
    """Per sky: the add-on's cells (mean, sigma, texels) at each seed and
    Radiance's means."""
    env = radiance_env()
    tmp = tempfile.mkdtemp(prefix="pvacc_blender_radiance_")
    blend = canyon_blend(tmp)
    out = []
    for kind, altitude, azimuth in skies:
        r = {"sky": (kind, altitude, azimuth), "pvacc": {}, "sigma": {}, "seconds": {}}
        for seed in seeds:
            t0 = time.perf_counter()
            cells = bake_panel(blend, tmp, "--sky", "cie:%d" % kind, "--sun-altitude", altitude, "--sun-azimuth",
                               azimuth, "--quality", quality, "--seed", seed)
            r["seconds"][seed] = time.perf_counter() - t0
            r["pvacc"][seed] = np.array([c["acc_mean"] for c in cells])
            r["sigma"][seed] = np.array([c["acc_mean_stderr"] for c in cells])
            r["points"], r["area"] = [c["points"] for c in cells], [c["area"] for c in cells]
        r["radiance"] = radiance_cells(env, tmp, kind, sun_direction(altitude, azimuth))
        out.append(r)
    return out


def compare_annual(seeds=(3,), epw=annual_radiance.EPW):
    """The year's irradiation of each cell (the --weather bake's report,
    kWh/m2, at each seed) against Radiance's mean over the cell: its sky
    patches' daylight coefficients times gendaymtx's year, the sun's centre
    ray to each of pvacc's suns times DNI cos theta, rho GHI / pi of ground
    (bench/annual_radiance.py, at GRID^2 points a cell)."""
    from pvacc.core import engine
    env = radiance_env()
    tmp = tempfile.mkdtemp(prefix="pvacc_blender_annual_")
    blend = canyon_blend(tmp)
    out = {"pvacc": {}, "sigma": {}, "open": {}, "seconds": {}}
    for seed in seeds:
        t0 = time.perf_counter()
        cells = bake_panel(blend, tmp, "--weather", epw, "--quality", "final", "--seed", seed)
        out["seconds"][seed] = time.perf_counter() - t0
        out["pvacc"][seed] = np.array([c["irradiation_kwh_m2"] for c in cells])
        out["sigma"][seed] = np.array([c["irradiation_kwh_m2_stderr"] for c in cells])
        out["open"][seed] = np.array([c["irradiation_open_kwh_m2"] for c in cells])
    year = annual_radiance.radiance_year(env, tmp, epw)
    with engine.Context() as ctx, engine.Weather(ctx, epw) as weather:
        hours = weather.hours()
        alt, az = weather.sun()
        with engine.WeatherSky(ctx, weather, 0, len(alt), albedo=annual_radiance.ALBEDO) as sky:
            sun_hours = sky.sun_hours()
    suns = sun_direction(alt[sun_hours], az[sun_hours])
    ground = annual_radiance.ALBEDO * hours["ghi"].sum() / np.pi
    means = []
    for cell in (0, 1):
        points, normal = panel_points(cell, GRID)
        planes = [("", p, normal) for p in points]
        sky_dc, ground_dc, seen = annual_radiance.radiance_planes(env, tmp, WALLS, suns, AMBIENT_RAYS, planes)
        beam = hours["dni"][sun_hours] * np.clip(suns @ normal, 0, None)
        h = sky_dc @ year + ground_dc * ground + (seen * beam).sum(1)
        means.append(h.mean() / 1000)
    out["radiance"] = np.array(means)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "docs"))
    args = ap.parse_args()
    t0 = time.perf_counter()
    runs = compare(seeds=(3, 4))
    lines = ["# The add-on end to end against Radiance: a PV panel's cells in a street canyon", "",
             "Generated by `.venv/reference/bin/python bench/blender_radiance.py --out docs` in %.0f s; every "
             "figure below was measured in that run." % (time.perf_counter() - t0), "",
             "`bench/canyon_scene.py` saves the canyon of docs/annual_radiance.md as a .blend: the walls as "
             "objects (one a unit cube scaled), a 2 x 1 m panel tilted 30° to the south, its two 1 x 1 m cells "
             "the `pv_cell` attribute (cell 1 to the west, cell 2 nearer the east wall).  pvacc: `blender -b "
             "canyon.blend -P addon/pvacc/cli.py -- --sky cie:N --sun-altitude A --sun-azimuth Z --quality "
             "final --texel-size 0.05 --json ...` (seeds 3 and 4), each cell's `acc_mean` and "
             "`acc_mean_stderr`.  Radiance (the `pyradiance` wheel): `rtrace -I+ -ab 1 -ad %d -aa 0` at %d x %d "
             "points of each cell (the centres of equal squares), under ISO 15469's luminance as in "
             "docs/cie_radiance.md, their mean over E_ref (an open horizontal point, 65536 rays)." % (
                 AMBIENT_RAYS, GRID, GRID), "",
             "## Under three CIE skies", "",
             "| sky | cell | texels | pvacc seed 3 | ± σ | pvacc seed 4 | ± σ | Radiance | z (seed 3) | z (seed 4) "
             "| bake s |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    zs = []
    for r in runs:
        kind, alt, az = r["sky"]
        for cell in (0, 1):
            z = {seed: (r["pvacc"][seed][cell] - r["radiance"][cell]) / r["sigma"][seed][cell] for seed in (3, 4)}
            zs += list(z.values())
            lines.append("| CIE %d, sun %g°, %g° | %d | %d | %.5f | %.5f | %.5f | %.5f | %.5f | %+.2f | %+.2f "
                         "| %.1f |" % (kind, alt, az, cell + 1, r["points"][cell], r["pvacc"][3][cell],
                                       r["sigma"][3][cell], r["pvacc"][4][cell], r["sigma"][4][cell],
                                       r["radiance"][cell], z[3], z[4], r["seconds"][3]))
    zs = np.array(zs)
    lines += ["", "RMS z %.2f over %d cell means (Radiance's own error, below, is not in z)." % (
        np.sqrt(np.mean(zs ** 2)), len(zs)), ""]
    annual = compare_annual(seeds=(3, 4))
    lines += ["## A year under chicago.epw", "",
              "The same .blend baked with `--weather tests/data/chicago.epw --quality final --texel-size 0.05` (the "
              "add-on's albedo 0.2), each cell's `irradiation_kwh_m2` and its stderr, against Radiance's mean over "
              "the cell's %d x %d points as in docs/annual_radiance.md (sky patches' daylight coefficients times "
              "gendaymtx's year, the sun's centre ray to each of pvacc's suns times DNI cos θ, ρ GHI / π of "
              "ground).  kWh/m²." % (GRID, GRID), "",
              "| cell | pvacc seed 3 | ± σ | pvacc seed 4 | ± σ | Radiance | difference (seed 3) | z (seed 3) "
              "| z (seed 4) | open (pvacc) |", "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for cell in (0, 1):
        pv3, pv4, rd = annual["pvacc"][3][cell], annual["pvacc"][4][cell], annual["radiance"][cell]
        s3, s4 = annual["sigma"][3][cell], annual["sigma"][4][cell]
        lines.append("| %d | %.2f | %.2f | %.2f | %.2f | %.2f | %+.3f %% | %+.2f | %+.2f | %.2f |" % (
            cell + 1, pv3, s3, pv4, s4, rd, 100 * (pv3 / rd - 1), (pv3 - rd) / s3, (pv4 - rd) / s4,
            annual["open"][3][cell]))
    lines += ["", "## Radiance's own error", ""]
    lines += [
        "On the panel's orientation, open (64 sensors' mean against the exact open value, "
        "in Acc; its standard error in brackets).  Under the smoother skies a bias of a few 1e-4 that falls with "
        "the rays (hence %d a point above); under type 15's sharp aureole at a low sun, errors of a few 1e-3 that "
        "do not fall steadily (rtrace samples a glow source without importance sampling): the z of that sky's "
        "rows are within them." % AMBIENT_RAYS, "", "| sky | 4096 rays | 16384 | 65536 |", "|---|---:|---:|---:|"]
    env = radiance_env()
    with tempfile.TemporaryDirectory() as tmp:
        _, normal = panel_points(0, 1)
        for kind, alt, az in SKIES:
            cols = ["%+.5f (%.5f)" % radiance_open_error(env, tmp, kind, sun_direction(alt, az), normal, rays)
                    for rays in (4096, 16384, 65536)]
            lines.append("| CIE %d, sun %g°, %g° | %s |" % (kind, alt, az, " | ".join(cols)))
    lines.append("")
    write_page(args.out, "blender_radiance.md", lines)


if __name__ == "__main__":
    main()
