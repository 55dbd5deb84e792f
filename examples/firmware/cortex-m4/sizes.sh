#!/usr/bin/env bash
# Code size and stack of each `step` on the Cortex-M4F, as a markdown table.
#   bash examples/firmware/cortex-m4/sizes.sh                 # print the table
#   bash examples/firmware/cortex-m4/sizes.sh --write FILE    # also replace the section
#        "## Firmware: Cortex-M4F code size and stack" of FILE (e.g. BENCHMARKS.md)
# Builds the object of sizes.cpp (one noinline, flattened wrapper per step, -fstack-usage)
# with arm-none-eabi.cmake and reads it with arm-none-eabi-nm --size-sort -C (.text), the .su
# file (stack frame) and arm-none-eabi-objdump -dr (calls left out of line: libm, libgcc).
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/../../.." && pwd)
build=${SERVO_UIO_FW_BUILD:-$root/build/firmware}/m4
write=""
if [[ "${1:-}" == "--write" ]]; then write=${2:?--write needs a file}; fi
gen=()
if command -v ninja >/dev/null 2>&1; then gen=(-G Ninja); fi

cmake -S "$here" -B "$build" "${gen[@]}" -DCMAKE_TOOLCHAIN_FILE="$here/arm-none-eabi.cmake" >/dev/null
cmake --build "$build" -j "${SERVO_UIO_JOBS:-2}" --target fw_sizes drive_demo >/dev/null
obj=$(find "$build/CMakeFiles/fw_sizes.dir" -name 'sizes.cpp.o*' ! -name '*.d' | head -n 1)
su="${obj%.o*}.su"
[[ -f "$su" ]] || su=$(find "$build/CMakeFiles/fw_sizes.dir" -name '*.su' | head -n 1)

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
arm-none-eabi-nm --size-sort -S -C "$obj" >"$tmp/nm"
arm-none-eabi-objdump -dr "$obj" >"$tmp/objdump"
arm-none-eabi-nm --size-sort -S "$build/drive_demo.elf" >"$tmp/image_nm"
arm-none-eabi-objdump -d "$build/drive_demo.elf" >"$tmp/image_dis"
image_size=$(arm-none-eabi-size "$build/drive_demo.elf" | awk 'NR == 2 { print $1, $2, $3 }')
toolchain=$(arm-none-eabi-g++ --version | head -n 1)
newlib=$(dpkg-query -W -f='${Version}' libnewlib-arm-none-eabi 2>/dev/null || echo unknown)
flags=$(grep -o '"-std[^"]*"' "$here/flags.cmake" | head -n 1 | tr -d '"')
warnings=$(grep -o 'WARNINGS "[^"]*"' "$here/flags.cmake" | sed 's/WARNINGS //' | tr -d '"')
revision="commit $(git -C "$root" rev-parse --short HEAD 2>/dev/null || echo unknown)"
if [[ -n "$(git -C "$root" status --porcelain -- cpp/include 2>/dev/null)" ]]; then revision+=" with uncommitted changes"; fi
stack_hw=""
if [[ -f "$build/../mcu.txt" ]]; then stack_hw=$(grep -o 'stack high-water mark = [0-9]*' "$build/../mcu.txt" | awk '{print $NF}' || true); fi

