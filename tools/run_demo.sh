#!/usr/bin/env bash
# The main job: installs what is missing, builds, and computes Acc for a built-in scene.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/tools/install_deps.sh"
"$root/tools/build.sh"
"${PVACC_BUILD_DIR:-$root/build}/pvacc_demo" "$@"
