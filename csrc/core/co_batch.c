/* co_batch.c - many independent simulations on several threads (POSIX threads).  Each point
 * gets its own CVODE workspace (co_simulate allocates per call); the model is read-only. */
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#include "chainopt/co_model.h"
#include "co_util.h"

typedef struct batch_ctx {
  const co_model *m;
  const co_simopts *opt;
  int n;
  const double *rings;   /* n x 5, or NULL when cring is given */
  const co_ring *cring;  /* ring structs: nrings = 1 (shared) or n */
  int nrings;
  const double *excs;    /* n x CO_NEXC */
  double *power;         /* n: mean crank power, both legs [W] */
  int *status;           /* n */
  double *residual;      /* n, or NULL: relative energy residual */
  int next;              /* next point to take */
  pthread_mutex_t lock;
} batch_ctx;

static void *worker(void *arg) {
  batch_ctx *b = (batch_ctx *)arg;
  co_simopts opt = *b->opt;
  co_simresult res;
  for (;;) {
    pthread_mutex_lock(&b->lock);
    const int i = b->next++;
    pthread_mutex_unlock(&b->lock);
    if (i >= b->n) break;
    memcpy(opt.exc, b->excs + (size_t)CO_NEXC * i, sizeof(double) * CO_NEXC);
    char err[16];
    int st;
    if (b->cring) {
      st = co_simulate(b->m, b->cring + (b->nrings == 1 ? 0 : i), &opt, NULL, &res, err,
                       sizeof err);
    } else {
      const double *r = b->rings + 5 * (size_t)i;
      const co_ring ring = CO_RING_SE(r[0], r[1], r[2], r[3], r[4]);
      st = co_simulate(b->m, &ring, &opt, NULL, &res, err, sizeof err);
    }
    b->status[i] = st;
    b->power[i] = st ? 0.0 : res.mean_power[0] + res.mean_power[1];
    if (b->residual) b->residual[i] = st ? NAN : co_energy_residual(&res, b->m->nact);
  }
  return NULL;
}

static int run_batch(batch_ctx *b, int nthreads, char *err, size_t errsz);

double co_energy_residual(const co_simresult *r, int nact) {
  double res = 0.0, crank = 0.0;
  for (int leg = 0; leg < 2; leg++) {
    double mt = 0.0;
    for (int i = 0; i < nact; i++) mt += r->mt_work[leg][i];
    res += r->crank_work[leg] - (mt + r->passive_work[leg] - (r->energy1[leg] - r->energy0[leg]));
    crank += r->crank_work[leg];
  }
  return fabs(res) / fmax(fabs(crank), 1e-12);
}

int co_simulate_batch(const co_model *m, const co_simopts *opt, int n, const double *rings,
                      const double *excs, int nthreads, double *power, int *status,
                      double *residual, char *err, size_t errsz) {
  batch_ctx b = {m,      opt,      n, rings, NULL, 0, excs, power,
                 status, residual, 0, PTHREAD_MUTEX_INITIALIZER};
  const int st = run_batch(&b, nthreads, err, errsz);
  pthread_mutex_destroy(&b.lock);
  return st;
}

int co_simulate_batch_rings(const co_model *m, const co_simopts *opt, int n, const co_ring *rings,
                            int nrings, const double *excs, int nthreads, double *power,
                            int *status, double *residual, char *err, size_t errsz) {
  if (!rings || (nrings != 1 && nrings != n))
    return co_seterr(err, errsz, CO_ERR_ARG, "nrings = %d must be 1 or n = %d", nrings, n);
  batch_ctx b = {m,      opt,      n, NULL, rings, nrings, excs, power,
                 status, residual, 0, PTHREAD_MUTEX_INITIALIZER};
  const int st = run_batch(&b, nthreads, err, errsz);
  pthread_mutex_destroy(&b.lock);
  return st;
}

static int run_batch(batch_ctx *b, int nthreads, char *err, size_t errsz) {
  const int n = b->n;
  if (n < 0) return co_seterr(err, errsz, CO_ERR_ARG, "n = %d must be >= 0", n);
  if (nthreads < 1 || nthreads > 256)
    return co_seterr(err, errsz, CO_ERR_ARG, "threads = %d must be in [1, 256]", nthreads);
  if (n == 0) return CO_OK;
  if (nthreads > n) nthreads = n;
  pthread_t *th = (pthread_t *)calloc((size_t)nthreads, sizeof(pthread_t));
  if (!th) return co_seterr(err, errsz, CO_ERR_NOMEM, "out of memory (threads)");
  int started = 0;
  for (int t = 1; t < nthreads; t++) {
    if (pthread_create(&th[t], NULL, worker, b)) break;
    started++;
  }
  worker(b); /* the calling thread works too */
  for (int t = 1; t <= started; t++) pthread_join(th[t], NULL);
  free(th);
  return CO_OK;
}
