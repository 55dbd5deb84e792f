#pragma once
/// @file encoder.hpp
/// @brief What a drive measures: an incremental encoder quantising position to a resolution,
/// and the velocity as the backward difference of the quantised position.

#include <cstdint>

#include "scalar.hpp"
#include "status.hpp"

namespace servo_uio {

template <typename Scalar>
struct EncoderReading {
  std::int64_t counts{0};  ///< round(x1 / resolution); 0 for an ideal encoder
  Scalar position{0};      ///< counts * resolution (x1 itself for an ideal encoder) [m]
  Scalar velocity{0};      ///< (position_n - position_{n-1}) / dt [m/s]
};

template <typename Scalar>
class Encoder {
 public:
  struct Params {
    Scalar resolution{Scalar(1e-7)};  ///< [m per count]; 0 = ideal (no quantisation)
    Scalar dt{Scalar(1e-4)};          ///< sample time [s]
  };

  static Status validate(const Params& p) noexcept {
    if (!is_finite(p.resolution) || p.resolution < Scalar(0)) return Status::invalid("encoder_resolution", "finite and >= 0 (0 = ideal)");
    if (!is_positive(p.dt)) return Status::invalid("dt", "finite and > 0");
    return Status::success();
  }

  explicit Encoder(const Params& p = Params{}) noexcept { set_params(p); }

  Status set_params(const Params& p) noexcept {
    const Status s = validate(p);
    if (s) {
      params_ = p;
      inv_dt_ = Scalar(1) / p.dt;
      reset();
    }
    return s;
  }

  /// Forgets the previous reading: the next reading has zero velocity.
  void reset() noexcept {
    last_ = EncoderReading<Scalar>{};
    started_ = false;
  }

  /// Starts the difference from a known `position` (e.g. the drive's position at power-up).
  void reset(Scalar position) noexcept {
    last_ = quantise(position);
    started_ = true;
  }

  EncoderReading<Scalar> step(Scalar position) noexcept {
    EncoderReading<Scalar> r = quantise(position);
    r.velocity = started_ ? (r.position - last_.position) * inv_dt_ : Scalar(0);
    started_ = true;
    last_ = r;
    return r;
  }

  const Params& params() const noexcept { return params_; }

 private:
  EncoderReading<Scalar> quantise(Scalar position) const noexcept {
    EncoderReading<Scalar> r;
    if (params_.resolution > Scalar(0)) {
      // lround (long): on a 32-bit MCU llround pulls in ~1.7 KB of soft-double helpers; +-2^31
      // counts cover +-214 m at 0.1 um.
      r.counts = static_cast<std::int64_t>(std::lround(position / params_.resolution));
      r.position = static_cast<Scalar>(r.counts) * params_.resolution;
    } else {
      r.position = position;
    }
    return r;
  }

  Params params_{};
  Scalar inv_dt_{0};
  EncoderReading<Scalar> last_{};
  bool started_{false};
};

}  // namespace servo_uio
