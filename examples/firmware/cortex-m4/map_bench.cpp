/// @file map_bench.cpp
/// @brief What one evaluation of the position force map costs on the Cortex-M4F:
/// `PositionForceMap<float, N>` for N = 1, 3, 8 harmonics, the generated `axis_model::PositionForce`
/// (N = 1 gravity + N = 3 cogging), and for scale the libm calls alone and `Uio<float>::step`.
///
/// Counting: the DWT cycle counter (CYCCNT) when the core has one (a real M4F: DWT_CTRL reads
/// non-zero); QEMU's mps2-an386 has no DWT (DWT_CTRL and CYCCNT read 0) and models no cycles, so
/// there the image counts *executed instructions* instead: SysTick on the processor clock under
/// `qemu-system-arm -icount shift=0` advances with the instruction count; the scale (instructions
/// per tick) is calibrated here on a loop of a known length (`subs; bne`: 2 instructions a turn).
/// run.sh runs it that way; each kernel is called through a noinline function over 1024 positions
/// spread over many periods (the libm paths depend on the octant of the phase), the loop's own
/// cost (an empty noinline call) subtracted. Stack: the stack painted below the caller, one call
/// made, the deepest word touched found (libm included; -fstack-usage in sizes.sh gives the
/// static frames).
///
/// Output: `bench.<kernel> = <per evaluation> <unit>` and `stack.<kernel> = <bytes>`.

#include <cmath>
#include <cstdint>

#include <servo_uio/position_force_map.hpp>
#include <servo_uio/uio.hpp>

#include "axis_model.hpp"
#include "instruction_counter.hpp"
#include "platform.hpp"
#include "report.hpp"

namespace {

constexpr int kPositions = 1024;
float positions[kPositions];
volatile float sink;

using namespace instruction_counter;

using Map1 = servo_uio::PositionForceMap<float, 1>;
using Map3 = servo_uio::PositionForceMap<float, 3>;
using Map8 = servo_uio::PositionForceMap<float, 8>;
Map1 map1;
Map3 map3;
Map8 map8;
axis_model::PositionForce axis;
servo_uio::Uio<float> uio(axis_model::uio_params);

__attribute__((noinline)) float k_empty(float x) noexcept {
  asm volatile("" ::: "memory");
  return x;
}
__attribute__((noinline)) float k_map1(float x) noexcept { return map1(x); }
__attribute__((noinline)) float k_map3(float x) noexcept { return map3(x); }
__attribute__((noinline)) float k_map8(float x) noexcept { return map8(x); }
__attribute__((noinline)) float k_axis(float x) noexcept { return axis(x); }
__attribute__((noinline)) float k_libm(float x) noexcept {
  const float turns = x * 0.159154937f;
  const float theta = 6.28318548f * (turns - std::floor(turns));
  return std::sin(theta) + std::cos(theta);
}
__attribute__((noinline)) float k_uio(float x) noexcept { return uio.step({x, x, x}); }

using Kernel = float (*)(float) noexcept;

float loop_units(Kernel k) noexcept {
  float acc = 0.0f;
  const std::uint32_t t0 = now();
  for (int i = 0; i < kPositions; ++i) acc += k(positions[i]);
  const std::uint32_t t1 = now();
  sink = acc;
  return static_cast<float>(elapsed(t0, t1)) * (dwt ? 1.0f : per_tick);
}

/// Stack bytes one call of `k` touches below the caller's frame.
__attribute__((noinline)) std::uint32_t stack_of(Kernel k, float x) noexcept {
  constexpr std::uint32_t paint = 0x5AA5C33Cu;
  std::uint32_t* sp;
  asm volatile("mov %0, sp" : "=r"(sp));
  std::uint32_t* const top = sp;  // the call below pushes from sp - 4 down (no red zone on ARM)
  for (std::uint32_t* p = top - 1024; p < top; ++p) *reinterpret_cast<volatile std::uint32_t*>(p) = paint;
  sink = k(x);
  std::uint32_t* p = top - 1024;
  while (p < top && *reinterpret_cast<volatile std::uint32_t*>(p) == paint) ++p;
  return static_cast<std::uint32_t>(reinterpret_cast<std::uintptr_t>(sp) - reinterpret_cast<std::uintptr_t>(p));
}

template <typename Map>
servo_uio::Status set_up(Map& m) noexcept {
  typename Map::Params p;
  p.period = 0.2617994f;  // 2 pi / 24
  p.harmonics = Map::capacity;
  for (int i = 0; i < Map::capacity; ++i) {
    p.amplitude[i] = 0.02f / static_cast<float>(i + 1);
    p.phase[i] = 0.3f * static_cast<float>(i + 1);
  }
  return m.set_params(p);
}

}  // namespace

int main() {
  fw::write("# position force map on the Cortex-M4F: cost of one evaluation\n");
  const servo_uio::Status st =
      servo_uio::first_error(set_up(map1), set_up(map3), set_up(map8), axis.set_params());
  if (!st) {
    fw::write("map_bench: parameters rejected\n");
    return 2;
  }
  // positions spread over many periods of both terms (-40 .. 40 rad, no regular grid)
  for (int i = 0; i < kPositions; ++i) positions[i] = -40.0f + 80.0f * (static_cast<float>(i) + 0.318f) / kPositions;

  counter_start();
  calibrate();
  fw::Line l;
  const char* unit = dwt ? "cycles" : "instructions";
  l.text(dwt ? "# counter: DWT CYCCNT (cycles)" : "# counter: SysTick under qemu -icount (executed instructions, no cycles)")
      .print();
  if (!dwt) {
    l.text("# calibration: instructions per SysTick tick = ").dec(static_cast<std::int64_t>(per_tick + 0.5f)).print();
  }
  const float base = loop_units(k_empty);
  struct Row {
    const char* name;
    Kernel kernel;
  };
  const Row rows[] = {{"map_n1", k_map1}, {"map_n3", k_map3}, {"map_n8", k_map8}, {"axis_model", k_axis},
                      {"libm_floor_sin_cos", k_libm}, {"uio_step", k_uio}};
  for (const Row& r : rows) {
    const float units = (loop_units(r.kernel) - base) / static_cast<float>(kPositions);
    l.text("bench.").text(r.name).text(" = ").dec(static_cast<std::int64_t>(units * 10.0f + 0.5f) / 10)
        .ch('.').dec(static_cast<std::int64_t>(units * 10.0f + 0.5f) % 10).ch(' ').text(unit).print();
  }
  l.text("# loop overhead (call + accumulate) per position, subtracted = ")
      .dec(static_cast<std::int64_t>(base / static_cast<float>(kPositions) + 0.5f)).ch(' ').text(unit).print();
  for (const Row& r : rows) {
    std::uint32_t worst = 0;
    for (int i = 0; i < kPositions; i += 97) {
      const std::uint32_t s = stack_of(r.kernel, positions[i]);
      worst = s > worst ? s : worst;
    }
    l.text("stack.").text(r.name).text(" = ").dec(static_cast<std::int64_t>(worst)).text(" bytes").print();
  }
  fw::write("result = PASS\n");
  return 0;
}
