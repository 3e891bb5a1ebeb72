/*
 * co_crank.c - the crank motion a chainring prescribes at constant chain speed (Rankin & Neptune
 * 2008, eq. 3): a table of the effective radius over the crank angle, cubic Hermite in between,
 * its exact time integral, and the crank angle, speed and acceleration at a time.
 */
#include <float.h>
#include <math.h>
#include <string.h>

#include "chainopt/chainopt.h"
#include "co_ring_internal.h"
#include "co_util.h"

/* ---------------------------------------------------------------------------------------------
 * Crank motion table
 * ------------------------------------------------------------------------------------------- */
/* Cubic Hermite on interval k at local coordinate s in [0, 1]: value, d/dtheta, and integral
 * from the left node (in units of dtheta, i.e. int_0^s H ds'). */
static inline void hermite(const co_crank *c, int k, double s, double *H, double *dH, double *Q) {
  const double D = c->dtheta;
  const double r0 = c->r[k], r1 = c->r[k + 1];
  const double m0 = D * c->dr[k], m1 = D * c->dr[k + 1];
  const double s2 = s * s, s3 = s2 * s, s4 = s3 * s;
  if (H) *H = r0 * (2 * s3 - 3 * s2 + 1) + m0 * (s3 - 2 * s2 + s) + r1 * (-2 * s3 + 3 * s2) +
              m1 * (s3 - s2);
  if (dH)
    *dH = (r0 * (6 * s2 - 6 * s) + m0 * (3 * s2 - 4 * s + 1) + r1 * (-6 * s2 + 6 * s) +
           m1 * (3 * s2 - 2 * s)) /
          D;
  if (Q)
    *Q = r0 * (s - s3 + 0.5 * s4) + m0 * (0.5 * s2 - 2.0 / 3.0 * s3 + 0.25 * s4) +
         r1 * (s3 - 0.5 * s4) + m1 * (-s3 / 3.0 + 0.25 * s4);
}

/* table interval of the crank angle th (nominally in [0, 2 pi)), clamped to [0, n - 1] before
 * the conversion to int: rounding of huge unwrapped angles can leave th far outside */
static int node_index(const co_crank *c, double th) {
  const double kf = floor(th / c->dtheta);
  if (!(kf >= 0.0)) return 0;
  if (kf > c->n - 1) return c->n - 1;
  return (int)kf;
}

/* time to turn from crank angle 0 to the unwrapped crank angle theta */
static double time_from_zero(const co_crank *c, double theta) {
  const double m = floor(theta / CO_TWO_PI);
  double th = theta - m * CO_TWO_PI;
  const int k = node_index(c, th);
  double s = (th - k * c->dtheta) / c->dtheta;
  s = co_clip(s, 0.0, 1.0);
  double Q;
  hermite(c, k, s, NULL, NULL, &Q);
  return m * c->period + c->t[k] + c->dtheta * Q / c->chain_speed;
}

