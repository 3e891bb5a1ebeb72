/*
 * co_leg.c - one leg of the planar rider: co_leg_eval, the pipeline of its stages in order
 *   kinematics (co_kinematics.c) -> musculotendon paths (co_musclepath.c) -> muscles
 *   (co_muscle.c, co_activation.c) and passive joint moments (co_passive.c) -> the equation
 *   of motion of the free coordinate beta (here), with the pedal reaction, crank power, leg
 *   energy and knee loads.
 *
 * Equation of motion by virtual power along the admissible direction g (Kane's method):
 *   beta_dd * g'Mg = Q.g - sum_i [m_i (J_i qdd0 + c0_i - grav) . J_i g + I_i (j_i.qdd0)(j_i.g)]
 * and the pedal reaction from G' lambda = M qdd + bias - Q (kinematics and G: co_kinematics.c).
 */
#include <math.h>
#include <string.h>

#include "chainopt/co_model.h"
#include "co_leg_internal.h"
#include "co_util.h"

/* segment COMs c_i, their Jacobians J_i (2x3) and bias accelerations cdd0_i (qdd = 0) of a
 * solved chain; jv[i] is the angular-velocity row of segment i (thigh, shank, foot) */
typedef struct segs {
  double c[3][2], J[3][2][3], cdd0[3][2];
} segs;
static const double jv[3][3] = {{1, 0, 0}, {1, 1, 0}, {1, 1, 1}};

/* Paths and muscles: per actuator its excitation, length and moment arms at the pose, the
 * musculotendon state, the state derivatives (activation, fiber length, work) and outputs; the
 * generalized forces of the muscles accumulate into Qm.  0, or CO_DOMAIN_NONFINITE. */
static int leg_muscles(const co_model *m, const co_legin *in, const double *y, const kin *k,
                       const pose *P, double *ydot, co_legout *out, double Qm[3], int *wpen,
                       int *wlm) {
  const int na = m->nact;
  /* one excitation per group (eq. 1), shared by the group's actuators */
  double ugl[CO_NGROUP];
  const double *ug = in->ug;
  if (!ug) {
    for (int g = 0; g < CO_NGROUP; g++) ugl[g] = co_excitation(in->exc + 4 * g, in->phase);
    ug = ugl;
  }
  for (int i = 0; i < na; i++) {
    const co_actuator *ac = &m->act[i];
    const double u = ug[ac->group];
    const double a = y[2 + i], lm = y[2 + na + i];
    if (!isfinite(a) || !isfinite(lm)) return 4;
    double dL[3];
    const double lmt = co_actuator_length_pose(m, i, P, dL);
    const double vmt = dL[0] * k->qd[0] + dL[1] * k->qd[1] + dL[2] * k->qd[2];
    const double adot = co_activation_rate(m->activation_form, u, a, m->tau_act, m->tau_deact, NULL);
    double ft = 0.0, pmt = 0.0, slotd = 0.0, dslot = 0.0;
    mus ms = {0};
    if (m->muscles_on && m->rigid_tendon) {
      /* rigid tendon: the slot y[2+na+i] is the activation the force uses, integrated by the
       * activation equation (co_model.h, state layout) */
      slotd = co_activation_rate(m->activation_form, u, lm, m->tau_act, m->tau_deact, &dslot);
      co_muscle_state_rigid(m, in->k, i, lm, lmt, vmt, &ms);
    } else if (m->muscles_on) {
      co_muscle_state_k(m, in->k, i, a, lm, lmt, in->wfib ? in->wfib + i : NULL, &ms);
      slotd = m->vmax * ms.v;
    }
    if (m->muscles_on) {
      ft = ms.ft;
      *wpen += ms.warn_penn;
      *wlm += ms.warn_lm;
      for (int j = 0; j < 3; j++) Qm[j] -= ft * dL[j];
      pmt = -ft * vmt;
    }
    if (ydot) {
      ydot[2 + i] = adot;
      ydot[2 + na + i] = slotd;
      ydot[4 + 2 * na + i] = pmt;
    }
    if (out) {
      out->u[i] = u;
      out->a[i] = a;
      out->lm[i] = m->rigid_tendon ? ms.lm : lm;
      out->vm[i] = ms.v;
      out->ft[i] = ft;
      out->lmt[i] = lmt;
      out->vmt[i] = vmt;
      out->pmt[i] = pmt;
      for (int j = 0; j < 3; j++) out->arm[i][j] = -dL[j];
      out->cosa[i] = ms.cosa;
      out->dft_dlm[i] = ms.dft_dlm;
      out->dlmd_da[i] = m->rigid_tendon ? 0.0 : m->vmax * ms.dv_da;
      out->dlmd_dlm[i] = m->rigid_tendon ? dslot : m->vmax * ms.dv_dlm;
    }
  }
  return 0;
}

