"""A small pure-Python reference of the paper's closed loop, for cross-checking the C++ core.

Written from the paper, docs/paper.md (errata 1-4, defaults) and docs/design.md (sampling convention,
discretisations), with plain floats and ``math`` only. The per-sample arithmetic follows the
C++ operation order (so the two agree to rounding); the discretisation coefficients are derived
here independently: each is evaluated from its closed form in 50-digit ``decimal`` arithmetic
and rounded once to a float (the C++ uses ``exp``/``expm1`` and a power series in double).

Sampling (design.md): sample n at t_n = n dt. The estimators get (x1(t_n), x2(t_n), u_{n-1})
as measured; the controller (22) computes u_n from F_hat(t_n); u_n (saturated) is held over
[t_n, t_{n+1}) while the plant is integrated with ``substeps`` RK4 steps.

Discretisations (all exact for their inputs: voltage held (ZOH), velocity linear between
samples (FOH)):
- 1/(tau s + 1): y_n = pole y_{n-1} + (c - pole) x_{n-1} + (1 - c) x_n for a ramp input,
  y_n = pole y_{n-1} + (1 - pole) u for a held one, pole = e^{-dt/tau}, c = tau/dt (1 - pole).
- ESO z' = A z + Bv x2 + Bu u: z_n = Phi z_{n-1} + (Q Bv / dt) x2_{n-1} + (M - Q/dt) Bv x2_n
  + M Bu u, with Phi = e^{A dt}, M = int_0^dt e^{A s} ds, Q = int_0^dt s e^{A s} ds.
- SMO: sign held over the interval, x2_hat updated by the trapezoid of its affine derivative.
"""
from __future__ import annotations

import math
from decimal import Decimal, localcontext

_TWO_PI = 2 * 3.14159265358979323846


def _sign(x: float) -> float:
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


def _llround(x: float) -> int:
    """C's llround: nearest integer, halves away from zero (Python's round() is to even)."""
    a = abs(x)
    n = math.floor(a)
    if a - n >= 0.5:  # exact: a - floor(a) is representable
        n += 1
    return int(n) if x >= 0 else -int(n)


# --------------------------------------------------------------------------------------------
# Discretisation coefficients, in 50-digit decimal arithmetic, rounded once.
def _dec(x: float) -> Decimal:
    return Decimal(x)  # exact conversion of the binary float


def filter_coefficients(dt: float, rate: Decimal) -> tuple[float, float, float, float]:
    """(pole, hold gain, ramp previous, ramp current) of 1/(s/rate + 1) over dt."""
    with localcontext() as ctx:
        ctx.prec = 50
        r = _dec(dt) * rate
        pole = (-r).exp()
        c = (1 - pole) / r
        return float(pole), float(1 - pole), float(c - pole), float(1 - c)


def eso_coefficients(a: float, b: float, p: float, dt: float):
    """Phi (2x2), and the velocity-previous, velocity-current and voltage columns (2 each)."""
    with localcontext() as ctx:
        ctx.prec = 50
        A_, B_, P_, T = _dec(a), _dec(b), _dec(p), _dec(dt)
        beta1, beta2 = 2 * P_, P_ * P_
        # A = [[-beta1, -1/b], [b beta2, 0]]; N = A + pI is nilpotent, e^{As} = e^{-ps}(I + N s).
        N = [[P_ - beta1, -1 / B_], [B_ * beta2, P_]]
        x = P_ * T
        e = (-x).exp()
        # g_m = int_0^dt s^m e^{-ps} ds, closed forms (cancellation is harmless at 50 digits).
        g0 = (1 - e) / P_
        g1 = (1 - (1 + x) * e) / P_ ** 2
        g2 = (2 - (2 + 2 * x + x * x) * e) / P_ ** 3
        I2 = [[1, 0], [0, 1]]
        phi = [[e * (I2[i][j] + N[i][j] * T) for j in range(2)] for i in range(2)]
        M = [[g0 * I2[i][j] + g1 * N[i][j] for j in range(2)] for i in range(2)]
        Q = [[g1 * I2[i][j] + g2 * N[i][j] for j in range(2)] for i in range(2)]
        bv = [A_ / B_ + beta1, -B_ * beta2]
        bu = [1 / B_, Decimal(0)]
        qv = [(Q[i][0] * bv[0] + Q[i][1] * bv[1]) / T for i in range(2)]
        mv = [M[i][0] * bv[0] + M[i][1] * bv[1] for i in range(2)]
        mu = [M[i][0] * bu[0] + M[i][1] * bu[1] for i in range(2)]
        to_f = lambda v: [float(c) for c in v]  # noqa: E731
        return [to_f(row) for row in phi], to_f(qv), to_f([mv[i] - qv[i] for i in range(2)]), to_f(mu)


