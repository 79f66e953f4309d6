"""Two builds of the library on the same bakes, in one run: is a change faster,
and are its answers the same?

Builds the library at a baseline git revision (in a temporary folder), then
bakes each case below with the baseline and with the current library in
turn, `--repeats` times each, every bake in a fresh Blender process (one
library per process), and reports per case the median engine wall time (the
native job: scene, sky and points are built before the clock starts), the
median process CPU time, their ratios, and whether the two builds gave
bitwise identical texel values, error bars and sample counts.

    /usr/bin/python3 bench/compare_builds.py --baseline REV [--repeats 5] [--out docs]

The current library is $PVACC_LIBRARY (default build/libpvacc.so).  Writes
docs/build_comparison.md.  Timings on a shared 2-core machine are noisy:
read the medians and ratios, not single runs.
"""
import argparse
import hashlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# name: (fixture, texel size in m, sky, sun beam, quality preset or fixed samples, sampler)
CASES = {
    "well, uniform sky, draft": ("well", 0.02, "uniform", False, "draft", "auto"),
    "well, uniform sky, 1024 samples": ("well", 0.02, "uniform", False, 1024, "auto"),
    "well, uniform sky, final, fine texels": ("well", 0.01, "uniform", False, "final", "auto"),
    "calculator, CIE 12 + sun, preview": ("calculator", None, "cie:12", True, "preview", "auto"),
    "dwelling, CIE 12 + sun, draft": ("dwelling", 0.05, "cie:12", True, "draft", "auto"),
    "dwelling, CIE 12 + sun, final": ("dwelling", 0.05, "cie:12", True, "final", "auto"),
    "dwelling, CIE 3, sky-importance, 256 samples": ("dwelling", 0.05, "cie:3", False, 256, "sky-importance"),
    # a normal per texel (no open-sky classification shared between texels)
    "curved, uniform sky, draft": ("curved", None, "uniform", False, "draft", "auto"),
    "curved, uniform sky, final": ("curved", None, "uniform", False, "final", "auto"),
    "dwelling, uniform sky, preview": ("dwelling", 0.05, "uniform", False, "preview", "auto"),
    # the recess of docs/cycles.md, under the dome its AO bake sees
    "calculator, uniform sky, preview": ("calculator", None, "uniform", False, "preview", "auto"),
    # annual bakes on chicago.epw (issue 8), the per-hour sun pass included
    "dwelling, annual (chicago.epw), draft": ("dwelling", 0.02, "weather", False, "draft", "auto"),
    "dwelling, annual (chicago.epw), final": ("dwelling", 0.05, "weather", False, "final", "auto"),
}
EPW = os.path.join(ROOT, "tests", "data", "chicago.epw")


def child(case):
    """One bake inside Blender; prints one JSON line."""
    import bpy
    import numpy as np
    sys.path.insert(0, os.path.join(ROOT, "addon"))
    from pvacc.blender import bake
    from pvacc.core.options import BakeOptions
    fixture, texel, sky, sun, setting, sampler = CASES[case]
    if texel is None:
        import pvacc
        if not hasattr(bpy.types.Scene, "pvacc"):
            pvacc.register()
        texel = bpy.context.scene.pvacc.texel_size
    kw = dict(samples=setting) if isinstance(setting, int) else dict(quality=setting)
    weather = sky == "weather"
    if weather:
        kw.update(weather=EPW)
    opts = BakeOptions(texel_size=texel, seed=3, threads=2, sky="uniform" if weather else sky, sun_beam=sun,
                       sun_beam_ratio=4.0, albedo=0.2 if sun or weather else 0.0, write_images=False, sampler=sampler,
                       **kw)
    opts.validate()
    prepared = bake.gather(bpy.context, opts)
    run = bake.BakeRun(prepared, opts)
    try:
        wall, cpu = time.perf_counter(), time.process_time()
        run.start()
        run.wait()
        hourly = run.job.cell_suns(opts.series_rays) if weather else ()
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        p = run.job.point_results()
        st = run.job.stats()
        tallies = run.job.cell_tallies() if weather else ()
    finally:
        run.close()
    digest = hashlib.sha256()
    for k in ("acc", "acc_stderr", "samples"):
        digest.update(np.ascontiguousarray(p[k]).tobytes())
    for part in tuple(hourly) + tuple(np.atleast_1d(tallies)):  # a weather bake's hours and cell tallies too
        digest.update(np.ascontiguousarray(part).tobytes())
    if os.environ.get("PVACC_COMPARE_SAVE"):  # the answers, for the parent to compare
        np.savez(os.environ["PVACC_COMPARE_SAVE"], acc=p["acc"], sd=p["acc_stderr"], n=p["samples"])
    print("RESULT " + json.dumps(dict(wall=wall, cpu=cpu, points=len(p["acc"]), digest=digest.hexdigest(),
                                      rays=int(st["sky_rays"] + st["ground_rays"] + st["sun_rays"]))))


