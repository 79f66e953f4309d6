"""What irradiation over a year costs (issue 8): an annual per-texel bake on a
weather file against a single-sky bake at the same sampling, on the dwelling
and the calculator, in one run (median of 3, interleaved), with the weather
sky's build time, the hourly series' sun pass and the memory they add.  Inside
Blender:

    blender -b --factory-startup --python-exit-code 1 -P bench/annual.py -- --out docs

Writes docs/annual_bench.md (and prints it); docs/annual.md quotes it.
"""
import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time

import bpy  # noqa: F401  (the bake reads the open scene)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "addon"))
import pvacc  # noqa: E402
from pvacc.blender import bake  # noqa: E402
from pvacc.core import engine  # noqa: E402
from pvacc.core.options import BakeOptions  # noqa: E402

EPW = os.path.join(ROOT, "tests", "data", "chicago.epw")
CASES = [("dwelling", 0.02), ("calculator", 0.0005)]


def one(fixture, texel, weather, samples, quality, paired_tiles=-1):
    bpy.ops.wm.open_mainfile(filepath=os.path.join(ROOT, "blend_fixtures", fixture + ".blend"))
    if not hasattr(bpy.types.Scene, "pvacc"):
        pvacc.register()
    opts = BakeOptions(texel_size=texel, samples=samples, quality=quality, seed=7,
                       sky="uniform" if weather else "cie:12",
                       sun_beam=not weather, sun_beam_ratio=4.0, sun_altitude=40, sun_azimuth=200,
                       weather=EPW if weather else "", albedo=0.2, paired_tiles=paired_tiles)
    t0 = time.perf_counter()
    report, _ = bake.run_sync(bpy.context, opts)
    seconds = time.perf_counter() - t0
    return seconds, report


