// pybind11 bindings of the servo_uio headers (double precision): the `servo_cli._core` module.
// Per-step classes mirror C++; `run` methods loop in C++ over numpy arrays with the GIL released
// and carry the state over between calls (so long logs are processed in chunks).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include "status_error.hpp"

#include <cstdint>
#include <limits>
#include <cstdio>
#include <string>

#include <servo_uio/servo_uio.hpp>
#include <servo_uio/identification_filters.hpp>

#include "log_decode.hpp"

#include <vector>

namespace py = pybind11;
using namespace servo_uio;

// --- identification kernels (cpp/python/identify_kernels.cpp) ---------------------------------
void bind_identify_kernels(py::module_& m);
void bind_twin(py::module_& m);  // cpp/python/twin.cpp
void bind_online_identifier(py::module_& m);  // cpp/python/online_identifier.cpp
// ------------------------------------------------------------------------------------------------
using Scalar = double;
using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

namespace {

using servo_uio_python::check;
using servo_uio_python::raise_invalid;

std::string number(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", x);
  return buf;
}

// Runs `est` over equally long position/velocity/voltage arrays, returning F_hat per sample.
template <typename Estimator>
py::array_t<double> run_estimator(Estimator& est, const Array& position, const Array& velocity, const Array& voltage) {
  if (position.ndim() != 1 || velocity.ndim() != 1 || voltage.ndim() != 1)
    throw py::value_error("position, velocity and voltage must be 1-D arrays");
  const py::ssize_t n = position.shape(0);
  if (velocity.shape(0) != n || voltage.shape(0) != n)
    throw py::value_error("position, velocity and voltage must have the same length");
  py::array_t<double> out(n);
  const double* x = position.data();
  const double* v = velocity.data();
  const double* u = voltage.data();
  double* f = out.mutable_data();
  {
    py::gil_scoped_release release;
    // A local copy keeps the state and coefficients in registers: the output array cannot
    // alias it (it could alias the Python-owned object).
    Estimator local = est;
    for (py::ssize_t i = 0; i < n; ++i) f[i] = local.step(Sample<double>{x[i], v[i], u[i]});
    est = local;
  }
  return out;
}

// The same with each sample's own interval dt[i] (the interval that ends at sample i): the
// per-interval exact step. An interval the estimator refuses (not finite, <= 0, or above its
// max_interval) raises ValueError naming the sample, and the estimator keeps its state from
// before the call (the loop runs on a copy).
template <typename Estimator>
py::array_t<double> run_intervals(Estimator& est, const Array& position, const Array& velocity, const Array& voltage,
                                  const Array& dt) {
  if (position.ndim() != 1 || velocity.ndim() != 1 || voltage.ndim() != 1 || dt.ndim() != 1)
    throw py::value_error("position, velocity, voltage and dt must be 1-D arrays");
  const py::ssize_t n = position.shape(0);
  if (velocity.shape(0) != n || voltage.shape(0) != n || dt.shape(0) != n)
    throw py::value_error("position, velocity, voltage and dt must have the same length");
  py::array_t<double> out(n);
  const double* x = position.data();
  const double* v = velocity.data();
  const double* u = voltage.data();
  const double* h = dt.data();
  double* f = out.mutable_data();
  py::ssize_t bad = -1;
  Status refused = Status::success();
  {
    py::gil_scoped_release release;
    Estimator local = est;
    for (py::ssize_t i = 0; i < n; ++i) {
      const Status s = local.step(Sample<double>{x[i], v[i], u[i]}, h[i]);
      if (!s) {
        bad = i;
        refused = s;
        break;
      }
      f[i] = local.estimate();
    }
    if (bad < 0) est = local;
  }
  if (bad >= 0)
    throw py::value_error("interval dt[" + std::to_string(bad) + "] = " + number(h[bad]) +
                          " s refused: must be " + refused.requirement + " (max_interval = " +
                          number(est.max_interval()) + " s)");
  return out;
}

template <typename Estimator, typename Cls>
void bind_common(Cls& cls) {
  cls.def("reset", [](Estimator& e) { e.reset(); }, "Resets the state to zero (parameters are kept).")
      .def(
          "step",
          [](Estimator& e, double position, double velocity, double voltage) {
            return e.step(Sample<double>{position, velocity, voltage});
          },
          py::arg("position"), py::arg("velocity"), py::arg("voltage"),
          R"pbdoc(Advances one sample and returns F_hat(t_n).

`voltage` is the voltage held over the interval that ends at this sample (u_{n-1}).)pbdoc")
      .def("run", &run_estimator<Estimator>, py::arg("position"), py::arg("velocity"), py::arg("voltage"),
           R"pbdoc(Runs the estimator over arrays (one sample each), in C++ with the GIL released.

The state carries over between calls, so a long log can be processed in chunks.
Returns F_hat per sample.)pbdoc")
      .def("run", &run_intervals<Estimator>, py::arg("position"), py::arg("velocity"), py::arg("voltage"),
           py::arg("dt"),
           R"pbdoc(Runs the estimator with each sample's own interval ``dt[i]`` (the interval ending
at sample i), each step the exact discretisation over that interval (irregular sampling).

Raises ValueError naming the first interval outside (0, max_interval]; the state is then
left as before the call. Returns F_hat per sample.)pbdoc")
      .def(
          "step_interval",
          [](Estimator& e, double position, double velocity, double voltage, double dt) {
            check(e.step(Sample<double>{position, velocity, voltage}, dt));
            return e.estimate();
          },
          py::arg("position"), py::arg("velocity"), py::arg("voltage"), py::arg("dt"),
          "Advances over an interval of length dt (ValueError if refused); returns F_hat.")
      .def_property_readonly("max_interval", &Estimator::max_interval,
                             "The longest interval the per-interval step accepts [s].")
      .def_property_readonly("estimate", &Estimator::estimate, "The last F_hat.");
}

