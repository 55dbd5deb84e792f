// NonlinearScan (nonlinear_scan.hpp): the streaming scanner of the identification's nonlinear
// columns. Against independent facts: a chain at rest at a constant input stays there (the
// columns of a motionless or constant-speed axis are exp(-(v/xs)^2) sign(v) and sin/cos of the
// position, exactly); per-sample intervals equal to a fixed d give the scanner built with
// dt = d; chunks of any size give the same columns; the accumulated sums are the sums of the
// returned columns; the derivative columns are central differences of the columns.
#include <cmath>
#include <cstdint>
#include <vector>

#include <servo_uio/nonlinear_scan.hpp>

#include "check.hpp"

using servo_uio::NonlinearScan;

namespace {

const double kK = 4e-3, kDt = 1e-3;

void signals(std::size_t n, std::vector<double>& x, std::vector<double>& v) {
  x.resize(n);
  v.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) * kDt;
    x[i] = 0.02 * std::sin(25.0 * t) + 0.01 * t;
    v[i] = 0.5 * std::cos(25.0 * t) + 0.01;
  }
}

std::vector<double> run(NonlinearScan& scan, const std::vector<double>& x, const std::vector<double>& v,
                        std::size_t chunk, const double* intervals = nullptr) {
  const std::size_t n = x.size(), q = scan.columns();
  std::vector<double> out(n * q);
  for (std::size_t c0 = 0; c0 < n; c0 += chunk) {
    const std::size_t m = c0 + chunk < n ? chunk : n - c0;
    scan.push(x.data() + c0, v.data() + c0, m, c0 == 0, nullptr, nullptr, nullptr,
              intervals != nullptr ? intervals + c0 : nullptr, out.data() + c0 * q);
  }
  return out;
}

void constant_inputs_stay() {
  const std::size_t n = 400;
  std::vector<double> x(n, 0.03), v(n, 0.07);
  NonlinearScan scan(kK, kDt, 0, {0.05}, 300.0, 10.0, 2, false);
  const std::vector<double> out = run(scan, x, v, 64);
  const double s = std::exp(-(0.07 / 0.05) * (0.07 / 0.05));
  for (std::size_t i = 0; i < n; ++i) {
    CHECK_NEAR(out[i * 5], s, 1e-14);
    for (int j = 0; j < 2; ++j) {
      CHECK_NEAR(out[i * 5 + 1 + 2 * j], std::sin((300.0 + 10.0 * j) * 0.03), 1e-13);
      CHECK_NEAR(out[i * 5 + 2 + 2 * j], std::cos((300.0 + 10.0 * j) * 0.03), 1e-13);
    }
  }
}

void intervals_and_chunks() {
  std::vector<double> x, v;
  signals(1500, x, v);
  NonlinearScan a(kK, kDt, 0, {0.02, 0.3}, 250.0, 5.0, 3, false);
  const std::vector<double> whole = run(a, x, v, 1500);
  NonlinearScan b(kK, kDt, 0, {0.02, 0.3}, 250.0, 5.0, 3, false);
  const std::vector<double> pieces = run(b, x, v, 7);
  bool same = true;
  for (std::size_t i = 0; i < whole.size(); ++i) same = same && whole[i] == pieces[i];
  CHECK(same);
  // every interval 2 dt: the scanner built with dt' = 2 dt
  std::vector<double> d(x.size(), 2 * kDt);
  NonlinearScan c(kK, kDt, 0, {0.02, 0.3}, 250.0, 5.0, 3, false);
  const std::vector<double> irregular = run(c, x, v, 100, d.data());
  NonlinearScan e(kK, 2 * kDt, 0, {0.02, 0.3}, 250.0, 5.0, 3, false);
  const std::vector<double> fixed = run(e, x, v, 100);
  double worst = 0.0;
  for (std::size_t i = 0; i < fixed.size(); ++i) worst = std::fmax(worst, std::fabs(fixed[i] - irregular[i]));
  CHECK_NEAR(worst, 0.0, 1e-15);
}

