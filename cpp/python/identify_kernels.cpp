// Bindings of identification_columns.hpp (servo_cli.identify's batch kernels): registered on
// the `servo_cli._core` module by bind_identify_kernels (called from core.cpp).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include <servo_uio/identification_columns.hpp>

namespace py = pybind11;
using servo_uio::FrictionColumns;

namespace {

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;
using Ids = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>;
using Mask = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>;

FrictionColumns columns_of(const std::string& kind, double stribeck_velocity, py::object ripple_omega) {
  FrictionColumns c;
  if (kind == "coulomb") {
    c.kind = FrictionColumns::Kind::coulomb;
  } else if (kind == "asymmetric") {
    c.kind = FrictionColumns::Kind::asymmetric;
  } else if (kind == "stribeck") {
    c.kind = FrictionColumns::Kind::stribeck;
    if (!(std::isfinite(stribeck_velocity) && stribeck_velocity > 0))
      throw py::value_error("invalid parameter 'stribeck_velocity': must be finite and > 0");
  } else {
    throw py::value_error("kind must be 'coulomb', 'asymmetric' or 'stribeck'");
  }
  c.stribeck_velocity = stribeck_velocity;
  if (!ripple_omega.is_none()) {
    c.ripple = true;
    c.ripple_omega = ripple_omega.cast<double>();
  }
  return c;
}

void check_scan(py::ssize_t n, const Ids& starts, double k, double dt, double omega0, double step) {
  if (!(std::isfinite(omega0) && omega0 >= 0 && std::isfinite(step) && step >= 0))
    throw py::value_error("ripple_scan: omega and step must be finite and >= 0");
  const std::int64_t* ps = starts.data();
  const py::ssize_t segments = starts.shape(0);
  if (n > 0 && (segments == 0 || ps[0] != 0)) throw py::value_error("ripple_scan: the first segment starts at 0");
  for (py::ssize_t s = 1; s < segments; ++s)
    if (ps[s] <= ps[s - 1] || ps[s] >= n) throw py::value_error("ripple_scan: starts must be increasing, < len(x)");
  servo_uio::DoublePoleChain<double>::Params fp{k, dt, servo_uio::DoublePoleChain<double>::Hold::zero};
  const servo_uio::Status st = servo_uio::DoublePoleChain<double>::validate(fp);
  if (!st) throw py::value_error(std::string("invalid parameter '") + st.parameter + "': must be " + st.requirement);
}

}  // namespace

