/*
 * co_ring.c - chainring geometry (Rankin & Neptune 2008, eq. 2, and general convex rings given
 * by the Fourier series of their support function, co_ring_fourier.c): the checks of a ring, its
 * curve points, support function and effective radius.
 */
#include <float.h>
#include <math.h>
#include <string.h>

#include "chainopt/chainopt.h"
#include "co_ring_internal.h"
#include "co_util.h"

/* ---------------------------------------------------------------------------------------------
 * Checks
 * ------------------------------------------------------------------------------------------- */
int co_ring_check(const co_ring *ring, char *err, size_t errsz) {
  if (!ring) return co_seterr(err, errsz, CO_ERR_ARG, "ring is NULL");
  if (ring->kind == CO_RING_FOURIER) return co_fourier_check(ring, err, errsz);
  if (ring->kind != CO_RING_SUPERELLIPSE)
    return co_seterr(err, errsz, CO_ERR_ARG,
                     "ring kind = %d is not %d (superellipse) or %d (Fourier)", ring->kind,
                     CO_RING_SUPERELLIPSE, CO_RING_FOURIER);
  if (!isfinite(ring->a) || ring->a <= 0)
    return co_seterr(err, errsz, CO_ERR_ARG, "ring scale a = %g must be finite and > 0", ring->a);
  if (!isfinite(ring->b) || ring->b <= 0)
    return co_seterr(err, errsz, CO_ERR_ARG, "ring scale b = %g must be finite and > 0", ring->b);
  const double n[2] = {ring->n1, ring->n2};
  for (int i = 0; i < 2; i++) {
    if (!isfinite(n[i]) || n[i] < CO_RING_NMIN)
      return co_seterr(err, errsz, CO_ERR_ARG,
                       "ring exponent n%d = %g must be finite and >= %g", i + 1, n[i],
                       CO_RING_NMIN);
    if (n[i] > CO_RING_NMAX)
      return co_seterr(err, errsz, CO_ERR_ARG,
                       "ring exponent n%d = %g > %g makes the ring concave (curvature sign "
                       "(2 - n2) cos^2 t + (2 - n1) sin^2 t < 0 near the axis); the chain "
                       "cannot follow a concave ring",
                       i + 1, n[i], CO_RING_NMAX);
  }
  if (!isfinite(ring->phi))
    return co_seterr(err, errsz, CO_ERR_ARG, "ring orientation phi = %g must be finite", ring->phi);
  return CO_OK;
}

double co_ring_concavity(double n1, double n2) {
  if (!(n1 > 0) || !(n2 > 0)) return HUGE_VAL;
  return co_max(0.0, n1 - CO_RING_NMAX) + co_max(0.0, n2 - CO_RING_NMAX);
}

/* ---------------------------------------------------------------------------------------------
 * Curve points
 * ------------------------------------------------------------------------------------------- */
/* sgn(x)|x|^n */
static double spow(double x, double n) {
  if (x == 0.0) return 0.0;
  return x > 0 ? pow(x, n) : -pow(-x, n);
}

/* n |x|^(n-1), the derivative of spow(x, n) with respect to x (inf at x = 0 for n < 1). */
static double dspow(double x, double n) {
  if (n == 1.0) return 1.0;
  if (x == 0.0) return n > 1.0 ? 0.0 : HUGE_VAL;
  return n * pow(fabs(x), n - 1.0);
}

void co_ring_point(const co_ring *ring, double t, double p[2], double dp[2]) {
  if (ring->kind == CO_RING_FOURIER) {
    /* envelope of the tangent lines: p = h u + h' u_perp, dp/dpsi = (h + h'') u_perp */
    double f[4];
    co_fourier_eval4(ring, t, f);
    const double cu = cos(t), su = sin(t);
    if (p) {
      p[0] = f[0] * cu - f[1] * su;
      p[1] = f[0] * su + f[1] * cu;
    }
    if (dp) {
      dp[0] = -(f[0] + f[2]) * su;
      dp[1] = (f[0] + f[2]) * cu;
    }
    return;
  }
  const double c = cos(t), s = sin(t);
  const double cp = cos(ring->phi), sp = sin(ring->phi);
  /* eq. (2) in the curve frame, then a rotation by phi into the ring frame */
  const double x = ring->a * spow(c, ring->n1);
  const double y = ring->b * spow(s, ring->n2);
  if (p) {
    p[0] = cp * x - sp * y;
    p[1] = sp * x + cp * y;
  }
  if (dp) {
    const double dx = -ring->a * dspow(c, ring->n1) * s;
    const double dy = ring->b * dspow(s, ring->n2) * c;
    dp[0] = cp * dx - sp * dy;
    dp[1] = sp * dx + cp * dy;
  }
}


/* ---------------------------------------------------------------------------------------------
 * Support function.
 * In the curve frame and the first quadrant (direction u = (ux, uy) >= 0) the support point of
 * eq. (2) is where the outward normal (B n2 s^(n2-1) c, A n1 c^(n1-1) s) is parallel to u, i.e.
 *     tan(psi) = K c^(n1-2) s^(2-n2),  K = A n1 / (B n2).
 * With x = ln tan t this becomes F(x) = (2 - n2) x + (n2 - n1)/2 ln(1 + e^(2x)) - L = 0,
 * L = ln(uy/ux) - ln K, whose slope lies between 2 - n2 and 2 - n1 (> 0 for a convex ring) and
 * which is convex or concave in x, so safeguarded Newton converges in a few steps (derived).
 * ------------------------------------------------------------------------------------------- */
