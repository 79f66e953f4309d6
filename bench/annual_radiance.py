"""Annual irradiation on obstructed planes against Radiance (issue 8): an
independent ray tracer, on a street canyon (a 6 m wall to the south, a 4 m
wall to the east) and five planes in it, under a weather file's year.

Radiance (the binaries of the `pyradiance` wheel from PyPI, a reference tool
like pvlib, never a dependency of the add-on): daylight coefficients of each
plane by `rcontrib` over Reinhart's 2305 patches (MF 4) and the ground, times
`gendaymtx -s` (the Perez skies without their suns, summed over the year);
the sun part by `rtrace`, a ray from each plane to each hour's sun (its
centre) through the same walls, times DNI cos(theta); the ground as
rho GHI / pi of each hour (DESIGN.md 6.1), which both tools then see through
the same walls.  pvacc: one bake of each plane on the year's cumulative sky,
its light split by the cell tallies into sky, ground and sun, and the
hourly sun from its sun pass.  Both see the same suns (pvacc's positions, so
that the shading is what is compared), the same walls (black) and the same
open planes, so that the shading factor (obstructed / open) of each part
compares the tools' shading alone.  In the reference venv:

    .venv/reference/bin/python bench/annual_radiance.py [--out docs]

Writes docs/annual_radiance.md (and prints it).  tests/reference/
test_radiance_annual.py asserts the same comparison.
"""
import argparse
import os
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "addon"))
from pvacc.core import engine  # noqa: E402
from annual_planes import run_plane_job  # noqa: E402
from radiance_canyon import (PLANES, WALLS, pvacc_scene, radiance_env, radiance_octree, run, sensors,  # noqa: E402
                             sun_direction, write_page)

EPW = os.path.join(ROOT, "tests", "data", "chicago.epw")
ALBEDO = 0.2
PARTS = ("sky", "ground", "sun", "total")


def southern_epw(path, out):
    """The weather file's climate moved to the other hemisphere: latitude
    negated and the records' values (not their time stamps) shifted by half a
    year, so that its summer falls in the southern summer and its sun, in the
    north, passes the walls from the other side."""
    with open(path) as f:
        lines = f.read().splitlines()
    head = next(i for i, line in enumerate(lines) if line[:1].isdigit())
    loc = lines[0].split(",")
    loc[6] = "%.2f" % -float(loc[6])
    data = [line.split(",") for line in lines[head:]]
    half = len(data) // 48 * 24  # whole days: the hours of the day stay in place
    shifted = [",".join(row[:5] + data[(i + half) % len(data)][5:]) for i, row in enumerate(data)]
    with open(out, "w") as f:
        f.write("\n".join([",".join(loc)] + lines[1:head] + shifted) + "\n")
    return out


def tmy3_epw(csv_path, out):
    """A TMY3 file (NREL's CSV, read by pvlib, e.g. the Greensboro and Sand
    Point files pvlib ships) written as an EPW: other climates than the one
    pvacc was developed with, for both tools to read.  The records keep the
    TMY3's hour-ending local standard time stamps (EPW's convention too), its
    irradiances, temperatures, humidity, pressure and wind; the fields neither
    tool reads carry EPW's missing-value codes."""
    import pvlib  # a reference tool of the venv, never of the add-on
    data, meta = pvlib.iotools.read_tmy3(csv_path, map_variables=True)
    name = meta["Name"].strip('"').replace(",", " ")
    head = ["LOCATION,%s,%s,USA,TMY3,%d,%.3f,%.3f,%.1f,%.1f" % (
                name, meta["State"], meta["USAF"], meta["latitude"], meta["longitude"], meta["TZ"], meta["altitude"]),
            "DESIGN CONDITIONS,0", "TYPICAL/EXTREME PERIODS,0", "GROUND TEMPERATURES,0",
            "HOLIDAYS/DAYLIGHT SAVINGS,No,0,0,0", "COMMENTS 1,written from %s by bench/annual_radiance.py" % (
                os.path.basename(csv_path)),
            "COMMENTS 2,", "DATA PERIODS,1,1,Data,Sunday, 1/ 1,12/31"]
    rows = []
    for k in range(len(data)):
        r = data.iloc[k]
        month, day, year = (int(x) for x in r["Date (MM/DD/YYYY)"].split("/"))
        hour = int(r["Time (HH:MM)"].split(":")[0])  # 1..24, the hour's end
        rows.append("%d,%d,%d,%d,0,TMY3,%.1f,%.1f,%d,%d,%d,%d,9999,%d,%d,%d,999999,999999,999999,9999,%d,%.1f,"
                    "99,99,9999,99999,9,999999999,999,0.999,999,99,999,999,99" % (
                        year, month, day, hour, r["temp_air"], r["temp_dew"], r["relative_humidity"],
                        100 * r["pressure"], r["ghi_extra"], r["dni_extra"], r["ghi"], r["dni"], r["dhi"],
                        r["wind_direction"], r["wind_speed"]))
    with open(out, "w") as f:
        f.write("\n".join(head + rows) + "\n")
    return out


