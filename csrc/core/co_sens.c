/*
 * co_sens.c - forward sensitivities of one leg (co_simulate_sens): the sensitivity right-hand
 * side, the initial sensitivities, the parameter scales and the perturbed crank tables.
 *
 * For a parameter p the sensitivity s = dy/dp obeys s' = J(t, y) s + df/dp (CVODES guide,
 * "Forward sensitivity analysis").  J s is assembled from the leg's structure (every entry is
 * exact up to the difference columns):
 *   row beta:       s_beta_dot
 *   row beta_dot:   f_beta s_beta + f_beta_dot s_beta_dot + sum_i r1_i s_lm_i
 *   row a_i:        (d a_i'/d a_i) s_a_i
 *   row lm_i:       (d lm_i'/d a_i) s_a_i + (d lm_i'/d lm_i) s_lm_i + f_beta s_beta + ...
 *   crank work:     ... + sum_i (dP/dQ . arm_i)(dF_T,i/dlm_i) s_lm_i
 *   passive work:   f_beta s_beta + f_beta_dot s_beta_dot
 *   MT work_i:      ... - (dF_T,i/dlm_i) vmt_i s_lm_i        (P_MT,i = -F_T,i vmt_i)
 * where f_beta, f_beta_dot are difference columns of the whole leg (as in co_arrow_jac), r1_i, the
 * muscle entries and dP/dQ are analytic (co_leg_eval's outputs; co_leg.c derives dP/dQ).
 * Explicit parameter dependence (df/dp):
 *   excitation parameter of group g: rows a_i of that group, (d a_i'/du)(du/dp) from
 *   co_activation_rate_du and co_excitation_grad (derived from eq. 1), and with rigid tendons
 *   rows lm_i too, whose slot then integrates the activation (co_model.h, state layout);
 *   ring parameter: f_theta dtheta/dp + f_omega domega/dp + f_alpha dalpha/dp with difference
 *   columns in the crank inputs and the derivatives of the crank motion at time t from perturbed
 *   crank tables (the period 60/rpm does not depend on the ring, co_crank_init).
 * Initial sensitivities: a(0) = u(0) and lm(0) = equilibrium(u(0), lmt(0)) (rigid tendons:
 * u(0)) depend on the excitation (lmt(0) and beta(0) do not depend on the ring: the crank
 * starts at theta = 0).
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <cvodes/cvodes.h>
#include <nvector/nvector_serial.h>

#include "chainopt/co_model.h"
#include "co_leg_ctx.h"
#include "co_util.h"

/* struct leg_sens, the cached Jacobian entries: co_leg_ctx.h (the adjoint reads them too) */

/* Column `which` of f (0 beta, 1 beta_dot: states; 2 theta, 3 omega, 4 alpha: crank inputs) by
 * forward (or central) differences with a representable step. */
static int fd_column(const leg_ctx *c, leg_sens *s, const co_legin *in, const double *y,
                     int which, double *col) {
  const co_model *m = c->m;
  const int ny = c->ny;
  co_legin pin = *in;
  double x;
  switch (which) {
    case 0: x = y[0]; break;
    case 1: x = y[1]; break;
    case 2: x = in->theta; break;
    case 3: x = in->omega; break;
    default: x = in->alpha; break;
  }
  /* steps: relative to max(1, |x|), except for the crank angle, which enters only through its
   * sine and cosine (the unwrapped angle grows to 2 pi x cycles, and f has curvature on the
   * scale of 1e-2 rad in theta, measured: a step scaled by the unwrapped angle made errors of
   * ~2e-4 in the ring parameters' gradient) */
  const double rel = s->ss->central ? 1e-5 : 1e-7;
  volatile double xh = x + rel * (which == 2 ? 1.0 : co_max(1.0, fabs(x)));
  const double h = xh - x;
  /* f at x + h and (central) x - h; next to the edge of the model's domain (the leg just
   * reaching the pedal) the forward point can fall outside while the state is inside: then
   * the backward difference is used, so that the sensitivities fail only where the
   * simulation does (otherwise CVODES would shrink the step until its step limit) */
  double sgn = 1.0;
  const int npass = s->ss->central ? 2 : 1;
  for (int pass = 0; pass < npass; pass++) {
    double *fout = pass ? s->fm : s->ftmp;
    int code = 1;
    for (int tries = 0; tries < 2 && code; tries++) {
      const double xp = pass ? x - h : x + sgn * h;
      memcpy(s->ytmp, y, sizeof(double) * ny);
      switch (which) {
        case 0: s->ytmp[0] = xp; break;
        case 1: s->ytmp[1] = xp; break;
        case 2: pin.theta = xp; break;
        case 3: pin.omega = xp; break;
        default: pin.alpha = xp; break;
      }
      s->nevals++;
      code = co_leg_eval(m, &pin, s->ytmp, fout, NULL);
      if (!code || pass || s->ss->central) break;
      sgn = -1.0; /* the forward point failed: try the backward one */
    }
    if (code) return 1;
  }
  if (s->ss->central)
    for (int r = 0; r < ny; r++) col[r] = (s->ftmp[r] - s->fm[r]) / (2.0 * h);
  else
    for (int r = 0; r < ny; r++) col[r] = sgn * (s->ftmp[r] - s->f0[r]) / h;
  return 0;
}

