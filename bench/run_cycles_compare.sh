#!/usr/bin/env bash
# Cycles' AO bake and pvacc side by side: builds the library, then writes docs/cycles.md + docs/cycles.png (closed
# forms: the well, the calculator) and docs/cycles_scenes.md + docs/cycles_scenes.png (a reference run: the dwelling's
# roof, a courtyard).
set -euo pipefail; root=$(cd "$(dirname "$0")/.." && pwd); "$root/tools/build.sh"; cd "$root"
export PVACC_LIBRARY="${PVACC_BUILD_DIR:-$root/build}/libpvacc.so"
blender -b --factory-startup --python-exit-code 1 -P bench/cycles_compare.py -- "$@"
blender -b --factory-startup --python-exit-code 1 -P bench/cycles_scenes.py -- "$@"
