"""The headless command line: JSON contract on every fixture, images, errors."""
import json
import math
import os

import bpy
import numpy as np
import pytest

from conftest import FIXTURES, once_except, run_cli
from test_bake import hottel_opposed_rectangles, point_factor

CELL_KEYS = {"object", "cell", "faces", "area", "acc_mean", "acc_mean_stderr", "acc_min",
             "acc_max", "acc_min_over_max", "mad_g", "mad_g_noise_corrected", "sf_mean"}
TOP_KEYS = {"sky", "samples", "rays_traced", "seconds", "modelled", "cells"}
MODELLED_KEYS = {"objects_included", "instances_included", "objects_excluded", "texels_traced"}


def cli_json(tmp_path, fixture, *args):
    out = tmp_path / (fixture + ".json")
    imgs = tmp_path / (fixture + "_images")
    r = run_cli(os.path.join(FIXTURES, fixture + ".blend"), "--json", out, "--images", imgs, *args)
    assert r.returncode == 0, r.stderr[-2000:] + r.stdout[-2000:]
    report = json.loads(out.read_text())
    assert TOP_KEYS <= set(report)
    assert MODELLED_KEYS <= set(report["modelled"])
    for c in report["cells"]:
        assert CELL_KEYS <= set(c)
        assert 0 <= c["acc_min"] <= c["acc_mean"] <= c["acc_max"]
        assert c["acc_min_over_max"] == pytest.approx(c["acc_min"] / c["acc_max"])
        assert 0 <= c["mad_g_noise_corrected"] <= c["mad_g"]
        assert c["acc_mean_stderr"] > 0 or c["acc_min"] == c["acc_max"]
        assert c["area"] > 0 and c["faces"] >= 1
    # A scene where nothing can shade any PV texel (a convex surface alone)
    # needs no ray at all: its open sky is known (the occluder bounds).
    assert report["rays_traced"] >= 0 and report["seconds"] > 0
    assert report["modelled"]["texels_traced"] > 0
    # the per-cell table is printed
    for c in report["cells"]:
        assert any(line.split()[:2] == [c["object"], str(c["cell"])] for line in r.stdout.splitlines())
    files = sorted(os.listdir(imgs))
    for obj in {c["object"] for c in report["cells"]}:
        assert "%s_UVMap_acc.exr" % obj in files and "%s_UVMap_colour.png" % obj in files
        png = bpy.data.images.load(str(imgs / ("%s_UVMap_colour.png" % obj)))
        exr = bpy.data.images.load(str(imgs / ("%s_UVMap_acc.exr" % obj)))
        try:
            assert exr.is_float and not png.is_float
            assert png.size[:] == exr.size[:]
            px = np.empty(len(exr.pixels), np.float32)
            exr.pixels.foreach_get(px)
            acc = px.reshape(-1, 4)
            written = acc[:, 3] > 0.5
            mine = [c for c in report["cells"] if c["object"] == obj]
            lo = min(c["acc_min"] - 4 * c["acc_min_stderr"] for c in mine)
            hi = max(c["acc_max"] + 4 * c["acc_max_stderr"] for c in mine)
            # The float image holds the per-texel Acc (margin texels are averages
            # of them).  The cell extremes are fresh, more precise estimates of
            # the candidate texels, so the image's noisy extremes lie outside
            # them (the minimum of noisy texels is biased low) but not the other
            # way round: no texel is far above the cell's max or below its min.
            assert acc[written, 0].min() <= lo + 8 * max(c["acc_min_stderr"] for c in mine) + 1e-6
            # Texels are means of values in [0, 1]; with paired tiles a member's control variate can carry
            # a nearly open texel past 1 by its noise (each within 4 of its sigma: test_paired_presets.py;
            # here, without the texels' sigmas, within 8 preset targets, twice the sigma few exceed).
            slack = 8 * report["samples"]["target_stderr"] if report["samples"].get("paired_tiles") else 0
            assert -slack <= acc[written, 0].min() and acc[written, 0].max() <= 1 + slack + 1e-6 or any(
                c["acc_max"] > 1 for c in mine)
        finally:
            bpy.data.images.remove(png)
            bpy.data.images.remove(exr)
    assert "legend.png" in files
    return report, r


