/// @file libm_check.cpp
/// @brief Prints sinf, cosf and expf (what the core calls in float: the plant's friction,
/// ripple and load, and the reference) and the set-up's double exp/expm1 for deterministic
/// pseudo-random arguments in the ranges the drive-10khz scenario reaches, as bit patterns.
/// Built for the MCU (newlib) and the host (glibc); run.sh diffs the two outputs and reports
/// how many results differ and by how many units in the last place.

#include <cmath>
#include <cstdint>
#include <cstring>

#include "platform.hpp"
#include "report.hpp"

namespace {

constexpr int kCount = 20000;

class Lcg {  // deterministic uniform floats in [lo, hi)
 public:
  float next(float lo, float hi) noexcept {
    state_ = state_ * 6364136223846793005ull + 1442695040888963407ull;
    const auto u = static_cast<std::uint32_t>(state_ >> 40);  // 24 bits
    return lo + (hi - lo) * (static_cast<float>(u) * 0x1p-24f);
  }

 private:
  std::uint64_t state_{0x2545F4914F6CDD1Dull};
};

void emit(fw::Line& l, const char* name, int i, float x, float y) noexcept {
  l.text(name).ch(' ').dec(i).ch(' ').hex(fw::bits(x), 8).ch(' ').hex(fw::bits(y), 8).print();
}

std::uint64_t bits64(double x) noexcept {
  std::uint64_t u;
  std::memcpy(&u, &x, sizeof u);
  return u;
}

}  // namespace

int main() {
  fw::Line l;
  Lcg rng;
  for (int i = 0; i < kCount; ++i) {
    const float x = rng.next(-31.5f, 31.7f);  // ripple: 314 x1 + 0.05 pi, |x1| <= 0.1
    emit(l, "sinf", i, x, std::sin(x));
  }
  for (int i = 0; i < kCount; ++i) {
    const float x = rng.next(0.0f, 12.6f);  // load and reference: 2 pi t, t in [0, 2]
    emit(l, "sinf_t", i, x, std::sin(x));
    emit(l, "cosf_t", i, x, std::cos(x));
  }
  for (int i = 0; i < kCount; ++i) {
    const float x = rng.next(-40.0f, 0.0f);  // friction: -(x2/x_s)^2
    emit(l, "expf", i, x, std::exp(x));
  }
  // Set-up, in double, rounded to float: exp(-dt/k), expm1(-dt/k) for dt/k in (0, 1].
  for (int i = 0; i < 2000; ++i) {
    const double r = -static_cast<double>(rng.next(0.0f, 1.0f));
    const double e = std::exp(r), m = std::expm1(r);
    l.text("exp ").dec(i).ch(' ').hex(bits64(r), 16).ch(' ').hex(bits64(e), 16).ch(' ').hex(fw::bits(static_cast<float>(e)), 8).print();
    l.text("expm1 ").dec(i).ch(' ').hex(bits64(r), 16).ch(' ').hex(bits64(m), 16).ch(' ').hex(fw::bits(static_cast<float>(m)), 8).print();
  }
  fw::write("end\n");
  return 0;
}
