// pybind11 bindings of axis_twin.hpp: the digital twin's batch kernels (loops in C++ over numpy
// arrays, the GIL released). Used by servo_cli.twin.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include "status_error.hpp"

#include <optional>
#include <string>
#include <vector>

#include <servo_uio/axis_twin.hpp>
#include <servo_uio/controller.hpp>

namespace py = pybind11;
using namespace servo_uio;

namespace {

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;
// A model file holds up to 8 position-force terms of 64 harmonics (servo_cli.common.position_force).
using Twin = AxisTwin<double, 8, 64>;

using servo_uio_python::check;

// A closed loop over n samples from (x0, v0): at each sample the state is recorded, the loop's
// voltage command(i, twin) computed and the plant input gain * voltage held over dt[i] (the GIL
// released; `command` must not touch Python objects).
template <typename Command>
void closed_loop(const Twin& t, double x0, double v0, py::ssize_t n, const double* pd, double gain, double* px,
                 double* pv, double* pu, Command command) {
  py::gil_scoped_release release;
  Twin local = t;
  local.reset({x0, v0});
  for (py::ssize_t i = 0; i < n; ++i) {
    px[i] = local.state().position;
    pv[i] = local.state().velocity;
    pu[i] = command(i, local);
    if (i + 1 < n) local.step(gain * pu[i], pd[i]);
  }
}

Twin make_twin(double a, double b, double coulomb_positive, double coulomb_negative, double static_excess,
               double stribeck_velocity, double viscous_positive, double viscous_negative, double offset,
               const std::vector<double>& periods, const std::vector<std::vector<int>>& n,
               const std::vector<std::vector<double>>& amplitude, const std::vector<std::vector<double>>& phase,
               int substeps) {
  Twin::Params p;
  p.a = a;
  p.b = b;
  p.coulomb_positive = coulomb_positive;
  p.coulomb_negative = coulomb_negative;
  p.static_excess = static_excess;
  p.stribeck_velocity = stribeck_velocity;
  p.viscous_positive = viscous_positive;
  p.viscous_negative = viscous_negative;
  p.offset = offset;
  p.substeps = substeps;
  const std::size_t terms = periods.size();
  if (n.size() != terms || amplitude.size() != terms || phase.size() != terms)
    throw py::value_error("periods, n, amplitude and phase must have one entry per position-force term");
  if (terms > static_cast<std::size_t>(Twin::Force::max_terms))
    throw py::value_error("at most " + std::to_string(Twin::Force::max_terms) + " position-force terms");
  for (std::size_t j = 0; j < terms; ++j) {
    typename Twin::Force::Map::Params m;
    m.period = periods[j];
    m.harmonics = 0;
    if (n[j].size() != amplitude[j].size() || n[j].size() != phase[j].size())
      throw py::value_error("n, amplitude and phase of a term must have the same length");
    for (std::size_t i = 0; i < n[j].size(); ++i) {
      const int k = n[j][i];
      if (k < 1 || k > Twin::Force::max_harmonics)
        throw py::value_error("harmonic n must be 1 .. " + std::to_string(Twin::Force::max_harmonics));
      m.amplitude[k - 1] = amplitude[j][i];
      m.phase[k - 1] = phase[j][i];
      if (k > m.harmonics) m.harmonics = k;
    }
    check(p.position_force.set_term(static_cast<int>(j), m));
  }
  check(Twin::validate(p));
  return Twin(p);
}

void check_intervals(const double* dt, py::ssize_t n) {
  for (py::ssize_t i = 0; i < n; ++i)
    if (!(dt[i] > 0.0) || !std::isfinite(dt[i]))
      throw py::value_error("interval " + std::to_string(i) + " is not finite and > 0");
}

}  // namespace

