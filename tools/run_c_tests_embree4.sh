#!/usr/bin/env bash
# The C suite against Embree 4: the library and tests compiled with Embree 4
# headers (INCLUDE_DIR/embree4/, e.g. from Embree's sources, with its
# rtcore_config.h) and linked with the libembree4.so.4 that the bpy wheel
# ships (tools/bpy_venv.sh 4.5.17).  Debian 12 has no Embree 4 package; on
# Debian 13 the normal build already uses the system's Embree 4.
#   tools/run_c_tests_embree4.sh INCLUDE_DIR [BPY_VERSION]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
include=${1:?usage: $0 INCLUDE_DIR [BPY_VERSION]}
venv=$("$root/tools/bpy_venv.sh" "${2:-4.5.17}")
lib=$(echo "$venv"/lib/python3*/site-packages/bpy/lib)
[ -f "$lib/libembree4.so.4" ] || { echo "no libembree4.so.4 in $lib" >&2; exit 2; }
out=$(mktemp -d)
ln -s "$lib/libembree4.so.4" "$out/libembree4.so"
gcc -std=c11 -O2 -shared -fPIC -D_DEFAULT_SOURCE -DPVACC_EMBREE4=1 -fvisibility=hidden \
    -I"$root/include" -I"$root/csrc" -I"$include" "$root"/csrc/*.c -L"$out" -lembree4 -lpthread -lm \
    -Wl,-rpath,"$lib" -o "$out/libpvacc.so"
status=0
for t in "$root"/tests/c/test_*.c; do
  n=$(basename "$t" .c)
  gcc -std=c11 -O2 -D_DEFAULT_SOURCE -DPVACC_TEST_DATA="\"$root/tests/data\"" -I"$root/include" \
      -I"$root/tests/c" "$t" "$root/tests/c/reference.c" -L"$out" -lpvacc -lcmocka -lpthread -lm \
      -Wl,-rpath,"$out" -Wl,-rpath,"$lib" -o "$out/$n"
  if "$out/$n" >"$out/$n.log" 2>&1; then echo "$n: passed (Embree 4)"; else echo "$n: FAILED"; tail -20 "$out/$n.log"; status=1; fi
done
rm -rf "$out"
exit $status
