/*
 * co_ring_describe.c - descriptors of a chainring: perimeter, widths and their ratio, extreme
 * effective radii and the crank angles where they occur.
 */
#include <float.h>
#include <math.h>
#include <string.h>

#include "chainopt/chainopt.h"
#include "co_ring_internal.h"
#include "co_util.h"

/* ---------------------------------------------------------------------------------------------
 * Descriptors: sample, then refine each extremum by golden-section search.
 * ------------------------------------------------------------------------------------------- */
typedef double (*co_fn1)(const void *ctx, double x);

static double golden_max(co_fn1 f, const void *ctx, double lo, double hi, double *xbest) {
  const double g = 0.6180339887498949;
  double x1 = hi - g * (hi - lo), x2 = lo + g * (hi - lo);
  double f1 = f(ctx, x1), f2 = f(ctx, x2);
  for (int it = 0; it < 80 && (hi - lo) > 1e-13; it++) {
    if (f1 < f2) {
      lo = x1;
      x1 = x2;
      f1 = f2;
      x2 = lo + g * (hi - lo);
      f2 = f(ctx, x2);
    } else {
      hi = x2;
      x2 = x1;
      f2 = f1;
      x1 = hi - g * (hi - lo);
      f1 = f(ctx, x1);
    }
  }
  if (f1 > f2) {
    *xbest = x1;
    return f1;
  }
  *xbest = x2;
  return f2;
}

typedef struct {
  const co_ring *ring;
  co_radius_mode mode;
  double run;
  double sign; /* +1 to maximize, -1 to minimize */
} desc_ctx;

static double width_fn(const void *vctx, double psi) {
  const desc_ctx *c = (const desc_ctx *)vctx;
  double h1, h2;
  co_ring_support(c->ring, psi, &h1, NULL);
  co_ring_support(c->ring, psi + CO_PI, &h2, NULL);
  return c->sign * (h1 + h2);
}

static double radius_fn(const void *vctx, double theta) {
  const desc_ctx *c = (const desc_ctx *)vctx;
  double r;
  co_ring_radius(c->ring, c->mode, c->run, theta, &r, NULL);
  return c->sign * r;
}

static double width_dfn(const void *vctx, double psi) {
  const desc_ctx *c = (const desc_ctx *)vctx;
  double d1, d2;
  co_ring_support(c->ring, psi, NULL, &d1);
  co_ring_support(c->ring, psi + CO_PI, NULL, &d2);
  return c->sign * (d1 + d2);
}

static double radius_dfn(const void *vctx, double theta) {
  const desc_ctx *c = (const desc_ctx *)vctx;
  double dr;
  co_ring_radius(c->ring, c->mode, c->run, theta, NULL, &dr);
  return c->sign * dr;
}

/* Maximum of sign*f over one period: dense samples, golden section, then bisection on the
 * derivative df (exact) where it changes sign, which locates the extremum to rounding instead
 * of the sqrt(eps) of a value-only search. */
static double extremum(co_fn1 f, co_fn1 df, desc_ctx *ctx, double period, int nsamp, double sign,
                       double *xbest) {
  ctx->sign = sign;
  int ibest = 0;
  double fbest = -HUGE_VAL;
  const double d = period / nsamp;
  for (int i = 0; i < nsamp; i++) {
    const double v = f(ctx, i * d);
    if (v > fbest) {
      fbest = v;
      ibest = i;
    }
  }
  double x;
  double v = golden_max(f, ctx, (ibest - 1) * d, (ibest + 1) * d, &x);
  if (v < fbest) {
    v = fbest;
    x = ibest * d;
  }
  double lo = x - 0.5 * d, hi = x + 0.5 * d;
  double glo = df(ctx, lo), ghi = df(ctx, hi);
  if (glo > 0 && ghi < 0) {
    for (int it = 0; it < 200 && hi - lo > 1e-15 * (1 + fabs(x)); it++) {
      const double mid = 0.5 * (lo + hi);
      if (df(ctx, mid) > 0)
        lo = mid;
      else
        hi = mid;
    }
    const double xm = 0.5 * (lo + hi), vm = f(ctx, xm);
    if (vm >= v - 1e-15 * fabs(v)) {
      x = xm;
      v = co_max(v, vm);
    }
  }
  x = fmod(x, period);
  if (x < 0) x += period;
  *xbest = x;
  return sign * v;
}

int co_ring_describe(const co_ring *ring, co_radius_mode mode, double run_angle, co_ring_desc *out,
                     char *err, size_t errsz) {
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
  if (!isfinite(run_angle))
    return co_seterr(err, errsz, CO_ERR_ARG, "chain run angle = %g must be finite", run_angle);
  memset(out, 0, sizeof(*out));
  desc_ctx ctx = {ring, mode, run_angle, 1.0};
  double x;
  out->perimeter = co_ring_perimeter(ring);
  out->width_max = extremum(width_fn, width_dfn, &ctx, CO_PI, 720, 1.0, &out->width_max_dir);
  out->width_min = extremum(width_fn, width_dfn, &ctx, CO_PI, 720, -1.0, &x);
  out->ratio = out->width_max / out->width_min;
  out->r_max = extremum(radius_fn, radius_dfn, &ctx, CO_TWO_PI, 1440, 1.0, &out->theta_rmax);
  out->r_min = extremum(radius_fn, radius_dfn, &ctx, CO_TWO_PI, 1440, -1.0, &out->theta_rmin);
  /* mean by the trapezoidal rule, spectrally accurate for a smooth periodic radius */
  const int nm = 4096;
  double sum = 0.0;
  for (int i = 0; i < nm; i++) {
    double r;
    co_ring_radius(ring, mode, run_angle, CO_TWO_PI * i / nm, &r, NULL);
    sum += r;
  }
  out->r_mean = sum / nm;
  return CO_OK;
}

