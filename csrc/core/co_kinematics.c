/*
 * co_kinematics.c - loop closure of one leg with the crank prescribed: crank angle and foot
 * angle give the hip, knee and ankle angles, their rates and the accelerations at zero foot
 * acceleration; and the pose (segment rotations, knee and ankle) of given joint angles.
 *
 * Kinematics (derived; gait2392 joint definitions, model-data notes sec. 2-4): all vectors in the
 * pelvis frame with the hip centre as origin; R(x) is a rotation by x about z, W v = (-v_y, v_x).
 *   thigh:  points R(q0) p;  knee origin K = R(q0) o(q1), o = (tx, ty) knee splines of q1
 *   shank:  points K + R(q0 + q1) p;  ankle A = K + R(q0 + q1) a0
 *   foot:   points A + R(beta) p,  beta = q0 + q1 + q2 (sagittal ankle axis)
 * The pedal spindle S = A + R(beta) s_f lies on the crank circle: given theta and beta, A is
 * known, |w(q1)| = |A| with w = o + R(q1) a0 fixes the knee, the direction of A the hip.
 * Velocities from [G; 1 1 1] qd = [dS/dt; dbeta/dt] with G = dS/dq; accelerations
 * qdd = qdd0 + g beta_dd with g the column of the inverse for beta.
 */
#include <math.h>
#include <string.h>

#include "chainopt/co_model.h"
#include "co_leg_internal.h"
#include "co_util.h"

/* inverse of a 3x3 matrix; returns the determinant (0 on failure) */
static double inv3(const double B[3][3], double Bi[3][3]) {
  const double c00 = B[1][1] * B[2][2] - B[1][2] * B[2][1];
  const double c01 = B[1][2] * B[2][0] - B[1][0] * B[2][2];
  const double c02 = B[1][0] * B[2][1] - B[1][1] * B[2][0];
  const double det = B[0][0] * c00 + B[0][1] * c01 + B[0][2] * c02;
  if (!(fabs(det) > 1e-14)) return 0.0;
  const double id = 1.0 / det;
  Bi[0][0] = c00 * id;
  Bi[1][0] = c01 * id;
  Bi[2][0] = c02 * id;
  Bi[0][1] = (B[0][2] * B[2][1] - B[0][1] * B[2][2]) * id;
  Bi[1][1] = (B[0][0] * B[2][2] - B[0][2] * B[2][0]) * id;
  Bi[2][1] = (B[0][1] * B[2][0] - B[0][0] * B[2][1]) * id;
  Bi[0][2] = (B[0][1] * B[1][2] - B[0][2] * B[1][1]) * id;
  Bi[1][2] = (B[0][2] * B[1][0] - B[0][0] * B[1][2]) * id;
  Bi[2][2] = (B[0][0] * B[1][1] - B[0][1] * B[1][0]) * id;
  return det;
}

void co_knee_w(const co_model *m, double qk, double w[2], double dw[2], double o[2],
               double od[2], double odd[2]) {
  double dtx, dty, ddtx, ddty;
  o[0] = co_spline_eval(&m->spl[m->knee_tx], qk, &dtx, &ddtx);
  o[1] = co_spline_eval(&m->spl[m->knee_ty], qk, &dty, &ddty);
  od[0] = dtx;
  od[1] = dty;
  odd[0] = ddtx;
  odd[1] = ddty;
  const double c = cos(qk), s = sin(qk);
  double ra[2], pra[2];
  rot(c, s, m->ankle_in_tibia, ra);
  perp(ra, pra);
  w[0] = o[0] + ra[0];
  w[1] = o[1] + ra[1];
  dw[0] = od[0] + pra[0];
  dw[1] = od[1] + pra[1];
}

/* Solve |w(qk)| = r on [knee_lo, knee_hi] (|w| increases with qk there); 0 ok, 1 out of reach,
 * 2 folded.  Newton kept inside the bracket, from the secant of the bracket or, with a start
 * table kc (nk > 0), from the table's cubic Hermite interpolant in r; from the table a step
 * below 1e-10 ends the solve (Newton's next error is of the order of its square times
 * f''/f', below 1e-13 rad even near the straight knee where f' -> 0; tests/c/test_kinematics.c
 * measures the difference from the cold solve). */