# --------------------------------------------------------------------------------------------
class _Filter:
    def __init__(self, dt: float, rate: Decimal):
        self.pole, self.hold, self.rp, self.rc = filter_coefficients(dt, rate)
        self.y = 0.0

    def held(self, x: float) -> float:
        self.y = self.pole * self.y + self.hold * x
        return self.y

    def ramp(self, x0: float, x1: float) -> float:
        self.y = self.pole * self.y + self.rp * x0 + self.rc * x1
        return self.y

    def ramp_held(self, x0: float, x1: float, u: float) -> float:
        self.y = self.pole * self.y + self.rp * x0 + self.rc * x1 + self.hold * u
        return self.y


class RefUio:
    """UIO (3)+(5): F_hat = a x2f + uf - b (x2 - x2f)/k."""

    def __init__(self, a, b, k, dt):
        self.a, self.b_over_k = a, b / k
        self.xf = _Filter(dt, 1 / _dec(k))
        self.uf = _Filter(dt, 1 / _dec(k))
        self.prev = 0.0

    def step(self, x1, x2, u):
        x2f = self.xf.ramp(self.prev, x2)
        uf = self.uf.held(u)
        self.prev = x2
        return self.a * x2f + uf - self.b_over_k * (x2 - x2f)


class RefNdo:
    """NDO (14): z' = -L z + L((a + L b) x2 + u), F_hat = z - L b x2."""

    def __init__(self, a, b, L, dt):
        self.lb = L * b
        self.gain = a + self.lb
        self.f = _Filter(dt, _dec(L))
        self.prev = 0.0

    def step(self, x1, x2, u):
        z = self.f.ramp_held(self.gain * self.prev, self.gain * x2, u)
        self.prev = x2
        return z - self.lb * x2


class RefEso:
    """ESO (12) corrected (erratum 3), beta1 = 2p, beta2 = p^2; F_hat = z2."""

    def __init__(self, a, b, p, dt):
        self.phi, self.vp, self.vc, self.vu = eso_coefficients(a, b, p, dt)
        self.z = [0.0, 0.0]
        self.prev = 0.0

    def step(self, x1, x2, u):
        phi, z = self.phi, self.z
        self.z = [
            (phi[i][0] * z[0] + phi[i][1] * z[1]) + self.vp[i] * self.prev + self.vc[i] * x2 + self.vu[i] * u
            for i in range(2)
        ]
        self.prev = x2
        return self.z[1]


class RefSmo:
    """SMO (16)+(18) corrected (erratum 4), sampled sliding mode."""

    def __init__(self, a, b, sigma, k, dt):
        self.a, self.sigma, self.dt_over_b = a, sigma, dt / b
        self.f = _Filter(dt, 1 / _dec(k))
        self.x2h = 0.0
        self.switching = 0.0
        self.prev = 0.0

    def step(self, x1, x2, u):
        injection = self.sigma * self.switching  # decided at t_{n-1}, held over the interval
        mean_v = 0.5 * (self.prev + x2)
        self.x2h += self.dt_over_b * (self.a * mean_v + u + injection)
        self.prev = x2
        est = self.f.held(-injection)
        self.switching = _sign(x2 - self.x2h)
        return est


# --------------------------------------------------------------------------------------------
KEYS = (
    "index", "encoder_counts", "time", "position", "velocity", "force", "friction", "ripple", "position_force",
    "load", "reference_position", "reference_velocity", "reference_acceleration", "measured_position",
    "measured_velocity", "uio", "eso", "ndo", "smo", "tracking_error", "sliding_variable", "feedback",
    "compensation", "position_feedforward", "damping", "feedforward", "command", "voltage",
)


