import os
import subprocess
import sys

import bpy
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
FIXTURES = os.path.join(ROOT, "blend_fixtures")
CLI = os.path.join(ROOT, "addon", "pvacc", "cli.py")
for _p in (os.path.join(ROOT, "addon"), os.path.join(ROOT, "bench")):
    if _p not in sys.path:
        sys.path.append(_p)

import pvacc  # noqa: E402


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "once: the same code path under every Blender (argument parsing, the library's numerics "
        "through the add-on): run under Debian's Blender (tests/blender/run.sh), left out of the bpy wheels' runs "
        "(tools/run_bpy_tests.sh) unless PVACC_BPY_ALL=1")


def once_except(cases, keep):
    """Parametrised cases, each marked `once` except those at the indices in
    keep: those few run under every Blender, the process and its exit status
    being what differs between them."""
    return [c if i in keep else pytest.param(*c, marks=pytest.mark.once) for i, c in enumerate(cases)]


@pytest.fixture(scope="session", autouse=True)
def weather_sky_cache(tmp_path_factory):
    """The weather skies the tests build are kept in a cache of this session
    (it and the CLI runs it starts share it), not in the user's ~/.cache."""
    old = os.environ.get("PVACC_CACHE_DIR")
    os.environ["PVACC_CACHE_DIR"] = str(tmp_path_factory.mktemp("pvacc_cache"))
    yield os.environ["PVACC_CACHE_DIR"]
    if old is None:
        os.environ.pop("PVACC_CACHE_DIR", None)
    else:
        os.environ["PVACC_CACHE_DIR"] = old


@pytest.fixture(scope="session", autouse=True)
def addon():
    if not hasattr(bpy.types.Scene, "pvacc"):
        pvacc.register()
    yield pvacc


def open_fixture(name):
    bpy.ops.wm.open_mainfile(filepath=os.path.join(FIXTURES, name + ".blend"))
    return bpy.context.scene


@pytest.fixture
def empty_scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if not hasattr(bpy.types.Scene, "pvacc"):
        pvacc.register()
    return bpy.context.scene


def run_cli(blend, *args, timeout=300, env=None):
    if bpy.app.binary_path:
        cmd = [bpy.app.binary_path, "-b", blend, "--factory-startup", "--python-exit-code", "1",
               "-P", CLI, "--"] + [str(a) for a in args]
    else:   # Blender as a Python module
        cmd = [sys.executable, CLI, blend, "--"] + [str(a) for a in args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                          env=None if env is None else dict(os.environ, **env))
