// `step` does not allocate: operator new is counted, and Eigen's runtime malloc check is armed
// (EIGEN_RUNTIME_NO_MALLOC), while every estimator, the controller, the closed loop and the online identifier step.
#define EIGEN_RUNTIME_NO_MALLOC
#include <cstdlib>
#include <new>

#include "check.hpp"
#include <servo_uio/servo_uio.hpp>

namespace {
long g_news = 0;
}

// The replacement pair below is malloc/free underneath; GCC cannot see that they match.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif

void* operator new(std::size_t n) {
  ++g_news;
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

using namespace servo_uio;

template <class Scalar>
void check_scalar() {
  Uio<Scalar> uio;
  Eso<Scalar> eso;
  Ndo<Scalar> ndo;
  Smo<Scalar> smo;
  UioPosition<Scalar> uiop;
  Uio<Scalar> uio_v;
  Eso<Scalar> eso_v;
  Ndo<Scalar> ndo_v;
  Smo<Scalar> smo_v;
  UioPosition<Scalar> uiop_v;
  TrackingController<Scalar> ctrl;
  ClosedLoop<Scalar> loop;
  OnlineIdentifier<Scalar> oid, oid_v;
  Scalar acc = 0;
  const long before = g_news;
  Eigen::internal::set_is_malloc_allowed(false);
  for (int i = 0; i < 1000; ++i) {
    const Sample<Scalar> s{Scalar(0.01) * static_cast<Scalar>(i), Scalar(0.1), Scalar(1)};
    const Scalar f = uio.step(s) + eso.step(s) + ndo.step(s) + smo.step(s);
    acc += f + ctrl.step(s.position, s.velocity, ReferencePoint<Scalar>{}, f).command;
    acc += loop.step().voltage + uiop.step(s);
    // the per-interval step recomputes its coefficients: still no heap
    const Scalar h = Scalar(1e-5) * (Scalar(1) + Scalar(0.4) * std::sin(static_cast<Scalar>(i)));
    bool ok = uio_v.step(s, h).ok() && eso_v.step(s, h).ok() && ndo_v.step(s, h).ok() && smo_v.step(s, h).ok() &&
              uiop_v.step(s, h).ok();
    CHECK(ok);
    oid.step(s.position, s.voltage);
    oid_v.step(s.position, s.voltage, Scalar(1e-4) * (Scalar(1) + Scalar(0.4) * std::sin(static_cast<Scalar>(i))));
    acc += oid.estimates().b + oid_v.estimates().a + oid.standard_errors().b;
    acc += uio_v.estimate() + eso_v.estimate() + ndo_v.estimate() + smo_v.estimate() + uiop_v.estimate();
  }
  Eigen::internal::set_is_malloc_allowed(true);
  CHECK(g_news == before);
  CHECK(std::isfinite(acc));
}

int main() {
  // The counter works: a heap allocation outside step is seen.
  const long before = g_news;
  void* probe = ::operator new(16);
  CHECK(g_news == before + 1);
  ::operator delete(probe);
  check_scalar<double>();
  check_scalar<float>();
  return servo_uio_test::finish("test_no_allocation");
}
