/*
 * co_leg.c - one leg of the planar rider: loop-closure kinematics with the crank prescribed,
 * musculotendon paths (gait2392 points, straight segments, sagittal wrap cylinders), Hill
 * muscles, passive joint moments and the equation of motion of the free coordinate beta.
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
 * Equation of motion by virtual power along the admissible direction g (Kane's method):
 *   beta_dd * g'Mg = Q.g - sum_i [m_i (J_i qdd0 + c0_i - grav) . J_i g + I_i (j_i.qdd0)(j_i.g)]
 * and the pedal reaction from G' lambda = M qdd + bias - Q.
 */
#include <math.h>
#include <string.h>

#include "chainopt/co_model.h"
#include "co_util.h"

typedef struct kin {
  double q[3], qd[3], qdd0[3], g[3];
  double c1, s1, c2, s2, c3, s3; /* rotations of thigh, shank, foot */
  double o[2], od[2], odd[2];    /* knee translation and d/dq1, d2/dq1^2 */
  double K[2], A[2], S[2];       /* knee origin, ankle, spindle */
  double Sd[2], Sdd[2];          /* spindle velocity and acceleration (prescribed) */
  double Kdd0[2], Add0[2];       /* accelerations with qdd = 0 */
  double w1, w2, w3, qk_d;       /* segment angular velocities, knee rate */
  double G[2][3];                /* dS/dq */
  double grav[2];                /* gravity in the pelvis frame */
} kin;

static inline void rot(double c, double s, const double p[2], double out[2]) {
  const double x = c * p[0] - s * p[1], y = s * p[0] + c * p[1];
  out[0] = x;
  out[1] = y;
}
static inline void perp(const double p[2], double out[2]) {
  const double x = -p[1], y = p[0];
  out[0] = x;
  out[1] = y;
}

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

