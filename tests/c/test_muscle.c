/* test_muscle.c - muscle kernels, activation, excitation (eq. 1), passive moments, splines. */
#include <math.h>
#include <string.h>

#include "chainopt/co_model.h"
#include "co_test.h"

static void test_curves(void) {
  double d;
  CHECK_CLOSE(co_muscle_fl_active(1.0, &d), 1.0, 1e-12); /* OpenSim scaling: f_L(1) = 1 */
  CHECK_CLOSE(co_muscle_fv(0.0, NULL), 1.0, 1e-12);        /* isometric */
  CHECK_CLOSE(co_muscle_fv(-1.0, NULL), 0.0, 1e-9);        /* maximal shortening */
  CHECK_CLOSE(co_muscle_fv(1.0, NULL), 1.794, 1e-3);       /* eccentric plateau near 1.8 */
  /* the constants of co_model.h are the curve's (the fiber solve of co_muscle.c uses them) */
  CHECK_CLOSE(co_muscle_fv(1.0, NULL), CO_FV_AT_VMAX, 5e-4);
  for (double v = -1.0; v <= 1.0; v += 0.25)
    CHECK_CLOSE(co_muscle_fv(v, NULL), CO_FV_D1 * asinh(CO_FV_D2 * v + CO_FV_D3) + CO_FV_D4, 1e-15);
  CHECK_CLOSE(co_muscle_fl_passive(1.0, &d), 0.0, 0.0);
  CHECK_CLOSE(d, 0.0, 0.0);
  CHECK_CLOSE(co_muscle_fl_passive(1.6, NULL), 1.0, 1e-14);
  CHECK_CLOSE(co_tendon_force(1.033, 0.033, NULL), 1.0, 1e-12);
  CHECK_CLOSE(co_tendon_force(0.99, 0.033, NULL), 0.0, 0.0);
  CHECK_CLOSE(co_tendon_force(1.0 - CO_TENDON_TOE * 0.033, 0.033, NULL), 0.0, 0.0);
  {
    /* the toe blend is C1 at both ends and monotone inside */
    const double dl = CO_TENDON_TOE * 0.033, kt = log(6.0) / 0.033;
    double g;
    const double f = co_tendon_force(1.0 + dl - 1e-12, 0.033, &g); /* inside the blend */
    CHECK_CLOSE(f, 0.2 * (exp(kt * dl) - 1.0), 1e-10);
    CHECK_CLOSE(g, 0.2 * kt * exp(kt * dl), 1e-6);
    double gl;
    co_tendon_force(1.0 - dl + 1e-12, 0.033, &gl);
    CHECK_CLOSE(gl, 0.0, 1e-6);
    double prev = 0.0;
    for (int k = 0; k <= 200; k++) {
      const double x = 1.0 - dl + 2.0 * dl * k / 200.0;
      double dx;
      const double fx = co_tendon_force(x, 0.033, &dx);
      CHECK(fx >= prev - 1e-15);
      CHECK(dx >= 0.0);
      prev = fx;
    }
  }
  for (double v = -0.9; v < 0.9; v += 0.1) CHECK_CLOSE(co_muscle_fv_inverse(co_muscle_fv(v, NULL)), v, 1e-12);
  /* derivatives by central differences */
  for (double x = 0.5; x < 1.7; x += 0.07) {
    double a, b, c;
    co_muscle_fl_active(x, &a);
    co_muscle_fl_passive(x, &b);
    co_tendon_force(x, 0.033, &c);
    const double h = 1e-6;
    CHECK_CLOSE(a, (co_muscle_fl_active(x + h, NULL) - co_muscle_fl_active(x - h, NULL)) / (2 * h), 1e-6);
    if (fabs(x - 1.0) > 2 * h)
      CHECK_CLOSE(b, (co_muscle_fl_passive(x + h, NULL) - co_muscle_fl_passive(x - h, NULL)) / (2 * h), 1e-5);
  }
}

static void test_activation_and_excitation(void) {
  double dda;
  /* Raasch: (u - a)(u/ta + (1-u)/td) */
  CHECK_CLOSE(co_activation_rate(CO_ACT_RAASCH, 1.0, 0.0, 0.01, 0.02, &dda), 100.0, 1e-12);
  CHECK_CLOSE(dda, -100.0, 1e-12);
  CHECK_CLOSE(co_activation_rate(CO_ACT_RAASCH, 0.0, 1.0, 0.01, 0.02, NULL), -50.0, 1e-12);
  CHECK_CLOSE(co_activation_rate(CO_ACT_RAASCH, 0.5, 0.5, 0.01, 0.02, NULL), 0.0, 0.0);
  /* eq. (1): A at the centre, A e^-0.5 at one sigma, periodic, continuous at the wrap */
  const double p[4] = {0.8, 0.25, 0.1, 2.0};
  CHECK_CLOSE(co_excitation(p, 0.25), 0.8, 1e-15);
  CHECK_CLOSE(co_excitation(p, 0.35), 0.8 * exp(-0.5), 1e-14);
  CHECK_CLOSE(co_excitation(p, 0.15), 0.8 * exp(-0.5), 1e-14);
  CHECK_CLOSE(co_excitation(p, 1.35), co_excitation(p, 0.35), 1e-14);
  CHECK_CLOSE(co_excitation(p, 0.75 - 1e-12), co_excitation(p, 0.75 + 1e-12), 1e-9);
}

