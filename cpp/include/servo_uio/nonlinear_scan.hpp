#pragma once
/// @file nonlinear_scan.hpp
/// @brief Streaming scanner of the identification's nonlinear columns (servo_cli/identify/
/// nonlinear.py, docs/identify.md "Memory and speed"): for a grid of Stribeck velocities xs_i
/// and of spatial frequencies omega_j = omega0 + j step, the filtered columns
///
///   S_i = H[mean of exp(-(v/xs_i)^2) sign(v)],   R_j = H[mean of (sin, cos)(omega_j x)]
///
/// (or, in derivative mode, d S/d xs and d R/d omega: the Jacobian columns of the nonlinear
/// covariance, and optionally the second derivatives, for a Newton step), with the chains' states and the previous sample carried across calls, so a log
/// is scanned chunk by chunk in flat memory. Per used row it accumulates the totals the grid's
/// refits need: X0^T S_i, S_i^T S_i, S_i^T y, X0^T R_j, R_j^T R_j, R_j^T y and S_i^T R_j.
///
/// The interval means are those of servo_cli.identify.filters (v and x linear between samples):
/// S by 3-point Gauss-Legendre split where v changes sign (the arithmetic of `interval_means`,
/// identification_columns.hpp, for the stribeck column), R in closed form as `ripple_scan`
/// (the phases of the grid from one sin/cos pair of omega0 and of step per sample, by
/// products); the derivatives by 3-point Gauss-Legendre (S split as S, R unsplit: smooth in x).
/// H = 1/(ks+1)^2 with the mean held over the interval (zero hold), at rest at a segment's first
/// value. The interval ending at a sample is `dt`, or per sample (`intervals`: the chain then
/// discretised per sample, DoublePoleDiscretisation::make(N, 1/k, d_i), for irregular logs).
/// Host-side (double, std::vector), not for an MCU.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "double_pole.hpp"

namespace servo_uio {

class NonlinearScan {
 public:
  /// `p` base columns X0 (the accumulated cross sums); `xs` Stribeck velocities (> 0);
  /// `count` frequencies omega0 + j step; `derivatives`: columns are d/dxs, d/domega.
  /// `cross_centre`: S_i^T R_j only where i or j is the grid's centre (ns/2, count/2), the
  /// rest 0 (a cross through the centre instead of the whole 2-D grid).
  /// `second` (derivative mode): the second derivatives d2S/dxs2, d2R/domega2 follow the
  /// first ones (columns() doubles).
  NonlinearScan(double k, double dt, int p, std::vector<double> xs, double omega0, double step, std::size_t count,
                bool derivatives, bool cross_centre = false, bool second = false)
      : k_(k), dt_(dt), p_(p), xs_(std::move(xs)), omega0_(omega0), step_(step), no_(count),
        derivatives_(derivatives), cross_centre_(cross_centre), second_(derivatives && second) {
    ns_ = xs_.size();
    q1_ = ns_ + 2 * no_;
    q_ = q1_ * (second_ ? 2 : 1);
    discretise(dt_, fixed_);
    y1_.assign(q_, 0.0);
    y2_.assign(q_, 0.0);
    value_.assign(q_, 0.0);
    pre_r_.assign(no_, 0.0);
    pre_i_.assign(no_, 0.0);
    er_.assign(no_, 0.0);
    ei_.assign(no_, 0.0);
    inv_xs_.resize(ns_);
    for (std::size_t i = 0; i < ns_; ++i) inv_xs_[i] = 1.0 / xs_[i];
    omega_.resize(no_);
    inv_omega_.resize(no_);
    for (std::size_t j = 0; j < no_; ++j) {
      omega_[j] = omega0_ + static_cast<double>(j) * step_;
      inv_omega_[j] = omega_[j] != 0 ? 1.0 / omega_[j] : 0.0;
    }
    const std::size_t pp = static_cast<std::size_t>(p_);
    xs_sums_.assign(ns_ * pp, 0.0);
    ss_.assign(ns_, 0.0);
    sy_.assign(ns_, 0.0);
    xr_.assign(no_ * pp * 2, 0.0);
    rr_.assign(no_ * 3, 0.0);
    ry_.assign(no_ * 2, 0.0);
    sr_.assign(ns_ * no_ * 2, 0.0);
  }

  std::size_t columns() const noexcept { return q_; }
  std::size_t stribeck_count() const noexcept { return ns_; }
  std::size_t ripple_count() const noexcept { return no_; }
  int base_columns() const noexcept { return p_; }