/* The staggered corrector iterates on the sensitivities at a fixed (t, y), and the adjoint's
 * backward problem (co_adjoint.c) calls its functions several times at one t: the Jacobian
 * entries are computed once per (t, y) and reused by the later calls. */
int co_sens_entries(const leg_ctx *c, leg_sens *s, double t, const co_legin *in, const double *yv,
                    int ncol) {
  const co_model *m = c->m;
  const int na = c->na, ny = c->ny;
  const int fresh = !(s->cached && t == s->tlast && !memcmp(yv, s->ylast, sizeof(double) * ny));
  if (!fresh) return 0;
  s->cached = 0;
  s->nevals++;
  if (co_leg_eval(m, in, yv, s->f0, &s->out)) return 1; /* recoverable */
  for (int col = 0; col < ncol; col++)
    if (fd_column(c, s, in, yv, col, s->fc[col])) return 1;
  const co_legout *o = &s->out;
  for (int i = 0; i < na; i++) {
    double dda;
    co_activation_rate(m->activation_form, o->u[i], yv[2 + i], m->tau_act, m->tau_deact, &dda);
    s->aa[i] = dda;
    s->dadu[i] = co_activation_rate_du(m->activation_form, o->u[i], yv[2 + i], m->tau_act, m->tau_deact);
    s->dadu_l[i] = (m->muscles_on && m->rigid_tendon)
                       ? co_activation_rate_du(m->activation_form, o->u[i], yv[2 + na + i],
                                               m->tau_act, m->tau_deact)
                       : 0.0;
    if (m->muscles_on) {
      const double *arm = o->arm[i];
      s->la[i] = o->dlmd_da[i];
      s->ll[i] = o->dlmd_dlm[i];
      s->r1[i] = (arm[0] * o->g[0] + arm[1] * o->g[1] + arm[2] * o->g[2]) * o->dft_dlm[i] / o->meff;
      s->dpc[i] = (arm[0] * o->dpower_dQ[0] + arm[1] * o->dpower_dQ[1] +
                   arm[2] * o->dpower_dQ[2]) * o->dft_dlm[i];
      s->dpm[i] = -o->dft_dlm[i] * o->vmt[i];
    } else {
      s->la[i] = s->ll[i] = s->r1[i] = s->dpc[i] = s->dpm[i] = 0.0;
    }
  }
  memcpy(s->ylast, yv, sizeof(double) * ny);
  s->tlast = t;
  s->cached = 1;
  return 0;
}

void co_sens_crank_rates(const leg_ctx *c, const sens_setup *ss, double t, const co_legin *in,
                         double dcr[CO_NRING][3]) {
  for (int k = 0; k < ss->nring; k++) {
    const double *w = ss->wt[k];
    double th[2], om[2], al[2];
    for (int j = 0; j < 2; j++) co_crank_at_time(ss->tab[k][j], t, &th[j], &om[j], &al[j]);
    const double th0 = in->theta - c->theta_off;
    dcr[k][0] = w[0] * th0 + w[1] * th[0] + w[2] * th[1];
    dcr[k][1] = w[0] * in->omega + w[1] * om[0] + w[2] * om[1];
    dcr[k][2] = w[0] * in->alpha + w[1] * al[0] + w[2] * al[1];
  }
}

