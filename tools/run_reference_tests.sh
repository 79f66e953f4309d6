#!/usr/bin/env bash
# Checks against the field's reference tools (pvlib's NREL SPA, ...), in a venv
# of their own (.venv/reference, kept between runs; tools/reference_requirements.txt).
# Extra arguments go to pytest.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
venv="$root/.venv/reference"
req="$root/tools/reference_requirements.txt"
if ! cmp -s "$req" "$venv/requirements.txt" 2>/dev/null; then
  rm -rf "$venv"
  /usr/bin/python3 -m venv "$venv"
  # a failed install must not leave a venv that looks complete
  if ! "$venv/bin/python" -m pip install -q --disable-pip-version-check -r "$req" >"$venv/pip.log" 2>&1; then
    cat "$venv/pip.log" >&2
    rm -rf "$venv"
    echo "pvacc: installing the reference tools failed (pip, above)" >&2
    exit 1
  fi
  grep -v "^WARNING: Location" "$venv/pip.log" >&2 || true
  cp "$req" "$venv/requirements.txt"
fi
export PVACC_LIBRARY=${PVACC_LIBRARY:-$root/build/libpvacc.so}
"$venv/bin/python" -m pytest -q -p no:cacheprovider "$root/tests/reference" "$@"