void bind_identify_kernels(py::module_& m) {
  m.def(
      "friction_interval_means",
      [](const std::string& kind, const Array& v, const Array& x, double stribeck_velocity, py::object ripple_omega) {
        const FrictionColumns c = columns_of(kind, stribeck_velocity, ripple_omega);
        if (v.ndim() != 1 || x.ndim() != 1 || v.shape(0) != x.shape(0) || v.shape(0) < 1)
          throw py::value_error("v and x must be 1-D arrays of the same length >= 1");
        const py::ssize_t n = v.shape(0) - 1;
        py::array_t<double> out({n, static_cast<py::ssize_t>(c.count())});
        const double* pv = v.data();
        const double* px = x.data();
        double* po = out.mutable_data();
        {
          py::gil_scoped_release release;
          servo_uio::interval_means(c, pv, px, static_cast<std::size_t>(n), po);
        }
        return out;
      },
      py::arg("kind"), py::arg("v"), py::arg("x"), py::arg("stribeck_velocity") = 0.1,
      py::arg("ripple_omega") = py::none(),
      R"pbdoc(Means of a friction model's columns over the N intervals between N+1 samples (v, x linear).

The columns of servo_cli.identify.models.FrictionModel.regressors (kind 'coulomb', 'asymmetric'
or 'stribeck' with stribeck_velocity; ripple_omega adds sin/cos(omega x)); an interval where v
changes sign is split at the crossing, each part by 3-point Gauss-Legendre. Returns (N, m).)pbdoc");

  m.def(
      "block_sums",
      [](const Ids& ids, const Array& X, const Array& y) {
        if (X.ndim() != 2 || ids.ndim() != 1 || y.ndim() != 1 || ids.shape(0) != X.shape(0) || y.shape(0) != X.shape(0))
          throw py::value_error("block_sums: ids (N,), X (N, p) and y (N,)");
        const std::size_t n = static_cast<std::size_t>(X.shape(0));
        const int p = static_cast<int>(X.shape(1));
        const std::int64_t* pi = ids.data();
        for (std::size_t i = 1; i < n; ++i)
          if (pi[i] < pi[i - 1]) throw py::value_error("block_sums: ids must be non-decreasing");
        std::vector<double> xtx, xty, yty;
        std::vector<std::int64_t> count;
        std::size_t runs;
        {
          py::gil_scoped_release release;
          runs = servo_uio::block_sums(pi, X.data(), y.data(), n, p, xtx, xty, yty, count);
        }
        const py::ssize_t b = static_cast<py::ssize_t>(runs), pp = p;
        py::array_t<double> a({b, pp, pp}), c({b, pp}), d(b);
        py::array_t<std::int64_t> e(b);
        std::copy(xtx.begin(), xtx.end(), a.mutable_data());
        std::copy(xty.begin(), xty.end(), c.mutable_data());
        std::copy(yty.begin(), yty.end(), d.mutable_data());
        std::copy(count.begin(), count.end(), e.mutable_data());
        return py::make_tuple(a, c, d, e);
      },
      py::arg("ids"), py::arg("X"), py::arg("y"),
      R"pbdoc(Normal equations of each run of equal consecutive ids (non-decreasing).

Returns (xtx (B, p, p), xty (B, p), yty (B,), count (B,)), one entry per run.)pbdoc");

  m.def(
      "ripple_scan",
      [](const Array& x, const Ids& starts, const Mask& used, const Array& X0, const Array& y, double k, double dt,
         double omega0, double step, py::ssize_t count) {
        if (x.ndim() != 1 || used.ndim() != 1 || y.ndim() != 1 || X0.ndim() != 2 || starts.ndim() != 1)
          throw py::value_error("ripple_scan: x, used, y, starts 1-D and X0 2-D");
        const py::ssize_t n = x.shape(0);
        if (used.shape(0) != n || y.shape(0) != n || X0.shape(0) != n)
          throw py::value_error("ripple_scan: x, used, X0 and y must have the same length");
        if (count < 0) throw py::value_error("ripple_scan: count must be >= 0");
        check_scan(n, starts, k, dt, omega0, step);
        const std::int64_t* ps = starts.data();
        const py::ssize_t segments = starts.shape(0);
        const py::ssize_t p = X0.shape(1);
        py::array_t<double> xr({count, p, py::ssize_t(2)}), rr({count, py::ssize_t(3)}), ry({count, py::ssize_t(2)});
        const double* px = x.data();
        const std::uint8_t* pu = used.data();
        const double* pX = X0.data();
        const double* py_ = y.data();
        double* o1 = xr.mutable_data();
        double* o2 = rr.mutable_data();
        double* o3 = ry.mutable_data();
        {
          py::gil_scoped_release release;
          servo_uio::ripple_scan(px, static_cast<std::size_t>(n), ps, static_cast<std::size_t>(segments), pu, pX,
                                 static_cast<int>(p), py_, k, dt, omega0, step, static_cast<std::size_t>(count), o1, o2, o3);
        }
        return py::make_tuple(xr, rr, ry);
      },
      py::arg("x"), py::arg("starts"), py::arg("used"), py::arg("X0"), py::arg("y"), py::arg("k"), py::arg("dt"),
      py::arg("omega0"), py::arg("step"), py::arg("count"),
      R"pbdoc(The residual-periodicity scan's sums for omega_j = omega0 + j step, j < count.

R = H[interval means of (sin, cos)(omega x)] (x linear between samples, H = 1/(ks+1)^2 held,
restarted at each segment start, `starts` ascending from 0); over the rows with `used`:
returns (X0^T R (count, p, 2), (sum s^2, sum s c, sum c^2) (count, 3), R^T y (count, 2)).)pbdoc");

  m.def(
      "ripple_columns",
      [](const Array& x, const Ids& starts, double k, double dt, double omega) {
        if (x.ndim() != 1 || starts.ndim() != 1) throw py::value_error("ripple_columns: x and starts 1-D");
        const py::ssize_t n = x.shape(0);
        check_scan(n, starts, k, dt, omega, 0.0);
        std::vector<std::uint8_t> none(static_cast<std::size_t>(n), 0);
        py::array_t<double> out({n, py::ssize_t(2)});
        double sums[3 + 2];
        const double* px = x.data();
        const std::int64_t* ps = starts.data();
        const std::size_t segments = static_cast<std::size_t>(starts.shape(0));
        double* po = out.mutable_data();
        {
          py::gil_scoped_release release;
          servo_uio::ripple_scan(px, static_cast<std::size_t>(n), ps, segments,
                                 none.data(), nullptr, 0, px, k, dt, omega, 0.0, 1, nullptr, sums, sums + 3, po);
        }
        return out;
      },
      py::arg("x"), py::arg("starts"), py::arg("k"), py::arg("dt"), py::arg("omega"),
      R"pbdoc(The ripple columns of ripple_scan at one omega: (H sin-mean, H cos-mean), shape (N, 2).)pbdoc");
}
