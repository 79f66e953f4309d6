#!/usr/bin/env bash
# One command: builds and runs the engine-vs-raw-Embree benchmark and writes
# docs/bench_engine.md.  Extra arguments go to pvacc_bench.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/tools/install_deps.sh"
"$root/tools/build.sh"
mkdir -p "$root/docs"
"${PVACC_BUILD_DIR:-$root/build}/pvacc_bench" --out "$root/docs/bench_engine.md" "$@"