static void leg_segments(const co_model *m, const kin *k, segs *sg) {
  double(*c)[2] = sg->c, (*J)[2][3] = sg->J, (*cdd0)[2] = sg->cdd0;
  {
    double t[2], Rod[2];
    rot(k->c1, k->s1, k->od, Rod);
    /* thigh */
    rot(k->c1, k->s1, m->com[0], c[0]);
    perp(c[0], t);
    J[0][0][0] = t[0];
    J[0][1][0] = t[1];
    J[0][0][1] = J[0][1][1] = J[0][0][2] = J[0][1][2] = 0.0;
    cdd0[0][0] = -k->w1 * k->w1 * c[0][0];
    cdd0[0][1] = -k->w1 * k->w1 * c[0][1];
    /* shank */
    double r[2];
    rot(k->c2, k->s2, m->com[1], r);
    c[1][0] = k->K[0] + r[0];
    c[1][1] = k->K[1] + r[1];
    perp(c[1], t);
    J[1][0][0] = t[0];
    J[1][1][0] = t[1];
    perp(r, t);
    J[1][0][1] = Rod[0] + t[0];
    J[1][1][1] = Rod[1] + t[1];
    J[1][0][2] = J[1][1][2] = 0.0;
    cdd0[1][0] = k->Kdd0[0] - k->w2 * k->w2 * r[0];
    cdd0[1][1] = k->Kdd0[1] - k->w2 * k->w2 * r[1];
    /* foot */
    rot(k->c3, k->s3, m->com[2], r);
    c[2][0] = k->A[0] + r[0];
    c[2][1] = k->A[1] + r[1];
    perp(c[2], t);
    J[2][0][0] = t[0];
    J[2][1][0] = t[1];
    const double cK[2] = {c[2][0] - k->K[0], c[2][1] - k->K[1]};
    perp(cK, t);
    J[2][0][1] = Rod[0] + t[0];
    J[2][1][1] = Rod[1] + t[1];
    perp(r, t);
    J[2][0][2] = t[0];
    J[2][1][2] = t[1];
    cdd0[2][0] = k->Add0[0] - k->w3 * k->w3 * r[0];
    cdd0[2][1] = k->Add0[1] - k->w3 * k->w3 * r[1];
  }
}

/* Knee loads: intersegmental force and tibiofemoral contact force of the shank (outputs). */
static void knee_loads(const co_model *m, const kin *k, const pose *P, const segs *sg,
                       const double qdd[3], const double lam[2], co_legout *out) {
  const int na = m->nact;
  const double(*J)[2][3] = sg->J, (*cdd0)[2] = sg->cdd0;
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
    fis[r] = m->mass[1] * (a2 - k->grav[r]) + m->mass[2] * (a3 - k->grav[r]) - lam[r];
  }
  for (int i = 0; i < na; i++) {
    const co_actuator *ac = &m->act[i];
    if (out->ft[i] == 0.0) continue;
    for (int mm = 0; mm < ac->nmem; mm++) {
      double u[2];
      if (co_knee_crossing(m, ac->mem[mm], P, u)) {
        fm[0] += ac->w[mm] * out->ft[i] * u[0];
        fm[1] += ac->w[mm] * out->ft[i] * u[1];
      }
    }
  }
  const double fc[2] = {fis[0] - fm[0], fis[1] - fm[1]};
  /* tibia frame: x anterior, y along the shank toward the knee */
  out->knee_interseg[0] = k->c2 * fis[0] + k->s2 * fis[1];
  out->knee_interseg[1] = -k->s2 * fis[0] + k->c2 * fis[1];
  out->knee_shear = k->c2 * fc[0] + k->s2 * fc[1];
  out->knee_compression = -(-k->s2 * fc[0] + k->c2 * fc[1]);
}

/* The equation of motion along g (beta_dd), the pedal reaction lambda, crank and passive power,
 * and the outputs of the dynamics, from the generalized forces Q = Qm (muscles) + Mp
 * (passive).  0, or CO_DOMAIN_NONFINITE. */
