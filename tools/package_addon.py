"""Builds the two installable packages of the add-on, with the native library
inside (the one file that knows their layouts; tools/make_addon_zip.sh and the
tests call it):

- the legacy add-on zip (Blender 3.x, and 4.x's legacy add-ons): a folder
  pvacc/ with bl_info in __init__.py; Preferences > Add-ons > Install;
- the extension zip (Blender 4.2+): the package's files at the zip's root,
  blender_manifest.toml among them (platforms, permissions); Get Extensions >
  Install from Disk, or bpy.ops.extensions.package_install_files.

Both carry the library with private copies of the Embree and TBB it was linked
against (native_files): renamed sonames, so that inside a Blender that bundles
its own libembree4.so.4 and libtbb.so.12 (the official builds and bpy wheels)
the dynamic loader cannot hand ours Blender's copies, nor Blender ours.  The
packages then need no Embree installed on the user's machine either.  Needs
patchelf (tools/install_deps.sh installs it).

    /usr/bin/python3 tools/package_addon.py LIBRARY OUT_DIR
"""
import os
import re
import shutil
import subprocess
import sys
import tempfile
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


# The libraries a Blender may bundle under the same soname as ours.
PRIVATE = re.compile(r"^lib(embree[34]?|tbb)\.so\.\d+$")
PRIVATE_PREFIX = "libpvacc_"


def _run(*cmd):
    return subprocess.run(cmd, capture_output=True, text=True, check=True).stdout


def _patchelf():
    tool = shutil.which("patchelf")
    if not tool:
        raise RuntimeError("packaging needs patchelf to give the bundled Embree and TBB private "
                           "sonames: apt-get install patchelf (tools/install_deps.sh does)")
    return tool


def _resolved(library):
    """soname -> file for every library the dynamic loader gives `library`."""
    out = {}
    for line in _run("ldd", library).splitlines():
        m = re.match(r"\s*(\S+) => (/\S+)", line)
        if m:
            out[m.group(1)] = m.group(2)
    return out


def _copyright(path):
    """The Debian copyright file of the package that installed `path`, if any."""
    try:
        package = _run("dpkg-query", "-S", os.path.realpath(path)).split(":")[0]
    except (OSError, subprocess.CalledProcessError):
        return None
    doc = "/usr/share/doc/%s/copyright" % package
    return (doc, package) if os.path.isfile(doc) else None


def native_files(library, staging):
    """[(file, name in the package)]: libpvacc.so and private copies of the
    Embree and TBB it resolves to, as libpvacc_embree3.so.3 etc. (soname set,
    every NEEDED entry renamed, RUNPATH $ORIGIN), with their copyright files."""
    patchelf = _patchelf()
    deps = _resolved(library)
    renames = {soname: PRIVATE_PREFIX + soname[3:] for soname in deps if PRIVATE.match(soname)}
    if not any(n.startswith("libembree") for n in renames):
        raise RuntimeError("%s resolves no libembree (ldd): not a pvacc library built against Embree"
                           % library)
    files = [(os.path.join(staging, "libpvacc.so"), "libpvacc.so")]
    shutil.copyfile(library, files[0][0])
    for soname, private in sorted(renames.items()):
        path = os.path.join(staging, private)
        shutil.copyfile(deps[soname], path)
        _run(patchelf, "--set-soname", private, path)
        files.append((path, private))
        notice = _copyright(deps[soname])
        if notice:
            files.append((notice[0], "third_party/%s.copyright" % notice[1]))
    for path, _ in files:
        if not path.startswith(staging):
            continue
        needed = _run(patchelf, "--print-needed", path).split()
        for old in needed:
            if old in renames:
                _run(patchelf, "--replace-needed", old, renames[old], path)
        _run(patchelf, "--set-rpath", "$ORIGIN", path)
    return files


def _write(library, out, prefix, bundle):
    with tempfile.TemporaryDirectory() as staging, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for name in _files():
            z.write(os.path.join(SOURCE, name), prefix + name)
        native = native_files(library, staging) if bundle else [(library, "libpvacc.so")]
        for path, name in native:
            z.write(path, prefix + name)
    return out


def legacy_zip(library, out, bundle=True):
    return _write(library, out, "pvacc/", bundle)


def extension_zip(library, out, bundle=True):
    return _write(library, out, "", bundle)


def extension_name():
    m = manifest()
    return "%s-%s-%s.zip" % (m["id"], m["version"], "_".join(p.replace("-", "_") for p in m["platforms"]))


def main(library, out_dir):
    os.makedirs(out_dir, exist_ok=True)
    print(legacy_zip(library, os.path.join(out_dir, "pvacc-addon.zip")))
    print(extension_zip(library, os.path.join(out_dir, extension_name())))


if __name__ == "__main__":
    main(*sys.argv[1:3])