table=$(TMP="$tmp" SU="$su" IMAGE_SIZE="$image_size" \
  TOOLCHAIN="$toolchain" NEWLIB="$newlib" FLAGS="$flags" WARNINGS="$warnings" STACK_HW="$stack_hw" python3 - <<'PY'
import os, re

rows = [
    ("drive, per sample", "fw_uio_step", "`Uio<float>::step` (UIO, 2 first-order filters)"),
    ("drive, per sample", "fw_eso_step", "`Eso<float>::step` (ESO, 2x2 Eigen transition)"),
    ("drive, per sample", "fw_ndo_step", "`Ndo<float>::step` (NDO)"),
    ("drive, per sample", "fw_smo_step", "`Smo<float>::step` (SMO, sign + filter)"),
    ("drive, per sample", "fw_controller_step", "`TrackingController<float>::step` (control law 22)"),
    ("drive, per sample", "fw_encoder_step", "`Encoder<float>::step` (quantise, backward difference)"),
    ("drive, per sample", "fw_map_n1", "`PositionForceMap<float, 1>` (F_p(x), 1 harmonic)"),
    ("drive, per sample", "fw_map_n3", "`PositionForceMap<float, 3>` (3 harmonics)"),
    ("drive, per sample", "fw_map_n8", "`PositionForceMap<float, 8>` (8 harmonics)"),
    ("drive, per sample", "fw_axis_model_position_force", "`axis_model::PositionForce` (generated: N = 1 + N = 3)"),
    ("drive, per sample", "fw_axis_model_friction", "`axis_model::friction` (generated, Coulomb + offset)"),
    ("drive, per sample", "fw_online_identifier_step", "`OnlineIdentifier<float>::step(x, u)` (recursive identification, nominal clock)"),
    ("drive, per sample", "fw_online_identifier_step_dt", "`OnlineIdentifier<float>::step(x, u, dt)` (per interval: discretises in double)"),
    ("start-up, once", "fw_uio_set_params", "`Uio<float>::set_params` (validate, coefficients in double)"),
    ("start-up, once", "fw_map_n3_set_params", "`PositionForceMap<float, 3>::set_params` (validate, cos/sin of the phases)"),
    ("start-up, once", "fw_online_identifier_set_params", "`OnlineIdentifier<float>::set_params` (validate, 6 chains' coefficients in double)"),
    ("start-up, once", "fw_eso_set_params", "`Eso<float>::set_params` (validate, exact discretisation in double)"),
    ("simulation only", "fw_plant_step", "`Plant<float>::step` (10 RK4 substeps, friction/ripple/load)"),
    ("simulation only", "fw_reference", "`SineReference<float>` (sin, cos)"),
    ("simulation only", "fw_closed_loop_step", "`ClosedLoop<float>::step` (all of the above)"),
]
sizes, objects = {}, {}
for line in open(os.path.join(os.environ["TMP"], "nm")).read().splitlines():
    parts = line.split(None, 3)
    if len(parts) == 4 and parts[2] in "Tt":
        sizes[parts[3]] = int(parts[1], 16)
    elif len(parts) == 4 and parts[2] in "Rr":
        objects[parts[3]] = int(parts[1], 16)
image_sizes = {}
for line in open(os.path.join(os.environ["TMP"], "image_nm")).read().splitlines():
    parts = line.split(None, 3)
    if len(parts) == 4:
        image_sizes.setdefault(parts[3], int(parts[1], 16))
# Call graph of the linked image (bl and tail-call b.w to a symbol), for the size of a library
# callee together with everything it calls.
graph, current = {}, None
for line in open(os.path.join(os.environ["TMP"], "image_dis")).read().splitlines():
    m = re.match(r"^[0-9a-f]+ <([^>]+)>:", line)
    if m:
        current = m.group(1)
        graph.setdefault(current, set())
        continue
    m = re.search(r"\t(?:bl|b\.w|b)\s+[0-9a-f]+ <([^>+]+)>", line)
    if m and current and m.group(1) != current:
        graph[current].add(m.group(1))


def closure_size(names):
    seen, todo = set(), list(names)
    while todo:
        n = todo.pop()
        if n in seen:
            continue
        seen.add(n)
        todo.extend(graph.get(n, ()))
    return sum(image_sizes.get(n, 0) for n in seen)


stack = {}
with open(os.environ["SU"]) as f:
    for line in f:
        sig, nbytes, kind = line.rstrip("\n").split("\t")
        m = re.search(r"(fw_\w+)\(", sig)
        if m:
            stack[m.group(1)] = (int(nbytes), kind)
calls, insns, current = {}, {}, None
for line in open(os.path.join(os.environ["TMP"], "objdump")).read().splitlines():
    m = re.match(r"^[0-9a-f]+ <(\w+)>:", line)
    if m:
        current = m.group(1)
        calls.setdefault(current, [])
        insns[current] = 0
        continue
    if current and re.match(r"^\s+[0-9a-f]+:\t", line):
        insns[current] += 1
    m = re.search(r"R_ARM_THM_(?:CALL|JUMP24)\s+(\S+)", line)
    if m and current and m.group(1) not in calls[current]:
        calls[current].append(m.group(1))

print("| part | function | `.text` [bytes] | instructions | stack frame [bytes] | calls out of line |")
print("| --- | --- | ---: | ---: | ---: | --- |")
for part, sym, what in rows:
    size = sizes.get(sym)
    st = stack.get(sym)
    callees = calls.get(sym, [])
    shown = "none"
    if callees:
        shown = ", ".join(f"`{c}`" for c in callees) + f" ({closure_size(callees)} B with their callees)"
    print(f"| {part} | {what} | {size if size is not None else '?'} | {insns.get(sym, '?')} | "
          f"{(str(st[0]) + ('' if st[1] == 'static' else ' (' + st[1] + ')')) if st else '?'} | {shown} |")
if "fw_state_online_identifier" in objects:
    print()
    print(f"State: `sizeof(OnlineIdentifier<float>)` = {objects['fw_state_online_identifier']} B (its parameters, "
          f"six filter chains with their coefficients, the delay line, theta, U, D; RAM, not flash).")
text, data, bss = os.environ["IMAGE_SIZE"].split()
print()
print(f"Whole demo image (`drive_demo.elf`: ClosedLoop, the ISR chain, start-up, semihosting, "
      f"newlib libm, libgcc soft-double): `.text` {text} B, `.data` {data} B (newlib's reentrancy "
      f"struct for errno), `.bss` {int(bss) - 16384} B, plus the 16 KiB stack the linker script reserves" + (f"; run-time stack high-water mark under QEMU: {os.environ['STACK_HW']} B." if os.environ.get("STACK_HW") else "."))
print()
print(f"Toolchain: {os.environ['TOOLCHAIN']}, newlib {os.environ['NEWLIB']} (Debian 12 packages); "
      f"flags `-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 {os.environ['FLAGS']} "
      f"{os.environ['WARNINGS']} -ffunction-sections -fdata-sections -fstack-usage`.")
PY
)

