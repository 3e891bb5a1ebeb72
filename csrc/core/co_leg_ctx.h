/*
 * co_leg_ctx.h - the context of one leg's integration, shared by its CVODES set-up
 * (co_leg_cvode.c), the driver (co_simulate.c), the arrow linear solver (co_arrow.c), the
 * forward sensitivities (co_sens.c), the adjoint gradient (co_adjoint.c) and the gradient
 * driver (co_simulate_sens.c); private to the core.  The arrow matrix and the sensitivities'
 * per-leg Jacobian entries (struct leg_sens) are here because the adjoint's backward problem
 * reads and fills them too; the header includes none of these files.
 */
#ifndef CHAINOPT_CO_LEG_CTX_H
#define CHAINOPT_CO_LEG_CTX_H

#include <stddef.h>

#include <nvector/nvector_serial.h>
#include <sundials/sundials_linearsolver.h>
#include <sundials/sundials_matrix.h>

#include "chainopt/co_model.h"

struct leg_sens;

/* The leg's inputs at the last time asked for (co_leg_input): CVODE evaluates the right-hand
 * side several times at one t (the Newton iterations of a step, the Jacobian's difference
 * columns), and the crank table and the ten excitations depend on t alone. */
typedef struct leg_input_cache {
  double t, theta, omega, alpha, phase;
  double ug[CO_NGROUP];
  int valid;
} leg_input_cache;

typedef struct leg_ctx {
  const co_model *m;
  const co_crank *crank;
  const co_simopts *opt;
  double theta_off, phase_off;
  int na, ny;
  long nrhs_jac;
  int last_domain;     /* last domain error of the RHS (co_leg_eval code) */
  double last_domain_t;
  char msg[256];       /* the last CVODE message (they are shorter) */
  /* arrow solver factors */
  double *d, *e; /* arrow solver: the muscle rows' beta and beta_dot columns over ll */
  double S[2][2], det;
  double *ytmp, *ftmp;
  double *wfib;        /* na warm starts of the fiber solves (co_legin.wfib); NULL: cold starts */
  co_legout out;
  const co_legconst *k;  /* the model's kernel constants (co_legin.k; in the leg's leg_run) */
  leg_input_cache *ic;   /* the inputs at the last t (co_leg_input; in the leg's leg_run) */
  struct leg_sens *sens; /* forward sensitivities (co_simulate_sens), NULL otherwise */
  int adj_ncheck;        /* checkpoints of the adjoint's forward pass (co_adjoint_step) */
  int adj_nd;            /* steps between the adjoint's checkpoints (co_adjoint_init) */
  const double *atolv;   /* the absolute tolerances per state (ewt_fn) */
  double tol_scale;      /* tolerances x this (ewt_fn) */
  int spinup;            /* 1: steady cycles with a spin-up revolution (ewt_fn) */
} leg_ctx;

/* ---- one leg's CVODES integrator (co_leg_cvode.c) ------------------------------------------ */
/* the leg's crank and excitation inputs at time t */
void co_leg_input(const leg_ctx *c, double t, co_legin *in);

typedef struct sens_setup sens_setup;
/* One leg's integrator: CVODE(S) memory, vectors, linear solver and the leg context. */
typedef struct leg_run {
  SUNContext ctx;
  void *mem;
  N_Vector y, atol;
  SUNMatrix A;
  SUNLinearSolver LS;
  double *work;
  leg_ctx *c;
  N_Vector *yS, *ySo; /* forward sensitivities and their output copy (ss given, not adjoint) */
  double lmt0[CO_MAX_ACT]; /* musculotendon lengths at t = 0 (the adjoint's dy(0)/dp) */
  co_legconst k;           /* the model's kernel constants (leg_ctx.k) */
  leg_input_cache ic;      /* the inputs at the last t (leg_ctx.ic) */
} leg_run;

/* Set-up of one leg: context, initial state (the foot angle pedal_angle0 + start_offset),
 * tolerances, CVODE(S) and its linear solver, and the forward sensitivities or the adjoint's
 * checkpointing (ss->adjoint) when `ss` is given; what was allocated is in *r, which
 * co_leg_free frees (also after a failed set-up). */
int co_leg_setup(leg_run *r, const co_model *m, const co_crank *crank, const co_simopts *opt,
                 int leg, double left_phase, double start_offset, const sens_setup *ss,
                 char *err, size_t errsz);
/* CVODE(S)' counters and the heap of one leg, into res (and sres with forward sensitivities) */
void co_leg_statistics(const leg_run *r, const co_model *m, const co_simopts *opt, int leg,
                       co_simresult *res, const sens_setup *ss, co_sensresult *sres);
void co_leg_free(leg_run *r, const sens_setup *ss);

/* ---- the leg driver and one-leg symmetry (co_simulate.c) ----------------------------------- */
/* One leg over its cycles, its recorded rows (if rec) from rec on (the leg's own block of the
 * record); `ss` (NULL for a plain simulation) adds the mean-power gradient by
 * forward sensitivities or, with ss->adjoint, by the adjoint method (co_adjoint.c), with its
 * counters, into sres (grad into sres->leg_grad[leg]); extra_half: record half a cycle more
 * (one_leg). */
int co_simulate_leg(const co_model *m, const co_crank *crank, const co_simopts *opt, int leg,
                    double left_phase, int extra_half, double *rec, co_simresult *res,
                    const sens_setup *ss, co_sensresult *sres, char *err, size_t errsz);
/* 1 where one leg stands for both (opt->one_leg and the symmetry holds) */
int co_one_leg_applies(const co_ring *ring, const co_simopts *opt);
/* the left leg's analysed cycle (and record, if rec) from the right leg's */
void co_left_from_right(const co_model *m, const co_simopts *opt, co_simresult *res, double *rec);

