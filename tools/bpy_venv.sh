#!/usr/bin/env bash
# Creates (once) .venv/bpy-VERSION: a virtual environment of the system's
# /usr/bin/python3 with the bpy wheel VERSION and pytest, and prints its path.
# Kept between runs: a second call with the same version installs nothing.
#   tools/bpy_venv.sh 4.5.17
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
version=${1:?usage: $0 BPY_VERSION}
venv="$root/.venv/bpy-$version"
if [ -x "$venv/bin/python" ] && "$venv/bin/python" -c "import importlib.metadata as m, sys; \
    sys.exit(m.version('bpy') != '$version')" 2>/dev/null; then
  echo "$venv"; exit 0
fi
rm -rf "$venv"
/usr/bin/python3 -m venv "$venv" >&2
"$venv/bin/python" -m pip install -q --disable-pip-version-check "bpy==$version" "pytest>=7" 2>&1 \
  | grep -v "^WARNING: Location" >&2 || true
"$venv/bin/python" -c "import importlib.metadata as m; assert m.version('bpy') == '$version'" >&2
echo "$venv"
