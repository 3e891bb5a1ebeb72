/*
 * co_simulate.c - forward-dynamic simulation of both legs with SUNDIALS CVODES (BDF, Newton).
 *
 * The legs do not interact (pelvis fixed, crank prescribed), so each is its own ODE system of
 * CO_LEG_NY(nact) states, integrated from a documented initial state over `cycles` crank
 * revolutions; the last revolution is analysed (Rankin & Neptune 2008, sec. 2.4).
 *
 * Linear solver: the Newton matrix I - gamma J has an arrow structure (each muscle's states
 * couple only to its own leg's coordinate beta): rows a_i depend on a_i; rows lm_i on a_i, lm_i
 * and beta; row beta_dot on beta, beta_dot and every lm_i; the work integrals are quadratures
 * (their Jacobian rows are left zero, which makes their Newton update a fixed-point update).
 * CO_LS_ARROW stores only those entries (a custom SUNMatrix) and eliminates the muscle blocks
 * onto the 2 x 2 (beta, beta_dot) block in O(nact), with an analytic Jacobian (finite
 * differences only for the two beta columns); CO_LS_DENSE is SUNDIALS' dense solver with its
 * difference-quotient Jacobian, kept as a reference.
 */
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cvodes/cvodes.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_linearsolver.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "chainopt/co_model.h"
#include "co_sundials_compat.h"
#include "co_util.h"

typedef struct leg_ctx {
  const co_model *m;
  const co_crank *crank;
  const co_simopts *opt;
  double theta_off, phase_off;
  int na, ny;
  long nrhs_jac;
  int last_domain;     /* last domain error of the RHS (co_leg_eval code) */
  double last_domain_t;
  char msg[400];
  /* arrow solver factors */
  double *d, *e; /* arrow solver: the muscle rows' beta and beta_dot columns over ll */
  double S[2][2], det;
  double *ytmp, *ftmp;
  co_legout out;
  struct leg_sens *sens; /* forward sensitivities (co_simulate_sens), NULL otherwise */
} leg_ctx;

static void leg_input(const leg_ctx *c, double t, co_legin *in) {
  double th, w, al;
  co_crank_at_time(c->crank, t, &th, &w, &al);
  in->theta = th + c->theta_off;
  in->omega = w;
  in->alpha = al;
  in->phase = t / c->crank->period + c->phase_off;
  in->exc = c->opt->exc;
}

static int rhs(sunrealtype t, N_Vector y, N_Vector ydot, void *ud) {
  leg_ctx *c = (leg_ctx *)ud;
  co_legin in;
  leg_input(c, t, &in);
  double *f = NV_DATA_S(ydot);
  int code = co_leg_eval(c->m, &in, NV_DATA_S(y), f, NULL);
  for (int i = 0; !code && i < c->ny; i++)
    if (!isfinite(f[i])) code = CO_DOMAIN_NONFINITE;
  if (code) {
    c->last_domain = code;
    c->last_domain_t = t;
    return 1; /* recoverable: CVODE retries with a smaller step */
  }
  return 0;
}

/* ---------------------------------------------------------------------------------------------
 * The arrow matrix: a SUNMatrix that stores only the structurally nonzero entries of the leg's
 * Jacobian (and of the Newton matrix I - gamma J built from it by SUNMatScaleAddI):
 *   c0, c1   the beta and beta_dot columns (all rows; activation rows are zero),
 *   aa[i]    d a_i' / d a_i,  la[i] d lm_i' / d a_i,  ll[i] d lm_i' / d lm_i,
 *   r1[i]    d beta_dot' / d lm_i,
 *   dq[r]    the diagonal of the quadrature rows (work integrals; their Jacobian rows are left
 *            zero, which makes their Newton update a fixed-point update).
 * CVODE only clones, zeroes, copies and scale-adds it; every operation is O(nact).
 * ------------------------------------------------------------------------------------------- */
typedef struct arrow_mat {
  int na, ny;
  double *c0, *c1, *aa, *la, *ll, *r1, *dq;
  double buf[]; /* 2 ny + 4 na + (ny - 2 - 2 na) values */
} arrow_mat;

#define AM(A) ((arrow_mat *)(A)->content)

static size_t arrow_mat_len(int na, int ny) { return (size_t)(2 * ny + 4 * na + (ny - 2 - 2 * na)); }

static SUNMatrix_ID arrow_mat_getid(SUNMatrix A) {
  (void)A;
  return SUNMATRIX_CUSTOM;
}

static void arrow_mat_destroy(SUNMatrix A) {
  if (!A) return;
  free(A->content);
  A->content = NULL;
  SUNMatFreeEmpty(A);
}

static int arrow_mat_zero(SUNMatrix A) {
  arrow_mat *M = AM(A);
  memset(M->buf, 0, sizeof(double) * arrow_mat_len(M->na, M->ny));
  return 0;
}

static int arrow_mat_copy(SUNMatrix A, SUNMatrix B) {
  const arrow_mat *MA = AM(A);
  arrow_mat *MB = AM(B);
  if (MA->na != MB->na || MA->ny != MB->ny) return SUNMAT_ILL_INPUT;
  memcpy(MB->buf, MA->buf, sizeof(double) * arrow_mat_len(MA->na, MA->ny));
  return 0;
}

/* A = c A + I */
static int arrow_mat_scaleaddi(sunrealtype cc, SUNMatrix A) {
  arrow_mat *M = AM(A);
  const size_t n = arrow_mat_len(M->na, M->ny);
  for (size_t k = 0; k < n; k++) M->buf[k] *= cc;
  M->c0[0] += 1.0;
  M->c1[1] += 1.0;
  for (int i = 0; i < M->na; i++) {
    M->aa[i] += 1.0;
    M->ll[i] += 1.0;
  }
  for (int r = 0; r < M->ny - 2 - 2 * M->na; r++) M->dq[r] += 1.0;
  return 0;
}

static int arrow_mat_space(SUNMatrix A, long *lrw, long *liw) {
  const arrow_mat *M = AM(A);
  *lrw = (long)arrow_mat_len(M->na, M->ny);
  *liw = 2;
  return 0;
}

static SUNMatrix arrow_mat_new(SUNContext ctx, int na, int ny);

static SUNMatrix arrow_mat_clone(SUNMatrix A) {
  return arrow_mat_new(A->sunctx, AM(A)->na, AM(A)->ny);
}

static SUNMatrix arrow_mat_new(SUNContext ctx, int na, int ny) {
  SUNMatrix A = SUNMatNewEmpty(ctx);
  if (!A) return NULL;
  const size_t n = arrow_mat_len(na, ny);
  arrow_mat *M = (arrow_mat *)calloc(1, sizeof(arrow_mat) + sizeof(double) * n);
  if (!M) {
    SUNMatFreeEmpty(A);
    return NULL;
  }
  M->na = na;
  M->ny = ny;
  M->c0 = M->buf;
  M->c1 = M->c0 + ny;
  M->aa = M->c1 + ny;
  M->la = M->aa + na;
  M->ll = M->la + na;
  M->r1 = M->ll + na;
  M->dq = M->r1 + na;
  A->content = M;
  A->ops->getid = arrow_mat_getid;
  A->ops->clone = arrow_mat_clone;
  A->ops->destroy = arrow_mat_destroy;
  A->ops->zero = arrow_mat_zero;
  A->ops->copy = arrow_mat_copy;
  A->ops->scaleaddi = arrow_mat_scaleaddi;
  A->ops->space = arrow_mat_space;
  return A;
}

