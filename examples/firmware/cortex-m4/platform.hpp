#pragma once
/// @file platform.hpp
/// @brief The two things the demo needs from its platform: write a NUL-terminated string and
/// exit with a status. On the MCU: ARM semihosting (semihosting.cpp); on the host: stdio
/// (host_platform.cpp). Nothing else in the demo depends on where it runs.

namespace fw {

void write(const char* text) noexcept;
[[noreturn]] void exit(int status) noexcept;
/// Bytes of stack touched so far (high-water mark of a painted stack; 0 where unknown).
unsigned long stack_used() noexcept;

}  // namespace fw
