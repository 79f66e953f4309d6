"""Headless bake (stable command line; the project's checks depend on it):

    blender -b SCENE.blend --python-exit-code 1 -P addon/pvacc/cli.py -- [options]

or, with Blender as a Python module (the `bpy` wheels), the same options:

    python addon/pvacc/cli.py SCENE.blend -- [options]

Prints progress and a per-cell table, optionally writes the float images
(OpenEXR), false-colour PNGs and a JSON report.  Exits non-zero with a one-line
reason on any error.  Run with --help for the options.
"""
import argparse
import os
import sys
import time

_ADDON_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def build_parser():
    p = argparse.ArgumentParser(
        prog="blender -b SCENE.blend --python-exit-code 1 -P addon/pvacc/cli.py --",
        description="Bake the accessibility of light (Acc) on the PV cells of a scene.")
    p.add_argument("--sky", default=None, help="uniform | moon-spencer | cie:N (N = 1..15) | "
                   "map:FILE (an equirectangular image, e.g. an HDRI, read as Blender's world "
                   "maps it: +Z up, its centre column facing -X; docs/annual.md) | world:NAME (a World "
                   "of the .blend file, rendered by Cycles to such a map); default uniform")
    p.add_argument("--sun-altitude", type=float, default=45.0, metavar="DEG",
                   help="sun altitude above the horizon (CIE skies, sun beam)")
    p.add_argument("--sun-azimuth", type=float, default=180.0, metavar="DEG",
                   help="sun azimuth from north towards east")
    p.add_argument("--albedo", type=float, default=None, metavar="R",
                   help="ground albedo 0..1 (default 0, a black ground; 0.2 with --weather, as "
                        "gendaymtx and Ladybug)")
    w = p.add_argument_group("irradiation over a period (docs/annual.md)")
    w.add_argument("--weather", metavar="FILE.epw",
                   help="an EnergyPlus weather file: bake the period's irradiation (kWh/m2) under "
                        "its hourly Perez skies and suns instead of one sky")
    w.add_argument("--period", default=None, metavar="annual|month:N",
                   help="the weather file's hours to sum (default annual)")
    w.add_argument("--hourly", metavar="OUT.csv",
                   help="write each cell's mean irradiance (W/m2) hour by hour")
    w.add_argument("--series-rays", type=int, default=32, metavar="N",
                   help="rays per cell and daylight hour for the hourly series (default 32)")
    e = p.add_argument_group("electrical model (docs/electrical.md)")
    e.add_argument("--layout", metavar="LAYOUT.json",
                   help="cells wired into bypass groups, modules and strings: report the power "
                        "(with --weather, the period's energy hour by hour)")
    e.add_argument("--irradiance-level", type=float, default=1000.0, metavar="W/M2",
                   help="one sky: cell irradiance G = Acc x this (default 1000)")
    p.add_argument("--sun-beam", type=float, default=0.0, metavar="RATIO",
                   help="add the sun beam: direct normal / diffuse horizontal irradiance (0 = off)")
    q = p.add_mutually_exclusive_group()
    q.add_argument("--samples", type=int, metavar="N", help="fixed directions per texel")
    q.add_argument("--quality", choices=("draft", "preview", "final", "reference"),
                   help="adaptive sampling to target standard errors per texel and per cell "
                        "(default preview; see docs/accuracy.md)")
    p.add_argument("--sampler", default="auto",
                   choices=("auto", "cosine", "cosine-stratified", "sky-importance"),
                   help="direction sampler (default auto: stratified for the uniform dome, "
                        "sky importance otherwise)")
    p.add_argument("--target-stderr", type=float, default=0.0, metavar="E",
                   help="override the quality preset's target standard error per texel")
    p.add_argument("--own-stderr", action="store_true",
                   help="each texel's error bar from its own batches only, not pooled with its "
                        "neighbours' (docs/accuracy.md)")
    p.add_argument("--batches", type=int, default=0, metavar="N",
                   help="batches behind each texel's estimate and error bar, 4..16 (default 16): fewer, "
                        "larger batches have less variance at the same rays, but each texel's own error bar "
                        "fewer degrees of freedom (README, Quality presets)")
    p.add_argument("--paired-tiles", type=int, default=-1, metavar="F",
                   help="share what neighbouring texels see alike: tiles of up to 16 texels whose centre "
                        "takes (1 + F) x the samples and whose others pair with it. Lower texel errors for the "
                        "rays, cell means held within their target, noise correlated within a tile. Default: "
                        "4 under a quality preset (with --weather too), off with --samples; 0: off (README, "
                        "Quality presets)")
    p.add_argument("--extreme-budget", type=float, default=None, metavar="B",
                   help="a cell's min and max cost at most B x its main pass (default: half, "
                        "pvacc.core.quality.EXTREME_BUDGET; 0: no cap, always 16x samples; README.md)")
    p.add_argument("--texel-size", type=float, default=None, metavar="METRES",
                   help="texel side in world units (default: the scene's setting, else 0.01)")
    p.add_argument("--margin", type=int, default=2, metavar="TEXELS")
    p.add_argument("--uv-map", default="", help="UV map name (default: active render UV map)")
    p.add_argument("--exclude", action="append", default=[], metavar="OBJECT",
                   help="object not used as an occluder (repeatable)")
    p.add_argument("--max-image-side", type=int, default=8192, metavar="TEXELS")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--threads", type=int, default=0, help="0 = all cores")
    p.add_argument("--images", metavar="DIR", help="write float OpenEXR + false-colour PNG images")
    p.add_argument("--json", metavar="OUT", help="write the JSON report")
    return p


