"""Irradiation from a weather file through the headless CLI (issue 8): the JSON
contract, the hourly CSV, the images and charts, and the refusals."""
import csv
import json
import os

import bpy
import numpy as np
import pytest

from conftest import FIXTURES, once_except, run_cli

HERE = os.path.dirname(os.path.abspath(__file__))
EPW = os.path.join(os.path.dirname(HERE), "data", "chicago.epw")
WEATHER_KEYS = {"file", "location", "latitude", "longitude", "time_zone", "elevation", "period",
                "hours", "ghi_kwh_m2", "dhi_kwh_m2", "dni_kwh_m2", "h_ref_kwh_m2"}
CELL_KEYS = {"irradiation_kwh_m2", "irradiation_kwh_m2_stderr", "irradiation_open_kwh_m2",
             "sf_period", "monthly_kwh_m2", "acc_mean", "acc_mean_stderr", "acc_min", "acc_max"}


def june_well_quadrature(c):
    """The floor of a 1 x 1 x c well under June's skies and suns, in Wh/m2: each
    hour's Perez sky re-implemented here from its parameters (DESIGN 6.1),
    normalised to DHI and integrated with f(w) on a fine (cos Z, azimuth)
    midpoint grid; its sun at the disc's centre.  Independent of the library's
    map, sampler and rules."""
    from pvacc.core import engine, irradiation
    ctx = engine.Context()
    w = engine.Weather(ctx, EPW)
    hours = w.hours()
    alt, az = w.sun()
    first, count = irradiation.period_records(hours["month"], "month:6")
    nm, nphi = 400, 720
    mu = (np.arange(nm) + 0.5) / nm
    phi = 2 * np.pi * (np.arange(nphi) + 0.5) / nphi
    M, P = np.meshgrid(mu, phi, indexing="ij")
    S = np.sqrt(1 - M * M)
    d = np.stack([S * np.sin(P), S * np.cos(P), M], axis=-1)
    dw = (1.0 / nm) * (2 * np.pi / nphi)
    tan = S / M
    f = np.maximum(0, 1 - c * np.abs(tan * np.sin(P))) * np.maximum(0, 1 - c * np.abs(tan * np.cos(P)))
    total = 0.0
    for k in range(count):
        i = first + k
        dhi, dni = hours["dhi"][i], hours["dni"][i]
        a = np.radians(alt[i])
        s = np.array([np.cos(a) * np.sin(np.radians(az[i])), np.cos(a) * np.cos(np.radians(az[i])), np.sin(a)])
        if dhi > 0:
            lv = np.ones_like(M)
            if alt[i] > 0:
                p = engine.perez_parameters(alt[i], dhi, dni, 152 + hours["day"][i])
                cz = np.maximum(M, 0.10452846326765347) if (p["a"] > 0 and p["b"] > 0) else M
                gamma = np.arccos(np.clip(d @ s, -1, 1))
                lv = (1 + p["a"] * np.exp(p["b"] / cz)) * (1 + p["c"] * np.exp(p["d"] * gamma)
                                                           + p["e"] * np.cos(gamma) ** 2)
                lv = np.where(np.isfinite(lv) & (lv > 0), lv, 0)
                if not (lv * M).sum() > 0:
                    lv = np.ones_like(M)
            total += dhi * (lv * M * f).sum() / (lv * M).sum()
        if alt[i] > 0 and dni > 0:
            t = np.hypot(s[0], s[1]) / s[2]
            fs = max(0, 1 - c * abs(t * s[0] / np.hypot(s[0], s[1]))) * \
                max(0, 1 - c * abs(t * s[1] / np.hypot(s[0], s[1])))
            total += dni * s[2] * fs * 0.5 * (1 + np.cos(np.radians(0.2665)))
    assert dw > 0
    return total


def weather_run(tmp_path, fixture, *args):
    out, hourly, imgs = tmp_path / "out.json", tmp_path / "hourly.csv", tmp_path / "images"
    r = run_cli(os.path.join(FIXTURES, fixture + ".blend"), "--weather", EPW, "--json", out,
                "--hourly", hourly, "--images", imgs, *args)
    assert r.returncode == 0, r.stderr[-2000:] + r.stdout[-2000:]
    with open(hourly) as f:
        rows = list(csv.reader(f))
    return json.loads(out.read_text()), rows, imgs, r