def test_cli_well(tmp_path):
    report, _ = cli_json(tmp_path, "well", "--samples", "256", "--seed", "3", "--threads", "2")
    (c,) = report["cells"]
    F = hottel_opposed_rectangles(1, 1, 1)
    assert abs(c["acc_mean"] - F) <= 4 * c["acc_mean_stderr"] + 2e-4
    assert report["samples"]["samples"] == 256 and report["samples"]["mode"] == "fixed"
    assert report["samples"]["batches"] == 16   # the default (README, Quality presets)
    assert report["sky"]["model"] == "uniform"
    # every point (a texel's footprint on one face: one per texel here) traces
    # 256 rays (none below the horizon of a horizontal cell), the candidates for
    # the cell's extremes 16 x 256 more each, and the two winners once more: a
    # cell of thousands of texels keeps the full refinement under the budget
    assert report["modelled"]["points"] == report["modelled"]["texels_traced"]
    assert c["extreme_refinement"] == 16 and report["samples"]["extreme_budget"] == 0.5
    extra = report["rays_traced"] - 256 * report["modelled"]["points"]
    assert extra >= 0 and extra % (16 * 256) == 0 and extra <= 66 * 16 * 256
    # the extremes against the closed form at the corner and centre texels
    def point(x, y):
        return point_factor(x, y, 1.0, 1.0, 1.0)
    side = report["modelled"]["images"][0]["width"]
    assert abs(c["acc_min"] - point(0.5 / side, 0.5 / side)) <= 4 * c["acc_min_stderr"] + 2e-3
    assert abs(c["acc_max"] - point(0.5 - 0.5 / side, 0.5 - 0.5 / side)) <= 4 * c["acc_max_stderr"] + 2e-3


def test_cli_calculator(tmp_path):
    report, _ = cli_json(tmp_path, "calculator", "--quality", "draft")
    (c,) = report["cells"]
    assert c["object"] == "Calculator" and c["cell"] == 1
    assert c["area"] == pytest.approx(0.060 * 0.018, rel=1e-6)
    # sunken 1 mm: the edges see less sky, the middle nearly all of it
    assert c["acc_max"] > 0.97 and c["acc_min"] < 0.6 and 0.85 < c["acc_mean"] < 0.99
    assert report["samples"]["mode"] == "adaptive" and report["samples"]["quality"] == "draft"
    assert len(report["modelled"]["objects_included"]) == 21
    assert report["modelled"]["scene"]["embree_instance_count"] == 20


def test_cli_curved(tmp_path):
    report, _ = cli_json(tmp_path, "curved", "--samples", "128", "--texel-size", "0.004")
    assert [c["cell"] for c in report["cells"]] == [1, 2]
    for c in report["cells"]:
        steep = (1 + math.cos(math.radians(90 - 90 / 48))) / 2
        assert abs(c["acc_min"] - steep) < 0.05
        assert abs(c["acc_min_over_max"] - steep) < 0.05
        assert c["faces"] == 24
    assert report["texel_size"] == 0.004
    # the half cylinder alone: every texel sees only sky above its tangent plane
    assert report["rays_traced"] == 0


def test_cli_dwelling_cie_sky(tmp_path):
    report, _ = cli_json(tmp_path, "dwelling", "--quality", "draft", "--texel-size", "0.1",
                         "--sky", "cie:12", "--sun-altitude", "40", "--sun-azimuth", "180",
                         "--albedo", "0.2")
    assert report["sky"] == dict(report["sky"], model="cie:12", sun_altitude=40.0,
                                 sun_azimuth=180.0, albedo=0.2)
    cells = {(c["object"], c["cell"]): c for c in report["cells"]}
    assert len(cells) == 11
    # the tree stands south-east: the east wall cell gets less light than the west one
    assert cells[("Walls", 3)]["acc_mean"] < cells[("Walls", 1)]["acc_mean"]
    # it shades the roof's lower east module more than the lower west one
    assert cells[("Roof", 4)]["acc_mean"] < cells[("Roof", 1)]["acc_mean"]
    assert cells[("Roof", 4)]["sf_mean"] < cells[("Roof", 1)]["sf_mean"]
    assert "TreeCrown" in report["modelled"]["objects_included"]


