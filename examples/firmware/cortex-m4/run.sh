#!/usr/bin/env bash
# One command for the Cortex-M4F firmware check:   bash examples/firmware/cortex-m4/run.sh
#
# 1. configures and builds the demo for the MCU (arm-none-eabi.cmake) and for the host, with
#    the same flags; every core header and template is compiled with
#    -Wall -Wextra -Werror -Wconversion -Wdouble-promotion on both (fw_header_check);
# 2. checks with arm-none-eabi-nm that the image pulls in no malloc/new/exception/iostream code;
# 3. runs the image under qemu-system-arm -M mps2-an386 (semihosting) with a timeout, and the
#    host build, and compares their outputs (compare.py: the libm-free point-to-point move must
#    be bit-identical; drive-10khz bit-identical or within the stated tolerances);
# 4. reports how newlib's and glibc's float functions differ (libm_check, informative);
# 5. rebuilds both with portable_libm.cpp (one sinf/cosf/expf for both) and demands a
#    bit-identical drive-10khz digest: the C library is the only difference;
# 6. runs the consumer check (examples/consumer/check.sh: add_subdirectory, find_package after
#    cmake --install, find_package in a cross build);
# 7. the position force map (issue 22): map_bench.elf under qemu -icount (executed instructions
#    per evaluation, N = 1, 3, 8 harmonics, and the stack a call touches; informative), and
#    whether the committed axis_model.hpp is what `servo-cli export-firmware axis_model.toml`
#    writes (when servo_cli can be imported; tests/test_export_firmware.py checks it too);
# 8. the recursive identifier (issue 24): online_bench.elf under qemu -icount (executed
#    instructions per OnlineIdentifier<float>::step, update and early-out paths, and its stack;
#    informative) and online_bench_host: the final estimates must be bit-identical
#    (compare.py online).
# Exits 0 only if all pass. Needs: install-toolchain.sh (arm-none-eabi-gcc, newlib, QEMU),
# cmake >= 3.21, python3, Eigen (cmeel-eigen wheel or /usr/include/eigen3).
# Environment: SERVO_UIO_FW_BUILD (build folder, default build/firmware), SERVO_UIO_JOBS (2),
# SERVO_UIO_QEMU_TIMEOUT (seconds, 120).
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/../../.." && pwd)
build=${SERVO_UIO_FW_BUILD:-$root/build/firmware}
jobs=${SERVO_UIO_JOBS:-2}
qemu_timeout=${SERVO_UIO_QEMU_TIMEOUT:-300}  # the portable-libm image takes ~60 s alone, over 120 s on a loaded machine
toolchain="$here/arm-none-eabi.cmake"
py=$(command -v python3 || command -v python)

for tool in arm-none-eabi-g++ arm-none-eabi-nm qemu-system-arm cmake "$py"; do
  if ! command -v "$tool" >/dev/null 2>&1; then
    echo "run.sh: $tool not found (bash examples/firmware/cortex-m4/install-toolchain.sh)" >&2
    exit 1
  fi
done
gen=()
if command -v ninja >/dev/null 2>&1; then gen=(-G Ninja); fi
mkdir -p "$build"
echo "== toolchain: $(arm-none-eabi-g++ --version | head -n 1); $(qemu-system-arm --version | head -n 1); host $(c++ --version | head -n 1)"

passed=0
failed=0
pass() { echo "ok   $1"; passed=$((passed + 1)); }
fail() { echo "FAIL $1"; failed=$((failed + 1)); }

configure() {  # configure DIR LOG [cmake args...]
  local dir=$1 log=$2
  shift 2
  cmake -S "$here" -B "$dir" "${gen[@]}" "$@" >"$log" 2>&1 || { tail -n 40 "$log"; return 1; }
}
build_targets() {  # build_targets DIR LOG TARGET...
  local dir=$1 log=$2
  shift 2
  cmake --build "$dir" -j "$jobs" --target "$@" >>"$log" 2>&1 || { grep -E -A12 'error|FAILED' "$log" | head -n 60; return 1; }
}

run_qemu() {  # run_qemu ELF OUT: semihosting output (QEMU writes it to stderr) into OUT
  local status=0
  timeout "$qemu_timeout" qemu-system-arm -M mps2-an386 -nographic -monitor none -serial none \
    -semihosting-config enable=on,target=native -kernel "$1" >"$2" 2>&1 </dev/null || status=$?
  if [[ $status -eq 124 ]]; then echo "run.sh: QEMU timed out after ${qemu_timeout}s" >>"$2"; fi
  return $status
}