def test_june_on_the_well_keeps_the_contract(tmp_path):
    report, rows, imgs, r = weather_run(tmp_path, "well", "--period", "month:6", "--samples", "256",
                                        "--texel-size", "0.1")
    w = report["weather"]
    assert WEATHER_KEYS <= set(w)
    assert w["period"] == "month:6" and w["hours"] == 720
    assert w["latitude"] == 41.98 and w["time_zone"] == -6
    assert 150 < w["ghi_kwh_m2"] < 250 and w["h_ref_kwh_m2"] > 0
    assert report["sky"]["model"] == "weather"
    (cell,) = report["cells"]
    assert CELL_KEYS <= set(cell)
    monthly = cell["monthly_kwh_m2"]
    assert len(monthly) == 12 and monthly[5] > 0
    assert all(v == 0 for k, v in enumerate(monthly) if k != 5)
    h = cell["irradiation_kwh_m2"]
    assert sum(monthly) == pytest.approx(h, rel=1e-9)
    assert cell["acc_mean"] == pytest.approx(h / w["h_ref_kwh_m2"], rel=1e-9)
    assert cell["acc_mean_stderr"] == pytest.approx(cell["irradiation_kwh_m2_stderr"] / w["h_ref_kwh_m2"])
    # the floor is horizontal: unshaded it receives H_ref (to the open rule's 1e-4)
    assert cell["irradiation_open_kwh_m2"] == pytest.approx(w["h_ref_kwh_m2"], rel=2e-4)
    assert cell["sf_period"] == pytest.approx(h / cell["irradiation_open_kwh_m2"])
    # the 1 m well (c = 1): the floor's June against a quadrature through f(w) of its own
    exact = june_well_quadrature(1.0) / 1000 / w["h_ref_kwh_m2"]
    print("June, well floor: Acc %.5f +- %.5f, f(w) quadrature %.5f" % (cell["acc_mean"], cell["acc_mean_stderr"],
                                                                        exact))
    assert abs(cell["acc_mean"] - exact) <= 4 * cell["acc_mean_stderr"] + 0.003 * exact
    # hourly CSV: header, one row per June hour, ISO stamps of the hour's end, W/m2 summing to H
    assert rows[0] == ["timestamp", "%s:%s" % (cell["object"], cell["cell"])]
    assert len(rows) == 1 + 720
    assert rows[1][0].endswith("T01:00-06:00") and "-06-01T" in rows[1][0]
    assert "-07-01T00:00-06:00" in rows[-1][0]   # hour 24 of June 30
    values = np.array([float(x[1]) for x in rows[1:]])
    assert values.min() >= 0 and values[:4].max() == 0   # night
    assert values.sum() / 1000 == pytest.approx(h, rel=1e-6)
    files = os.listdir(imgs)
    for name in ("legend_kwh_m2.png", "%s_%s_monthly.png" % (cell["object"], cell["cell"])):
        assert name in files
    exr = [f for f in files if f.endswith("_irradiation.exr")]
    assert len(exr) == 1
    img = bpy.data.images.load(str(imgs / exr[0]))
    acc = bpy.data.images.load(str(imgs / exr[0].replace("_irradiation.exr", "_acc.exr")))
    try:
        a, b = (np.empty(len(i.pixels), np.float32) for i in (img, acc))
        img.pixels.foreach_get(a)
        acc.pixels.foreach_get(b)
        a, b = a.reshape(-1, 4), b.reshape(-1, 4)
        written = b[:, 3] > 0.5
        # the kWh/m2 image is the Acc image times H_ref
        assert np.allclose(a[written, 0], b[written, 0] * w["h_ref_kwh_m2"], rtol=1e-5)
    finally:
        bpy.data.images.remove(img)
        bpy.data.images.remove(acc)
    assert "H kWh/m2" in r.stdout and "Chicago" in r.stdout