section="## Firmware: Cortex-M4F code size and stack

Measured by \`bash examples/firmware/cortex-m4/sizes.sh\` on $(uname -m) ($(date -u +%Y-%m-%d)): each
\`step\` is wrapped in a noinline, flattened function of \`examples/firmware/cortex-m4/sizes.cpp\`
(everything the headers define is inlined into it, so its size is the step's code plus a return),
built with \`examples/firmware/cortex-m4/arm-none-eabi.cmake\`; sizes from
\`arm-none-eabi-nm --size-sort -S -C\` on the object, stack from \`-fstack-usage\` (the frame of the
function: \`static\` means exact, no dynamic allocation). Callees left out of line (libm, libgcc)
are listed with the size they and their own callees take in the linked demo image; their stack
comes on top of the frame. The UIO, ESO, NDO, SMO and controller steps are straight-line float
code: no calls, no stack, no double. \`OnlineIdentifier<float>::step(x, u)\` (issue 24) calls
nothing but keeps its temporaries on the stack; its \`step(x, u, dt)\` discretises the filter
chains over each interval in double (libgcc soft-float and \`exp\`). Core headers: $revision.

$table"
echo "$section"

if [[ -n "$write" ]]; then
  SECTION="$section" python3 - "$write" <<'PY'
import os, sys
path = sys.argv[1]
heading = "## Firmware: Cortex-M4F code size and stack"
section = os.environ["SECTION"].rstrip("\n") + "\n"
try:
    text = open(path, encoding="utf-8").read()
except FileNotFoundError:
    text = "# Benchmarks\n"
if heading in text:
    start = text.index(heading)
    nxt = text.find("\n## ", start + len(heading))
    text = text[:start] + section + ("\n" + text[nxt + 1:] if nxt != -1 else "")
else:
    text = text.rstrip("\n") + "\n\n" + section
open(path, "w", encoding="utf-8").write(text)
print(f"(section written to {path})", file=sys.stderr)
PY
fi
