"""Bad input through the headless CLI and the bake operator (issue 11): one
case per class - integers the library would wrap, every option's edges, UVs
outside the image, outputs that cannot be written, a bake too large for the
memory, objects that would drop out silently, misleading messages.

Every refused case asserts the one-line message and exit status, that no
point was traced (no progress line: it failed before the work), that no
traceback was printed, and that the .blend and the earlier outputs are byte
for byte as they were.  The time to fail is printed."""
import hashlib
import json
import os
import re
import shutil
import time

import bpy
import numpy as np
import pytest

from conftest import FIXTURES, once_except, open_fixture, run_cli
from test_extremes import add_plate, run_points
from pvacc.core.options import BakeOptions

WELL = os.path.join(FIXTURES, "well.blend")


def digest(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def tree(folder):
    out = {}
    for base, _, files in os.walk(folder):
        for name in files:
            p = os.path.join(base, name)
            out[os.path.relpath(p, folder)] = digest(p)
    return out


def earlier_outputs(tmp_path):
    """An output folder as an earlier bake left it."""
    out = tmp_path / "out"
    (out / "images").mkdir(parents=True)
    (out / "report.json").write_text('{"earlier": true}')
    (out / "images" / "WellCell_UVMap_acc.exr").write_bytes(b"earlier exr")
    (out / "images" / "legend.png").write_bytes(b"earlier png")
    return out


def refused(tmp_path, blend, args, message, env=None, outputs=True):
    """Runs the CLI and checks everything a refused bake must do; returns stderr."""
    out = earlier_outputs(tmp_path)
    before_blend, before_out = digest(blend), tree(out)
    extra = ["--json", out / "report.json", "--images", out / "images"] if outputs else []
    t0 = time.monotonic()
    r = run_cli(blend, *args, *extra, env=env)
    seconds = time.monotonic() - t0
    errors = [line for line in r.stderr.splitlines() if line.startswith("pvacc: error:")]
    print("%-60s %5.2f s  %s" % (" ".join(map(str, args))[:60], seconds, errors[:1]))
    assert r.returncode == 1, r.stdout[-1500:] + r.stderr[-1500:]
    assert len(errors) == 1, r.stderr
    assert re.search(message, errors[0]), errors[0]
    assert "Traceback" not in r.stderr + r.stdout
    assert " points (" not in r.stdout, "failed after tracing had started"
    assert digest(blend) == before_blend
    assert tree(out) == before_out          # earlier outputs byte-identical, no temporary files
    return errors[0]


# ---------------------------------------------------------------- options

OPTION_CASES = [
    # integers the library holds in 32 or 64 bits: refused with the bound, never wrapped
    (["--samples", "4294967295"], r"samples 4294967295: must be an integer in 0\.\.1073741824"),
    (["--samples", str(2 ** 30 + 1)], r"samples 1073741825: must be an integer in 0\.\.1073741824"),
    (["--samples", "1000000000000"], r"samples 1000000000000: must be an integer"),
    (["--samples", "0"], r"--samples 0: must be >= 1 \(leave it out for a quality preset\)"),
    (["--samples", "-5"], r"--samples -5: must be >= 1"),
    (["--samples", "12x"], r"argument --samples: invalid int value: '12x'"),
    (["--margin", str(2 ** 32 + 1)], r"margin 4294967297: must be an integer in 0\.\.4096"),
    (["--margin", "-1"], r"margin -1: must be an integer in 0\.\.4096"),
    (["--seed", str(2 ** 64)], r"seed 18446744073709551616: must be an integer in 0\.\.18446744073709551615"),
    (["--seed", "-1"], r"seed -1: must be an integer in 0\.\."),
    (["--threads", "5000"], r"threads 5000: must be an integer in 0\.\.1024"),
    (["--threads", "-2"], r"threads -2: must be an integer in 0\.\.1024"),
    (["--max-image-side", "0"], r"max image side 0: must be an integer in 8\.\.65536"),
    (["--max-image-side", "70000"], r"max image side 70000: must be an integer in 8\.\.65536"),
    # reals
    (["--sun-beam", "-1"], r"--sun-beam -1\.0: must be a finite ratio > 0"),
    (["--sun-beam", "nan"], r"--sun-beam nan: must be a finite ratio > 0"),
    (["--sun-beam", "inf"], r"--sun-beam inf: must be a finite ratio > 0"),
    (["--texel-size", "0"], r"texel size 0\.0: must be a positive length in metres"),
    (["--texel-size", "-0.1"], r"texel size -0\.1: must be a positive length"),
    (["--texel-size", "nan"], r"texel size nan: must be a positive length"),
    (["--target-stderr", "nan"], r"target stderr nan: must be a finite number >= 0"),
    (["--target-stderr", "-1"], r"target stderr -1\.0: must be a finite number >= 0"),
    (["--albedo", "nan"], r"albedo nan: must be in \[0, 1\]"),
    (["--albedo", "-0.1"], r"albedo -0\.1: must be in \[0, 1\]"),
    (["--sky", "cie:5", "--sun-altitude", "91"], r"sun altitude 91\.0: must be in \[0, 90\] degrees"),
    (["--sky", "cie:5", "--sun-altitude", "nan"], r"sun altitude nan: must be in \[0, 90\]"),
    (["--sun-azimuth", "inf"], r"sun azimuth inf: must be a finite angle"),
    (["--sky", "cie:0"], r"the CIE type must be an integer 1\.\.15"),
    (["--quality", "ultra"], r"argument --quality: invalid choice: 'ultra'"),
    (["--sampler", "best"], r"argument --sampler: invalid choice: 'best'"),
    (["--uv-map", "Nope"], r"object 'WellCell' has PV faces but no UV map named 'Nope'"),
    (["--exclude", "Nope"], r"--exclude: no object named 'Nope'"),
]


# under every Blender: a 64-bit integer, a real, a choice, a name looked up in the scene
OPTION_KEEP = {8, 19, 28, 30}


@pytest.mark.parametrize("args, message", once_except(OPTION_CASES, OPTION_KEEP),
                         ids=[" ".join(a) for a, _ in OPTION_CASES])
def test_options_out_of_range_are_refused_before_any_work(tmp_path, args, message):
    refused(tmp_path, WELL, args + ["--samples", "8"] if "--samples" not in args and
            "--quality" not in args else args, message)


# ---------------------------------------------------------------- outputs

def test_outputs_that_cannot_be_written_are_refused_before_the_bake(tmp_path):
    out = earlier_outputs(tmp_path)
    cases = [
        (["--images", out / "report.json"], r"--images .*report\.json: is a file, not a folder"),
        (["--json", out / "images"], r"--json .*images: is a folder, not a file"),
        (["--json", out / "report.json" / "r.json"], r"--json .*: .*report\.json is a file, not a folder"),
        (["--json", "/proc/pvacc-denied/r.json"], r"--json /proc/pvacc-denied/r\.json: cannot create the folder"),
        (["--images", "/proc/pvacc-denied/images"], r"--images /proc/pvacc-denied/images: cannot create"),
    ]
    for args, message in cases:
        shutil.rmtree(tmp_path / "out")
        refused(tmp_path, WELL, ["--samples", "8"] + args, message, outputs=False)


def test_a_good_bake_replaces_the_earlier_outputs(tmp_path):
    out = earlier_outputs(tmp_path)
    r = run_cli(WELL, "--samples", "8", "--json", out / "report.json", "--images", out / "images")
    assert r.returncode == 0, r.stderr
    assert "earlier" not in json.loads((out / "report.json").read_text())
    assert (out / "images" / "WellCell_UVMap_acc.exr").read_bytes() != b"earlier exr"
    assert not [n for n in os.listdir(out / "images") if n.startswith(".pvacc-")]


# ---------------------------------------------------------------- memory

def test_a_bake_too_large_for_the_memory_is_refused_with_a_texel_size_that_fits(tmp_path):
    limit = {"PVACC_MEMORY_LIMIT": "50e6"}
    err = refused(tmp_path, WELL, ["--samples", "4", "--texel-size", "0.001"],
                  r"object 'WellCell': baking it at texel size 0\.001 m \(1 million texels\) needs about "
                  r"1\.\d GB of memory and 50 MB is available; a texel size of [0-9.e-]+ m or more fits",
                  env=limit)
    fits = re.search(r"a texel size of ([0-9.e-]+) m or more fits", err).group(1)
    r = run_cli(WELL, "--samples", "4", "--texel-size", fits, env=limit)
    assert r.returncode == 0, r.stderr


def test_an_image_above_the_limit_names_the_texel_size_that_fits(tmp_path):
    err = refused(tmp_path, WELL, ["--samples", "4", "--texel-size", "1e-5", "--max-image-side", "65536"],
                  r"object 'WellCell': texel size 1e-05 m needs a 100000x100000 image for UV map 'UVMap' "
                  r"\(limit 65536x65536, --max-image-side\); a texel size of 1\.53e-05 m or more fits")
    assert err


# ---------------------------------------------------------------- scenes

def _save(tmp_path, name):
    path = str(tmp_path / (name + ".blend"))
    bpy.ops.wm.save_as_mainfile(filepath=path, copy=True)
    return path


def _well_cell():
    open_fixture("well")
    return bpy.data.objects["WellCell"].data


def _shift_uvs(me, du, scale=1.0):
    layer = me.uv_layers["UVMap"]
    uv = np.empty(len(me.loops) * 2, np.float32)
    layer.data.foreach_get("uv", uv)
    uv = uv.reshape(-1, 2)
    uv[:, 0] = uv[:, 0] * scale + du
    layer.data.foreach_set("uv", uv.ravel())
    me.update()


def _retype_cells(me, data_type, domain):
    values = np.empty(len(me.polygons), np.int32)
    me.attributes["pv_cell"].data.foreach_get("value", values)
    me.attributes.remove(me.attributes["pv_cell"])
    me.attributes.new("pv_cell", data_type, domain)


def _set_vertex(me, index, co):
    arr = np.empty(len(me.vertices) * 3, np.float32)
    me.vertices.foreach_get("co", arr)
    arr[3 * index:3 * index + 3] = co
    me.vertices.foreach_set("co", arr)
    me.update()


SCENE_CASES = {
    "UVs in the tile u 2..3": (lambda me: _shift_uvs(me, 2.0),
                               r"object 'WellCell': UV map 'UVMap' puts 100 % of PV face \d+ outside the "
                               r"0\.\.1 UV square \(the PV faces' UVs span u 2\.\.3, v 0\.\.1\); move them "
                               r"inside it \(UDIM tiles are not baked\)"),
    "UVs spanning -1..2": (lambda me: _shift_uvs(me, -1.0, 3.0), r"UVs span u -1\.\.2, v 0\.\.1"),
    "pv_cell as FLOAT": (lambda me: _retype_cells(me, 'FLOAT', 'FACE'),
                         r"no PV faces: .*; object 'WellCell': not PV: its 'pv_cell' attribute is FLOAT "
                         r"on the FACE domain; PV cells are an INT attribute on faces"),
    "pv_cell as BOOLEAN": (lambda me: _retype_cells(me, 'BOOLEAN', 'FACE'), r"'pv_cell' attribute is BOOLEAN"),
    "pv_cell on points": (lambda me: _retype_cells(me, 'INT', 'POINT'),
                          r"'pv_cell' attribute is INT on the POINT domain"),
    "an Inf vertex": (lambda me: _set_vertex(me, 0, (np.inf, 0.0, 0.0)),
                      r"object 'WellCell': vertex 0 is not finite \(inf, 0, 0\)"),
    "a vertex at 3e38": (lambda me: _set_vertex(me, 0, (3e38, 0.0, 0.0)),
                         r"object 'WellCell': texel size 0\.015625 m needs a 7\.84e\+20x7\.84e\+20 image .*"
                         r"the PV faces cover 1\.5e\+38 m2 \(vertices up to 3e\+38 m from the origin\)"),
    "Solidify on the PV object": (
        lambda me: bpy.data.objects["WellCell"].modifiers.new("Solidify", 'SOLIDIFY'),
        r"object 'WellCell': overlapping UVs .*face numbers are those of the mesh after its modifiers: "
        r"Solidify\); modifiers that copy faces .* copy their UVs too"),
}


@pytest.mark.parametrize("case", sorted(SCENE_CASES))
def test_bad_scenes_are_refused_with_the_object_and_the_reason(tmp_path, case):
    setup, message = SCENE_CASES[case]
    setup(_well_cell())
    refused(tmp_path, _save(tmp_path, "bad"), ["--samples", "8"], message)


# ------------------------------------------ nothing drops out silently

def test_pv_object_hidden_in_the_viewport_is_baked():
    open_fixture("well")
    second = add_plate("SecondPV", 0.5, 2.0, cell=1, centre=(3.0, 0.0))
    second.hide_set(True)
    report, _, _ = run_points(BakeOptions(samples=16, texel_size=0.05))
    assert {c["object"] for c in report["cells"]} == {"WellCell", "SecondPV"}
    assert report["modelled"]["objects_hidden"] == []


def test_pv_object_disabled_in_renders_is_named():
    open_fixture("well")
    add_plate("SecondPV", 0.5, 2.0, cell=1, centre=(3.0, 0.0)).hide_render = True
    report, _, _ = run_points(BakeOptions(samples=16, texel_size=0.05))
    assert {c["object"] for c in report["cells"]} == {"WellCell"}
    assert "object 'SecondPV': not baked: disabled in renders" in report["modelled"]["notes"]


def test_wrong_attribute_next_to_a_good_one_is_named():
    open_fixture("well")
    ob = add_plate("FloatPV", 0.5, 2.0, cell=1, centre=(3.0, 0.0))
    _retype_cells(ob.data, 'FLOAT', 'FACE')
    report, _, _ = run_points(BakeOptions(samples=16, texel_size=0.05))
    assert {c["object"] for c in report["cells"]} == {"WellCell"}
    assert any(n.startswith("object 'FloatPV': not PV: its 'pv_cell' attribute is FLOAT")
               for n in report["modelled"]["notes"]), report["modelled"]["notes"]
    assert "FloatPV" in report["modelled"]["objects_included"]   # it still occludes


def test_render_only_modifier_on_an_occluder_counts():
    """An Array enabled for render but not the viewport: four lids, not one."""
    open_fixture("well")
    lid = add_plate("Lid", 0.3, 1.0, centre=(0.2, 0.5))
    arr = lid.modifiers.new("Array", 'ARRAY')
    arr.count, arr.relative_offset_displace = 4, (1.0, 0.0, 0.0)
    arr.show_viewport = False
    bpy.context.view_layer.update()
    report, _, _ = run_points(BakeOptions(samples=16, texel_size=0.05))
    open_fixture("well")
    add_plate("Lid", 0.3, 1.0, centre=(0.2, 0.5))
    one, _, _ = run_points(BakeOptions(samples=16, texel_size=0.05))
    extra = report["modelled"]["scene"]["world_triangle_count"] - one["modelled"]["scene"]["world_triangle_count"]
    assert extra == 3 * 2
    assert report["cells"][0]["acc_mean"] < one["cells"][0]["acc_mean"]


def test_pv_faces_on_instances_are_named():
    open_fixture("well")
    pv = add_plate("InstancedPV", 0.3, 2.0, cell=1, centre=(3.0, 0.0))
    coll = bpy.data.collections.new("PV parts")
    coll.objects.link(pv)
    bpy.context.scene.collection.objects.unlink(pv)
    holder = bpy.data.objects.new("Holder", None)
    holder.instance_type, holder.instance_collection = 'COLLECTION', coll
    bpy.context.scene.collection.objects.link(holder)
    bpy.context.view_layer.update()
    report, _, _ = run_points(BakeOptions(samples=16, texel_size=0.05))
    assert {c["object"] for c in report["cells"]} == {"WellCell"}
    assert any("object 'InstancedPV' instanced by 'Holder': PV faces of instances are not baked" in n
               for n in report["modelled"]["notes"]), report["modelled"]["notes"]


def test_notes_are_printed_by_the_cli(tmp_path):
    open_fixture("well")
    add_plate("SecondPV", 0.5, 2.0, cell=1, centre=(3.0, 0.0)).hide_render = True
    r = run_cli(_save(tmp_path, "notes"), "--samples", "8")
    assert r.returncode == 0, r.stderr
    assert "pvacc: note: object 'SecondPV': not baked: disabled in renders" in r.stdout


# ------------------------------------------------------ through the operator

def test_operator_reports_the_same_one_line_and_keeps_earlier_results(monkeypatch):
    scene = open_fixture("well")
    scene.pvacc.quality = 'samples'
    scene.pvacc.samples = 8
    assert bpy.ops.pvacc.bake() == {'FINISHED'}
    img = bpy.data.images["PVACC WellCell UVMap Acc"]
    before = np.empty(len(img.pixels), np.float32)
    img.pixels.foreach_get(before)
    rows = [(r.object, r.cell, r.acc_mean) for r in scene.pvacc.results]
    scene.pvacc.texel_size = 0.0005
    monkeypatch.setenv("PVACC_MEMORY_LIMIT", "20e6")
    with pytest.raises(RuntimeError, match=r"object 'WellCell': baking it at texel size 0\.0005 m .* "
                                           r"and 20 MB is available; a texel size of .* m or more fits"):
        bpy.ops.pvacc.bake()
    after = np.empty(len(img.pixels), np.float32)
    bpy.data.images["PVACC WellCell UVMap Acc"].pixels.foreach_get(after)
    assert np.array_equal(before, after)
    assert [(r.object, r.cell, r.acc_mean) for r in scene.pvacc.results] == rows