# --- 1. builds; the header check on its own (a header that fails it must not hide the rest) --
mcu="$build/m4"
host="$build/host"
mcu_ok=0
host_ok=0
configure "$mcu" "$build/m4.log" -DCMAKE_TOOLCHAIN_FILE="$toolchain" && mcu_ok=1
configure "$host" "$build/host.log" && host_ok=1
if ((mcu_ok)) && build_targets "$mcu" "$build/m4.log" drive_demo libm_check map_bench online_bench fw_sizes; then
  pass "build: Cortex-M4F image (drive_demo.elf, libm_check.elf, map_bench.elf, online_bench.elf, sizes object)"
else
  fail "build: Cortex-M4F (log: $build/m4.log)"
fi
if ((host_ok)) && build_targets "$host" "$build/host.log" drive_demo_host libm_check_host online_bench_host; then
  pass "build: host demo with the same flags"
else
  fail "build: host (log: $build/host.log)"
fi
for side in m4 host; do
  : >"$build/$side-headers.log"
  if [[ -f "$build/$side/CMakeCache.txt" ]] && build_targets "$build/$side" "$build/$side-headers.log" fw_header_check; then
    pass "headers ($side): every header alone and every template for float and double, -Wall -Wextra -Werror -Wconversion -Wdouble-promotion"
  else
    fail "headers ($side): do not compile clean (log: $build/$side-headers.log)"
  fi
done

# --- 2. no heap, no exceptions, no iostream in the image -------------------------------------
elf="$mcu/drive_demo.elf"
if [[ -f "$elf" ]]; then
  forbidden='malloc|calloc|realloc|free|_sbrk|operator new|operator delete|__cxa_|__gxx_personality|_Unwind_|__aeabi_unwind_cpp_pr|std::ios_base|basic_ostream|basic_istream|std::cout|printf|puts|fwrite|abort'
  bad=$(arm-none-eabi-nm -C "$elf" | awk '{ $1 = ""; print }' | grep -E "$forbidden" || true)
  if [[ -z "$bad" ]]; then
    pass "image: no malloc/new/exception/iostream symbols ($(arm-none-eabi-size "$elf" | awk 'NR == 2 { printf "text %d, data %d, bss %d bytes", $1, $2, $3 }'))"
  else
    fail "image pulls in forbidden code:"
    echo "$bad"
  fi
fi

# --- 3. MCU vs host ---------------------------------------------------------------------------
if [[ -f "$elf" && -x "$host/drive_demo_host" ]]; then
  if run_qemu "$elf" "$build/mcu.txt"; then pass "qemu: drive_demo.elf exited 0"; else fail "qemu: drive_demo.elf (exit $?)"; fi
  if "$host/drive_demo_host" >"$build/host.txt" 2>&1; then pass "host: drive_demo_host exited 0"; else fail "host: drive_demo_host"; fi
  echo "-- MCU output (QEMU mps2-an386, semihosting):"
  sed 's/^/   /' "$build/mcu.txt"
  if "$py" "$here/compare.py" demo "$build/mcu.txt" "$build/host.txt" | tee "$build/compare.txt" | sed 's/^/   /'; [[ ${PIPESTATUS[0]} -eq 0 ]]; then
    pass "compare: MCU and host agree ($(tail -n 1 "$build/compare.txt" | sed 's/demo comparison: //'))"
  else
    fail "compare: MCU and host disagree"
  fi
fi

# --- 4. newlib vs glibc float functions (informative) ----------------------------------------
if [[ -f "$mcu/libm_check.elf" && -x "$host/libm_check_host" ]]; then
  if run_qemu "$mcu/libm_check.elf" "$build/libm_mcu.txt" && "$host/libm_check_host" >"$build/libm_host.txt" &&
    "$py" "$here/compare.py" libm "$build/libm_mcu.txt" "$build/libm_host.txt" | sed 's/^/   /'; then
    pass "libm: newlib and glibc results compared"
  else
    fail "libm: comparison did not run"
  fi
fi

