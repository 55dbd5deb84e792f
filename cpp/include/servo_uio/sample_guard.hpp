#pragma once
/// @file sample_guard.hpp
/// @brief The bad-sample policy, for any estimator: a sample that is not finite or is out of
/// range is never fed to the estimator; the last good estimate is held while samples are bad,
/// and the estimator restarts (reset, from the position of the first good sample for the
/// position-input UIO) at the first good sample after a bad span. One bad sample therefore
/// cannot poison the estimator's state, and no state is carried across a hole in the data.
/// The Python replay applies the same policy to logs (docs/errors.md).
///
/// `max_bridge` relaxes the restart: a bad span of at most that many samples is bridged, the
/// estimator keeping its state (a drive that loses one encoder read in a while may prefer it:
/// a restart brings the start-up transient back). 0 (the default) always restarts.

#include <cstdint>
#include <type_traits>
#include <utility>

#include "sample.hpp"
#include "scalar.hpp"
#include "status.hpp"

namespace servo_uio {

/// Largest magnitudes accepted as physical (beyond them a sample is a fault, not a motion).
template <typename Scalar>
struct SampleLimits {
  Scalar position{Scalar(1e3)};  ///< |x1| [m]
  Scalar velocity{Scalar(1e3)};  ///< |x2| [m/s]
  Scalar voltage{Scalar(1e6)};   ///< |u| [V]

  Status validate() const noexcept {
    if (!is_positive(position)) return Status::invalid("max_position", "finite and > 0");
    if (!is_positive(velocity)) return Status::invalid("max_velocity", "finite and > 0");
    if (!is_positive(voltage)) return Status::invalid("max_voltage", "finite and > 0");
    return Status::success();
  }
};

enum class SampleFault : std::uint8_t {
  none = 0,
  non_finite = 1,    ///< NaN or Inf in position, velocity or voltage
  out_of_range = 2,  ///< beyond SampleLimits
};

template <typename Scalar>
inline SampleFault check_sample(const Sample<Scalar>& s, const SampleLimits<Scalar>& lim) noexcept {
  if (!is_finite(s.position) || !is_finite(s.velocity) || !is_finite(s.voltage)) return SampleFault::non_finite;
  if (std::fabs(s.position) > lim.position || std::fabs(s.velocity) > lim.velocity || std::fabs(s.voltage) > lim.voltage)
    return SampleFault::out_of_range;
  return SampleFault::none;
}

namespace detail {
template <typename E, typename S, typename = void>
struct has_position_reset : std::false_type {};
template <typename E, typename S>
struct has_position_reset<E, S, decltype(std::declval<E&>().reset(std::declval<S>()))> : std::true_type {};
}  // namespace detail

template <typename Estimator>
class Guarded {
 public:
  using Scalar = typename std::decay<decltype(std::declval<const Estimator&>().estimate())>::type;

  explicit Guarded(const Estimator& estimator, const SampleLimits<Scalar>& limits = SampleLimits<Scalar>{},
                   std::uint32_t max_bridge = 0) noexcept
      : estimator_(estimator), limits_(limits), max_bridge_(max_bridge) {}

  /// F_hat(t_n) for a good sample; the held estimate for a bad one (see last_fault()).
  Scalar step(const Sample<Scalar>& s) noexcept {
    fault_ = check_sample(s, limits_);
    if (fault_ != SampleFault::none) {
      ++rejected_;
      ++span_;
      return held_;
    }
    if (span_ > 0) {
      if (span_ > max_bridge_) {
        restart(s);
        ++restarts_;
      }
      span_ = 0;
    }
    held_ = estimator_.step(s);
    return held_;
  }

  void reset() noexcept {
    estimator_.reset();
    held_ = Scalar(0);
    span_ = 0;
    fault_ = SampleFault::none;
  }

  Scalar estimate() const noexcept { return held_; }
  SampleFault last_fault() const noexcept { return fault_; }
  bool in_fault() const noexcept { return span_ > 0; }
  std::uint64_t rejected() const noexcept { return rejected_; }
  std::uint64_t restarts() const noexcept { return restarts_; }
  const Estimator& estimator() const noexcept { return estimator_; }
  const SampleLimits<Scalar>& limits() const noexcept { return limits_; }

 private:
  void restart(const Sample<Scalar>& s) noexcept {
    restart_impl(s, detail::has_position_reset<Estimator, Scalar>{});
  }
  void restart_impl(const Sample<Scalar>& s, std::true_type) noexcept { estimator_.reset(s.position); }
  void restart_impl(const Sample<Scalar>&, std::false_type) noexcept { estimator_.reset(); }

  Estimator estimator_;
  SampleLimits<Scalar> limits_;
  std::uint32_t max_bridge_;
  Scalar held_{0};
  std::uint32_t span_{0};
  SampleFault fault_{SampleFault::none};
  std::uint64_t rejected_{0};
  std::uint64_t restarts_{0};
};

}  // namespace servo_uio
