/* test_force_velocity.c - the force-velocity curve of De Groote et al. (2016) eq. S4 as
 * co_muscle_fv computes it, its inverse and its derivative; the rational curves of
 * co_muscle_fv_curve (SIMM's default, Schutte's, Thelen's) against their published forms. */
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

/* SIMM's default force-velocity spline (Delp 1990; OpenSim Delp1990Muscle_Deprecated.cpp, as
 * listed in notes/literature sec. 3.1) at v = -0.95 ... -0.05 and 0.05 ... 1.0 in steps of
 * 0.05 (v normalized by vmax); the closed forms match it within 4e-7 (concentric) and, measured
 * here, 8.6e-5 (eccentric, largest at v = 0.05; the notes give 3e-5) */
static const double SIMM_CONC[19] = {0.010417, 0.021739, 0.034091, 0.047619, 0.0625,
                                     0.078947, 0.097222, 0.117647, 0.140625, 0.166667,
                                     0.196429, 0.230769, 0.270833, 0.318182, 0.375,
                                     0.444444, 0.53125,  0.642857, 0.791667};
static const double SIMM_ECC[20] = {1.482014, 1.601571, 1.655791, 1.686739, 1.706751,
                                    1.720753, 1.731099, 1.739055, 1.745365, 1.750490,
                                    1.754736, 1.758312, 1.761364, 1.763999, 1.766298,
                                    1.768321, 1.770115, 1.771717, 1.773155, 1.774455};

static void test_simm_curve(void) {
  for (int i = 0; i < 19; i++)
    CHECK_CLOSE(co_muscle_fv_curve(CO_FV_HILL, -0.95 + 0.05 * i, 1.0, NULL, NULL),
                SIMM_CONC[i], 1e-6);
  for (int i = 0; i < 20; i++)
    CHECK_CLOSE(co_muscle_fv_curve(CO_FV_HILL, 0.05 * (i + 1), 1.0, NULL, NULL), SIMM_ECC[i],
                1e-4);
}

/* Schutte's 2-state SIMM model solved forward (notes/literature sec. 3.1, from gmc.c
 * calc_fiber_velocity): kv (1 + v) / (kv - v) shortening, (1.4 v + K) / (v + K) lengthening,
 * kv = 0.15, K = 0.13 kv / (kv + 1) */
static void test_schutte_curve(void) {
  const double kv = 0.15, K = 0.13 * kv / (kv + 1.0);
  CHECK_CLOSE(K, 0.01696, 1e-5);
  for (double v = -1.0; v <= -CO_FV_JOIN; v += 0.03)
    CHECK_CLOSE(co_muscle_fv_curve(CO_FV_SCHUTTE, v, 0.7, NULL, NULL),
                kv * (1 + v) / (kv - v), 1e-14);
  for (double v = CO_FV_JOIN; v <= 2.0; v += 0.03)
    CHECK_CLOSE(co_muscle_fv_curve(CO_FV_SCHUTTE, v, 0.7, NULL, NULL),
                (1.4 * v + K) / (v + K), 1e-14);
}

/* Thelen (2003) in OpenSim's inverse form (notes/literature sec. 3.2): with fiber force F =
 * a f_L f_V (f_L = 1 here), v = (0.25 + 0.75 a)(F - a)/b, b = a + F/Af for F <= a, else
 * b = (2 + 2/Af)(a Flen - F)/(Flen - 1); Af = 0.25, Flen = 1.8 (gait2392) */
static void test_thelen_curve(void) {
  const double Af = 0.25, Flen = 1.8;
  for (double a = 0.1; a <= 1.0; a += 0.3) {
    const double s = 0.25 + 0.75 * a;
    for (double v = -0.99 * s; v <= 3.0 * s; v += 0.021 * s) {
      if (fabs(v / s) < CO_FV_JOIN) continue;
      const double F = a * co_muscle_fv_curve(CO_FV_THELEN, v, a, NULL, NULL);
      const double b = F <= a ? a + F / Af : (2 + 2 / Af) * (a * Flen - F) / (Flen - 1);
      CHECK_CLOSE(s * (F - a) / b, v, 1e-12 * (1 + fabs(v)));
    }
  }
}

/* every curve: f_V(0) = 1, f_V(-1) = 0 at full activation, increasing, and its derivatives
 * (in v and, for Thelen's, in a) match central differences, through the join */
