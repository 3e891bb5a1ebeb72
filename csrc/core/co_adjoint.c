/*
 * co_adjoint.c - the gradient of one leg's mean crank power by the CVODES adjoint method.
 *
 * Objective (the analysed revolution, t_a = t_b - T):
 *   G = (W(t_b) - W(t_a)) / T,   W = y[2 + 2 na] the crank-work integral.
 * With the adjoint lambda(t) of the leg's ODE y' = f(t, y, p) (CVODES guide, "Adjoint
 * sensitivity analysis": for G = phi(y(t_b)), lambda' = -J^T lambda, lambda(t_b) = phi_y^T and
 * dG/dp = lambda(0)^T dy0/dp + integral_0^t_b lambda^T f_p dt):
 *   lambda(t_b) = e_W / T,   lambda' = -J(t, y(t))^T lambda,
 *   lambda(t_a^-) = lambda(t_a^+) - e_W / T          (the -W(t_a) / T term; derived: on each
 *                                                      side d(lambda^T s)/dt = lambda^T f_p)
 *   dG/dp = lambda(0)^T dy0/dp + integral_0^t_b lambda^T f_p dt.
 * The backward problem is restarted at t_a (CVodeReInitB) with the jump; the 45 integrals are
 * quadratures of the backward problem, q_p' = -lambda^T f_p integrated from t_b down to 0 (so
 * that q_p(0) = integral_0^t_b lambda^T f_p; CVODES integrates backward quadratures in the
 * backward direction from q(t_b) = 0, CVODES guide, "Backward problems").
 * In steady mode the revolution count at which the steady test held is held fixed (the test
 * is not differentiable).
 *
 * J^T lambda uses the same Jacobian as the forward sensitivities (co_sens.c, sens_rhs):
 * analytic muscle entries plus difference columns in beta and beta_dot, computed once per
 * (t, y(t)) and cached (co_sens_entries: CVODES calls the backward functions several times at
 * one t).  With the structure of sens_rhs (rows: beta' = beta_dot; beta_dot' with columns
 * beta, beta_dot, lm_i; a_i' with a_i; lm_i' with a_i, lm_i, beta, beta_dot; the work
 * integrals with beta, beta_dot and lm_i), the transpose is (derived):
 *   (J^T l)_beta     = sum_{r >= 1} f_beta[r] l_r
 *   (J^T l)_beta_dot = l_beta + sum_{r >= 1} f_beta_dot[r] l_r
 *   (J^T l)_a_i      = aa_i l_a_i + la_i l_lm_i
 *   (J^T l)_lm_i     = r1_i l_beta_dot + ll_i l_lm_i + dpc_i l_W + dpm_i l_MT,i
 *   (J^T l)_work     = 0   (nothing depends on the work integrals)
 * f_p^T lambda (co_sens.c, sens_rhs's explicit dependence):
 *   excitation parameter q of group g: sum_{i in g} l_a_i (d a_i'/du)(du/dp_q), plus
 *   l_lm_i (d lm_i'/du)(du/dp_q) with rigid tendons (the slot integrates the activation then,
 *   co_model.h)
 *   ring parameter k: l . (f_theta dtheta_k + f_omega domega_k + f_alpha dalpha_k)
 * dy0/dp: co_sens_initial (co_sens.c).
 *
 * Linear solver of the backward problem: its Newton matrix is I - gamma (-J^T) = (I - gamma K)^T
 * with K = -J in the arrow pattern (co_arrow.c); CVLS forms A = I - gamma K from the arrow
 * matrix that jacB fills with -J, co_arrow_setup eliminates it as in the forward solver, and
 * arrow_solve_t solves A^T x = b with the same factors (derived below).
 *
 * The backward pass re-integrates the forward problem from each checkpoint and expects the steps
 * of the first pass (CVODES guide, "Checkpointing scheme"): the forward leg runs without the
 * fiber solves' warm starts (leg_setup), so that its right-hand side depends on (t, y) alone.
 */