def fail(msg):
    print("pvacc: error: %s" % " ".join(str(msg).split()), file=sys.stderr, flush=True)
    sys.stdout.flush()
    os._exit(1)   # Blender otherwise may keep running the command line


def _open_scene_as_module(bpy):
    """Blender as a Python module has no `blender -b SCENE.blend`: the scene is
    the argument before "--"."""
    if bpy.app.binary_path or "--" not in sys.argv:
        return
    before = sys.argv[1:sys.argv.index("--")]
    if len(before) != 1 or not before[0].endswith(".blend"):
        fail("with Blender as a Python module: python cli.py SCENE.blend -- [options]")
    if not os.path.isfile(before[0]):
        fail("%s: no such .blend file" % before[0])
    bpy.ops.wm.open_mainfile(filepath=os.path.abspath(before[0]))


def _electrical(layout, args, report):
    """The wired cells' power: hour by hour from the hourly series (weather
    bakes) or at G = Acc x --irradiance-level (one sky)."""
    from pvacc.electrical import bake_power
    result = bake_power.power_after_bake(layout, report, args.irradiance_level, args.threads)
    result["layout"] = os.path.abspath(args.layout)
    return result


def main(argv=None):
    """The command line; every failure, expected or not, is one line on stderr
    and exit status 1 (a traceback helps nobody who runs a bake)."""
    try:
        _main(argv)
        as_module = "bpy" in sys.modules and not sys.modules["bpy"].app.binary_path
        if as_module:
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(0)   # bpy 4.5's exit handlers can deadlock (a thread joined at exit)
    except SystemExit:
        raise
    except MemoryError:
        fail("out of memory: use a larger --texel-size (or fewer PV faces)")
    except BaseException as e:  # noqa: BLE001
        fail("internal error (%s: %s); please report it with the command line and the .blend"
             % (type(e).__name__, e))