# --- 5. with one libm on both: bit-identical ----------------------------------------------------
if configure "$build/m4-portable-libm" "$build/m4-portable-libm.log" -DCMAKE_TOOLCHAIN_FILE="$toolchain" -DSERVO_UIO_FW_PORTABLE_LIBM=ON &&
  build_targets "$build/m4-portable-libm" "$build/m4-portable-libm.log" drive_demo &&
  configure "$build/host-portable-libm" "$build/host-portable-libm.log" -DSERVO_UIO_FW_PORTABLE_LIBM=ON &&
  build_targets "$build/host-portable-libm" "$build/host-portable-libm.log" drive_demo_host &&
  run_qemu "$build/m4-portable-libm/drive_demo.elf" "$build/mcu-portable-libm.txt" &&
  "$build/host-portable-libm/drive_demo_host" >"$build/host-portable-libm.txt" &&
  "$py" "$here/compare.py" demo "$build/mcu-portable-libm.txt" "$build/host-portable-libm.txt" --exact >"$build/compare-portable-libm.txt"; then
  pass "portable libm: drive-10khz bit-identical on MCU and host ($(grep '^drive-10khz digest' "$build/compare-portable-libm.txt" | awk '{print $4}'))"
else
  fail "portable libm: not bit-identical (see $build/compare-portable-libm.txt)"
  cat "$build/compare-portable-libm.txt" 2>/dev/null || true
fi

# --- 6. consumers ---------------------------------------------------------------------------
if bash "$root/examples/consumer/check.sh" | sed 's/^/   /'; [[ ${PIPESTATUS[0]} -eq 0 ]]; then
  pass "consumer: add_subdirectory, find_package, find_package in a cross build"
else
  fail "consumer check"
fi

# --- 7. the position force map: its cost, and the generated header ----------------------------
if [[ -f "$mcu/map_bench.elf" ]]; then
  status=0
  timeout "$qemu_timeout" qemu-system-arm -M mps2-an386 -nographic -monitor none -serial none -icount shift=0 \
    -semihosting-config enable=on,target=native -kernel "$mcu/map_bench.elf" >"$build/map_bench.txt" 2>&1 </dev/null || status=$?
  sed 's/^/   /' "$build/map_bench.txt"
  if [[ $status -eq 0 ]] && grep -q '^result = PASS' "$build/map_bench.txt"; then
    pass "map bench: one PositionForceMap evaluation under qemu -icount (informative)"
  else
    fail "map bench: map_bench.elf (exit $status)"
  fi
fi
if (cd "$root" && PYTHONPATH="$root${PYTHONPATH:+:$PYTHONPATH}" "$py" -c "import servo_cli.export.firmware_header" 2>/dev/null); then
  if (cd "$root" && PYTHONPATH="$root${PYTHONPATH:+:$PYTHONPATH}" "$py" -c "
import sys
from servo_cli.export.firmware_header import export_firmware
text = export_firmware('examples/firmware/cortex-m4/axis_model.toml').text
sys.exit(0 if open('examples/firmware/cortex-m4/axis_model.hpp', encoding='utf-8').read() == text else 1)"); then
    pass "axis_model.hpp: up to date with servo-cli export-firmware axis_model.toml"
  else
    fail "axis_model.hpp: stale; regenerate: servo-cli export-firmware examples/firmware/cortex-m4/axis_model.toml -o examples/firmware/cortex-m4/axis_model.hpp --force"
  fi
else
  echo "skip axis_model.hpp up-to-date check (servo_cli not importable with $py)"
fi

# --- 8. the recursive identifier: its cost, and MCU vs host ------------------------------------
if [[ -f "$mcu/online_bench.elf" && -x "$host/online_bench_host" ]]; then
  status=0
  timeout "$qemu_timeout" qemu-system-arm -M mps2-an386 -nographic -monitor none -serial none -icount shift=0 \
    -semihosting-config enable=on,target=native -kernel "$mcu/online_bench.elf" >"$build/online_mcu.txt" 2>&1 </dev/null || status=$?
  grep -E '^(#|bench\.|stack\.|result)' "$build/online_mcu.txt" | sed 's/^/   /'
  if [[ $status -eq 0 ]] && grep -q '^result = PASS' "$build/online_mcu.txt"; then
    pass "online bench: OnlineIdentifier<float>::step under qemu -icount, estimates recovered (informative cost)"
  else
    fail "online bench: online_bench.elf (exit $status)"
  fi
  if "$host/online_bench_host" >"$build/online_host.txt" 2>&1 &&
    "$py" "$here/compare.py" online "$build/online_mcu.txt" "$build/online_host.txt" | tee "$build/compare-online.txt" | sed 's/^/   /'; [[ ${PIPESTATUS[0]} -eq 0 ]]; then
    pass "online compare: MCU and host estimates bit-identical ($(tail -n 1 "$build/compare-online.txt" | sed 's/online comparison: //'))"
  else
    fail "online compare: MCU and host disagree (see $build/compare-online.txt)"
  fi
else
  fail "online bench: online_bench.elf or online_bench_host not built"
fi

echo "firmware: $passed passed, $failed failed"
[[ $failed -eq 0 ]]