void sums_are_the_columns_sums() {
  std::vector<double> x, v;
  signals(800, x, v);
  const std::size_t n = x.size();
  const int p = 2;
  std::vector<double> X0(n * p), y(n);
  std::vector<std::uint8_t> used(n);
  for (std::size_t i = 0; i < n; ++i) {
    X0[i * 2] = 1.0;
    X0[i * 2 + 1] = std::sin(0.01 * static_cast<double>(i));
    y[i] = std::cos(0.013 * static_cast<double>(i));
    used[i] = (i % 3) != 0 ? 1 : 0;
  }
  NonlinearScan scan(kK, kDt, p, {0.05, 0.2}, 300.0, 7.0, 2, false);
  const std::size_t q = scan.columns();
  std::vector<double> out(n * q);
  scan.push(x.data(), v.data(), n, true, used.data(), X0.data(), y.data(), nullptr, out.data());
  double xs1 = 0.0, sy0 = 0.0, rr1 = 0.0, sr = 0.0, xr = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!used[i]) continue;
    const double* r = &out[i * q];
    xs1 += X0[i * 2 + 1] * r[1];
    sy0 += r[0] * y[i];
    rr1 += r[2] * r[3];  // ripple 0: sin * cos
    sr += r[1] * r[5];   // S_1 * cos of ripple 1
    xr += X0[i * 2] * r[4];  // X0[:, 0] * sin of ripple 1
  }
  CHECK_NEAR(scan.xs_sums()[1 * p + 1], xs1, 1e-12 * std::fabs(xs1) + 1e-15);
  CHECK_NEAR(scan.sy()[0], sy0, 1e-12 * std::fabs(sy0) + 1e-15);
  CHECK_NEAR(scan.rr()[1], rr1, 1e-12 * std::fabs(rr1) + 1e-15);
  CHECK_NEAR(scan.sr()[(1 * 2 + 1) * 2 + 1], sr, 1e-12 * std::fabs(sr) + 1e-15);
  CHECK_NEAR(scan.xr()[(1 * p + 0) * 2], xr, 1e-12 * std::fabs(xr) + 1e-15);
}

void derivatives_are_differences() {
  std::vector<double> x, v;
  signals(600, x, v);
  const double xs = 0.3, om = 314.0, hs = 1e-6, ho = 1e-4;
  NonlinearScan d(kK, kDt, 0, {xs}, om, 0.0, 1, true, false, true);
  const std::vector<double> got = run(d, x, v, 600);
  NonlinearScan up(kK, kDt, 0, {xs + hs}, om + ho, 0.0, 1, false);
  NonlinearScan dn(kK, kDt, 0, {xs - hs}, om - ho, 0.0, 1, false);
  const std::vector<double> a = run(up, x, v, 600), b = run(dn, x, v, 600);
  NonlinearScan d1u(kK, kDt, 0, {xs + hs}, om + ho, 0.0, 1, true);
  NonlinearScan d1d(kK, kDt, 0, {xs - hs}, om - ho, 0.0, 1, true);
  const std::vector<double> c = run(d1u, x, v, 600), e = run(d1d, x, v, 600);
  for (std::size_t i = 0; i < x.size(); ++i) {
    CHECK_NEAR(got[i * 6], (a[i * 3] - b[i * 3]) / (2 * hs), 1e-6);
    CHECK_NEAR(got[i * 6 + 1], (a[i * 3 + 1] - b[i * 3 + 1]) / (2 * ho), 1e-6);
    CHECK_NEAR(got[i * 6 + 2], (a[i * 3 + 2] - b[i * 3 + 2]) / (2 * ho), 1e-6);
    CHECK_NEAR(got[i * 6 + 3], (c[i * 3] - e[i * 3]) / (2 * hs), 1e-5);
    CHECK_NEAR(got[i * 6 + 4], (c[i * 3 + 1] - e[i * 3 + 1]) / (2 * ho), 1e-6);
    CHECK_NEAR(got[i * 6 + 5], (c[i * 3 + 2] - e[i * 3 + 2]) / (2 * ho), 1e-6);
  }
}

}  // namespace

int main() {
  constant_inputs_stay();
  intervals_and_chunks();
  sums_are_the_columns_sums();
  derivatives_are_differences();
  return servo_uio_test::finish("test_nonlinear_scan");
}