static void knee_w(const co_model *m, double qk, double w[2], double dw[2], double o[2],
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

/* Solve |w(qk)| = r on [knee_lo, knee_hi] (|w| increases with qk there); 0 ok, 1 out of reach. */
static int solve_knee(const co_model *m, double r, double *qk_out) {
  double w[2], dw[2], o[2], od[2], odd[2];
  double lo = m->knee_lo, hi = m->knee_hi;
  knee_w(m, lo, w, dw, o, od, odd);
  const double flo = w[0] * w[0] + w[1] * w[1] - r * r;
  knee_w(m, hi, w, dw, o, od, odd);
  const double fhi = w[0] * w[0] + w[1] * w[1] - r * r;
  if (flo > 0.0) return 2; /* hip too close to the pedal: the knee would flex past its limit */
  if (fhi < 0.0) return 1; /* hip too far: the leg cannot reach the pedal */
  double x = lo + (hi - lo) * (-flo) / (fhi - flo);
  for (int it = 0; it < 60; it++) {
    knee_w(m, x, w, dw, o, od, odd);
    const double f = w[0] * w[0] + w[1] * w[1] - r * r;
    const double df = 2.0 * (w[0] * dw[0] + w[1] * dw[1]);
    if (f < 0)
      lo = x;
    else
      hi = x;
    double xn = (df > 0) ? x - f / df : 0.5 * (lo + hi);
    if (!(xn > lo && xn < hi)) xn = 0.5 * (lo + hi);
    if (fabs(xn - x) < 1e-15) {
      x = xn;
      break;
    }
    x = xn;
  }
  *qk_out = x;
  return 0;
}

static int kinematics(const co_model *m, double theta, double omega, double alpha, double beta,
                      double beta_d, kin *k) {
  const double ct = cos(m->pelvis_tilt), st = sin(m->pelvis_tilt);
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
  const int sk = solve_knee(m, rA, &qk);
  if (sk) return sk;
  double w[2], dw[2];
  knee_w(m, qk, w, dw, k->o, k->od, k->odd);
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
  if (kinematics(m, theta, omega, 0.0, beta, beta_d, &k)) return 1;
  for (int i = 0; i < 3; i++) {
    if (q) q[i] = k.q[i];
    if (qd) qd[i] = k.qd[i];
  }
  return 0;
}

/* ---------------------------------------------------------------------------------------------
 * Path geometry (model-data notes sec. 2.5): straight segments between the active points,
 * L = sum |p_{k+1} - p_k|, moment arm = -dL/dq.  Point positions as functions of q only.
 * ------------------------------------------------------------------------------------------- */
typedef struct pose {
  double q[3];
  double c1, s1, c2, s2, c3, s3;
  double o[2], od[2];
  double K[2], A[2];
} pose;

static void pose_from_q(const co_model *m, const double q[3], pose *P) {
  double w[2], dw[2], odd[2];
  for (int i = 0; i < 3; i++) P->q[i] = q[i];
  knee_w(m, q[1], w, dw, P->o, P->od, odd);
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

/* position (pelvis frame, hip origin in x-y, pelvis z) and dX/dq (x-y) of a path point */
static void point_pos(const co_model *m, const pose *P, const co_pathpt *pt, double X[3],
                      double dX[3][2]) {
  double p[3] = {pt->pos[0], pt->pos[1], pt->pos[2]};
  double dp[2] = {0.0, 0.0}; /* d p / d q[coord] of a moving point */
  if (pt->kind == CO_PT_MOVING) {
    const double qc = P->q[pt->coord];
    const double qe = co_clip(qc, pt->clamp_lo, pt->clamp_hi);
    const int inside = (qc > pt->clamp_lo && qc < pt->clamp_hi);
    for (int i = 0; i < 3; i++) {
      if (pt->spl[i] >= 0) {
        double d1;
        p[i] = co_spline_eval(&m->spl[pt->spl[i]], qe, &d1, NULL);
        if (i < 2) dp[i] = inside ? d1 : 0.0;
      }
    }
  }
  memset(dX, 0, sizeof(double) * 6);
  double t[2], r[2];
  switch (pt->body) {
    case CO_BODY_PELVIS:
      X[0] = p[0] - m->hip[0];
      X[1] = p[1] - m->hip[1];
      X[2] = p[2];
      return;
    case CO_BODY_FEMUR:
      rot(P->c1, P->s1, p, X);
      X[2] = m->hip[2] + p[2];
      perp(X, t);
      dX[0][0] = t[0];
      dX[0][1] = t[1];
      return;
    case CO_BODY_TIBIA: {
      rot(P->c2, P->s2, p, r);
      X[0] = P->K[0] + r[0];
      X[1] = P->K[1] + r[1];
      X[2] = m->hip[2] + p[2];
      perp(X, t);
      dX[0][0] = t[0];
      dX[0][1] = t[1];
      double Rod[2], XK[2] = {r[0], r[1]}, pXK[2], Rdp[2];
      rot(P->c1, P->s1, P->od, Rod);
      perp(XK, pXK);
      rot(P->c2, P->s2, dp, Rdp);
      dX[1][0] = Rod[0] + pXK[0] + (pt->coord == 1 ? Rdp[0] : 0.0);
      dX[1][1] = Rod[1] + pXK[1] + (pt->coord == 1 ? Rdp[1] : 0.0);
      if (pt->kind == CO_PT_MOVING && pt->coord == 0) {
        dX[0][0] += Rdp[0];
        dX[0][1] += Rdp[1];
      }
      return;
    }
    case CO_BODY_FOOT:
    default: {
      const double pc[2] = {m->calcn_in_talus[0] + p[0], m->calcn_in_talus[1] + p[1]};
      rot(P->c3, P->s3, pc, r);
      X[0] = P->A[0] + r[0];
      X[1] = P->A[1] + r[1];
      X[2] = m->hip[2] + m->calcn_in_talus[2] + p[2];
      perp(X, t);
      dX[0][0] = t[0];
      dX[0][1] = t[1];
      double Rod[2], XK[2] = {X[0] - P->K[0], X[1] - P->K[1]}, pXK[2], pr[2];
      rot(P->c1, P->s1, P->od, Rod);
      perp(XK, pXK);
      dX[1][0] = Rod[0] + pXK[0];
      dX[1][1] = Rod[1] + pXK[1];
      perp(r, pr);
      dX[2][0] = pr[0];
      dX[2][1] = pr[1];
      return;
    }
  }
}

/* Straight 3D segment X1 -> X2: length and dlength/dq. */
static double seg_straight(const double X1[3], double d1[3][2], const double X2[3],
                           double d2[3][2], double dl[3]) {
  const double e[3] = {X2[0] - X1[0], X2[1] - X1[1], X2[2] - X1[2]};
  const double len = sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
  const double il = len > 0 ? 1.0 / len : 0.0;
  for (int j = 0; j < 3; j++)
    dl[j] = il * (e[0] * (d2[j][0] - d1[j][0]) + e[1] * (d2[j][1] - d1[j][1]));
  return len;
}

/* Wrap over a sagittal cylinder (centre C, radius R, side s) of the segment P (pelvis, fixed)
 * -> Q (femur): tangent points T1 at angle(P-C) + s acos(R/|P-C|), T2 at angle(Q-C) - s
 * acos(R/|Q-C|), arc Delta = s (angle T2 - angle T1) in (-pi, pi]; wrapped when Delta > 0 with
 * L_xy = sqrt(|P-C|^2 - R^2) + R Delta + sqrt(|Q-C|^2 - R^2) and L = sqrt(L_xy^2 + dz^2), the
 * unrolled geodesic (derived).  dL_xy/dQ = unit(Q - T2) by the envelope theorem.  Returns -1
 * when not wrapped. */
static double seg_wrap(const co_model *m, const co_path *pa, const double X1[3],
                       const double X2[3], double d2[3][2], double dl[3]) {
  const double R = pa->wrap_r;
  /* points are hip-relative; the cylinder centre is given in the pelvis frame */
  const double C[2] = {pa->wrap_c[0] - m->hip[0], pa->wrap_c[1] - m->hip[1]};
  const double p[2] = {X1[0] - C[0], X1[1] - C[1]};
  const double q[2] = {X2[0] - C[0], X2[1] - C[1]};
  const double dp = hypot(p[0], p[1]), dq = hypot(q[0], q[1]);
  if (!(dp > R && dq > R)) return -1.0;
  const double s = (double)pa->wrap_side;
  const double a1 = atan2(p[1], p[0]) + s * acos(R / dp);
  const double a2 = atan2(q[1], q[0]) - s * acos(R / dq);
  double delta = s * (a2 - a1);
  delta -= CO_TWO_PI * floor((delta + CO_PI) / CO_TWO_PI);
  if (delta >= CO_PI) delta -= CO_TWO_PI;
  if (!(delta > 0.0)) return -1.0;
  const double tp = sqrt(dp * dp - R * R), tq = sqrt(dq * dq - R * R);
  const double lxy = tp + R * delta + tq;
  const double dz = X2[2] - X1[2];
  const double len = sqrt(lxy * lxy + dz * dz);
  const double T2[2] = {C[0] + R * cos(a2), C[1] + R * sin(a2)};
  const double u[2] = {(X2[0] - T2[0]) / tq, (X2[1] - T2[1]) / tq};
  for (int j = 0; j < 3; j++) dl[j] = (lxy / len) * (u[0] * d2[j][0] + u[1] * d2[j][1]);
  return len;
}

/* Path through the points with use[i] != 0 (conditional points decided by the caller). */
static double path_eval_set(const co_model *m, int ip, const pose *P, const int *use,
                            double dL[3]) {
  const co_path *pa = &m->path[ip];
  double L = 0.0;
  dL[0] = dL[1] = dL[2] = 0.0;
  double Xp[3] = {0.0, 0.0, 0.0}, dXp[3][2] = {{0.0, 0.0}, {0.0, 0.0}, {0.0, 0.0}};
  int have = 0, bodyp = -1;
  for (int i = 0; i < pa->npts; i++) {
    const co_pathpt *pt = &pa->pt[i];
    if (!use[i]) continue;
    double X[3], dX[3][2];
    point_pos(m, P, pt, X, dX);
    if (have) {
      double dl[3], len = -1.0;
      if (pa->wrap && bodyp == CO_BODY_PELVIS && pt->body == CO_BODY_FEMUR)
        len = seg_wrap(m, pa, Xp, X, dX, dl);
      if (len < 0) len = seg_straight(Xp, dXp, X, dX, dl);
      L += len;
      for (int j = 0; j < 3; j++) dL[j] += dl[j];
    }
    memcpy(Xp, X, sizeof X);
    memcpy(dXp, dX, sizeof dX);
    bodyp = pt->body;
    have = 1;
  }
  return L;
}

/* Quintic smoothstep S(x) = 6x^5 - 15x^4 + 10x^3 on [0, 1] (C2), and dS/dx. */
static double smoothstep(double x, double *ds) {
  if (x <= 0.0) {
    *ds = 0.0;
    return 0.0;
  }
  if (x >= 1.0) {
    *ds = 0.0;
    return 1.0;
  }
  *ds = 30.0 * x * x * (x - 1.0) * (x - 1.0);
  return x * x * x * (x * (6.0 * x - 15.0) + 10.0);
}

/* A conditional point is in the path when its coordinate lies in its range (OpenSim
 * ConditionalPathPoint, +-1e-5 rad).  The switch makes the length jump by up to ~0.5 mm
 * (model-data notes sec. 6.2), a force discontinuity a stiff integrator cannot step over
 * cleanly; with cond_width > 0 the point's share rises smoothly (quintic smoothstep) over
 * +-cond_width around each end of the range and the length is blended between the paths with and
 * without it (chainopt's choice; cond_width = 0 restores the exact switch). */
static double path_length_pose(const co_model *m, int ip, const pose *P, double dL[3]) {
  const co_path *pa = &m->path[ip];
  int use[CO_MAX_PTS], trans[3], coord[3], ntrans = 0;
  double sw[3], dsw[3];
  const double w = m->cond_width;
  for (int i = 0; i < pa->npts; i++) {
    const co_pathpt *pt = &pa->pt[i];
    use[i] = 1;
    if (pt->kind != CO_PT_CONDITIONAL) continue;
    const double v = P->q[pt->coord];
    const double lo = pt->lo - 1e-5, hi = pt->hi + 1e-5;
    if (w <= 0.0) {
      use[i] = (v >= lo && v <= hi);
      continue;
    }
    const double dlo = v - lo, dhi = hi - v;
    const double d = co_min(dlo, dhi), dd = (dlo < dhi) ? 1.0 : -1.0;
    if (d >= w) continue;
    if (d <= -w || ntrans == 3) {
      use[i] = (d > 0);
      continue;
    }
    double ds;
    const double sv = smoothstep((d + w) / (2.0 * w), &ds);
    trans[ntrans] = i;
    coord[ntrans] = pt->coord;
    sw[ntrans] = sv;
    dsw[ntrans] = ds * dd / (2.0 * w);
    ntrans++;
  }
  if (ntrans == 0) return path_eval_set(m, ip, P, use, dL);
  double L = 0.0;
  dL[0] = dL[1] = dL[2] = 0.0;
  for (int mask = 0; mask < (1 << ntrans); mask++) {
    double wt = 1.0, dwt[3] = {0.0, 0.0, 0.0};
    for (int k = 0; k < ntrans; k++) {
      const int on = (mask >> k) & 1;
      use[trans[k]] = on;
      wt *= on ? sw[k] : 1.0 - sw[k];
    }
    for (int k = 0; k < ntrans; k++) {
      const int on = (mask >> k) & 1;
      double part = on ? dsw[k] : -dsw[k];
      for (int l = 0; l < ntrans; l++)
        if (l != k) part *= ((mask >> l) & 1) ? sw[l] : 1.0 - sw[l];
      dwt[coord[k]] += part;
    }
    double d[3];
    const double Lc = path_eval_set(m, ip, P, use, d);
    L += wt * Lc;
    for (int j = 0; j < 3; j++) dL[j] += wt * d[j] + dwt[j] * Lc;
  }
  return L;
}

typedef double (*length_fn)(const co_model *m, int i, const pose *P, double dL[3]);

/* length and moment arms -dL/dq at joint angles q with a pose-level length function */
static double length_at(const co_model *m, int i, const double q[3], double arm[3],
                        length_fn fn) {
  pose P;
  pose_from_q(m, q, &P);
  double dL[3];
  const double L = fn(m, i, &P, dL);
  if (arm)
    for (int j = 0; j < 3; j++) arm[j] = -dL[j];
  return L;
}

double co_path_length(const co_model *m, int p, const double q[3], double arm[3]) {
  return length_at(m, p, q, arm, path_length_pose);
}

static double actuator_length_pose(const co_model *m, int k, const pose *P, double dL[3]) {
  const co_actuator *ac = &m->act[k];
  double L = 0.0;
  dL[0] = dL[1] = dL[2] = 0.0;
  for (int i = 0; i < ac->nmem; i++) {
    double d[3];
    L += ac->w[i] * path_length_pose(m, ac->mem[i], P, d);
    for (int j = 0; j < 3; j++) dL[j] += ac->w[i] * d[j];
  }
  return L;
}

/* Unit vector (pelvis frame, x-y) of the member path's segment that crosses the knee, from its
 * distal (tibia or foot) end toward its proximal (pelvis or femur) end, with the file's exact
 * conditional-point switches; 0 if the path does not cross the knee. */
static int knee_crossing(const co_model *m, int ip, const pose *P, double u[2]) {
  const co_path *pa = &m->path[ip];
  double Xp[3] = {0.0, 0.0, 0.0}, dXp[3][2];
  int have = 0, bodyp = -1, found = 0;
  for (int i = 0; i < pa->npts; i++) {
    const co_pathpt *pt = &pa->pt[i];
    if (pt->kind == CO_PT_CONDITIONAL) {
      const double v = P->q[pt->coord];
      if (!(v >= pt->lo - 1e-5 && v <= pt->hi + 1e-5)) continue;
    }
    double X[3], dX[3][2];
    point_pos(m, P, pt, X, dX);
    if (have && bodyp <= CO_BODY_FEMUR && pt->body >= CO_BODY_TIBIA) {
      const double dx = Xp[0] - X[0], dy = Xp[1] - X[1], n = hypot(dx, dy);
      if (pt->kind == CO_PT_MOVING) {
        /* the quadriceps end at the patella (gait2392's moving points are the patella-frame
         * insertions mapped into the tibia, model-data notes sec. 8.2); their pull reaches the
         * tibia through the patellar ligament, taken along the shank axis (chainopt's
         * simplification; the rest of the quadriceps force loads the patellofemoral joint) */
        u[0] = -P->s2;
        u[1] = P->c2;
        found = 1;
      } else if (n > 0) {
        u[0] = dx / n;
        u[1] = dy / n;
        found = 1;
      }
    }
    memcpy(Xp, X, sizeof X);
    memcpy(dXp, dX, sizeof dX);
    bodyp = pt->body;
    have = 1;
  }
  return found;
}

double co_actuator_length(const co_model *m, int k, const double q[3], double arm[3]) {
  return length_at(m, k, q, arm, actuator_length_pose);
}

/* ---------------------------------------------------------------------------------------------
 * Musculotendon state (compliant tendon, pennation at constant thickness: l_M sin(alpha) =
 * l_opt sin(alpha0), Zajac 1989): tendon force and the fiber velocity that balances it,
 *   F_T / (F0 cos alpha) = a f_L(l) f_V(v) + f_PE(l) + beta_d v,
 * solved for v by safeguarded Newton (the left side is increasing in v for beta_d > 0).
 * ------------------------------------------------------------------------------------------- */
typedef struct mus {
  double ft, v, cosa, dft_dlm, dft_dlmt, dv_da, dv_dlm, dv_dlmt;
  int warn_penn, warn_lm;
} mus;

static void muscle_state(const co_model *m, const co_actuator *ac, double a, double lm,
                         double lmt, mus *o) {
  o->warn_penn = o->warn_lm = 0;
  const double ac_ = co_clip(a, 0.0, 1.0);
  if (lm < m->lm_min) {
    lm = m->lm_min;
    o->warn_lm = 1;
  }
  const double lopt = ac->lopt, h = lopt * sin(ac->alpha0);
  double lM = lm * lopt;
  double sina = h / lM, dsec_dlm = 0.0; /* d(1/cos alpha)/d lm */
  const double smax = sin(m->pennation_max);
  double cosa, lmcos_d; /* cos alpha and d(l_M cos alpha)/d lm */
  if (sina > smax) {
    o->warn_penn = 1;
    sina = smax;
    cosa = cos(m->pennation_max);
    lmcos_d = lopt * cosa;
  } else {
    cosa = sqrt(1.0 - sina * sina);
    lmcos_d = lopt / cosa; /* d sqrt(l_M^2 - h^2) / d lm */
    const double dd = lM * lM - h * h;
    dsec_dlm = -lopt * h * h / (dd * sqrt(dd));
  }
  const double ltn = (lmt - lM * cosa) / ac->lts;
  double dfT;
  const double fT = co_tendon_force(ltn, m->tendon_strain, &dfT);
  const double dltn_dlm = -lmcos_d / ac->lts, dltn_dlmt = 1.0 / ac->lts;
  double dfl, dfp;
  const double fl = co_muscle_fl_active(lm, &dfl);
  const double fp = co_muscle_fl_passive(lm, &dfp);
  const double sec = 1.0 / cosa;
  const double target = fT * sec - fp; /* = a fl fv(v) + beta v */
  const double A = ac_ * fl, beta = m->fiber_damping;
  /* Solve in w = asinh(d2 v + d3), where f_V = d1 w + d4 (De Groote et al. 2016 eq. S4):
   *   F(w) = A (d1 w + d4) + beta (sinh w - d3) / d2 - target = 0,
   * F is strictly decreasing (d1, d2 < 0), convex for w < 0 and concave for w > 0; Newton from
   * the undamped inverse, kept inside a bracket (derived). */
  const double d1 = CO_FV_D1, d2 = CO_FV_D2, d3 = CO_FV_D3, d4 = CO_FV_D4; /* co_model.h */
  /* initial guess: the undamped inverse, or the damping-dominated solution with f_V at its
   * nearer bound (0, or f_V(+1) once the target is above 0.9 A), whichever leaves the smaller
   * residual; the undamped inverse is clipped just inside (0, f_V(+1)) */
  double w = asinh(d2 * (target - A * (target > 0.9 * A ? CO_FV_AT_VMAX : 0.0)) / beta + d3);
  if (A > 1e-6) {
    const double wu = (co_clip(target / A, 1e-3, 1.79) - d4) / d1; /* 1.79 < CO_FV_AT_VMAX */
    const double Fu = A * (d1 * wu + d4) + beta * (sinh(wu) - d3) / d2 - target;
    const double Fd = A * (d1 * w + d4) + beta * (sinh(w) - d3) / d2 - target;
    if (fabs(Fu) < fabs(Fd)) w = wu;
  }
  double wl = -HUGE_VAL, wh = HUGE_VAL, sh = sinh(w), ch = cosh(w);
  for (int it = 0; it < 60; it++) {
    const double F = A * (d1 * w + d4) + beta * (sh - d3) / d2 - target;
    const double dF = A * d1 + beta * ch / d2;
    const double step = -F / dF;
    if (fabs(step) <= 1e-12 * (1.0 + fabs(w))) {
      w += step;
      sh = sinh(w);
      ch = cosh(w);
      break;
    }
    if (F > 0)
      wl = w;
    else
      wh = w;
    double wn = w + step;
    if (!(wn > wl && wn < wh)) {
      if (isfinite(wl) && isfinite(wh))
        wn = 0.5 * (wl + wh);
      else
        wn = (F > 0) ? w + 1.0 : w - 1.0;
    }
    w = wn;
    const double e = exp(w);
    sh = 0.5 * (e - 1.0 / e);
    ch = 0.5 * (e + 1.0 / e);
  }
  const double v = (sh - d3) / d2;
  const double fv = d1 * w + d4;
  const double dfv = d1 * d2 / ch; /* d f_V / d v */
  const double dphi = A * dfv + beta;
  /* implicit derivatives of phi(v; a, lm, lmt) = 0 */
  const double dtarget_dlm = dfT * dltn_dlm * sec + fT * dsec_dlm - dfp;
  const double dtarget_dlmt = dfT * dltn_dlmt * sec;
  const double dphi_da = (a >= 0.0 && a <= 1.0) ? fl * fv : 0.0;
  const double dphi_dlm = ac_ * dfl * fv - dtarget_dlm;
  o->ft = ac->f0 * fT;
  o->v = v;
  o->cosa = cosa;
  o->dft_dlm = ac->f0 * dfT * dltn_dlm;
  o->dft_dlmt = ac->f0 * dfT * dltn_dlmt;
  o->dv_da = -dphi_da / dphi;
  o->dv_dlm = -dphi_dlm / dphi;
  o->dv_dlmt = dtarget_dlmt / dphi;
}

void co_muscle_force(const co_model *m, int k, double a, double lm, double lmt, double *ft,
                     double *v) {
  mus o;
  muscle_state(m, &m->act[k], a, lm, lmt, &o);
  if (ft) *ft = o.ft;
  if (v) *v = o.v;
}

double co_muscle_equilibrium(const co_model *m, int k, double a, double lmt) {
  /* root of F_T(lm) - F0 (a f_L + f_PE) cos(alpha) on [lm_min, lm at zero tendon strain] */
  const co_actuator *ac = &m->act[k];
  const double lopt = ac->lopt, h = lopt * sin(ac->alpha0);
  const double ac_ = co_clip(a, 0.0, 1.0);
#define CO_EQ_RES(lm, out)                                                     \
  do {                                                                         \
    const double lM_ = (lm)*lopt;                                              \
    double sa_ = h / lM_;                                                      \
    if (sa_ > sin(m->pennation_max)) sa_ = sin(m->pennation_max);              \
    const double ca_ = sqrt(1.0 - sa_ * sa_);                                  \
    const double ft_ = co_tendon_force((lmt - lM_ * ca_) / ac->lts, m->tendon_strain, NULL); \
    const double fm_ = ac_ * co_muscle_fl_active(lm, NULL) + co_muscle_fl_passive(lm, NULL); \
    (out) = ft_ - fm_ * ca_;                                                   \
  } while (0)
  double lo = m->lm_min, hi = 2.0, flo, fhi;
  CO_EQ_RES(lo, flo);
  CO_EQ_RES(hi, fhi);
  if (flo <= 0) return lo;  /* even the shortest fiber leaves the tendon force below */
  if (fhi > 0) return hi;   /* tendon stretched beyond what the fibers can hold */
  for (int it = 0; it < 100 && hi - lo > 1e-14; it++) {
    const double mid = 0.5 * (lo + hi);
    double f;
    CO_EQ_RES(mid, f);
    if (f > 0)
      lo = mid;
    else
      hi = mid;
  }
#undef CO_EQ_RES
  return 0.5 * (lo + hi);
}

/* ---------------------------------------------------------------------------------------------
 * The leg's right-hand side
 * ------------------------------------------------------------------------------------------- */
int co_leg_eval(const co_model *m, const co_legin *in, const double *y, double *ydot,
                co_legout *out) {
  const int na = m->nact;
  const double beta = y[0], beta_d = y[1];
  if (!isfinite(beta) || !isfinite(beta_d)) return 4;
  kin k;
  const int sk = kinematics(m, in->theta, in->omega, in->alpha, beta, beta_d, &k);
  if (sk) return sk;
  pose P;
  memcpy(P.q, k.q, sizeof k.q);
  P.c1 = k.c1;
  P.s1 = k.s1;
  P.c2 = k.c2;
  P.s2 = k.s2;
  P.c3 = k.c3;
  P.s3 = k.s3;
  memcpy(P.o, k.o, sizeof k.o);
  memcpy(P.od, k.od, sizeof k.od);
  memcpy(P.K, k.K, sizeof k.K);
  memcpy(P.A, k.A, sizeof k.A);

  /* generalized forces: muscles + passive */
  double Q[3] = {0, 0, 0}, Qm[3] = {0, 0, 0}, Mp[3] = {0, 0, 0};
  int wpen = 0, wlm = 0;
  for (int i = 0; i < na; i++) {
    const co_actuator *ac = &m->act[i];
    const double u = co_excitation(in->exc + 4 * ac->group, in->phase);
    const double a = y[2 + i], lm = y[2 + na + i];
    if (!isfinite(a) || !isfinite(lm)) return 4;
    double dL[3];
    const double lmt = actuator_length_pose(m, i, &P, dL);
    const double vmt = dL[0] * k.qd[0] + dL[1] * k.qd[1] + dL[2] * k.qd[2];
    const double adot = co_activation_rate(u, a, m->tau_act, m->tau_deact, NULL);
    double ft = 0.0, pmt = 0.0;
    mus ms = {0};
    if (m->muscles_on) {
      muscle_state(m, ac, a, lm, lmt, &ms);
      ft = ms.ft;
      wpen += ms.warn_penn;
      wlm += ms.warn_lm;
      for (int j = 0; j < 3; j++) Qm[j] -= ft * dL[j];
      pmt = -ft * vmt;
    }
    if (ydot) {
      ydot[2 + i] = adot;
      ydot[2 + na + i] = m->muscles_on ? m->vmax * ms.v : 0.0;
      ydot[4 + 2 * na + i] = pmt;
    }
    if (out) {
      out->u[i] = u;
      out->a[i] = a;
      out->lm[i] = lm;
      out->vm[i] = ms.v;
      out->ft[i] = ft;
      out->lmt[i] = lmt;
      out->vmt[i] = vmt;
      out->pmt[i] = pmt;
      for (int j = 0; j < 3; j++) out->arm[i][j] = -dL[j];
      out->cosa[i] = ms.cosa;
      out->dft_dlm[i] = ms.dft_dlm;
      out->dlmd_da[i] = m->vmax * ms.dv_da;
      out->dlmd_dlm[i] = m->vmax * ms.dv_dlm;
    }
  }
  if (m->passive_on) co_passive_moments(m->passive_model, k.q, k.qd, m->joint_damping, Mp);
  for (int j = 0; j < 3; j++) Q[j] = Qm[j] + Mp[j];

  /* segment COMs, Jacobians J_i (2x3), bias accelerations */
  double c[3][2], J[3][2][3], cdd0[3][2];
  const double jv[3][3] = {{1, 0, 0}, {1, 1, 0}, {1, 1, 1}};
  {
    double t[2], Rod[2];
    rot(k.c1, k.s1, k.od, Rod);
    /* thigh */
    rot(k.c1, k.s1, m->com[0], c[0]);
    perp(c[0], t);
    J[0][0][0] = t[0];
    J[0][1][0] = t[1];
    J[0][0][1] = J[0][1][1] = J[0][0][2] = J[0][1][2] = 0.0;
    cdd0[0][0] = -k.w1 * k.w1 * c[0][0];
    cdd0[0][1] = -k.w1 * k.w1 * c[0][1];
    /* shank */
    double r[2];
    rot(k.c2, k.s2, m->com[1], r);
    c[1][0] = k.K[0] + r[0];
    c[1][1] = k.K[1] + r[1];
    perp(c[1], t);
    J[1][0][0] = t[0];
    J[1][1][0] = t[1];
    perp(r, t);
    J[1][0][1] = Rod[0] + t[0];
    J[1][1][1] = Rod[1] + t[1];
    J[1][0][2] = J[1][1][2] = 0.0;
    cdd0[1][0] = k.Kdd0[0] - k.w2 * k.w2 * r[0];
    cdd0[1][1] = k.Kdd0[1] - k.w2 * k.w2 * r[1];
    /* foot */
    rot(k.c3, k.s3, m->com[2], r);
    c[2][0] = k.A[0] + r[0];
    c[2][1] = k.A[1] + r[1];
    perp(c[2], t);
    J[2][0][0] = t[0];
    J[2][1][0] = t[1];
    const double cK[2] = {c[2][0] - k.K[0], c[2][1] - k.K[1]};
    perp(cK, t);
    J[2][0][1] = Rod[0] + t[0];
    J[2][1][1] = Rod[1] + t[1];
    perp(r, t);
    J[2][0][2] = t[0];
    J[2][1][2] = t[1];
    cdd0[2][0] = k.Add0[0] - k.w3 * k.w3 * r[0];
    cdd0[2][1] = k.Add0[1] - k.w3 * k.w3 * r[1];
  }
  /* beta_dd by virtual power along g */
  double meff = 0.0, rhs = Q[0] * k.g[0] + Q[1] * k.g[1] + Q[2] * k.g[2];
  double Jg[3][2], Jq0[3][2], jg[3], jq0[3];
  for (int i = 0; i < 3; i++) {
    for (int r = 0; r < 2; r++) {
      Jg[i][r] = J[i][r][0] * k.g[0] + J[i][r][1] * k.g[1] + J[i][r][2] * k.g[2];
      Jq0[i][r] = J[i][r][0] * k.qdd0[0] + J[i][r][1] * k.qdd0[1] + J[i][r][2] * k.qdd0[2];
    }
    jg[i] = jv[i][0] * k.g[0] + jv[i][1] * k.g[1] + jv[i][2] * k.g[2];
    jq0[i] = jv[i][0] * k.qdd0[0] + jv[i][1] * k.qdd0[1] + jv[i][2] * k.qdd0[2];
    meff += m->mass[i] * (Jg[i][0] * Jg[i][0] + Jg[i][1] * Jg[i][1]) + m->izz[i] * jg[i] * jg[i];
    rhs -= m->mass[i] * ((Jq0[i][0] + cdd0[i][0] - k.grav[0]) * Jg[i][0] +
                         (Jq0[i][1] + cdd0[i][1] - k.grav[1]) * Jg[i][1]) +
           m->izz[i] * jq0[i] * jg[i];
  }
  const double bdd = rhs / meff;
  if (!isfinite(bdd)) return 4;
  double qdd[3];
  for (int j = 0; j < 3; j++) qdd[j] = k.qdd0[j] + k.g[j] * bdd;
  /* pedal reaction: G' lambda = sum_i J_i' m_i (cdd_i - grav) + j_i I_i (j_i . qdd) - Q */
  double rv[3] = {-Q[0], -Q[1], -Q[2]};
  for (int i = 0; i < 3; i++) {
    double acc[2];
    for (int r = 0; r < 2; r++)
      acc[r] = J[i][r][0] * qdd[0] + J[i][r][1] * qdd[1] + J[i][r][2] * qdd[2] + cdd0[i][r] -
               k.grav[r];
    const double ang = jv[i][0] * qdd[0] + jv[i][1] * qdd[1] + jv[i][2] * qdd[2];
    for (int j = 0; j < 3; j++)
      rv[j] += m->mass[i] * (J[i][0][j] * acc[0] + J[i][1][j] * acc[1]) + m->izz[i] * jv[i][j] * ang;
  }
  double GG[2][2] = {{0, 0}, {0, 0}}, Gr[2] = {0, 0};
  for (int r = 0; r < 2; r++) {
    for (int s = 0; s < 2; s++)
      for (int j = 0; j < 3; j++) GG[r][s] += k.G[r][j] * k.G[s][j];
    for (int j = 0; j < 3; j++) Gr[r] += k.G[r][j] * rv[j];
  }
  const double dGG = GG[0][0] * GG[1][1] - GG[0][1] * GG[1][0];
  const double lam[2] = {(GG[1][1] * Gr[0] - GG[0][1] * Gr[1]) / dGG,
                         (-GG[1][0] * Gr[0] + GG[0][0] * Gr[1]) / dGG};
  const double pcrank = -(lam[0] * k.Sd[0] + lam[1] * k.Sd[1]);
  const double ppass = Mp[0] * k.qd[0] + Mp[1] * k.qd[1] + Mp[2] * k.qd[2];
  if (!isfinite(pcrank)) return 4;
  if (ydot) {
    ydot[0] = beta_d;
    ydot[1] = bdd;
    ydot[2 + 2 * na] = pcrank;
    ydot[3 + 2 * na] = ppass;
  }
  if (out) {
    for (int j = 0; j < 3; j++) {
      out->q[j] = k.q[j];
      out->qd[j] = k.qd[j];
      out->qdd[j] = qdd[j];
      out->g[j] = k.g[j];
      out->passive[j] = Mp[j];
      out->mus_moment[j] = Qm[j];
    }
    /* foot on pedal = -lambda, back to the world frame */
    const double ct = cos(m->pelvis_tilt), st = sin(m->pelvis_tilt);
    const double fp[2] = {-lam[0], -lam[1]};
    rot(ct, st, fp, out->pedal_force);
    out->crank_power = pcrank;
    out->crank_torque = pcrank / in->omega;
    out->beta_dd = bdd;
    out->meff = meff;
    double ke = 0.0, pe = 0.0;
    for (int i = 0; i < 3; i++) {
      const double v0 = J[i][0][0] * k.qd[0] + J[i][0][1] * k.qd[1] + J[i][0][2] * k.qd[2];
      const double v1 = J[i][1][0] * k.qd[0] + J[i][1][1] * k.qd[1] + J[i][1][2] * k.qd[2];
      const double wi = jv[i][0] * k.qd[0] + jv[i][1] * k.qd[1] + jv[i][2] * k.qd[2];
      ke += 0.5 * m->mass[i] * (v0 * v0 + v1 * v1) + 0.5 * m->izz[i] * wi * wi;
      pe -= m->mass[i] * (k.grav[0] * c[i][0] + k.grav[1] * c[i][1]);
    }
    out->energy = ke + pe;
    /* d(crank power)/dQ (derived): G' lambda = rv exactly (rv . g = 0 is the equation of motion
     * and g spans the null space of G), so crank power = -lambda . dS/dt = -qd' rv
     * = Q . qd - qd' (M qdd + bias); with d qdd/dQ = g g' / meff,
     *   d(crank power)/dQ = qd - (qd' M g / meff) g,  qd' M g = sum_i m_i (J_i qd).(J_i g)
     *                                                         + I_i (j_i . qd)(j_i . g). */
    double qdMg = 0.0;
    for (int i = 0; i < 3; i++) {
      const double v0 = J[i][0][0] * k.qd[0] + J[i][0][1] * k.qd[1] + J[i][0][2] * k.qd[2];
      const double v1 = J[i][1][0] * k.qd[0] + J[i][1][1] * k.qd[1] + J[i][1][2] * k.qd[2];
      const double wi = jv[i][0] * k.qd[0] + jv[i][1] * k.qd[1] + jv[i][2] * k.qd[2];
      qdMg += m->mass[i] * (v0 * Jg[i][0] + v1 * Jg[i][1]) + m->izz[i] * wi * jg[i];
    }
    for (int j = 0; j < 3; j++) out->dpower_dQ[j] = k.qd[j] - qdMg / meff * k.g[j];
    /* knee: intersegmental force on shank + foot from the thigh side (Newton on the two
     * segments; muscles act as joint moments in the equations of motion), then the contact
     * force after removing the pulls of the muscles crossing the knee (Neptune & Kautz 2000) */
    double fis[2], fm[2] = {0.0, 0.0};
    for (int r = 0; r < 2; r++) {
      double a2 = cdd0[1][r], a3 = cdd0[2][r];
      for (int j = 0; j < 3; j++) {
        a2 += J[1][r][j] * qdd[j];
        a3 += J[2][r][j] * qdd[j];
      }
      fis[r] = m->mass[1] * (a2 - k.grav[r]) + m->mass[2] * (a3 - k.grav[r]) - lam[r];
    }
    for (int i = 0; i < na; i++) {
      const co_actuator *ac = &m->act[i];
      if (out->ft[i] == 0.0) continue;
      for (int mm = 0; mm < ac->nmem; mm++) {
        double u[2];
        if (knee_crossing(m, ac->mem[mm], &P, u)) {
          fm[0] += ac->w[mm] * out->ft[i] * u[0];
          fm[1] += ac->w[mm] * out->ft[i] * u[1];
        }
      }
    }
    const double fc[2] = {fis[0] - fm[0], fis[1] - fm[1]};
    /* tibia frame: x anterior, y along the shank toward the knee */
    out->knee_interseg[0] = k.c2 * fis[0] + k.s2 * fis[1];
    out->knee_interseg[1] = -k.s2 * fis[0] + k.c2 * fis[1];
    out->knee_shear = k.c2 * fc[0] + k.s2 * fc[1];
    out->knee_compression = -(-k.s2 * fc[0] + k.c2 * fc[1]);
    out->warn_pennation = wpen;
    out->warn_lm = wlm;
  }
  return 0;
}