void bind_twin(py::module_& m) {
  py::class_<Twin>(m, "AxisTwin", R"pbdoc(The identified axis simulated from a state (axis_twin.hpp).

b x'' = a x' + u - F_f(x') - F_p(x): friction per direction (F_c+-, the Stribeck excess Delta,
viscous B+-, offset), position-force terms, stick at standstill, event-located reversals,
RK4 with `substeps` steps per interval, the input held over each interval.)pbdoc")
      .def(py::init(&make_twin), py::kw_only(), py::arg("a"), py::arg("b"), py::arg("coulomb_positive") = 0.0,
           py::arg("coulomb_negative") = 0.0, py::arg("static_excess") = 0.0, py::arg("stribeck_velocity") = 1.0,
           py::arg("viscous_positive") = 0.0, py::arg("viscous_negative") = 0.0, py::arg("offset") = 0.0,
           py::arg("periods") = std::vector<double>{}, py::arg("n") = std::vector<std::vector<int>>{},
           py::arg("amplitude") = std::vector<std::vector<double>>{},
           py::arg("phase") = std::vector<std::vector<double>>{}, py::arg("substeps") = 1,
           "ValueError names a bad parameter.")
      .def("force", [](const Twin& t, const Array& x, const Array& v) {
        if (x.ndim() != 1 || v.ndim() != 1 || x.shape(0) != v.shape(0))
          throw py::value_error("x and v must be 1-D arrays of the same length");
        const py::ssize_t n = x.shape(0);
        py::array_t<double> out(n);
        const double* px = x.data();
        const double* pv = v.data();
        double* o = out.mutable_data();
        {
          py::gil_scoped_release release;
          for (py::ssize_t i = 0; i < n; ++i) o[i] = t.force(px[i], pv[i]);
        }
        return out;
      }, py::arg("x"), py::arg("v"), "F(x, v) = F_f(v) + F_p(x) at each pair (sign(0) = 0).")
      .def("simulate_open", [](const Twin& t, double x0, double v0, const Array& u, const Array& dt) {
        if (u.ndim() != 1 || dt.ndim() != 1 || u.shape(0) < 1 || dt.shape(0) != u.shape(0) - 1)
          throw py::value_error("u (n samples) and dt (n - 1 intervals) must be 1-D arrays");
        const py::ssize_t n = u.shape(0);
        check_intervals(dt.data(), n - 1);
        py::array_t<double> xs(n), vs(n);
        const double* pu = u.data();
        const double* pd = dt.data();
        double* px = xs.mutable_data();
        double* pv = vs.mutable_data();
        {
          py::gil_scoped_release release;
          Twin local = t;
          local.reset({x0, v0});
          px[0] = x0;
          pv[0] = v0;
          for (py::ssize_t i = 1; i < n; ++i) {
            const auto& s = local.step(pu[i - 1], pd[i - 1]);
            px[i] = s.position;
            pv[i] = s.velocity;
          }
        }
        return py::make_tuple(xs, vs);
      }, py::arg("x0"), py::arg("v0"), py::arg("u"), py::arg("dt"),
      "Open loop from (x0, v0): u[i] held from sample i to i + 1 over dt[i]; (position, velocity) per sample.")
      .def("simulate_pp", [](const Twin& t, double x0, double v0, const Array& r, const Array& dt, double kp,
                             double kv, double gain, const std::optional<Array>& injection) {
        if (r.ndim() != 1 || dt.ndim() != 1 || r.shape(0) < 1 || dt.shape(0) != r.shape(0) - 1)
          throw py::value_error("reference (n samples) and dt (n - 1 intervals) must be 1-D arrays");
        if (injection && (injection->ndim() != 1 || injection->shape(0) != r.shape(0)))
          throw py::value_error("injection must be a 1-D array of the reference's n samples");
        if (!(std::isfinite(kp) && std::isfinite(kv) && std::isfinite(gain)))
          throw py::value_error("kp, kv and gain must be finite");
        const py::ssize_t n = r.shape(0);
        check_intervals(dt.data(), n - 1);
        py::array_t<double> xs(n), vs(n), us(n);
        const double* pr = r.data();
        const double* pd = dt.data();
        double* px = xs.mutable_data();
        double* pv = vs.mutable_data();
        double* pu = us.mutable_data();
        const double* pj = injection ? injection->data() : nullptr;
        closed_loop(t, x0, v0, n, pd, gain, px, pv, pu, [&](py::ssize_t i, const Twin& local) {
          return local.pp_voltage(pr[i], kp, kv) + (pj != nullptr ? pj[i] : 0.0);
        });
        return py::make_tuple(xs, vs, us);
      }, py::arg("x0"), py::arg("v0"), py::arg("reference"), py::arg("dt"), py::arg("kp"), py::arg("kv"),
      py::arg("gain"), py::arg("injection") = py::none(),
      "Closed loop through the P-P loop voltage[i] = kv (kp (r[i] - x[i]) - v[i]) + injection[i] (a voltage\n"
      "the experiment adds to the loop's output; none: 0), the plant input gain voltage[i] held over\n"
      "dt[i]; (position, velocity, voltage) per sample.")
      .def("simulate_tracking", [](const Twin& t, double x0, double v0, const Array& rx, const Array& rv,
                                   const Array& ra, const Array& compensation, const Array& dt, double a, double b,
                                   double k1, double k2, double voltage_limit, double gain) {
        const py::ssize_t n = rx.shape(0);
        if (rx.ndim() != 1 || rv.ndim() != 1 || ra.ndim() != 1 || compensation.ndim() != 1 || dt.ndim() != 1 ||
            n < 1 || rv.shape(0) != n || ra.shape(0) != n || compensation.shape(0) != n || dt.shape(0) != n - 1)
          throw py::value_error("reference position/velocity/acceleration and compensation (n samples) and dt "
                                "(n - 1 intervals) must be 1-D arrays");
        TrackingController<double>::Params cp;
        cp.a = a;
        cp.b = b;
        cp.k1 = k1;
        cp.k2 = k2;
        check(TrackingController<double>::validate(cp));
        if (!(voltage_limit > 0.0)) throw py::value_error("invalid parameter 'voltage_limit': must be > 0");
        check_intervals(dt.data(), n - 1);
        const TrackingController<double> controller(cp);
        py::array_t<double> xs(n), vs(n), us(n);
        const double *px_ref = rx.data(), *pv_ref = rv.data(), *pa_ref = ra.data(), *pc = compensation.data();
        const double* pd = dt.data();
        double* px = xs.mutable_data();
        double* pv = vs.mutable_data();
        double* pu = us.mutable_data();
        closed_loop(t, x0, v0, n, pd, gain, px, pv, pu, [&](py::ssize_t i, const Twin& local) {
          const auto& s = local.state();
          const double u = controller.step(s.position, s.velocity, {px_ref[i], pv_ref[i], pa_ref[i]}, pc[i]).command;
          return !std::isfinite(u) ? 0.0 : (u > voltage_limit ? voltage_limit : (u < -voltage_limit ? -voltage_limit : u));
        });
        return py::make_tuple(xs, vs, us);
      }, py::arg("x0"), py::arg("v0"), py::arg("reference_position"), py::arg("reference_velocity"),
      py::arg("reference_acceleration"), py::arg("compensation"), py::arg("dt"), py::arg("a"), py::arg("b"),
      py::arg("k1"), py::arg("k2"), py::arg("voltage_limit"), py::arg("gain"),
      "Closed loop through the tracking controller (22) (controller.hpp) with the model a, b and gains\n"
      "k1, k2, the compensation F_hat[i] given per sample (e.g. as recorded), the voltage saturated at\n"
      "+-voltage_limit and held; (position, velocity, voltage) per sample.");
}