/* ---- the arrow matrix and linear solver (co_arrow.c) ---------------------------------------- */
/* The structurally nonzero entries of a leg's Jacobian (co_arrow.c describes them). */
typedef struct arrow_mat {
  int na, ny;
  double *c0, *c1, *aa, *la, *ll, *r1, *dq;
  double buf[]; /* 2 ny + 4 na + (ny - 2 - 2 na) values */
} arrow_mat;

#define AM(A) ((arrow_mat *)(A)->content)

SUNMatrix co_arrow_mat_new(SUNContext ctx, int na, int ny);
/* heap of one arrow matrix [bytes] */
size_t co_arrow_mat_bytes(int na, int ny);
SUNLinearSolver co_arrow_solver_new(SUNContext ctx, leg_ctx *c);
/* the solver's set-up: the elimination of the muscle blocks of A into S->content, a leg_ctx
 * with na and d, e (na doubles each); 0, or 1 (recoverable) for a singular block */
int co_arrow_setup(SUNLinearSolver S, SUNMatrix A);
/* CVLsJacFn of the arrow matrix: analytic muscle entries, difference columns in beta, beta_dot */
int co_arrow_jac(sunrealtype t, N_Vector y, N_Vector fy, SUNMatrix J, void *ud, N_Vector t1,
                 N_Vector t2, N_Vector t3);

/* ---- forward sensitivities (co_sens.c) ------------------------------------------------------ */
struct sens_setup {
  int nexc, nring, ns, errcon, central;
  const co_crank *tab[CO_NRING][2];    /* perturbed crank tables per ring parameter */
  double wt[CO_NRING][3];              /* d/dp = wt0 base + wt1 tab0 + wt2 tab1 */
  double pbar[CO_NSENS];               /* parameter scales for the sensitivity tolerances */
  int adjoint;                         /* 1: the gradient by the adjoint method (co_adjoint.c) */
  int adj_steps;                       /* steps between checkpoints (0: CO_ADJ_STEPS) */
};

/* One leg's Jacobian entries for the sensitivities, cached per (t, y) (co_sens_entries): the
 * difference columns of f and the analytic muscle entries of co_sens.c's module comment. */
typedef struct leg_sens {
  const sens_setup *ss;
  double *f0, *fc[5]; /* f(t, y) and its columns in beta, beta_dot, theta, omega, alpha */
  double *ytmp, *ftmp, *fm;
  double *ylast, tlast; /* (t, y) of the cached Jacobian entries below */
  int cached;
  double aa[CO_MAX_ACT], la[CO_MAX_ACT], ll[CO_MAX_ACT], r1[CO_MAX_ACT], dpc[CO_MAX_ACT],
      dpm[CO_MAX_ACT], dadu[CO_MAX_ACT];
  double dadu_l[CO_MAX_ACT]; /* rigid tendons: d(slot y[2+na+i]')/du (co_model.h), else 0 */
  co_legout out;
  long nevals;
} leg_sens;

/* doubles of a leg_sens workspace, and its vectors laid out in `work` (that many doubles) */
#define CO_SENS_WORK(ny) (10 * (size_t)(ny))
void co_sens_layout(leg_sens *s, const sens_setup *ss, double *work, int ny);
/* the Jacobian entries of f at (t, y) into s (recomputed only for a new (t, y)); the crank-input
 * columns too when `ncol` is 5.  Returns 0, or 1 where f cannot be evaluated (recoverable). */
int co_sens_entries(const leg_ctx *c, leg_sens *s, double t, const co_legin *in, const double *y,
                    int ncol);
/* d(theta, omega, alpha)/dp at time t for each ring parameter of ss */
void co_sens_crank_rates(const leg_ctx *c, const sens_setup *ss, double t, const co_legin *in,
                         double dcr[CO_NRING][3]);
/* initial sensitivities dy(0)/dp of one leg from its inputs `in` and musculotendon lengths lmt0
 * at t = 0 */
void co_sens_initial(const leg_ctx *c, const sens_setup *ss, const co_legin *in,
                     const double *lmt0, N_Vector *yS);

/* The set-up of co_simulate_sens: the ring `base` (ring as given, normalized if
 * sopt->perimeter > 0; r0 its parameters), the parameter scales and the crank tables, *tabs
 * (malloc'ed; [0] the base table, then a pair per ring parameter, *ntab in all; the caller frees
 * it, also on failure). */
int co_sens_prepare(const co_ring *ring, const co_simopts *opt, const co_sensopts *sopt,
                    co_ring *base, sens_setup *ss, co_crank **tabs, int *ntab,
                    co_sensresult *sres, char *err, size_t errsz);
/* Attach sensitivities to a leg's CVODES memory: workspace (c->sens), the vector arrays yS
 * (initial sensitivities from the initial inputs `in` and musculotendon lengths lmt0) and ySo
 * (for CVodeGetSens), and CVodeSensInit with the options of ss.  On failure the caller still
 * frees with co_sens_free. */
int co_sens_attach(void *mem, leg_ctx *c, const sens_setup *ss, N_Vector y, const co_legin *in,
                   const double *lmt0, N_Vector **yS, N_Vector **ySo, char *err, size_t errsz);
/* the sensitivity counters of leg `leg` into sres */
void co_sens_stats(void *mem, const leg_ctx *c, int leg, co_sensresult *sres);
/* heap of one leg's sensitivities: workspace and the two vector arrays [bytes] */
size_t co_sens_bytes(int ny, int ns);
/* free what co_sens_attach allocated (any of it may be NULL) */
void co_sens_free(leg_ctx *c, const sens_setup *ss, N_Vector *yS, N_Vector *ySo);

#endif
