/* co_adjoint.h - private: the mean-power gradient of one leg by the CVODES adjoint method
 * (co_adjoint.c), called from the leg driver (co_simulate.c) when sens_setup.adjoint is set. */
#ifndef CHAINOPT_CO_ADJOINT_H
#define CHAINOPT_CO_ADJOINT_H

#include <stddef.h>

#include <sundials/sundials_linearsolver.h>
#include <sundials/sundials_nvector.h>

#include "chainopt/co_model.h"
#include "co_leg_ctx.h"

/* default steps between two checkpoints of the forward solution (CVodeAdjInit) */
#define CO_ADJ_STEPS 150
/* power scale of the adjoint's absolute tolerances [W] (co_adjoint_gradient) */
#define CO_ADJ_PREF 100.0
/* the quadratures' tolerances relative to the state's without sens_setup.errcon */
#define CO_ADJ_QUAD_LOOSE 100.0

/* CVodeAdjInit on a forward CVODES memory (before the first co_adjoint_step), with `steps`
 * between checkpoints (0: CO_ADJ_STEPS); 0 on success */
int co_adjoint_init(leg_ctx *c, void *mem, int steps);

/* the backward problem's linear solver: A^T x = b for an arrow matrix A (co_arrow_mat_new); its
 * content `lsol` is a leg_ctx with na, ny and d, e (na doubles each) set */
SUNLinearSolver co_adjoint_solver(SUNContext ctx, leg_ctx *lsol);

/* one forward output step, CVodeF in place of CVode (the checkpoint count goes to c->adj_ncheck) */
int co_adjoint_step(leg_ctx *c, void *mem, double tout, N_Vector y, double *tret);

/* The backward pass after the forward integration stopped at boundary b_end (time b_end T, T the
 * crank period): the gradient of the analysed cycle's mean crank power,
 * (W(b_end T) - W((b_end - 1) T)) / T, with respect to the parameters of ss, into
 * sres->leg_grad[leg] (with the counters and the checkpoint memory of the leg).  lmt0: the leg's
 * musculotendon lengths at t = 0 (for dy(0)/dp); y: a state vector (template for the backward
 * vectors).  Returns CO_OK or a CO_ERR_* status with a message in err. */
int co_adjoint_gradient(void *mem, leg_ctx *c, const sens_setup *ss, const double *lmt0,
                        N_Vector y, int b_end, co_sensresult *sres, int leg, char *err,
                        size_t errsz);

#endif