static int solve_knee(const co_model *m, const co_legconst *kc, double r, double *qk_out) {
  double w[2], dw[2], o[2], od[2], odd[2];
  double lo = m->knee_lo, hi = m->knee_hi, x;
  const int table = kc && kc->nk > 1;
  if (table) {
    if (r < kc->r_lo) return 2;
    if (r > kc->r_hi) return 1;
    const double s = (r - kc->r_lo) / kc->dr;
    int j = (int)s;
    if (j > kc->nk - 2) j = kc->nk - 2;
    const double t = s - j, t2 = t * t, t3 = t2 * t;
    /* cubic Hermite basis (derived) */
    x = (2 * t3 - 3 * t2 + 1) * kc->kq[j] + (t3 - 2 * t2 + t) * kc->dr * kc->kdq[j] +
        (-2 * t3 + 3 * t2) * kc->kq[j + 1] + (t3 - t2) * kc->dr * kc->kdq[j + 1];
    if (!(x > lo && x < hi)) x = co_clip(x, lo + 1e-12, hi - 1e-12);
  } else {
    co_knee_w(m, lo, w, dw, o, od, odd);
    const double flo = w[0] * w[0] + w[1] * w[1] - r * r;
    co_knee_w(m, hi, w, dw, o, od, odd);
    const double fhi = w[0] * w[0] + w[1] * w[1] - r * r;
    if (flo > 0.0) return 2; /* hip too close to the pedal: the knee would flex past its limit */
    if (fhi < 0.0) return 1; /* hip too far: the leg cannot reach the pedal */
    x = lo + (hi - lo) * (-flo) / (fhi - flo);
  }
  for (int it = 0; it < 60; it++) {
    co_knee_w(m, x, w, dw, o, od, odd);
    const double f = w[0] * w[0] + w[1] * w[1] - r * r;
    const double df = 2.0 * (w[0] * dw[0] + w[1] * dw[1]);
    if (f < 0)
      lo = x;
    else
      hi = x;
    /* converged on a Newton step, before the bracket test: a step below rounding leaves xn on
     * the bracket's end and would otherwise fall back to halving */
    if (df > 0 && fabs(f / df) < (table ? 1e-10 : 1e-15)) {
      x -= f / df;
      break;
    }
    double xn = (df > 0) ? x - f / df : 0.5 * (lo + hi);
    if (!(xn > lo && xn < hi)) xn = 0.5 * (lo + hi);
    x = xn;
  }
  *qk_out = x;
  return 0;
}

void co_knee_table(const co_model *m, co_legconst *kc, int table) {
  kc->ct = cos(m->pelvis_tilt);
  kc->st = sin(m->pelvis_tilt);
  kc->nk = 0;
  if (!table) return;
  /* nodes uniform in r between the folded and the straight limits; the angle there by the cold
   * solve, and dqk/dr = r / (w . dw) from d|w|^2/dqk = 2 w . dw (derived) */
  double w[2], dw[2], o[2], od[2], odd[2];
  co_knee_w(m, m->knee_lo, w, dw, o, od, odd);
  const double rlo = hypot(w[0], w[1]);
  co_knee_w(m, m->knee_hi, w, dw, o, od, odd);
  const double rhi = hypot(w[0], w[1]);
  if (!(rhi > rlo)) return;
  const int n = CO_KNEE_NODES;
  kc->r_lo = rlo;
  kc->r_hi = rhi;
  kc->dr = (rhi - rlo) / (n - 1);
  for (int j = 0; j < n; j++) {
    const double r = j == n - 1 ? rhi : rlo + j * kc->dr;
    double q;
    if (solve_knee(m, NULL, r, &q)) {
      q = j == 0 ? m->knee_lo : m->knee_hi; /* the bracket's ends within rounding */
    }
    co_knee_w(m, q, w, dw, o, od, odd);
    const double wdw = w[0] * dw[0] + w[1] * dw[1];
    kc->kq[j] = q;
    kc->kdq[j] = wdw > 1e-9 * r ? r / wdw : 0.0;
  }
  /* a slope that the interpolant cannot follow (the straight knee, where dr/dqk -> 0): the
   * secant instead; the Newton steps after the start make the solution exact either way */
  for (int j = 0; j < n; j++) {
    const double sec = j < n - 1 ? (kc->kq[j + 1] - kc->kq[j]) / kc->dr
                                 : (kc->kq[j] - kc->kq[j - 1]) / kc->dr;
    if (kc->kdq[j] == 0.0 || fabs(kc->kdq[j]) > 10.0 * fabs(sec)) kc->kdq[j] = sec;
  }
  kc->nk = n;
}

