/*
 * co_simulate_sens.c - the gradient of the mean crank power (co_simulate_sens): the set-up of
 * the sensitivities (co_sens.c), then both legs integrated with them (co_simulate.c's leg
 * driver: forward sensitivities, or the adjoint method of co_adjoint.c) on one or two threads,
 * and the legs' results merged.
 */
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#include "chainopt/co_model.h"
#include "co_leg_ctx.h"
#include "co_util.h"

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
  j->status = co_simulate_leg(j->m, j->crank, j->opt, j->leg, j->left_phase, 0, NULL, &j->res,
                              j->ss, &j->sres, j->err, sizeof j->err);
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
  res->drift[l] = r->drift[l];
  res->contraction[l] = r->contraction[l];
  res->warn_pennation += r->warn_pennation;
  res->warn_lm += r->warn_lm;
  memcpy(sres->leg_grad[l], j->sres.leg_grad[l], sizeof sres->leg_grad[l]);
  sres->nfsens[l] = j->sres.nfsens[l];
  sres->nevals[l] = j->sres.nevals[l];
  sres->nsens_errfails[l] = j->sres.nsens_errfails[l];
  sres->nsens_niters[l] = j->sres.nsens_niters[l];
  sres->nsens_ncfails[l] = j->sres.nsens_ncfails[l];
  sres->adj_steps[l] = j->sres.adj_steps[l];
  sres->adj_checkpoints[l] = j->sres.adj_checkpoints[l];
  sres->adj_bytes[l] = j->sres.adj_bytes[l];
}

int co_simulate_sens(const co_model *m, const co_ring *ring, const co_simopts *opt,
                     const co_sensopts *sopt, co_simresult *res, co_sensresult *sres, char *err,
                     size_t errsz) {
  memset(res, 0, sizeof(*res));
  memset(sres, 0, sizeof(*sres));
  int st = co_simopts_check(m, opt, err, errsz);
  if (st) return st;
  if (!sopt || !ring)
    return co_seterr(err, errsz, CO_ERR_ARG, "ring and sensitivity options are required");
  co_simopts o = *opt;
  o.samples_per_cycle = 0;
  co_ring base;
  sens_setup ss;
  co_crank *tabs = NULL;
  int ntab = 0;
  st = co_sens_prepare(ring, &o, sopt, &base, &ss, &tabs, &ntab, sres, err, errsz);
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
    int one = co_one_leg_applies(&base, &o);
    co_simopts o1 = o; /* the left leg after an unsettled right one: as many revolutions */
    if (one) {
      leg_job_run(&jobs[0]);
      merge_leg(&jobs[0], res, sres);
      if (!jobs[0].status && o.cycles == 0 && !jobs[0].res.steady[0]) {
        /* not periodic yet, so no symmetry (as in co_simulate): integrate the left leg */
        one = 0;
        o1.cycles_min = o1.cycles_max = jobs[0].res.cycles[0];
        jobs[1].opt = &o1;
        leg_job_run(&jobs[1]);
        merge_leg(&jobs[1], res, sres);
      } else {
        co_left_from_right(m, &o, res, NULL);
        memcpy(sres->leg_grad[1], sres->leg_grad[0], sizeof sres->leg_grad[0]);
      }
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

