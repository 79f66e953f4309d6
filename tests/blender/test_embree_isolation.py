"""Blender links its own Embree (Embree 4 in 4.x: the same rtc* names as our
Embree 3, other signatures).  Inside this Blender process: the library binds
its rtc* calls to its own Embree (the runtime device reports the version it
was compiled against, or, where both are Embree 4 under one soname, the one
shared copy of the same major version), exports nothing but pvacc_*, and a
bake next to Blender's Embree gives the closed-form answer."""
import ctypes
import os
import re
import subprocess
import sys

import bpy
import pytest

from pvacc.core import engine

from conftest import ROOT

sys.path.insert(0, os.path.join(ROOT, "tools"))
import package_addon  # noqa: E402


def loaded_embrees():
    with open("/proc/self/maps") as f:
        return sorted({os.path.basename(line.split()[-1]) for line in f
                       if re.search(r"libembree[34]?\.so", line)})


def test_the_library_answers_with_its_own_embree():
    compiled = re.search(r"Embree (\d+\.\d+\.\d+)", engine.version()).group(1)
    with engine.Context() as ctx:
        runtime = ctx.embree_version()
    print("Blender %s, loaded: %s; pvacc built against Embree %s, its device answers %s"
          % (bpy.app.version_string, ", ".join(loaded_embrees()), compiled, runtime))
    ours, answer = [int(x) for x in compiled.split(".")[:2]], [int(x) for x in runtime.split(".")[:2]]
    assert answer[0] == ours[0]  # never another major version: another ABI
    if answer != ours:
        # Built against the system's Embree 4 inside a Blender that bundles its own
        # libembree4.so.4 (Debian 13 and a bpy 5.x wheel): the same soname, so the
        # dynamic loader shares the one copy already loaded (RTLD_DEEPBIND orders
        # symbol lookup, not which file a soname loads).  Embree keeps its ABI
        # within a major version; a newer minor version runs what an older one
        # was compiled for.
        assert answer[1] > ours[1] and len(loaded_embrees()) == 1, (runtime, compiled, loaded_embrees())


def test_the_library_exports_only_its_api():
    path = engine.library_path()
    try:
        out = subprocess.run(["nm", "-D", "--defined-only", path], capture_output=True, text=True,
                             check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("nm (binutils) not installed")
    names = [line.split()[-1] for line in out.splitlines() if line.strip()]
    assert names and all(n.startswith("pvacc_") for n in names), [n for n in names if not n.startswith("pvacc_")]


def _embree4_in_this_process():
    with open("/proc/self/maps") as f:
        paths = {line.split()[-1] for line in f if "libembree4.so" in line}
    return sorted(paths)[0] if paths else None


CONTEXT_PROBE = r'''
import ctypes, os, sys
mode = ctypes.RTLD_LOCAL | (os.RTLD_DEEPBIND if sys.argv[2] == "deepbind" else 0)
lib = ctypes.CDLL(sys.argv[1], mode=mode)
lib.pvacc_context_embree_version.restype = ctypes.c_char_p
h = ctypes.c_void_p()
status = lib.pvacc_context_create(ctypes.byref(h))
print(status, lib.pvacc_context_embree_version(h).decode() if status == 0 else "-")
'''


@pytest.mark.skipif(_embree4_in_this_process() is None, reason="no Embree 4 in this Blender")
def test_a_global_embree4_is_refused_without_deepbind_and_avoided_with_it(tmp_path):
    """What the Blender 4.x application does (its executable needs Embree 4,
    so Embree 4's rtc* are in the global scope), with this Blender's own
    libembree4 preloaded: without RTLD_DEEPBIND our rtc* calls would bind to
    it, which the library's version check refuses; the add-on's way of loading
    (RTLD_DEEPBIND) binds them to our Embree."""
    embree4 = _embree4_in_this_process()
    env = dict(os.environ, LD_PRELOAD=embree4)
    answers = {}
    for mode in ("plain", "deepbind"):
        r = subprocess.run([sys.executable, "-c", CONTEXT_PROBE, engine.library_path(), mode],
                           capture_output=True, text=True, env=env, timeout=60)
        assert r.returncode == 0, r.stderr
        answers[mode] = r.stdout.split()
    print("with %s in the global scope: plain dlopen -> status %s, RTLD_DEEPBIND -> status %s, Embree %s"
          % (os.path.basename(embree4), answers["plain"][0], answers["deepbind"][0], answers["deepbind"][1]))
    ours = re.search(r"Embree (\d+)", engine.version()).group(1)
    if ours == "4":
        # Built against Embree 4 itself (Debian 13): the global one has the same
        # ABI, so either binding gives a working device of the same major version.
        assert answers["plain"][0] == "0" and answers["plain"][1].split(".")[0] == "4"
    else:
        assert answers["plain"][0] == str(engine.ERROR_EMBREE)
    assert answers["deepbind"][0] == "0"
    assert answers["deepbind"][1].split(".")[0] == ours


def test_the_packaged_library_keeps_its_own_embree_and_tbb(tmp_path):
    """The library as both zips carry it (tools/package_addon.py), loaded the
    add-on's way into this Blender, whose own Embree and TBB (if it bundles
    them, under the sonames ours were linked with) are already in the process:
    the private copies next to it are the ones it runs on, and its device
    answers the exact Embree version it was compiled against."""
    package_addon.native_files(engine.library_path(), str(tmp_path))
    lib = ctypes.CDLL(str(tmp_path / "libpvacc.so"), mode=ctypes.RTLD_LOCAL | getattr(os, "RTLD_DEEPBIND", 0))
    lib.pvacc_context_embree_version.restype = ctypes.c_char_p
    lib.pvacc_context_create.argtypes = [ctypes.POINTER(ctypes.c_void_p)]
    lib.pvacc_context_destroy.argtypes = [ctypes.c_void_p]
    h = ctypes.c_void_p()
    assert lib.pvacc_context_create(ctypes.byref(h)) == 0
    runtime = lib.pvacc_context_embree_version(h).decode()
    lib.pvacc_context_destroy(h)
    with open("/proc/self/maps") as f:
        mapped = {line.split()[-1] for line in f if re.search(r"lib(pvacc_)?(embree|tbb)", line)}
    ours = sorted(os.path.basename(m) for m in mapped if m.startswith(str(tmp_path)))
    print("Blender %s: %s; the packaged library's: %s, Embree %s"
          % (bpy.app.version_string, ", ".join(sorted(m for m in mapped if not m.startswith(str(tmp_path)))),
             ", ".join(ours), runtime))
    compiled = re.search(r"Embree (\d+\.\d+\.\d+)", engine.version()).group(1)
    assert runtime == compiled
    assert [o.split(".so")[0] for o in ours] == ["libpvacc_embree" + compiled[0], "libpvacc_tbb"], ours