  /// Rows of one segment's chunk: x, v (n); `restart`: the first row starts a segment; `used`,
  /// X0 (n x p, row-major), y (n): the rows and targets entering the sums (X0, y, used may be
  /// null: no sums); `intervals` (n, s; null: dt); `out` (n x columns(), may be null).
  void push(const double* x, const double* v, std::size_t n, bool restart, const std::uint8_t* used,
            const double* X0, const double* y, const double* intervals, double* out) {
    Disc local = fixed_;
    double last_d = dt_;
    for (std::size_t r = 0; r < n; ++r) {
      const bool start = (r == 0 && restart) || !started_;
      if (start) {
        started_ = true;
        pv_ = v[r];
        px_ = x[r];
      }
      const Disc* d = &fixed_;
      if (intervals != nullptr && !start) {
        if (intervals[r] != last_d) {
          last_d = intervals[r];
          discretise(last_d, local);
        }
        d = intervals[r] == dt_ ? &fixed_ : &local;
      }
      means(pv_, v[r], px_, x[r], start);
      // the chains (zero hold): at rest at the first mean of a segment
      double* y1 = y1_.data();
      double* y2 = y2_.data();
      const double* val = value_.data();
      if (start)
        for (std::size_t c = 0; c < q_; ++c) y1[c] = y2[c] = val[c];
      const double f00 = d->f00, f01 = d->f01, f10 = d->f10, f11 = d->f11, g0 = d->g0, g1 = d->g1;
      for (std::size_t c = 0; c < q_; ++c) {
        const double a = f00 * y1[c] + f01 * y2[c] + g0 * val[c];
        const double b = f10 * y1[c] + f11 * y2[c] + g1 * val[c];
        y1[c] = a;
        y2[c] = b;
      }
      pv_ = v[r];
      px_ = x[r];
      if (out != nullptr)
        for (std::size_t c = 0; c < q_; ++c) out[r * q_ + c] = y2[c];
      if (!derivatives_ && used != nullptr && used[r] && X0 != nullptr && y != nullptr) accumulate(X0 + r * static_cast<std::size_t>(p_), y[r]);
    }
  }

  /// Totals (row-major): X0^T S (ns x p), S^T S (ns), S^T y (ns), X0^T R (no x p x 2: sin, cos),
  /// R^T R (no x 3: ss, sc, cc), R^T y (no x 2), S^T R (ns x no x 2).
  const std::vector<double>& xs_sums() const noexcept { return xs_sums_; }
  const std::vector<double>& ss() const noexcept { return ss_; }
  const std::vector<double>& sy() const noexcept { return sy_; }
  const std::vector<double>& xr() const noexcept { return xr_; }
  const std::vector<double>& rr() const noexcept { return rr_; }
  const std::vector<double>& ry() const noexcept { return ry_; }
  const std::vector<double>& sr() const noexcept { return sr_; }

 private:
  struct Disc {
    double f00, f01, f10, f11, g0, g1;
  };

  void discretise(double d, Disc& out) const noexcept {
    // y' = A y + B g, A = [[-1/k, 0], [1/k, -1/k]], B = [1/k, 0] (DoublePoleChain, zero hold)
    const double nn[2][2] = {{0.0, 0.0}, {1.0 / k_, 0.0}};
    const DoublePoleDiscretisation disc = DoublePoleDiscretisation::make(nn, 1.0 / k_, d);
    const double bx[2] = {1.0 / k_, 0.0};
    double gh[2];
    disc.held(bx, gh);
    out = {disc.phi[0][0], disc.phi[0][1], disc.phi[1][0], disc.phi[1][1], gh[0], gh[1]};
  }

  static double sign(double v) noexcept { return v > 0 ? 1.0 : v < 0 ? -1.0 : (v == 0 ? 0.0 : v); }

