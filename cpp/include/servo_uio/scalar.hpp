#pragma once
/// @file scalar.hpp
/// @brief Small scalar helpers routed through `std::` overloads so a `float` build never
/// promotes to `double` (checked with -Wdouble-promotion).

#include <cmath>
#include <type_traits>

namespace servo_uio {

/// sign(x) with sign(0) = 0, as in the paper's friction model and the sliding-mode observer.
template <typename Scalar>
constexpr Scalar sign(Scalar x) noexcept {
  static_assert(std::is_floating_point<Scalar>::value, "Scalar must be a floating-point type");
  return x > Scalar(0) ? Scalar(1) : (x < Scalar(0) ? Scalar(-1) : Scalar(0));
}

template <typename Scalar>
inline bool is_finite(Scalar x) noexcept {
  return std::isfinite(x);
}

/// True when x is finite and strictly positive.
template <typename Scalar>
inline bool is_positive(Scalar x) noexcept {
  return std::isfinite(x) && x > Scalar(0);
}

/// Zero-order-hold pole of 1/(tau s + 1) over one sample dt: exp(-dt/tau), and 1 - exp(-dt/tau)
/// computed without cancellation. Evaluated in double (at set-up, never in `step`) and rounded
/// once to Scalar, so a float build on an MCU and on a host get the same coefficients.
template <typename Scalar>
struct ZohPole {
  Scalar pole;        ///< exp(-dt/tau)
  Scalar complement;  ///< 1 - exp(-dt/tau)
};

template <typename Scalar>
inline ZohPole<Scalar> zoh_pole(Scalar dt, Scalar tau) noexcept {
  const double r = -static_cast<double>(dt) / static_cast<double>(tau);
  return ZohPole<Scalar>{static_cast<Scalar>(std::exp(r)), static_cast<Scalar>(-std::expm1(r))};
}

}  // namespace servo_uio