int co_kinematics(const co_model *m, const co_legconst *kc, double theta, double omega,
                  double alpha, double beta, double beta_d, kin *k) {
  const double ct = kc ? kc->ct : cos(m->pelvis_tilt), st = kc ? kc->st : sin(m->pelvis_tilt);
  const double L = m->crank_length, sth = sin(theta), cth = cos(theta);
  /* spindle in the world (crank angle clockwise from up), then in the pelvis frame */
  const double Sw[2] = {L * sth - m->hip_world[0], L * cth - m->hip_world[1]};
  const double Sdw[2] = {L * omega * cth, -L * omega * sth};
  const double Sddw[2] = {L * (alpha * cth - omega * omega * sth),
                          L * (-alpha * sth - omega * omega * cth)};
  rot(ct, -st, Sw, k->S);
  rot(ct, -st, Sdw, k->Sd);
  rot(ct, -st, Sddw, k->Sdd);
  const double gw[2] = {0.0, -m->gravity};
  rot(ct, -st, gw, k->grav);
  /* ankle from the foot angle */
  k->c3 = cos(beta);
  k->s3 = sin(beta);
  const double sf[2] = {m->calcn_in_talus[0] + m->spindle_in_calcn[0],
                        m->calcn_in_talus[1] + m->spindle_in_calcn[1]};
  double rsf[2];
  rot(k->c3, k->s3, sf, rsf);
  k->A[0] = k->S[0] - rsf[0];
  k->A[1] = k->S[1] - rsf[1];
  /* knee and hip by loop closure */
  const double rA = hypot(k->A[0], k->A[1]);
  double qk;
  const int sk = solve_knee(m, kc, rA, &qk);
  if (sk) return sk;
  double w[2], dw[2];
  co_knee_w(m, qk, w, dw, k->o, k->od, k->odd);
  const double qh = atan2(k->A[1], k->A[0]) - atan2(w[1], w[0]);
  k->q[0] = qh;
  k->q[1] = qk;
  k->q[2] = beta - qh - qk;
  k->c1 = cos(qh);
  k->s1 = sin(qh);
  k->c2 = cos(qh + qk);
  k->s2 = sin(qh + qk);
  rot(k->c1, k->s1, k->o, k->K);
  /* G = dS/dq */
  double t[2], Rod[2];
  rot(k->c1, k->s1, k->od, Rod);
  perp(k->S, t);
  k->G[0][0] = t[0];
  k->G[1][0] = t[1];
  const double SK[2] = {k->S[0] - k->K[0], k->S[1] - k->K[1]};
  perp(SK, t);
  k->G[0][1] = Rod[0] + t[0];
  k->G[1][1] = Rod[1] + t[1];
  const double SA[2] = {k->S[0] - k->A[0], k->S[1] - k->A[1]};
  perp(SA, t);
  k->G[0][2] = t[0];
  k->G[1][2] = t[1];
  const double B[3][3] = {{k->G[0][0], k->G[0][1], k->G[0][2]},
                          {k->G[1][0], k->G[1][1], k->G[1][2]},
                          {1.0, 1.0, 1.0}};
  double Bi[3][3];
  if (inv3(B, Bi) == 0.0) return 3; /* singular pose */
  for (int i = 0; i < 3; i++) {
    k->qd[i] = Bi[i][0] * k->Sd[0] + Bi[i][1] * k->Sd[1] + Bi[i][2] * beta_d;
    k->g[i] = Bi[i][2];
  }
  k->w1 = k->qd[0];
  k->qk_d = k->qd[1];
  k->w2 = k->qd[0] + k->qd[1];
  k->w3 = beta_d;
  /* accelerations at qdd = 0 (centripetal and Coriolis terms) */
  double pRod[2], Rodd[2];
  perp(Rod, pRod);
  rot(k->c1, k->s1, k->odd, Rodd);
  for (int i = 0; i < 2; i++) {
    k->Kdd0[i] = -k->w1 * k->w1 * k->K[i] + 2.0 * k->w1 * k->qk_d * pRod[i] +
                 Rodd[i] * k->qk_d * k->qk_d;
    k->Add0[i] = k->Kdd0[i] - k->w2 * k->w2 * (k->A[i] - k->K[i]);
  }
  double Sdd0[2];
  for (int i = 0; i < 2; i++) Sdd0[i] = k->Add0[i] - k->w3 * k->w3 * (k->S[i] - k->A[i]);
  const double rhs0 = k->Sdd[0] - Sdd0[0], rhs1 = k->Sdd[1] - Sdd0[1];
  for (int i = 0; i < 3; i++) k->qdd0[i] = Bi[i][0] * rhs0 + Bi[i][1] * rhs1;
  return 0;
}