#include "co_adjoint.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cvodes/cvodes.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_linearsolver.h>

#include "co_sundials_compat.h"
#include "co_util.h"

typedef struct adj_ctx {
  leg_ctx *c;           /* the forward leg (model, crank, inputs) */
  const sens_setup *ss;
  leg_sens s;           /* Jacobian entries at the cached (t, y) */
  leg_ctx lsol;         /* factors of the transposed arrow solver (na, ny, d, e, S, det) */
  int ncol;             /* difference columns: 2 (beta, beta_dot) or 5 (+ theta, omega, alpha) */
  long nfb;             /* backward right-hand side and quadrature calls */
  double wfib[CO_MAX_ACT]; /* warm starts of the backward evaluations' fiber solves (the
                              forward leg's are off, leg_setup) */
} adj_ctx;

/* the leg's inputs at t for the backward functions, with their own warm starts */
static void adj_input(adj_ctx *a, double t, co_legin *in) {
  co_leg_input(a->c, t, in);
  in->wfib = a->wfib;
}

/* SUNDIALS 6: messages of the backward problem go to the leg context, as the forward ones */
#if SUNDIALS_VERSION_MAJOR < 7
static void adj_err_handler(int code, const char *module, const char *func, char *msg,
                            void *data) {
  (void)code;
  (void)module;
  leg_ctx *c = (leg_ctx *)data;
  snprintf(c->msg, sizeof c->msg, "%s: %s", func, msg);
}
#endif

/* lambda' = -J^T lambda (module comment) */
static int adj_rhs(sunrealtype t, N_Vector y, N_Vector yB, N_Vector yBdot, void *ud) {
  adj_ctx *a = (adj_ctx *)ud;
  const leg_ctx *c = a->c;
  leg_sens *s = &a->s;
  const int na = c->na, ny = c->ny;
  co_legin in;
  adj_input(a, t, &in);
  a->nfb++;
  if (co_sens_entries(c, s, t, &in, NV_DATA_S(y), a->ncol)) return 1; /* recoverable */
  const double *l = NV_DATA_S(yB), *fb = s->fc[0], *fbd = s->fc[1];
  double *d = NV_DATA_S(yBdot);
  double m0 = 0.0, m1 = l[0]; /* row beta: beta' = beta_dot exactly */
  for (int r = 1; r < ny; r++) {
    m0 += fb[r] * l[r];
    m1 += fbd[r] * l[r];
  }
  d[0] = -m0;
  d[1] = -m1;
  const double lw = l[2 + 2 * na];
  for (int i = 0; i < na; i++) {
    const int ia = 2 + i, il = 2 + na + i;
    d[ia] = -(s->aa[i] * l[ia] + s->la[i] * l[il]);
    d[il] = -(s->r1[i] * l[1] + s->ll[i] * l[il] + s->dpc[i] * lw + s->dpm[i] * l[4 + 2 * na + i]);
  }
  for (int r = 2 + 2 * na; r < ny; r++) d[r] = 0.0;
  return 0;
}

