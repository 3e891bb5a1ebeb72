/* test_fiber.c - the fiber-velocity solve of the musculotendon state (co_muscle.c): the solved
 * velocity balances the tendon force against the fiber force along the tendon, and the implicit
 * derivatives agree with central differences.  Only the muscle fields of co_model are set. */
#include <math.h>
#include <string.h>

#include "chainopt/co_model.h"
#include "co_leg_internal.h"
#include "co_test.h"

static co_model model; /* static: co_model is large */

static void setup(void) {
  memset(&model, 0, sizeof model);
  model.nact = 1;
  model.tendon_strain = 0.033;
  model.fiber_damping = 0.01;
  model.vmax = 10.0;
  model.pennation_max = acos(0.1);
  model.lm_min = 0.2;
  co_actuator *a = &model.act[0];
  a->f0 = 1500.0;
  a->lopt = 0.09;
  a->lts = 0.25;
  a->alpha0 = 0.3;
  a->nmem = 1;
}

/* F_T / F0 - (a f_L(lm) f_V(v) + f_PE(lm) + beta v) cos(alpha), the force balance along the
 * tendon (Zajac 1989; pennation at constant thickness l_M sin(alpha) = l_opt sin(alpha0)) */
static double balance(double a, double lm, double lmt, double ft, double v) {
  const co_actuator *ac = &model.act[0];
  const double lM = lm * ac->lopt, sa = ac->lopt * sin(ac->alpha0) / lM;
  const double ca = sqrt(1.0 - sa * sa);
  const double fT = co_tendon_force((lmt - lM * ca) / ac->lts, model.tendon_strain, NULL);
  CHECK_CLOSE(ft, ac->f0 * fT, 1e-9);
  const double fm = a * co_muscle_fl_active(lm, NULL) * co_muscle_fv(v, NULL) +
                    co_muscle_fl_passive(lm, NULL) + model.fiber_damping * v;
  return fT - fm * ca;
}

static void test_balance(void) {
  const double acts[] = {0.0, 0.05, 0.3, 0.7, 1.0};
  const double lms[] = {0.6, 0.85, 1.0, 1.15, 1.35};
  const double strains[] = {-0.5, 0.1, 0.4, 0.8, 1.1, 1.6}; /* tendon strain / strain at F0 */
  int n = 0;
  for (size_t i = 0; i < sizeof acts / sizeof acts[0]; i++)
    for (size_t j = 0; j < sizeof lms / sizeof lms[0]; j++)
      for (size_t k = 0; k < sizeof strains / sizeof strains[0]; k++) {
        const co_actuator *ac = &model.act[0];
        const double a = acts[i], lm = lms[j];
        const double lM = lm * ac->lopt, sa = ac->lopt * sin(ac->alpha0) / lM;
        const double lmt = lM * sqrt(1.0 - sa * sa) +
                           ac->lts * (1.0 + strains[k] * model.tendon_strain);
        double ft, v;
        co_muscle_force(&model, 0, a, lm, lmt, &ft, &v);
        CHECK(isfinite(v));
        CHECK_CLOSE(balance(a, lm, lmt, ft, v), 0.0, 1e-10);
        n++;
      }
  CHECK(n == 150);
}

static void test_derivatives(void) {
  const co_actuator *ac = &model.act[0];
  const double cases[][3] = {{0.4, 0.9, 0.33}, {0.8, 1.1, 0.345}, {0.1, 1.2, 0.36},
                             {0.95, 0.8, 0.32}}; /* inside (0, 1): a is clipped there */
  for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
    const double a = cases[c][0], lm = cases[c][1], lmt = cases[c][2];
    mus o, p, q;
    co_muscle_state(&model, ac, a, lm, lmt, NULL, &o);
    const double h = 1e-6;
    co_muscle_state(&model, ac, a + h, lm, lmt, NULL, &p);
    co_muscle_state(&model, ac, a - h, lm, lmt, NULL, &q);
    CHECK_CLOSE(o.dv_da, (p.v - q.v) / (2 * h), 1e-6 * (1.0 + fabs(o.dv_da)));
    co_muscle_state(&model, ac, a, lm + h, lmt, NULL, &p);
    co_muscle_state(&model, ac, a, lm - h, lmt, NULL, &q);
    CHECK_CLOSE(o.dv_dlm, (p.v - q.v) / (2 * h), 1e-6 * (1.0 + fabs(o.dv_dlm)));
    CHECK_CLOSE(o.dft_dlm, (p.ft - q.ft) / (2 * h), 1e-6 * (1.0 + fabs(o.dft_dlm)));
    co_muscle_state(&model, ac, a, lm, lmt + h, NULL, &p);
    co_muscle_state(&model, ac, a, lm, lmt - h, NULL, &q);
    CHECK_CLOSE(o.dv_dlmt, (p.v - q.v) / (2 * h), 1e-6 * (1.0 + fabs(o.dv_dlmt)));
    CHECK_CLOSE(o.dft_dlmt, (p.ft - q.ft) / (2 * h), 1e-6 * (1.0 + fabs(o.dft_dlmt)));
  }
}

