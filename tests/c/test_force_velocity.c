/* test_force_velocity.c - the force-velocity curve of De Groote et al. (2016) eq. S4 as
 * co_muscle_fv computes it, its inverse and its derivative. */
#include <math.h>

#include "chainopt/co_model.h"
#include "co_test.h"

/* De Groote et al. (2016) eq. S4 in its logarithmic form,
 *   f_V(v) = d1 log((d2 v + d3) + sqrt((d2 v + d3)^2 + 1)) + d4,
 * with d2, d3 of the paper (Table S1) and d1, d4 as OpenSim's DeGrooteFregly2016Muscle sets them:
 * f_V(-1) = 0 and f_V(0) = 1. */
static const double D2 = -8.149, D3 = -0.374;

static double d1_from_conditions(void) {
  /* f_V(0) - f_V(-1) = 1 = d1 (asinh(d3) - asinh(-d2 + d3)) */
  const double z0 = D3, zm = -D2 + D3;
  return 1.0 / (log(z0 + sqrt(z0 * z0 + 1.0)) - log(zm + sqrt(zm * zm + 1.0)));
}

static double fv_paper(double v) {
  const double d1 = d1_from_conditions();
  const double d4 = 1.0 - d1 * log(D3 + sqrt(D3 * D3 + 1.0));
  const double z = D2 * v + D3;
  return d1 * log(z + sqrt(z * z + 1.0)) + d4;
}

static void test_constants(void) {
  CHECK_CLOSE(CO_FV_D2, D2, 0.0);
  CHECK_CLOSE(CO_FV_D3, D3, 0.0);
  CHECK_CLOSE(CO_FV_D1, d1_from_conditions(), 1e-14);
  CHECK_CLOSE(CO_FV_D4, 1.0 - d1_from_conditions() * log(D3 + sqrt(D3 * D3 + 1.0)), 1e-14);
  CHECK(CO_FV_GUESS_MAX < CO_FV_AT_VMAX);
}

static void test_values(void) {
  CHECK_CLOSE(co_muscle_fv(0.0, NULL), 1.0, 1e-15);  /* isometric */
  CHECK_CLOSE(co_muscle_fv(-1.0, NULL), 0.0, 1e-14); /* maximal shortening velocity */
  CHECK_CLOSE(co_muscle_fv(1.0, NULL), CO_FV_AT_VMAX, 5e-4);
  for (double v = -1.2; v <= 1.2; v += 0.05)
    CHECK_CLOSE(co_muscle_fv(v, NULL), fv_paper(v), 1e-13);
  /* increasing */
  double prev = -HUGE_VAL;
  for (double v = -1.5; v <= 1.5; v += 0.01) {
    const double f = co_muscle_fv(v, NULL);
    CHECK(f > prev);
    prev = f;
  }
}

static void test_inverse(void) {
  for (double v = -1.0; v <= 1.0; v += 0.05)
    CHECK_CLOSE(co_muscle_fv_inverse(co_muscle_fv(v, NULL)), v, 1e-12);
  for (double f = 0.0; f <= 1.75; f += 0.05)
    CHECK_CLOSE(co_muscle_fv(co_muscle_fv_inverse(f), NULL), f, 1e-12);
}

static void test_derivative(void) {
  for (double v = -1.1; v <= 1.1; v += 0.037) {
    double d;
    co_muscle_fv(v, &d);
    const double h = 1e-6;
    const double fd = (co_muscle_fv(v + h, NULL) - co_muscle_fv(v - h, NULL)) / (2 * h);
    CHECK_CLOSE(d, fd, 1e-8 * (1.0 + fabs(fd)));
    CHECK(d > 0.0);
  }
}

int main(void) {
  test_constants();
  test_values();
  test_inverse();
  test_derivative();
  return co_test_report("test_force_velocity");
}
