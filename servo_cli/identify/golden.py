"""Golden-section search: the minimum of a unimodal function of one variable on a bracket.

Used by the nonlinear parameters' variable projection (the Stribeck velocity, the ripple's
spatial frequency, the position force's base period): the residual sum of squares of the whole
linear fit, as a function of the one nonlinear parameter, minimised between the grid points
around the grid's best.
"""
from __future__ import annotations

import math
from typing import Callable

_G = (math.sqrt(5) - 1) / 2


def golden_minimum(f: Callable[[float], float], lo: float, hi: float, *, atol: float = 0.0,
                   rtol: float = 0.0) -> float:
    """The minimiser of ``f`` on ``[lo, hi]``, to a bracket ``b - a <= max(atol, rtol |b|)``."""
    a, b = lo, hi
    c, d = b - _G * (b - a), a + _G * (b - a)
    fc, fd = f(c), f(d)
    while b - a > max(atol, rtol * abs(b)):
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - _G * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + _G * (b - a)
            fd = f(d)
    return 0.5 * (a + b)