def pvlib_tmy3(name):
    """The path of one of the TMY3 files pvlib ships."""
    import pvlib
    return os.path.join(os.path.dirname(pvlib.__file__), "data", name)


# Other climates (tmy3_epw): a humid subtropical one at 36 N, and a cloudy
# subarctic coast at 55 N whose winter sun stays below 12 degrees.
OTHER_CLIMATES = {"greensboro": "723170TYA.CSV", "sand_point": "703165TY.csv"}


def delta_floor_shift(ctx, weather, normals):
    """What gendaymtx's own change to the Perez model moves on each open
    plane, Wh/m2 over the file's year: for intermediate skies (1.065 < eps <
    2.8) it raises the brightness Delta to at least 0.2, which Perez et al.
    (1993) and DESIGN.md 6.1 do not.  Computed with pvacc's Perez sky of each
    such hour, literal and with the floor (the hour's DHI and DNI scaled by
    0.2 / Delta, which keeps eps, and the result scaled back): the floor's
    sky minus the literal one.  Their suns are the same light and cancel.
    Radiance's sky parts are compared after adding this to pvacc's."""
    hours = weather.hours()
    alt, az = weather.sun()
    doy = np.array([(np.datetime64("2001-%02d-%02d" % (m, d)) - np.datetime64("2001-01-01")).astype(int) + 1
                    for m, d in zip(hours["month"], hours["day"])])
    shift = np.zeros(len(normals))
    for i in np.flatnonzero((alt > 0) & (hours["dhi"] > 0)):
        dhi, dni = hours["dhi"][i], hours["dni"][i]
        zenith = np.radians(90 - alt[i])
        eps = ((dhi + dni) / dhi + 1.041 * zenith ** 3) / (1 + 1.041 * zenith ** 3)
        air_mass = 1 / (np.cos(zenith) + 0.50572 * (6.07995 + alt[i]) ** -1.6364)  # Kasten & Young 1989
        g = 2 * np.pi * (doy[i] - 1) / 365
        e0n = 1367 * (1.00011 + 0.034221 * np.cos(g) + 0.00128 * np.sin(g) + 0.000719 * np.cos(2 * g)
                      + 0.000077 * np.sin(2 * g))  # Spencer 1971
        delta = dhi * air_mass / e0n
        if not (1.065 < eps < 2.8 and delta < 0.2):
            continue
        k = 0.2 / delta
        for scale, sign in ((1.0, -1.0), (k, 1.0)):
            sky = engine.PerezSky(ctx, alt[i], az[i], dhi * scale, dni * scale, doy[i])
            e = sky.reference_irradiance()
            shift += sign * np.array([sky.open_accessibility(n) for n in normals]) * e / scale
            sky.close()
    return shift


def radiance_year(env, tmp, epw):
    """gendaymtx's Perez skies without suns, summed over the file's year:
    Wh/m2/sr of each of the 2305 patches (row 0, the ground, dropped)."""
    wea = os.path.join(tmp, "year.wea")
    run(env, ["epw2wea", epw, wea])
    with open(wea) as f:
        hours = sum(1 for line in f if line[:1].isdigit())
    out = run(env, ["gendaymtx", "-m", "4", "-s", "-O1", "-c", "1", "1", "1", "-A", "-od", wea])
    body = out[out.index(b"\n\n") + 2:]
    return np.frombuffer(body, dtype=np.float64).reshape(-1, 3)[1:, 0] * hours


