#!/usr/bin/env python3
"""An *estimate* of Cortex-M4F cycles per kernel call of map_bench.elf, from QEMU's execution trace.

  cycle_estimate.py MAP_BENCH.elf [--qemu qemu-system-arm] [--nm arm-none-eabi-nm]

QEMU models no timing and mps2-an386 has no DWT, so map_bench counts executed instructions.
This script runs the image once more with `-d in_asm,exec,nochain` (every executed translation
block, and the instructions of each), charges each kernel call from `loop_units` with the
instructions executed until control is back in `loop_units` (the kernel and the libm it calls),
and prices every executed instruction by the Cortex-M4 timing tables (ARM DDI 0439B, table 3-1;
FPv4-SP, table 7-1), memory without wait states:

- data processing, multiply, MOV/CMP, IT, VADD/VSUB/VMUL/VNMUL/VNEG/VABS/VCVT/VCMP/VMOV/VMRS: 1;
  MLA/MLS, VMLA/VMLS/VNMLA: 3 (FP) or 2 (integer); VDIV/VSQRT: 14; SDIV/UDIV: 12 (at most);
- LDR/STR (any width), VLDR/VSTR: 2; LDRD/STRD: 3; LDM/STM/PUSH/POP N registers: 1 + N;
  VPUSH/VPOP/VLDM/VSTM N words: 1 + N;
- a branch (B, BL, BX, BLX, POP/LDR into pc) that is taken: 1 + P, P the pipeline refill, 1 .. 3;
  not taken: 1.

Printed: instructions per call (to check against map_bench's count) and cycles per call with
P = 1 and P = 3. It is a model of the documented timings, not a measurement: no flash wait
states, no bus contention, consecutive loads not pipelined (an upper bound for them), IT folding
ignored.
"""
import argparse
import os
import re
import subprocess
import sys
import tempfile
from collections import defaultdict

KERNELS = ("k_empty", "k_map1", "k_map3", "k_map8", "k_axis", "k_libm", "k_uio")


def symbols(nm, elf):
    out = subprocess.run([nm, "-S", "-C", elf], capture_output=True, text=True, check=True).stdout
    table = {}
    for line in out.splitlines():
        parts = line.split(None, 3)
        if len(parts) == 4 and parts[2] in "tTwW":
            name = parts[3].replace("(anonymous namespace)::", "").split("(")[0].split("::")[-1]
            table.setdefault(name, (int(parts[0], 16), int(parts[1], 16)))
    return table


def cost(mnemonic, operands):
    """(cycles without the refill, is a branch) of one instruction."""
    m = mnemonic.lower()
    base = re.sub(r"(eq|ne|cs|hs|cc|lo|mi|pl|vs|vc|hi|ls|ge|lt|gt|le|al)?(\.w|\.n)?$", "", m)
    regs = len(re.findall(r"\b[rsd]\d+\b|\blr\b|\bpc\b|\bip\b|\bsp\b", operands)) if "{" in operands else 0
    writes_pc = "pc" in operands.split(",")[0] or ("{" in operands and "pc" in operands and base in ("pop", "ldm", "ldmia"))
    if base in ("b", "bl", "bx", "blx", "cbz", "cbnz", "tbb", "tbh"):
        return 1, True
    if base in ("pop", "push", "ldm", "ldmia", "ldmdb", "stm", "stmia", "stmdb"):
        return 1 + regs, writes_pc
    if base in ("vpush", "vpop", "vldm", "vstm", "vldmia", "vstmia", "vstmdb", "vldmdb"):
        words = 0
        for r in re.findall(r"\b([sd])(\d+)(?:-[sd](\d+))?", operands):
            n = 1 if not r[2] else int(r[2]) - int(r[1]) + 1
            words += n * (2 if r[0] == "d" else 1)
        return 1 + words, False
    if base.startswith(("vdiv", "vsqrt")):
        return 14, False
    if base.startswith(("vmla", "vmls", "vnmla", "vnmls", "vfma", "vfms")):
        return 3, False
    if base.startswith(("vldr", "vstr")):
        return 2, False
    if base in ("ldrd", "strd"):
        return 3, False
    if base.startswith(("ldr", "str")):
        return 2, writes_pc
    if base in ("mla", "mls"):
        return 2, False
    if base in ("sdiv", "udiv"):
        return 12, False
    return 1, writes_pc


def main(argv):
    ap = argparse.ArgumentParser()
    ap.add_argument("elf")
    ap.add_argument("--qemu", default="qemu-system-arm")
    ap.add_argument("--nm", default="arm-none-eabi-nm")
    args = ap.parse_args(argv)
    syms = symbols(args.nm, args.elf)
    loop_lo, loop_size = syms["loop_units"]
    entries = {syms[k][0]: k for k in KERNELS}
    with tempfile.TemporaryDirectory() as tmp:
        log = os.path.join(tmp, "trace.log")
        subprocess.run([args.qemu, "-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none",
                        "-icount", "shift=0", "-semihosting-config", "enable=on,target=native", "-kernel", args.elf,
                        "-d", "in_asm,exec,nochain", "-D", log], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                       stdin=subprocess.DEVNULL, check=True, timeout=600)
        blocks = {}  # start pc -> [(pc, size, mnemonic, operands)], the latest translation
        calls, insns, fixed, refills = defaultdict(int), defaultdict(int), defaultdict(int), defaultdict(int)
        state = {"charged": None, "prev": -1, "pending": None}

        def executed(pc):
            """One executed block at pc: settle the previous one (taken branch?), charge this one."""
            pending = state["pending"]
            if pending is not None:
                kernel, block = pending
                addr, size, mnem, ops = block[-1]
                if cost(mnem, ops)[1] and pc != addr + size:
                    refills[kernel] += 1
            state["pending"] = None
            in_loop = loop_lo <= pc < loop_lo + loop_size
            if in_loop:
                state["charged"] = None
            else:
                if pc in entries and loop_lo <= state["prev"] < loop_lo + loop_size:
                    state["charged"] = entries[pc]
                    calls[entries[pc]] += 1
                kernel = state["charged"]
                block = blocks.get(pc)
                if kernel is not None and block:
                    for _, _, mnem, ops in block:
                        insns[kernel] += 1
                        fixed[kernel] += cost(mnem, ops)[0]
                    state["pending"] = (kernel, block)
            state["prev"] = pc

        current = None
        insn = re.compile(r"^0x([0-9a-f]+):\s+([0-9a-f]{4}(?: [0-9a-f]{4})?)\s+(\S+)\s*(.*)$")
        with open(log, encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.startswith("Trace "):
                    current = None
                    executed(int(line.split("[", 1)[1].split("/")[1], 16))
                elif line.startswith("IN:"):
                    current = []
                elif current is not None:
                    m = insn.match(line.strip())
                    if m:
                        if not current:
                            blocks[int(m.group(1), 16)] = current
                        current.append((int(m.group(1), 16), 2 * len(m.group(2).split()), m.group(3), m.group(4)))
                    elif not line.strip() and current:
                        current = None
    print("kernel               calls  instructions/call  cycles/call (P = 1 .. 3)")
    for k in KERNELS:
        n = calls[k]
        if not n:
            print(f"{k:<20} {n:>5}  (no calls traced)")
            continue
        lo = (fixed[k] + refills[k]) / n
        hi = (fixed[k] + 3 * refills[k]) / n
        print(f"{k:<20} {n:>5}  {insns[k] / n:>17.1f}  {lo:>7.1f} .. {hi:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
