/* test_adjoint_solver.c - the adjoint's transposed arrow solver (co_adjoint.c): after SUNDIALS'
 * SUNMatScaleAddI has formed A = I - gamma K from an arrow matrix K, the solver's x must satisfy
 * A^T x = b, checked against A^T x assembled entry by entry from the arrow pattern. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <nvector/nvector_serial.h>

#include "co_adjoint.h"
#include "co_sundials_compat.h"
#include "co_test.h"

static double rnd(unsigned *s) {
  *s = *s * 1103515245u + 12345u;
  return ((*s >> 8) & 0xffff) / 65536.0 - 0.5;
}

/* y = A^T x for the arrow matrix A (its structural entries, co_leg_ctx.h) */
static void arrow_tmul(const arrow_mat *M, const double *x, double *y) {
  const int na = M->na, ny = M->ny;
  memset(y, 0, sizeof(double) * (size_t)ny);
  for (int r = 0; r < 2 + 2 * na; r++) { /* columns 0 and 1 of A: rows beta, beta_dot, lm_i */
    if (r >= 2 && r < 2 + na) continue;
    y[0] += M->c0[r] * x[r];
    y[1] += M->c1[r] * x[r];
  }
  for (int i = 0; i < na; i++) {
    const int ia = 2 + i, il = 2 + na + i;
    y[ia] += M->aa[i] * x[ia] + M->la[i] * x[il]; /* column a_i: rows a_i, lm_i */
    y[il] += M->ll[i] * x[il] + M->r1[i] * x[1];  /* column lm_i: rows lm_i, beta_dot */
  }
  for (int r = 2 + 2 * na; r < ny; r++) y[r] += M->dq[r - 2 - 2 * na] * x[r];
}

int main(void) {
  SUNContext ctx = NULL;
  if (co_sun_context_create(&ctx)) return 1;
  const int na = 15, ny = CO_LEG_NY(15);
  unsigned seed = 7u;
  for (int trial = 0; trial < 5; trial++) {
    SUNMatrix K = co_arrow_mat_new(ctx, na, ny);
    arrow_mat *M = AM(K);
    for (int r = 0; r < 2 + 2 * na; r++) {
      if (r >= 2 && r < 2 + na) continue;
      M->c0[r] = 3.0 * rnd(&seed);
      M->c1[r] = 3.0 * rnd(&seed);
    }
    for (int i = 0; i < na; i++) {
      M->aa[i] = -50.0 * (1.0 + rnd(&seed));
      M->la[i] = 10.0 * rnd(&seed);
      M->ll[i] = -20.0 * (1.0 + rnd(&seed));
      M->r1[i] = 5.0 * rnd(&seed);
    }
    SUNMatScaleAddI(-0.01 * (1 + trial), K); /* A = I - gamma K, as CVLS forms it */
    double d[CO_MAX_ACT], e[CO_MAX_ACT];
    leg_ctx lsol;
    memset(&lsol, 0, sizeof lsol);
    lsol.na = na;
    lsol.ny = ny;
    lsol.d = d;
    lsol.e = e;
    SUNLinearSolver LS = co_adjoint_solver(ctx, &lsol);
    N_Vector x = N_VNew_Serial(ny, ctx), b = N_VNew_Serial(ny, ctx);
    for (int r = 0; r < ny; r++) NV_DATA_S(b)[r] = rnd(&seed);
    CHECK(SUNLinSolSetup(LS, K) == 0);
    CHECK(SUNLinSolSolve(LS, K, x, b, 0.0) == 0);
    double y[CO_LEG_NY(CO_MAX_ACT)];
    arrow_tmul(M, NV_DATA_S(x), y);
    for (int r = 0; r < ny; r++) CHECK_CLOSE(y[r], NV_DATA_S(b)[r], 1e-12);
    N_VDestroy(x);
    N_VDestroy(b);
    SUNLinSolFree(LS);
    SUNMatDestroy(K);
  }
  SUNContext_Free(&ctx);
  return co_test_report("test_adjoint_solver");
}