/* The structured Jacobian (into an arrow matrix, which CVODE has zeroed): the muscle entries
 * analytically (co_leg_eval's implicit derivatives, checked against differences in the tests),
 * the two beta columns by forward differences of the whole leg. */
static int jac(sunrealtype t, N_Vector y, N_Vector fy, SUNMatrix J, void *ud, N_Vector t1,
               N_Vector t2, N_Vector t3) {
  (void)t1;
  (void)t2;
  (void)t3;
  leg_ctx *c = (leg_ctx *)ud;
  const co_model *m = c->m;
  const int na = c->na, ny = c->ny;
  arrow_mat *M = AM(J);
  co_legin in;
  leg_input(c, t, &in);
  const double *yv = NV_DATA_S(y), *f0 = NV_DATA_S(fy);
  if (co_leg_eval(m, &in, yv, NULL, &c->out)) return 1;
  const co_legout *o = &c->out;
  for (int i = 0; i < na; i++) {
    double dda;
    co_activation_rate(o->u[i], yv[2 + i], m->tau_act, m->tau_deact, &dda);
    M->aa[i] = dda;
    if (m->muscles_on) {
      M->la[i] = o->dlmd_da[i];
      M->ll[i] = o->dlmd_dlm[i];
      const double rho = o->arm[i][0] * o->g[0] + o->arm[i][1] * o->g[1] + o->arm[i][2] * o->g[2];
      M->r1[i] = rho * o->dft_dlm[i] / o->meff;
    }
  }
  for (int col = 0; col < 2; col++) {
    double *cv = col ? M->c1 : M->c0;
    memcpy(c->ytmp, yv, sizeof(double) * ny);
    const double h = 1e-7 * co_max(1.0, fabs(yv[col]));
    c->ytmp[col] += h;
    if (co_leg_eval(m, &in, c->ytmp, c->ftmp, NULL)) return 1;
    c->nrhs_jac++;
    for (int r = 0; r < 2 + 2 * na; r++) {
      if (r >= 2 && r < 2 + na) continue; /* activations do not depend on beta */
      cv[r] = (c->ftmp[r] - f0[r]) / h;
    }
  }
  M->c0[0] = 0.0; /* beta' = beta_dot exactly */
  M->c1[0] = 1.0;
  return 0;
}

/* ---------------------------------------------------------------------------------------------
 * The arrow linear solver: eliminates the muscle blocks onto the (beta, beta_dot) block.
 * With x = (x0, x1, xa_i, xl_i):  row a_i: aa xa = b;  row lm_i: la xa + ll xl + c0 x0 + c1 x1 = b;
 * row beta_dot: c0 x0 + c1 x1 + sum r1 xl = b;  row beta: c0 x0 + c1 x1 = b.
 * ------------------------------------------------------------------------------------------- */
static SUNLinearSolver_Type arrow_gettype(SUNLinearSolver S) {
  (void)S;
  return SUNLINEARSOLVER_DIRECT;
}
static SUNLinearSolver_ID arrow_getid(SUNLinearSolver S) {
  (void)S;
  return SUNLINEARSOLVER_CUSTOM;
}
static int arrow_initialize(SUNLinearSolver S) {
  (void)S;
  return 0;
}

static int arrow_setup(SUNLinearSolver S, SUNMatrix A) {
  leg_ctx *c = (leg_ctx *)S->content;
  const arrow_mat *M = AM(A);
  const int na = c->na;
  double s10 = M->c0[1], s11 = M->c1[1];
  for (int i = 0; i < na; i++) {
    const int il = 2 + na + i;
    if (M->aa[i] == 0.0 || M->ll[i] == 0.0) return 1; /* recoverable: CVODE retries */
    c->d[i] = M->c0[il] / M->ll[i];
    c->e[i] = M->c1[il] / M->ll[i];
    s10 -= M->r1[i] * c->d[i];
    s11 -= M->r1[i] * c->e[i];
  }
  c->S[0][0] = M->c0[0];
  c->S[0][1] = M->c1[0];
  c->S[1][0] = s10;
  c->S[1][1] = s11;
  const double det = c->S[0][0] * c->S[1][1] - c->S[0][1] * c->S[1][0];
  if (!(fabs(det) > 0.0) || !isfinite(det)) return 1;
  c->det = det;
  return 0;
}

static int arrow_solve(SUNLinearSolver S, SUNMatrix A, N_Vector x, N_Vector b, sunrealtype tol) {
  (void)tol;
  leg_ctx *c = (leg_ctx *)S->content;
  const arrow_mat *M = AM(A);
  const int na = c->na, ny = c->ny;
  double *xv = NV_DATA_S(x);
  const double *bv = NV_DATA_S(b);
  double r1 = bv[1];
  for (int i = 0; i < na; i++) {
    const int ia = 2 + i, il = 2 + na + i;
    xv[ia] = bv[ia] / M->aa[i];
    xv[il] = (bv[il] - M->la[i] * xv[ia]) / M->ll[i]; /* minus d_i x0 + e_i x1 below */
    r1 -= M->r1[i] * xv[il];
  }
  const double r0 = bv[0];
  const double x0 = (c->S[1][1] * r0 - c->S[0][1] * r1) / c->det;
  const double x1 = (-c->S[1][0] * r0 + c->S[0][0] * r1) / c->det;
  xv[0] = x0;
  xv[1] = x1;
  for (int i = 0; i < na; i++) xv[2 + na + i] -= c->d[i] * x0 + c->e[i] * x1;
  for (int r = 2 + 2 * na; r < ny; r++) xv[r] = bv[r] / M->dq[r - 2 - 2 * na];
  return 0;
}

static int arrow_free(SUNLinearSolver S) {
  if (S) {
    S->content = NULL;
    SUNLinSolFreeEmpty(S);
  }
  return 0;
}

static SUNLinearSolver arrow_create(SUNContext ctx, leg_ctx *c) {
  SUNLinearSolver S = SUNLinSolNewEmpty(ctx);
  if (!S) return NULL;
  S->ops->gettype = arrow_gettype;
  S->ops->getid = arrow_getid;
  S->ops->initialize = arrow_initialize;
  S->ops->setup = arrow_setup;
  S->ops->solve = arrow_solve;
  S->ops->free = arrow_free;
  S->content = c;
  return S;
}

/* ---------------------------------------------------------------------------------------------
 * Forward sensitivities (co_simulate_sens).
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
 * where f_beta, f_beta_dot are difference columns of the whole leg (as in jac()), r1_i, the
 * muscle entries and dP/dQ are analytic (co_leg_eval's outputs; co_leg.c derives dP/dQ).
 * Explicit parameter dependence (df/dp):
 *   excitation parameter of group g: rows a_i of that group, (d a_i'/du)(du/dp) from
 *   co_activation_rate_du and co_excitation_grad (derived from eq. 1);
 *   ring parameter: f_theta dtheta/dp + f_omega domega/dp + f_alpha dalpha/dp with difference
 *   columns in the crank inputs and the derivatives of the crank motion at time t from perturbed
 *   crank tables (the period 60/rpm does not depend on the ring, co_crank_init).
 * Initial sensitivities: a(0) = u(0) and lm(0) = equilibrium(u(0), lmt(0)) depend on the
 * excitation (lmt(0) and beta(0) do not depend on the ring: the crank starts at theta = 0).
 * ------------------------------------------------------------------------------------------- */