@pytest.mark.parametrize("args, message", once_except([
    (["--sky", "cie:16"], "the CIE type must be an integer 1..15"),
    (["--sky", "perez"], "expected uniform, moon-spencer, cie:N (N = 1..15) or map:FILE"),
    (["--sky", "perez"], "or world:NAME (a World of the file)"),
    (["--albedo", "2"], "albedo 2.0: must be in [0, 1]"),
    (["--texel-size", "1e-7"], "object 'WellCell': texel size 1e-07 m needs a"),
    (["--exclude", "Nope"], "--exclude: no object named 'Nope'"),
    (["--samples", "10", "--quality", "draft"], "not allowed with argument"),
    (["--bogus"], "unrecognized arguments: --bogus"),
    # integers the library holds in 32 or 64 bits are refused, not wrapped (issue 11)
    (["--samples", "4294967295"], "samples 4294967295: must be an integer in 0..1073741824"),
    (["--samples", "0"], "--samples 0: must be >= 1"),
    (["--margin", "4294967297"], "margin 4294967297: must be an integer in 0..4096"),
    (["--seed", str(2 ** 64)], "seed 18446744073709551616: must be an integer in 0..18446744073709551615"),
    (["--sun-beam", "-1"], "--sun-beam -1.0: must be a finite ratio > 0"),
    (["--sun-beam", "nan"], "--sun-beam nan: must be a finite ratio > 0"),
    (["--max-image-side", "0"], "max image side 0: must be an integer in 8..65536"),
    (["--extreme-budget", "-1"], "extreme budget -1.0: must be a finite number >= 0 (0 = no cap)"),
    (["--batches", "3"], "batches 3: must be an integer in 4..16"),
    (["--paired-tiles", "65"], "paired tiles 65: must be an integer in -1..64"),
], keep={4, 5, 7}))  # under every Blender: a texel size checked against the object, a name, argparse
def test_cli_errors_are_one_line(tmp_path, args, message):
    out = tmp_path / "x.json"
    r = run_cli(os.path.join(FIXTURES, "well.blend"), "--json", out, *args)
    assert r.returncode != 0
    err = [line for line in r.stderr.splitlines() if line.startswith("pvacc: error:")]
    assert len(err) == 1 and message in err[0], r.stderr
    assert not out.exists()


def test_cli_batches(tmp_path):
    """--batches N bakes N batches (the default 16, with --own-stderr too); the same
    seed with other batches is another estimate, within its error bars."""
    out = {}
    for name, args in (("own", ["--own-stderr"]), ("four", ["--batches", "4"])):
        path = tmp_path / (name + ".json")
        r = run_cli(os.path.join(FIXTURES, "well.blend"), "--json", path, "--samples", "64", "--seed", "3", *args)
        assert r.returncode == 0, r.stderr[-2000:]
        out[name] = json.loads(path.read_text())
    assert out["own"]["samples"]["batches"] == 16 and out["four"]["samples"]["batches"] == 4
    a, b = out["own"]["cells"][0], out["four"]["cells"][0]
    assert a["acc_mean"] != b["acc_mean"]
    assert abs(a["acc_mean"] - b["acc_mean"]) <= 4 * math.hypot(a["acc_mean_stderr"], b["acc_mean_stderr"])


def test_cli_paired_tiles(tmp_path):
    """Paired tiles, the presets' default (F = 4): the JSON says so, each cell's error bar (with the tiles'
    covariance) stays within the preset's cell target, and the estimate agrees with the bake without tiles
    (--paired-tiles 0) and with an explicit --paired-tiles 4, which is the default bitwise."""
    out = {}
    for name, args in (("plain", ["--paired-tiles", "0"]), ("paired", []), ("explicit", ["--paired-tiles", "4"])):
        path = tmp_path / (name + ".json")
        r = run_cli(os.path.join(FIXTURES, "well.blend"), "--json", path, "--quality", "preview", "--seed", "3",
                    *args)
        assert r.returncode == 0, r.stderr[-2000:]
        out[name] = json.loads(path.read_text())
    assert out["plain"]["samples"]["paired_tiles"] == 0 and out["paired"]["samples"]["paired_tiles"] == 4
    assert [c["acc_mean"] for c in out["explicit"]["cells"]] == [c["acc_mean"] for c in out["paired"]["cells"]]
    for a, b in zip(out["plain"]["cells"], out["paired"]["cells"]):
        assert b["acc_mean_stderr"] <= 0.002   # the preview preset's cell target
        assert abs(a["acc_mean"] - b["acc_mean"]) <= 4 * math.hypot(a["acc_mean_stderr"], b["acc_mean_stderr"])


def test_cli_bad_scene_names_the_object(tmp_path):
    bpy.ops.wm.open_mainfile(filepath=os.path.join(FIXTURES, "well.blend"))
    me = bpy.data.objects["WellCell"].data
    me.uv_layers.remove(me.uv_layers["UVMap"])
    path = str(tmp_path / "no_uv.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path, copy=True)
    r = run_cli(path, "--samples", "8")
    assert r.returncode != 0
    assert "pvacc: error: object 'WellCell' has PV faces but no UV map" in r.stderr
