// Bindings of identification_columns.hpp (servo_cli.identify's batch kernels): registered on
// the `servo_cli._core` module by bind_identify_kernels (called from core.cpp).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "status_error.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include <servo_uio/identification_columns.hpp>
#include <servo_uio/nonlinear_scan.hpp>

namespace py = pybind11;
using servo_uio::FrictionColumns;

namespace {

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;
using Ids = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>;
using Mask = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>;

FrictionColumns columns_of(const std::string& kind, double stribeck_velocity, py::object ripple_omega,
                           py::object position_force = py::none()) {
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
  if (!position_force.is_none()) {
    for (const py::handle h : position_force.cast<py::list>()) {
      const py::tuple t = h.cast<py::tuple>();
      if (t.size() != 2) throw py::value_error("position_force: (omega, harmonics) pairs");
      if (c.terms >= FrictionColumns::kMaxTerms)
        throw py::value_error("position_force: at most " + std::to_string(FrictionColumns::kMaxTerms) + " terms");
      const double omega = t[0].cast<double>();
      const int harmonics = t[1].cast<int>();
      if (!(std::isfinite(omega) && omega > 0)) throw py::value_error("position_force: omega must be finite and > 0");
      if (harmonics < 1 || harmonics > FrictionColumns::kMaxHarmonics)
        throw py::value_error("position_force: harmonics must be 1 .. " + std::to_string(FrictionColumns::kMaxHarmonics));
      c.term_omega[c.terms] = omega;
      c.term_harmonics[c.terms] = harmonics;
      ++c.terms;
    }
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
  servo_uio_python::check(st);
}

// The filters of servo_cli.identify.filters.SignalFilters for one segment, in two passes per
// chunk: `front` (position chain: s H x, s^2 H x; velocity estimate s/(k_v s+1)^2 x, k_v = dt;
// voltage chain H u, held) over the new samples, `back` (the columns' chains H g, held; the
// low-speed weight H 1(|v| < v_min), linear) over the rows ready. Each chain is a
// DoublePoleChain stepped as DoublePoleFilter.run steps it: the same numbers, fewer outputs.
// With `intervals` (the interval ending at each sample [s]), every chain steps over each
// sample's own interval (DoublePoleChain::discretise per sample: irregular sampling).
//
// The position chain's outputs carry the first-order hold's curvature correction: between
// samples the position is not linear (with the voltage held, x'' is nearly constant over an
// interval h) and the linear interpolant exceeds it by e = x'' tau (h - tau)/2, of mean
// h^2 x''/12. The chain's states y1, y2 are exact for the interpolant, so they exceed those of x
// by dy = (H1, H2)[e]; s^2 H x = (x_n - 2 y1 + y2)/k^2 takes the sample x_n itself, where e = 0,
// so it is off by -(2 dy1 - dy2)/k^2: about -(h/k)^2/12 of the acceleration (+0.08 % on b at
// k = 10 h, whatever h). The correction chain (held, constant k) filters e's mean
// (h^2/12) x'' with x'' from the velocity estimate's chain, s^2/(k_v s + 1)^2 x (nearly x'' up to
// 1/k_v, k_v = dt: the correction's content above 1/k matters too, for the a column), and
// acc += (2 c1 - c2)/k^2, vel -= (c1 - c2)/k.
class IdentificationChains {
 public:
  using Chain = servo_uio::DoublePoleChain<double>;
  IdentificationChains(double k, double dt, int columns, double velocity_k)
      : k_(k), kv_(velocity_k), dt_(dt), pos_({k, dt, Chain::Hold::linear}),
        vel_({velocity_k, dt, Chain::Hold::linear}),
        volt_({k, dt, Chain::Hold::zero}), curv_({k, dt, Chain::Hold::zero}), low_({k, dt, Chain::Hold::linear}),
        strict_({k, dt, Chain::Hold::linear}),
        cols_(static_cast<std::size_t>(columns), Chain({k, dt, Chain::Hold::zero})) {}

  static void check(double k, double dt, int columns, double velocity_k) {
    if (columns < 1) throw py::value_error("columns must be >= 1");
    for (const Chain::Params& p : {Chain::Params{k, dt, Chain::Hold::linear},
                                   Chain::Params{velocity_k, dt, Chain::Hold::linear}}) {
      const servo_uio::Status st = Chain::validate(p);
      servo_uio_python::check(st);
    }
  }

  void reset_position(double x0) {
    pos_.reset(x0);
    vel_.reset(x0);
    curv_.reset(0.0);
  }

  void reset_columns(const Array& g0, double low0) {
    if (g0.ndim() != 1 || g0.shape(0) != static_cast<py::ssize_t>(cols_.size()))
      throw py::value_error("reset_columns: one value per column");
    for (std::size_t j = 0; j < cols_.size(); ++j) cols_[j].reset(g0.data()[j]);
    low_.reset(low0);
    strict_.reset(low0);
  }

  py::tuple front(const Array& x, const Array& u, const py::object& intervals) {
    if (x.ndim() != 1 || u.ndim() != 1 || x.shape(0) != u.shape(0)) throw py::value_error("front: x and u (N,)");
    const py::ssize_t n = x.shape(0);
    const Array d = checked_intervals(intervals, n, std::min(k_, kv_), "front");
    py::array_t<double> acc(n), vel(n), uf(n), vest(n);
    const double* px = x.data();
    const double* pu = u.data();
    const double* pd = intervals.is_none() ? nullptr : d.data();
    double *pa = acc.mutable_data(), *pv = vel.mutable_data(), *pf = uf.mutable_data(), *pe = vest.mutable_data();
    {
      py::gil_scoped_release release;
      Chain pos = pos_, ve = vel_, vo = volt_, cu = curv_;
      Chain::Interval lin, held, vlin, vheld;
      const double inv_k2 = 1.0 / (k_ * k_), inv_k = 1.0 / k_, fixed_curv = dt_ * dt_ / 12.0;
      for (py::ssize_t i = 0; i < n; ++i) {
        double a, curv;  // curv: h^2/12
        if (pd != nullptr) {
          Chain::discretise(k_, pd[i], lin, held);
          Chain::discretise(kv_, pd[i], vlin, vheld);
          pos.step(px[i], lin);
          ve.step(px[i], vlin);
          vo.step(pu[i], held);
          a = pos.second_derivative();
          curv = pd[i] * pd[i] / 12.0;
          cu.step(curv * ve.second_derivative(), held);
        } else {
          pos.step(px[i]);
          ve.step(px[i]);
          vo.step(pu[i]);
          a = pos.second_derivative();
          cu.step(fixed_curv * ve.second_derivative());
        }
        pv[i] = pos.derivative() - (cu.first() - cu.second()) * inv_k;
        pa[i] = a + (2.0 * cu.first() - cu.second()) * inv_k2;
        pe[i] = ve.derivative();
        pf[i] = vo.second();
      }
      pos_ = pos;
      vel_ = ve;
      volt_ = vo;
      curv_ = cu;
    }
    return py::make_tuple(acc, vel, uf, vest);
  }

  // The columns' chains and the low-speed weight; with `strict_min_speed`, a second weight
  // H 1(|v| < strict_min_speed) (the stricter selection of the sensitivity check).
  py::tuple back(const Array& g, const Array& v, double min_speed, const py::object& intervals,
                 const py::object& strict_min_speed) {
    const py::ssize_t m = static_cast<py::ssize_t>(cols_.size());
    if (g.ndim() != 2 || g.shape(1) != m || v.ndim() != 1 || v.shape(0) != g.shape(0))
      throw py::value_error("back: g (N, columns) and v (N,)");
    const py::ssize_t n = g.shape(0);
    const Array d = checked_intervals(intervals, n, k_, "back");
    const bool strict = !strict_min_speed.is_none();
    const double min_strict = strict ? strict_min_speed.cast<double>() : 0.0;
    py::array_t<double> out({n, m}), w(n), ws(strict ? n : 0);
    const double* pg = g.data();
    const double* pv = v.data();
    const double* pd = intervals.is_none() ? nullptr : d.data();
    double* po = out.mutable_data();
    double* pw = w.mutable_data();
    double* pws = ws.mutable_data();
    {
      py::gil_scoped_release release;
      if (strict) {
        Chain::Interval lin, held;
        for (py::ssize_t i = 0; i < n; ++i) {
          if (pd != nullptr) {
            Chain::discretise(k_, pd[i], lin, held);
            strict_.step(std::fabs(pv[i]) < min_strict ? 1.0 : 0.0, lin);
          } else {
            strict_.step(std::fabs(pv[i]) < min_strict ? 1.0 : 0.0);
          }
          pws[i] = strict_.second();
        }
      }
      if (pd == nullptr) {
        for (py::ssize_t j = 0; j < m; ++j) {
          Chain c = cols_[static_cast<std::size_t>(j)];
          for (py::ssize_t i = 0; i < n; ++i) {
            c.step(pg[i * m + j]);
            po[i * m + j] = c.second();
          }
          cols_[static_cast<std::size_t>(j)] = c;
        }
        Chain low = low_;
        for (py::ssize_t i = 0; i < n; ++i) {
          low.step(std::fabs(pv[i]) < min_speed ? 1.0 : 0.0);
          pw[i] = low.second();
        }
        low_ = low;
      } else {  // per interval: one discretisation per row, for every chain
        Chain::Interval lin, held;
        for (py::ssize_t i = 0; i < n; ++i) {
          Chain::discretise(k_, pd[i], lin, held);
          for (py::ssize_t j = 0; j < m; ++j) {
            Chain& c = cols_[static_cast<std::size_t>(j)];
            c.step(pg[i * m + j], held);
            po[i * m + j] = c.second();
          }
          low_.step(std::fabs(pv[i]) < min_speed ? 1.0 : 0.0, lin);
          pw[i] = low_.second();
        }
      }
    }
    if (strict) return py::make_tuple(out, w, ws);
    return py::make_tuple(out, w);
  }

 private:
  // The intervals as an array of n values, each accepted by every chain of constant <= limit
  // (an empty array when None).
  static Array checked_intervals(const py::object& intervals, py::ssize_t n, double limit, const char* where) {
    if (intervals.is_none()) return Array(0);
    Array d = intervals.cast<Array>();
    if (d.ndim() != 1 || d.shape(0) != n)
      throw py::value_error(std::string(where) + ": intervals must be (N,), one per sample");
    const double* pd = d.data();
    for (py::ssize_t i = 0; i < n; ++i)
      if (!Chain::interval_ok(limit, pd[i]))
        throw py::value_error(std::string(where) + ": intervals must be finite, > 0 and <= " +
                              std::to_string(Chain::kMaxIntervalRatio) + " x the shortest filter constant " +
                              std::to_string(limit) + " s (got " + std::to_string(pd[i]) + " s)");
    return d;
  }

  double k_, kv_, dt_;
  Chain pos_, vel_, volt_, curv_, low_, strict_;
  std::vector<Chain> cols_;
};


// servo_uio::NonlinearScan (nonlinear_scan.hpp) for servo_cli.identify.nonlinear: state carried
// across calls, push() per segment chunk, the totals as arrays.
class NonlinearScanner {
 public:
  NonlinearScanner(double k, double dt, int p, std::vector<double> xs, double omega0, double step, std::size_t count,
                   bool derivatives, bool cross_centre, bool second)
      : scan_(k, dt, p, std::move(xs), omega0, step, count, derivatives, cross_centre, second) {}

  py::object push(const Array& x, const Array& v, bool restart, py::object used, py::object X0, py::object y,
                  py::object intervals, bool columns) {
    if (x.ndim() != 1 || v.ndim() != 1 || x.shape(0) != v.shape(0)) throw py::value_error("push: x and v (N,)");
    const py::ssize_t n = x.shape(0);
    const py::ssize_t p = scan_.base_columns();
    Mask mu;
    Array aX, ay, ai;
    if (!used.is_none()) {
      mu = Mask::ensure(used);
      aX = Array::ensure(X0);
      ay = Array::ensure(y);
      if (!mu || !aX || !ay || mu.ndim() != 1 || mu.shape(0) != n || ay.ndim() != 1 || ay.shape(0) != n ||
          aX.ndim() != 2 || aX.shape(0) != n || aX.shape(1) != p)
        throw py::value_error("push: used (N,), X0 (N, p) and y (N,)");
    }
    if (!intervals.is_none()) {
      ai = Array::ensure(intervals);
      if (!ai || ai.ndim() != 1 || ai.shape(0) != n) throw py::value_error("push: intervals (N,)");
      const double* pi = ai.data();
      for (py::ssize_t i = 0; i < n; ++i)
        if (!(std::isfinite(pi[i]) && pi[i] >= 0)) throw py::value_error("push: intervals must be finite and >= 0");
    }
    const py::ssize_t q = static_cast<py::ssize_t>(scan_.columns());
    py::array_t<double> out;
    double* po = nullptr;
    if (columns) {
      out = py::array_t<double>({n, q});
      po = out.mutable_data();
    }
    const double* px = x.data();
    const double* pv = v.data();
    const bool sums = !used.is_none();
    const std::uint8_t* pu = sums ? mu.data() : nullptr;
    const double* pX = sums ? aX.data() : nullptr;
    const double* py_ = sums ? ay.data() : nullptr;
    const double* pi = intervals.is_none() ? nullptr : ai.data();
    {
      py::gil_scoped_release release;
      scan_.push(px, pv, static_cast<std::size_t>(n), restart, pu, pX, py_, pi, po);
    }
    if (columns) return std::move(out);
    return py::none();
  }

  py::dict sums() const {
    const py::ssize_t ns = static_cast<py::ssize_t>(scan_.stribeck_count());
    const py::ssize_t no = static_cast<py::ssize_t>(scan_.ripple_count());
    const py::ssize_t p = scan_.base_columns();
    auto make = [](const std::vector<double>& src, std::vector<py::ssize_t> shape) {
      py::array_t<double> a(shape);
      std::copy(src.begin(), src.end(), a.mutable_data());
      return a;
    };
    py::dict d;
    d["xs"] = make(scan_.xs_sums(), {ns, p});
    d["ss"] = make(scan_.ss(), {ns});
    d["sy"] = make(scan_.sy(), {ns});
    d["xr"] = make(scan_.xr(), {no, p, 2});
    d["rr"] = make(scan_.rr(), {no, 3});
    d["ry"] = make(scan_.ry(), {no, 2});
    d["sr"] = make(scan_.sr(), {ns, no, 2});
    return d;
  }

  py::ssize_t columns() const { return static_cast<py::ssize_t>(scan_.columns()); }

 private:
  servo_uio::NonlinearScan scan_;
};

}  // namespace

void bind_identify_kernels(py::module_& m) {
  py::class_<NonlinearScanner>(m, "NonlinearScan", R"pbdoc(Streaming scan of the nonlinear identification columns (nonlinear_scan.hpp).

NonlinearScan(k, dt, p, xs, omega0, step, count, derivatives=False, cross_centre=False, second=False): columns
S_i = H[mean exp(-(v/xs_i)^2) sign(v)] for each xs_i, then R_j = H[mean (sin, cos)(omega_j x)]
for omega_j = omega0 + j step, j < count (derivatives: d S/d xs, d R/d omega instead; with second,
followed by d2 S/d xs2, d2 R/d omega2). Sums only without derivatives.
push(x, v, restart, used=None, X0=None, y=None, intervals=None, columns=False) per chunk of one
segment (restart: the chunk starts a segment; intervals: the interval ending at each sample [s],
None = dt), accumulating the totals with the base columns X0 (N, p) and y over the used rows,
returning the columns (N, len(xs) + 2 count) when asked. sums(): dict xs (ns, p), ss, sy (ns),
xr (no, p, 2), rr (no, 3: ss, sc, cc), ry (no, 2), sr (ns, no, 2) (cross_centre: only where i = ns // 2
or j = count // 2, the rest 0).)pbdoc")
      .def(py::init([](double k, double dt, int p, std::vector<double> xs, double omega0, double step,
                       py::ssize_t count, bool derivatives, bool cross_centre, bool second) {
             servo_uio::DoublePoleChain<double>::Params fp{k, dt, servo_uio::DoublePoleChain<double>::Hold::zero};
             const servo_uio::Status st = servo_uio::DoublePoleChain<double>::validate(fp);
             servo_uio_python::check(st);
             if (p < 0 || p > 64) throw py::value_error("p must be in [0, 64]");
             if (count < 0) throw py::value_error("count must be >= 0");
             for (double v : xs)
               if (!(std::isfinite(v) && v > 0)) throw py::value_error("xs must be finite and > 0");
             if (!(std::isfinite(omega0) && std::isfinite(step))) throw py::value_error("omega0, step must be finite");
             return NonlinearScanner(k, dt, p, std::move(xs), omega0, step, static_cast<std::size_t>(count), derivatives,
                                     cross_centre, second);
           }),
           py::arg("k"), py::arg("dt"), py::arg("p"), py::arg("xs"), py::arg("omega0") = 0.0, py::arg("step") = 0.0,
           py::arg("count") = 0, py::arg("derivatives") = false, py::arg("cross_centre") = false,
           py::arg("second") = false)
      .def("push", &NonlinearScanner::push, py::arg("x"), py::arg("v"), py::arg("restart"), py::arg("used") = py::none(),
           py::arg("X0") = py::none(), py::arg("y") = py::none(), py::arg("intervals") = py::none(),
           py::arg("columns") = false)
      .def("sums", &NonlinearScanner::sums)
      .def_property_readonly("columns", &NonlinearScanner::columns);

  py::class_<IdentificationChains>(m, "IdentificationChains", R"pbdoc(The identification filters of one segment (SignalFilters).

front(x, u) over new samples: (s^2 H x, s H x, H u held, s/(k_v s+1)^2 x with k_v = velocity_k,
default dt), the
position chain's outputs with the first-order hold's curvature correction;
back(g, v, min_speed) over ready rows: (H g held per column, H 1(|v| < min_speed) linear).
H = 1/(ks+1)^2, the DoublePoleFilter chains (the same numbers). State carries across calls.)pbdoc")
      .def(py::init([](double k, double dt, int columns, py::object velocity_k) {
             const double kv = velocity_k.is_none() ? dt : velocity_k.cast<double>();
             IdentificationChains::check(k, dt, columns, kv);
             return IdentificationChains(k, dt, columns, kv);
           }),
           py::arg("k"), py::arg("dt"), py::arg("columns"), py::arg("velocity_k") = py::none())
      .def("reset_position", &IdentificationChains::reset_position, py::arg("x0"),
           "The position and velocity chains at rest at x0.")
      .def("reset_columns", &IdentificationChains::reset_columns, py::arg("g0"), py::arg("low0"),
           "The column chains at rest at g0 (one per column), the low-speed chain at low0.")
      .def("front", &IdentificationChains::front, py::arg("x"), py::arg("u"), py::arg("intervals") = py::none(),
           "Filters new samples: returns (acc, vel, uf, v) = (s^2 H x, s H x, H u, s/(dt s+1)^2 x). "
           "intervals: None (every interval dt) or the interval ending at each sample [s] (irregular "
           "sampling, each <= 2 dt).")
      .def("back", &IdentificationChains::back, py::arg("g"), py::arg("v"), py::arg("min_speed"),
           py::arg("intervals") = py::none(), py::arg("strict_min_speed") = py::none(),
           "Filters ready rows: returns (H g (N, columns), H 1(|v| < min_speed)), and with "
           "strict_min_speed also H 1(|v| < strict_min_speed); intervals as for front (each <= 2 k).");

  m.def(
      "friction_interval_means",
      [](const std::string& kind, const Array& v, const Array& x, double stribeck_velocity, py::object ripple_omega,
         py::object position_force) {
        const FrictionColumns c = columns_of(kind, stribeck_velocity, ripple_omega, position_force);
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
      py::arg("ripple_omega") = py::none(), py::arg("position_force") = py::none(),
      R"pbdoc(Means of a friction model's columns over the N intervals between N+1 samples (v, x linear).

The columns of servo_cli.identify.models.FrictionModel.regressors (kind 'coulomb', 'asymmetric'
or 'stribeck' with stribeck_velocity; ripple_omega adds sin/cos(omega x)); an interval where v
changes sign is split at the crossing, each part by 3-point Gauss-Legendre. position_force: a
list of (omega, harmonics) pairs, each adding sin(n omega x), cos(n omega x), n = 1 .. harmonics,
their means in closed form (sin(n omega xm) sinc(n omega h), h half the interval's dx). Returns (N, m).)pbdoc");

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
      "block_sums_rows",
      [](const Array& time, double block, const py::list& parts, const Array& y, const Mask& used,
         const py::object& open) {
        const py::ssize_t n = time.shape(0);
        if (time.ndim() != 1 || y.ndim() != 1 || used.ndim() != 1 || y.shape(0) != n || used.shape(0) != n)
          throw py::value_error("block_sums_rows: time, y and used (N,)");
        if (!(std::isfinite(block) && block > 0)) throw py::value_error("block_sums_rows: block must be finite and > 0");
        std::vector<Array> keep;
        std::vector<servo_uio::StridedColumn> cols;
        for (const py::handle h : parts) {
          Array a = Array::ensure(h);
          if (!a || a.shape(0) != n || a.ndim() < 1 || a.ndim() > 2)
            throw py::value_error("block_sums_rows: parts of shape (N,) or (N, m)");
          const std::size_t width = a.ndim() == 2 ? static_cast<std::size_t>(a.shape(1)) : 1;
          for (std::size_t j = 0; j < width; ++j) cols.push_back({a.data() + j, width});
          keep.push_back(std::move(a));
        }
        if (cols.empty() || cols.size() > 64) throw py::value_error("block_sums_rows: 1 to 64 columns");
        const int p = static_cast<int>(cols.size());
        // open = (id, xtx (p, p), xty (p,), yty, count): the sums so far of the block the last call ended in
        Array open_xtx, open_xty;
        servo_uio::OpenBlockSums open_sums{};
        const servo_uio::OpenBlockSums* open_ptr = nullptr;
        if (!open.is_none()) {
          const py::tuple o = open.cast<py::tuple>();
          if (o.size() != 5) throw py::value_error("block_sums_rows: open = (id, xtx, xty, yty, count)");
          open_xtx = Array::ensure(o[1]);
          open_xty = Array::ensure(o[2]);
          if (!open_xtx || !open_xty || open_xtx.ndim() != 2 || open_xtx.shape(0) != p || open_xtx.shape(1) != p ||
              open_xty.ndim() != 1 || open_xty.shape(0) != p)
            throw py::value_error("block_sums_rows: open's xtx (p, p) and xty (p,)");
          open_sums = {o[0].cast<std::int64_t>(), open_xtx.data(), open_xty.data(), o[3].cast<double>(),
                       o[4].cast<std::int64_t>()};
          open_ptr = &open_sums;
        }
        std::vector<double> xtx, xty, yty;
        std::vector<std::int64_t> count, ids;
        std::size_t runs;
        {
          py::gil_scoped_release release;
          runs = servo_uio::block_sums_rows(time.data(), block, cols.data(), p, y.data(), used.data(),
                                            static_cast<std::size_t>(n), xtx, xty, yty, count, ids, open_ptr);
        }
        const py::ssize_t b = static_cast<py::ssize_t>(runs), pp = p;
        py::array_t<double> a({b, pp, pp}), c({b, pp}), d(b);
        py::array_t<std::int64_t> e(b), f(b);
        std::copy(xtx.begin(), xtx.end(), a.mutable_data());
        std::copy(xty.begin(), xty.end(), c.mutable_data());
        std::copy(yty.begin(), yty.end(), d.mutable_data());
        std::copy(count.begin(), count.end(), e.mutable_data());
        std::copy(ids.begin(), ids.end(), f.mutable_data());
        return py::make_tuple(a, c, d, e, f);
      },
      py::arg("time"), py::arg("block"), py::arg("parts"), py::arg("y"), py::arg("used"), py::arg("open") = py::none(),
      R"pbdoc(block_sums of the used rows of the design matrix [parts...] (each (N,) or (N, m), not
assembled), block ids floor(time / block). Returns (xtx, xty, yty, count, ids), one entry per run.
open = (id, xtx, xty, yty, count): the sums so far of the block the previous call ended in; a
first run of that id continues from them (the rounding of one call over the whole block).)pbdoc");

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