typedef struct sens_setup {
  int nexc, nring, ns, errcon, central;
  const co_crank *tab[CO_NRING][2];    /* perturbed crank tables per ring parameter */
  double wt[CO_NRING][3];              /* d/dp = wt0 base + wt1 tab0 + wt2 tab1 */
  double pbar[CO_NSENS];               /* parameter scales for the sensitivity tolerances */
} sens_setup;

typedef struct leg_sens {
  const sens_setup *ss;
  double *f0, *fc[5]; /* f(t, y) and its columns in beta, beta_dot, theta, omega, alpha */
  double *ytmp, *ftmp, *fm;
  double *ylast, tlast; /* (t, y) of the cached Jacobian entries below */
  int cached;
  double aa[CO_MAX_ACT], la[CO_MAX_ACT], ll[CO_MAX_ACT], r1[CO_MAX_ACT], dpc[CO_MAX_ACT],
      dpm[CO_MAX_ACT], dadu[CO_MAX_ACT];
  co_legout out;
  long nevals;
} leg_sens;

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
  leg_input(c, t, &in);
  const double *yv = NV_DATA_S(y);
  /* The staggered corrector iterates on the sensitivities at a fixed (t, y): the Jacobian
   * entries are computed once per (t, y) and reused by the later iterations. */
  const int fresh = !(s->cached && t == s->tlast && !memcmp(yv, s->ylast, sizeof(double) * ny));
  if (fresh) {
    s->cached = 0;
    s->nevals++;
    if (co_leg_eval(m, &in, yv, s->f0, &s->out)) return 1; /* recoverable */
    const int ncol = ss->nring ? 5 : 2;
    for (int col = 0; col < ncol; col++)
      if (fd_column(c, s, &in, yv, col, s->fc[col])) return 1;
  }
  const co_legout *o = &s->out;
  for (int i = 0; fresh && i < na; i++) {
    double dda;
    co_activation_rate(o->u[i], yv[2 + i], m->tau_act, m->tau_deact, &dda);
    s->aa[i] = dda;
    s->dadu[i] = co_activation_rate_du(o->u[i], yv[2 + i], m->tau_act, m->tau_deact);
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
  if (fresh) {
    memcpy(s->ylast, yv, sizeof(double) * ny);
    s->tlast = t;
    s->cached = 1;
  }
  double du[CO_NGROUP][4];
  if (nexc)
    for (int g = 0; g < CO_NGROUP; g++) co_excitation_grad(in.exc + 4 * g, in.phase, du[g]);
  double dcr[CO_NRING][3] = {{0}};
  for (int k = 0; k < ss->nring; k++) {
    const double *w = ss->wt[k];
    double th[2], om[2], al[2];
    for (int j = 0; j < 2; j++) co_crank_at_time(ss->tab[k][j], t, &th[j], &om[j], &al[j]);
    const double th0 = in.theta - c->theta_off;
    dcr[k][0] = w[0] * th0 + w[1] * th[0] + w[2] * th[1];
    dcr[k][1] = w[0] * in.omega + w[1] * om[0] + w[2] * om[1];
    dcr[k][2] = w[0] * in.alpha + w[1] * al[0] + w[2] * al[1];
  }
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
        if (m->act[i].group == g) dv[2 + i] += s->dadu[i] * du[g][q];
    } else {
      const double *d = dcr[p - nexc];
      const double *ft = s->fc[2], *fo = s->fc[3], *fa = s->fc[4];
      for (int r = 0; r < ny; r++) dv[r] += ft[r] * d[0] + fo[r] * d[1] + fa[r] * d[2];
    }
  }
  return 0;
}

