"""Runs pytest inside Blender's Python (Debian's python3-pytest):

    blender -b --python-exit-code 1 -P tests/blender/pytest_in_blender.py [-- PYTEST ARGS]
"""
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
for p in ("/usr/lib/python3/dist-packages", os.path.join(ROOT, "addon")):
    if p not in sys.path:
        sys.path.append(p)

import pytest  # noqa: E402

args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
code = pytest.main(["-q", "-p", "no:cacheprovider", "--rootdir", HERE, HERE] + args)
sys.stdout.flush()
sys.exit(int(code))