static void test_rational_curves_smooth(void) {
  for (int c = CO_FV_HILL; c <= CO_FV_THELEN; c++) {
    CHECK_CLOSE(co_muscle_fv_curve(c, 0.0, 0.4, NULL, NULL), 1.0, 1e-15);
    CHECK_CLOSE(co_muscle_fv_curve(c, -1.0, 1.0, NULL, NULL), 0.0, 1e-15);
    double prev = -HUGE_VAL, dprev = NAN;
    for (double v = -1.5; v <= 1.5; v += 1e-4) {
      double d, da;
      const double f = co_muscle_fv_curve(c, v, 0.6, &d, &da);
      CHECK(f > prev);
      CHECK(d > 0.0);
      if (isfinite(dprev)) CHECK(fabs(d - dprev) < 0.05 * (1.0 + fabs(d))); /* C1 */
      prev = f, dprev = d;
    }
    for (double v = -1.2; v <= 1.2; v += 0.0033) {
      double d, da;
      const double h = 1e-7;
      co_muscle_fv_curve(c, v, 0.6, &d, &da);
      const double fd = (co_muscle_fv_curve(c, v + h, 0.6, NULL, NULL) -
                         co_muscle_fv_curve(c, v - h, 0.6, NULL, NULL)) / (2 * h);
      const double fa = (co_muscle_fv_curve(c, v, 0.6 + h, NULL, NULL) -
                         co_muscle_fv_curve(c, v, 0.6 - h, NULL, NULL)) / (2 * h);
      CHECK_CLOSE(d, fd, 1e-6 * (1.0 + fabs(fd)));
      CHECK_CLOSE(da, fa, 1e-6 * (1.0 + fabs(fa)));
      if (c != CO_FV_THELEN) CHECK(da == 0.0);
    }
  }
  /* the default curve through the same interface */
  CHECK_CLOSE(co_muscle_fv_curve(CO_FV_DEGROOTE, 0.3, 0.2, NULL, NULL), co_muscle_fv(0.3, NULL),
              0.0);
}

/* Another eccentric plateau P (co_muscle_fv_curve_ecc): the eccentric branch is
 * (P V + K') / (V + K') with K' = K (P - 1) / (fmax - 1) from each curve's published constants
 * (Hill: fmax 1.8, K 0.033; Schutte: 1.4, 0.13 kv / (kv + 1); Thelen, Af 0.25, Flen 1.8, solved
 * forward: 1.8, 0.8 / (2 + 2 / Af)), so f -> P and the slope at 0, (fmax - 1) / K, is kept; the
 * concentric branch is the curve's own; the curve stays increasing and C1; ecc 0 is the curve
 * itself. */
static void test_eccentric_plateau(void) {
  const double kv = 0.15;
  const double fmax[3] = {1.8, 1.4, 1.8}, K[3] = {0.033, 0.13 * kv / (kv + 1.0),
                                                   0.8 / (2.0 + 2.0 / 0.25)};
  const double P[3] = {1.2, 1.4, 2.2};
  for (int c = CO_FV_HILL; c <= CO_FV_THELEN; c++) {
    const int j = c - CO_FV_HILL;
    const double a = 1.0; /* Thelen's vmax scale 0.25 + 0.75 a = 1 */
    for (int p = 0; p < 3; p++) {
      const double Kp = K[j] * (P[p] - 1.0) / (fmax[j] - 1.0);
      for (double v = CO_FV_JOIN; v <= 3.0; v += 0.037)
        CHECK_CLOSE(co_muscle_fv_curve_ecc(c, P[p], v, a, NULL, NULL),
                    (P[p] * v + Kp) / (v + Kp), 1e-14);
      CHECK_CLOSE(co_muscle_fv_curve_ecc(c, P[p], 1e7, a, NULL, NULL), P[p], 1e-7);
      for (double v = -1.3; v <= -CO_FV_JOIN; v += 0.031)
        CHECK_CLOSE(co_muscle_fv_curve_ecc(c, P[p], v, a, NULL, NULL),
                    co_muscle_fv_curve(c, v, a, NULL, NULL), 0.0);
      double d0, d1;
      co_muscle_fv_curve_ecc(c, P[p], 0.0, a, &d0, NULL);
      co_muscle_fv_curve(c, 0.0, a, &d1, NULL);
      CHECK_CLOSE(d0, d1, 1e-12 * d1);
      CHECK_CLOSE(co_muscle_fv_curve_ecc(c, P[p], 0.0, 0.5, NULL, NULL), 1.0, 1e-15);
      double prev = -HUGE_VAL, dprev = NAN;
      for (double v = -1.5; v <= 1.5; v += 1e-4) {
        double d;
        const double f = co_muscle_fv_curve_ecc(c, P[p], v, 0.6, &d, NULL);
        CHECK(f > prev);
        CHECK(d > 0.0);
        if (isfinite(dprev)) CHECK(fabs(d - dprev) < 0.05 * (1.0 + fabs(d))); /* C1 */
        prev = f, dprev = d;
      }
    }
    for (double v = -1.2; v <= 1.2; v += 0.017)
      CHECK_CLOSE(co_muscle_fv_curve_ecc(c, 0.0, v, 0.6, NULL, NULL),
                  co_muscle_fv_curve(c, v, 0.6, NULL, NULL), 0.0);
  }
}

int main(void) {
  test_simm_curve();
  test_schutte_curve();
  test_thelen_curve();
  test_rational_curves_smooth();
  test_eccentric_plateau();
  test_constants();
  test_values();
  test_inverse();
  test_derivative();
  return co_test_report("test_force_velocity");
}