int co_leg_kinematics(const co_model *m, double theta, double omega, double beta, double beta_d,
                      double q[3], double qd[3]) {
  kin k;
  if (co_kinematics(m, NULL, theta, omega, 0.0, beta, beta_d, &k)) return 1;
  for (int i = 0; i < 3; i++) {
    if (q) q[i] = k.q[i];
    if (qd) qd[i] = k.qd[i];
  }
  return 0;
}

/* the pose at joint angles q (forward kinematics of the open chain) */
void co_pose_from_q(const co_model *m, const double q[3], pose *P) {
  double w[2], dw[2], odd[2];
  for (int i = 0; i < 3; i++) P->q[i] = q[i];
  co_knee_w(m, q[1], w, dw, P->o, P->od, odd);
  P->c1 = cos(q[0]);
  P->s1 = sin(q[0]);
  P->c2 = cos(q[0] + q[1]);
  P->s2 = sin(q[0] + q[1]);
  P->c3 = cos(q[0] + q[1] + q[2]);
  P->s3 = sin(q[0] + q[1] + q[2]);
  rot(P->c1, P->s1, P->o, P->K);
  double ra[2];
  rot(P->c2, P->s2, m->ankle_in_tibia, ra);
  P->A[0] = P->K[0] + ra[0];
  P->A[1] = P->K[1] + ra[1];
}

/* the pose of a solved chain (the muscle paths read only these) */
void co_pose_from_kin(const kin *k, pose *P) {
  memcpy(P->q, k->q, sizeof k->q);
  P->c1 = k->c1;
  P->s1 = k->s1;
  P->c2 = k->c2;
  P->s2 = k->s2;
  P->c3 = k->c3;
  P->s3 = k->s3;
  memcpy(P->o, k->o, sizeof k->o);
  memcpy(P->od, k->od, sizeof k->od);
  memcpy(P->K, k->K, sizeof k->K);
  memcpy(P->A, k->A, sizeof k->A);
}

/* pelvis-frame point (hip origin) -> world frame (crank centre origin): the inverse of the
 * transform of co_kinematics, S = R(-tilt) (S_world - hip_world) */
void co_pelvis_to_world(const co_model *m, const double p[2], double w[2]) {
  double r[2];
  rot(cos(m->pelvis_tilt), sin(m->pelvis_tilt), p, r);
  w[0] = m->hip_world[0] + r[0];
  w[1] = m->hip_world[1] + r[1];
}

void co_leg_points(const co_model *m, const double q[3], double pts[CO_LEG_NPOINTS][2]) {
  pose P;
  co_pose_from_q(m, q, &P);
  double c[2], s[2];
  rot(P.c3, P.s3, m->calcn_in_talus, c); /* the foot frame is rotated by q0 + q1 + q2 */
  const double sf[2] = {m->calcn_in_talus[0] + m->spindle_in_calcn[0],
                        m->calcn_in_talus[1] + m->spindle_in_calcn[1]};
  rot(P.c3, P.s3, sf, s);
  const double loc[CO_LEG_NPOINTS][2] = {{0.0, 0.0},
                                         {P.K[0], P.K[1]},
                                         {P.A[0], P.A[1]},
                                         {P.A[0] + c[0], P.A[1] + c[1]},
                                         {P.A[0] + s[0], P.A[1] + s[1]},
                                         {-m->hip[0], -m->hip[1]}};
  for (int i = 0; i < CO_LEG_NPOINTS; i++) co_pelvis_to_world(m, loc[i], pts[i]);
}
