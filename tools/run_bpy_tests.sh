#!/usr/bin/env bash
# The Blender suite under every bpy wheel pinned for this machine's Python in
# tools/bpy_versions.txt (Blender 4.2 LTS, 4.5 LTS, 5.x as Python modules),
# each in its own venv (tools/bpy_venv.sh, kept between runs).  Extra
# arguments go to pytest.  Set PVACC_BPY_VERSIONS="4.5.17 5.0.1" to choose.
# Tests marked `once` (the same code path under every Blender: most option
# refusals, the library's numerics through the add-on) run under Debian's
# Blender only (tests/blender/run.sh); PVACC_BPY_ALL=1 runs them here too.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
export PVACC_LIBRARY=${PVACC_LIBRARY:-$root/build/libpvacc.so}
python=$(/usr/bin/python3 -c 'import sys; print("%d.%d" % sys.version_info[:2])')
versions=${PVACC_BPY_VERSIONS:-$(awk -v py="$python" '$1 == py {print $2}' "$root/tools/bpy_versions.txt")}
if [ -z "$versions" ]; then
  echo "bpy: no wheel pinned for Python $python in tools/bpy_versions.txt: skipped"
  exit 0
fi
for v in $versions; do
  venv=$("$root/tools/bpy_venv.sh" "$v")
  start=$(date +%s)
  select=(-m "not once")
  [ "${PVACC_BPY_ALL:-0}" = 1 ] && select=()
  out=$("$venv/bin/python" "$root/tests/blender/pytest_in_blender.py" -- "${select[@]}" "$@" 2>&1) || {
    echo "$out" | grep -v "^Freeing memory after the leak detector" | tail -40
    echo "bpy $v: FAILED"; exit 1; }
  summary=$(echo "$out" | grep -E "^[0-9]+ passed" | tail -1 || true)
  echo "bpy $v (Python $python): $summary [$(( $(date +%s) - start )) s]"
done
