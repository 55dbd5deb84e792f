// Instructions per step, counted by valgrind's callgrind (deterministic). Each estimator (or the
// UIO with the controller) runs over N samples held in arrays, the way a batch or an ISR would:
// one step per sample. Run with two N and subtract, which cancels start-up:
//   instructions per step = (I(N2) - I(N1)) / (N2 - N1)
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include <servo_uio/servo_uio.hpp>

using namespace servo_uio;

template <class Estimator>
__attribute__((noinline)) double run(Estimator& est, const double* x, const double* v, const double* u, double* out,
                                     long n) {
  for (long i = 0; i < n; ++i) out[i] = est.step(Sample<double>{x[i], v[i], u[i]});
  return out[n - 1];
}

__attribute__((noinline)) double run_uio_controller(Uio<double>& uio, const TrackingController<double>& ctrl,
                                                    const double* x, const double* v, const double* rx,
                                                    const double* rv, const double* ra, double* out, long n) {
  double u = 0.0;
  for (long i = 0; i < n; ++i) {
    const double f = uio.step(Sample<double>{x[i], v[i], u});
    u = ctrl.step(x[i], v[i], ReferencePoint<double>{rx[i], rv[i], ra[i]}, f).command;
    out[i] = u;
  }
  return u;
}

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: %s uio|uio_position|eso|ndo|smo|uio_controller N\n", argv[0]);
    return 2;
  }
  const char* which = argv[1];
  const long n = std::atol(argv[2]);
  std::vector<double> x(n), v(n), u(n), rx(n), rv(n), ra(n), out(n);
  for (long i = 0; i < n; ++i) {  // some motion, no special values
    const double t = 1e-5 * static_cast<double>(i);
    x[i] = 0.1 * t;
    v[i] = 0.1 + 1e-3 * static_cast<double>(i % 7);
    u[i] = 10.0 + static_cast<double>(i % 5);
    rx[i] = x[i] + 1e-6;
    rv[i] = 0.1;
    ra[i] = 0.0;
  }
  double r = 0;
  if (!std::strcmp(which, "uio")) { Uio<double> e; r = run(e, x.data(), v.data(), u.data(), out.data(), n); }
  else if (!std::strcmp(which, "uio_position")) { UioPosition<double> e; r = run(e, x.data(), v.data(), u.data(), out.data(), n); }
  else if (!std::strcmp(which, "eso")) { Eso<double> e; r = run(e, x.data(), v.data(), u.data(), out.data(), n); }
  else if (!std::strcmp(which, "ndo")) { Ndo<double> e; r = run(e, x.data(), v.data(), u.data(), out.data(), n); }
  else if (!std::strcmp(which, "smo")) { Smo<double> e; r = run(e, x.data(), v.data(), u.data(), out.data(), n); }
  else if (!std::strcmp(which, "uio_controller")) {
    Uio<double> e;
    TrackingController<double> c;
    r = run_uio_controller(e, c, x.data(), v.data(), rx.data(), rv.data(), ra.data(), out.data(), n);
  } else {
    std::fprintf(stderr, "unknown: %s\n", which);
    return 2;
  }
  std::printf("%.17g\n", r);
  return 0;
}