def test_annual_dwelling_shading_and_months(tmp_path):
    report, rows, imgs, _ = weather_run(tmp_path, "dwelling", "--samples", "64", "--texel-size", "0.1")
    w = report["weather"]
    assert w["hours"] == 8760 and len(rows) == 8761
    names = rows[0][1:]
    series = np.array([[float(v) for v in row[1:]] for row in rows[1:]])
    for k, cell in enumerate(report["cells"]):
        assert names[k] == "%s:%s" % (cell["object"], cell["cell"])
        assert len(cell["monthly_kwh_m2"]) == 12 and min(cell["monthly_kwh_m2"]) > 0
        assert sum(cell["monthly_kwh_m2"]) == pytest.approx(cell["irradiation_kwh_m2"], rel=1e-9)
        assert series[:, k].sum() / 1000 == pytest.approx(cell["irradiation_kwh_m2"], rel=1e-6)
        # shading only takes light away
        assert 0 < cell["sf_period"] <= 1 + 4 * cell["irradiation_kwh_m2_stderr"] / cell["irradiation_open_kwh_m2"]
    # the tree shades the wall more than the sky-facing roof
    walls = [c["sf_period"] for c in report["cells"] if c["object"] == "Walls"]
    roof = [c["sf_period"] for c in report["cells"] if c["object"] == "Roof"]
    assert max(walls) < min(roof)
    # albedo 0.2 by default with --weather
    assert report["sky"]["albedo"] == 0.2


@pytest.mark.parametrize("args, message", once_except([
    (["--weather", EPW, "--sky", "cie:12"], "leave out --sky"),
    (["--weather", EPW, "--sun-altitude", "30"], "leave out --sun-altitude"),
    (["--period", "month:3"], "--period needs --weather"),
    (["--hourly", "x.csv"], "--hourly needs --weather"),
    (["--weather", EPW, "--period", "month:13"], "month:13"),
    (["--weather", "/nonexistent.epw"], "/nonexistent.epw"),
], keep={0, 5}))
def test_refusals_name_the_value(tmp_path, args, message):
    r = run_cli(os.path.join(FIXTURES, "well.blend"), "--samples", "16", *args)
    assert r.returncode != 0
    assert message in r.stderr, r.stderr[-1000:]
    # one line of ours, no traceback (Blender may print its own start-up notes)
    assert len([line for line in r.stderr.splitlines() if line.startswith("pvacc:")]) == 1, r.stderr
    assert "Traceback" not in r.stderr, r.stderr


def test_a_broken_weather_file_names_its_line(tmp_path):
    broken = tmp_path / "broken.epw"
    lines = open(EPW).read().splitlines()
    fields = lines[100].split(",")
    fields[14] = "9999"
    lines[100] = ",".join(fields)
    broken.write_text("\n".join(lines) + "\n")
    out = tmp_path / "keep.json"
    out.write_text("earlier")
    r = run_cli(os.path.join(FIXTURES, "well.blend"), "--samples", "16", "--weather", broken,
                "--json", out)
    assert r.returncode != 0
    assert "line 101" in r.stderr and "direct normal" in r.stderr, r.stderr
    assert out.read_text() == "earlier"


# ------------------------------------------------------ through the panel's operator

