/// @file semihosting.cpp
/// @brief fw::write / fw::exit over ARM semihosting (the "angel" interface: `bkpt 0xab` on
/// M-profile with the operation in r0 and its argument in r1). QEMU implements it with
/// `-semihosting-config enable=on,target=native`; a debug probe (OpenOCD `arm semihosting
/// enable`) does too. Without a debugger attached, `bkpt` faults: on real hardware, replace
/// these two functions by a UART/RTT writer and a reset.

#include <cstdint>

#include "platform.hpp"

namespace {

constexpr std::uint32_t kSysWrite0 = 0x04;         // r1 = address of a NUL-terminated string
constexpr std::uint32_t kSysExit = 0x18;           // r1 = reason code
constexpr std::uint32_t kSysExitExtended = 0x20;   // r1 = address of {reason, subcode}
constexpr std::uint32_t kStoppedApplicationExit = 0x20026;  // ADP_Stopped_ApplicationExit

std::uint32_t semihost(std::uint32_t operation, const void* argument) noexcept {
  std::uint32_t result;
  asm volatile(
      "mov r0, %1\n\t"
      "mov r1, %2\n\t"
      "bkpt 0xab\n\t"
      "mov %0, r0"
      : "=r"(result)
      : "r"(operation), "r"(argument)
      : "r0", "r1", "memory");
  return result;
}

}  // namespace

namespace fw {

void write(const char* text) noexcept { semihost(kSysWrite0, text); }

void exit(int status) noexcept {
  // SYS_EXIT_EXTENDED (semihosting v2) passes the status through (QEMU exits with it);
  // a host that lacks it gets the plain SYS_EXIT below (status 0 or 1).
  const std::uint32_t block[2] = {kStoppedApplicationExit, static_cast<std::uint32_t>(status)};
  semihost(kSysExitExtended, block);
  semihost(kSysExit, reinterpret_cast<const void*>(status == 0 ? kStoppedApplicationExit : 0x20023u));
  for (;;) {
  }
}

}  // namespace fw

/// newlib's assert() (and so eigen_assert) calls this; its own version pulls in fiprintf and
/// through it malloc. Report over semihosting and stop instead.
extern "C" [[noreturn]] void __assert_func(const char* file, int line, const char* function, const char* expression) {
  (void)line;
  fw::write("assertion failed: ");
  fw::write(expression);
  fw::write(" in ");
  fw::write(function != nullptr ? function : "?");
  fw::write(" (");
  fw::write(file);
  fw::write(")\n");
  fw::exit(3);
}
