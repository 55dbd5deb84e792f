// pybind11 binding of online_identifier.hpp (double precision): `_core.OnlineIdentifier`, with a
// batch `run` looping in C++ over numpy arrays (the GIL released; the state carries over calls).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include "status_error.hpp"

#include <string>
#include <utility>
#include <vector>

#include <servo_uio/online_identifier.hpp>

namespace py = pybind11;
using namespace servo_uio;

namespace {

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;
using Id = OnlineIdentifier<double>;

using servo_uio_python::check;

Id make(double k, double dt, double forgetting, const std::string& friction, bool offset, double min_speed, double max_low_weight, double p0,
        double trace_bound, double excited_ratio) {
  Id::Params p;
  p.k = k;
  p.dt = dt;
  p.forgetting = forgetting;
  if (friction == "coulomb") p.friction = Id::Friction::coulomb;
  else if (friction == "asymmetric") p.friction = Id::Friction::asymmetric;
  else throw py::value_error("invalid parameter 'friction': must be 'coulomb' or 'asymmetric'");
  p.offset = offset;
  p.min_speed = min_speed;
  p.max_low_weight = max_low_weight;
  p.p0 = p0;
  p.trace_bound = trace_bound;
  p.excited_ratio = excited_ratio;
  check(Id::validate(p));
  return Id(p);
}

// identify's names of the estimated parameters, in the identifier's order.
std::vector<std::string> names(const Id& id) {
  if (id.params().friction == Id::Friction::asymmetric)
    return {"b", "a", "friction_coulomb_positive", "friction_coulomb_negative"};
  if (id.params().offset) return {"b", "a", "friction_coulomb", "offset"};
  return {"b", "a", "friction_coulomb"};
}

std::vector<double> values(const Id& id, const Id::Estimates& e) {
  if (id.params().friction == Id::Friction::asymmetric)
    return {e.b, e.a, e.friction_coulomb_positive, e.friction_coulomb_negative};
  if (id.params().offset) return {e.b, e.a, e.friction_coulomb, e.offset};
  return {e.b, e.a, e.friction_coulomb};
}

py::dict as_dict(const Id& id, const Id::Estimates& e) {
  py::dict d;
  const auto n = names(id);
  const auto v = values(id, e);
  for (std::size_t i = 0; i < n.size(); ++i) d[py::str(n[i])] = v[i];
  return d;
}

py::dict run(Id& id, const Array& position, const Array& voltage, const py::object& dt_obj, bool traces) {
  if (position.ndim() != 1 || voltage.ndim() != 1) throw py::value_error("position and voltage must be 1-D arrays");
  const py::ssize_t n = position.shape(0);
  if (voltage.shape(0) != n) throw py::value_error("position and voltage must have the same length");
  Array dt_arr;
  const bool per_interval = !dt_obj.is_none();
  if (per_interval) {
    dt_arr = Array::ensure(dt_obj);
    if (!dt_arr || dt_arr.ndim() != 1 || dt_arr.shape(0) != n)
      throw py::value_error("dt must be a 1-D array as long as position");
  }
  const int m = id.parameter_count();
  py::array_t<double> trace_est, trace_se;
  py::array_t<bool> trace_excited;
  if (traces) {
    trace_est = py::array_t<double>({n, static_cast<py::ssize_t>(m)});
    trace_se = py::array_t<double>({n, static_cast<py::ssize_t>(m)});
    trace_excited = py::array_t<bool>(n);
  }
  const double* x = position.data();
  const double* u = voltage.data();
  const double* h = per_interval ? dt_arr.data() : nullptr;
  double* te = traces ? trace_est.mutable_data() : nullptr;
  double* ts = traces ? trace_se.mutable_data() : nullptr;
  bool* tx = traces ? trace_excited.mutable_data() : nullptr;
  py::ssize_t bad = -1;
  {
    py::gil_scoped_release release;
    Id local = id;
    for (py::ssize_t i = 0; i < n; ++i) {
      if (per_interval) {
        if (!Id::Chain::interval_ok(local.params().dt, h[i])) {
          bad = i;
          break;
        }
        local.step(x[i], u[i], h[i]);
      } else {
        local.step(x[i], u[i]);
      }
      if (traces) {
        const Id::Estimates e = local.estimates(), s = local.standard_errors();
        const double ev[4] = {e.b, e.a, local.params().friction == Id::Friction::asymmetric ? e.friction_coulomb_positive : e.friction_coulomb,
                              local.params().friction == Id::Friction::asymmetric ? e.friction_coulomb_negative : e.offset};
        const double sv[4] = {s.b, s.a, local.params().friction == Id::Friction::asymmetric ? s.friction_coulomb_positive : s.friction_coulomb,
                              local.params().friction == Id::Friction::asymmetric ? s.friction_coulomb_negative : s.offset};
        for (int j = 0; j < m; ++j) {
          te[i * m + j] = ev[j];
          ts[i * m + j] = sv[j];
        }
        tx[i] = local.excited();
      }
    }
    if (bad < 0) id = local;
  }
  if (bad >= 0)
    throw py::value_error("interval dt[" + std::to_string(bad) + "] refused: must be in (0, 2 dt] (dt = " +
                          std::to_string(id.params().dt) + " s)");
  py::dict out;
  out["parameters"] = as_dict(id, id.estimates());
  out["stderr"] = as_dict(id, id.standard_errors());
  out["excited"] = id.excited();
  out["updates"] = id.updates();
  if (traces) {
    py::dict t;
    const auto nm = names(id);
    t["names"] = nm;
    t["parameters"] = trace_est;
    t["stderr"] = trace_se;
    t["excited"] = trace_excited;
    out["traces"] = t;
  }
  return out;
}

}  // namespace