static void test_passive(void) {
  double M[3];
  const double z[3] = {0, 0, 0};
  /* Riener & Edrich (1999) spot values (notes literature sec. 1.2): (phA, phK, phH) = (0, 0, 0)
   * gives (M_H, M_K, M_A) = (8.58, 10.42, 6.39) N m; knee and ankle act on -q */
  co_passive_moments(CO_PASSIVE_RIENER, z, z, 0.0, M);
  CHECK_CLOSE(M[0], 8.58, 0.01);
  CHECK_CLOSE(M[1], -10.42 + (-6.09 * exp(33.94 * 0.09)), 0.01); /* + straight-knee stop */
  CHECK_CLOSE(M[2], -6.39, 0.01);
  /* (phA, phK, phH) = (10, 60, 60) -> (1.97, -3.29, -0.57): ankle plantarflexion 10 deg */
  const double deg = 3.14159265358979323846 / 180.0;
  const double q1[3] = {60 * deg, -60 * deg, -10 * deg};
  co_passive_moments(CO_PASSIVE_RIENER, q1, z, 0.0, M);
  CHECK_CLOSE(M[0], 1.97, 0.01);
  CHECK_CLOSE(M[1], 3.29, 0.01);
  CHECK_CLOSE(M[2], 0.57, 0.01);
  /* Anderson hip limit: -4.3 N m at 110 deg flexion (notes sec. 1.3) */
  const double q2[3] = {110 * deg, -60 * deg, 0};
  co_passive_moments(CO_PASSIVE_ANDERSON, q2, z, 0.0, M);
  CHECK_CLOSE(M[0], -4.25, 0.05);
  /* damping */
  const double qd[3] = {1, 2, 3};
  double M0[3];
  co_passive_moments(CO_PASSIVE_NONE, q2, z, 0.5, M0);
  co_passive_moments(CO_PASSIVE_NONE, q2, qd, 0.5, M);
  CHECK_CLOSE(M[2] - M0[2], -1.5, 1e-15);
}

static void test_spline(void) {
  /* a cubic is reproduced exactly by the FMM end conditions (third-derivative matching) */
  double x[7], y[7];
  for (int i = 0; i < 7; i++) {
    x[i] = -1.0 + 0.37 * i + 0.05 * i * i;
    y[i] = 2 * x[i] * x[i] * x[i] - x[i] + 0.5;
  }
  co_spline s;
  CHECK(co_spline_init(&s, 7, x, y, NULL, 0) == CO_OK);
  for (double t = -0.9; t < 2.3; t += 0.13) {
    double d1, d2;
    const double v = co_spline_eval(&s, t, &d1, &d2);
    CHECK_CLOSE(v, 2 * t * t * t - t + 0.5, 1e-12);
    CHECK_CLOSE(d1, 6 * t * t - 1, 1e-10);
    CHECK_CLOSE(d2, 12 * t, 1e-8);
  }
  /* linear extrapolation with the end slope */
  double d1;
  const double v = co_spline_eval(&s, x[6] + 0.5, &d1, NULL);
  CHECK_CLOSE(v, y[6] + 0.5 * (6 * x[6] * x[6] - 1), 1e-10);
  /* two knots: a line; bad knots rejected */
  const double xl[2] = {0, 2}, yl[2] = {1, 5};
  CHECK(co_spline_init(&s, 2, xl, yl, NULL, 0) == CO_OK);
  CHECK_CLOSE(co_spline_eval(&s, 1.0, NULL, NULL), 3.0, 1e-15);
  const double xb[3] = {0, 0, 1}, yb[3] = {0, 1, 2};
  char err[128];
  CHECK(co_spline_init(&s, 3, xb, yb, err, sizeof err) == CO_ERR_MODEL);
  CHECK(strstr(err, "increase") != NULL);
}

int main(void) {
  test_curves();
  test_activation_and_excitation();
  test_passive();
  test_spline();
  return co_test_report("test_muscle");
}
