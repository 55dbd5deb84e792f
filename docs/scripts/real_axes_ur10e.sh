#!/usr/bin/env bash
# docs/real-axes.md, "UR10e joint 1": the real recording of ../shared/real/ur10e_joint1 (or
# $SERVO_UIO_REAL/ur10e_joint1; not part of the repository: its SOURCE.md gives the origin, the
# columns and the published model) imported and identified with the CLI only.
#
#   bash docs/scripts/real_axes_ur10e.sh [OUTDIR]
#
# Columns (SOURCE.md): 1 time [s], 2 q1 [rad], 14 i1 [A] (the motor current); torque = 10 N m/A x i1.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
REAL="${SERVO_UIO_REAL:-$ROOT/../shared/real}"
CSV="$REAL/ur10e_joint1/ur-20_01_22-joint_1.csv"
OUT="${1:-$(mktemp -d)}"
if [ ! -f "$CSV" ]; then
    echo "$CSV: no UR10e recording here; nothing to do"
    exit 0
fi
mkdir -p "$OUT"
set -x
servo-cli import "$CSV" --no-header --time 1 --position 2 --voltage 14 --voltage-gain 10 --units rotary \
    -o "$OUT/ur.mcap" --force
servo-cli info "$OUT/ur.mcap"
# the whole recording (its last 2.5 s: a hard stop and a standstill)
servo-cli identify "$OUT/ur.mcap" -q -o "$OUT/ur.toml" --force
# without the hard stop (SOURCE.md: at 60.42 s)
servo-cli identify "$OUT/ur.mcap" -q --end 60
servo-cli identify "$OUT/ur.mcap" -q --end 60 --friction asymmetric
# the sensitivity of b to the selection and the filter
for extra in "--min-speed 0.01" "--min-speed 0.05" "--k 0.05" "--k 0.2"; do
    # shellcheck disable=SC2086
    servo-cli identify "$OUT/ur.mcap" -q --end 60 $extra --json \
        | python -c "import json, sys; d = json.load(sys.stdin); p = d['parameters']; \
print('$extra:', ', '.join(f'{n} {p[n]:.4g}' for n in ('b', 'a', 'friction_coulomb', 'offset')))"
done
# What limits b: the relative timing of the current and the position. The current shifted by
# TAU (u(t) = 10 i1(t + TAU), linear between samples), imported with the library, identified as above.
python - "$CSV" "$OUT" <<'PY'
import os, sys
import numpy as np
from servo_cli.identify.identify import IdentifyOptions, identify
from servo_cli.log.importers import import_arrays

data = np.loadtxt(sys.argv[1], delimiter=",")
t = data[:, 0] - data[0, 0]
keep = t <= 60.0
t, x, i = t[keep], data[keep, 1], data[keep, 13]
for tau in (-0.01, -0.005, 0.0, 0.005, 0.01):
    path = os.path.join(sys.argv[2], "shifted.mcap")
    if os.path.exists(path):
        os.remove(path)
    import_arrays(t, x, 10.0 * np.interp(t + tau, t, i), path, units="rotary")
    r = identify(path, IdentifyOptions())
    p = r.parameters
    print(f"TAU {1e3 * tau:+.0f} ms: b {p['b']:.4g}, a {p['a']:.4g}, friction_coulomb {p['friction_coulomb']:.4g}, "
          f"relative torque error {100 * r.relative_force_error:.3g} %")
PY
