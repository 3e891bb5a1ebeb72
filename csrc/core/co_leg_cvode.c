/*
 * co_leg_cvode.c - one leg's CVODES integrator: its inputs at a time (crank table and
 * excitations, co_leg_input), the right-hand side CVODE calls, where SUNDIALS' messages go, the
 * error weights of the spin-up revolution and the weighted norm, the set-up (initial state,
 * tolerances, linear solver, sensitivities or the adjoint's checkpointing), the counters and the
 * heap of a finished run, and freeing it.  The driver that runs a leg over its revolutions is
 * co_simulate.c.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cvodes/cvodes.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_linearsolver.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "chainopt/co_model.h"
#include "co_adjoint.h"
#include "co_leg_ctx.h"
#include "co_sundials_compat.h"
#include "co_util.h"

void co_leg_input(const leg_ctx *c, double t, co_legin *in) {
  leg_input_cache *ic = c->ic;
  if (!ic || !ic->valid || ic->t != t) {
    double th, w, al;
    co_crank_at_time(c->crank, t, &th, &w, &al);
    const double phase = t / c->crank->period + c->phase_off;
    if (!ic) { /* no cache: the inputs alone, the excitations in co_leg_eval */
      *in = (co_legin){th + c->theta_off, w, al, phase, c->opt->exc, c->wfib, c->k, NULL};
      return;
    }
    ic->t = t;
    ic->theta = th + c->theta_off;
    ic->omega = w;
    ic->alpha = al;
    ic->phase = phase;
    for (int g = 0; g < CO_NGROUP; g++) ic->ug[g] = co_excitation(c->opt->exc + 4 * g, phase);
    ic->valid = 1;
  }
  *in = (co_legin){ic->theta, ic->omega, ic->alpha, ic->phase, c->opt->exc, c->wfib, c->k,
                   ic->ug};
}

