#pragma once
/// @file status.hpp
/// @brief Parameter validation result shared by every servo_uio component.
///
/// Validation happens once, when parameters are set; `step()` never checks and never throws.
/// A `Status` carries static strings only (no heap): the name of the offending parameter and
/// the requirement it breaks, so a host binding can raise an error naming the parameter.

#include <cstdint>

namespace servo_uio {

enum class StatusCode : std::uint8_t {
  ok = 0,
  invalid_parameter = 1,
};

struct Status {
  StatusCode code{StatusCode::ok};
  /// Name of the offending parameter ("" when ok).
  const char* parameter{""};
  /// The requirement it breaks, e.g. "> 0" ("" when ok).
  const char* requirement{""};

  constexpr bool ok() const noexcept { return code == StatusCode::ok; }
  constexpr explicit operator bool() const noexcept { return ok(); }

  static constexpr Status success() noexcept { return Status{}; }
  static constexpr Status invalid(const char* parameter, const char* requirement) noexcept {
    return Status{StatusCode::invalid_parameter, parameter, requirement};
  }
};

/// First failing status of several, or success.
constexpr Status first_error(Status s) noexcept { return s; }
template <typename... Rest>
constexpr Status first_error(Status s, Rest... rest) noexcept {
  return s.ok() ? first_error(rest...) : s;
}

}  // namespace servo_uio
