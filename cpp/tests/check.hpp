#pragma once
// A minimal test harness for the header tests (no third-party framework): CHECK records a
// failure with file:line and carries on; main() returns the failure count, so ctest fails.
#include <cmath>
#include <cstdio>

namespace servo_uio_test {
inline int& failures() {
  static int n = 0;
  return n;
}
inline bool report(bool ok, const char* expr, const char* file, int line) {
  if (!ok) {
    ++failures();
    std::fprintf(stderr, "%s:%d: CHECK failed: %s\n", file, line, expr);
  }
  return ok;
}
inline bool report_near(double a, double b, double tol, const char* ea, const char* eb, const char* file, int line) {
  const bool ok = std::fabs(a - b) <= tol;
  if (!ok) {
    ++failures();
    std::fprintf(stderr, "%s:%d: CHECK_NEAR failed: %s = %.17g, %s = %.17g, |diff| = %.3g > %.3g\n", file, line, ea, a,
                 eb, b, std::fabs(a - b), tol);
  }
  return ok;
}
inline int finish(const char* name) {
  if (failures() == 0) std::printf("%s: all checks passed\n", name);
  else std::printf("%s: %d check(s) failed\n", name, failures());
  return failures() == 0 ? 0 : 1;
}
}  // namespace servo_uio_test

#define CHECK(expr) ::servo_uio_test::report(static_cast<bool>(expr), #expr, __FILE__, __LINE__)
#define CHECK_NEAR(a, b, tol) \
  ::servo_uio_test::report_near(static_cast<double>(a), static_cast<double>(b), static_cast<double>(tol), #a, #b, __FILE__, __LINE__)