static int rhs(sunrealtype t, N_Vector y, N_Vector ydot, void *ud) {
  leg_ctx *c = (leg_ctx *)ud;
  co_legin in;
  co_leg_input(c, t, &in);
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

/* The error weights of steady cycles with a spin-up revolution (CVodeWFtolerances; CVODE guide,
 * "Error weight function"): CVODE's own 1 / (rtol |y_i| + atol_i) with both tolerances x
 * c->tol_scale, which the driver sets per output interval (spinup_factor over the first
 * revolution, 1 after it).  The first revolution only carries the state from its guess toward
 * the periodic orbit, where the settling test and the analysed revolution come later; at 10x
 * looser tolerances the circle's runs take 12-17 % fewer steps at 60-120 rpm, and the state it
 * hands on is off the orbit by less than the transient the second revolution removes anyway.
 * A tolerance changed with CVodeSVtolerances between CVode calls is not usable in SUNDIALS 6.4
 * (the weight function's data pointer is reset until the next CVodeInit), hence this. */
static int ewt_fn(N_Vector y, N_Vector w, void *ud) {
  const leg_ctx *c = (const leg_ctx *)ud;
  const double *yv = NV_DATA_S(y);
  double *wv = NV_DATA_S(w);
  const double f = c->tol_scale, rt = c->opt->rtol * f;
  for (int i = 0; i < c->ny; i++) {
    const double d = rt * fabs(yv[i]) + f * c->atolv[i];
    if (!(d > 0.0)) return -1;
    wv[i] = 1.0 / d;
  }
  return 0;
}

/* The weighted root-mean-square norm of CVODE's error and convergence tests (the serial
 * N_Vector's nvwrmsnorm: sqrt(sum_i (x_i w_i)^2 / n)), with four partial sums: the library's
 * single running sum is a chain of dependent additions, and this norm is taken several times a
 * step (7 % of a simulation's time by perf).  The sums' order differs, so the norm differs from
 * the library's in the last bits. */
static sunrealtype wrms_norm(N_Vector x, N_Vector w) {
  const sunindextype n = NV_LENGTH_S(x);
  const sunrealtype *xd = NV_DATA_S(x), *wd = NV_DATA_S(w);
  sunrealtype s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
  sunindextype i = 0;
  for (; i + 4 <= n; i += 4) {
    const sunrealtype a = xd[i] * wd[i], b = xd[i + 1] * wd[i + 1], c = xd[i + 2] * wd[i + 2],
                      d = xd[i + 3] * wd[i + 3];
    s0 += a * a;
    s1 += b * b;
    s2 += c * c;
    s3 += d * d;
  }
  for (; i < n; i++) {
    const sunrealtype a = xd[i] * wd[i];
    s0 += a * a;
  }
  return sqrt(((s0 + s1) + (s2 + s3)) / (sunrealtype)n);
}


/* Set-up of one leg: context, initial state, tolerances, CVODE(S) and its linear solver, and
 * the forward sensitivities or the adjoint's checkpointing (ss->adjoint) when `ss` is given.
 * What was allocated is in *r (co_leg_free frees it). */
int co_leg_setup(leg_run *r, const co_model *m, const co_crank *crank, const co_simopts *opt,
                 int leg, double left_phase, double start_offset, const sens_setup *ss,
                     char *err, size_t errsz) {
  const int na = m->nact, ny = CO_LEG_NY(na);
  const double T = crank->period;
  int status = CO_OK;
  SUNContext ctx = NULL;
  void *mem = NULL;
  N_Vector y = NULL, atol = NULL;
  SUNMatrix A = NULL;
  SUNLinearSolver LS = NULL;
  double *work = NULL;
  memset(r, 0, sizeof *r);
  leg_ctx *c = (leg_ctx *)calloc(1, sizeof(leg_ctx));
  if (!c) return co_seterr(err, errsz, CO_ERR_NOMEM, "out of memory (leg workspace)");
  work = (double *)calloc((size_t)(3 * na + 2 * ny + 8), sizeof(double));
  if (!work) {
    status = co_seterr(err, errsz, CO_ERR_NOMEM, "out of memory (leg workspace)");
    goto done;
  }
  c->m = m;
  co_legconst_init(m, &r->k, 1);
  c->k = &r->k;
  c->ic = &r->ic; /* r->ic.valid = 0 (memset above) */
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
  /* Warm starts of the fiber solves, except under the adjoint method: its backward pass
   * re-integrates the forward solution from the checkpoints (CVODES guide, "Checkpointing
   * scheme") and needs the same steps again, so the forward right-hand side must be a function
   * of (t, y) alone; a warm start agrees with a cold one to ~1e-11 only (tests/c/test_fiber.c). */
  c->wfib = (ss && ss->adjoint) ? NULL : work + 2 * na + 2 * ny + 8;
  for (int i = 0; c->wfib && i < na; i++) c->wfib[i] = NAN;

  if (co_sun_context_create(&ctx)) {
    status = co_seterr(err, errsz, CO_ERR_CVODE, "SUNContext_Create failed");
    goto done;
  }
#if SUNDIALS_VERSION_MAJOR >= 7
  SUNContext_ClearErrHandlers(ctx);
  SUNContext_PushErrHandler(ctx, err_handler, c);
#endif
  y = N_VNew_Serial(ny, ctx);
  if (y) y->ops->nvwrmsnorm = wrms_norm; /* CVODE's vectors are clones of y: they share it */
  atol = N_VNew_Serial(ny, ctx);
  if (!y || !atol) {
    status = co_seterr(err, errsz, CO_ERR_NOMEM, "out of memory (N_Vector)");
    goto done;
  }
  /* initial state: documented in co_model.h; beta from the pedal angle, muscles in static
   * equilibrium at the activation equal to the excitation at t = 0 */
  double *y0 = NV_DATA_S(y);
  memset(y0, 0, sizeof(double) * ny);
  co_legin in;
  co_leg_input(c, 0.0, &in);
  y0[0] = m->pedal_angle0 + start_offset - m->pelvis_tilt;
  y0[1] = m->pedal_rate0;
  double q[3];
  if (co_leg_kinematics(m, in.theta, in.omega, y0[0], y0[1], q, NULL)) {
    status = co_seterr(err, errsz, CO_ERR_MODEL,
                       "%s leg: no loop closure at the initial state (crank angle %.1f deg, pedal "
                       "angle %.1f deg): the hip is too far from or too close to the crank",
                       leg ? "left" : "right", in.theta * 180 / CO_PI,
                       (m->pedal_angle0 + start_offset) * 180 / CO_PI);
    goto done;
  }
  double *lmt0 = r->lmt0;
  for (int i = 0; i < na; i++) {
    const double u = co_excitation(opt->exc + 4 * m->act[i].group, in.phase);
    const double lmt = co_actuator_length(m, i, q, NULL);
    lmt0[i] = lmt;
    y0[2 + i] = u;
    /* rigid tendons: the slot is the force's activation (co_model.h, state layout) */
    y0[2 + na + i] = !m->muscles_on ? 1.0 : m->rigid_tendon ? u
                                                           : co_muscle_equilibrium(m, i, u, lmt);
  }
  /* absolute tolerances by state type */
  double *av = NV_DATA_S(atol);
  for (int i = 0; i < ny; i++) av[i] = opt->atol;
  av[1] = 10.0 * opt->atol;                                   /* rad/s */
  for (int i = 2 + 2 * na; i < ny; i++) av[i] = 1e3 * opt->atol; /* J */

  /* Sensitivities: CVODES works on arrays of ns vectors; SUNDIALS' fused and vector-array
   * operations do them in one call each instead of one per vector (clones inherit this). */
  if (ss && !ss->adjoint) N_VEnableFusedOps_Serial(y, SUNTRUE);
  mem = CVodeCreate(CV_BDF, ctx);
  if (!mem) {
    status = co_seterr(err, errsz, CO_ERR_CVODE, "CVodeCreate failed");
    goto done;
  }
#if SUNDIALS_VERSION_MAJOR < 7
  CVodeSetErrHandlerFn(mem, err_handler, c);
#endif
  int flag = CVodeInit(mem, rhs, 0.0, y);
  c->atolv = NV_DATA_S(atol);
  c->tol_scale = 1.0;
  c->spinup = opt->cycles == 0 && !ss && opt->spinup_factor != 1.0;
  if (!flag)
    flag = c->spinup ? CVodeWFtolerances(mem, ewt_fn) : CVodeSVtolerances(mem, opt->rtol, atol);
  if (!flag) flag = CVodeSetUserData(mem, c);
  if (!flag) flag = CVodeSetMaxNumSteps(mem, opt->max_steps);
  if (!flag) flag = CVodeSetMaxStep(mem, T / 50.0);
  /* The first step is set rather than estimated: CVODE's estimate depends on the first output
   * time, which differs between the paper's path (output at the last two revolution ends) and
   * steady cycles (every revolution end); with one first step both integrate the same steps,
   * so an unsettled steady run is the paper's path exactly.  1e-3 T rtol is of the size of
   * CVODE's estimates here (2.5e-9 to 4.8e-9 s at rtol 1e-5, 1.4e-11 to 2.7e-11 s at 1e-8 for
   * 90 and 60 rpm); a too large first step is cut by the error test. */
  if (!flag) flag = CVodeSetInitStep(mem, 1e-3 * T * opt->rtol);
  /* A tighter Newton convergence test than CVODE's 0.1 (and BDF order <= 4) keeps the local
   * error estimates clean at the model's remaining kinks (conditional-point blends, wrap
   * onsets): fewer steps at the same accuracy on this model (bench/, measured). */
  if (!flag) flag = CVodeSetNonlinConvCoef(mem, 0.03);
  if (!flag) flag = CVodeSetMaxOrd(mem, 4);
  if (flag) {
    status = co_seterr(err, errsz, CO_ERR_CVODE, "CVODE set-up failed: %s", c->msg);
    goto done;
  }
  if (opt->linsolver == CO_LS_DENSE) {
    A = SUNDenseMatrix(ny, ny, ctx);
    if (A) LS = SUNLinSol_Dense(y, A, ctx);
  } else {
    A = co_arrow_mat_new(ctx, na, ny);
    if (A) LS = co_arrow_solver_new(ctx, c);
  }
  if (!A || !LS) {
    status = co_seterr(err, errsz, CO_ERR_NOMEM, "out of memory (linear solver)");
    goto done;
  }
  flag = CVodeSetLinearSolver(mem, LS, A);
  if (!flag && opt->linsolver != CO_LS_DENSE) {
    /* The arrow solver's set-up is O(nact), so the Newton matrix I - gamma J is rebuilt every
     * step (CVODE's default is every 20 steps) and J itself every 5 steps (default 51): the
     * beta columns change quickly along the cycle, and a stale Newton matrix made most of the
     * nonlinear convergence failures (each cuts the step by 4); measured in bench/. */
    flag = CVodeSetJacFn(mem, co_arrow_jac);
    if (!flag) flag = CVodeSetLSetupFrequency(mem, 1);
    if (!flag) flag = CVodeSetJacEvalFrequency(mem, 5);
  }
  if (flag) {
    status = co_seterr(err, errsz, CO_ERR_CVODE, "CVODE linear solver set-up failed: %s", c->msg);
    goto done;
  }
  if (ss && ss->adjoint) {
    if (co_adjoint_init(c, mem, ss->adj_steps))
      status = co_seterr(err, errsz, CO_ERR_CVODE, "CVodeAdjInit failed: %s", c->msg);
  } else if (ss) {
    status = co_sens_attach(mem, c, ss, y, &in, lmt0, &r->yS, &r->ySo, err, errsz);
  }
done:
  r->ctx = ctx;
  r->mem = mem;
  r->y = y;
  r->atol = atol;
  r->A = A;
  r->LS = LS;
  r->work = work;
  r->c = c;
  return status;
}

/* CVODE(S)' counters and the heap of one leg. */
void co_leg_statistics(const leg_run *r, const co_model *m, const co_simopts *opt, int leg,
                           co_simresult *res, const sens_setup *ss, co_sensresult *sres) {
  const int na = m->nact, ny = CO_LEG_NY(na);
  void *mem = r->mem;
  const leg_ctx *c = r->c;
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
                           : 2 * co_arrow_mat_bytes(na, ny);
    size_t own = sizeof(leg_ctx) + sizeof(double) * (size_t)(3 * na + 2 * ny + 8) +
                 2 * sizeof(double) * (size_t)ny + mat;
    if (ss && !ss->adjoint) own += co_sens_bytes(ny, ss->ns);
    res->workspace_bytes[leg] = (long)own + (lrw + lrls) * (long)sizeof(sunrealtype) +
                                (liw + lils) * (long)sizeof(long);
    if (ss && !ss->adjoint) co_sens_stats(mem, c, leg, sres);
  }
}

void co_leg_free(leg_run *r, const sens_setup *ss) {
  if (r->mem) CVodeFree(&r->mem);
  if (r->c) co_sens_free(r->c, ss, r->yS, r->ySo);
  if (r->LS) SUNLinSolFree(r->LS);
  if (r->A) SUNMatDestroy(r->A);
  if (r->y) N_VDestroy(r->y);
  if (r->atol) N_VDestroy(r->atol);
  if (r->ctx) SUNContext_Free(&r->ctx);
  free(r->work);
  free(r->c);
}
