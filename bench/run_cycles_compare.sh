#!/usr/bin/env bash
# Cycles' AO bake and pvacc side by side in one Blender run: builds the library, writes docs/cycles.md + docs/cycles.png.
set -euo pipefail; root=$(cd "$(dirname "$0")/.." && pwd); "$root/tools/build.sh"; cd "$root" && PVACC_LIBRARY="${PVACC_BUILD_DIR:-$root/build}/libpvacc.so" exec blender -b --factory-startup --python-exit-code 1 -P bench/cycles_compare.py -- "$@"
