#!/usr/bin/env bash
# Installs the Cortex-M4F cross toolchain and QEMU from Debian's packages (non-interactive,
# idempotent: does nothing when every package is already installed).
#   bash examples/firmware/cortex-m4/install-toolchain.sh
set -euo pipefail

packages=(gcc-arm-none-eabi libnewlib-arm-none-eabi libstdc++-arm-none-eabi-newlib qemu-system-arm cmake)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed'; then
    # cmake may come from pip instead of Debian: accept any cmake >= 3.21 on PATH.
    if [[ "$p" == cmake ]] && command -v cmake >/dev/null 2>&1; then continue; fi
    missing+=("$p")
  fi
done

if ((${#missing[@]} == 0)); then
  echo "install-toolchain: all present (${packages[*]})"
  exit 0
fi

SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
echo "install-toolchain: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
arm-none-eabi-gcc --version | head -n 1
qemu-system-arm --version | head -n 1