/* q_p' = -lambda^T f_p (module comment) */
static int adj_quad(sunrealtype t, N_Vector y, N_Vector yB, N_Vector qBdot, void *ud) {
  adj_ctx *a = (adj_ctx *)ud;
  const leg_ctx *c = a->c;
  const sens_setup *ss = a->ss;
  leg_sens *s = &a->s;
  const co_model *m = c->m;
  const int na = c->na, ny = c->ny, nexc = ss->nexc;
  co_legin in;
  adj_input(a, t, &in);
  a->nfb++;
  if (co_sens_entries(c, s, t, &in, NV_DATA_S(y), a->ncol)) return 1;
  const double *l = NV_DATA_S(yB);
  double *q = NV_DATA_S(qBdot);
  if (nexc) {
    /* sum over each group's actuators of l_a_i (d a_i'/du), times du/dp (co_excitation_grad) */
    double lg[CO_NGROUP] = {0};
    for (int i = 0; i < na; i++)
      lg[m->act[i].group] += l[2 + i] * s->dadu[i] + l[2 + na + i] * s->dadu_l[i];
    for (int g = 0; g < CO_NGROUP; g++) {
      double du[4];
      co_excitation_grad(in.exc + 4 * g, in.phase, du);
      for (int k = 0; k < 4; k++) q[4 * g + k] = -lg[g] * du[k];
    }
  }
  if (ss->nring) {
    double dcr[CO_NRING][3] = {{0}};
    co_sens_crank_rates(c, ss, t, &in, dcr);
    double lc[3] = {0, 0, 0}; /* l . f_theta, l . f_omega, l . f_alpha */
    for (int j = 0; j < 3; j++)
      for (int r = 0; r < ny; r++) lc[j] += l[r] * s->fc[2 + j][r];
    for (int k = 0; k < ss->nring; k++)
      q[nexc + k] = -(lc[0] * dcr[k][0] + lc[1] * dcr[k][1] + lc[2] * dcr[k][2]);
  }
  return 0;
}

/* d fB / d yB = -J^T, stored as the arrow pattern of -J (module comment) */
static int adj_jac(sunrealtype t, N_Vector y, N_Vector yB, N_Vector fyB, SUNMatrix JB, void *ud,
                   N_Vector t1, N_Vector t2, N_Vector t3) {
  (void)yB;
  (void)fyB;
  (void)t1;
  (void)t2;
  (void)t3;
  adj_ctx *a = (adj_ctx *)ud;
  const leg_ctx *c = a->c;
  leg_sens *s = &a->s;
  const int na = c->na;
  co_legin in;
  adj_input(a, t, &in);
  if (co_sens_entries(c, s, t, &in, NV_DATA_S(y), a->ncol)) return 1;
  arrow_mat *M = AM(JB);
  for (int r = 1; r < 2 + 2 * na; r++) {
    if (r >= 2 && r < 2 + na) continue; /* activations do not depend on beta */
    M->c0[r] = -s->fc[0][r];
    M->c1[r] = -s->fc[1][r];
  }
  M->c0[0] = 0.0;
  M->c1[0] = -1.0;
  for (int i = 0; i < na; i++) {
    M->aa[i] = -s->aa[i];
    M->la[i] = -s->la[i];
    M->ll[i] = -s->ll[i];
    M->r1[i] = -s->r1[i];
  }
  return 0;
}

/* A^T x = b for the arrow matrix A factored by co_arrow_setup (d_i = c0[lm_i] / ll_i, e_i =
 * c1[lm_i] / ll_i, S its 2 x 2 Schur complement).  Rows of A^T (derived, the columns of A):
 *   beta:      c0[0] x0 + c0[1] x1 + sum_i c0[lm_i] xl_i = b0
 *   beta_dot:  c1[0] x0 + c1[1] x1 + sum_i c1[lm_i] xl_i = b1
 *   a_i:       aa_i xa_i + la_i xl_i = b_a_i
 *   lm_i:      r1_i x1 + ll_i xl_i = b_lm_i
 *   work r:    dq_r x_r = b_r
 * so xl_i = (b_lm_i - r1_i x1) / ll_i, and S^T (x0, x1) = (b0 - sum d_i b_lm_i, b1 - sum e_i
 * b_lm_i). */
