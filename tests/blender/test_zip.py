"""The installable packages (tools/package_addon.py): the legacy add-on zip
installs, enables and bakes with the library next to it (Blender 3.x and
4.x's legacy add-ons); the extension zip installs through Blender's own
extension machinery (4.2+), enables, bakes, disables and uninstalls.  Each
runs in a fresh Blender with its own user folders (nothing of this suite's
registration leaks in), as `blender -b` or as the bpy module."""
import os
import subprocess
import sys

import bpy
import pytest

from conftest import FIXTURES, ROOT

sys.path.insert(0, os.path.join(ROOT, "tools"))
import package_addon  # noqa: E402

PRELUDE = r'''
import os, sys
import bpy
zip_path, blend = sys.argv[-2], sys.argv[-1]
bpy.ops.wm.open_mainfile(filepath=blend)

def done(code=0):
    sys.stdout.flush(); sys.stderr.flush()
    os._exit(code)   # also where bpy 4.5's exit handlers would deadlock

def bake(module):
    import importlib, re
    engine = importlib.import_module(module + ".core.engine")
    with engine.Context() as ctx:
        print("EMBREE", re.search(r"Embree (\d+\.\d+\.\d+)", engine.version()).group(1), ctx.embree_version())
    with open("/proc/self/maps") as f:
        print("MAPS", " ".join(sorted({l.split()[-1] for l in f if re.search(r"lib(pvacc_)?(embree|tbb)", l)})))
    s = bpy.context.scene
    s.pvacc.quality = 'samples'
    s.pvacc.samples = 16
    assert bpy.ops.pvacc.bake() == {'FINISHED'}
    print("LIBRARY", engine.library_path())
    print("RESULT", len(s.pvacc.results), s.pvacc.results[0].acc_mean)
'''

LEGACY = PRELUDE + r'''
import addon_utils
bpy.ops.preferences.addon_install(filepath=zip_path)
addon_utils.enable("pvacc", default_set=True)
bake("pvacc")
done()
'''

EXTENSION = PRELUDE + r'''
bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
module = "bl_ext.user_default.pvacc"
assert module in bpy.context.preferences.addons, list(bpy.context.preferences.addons.keys())
bake(module)
bpy.ops.preferences.addon_disable(module=module)
assert not hasattr(bpy.types.Scene, "pvacc"), "still registered after disable"
repos = bpy.context.preferences.extensions.repos
index = [r.module for r in repos].index("user_default")
folder = os.path.join(repos[index].directory, "pvacc")
assert os.path.isdir(folder), folder
bpy.ops.extensions.package_uninstall(repo_index=index, pkg_id="pvacc")
assert not os.path.exists(folder), "still installed after uninstall"
print("UNINSTALLED")
done()
'''


def run_fresh_blender(tmp_path, script, *args):
    path = tmp_path / "script.py"
    path.write_text(script)
    env = dict(os.environ, BLENDER_USER_SCRIPTS=str(tmp_path / "scripts"),
               BLENDER_USER_CONFIG=str(tmp_path / "config"),
               BLENDER_USER_RESOURCES=str(tmp_path / "resources"),
               BLENDER_USER_EXTENSIONS=str(tmp_path / "extensions"))
    env.pop("PVACC_LIBRARY", None)   # the packaged library, not the build's
    if bpy.app.binary_path:
        cmd = [bpy.app.binary_path, "-b", "--factory-startup", "--python-exit-code", "1",
               "-P", str(path), "--"]
    else:
        cmd = [sys.executable, str(path)]
    r = subprocess.run(cmd + [str(a) for a in args], capture_output=True, text=True, env=env,
                       timeout=300)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return r.stdout


def library():
    return os.environ.get("PVACC_LIBRARY") or os.path.join(ROOT, "build", "libpvacc.so")


def check_bake(out, tmp_path):
    lib = [l.split(None, 1)[1] for l in out.splitlines() if l.startswith("LIBRARY")][0]
    assert lib.startswith(str(tmp_path)), lib           # the copy inside the installed package
    # Its own Embree and TBB, the private copies next to it, whatever Blender bundles:
    # the device answers the exact version the library was compiled against.
    compiled, runtime = [l.split()[1:] for l in out.splitlines() if l.startswith("EMBREE")][0]
    maps = [l.split()[1:] for l in out.splitlines() if l.startswith("MAPS")][0]
    print("Blender's and ours:", " ".join(os.path.relpath(m, str(tmp_path)) if m.startswith(str(tmp_path))
                                          else m for m in maps))
    assert runtime == compiled, (runtime, compiled, maps)
    ours = [m for m in maps if m.startswith(str(tmp_path))]
    assert {os.path.dirname(m) for m in ours} == {os.path.dirname(lib)}, (ours, lib)
    assert {os.path.basename(m).split(".so")[0] for m in ours} >= {
        "libpvacc_embree" + compiled[0], "libpvacc_tbb"}, ours
    n, acc = [l for l in out.splitlines() if l.startswith("RESULT")][0].split()[1:]
    assert int(n) == 1 and abs(float(acc) - 0.1998) < 0.01


def test_legacy_zip_installs_and_bakes(tmp_path):
    z = package_addon.legacy_zip(library(), str(tmp_path / "pvacc-addon.zip"))
    check_bake(run_fresh_blender(tmp_path, LEGACY, z, os.path.join(FIXTURES, "well.blend")), tmp_path)


@pytest.mark.skipif(bpy.app.version < (4, 2, 0), reason="extensions exist from Blender 4.2")
def test_extension_installs_bakes_disables_and_uninstalls(tmp_path):
    z = package_addon.extension_zip(library(), str(tmp_path / package_addon.extension_name()))
    out = run_fresh_blender(tmp_path, EXTENSION, z, os.path.join(FIXTURES, "well.blend"))
    check_bake(out, tmp_path)
    assert "UNINSTALLED" in out
