/*
 * co_ring_fourier.c - chainrings of the Fourier kind: a convex ring given by the Fourier series
 * of its support function, h(psi) = a_0 + sum_k (a_k cos kq + b_k sin kq), q = psi - phi (see
 * chainopt.h): evaluation, its minima (support value and radius of curvature), check and set-up.
 */
#include <float.h>
#include <math.h>
#include <string.h>

#include "chainopt/chainopt.h"
#include "co_ring_internal.h"
#include "co_util.h"

/* h and its first three derivatives at psi; cos kq and sin kq by the angle-addition recurrence
 * (rounding error ~ k eps). */
void co_fourier_eval4(const co_ring *ring, double psi, double f[4]) {
  const double q = psi - ring->phi;
  const double c1 = cos(q), s1 = sin(q);
  double ck = 1.0, sk = 0.0;
  double v = ring->fc[0], d1 = 0.0, d2 = 0.0, d3 = 0.0;
  for (int k = 1; k <= ring->nharm; k++) {
    const double cn = ck * c1 - sk * s1;
    sk = sk * c1 + ck * s1;
    ck = cn;
    const double A = ring->fc[k], B = ring->fs[k], kk = (double)k;
    const double t = A * ck + B * sk; /* the k-th term */
    const double u = B * ck - A * sk; /* its derivative divided by k */
    v += t;
    d1 += kk * u;
    d2 -= kk * kk * t;
    d3 -= kk * kk * kk * u;
  }
  f[0] = v;
  f[1] = d1;
  f[2] = d2;
  f[3] = d3;
}

void co_ring_fourier_eval(const co_ring *ring, double psi, double *h, double *dh, double *d2h) {
  double f[4];
  co_fourier_eval4(ring, psi, f);
  if (h) *h = f[0];
  if (dh) *dh = f[1];
  if (d2h) *d2h = f[2];
}

/* what = 0: the value and slope of h; what = 1: of rho = h + h'' (radius of curvature) */
static void fourier_fn(const co_ring *ring, int what, double psi, double *f, double *df) {
  double e[4];
  co_fourier_eval4(ring, psi, e);
  *f = what ? e[0] + e[2] : e[0];
  *df = what ? e[1] + e[3] : e[1];
}

double co_ring_fourier_min(const co_ring *ring, int what, double *psi_at) {
  int ns = 32 * (ring->nharm + 1);
  if (ns < 1024) ns = 1024;
  const double d = CO_TWO_PI / ns;
  double fprev, fcur, fnext, g;
  double best = HUGE_VAL, xbest = 0.0;
  fourier_fn(ring, what, -d, &fprev, &g);
  fourier_fn(ring, what, 0.0, &fcur, &g);
  for (int i = 0; i < ns; i++) {
    fourier_fn(ring, what, (i + 1) * d, &fnext, &g);
    if (fcur < best) {
      best = fcur;
      xbest = i * d;
    }
    /* a sampled local minimum (strict on one side, so that a constant is not refined at every
     * sample): bisection on the exact derivative between the neighbouring samples */
    if (fcur < fprev && fcur <= fnext) {
      double lo = (i - 1) * d, hi = (i + 1) * d, glo, ghi, v;
      fourier_fn(ring, what, lo, &v, &glo);
      fourier_fn(ring, what, hi, &v, &ghi);
      if (glo < 0 && ghi > 0) {
        for (int it = 0; it < 100 && hi - lo > 1e-15 * (1.0 + fabs(hi)); it++) {
          const double mid = 0.5 * (lo + hi);
          double gm;
          fourier_fn(ring, what, mid, &v, &gm);
          if (gm < 0)
            lo = mid;
          else
            hi = mid;
        }
        const double xm = 0.5 * (lo + hi);
        fourier_fn(ring, what, xm, &v, &g);
        if (v < best) {
          best = v;
          xbest = xm;
        }
      }
    }
    fprev = fcur;
    fcur = fnext;
  }
  if (psi_at) *psi_at = co_wrap2pi(xbest);
  return best;
}

int co_fourier_check(const co_ring *ring, char *err, size_t errsz) {
  if (ring->nharm < 0 || ring->nharm > CO_RING_KMAX)
    return co_seterr(err, errsz, CO_ERR_ARG, "ring harmonics K = %d must be in [0, %d]",
                     ring->nharm, CO_RING_KMAX);
  for (int k = 0; k <= ring->nharm; k++)
    if (!isfinite(ring->fc[k]) || (k > 0 && !isfinite(ring->fs[k])))
      return co_seterr(err, errsz, CO_ERR_ARG,
                       "ring support coefficient a_%d = %g or b_%d = %g is not finite", k,
                       ring->fc[k], k, ring->fs[k]);
  if (!(ring->fc[0] > 0))
    return co_seterr(err, errsz, CO_ERR_ARG,
                     "ring support coefficient a_0 = %g m must be > 0 (it is the perimeter / 2 pi)",
                     ring->fc[0]);
  if (!isfinite(ring->phi))
    return co_seterr(err, errsz, CO_ERR_ARG, "ring orientation phi = %g must be finite", ring->phi);
  double psi;
  const double hmin = co_ring_fourier_min(ring, 0, &psi);
  if (!(hmin > 0))
    return co_seterr(err, errsz, CO_ERR_ARG,
                     "the crank centre is not inside the ring: support function h = %.6g mm <= 0 "
                     "at ring-frame direction %.3f deg (counterclockwise from the crank arm)",
                     1e3 * hmin, psi * 180.0 / CO_PI);
  const double rmin = co_ring_fourier_min(ring, 1, &psi);
  if (!(rmin >= -1e-12 * ring->fc[0]))
    return co_seterr(err, errsz, CO_ERR_ARG,
                     "the ring is not convex: radius of curvature h + h'' = %.6g mm < 0 where the "
                     "outward normal points %.3f deg counterclockwise from the crank arm (ring "
                     "frame); a chain cannot follow a concave ring",
                     1e3 * rmin, psi * 180.0 / CO_PI);
  return CO_OK;
}

int co_ring_fourier_init(co_ring *ring, int nharm, const double *cosc, const double *sinc,
                         double phi, char *err, size_t errsz) {
  if (!ring || !cosc || (nharm > 0 && !sinc))
    return co_seterr(err, errsz, CO_ERR_ARG, "ring or coefficient array is NULL");
  if (nharm < 0 || nharm > CO_RING_KMAX)
    return co_seterr(err, errsz, CO_ERR_ARG, "ring harmonics K = %d must be in [0, %d]", nharm,
                     CO_RING_KMAX);
  memset(ring, 0, sizeof(*ring));
  ring->kind = CO_RING_FOURIER;
  ring->nharm = nharm;
  ring->phi = phi;
  for (int k = 0; k <= nharm; k++) ring->fc[k] = cosc[k];
  for (int k = 1; k <= nharm; k++) ring->fs[k] = sinc[k - 1];
  return co_ring_check(ring, err, errsz);
}