def radiance_planes(env, tmp, walls, suns, ambient_rays, planes=PLANES):
    """Per plane ((name, position, normal) each): daylight coefficients of the
    sky patches and of the ground (irradiance per unit radiance), and whether
    each sun's centre is in view."""
    octree = radiance_octree(env, tmp, walls, [
        "void glow groundglow 0 0 4 1 1 1 0", "groundglow source ground 0 0 4 0 0 -1 180",
        "void glow skyglow 0 0 4 1 1 1 0", "skyglow source skydome 0 0 4 0 0 1 180"])
    out = run(env, ["rcontrib", "-h", "-I+", "-ab", "1", "-ad", str(ambient_rays), "-lw",
                     "%g" % (0.5 / ambient_rays), "-n", "1", "-faa", "-V-",
                     "-f", "reinhartb.cal", "-p", "MF=4", "-b", "rbin", "-bn", "Nrbins", "-m", "skyglow",
                     "-b", "0", "-bn", "1", "-m", "groundglow", octree], sensors(planes))
    dc = np.array(out.split(), dtype=float).reshape(len(planes), -1, 3)[:, :, 0]
    rays = []
    for _, p, n in planes:   # from just off the plane, as a sensor sits on it
        o = np.asarray(p) + 1e-4 * np.asarray(n)
        rays += ["%.9g %.9g %.9g %.9g %.9g %.9g\n" % (*o, *d) for d in suns]
    out = run(env, ["rtrace", "-h", "-ab", "0", "-ov", "-faa", octree], "".join(rays).encode())
    seen = np.array(out.split(), dtype=float).reshape(len(planes), len(suns), 3)[:, :, 0] > 0.5
    return dc[:, :-1], dc[:, -1], seen


def compare(epw=EPW, samples=65536, seed=3, ambient_rays=65536, sun_rays_per_hour=256):
    """Both tools on the open and the obstructed planes; per variant and tool,
    each plane's parts in kWh/m2 (pvacc also its total's sigma) and its hourly sun."""
    env = radiance_env()
    tmp = tempfile.mkdtemp(prefix="pvacc_radiance_")
    year = radiance_year(env, tmp, epw)
    normals = np.array([n for _, _, n in PLANES], float)
    positions = np.array([p for _, p, _ in PLANES], float)
    out = {"hours": 0}
    with engine.Context() as ctx, engine.Weather(ctx, epw) as weather:
        hours = weather.hours()
        alt, az = weather.sun()
        out["hours"] = len(alt)
        sky = engine.WeatherSky(ctx, weather, 0, len(alt), albedo=ALBEDO)
        href, patches = sky.info["reference_wh_m2"], sky.info["patch_count"]
        sun_hours = sky.sun_hours()
        out["delta_floor_shift"] = delta_floor_shift(ctx, weather, normals) / 1000  # kWh/m2, open planes
        suns = sun_direction(alt[sun_hours], az[sun_hours])
        beam = hours["dni"][sun_hours] * np.clip(normals @ suns.T, 0, None)   # (planes, suns), Wh/m2
        ground_radiance = ALBEDO * hours["ghi"].sum() / np.pi
        for variant, walls in (("open", []), ("obstructed", WALLS)):
            scene = pvacc_scene(engine, ctx, walls)
            job, seconds = run_plane_job(ctx, scene, sky, positions, normals, samples, seed)
            points = job.point_results()
            tallies = job.cell_tallies() * href / 1000
            sun_mean, _ = job.cell_suns(sun_rays_per_hour)
            job.close(), scene.close()
            pv = {"sky": tallies[:, :patches].sum(1), "ground": tallies[:, patches],
                  "sun": tallies[:, patches + 1:].sum(1), "total": points["acc"] * href / 1000,
                  "sigma": points["acc_stderr"] * href / 1000, "sun_hourly": sun_mean * href,
                  "seconds": seconds}
            t0 = time.perf_counter()
            sky_dc, ground_dc, seen = radiance_planes(env, tmp, walls, suns, ambient_rays)
            rd = {"sky": sky_dc @ year / 1000, "ground": ground_dc * ground_radiance / 1000,
                  "sun_hourly": beam * seen, "seconds": time.perf_counter() - t0}
            rd["sun"] = rd["sun_hourly"].sum(1) / 1000
            rd["total"] = rd["sky"] + rd["ground"] + rd["sun"]
            out[variant] = {"pvacc": pv, "radiance": rd}
        out["beam"] = beam
        sky.close()
    return out


