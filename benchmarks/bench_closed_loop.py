"""The paper-fig1 closed loop (2 s at 100 kHz, four estimators side by side): C++ vs the
pure-Python reference used by the tests (tests/reference_closed_loop.py)."""
from __future__ import annotations

import os
import sys

from common import machine, median_time

import servo_cli as su

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
from reference_closed_loop import run_reference  # noqa: E402

sc = su.SCENARIOS["paper-fig1"]
n = sc.samples
t_cpp = median_time(lambda: su.simulate(sc), repeat=5)
ref_n = int(sys.argv[1]) if len(sys.argv) > 1 else n
t_ref = median_time(lambda: run_reference(sc, ref_n), repeat=3) * (n / ref_n)
print(f"| closed loop paper-fig1 ({n} samples) | C++ {t_cpp * 1e3:.0f} ms | pure Python {t_ref:.1f} s "
      f"{'(measured on %d samples, scaled)' % ref_n if ref_n != n else ''} | {t_ref / t_cpp:.0f}x |")
print(machine())