def test_operator_weather_bake_fills_the_table_in_kwh(tmp_path):
    from conftest import open_fixture
    from pvacc.blender import bake
    scene = open_fixture("dwelling")
    p = scene.pvacc
    p.sky = 'weather'
    p.weather_file = EPW
    p.weather_period = 'month:7'
    p.quality = 'samples'
    p.samples = 32
    p.texel_size = 0.1
    assert bpy.ops.pvacc.bake() == {'FINISHED'}
    rows = list(p.results)
    assert len(rows) == 11 and all(r.irradiation_kwh_m2 > 0 for r in rows)
    assert all(0 < r.sf_period <= 1.05 and r.irradiation_open_kwh_m2 > 0 for r in rows)
    assert p.legend_unit == "kWh/m²" and p.legend_max >= max(r.irradiation_kwh_m2 for r in rows) * 0.5
    # the kWh/m2 image is stored next to the Acc image, the model shows kWh/m2
    assert bpy.data.images.get("PVACC Roof UVMap kWh") is not None
    report = json.loads(p.last_report)
    assert report["weather"]["period"] == "month:7" and report["weather"]["hours"] == 744
    # one undo step takes the whole bake back
    bpy.ops.ed.undo_push(message="after")
    # a missing weather file is refused by name and loses nothing
    before = [(r.object, r.cell, r.irradiation_kwh_m2) for r in p.results]
    p.weather_file = str(tmp_path / "missing.epw")
    with pytest.raises(RuntimeError, match="missing.epw"):
        bpy.ops.pvacc.bake()
    assert [(r.object, r.cell, r.irradiation_kwh_m2) for r in p.results] == before
    p.weather_file = ""
    with pytest.raises(RuntimeError, match="none chosen"):
        bpy.ops.pvacc.bake()
    # back to one sky: the table is in Acc again
    p.sky = 'uniform'
    assert bpy.ops.pvacc.bake() == {'FINISHED'}
    assert all(r.irradiation_kwh_m2 == -1 for r in p.results) and p.legend_unit == "Acc"


# ------------------------------------------------------ measured and indoor skies

def _write_equirect(path, radiance_of, width=128, height=64):
    img = bpy.data.images.new("pvacc_test_map", width, height, float_buffer=True)
    try:
        u = (np.arange(width) + 0.5) / width
        v = (np.arange(height) + 0.5) / height
        vv, uu = np.meshgrid(v, u, indexing="ij")
        phi, el = (uu - 0.5) * 2 * np.pi, (vv - 0.5) * np.pi
        d = np.stack([-np.cos(el) * np.cos(phi), np.cos(el) * np.sin(phi), np.sin(el)], axis=-1)
        px = np.ones((height, width, 4), np.float32)
        px[..., :3] = radiance_of(d)[..., None]
        img.pixels.foreach_set(px.ravel())
        img.filepath_raw = str(path)
        img.file_format = 'OPEN_EXR'
        img.save()
    finally:
        bpy.data.images.remove(img)


def test_sky_map_uniform_upper_half_is_the_dome(tmp_path):
    """An HDRI that is 1 above the horizon and black below is the uniform dome:
    the well's floor reads Hottel's 0.199825 (DESIGN 5.2)."""
    path = tmp_path / "dome.exr"
    _write_equirect(path, lambda d: (d[..., 2] > 0).astype(float))
    out = tmp_path / "map.json"
    n_before = len(bpy.data.images)
    r = run_cli(os.path.join(FIXTURES, "well.blend"), "--sky", "map:%s" % path, "--samples", "512",
                "--texel-size", "0.05", "--json", out)
    assert r.returncode == 0, r.stderr[-2000:]
    (cell,) = json.loads(out.read_text())["cells"]
    assert abs(cell["acc_mean"] - 0.199825) < 4 * cell["acc_mean_stderr"] + 2e-3
    assert len(bpy.data.images) == n_before
    r = run_cli(os.path.join(FIXTURES, "well.blend"), "--sky", "map:%s" % (tmp_path / "none.exr"),
                "--samples", "16")
    assert r.returncode != 0 and "none.exr" in r.stderr


