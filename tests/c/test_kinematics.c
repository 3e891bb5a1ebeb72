/* test_kinematics.c - the loop closure of one leg (co_kinematics.c) on a small hand-built leg:
 * the pedal spindle of the solved pose lies on the crank circle, the foot has the asked angle,
 * and the joint rates agree with central differences of the angles along the crank motion. */
#include <math.h>
#include <string.h>

#include "chainopt/co_model.h"
#include "co_leg_internal.h"
#include "co_test.h"

#define CO_TEST_PI 3.14159265358979323846

static co_model model; /* static: co_model is large */

/* only the fields the loop closure reads */
static void setup(void) {
  memset(&model, 0, sizeof model);
  const double x[3] = {-2.4, -1.2, 0.0};
  const double tx[3] = {-0.004, -0.0025, 0.0}, ty[3] = {-0.40, -0.396, -0.39};
  CHECK(co_spline_init(&model.spl[0], 3, x, tx, NULL, 0) == CO_OK);
  CHECK(co_spline_init(&model.spl[1], 3, x, ty, NULL, 0) == CO_OK);
  model.nspl = 2;
  model.knee_tx = 0;
  model.knee_ty = 1;
  model.ankle_in_tibia[0] = 0.0;
  model.ankle_in_tibia[1] = -0.43;
  model.calcn_in_talus[0] = -0.05;
  model.calcn_in_talus[1] = -0.04;
  model.spindle_in_calcn[0] = 0.12;
  model.spindle_in_calcn[1] = -0.02;
  model.knee_lo = -2.4;
  model.knee_hi = 0.0;
  model.hip_world[0] = -0.15;
  model.hip_world[1] = 0.60;
  model.pelvis_tilt = -0.2;
  model.crank_length = 0.17;
  model.gravity = 9.81;
}

static void rotate(double ang, const double p[2], double out[2]) {
  out[0] = cos(ang) * p[0] - sin(ang) * p[1];
  out[1] = sin(ang) * p[0] + cos(ang) * p[1];
}

/* the spindle in the world from the joint angles, by the chain of co_kinematics.c's header:
 * K = R(q0) o(q1), A = K + R(q0 + q1) a0, S = A + R(q0 + q1 + q2) s_f, then pelvis to world */
static void spindle_world(const double q[3], double Sw[2]) {
  const double o[2] = {co_spline_eval(&model.spl[0], q[1], NULL, NULL),
                       co_spline_eval(&model.spl[1], q[1], NULL, NULL)};
  const double sf[2] = {model.calcn_in_talus[0] + model.spindle_in_calcn[0],
                        model.calcn_in_talus[1] + model.spindle_in_calcn[1]};
  double K[2], a[2], s[2], S[2];
  rotate(q[0], o, K);
  rotate(q[0] + q[1], model.ankle_in_tibia, a);
  rotate(q[0] + q[1] + q[2], sf, s);
  S[0] = K[0] + a[0] + s[0];
  S[1] = K[1] + a[1] + s[1];
  rotate(model.pelvis_tilt, S, Sw);
  Sw[0] += model.hip_world[0];
  Sw[1] += model.hip_world[1];
}

static void test_closure(void) {
  int n = 0;
  for (int it = 0; it < 24; it++) {
    for (int ib = 0; ib < 3; ib++) {
      const double th = it * CO_TEST_PI / 12, beta = -0.2 + 0.3 * ib;
      double q[3], qd[3];
      CHECK(co_leg_kinematics(&model, th, 9.0, beta, 0.0, q, qd) == 0);
      double Sw[2];
      spindle_world(q, Sw);
      /* crank angle clockwise from up (drive-side view) */
      CHECK_CLOSE(Sw[0], model.crank_length * sin(th), 1e-12);
      CHECK_CLOSE(Sw[1], model.crank_length * cos(th), 1e-12);
      CHECK_CLOSE(q[0] + q[1] + q[2], beta, 1e-14);
      CHECK(q[1] >= model.knee_lo && q[1] <= model.knee_hi);
      n++;
    }
  }
  CHECK(n == 72);
  /* out of reach: the hip far above the crank */
  model.hip_world[1] = 2.0;
  double q[3];
  CHECK(co_leg_kinematics(&model, 0.0, 9.0, 0.0, 0.0, q, NULL) != 0);
  model.hip_world[1] = 0.60;
}