def answer_difference(a_path, b_path):
    """How far apart two builds' answers are: the largest texel difference,
    in Acc and in units of its combined error bar sqrt(sa^2 + sb^2) (the
    spread of the difference of two independent estimates); where they
    differ, the RMS of that ratio (about 1 or less: consistent; less where
    the two builds share their random numbers), the mean error bars of both
    (a change of variance) and the share of texels whose sample counts
    differ."""
    import numpy as np
    a, b = np.load(a_path), np.load(b_path)
    if a["acc"].shape != b["acc"].shape:
        return "different texels"
    d = np.abs(a["acc"] - b["acc"])
    both = np.hypot(a["sd"], b["sd"])
    moved = (d > 0) & (both > 0)
    z = d[moved] / both[moved]
    exact_moved = int(np.sum((d > 0) & ~(both > 0)))  # texels exact in both builds that still differ
    text = "max abs diff %.2g (%.2g combined sigma), sample counts differ at %.3g %% of texels" % (
        float(d.max(initial=0)), float(z.max(initial=0)), 100 * float(np.mean(a["n"] != b["n"])))
    if exact_moved:
        text += ", %d texels exact in both but different" % exact_moved
    if moved.any():
        text += "; where they differ, RMS of diff / combined sigma %.2f; mean sigma %.4g -> %.4g" % (
            float(np.sqrt(np.mean(z ** 2))), float(np.mean(a["sd"])), float(np.mean(b["sd"])))
    return text


