"""Builds the two installable packages of the add-on, with the native library
inside (the one file that knows their layouts; tools/make_addon_zip.sh and the
tests call it):

- the legacy add-on zip (Blender 3.x, and 4.x's legacy add-ons): a folder
  pvacc/ with bl_info in __init__.py; Preferences > Add-ons > Install;
- the extension zip (Blender 4.2+): the package's files at the zip's root,
  blender_manifest.toml among them (platforms, permissions); Get Extensions >
  Install from Disk, or bpy.ops.extensions.package_install_files.

    /usr/bin/python3 tools/package_addon.py LIBRARY OUT_DIR
"""
import os
import sys
import tomllib
import zipfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SOURCE = os.path.join(ROOT, "addon", "pvacc")


def manifest():
    with open(os.path.join(SOURCE, "blender_manifest.toml"), "rb") as f:
        return tomllib.load(f)


def _files():
    """The package's sources, relative to it (core/ and blender/ included)."""
    out = []
    for base, dirs, files in os.walk(SOURCE):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for n in files:
            if n.endswith((".py", ".toml")):
                out.append(os.path.relpath(os.path.join(base, n), SOURCE))
    return sorted(out)


def legacy_zip(library, out):
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for name in _files():
            z.write(os.path.join(SOURCE, name), "pvacc/" + name)
        z.write(library, "pvacc/libpvacc.so")
    return out


def extension_zip(library, out):
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for name in _files():
            z.write(os.path.join(SOURCE, name), name)
        z.write(library, "libpvacc.so")
    return out


def extension_name():
    m = manifest()
    return "%s-%s-%s.zip" % (m["id"], m["version"], "_".join(p.replace("-", "_") for p in m["platforms"]))


def main(library, out_dir):
    os.makedirs(out_dir, exist_ok=True)
    print(legacy_zip(library, os.path.join(out_dir, "pvacc-addon.zip")))
    print(extension_zip(library, os.path.join(out_dir, extension_name())))


if __name__ == "__main__":
    main(*sys.argv[1:3])