int co_crank_init(co_crank *c, const co_ring *ring, co_radius_mode mode, double run_angle,
                  double cadence_rpm, int n, double theta0, char *err, size_t errsz) {
  int st = co_ring_check(ring, err, errsz);
  if (st) return st;
  if (mode != CO_RADIUS_PAPER && mode != CO_RADIUS_CHAINLINE)
    return co_seterr(err, errsz, CO_ERR_ARG, "radius mode %d is not 0 (paper) or 1 (chainline)",
                     (int)mode);
  if (mode == CO_RADIUS_PAPER && ring->kind == CO_RING_FOURIER)
    return co_seterr(err, errsz, CO_ERR_ARG,
                     "paper-mode radius is defined only for the superellipse of eq. (2) (the "
                     "distance to the curve point at parameter t); a general (Fourier) ring has "
                     "no such parameter: use the chainline mode");
  if (mode == CO_RADIUS_PAPER && (ring->n1 < 0.5 || ring->n2 < 0.5))
    return co_seterr(err, errsz, CO_ERR_ARG,
                     "paper-mode radius needs exponents >= 0.5 (n1 = %g, n2 = %g): below that "
                     "|p(t)| has an infinite slope and the crank acceleration is unbounded",
                     ring->n1, ring->n2);
  if (!isfinite(cadence_rpm) || cadence_rpm <= 0)
    return co_seterr(err, errsz, CO_ERR_ARG, "cadence_rpm = %g must be finite and > 0",
                     cadence_rpm);
  if (n < CO_CRANK_NMIN || n > CO_CRANK_NMAX)
    return co_seterr(err, errsz, CO_ERR_ARG, "nodes = %d must be in [%d, %d]", n, CO_CRANK_NMIN,
                     CO_CRANK_NMAX);
  if (!isfinite(run_angle))
    return co_seterr(err, errsz, CO_ERR_ARG, "chain run angle = %g must be finite", run_angle);
  if (!isfinite(theta0))
    return co_seterr(err, errsz, CO_ERR_ARG, "initial crank angle = %g must be finite", theta0);
  c->n = n;
  c->mode = mode;
  c->run_angle = run_angle;
  c->theta0 = theta0;
  c->dtheta = CO_TWO_PI / n;
  for (int k = 0; k < n; k++) {
    co_ring_radius(ring, mode, run_angle, k * c->dtheta, &c->r[k], &c->dr[k]);
    if (!isfinite(c->r[k]) || !(c->r[k] > 0) || !isfinite(c->dr[k]))
      return co_seterr(err, errsz, CO_ERR_ARG,
                       "effective radius at crank angle %.6g rad is %g (slope %g)", k * c->dtheta,
                       c->r[k], c->dr[k]);
  }
  c->r[n] = c->r[0];
  c->dr[n] = c->dr[0];
  /* exact integral of the Hermite interpolant; derivative terms telescope over a revolution */
  double S = 0.0;
  c->t[0] = 0.0;
  for (int k = 0; k < n; k++) {
    const double D = c->dtheta;
    S += 0.5 * D * (c->r[k] + c->r[k + 1]) + D * D / 12.0 * (c->dr[k] - c->dr[k + 1]);
    c->t[k + 1] = S; /* arc length of chain, converted to time below */
  }
  c->omega_c = cadence_rpm * CO_TWO_PI / 60.0;
  c->period = CO_TWO_PI / c->omega_c;
  c->r_c = S / CO_TWO_PI; /* mean radius: makes the period exactly 60/rpm (eq. 3) */
  c->chain_speed = c->omega_c * c->r_c;
  for (int k = 1; k <= n; k++) c->t[k] /= c->chain_speed;
  c->t[n] = c->period;
  c->t_theta0 = 0.0;
  c->t_theta0 = time_from_zero(c, theta0);
  return CO_OK;
}

double co_crank_time_at(const co_crank *c, double theta) {
  return time_from_zero(c, theta) - c->t_theta0;
}

void co_crank_radius(const co_crank *c, double theta, double *r, double *dr) {
  double th = co_wrap2pi(theta);
  const int k = node_index(c, th);
  double s = co_clip((th - k * c->dtheta) / c->dtheta, 0.0, 1.0);
  hermite(c, k, s, r, dr, NULL);
}

void co_crank_at_time(const co_crank *c, double t, double *theta, double *omega, double *alpha) {
  const double tau = t + c->t_theta0;
  const double m = floor(tau / c->period);
  double tr = tau - m * c->period;
  if (tr < 0) tr = 0;
  if (tr > c->period) tr = c->period;
  /* interval k with t[k] <= tr < t[k+1] */
  int lo = 0, hi = c->n;
  while (hi - lo > 1) {
    const int mid = (lo + hi) / 2;
    if (c->t[mid] <= tr)
      lo = mid;
    else
      hi = mid;
  }
  const int k = lo;
  const double scale = c->dtheta / c->chain_speed;
  const double span = c->t[k + 1] - c->t[k];
  double s = span > 0 ? (tr - c->t[k]) / span : 0.0;
  double H, Q;
  for (int it = 0; it < 20; it++) {
    hermite(c, k, s, &H, NULL, &Q);
    const double f = c->t[k] + scale * Q - tr;
    double ds = -f / (scale * H);
    double sn = co_clip(s + ds, 0.0, 1.0);
    ds = sn - s;
    s = sn;
    if (fabs(ds) < 1e-15) break;
  }
  double r, dr;
  hermite(c, k, s, &r, &dr, NULL);
  const double w = c->chain_speed / r;
  if (theta) *theta = m * CO_TWO_PI + (k + s) * c->dtheta;
  if (omega) *omega = w;
  if (alpha) *alpha = -w * w * dr / r;
}