static int leg_dynamics(const co_model *m, const co_legin *in, double beta_d, const kin *k,
                        const pose *P, const double Q[3], const double Qm[3], const double Mp[3],
                        int wpen, int wlm, double *ydot, co_legout *out) {
  const int na = m->nact;
  segs sg;
  leg_segments(m, k, &sg);
  double(*c)[2] = sg.c, (*J)[2][3] = sg.J, (*cdd0)[2] = sg.cdd0;
  /* beta_dd by virtual power along g */
  double meff = 0.0, rhs = Q[0] * k->g[0] + Q[1] * k->g[1] + Q[2] * k->g[2];
  double Jg[3][2], Jq0[3][2], jg[3], jq0[3];
  for (int i = 0; i < 3; i++) {
    for (int r = 0; r < 2; r++) {
      Jg[i][r] = J[i][r][0] * k->g[0] + J[i][r][1] * k->g[1] + J[i][r][2] * k->g[2];
      Jq0[i][r] = J[i][r][0] * k->qdd0[0] + J[i][r][1] * k->qdd0[1] + J[i][r][2] * k->qdd0[2];
    }
    jg[i] = jv[i][0] * k->g[0] + jv[i][1] * k->g[1] + jv[i][2] * k->g[2];
    jq0[i] = jv[i][0] * k->qdd0[0] + jv[i][1] * k->qdd0[1] + jv[i][2] * k->qdd0[2];
    meff += m->mass[i] * (Jg[i][0] * Jg[i][0] + Jg[i][1] * Jg[i][1]) + m->izz[i] * jg[i] * jg[i];
    rhs -= m->mass[i] * ((Jq0[i][0] + cdd0[i][0] - k->grav[0]) * Jg[i][0] +
                         (Jq0[i][1] + cdd0[i][1] - k->grav[1]) * Jg[i][1]) +
           m->izz[i] * jq0[i] * jg[i];
  }
  const double bdd = rhs / meff;
  if (!isfinite(bdd)) return 4;
  double qdd[3];
  for (int j = 0; j < 3; j++) qdd[j] = k->qdd0[j] + k->g[j] * bdd;
  /* pedal reaction: G' lambda = sum_i J_i' m_i (cdd_i - grav) + j_i I_i (j_i . qdd) - Q */
  double rv[3] = {-Q[0], -Q[1], -Q[2]};
  for (int i = 0; i < 3; i++) {
    double acc[2];
    for (int r = 0; r < 2; r++)
      acc[r] = J[i][r][0] * qdd[0] + J[i][r][1] * qdd[1] + J[i][r][2] * qdd[2] + cdd0[i][r] -
               k->grav[r];
    const double ang = jv[i][0] * qdd[0] + jv[i][1] * qdd[1] + jv[i][2] * qdd[2];
    for (int j = 0; j < 3; j++)
      rv[j] += m->mass[i] * (J[i][0][j] * acc[0] + J[i][1][j] * acc[1]) + m->izz[i] * jv[i][j] * ang;
  }
  double GG[2][2] = {{0, 0}, {0, 0}}, Gr[2] = {0, 0};
  for (int r = 0; r < 2; r++) {
    for (int s = 0; s < 2; s++)
      for (int j = 0; j < 3; j++) GG[r][s] += k->G[r][j] * k->G[s][j];
    for (int j = 0; j < 3; j++) Gr[r] += k->G[r][j] * rv[j];
  }
  const double dGG = GG[0][0] * GG[1][1] - GG[0][1] * GG[1][0];
  const double lam[2] = {(GG[1][1] * Gr[0] - GG[0][1] * Gr[1]) / dGG,
                         (-GG[1][0] * Gr[0] + GG[0][0] * Gr[1]) / dGG};
  const double pcrank = -(lam[0] * k->Sd[0] + lam[1] * k->Sd[1]);
  const double ppass = Mp[0] * k->qd[0] + Mp[1] * k->qd[1] + Mp[2] * k->qd[2];
  if (!isfinite(pcrank)) return 4;
  if (ydot) {
    ydot[0] = beta_d;
    ydot[1] = bdd;
    ydot[2 + 2 * na] = pcrank;
    ydot[3 + 2 * na] = ppass;
  }
  if (out) {
    for (int j = 0; j < 3; j++) {
      out->q[j] = k->q[j];
      out->qd[j] = k->qd[j];
      out->qdd[j] = qdd[j];
      out->g[j] = k->g[j];
      out->passive[j] = Mp[j];
      out->mus_moment[j] = Qm[j];
    }
    /* foot on pedal = -lambda, back to the world frame */
    const double ct = in->k ? in->k->ct : cos(m->pelvis_tilt);
    const double st = in->k ? in->k->st : sin(m->pelvis_tilt);
    const double fp[2] = {-lam[0], -lam[1]};
    rot(ct, st, fp, out->pedal_force);
    out->crank_power = pcrank;
    out->crank_torque = pcrank / in->omega;
    out->beta_dd = bdd;
    out->meff = meff;
    double ke = 0.0, pe = 0.0;
    for (int i = 0; i < 3; i++) {
      const double v0 = J[i][0][0] * k->qd[0] + J[i][0][1] * k->qd[1] + J[i][0][2] * k->qd[2];
      const double v1 = J[i][1][0] * k->qd[0] + J[i][1][1] * k->qd[1] + J[i][1][2] * k->qd[2];
      const double wi = jv[i][0] * k->qd[0] + jv[i][1] * k->qd[1] + jv[i][2] * k->qd[2];
      ke += 0.5 * m->mass[i] * (v0 * v0 + v1 * v1) + 0.5 * m->izz[i] * wi * wi;
      pe -= m->mass[i] * (k->grav[0] * c[i][0] + k->grav[1] * c[i][1]);
    }
    out->energy = ke + pe;
    /* d(crank power)/dQ (derived): G' lambda = rv exactly (rv . g = 0 is the equation of motion
     * and g spans the null space of G), so crank power = -lambda . dS/dt = -qd' rv
     * = Q . qd - qd' (M qdd + bias); with d qdd/dQ = g g' / meff,
     *   d(crank power)/dQ = qd - (qd' M g / meff) g,  qd' M g = sum_i m_i (J_i qd).(J_i g)
     *                                                         + I_i (j_i . qd)(j_i . g). */
    double qdMg = 0.0;
    for (int i = 0; i < 3; i++) {
      const double v0 = J[i][0][0] * k->qd[0] + J[i][0][1] * k->qd[1] + J[i][0][2] * k->qd[2];
      const double v1 = J[i][1][0] * k->qd[0] + J[i][1][1] * k->qd[1] + J[i][1][2] * k->qd[2];
      const double wi = jv[i][0] * k->qd[0] + jv[i][1] * k->qd[1] + jv[i][2] * k->qd[2];
      qdMg += m->mass[i] * (v0 * Jg[i][0] + v1 * Jg[i][1]) + m->izz[i] * wi * jg[i];
    }
    for (int j = 0; j < 3; j++) out->dpower_dQ[j] = k->qd[j] - qdMg / meff * k->g[j];
    knee_loads(m, k, P, &sg, qdd, lam, out);
    out->warn_pennation = wpen;
    out->warn_lm = wlm;
  }
  return 0;
}