def preset_table(presets, repeat):
    """The same scenes at each quality preset: what a user sees.  A preset
    promises the same per-texel and per-cell error under any sky, so the
    annual bake traces what the year's sky needs for that error; the one-sky
    bake is shown with its paired tiles (the default) and without them (an
    annual bake has none: its cell tallies need each texel's own rays)."""
    lines = ["## At the same quality preset", "",
             "Each bake at `--quality` (the per-texel and per-cell error targets of the preset, under either sky). "
             "One sky: CIE 12 with a sun beam (DNI/DHI = 4), with paired tiles (the default) and with "
             "`--paired-tiles 0`; annual: chicago.epw, the weather sky already in memory (its build is in the "
             "table above).  Wall times are medians of %d interleaved runs; samples are hemisphere directions "
             "per texel; sun rays in millions." % repeat, "",
             "| scene | preset | one sky s | samples | sun rays | no tiles s | samples | sun rays | annual s "
             "| samples | sun rays | annual / one sky | annual / no tiles |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    cache = tempfile.mkdtemp(prefix="pvacc_bench_cache_")
    os.environ["PVACC_CACHE_DIR"] = cache
    one(CASES[0][0], CASES[0][1], True, 16, "preview")   # builds the weather sky: the bakes below keep it
    for fixture, texel in CASES:
        for quality in presets:
            runs = {"one": [], "plain": [], "annual": []}
            last = {}
            for _ in range(repeat):
                for key, weather, tiles in (("one", False, -1), ("plain", False, 0), ("annual", True, -1)):
                    s, r = one(fixture, texel, weather, 0, quality, tiles)
                    runs[key].append(s)
                    last[key] = r
            med = {k: statistics.median(v) for k, v in runs.items()}
            cols = []
            for k in ("one", "plain", "annual"):
                cols += ["%.2f" % med[k], "%.0f" % last[k]["samples"]["mean_per_point"],
                         "%.1f" % (last[k]["rays"]["sun_rays"] / 1e6)]
            lines.append("| %s | %s | %s | **%.2f** | %.2f |" % (
                fixture, quality, " | ".join(cols), med["annual"] / med["one"], med["annual"] / med["plain"]))
            print(lines[-1], flush=True)
    bake.forget_weather_sky()
    shutil.rmtree(cache, ignore_errors=True)
    return lines + [""]


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=os.path.join(ROOT, "docs"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--samples", type=int, default=256)
    ap.add_argument("--presets", default="draft,preview,final",
                    help="quality presets of the second table ('' skips it)")
    args = ap.parse_args(argv)
    lines = ["# Annual irradiation: cost against one sky (measured by `bench/annual.py`)", "",
             "Library %s.  Same texels, same sampling (%d directions per texel, 8 sun rays per batch), "
             "seed 7, 2 threads.  Single sky: CIE 12 with a sun beam (DNI/DHI = 4), albedo 0.2.  "
             "Annual: chicago.epw, 8760 hours, albedo 0.2 (the weather sky's build and the hourly "
             "series' sun pass included in a first bake; baked again, the add-on keeps the last weather "
             "sky in memory; in a new session, it is read from the cache on disk).  Wall times are medians "
             "of %d interleaved runs."
             % (engine.version(), args.samples, args.repeat), "",
             "| scene | texels | cells | one sky s | annual s (first bake, empty cache) | ratio "
             "| annual s (new session, sky on disk) | ratio | annual s (baked again) | ratio "
             "| of which: weather sky s | sun pass s | rays one sky | rays annual |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    notes = []
    for fixture, texel in CASES:
        single, annual, disk, warm, sky_build, series = [], [], [], [], [], []
        for _ in range(args.repeat):
            cache = tempfile.mkdtemp(prefix="pvacc_bench_cache_")
            os.environ["PVACC_CACHE_DIR"] = cache   # empty: the first bake builds the sky
            s, r1 = one(fixture, texel, False, args.samples, "preview")
            single.append(s)
            t0 = time.perf_counter()
            ctx = engine.Context()
            w = engine.Weather(ctx, EPW)
            sk = engine.WeatherSky(ctx, w, 0, 8760, albedo=0.2)
            sky_build.append(time.perf_counter() - t0)
            sk.close(), w.close(), ctx.close()
            bake.forget_weather_sky()   # a first bake: the weather sky is built
            a, r2 = one(fixture, texel, True, args.samples, "preview")
            annual.append(a)
            warm.append(one(fixture, texel, True, args.samples, "preview")[0])   # baked again: kept
            bake.forget_weather_sky()   # a new session: the sky is read from the cache on disk
            disk.append(one(fixture, texel, True, args.samples, "preview")[0])
            series.append(r2["weather"]["series_seconds"])
            bake.forget_weather_sky()
            shutil.rmtree(cache, ignore_errors=True)
        ms, ma = statistics.median(single), statistics.median(annual)
        mw, md = statistics.median(warm), statistics.median(disk)
        lines.append("| %s (%g m) | %d | %d | %.2f | %.2f | **%.2f** | %.2f | **%.2f** | %.2f | **%.2f** | %.2f | %.2f "
                     "| %d | %d |" % (
            fixture, texel, r1["modelled"]["texels_traced"], len(r1["cells"]), ms, ma, ma / ms, md, md / ms, mw, mw / ms,
            statistics.median(sky_build), statistics.median(series), r1["rays_traced"], r2["rays_traced"]))
        cells, suns = len(r2["cells"]), r2["weather"]["sun_hours"]
        mem = {"sky map (360 x 208 float: 104 rows above the horizon, mirrored below)": 360 * 208 * 4,
               "patch shares (146 x 8760 float)": 146 * 8760 * 4,
               "suns (4 doubles each)": suns * 32,
               "cell tallies (cells x bins, int64)": cells * (146 + suns) * 8,
               "sun pass (cells x suns, 2 doubles)": cells * suns * 16}
        notes.append("Memory added by the annual bake of the %s (%d cells, %d suns): %s; in all %.1f MB." % (
            fixture, cells, suns, ", ".join("%s %.2f MB" % (k, v / 1e6) for k, v in mem.items()),
            sum(mem.values()) / 1e6))
    lines += [""] + sum(([n, ""] for n in notes), [])
    presets = [q for q in args.presets.split(",") if q]
    if presets:
        lines += preset_table(presets, args.repeat)
    text = "\n".join(lines) + "\n"
    print(text)
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "annual_bench.md"), "w") as f:
        f.write(text)


if __name__ == "__main__":   # Blender runs -P scripts as __main__; importing this module bakes nothing
    main()
