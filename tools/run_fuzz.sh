#!/usr/bin/env bash
# Fuzzes every public entry point of the C library (tests/fuzz/fuzz_*.c) with
# libFuzzer + ASan + UBSan for SECONDS each (default 10; CI runs it so), from a
# corpus seeded with the C tests' inputs (tests/fuzz/seeds.py) and the inputs
# of crashes found and fixed (tests/fuzz/regressions/), kept in
# build-fuzz/corpus between runs.  A crash or sanitizer report fails the run
# and leaves its input in build-fuzz/crashes/.  For a longer run:
#   tools/run_fuzz.sh 600
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
seconds=${1:-10}
build=${PVACC_FUZZ_BUILD_DIR:-$root/build-fuzz}
if ! command -v clang >/dev/null 2>&1; then
  echo "fuzz: skipped (clang not installed; apt-get install clang libclang-rt-dev)"
  exit 0
fi
cmake -S "$root" -B "$build" -DCMAKE_C_COMPILER=clang -DCMAKE_BUILD_TYPE=Release \
      -DPVACC_BUILD_FUZZ=ON -DPVACC_BUILD_TESTS=OFF -DPVACC_BUILD_BENCH=OFF >/dev/null
cmake --build "$build" -j "$(nproc)" >/dev/null
/usr/bin/python3 "$root/tests/fuzz/seeds.py" "$build/seeds"
mkdir -p "$build/crashes"
status=0
for source in "$root"/tests/fuzz/fuzz_*.c; do
  target=$(basename "$source" .c)
  corpus="$build/corpus/$target"
  mkdir -p "$corpus"
  log="$build/$target.log"
  if "$build/$target" -max_total_time="$seconds" -print_final_stats=1 -timeout=20 -rss_limit_mb=4096 \
       -artifact_prefix="$build/crashes/$target-" "$corpus" "$build/seeds/$target" \
       $( [ -d "$root/tests/fuzz/regressions/$target" ] && echo "$root/tests/fuzz/regressions/$target" ) \
       >"$log" 2>&1; then
    runs=$(grep -m1 '^stat::number_of_executed_units' "$log" | awk '{print $2}')
    cov=$(grep -E '^#[0-9]+.*(DONE|cov:)' "$log" | tail -1 | grep -o 'cov: [0-9]*' || true)
    echo "fuzz: $target: $runs executions in ${seconds} s, $cov, no crash"
  else
    echo "fuzz: $target FAILED (log $log):"
    grep -E 'ERROR|runtime error|SUMMARY|Test unit written' "$log" | head -8
    status=1
  fi
done
exit $status