void co_legconst_init(const co_model *m, co_legconst *k, int knee_table) {
  co_knee_table(m, k, knee_table);
  co_muscle_constants(m, k);
}

/* ---------------------------------------------------------------------------------------------
 * The leg's right-hand side
 * ------------------------------------------------------------------------------------------- */
int co_leg_eval(const co_model *m, const co_legin *in, const double *y, double *ydot,
                co_legout *out) {
  const double beta = y[0], beta_d = y[1];
  if (!isfinite(beta) || !isfinite(beta_d)) return 4;
  /* 1. kinematics: the closed chain at this crank angle and foot angle */
  kin k;
  const int sk = co_kinematics(m, in->k, in->theta, in->omega, in->alpha, beta, beta_d, &k);
  if (sk) return sk;
  pose P;
  co_pose_from_kin(&k, &P);
  /* 2, 3. paths and muscles; generalized forces: muscles + passive */
  double Q[3] = {0, 0, 0}, Qm[3] = {0, 0, 0}, Mp[3] = {0, 0, 0};
  int wpen = 0, wlm = 0;
  const int sm = leg_muscles(m, in, y, &k, &P, ydot, out, Qm, &wpen, &wlm);
  if (sm) return sm;
  if (m->passive_on) co_passive_moments(m->passive_model, k.q, k.qd, m->joint_damping, Mp);
  for (int j = 0; j < 3; j++) Q[j] = Qm[j] + Mp[j];
  /* 4. dynamics */
  return leg_dynamics(m, in, beta_d, &k, &P, Q, Qm, Mp, wpen, wlm, ydot, out);
}