def test_a_world_is_rendered_as_its_image_reads(tmp_path):
    """Sky > World: a World showing an HDRI through an Environment Texture,
    rendered by Cycles, gives the map the HDRI file itself gives (the render
    is laid out as the texture lays out the image), and the panel's bake on it
    lights a north wall, not a south one; nothing is left behind."""
    from conftest import open_fixture
    from pvacc.blender import bake
    from pvacc.core import engine
    path = tmp_path / "north.exr"
    _write_equirect(path, lambda d: np.clip(d[..., 1], 0, None) * (d[..., 2] > 0) + 0.05, width=180, height=90)
    scene = open_fixture("well")
    world = bpy.data.worlds.new("pvacc test north")
    world.use_nodes = True
    env = world.node_tree.nodes.new("ShaderNodeTexEnvironment")
    env.image = bpy.data.images.load(str(path))
    env.interpolation = 'Closest'
    world.node_tree.links.new(env.outputs["Color"], world.node_tree.nodes["Background"].inputs["Color"])
    def state():
        return (sorted(i.name for i in bpy.data.images if i.type != 'RENDER_RESULT'), len(bpy.data.scenes),
                len(bpy.data.objects), len(bpy.data.cameras),
                getattr(getattr(world, "cycles", None), "sampling_method", None))
    before = state()
    rendered = bake.world_map(world.name)
    assert state() == before
    direct = bake.sky_map(str(path))
    ctx = engine.Context()
    skies = [engine.Sky(ctx, "map:x", radiance_map=m) for m in (rendered, direct)]
    for n in ((0, 1, 0), (0, -1, 0), (1, 0, 0), (0, 0.5, 0.866), (0, 0, 1)):
        a, b = (s.open_accessibility(n) * s.reference_irradiance() for s in skies)
        assert a == pytest.approx(b, rel=2e-3), n
    north, south = (skies[0].open_accessibility(n) for n in ((0, 1, 0), (0, -1, 0)))
    assert north > 2 * south
    for s in skies:
        s.close()
    ctx.close()
    # through the panel
    p = scene.pvacc
    p.sky, p.sky_world = 'world', world
    p.quality, p.samples, p.texel_size = 'samples', 64, 0.1
    assert bpy.ops.pvacc.bake() == {'FINISHED'}
    report = json.loads(p.last_report)
    assert "world:pvacc test north" in json.dumps(report)
    p.sky_world = None
    with pytest.raises(RuntimeError, match="none chosen"):
        bpy.ops.pvacc.bake()
    with pytest.raises(bake.BakeError, match="no World of that name"):
        bake.world_map("no such world")
    # the headless CLI: a plain white World is the uniform sphere; the well's floor sees only its sky
    white = bpy.data.worlds.new("pvacc white")
    white.use_nodes = True
    white.use_fake_user = True   # a World nothing uses is not saved otherwise
    white.node_tree.nodes["Background"].inputs["Color"].default_value = (1, 1, 1, 1)
    blend = tmp_path / "well_world.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend), copy=True)
    out = tmp_path / "world.json"
    r = run_cli(blend, "--sky", "world:pvacc white", "--samples", "512", "--texel-size", "0.05", "--json", out)
    assert r.returncode == 0, r.stderr[-2000:]
    (cell,) = json.loads(out.read_text())["cells"]
    assert abs(cell["acc_mean"] - 0.199825) < 4 * cell["acc_mean_stderr"] + 2e-3
    r = run_cli(blend, "--sky", "world:nowhere", "--samples", "16")
    assert r.returncode != 0 and "nowhere" in r.stderr


# ------------------------------------------------------ the electrical model after a bake

LAYOUT = {"cell": {"il_ref": 9.0, "g_ref": 1000.0, "i0": 1e-10, "n": 1.0, "i02": 0.0, "rs": 0.005,
                   "rsh": 10.0, "temperature_c": 25.0, "breakdown": {"a": 0.002, "vbr": -15.0, "m": 3.0}},
          "bypass_v": -0.5,
          "modules": [{"name": "Roof", "cells": ["Roof:%d" % k for k in range(1, 9)], "bypass_groups": [4, 4]},
                      {"name": "Wall", "cells": ["Walls:1", "Walls:2", "Walls:3"], "bypass_groups": []}],
          "strings": [["Roof", "Wall"]]}


