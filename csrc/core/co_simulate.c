/*
 * co_simulate.c - forward-dynamic simulation of both legs with SUNDIALS CVODES (BDF, Newton):
 * the integration driver.
 *
 * The legs do not interact (pelvis fixed, crank prescribed), so each is its own ODE system of
 * CO_LEG_NY(nact) states, integrated from a documented initial state over `cycles` crank
 * revolutions; the last revolution is analysed (Rankin & Neptune 2008, sec. 2.4).  One leg's
 * integration is set up (co_leg_setup, co_leg_cvode.c), run over its output times
 * (leg_run_cycles, here) and its counters read (co_leg_statistics); co_simulate runs the right
 * leg and then the left one (or takes the left from the right, one_leg); co_simulate_sens.c
 * runs the legs with forward sensitivities or with the adjoint method (co_adjoint.c: CVodeF
 * records checkpoints of the forward pass, and a backward pass after it gives the gradient).
 *
 * Linear solver: CO_LS_ARROW is the structured solver of co_arrow.c (an analytic Jacobian of the
 * arrow-shaped Newton matrix, eliminated in O(nact)); CO_LS_DENSE is SUNDIALS' dense solver with
 * its difference-quotient Jacobian, kept as a reference.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cvodes/cvodes.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_linearsolver.h>

#include "chainopt/co_model.h"
#include "co_adjoint.h"
#include "co_leg_ctx.h"
#include "co_sundials_compat.h"
#include "co_util.h"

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


/* Steady cycles.  Revolution by revolution the leg's state is a fixed-point iteration
 * x_k = Phi(x_{k-1}) (Phi: one revolution of the ODE), and near the periodic orbit x* a settling
 * transient shrinks by a factor rho per revolution (the dominant eigenvalue of Phi's Jacobian,
 * the monodromy matrix).  Then P_k - P* ~ (P_k - P_{k-1}) rho / (1 - rho): the change between
 * two revolutions overstates the error of the later one by about 1/rho.  Measured at rtol 1e-9
 * on the circular ring (bench_simulate's revolution table): the foot angle's change shrinks from
 * 5.4-9.9 deg over the first revolution to 2.3e-4-3.1e-2 deg over the second (rho 2e-5 to 5e-3
 * at 60-120 rpm), and the power's error with it.
 *
 * rho is estimated from the power once three revolutions have run, |P_k - P_{k-1}| /
 * |P_{k-1} - P_{k-2}|, and, while the foot angle's change d_k is larger than drift_tol, from
 * d_k / d_{k-1} too, taking the larger.  Below drift_tol the foot angle's change is of the size
 * of its own integration error at the tolerances of use (1.3e-4 rad over a 90-rpm revolution
 * at rtol 1e-5), and says nothing.  The foot angle alone is not enough: on some designs it
 * settles within a revolution while the power's transient shrinks only 12-60x
 * (tools/path_accuracy.py, 120 rpm); and a transient of two modes can look fast over the first
 * three revolutions and slow after (a 120-rpm design whose power changed by 28 %, 0.23 % and
 * 0.11 % over its second to fourth: its foot angle's changes show the slow mode).  NAN before
 * three revolutions. */
static double cycle_contraction(const co_simopts *opt, double pb, double pprev, double pprev2,
                                double db, double dprev) {
  if (!isfinite(pprev2) || pprev == pprev2) return NAN;
  double rho = fabs((pb - pprev) / (pprev - pprev2));
  if (isfinite(dprev) && dprev != 0.0 && fabs(db) > opt->drift_tol)
    rho = fmax(rho, fabs(db / dprev));
  return rho;
}

/* Settled (co_model.h, cycle_tol): the foot angle's change |d_k| <= drift_tol, and the error
 * of P_k, estimated as e_k = |P_k - P_{k-1}| x max(rho / (1 - rho), contraction_max) where
 * rho <= contraction_max and as |P_k - P_{k-1}| otherwise (two revolutions agree), within
 * cycle_tol |P_k|.  The extrapolation is trusted over one factor contraction_max at most:
 * without that floor the two-mode design above passed at its third revolution, 8e-4 from its
 * periodic power. */
static int cycle_settled(const co_simopts *opt, double pb, double pprev, double db, double rho) {
  if (!isfinite(pprev) || fabs(db) > opt->drift_tol) return 0;
  double e = fabs(pb - pprev);
  if (rho <= opt->contraction_max) e *= fmax(rho / (1.0 - rho), opt->contraction_max);
  return e <= opt->cycle_tol * fabs(pb);
}