  /// value_[c] = the interval's mean of column c (v, x linear from (v0, x0) to (v1, x1)).
  void means(double v0, double v1, double x0, double x1, bool start) {
    const double root = std::sqrt(0.6);
    const double c[3] = {(-root + 1.0) / 2.0, (0.0 + 1.0) / 2.0, (root + 1.0) / 2.0};
    const double w[3] = {5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0};
    const double dv = v1 - v0, dx = x1 - x0;
    // S (or dS/dxs): Gauss-Legendre, split at a sign change of v (identification_columns.hpp)
    if (ns_ > 0) {
      const bool cross = v0 * v1 < 0;
      const double theta = cross ? v0 / (v0 - v1) : 1.0;
      for (int part = 0; part < (cross ? 2 : 1); ++part) {
        const double lo = part == 0 ? 0.0 : theta;
        const double width = part == 0 ? theta : 1.0 - theta;
        double vn[3], sn[3];
        for (int j = 0; j < 3; ++j) {
          vn[j] = v0 + dv * (lo + width * c[j]);
          sn[j] = sign(vn[j]);
        }
        for (std::size_t i = 0; i < ns_; ++i) {
          double g[3], g2[3];
          for (int j = 0; j < 3; ++j) {
            const double t = vn[j] * inv_xs_[i];
            const double t2 = t * t;
            if (t2 > 800.0) {
              g[j] = g2[j] = 0.0;  // exp underflows to 0 (and the derivatives' factors stay finite)
              continue;
            }
            // exp(-(v/xs)^2) sign(v) exactly as the model's column (v / xs, not v * (1/xs))
            const double u = vn[j] / xs_[i];
            const double e = std::exp(-(u * u)) * sn[j];
            g[j] = derivatives_ ? e * 2.0 * u * u / xs_[i] : e;
            // d2/dxs2 exp(-(v/xs)^2) = exp(-(v/xs)^2) u^2 (4 u^2 - 6) / xs^2
            g2[j] = second_ ? e * u * u * (4.0 * u * u - 6.0) / (xs_[i] * xs_[i]) : 0.0;
          }
          const double value = width * (w[0] * g[0] + w[1] * g[1] + w[2] * g[2]) / 2.0;
          value_[i] = part == 0 ? value : value_[i] + value;
          if (second_) {
            const double v2 = width * (w[0] * g2[0] + w[1] * g2[1] + w[2] * g2[2]) / 2.0;
            value_[q1_ + i] = part == 0 ? v2 : value_[q1_ + i] + v2;
          }
        }
      }
    }
    if (no_ == 0) return;
    if (derivatives_) {  // d/domega (sin, cos)(omega x) = (x cos, -x sin); d2: -x^2 (sin, cos)
      for (std::size_t j = 0; j < no_; ++j) {
        const double om = omega_[j], io = inv_omega_[j];
        const double e1r = std::cos(om * x1), e1i = std::sin(om * x1);
        const double e0r = pre_r_[j], e0i = pre_i_[j];
        pre_r_[j] = e1r;
        pre_i_[j] = e1i;
        if (!start && std::fabs(om * dx) >= 1e-3) {
          // closed forms: mean of x e^{iwx} = [e^{iwx} (1/w^2 - i x/w)] / dx, of x^2 e^{iwx} =
          // [e^{iwx} (2x/w^2 - i x^2/w + 2i/w^3)] / dx, between x0 and x1 (relative error
          // ~ 1e-16 / |w dx|; Gauss-Legendre below 1e-3)
          const double inv = 1.0 / dx;
          auto f1 = [io](double xx, double er, double ei, double& re, double& im) {
            const double ar = io * io, ai = -xx * io;  // (1/w^2 - i x/w)
            re = er * ar - ei * ai;
            im = er * ai + ei * ar;
          };
          auto f2 = [io](double xx, double er, double ei, double& re, double& im) {
            const double ar = 2.0 * xx * io * io, ai = -xx * xx * io + 2.0 * io * io * io;
            re = er * ar - ei * ai;
            im = er * ai + ei * ar;
          };
          double a1r, a1i, a0r, a0i;
          f1(x1, e1r, e1i, a1r, a1i);
          f1(x0, e0r, e0i, a0r, a0i);
          const double mr = (a1r - a0r) * inv, mi = (a1i - a0i) * inv;  // mean of x e^{iwx}
          value_[ns_ + 2 * j] = mr;       // d sin = x cos: the real part
          value_[ns_ + 2 * j + 1] = -mi;  // d cos = -x sin
          if (second_) {
            f2(x1, e1r, e1i, a1r, a1i);
            f2(x0, e0r, e0i, a0r, a0i);
            const double nr = (a1r - a0r) * inv, ni = (a1i - a0i) * inv;  // mean of x^2 e^{iwx}
            value_[q1_ + ns_ + 2 * j] = -ni;
            value_[q1_ + ns_ + 2 * j + 1] = -nr;
          }
          continue;
        }
        double ds = 0.0, dc = 0.0, ds2 = 0.0, dc2 = 0.0;
        for (int l = 0; l < 3; ++l) {
          const double xn = x0 + dx * c[l];
          const double ph = omega_[j] * xn;
          const double cs = std::cos(ph), sn = std::sin(ph);
          ds += w[l] * xn * cs;
          dc += w[l] * (-xn * sn);
          ds2 += w[l] * (-xn * xn * sn);  // d2/domega2 (sin, cos)(omega x) = -x^2 (sin, cos)
          dc2 += w[l] * (-xn * xn * cs);
        }
        value_[ns_ + 2 * j] = ds / 2.0;
        value_[ns_ + 2 * j + 1] = dc / 2.0;
        if (second_) {
          value_[q1_ + ns_ + 2 * j] = ds2 / 2.0;
          value_[q1_ + ns_ + 2 * j + 1] = dc2 / 2.0;
        }
      }
      return;
    }
    // e^{i omega_j x1} = e^{i omega0 x1} (e^{i step x1})^j
    double zr = std::cos(omega0_ * x1), zi = std::sin(omega0_ * x1);
    const double wr = step_ != 0 ? std::cos(step_ * x1) : 1.0, wi = step_ != 0 ? std::sin(step_ * x1) : 0.0;
    for (std::size_t j = 0; j < no_; ++j) {
      er_[j] = zr;
      ei_[j] = zi;
      const double nr = zr * wr - zi * wi;
      zi = zr * wi + zi * wr;
      zr = nr;
    }
    const double adx = std::fabs(dx);
    const double inv_dx = dx != 0 ? 1.0 / dx : 0.0;
    for (std::size_t j = 0; j < no_; ++j) {
      double mr, mi;
      if (start || std::fabs(omega_[j]) * adx < 1e-6) {  // e^{i mid} = e^{i p1} e^{-i d/2}
        const double h = start ? 0.0 : 0.5 * omega_[j] * dx;
        mr = er_[j] + ei_[j] * h;
        mi = ei_[j] - er_[j] * h;
      } else {  // (e^{i p1} - e^{i p0}) / (i omega dx)
        const double inv = inv_dx * inv_omega_[j];
        mr = (ei_[j] - pre_i_[j]) * inv;
        mi = (pre_r_[j] - er_[j]) * inv;
      }
      pre_r_[j] = er_[j];
      pre_i_[j] = ei_[j];
      value_[ns_ + 2 * j] = mi;      // sin
      value_[ns_ + 2 * j + 1] = mr;  // cos
    }
  }