def build_baseline(rev, folder):
    src, build = os.path.join(folder, "src"), os.path.join(folder, "build")
    os.makedirs(src)
    archive = subprocess.run(["git", "-C", ROOT, "archive", rev], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", src], input=archive, check=True)
    subprocess.run(["cmake", "-S", src, "-B", build, "-DCMAKE_BUILD_TYPE=Release", "-DPVACC_BUILD_TESTS=OFF"],
                   check=True, capture_output=True)
    subprocess.run(["cmake", "--build", build, "-j2", "--target", "pvacc"], check=True, capture_output=True)
    return os.path.join(build, "libpvacc.so")


def bake_once(case, library, save=None):
    fixture = CASES[case][0]
    # Blender's own Python, not the one this script runs under (a pyenv
    # interpreter's variables would hide Debian's numpy from Blender)
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYENV") and k not in ("PYTHONHOME", "PYTHONPATH")}
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep) if ".pyenv" not in p)
    env["PVACC_LIBRARY"] = library
    if save:
        env["PVACC_COMPARE_SAVE"] = save
    out = subprocess.run(["blender", "-b", os.path.join(ROOT, "blend_fixtures", fixture + ".blend"),
                          "--factory-startup", "--python-exit-code", "1", "-P", os.path.abspath(__file__),
                          "--", "--child", case], env=env, capture_output=True, text=True)
    for line in out.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    raise RuntimeError("%s with %s failed:\n%s\n%s" % (case, library, out.stdout[-2000:], out.stderr[-2000:]))


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", help="git revision of the baseline build")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--cases", default="", help="case names or their beginnings, separated by ';' (default: all)")
    ap.add_argument("--out", default=os.path.join(ROOT, "docs"))
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        return child(args.child)
    if not args.baseline:
        ap.error("--baseline REV is required")
    current = os.path.abspath(os.environ.get("PVACC_LIBRARY", os.path.join(ROOT, "build", "libpvacc.so")))
    if not os.path.exists(current):
        ap.error("no current library at %s (build it, or set PVACC_LIBRARY)" % current)
    wanted = [w.strip() for w in args.cases.split(";") if w.strip()]
    cases = [c for c in CASES if any(c.startswith(w) for w in wanted)] if wanted else list(CASES)
    if not cases:
        ap.error("no case begins with any of %s; cases: %s" % (wanted, "; ".join(CASES)))
    head = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"], capture_output=True,
                          text=True).stdout.strip()
    base_rev = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", args.baseline], check=True,
                              capture_output=True, text=True).stdout.strip()
    t_start = time.perf_counter()
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        baseline = build_baseline(args.baseline, folder)
        for case in cases:
            runs = {"baseline": [], "current": []}
            for r in range(args.repeats):  # interleaved: both builds see the same machine noise
                for name, lib in (("baseline", baseline), ("current", current)):
                    save = os.path.join(folder, name + ".npz") if r == 0 else None
                    runs[name].append(bake_once(case, lib, save))
            diff = answer_difference(os.path.join(folder, "baseline.npz"), os.path.join(folder, "current.npz"))
            med = {name: {k: statistics.median(r[k] for r in rs) for k in ("wall", "cpu")} for name, rs in runs.items()}
            same = len({r["digest"] for r in runs["baseline"] + runs["current"]}) == 1
            rows.append((case, runs["current"][0]["points"], med, same, runs, diff))
            print("%-48s baseline %.3f s, current %.3f s: %.2fx (CPU %.2fx), identical %s, %s" % (
                case, med["baseline"]["wall"], med["current"]["wall"],
                med["baseline"]["wall"] / med["current"]["wall"], med["baseline"]["cpu"] / med["current"]["cpu"],
                same, diff), flush=True)
    lines = ["# Two builds on the same bakes", "",
             "Generated by `/usr/bin/python3 bench/compare_builds.py --baseline %s --repeats %d --out docs` on %s, at %s "
             "(baseline %s); %d bakes per build and case, interleaved, each in a fresh Blender process, "
             "2 threads, seed 3 (%.0f s in all)." % (args.baseline, args.repeats, time.strftime("%Y-%m-%d %H:%M"),
                                                     head, base_rev, args.repeats, time.perf_counter() - t_start),
             "",
             "Engine time: the native job alone (scene, sky and points are built before the clock starts). "
             "Identical: the two builds gave bitwise the same texel values, error bars and sample counts in "
             "every bake.", "",
             "| case | texels | baseline s (median) | current s (median) | speed-up | CPU speed-up | rays | identical | "
             "where not: the answers' difference |",
             "|---|---:|---:|---:|---:|---:|---:|---|---|"]
    for case, points, med, same, runs, diff in rows:
        lines.append("| %s | %d | %.3f | %.3f | %.2fx | %.2fx | %.3g | %s | %s |" % (
            case, points, med["baseline"]["wall"], med["current"]["wall"],
            med["baseline"]["wall"] / med["current"]["wall"], med["baseline"]["cpu"] / med["current"]["cpu"],
            runs["current"][0]["rays"], "yes" if same else "no", "" if same else diff))
    lines += ["", "Every run's wall seconds (baseline; current):", ""]
    for case, points, med, same, runs, diff in rows:
        lines.append("- %s: %s; %s" % (case, " ".join("%.3f" % r["wall"] for r in runs["baseline"]),
                                        " ".join("%.3f" % r["wall"] for r in runs["current"])))
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "build_comparison.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("wrote", os.path.join(args.out, "build_comparison.md"))


if __name__ == "__main__":
    main()