py::dict records_to_dict(ClosedLoop<double>& loop, std::int64_t n) {
  if (n < 0) throw py::value_error("n must be >= 0");
  const char* names[] = {"time", "position", "velocity", "force", "friction", "ripple", "position_force", "load",
                         "reference_position", "reference_velocity", "reference_acceleration",
                         "measured_position", "measured_velocity", "uio", "eso", "ndo", "smo",
                         "tracking_error", "sliding_variable", "feedback", "compensation",
                         "position_feedforward", "damping", "feedforward", "command", "voltage"};
  constexpr int kColumns = static_cast<int>(sizeof(names) / sizeof(names[0]));
  py::array_t<double> columns[kColumns];
  double* ptr[kColumns];
  for (int c = 0; c < kColumns; ++c) {
    columns[c] = py::array_t<double>(n);
    ptr[c] = columns[c].mutable_data();
  }
  py::array_t<std::int64_t> index(n), counts(n);
  std::int64_t* idx = index.mutable_data();
  std::int64_t* cnt = counts.mutable_data();
  {
    py::gil_scoped_release release;
    std::int64_t i = 0;
    loop.run(n, [&](const ClosedLoopRecord<double>& r) noexcept {
      const double v[kColumns] = {r.time, r.state.position, r.state.velocity, r.force.total, r.force.friction,
                                  r.force.ripple, r.force.position_force, r.force.load, r.reference.position,
                                  r.reference.velocity, r.reference.acceleration, r.measured.position,
                                  r.measured.velocity, r.uio, r.eso, r.ndo, r.smo, r.control.tracking_error,
                                  r.control.sliding_variable, r.control.feedback, r.control.compensation,
                                  r.control.position_feedforward, r.control.damping, r.control.feedforward,
                                  r.control.command, r.voltage};
      for (int c = 0; c < kColumns; ++c) ptr[c][i] = v[c];
      idx[i] = r.index;
      cnt[i] = r.measured.counts;
      ++i;
    });
  }
  py::dict out;
  out["index"] = index;
  out["encoder_counts"] = counts;
  for (int c = 0; c < kColumns; ++c) out[names[c]] = columns[c];
  return out;
}

// The position force map of the bindings: one term of up to 64 harmonics (the model file's
// limit, servo_cli.common.position_force.MAX_HARMONICS), so that replay evaluates any model; the
// plant's PositionForce holds kPositionForceTerms maps of kPositionForceHarmonics, converted.
constexpr int kBindingHarmonics = 64;
using ForceMap = PositionForceMap<double, kBindingHarmonics>;
using PlantForce = PositionForce<double>;

ForceMap make_force_map(double period, const std::vector<int>& n, const std::vector<double>& amplitude,
                        const std::vector<double>& phase) {
  if (n.size() != amplitude.size() || n.size() != phase.size())
    throw py::value_error("n, amplitude and phase must have the same length");
  ForceMap::Params p;
  p.period = period;
  p.harmonics = 0;
  bool seen[ForceMap::capacity] = {};
  for (std::size_t i = 0; i < n.size(); ++i) {
    if (n[i] < 1 || n[i] > ForceMap::capacity)
      throw py::value_error("invalid parameter 'n': harmonic numbers must be 1 .. " +
                            std::to_string(ForceMap::capacity) + " (the map's capacity)");
    const int at = n[i] - 1;
    if (seen[at])
      throw py::value_error("invalid parameter 'n': harmonic " + std::to_string(n[i]) + " appears twice");
    seen[at] = true;
    p.amplitude[at] = amplitude[i];
    p.phase[at] = phase[i];
    if (n[i] > p.harmonics) p.harmonics = n[i];
  }
  check(ForceMap::validate(p));
  return ForceMap(p);
}

