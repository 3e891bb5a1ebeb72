/* test_musclepath.c - musculotendon path lengths and moment arms (co_musclepath.c) of two-point
 * straight paths, against the hand-computed distance and central differences of the length. */
#include <math.h>
#include <string.h>

#include "chainopt/co_model.h"
#include "co_test.h"

static co_model model; /* static: co_model is large */

static void setup(void) {
  memset(&model, 0, sizeof model);
  const double x[3] = {-2.4, -1.2, 0.0};
  const double tx[3] = {-0.004, -0.0025, 0.0}, ty[3] = {-0.40, -0.396, -0.39};
  CHECK(co_spline_init(&model.spl[0], 3, x, tx, NULL, 0) == CO_OK);
  CHECK(co_spline_init(&model.spl[1], 3, x, ty, NULL, 0) == CO_OK);
  model.nspl = 2;
  model.knee_tx = 0;
  model.knee_ty = 1;
  model.ankle_in_tibia[1] = -0.43;
  model.hip[0] = -0.07;
  model.hip[1] = -0.066;
  model.hip[2] = 0.083;
  /* path 0: pelvis -> femur (crosses the hip); path 1: pelvis -> tibia (hip and knee) */
  const co_pathpt p0 = {CO_BODY_PELVIS, CO_PT_FIXED, {-0.12, 0.09, 0.07}, 0, 0, 0, 0, 0,
                        {-1, -1, -1}};
  const co_pathpt p1 = {CO_BODY_FEMUR, CO_PT_FIXED, {0.01, -0.17, 0.02}, 0, 0, 0, 0, 0,
                        {-1, -1, -1}};
  const co_pathpt p2 = {CO_BODY_TIBIA, CO_PT_FIXED, {0.03, -0.05, -0.01}, 0, 0, 0, 0, 0,
                        {-1, -1, -1}};
  model.npath = 2;
  model.path[0].npts = 2;
  model.path[0].pt[0] = p0;
  model.path[0].pt[1] = p1;
  model.path[1].npts = 2;
  model.path[1].pt[0] = p0;
  model.path[1].pt[1] = p2;
  /* actuator 0: both paths, weights 0.3 and 0.7 */
  model.nact = 1;
  model.act[0].nmem = 2;
  model.act[0].mem[0] = 0;
  model.act[0].mem[1] = 1;
  model.act[0].w[0] = 0.3;
  model.act[0].w[1] = 0.7;
}

static void rotate(double ang, const double p[2], double out[2]) {
  out[0] = cos(ang) * p[0] - sin(ang) * p[1];
  out[1] = sin(ang) * p[0] + cos(ang) * p[1];
}

/* the distance between the pelvis point and the femur (or tibia) point, hip-centred pelvis
 * frame: femur points R(q0) p, tibia points R(q0) o(q1) + R(q0 + q1) p (co_kinematics.c) */
static double distance(int tibia, const double q[3]) {
  const co_pathpt *a = &model.path[0].pt[0], *b = &model.path[tibia].pt[1];
  const double A[3] = {a->pos[0] - model.hip[0], a->pos[1] - model.hip[1], a->pos[2]};
  double B[3], r[2];
  rotate(q[0] + (tibia ? q[1] : 0.0), b->pos, r);
  B[0] = r[0];
  B[1] = r[1];
  if (tibia) {
    const double o[2] = {co_spline_eval(&model.spl[0], q[1], NULL, NULL),
                         co_spline_eval(&model.spl[1], q[1], NULL, NULL)};
    double K[2];
    rotate(q[0], o, K);
    B[0] += K[0];
    B[1] += K[1];
  }
  B[2] = model.hip[2] + b->pos[2];
  return sqrt((B[0] - A[0]) * (B[0] - A[0]) + (B[1] - A[1]) * (B[1] - A[1]) +
              (B[2] - A[2]) * (B[2] - A[2]));
}

static void test_lengths_and_arms(void) {
  const double qs[][3] = {{0.0, 0.0, 0.0}, {0.6, -0.4, 0.1}, {1.1, -1.7, -0.3}, {-0.2, -0.9, 0.2}};
  for (size_t c = 0; c < sizeof qs / sizeof qs[0]; c++) {
    const double *q = qs[c];
    double arm0[3], arm1[3], arma[3];
    const double L0 = co_path_length(&model, 0, q, arm0);
    const double L1 = co_path_length(&model, 1, q, arm1);
    CHECK_CLOSE(L0, distance(0, q), 1e-15);
    CHECK_CLOSE(L1, distance(1, q), 1e-15);
    /* moment arm = -dL/dq; the femur path does not cross the knee or ankle, neither the ankle */
    const double h = 1e-6;
    for (int j = 0; j < 3; j++) {
      double qp[3] = {q[0], q[1], q[2]}, qm[3] = {q[0], q[1], q[2]};
      qp[j] += h;
      qm[j] -= h;
      CHECK_CLOSE(arm0[j], -(distance(0, qp) - distance(0, qm)) / (2 * h), 1e-9);
      CHECK_CLOSE(arm1[j], -(distance(1, qp) - distance(1, qm)) / (2 * h), 1e-9);
      CHECK_CLOSE(arm0[j],
                  -(co_path_length(&model, 0, qp, NULL) - co_path_length(&model, 0, qm, NULL)) /
                      (2 * h),
                  1e-9);
    }
    CHECK_CLOSE(arm0[1], 0.0, 0.0);
    CHECK_CLOSE(arm0[2], 0.0, 0.0);
    CHECK_CLOSE(arm1[2], 0.0, 0.0);
    /* an actuator's length and arms are its members' weighted sums */
    const double La = co_actuator_length(&model, 0, q, arma);
    CHECK_CLOSE(La, 0.3 * L0 + 0.7 * L1, 1e-15);
    for (int j = 0; j < 3; j++) CHECK_CLOSE(arma[j], 0.3 * arm0[j] + 0.7 * arm1[j], 1e-15);
  }
}

int main(void) {
  setup();
  test_lengths_and_arms();
  return co_test_report("test_musclepath");
}
