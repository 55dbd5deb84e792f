#!/usr/bin/env python3
"""An *estimate* of Cortex-M4F cycles per kernel call of map_bench.elf, from QEMU's execution trace.

  cycle_estimate.py MAP_BENCH.elf [--qemu qemu-system-arm] [--nm arm-none-eabi-nm]
  cycle_estimate.py ONLINE_BENCH.elf --split --limit k_interval=200     (issue 24)

QEMU models no timing and mps2-an386 has no DWT, so map_bench counts executed instructions.
This script runs the image once more with `-d in_asm,exec,nochain` (every executed translation
block, and the instructions of each; streamed through a FIFO), charges each kernel call (a
`k_*` function: map_bench's KERNELS, else every `k_*` symbol of the image) from `loop_units` with
the instructions executed until control is back in `loop_units` (the kernel and the libm or
libgcc it calls). `--limit NAME=N`: charge only the first N calls of NAME and stop QEMU once
every limited kernel has them (online_bench's `step(x, u, dt)` executes ~1.7e5 instructions a
call). `--split`: also the calls of each kernel in two groups, split at the widest gap of their
instruction counts (online_bench: the early-out and the update path of `step`), with the
longest call of each;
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


def split_groups(records):
    """The calls in two groups at the widest gap of their instruction counts (one group if all equal)."""
    counts = sorted({r[0] for r in records})
    if len(counts) < 2:
        return [records]
    gap, cut = max((b - a, b) for a, b in zip(counts, counts[1:]))
    return [[r for r in records if r[0] < cut], [r for r in records if r[0] >= cut]]


def summary(records):
    n = len(records)
    insns = sum(r[0] for r in records) / n
    lo = sum(r[1] + r[2] for r in records) / n
    hi = sum(r[1] + 3 * r[2] for r in records) / n
    worst = max(r[1] + 3 * r[2] for r in records)
    return f"{n:>6}  {insns:>17.1f}  {lo:>8.1f} .. {hi:<8.1f}  {worst:>8}  ({min(r[0] for r in records)} .. {max(r[0] for r in records)} instructions)"


def main(argv):
    ap = argparse.ArgumentParser()
    ap.add_argument("elf")
    ap.add_argument("--qemu", default="qemu-system-arm")
    ap.add_argument("--nm", default="arm-none-eabi-nm")
    ap.add_argument("--limit", action="append", default=[], metavar="NAME=N")
    ap.add_argument("--split", action="store_true")
    args = ap.parse_args(argv)
    syms = symbols(args.nm, args.elf)
    loop_lo, loop_size = syms["loop_units"]
    kernels = [k for k in KERNELS if k in syms] if all(k in syms for k in KERNELS) else sorted(k for k in syms if k.startswith("k_"))
    entries = {syms[k][0]: k for k in kernels}
    limits = {}
    for item in args.limit:
        name, n = item.split("=")
        limits[name] = int(n)
    records = defaultdict(list)  # kernel -> [(instructions, fixed cycles, refills)] per call
    state = {"charged": None, "prev": -1, "pending": None, "call": None}
    blocks = {}  # start pc -> [(pc, size, mnemonic, operands)], the latest translation

    def finish():
        if state["call"] is not None:
            kernel, call = state["call"]
            records[kernel].append(tuple(call))
            state["call"] = None

    def executed(pc):
        """One executed block at pc: settle the previous one (taken branch?), charge this one."""
        pending = state["pending"]
        if pending is not None:
            block = pending
            addr, size, mnem, ops = block[-1]
            if cost(mnem, ops)[1] and pc != addr + size and state["call"] is not None:
                state["call"][1][2] += 1
        state["pending"] = None
        if loop_lo <= pc < loop_lo + loop_size:
            finish()
            state["charged"] = None
        else:
            if pc in entries and loop_lo <= state["prev"] < loop_lo + loop_size:
                kernel = entries[pc]
                if len(records[kernel]) < limits.get(kernel, float("inf")):
                    state["charged"] = kernel
                    state["call"] = (kernel, [0, 0, 0])
            block = blocks.get(pc)
            if state["charged"] is not None and block:
                call = state["call"][1]
                for _, _, mnem, ops in block:
                    call[0] += 1
                    call[1] += cost(mnem, ops)[0]
                state["pending"] = block
        state["prev"] = pc

    def done():
        return bool(limits) and all(len(records[k]) >= n for k, n in limits.items())

    with tempfile.TemporaryDirectory() as tmp:
        log = os.path.join(tmp, "trace.fifo")
        os.mkfifo(log)
        qemu = subprocess.Popen([args.qemu, "-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none",
                                 "-icount", "shift=0", "-semihosting-config", "enable=on,target=native", "-kernel", args.elf,
                                 "-d", "in_asm,exec,nochain", "-D", log], stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL)
        current = None
        insn = re.compile(r"^0x([0-9a-f]+):\s+([0-9a-f]{4}(?: [0-9a-f]{4})?)\s+(\S+)\s*(.*)$")
        try:
            with open(log, encoding="utf-8", errors="replace") as f:
                for line in f:
                    if line.startswith("Trace "):
                        current = None
                        executed(int(line.split("[", 1)[1].split("/")[1], 16))
                        if done():
                            break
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
        finally:
            if qemu.poll() is None:
                qemu.kill()
            qemu.wait(timeout=60)
    print("kernel                calls  instructions/call  cycles/call (P = 1 .. 3)  longest (P = 3)")
    for k in kernels:
        if not records[k]:
            print(f"{k:<20} {0:>6}  (no calls traced)")
            continue
        print(f"{k:<20} {summary(records[k])}")
        if args.split:
            groups = split_groups(records[k])
            if len(groups) == 2:
                for name, g in zip(("short", "long"), groups):
                    print(f"  {name + ' calls':<18} {summary(g)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
