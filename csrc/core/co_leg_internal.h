/*
 * co_leg_internal.h - the stages of one leg's evaluation, shared by the files that compute them
 * (private to the core, not installed):
 *   co_kinematics.c  loop closure: crank angle + foot angle -> joint angles, rates (kin, pose)
 *   co_musclepath.c  path points, wraps, musculotendon lengths and moment arms at a pose
 *   co_muscle.c      the musculotendon state: tendon force and the fiber velocity (mus)
 *   co_leg.c         co_leg_eval, the pipeline of the three above and the equation of motion
 * Vectors are in the pelvis frame with the hip centre as origin (co_kinematics.c).
 */
#ifndef CHAINOPT_CO_LEG_INTERNAL_H
#define CHAINOPT_CO_LEG_INTERNAL_H

#include "chainopt/co_model.h"

/* ---- kinematics (co_kinematics.c) ---------------------------------------------------------- */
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

/* The pose as the muscle paths need it: functions of the joint angles q only. */
typedef struct pose {
  double q[3];
  double c1, s1, c2, s2, c3, s3;
  double o[2], od[2];
  double K[2], A[2];
} pose;

/* rotation by the angle with cosine c and sine s: out = R p */
static inline void rot(double c, double s, const double p[2], double out[2]) {
  const double x = c * p[0] - s * p[1], y = s * p[0] + c * p[1];
  out[0] = x;
  out[1] = y;
}
/* out = W p = (-p_y, p_x), the derivative of R p with respect to the angle */
static inline void perp(const double p[2], double out[2]) {
  const double x = -p[1], y = p[0];
  out[0] = x;
  out[1] = y;
}

/* knee translation o(qk) (splines), w = o + R(qk) a0 and their derivatives in qk */
void co_knee_w(const co_model *m, double qk, double w[2], double dw[2], double o[2],
               double od[2], double odd[2]);
/* The closed chain at crank angle theta (rates omega, alpha) and foot angle beta (rate beta_d);
 * 0, or the co_leg_eval domain code (CO_DOMAIN_REACH, _FOLD, _SINGULAR). */
int co_kinematics(const co_model *m, const co_legconst *kc, double theta, double omega,
                  double alpha, double beta, double beta_d, kin *k);
/* the knee start table and pelvis-tilt constants of co_legconst (co_kinematics.c; n = 0: the
 * constants only, nk = 0) */
void co_knee_table(const co_model *m, co_legconst *kc, int table);
/* the pose at joint angles q, and the pose of a solved chain */
void co_pose_from_q(const co_model *m, const double q[3], pose *P);
void co_pose_from_kin(const kin *k, pose *P);

/* a point of the pelvis frame (hip origin) in the world frame (crank centre origin) */
void co_pelvis_to_world(const co_model *m, const double p[2], double w[2]);

/* ---- musculotendon paths (co_musclepath.c) ------------------------------------------------- */
/* length of actuator k (member-weighted) and dL/dq at pose P */
double co_actuator_length_pose(const co_model *m, int k, const pose *P, double dL[3]);
/* unit vector of member path ip's segment across the knee (distal to proximal); 0 if none */
int co_knee_crossing(const co_model *m, int ip, const pose *P, double u[2]);

/* ---- musculotendon state (co_muscle.c) ----------------------------------------------------- */
typedef struct mus {
  double ft, v, cosa, dft_dlm, dft_dlmt, dv_da, dv_dlm, dv_dlmt;
  double lm; /* the fiber length used (rigid tendon: from the path) */
  int warn_penn, warn_lm;
} mus;

/* tendon force, fiber velocity and their derivatives of actuator ac at activation a,
 * normalized fiber length lm and musculotendon length lmt */
void co_muscle_state(const co_model *m, const co_actuator *ac, double a, double lm, double lmt,
                     double *wstart, mus *o);
/* rigid tendon (co_model.rigid_tendon): tendon force, fiber length o->lm and velocity o->v of
 * actuator i from the path (lmt, vmt) at activation a; o->dft_dlm is d(force)/da, the fiber
 * derivatives are zero (co_muscle.c) */
void co_muscle_state_rigid(const co_model *m, const co_legconst *k, int i, double a, double lmt,
                           double vmt, mus *o);
/* the muscle kernels' part of co_legconst (co_muscle.c) */
void co_muscle_constants(const co_model *m, co_legconst *k);
/* the same with the model's kernel constants k (NULL: computed here) and ac = &m->act[i] */
void co_muscle_state_k(const co_model *m, const co_legconst *k, int i, double a, double lm,
                       double lmt, double *wstart, mus *o);

#endif
