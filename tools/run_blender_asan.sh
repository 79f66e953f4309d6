#!/usr/bin/env bash
# The Blender suite with the native library built with AddressSanitizer +
# UndefinedBehaviorSanitizer (build-asan/, as the test command builds it),
# preloaded into Blender, so memory errors in the library show up under the
# add-on's real calls, headless CLI runs included.  Slower than the normal
# suite; run it once in a while (not part of the test command):
#   tools/run_blender_asan.sh [pytest args]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
asan=${PVACC_ASAN_BUILD_DIR:-$root/build-asan}
cmake -S "$root" -B "$asan" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPVACC_SANITIZE=ON -DPVACC_BUILD_BENCH=OFF >/dev/null
cmake --build "$asan" -j "$(nproc)" >/dev/null
# Blender's own allocations are not ours to check: no leak report at exit
export ASAN_OPTIONS=detect_leaks=0:halt_on_error=1:abort_on_error=1
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
export LD_PRELOAD="$(gcc -print-file-name=libasan.so):$(gcc -print-file-name=libubsan.so)"
export PVACC_LIBRARY="$asan/libpvacc.so"
blender -b --factory-startup --python-exit-code 1 -P "$root/tests/blender/pytest_in_blender.py" -- "$@"
