#pragma once
/// @file identification_columns.hpp
/// @brief Batch kernels of the identification (servo_cli/identify, docs/identify.md): the
/// friction columns' interval means, per-block normal equations and the residual-periodicity
/// scan's sums for a grid of spatial frequencies. Host-side (double, std::vector), not for an MCU.
///
/// - `interval_means`: means of the friction (and ripple) columns g(v, x) over the intervals
///   between samples, v and x linear in between, an interval split where v changes sign, each
///   part integrated by 3-point Gauss-Legendre (the arithmetic of servo_cli.identify.filters.
///   interval_means, in the same order); the position-force columns sin/cos(n omega x) in
///   closed form.
/// - `block_sums`: X^T X, X^T y, y^T y and the count of consecutive rows with the same block id.
/// - `ripple_scan`: for omega_j = omega0 + j step, the sums X0^T R, R^T R, R^T y of the ripple
///   columns R = H[interval means of (sin, cos)(omega x)], x linear between samples, H the
///   zero-hold double-pole chain restarted at each segment start (servo_cli.identify.ripple).

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "identification_filters.hpp"

// The scan's loops are vectorised across frequencies; with GCC on x86-64 Linux the kernel is
// also compiled for AVX2 and chosen at run time (ifunc). The clones run the same operations per
// lane (no FMA, no reordering), so their results are identical.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
#define SERVO_UIO_SCAN_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define SERVO_UIO_SCAN_CLONES
#endif

namespace servo_uio {

/// The columns of a friction model (servo_cli.identify.models.FrictionModel.regressors): the
/// velocity-dependent friction columns, the ripple's (sin, cos)(omega x), then, per position-force
/// term t (base spatial frequency omega_t = 2 pi / period_t, harmonics_t harmonics), the columns
/// sin(n omega_t x), cos(n omega_t x) for n = 1 .. harmonics_t (issue 22, --position-force).
struct FrictionColumns {
  enum class Kind { coulomb, asymmetric, stribeck };
  static constexpr int kMaxTerms = 8;
  static constexpr int kMaxHarmonics = 64;
  Kind kind{Kind::coulomb};
  double stribeck_velocity{0.1};  ///< xs [m/s] (stribeck)
  bool ripple{false};
  double ripple_omega{0.0};  ///< [rad/m] (ripple)
  int terms{0};  ///< position-force terms (<= kMaxTerms)
  double term_omega[kMaxTerms]{};  ///< base spatial frequency of each term [rad/m]
  int term_harmonics[kMaxTerms]{};  ///< harmonics of each term (1 .. kMaxHarmonics)

  /// The columns evaluated pointwise (velocity and ripple; <= 6).
  int point_count() const noexcept {
    const int base = kind == Kind::coulomb ? 2 : kind == Kind::asymmetric ? 4 : 3;
    return base + (ripple ? 2 : 0);
  }

  /// The position-force columns (2 per harmonic).
  int position_count() const noexcept {
    int n = 0;
    for (int t = 0; t < terms; ++t) n += 2 * term_harmonics[t];
    return n;
  }

  int count() const noexcept { return point_count() + position_count(); }

  /// g(v, x) of the pointwise columns at one point into out[0 .. point_count()).
  void evaluate(double v, double x, double* out) const noexcept {
    const double s = v > 0 ? 1.0 : v < 0 ? -1.0 : (v == 0 ? 0.0 : v);  // np.sign: NaN stays NaN
    int i = 0;
    switch (kind) {
      case Kind::coulomb:
        out[i++] = s;
        out[i++] = 1.0;
        break;
      case Kind::asymmetric: {
        const double pos = v > 0 ? 1.0 : 0.0;
        const double neg = v < 0 ? 1.0 : 0.0;
        out[i++] = v * pos;
        out[i++] = pos;
        out[i++] = v * neg;
        out[i++] = -neg;
        break;
      }
      case Kind::stribeck: {
        const double t = v / stribeck_velocity;
        out[i++] = s;
        out[i++] = std::exp(-(t * t)) * s;
        out[i++] = 1.0;
        break;
      }
    }
    if (ripple) {
      const double phase = ripple_omega * x;
      out[i++] = std::sin(phase);
      out[i++] = std::cos(phase);
    }
  }