def test_layout_after_one_sky_and_after_a_weather_bake(tmp_path):
    layout = tmp_path / "layout.json"
    layout.write_text(json.dumps(LAYOUT))
    out = tmp_path / "one.json"
    r = run_cli(os.path.join(FIXTURES, "dwelling.blend"), "--samples", "32", "--texel-size", "0.1",
                "--layout", layout, "--irradiance-level", "800", "--json", out)
    assert r.returncode == 0, r.stderr[-2000:]
    e = json.loads(out.read_text())["electrical"]
    assert e["irradiance_level_w_m2"] == 800
    assert 0 < e["p_mp_w"] <= e["p_uniform_w"] * (1 + 1e-12)
    assert e["mismatch_loss"] == pytest.approx(1 - e["p_mp_w"] / e["p_uniform_w"])
    assert e["peaks"][0]["p_w"] == pytest.approx(e["p_mp_w"])
    out2 = tmp_path / "year.json"
    r = run_cli(os.path.join(FIXTURES, "dwelling.blend"), "--samples", "16", "--texel-size", "0.2",
                "--weather", EPW, "--period", "month:6", "--layout", layout, "--json", out2)
    assert r.returncode == 0, r.stderr[-2000:]
    e = json.loads(out2.read_text())["electrical"]
    assert e["hours"] == 720 and 0 < e["energy_kwh"] <= e["energy_uniform_kwh"]
    assert "pvacc: electrical:" in r.stdout
    bad = dict(LAYOUT, modules=[dict(LAYOUT["modules"][0], cells=["Roof:1", "Roof:99"], bypass_groups=[])],
               strings=[["Roof"]])
    layout.write_text(json.dumps(bad))
    r = run_cli(os.path.join(FIXTURES, "dwelling.blend"), "--samples", "16", "--layout", layout)
    assert r.returncode != 0 and "Roof:99" in r.stderr, r.stderr


def test_panel_wiring_in_cell_order_and_from_a_file(tmp_path):
    from conftest import open_fixture
    scene = open_fixture("dwelling")
    p = scene.pvacc
    p.quality = 'samples'
    p.samples = 16
    p.texel_size = 0.2
    p.electrical = 'order'
    p.module_count = 1
    p.cells_per_group = 4
    p.irradiance_level = 900
    assert bpy.ops.pvacc.bake() == {'FINISHED'}
    e = json.loads(p.electrical_report)
    assert e["irradiance_level_w_m2"] == 900 and 0 < e["p_mp_w"] <= e["p_uniform_w"] * (1 + 1e-12)
    # the walls are shaded: cells of the string are driven into reverse bias
    assert all(r["v_v"] < 0 and r["p_w"] >= 0 for r in e["reverse_cells"])
    # a layout file with an unknown cell is refused by name; the earlier results stay
    before = (p.electrical_report, [(r.object, r.cell, r.acc_mean) for r in p.results])
    layout = tmp_path / "layout.json"
    layout.write_text(json.dumps(dict(LAYOUT, modules=[dict(LAYOUT["modules"][0], cells=["Roof:1", "Roof:42"],
                                                             bypass_groups=[])], strings=[["Roof"]])))
    p.electrical = 'file'
    p.layout_file = str(layout)
    with pytest.raises(RuntimeError, match="Roof:42"):
        bpy.ops.pvacc.bake()
    assert (p.electrical_report, [(r.object, r.cell, r.acc_mean) for r in p.results]) == before
    layout.write_text(json.dumps(LAYOUT))
    p.sky = 'weather'
    p.weather_file = EPW
    p.weather_period = 'month:1'
    assert bpy.ops.pvacc.bake() == {'FINISHED'}
    e = json.loads(p.electrical_report)
    assert e["hours"] == 744 and 0 < e["energy_kwh"] <= e["energy_uniform_kwh"]


def test_a_kept_weather_sky_gives_the_same_bake(monkeypatch):
    """The add-on keeps the last weather period's sky for the next bake: the
    results are bitwise those of a sky built afresh, and another albedo or
    period builds a new one."""
    from conftest import open_fixture
    from pvacc.blender import bake
    monkeypatch.setenv("PVACC_CACHE_DIR", "")   # built afresh: not read from the session's cache
    scene = open_fixture("well")
    p = scene.pvacc
    p.sky, p.weather_file, p.weather_period = 'weather', EPW, 'month:3'
    p.quality, p.samples, p.texel_size = 'samples', 32, 0.2
    bake.forget_weather_sky()
    assert bpy.ops.pvacc.bake() == {'FINISHED'}
    first = [(r.irradiation_kwh_m2, r.acc_mean) for r in p.results]
    kept = bake._weather_cache["value"][3]
    assert bpy.ops.pvacc.bake() == {'FINISHED'}
    assert bake._weather_cache["value"][3] is kept
    assert [(r.irradiation_kwh_m2, r.acc_mean) for r in p.results] == first
    bake.forget_weather_sky()
    assert bpy.ops.pvacc.bake() == {'FINISHED'}
    assert [(r.irradiation_kwh_m2, r.acc_mean) for r in p.results] == first
    p.weather_albedo = 0.5
    assert bpy.ops.pvacc.bake() == {'FINISHED'}
    assert bake._weather_cache["value"][3] is not kept


