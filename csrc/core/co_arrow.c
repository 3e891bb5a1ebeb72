/*
 * co_arrow.c - the structured linear solver of one leg's Newton systems (CO_LS_ARROW).
 *
 * The Newton matrix I - gamma J has an arrow structure (each muscle's states couple only to its
 * own leg's coordinate beta): rows a_i depend on a_i; rows lm_i on a_i, lm_i and beta; row
 * beta_dot on beta, beta_dot and every lm_i; the work integrals are quadratures (their Jacobian
 * rows are left zero, which makes their Newton update a fixed-point update).  The arrow matrix
 * stores only those entries (a custom SUNMatrix), the Jacobian fills it analytically (finite
 * differences only for the two beta columns), and the solver eliminates the muscle blocks onto
 * the 2 x 2 (beta, beta_dot) block in O(nact).
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <sundials/sundials_linearsolver.h>
#include <sundials/sundials_matrix.h>

#include "chainopt/co_model.h"
#include "co_leg_ctx.h"
#include "co_util.h"

/* ---------------------------------------------------------------------------------------------
 * The arrow matrix: a SUNMatrix that stores only the structurally nonzero entries of the leg's
 * Jacobian (and of the Newton matrix I - gamma J built from it by SUNMatScaleAddI):
 *   c0, c1   the beta and beta_dot columns (all rows; activation rows are zero),
 *   aa[i]    d a_i' / d a_i,  la[i] d lm_i' / d a_i,  ll[i] d lm_i' / d lm_i,
 *   r1[i]    d beta_dot' / d lm_i,
 *   dq[r]    the diagonal of the quadrature rows (work integrals; their Jacobian rows are left
 *            zero, which makes their Newton update a fixed-point update).
 * CVODE only clones, zeroes, copies and scale-adds it; every operation is O(nact).  The struct
 * (arrow_mat) is in co_leg_ctx.h: the adjoint's backward problem (co_adjoint.c) fills it too.
 * ------------------------------------------------------------------------------------------- */
static size_t arrow_mat_len(int na, int ny) { return (size_t)(2 * ny + 4 * na + (ny - 2 - 2 * na)); }

size_t co_arrow_mat_bytes(int na, int ny) {
  return sizeof(arrow_mat) + sizeof(double) * arrow_mat_len(na, ny);
}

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

static SUNMatrix arrow_mat_clone(SUNMatrix A) {
  return co_arrow_mat_new(A->sunctx, AM(A)->na, AM(A)->ny);
}

SUNMatrix co_arrow_mat_new(SUNContext ctx, int na, int ny) {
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
int co_arrow_jac(sunrealtype t, N_Vector y, N_Vector fy, SUNMatrix J, void *ud, N_Vector t1,
                 N_Vector t2, N_Vector t3) {
  (void)t1;
  (void)t2;
  (void)t3;
  leg_ctx *c = (leg_ctx *)ud;
  const co_model *m = c->m;
  const int na = c->na, ny = c->ny;
  arrow_mat *M = AM(J);
  co_legin in;
  co_leg_input(c, t, &in);
  const double *yv = NV_DATA_S(y), *f0 = NV_DATA_S(fy);
  if (co_leg_eval(m, &in, yv, NULL, &c->out)) return 1;
  const co_legout *o = &c->out;
  for (int i = 0; i < na; i++) {
    double dda;
    co_activation_rate(m->activation_form, o->u[i], yv[2 + i], m->tau_act, m->tau_deact, &dda);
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

int co_arrow_setup(SUNLinearSolver S, SUNMatrix A) {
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

SUNLinearSolver co_arrow_solver_new(SUNContext ctx, leg_ctx *c) {
  SUNLinearSolver S = SUNLinSolNewEmpty(ctx);
  if (!S) return NULL;
  S->ops->gettype = arrow_gettype;
  S->ops->getid = arrow_getid;
  S->ops->initialize = arrow_initialize;
  S->ops->setup = co_arrow_setup;
  S->ops->solve = arrow_solve;
  S->ops->free = arrow_free;
  S->content = c;
  return S;
}