PlantForce make_position_force(const std::vector<ForceMap>& maps, const char* name) {
  const std::string capacity = std::to_string(PlantForce::max_terms) + " terms of harmonics 1 .. " +
                               std::to_string(PlantForce::max_harmonics) + " (the simulated plant's capacity)";
  if (static_cast<int>(maps.size()) > PlantForce::max_terms)
    throw py::value_error(std::string("invalid parameter '") + name + "': at most " + capacity);
  PlantForce f;
  for (std::size_t j = 0; j < maps.size(); ++j) {
    const ForceMap::Params& q = maps[j].params();
    if (q.harmonics > PlantForce::max_harmonics)
      throw py::value_error(std::string("invalid parameter '") + name + "': term " + std::to_string(j + 1) +
                            " has harmonic " + std::to_string(q.harmonics) + ": at most " + capacity);
    PlantForce::Map::Params p;
    p.period = q.period;
    p.harmonics = q.harmonics;
    for (int i = 0; i < q.harmonics; ++i) {
      p.amplitude[i] = q.amplitude[i];
      p.phase[i] = q.phase[i];
    }
    check(f.set_term(static_cast<int>(j), p));
  }
  return f;
}

std::vector<ForceMap> maps_of(const PlantForce& f) {
  std::vector<ForceMap> out;
  for (int j = 0; j < f.terms; ++j) {
    const PlantForce::Map::Params& q = f.map[j].params();
    ForceMap::Params p;
    p.period = q.period;
    p.harmonics = q.harmonics;
    for (int i = 0; i < q.harmonics; ++i) {
      p.amplitude[i] = q.amplitude[i];
      p.phase[i] = q.phase[i];
    }
    out.emplace_back(p);
  }
  return out;
}

// Flat view of ClosedLoop::Params: one named property per parameter.
using LoopParams = ClosedLoop<double>::Params;
#define SERVO_PARAM(cls, name, member, doc)                                                    \
  cls.def_property(                                                                            \
      name, [](const LoopParams& p) { return p.member; },                                      \
      [](LoopParams& p, decltype(LoopParams{}.member) v) { p.member = v; }, doc)

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "servo_uio C++ core (double precision): plant, estimators, controller, closed loop.";
  servo_cli_core::register_log_decode(m);  // the log reader's Message decoding (log_decode.cpp)
#ifdef VERSION_INFO
  m.attr("__version__") = VERSION_INFO;
#else
  m.attr("__version__") = "dev";