/* Integration of one leg over its output times: the recorded rows (row k at rec + k width), and
 * at the cycle boundaries the analysed cycle's works, energies and mean power (and its gradient
 * with forward sensitivities; the adjoint's comes from the backward pass after this,
 * co_simulate_leg). */
static int leg_run_cycles(leg_run *r, const co_model *m, const co_crank *crank,
                          const co_simopts *opt, int leg, int extra_half, double *rec,
                          co_simresult *res, const sens_setup *ss, co_sensresult *sres,
                          char *err, size_t errsz) {
  const int na = m->nact;
  const double T = crank->period;
  int status = CO_OK, flag;
  void *mem = r->mem;
  N_Vector y = r->y, *ySo = r->ySo;
  leg_ctx *c = r->c;
  const int fwd = ss && !ss->adjoint, adj = ss && ss->adjoint;
  /* Output times.  Recording: every sample, k T / spc.  Otherwise the cycle boundaries: every
   * one in steady mode, only the analysed cycle's two with a fixed count (as the paper's runs
   * always did: CVODE's first step depends on the first output time).  At each boundary b the
   * work integrals, the leg's energy and the crank-work sensitivities are kept; the analysed
   * cycle is the difference of two consecutive boundaries. */
  const int spc = opt->samples_per_cycle;
  const int steady = opt->cycles == 0;
  const int width = CO_REC_WIDTH(na);
  /* first boundary output: without records, a fixed count looks at the last two revolutions
   * only (the analysed one, and the one before for drift_decay) */
  const int b0 = (spc == 0 && !steady) ? (opt->cycles >= 2 ? opt->cycles - 2 : 0) : 0;
  const int extra = (rec && spc > 0 && extra_half) ? spc / 2 : 0;
  double wprev[CO_MAX_ACT + 2] = {0}, wcur[CO_MAX_ACT + 2] = {0};
  double sprev[CO_NSENS] = {0}, scur[CO_NSENS] = {0};
  double eprev = 0.0, pprev = NAN, pprev2 = NAN, bprev = 0.0, dprev = NAN;
  int have_prev = 0, b_end = -1;
  for (int k = 0;; k++) {
    const int b = spc > 0 ? k / spc : b0 + k;
    const int at_boundary = spc > 0 ? (k % spc == 0) : 1;
    if (b_end >= 0 && (spc == 0 || k > b_end * spc + extra)) break;
    const double tout = spc > 0 ? k * T / spc : b * T;
    sunrealtype tret = 0.0;
    if (tout > 0.0) {
      /* the spin-up revolution's tolerances (ewt_fn): the first revolution, up to t = T */
      c->tol_scale = (c->spinup && tout <= T) ? opt->spinup_factor : 1.0;
      flag = adj ? co_adjoint_step(c, mem, tout, y, &tret)
                 : CVode(mem, tout, y, &tret, CV_NORMAL);
      if (flag < 0) {
        double th, w, al;
        co_crank_at_time(crank, tret, &th, &w, &al);
        res->fail_t = tret;
        res->fail_theta = th + c->theta_off;
        res->fail_flag = flag;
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
        return status;
      }
    }
    if (fwd && tout > 0.0 && at_boundary) {
      sunrealtype ts = 0.0;
      if (CVodeGetSens(mem, &ts, ySo)) {
        status = co_seterr(err, errsz, CO_ERR_CVODE, "%s leg: CVodeGetSens failed: %s",
                           leg ? "left" : "right", c->msg);
        return status;
      }
    }
    co_legin ink;
    co_leg_input(c, tout, &ink);
    /* output evaluations solve cold and leave the warm starts alone, so that the integrated
     * steps do not depend on the output times (samples, revolution ends) */
    ink.wfib = NULL;
    const double *yv = NV_DATA_S(y);
    if (co_leg_eval(m, &ink, yv, NULL, &c->out)) {
      status = co_seterr(err, errsz, CO_ERR_NONFINITE, "%s leg: state outside the model at t = %g",
                         leg ? "left" : "right", tout);
      return status;
    }
    res->warn_pennation += c->out.warn_pennation;
    res->warn_lm += c->out.warn_lm;
    if (rec && spc > 0) record_row(m, &ink, yv, &c->out, rec + (size_t)k * width);
    if (!at_boundary || b_end >= 0) continue;
    wcur[0] = yv[2 + 2 * na];
    wcur[1] = yv[3 + 2 * na];
    for (int i = 0; i < na; i++) wcur[2 + i] = yv[4 + 2 * na + i];
    if (fwd)
      for (int p = 0; p < ss->ns; p++)
        scur[p] = tout > 0.0 ? NV_DATA_S(ySo[p])[2 + 2 * na] : 0.0;
    if (have_prev) {
      const double pb = (wcur[0] - wprev[0]) / T;
      const double db = yv[0] - bprev; /* the foot angle's change over the revolution */
      const double rho = cycle_contraction(opt, pb, pprev, pprev2, db, dprev);
      const int conv = cycle_settled(opt, pb, pprev, db, rho);
      const int done = steady ? ((b >= opt->cycles_min && conv) || b >= opt->cycles_max)
                              : (b >= opt->cycles);
      if (done) {
        b_end = b;
        res->cycles[leg] = b;
        res->steady[leg] = steady ? conv : 1;
        res->drift[leg] = db;
        res->contraction[leg] = rho;
        /* beyond drift_max and not shrinking like a settling transient (the revolution
         * before's change, when there was one, times drift_decay): not periodic */
        if (!(fabs(db) <= opt->drift_max) &&
            !(isfinite(dprev) && fabs(db) <= opt->drift_decay * fabs(dprev))) {
          status = co_seterr(err, errsz, CO_ERR_NONPERIODIC,
                             "%s leg: the motion is not periodic: the foot angle changed by %.3g "
                             "deg over the analysed revolution (%d), beyond drift_max = %.3g deg, "
                             "and not shrinking (%.3g deg over the revolution before)",
                             leg ? "left" : "right", db * 180 / CO_PI, b,
                             opt->drift_max * 180 / CO_PI, dprev * 180 / CO_PI);
          return status;
        }
        res->crank_work[leg] = wcur[0] - wprev[0];
        res->passive_work[leg] = wcur[1] - wprev[1];
        for (int i = 0; i < na; i++) res->mt_work[leg][i] = wcur[2 + i] - wprev[2 + i];
        res->energy0[leg] = eprev;
        res->energy1[leg] = c->out.energy;
        res->mean_power[leg] = res->crank_work[leg] / T;
        if (fwd) /* the period 60/rpm does not depend on the parameters */
          for (int p = 0; p < ss->ns; p++) sres->leg_grad[leg][p] = (scur[p] - sprev[p]) / T;
        if (spc == 0 || extra == 0) break;
        continue;
      }
      pprev2 = pprev;
      pprev = pb;
      dprev = db;
    }
    memcpy(wprev, wcur, sizeof wprev);
    memcpy(sprev, scur, sizeof sprev);
    eprev = c->out.energy;
    bprev = yv[0];
    have_prev = 1;
  }
  return status;
}

