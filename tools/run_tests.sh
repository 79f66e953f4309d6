#!/usr/bin/env bash
# The one test command (README, .ci/run): installs what is missing, builds, and
# runs every test: C (ctest), pure Python (pytest) and Blender (blender -b).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/tools/install_deps.sh"
"$root/tools/build.sh"
build=${PVACC_BUILD_DIR:-$root/build}
start=$(date +%s)
echo "== C tests (ctest)"
ctest --test-dir "$build" --output-on-failure -j 2
echo "== C tests under AddressSanitizer + UndefinedBehaviorSanitizer"
asan=${PVACC_ASAN_BUILD_DIR:-$root/build-asan}
cmake -S "$root" -B "$asan" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPVACC_SANITIZE=ON -DPVACC_BUILD_BENCH=OFF >/dev/null
cmake --build "$asan" -j "$(nproc)" >/dev/null
ctest --test-dir "$asan" --output-on-failure -j 2
echo "== fuzzing the C API (tools/run_fuzz.sh, ${PVACC_FUZZ_SECONDS:-10} s per entry point)"
"$root/tools/run_fuzz.sh" "${PVACC_FUZZ_SECONDS:-10}"
if [ -d "$root/tests/python" ] && ls "$root"/tests/python/test_*.py >/dev/null 2>&1; then
  echo "== Python tests (pytest)"
  PVACC_LIBRARY="$build/libpvacc.so" /usr/bin/python3 -m pytest -q "$root/tests/python"
fi
if [ -x "$root/tests/blender/run.sh" ]; then
  echo "== Blender tests (blender -b)"
  PVACC_LIBRARY="$build/libpvacc.so" "$root/tests/blender/run.sh"
fi
echo "== Checks against independent reference tools (tools/run_reference_tests.sh: pvlib)"
PVACC_LIBRARY="$build/libpvacc.so" "$root/tools/run_reference_tests.sh"
echo "== Blender tests under the bpy wheels (tools/run_bpy_tests.sh: Blender 4.2 LTS, 4.5 LTS, 5.x)"
PVACC_LIBRARY="$build/libpvacc.so" "$root/tools/run_bpy_tests.sh"
echo "== all tests passed in $(( $(date +%s) - start )) s (after build)"
