#!/usr/bin/env bash
# Installs the Debian/Ubuntu packages pvacc needs (as root, or through sudo).
# Skips apt-get entirely when everything is already installed.
set -euo pipefail
packages=(build-essential cmake pkg-config libembree-dev libcmocka-dev
          blender python3-numpy python3-pytest python3-matplotlib python3-venv xvfb xauth
          x11-apps netpbm  # GUI screenshots from the X server where Blender reads back black
          patchelf  # the packages' private Embree and TBB (tools/package_addon.py)
          clang libclang-rt-dev)  # clang: the libFuzzer targets (tools/run_fuzz.sh)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
sudo_cmd=()
[ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
echo "pvacc: installing ${missing[*]}" >&2
"${sudo_cmd[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -qq
"${sudo_cmd[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