static int arrow_solve_t(SUNLinearSolver S, SUNMatrix A, N_Vector x, N_Vector b,
                         sunrealtype tol) {
  (void)tol;
  const leg_ctx *c = (const leg_ctx *)S->content;
  const arrow_mat *M = AM(A);
  const int na = c->na, ny = c->ny;
  double *xv = NV_DATA_S(x);
  const double *bv = NV_DATA_S(b);
  double r0 = bv[0], r1 = bv[1];
  for (int i = 0; i < na; i++) {
    const double bl = bv[2 + na + i];
    r0 -= c->d[i] * bl;
    r1 -= c->e[i] * bl;
  }
  const double x0 = (c->S[1][1] * r0 - c->S[1][0] * r1) / c->det;
  const double x1 = (c->S[0][0] * r1 - c->S[0][1] * r0) / c->det;
  for (int i = 0; i < na; i++) {
    const int ia = 2 + i, il = 2 + na + i;
    const double xl = (bv[il] - M->r1[i] * x1) / M->ll[i];
    xv[il] = xl;
    xv[ia] = (bv[ia] - M->la[i] * xl) / M->aa[i];
  }
  xv[0] = x0;
  xv[1] = x1;
  for (int r = 2 + 2 * na; r < ny; r++) xv[r] = bv[r] / M->dq[r - 2 - 2 * na];
  return 0;
}

static SUNLinearSolver_Type arrow_t_gettype(SUNLinearSolver S) {
  (void)S;
  return SUNLINEARSOLVER_DIRECT;
}
static SUNLinearSolver_ID arrow_t_getid(SUNLinearSolver S) {
  (void)S;
  return SUNLINEARSOLVER_CUSTOM;
}
static int arrow_t_initialize(SUNLinearSolver S) {
  (void)S;
  return 0;
}
static int arrow_t_free(SUNLinearSolver S) {
  if (S) {
    S->content = NULL;
    SUNLinSolFreeEmpty(S);
  }
  return 0;
}

SUNLinearSolver co_adjoint_solver(SUNContext ctx, leg_ctx *lsol) {
  SUNLinearSolver S = SUNLinSolNewEmpty(ctx);
  if (!S) return NULL;
  S->ops->gettype = arrow_t_gettype;
  S->ops->getid = arrow_t_getid;
  S->ops->initialize = arrow_t_initialize;
  S->ops->setup = co_arrow_setup;
  S->ops->solve = arrow_solve_t;
  S->ops->free = arrow_t_free;
  S->content = lsol;
  return S;
}

int co_adjoint_init(leg_ctx *c, void *mem, int steps) {
  c->adj_nd = steps > 0 ? steps : CO_ADJ_STEPS;
  return CVodeAdjInit(mem, c->adj_nd, CV_HERMITE);
}

int co_adjoint_step(leg_ctx *c, void *mem, double tout, N_Vector y, double *tret) {
  sunrealtype tr = 0.0;
  int ncheck = 0;
  const int flag = CVodeF(mem, tout, y, &tr, CV_NORMAL, &ncheck);
  *tret = tr;
  if (flag >= 0) c->adj_ncheck = ncheck;
  return flag;
}

/* backward steps so far of backward problem `which` */
static long adj_nsteps(void *mem, int which) {
  long v = 0;
  void *bmem = CVodeGetAdjCVodeBmem(mem, which);
  if (bmem) CVodeGetNumSteps(bmem, &v);
  return v;
}