static void test_equilibrium(void) {
  /* static equilibrium: the fiber velocity at the equilibrium fiber length is ~0 */
  for (double a = 0.1; a <= 1.0; a += 0.3) {
    const double lmt = 0.34;
    const double lm = co_muscle_equilibrium(&model, 0, a, lmt);
    double ft, v;
    co_muscle_force(&model, 0, a, lm, lmt, &ft, &v);
    CHECK_CLOSE(v, 0.0, 1e-9);
  }
}

/* The warm start (co_legin.wfib) changes only the iteration count: from the previous solution
 * of a neighbouring state, from a far one, or from a poisoned start (NaN, or a |w| >= 30 that
 * an out-of-model probe leaves) the solve reaches the cold solve's velocity; an out-of-model
 * state stores NaN so that the next solve starts cold. */
static void test_warm_start(void) {
  const co_actuator *ac = &model.act[0];
  const double cases[][3] = {{0.4, 0.9, 0.33}, {0.8, 1.1, 0.345}, {0.02, 1.2, 0.36},
                             {0.95, 0.8, 0.32}, {0.6, 1.0, 0.30}};
  const double starts[] = {NAN, 0.0, -3.0, 4.0, 29.0, -29.0, 1e7, -1e7};
  for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
    mus cold, warm;
    co_muscle_state(&model, ac, cases[c][0], cases[c][1], cases[c][2], NULL, &cold);
    for (size_t s = 0; s < sizeof starts / sizeof starts[0]; s++) {
      double w = starts[s];
      co_muscle_state(&model, ac, cases[c][0], cases[c][1], cases[c][2], &w, &warm);
      CHECK_CLOSE(warm.v, cold.v, 1e-11 * (1.0 + fabs(cold.v)));
      CHECK_CLOSE(warm.ft, cold.ft, 0.0);
      CHECK_CLOSE(warm.dv_dlm, cold.dv_dlm, 1e-9 * (1.0 + fabs(cold.dv_dlm)));
      CHECK(fabs(w) < 30.0); /* an ordinary state stores its solution */
    }
    /* a chain of neighbouring states, each starting from the last solution */
    double w = NAN;
    for (int k = 0; k < 20; k++) {
      const double lmt = cases[c][2] * (1.0 + 1e-3 * k);
      co_muscle_state(&model, ac, cases[c][0], cases[c][1], lmt, NULL, &cold);
      co_muscle_state(&model, ac, cases[c][0], cases[c][1], lmt, &w, &warm);
      CHECK_CLOSE(warm.v, cold.v, 1e-11 * (1.0 + fabs(cold.v)));
    }
  }
  /* a tendon stretched far outside the model: the stored start is NaN */
  double w = 0.0;
  mus o;
  co_muscle_state(&model, ac, 0.01, 1.0, 0.5 + 40 * ac->lts, &w, &o);
  CHECK(isnan(w));
}

/* Rigid tendon (co_muscle_force_rigid): the fiber follows the path, l_M cos(alpha) = l_MT - l_TS
 * at constant thickness, dl_M/dt = cos(alpha) dl_MT/dt; the force is the fiber's along the
 * tendon, F0 (a f_L f_V + f_PE + beta v) cos(alpha), and F0 cos(alpha0) isometric at l_opt. */
static void test_rigid(void) {
  const co_actuator *ac = &model.act[0];
  const double h = ac->lopt * sin(ac->alpha0);
  double ft, lm, v, dfa;
  co_muscle_force_rigid(&model, 0, 1.0, ac->lopt * cos(ac->alpha0) + ac->lts, 0.0, &ft, &lm, &v,
                        &dfa);
  CHECK_CLOSE(ft, ac->f0 * cos(ac->alpha0), 1e-9);
  CHECK_CLOSE(lm, 1.0, 1e-14);
  CHECK_CLOSE(dfa, ac->f0 * cos(ac->alpha0), 1e-9); /* f_L(1) f_V(0) = 1 */
  const double acts[] = {0.0, 0.3, 1.0}, xs[] = {0.05, 0.08, 0.11}, vmts[] = {-0.4, 0.0, 0.3};
  for (int i = 0; i < 3; i++)
    for (int j = 0; j < 3; j++)
      for (int k = 0; k < 3; k++) {
        const double a = acts[i], x = xs[j], vmt = vmts[k];
        co_muscle_force_rigid(&model, 0, a, ac->lts + x, vmt, &ft, &lm, &v, &dfa);
        const double lM = sqrt(x * x + h * h), ca = x / lM;
        CHECK_CLOSE(lm, lM / ac->lopt, 1e-14);
        CHECK_CLOSE(v, ca * vmt / (ac->lopt * model.vmax), 1e-14);
        const double fm = a * co_muscle_fl_active(lm, NULL) * co_muscle_fv(v, NULL) +
                          co_muscle_fl_passive(lm, NULL) + model.fiber_damping * v;
        CHECK_CLOSE(ft, ac->f0 * fm * ca, 1e-9);
        CHECK_CLOSE(dfa, ac->f0 * co_muscle_fl_active(lm, NULL) * co_muscle_fv(v, NULL) * ca,
                    1e-9);
      }
}

int main(void) {
  setup();
  test_balance();
  test_rigid();
  test_derivatives();
  test_equilibrium();
  test_warm_start();
  return co_test_report("test_fiber");
}