  /// The position-force columns' means over an interval with x linear from x0 to x1, in closed
  /// form: the mean of sin(a x) is sin(a xm) sinc(a h) and of cos(a x) is cos(a xm) sinc(a h),
  /// xm = (x0 + x1)/2, h = (x1 - x0)/2, sinc(z) = sin(z)/z (its Taylor series for |z| < 1e-4,
  /// exact to rounding). Into out[0 .. position_count()): per term, per harmonic (sin, cos).
  void position_means(double x0, double x1, double* out) const noexcept {
    const double xm = 0.5 * (x0 + x1), h = 0.5 * (x1 - x0);
    int i = 0;
    for (int t = 0; t < terms; ++t) {
      for (int n = 1; n <= term_harmonics[t]; ++n) {
        const double a = static_cast<double>(n) * term_omega[t];
        const double z = a * h;
        const double sinc = std::fabs(z) < 1e-4 ? 1.0 - z * z / 6.0 : std::sin(z) / z;
        const double phase = a * xm;
        out[i++] = std::sin(phase) * sinc;
        out[i++] = std::cos(phase) * sinc;
      }
    }
  }
};

/// Means of `cols` over the n intervals between the n + 1 samples v[0..n], x[0..n]; out is
/// row-major (n, cols.count()): the pointwise columns by Gauss-Legendre (split at a sign change
/// of v), the position-force columns in closed form (FrictionColumns::position_means).
inline void interval_means(const FrictionColumns& cols, const double* v, const double* x, std::size_t n,
                           double* out) noexcept {
  const int m = cols.count();
  const int mp = cols.point_count();
  const double root = std::sqrt(0.6);
  const double c[3] = {(-root + 1.0) / 2.0, (0.0 + 1.0) / 2.0, (root + 1.0) / 2.0};
  const double w[3] = {5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0};
  double g[3][8];
  for (std::size_t i = 0; i < n; ++i) {
    const double v0 = v[i], v1 = v[i + 1], x0 = x[i], x1 = x[i + 1];
    const double dv = v1 - v0, dx = x1 - x0;
    const bool cross = v0 * v1 < 0;
    const double theta = cross ? v0 / (v0 - v1) : 1.0;
    double* row = out + i * static_cast<std::size_t>(m);
    for (int part = 0; part < (cross ? 2 : 1); ++part) {
      const double lo = part == 0 ? 0.0 : theta;
      const double width = part == 0 ? theta : 1.0 - theta;
      for (int j = 0; j < 3; ++j) {
        const double s = lo + width * c[j];
        cols.evaluate(v0 + dv * s, x0 + dx * s, g[j]);
      }
      for (int k = 0; k < mp; ++k) {
        const double value = width * (w[0] * g[0][k] + w[1] * g[1][k] + w[2] * g[2][k]) / 2.0;
        row[k] = part == 0 ? value : row[k] + value;
      }
    }
    // the position columns: functions of x alone, x linear over the whole interval (no split)
    if (m > mp) cols.position_means(x0, x1, row + mp);
  }
}

/// a (p x p, upper triangle) += x x^T, b += x y.
inline void accumulate_row(double* a, double* b, const double* x, double y, int p) noexcept {
  for (int i = 0; i < p; ++i) {
    const double xi = x[i];
    for (int j = i; j < p; ++j) a[i * p + j] += xi * x[j];
    b[i] += xi * y;
  }
}

/// The lower triangle of a (p x p) from the upper.
inline void symmetrize(double* a, int p) noexcept {
  for (int i = 0; i < p; ++i)
    for (int j = 0; j < i; ++j) a[i * p + j] = a[j * p + i];
}

/// Normal equations of consecutive rows with the same id (ids non-decreasing): for each run b,
/// xtx[b] (p x p), xty[b] (p), yty[b], count[b]. X is row-major (n, p). Returns the runs.
inline std::size_t block_sums(const std::int64_t* ids, const double* X, const double* y, std::size_t n, int p,
                              std::vector<double>& xtx, std::vector<double>& xty, std::vector<double>& yty,
                              std::vector<std::int64_t>& count) {
  std::size_t runs = 0;
  const std::size_t pp = static_cast<std::size_t>(p) * static_cast<std::size_t>(p);
  for (std::size_t s0 = 0; s0 < n;) {
    std::size_t s1 = s0 + 1;
    while (s1 < n && ids[s1] == ids[s0]) ++s1;
    xtx.resize(xtx.size() + pp, 0.0);
    xty.resize(xty.size() + static_cast<std::size_t>(p), 0.0);
    double* a = xtx.data() + runs * pp;
    double* b = xty.data() + runs * static_cast<std::size_t>(p);
    double yy = 0.0;
    for (std::size_t r = s0; r < s1; ++r) {
      const double yr = y[r];
      accumulate_row(a, b, X + r * static_cast<std::size_t>(p), yr, p);
      yy += yr * yr;
    }
    symmetrize(a, p);
    yty.push_back(yy);
    count.push_back(static_cast<std::int64_t>(s1 - s0));
    ++runs;
    s0 = s1;
  }
  return runs;
}

/// One column of a design matrix: values at data[i * stride].
struct StridedColumn {
  const double* data;
  std::size_t stride;
};

/// The sums so far of a block the previous call ended in (rows of a block may come in several
/// calls): `block_sums_rows` continues that block's run from them, row by row, so a block split
/// across calls has the rounding of one call (not the sum of two partial sums).
struct OpenBlockSums {
  std::int64_t id;
  const double* xtx;  // p x p
  const double* xty;  // p
  double yty;
  std::int64_t count;
};

/// `block_sums` of the used rows (used[i] != 0) of the design matrix whose p columns are
/// `columns` (not assembled), with the block id floor(time[i] / block) of each row; `ids` gets
/// each run's id. With `open` and a first run of its id, that run starts from its sums.
/// Returns the runs.
inline std::size_t block_sums_rows(const double* time, double block, const StridedColumn* columns, int p,
                                   const double* y, const std::uint8_t* used, std::size_t n, std::vector<double>& xtx,
                                   std::vector<double>& xty, std::vector<double>& yty,
                                   std::vector<std::int64_t>& count, std::vector<std::int64_t>& ids,
                                   const OpenBlockSums* open_block = nullptr) {
  std::size_t runs = 0;
  const std::size_t pp = static_cast<std::size_t>(p) * static_cast<std::size_t>(p);
  double xr[64];
  double* a = nullptr;
  double* b = nullptr;
  std::int64_t open = 0;
  for (std::size_t r = 0; r < n; ++r) {
    if (!used[r]) continue;
    const std::int64_t id = static_cast<std::int64_t>(std::floor(time[r] / block));
    if (runs == 0 || id != open) {
      if (runs > 0) symmetrize(a, p);
      xtx.resize(xtx.size() + pp, 0.0);
      xty.resize(xty.size() + static_cast<std::size_t>(p), 0.0);
      yty.push_back(0.0);
      count.push_back(0);
      ids.push_back(id);
      a = xtx.data() + runs * pp;
      b = xty.data() + runs * static_cast<std::size_t>(p);
      if (runs == 0 && open_block != nullptr && open_block->id == id) {
        for (std::size_t i = 0; i < pp; ++i) a[i] = open_block->xtx[i];
        for (int i = 0; i < p; ++i) b[i] = open_block->xty[i];
        yty.back() = open_block->yty;
        count.back() = open_block->count;
      }
      open = id;
      ++runs;
    }
    for (int i = 0; i < p; ++i) xr[i] = columns[i].data[r * columns[i].stride];
    const double yr = y[r];
    accumulate_row(a, b, xr, yr, p);
    yty.back() += yr * yr;
    ++count.back();
  }
  if (runs > 0) symmetrize(a, p);
  return runs;
}

/// The ripple scan's sums for `count` spatial frequencies omega_j = omega0 + j step, over the
/// rows of x (segments start at `starts`, ascending, the first 0). X0 is row-major (n, p), y
/// (n); only rows with used[i] enter the sums. Outputs (per omega j, row-major):
/// xr[j] (p x 2) = X0^T R, rr[j] (3) = (sum s^2, sum s c, sum c^2), ry[j] (2) = R^T y, with
/// R = (H sin-mean, H cos-mean); `columns` (optional, n x 2): R of omega0.
///
/// The frequencies are taken in blocks of 64 (the chains' states and the sums of a block stay
/// in L1). Per sample and block, exp(i omega x) of the block's first frequency and exp(i step x)
/// come from the cosine and sine of the standard library, the block's 64 phases from products of 8 powers of each (error
/// ~1e-14). An interval's mean of exp(i omega x) is (e^{i p1} - e^{i p0}) / (i omega dx), or
/// e^{i mid} = e^{i p1} e^{-i d/2} (to d^2/8) where |d| = |omega dx| < 1e-6.
SERVO_UIO_SCAN_CLONES inline void ripple_scan(const double* x, std::size_t n, const std::int64_t* starts, std::size_t segments,
                        const std::uint8_t* used, const double* X0, int p, const double* y, double k, double dt,
                        double omega0, double step, std::size_t count, double* xr, double* rr, double* ry,
                        double* columns = nullptr) {
  constexpr std::size_t kRoot = 8, kBlock = kRoot * kRoot;
  DoublePoleChain<double> chain({k, dt, DoublePoleChain<double>::Hold::zero});
  const double f00 = chain.transition(0, 0), f01 = chain.transition(0, 1);
  const double f10 = chain.transition(1, 0), f11 = chain.transition(1, 1);
  const double g0 = chain.current_gain(0), g1 = chain.current_gain(1);
  const std::size_t pr = static_cast<std::size_t>(p);
  alignas(64) double om[kBlock], inv_om[kBlock];
  alignas(64) double er[kBlock], ei[kBlock], pre[kBlock], pim[kBlock], mr[kBlock], mi[kBlock];
  alignas(64) double ar[kBlock], ai[kBlock], br[kBlock], bi[kBlock];  // chain states (y1, y2), re/im
  alignas(64) double lo_r[kRoot], lo_i[kRoot], hi_r[kRoot], hi_i[kRoot];
  std::vector<double> acc_store((2 * pr + 5) * kBlock);
  double* acc = acc_store.data();
  for (std::size_t j0 = 0; j0 < count; j0 += kBlock) {
    const std::size_t L = count - j0 < kBlock ? count - j0 : kBlock;
    const std::size_t rows = (L + kRoot - 1) / kRoot;  // of the 8 x 8 phases
    for (std::size_t l = 0; l < kBlock; ++l) {
      om[l] = omega0 + static_cast<double>(j0 + (l < L ? l : L - 1)) * step;
      inv_om[l] = om[l] != 0 ? 1.0 / om[l] : 0.0;
      er[l] = ei[l] = pre[l] = pim[l] = ar[l] = ai[l] = br[l] = bi[l] = 0.0;
    }
    std::fill(acc_store.begin(), acc_store.end(), 0.0);
    std::size_t seg = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const bool start = seg < segments && static_cast<std::size_t>(starts[seg]) == i;
      if (start) ++seg;
      const double xi = x[i];
      // e^{i omega_l x_i}, l = 8a + b: (e^{i om_0 x} (e^{i 8 step x})^a) (e^{i step x})^b.
      const double wr = step != 0 ? std::cos(step * xi) : 1.0, wi = step != 0 ? std::sin(step * xi) : 0.0;
      lo_r[0] = 1.0;
      lo_i[0] = 0.0;
      for (std::size_t b = 1; b < kRoot; ++b) {
        lo_r[b] = lo_r[b - 1] * wr - lo_i[b - 1] * wi;
        lo_i[b] = lo_r[b - 1] * wi + lo_i[b - 1] * wr;
      }
      const double w8r = lo_r[kRoot - 1] * wr - lo_i[kRoot - 1] * wi;
      const double w8i = lo_r[kRoot - 1] * wi + lo_i[kRoot - 1] * wr;
      hi_r[0] = std::cos(om[0] * xi);
      hi_i[0] = std::sin(om[0] * xi);
      for (std::size_t a = 1; a < rows; ++a) {
        hi_r[a] = hi_r[a - 1] * w8r - hi_i[a - 1] * w8i;
        hi_i[a] = hi_r[a - 1] * w8i + hi_i[a - 1] * w8r;
      }
      for (std::size_t a = 0; a < rows; ++a) {
        const double hr = hi_r[a], hm = hi_i[a];
        double* pr_ = er + a * kRoot;
        double* pi_ = ei + a * kRoot;
        for (std::size_t b = 0; b < kRoot; ++b) {
          pr_[b] = hr * lo_r[b] - hm * lo_i[b];
          pi_[b] = hr * lo_i[b] + hm * lo_r[b];
        }
      }
      const double dx = start ? 0.0 : xi - x[i - 1];
      if (start) {  // the first (empty) interval's mean is the value; the chains rest at it
        for (std::size_t l = 0; l < L; ++l) {
          ar[l] = br[l] = pre[l] = er[l];
          ai[l] = bi[l] = pim[l] = ei[l];
        }
      }
      // |omega dx| < 1e-6 for l < small (omega_l >= 0 increases with l: step >= 0).
      std::size_t small = 0;
      const double adx = std::fabs(dx);
      while (small < L && std::fabs(om[small]) * adx < 1e-6) ++small;
      for (std::size_t l = 0; l < small; ++l) {  // e^{i mid}
        const double h = 0.5 * om[l] * dx;
        mr[l] = er[l] + ei[l] * h;
        mi[l] = ei[l] - er[l] * h;
      }
      const double inv_dx = dx != 0 ? 1.0 / dx : 0.0;
      for (std::size_t l = small; l < L; ++l) {
        const double inv = inv_om[l] * inv_dx;
        mr[l] = (ei[l] - pim[l]) * inv;
        mi[l] = (pre[l] - er[l]) * inv;
      }
      for (std::size_t l = 0; l < L; ++l) {
        pre[l] = er[l];
        pim[l] = ei[l];
        const double a_r = f00 * ar[l] + f01 * br[l] + g0 * mr[l];
        const double a_i = f00 * ai[l] + f01 * bi[l] + g0 * mi[l];
        const double b_r = f10 * ar[l] + f11 * br[l] + g1 * mr[l];
        const double b_i = f10 * ai[l] + f11 * bi[l] + g1 * mi[l];
        ar[l] = a_r;
        ai[l] = a_i;
        br[l] = b_r;
        bi[l] = b_i;
      }
      if (columns != nullptr && j0 == 0) {  // R of the first frequency: (H sin-mean, H cos-mean)
        columns[2 * i] = bi[0];
        columns[2 * i + 1] = br[0];
      }
      if (!used[i]) continue;
      const double* xrow = X0 + i * pr;
      const double yi = y[i];
      for (std::size_t q = 0; q < pr; ++q) {
        const double xq = xrow[q];
        double* as = acc + (2 * q) * kBlock;
        double* ac = acc + (2 * q + 1) * kBlock;
        for (std::size_t l = 0; l < L; ++l) {
          as[l] += xq * bi[l];
          ac[l] += xq * br[l];
        }
      }
      double* ss2 = acc + (2 * pr) * kBlock;
      double* sc = acc + (2 * pr + 1) * kBlock;
      double* cc2 = acc + (2 * pr + 2) * kBlock;
      double* sy = acc + (2 * pr + 3) * kBlock;
      double* cy = acc + (2 * pr + 4) * kBlock;
      for (std::size_t l = 0; l < L; ++l) {
        const double s = bi[l], c = br[l];
        ss2[l] += s * s;
        sc[l] += s * c;
        cc2[l] += c * c;
        sy[l] += s * yi;
        cy[l] += c * yi;
      }
    }
    for (std::size_t l = 0; l < L; ++l) {
      const std::size_t j = j0 + l;
      for (std::size_t q = 0; q < pr; ++q) {
        xr[j * 2 * pr + 2 * q] = acc[(2 * q) * kBlock + l];
        xr[j * 2 * pr + 2 * q + 1] = acc[(2 * q + 1) * kBlock + l];
      }
      for (std::size_t r = 0; r < 3; ++r) rr[j * 3 + r] = acc[(2 * pr + r) * kBlock + l];
      ry[j * 2] = acc[(2 * pr + 3) * kBlock + l];
      ry[j * 2 + 1] = acc[(2 * pr + 4) * kBlock + l];
    }
  }
}

}  // namespace servo_uio
