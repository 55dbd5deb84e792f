#pragma once
/// @file instruction_counter.hpp
/// @brief The benches' counter (map_bench.cpp, online_bench.cpp): DWT CYCCNT when the core has
/// one (cycles on a real Cortex-M4F), else SysTick, which under `qemu-system-arm -icount shift=0`
/// advances with the executed instructions; `calibrate()` measures the instructions per tick on
/// a `subs; bne` loop of known length (2 instructions a turn). On the host (no `__arm__`) the
/// counter is absent (`kCounter` false, every reading 0).

#include <cstdint>

namespace instruction_counter {

inline bool dwt = false;         ///< the core has a DWT cycle counter (readings are cycles)
inline float per_tick = 1.0f;    ///< instructions per SysTick tick (QEMU -icount), calibrated

#if defined(__arm__)
inline volatile std::uint32_t& reg(std::uintptr_t address) {
  return *reinterpret_cast<volatile std::uint32_t*>(address);
}
constexpr std::uintptr_t kDemcr = 0xE000EDFCu, kDwtCtrl = 0xE0001000u, kDwtCyccnt = 0xE0001004u;
constexpr std::uintptr_t kSystCsr = 0xE000E010u, kSystRvr = 0xE000E014u, kSystCvr = 0xE000E018u;
constexpr bool kCounter = true;

inline void counter_start() noexcept {
  reg(kDemcr) = reg(kDemcr) | (1u << 24);  // TRCENA
  dwt = reg(kDwtCtrl) != 0u;
  if (dwt) {
    reg(kDwtCyccnt) = 0u;
    reg(kDwtCtrl) = reg(kDwtCtrl) | 1u;  // CYCCNTENA
  }
  reg(kSystRvr) = 0xFFFFFFu;
  reg(kSystCvr) = 0u;
  reg(kSystCsr) = 5u;  // processor clock, enabled, no interrupt
}

inline std::uint32_t now() noexcept { return dwt ? reg(kDwtCyccnt) : (0xFFFFFFu - reg(kSystCvr)); }
inline std::uint32_t elapsed(std::uint32_t t0, std::uint32_t t1) noexcept {
  return dwt ? t1 - t0 : (t1 - t0) & 0xFFFFFFu;
}

inline void calibrate() noexcept {
  if (dwt) return;
  constexpr std::uint32_t turns = 200000u;
  std::uint32_t r = turns;
  const std::uint32_t t0 = now();
  asm volatile("1: subs %0, %0, #1\n\t bne 1b" : "+r"(r));
  const std::uint32_t t1 = now();
  per_tick = static_cast<float>(2u * turns) / static_cast<float>(elapsed(t0, t1));
}
#else
constexpr bool kCounter = false;
inline void counter_start() noexcept {}
inline std::uint32_t now() noexcept { return 0u; }
inline std::uint32_t elapsed(std::uint32_t, std::uint32_t) noexcept { return 0u; }
inline void calibrate() noexcept {}
#endif

}  // namespace instruction_counter
