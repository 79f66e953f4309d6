"""The installable zip layout: the add-on installs and bakes with the library next to it."""
import os
import subprocess
import zipfile

import bpy

from conftest import FIXTURES, ROOT

SCRIPT = r'''
import bpy, addon_utils, sys
bpy.ops.preferences.addon_install(filepath=sys.argv[-1])
addon_utils.enable("pvacc", default_set=True)
from pvacc import engine
assert engine.library_path().startswith(bpy.utils.user_resource('SCRIPTS')), engine.library_path()
s = bpy.context.scene
s.pvacc.quality = 'samples'
s.pvacc.samples = 16
assert bpy.ops.pvacc.bake() == {'FINISHED'}
print("RESULT", len(s.pvacc.results), s.pvacc.results[0].acc_mean)
'''


def test_zip_installs_and_bakes(tmp_path):
    lib = os.environ.get("PVACC_LIBRARY") or os.path.join(ROOT, "build", "libpvacc.so")
    z = tmp_path / "pvacc-addon.zip"
    src = os.path.join(ROOT, "addon", "pvacc")
    with zipfile.ZipFile(z, "w") as f:
        for name in os.listdir(src):
            if name.endswith((".py", ".toml")):
                f.write(os.path.join(src, name), "pvacc/" + name)
        f.write(lib, "pvacc/libpvacc.so")
    script = tmp_path / "install.py"
    script.write_text(SCRIPT)
    env = dict(os.environ, BLENDER_USER_SCRIPTS=str(tmp_path / "scripts"),
               BLENDER_USER_CONFIG=str(tmp_path / "config"))
    env.pop("PVACC_LIBRARY", None)
    r = subprocess.run([bpy.app.binary_path, "-b", os.path.join(FIXTURES, "well.blend"),
                        "--python-exit-code", "1", "-P", str(script), "--", str(z)],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    line = [l for l in r.stdout.splitlines() if l.startswith("RESULT")][0]
    n, acc = line.split()[1:]
    assert int(n) == 1 and abs(float(acc) - 0.1998) < 0.01