def _main(argv):
    if argv is None:
        argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    parser = build_parser()
    parser.error = fail  # one line, non-zero
    args = parser.parse_args(argv)

    if _ADDON_DIR not in sys.path:
        sys.path.insert(0, _ADDON_DIR)
    try:
        import bpy
        _open_scene_as_module(bpy)
        import pvacc
        from pvacc.blender import bake
        from pvacc.core import engine, irradiation, outputs, stats_io
        from pvacc.core.options import BakeOptions
    except Exception as e:  # noqa: BLE001 - any import failure is a one-line error
        fail("cannot load the add-on: %s" % e)
    if not hasattr(bpy.types.Scene, "pvacc"):
        pvacc.register()

    if args.weather:
        given = [flag for flag, value in (("--sky", args.sky), ("--sun-beam", args.sun_beam or None))
                 if value is not None]
        given += [flag for flag in ("--sun-altitude", "--sun-azimuth")
                  if any(a == flag or a.startswith(flag + "=") for a in argv)]
        if given:
            fail("--weather gives the skies and the sun of every hour: leave out %s" % ", ".join(given))
    else:
        for flag, value in (("--period", args.period), ("--hourly", args.hourly)):
            if value is not None:
                fail("%s needs --weather FILE.epw" % flag)
    layout = None
    if args.layout:
        try:
            from pvacc import electrical
            layout = electrical.load_layout(args.layout)
        except Exception as e:  # noqa: BLE001 - a layout error names the key at fault
            fail("--layout %s: %s" % (args.layout, e))
    if not (args.irradiance_level > 0 and args.irradiance_level < float("inf")):
        fail("--irradiance-level %r: must be a finite irradiance > 0 W/m2" % args.irradiance_level)
    if args.samples is not None and args.samples < 1:
        fail("--samples %d: must be >= 1 (leave it out for a quality preset)" % args.samples)
    if args.sun_beam != 0 and not (args.sun_beam > 0 and args.sun_beam < float("inf")):
        fail("--sun-beam %r: must be a finite ratio > 0 (0 = no beam)" % args.sun_beam)
    scene = bpy.context.scene
    texel = args.texel_size if args.texel_size is not None else scene.pvacc.texel_size
    albedo = args.albedo if args.albedo is not None else (0.2 if args.weather else 0.0)
    opts = BakeOptions(sky=args.sky or "uniform", sun_altitude=args.sun_altitude,
                       sun_azimuth=args.sun_azimuth, albedo=albedo,
                       weather=args.weather or "", period=args.period or "annual",
                       series_rays=args.series_rays,
                       sun_beam=args.sun_beam > 0, sun_beam_ratio=args.sun_beam,
                       samples=args.samples or 0, quality=args.quality or "preview",
                       target_stderr=args.target_stderr, texel_size=texel, margin=args.margin,
                       uv_map=args.uv_map, seed=args.seed, threads=args.threads,
                       sampler=args.sampler, pooled_stderr=not args.own_stderr, batches=args.batches,
                       paired_tiles=args.paired_tiles,
                       **({} if args.extreme_budget is None else {"extreme_budget": args.extreme_budget}),
                       max_image_side=args.max_image_side,
                       excluded=list(args.exclude) + [o.name for o in scene.objects
                                                      if o.pvacc.exclude])
    missing = [n for n in args.exclude if n not in bpy.data.objects]
    if missing:
        fail("--exclude: no object named %s" % ", ".join(repr(n) for n in missing))

    t0 = time.monotonic()
    last = [0.0]

    def progress(done, total):
        now = time.monotonic()
        if now - last[0] >= 1.0 or done >= total:
            last[0] = now
            print("pvacc: %d/%d points (%3.0f%%) %.1f s"
                  % (done, total, 100.0 * done / max(total, 1), now - t0), flush=True)

    try:
        opts.validate()
        # outputs are checked before the work, written only after it
        if args.images:
            outputs.prepare_folder(args.images, "--images")
        if args.json:
            outputs.prepare_file(args.json, "--json")
        if args.hourly:
            outputs.prepare_file(args.hourly, "--hourly")
        print("pvacc: %s, sky %s, texel %g m, %s" % (
            os.path.basename(bpy.data.filepath) or "(unsaved)",
            "weather %s (%s)" % (os.path.basename(opts.weather), opts.period) if opts.weather else opts.sky,
            opts.texel_size,
            "%d samples" % opts.samples if opts.samples else "quality %s" % opts.quality),
            flush=True)
        report, images = bake.run_sync(bpy.context, opts, progress)
    except (bake.BakeError, engine.PvaccError, ValueError, OSError) as e:
        fail(e)
    report["blend"] = bpy.data.filepath
    if layout is not None:
        try:
            report["electrical"] = _electrical(layout, args, report)
        except Exception as e:  # noqa: BLE001
            fail("--layout %s: %s" % (args.layout, e))
    try:
        with outputs.StagedFiles() as staged:
            if args.images:
                report["images_written"] = bake.save_images(images, args.images, staged, report)
            if args.hourly:
                series = report["_series"]
                irradiation.hourly_csv(staged.path_for(args.hourly), series["stamps"], series["names"],
                                       series["w_m2"])
            if args.json:
                with open(staged.path_for(args.json), "w") as f:
                    stats_io.to_json(report, f)
            staged.commit()
    except (OSError, RuntimeError) as e:   # RuntimeError: Blender's image save
        fail("writing the outputs failed, earlier outputs are unchanged: %s" % e)

    for note in report["modelled"].get("notes", ()):
        print("pvacc: note: %s" % note)
    m = report["modelled"]
    print("pvacc: %d texels (+%d points where a texel spans two cells or planes), %d rays, %.2f s"
          % (m["texels_traced"], m["extra_points"], report["rays_traced"], report["seconds"]))
    print(stats_io.format_table(report["cells"]), flush=True)
    if "weather" in report:
        w = report["weather"]
        print("pvacc: %s, %s: %d hours, GHI %.1f kWh/m2, H_ref %.1f kWh/m2 (unobstructed horizontal)"
              % (w["location"], w["period"], w["hours"], w["ghi_kwh_m2"], w["h_ref_kwh_m2"]))
        print(stats_io.format_irradiation_table(report["cells"]), flush=True)
    if "electrical" in report:
        e = report["electrical"]
        if "energy_kwh" in e:
            print("pvacc: electrical: %.3f kWh over the period (%.3f kWh at uniform irradiance, mismatch "
                  "loss %.2f %%), %d hours with several power peaks, %d with cells in reverse bias"
                  % (e["energy_kwh"], e["energy_uniform_kwh"], 100 * e["mismatch_loss"],
                     e["hours_with_several_peaks"], e["hours_with_reverse_bias"]))
        else:
            print("pvacc: electrical: %.2f W at the maximum power point (%.2f W at uniform irradiance, "
                  "mismatch loss %.2f %%), %d cells in reverse bias"
                  % (e["p_mp_w"], e["p_uniform_w"], 100 * e["mismatch_loss"], len(e["reverse_cells"])))
    if args.images:
        print("pvacc: images in %s" % os.path.abspath(args.images))
    if args.json:
        print("pvacc: wrote %s" % args.json)
    sys.stdout.flush()


if __name__ == "__main__":
    main()
