/// @file portable_libm.cpp
/// @brief Diagnostic build option (SERVO_UIO_FW_PORTABLE_LIBM): replaces the C library's
/// sinf, cosf, sincosf and expf by one implementation shared by the MCU and the host, made
/// of IEEE-754 double + - * only (range reduction, polynomial, one rounding to float), so the
/// same argument gives the same bits on any platform built with -ffp-contract=off.
///
/// Its purpose is to show that the C library's float functions are the only reason the
/// closed-loop digests of newlib and glibc differ: with this file linked into both, they are
/// bit-identical. It is not a recommendation to interpose libm symbols in a product (see
/// docs/firmware.md for the fix proposed for the headers: a math customisation point).
/// Accuracy: below 1 ulp of float (the double kernels are good to ~1e-16 relative).

#include <cstdint>
#include <cstring>

namespace {

// pi/2 in three parts (Cody-Waite): k * kPio2Hi exact for |k| < 2^20.
constexpr double kPio2Hi = 1.57079632673412561417e+00;  // 33 bits of pi/2
constexpr double kPio2Mid = 6.07710050650619224932e-11;
constexpr double kPio2Lo = 2.02226624879595063154e-21;
constexpr double kTwoOverPi = 6.36619772367581382433e-01;
constexpr double kLn2Hi = 6.93147180369123816490e-01;  // 32 bits of ln 2
constexpr double kLn2Lo = 1.90821492927058770002e-10;
constexpr double kInvLn2 = 1.44269504088896338700e+00;

double round_to_int(double x) noexcept {  // nearest integer, ties away (|x| < 2^31)
  return x >= 0.0 ? static_cast<double>(static_cast<std::int64_t>(x + 0.5))
                  : -static_cast<double>(static_cast<std::int64_t>(0.5 - x));
}

/// sin(r) and cos(r) for |r| <= pi/4 + tiny: Taylor series, Horner, to degree 17/18.
double sin_kernel(double r) noexcept {
  const double z = r * r;
  double p = 1.0 / 355687428096000.0;                // 1/17!
  p = p * z - 1.0 / 1307674368000.0;                 // 1/15!
  p = p * z + 1.0 / 6227020800.0;                    // 1/13!
  p = p * z - 1.0 / 39916800.0;                      // 1/11!
  p = p * z + 1.0 / 362880.0;                        // 1/9!
  p = p * z - 1.0 / 5040.0;                          // 1/7!
  p = p * z + 1.0 / 120.0;                           // 1/5!
  p = p * z - 1.0 / 6.0;                             // 1/3!
  return r + r * z * p;
}
double cos_kernel(double r) noexcept {
  const double z = r * r;
  double p = -1.0 / 6402373705728000.0;              // 1/18!
  p = p * z + 1.0 / 20922789888000.0;                // 1/16!
  p = p * z - 1.0 / 87178291200.0;                   // 1/14!
  p = p * z + 1.0 / 479001600.0;                     // 1/12!
  p = p * z - 1.0 / 3628800.0;                       // 1/10!
  p = p * z + 1.0 / 40320.0;                         // 1/8!
  p = p * z - 1.0 / 720.0;                           // 1/6!
  p = p * z + 1.0 / 24.0;                            // 1/4!
  return 1.0 - 0.5 * z + z * z * p;
}

/// x = k pi/2 + r with |r| <= pi/4 (for the |x| < 2^20 of a simulation; larger x keep the
/// sign and magnitude bounds but lose accuracy).
double reduce(double x, int& quadrant) noexcept {
  const double k = round_to_int(x * kTwoOverPi);
  quadrant = static_cast<int>(static_cast<std::int64_t>(k) & 3);
  return ((x - k * kPio2Hi) - k * kPio2Mid) - k * kPio2Lo;
}

void sincos_double(double x, double& s, double& c) noexcept {
  int q = 0;
  const double r = reduce(x, q);
  const double sr = sin_kernel(r), cr = cos_kernel(r);
  switch (q) {
    case 0: s = sr; c = cr; break;
    case 1: s = cr; c = -sr; break;
    case 2: s = -sr; c = -cr; break;
    default: s = -cr; c = sr; break;
  }
}

double exp_double(double x) noexcept {
  if (x > 709.0) return 1e308 * 10.0;  // +inf
  if (x < -745.0) return 0.0;
  const double k = round_to_int(x * kInvLn2);
  const double r = (x - k * kLn2Hi) - k * kLn2Lo;  // |r| <= ln2/2
  // e^r: Taylor to degree 13 (|r|^14/14! < 2e-17).
  double p = 1.0 / 6227020800.0;
  const double inv[] = {1.0 / 479001600.0, 1.0 / 39916800.0, 1.0 / 3628800.0, 1.0 / 362880.0, 1.0 / 40320.0,
                        1.0 / 5040.0,      1.0 / 720.0,      1.0 / 120.0,     1.0 / 24.0,     1.0 / 6.0,
                        0.5,               1.0,              1.0};
  for (double a : inv) p = p * r + a;
  // times 2^k, in two steps so that 2^k stays a normal double
  auto n = static_cast<std::int64_t>(k);
  double scale = 1.0;
  const double two = n >= 0 ? 2.0 : 0.5;
  for (std::int64_t i = n >= 0 ? n : -n; i > 0; --i) scale *= two;
  return p * scale;
}

bool not_finite(float x) noexcept {
  std::uint32_t u;
  std::memcpy(&u, &x, sizeof u);
  return (u & 0x7f800000u) == 0x7f800000u;
}

}  // namespace

extern "C" {

float sinf(float x) {
  if (not_finite(x)) return x - x;
  double s, c;
  sincos_double(static_cast<double>(x), s, c);
  return static_cast<float>(s);
}

float cosf(float x) {
  if (not_finite(x)) return x - x;
  double s, c;
  sincos_double(static_cast<double>(x), s, c);
  return static_cast<float>(c);
}

// GCC fuses sin(x) and cos(x) of the same x into sincosf on glibc targets.
void sincosf(float x, float* s, float* c) {
  *s = sinf(x);
  *c = cosf(x);
}

float expf(float x) {
  if (x != x) return x;
  return static_cast<float>(exp_double(static_cast<double>(x)));
}

}  // extern "C"
