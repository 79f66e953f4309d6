"""One version everywhere: the extension manifest (addon/pvacc/
blender_manifest.toml) is the source; bl_info, the C header and CMake must
agree with it, and the packages are named after it."""
import ast
import os
import re
import sys
import tomllib

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "tools"))
import package_addon  # noqa: E402


def bl_info():
    tree = ast.parse(open(os.path.join(ROOT, "addon", "pvacc", "__init__.py")).read())
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "bl_info":
            return ast.literal_eval(node.value)
    raise AssertionError("no bl_info")


def test_versions_agree_with_the_manifest():
    with open(os.path.join(ROOT, "addon", "pvacc", "blender_manifest.toml"), "rb") as f:
        manifest = tomllib.load(f)
    version = tuple(int(x) for x in manifest["version"].split("."))
    assert tuple(bl_info()["version"]) == version
    header = open(os.path.join(ROOT, "include", "pvacc.h")).read()
    c = tuple(int(re.search(r"#define PVACC_VERSION_%s (\d+)" % k, header).group(1))
              for k in ("MAJOR", "MINOR", "PATCH"))
    assert c == version
    cmake = re.search(r"project\(pvacc VERSION ([0-9.]+)", open(os.path.join(ROOT, "CMakeLists.txt")).read())
    assert cmake.group(1) == manifest["version"]
    assert package_addon.extension_name() == "pvacc-%s-linux_x64.zip" % manifest["version"]
    # extensions start at 4.2; the legacy add-on at the oldest Blender it is tested on
    assert manifest["blender_version_min"] == "4.2.0"
    assert tuple(bl_info()["blender"]) == (3, 4, 0)
    assert manifest["platforms"] == ["linux-x64"] and "files" in manifest["permissions"]


def test_both_zips_carry_the_electrical_package(tmp_path):
    import zipfile
    lib = tmp_path / "libpvacc.so"
    lib.write_bytes(b"\x7fELF stand-in")
    wanted = {"electrical/__init__.py", "electrical/__main__.py", "electrical/native.py"}
    assert wanted <= set(package_addon._files())
    legacy = zipfile.ZipFile(package_addon.legacy_zip(str(lib), str(tmp_path / "pvacc-addon.zip"), bundle=False)).namelist()
    ext = zipfile.ZipFile(package_addon.extension_zip(str(lib), str(tmp_path / package_addon.extension_name()),
                                                bundle=False)).namelist()
    assert {"pvacc/" + n for n in wanted} <= set(legacy)
    assert wanted <= set(ext)