def test_the_sun_pass_runs_in_a_thread_and_esc_stops_it():
    """The panel's bake runs the hourly sun pass in a thread so that the modal
    operator keeps answering: cancel() stops it within a batch of rays, its
    results are refused, and a finished pass gives the synchronous result."""
    import time
    from conftest import open_fixture
    from pvacc.blender import bake
    from pvacc.core import engine
    from pvacc.core.options import BakeOptions
    open_fixture("dwelling")
    opts = BakeOptions(weather=EPW, period="month:7", samples=16, texel_size=0.2, series_rays=200000)
    run = bake.BakeRun(bake.gather(bpy.context, opts), opts)
    try:
        run.start()
        run.wait()
        assert run.start_series() and run.series_running()
        time.sleep(0.3)
        assert run.series_running()    # 11 cells x ~430 suns x 200000 rays: minutes of work
        t0 = time.perf_counter()
        run.cancel()
        run._join_series()
        assert time.perf_counter() - t0 < 2.0 and not run.series_running()
        with pytest.raises(engine.CancelledError):
            run.results()
    finally:
        run.close()
    # a pass that finishes in its thread gives what the synchronous pass gives
    opts = BakeOptions(weather=EPW, period="month:7", samples=16, texel_size=0.2, series_rays=8)
    got = []
    for threaded in (True, False):
        run = bake.BakeRun(bake.gather(bpy.context, opts), opts)
        try:
            run.start()
            run.wait()
            if threaded:
                assert run.start_series()
                while run.series_running():
                    time.sleep(0.01)
            report, _ = run.results()
            got.append(report["_series"]["w_m2"] if "_series" in report else
                       [c["monthly_kwh_m2"] for c in report["cells"]])
        finally:
            run.close()
    assert np.array_equal(np.asarray(got[0]), np.asarray(got[1]))


def test_a_weather_sky_is_kept_on_disk_between_sessions(tmp_path, monkeypatch):
    """A weather period's sky is written to the cache and read back by the
    next session's bake (bitwise the same results); a damaged cache file is
    built again and replaced; PVACC_CACHE_DIR="" keeps nothing."""
    import glob
    from conftest import open_fixture
    from pvacc.blender import bake
    cache = tmp_path / "cache"
    monkeypatch.setenv("PVACC_CACHE_DIR", str(cache))
    scene = open_fixture("well")
    p = scene.pvacc
    p.sky, p.weather_file, p.weather_period = 'weather', EPW, 'month:5'
    p.quality, p.samples, p.texel_size = 'samples', 32, 0.2

    def bake_fresh_session():
        bake.forget_weather_sky()          # a new session: nothing in memory
        assert bpy.ops.pvacc.bake() == {'FINISHED'}
        return [(r.irradiation_kwh_m2, r.acc_mean, r.acc_mean_stderr) for r in p.results]
    built = bake_fresh_session()
    (kept,) = glob.glob(str(cache / "weather-sky-*-month5-albedo*.bin"))
    written = os.path.getmtime(kept)
    assert bake_fresh_session() == built and os.path.getmtime(kept) == written   # read, not rewritten
    with open(kept, "r+b") as f:
        f.write(b"garbage")
    assert bake_fresh_session() == built
    with open(kept, "rb") as f:
        assert f.read(9) == b"PVACC-WEA"                                          # replaced
    monkeypatch.setenv("PVACC_CACHE_DIR", "")
    nothing = tmp_path / "none"
    assert bake_fresh_session() == built and not nothing.exists()
    bake.forget_weather_sky()
