#!/usr/bin/env bash
# Compiles every C source against Embree 4 headers (syntax and types only; no
# Embree 4 library is needed).  Debian 12 ships only Embree 3, Blender 4.x/5.x
# bundle Embree 4: this keeps the code buildable against both.
#   usage: tools/check_embree4.sh /path/containing/embree4/rtcore.h/..
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
include=${1:?usage: $0 INCLUDE_DIR (the folder that holds embree4/rtcore.h)}
[ -f "$include/embree4/rtcore.h" ] || { echo "no embree4/rtcore.h under $include" >&2; exit 2; }
for f in "$root"/csrc/*.c "$root"/bench/bench_engine.c; do
  gcc -std=c11 -D_DEFAULT_SOURCE -DPVACC_EMBREE4=1 -Wall -Wextra -Werror -Wno-unused-parameter \
      -fsyntax-only -I"$include" -I"$root/include" -I"$root/csrc" "$f"
done
echo "Embree 4: all sources compile"
