#!/usr/bin/env bash
# Consumer check: an out-of-tree CMake project gets servo_uio::core
#   1. by add_subdirectory() of this source tree;
#   2. by find_package(servo_uio) after `cmake --install` of this tree into a temporary prefix;
#   3. by find_package(servo_uio) in a cross build for the Cortex-M4F (the firmware demo with
#      -DSERVO_UIO_FW_FIND_PACKAGE=ON), when arm-none-eabi-g++ is installed: the package
#      is architecture-independent.
# Each is configured, built and (1-2) run.   bash examples/consumer/check.sh
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/../.." && pwd)
jobs=${SERVO_UIO_JOBS:-2}
work=$(mktemp -d "${TMPDIR:-/tmp}/servo_uio_consumer.XXXXXX")
trap 'rm -rf "$work"' EXIT
gen=()
if command -v ninja >/dev/null 2>&1; then gen=(-G Ninja); fi
# Eigen for find_package: the cmeel-eigen prefix if there is one (a system Eigen is found anyway).
eigen_prefix=""
py=$(command -v python3 || command -v python || true)
if [[ -n "$py" ]]; then eigen_prefix=$("$py" -m cmeel cmake 2>/dev/null || true); fi

passed=0
failed=0
step() {  # step NAME COMMAND...
  local name=$1
  shift
  if "$@" >"$work/$name.log" 2>&1; then
    echo "ok   consumer: $name"
    passed=$((passed + 1))
  else
    echo "FAIL consumer: $name (log follows)"
    tail -n 40 "$work/$name.log"
    failed=$((failed + 1))
  fi
}

subdirectory() {
  cmake -S "$here" -B "$work/sub" "${gen[@]}" -DSERVO_UIO_CONSUMER_MODE=subdirectory -DSERVO_UIO_SOURCE_DIR="$root"
  cmake --build "$work/sub" -j "$jobs"
  "$work/sub/consumer"
}

install_and_find() {
  cmake -S "$root" -B "$work/core" "${gen[@]}" -DSERVO_UIO_BUILD_TESTS=OFF -DSERVO_UIO_BUILD_PYTHON=OFF
  cmake --install "$work/core" --prefix "$work/prefix"
  test -f "$work/prefix/include/servo_uio/uio.hpp"
  ls "$work/prefix"/lib*/cmake/servo_uio/servo_uioConfig.cmake
  cmake -S "$here" -B "$work/pkg" "${gen[@]}" -DSERVO_UIO_CONSUMER_MODE=package \
    "-DCMAKE_PREFIX_PATH=$work/prefix;$eigen_prefix"
  cmake --build "$work/pkg" -j "$jobs"
  "$work/pkg/consumer"
}

cross_find() {
  cmake -S "$root/examples/firmware/cortex-m4" -B "$work/fw" "${gen[@]}" \
    -DCMAKE_TOOLCHAIN_FILE="$root/examples/firmware/cortex-m4/arm-none-eabi.cmake" \
    -DSERVO_UIO_FW_FIND_PACKAGE=ON "-DCMAKE_PREFIX_PATH=$work/prefix;$eigen_prefix"
  cmake --build "$work/fw" -j "$jobs" --target drive_demo
}

step subdirectory subdirectory
step find_package install_and_find
if command -v arm-none-eabi-g++ >/dev/null 2>&1 && [[ -d "$work/prefix" ]]; then
  step find_package_cross cross_find
else
  echo "skip consumer: find_package_cross (no arm-none-eabi-g++ or no install)"
fi
echo "consumer: $passed passed, $failed failed"
[[ $failed -eq 0 ]]