int co_adjoint_gradient(void *mem, leg_ctx *c, const sens_setup *ss, const double *lmt0,
                        N_Vector y, int b_end, co_sensresult *sres, int leg, char *err,
                        size_t errsz) {
  const co_simopts *opt = c->opt;
  const int na = c->na, ny = c->ny, ns = ss->ns, iw = 2 + 2 * na;
  const char *side = leg ? "left" : "right";
  const double T = c->crank->period;
  const double tb = b_end * T, ta = (b_end - 1) * T;
  co_legin in0;
  int status = CO_OK, which = -1;
  N_Vector yB = NULL, qB = NULL, atolB = NULL;
  N_Vector *yS = NULL;
  SUNMatrix A = NULL;
  SUNLinearSolver LS = NULL;
  CVadjCheckPointRec *ck = NULL;
  adj_ctx *a = (adj_ctx *)calloc(1, sizeof(adj_ctx));
  double *buf = (double *)calloc(CO_SENS_WORK(ny) + 2 * (size_t)na, sizeof(double));
  double qsum[CO_NSENS] = {0};
  long steps = 0;
  if (!a || !buf) {
    status = co_seterr(err, errsz, CO_ERR_NOMEM, "out of memory (adjoint workspace)");
    goto cleanup;
  }
  a->c = c;
  a->ss = ss;
  a->ncol = ss->nring ? 5 : 2;
  co_sens_layout(&a->s, ss, buf, ny);
  for (int i = 0; i < na; i++) a->wfib[i] = NAN;
  a->lsol.na = na;
  a->lsol.ny = ny;
  a->lsol.d = buf + CO_SENS_WORK(ny);
  a->lsol.e = a->lsol.d + na;

  yB = N_VClone(y);
  atolB = N_VClone(y);
  qB = N_VNew_Serial(ns, y->sunctx);
  yS = N_VCloneVectorArray(ns, y);
  A = co_arrow_mat_new(y->sunctx, na, ny);
  LS = A ? co_adjoint_solver(y->sunctx, &a->lsol) : NULL;
  if (!yB || !atolB || !qB || !yS || !LS) {
    status = co_seterr(err, errsz, CO_ERR_NOMEM, "out of memory (adjoint vectors)");
    goto cleanup;
  }
  /* lambda(t_b) = e_W / T */
  N_VConst(0.0, yB);
  NV_DATA_S(yB)[iw] = 1.0 / T;
  N_VConst(0.0, qB);
  /* absolute tolerances of lambda: lambda_i is the mean power's sensitivity to state i
   * [W per unit of y_i], and an error atol_i of y_i (the forward absolute tolerance,
   * leg_setup) changes the power by lambda_i atol_i; so lambda_i is resolved to
   * atolB_i = rtol P_ref atol / atol_i (derived), with P_ref = CO_ADJ_PREF W, the order of the
   * mean power (measured at rtol 1e-8, steady one-leg, circular ring: P_ref = 1 W took 2.1 times
   * the backward steps for the same agreement with forward sensitivities, 3e-6) */
  {
    double *av = NV_DATA_S(atolB);
    for (int i = 0; i < ny; i++) av[i] = opt->atol;
    av[1] = 10.0 * opt->atol;
    for (int i = iw; i < ny; i++) av[i] = 1e3 * opt->atol;
    for (int i = 0; i < ny; i++) av[i] = opt->rtol * CO_ADJ_PREF * opt->atol / av[i];
  }
  /* the quadratures in the backward error test: without it their accuracy follows lambda's
   * step sequence, and the integrands (du/dp at the bursts' edges) vary faster than lambda
   * (measured: 5e-5 from forward sensitivities at rtol 1e-8 without, 1e-5 with the tolerances
   * below, 3e-6 with the state's, at 1.5 times the backward steps) */
  const double qfac = ss->errcon ? 1.0 : CO_ADJ_QUAD_LOOSE;
  int flag = CVodeCreateB(mem, CV_BDF, &which);
  if (!flag) flag = CVodeInitB(mem, which, adj_rhs, tb, yB);
  if (!flag) flag = CVodeSVtolerancesB(mem, which, opt->rtol, atolB);
  if (!flag) flag = CVodeSetUserDataB(mem, which, a);
  if (!flag) flag = CVodeSetMaxNumStepsB(mem, which, opt->max_steps);
  if (!flag) flag = CVodeSetMaxStepB(mem, which, T / 50.0);
  if (!flag) flag = CVodeSetMaxOrdB(mem, which, 4);
  if (!flag) flag = CVodeSetLinearSolverB(mem, which, LS, A);
  if (!flag) flag = CVodeSetJacFnB(mem, which, adj_jac);
  if (!flag) flag = CVodeQuadInitB(mem, which, adj_quad, qB);
  if (!flag) flag = CVodeSetQuadErrConB(mem, which, SUNTRUE);
  if (!flag) flag = CVodeQuadSStolerancesB(mem, which, qfac * opt->rtol, qfac * opt->atol);
  if (!flag) {
    void *bmem = CVodeGetAdjCVodeBmem(mem, which);
#if SUNDIALS_VERSION_MAJOR < 7
    if (bmem) CVodeSetErrHandlerFn(bmem, adj_err_handler, c);
#endif
    /* the Jacobian entries come from the cache of the step's right-hand side calls: a new
     * Newton matrix every step costs O(nact) */
    flag = bmem ? CVodeSetLSetupFrequency(bmem, 1) : -1;
    if (!flag) flag = CVodeSetJacEvalFrequency(bmem, 1);
  }
  if (flag) {
    status = co_seterr(err, errsz, CO_ERR_ADJOINT, "%s leg: adjoint set-up failed: %s", side,
                       c->msg);
    goto cleanup;
  }
  /* (t_b, t_a]: then the jump lambda(t_a^-) = lambda(t_a^+) - e_W / T; then (t_a, 0] */
  for (int seg = 0; seg < 2; seg++) {
    const double tstop = seg ? 0.0 : ta;
    sunrealtype tret = 0.0;
    if (seg && ta <= 0.0) break;
    flag = CVodeB(mem, tstop, CV_NORMAL);
    if (flag >= 0) flag = CVodeGetB(mem, which, &tret, yB);
    if (flag >= 0) flag = CVodeGetQuadB(mem, which, &tret, qB);
    if (flag < 0) {
      status = co_seterr(err, errsz, CO_ERR_ADJOINT,
                         "%s leg: the adjoint (backward) integration failed near t = %.6g s: %s",
                         side, tret, c->msg);
      goto cleanup;
    }
    steps += adj_nsteps(mem, which);
    for (int p = 0; p < ns; p++) qsum[p] += NV_DATA_S(qB)[p];
    if (seg == 0) {
      NV_DATA_S(yB)[iw] -= 1.0 / T;
      N_VConst(0.0, qB);
      if (ta > 0.0) {
        flag = CVodeReInitB(mem, which, ta, yB);
        if (!flag) flag = CVodeQuadReInitB(mem, which, qB);
        if (flag) {
          status = co_seterr(err, errsz, CO_ERR_ADJOINT, "%s leg: CVodeReInitB failed: %s", side,
                             c->msg);
          goto cleanup;
        }
      }
    }
  }
  /* dG/dp = lambda(0)^T dy0/dp + q_p(0) */
  co_leg_input(c, 0.0, &in0);
  co_sens_initial(c, ss, &in0, lmt0, yS);
  for (int p = 0; p < ns; p++) sres->leg_grad[leg][p] = qsum[p] + N_VDotProd(yB, yS[p]);
  sres->adj_steps[leg] = steps;
  sres->nfsens[leg] = a->nfb;
  sres->nevals[leg] = a->s.nevals;
  /* checkpoint memory (CVODES guide, "Checkpointing scheme"): each checkpoint keeps the
   * Nordsieck array of its order q (q + 1 vectors, and the one of the maximum order when q is
   * lower); the Hermite interpolation keeps y and y' at the c->adj_nd + 1 points of one
   * interval at a time */
  {
    const int nck = c->adj_ncheck;
    sres->adj_checkpoints[leg] = nck;
    ck = (CVadjCheckPointRec *)calloc((size_t)nck + 2, sizeof(CVadjCheckPointRec));
    long vecs = 2L * (c->adj_nd + 1);
    if (ck && !CVodeGetAdjCheckPointsInfo(mem, ck))
      for (int k = 0; k < nck + 1; k++) vecs += ck[k].order + 1 + (ck[k].order < 4);
    else
      vecs += (long)(nck + 1) * 6;
    sres->adj_bytes[leg] = vecs * (long)sizeof(sunrealtype) * ny;
  }
cleanup:
  free(ck);
  if (yS) N_VDestroyVectorArray(yS, ns);
  if (LS) SUNLinSolFree(LS);
  if (A) SUNMatDestroy(A);
  if (yB) N_VDestroy(yB);
  if (qB) N_VDestroy(qB);
  if (atolB) N_VDestroy(atolB);
  free(buf);
  free(a);
  return status;
}