static void test_rates(void) {
  const double omega = 9.4, beta_d = -1.3, h = 1e-6;
  for (double th = 0.1; th < 2 * CO_TEST_PI; th += 0.5) {
    const double beta = 0.1 + 0.2 * sin(th);
    double q[3], qd[3], qp[3], qm[3], qb[3], qc[3];
    CHECK(co_leg_kinematics(&model, th, omega, beta, beta_d, q, qd) == 0);
    co_leg_kinematics(&model, th + h, omega, beta, beta_d, qp, NULL);
    co_leg_kinematics(&model, th - h, omega, beta, beta_d, qm, NULL);
    co_leg_kinematics(&model, th, omega, beta + h, beta_d, qb, NULL);
    co_leg_kinematics(&model, th, omega, beta - h, beta_d, qc, NULL);
    for (int j = 0; j < 3; j++) {
      const double dth = (qp[j] - qm[j]) / (2 * h), dbeta = (qb[j] - qc[j]) / (2 * h);
      CHECK_CLOSE(qd[j], dth * omega + dbeta * beta_d, 1e-7 * (1.0 + fabs(qd[j])));
    }
    /* the admissible direction g = dq/dbeta at fixed crank, and qdd0: the accelerations at zero
     * foot acceleration, from the rates along a motion at constant omega and beta_d */
    kin k, kp, km;
    CHECK(co_kinematics(&model, NULL, th, omega, 0.0, beta, beta_d, &k) == 0);
    for (int j = 0; j < 3; j++) CHECK_CLOSE(k.g[j], (qb[j] - qc[j]) / (2 * h), 1e-7);
    const double dt = 1e-6;
    co_kinematics(&model, NULL, th + omega * dt, omega, 0.0, beta + beta_d * dt, beta_d, &kp);
    co_kinematics(&model, NULL, th - omega * dt, omega, 0.0, beta - beta_d * dt, beta_d, &km);
    for (int j = 0; j < 3; j++)
      CHECK_CLOSE(k.qdd0[j], (kp.qd[j] - km.qd[j]) / (2 * dt), 1e-5 * (1.0 + fabs(k.qdd0[j])));
  }
}

/* co_leg_points: the drawn leg is the solved chain -- the hip at the seat, the spindle on the
 * crank circle (the chain of spindle_world above), the shank and foot rigid, the pelvis origin
 * at -hip of the pelvis frame */
static void test_points(void) {
  model.hip[0] = -0.07;
  model.hip[1] = -0.066;
  const double sf[2] = {model.calcn_in_talus[0] + model.spindle_in_calcn[0],
                        model.calcn_in_talus[1] + model.spindle_in_calcn[1]};
  for (int it = 0; it < 12; it++) {
    const double th = it * CO_TEST_PI / 6, beta = 0.1 * it - 0.5;
    double q[3], P[CO_LEG_NPOINTS][2], Sw[2];
    CHECK(co_leg_kinematics(&model, th, 9.0, beta, 0.0, q, NULL) == 0);
    co_leg_points(&model, q, P);
    spindle_world(q, Sw);
    CHECK_CLOSE(P[0][0], model.hip_world[0], 1e-15);
    CHECK_CLOSE(P[0][1], model.hip_world[1], 1e-15);
    CHECK_CLOSE(P[4][0], model.crank_length * sin(th), 1e-12);
    CHECK_CLOSE(P[4][1], model.crank_length * cos(th), 1e-12);
    CHECK_CLOSE(P[4][0], Sw[0], 1e-14);
    CHECK_CLOSE(P[4][1], Sw[1], 1e-14);
    CHECK_CLOSE(hypot(P[2][0] - P[1][0], P[2][1] - P[1][1]),
                hypot(model.ankle_in_tibia[0], model.ankle_in_tibia[1]), 1e-14);
    CHECK_CLOSE(hypot(P[4][0] - P[2][0], P[4][1] - P[2][1]), hypot(sf[0], sf[1]), 1e-14);
    CHECK_CLOSE(hypot(P[3][0] - P[2][0], P[3][1] - P[2][1]),
                hypot(model.calcn_in_talus[0], model.calcn_in_talus[1]), 1e-14);
    CHECK_CLOSE(hypot(P[5][0] - P[0][0], P[5][1] - P[0][1]), hypot(model.hip[0], model.hip[1]),
                1e-14);
  }
  model.hip[0] = model.hip[1] = 0.0;
}

