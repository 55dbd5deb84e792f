/// @file host_platform.cpp
/// @brief fw::write / fw::exit on a hosted system (the host build of the same demo).

#include <cstdio>
#include <cstdlib>

#include "platform.hpp"

namespace fw {

void write(const char* text) noexcept { std::fputs(text, stdout); }

void exit(int status) noexcept {
  std::fflush(stdout);
  std::exit(status);
}

unsigned long stack_used() noexcept { return 0; }

}  // namespace fw