static double softplus(double z) { return z > 0 ? z + log1p(exp(-z)) : log1p(exp(z)); }
static double logistic(double z) {
  return z >= 0 ? 1.0 / (1.0 + exp(-z)) : exp(z) / (1.0 + exp(z));
}

/* First-quadrant support point (px, py >= 0) of the unrotated curve for direction (ux, uy). */
static void support_q1(double a, double b, double n1, double n2, double ux, double uy, double *px,
                       double *py) {
  if (uy <= 0.0) { /* direction along +X: the vertex (A, 0) */
    *px = a;
    *py = 0.0;
    return;
  }
  if (ux <= 0.0) {
    *px = 0.0;
    *py = b;
    return;
  }
  const double L = log(uy / ux) - log(a * n1 / (b * n2));
  const double s1 = 2.0 - n2, s2 = 2.0 - n1; /* slopes of F at x -> -inf and x -> +inf */
  double x;
  int ok = 0;
  if (s1 > 0 || s2 > 0) {
    /* start on the asymptote that holds on the side of the root */
    if (s1 > 0 && s2 > 0)
      x = (L < 0) ? L / s1 : L / s2;
    else
      x = (s1 > 0) ? L / s1 : L / s2;
    x = co_clip(x, -40.0, 40.0);
    for (int it = 0; it < 60; it++) {
      const double F = s1 * x + 0.5 * (n2 - n1) * softplus(2.0 * x) - L;
      const double dF = s1 + (n2 - n1) * logistic(2.0 * x);
      if (!(dF > 0)) break;
      double dx = -F / dF;
      if (dx > 5.0) dx = 5.0;
      if (dx < -5.0) dx = -5.0;
      x += dx;
      if (fabs(dx) <= 1e-13 * (1.0 + fabs(x))) {
        ok = 1; /* the support value is stationary in x: its error is O(dx^2) */
        break;
      }
      if (x < -60.0 || x > 60.0) break;
    }
  }
  /* candidates: the Newton point (if any) and both vertices; keep the farthest along u */
  double best = a * ux, bx = a, by = 0.0;
  if (b * uy > best) {
    best = b * uy;
    bx = 0.0;
    by = b;
  }
  if (ok && x > -60.0 && x < 60.0) {
    const double lc = -0.5 * softplus(2.0 * x);  /* ln cos t */
    const double ls = -0.5 * softplus(-2.0 * x); /* ln sin t */
    const double qx = a * exp(n1 * lc), qy = b * exp(n2 * ls);
    if (qx * ux + qy * uy >= best) {
      bx = qx;
      by = qy;
    }
  }
  *px = bx;
  *py = by;
}

void co_ring_support(const co_ring *ring, double psi, double *h, double *dh) {
  if (ring->kind == CO_RING_FOURIER) {
    co_ring_fourier_eval(ring, psi, h, dh, NULL);
    return;
  }
  const double q = psi - ring->phi; /* direction in the curve frame */
  const double cq = cos(q), sq = sin(q);
  double px, py;
  support_q1(ring->a, ring->b, ring->n1, ring->n2, fabs(cq), fabs(sq), &px, &py);
  /* back to the quadrant of u (the curve is symmetric about both of its axes) */
  if (cq < 0) px = -px;
  if (sq < 0) py = -py;
  if (h) *h = px * cq + py * sq;
  if (dh) *dh = -px * sq + py * cq; /* p* . du/dpsi, rotation-invariant */
}

/* ---------------------------------------------------------------------------------------------
 * Effective radius
 * ------------------------------------------------------------------------------------------- */
void co_ring_radius(const co_ring *ring, co_radius_mode mode, double run_angle, double theta,
                    double *r, double *dr) {
  const double psi = theta + run_angle; /* ring-frame direction normal to the chain run */
  if (mode == CO_RADIUS_CHAINLINE) {
    co_ring_support(ring, psi, r, dr);
    return;
  }
  if (ring->kind == CO_RING_FOURIER) { /* no curve parameter t: undefined (see chainopt.h) */
    if (r) *r = NAN;
    if (dr) *dr = NAN;
    return;
  }
  /* paper: |p(t)| at t = psi - phi (the rotation does not change distances) */
  const double t = psi - ring->phi;
  const double c = cos(t), s = sin(t);
  const double x = ring->a * spow(c, ring->n1), y = ring->b * spow(s, ring->n2);
  const double rr = hypot(x, y);
  if (r) *r = rr;
  if (dr) {
    /* d|p|/dt = (x x' + y y') / |p|,  x x' = -A^2 n1 sgn(c) |c|^(2 n1 - 1) s, etc. */
    double xx = 0.0, yy = 0.0;
    if (c != 0.0) xx = -ring->a * ring->a * ring->n1 * co_sgn(c) * pow(fabs(c), 2 * ring->n1 - 1) * s;
    if (s != 0.0) yy = ring->b * ring->b * ring->n2 * co_sgn(s) * pow(fabs(s), 2 * ring->n2 - 1) * c;
    *dr = (xx + yy) / rr;
  }
}

