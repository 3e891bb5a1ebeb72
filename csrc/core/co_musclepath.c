/*
 * co_musclepath.c - musculotendon paths of one leg (gait2392 points: fixed, conditional and
 * moving; straight segments and sagittal wrap cylinders): lengths and moment arms at a pose.
 *
 * Path geometry (model-data notes sec. 2.5): straight segments between the active points,
 * L = sum |p_{k+1} - p_k|, moment arm = -dL/dq.  Point positions as functions of q only.
 */
#include <math.h>
#include <string.h>

#include "chainopt/co_model.h"
#include "co_leg_internal.h"
#include "co_util.h"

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
  co_pose_from_q(m, q, &P);
  double dL[3];
  const double L = fn(m, i, &P, dL);
  if (arm)
    for (int j = 0; j < 3; j++) arm[j] = -dL[j];
  return L;
}

double co_path_length(const co_model *m, int p, const double q[3], double arm[3]) {
  return length_at(m, p, q, arm, path_length_pose);
}

double co_actuator_length_pose(const co_model *m, int k, const pose *P, double dL[3]) {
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
int co_knee_crossing(const co_model *m, int ip, const pose *P, double u[2]) {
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
  return length_at(m, k, q, arm, co_actuator_length_pose);
}

int co_path_points(const co_model *m, int ip, const double q[3], double out[][2]) {
  const co_path *pa = &m->path[ip];
  pose P;
  co_pose_from_q(m, q, &P);
  double Xp[3] = {0.0, 0.0, 0.0};
  int n = 0, have = 0, bodyp = -1;
  for (int i = 0; i < pa->npts; i++) {
    const co_pathpt *pt = &pa->pt[i];
    if (pt->kind == CO_PT_CONDITIONAL) {
      const double v = P.q[pt->coord];
      if (!(v >= pt->lo - 1e-5 && v <= pt->hi + 1e-5)) continue;
    }
    double X[3], dX[3][2];
    point_pos(m, &P, pt, X, dX);
    if (have && pa->wrap && bodyp == CO_BODY_PELVIS && pt->body == CO_BODY_FEMUR) {
      /* the tangent points of seg_wrap's geodesic, when the segment wraps */
      double dl[3];
      if (seg_wrap(m, pa, Xp, X, dX, dl) >= 0.0) {
        const double R = pa->wrap_r, s = (double)pa->wrap_side;
        const double C[2] = {pa->wrap_c[0] - m->hip[0], pa->wrap_c[1] - m->hip[1]};
        const double p1[2] = {Xp[0] - C[0], Xp[1] - C[1]}, p2[2] = {X[0] - C[0], X[1] - C[1]};
        const double a1 = atan2(p1[1], p1[0]) + s * acos(R / hypot(p1[0], p1[1]));
        const double a2 = atan2(p2[1], p2[0]) - s * acos(R / hypot(p2[0], p2[1]));
        const double T[2][2] = {{C[0] + R * cos(a1), C[1] + R * sin(a1)},
                                {C[0] + R * cos(a2), C[1] + R * sin(a2)}};
        for (int k = 0; k < 2; k++) co_pelvis_to_world(m, T[k], out[n++]);
      }
    }
    co_pelvis_to_world(m, X, out[n++]);
    memcpy(Xp, X, sizeof X);
    bodyp = pt->body;
    have = 1;
  }
  return n;
}
