#!/usr/bin/env bash
# Blender tests: pytest inside `blender -b` (called by tools/run_tests.sh with
# PVACC_LIBRARY set), then the GUI check of the modal bake (Esc, progress, undo)
# under xvfb-run when it is installed.  Extra arguments go to pytest, e.g. -k well.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
export PVACC_LIBRARY=${PVACC_LIBRARY:-$root/build/libpvacc.so}
# weather skies built by the tests are cached here, not in the user's ~/.cache
export PVACC_CACHE_DIR=${PVACC_CACHE_DIR:-$(mktemp -d)}
blender -b --factory-startup --python-exit-code 1 -P "$here/pytest_in_blender.py" -- "$@"
if [ $# -eq 0 ]; then
  if command -v xvfb-run >/dev/null 2>&1; then
    out=$(timeout 300 xvfb-run -a -s "-screen 0 1280x800x24" blender --factory-startup \
          --enable-event-simulate "$root/blend_fixtures/well.blend" \
          -P "$here/gui_modal_check.py" 2>&1) || { echo "$out" | tail -20; exit 1; }
    echo "$out" | grep '^gui_modal_check:'
    echo "$out" | grep -q '^gui_modal_check: OK' || { echo "$out" | tail -20; exit 1; }
    shots=$(mktemp -d)
    out=$(timeout 300 xvfb-run -a -s "-screen 0 1600x1000x24" blender --factory-startup \
          --enable-event-simulate --window-geometry 0 0 1600 1000 "$root/blend_fixtures/dwelling.blend" \
          -P "$here/gui_screenshots.py" -- "$shots" 2>&1) || { echo "$out" | tail -20; exit 1; }
    echo "$out" | grep '^gui_screenshots:' | grep -v wrote
    echo "$out" | grep -q '^gui_screenshots: OK' || { echo "$out" | tail -20; exit 1; }
    rm -rf "$shots"
  else
    echo "gui_modal_check: skipped (xvfb-run not installed; apt-get install xvfb xauth)"
  fi
fi