  void accumulate(const double* xrow, double yv) {
    const std::size_t pp = static_cast<std::size_t>(p_);
    const double* col = y2_.data();  // the filtered columns: S_i at i, R_j at ns + 2j (sin), + 1 (cos)
    for (std::size_t i = 0; i < ns_; ++i) {
      const double s = col[i];
      double* a = &xs_sums_[i * pp];
      for (std::size_t q = 0; q < pp; ++q) a[q] += xrow[q] * s;
      ss_[i] += s * s;
      sy_[i] += s * yv;
    }
    const double* rc = col + ns_;
    for (std::size_t q = 0; q < pp; ++q) {
      const double xq = xrow[q];
      for (std::size_t j = 0; j < no_; ++j) {
        xr_[(j * pp + q) * 2] += xq * rc[2 * j];
        xr_[(j * pp + q) * 2 + 1] += xq * rc[2 * j + 1];
      }
    }
    for (std::size_t j = 0; j < no_; ++j) {
      const double s = rc[2 * j], c = rc[2 * j + 1];
      rr_[3 * j] += s * s;
      rr_[3 * j + 1] += s * c;
      rr_[3 * j + 2] += c * c;
      ry_[2 * j] += s * yv;
      ry_[2 * j + 1] += c * yv;
    }
    if (ns_ == 0 || no_ == 0) return;
    if (cross_centre_) {
      const std::size_t ic = ns_ / 2, jc = no_ / 2;
      for (std::size_t i = 0; i < ns_; ++i) {
        sr_[(i * no_ + jc) * 2] += col[i] * rc[2 * jc];
        sr_[(i * no_ + jc) * 2 + 1] += col[i] * rc[2 * jc + 1];
      }
      for (std::size_t j = 0; j < no_; ++j) {
        if (j == jc) continue;
        sr_[(ic * no_ + j) * 2] += col[ic] * rc[2 * j];
        sr_[(ic * no_ + j) * 2 + 1] += col[ic] * rc[2 * j + 1];
      }
      return;
    }
    for (std::size_t i = 0; i < ns_; ++i) {
      const double si = col[i];
      double* a = &sr_[i * no_ * 2];
      for (std::size_t j = 0; j < 2 * no_; ++j) a[j] += si * rc[j];
    }
  }

  double k_, dt_;
  int p_;
  std::vector<double> xs_, inv_xs_;
  double omega0_, step_;
  std::size_t ns_{0}, no_{0}, q_{0};
  bool derivatives_;
  bool cross_centre_;
  bool second_;
  std::size_t q1_{0};
  Disc fixed_{};
  bool started_{false};
  double pv_{0}, px_{0};
  std::vector<double> y1_, y2_, value_, omega_, inv_omega_, pre_r_, pre_i_, er_, ei_;
  std::vector<double> xs_sums_, ss_, sy_, xr_, rr_, ry_, sr_;
};

}  // namespace servo_uio
