#!/usr/bin/env bash
# Builds the installable add-on zip: dist/pvacc-addon.zip = pvacc/ (addon/pvacc with
# libpvacc.so inside).  Install: Edit > Preferences > Add-ons > Install... (Blender 3.x/4.x
# legacy add-on, bl_info), or as an extension from disk (4.2+, blender_manifest.toml).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${PVACC_BUILD_DIR:-$root/build}
"$root/tools/build.sh"
stage=$(mktemp -d)
trap 'rm -rf "$stage"' EXIT
mkdir -p "$stage/pvacc" "$root/dist"
cp "$root"/addon/pvacc/*.py "$root/addon/pvacc/blender_manifest.toml" "$stage/pvacc/"
cp "$build/libpvacc.so" "$stage/pvacc/"
rm -f "$root/dist/pvacc-addon.zip"
(cd "$stage" && /usr/bin/python3 -m zipfile -c "$root/dist/pvacc-addon.zip" pvacc)  # stdlib: no zip package needed
echo "$root/dist/pvacc-addon.zip"
