// A drive's use of servo_uio in a dozen lines: validate at start-up, then one step per sample.
#include <cstdio>

#include <servo_uio/servo_uio.hpp>

int main() {
  servo_uio::Uio<float>::Params p;
  p.dt = 1e-4f;  // 10 kHz
  const servo_uio::Status s = servo_uio::Uio<float>::validate(p);
  if (!s) {
    std::fprintf(stderr, "invalid %s: %s\n", s.parameter, s.requirement);
    return 1;
  }
  servo_uio::Uio<float> uio(p);
  servo_uio::TrackingController<float> controller;
  float u_prev = 0.0f, u = 0.0f;
  for (int n = 0; n < 100; ++n) {
    const float position = 0.0f, velocity = 0.0f;  // a motor at rest
    const float force = uio.step({position, velocity, u_prev});
    u = controller.step(position, velocity, servo_uio::ReferencePoint<float>{}, force).command;
    u_prev = u;
  }
  // A motor at rest with no voltage: no force, no command.
  const bool ok = uio.estimate() == 0.0f && u == 0.0f;
  std::printf("consumer (%s): servo_uio::core %s\n", SERVO_UIO_CONSUMER_MODE, ok ? "ok" : "WRONG");
  return ok ? 0 : 1;
}