def pvacc_as_radiance_sky(result, variant):
    """pvacc's sky part per plane with gendaymtx's Delta floor added
    (delta_floor_shift; on the obstructed planes in proportion to what of
    their open sky pvacc sees): the part to compare with Radiance's."""
    pv = result[variant]["pvacc"]
    seen = 1.0 if variant == "open" else shading_factor(result, "pvacc", "sky")
    return pv["sky"] + result["delta_floor_shift"] * seen


def shading_factor(result, tool, part):
    """obstructed / open of one part, per plane (nan where the open part is 0)."""
    o, b = result["open"][tool][part], result["obstructed"][tool][part]
    return np.divide(b, o, out=np.full(len(o), np.nan), where=o > 0)


def sun_hour_disagreements(result):
    """Per plane: lit hours (open beam > 0) that one tool has at least half
    shaded and the other not (pvacc's sun disc against Radiance's centre ray)."""
    beam = result["beam"]
    pv = result["obstructed"]["pvacc"]["sun_hourly"] < 0.5 * beam
    rd = result["obstructed"]["radiance"]["sun_hourly"] < 0.5 * beam
    lit = beam > 0
    return ((pv != rd) & lit).sum(1), (rd & lit).sum(1), lit.sum(1)


def site_table(title, r, finer):
    """One site's page section: every part of every plane, the hourly sun,
    both tools' noise."""
    lines = ["## %s" % title, "",
             "| plane | part | pvacc obstructed | Radiance obstructed | difference | pvacc open | Radiance open "
             "| shading factor pvacc | Radiance | difference |", "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    adjusted = {v: pvacc_as_radiance_sky(r, v) for v in ("open", "obstructed")}
    for k, (name, _, _) in enumerate(PLANES):
        for part in PARTS:
            pb, rb = r["obstructed"]["pvacc"][part][k], r["obstructed"]["radiance"][part][k]
            po, ro = r["open"]["pvacc"][part][k], r["open"]["radiance"][part][k]
            if not (po > 0):
                continue
            fp, fr = shading_factor(r, "pvacc", part)[k], shading_factor(r, "radiance", part)[k]
            sigma = " ± %.2f" % r["obstructed"]["pvacc"]["sigma"][k] if part == "total" else ""
            lines.append("| %s | %s | %.2f%s | %.2f | %+.2f %% | %.2f | %.2f | %.4f | %.4f | %+.4f |" % (
                name if part == "sky" else "", part, pb, sigma, rb, 100 * (pb / rb - 1), po, ro, fp, fr, fp - fr))
    lines += ["", "The sky part with gendaymtx's Delta floor added to pvacc's (`delta_floor_shift`: %s kWh/m² on "
              "the open planes, in the order above), against Radiance's:" % " / ".join(
                  "%+.2f" % x for x in r["delta_floor_shift"]), ""]
    for k, (name, _, _) in enumerate(PLANES):
        lines.append("- %s: open %.2f against %.2f (%+.2f %%), obstructed %.2f against %.2f (%+.2f %%)." % (
            name, adjusted["open"][k], r["open"]["radiance"]["sky"][k],
            100 * (adjusted["open"][k] / r["open"]["radiance"]["sky"][k] - 1), adjusted["obstructed"][k],
            r["obstructed"]["radiance"]["sky"][k],
            100 * (adjusted["obstructed"][k] / r["obstructed"]["radiance"]["sky"][k] - 1)))
    differ, shaded, lit = sun_hour_disagreements(r)
    lines += ["", "The sun hour by hour (obstructed; a disagreement: one tool has the hour at least half shaded, "
              "the other not, where the disc straddles a wall's edge):", ""]
    for k, (name, _, _) in enumerate(PLANES):
        d = r["obstructed"]["pvacc"]["sun_hourly"][k] - r["obstructed"]["radiance"]["sun_hourly"][k]
        lines.append("- %s: %d lit hours, %d of them shaded by Radiance, %d disagreements; RMS difference "
                     "%.2f W/m², largest %.0f W/m²." % (name, lit[k], shaded[k], differ[k],
                                                       np.sqrt(np.mean(d ** 2)), np.abs(d).max()))
    lines += ["", "Both tools' noise: the obstructed run again with pvacc's seed 4 and 4x Radiance's ambient rays "
              "(kWh/m², sky / ground / sun / total):", ""]
    for k, (name, _, _) in enumerate(PLANES):
        moved = {tool: " / ".join("%+.2f" % (finer["obstructed"][tool][part][k] - r["obstructed"][tool][part][k])
                                  for part in PARTS) for tool in ("pvacc", "radiance")}
        lines.append("- %s: pvacc %s (its σ %.2f); Radiance %s." % (
            name, moved["pvacc"], r["obstructed"]["pvacc"]["sigma"][k], moved["radiance"]))
    return lines + [""]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "docs"))
    ap.add_argument("--samples", type=int, default=65536)
    args = ap.parse_args()
    t0 = time.perf_counter()
    sections = []
    with tempfile.TemporaryDirectory() as tmp:
        sites = [("Chicago (chicago.epw)", EPW),
                 ("The same climate in the southern hemisphere (latitude -41.98, records shifted by "
                  "half a year: the sun in the north)", southern_epw(EPW, os.path.join(tmp, "south.epw"))),
                 ("Greensboro NC, 36.1 N (pvlib's TMY3 723170TYA.CSV as EPW)",
                  tmy3_epw(pvlib_tmy3(OTHER_CLIMATES["greensboro"]), os.path.join(tmp, "greensboro.epw"))),
                 ("Sand Point AK, 55.3 N (pvlib's TMY3 703165TY.csv as EPW)",
                  tmy3_epw(pvlib_tmy3(OTHER_CLIMATES["sand_point"]), os.path.join(tmp, "sand_point.epw")))]
        for title, epw in sites:
            r = compare(epw, samples=args.samples)
            finer = compare(epw, samples=args.samples, seed=4, ambient_rays=4 * 65536)
            sections += site_table(title, r, finer)
    lines = ["# Obstructed planes under a weather file's year: pvacc against Radiance", "",
             "Generated by `.venv/reference/bin/python bench/annual_radiance.py --out docs` (issue 8) in %.0f s; "
             "every figure below was measured in that run." % (time.perf_counter() - t0), "",
             "A street canyon: a black wall 20 m long, 0.5 m thick and 6 m high to the south, one 11.5 m long and "
             "4 m high to the east; five planes in it, each a point (no footprint).  The whole year (%d hours), "
             "albedo %.1f.  pvacc %s: one bake of %d directions per plane (seed 3) on the year's cumulative sky, its "
             "light split by the cell tallies into sky patches, ground and suns; the hourly sun from its sun pass "
             "(256 rays per hour).  Radiance (the binaries of the `pyradiance` wheel, a reference tool from PyPI "
             "like pvlib): `rcontrib -I+ -ab 1 -ad 65536` over Reinhart's MF 4 patches and the ground, times "
             "`gendaymtx -s -m 4 -O1` summed over the year; the sun by `rtrace` towards each of pvacc's suns (the "
             "disc's centre), times DNI cos θ; the ground ρ GHI / π of each hour (DESIGN.md 6.1), seen through the "
             "walls by each tool.  The open rows are the same planes without the walls: the shading factor "
             "(obstructed / open) of each part compares the tools' shading apart from their sky models (whose "
             "open-plane differences, mostly gendaymtx's, docs/annual.md accounts for).  kWh/m²." % (
                 8760, ALBEDO, engine.version(), args.samples), "",
             "Four climates: the two above and two that pvacc was not developed with, NREL's TMY3 files of "
             "Greensboro and Sand Point that pvlib ships, written as EPW (`tmy3_epw`).  One of gendaymtx's "
             "departures from Perez et al. (1993) matters at Sand Point: for intermediate skies (1.065 < ε < 2.8) "
             "it raises the brightness Δ to at least 0.2 (`CalcPerezParam`), which DESIGN.md 6.1 and pvacc do not. "
             "Under Sand Point's cloudy, low-sun year that moves 0.9 % of a wall's sky.  `delta_floor_shift` "
             "computes what the floor moves on each open plane, from pvacc's Perez sky of each such hour literal "
             "and with the floor; with it added to pvacc's sky part (on the obstructed planes in proportion to "
             "the sky they see) the tools' skies agree as closely as at Chicago.", ""] + sections
    write_page(args.out, "annual_radiance.md", lines)


if __name__ == "__main__":
    main()
