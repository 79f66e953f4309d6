#!/usr/bin/env bash
# The main job: installs what is missing, builds, and bakes Acc for the pocket calculator fixture.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/tools/install_deps.sh"
"$root/tools/build.sh"
# Headless bake of the pocket calculator: prints per-cell Acc, writes images + JSON into
# ${PVACC_OUT:-./pvacc_out}.  Extra arguments go to the CLI (addon/pvacc/cli.py --help).
out=${PVACC_OUT:-./pvacc_out}
PVACC_LIBRARY="${PVACC_BUILD_DIR:-$root/build}/libpvacc.so" blender -b "$root/blend_fixtures/calculator.blend" --factory-startup --python-exit-code 1 -P "$root/addon/pvacc/cli.py" -- --images "$out" --json "$out/calculator.json" "$@"
