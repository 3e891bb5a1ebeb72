/* test_sens_kernels.c - the analytic derivatives the forward sensitivities use: eq. (1) with
 * respect to (A, mu, sigma, n) and the activation rate with respect to the excitation, against
 * central differences. */
#include <math.h>

#include "chainopt/co_model.h"
#include "co_test.h"

static void test_excitation_grad(void) {
  const double params[][4] = {{0.8, 0.25, 0.1, 2.0}, {1.0, 0.9, 0.23, 4.0}, {0.5, 0.05, 0.4, 1.5},
                              {0.7, 0.6, 0.05, 12.0}, {0.3, 0.5, 0.5, 1.0}};
  const double phases[] = {0.0, 0.13, 0.31, 0.5, 0.77, 0.98, 1.42, -0.2};
  for (size_t a = 0; a < sizeof params / sizeof params[0]; a++) {
    for (size_t b = 0; b < sizeof phases / sizeof phases[0]; b++) {
      const double *p = params[a], ph = phases[b];
      double du[4];
      const double u = co_excitation_grad(p, ph, du);
      CHECK_CLOSE(u, co_excitation(p, ph), 1e-15);
      /* skip points within a step of the kinks of |d| (d = 0 and |d| = 1/2) */
      double d = ph - p[1];
      d -= floor(d + 0.5);
      if (fabs(d) < 1e-4 || fabs(fabs(d) - 0.5) < 1e-4) continue;
      for (int k = 0; k < 4; k++) {
        const double h = 1e-6 * (k == 1 ? 1.0 : fabs(p[k]));
        double pp[4] = {p[0], p[1], p[2], p[3]}, pm[4] = {p[0], p[1], p[2], p[3]};
        pp[k] += h;
        pm[k] -= h;
        const double fd = (co_excitation(pp, ph) - co_excitation(pm, ph)) / (2 * h);
        CHECK_CLOSE(du[k], fd, 1e-7 * (1.0 + fabs(fd)));
      }
    }
  }
  /* at the burst centre: du/dmu = 0 (n > 1: smooth maximum), du/dn = 0, du/dsigma = 0 */
  const double p[4] = {0.9, 0.4, 0.1, 3.0};
  double du[4];
  co_excitation_grad(p, 0.4, du);
  CHECK_CLOSE(du[0], 1.0, 0.0);
  CHECK_CLOSE(du[1], 0.0, 0.0);
  CHECK_CLOSE(du[2], 0.0, 0.0);
  CHECK_CLOSE(du[3], 0.0, 0.0);
}

static void test_activation_rate_du(void) {
  const double ta = 0.01, td = 0.02;
  const double us[] = {0.0, 0.1, 0.5, 0.93, 1.0};
  const double as[] = {0.0, 0.05, 0.4, 0.99};
  for (int form = CO_ACT_RAASCH; form <= CO_ACT_DEGROOTE; form++) {
    for (size_t i = 0; i < sizeof us / sizeof us[0]; i++)
      for (size_t j = 0; j < sizeof as / sizeof as[0]; j++) {
        const double u = us[i], a = as[j], h = 1e-7;
        /* one-sided at the ends of [0, 1], where the clip of u begins */
        const double up = u + h > 1.0 ? u : u + h, um = u - h < 0.0 ? u : u - h;
        const double fd = (co_activation_rate(form, up, a, ta, td, NULL) -
                           co_activation_rate(form, um, a, ta, td, NULL)) / (up - um);
        CHECK_CLOSE(co_activation_rate_du(form, u, a, ta, td), fd, 1e-5 * (1.0 + fabs(fd)));
        /* d/da, inside (0, 1) */
        if (a > h && a < 1.0 - h) {
          double dda;
          co_activation_rate(form, u, a, ta, td, &dda);
          const double fa = (co_activation_rate(form, u, a + h, ta, td, NULL) -
                             co_activation_rate(form, u, a - h, ta, td, NULL)) / (2 * h);
          CHECK_CLOSE(dda, fa, 1e-5 * (1.0 + fabs(fa)));
        }
      }
    CHECK_CLOSE(co_activation_rate_du(form, 1.2, 0.3, ta, td), 0.0, 0.0);
    CHECK_CLOSE(co_activation_rate_du(form, -0.1, 0.3, ta, td), 0.0, 0.0);
    /* at rest at u = a, whatever the form */
    CHECK_CLOSE(co_activation_rate(form, 0.37, 0.37, ta, td, NULL), 0.0, 0.0);
  }
  /* the forms' published values: Schutte's deactivation (u - a)/td; De Groote's at full
   * excitation from rest, f ~ 1/2: (1/(ta g)) (u - a) with g = 1/2 (sympy's form) */
  CHECK_CLOSE(co_activation_rate(CO_ACT_SCHUTTE, 0.2, 0.6, ta, td, NULL), -0.4 / td, 1e-12);
  CHECK_CLOSE(co_activation_rate(CO_ACT_SCHUTTE, 0.8, 0.2, ta, td, NULL),
              0.6 * (0.8 / ta + 0.2 / td), 1e-12);
  const double f = 0.5 * tanh(10.0 * 1.0), g = 0.5;
  CHECK_CLOSE(co_activation_rate(CO_ACT_DEGROOTE, 1.0, 0.0, ta, td, NULL),
              ((f + 0.5) / (ta * g) + g * (0.5 - f) / td) * 1.0, 1e-12);
}

int main(void) {
  test_excitation_grad();
  test_activation_rate_du();
  return co_test_report("test_sens_kernels");
}
