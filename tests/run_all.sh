#!/usr/bin/env bash
# The project's test command: the C++ header tests (ctest) and the Python tests (pytest).
# Needs the test extra: pip install ".[test]" (brings cmake, ninja and cmeel-eigen).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${SERVO_UIO_CTEST_BUILD:-$root/build/ctest}
jobs=${SERVO_UIO_JOBS:-2}

echo "== C++: configure, build and run the header tests (ctest)"
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DSERVO_UIO_BUILD_PYTHON=OFF >/dev/null
cmake --build "$build" -j "$jobs"
ctest --test-dir "$build" --output-on-failure -j "$jobs"

echo "== Python: pytest"
cd "$root"
pytest tests -q -p no:cacheprovider "$@"
