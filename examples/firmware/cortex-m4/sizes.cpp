/// @file sizes.cpp
/// @brief One noinline, flattened (everything the header defines inlined into it), externally
/// visible wrapper per `step` so that each shows as its own
/// symbol in `arm-none-eabi-nm --size-sort` and its own line in the -fstack-usage (.su)
/// output. The wrapper's body is the inlined `step`, so its .text size is the step's code
/// (plus a return) and its stack the step's frame. Read by sizes.sh.

#include <servo_uio/position_force_map.hpp>
#include <servo_uio/servo_uio.hpp>

#include "axis_model.hpp"

#define FW_SIZE extern "C" __attribute__((noinline, used, flatten))

using namespace servo_uio;

// --- the per-sample code a drive firmware runs -----------------------------------------------
FW_SIZE float fw_uio_step(Uio<float>& o, const Sample<float>& s) noexcept { return o.step(s); }
FW_SIZE float fw_eso_step(Eso<float>& o, const Sample<float>& s) noexcept { return o.step(s); }
FW_SIZE float fw_ndo_step(Ndo<float>& o, const Sample<float>& s) noexcept { return o.step(s); }
FW_SIZE float fw_smo_step(Smo<float>& o, const Sample<float>& s) noexcept { return o.step(s); }
FW_SIZE void fw_controller_step(const TrackingController<float>& c, float x1, float x2, const ReferencePoint<float>& r,
                                float f, ControlTerms<float>& out) noexcept {
  out = c.step(x1, x2, r, f);
}
FW_SIZE void fw_encoder_step(Encoder<float>& e, float x1, EncoderReading<float>& out) noexcept { out = e.step(x1); }

// --- the position force map (issue 22): N harmonics of one period; the generated sum -----------
FW_SIZE float fw_map_n1(const PositionForceMap<float, 1>& m, float x) noexcept { return m(x); }
FW_SIZE float fw_map_n3(const PositionForceMap<float, 3>& m, float x) noexcept { return m(x); }
FW_SIZE float fw_map_n8(const PositionForceMap<float, 8>& m, float x) noexcept { return m(x); }
FW_SIZE float fw_axis_model_position_force(const axis_model::PositionForce& f, float x) noexcept { return f(x); }
FW_SIZE float fw_axis_model_friction(float v) noexcept { return axis_model::friction(v); }

// --- the recursive identifier (issue 24): nominal clock, and an interval of its own length ----
FW_SIZE bool fw_online_identifier_step(OnlineIdentifier<float>& o, float x, float u) noexcept { return o.step(x, u); }
FW_SIZE bool fw_online_identifier_step_dt(OnlineIdentifier<float>& o, float x, float u, float dt) noexcept {
  return o.step(x, u, dt);
}
/// Its state: an object of sizeof(OnlineIdentifier<float>) bytes, so nm -S shows the size.
extern "C" __attribute__((used)) const unsigned char fw_state_online_identifier[sizeof(OnlineIdentifier<float>)] = {};

// --- start-up (once, in double: soft-float on the M4F) ---------------------------------------
FW_SIZE Status fw_uio_set_params(Uio<float>& o, const Uio<float>::Params& p) noexcept { return o.set_params(p); }
FW_SIZE Status fw_map_n3_set_params(PositionForceMap<float, 3>& m, const PositionForceMap<float, 3>::Params& p) noexcept {
  return m.set_params(p);
}
FW_SIZE Status fw_online_identifier_set_params(OnlineIdentifier<float>& o, const OnlineIdentifier<float>::Params& p) noexcept {
  return o.set_params(p);
}
FW_SIZE Status fw_eso_set_params(Eso<float>& o, const Eso<float>::Params& p) noexcept { return o.set_params(p); }

// --- the simulation (not part of a drive firmware) -------------------------------------------
FW_SIZE void fw_plant_step(Plant<float>& p, float u, float t) noexcept { p.step(u, t); }
FW_SIZE void fw_reference(const SineReference<float>& r, float t, ReferencePoint<float>& out) noexcept { out = r(t); }
FW_SIZE void fw_closed_loop_step(ClosedLoop<float>& l, ClosedLoopRecord<float>& out) noexcept { out = l.step(); }