static int sens_rhs(int ns, sunrealtype t, N_Vector y, N_Vector ydot, N_Vector *yS,
                    N_Vector *ySdot, void *ud, N_Vector tmp1, N_Vector tmp2) {
  (void)ydot;
  (void)tmp1;
  (void)tmp2;
  leg_ctx *c = (leg_ctx *)ud;
  leg_sens *s = c->sens;
  const sens_setup *ss = s->ss;
  const co_model *m = c->m;
  const int na = c->na, ny = c->ny, nexc = ss->nexc;
  co_legin in;
  co_leg_input(c, t, &in);
  const double *yv = NV_DATA_S(y);
  if (co_sens_entries(c, s, t, &in, yv, ss->nring ? 5 : 2)) return 1; /* recoverable */
  double du[CO_NGROUP][4];
  if (nexc)
    for (int g = 0; g < CO_NGROUP; g++) co_excitation_grad(in.exc + 4 * g, in.phase, du[g]);
  double dcr[CO_NRING][3] = {{0}};
  co_sens_crank_rates(c, ss, t, &in, dcr);
  const double *fb = s->fc[0], *fbd = s->fc[1];
  for (int p = 0; p < ns; p++) {
    const double *sv = NV_DATA_S(yS[p]);
    double *dv = NV_DATA_S(ySdot[p]);
    const double s0 = sv[0], s1 = sv[1];
    for (int r = 0; r < ny; r++) dv[r] = fb[r] * s0 + fbd[r] * s1;
    dv[0] = s1; /* beta' = beta_dot exactly */
    double dw = 0.0, db = 0.0;
    for (int i = 0; i < na; i++) {
      const double sa = sv[2 + i], sl = sv[2 + na + i];
      dv[2 + i] = s->aa[i] * sa;
      dv[2 + na + i] += s->la[i] * sa + s->ll[i] * sl;
      dv[4 + 2 * na + i] += s->dpm[i] * sl;
      db += s->r1[i] * sl;
      dw += s->dpc[i] * sl;
    }
    dv[1] += db;
    dv[2 + 2 * na] += dw;
    if (p < nexc) {
      const int g = p / 4, q = p % 4;
      for (int i = 0; i < na; i++)
        if (m->act[i].group == g) {
          dv[2 + i] += s->dadu[i] * du[g][q];
          dv[2 + na + i] += s->dadu_l[i] * du[g][q];
        }
    } else {
      const double *d = dcr[p - nexc];
      const double *ft = s->fc[2], *fo = s->fc[3], *fa = s->fc[4];
      for (int r = 0; r < ny; r++) dv[r] += ft[r] * d[0] + fo[r] * d[1] + fa[r] * d[2];
    }
  }
  return 0;
}

/* Initial sensitivities of one leg: a(0) = u(0), lm(0) = equilibrium(u(0), lmt(0)). */
void co_sens_initial(const leg_ctx *c, const sens_setup *ss, const co_legin *in,
                     const double *lmt0, N_Vector *yS) {
  const co_model *m = c->m;
  const int na = c->na;
  for (int p = 0; p < ss->ns; p++) N_VConst(0.0, yS[p]);
  if (!ss->nexc) return;
  for (int i = 0; i < na; i++) {
    const int g = m->act[i].group;
    double du[4];
    const double u = co_excitation_grad(in->exc + 4 * g, in->phase, du);
    double dlm = 0.0;
    if (m->muscles_on && m->rigid_tendon) {
      dlm = 1.0; /* the slot starts at the activation (co_model.h, state layout) */
    } else if (m->muscles_on) {
      /* d lm_eq / d a by central differences (one-sided at the bounds of a); the equilibrium
       * is bisected to 1e-14, so a step of 1e-6 leaves ~1e-8 of relative error */
      const double h = 1e-6;
      const double lo = co_max(0.0, u - h), hi = co_min(1.0, u + h);
      if (hi > lo)
        dlm = (co_muscle_equilibrium(m, i, hi, lmt0[i]) -
               co_muscle_equilibrium(m, i, lo, lmt0[i])) / (hi - lo);
    }
    for (int q = 0; q < 4; q++) {
      double *sv = NV_DATA_S(yS[4 * g + q]);
      sv[2 + i] = du[q];
      sv[2 + na + i] = dlm * du[q];
    }
  }
}

/* the ring of parameter vector r (a, b, n1, n2, phi), normalized if perimeter > 0 */
static int ring_from(const double r[CO_NRING], double perimeter, co_ring *out, char *err,
                     size_t errsz) {
  *out = CO_RING_SE(r[0], r[1], r[2], r[3], r[4]);
  if (perimeter > 0) return co_ring_normalize(out, perimeter, err, errsz);
  return co_ring_check(out, err, errsz);
}

