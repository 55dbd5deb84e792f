#!/usr/bin/env bash
# Instructions per step of each estimator (double, x86-64, g++ -O2), counted by callgrind:
# (I(2N) - I(N)) / N over the loop function only (--toggle-collect), which cancels start-up.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
out=${BENCH_DIR:-/tmp/servo-uio-bench}
mkdir -p "$out"
eigen=$(python -m cmeel cmake 2>/dev/null)/include/eigen3
[ -d "$eigen" ] || eigen=/usr/include/eigen3
${CXX:-g++} -std=c++17 -O2 -I"$here/../cpp/include" -isystem "$eigen" "$here/step_loop.cpp" -o "$out/step_loop"
count() {
  valgrind --tool=callgrind --collect-atstart=no "--toggle-collect=*run*" --callgrind-out-file="$out/cg.out" \
    "$out/step_loop" "$1" "$2" 2>&1 | awk '/Collected/ {print $4}'
}
n=100000
echo "| step | instructions per step |"
echo "| --- | ---: |"
for w in uio uio_controller eso ndo smo uio_position; do
  a=$(count "$w" "$n"); b=$(count "$w" $((2 * n)))
  python3 -c "print(f'| $w | {($b - $a) / $n:.1f} |')"
done
