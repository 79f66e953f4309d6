#!/usr/bin/env bash
# One command: builds the library and measures every fixture x sampler x preset;
# writes docs/accuracy.md and docs/accuracy.png.  Extra arguments go to bench/accuracy.py.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/tools/install_deps.sh"
"$root/tools/build.sh"
cd "$root"
PVACC_LIBRARY="${PVACC_BUILD_DIR:-$root/build}/libpvacc.so" exec blender -b --factory-startup --python-exit-code 1 \
    -P bench/accuracy.py -- --out docs "$@"