int co_sens_prepare(const co_ring *ring, const co_simopts *o, const co_sensopts *sopt,
                    co_ring *base, sens_setup *ss, co_crank **tabs_out, int *ntab_out,
                    co_sensresult *sres, char *err, size_t errsz) {
  int st = CO_OK;
  *tabs_out = NULL;
  *ntab_out = 0;
  if (!(sopt->perimeter >= 0) || !isfinite(sopt->perimeter))
    return co_seterr(err, errsz, CO_ERR_ARG, "perimeter = %g must be >= 0 and finite",
                     sopt->perimeter);
  if (sopt->adjoint != 0 && sopt->adjoint != 1)
    return co_seterr(err, errsz, CO_ERR_ARG, "adjoint = %d must be 0 or 1", sopt->adjoint);
  if (sopt->checkpoint_steps < 0 || sopt->checkpoint_steps > 1000000)
    return co_seterr(err, errsz, CO_ERR_ARG, "checkpoint_steps = %d must be in [0, 1000000]",
                     sopt->checkpoint_steps);
  if (sopt->threads < 1 || sopt->threads > 2)
    return co_seterr(err, errsz, CO_ERR_ARG, "threads = %d must be 1 or 2", sopt->threads);
  if (!(sopt->ring_step >= 0) || !(sopt->ring_step < 0.01))
    return co_seterr(err, errsz, CO_ERR_ARG, "ring_step = %g must be in [0, 0.01)",
                     sopt->ring_step);
  if (sopt->ring && ring->kind != CO_RING_SUPERELLIPSE)
    return co_seterr(err, errsz, CO_ERR_ARG,
                     "ring sensitivities need a superellipse ring (eq. 2); this ring is of "
                     "kind %d: request the excitation sensitivities only",
                     ring->kind);
  const double r0[CO_NRING] = {ring->a, ring->b, ring->n1, ring->n2, ring->phi};
  if (ring->kind == CO_RING_SUPERELLIPSE) {
    st = ring_from(r0, sopt->perimeter, base, err, errsz);
  } else {
    *base = *ring;
    st = sopt->perimeter > 0 ? co_ring_normalize(base, sopt->perimeter, err, errsz)
                             : co_ring_check(base, err, errsz);
  }
  if (st) return st;
  memset(ss, 0, sizeof *ss);
  ss->nexc = sopt->exc ? CO_NEXC : 0;
  ss->nring = sopt->ring ? CO_NRING : 0;
  ss->ns = ss->nexc + ss->nring;
  ss->errcon = sopt->errcon;
  ss->central = sopt->central;
  ss->adjoint = sopt->adjoint;
  ss->adj_steps = sopt->checkpoint_steps;
  sres->nexc = ss->nexc;
  sres->nring = ss->nring;
  /* parameter scales (the typical change of each parameter; CVodeSetSensParams' pbar): A 1,
   * mu 0.1 cycle, sigma and n their values (floors 0.02 and 1), ring a, b their values, the
   * exponents 1, phi 1 rad */
  for (int g = 0; g < CO_NGROUP && ss->nexc; g++) {
    const double *p = o->exc + 4 * g;
    ss->pbar[4 * g] = 1.0;
    ss->pbar[4 * g + 1] = 0.1;
    ss->pbar[4 * g + 2] = co_max(0.02, p[2]);
    ss->pbar[4 * g + 3] = co_max(1.0, p[3]);
  }
  for (int k = 0; k < ss->nring; k++)
    ss->pbar[ss->nexc + k] = (k < 2) ? fabs(r0[k]) : 1.0;
  /* base and perturbed crank tables: one pair per ring parameter, central differences where
   * both perturbed rings are valid, else second-order one-sided ones with the base table */
  const double step = sopt->ring_step > 0 ? sopt->ring_step : 1e-5;
  const int ntab = 1 + 2 * ss->nring;
  *ntab_out = ntab;
  co_crank *tabs = (co_crank *)malloc(sizeof(co_crank) * (size_t)ntab);
  *tabs_out = tabs;
  if (!tabs) return co_seterr(err, errsz, CO_ERR_NOMEM, "out of memory (crank tables)");
  st = co_crank_init(&tabs[0], base, o->mode, o->run_angle, o->cadence_rpm, o->nodes, 0.0, err,
                     errsz);
  for (int k = 0; k < ss->nring && !st; k++) {
    const double h = (k < 2) ? step * fabs(r0[k]) : step;
    static const double off[3][2] = {{1, -1}, {-1, -2}, {1, 2}};
    static const double wts[3][3] = {{0, 0.5, -0.5}, {1.5, -2, 0.5}, {-1.5, 2, -0.5}};
    int ok = 0;
    for (int sc = 0; sc < 3 && !ok; sc++) {
      ok = 1;
      for (int j = 0; j < 2 && ok; j++) {
        double rp[CO_NRING];
        memcpy(rp, r0, sizeof rp);
        rp[k] += off[sc][j] * h;
        co_ring rr;
        ok = !ring_from(rp, sopt->perimeter, &rr, NULL, 0) &&
             !co_crank_init(&tabs[1 + 2 * k + j], &rr, o->mode, o->run_angle, o->cadence_rpm,
                            o->nodes, 0.0, NULL, 0);
      }
      if (ok) {
        sres->ring_stencil[k] = sc;
        for (int j = 0; j < 3; j++) ss->wt[k][j] = wts[sc][j] / h;
        ss->tab[k][0] = &tabs[1 + 2 * k];
        ss->tab[k][1] = &tabs[2 + 2 * k];
      }
    }
    if (!ok)
      st = co_seterr(err, errsz, CO_ERR_ARG,
                     "ring parameter %d = %g: no valid perturbed ring for its derivative", k,
                     r0[k]);
  }
  return st;
}

