/// @file startup.cpp
/// @brief Minimal Cortex-M4F start-up for QEMU's mps2-an386 (works on any ARMv7E-M part with
/// the linker script's symbols): vector table, reset handler (FPU on, .data copied, .bss
/// zeroed, static constructors run, main called), fault handlers that report over
/// semihosting and exit non-zero.

#include <cstdint>

#include "platform.hpp"

extern "C" {
// Linker-script symbols (mps2-an386.ld).
extern std::uint32_t __stack_top;
extern std::uint32_t __data_load;
extern std::uint32_t __data_start;
extern std::uint32_t __data_end;
extern std::uint32_t __bss_start;
extern std::uint32_t __bss_end;
extern std::uint32_t __stack_bottom;
using InitFunction = void (*)();
extern InitFunction __init_array_start[];
extern InitFunction __init_array_end[];

int main();
void Reset_Handler();
[[noreturn]] void start_c();
void Default_Handler();
void HardFault_Handler();
}

namespace {

constexpr std::uint32_t kStackPaint = 0x5A17C0DEu;

[[noreturn]] void fault(const char* what) noexcept {
  fw::write("fault: ");
  fw::write(what);
  fw::write("\n");
  fw::exit(4);
}

}  // namespace

extern "C" {

void HardFault_Handler() { fault("HardFault"); }
void MemManage_Handler() { fault("MemManage"); }
void BusFault_Handler() { fault("BusFault"); }
void UsageFault_Handler() { fault("UsageFault"); }
void Default_Handler() { fault("unexpected interrupt"); }

/// Runs before anything touches the FPU: C/C++ code built with -mfloat-abi=hard may use the
/// VFP registers anywhere (even to copy memory), and they fault until CP10/CP11 are enabled.
__attribute__((naked, noreturn)) void Reset_Handler() {
  asm volatile(
      "ldr r0, =0xE000ED88\n\t"  // SCB->CPACR
      "ldr r1, [r0]\n\t"
      "orr r1, r1, #(0xF << 20)\n\t"  // CP10, CP11: full access
      "str r1, [r0]\n\t"
      "dsb\n\t"
      "isb\n\t"
      "ldr r0, =__stack_top\n\t"
      "mov sp, r0\n\t"
      "b start_c\n\t"
      ".ltorg");
}

[[noreturn]] void start_c() {
  // The loops go through volatile pointers so that GCC does not turn them into memcpy/memset
  // calls (harmless, but this file then needs nothing from libc).
  volatile std::uint32_t* src = &__data_load;
  for (volatile std::uint32_t* dst = &__data_start; dst < &__data_end;) *dst++ = *src++;
  for (volatile std::uint32_t* dst = &__bss_start; dst < &__bss_end;) *dst++ = 0u;
  // Paint the stack below the current frame so that fw::stack_used() can report the
  // high-water mark.
  std::uintptr_t sp;
  asm volatile("mov %0, sp" : "=r"(sp));
  const std::uintptr_t paint_end = sp - 64u;
  for (volatile std::uint32_t* p = &__stack_bottom; reinterpret_cast<std::uintptr_t>(p) < paint_end;) *p++ = kStackPaint;
  for (InitFunction* f = __init_array_start; f < __init_array_end; ++f) (*f)();
  fw::exit(main());
}

}  // extern "C"

namespace fw {

unsigned long stack_used() noexcept {
  const volatile std::uint32_t* p = &__stack_bottom;
  while (p < &__stack_top && *p == kStackPaint) ++p;
  return static_cast<unsigned long>(reinterpret_cast<std::uintptr_t>(&__stack_top) - reinterpret_cast<std::uintptr_t>(p));
}

}  // namespace fw

namespace {

using Vector = void (*)();

constexpr int kExternalInterrupts = 32;  // AN386: 32 external interrupts (QEMU num-irq = 32)

struct VectorTable {
  std::uint32_t* initial_stack;
  Vector core[15];
  Vector external[kExternalInterrupts];
};

}  // namespace

// Placed at 0x00000000 by the linker script (section .vectors, KEEP).
extern "C" __attribute__((section(".vectors"), used)) const VectorTable vector_table = {
    &__stack_top,
    {
        Reset_Handler,       // 1  Reset
        Default_Handler,     // 2  NMI
        HardFault_Handler,   // 3  HardFault
        MemManage_Handler,   // 4  MemManage
        BusFault_Handler,    // 5  BusFault
        UsageFault_Handler,  // 6  UsageFault
        nullptr, nullptr, nullptr, nullptr,
        Default_Handler,     // 11 SVCall
        Default_Handler,     // 12 DebugMonitor
        nullptr,
        Default_Handler,     // 14 PendSV
        Default_Handler,     // 15 SysTick
    },
    {
        Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
        Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
        Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
        Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
        Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
        Default_Handler, Default_Handler,
    },
};
