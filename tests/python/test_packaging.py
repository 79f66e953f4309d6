"""The native files the packages carry (tools/package_addon.py): the library
and private copies of its Embree and TBB, which need nothing from the system
but the C and C++ runtimes, and never name the sonames a Blender bundles."""
import os
import re
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "tools"))
import package_addon  # noqa: E402

# What every Linux x64 machine (and Blender's own binaries) relies on.
BASE_RUNTIME = re.compile(r"^(linux-vdso|ld-linux-x86-64|libc|libm|libdl|libpthread|librt|libstdc\+\+|libgcc_s)\.so")


def library():
    path = os.environ.get("PVACC_LIBRARY") or os.path.join(ROOT, "build", "libpvacc.so")
    if not os.path.isfile(path):
        pytest.skip("no built library at %s" % path)
    return path


def readelf_dynamic(path):
    return subprocess.run(["readelf", "-d", path], capture_output=True, text=True, check=True).stdout


def test_the_packaged_library_needs_only_the_base_runtime_and_its_own_copies(tmp_path):
    files = package_addon.native_files(library(), str(tmp_path))
    names = {name for _, name in files}
    embree = [n for n in names if n.startswith("libpvacc_embree")]
    assert len(embree) == 1 and "libpvacc_tbb.so.12" in names and "libpvacc.so" in names, names
    for path, name in files:
        if name.startswith("third_party/"):
            continue   # the copyright files
        dynamic = readelf_dynamic(path)
        needed = re.findall(r"\(NEEDED\)\s+Shared library: \[(.+?)\]", dynamic)
        # no soname a Blender bundles: every Embree and TBB is one of ours, by its private name
        assert not [n for n in needed if re.match(r"^lib(embree|tbb)", n)], (name, needed)
        assert "[$ORIGIN]" in dynamic, (name, "no RUNPATH $ORIGIN")
        if name != "libpvacc.so":
            assert "Library soname: [%s]" % name in dynamic, (name, dynamic)
    resolved = subprocess.run(["ldd", str(tmp_path / "libpvacc.so")], capture_output=True, text=True,
                              check=True).stdout
    outside = []
    for line in resolved.splitlines():
        m = re.match(r"\s*(\S+)(?: => (\S+))?", line)
        soname, where = m.group(1), m.group(2) or m.group(1)
        if not (where.startswith(str(tmp_path)) or BASE_RUNTIME.match(os.path.basename(soname))):
            outside.append(line.strip())
    assert not outside, outside


def test_a_library_without_embree_is_refused_by_name(tmp_path):
    stand_in = tmp_path / "libnot.so"
    subprocess.run(["cc", "-shared", "-fPIC", "-o", str(stand_in), "-x", "c", "-"], input="int f(void){return 0;}",
                   text=True, check=True)
    with pytest.raises(RuntimeError, match="libnot.so resolves no libembree"):
        package_addon.native_files(str(stand_in), str(tmp_path / "out"))