void co_sens_layout(leg_sens *s, const sens_setup *ss, double *work, int ny) {
  s->ss = ss;
  s->f0 = work;
  for (int j = 0; j < 5; j++) s->fc[j] = work + (size_t)(1 + j) * ny;
  s->ytmp = work + 6 * (size_t)ny;
  s->ftmp = work + 7 * (size_t)ny;
  s->fm = work + 8 * (size_t)ny;
  s->ylast = work + 9 * (size_t)ny;
}

int co_sens_attach(void *mem, leg_ctx *c, const sens_setup *ss, N_Vector y, const co_legin *in,
                   const double *lmt0, N_Vector **yS_out, N_Vector **ySo_out, char *err,
                   size_t errsz) {
  const int ny = c->ny;
  leg_sens *sn = (leg_sens *)calloc(1, sizeof(leg_sens));
  double *swork = sn ? (double *)calloc(CO_SENS_WORK(ny), sizeof(double)) : NULL;
  if (sn) sn->f0 = swork;
  c->sens = sn;
  N_Vector *yS = N_VCloneVectorArray(ss->ns, y);
  N_Vector *ySo = N_VCloneVectorArray(ss->ns, y);
  *yS_out = yS;
  *ySo_out = ySo;
  if (!sn || !swork || !yS || !ySo)
    return co_seterr(err, errsz, CO_ERR_NOMEM, "out of memory (sensitivities)");
  co_sens_layout(sn, ss, swork, ny);
  co_sens_initial(c, ss, in, lmt0, yS);
  /* staggered corrector: the state converges first, then the (linear) sensitivity systems
   * with the same Newton matrix; cheaper than the simultaneous corrector here (measured:
   * the simultaneous one re-evaluates the Jacobian columns at every state iterate) */
  int flag = CVodeSensInit(mem, ss->ns, CV_STAGGERED, sens_rhs, yS);
  if (!flag) flag = CVodeSetSensParams(mem, NULL, (sunrealtype *)ss->pbar, NULL);
  if (!flag) flag = CVodeSensEEtolerances(mem);
  if (!flag) flag = CVodeSetSensErrCon(mem, ss->errcon ? SUNTRUE : SUNFALSE);
  if (flag)
    return co_seterr(err, errsz, CO_ERR_CVODE, "CVODES sensitivity set-up failed: %s", c->msg);
  return CO_OK;
}

void co_sens_stats(void *mem, const leg_ctx *c, int leg, co_sensresult *sres) {
  long v;
  CVodeGetSensNumRhsEvals(mem, &v);
  sres->nfsens[leg] = v;
  sres->nevals[leg] = c->sens->nevals;
  CVodeGetSensNumErrTestFails(mem, &v);
  sres->nsens_errfails[leg] = v;
  CVodeGetSensNumNonlinSolvIters(mem, &v);
  sres->nsens_niters[leg] = v;
  CVodeGetSensNumNonlinSolvConvFails(mem, &v);
  sres->nsens_ncfails[leg] = v;
}

size_t co_sens_bytes(int ny, int ns) {
  return sizeof(leg_sens) + sizeof(double) * CO_SENS_WORK(ny) +
         2 * sizeof(double) * (size_t)ns * (size_t)ny;
}

void co_sens_free(leg_ctx *c, const sens_setup *ss, N_Vector *yS, N_Vector *ySo) {
  if (yS) N_VDestroyVectorArray(yS, ss->ns);
  if (ySo) N_VDestroyVectorArray(ySo, ss->ns);
  if (c->sens) {
    free(c->sens->f0);
    free(c->sens);
    c->sens = NULL;
  }
}
