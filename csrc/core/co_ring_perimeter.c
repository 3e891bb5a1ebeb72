/*
 * co_ring_perimeter.c - the perimeter of a chainring (tanh-sinh quadrature of eq. 2, the Fourier
 * ring's closed form) and the scaling of a ring to a given perimeter.
 */
#include <float.h>
#include <math.h>
#include <string.h>

#include "chainopt/chainopt.h"
#include "co_ring_internal.h"
#include "co_util.h"

/* ---------------------------------------------------------------------------------------------
 * Perimeter by tanh-sinh quadrature (Takahasi & Mori 1974) of one quadrant, x4 by symmetry.
 * Arc-length integrand of eq. (2) for t in (0, pi/2), with c = cos t, s = sin t:
 *     |p'(t)| = sqrt((A n1 c^(n1-1) s)^2 + (B n2 s^(n2-1) c)^2),
 * evaluated in logarithms so that nodes next to the endpoints (where n < 1 makes it singular but
 * integrable) neither overflow nor lose precision.
 * ------------------------------------------------------------------------------------------- */
static double log_sum_exp2(double x, double y) {
  const double m = co_max(x, y);
  if (m == -HUGE_VAL) return -HUGE_VAL;
  return m + log(exp(x - m) + exp(y - m));
}

/* log of |p'(t)| given log c and log s */
static double log_speed(double a, double b, double n1, double n2, double lc, double ls) {
  const double l1 = log(a * n1) + (n1 - 1.0) * lc + ls;
  const double l2 = log(b * n2) + (n2 - 1.0) * ls + lc;
  return 0.5 * log_sum_exp2(2.0 * l1, 2.0 * l2);
}

/* log cosh(z) for any z without overflow */
static double log_cosh(double z) {
  z = fabs(z);
  return z + log1p(exp(-2.0 * z)) - log(2.0);
}

double co_ring_perimeter(const co_ring *ring) {
  if (ring->kind == CO_RING_FOURIER) return CO_TWO_PI * ring->fc[0]; /* Cauchy's formula */
  const double a = ring->a, b = ring->b, n1 = ring->n1, n2 = ring->n2;
  if (n1 == 1.0 && n2 == 1.0 && a == b) return CO_TWO_PI * a; /* circle */
  const double half_pi = 0.5 * CO_PI;
  const double tau_max = 6.5; /* nodes reach within ~1e-300 of the endpoints */
  double prev = 0.0, sum = 0.0;
  double h = 0.5;
  /* level 0: all nodes k*h; later levels add the odd multiples of the halved step */
  for (int level = 0; level < 12; level++) {
    double add = 0.0;
    const int kmax = (int)ceil(tau_max / h);
    for (int k = -kmax; k <= kmax; k++) {
      if (level > 0 && (k % 2 == 0)) continue;
      const double tau = k * h;
      const double z = half_pi * sinh(tau);
      /* t = (pi/2) / (1 + e^(-2z));  pi/2 - t = (pi/2) / (1 + e^(2z)) */
      double lc, ls;
      if (z <= 0) {
        const double t = half_pi / (1.0 + exp(-2.0 * z));
        if (t <= 0) continue;
        ls = log(sin(t));
        lc = log(cos(t));
      } else {
        const double d = half_pi / (1.0 + exp(2.0 * z));
        if (d <= 0) continue;
        lc = log(sin(d));
        ls = log(cos(d));
      }
      /* dt/dtau = (pi/2) (pi/2) cosh(tau) / (2 cosh^2 z) */
      const double lw = log(half_pi * half_pi * 0.5) + log_cosh(tau) - 2.0 * log_cosh(z);
      const double term = exp(log_speed(a, b, n1, n2, lc, ls) + lw);
      if (isfinite(term)) add += term;
    }
    sum = (level == 0) ? add * h : 0.5 * sum + add * h;
    if (level >= 3 && fabs(sum - prev) <= 1e-15 * fabs(sum)) break;
    prev = sum;
    h *= 0.5;
  }
  return 4.0 * sum;
}

int co_ring_normalize(co_ring *ring, double perimeter, char *err, size_t errsz) {
  int st = co_ring_check(ring, err, errsz);
  if (st) return st;
  if (!isfinite(perimeter) || perimeter <= 0)
    return co_seterr(err, errsz, CO_ERR_ARG, "perimeter = %g must be finite and > 0", perimeter);
  /* the perimeter is homogeneous of degree 1 in (A, B): one rescale is exact */
  const double p = co_ring_perimeter(ring);
  if (!isfinite(p) || p <= 0)
    return co_seterr(err, errsz, CO_ERR_ARG, "perimeter of the ring evaluates to %g", p);
  const double f = perimeter / p;
  if (ring->kind == CO_RING_FOURIER) {
    /* h is linear in the coefficients and P = 2 pi a_0 */
    for (int k = 0; k <= ring->nharm; k++) {
      ring->fc[k] *= f;
      ring->fs[k] *= f;
    }
    return CO_OK;
  }
  ring->a *= f;
  ring->b *= f;
  return CO_OK;
}

