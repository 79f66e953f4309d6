#!/usr/bin/env bash
# Builds the installable packages into dist/ (tools/package_addon.py):
#   dist/pvacc-addon.zip             legacy add-on (3.x; Preferences > Add-ons > Install)
#   dist/pvacc-VERSION-linux_x64.zip extension (4.2+; Get Extensions > Install from Disk)
# both with libpvacc.so inside.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${PVACC_BUILD_DIR:-$root/build}
"$root/tools/build.sh"
/usr/bin/python3 "$root/tools/package_addon.py" "$build/libpvacc.so" "$root/dist"