def run_reference(s, n: int) -> dict[str, list]:
    """Runs ``n`` samples of the closed loop of scenario ``s`` (a ``servo_cli.Scenario``)."""
    a, b, dt = s.a, s.b, s.dt
    fs, fc, xs, B = s.friction_static, s.friction_coulomb, s.stribeck_velocity, s.friction_viscous
    Ar, wr, phr = s.ripple_amplitude, s.ripple_omega, s.ripple_phase
    Al, wl, phl = s.load_amplitude, _TWO_PI * s.load_frequency, s.load_phase
    Aref, wref = s.reference_amplitude, _TWO_PI * s.reference_frequency
    k1, k2 = s.k1, s.k2
    substeps = int(s.substeps)
    h = dt / substeps
    half = 0.5 * h
    encoder = s.measurement == "encoder"
    res = s.encoder_resolution
    inv_dt = 1.0 / dt
    lim = s.voltage_limit

    def friction(v):
        r = v / xs
        return (fc + (fs - fc) * math.exp(-r * r)) * _sign(v) + B * v

    def ripple(x):
        return Ar * math.sin(wr * x + phr)

    def load(t):
        return Al * math.sin(wl * t + phl)

    # the position force: sum_terms sum_n A_n sin(n 2 pi x / P + phi_n), term by term
    harmonics = [(_TWO_PI / t.period, h.n, h.amplitude, h.phase) for t in s.position_force for h in t.harmonics]

    def position_force(x):
        return sum(A * math.sin(n * w * x + ph) for w, n, A, ph in harmonics) if harmonics else 0.0

    feed_forward = bool(s.position_force_feedforward)

    def accel(x, v, u, t):
        return (a * v + u - (friction(v) + ripple(x) + position_force(x) + load(t))) / b

    def quantise(x):
        if res > 0:
            c = _llround(x / res)
            return c, c * res
        return 0, x

    uio = RefUio(a, b, s.k, dt)
    eso = RefEso(a, b, s.p, dt)
    ndo = RefNdo(a, b, s.L, dt)
    smo = RefSmo(a, b, s.sigma, s.smo_k, dt)

    out = {key: [] for key in KEYS}
    x, v = s.initial_position, s.initial_velocity
    last_measured = quantise(x)[1]
    u_prev = 0.0
    pff_prev = 0.0  # the feed-forward held with u_prev
    for i in range(n):
        t = i * dt
        ff, fr, fp, fl = friction(v), ripple(x), position_force(x), load(t)
        sn, cs = math.sin(wref * t), math.cos(wref * t)
        rpos, rvel, racc = Aref * sn, Aref * wref * cs, -Aref * wref * wref * sn
        if encoder:
            counts, mpos = quantise(x)
            mvel = (mpos - last_measured) * inv_dt
            last_measured = mpos
        else:
            counts, mpos, mvel = 0, x, v
        pff = position_force(mpos) if feed_forward else 0.0
        f_uio = uio.step(mpos, mvel, u_prev - pff_prev)
        f_eso = eso.step(mpos, mvel, u_prev - pff_prev)
        f_ndo = ndo.step(mpos, mvel, u_prev - pff_prev)
        f_smo = smo.step(mpos, mvel, u_prev - pff_prev)
        comp = {"uio": f_uio, "eso": f_eso, "ndo": f_ndo, "smo": f_smo, "none": 0.0}[s.estimator]
        # Controller (22) with errata 1-2.
        e = mpos - rpos
        de = mvel - rvel
        sv = de + k2 * e
        fb = -k1 * sv
        damp = -a * mvel
        ffw = -b * (k2 * de - racc)
        cmd = fb + comp + pff + damp + ffw
        if feed_forward:  # the logged estimates are the loop's estimate of F: the rest + F_ff
            f_uio, f_eso, f_ndo, f_smo = f_uio + pff, f_eso + pff, f_ndo + pff, f_smo + pff
        pff_prev = pff
        u = lim if cmd > lim else (-lim if cmd < -lim else cmd)
        for key, val in (
            ("index", i), ("encoder_counts", counts), ("time", t), ("position", x), ("velocity", v),
            ("force", ff + fr + fp + fl), ("friction", ff), ("ripple", fr), ("position_force", fp), ("load", fl),
            ("reference_position", rpos), ("reference_velocity", rvel), ("reference_acceleration", racc),
            ("measured_position", mpos), ("measured_velocity", mvel), ("uio", f_uio), ("eso", f_eso),
            ("ndo", f_ndo), ("smo", f_smo), ("tracking_error", e), ("sliding_variable", sv),
            ("feedback", fb), ("compensation", comp), ("position_feedforward", pff), ("damping", damp),
            ("feedforward", ffw),
            ("command", cmd), ("voltage", u),
        ):
            out[key].append(val)
        # Plant (1): RK4, u held over [t_n, t_{n+1}).
        for j in range(substeps):
            tj = t + j * h
            k1x, k1v = v, accel(x, v, u, tj)
            x2_, v2_ = x + half * k1x, v + half * k1v
            k2x, k2v = v2_, accel(x2_, v2_, u, tj + half)
            x3_, v3_ = x + half * k2x, v + half * k2v
            k3x, k3v = v3_, accel(x3_, v3_, u, tj + half)
            x4_, v4_ = x + h * k3x, v + h * k3v
            k4x, k4v = v4_, accel(x4_, v4_, u, tj + h)
            x += h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
            v += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        u_prev = u
    return out