/* One leg from the foot angle pedal_angle0 + start_offset at t = 0. */
static int simulate_leg_from(const co_model *m, const co_crank *crank, const co_simopts *opt,
                             int leg, double left_phase, double start_offset, int extra_half,
                             double *rec, co_simresult *res, const sens_setup *ss,
                             co_sensresult *sres, char *err, size_t errsz) {
  leg_run r;
  const long wpen = res->warn_pennation, wlm = res->warn_lm;
  int status = co_leg_setup(&r, m, crank, opt, leg, left_phase, start_offset, ss, err, errsz);
  if (!status)
    status = leg_run_cycles(&r, m, crank, opt, leg, extra_half, rec, res, ss, sres, err, errsz);
  /* A spin-up run that did not end settled is integrated once more without the spin-up, so that
   * it is the paper's path exactly (same first step, same revolutions; the spin-up only ever
   * changes how a transient starts, and an unsettled run is analysed inside its transient):
   * - CVODE failed inside the spin-up revolution: its looser tolerances carried one of
   *   tools/path_accuracy.py's 50 random 60-rpm designs in the design box, one of negative
   *   power, into a region where CVODE fails (a failure later is kept: most designs of the box
   *   fail, for reach, and a second attempt would double their cost);
   * - the power did not settle within cycles_max (or the motion was found not periodic): such
   *   designs of the design box differed from the paper's path by up to 2.8e-2 with the spin-up
   *   (tools/path_accuracy.py, 50 designs per cadence).
   * The counters of the first attempt are added to the second's. */
  const int unsettled = (status == CO_OK || status == CO_ERR_NONPERIODIC) && !res->steady[leg];
  const int failed_early = status == CO_ERR_CVODE && res->fail_t <= crank->period;
  if (r.c && r.c->spinup && (failed_early || unsettled)) {
    /* the first attempt's counters, read as for any run (no sensitivities: ss is NULL here) */
    co_simresult first;
    memset(&first, 0, sizeof first);
    if (r.mem) co_leg_statistics(&r, m, opt, leg, &first, ss, sres);
    co_leg_free(&r, ss);
    co_simopts o1 = *opt;
    o1.spinup_factor = 1.0;
    res->warn_pennation = wpen;
    res->warn_lm = wlm;
    status = simulate_leg_from(m, crank, &o1, leg, left_phase, start_offset, extra_half, rec, res,
                               ss, sres, err, errsz);
    if (!status) {
      res->nsteps[leg] += first.nsteps[leg];
      res->nrhs[leg] += first.nrhs[leg];
      res->njac[leg] += first.njac[leg];
      res->nsetups[leg] += first.nsetups[leg];
      res->nerrfails[leg] += first.nerrfails[leg];
      res->nniters[leg] += first.nniters[leg];
      res->nncfails[leg] += first.nncfails[leg];
      res->nrhs_jac[leg] += first.nrhs_jac[leg];
    }
    return status;
  }
  if (!status) co_leg_statistics(&r, m, opt, leg, res, ss, sres);
  if (!status && ss && ss->adjoint) { /* the backward pass (after the forward counters) */
    status = co_adjoint_gradient(r.mem, r.c, ss, r.lmt0, r.y, res->cycles[leg], sres, leg, err,
                                 errsz);
    res->workspace_bytes[leg] += sres->adj_bytes[leg];
    /* CO_ERR_ADJOINT: the forward pass ran, so no start retry (co_simulate_leg retries
     * CO_ERR_CVODE only); where the backward pass failed its message says */
    if (status == CO_ERR_ADJOINT) res->fail_t = res->fail_theta = NAN;
  }
  co_leg_free(&r, ss);
  return status;
}