/* The knee angle's start table (co_knee_table, co_legconst.kq): the loop closure started from
 * it gives the cold solve's pose, over the crank circle and a band of foot angles, to 1e-13
 * rad (measured: 8.9e-16); the table's own interpolant is within 1e-5 rad of the solution
 * between its nodes short of the straight knee (measured: below 1e-7 over the first 54 of its
 * 64 intervals, growing to 3.6e-6 at the 60th as dqk/dr grows; the Newton steps after it make
 * the rest); the domain limits are the cold solve's. */
static void test_knee_table(void) {
  co_legconst kc;
  co_legconst_init(&model, &kc, 1);
  CHECK(kc.nk == CO_KNEE_NODES);
  CHECK(kc.r_hi > kc.r_lo);
  double worst = 0.0;
  int n = 0;
  for (int it = 0; it < 72; it++) {
    for (int ib = 0; ib < 9; ib++) {
      const double th = it * CO_TEST_PI / 36, beta = -0.6 + 0.15 * ib;
      kin a, b;
      const int sa = co_kinematics(&model, NULL, th, 9.0, 2.0, beta, -1.0, &a);
      const int sb = co_kinematics(&model, &kc, th, 9.0, 2.0, beta, -1.0, &b);
      CHECK(sa == sb);
      if (sa) continue;
      n++;
      for (int j = 0; j < 3; j++) {
        CHECK_CLOSE(b.q[j], a.q[j], 1e-13);
        CHECK_CLOSE(b.qd[j], a.qd[j], 1e-11 * (1.0 + fabs(a.qd[j])));
        CHECK_CLOSE(b.qdd0[j], a.qdd0[j], 1e-10 * (1.0 + fabs(a.qdd0[j])));
      }
      if (fabs(a.q[1] - b.q[1]) > worst) worst = fabs(a.q[1] - b.q[1]);
    }
  }
  CHECK(n > 300);
  /* the interpolant alone, between the nodes, away from the straight knee */
  for (int j = 0; j + 1 < kc.nk - 4; j++) {
    const double r = kc.r_lo + (j + 0.5) * kc.dr;
    double w[2], dw[2], o[2], od[2], odd[2];
    const double t = 0.5, t2 = t * t, t3 = t2 * t;
    const double x = (2 * t3 - 3 * t2 + 1) * kc.kq[j] + (t3 - 2 * t2 + t) * kc.dr * kc.kdq[j] +
                     (-2 * t3 + 3 * t2) * kc.kq[j + 1] + (t3 - t2) * kc.dr * kc.kdq[j + 1];
    co_knee_w(&model, x, w, dw, o, od, odd);
    /* |r(x) - r| / (dr/dqk) is the angle error to first order */
    const double wdw = w[0] * dw[0] + w[1] * dw[1];
    const double err = fabs(hypot(w[0], w[1]) - r) * hypot(w[0], w[1]) / wdw;
    CHECK(err < 1e-5);
  }
  printf("knee table: %d poses, largest knee-angle difference %.2e rad\n", n, worst);
}

int main(void) {
  setup();
  test_closure();
  test_rates();
  test_points();
  test_knee_table();
  return co_test_report("test_kinematics");
}