void bind_online_identifier(py::module_& m) {
  py::class_<Id>(m, "OnlineIdentifier", R"pbdoc(Recursive identification of b, a, the friction levels and the offset (online_identifier.hpp).

The regression of identify, H u = b s^2 H x - a s H x + Fc H[sign v] + offset H[1], H = 1/(ks+1)^2,
solved by recursive least squares with exponential forgetting `forgetting` in Bierman's UD form.
Rows only while |v| > min_speed and H[|v| <= min_speed] <= max_low_weight; a step forgets only while trace(P) <= trace_bound (anti-windup).
friction: "coulomb" (with `offset`) or "asymmetric" (per-direction levels; offset must be False).)pbdoc")
      .def(py::init(&make), py::arg("k"), py::arg("dt"), py::arg("forgetting") = 0.9999, py::arg("friction") = "coulomb",
           py::arg("offset") = true, py::arg("min_speed") = 1e-4, py::arg("max_low_weight") = 0.1, py::arg("p0") = 1e6, py::arg("trace_bound") = 1e8,
           py::arg("excited_ratio") = 1e-3)
      .def("reset", &Id::reset, "Restarts (parameters kept): theta = 0, P = p0 I; the next sample seeds the chains.")
      .def("restart", &Id::restart, "Restarts the filters only (after a gap): estimates and covariance kept.")
      .def(
          "step", [](Id& id, double x, double u, py::object dt) {
            if (dt.is_none()) return id.step(x, u);
            return id.step(x, u, dt.cast<double>());
          },
          py::arg("position"), py::arg("voltage"), py::arg("dt") = py::none(),
          "One sample (voltage held over the interval ending here; dt: that interval's own length). True when the row was used.")
      .def("run", &run, py::arg("position"), py::arg("voltage"), py::arg("dt") = py::none(), py::arg("traces") = false,
           "Runs over arrays in C++ (dt: the interval ending at each sample, in (0, 2 dt]; the first\n"
           "sample after construction, reset or restart only seeds the filters). Returns {'parameters', 'stderr',\n"
           "'excited', 'updates'} (identify's names) and with traces=True 'traces': {'names', 'parameters' (n x p),\n"
           "'stderr' (n x p), 'excited' (n)}. The state carries over calls.")
      .def_property_readonly("parameters", [](const Id& id) { return as_dict(id, id.estimates()); }, "The estimates (identify's names).")
      .def_property_readonly("stderr", [](const Id& id) { return as_dict(id, id.standard_errors()); }, "Their standard errors.")
      .def_property_readonly("excited", &Id::excited, "Every P_ii below excited_ratio p0.")
      .def_property_readonly("trace", &Id::trace, "trace(P).")
      .def_property_readonly("residual_variance", &Id::residual_variance, "sigma^2, the forgotten mean squared prediction error.")
      .def_property_readonly("updates", &Id::updates, "Rows used so far.")
      .def_property_readonly("velocity", &Id::velocity, "The last velocity estimate s/(dt s+1)^2 x.");
}