/* Initial foot-angle offsets of the start retries, in the order tried [deg] (co_model.h,
 * start_retries).  The steady cycle does not depend on where the leg starts, but the start
 * transient does: of the model study's 60- and 90-rpm runs whose optimizer stopped at designs
 * failing in revolution 1 (the leg cannot reach the pedal), each simulated from one of these
 * (docs/model_sensitivity, model_study.edge_diagnosis: from -30 or -10 deg against the default
 * -20).  Small offsets first: they keep the start nearest the rider's. */
static const double start_retry_deg[4] = {-10.0, 10.0, -20.0, 20.0};
#define CO_RETRY_MAX_STEPS 20000L

/* One leg; `ss` (NULL for a plain simulation) adds the mean-power gradient (co_leg_ctx.h).
 * A leg whose integration fails within its first revolution (near the reach edge CVODE either
 * fails the step or runs out of steps) starts again from the offsets above (opt->start_retries
 * of them), without the spin-up, and the first run that succeeds (in steady mode: whose power
 * settles; where none settles, the first that ran through) is kept, its offset in
 * res->start_offset[leg]; when none runs through, the first failure is reported.  A fixed count
 * (the paper's path) is thus changed only where it had no result. */
int co_simulate_leg(const co_model *m, const co_crank *crank, const co_simopts *opt, int leg,
                    double left_phase, int extra_half, double *rec, co_simresult *res,
                    const sens_setup *ss, co_sensresult *sres, char *err, size_t errsz) {
  const long wpen = res->warn_pennation, wlm = res->warn_lm;
  res->start_offset[leg] = 0.0;
  int status = simulate_leg_from(m, crank, opt, leg, left_phase, 0.0, extra_half, rec, res, ss,
                                 sres, err, errsz);
  if (status != CO_ERR_CVODE || res->fail_t > crank->period) return status;
  /* the first failure, reported if no retry runs through */
  char first_err[1024];
  const double fail_t = res->fail_t, fail_theta = res->fail_theta;
  const int fail_flag = res->fail_flag;
  snprintf(first_err, sizeof first_err, "%s", err ? err : "");
  co_simopts o1 = *opt;
  o1.spinup_factor = 1.0;
  /* a retry's step limit per output interval: a start that runs out of steps costs 0.5 s, not
   * the 5 s of the default limit (a revolution takes 1300-1600 steps at rtol 1e-9, 60-120 rpm:
   * 8000-9300 over 6 of them on the R&N ring) */
  if (o1.max_steps > CO_RETRY_MAX_STEPS) o1.max_steps = CO_RETRY_MAX_STEPS;
  const int n = opt->start_retries < 4 ? opt->start_retries : 4;
  int unsettled = -1; /* the first retry that ran through without settling */
  for (int j = 0; j < n; j++) {
    const double off = start_retry_deg[j] * CO_PI / 180.0;
    res->warn_pennation = wpen;
    res->warn_lm = wlm;
    int st = simulate_leg_from(m, crank, &o1, leg, left_phase, off, extra_half, rec, res, ss,
                               sres, err, errsz);
    if (st == CO_OK && res->steady[leg]) {
      res->start_offset[leg] = off;
      return CO_OK;
    }
    if (st == CO_OK && unsettled < 0) unsettled = j;
  }
  /* None settled, but one ran through: it is the result, unsettled (res->steady), as a run from
   * the rider's own start that does not settle within cycles_max is.  Measured at the edge of
   * the 1 % tendon's 60-rpm ellipse (docs/model_sensitivity, rtol 1e-7): the rider's start fails
   * in revolution 1; from -10 deg 4 revolutions run through without settling, and the powers
   * after 10 and 20 agree within 6e-6. */
  if (unsettled >= 0) {
    const double off = start_retry_deg[unsettled] * CO_PI / 180.0;
    res->warn_pennation = wpen;
    res->warn_lm = wlm;
    int st = simulate_leg_from(m, crank, &o1, leg, left_phase, off, extra_half, rec, res, ss,
                               sres, err, errsz);
    if (st == CO_OK) {
      res->start_offset[leg] = off;
      return CO_OK;
    }
  }
  res->warn_pennation = wpen;
  res->warn_lm = wlm;
  res->fail_t = fail_t;
  res->fail_theta = fail_theta;
  res->fail_flag = fail_flag;
  if (err && errsz) snprintf(err, errsz, "%s", first_err);
  return status;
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
int co_one_leg_applies(const co_ring *ring, const co_simopts *opt) {
  if (!opt->one_leg || ring->kind != CO_RING_SUPERELLIPSE) return 0;
  return opt->samples_per_cycle % 2 == 0;
}

/* The left leg's analysed cycle and record from the right leg's: in the steady state the left
 * leg at time t is in the right leg's state at t + T/2 (same crank angle theta + pi, same
 * excitation phase), so its analysed cycle has the right one's works and energies, and its row
 * k is the right leg's row k + spc/2 (recorded half a cycle beyond the right leg's own). */
void co_left_from_right(const co_model *m, const co_simopts *opt, co_simresult *res,
                        double *rec) {
  res->mean_power[1] = res->mean_power[0];
  res->crank_work[1] = res->crank_work[0];
  res->passive_work[1] = res->passive_work[0];
  memcpy(res->mt_work[1], res->mt_work[0], sizeof res->mt_work[0]);
  res->energy0[1] = res->energy0[0];
  res->energy1[1] = res->energy1[0];
  res->cycles[1] = res->cycles[0];
  res->steady[1] = res->steady[0];
  res->drift[1] = res->drift[0];
  res->contraction[1] = res->contraction[0];
  res->start_offset[1] = res->start_offset[0];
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
  int st = co_simopts_check(m, opt, err, errsz);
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
    int one = co_one_leg_applies(ring, opt);
    st = co_simulate_leg(m, crank, opt, 0, left_phase, one, rec, res, NULL, NULL, err, errsz);
    /* The left leg is the right one half a cycle later only once the motion is periodic: where
     * steady cycles did not settle (a transient slower than cycles_max revolutions, or a motion
     * that alternates from revolution to revolution), the left leg is integrated after all. */
    if (!st && one && opt->cycles == 0 && !res->steady[0]) one = 0;
    if (!st && one) {
      co_left_from_right(m, opt, res, rec);
    } else if (!st) {
      /* the left leg runs as many revolutions as the right one did (records of equal length);
       * in steady mode its own test is reported in res->steady[1] */
      co_simopts o1 = *opt;
      if (o1.cycles == 0) o1.cycles_min = o1.cycles_max = res->cycles[0];
      /* where the right leg did not settle (and so ran again without the spin-up), neither
       * will the left one: it runs without the spin-up at once */
      if (o1.cycles == 0 && !res->steady[0]) o1.spinup_factor = 1.0;
      /* its rows go to the left leg's block of the record, laid out by the options as given
       * (co_rec_rows(opt), not o1's) */
      double *rec1 = rec ? rec + (size_t)co_rec_rows(opt) * CO_REC_WIDTH(m->nact) : NULL;
      st = co_simulate_leg(m, crank, &o1, 1, left_phase, 0, rec1, res, NULL, NULL, err, errsz);
    }
    res->legs_integrated = one ? 1 : 2;
  }
  free(crank);
  return st;
}
