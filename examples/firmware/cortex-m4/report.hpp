#pragma once
/// @file report.hpp
/// @brief A digest of a run and its printing, identical on the MCU and on the host: a 64-bit
/// FNV-1a hash of float bit patterns, and number formatting without printf (newlib's printf
/// of floating point allocates through _dtoa_r; and a varargs float promotes to double).
/// Every operation here is integer or IEEE-754 double arithmetic, so the text printed for the
/// same bits is the same on both.

#include <cstdint>
#include <cstring>

#include "platform.hpp"

namespace fw {

inline std::uint32_t bits(float x) noexcept {
  std::uint32_t u;
  std::memcpy(&u, &x, sizeof u);
  return u;
}

/// 64-bit FNV-1a over the little-endian bytes of 32-bit words.
class Fnv1a64 {
 public:
  void add(std::uint32_t word) noexcept {
    for (int i = 0; i < 4; ++i) {
      hash_ ^= static_cast<std::uint8_t>(word >> (8 * i));
      hash_ *= 0x100000001b3ull;
    }
  }
  void add(float x) noexcept { add(bits(x)); }
  std::uint64_t value() const noexcept { return hash_; }

 private:
  std::uint64_t hash_{0xcbf29ce484222325ull};
};

/// A small fixed-capacity text buffer (no heap).
class Line {
 public:
  Line& text(const char* s) noexcept {
    while (*s != '\0' && n_ + 1 < sizeof buf_) buf_[n_++] = *s++;
    buf_[n_] = '\0';
    return *this;
  }
  Line& ch(char c) noexcept {
    if (n_ + 1 < sizeof buf_) buf_[n_++] = c;
    buf_[n_] = '\0';
    return *this;
  }
  Line& hex(std::uint64_t v, int digits) noexcept {
    text("0x");
    for (int i = digits - 1; i >= 0; --i) ch("0123456789abcdef"[(v >> (4 * i)) & 0xfu]);
    return *this;
  }
  Line& dec(std::int64_t v) noexcept {
    char tmp[24];
    int k = 0;
    const bool negative = v < 0;
    std::uint64_t u = negative ? 0u - static_cast<std::uint64_t>(v) : static_cast<std::uint64_t>(v);
    do {
      tmp[k++] = static_cast<char>('0' + static_cast<int>(u % 10u));
      u /= 10u;
    } while (u != 0u);
    if (negative) ch('-');
    while (k > 0) ch(tmp[--k]);
    return *this;
  }
  /// `x` with 9 significant digits, e.g. -1.23456789e-03 (enough to tell any two floats apart).
  Line& sci(float x) noexcept {
    if (x != x) return text("nan");
    if (x == 0.0f) return text(bits(x) >> 31 ? "-0.00000000e+00" : "0.00000000e+00");
    double d = static_cast<double>(x);
    if (d < 0.0) {
      ch('-');
      d = -d;
    }
    if (d > 3.5e38) return text("inf");
    int e10 = 0;
    while (d >= 10.0) {
      d /= 10.0;
      ++e10;
    }
    while (d < 1.0) {
      d *= 10.0;
      --e10;
    }
    auto m = static_cast<std::int64_t>(d * 1e8 + 0.5);
    if (m >= 1000000000) {
      m /= 10;
      ++e10;
    }
    char digits[10];
    for (int i = 8; i >= 0; --i) {
      digits[i] = static_cast<char>('0' + static_cast<int>(m % 10));
      m /= 10;
    }
    ch(digits[0]).ch('.');
    for (int i = 1; i < 9; ++i) ch(digits[i]);
    ch('e').ch(e10 < 0 ? '-' : '+');
    const int a = e10 < 0 ? -e10 : e10;
    ch(static_cast<char>('0' + a / 10)).ch(static_cast<char>('0' + a % 10));
    return *this;
  }
  /// "name = 0xBITS decimal": the bit pattern is what the host/MCU comparison checks exactly,
  /// the decimal what it checks within a tolerance.
  Line& value(const char* name, float x) noexcept {
    text(name).text(" = ").hex(bits(x), 8).ch(' ').sci(x);
    return *this;
  }
  void print() noexcept {
    ch('\n');
    write(buf_);
    n_ = 0;
    buf_[0] = '\0';
  }

 private:
  char buf_[160]{};
  unsigned n_{0};
};

}  // namespace fw