#endif

  py::class_<Uio<double>> uio(m, "Uio", R"pbdoc(Unknown input observer, eq. (3)+(5).

F_hat = a x2f + u_f - b (x2 - x2f)/k with x2f, u_f the 1/(ks+1)-filtered velocity and voltage,
so F_hat = F/(ks+1). Exact ZOH discretisation, pole exp(-dt/k); requires dt <= k.)pbdoc");
  uio.def(py::init([](double a, double b, double k, double dt) {
            Uio<double>::Params p{a, b, k, dt};
            check(Uio<double>::validate(p));
            return Uio<double>(p);
          }),
          py::arg("a"), py::arg("b"), py::arg("k"), py::arg("dt"))
      .def_property_readonly("a", [](const Uio<double>& e) { return e.params().a; }, "a [N s/m], the model's viscous coefficient (b x2' = a x2 + u - F).")
      .def_property_readonly("b", [](const Uio<double>& e) { return e.params().b; }, "b [kg], the model's mass.")
      .def_property_readonly("k", [](const Uio<double>& e) { return e.params().k; }, "k [s], the filter constant of (3): F_hat = F/(ks+1).")
      .def_property_readonly("dt", [](const Uio<double>& e) { return e.params().dt; }, "dt [s], the sample time.")
      .def_property_readonly("filtered_velocity", &Uio<double>::filtered_velocity, "x2f [m/s], the velocity filtered by 1/(ks+1) (3).")
      .def_property_readonly("filtered_voltage", &Uio<double>::filtered_voltage, "u_f [V], the voltage filtered by 1/(ks+1) (3).");
  bind_common<Uio<double>>(uio);

  py::class_<UioPosition<double>> uiop(m, "UioPosition", R"pbdoc(The UIO in position-input form (second-order filters).

F_hat = [(-b s^2 + a s) x1 + u] / (ks+1)^2 = F/(ks+1)^2, computed from the position and the
voltage through filters only (no differentiation): the encoder's quantisation reaches the
estimate with gain b/k^2 instead of the (b/k) sqrt(2)/dt of (5) on a differenced velocity.
The `velocity` argument of `step`/`run` is ignored. Requires dt <= k.)pbdoc");
  uiop.def(py::init([](double a, double b, double k, double dt) {
             UioPosition<double>::Params p{a, b, k, dt};
             check(UioPosition<double>::validate(p));
             return UioPosition<double>(p);
           }),
           py::arg("a"), py::arg("b"), py::arg("k"), py::arg("dt"))
      .def_property_readonly("a", [](const UioPosition<double>& e) { return e.params().a; }, "a [N s/m], the model's viscous coefficient (b x2' = a x2 + u - F).")
      .def_property_readonly("b", [](const UioPosition<double>& e) { return e.params().b; }, "b [kg], the model's mass.")
      .def_property_readonly("k", [](const UioPosition<double>& e) { return e.params().k; }, "k [s], the filter constant: F_hat = F/(ks+1)^2.")
      .def_property_readonly("dt", [](const UioPosition<double>& e) { return e.params().dt; }, "dt [s], the sample time.")
      .def_property_readonly("filtered_velocity", &UioPosition<double>::filtered_velocity, "[m/s] the velocity s/(ks+1)^2 x1, from the position through the filters.");
  bind_common<UioPosition<double>>(uiop);
  uiop.def(
      "reset", [](UioPosition<double>& e, double position) { e.reset(position); }, py::arg("position"),
      "Resets to the state of an axis resting at `position` (no start-up transient).");

  py::class_<Eso<double>> eso(m, "Eso", R"pbdoc(Extended state observer, eq. (12) corrected (docs/paper.md erratum 3).

z1' = (a x2 + u - z2)/b - 2p (z1 - x2), z2' = b p^2 (z1 - x2); F_hat = z2 = p^2/(s+p)^2 F.
Exact ZOH discretisation; requires p dt <= 1.)pbdoc");
  eso.def(py::init([](double a, double b, double p, double dt) {
            Eso<double>::Params q{a, b, p, dt};
            check(Eso<double>::validate(q));
            return Eso<double>(q);
          }),
          py::arg("a"), py::arg("b"), py::arg("p"), py::arg("dt"))
      .def_property_readonly("a", [](const Eso<double>& e) { return e.params().a; }, "a [N s/m], the model's viscous coefficient (b x2' = a x2 + u - F).")
      .def_property_readonly("b", [](const Eso<double>& e) { return e.params().b; }, "b [kg], the model's mass.")
      .def_property_readonly("p", [](const Eso<double>& e) { return e.params().p; }, "p [rad/s], the double observer pole: beta1 = 2p, beta2 = p^2.")
      .def_property_readonly("dt", [](const Eso<double>& e) { return e.params().dt; }, "dt [s], the sample time.")
      .def_property_readonly("velocity_estimate", &Eso<double>::velocity_estimate, "z1 [m/s], the observer's estimate of the velocity x2.")
      .def_property_readonly("transition", [](const Eso<double>& e) {
        py::array_t<double> t({2, 2});
        auto r = t.mutable_unchecked<2>();
        for (int i = 0; i < 2; ++i)
          for (int j = 0; j < 2; ++j) r(i, j) = e.transition()(i, j);
        return t;
      }, "Phi = exp(A dt) (2x2), the discrete transition of the observer state (z1, z2); eigenvalues exp(-p dt).");
  bind_common<Eso<double>>(eso);

  py::class_<Ndo<double>> ndo(m, "Ndo", R"pbdoc(Nonlinear disturbance observer, eq. (14).

z' = -L z + L (a x2 + u + L b x2), F_hat = z - L b x2 = F/(s/L + 1).
Exact ZOH discretisation; requires L dt <= 1.)pbdoc");
  ndo.def(py::init([](double a, double b, double L, double dt) {
            Ndo<double>::Params q{a, b, L, dt};
            check(Ndo<double>::validate(q));
            return Ndo<double>(q);
          }),
          py::arg("a"), py::arg("b"), py::arg("L"), py::arg("dt"))
      .def_property_readonly("a", [](const Ndo<double>& e) { return e.params().a; }, "a [N s/m], the model's viscous coefficient (b x2' = a x2 + u - F).")
      .def_property_readonly("b", [](const Ndo<double>& e) { return e.params().b; }, "b [kg], the model's mass.")
      .def_property_readonly("L", [](const Ndo<double>& e) { return e.params().L; }, "L [1/s], the observer gain: F_hat = F/(s/L + 1).")
      .def_property_readonly("dt", [](const Ndo<double>& e) { return e.params().dt; }, "dt [s], the sample time.");
  bind_common<Ndo<double>>(ndo);

  py::class_<Smo<double>> smo(m, "Smo", R"pbdoc(Sliding-mode observer, eq. (16)+(18) corrected (docs/paper.md erratum 4).

b x2h' = a x2 + u + sigma sign(x2 - x2h), F_hat = 1/(ks+1) [-sigma sign(x2 - x2h)].
Sampled sliding mode (sign held over each sample); requires sigma > 0, dt <= k.)pbdoc");
  smo.def(py::init([](double a, double b, double sigma, double k, double dt) {
            Smo<double>::Params q{a, b, sigma, k, dt};
            check(Smo<double>::validate(q));
            return Smo<double>(q);
          }),
          py::arg("a"), py::arg("b"), py::arg("sigma"), py::arg("k"), py::arg("dt"))
      .def_property_readonly("a", [](const Smo<double>& e) { return e.params().a; }, "a [N s/m], the model's viscous coefficient (b x2' = a x2 + u - F).")
      .def_property_readonly("b", [](const Smo<double>& e) { return e.params().b; }, "b [kg], the model's mass.")
      .def_property_readonly("sigma", [](const Smo<double>& e) { return e.params().sigma; }, "sigma [N], the switching gain (> sup abs(F)).")
      .def_property_readonly("k", [](const Smo<double>& e) { return e.params().k; }, "k [s], the output filter constant of (18).")
      .def_property_readonly("dt", [](const Smo<double>& e) { return e.params().dt; }, "dt [s], the sample time.")
      .def_property_readonly("velocity_estimate", &Smo<double>::velocity_estimate, "x2_hat [m/s], the observer's velocity (16).");
  bind_common<Smo<double>>(smo);

  py::class_<ForceMap>(m, "PositionForceMap", R"pbdoc(A position force, F_p(x) = sum_n A_n sin(n 2 pi x / P + phi_n) (position_force_map.hpp).

One base period P [m or rad] and harmonics n = 1 .. capacity (64); the phase is reduced
exactly (fmod) before the Chebyshev recurrence. `evaluate(x)` loops in C++ over a numpy array.)pbdoc")
      .def(py::init(&make_force_map), py::arg("period"), py::arg("n"), py::arg("amplitude"), py::arg("phase"),
           "The map of the harmonics n (1-based, any order, each once) with amplitudes A_n and phases phi_n [rad];\n"
           "ValueError names a bad parameter (period finite and > 0, n within the capacity, values finite).")
      .def_property_readonly_static("capacity", [](py::object) { return ForceMap::capacity; },
                                    "Harmonics per map, at most (64, the model file's limit).")
      .def_property_readonly("period", &ForceMap::period, "P [m or rad], the base period.")
      .def_property_readonly("harmonics", &ForceMap::harmonics, "The highest harmonic held (0: no force).")
      .def_property_readonly("amplitude", [](const ForceMap& f) {
        return std::vector<double>(f.params().amplitude, f.params().amplitude + f.harmonics());
      }, "A_n [N or N m] for n = 1 .. harmonics (0 for an absent harmonic).")
      .def_property_readonly("phase", [](const ForceMap& f) {
        return std::vector<double>(f.params().phase, f.params().phase + f.harmonics());
      }, "phi_n [rad] for n = 1 .. harmonics.")
      .def("__call__", [](const ForceMap& f, double x) { return f(x); }, py::arg("x"), "F_p(x) at one position.")
      .def(
          "evaluate",
          [](const ForceMap& f, const Array& x) {
            py::array_t<double> out(std::vector<py::ssize_t>(x.shape(), x.shape() + x.ndim()));
            const double* in = x.data();
            double* o = out.mutable_data();
            const py::ssize_t n = x.size();
            {
              py::gil_scoped_release release;
              const ForceMap local = f;
              for (py::ssize_t i = 0; i < n; ++i) o[i] = local(in[i]);
            }
            return out;
          },
          py::arg("x"), "F_p at every position of x (any shape), in C++ with the GIL released.");
  m.attr("POSITION_FORCE_TERMS") = PlantForce::max_terms;          // the simulated plant's capacity
  m.attr("POSITION_FORCE_HARMONICS") = PlantForce::max_harmonics;

  py::class_<ControlTerms<double>>(m, "ControlTerms", "The terms of the control law (22).")
      .def_readonly("tracking_error", &ControlTerms<double>::tracking_error, "e = x1 - x1d [m].")
      .def_readonly("sliding_variable", &ControlTerms<double>::sliding_variable, "p = e' + k2 e [m/s] (20).")
      .def_readonly("feedback", &ControlTerms<double>::feedback, "-k1 p [V].")
      .def_readonly("compensation", &ControlTerms<double>::compensation, "F_hat [V], the estimate compensated (0 without).")
      .def_readonly("position_feedforward", &ControlTerms<double>::position_feedforward,
                    "F_ff(x1) [V], the known position force fed forward (0 without).")
      .def_readonly("damping", &ControlTerms<double>::damping, "-a x2 [V].")
      .def_readonly("feedforward", &ControlTerms<double>::feedforward, "-b (k2 e' - x1d'') [V].")
      .def_readonly("command", &ControlTerms<double>::command, "u = feedback + compensation + damping + feedforward [V] (22).");

  py::class_<TrackingController<double>>(m, "TrackingController", R"pbdoc(Tracking controller (22), errata 1-2.

u = -k1 p + F_hat - a x2 - b (k2 e' - x1d''), p = e' + k2 e, e = x1 - x1d.)pbdoc")
      .def(py::init([](double a, double b, double k1, double k2) {
             TrackingController<double>::Params q{a, b, k1, k2};
             check(TrackingController<double>::validate(q));
             return TrackingController<double>(q);
           }),
           py::arg("a"), py::arg("b"), py::arg("k1"), py::arg("k2"))
      .def(
          "step",
          [](const TrackingController<double>& c, double position, double velocity, double reference_position,
             double reference_velocity, double reference_acceleration, double force_estimate,
             double position_feedforward) {
            return c.step(position, velocity,
                          ReferencePoint<double>{reference_position, reference_velocity, reference_acceleration},
                          force_estimate, position_feedforward);
          },
          py::arg("position"), py::arg("velocity"), py::arg("reference_position"), py::arg("reference_velocity"),
          py::arg("reference_acceleration"), py::arg("force_estimate"), py::arg("position_feedforward") = 0.0,
          "The control law (22) at one sample: the ControlTerms (u = command [V]) for the measured x1 [m],\n"
          "x2 [m/s], the reference x1d [m], x1d' [m/s], x1d'' [m/s^2], the estimate F_hat [N] and the known\n"
          "position force fed forward F_ff(x1) [N] (0: none).");

  py::class_<LoopParams> params(m, "ClosedLoopParams",
                                "All parameters of the closed loop; defaults are docs/paper.md's (paper-fig1).");
  params.def(py::init<>());
  SERVO_PARAM(params, "a", plant.a, "viscous coefficient a [N s/m]");
  SERVO_PARAM(params, "b", plant.b, "mass b [kg]");
  SERVO_PARAM(params, "dt", plant.dt, "control and estimator sample time [s]");
  SERVO_PARAM(params, "substeps", plant.substeps, "RK4 steps of the plant per sample");
  SERVO_PARAM(params, "friction_static", plant.disturbance.friction.static_level, "f_s [N]");
  SERVO_PARAM(params, "friction_coulomb", plant.disturbance.friction.coulomb_level, "f_c [N]");
  SERVO_PARAM(params, "stribeck_velocity", plant.disturbance.friction.stribeck_velocity, "x_s [m/s]");
  SERVO_PARAM(params, "friction_viscous", plant.disturbance.friction.viscous, "B [N s/m]");
  SERVO_PARAM(params, "ripple_amplitude", plant.disturbance.ripple.amplitude, "A_r [N]");
  SERVO_PARAM(params, "ripple_omega", plant.disturbance.ripple.spatial_frequency, "omega = 2 pi/P [rad/m]");
  SERVO_PARAM(params, "ripple_phase", plant.disturbance.ripple.phase, "phi [rad]");
  SERVO_PARAM(params, "load_amplitude", plant.disturbance.load.amplitude, "[N]");
  SERVO_PARAM(params, "load_frequency", plant.disturbance.load.frequency, "[Hz]");
  SERVO_PARAM(params, "load_phase", plant.disturbance.load.phase, "[rad]");
  SERVO_PARAM(params, "reference_amplitude", reference.amplitude, "[m]");
  SERVO_PARAM(params, "reference_frequency", reference.frequency, "[Hz]");
  SERVO_PARAM(params, "k1", k1, "feedback gain [V s/m]");
  SERVO_PARAM(params, "k2", k2, "error-surface gain [1/s]");
  SERVO_PARAM(params, "k", k, "UIO filter constant [s]");
  SERVO_PARAM(params, "p", p, "ESO pole [rad/s]");
  SERVO_PARAM(params, "L", L, "NDO gain [1/s]");
  SERVO_PARAM(params, "sigma", sigma, "SMO switching gain [N]");
  SERVO_PARAM(params, "smo_k", smo_k, "SMO output filter constant [s]");
  SERVO_PARAM(params, "encoder_resolution", encoder_resolution, "[m/count], 0 = ideal");
  SERVO_PARAM(params, "voltage_limit", voltage_limit, "limit on abs(u) [V], inf = none");
  SERVO_PARAM(params, "initial_position", initial.position, "x1(0) [m]");
  SERVO_PARAM(params, "initial_velocity", initial.velocity, "x2(0) [m/s]");
  params.def_property(
      "measurement",
      [](const LoopParams& p) { return std::string(p.measurement == Measurement::encoder ? "encoder" : "ideal"); },
      [](LoopParams& p, const std::string& v) {
        if (v == "ideal") p.measurement = Measurement::ideal;
        else if (v == "encoder") p.measurement = Measurement::encoder;
        else throw py::value_error("invalid parameter 'measurement': must be 'ideal' or 'encoder'");
      },
      "'ideal' (true x1, x2) or 'encoder' (quantised position, backward-difference velocity)");
  params.def_property(
      "estimator",
      [](const LoopParams& p) {
        const char* names[] = {"none", "uio", "eso", "ndo", "smo"};
        return std::string(names[static_cast<int>(p.compensation)]);
      },
      [](LoopParams& p, const std::string& v) {
        if (v == "none") p.compensation = EstimatorKind::none;
        else if (v == "uio") p.compensation = EstimatorKind::uio;
        else if (v == "eso") p.compensation = EstimatorKind::eso;
        else if (v == "ndo") p.compensation = EstimatorKind::ndo;
        else if (v == "smo") p.compensation = EstimatorKind::smo;
        else throw py::value_error("invalid parameter 'estimator': must be one of none, uio, eso, ndo, smo");
      },
      "the estimate the controller compensates with: none, uio, eso, ndo or smo");
  params.def_property(
      "position_force", [](const LoopParams& p) { return maps_of(p.plant.disturbance.position_force); },
      [](LoopParams& p, const std::vector<ForceMap>& maps) {
        p.plant.disturbance.position_force = make_position_force(maps, "position_force");
      },
      "the plant's position force: a list of PositionForceMap terms (at most POSITION_FORCE_TERMS, harmonics\n"
      "1 .. POSITION_FORCE_HARMONICS), summed into F");
  params.def_property(
      "position_feedforward", [](const LoopParams& p) { return maps_of(p.position_feedforward); },
      [](LoopParams& p, const std::vector<ForceMap>& maps) {
        p.position_feedforward = make_position_force(maps, "position_feedforward");
      },
      "the controller's known position force (PositionForceMap terms), fed forward at the measured position; [] = none");
  params.def("validate", [](const LoopParams& p) { check(ClosedLoop<double>::validate(p)); },
             "Raises ValueError naming the first invalid parameter.");

  py::class_<ClosedLoop<double>>(m, "ClosedLoop", R"pbdoc(The closed loop of the paper's study.

Plant (1) x1' = x2, b x2' = a x2 + u - F under the controller (22)
u = -k1 p + F_hat - a x2 - b (k2 e' - x1d''), the four estimators running side by side on the
measured signals, one of them (or none) compensating. `run(n)` advances n samples in C++ (GIL released)
and returns a dict of numpy arrays; the state carries over between calls.)pbdoc")
      .def(py::init([](const LoopParams& p) {
             check(ClosedLoop<double>::validate(p));
             return ClosedLoop<double>(p);
           }),
           py::arg("params"))
      .def("reset", &ClosedLoop<double>::reset, "Back to the initial state at t = 0 (parameters are kept).")
      .def("run", &records_to_dict, py::arg("n"), "Advances n samples; returns a dict of arrays.")
      .def_property_readonly("params", &ClosedLoop<double>::params, "The ClosedLoopParams of this loop.");

  // Identification filters (identification_filters.hpp): a bank of double-pole chains, one per
  // column, state carried across calls.
  using Chain = DoublePoleChain<double>;
  struct FilterBank {
    std::vector<Chain> chains;
  };
  py::class_<FilterBank>(m, "DoublePoleFilter", R"pbdoc(The double-pole chain H = 1/(ks+1)^2, one per column.

`run(x)` filters x of shape (N,) or (N, columns) and returns (H x, s H x, s^2 H x), each of
x's shape, computed exactly from the chain's states (nothing differentiated). hold='linear'
takes the input linear between samples (positions, regressors), hold='zero' held over the
interval ending at the sample (the voltage u_{n-1}). The state carries over between calls.
Requires dt <= k.)pbdoc")
      .def(py::init([](double k, double dt, const std::string& hold, py::ssize_t columns) {
             if (hold != "linear" && hold != "zero") throw py::value_error("hold must be 'linear' or 'zero'");
             if (columns < 1) throw py::value_error("columns must be >= 1");
             Chain::Params p{k, dt, hold == "linear" ? Chain::Hold::linear : Chain::Hold::zero};
             check(Chain::validate(p));
             FilterBank bank;
             bank.chains.assign(static_cast<std::size_t>(columns), Chain(p));
             return bank;
           }),
           py::arg("k"), py::arg("dt"), py::arg("hold") = "linear", py::arg("columns") = 1)
      .def_property_readonly("columns", [](const FilterBank& f) { return f.chains.size(); })
      .def_property_readonly("k", [](const FilterBank& f) { return f.chains[0].params().k; })
      .def_property_readonly("dt", [](const FilterBank& f) { return f.chains[0].params().dt; })
      .def(
          "reset",
          [](FilterBank& f, const Array& values) {
            const py::ssize_t m = static_cast<py::ssize_t>(f.chains.size());
            if (values.ndim() > 1 || (values.ndim() == 1 && values.shape(0) != m && values.shape(0) != 1))
              throw py::value_error("reset: one value, or one per column");
            const double* v = values.data();
            const bool one = values.ndim() == 0 || values.shape(0) == 1;
            for (py::ssize_t j = 0; j < m; ++j) f.chains[static_cast<std::size_t>(j)].reset(one ? v[0] : v[j]);
          },
          py::arg("values"), "State of inputs that have rested at `values` (a scalar or one per column).")
      .def(
          "run",
          [](FilterBank& f, const Array& x) {
            const py::ssize_t m = static_cast<py::ssize_t>(f.chains.size());
            if (!((x.ndim() == 1 && m == 1) || (x.ndim() == 2 && x.shape(1) == m)))
              throw py::value_error("run: x must have shape (N,) for one column or (N, columns)");
            const py::ssize_t n = x.shape(0);
            std::vector<py::ssize_t> shape(x.shape(), x.shape() + x.ndim());
            py::array_t<double> h(shape), d1(shape), d2(shape);
            const double* in = x.data();
            double* ph = h.mutable_data();
            double* p1 = d1.mutable_data();
            double* p2 = d2.mutable_data();
            {
              py::gil_scoped_release release;
              for (py::ssize_t j = 0; j < m; ++j) {
                Chain c = f.chains[static_cast<std::size_t>(j)];
                for (py::ssize_t i = 0; i < n; ++i) {
                  const py::ssize_t at = i * m + j;
                  c.step(in[at]);
                  ph[at] = c.second();
                  p1[at] = c.derivative();
                  p2[at] = c.second_derivative();
                }
                f.chains[static_cast<std::size_t>(j)] = c;
              }
            }
            return py::make_tuple(h, d1, d2);
          },
          py::arg("x"), "Filters x (N,) or (N, columns); returns (H x, s H x, s^2 H x).");

  // The backward pass of replay --smooth (reverse_filter.hpp), over blocks given from the last
  // to the first, each in forward order; the state (and the later block's first interval and
  // flag) carries over between calls.
  struct ReversePass {
    ReverseFilter<double> filter;
    double next_h{0.0};
    bool next_cut{true};  // the later sample starts a segment or is bad: restart here
  };
  py::class_<ReversePass>(m, "ReverseFilter", R"pbdoc(The backward pass of a zero-phase smoother (reverse_filter.hpp).

`order` cascaded 1/(tau s + 1) run backward in time, each stage exact for an input linear
between samples over each interval's own length. `run(f, h, flags)` takes one block in forward
order (blocks from the last to the first): f the causal estimate, h[i] the interval ending at
sample i [s], flags[i] 0 (ordinary), 1 (sample i starts a segment: the causal estimator
restarted there) or 2 (a bad sample: output NaN). The pass restarts at rest at the last sample
of each segment. Returns the smoothed values, in forward order.)pbdoc")
      .def(py::init([](double tau, int order) {
             ReverseFilter<double>::Params p{tau, order};
             check(ReverseFilter<double>::validate(p));
             return ReversePass{ReverseFilter<double>(p)};
           }),
           py::arg("tau"), py::arg("order"))
      .def(
          "run",
          [](ReversePass& r, const Array& f, const Array& h, const py::array_t<std::int8_t, py::array::c_style | py::array::forcecast>& flags) {
            if (f.ndim() != 1 || h.ndim() != 1 || flags.ndim() != 1)
              throw py::value_error("f, h and flags must be 1-D arrays");
            const py::ssize_t n = f.shape(0);
            if (h.shape(0) != n || flags.shape(0) != n) throw py::value_error("f, h and flags must have the same length");
            py::array_t<double> out(n);
            const double* pf = f.data();
            const double* ph = h.data();
            const std::int8_t* pg = flags.data();
            double* po = out.mutable_data();
            {
              py::gil_scoped_release release;
              ReversePass local = r;
              for (py::ssize_t i = n - 1; i >= 0; --i) {
                if (local.next_cut) local.filter.reset();
                if (pg[i] == 2) {
                  po[i] = std::numeric_limits<double>::quiet_NaN();
                  local.next_cut = true;
                  continue;
                }
                po[i] = local.filter.step(pf[i], local.next_h);
                local.next_h = ph[i];
                local.next_cut = pg[i] == 1;
              }
              r = local;
            }
            return out;
          },
          py::arg("f"), py::arg("h"), py::arg("flags"),
          "Smooths one block (forward order; call from the last block to the first).");

  // --- identification kernels (cpp/python/identify_kernels.cpp) -------------------------------
  bind_identify_kernels(m);
  bind_twin(m);
  bind_online_identifier(m);
  // ----------------------------------------------------------------------------------------------
}
