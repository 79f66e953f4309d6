"""Runs the Blender suite with pytest, inside Blender's Python (Debian's
python3-pytest) or with Blender as a Python module (a `bpy` wheel in a venv
that has pytest):

    blender -b --python-exit-code 1 -P tests/blender/pytest_in_blender.py [-- PYTEST ARGS]
    VENV/bin/python tests/blender/pytest_in_blender.py [-- PYTEST ARGS]
"""
import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
AS_MODULE = not bpy.app.binary_path
# Blender's own Python has no pytest: Debian's is borrowed (a venv has its own)
for p in ([] if AS_MODULE else ["/usr/lib/python3/dist-packages"]) + [os.path.join(ROOT, "addon")]:
    if p not in sys.path:
        sys.path.append(p)

import pytest  # noqa: E402

args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
code = pytest.main(["-q", "-p", "no:cacheprovider", "--rootdir", HERE, HERE] + args)
sys.stdout.flush()
sys.stderr.flush()
if AS_MODULE:
    os._exit(int(code))   # bpy 4.5's exit handlers can deadlock (a thread joined at exit)
sys.exit(int(code))