/* Initial sensitivities of one leg: a(0) = u(0), lm(0) = equilibrium(u(0), lmt(0)). */
static void sens_initial(const leg_ctx *c, const sens_setup *ss, const co_legin *in,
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
    if (m->muscles_on) {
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

/* ---------------------------------------------------------------------------------------------
 * SUNDIALS messages go to the leg context, never to stderr.
 * ------------------------------------------------------------------------------------------- */
#if SUNDIALS_VERSION_MAJOR >= 7
static void err_handler(int line, const char *func, const char *file, const char *msg,
                        SUNErrCode code, void *data, SUNContext ctx) {
  (void)line;
  (void)file;
  (void)code;
  (void)ctx;
  leg_ctx *c = (leg_ctx *)data;
  snprintf(c->msg, sizeof c->msg, "%s: %s", func, msg);
}
#else
static void err_handler(int code, const char *module, const char *func, char *msg, void *data) {
  (void)code;
  (void)module;
  leg_ctx *c = (leg_ctx *)data;
  snprintf(c->msg, sizeof c->msg, "%s: %s", func, msg);
}
#endif

/* one recorded row: every channel of CO_REC_SCALARS and CO_REC_PER_ACT (co_model.h) */
static void record_row(const co_model *m, const co_legin *in, const double *y, const co_legout *o,
                       double *row) {
  const int na = m->nact;
#define CO_REC_PUT_(name, width, doc, value) \
  for (int j = 0; j < (width); j++) row[CO_REC_##name + j] = (value);
  CO_REC_SCALARS(CO_REC_PUT_)
#undef CO_REC_PUT_
  for (int i = 0; i < na; i++) {
    double *r = row + CO_REC_NSCALAR + CO_REC_NPERACT * i;
#define CO_RECA_PUT_(name, width, doc, value) \
  for (int j = 0; j < (width); j++) r[CO_RECA_##name + j] = (value);
    CO_REC_PER_ACT(CO_RECA_PUT_)
#undef CO_RECA_PUT_
  }
}

/* One leg; `ss` (NULL for a plain simulation) adds forward sensitivities, whose mean-power
 * gradient and counters go to sres (grad into sres->leg_grad[leg]). */
static int simulate_leg(const co_model *m, const co_crank *crank, const co_simopts *opt, int leg,
                        double left_phase, int extra_half, double *rec, co_simresult *res,
                        const sens_setup *ss, co_sensresult *sres, char *err,
                        size_t errsz) {
  const int na = m->nact, ny = CO_LEG_NY(na);
  const double T = crank->period;
  int status = CO_OK;
  SUNContext ctx = NULL;
  void *mem = NULL;
  N_Vector y = NULL, atol = NULL;
  SUNMatrix A = NULL;
  SUNLinearSolver LS = NULL;
  double *work = NULL;
  N_Vector *yS = NULL, *ySo = NULL;
  leg_sens *sn = NULL;
  double *swork = NULL;
  leg_ctx *c = (leg_ctx *)calloc(1, sizeof(leg_ctx));
  if (!c) return co_seterr(err, errsz, CO_ERR_NOMEM, "out of memory (leg workspace)");
  work = (double *)calloc((size_t)(2 * na + 2 * ny + 8), sizeof(double));
  if (!work) {
    status = co_seterr(err, errsz, CO_ERR_NOMEM, "out of memory (leg workspace)");
    goto cleanup;
  }
  c->m = m;
  c->crank = crank;
  c->opt = opt;
  c->theta_off = leg ? CO_PI : 0.0;
  c->phase_off = leg ? -left_phase : 0.0;
  c->na = na;
  c->ny = ny;
  c->d = work;
  c->e = work + na;
  c->ytmp = work + 2 * na;
  c->ftmp = work + 2 * na + ny;

  if (co_sun_context_create(&ctx)) {
    status = co_seterr(err, errsz, CO_ERR_CVODE, "SUNContext_Create failed");
    goto cleanup;
  }
#if SUNDIALS_VERSION_MAJOR >= 7
  SUNContext_ClearErrHandlers(ctx);
  SUNContext_PushErrHandler(ctx, err_handler, c);
#endif
  y = N_VNew_Serial(ny, ctx);
  atol = N_VNew_Serial(ny, ctx);
  if (!y || !atol) {
    status = co_seterr(err, errsz, CO_ERR_NOMEM, "out of memory (N_Vector)");
    goto cleanup;
  }
  /* initial state: documented in co_model.h; beta from the pedal angle, muscles in static
   * equilibrium at the activation equal to the excitation at t = 0 */
  double *y0 = NV_DATA_S(y);
  memset(y0, 0, sizeof(double) * ny);
  co_legin in;
  leg_input(c, 0.0, &in);
  y0[0] = m->pedal_angle0 - m->pelvis_tilt;
  y0[1] = m->pedal_rate0;
  double q[3];
  if (co_leg_kinematics(m, in.theta, in.omega, y0[0], y0[1], q, NULL)) {
    status = co_seterr(err, errsz, CO_ERR_MODEL,
                       "%s leg: no loop closure at the initial state (crank angle %.1f deg, pedal "
                       "angle %.1f deg): the hip is too far from or too close to the crank",
                       leg ? "left" : "right", in.theta * 180 / CO_PI,
                       m->pedal_angle0 * 180 / CO_PI);
    goto cleanup;
  }
  double lmt0[CO_MAX_ACT];
  for (int i = 0; i < na; i++) {
    const double u = co_excitation(opt->exc + 4 * m->act[i].group, in.phase);
    const double lmt = co_actuator_length(m, i, q, NULL);
    lmt0[i] = lmt;
    y0[2 + i] = u;
    y0[2 + na + i] = m->muscles_on ? co_muscle_equilibrium(m, i, u, lmt) : 1.0;
  }
  /* absolute tolerances by state type */
  double *av = NV_DATA_S(atol);
  for (int i = 0; i < ny; i++) av[i] = opt->atol;
  av[1] = 10.0 * opt->atol;                                   /* rad/s */
  for (int i = 2 + 2 * na; i < ny; i++) av[i] = 1e3 * opt->atol; /* J */

  /* Sensitivities: CVODES works on arrays of ns vectors; SUNDIALS' fused and vector-array
   * operations do them in one call each instead of one per vector (clones inherit this). */
  if (ss) N_VEnableFusedOps_Serial(y, SUNTRUE);
  mem = CVodeCreate(CV_BDF, ctx);
  if (!mem) {
    status = co_seterr(err, errsz, CO_ERR_CVODE, "CVodeCreate failed");
    goto cleanup;
  }
#if SUNDIALS_VERSION_MAJOR < 7
  CVodeSetErrHandlerFn(mem, err_handler, c);
#endif
  int flag = CVodeInit(mem, rhs, 0.0, y);
  if (!flag) flag = CVodeSVtolerances(mem, opt->rtol, atol);
  if (!flag) flag = CVodeSetUserData(mem, c);
  if (!flag) flag = CVodeSetMaxNumSteps(mem, opt->max_steps);
  if (!flag) flag = CVodeSetMaxStep(mem, T / 50.0);
  /* A tighter Newton convergence test than CVODE's 0.1 (and BDF order <= 4) keeps the local
   * error estimates clean at the model's remaining kinks (conditional-point blends, wrap
   * onsets): fewer steps at the same accuracy on this model (bench/, measured). */
  if (!flag) flag = CVodeSetNonlinConvCoef(mem, 0.03);
  if (!flag) flag = CVodeSetMaxOrd(mem, 4);
  if (flag) {
    status = co_seterr(err, errsz, CO_ERR_CVODE, "CVODE set-up failed: %s", c->msg);
    goto cleanup;
  }
  if (opt->linsolver == CO_LS_DENSE) {
    A = SUNDenseMatrix(ny, ny, ctx);
    if (A) LS = SUNLinSol_Dense(y, A, ctx);
  } else {
    A = arrow_mat_new(ctx, na, ny);
    if (A) LS = arrow_create(ctx, c);
  }
  if (!A || !LS) {
    status = co_seterr(err, errsz, CO_ERR_NOMEM, "out of memory (linear solver)");
    goto cleanup;
  }
  flag = CVodeSetLinearSolver(mem, LS, A);
  if (!flag && opt->linsolver != CO_LS_DENSE) {
    /* The arrow solver's set-up is O(nact), so the Newton matrix I - gamma J is rebuilt every
     * step (CVODE's default is every 20 steps) and J itself every 5 steps (default 51): the
     * beta columns change quickly along the cycle, and a stale Newton matrix made most of the
     * nonlinear convergence failures (each cuts the step by 4); measured in bench/. */
    flag = CVodeSetJacFn(mem, jac);
    if (!flag) flag = CVodeSetLSetupFrequency(mem, 1);
    if (!flag) flag = CVodeSetJacEvalFrequency(mem, 5);
  }
  if (flag) {
    status = co_seterr(err, errsz, CO_ERR_CVODE, "CVODE linear solver set-up failed: %s", c->msg);
    goto cleanup;
  }
  if (ss) {
    sn = (leg_sens *)calloc(1, sizeof(leg_sens));
    swork = (double *)calloc((size_t)(10 * ny), sizeof(double));
    yS = N_VCloneVectorArray(ss->ns, y);
    ySo = N_VCloneVectorArray(ss->ns, y);
    if (!sn || !swork || !yS || !ySo) {
      status = co_seterr(err, errsz, CO_ERR_NOMEM, "out of memory (sensitivities)");
      goto cleanup;
    }
    sn->ss = ss;
    sn->f0 = swork;
    for (int j = 0; j < 5; j++) sn->fc[j] = swork + (size_t)(1 + j) * ny;
    sn->ytmp = swork + 6 * (size_t)ny;
    sn->ftmp = swork + 7 * (size_t)ny;
    sn->fm = swork + 8 * (size_t)ny;
    sn->ylast = swork + 9 * (size_t)ny;
    c->sens = sn;
    sens_initial(c, ss, &in, lmt0, yS);
    /* staggered corrector: the state converges first, then the (linear) sensitivity systems
     * with the same Newton matrix; cheaper than the simultaneous corrector here (measured:
     * the simultaneous one re-evaluates the Jacobian columns at every state iterate) */
    flag = CVodeSensInit(mem, ss->ns, CV_STAGGERED, sens_rhs, yS);
    if (!flag) flag = CVodeSetSensParams(mem, NULL, (sunrealtype *)ss->pbar, NULL);
    if (!flag) flag = CVodeSensEEtolerances(mem);
    if (!flag) flag = CVodeSetSensErrCon(mem, ss->errcon ? SUNTRUE : SUNFALSE);
    if (flag) {
      status = co_seterr(err, errsz, CO_ERR_CVODE, "CVODES sensitivity set-up failed: %s", c->msg);
      goto cleanup;
    }
  }

  /* Output times.  Recording: every sample, k T / spc.  Otherwise the cycle boundaries: every
   * one in steady mode, only the analysed cycle's two with a fixed count (as the paper's runs
   * always did: CVODE's first step depends on the first output time).  At each boundary b the
   * work integrals, the leg's energy and the crank-work sensitivities are kept; the analysed
   * cycle is the difference of two consecutive boundaries. */
  const int spc = opt->samples_per_cycle;
  const int steady = opt->cycles == 0;
  const int nrec = spc > 0 ? co_rec_rows(opt) : 0;
  const int width = CO_REC_WIDTH(na);
  const int b0 = (spc == 0 && !steady) ? opt->cycles - 1 : 0; /* first boundary output */
  const int extra = (rec && spc > 0 && extra_half) ? spc / 2 : 0;
  double wprev[CO_MAX_ACT + 2] = {0}, wcur[CO_MAX_ACT + 2] = {0};
  double sprev[CO_NSENS] = {0}, scur[CO_NSENS] = {0};
  double eprev = 0.0, pprev = NAN;
  int have_prev = 0, b_end = -1;
  for (int k = 0;; k++) {
    const int b = spc > 0 ? k / spc : b0 + k;
    const int at_boundary = spc > 0 ? (k % spc == 0) : 1;
    if (b_end >= 0 && (spc == 0 || k > b_end * spc + extra)) break;
    const double tout = spc > 0 ? k * T / spc : b * T;
    sunrealtype tret = 0.0;
    if (tout > 0.0) {
      flag = CVode(mem, tout, y, &tret, CV_NORMAL);
      if (flag < 0) {
        double th, w, al;
        co_crank_at_time(crank, tret, &th, &w, &al);
        res->fail_t = tret;
        res->fail_theta = th + c->theta_off;
        const char *why = "";
        if (flag == CV_TOO_MUCH_WORK)
          why = " (step limit reached: the dynamics became very stiff or fast)";
        else if ((flag == CV_CONV_FAILURE || flag == CV_ERR_FAILURE) && c->last_domain &&
                 fabs(c->last_domain_t - tret) < 1e-3 * T)
          why = co_domain_text(c->last_domain);
        else if (flag == CV_CONV_FAILURE || flag == CV_ERR_FAILURE)
          why = " (repeated convergence or error-test failures: the dynamics are too fast or "
                "discontinuous for the tolerances)";
        else if (flag == CV_RHSFUNC_FAIL || flag == CV_REPTD_RHSFUNC_ERR ||
                 flag == CV_UNREC_RHSFUNC_ERR)
          why = " (the right-hand side failed: no loop closure or a non-finite value)";
        status = co_seterr(err, errsz, CO_ERR_CVODE,
                           "%s leg: CVODE failed at t = %.6g s, crank angle %.2f deg%s; %s",
                           leg ? "left" : "right", tret,
                           fmod(res->fail_theta * 180 / CO_PI, 360.0), why, c->msg);
        goto cleanup;
      }
    }
    if (ss && tout > 0.0 && at_boundary) {
      sunrealtype ts = 0.0;
      if (CVodeGetSens(mem, &ts, ySo)) {
        status = co_seterr(err, errsz, CO_ERR_CVODE, "%s leg: CVodeGetSens failed: %s",
                           leg ? "left" : "right", c->msg);
        goto cleanup;
      }
    }
    co_legin ink;
    leg_input(c, tout, &ink);
    const double *yv = NV_DATA_S(y);
    if (co_leg_eval(m, &ink, yv, NULL, &c->out)) {
      status = co_seterr(err, errsz, CO_ERR_NONFINITE, "%s leg: state outside the model at t = %g",
                         leg ? "left" : "right", tout);
      goto cleanup;
    }
    res->warn_pennation += c->out.warn_pennation;
    res->warn_lm += c->out.warn_lm;
    if (rec && spc > 0) record_row(m, &ink, yv, &c->out, rec + ((size_t)leg * nrec + k) * width);
    if (!at_boundary || b_end >= 0) continue;
    wcur[0] = yv[2 + 2 * na];
    wcur[1] = yv[3 + 2 * na];
    for (int i = 0; i < na; i++) wcur[2 + i] = yv[4 + 2 * na + i];
    if (ss)
      for (int p = 0; p < ss->ns; p++) scur[p] = tout > 0.0 ? NV_DATA_S(ySo[p])[2 + 2 * na] : 0.0;
    if (have_prev) {
      const double pb = (wcur[0] - wprev[0]) / T;
      const int conv = isfinite(pprev) && fabs(pb - pprev) <= opt->cycle_tol * fabs(pb);
      const int done = steady ? ((b >= opt->cycles_min && conv) || b >= opt->cycles_max)
                              : (b >= opt->cycles);
      if (done) {
        b_end = b;
        res->cycles[leg] = b;
        res->steady[leg] = steady ? conv : 1;
        res->crank_work[leg] = wcur[0] - wprev[0];
        res->passive_work[leg] = wcur[1] - wprev[1];
        for (int i = 0; i < na; i++) res->mt_work[leg][i] = wcur[2 + i] - wprev[2 + i];
        res->energy0[leg] = eprev;
        res->energy1[leg] = c->out.energy;
        res->mean_power[leg] = res->crank_work[leg] / T;
        if (ss) /* the period 60/rpm does not depend on the parameters */
          for (int p = 0; p < ss->ns; p++) sres->leg_grad[leg][p] = (scur[p] - sprev[p]) / T;
        if (spc == 0 || extra == 0) break;
        continue;
      }
      pprev = pb;
    }
    memcpy(wprev, wcur, sizeof wprev);
    memcpy(sprev, scur, sizeof sprev);
    eprev = c->out.energy;
    have_prev = 1;
  }
  {
    long v;
    CVodeGetNumSteps(mem, &v);
    res->nsteps[leg] = v;
    CVodeGetNumRhsEvals(mem, &v);
    res->nrhs[leg] = v;
    CVodeGetNumJacEvals(mem, &v);
    res->njac[leg] = v;
    CVodeGetNumLinSolvSetups(mem, &v);
    res->nsetups[leg] = v;
    CVodeGetNumErrTestFails(mem, &v);
    res->nerrfails[leg] = v;
    CVodeGetNumNonlinSolvIters(mem, &v);
    res->nniters[leg] = v;
    CVodeGetNumNonlinSolvConvFails(mem, &v);
    res->nncfails[leg] = v;
    CVodeGetNumLinRhsEvals(mem, &v);
    res->nrhs_jac[leg] = c->nrhs_jac + v;
    long lrw = 0, liw = 0, lrls = 0, lils = 0;
    CVodeGetWorkSpace(mem, &lrw, &liw);
    CVodeGetLinWorkSpace(mem, &lrls, &lils);
    /* the Newton matrix A and the saved Jacobian CVLS clones from it: CVodeGetLinWorkSpace
     * counts the clone only, and only through SUNMatSpace, which the dense matrix has and the
     * custom arrow matrix has not (SUNDIALS cvode_ls.c) */
    const size_t mat = opt->linsolver == CO_LS_DENSE
                           ? sizeof(double) * (size_t)ny * (size_t)ny + sizeof(double *) * (size_t)ny
                           : 2 * (sizeof(arrow_mat) + sizeof(double) * arrow_mat_len(na, ny));
    size_t own = sizeof(leg_ctx) + sizeof(double) * (size_t)(2 * na + 2 * ny + 8) +
                 2 * sizeof(double) * (size_t)ny + mat;
    if (ss)
      own += sizeof(leg_sens) + sizeof(double) * 10 * (size_t)ny +
             2 * sizeof(double) * (size_t)ss->ns * (size_t)ny;
    res->workspace_bytes[leg] = (long)own + (lrw + lrls) * (long)sizeof(sunrealtype) +
                                (liw + lils) * (long)sizeof(long);
    if (ss) {
      CVodeGetSensNumRhsEvals(mem, &v);
      sres->nfsens[leg] = v;
      sres->nevals[leg] = sn->nevals;
      CVodeGetSensNumErrTestFails(mem, &v);
      sres->nsens_errfails[leg] = v;
      CVodeGetSensNumNonlinSolvIters(mem, &v);
      sres->nsens_niters[leg] = v;
      CVodeGetSensNumNonlinSolvConvFails(mem, &v);
      sres->nsens_ncfails[leg] = v;
    }
  }
cleanup:
  if (mem) CVodeFree(&mem);
  if (yS) N_VDestroyVectorArray(yS, ss->ns);
  if (ySo) N_VDestroyVectorArray(ySo, ss->ns);
  free(swork);
  free(sn);
  if (LS) SUNLinSolFree(LS);
  if (A) SUNMatDestroy(A);
  if (y) N_VDestroy(y);
  if (atol) N_VDestroy(atol);
  if (ctx) SUNContext_Free(&ctx);
  free(work);
  free(c);
  return status;
}

static int check_simopts(const co_model *m, const co_simopts *opt, char *err, size_t errsz) {
  int st = co_model_check(m, err, errsz);
  if (st) return st;
  if (opt->cycles < 0 || opt->cycles > 1000)
    return co_seterr(err, errsz, CO_ERR_ARG,
                     "cycles = %d must be in [1, 1000], or 0 for steady cycles", opt->cycles);
  if (opt->cycles == 0 &&
      (opt->cycles_min < 2 || opt->cycles_max < opt->cycles_min || opt->cycles_max > 1000 ||
       !(opt->cycle_tol > 0 && opt->cycle_tol < 1)))
    return co_seterr(err, errsz, CO_ERR_ARG,
                     "steady cycles need 2 <= cycles_min = %d <= cycles_max = %d <= 1000 and "
                     "0 < cycle_tol = %g < 1",
                     opt->cycles_min, opt->cycles_max, opt->cycle_tol);
  if (opt->one_leg != 0 && opt->one_leg != 1)
    return co_seterr(err, errsz, CO_ERR_ARG, "one_leg = %d must be 0 or 1", opt->one_leg);
  if (opt->samples_per_cycle < 0 || opt->samples_per_cycle > 100000)
    return co_seterr(err, errsz, CO_ERR_ARG, "samples_per_cycle = %d must be in [0, 100000]",
                     opt->samples_per_cycle);
  if (!(opt->rtol > 0 && opt->rtol < 1) || !(opt->atol > 0 && opt->atol < 1))
    return co_seterr(err, errsz, CO_ERR_ARG, "tolerances rtol = %g, atol = %g must be in (0, 1)",
                     opt->rtol, opt->atol);
  if (opt->max_steps < 10)
    return co_seterr(err, errsz, CO_ERR_ARG, "max_steps = %ld must be >= 10", opt->max_steps);
  if (opt->linsolver != CO_LS_ARROW && opt->linsolver != CO_LS_DENSE)
    return co_seterr(err, errsz, CO_ERR_ARG, "linsolver = %d is not 0 (arrow) or 1 (dense)",
                     opt->linsolver);
  for (int g = 0; g < CO_NGROUP; g++) {
    const double *p = opt->exc + 4 * g;
    if (!isfinite(p[0]) || p[0] < 0 || p[0] > 1 || !isfinite(p[1]) || !isfinite(p[2]) ||
        !(p[2] > 0) || !isfinite(p[3]) || !(p[3] > 0))
      return co_seterr(err, errsz, CO_ERR_ARG,
                       "excitation group %d (A, mu, sigma, n) = (%g, %g, %g, %g): need 0 <= A <= "
                       "1, sigma > 0, n > 0, all finite",
                       g, p[0], p[1], p[2], p[3]);
  }
  return CO_OK;
}

int co_rec_rows(const co_simopts *opt) {
  const int c = opt->cycles > 0 ? opt->cycles : opt->cycles_max;
  return (c + (opt->one_leg ? 1 : 0)) * opt->samples_per_cycle + 1;
}

/* One leg stands for both where the motion of the left leg is the right leg's half a cycle
 * later: a centrally symmetric ring (every superellipse of eq. 2: h(theta + pi) = h(theta), so
 * theta(t + T/2) = theta(t) + pi and the crank speed repeats every half cycle) with the left
 * excitation pattern half a cycle after the right (co_simulate).  A recorded series needs an
 * even samples_per_cycle to shift by half a cycle. */
static int one_leg_applies(const co_ring *ring, const co_simopts *opt) {
  if (!opt->one_leg || ring->kind != CO_RING_SUPERELLIPSE) return 0;
  return opt->samples_per_cycle % 2 == 0;
}

/* The left leg's analysed cycle and record from the right leg's: in the steady state the left
 * leg at time t is in the right leg's state at t + T/2 (same crank angle theta + pi, same
 * excitation phase), so its analysed cycle has the right one's works and energies, and its row
 * k is the right leg's row k + spc/2 (recorded half a cycle beyond the right leg's own). */
static void left_from_right(const co_model *m, const co_simopts *opt, co_simresult *res,
                            double *rec) {
  res->mean_power[1] = res->mean_power[0];
  res->crank_work[1] = res->crank_work[0];
  res->passive_work[1] = res->passive_work[0];
  memcpy(res->mt_work[1], res->mt_work[0], sizeof res->mt_work[0]);
  res->energy0[1] = res->energy0[0];
  res->energy1[1] = res->energy1[0];
  res->cycles[1] = res->cycles[0];
  res->steady[1] = res->steady[0];
  const int spc = opt->samples_per_cycle;
  if (rec && spc > 0) {
    const int nrec = co_rec_rows(opt), width = CO_REC_WIDTH(m->nact);
    const int rows = res->cycles[0] * spc + 1;
    memcpy(rec + (size_t)nrec * width, rec + (size_t)(spc / 2) * width,
           sizeof(double) * (size_t)rows * (size_t)width);
  }
}

int co_simulate(const co_model *m, const co_ring *ring, const co_simopts *opt, double *rec,
                co_simresult *res, char *err, size_t errsz) {
  memset(res, 0, sizeof(*res));
  int st = check_simopts(m, opt, err, errsz);
  if (st) return st;
  co_crank *crank = (co_crank *)malloc(sizeof(co_crank));
  if (!crank) return co_seterr(err, errsz, CO_ERR_NOMEM, "out of memory (crank table)");
  st = co_crank_init(crank, ring, opt->mode, opt->run_angle, opt->cadence_rpm, opt->nodes, 0.0,
                     err, errsz);
  if (!st) {
    res->period = crank->period;
    res->crank_table_bytes = (long)sizeof(co_crank);
    /* Both cranks are one rigid body driven through the one ring, so the left leg gets the same
     * crank speed omega(theta) and acceleration, at its own crank angle theta + pi.  Each leg's
     * excitation pattern starts when its own crank passes its top dead centre: the left one when
     * the right crank reaches pi, at t(pi).  A centrally symmetric ring gives t(pi) = T / 2
     * (h(theta + pi) = h(theta)); every superellipse of eq. (2) is one, and keeps the exact 0.5.
     * A ring without that symmetry (an eccentric circle) makes the legs' half-cycles unequal. */
    const double left_phase = ring->kind == CO_RING_SUPERELLIPSE
                                  ? 0.5
                                  : co_crank_time_at(crank, CO_PI) / crank->period;
    const int one = one_leg_applies(ring, opt);
    st = simulate_leg(m, crank, opt, 0, left_phase, one, rec, res, NULL, NULL, err, errsz);
    if (!st && one) {
      left_from_right(m, opt, res, rec);
    } else if (!st) {
      /* the left leg runs as many revolutions as the right one did (records of equal length);
       * in steady mode its own test is reported in res->steady[1] */
      co_simopts o1 = *opt;
      if (o1.cycles == 0) o1.cycles_min = o1.cycles_max = res->cycles[0];
      st = simulate_leg(m, crank, &o1, 1, left_phase, 0, rec, res, NULL, NULL, err, errsz);
    }
    res->legs_integrated = one ? 1 : 2;
  }
  free(crank);
  return st;
}

/* ---------------------------------------------------------------------------------------------
 * co_simulate_sens
 * ------------------------------------------------------------------------------------------- */
typedef struct leg_job {
  const co_model *m;
  const co_crank *crank;
  const co_simopts *opt;
  const sens_setup *ss;
  double left_phase;
  int leg, status;
  co_simresult res;
  co_sensresult sres;
  char err[512];
} leg_job;

static void *leg_job_run(void *arg) {
  leg_job *j = (leg_job *)arg;
  j->status = simulate_leg(j->m, j->crank, j->opt, j->leg, j->left_phase, 0, NULL, &j->res, j->ss,
                           &j->sres, j->err, sizeof j->err);
  return NULL;
}

/* the leg's entries of a per-leg result into the combined one */
static void merge_leg(const leg_job *j, co_simresult *res, co_sensresult *sres) {
  const int l = j->leg;
  const co_simresult *r = &j->res;
  res->mean_power[l] = r->mean_power[l];
  res->crank_work[l] = r->crank_work[l];
  res->passive_work[l] = r->passive_work[l];
  memcpy(res->mt_work[l], r->mt_work[l], sizeof r->mt_work[l]);
  res->energy0[l] = r->energy0[l];
  res->energy1[l] = r->energy1[l];
  res->nsteps[l] = r->nsteps[l];
  res->nrhs[l] = r->nrhs[l];
  res->njac[l] = r->njac[l];
  res->nsetups[l] = r->nsetups[l];
  res->nerrfails[l] = r->nerrfails[l];
  res->nniters[l] = r->nniters[l];
  res->nncfails[l] = r->nncfails[l];
  res->nrhs_jac[l] = r->nrhs_jac[l];
  res->workspace_bytes[l] = r->workspace_bytes[l];
  res->cycles[l] = r->cycles[l];
  res->steady[l] = r->steady[l];
  res->warn_pennation += r->warn_pennation;
  res->warn_lm += r->warn_lm;
  memcpy(sres->leg_grad[l], j->sres.leg_grad[l], sizeof sres->leg_grad[l]);
  sres->nfsens[l] = j->sres.nfsens[l];
  sres->nevals[l] = j->sres.nevals[l];
  sres->nsens_errfails[l] = j->sres.nsens_errfails[l];
  sres->nsens_niters[l] = j->sres.nsens_niters[l];
  sres->nsens_ncfails[l] = j->sres.nsens_ncfails[l];
}

/* the ring of parameter vector r (a, b, n1, n2, phi), normalized if perimeter > 0 */
static int ring_from(const double r[CO_NRING], double perimeter, co_ring *out, char *err,
                     size_t errsz) {
  *out = CO_RING_SE(r[0], r[1], r[2], r[3], r[4]);
  if (perimeter > 0) return co_ring_normalize(out, perimeter, err, errsz);
  return co_ring_check(out, err, errsz);
}

int co_simulate_sens(const co_model *m, const co_ring *ring, const co_simopts *opt,
                     const co_sensopts *sopt, co_simresult *res, co_sensresult *sres, char *err,
                     size_t errsz) {
  memset(res, 0, sizeof(*res));
  memset(sres, 0, sizeof(*sres));
  int st = check_simopts(m, opt, err, errsz);
  if (st) return st;
  if (!sopt || !ring)
    return co_seterr(err, errsz, CO_ERR_ARG, "ring and sensitivity options are required");
  if (!(sopt->perimeter >= 0) || !isfinite(sopt->perimeter))
    return co_seterr(err, errsz, CO_ERR_ARG, "perimeter = %g must be >= 0 and finite",
                     sopt->perimeter);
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
  co_simopts o = *opt;
  o.samples_per_cycle = 0;
  const double r0[CO_NRING] = {ring->a, ring->b, ring->n1, ring->n2, ring->phi};
  co_ring base;
  if (ring->kind == CO_RING_SUPERELLIPSE) {
    st = ring_from(r0, sopt->perimeter, &base, err, errsz);
  } else {
    base = *ring;
    st = sopt->perimeter > 0 ? co_ring_normalize(&base, sopt->perimeter, err, errsz)
                             : co_ring_check(&base, err, errsz);
  }
  if (st) return st;
  sens_setup ss;
  memset(&ss, 0, sizeof ss);
  ss.nexc = sopt->exc ? CO_NEXC : 0;
  ss.nring = sopt->ring ? CO_NRING : 0;
  ss.ns = ss.nexc + ss.nring;
  ss.errcon = sopt->errcon;
  ss.central = sopt->central;
  sres->nexc = ss.nexc;
  sres->nring = ss.nring;
  /* parameter scales (the typical change of each parameter; CVodeSetSensParams' pbar): A 1,
   * mu 0.1 cycle, sigma and n their values (floors 0.02 and 1), ring a, b their values, the
   * exponents 1, phi 1 rad */
  for (int g = 0; g < CO_NGROUP && ss.nexc; g++) {
    const double *p = o.exc + 4 * g;
    ss.pbar[4 * g] = 1.0;
    ss.pbar[4 * g + 1] = 0.1;
    ss.pbar[4 * g + 2] = co_max(0.02, p[2]);
    ss.pbar[4 * g + 3] = co_max(1.0, p[3]);
  }
  for (int k = 0; k < ss.nring; k++)
    ss.pbar[ss.nexc + k] = (k < 2) ? fabs(r0[k]) : 1.0;
  /* base and perturbed crank tables: one pair per ring parameter, central differences where
   * both perturbed rings are valid, else second-order one-sided ones with the base table */
  const double step = sopt->ring_step > 0 ? sopt->ring_step : 1e-5;
  const int ntab = 1 + 2 * ss.nring;
  co_crank *tabs = (co_crank *)malloc(sizeof(co_crank) * (size_t)ntab);
  if (!tabs) return co_seterr(err, errsz, CO_ERR_NOMEM, "out of memory (crank tables)");
  st = co_crank_init(&tabs[0], &base, o.mode, o.run_angle, o.cadence_rpm, o.nodes, 0.0, err,
                     errsz);
  for (int k = 0; k < ss.nring && !st; k++) {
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
             !co_crank_init(&tabs[1 + 2 * k + j], &rr, o.mode, o.run_angle, o.cadence_rpm,
                            o.nodes, 0.0, NULL, 0);
      }
      if (ok) {
        sres->ring_stencil[k] = sc;
        for (int j = 0; j < 3; j++) ss.wt[k][j] = wts[sc][j] / h;
        ss.tab[k][0] = &tabs[1 + 2 * k];
        ss.tab[k][1] = &tabs[2 + 2 * k];
      }
    }
    if (!ok)
      st = co_seterr(err, errsz, CO_ERR_ARG,
                     "ring parameter %d = %g: no valid perturbed ring for its derivative", k,
                     r0[k]);
  }
  if (!st) {
    res->period = tabs[0].period;
    res->crank_table_bytes = (long)(sizeof(co_crank) * (size_t)ntab);
    /* the left leg's excitation phase, as in co_simulate */
    const double left_phase = base.kind == CO_RING_SUPERELLIPSE
                                  ? 0.5
                                  : co_crank_time_at(&tabs[0], CO_PI) / tabs[0].period;
    leg_job jobs[2];
    for (int leg = 0; leg < 2; leg++) {
      memset(&jobs[leg], 0, sizeof jobs[leg]);
      jobs[leg].m = m;
      jobs[leg].crank = &tabs[0];
      jobs[leg].opt = &o;
      jobs[leg].ss = ss.ns ? &ss : NULL;
      jobs[leg].leg = leg;
      jobs[leg].left_phase = left_phase;
    }
    const int one = one_leg_applies(&base, &o);
    if (one) {
      leg_job_run(&jobs[0]);
      merge_leg(&jobs[0], res, sres);
      left_from_right(m, &o, res, NULL);
      memcpy(sres->leg_grad[1], sres->leg_grad[0], sizeof sres->leg_grad[0]);
    } else {
      pthread_t th;
      const int threaded =
          sopt->threads > 1 && !pthread_create(&th, NULL, leg_job_run, &jobs[1]);
      leg_job_run(&jobs[0]);
      if (threaded)
        pthread_join(th, NULL);
      else
        leg_job_run(&jobs[1]);
      for (int leg = 0; leg < 2; leg++) merge_leg(&jobs[leg], res, sres);
    }
    res->legs_integrated = one ? 1 : 2;
    for (int leg = 0; leg < (one ? 1 : 2) && !st; leg++)
      if (jobs[leg].status) {
        st = jobs[leg].status;
        res->fail_t = jobs[leg].res.fail_t;
        res->fail_theta = jobs[leg].res.fail_theta;
        co_seterr(err, errsz, st, "%s", jobs[leg].err);
      }
    for (int p = 0; p < ss.ns; p++) sres->grad[p] = sres->leg_grad[0][p] + sres->leg_grad[1][p];
  }
  free(tabs);
  return st;
}

const char *co_domain_text(int code) {
  switch (code) {
    case CO_DOMAIN_REACH:
      return " (the leg cannot reach the pedal: the foot angle took the ankle beyond the leg's "
             "length; the ankle muscles did not hold the foot)";
    case CO_DOMAIN_FOLD:
      return " (the knee would flex past its limit: the hip is too close to the pedal)";
    case CO_DOMAIN_SINGULAR:
      return " (the leg reached its straight, singular pose)";
    case CO_DOMAIN_NONFINITE:
      return " (a state or force became non-finite)";
    default:
      return "";
  }
}

int co_model_check(const co_model *m, char *err, size_t errsz) {
  if (!m) return co_seterr(err, errsz, CO_ERR_ARG, "model is NULL");
  if (m->nact < 1 || m->nact > CO_MAX_ACT)
    return co_seterr(err, errsz, CO_ERR_MODEL, "nact = %d must be in [1, %d]", m->nact,
                     CO_MAX_ACT);
  for (int i = 0; i < 3; i++) {
    if (!(m->mass[i] > 0) || !isfinite(m->mass[i]))
      return co_seterr(err, errsz, CO_ERR_MODEL, "segment %d mass = %g kg must be > 0", i,
                       m->mass[i]);
    if (!(m->izz[i] > 0) || !isfinite(m->izz[i]))
      return co_seterr(err, errsz, CO_ERR_MODEL, "segment %d inertia = %g kg m^2 must be > 0", i,
                       m->izz[i]);
  }
  if (!(m->crank_length > 0) || !isfinite(m->crank_length))
    return co_seterr(err, errsz, CO_ERR_MODEL, "crank_length = %g m must be > 0",
                     m->crank_length);
  if (!(m->tau_act > 0) || !(m->tau_deact > 0))
    return co_seterr(err, errsz, CO_ERR_MODEL, "time constants tau_act = %g s, tau_deact = %g s "
                     "must be > 0", m->tau_act, m->tau_deact);
  if (!(m->tendon_strain > 0) || !(m->fiber_damping > 0) || !(m->vmax > 0))
    return co_seterr(err, errsz, CO_ERR_MODEL,
                     "tendon_strain = %g, fiber_damping = %g, vmax = %g must all be > 0",
                     m->tendon_strain, m->fiber_damping, m->vmax);
  if (m->knee_tx < 0 || m->knee_tx >= m->nspl || m->knee_ty < 0 || m->knee_ty >= m->nspl)
    return co_seterr(err, errsz, CO_ERR_MODEL, "knee spline indices out of range");
  for (int k = 0; k < m->nact; k++) {
    const co_actuator *a = &m->act[k];
    if (!(a->f0 > 0) || !(a->lopt > 0) || !(a->lts > 0) || !(a->alpha0 >= 0) ||
        !(a->alpha0 < 1.4))
      return co_seterr(err, errsz, CO_ERR_MODEL,
                       "actuator %d: F0 = %g N, lopt = %g m, lts = %g m must be > 0 and alpha0 = "
                       "%g rad in [0, 1.4)",
                       k, a->f0, a->lopt, a->lts, a->alpha0);
    if (a->group < 0 || a->group >= CO_NGROUP || a->nmem < 1 || a->nmem > CO_MAX_MEMBERS)
      return co_seterr(err, errsz, CO_ERR_MODEL, "actuator %d: group %d / members %d invalid", k,
                       a->group, a->nmem);
    for (int i = 0; i < a->nmem; i++)
      if (a->mem[i] < 0 || a->mem[i] >= m->npath)
        return co_seterr(err, errsz, CO_ERR_MODEL, "actuator %d: member path %d out of range",
                         k, a->mem[i]);
  }
  return CO_OK;
}
