/*
 * co_activation.c - from the excitation to the activation: activation dynamics (Raasch et al.
 * 1997 as the software Rankin & Neptune (2008) used codes it, and the alternatives a rider may
 * select) and the excitation pattern of the paper's eq. (1) with its partial derivatives.
 */
#include <math.h>

#include "chainopt/co_model.h"
#include "co_util.h"

/* Activation dynamics, u and a clipped to [0, 1] (notes/literature sec. 2.1):
 *   CO_ACT_RAASCH (Raasch et al. 1997, as coded in Dynamics Pipeline derivs.c, models 1-3):
 *     da/dt = (u - a) k(u),  k = u / tau_act + (1 - u) / tau_deact;
 *   CO_ACT_SCHUTTE (derivs.c models 4-5): the same while u >= a, (u - a) / tau_deact below;
 *   CO_ACT_DEGROOTE (De Groote et al. 2016; sympy FirstOrderActivationDeGroote2016):
 *     da/dt = [(f + 1/2) / (tau_act g) + g (1/2 - f) / tau_deact] (u - a),
 *     f = tanh(b (u - a)) / 2, g = 1/2 + 3a/2, b = CO_ACT_DEGROOTE_B.
 * The derivatives are derived from these; where a clip is active the clipped variable's is 0. */
static double degroote_k(double uc, double ac, double ta, double td, double *dk_du,
                         double *dk_da) {
  const double th = tanh(CO_ACT_DEGROOTE_B * (uc - ac)), f = 0.5 * th;
  const double df = 0.5 * CO_ACT_DEGROOTE_B * (1.0 - th * th); /* d f / d u = -d f / d a */
  const double g = 0.5 + 1.5 * ac;
  const double k = (f + 0.5) / (ta * g) + g * (0.5 - f) / td;
  const double kf = 1.0 / (ta * g) - g / td; /* d k / d f */
  if (dk_du) *dk_du = kf * df;
  if (dk_da) *dk_da = -kf * df - 1.5 * (f + 0.5) / (ta * g * g) + 1.5 * (0.5 - f) / td;
  return k;
}

double co_activation_rate(int form, double u, double a, double tau_act, double tau_deact,
                          double *dda) {
  const double uc = co_clip(u, 0.0, 1.0), ac = co_clip(a, 0.0, 1.0);
  const int ain = a >= 0.0 && a <= 1.0;
  if (form == CO_ACT_DEGROOTE) {
    double dk_da;
    const double k = degroote_k(uc, ac, tau_act, tau_deact, NULL, &dk_da);
    if (dda) *dda = ain ? -k + (uc - ac) * dk_da : 0.0;
    return (uc - ac) * k;
  }
  const double k = (form == CO_ACT_SCHUTTE && uc < ac)
                       ? 1.0 / tau_deact
                       : uc / tau_act + (1.0 - uc) / tau_deact;
  if (dda) *dda = ain ? -k : 0.0;
  return (uc - ac) * k;
}

/* d(da/dt)/du of co_activation_rate: for 0 <= u <= 1, Raasch's
 *   d/du [(u - a) k(u)] = k + (u - a) (1/tau_act - 1/tau_deact),  k = u/tau_act + (1-u)/tau_deact;
 * Schutte's 1/tau_deact below u = a; De Groote's k + (u - a) dk/du; 0 where the clip of u is
 * active (u < 0 or u > 1). */
double co_activation_rate_du(int form, double u, double a, double tau_act, double tau_deact) {
  if (u < 0.0 || u > 1.0) return 0.0;
  const double ac = co_clip(a, 0.0, 1.0);
  if (form == CO_ACT_DEGROOTE) {
    double dk_du;
    const double k = degroote_k(u, ac, tau_act, tau_deact, &dk_du, NULL);
    return k + (u - ac) * dk_du;
  }
  if (form == CO_ACT_SCHUTTE && u < ac) return 1.0 / tau_deact;
  return u / tau_act + (1.0 - u) / tau_deact + (u - ac) * (1.0 / tau_act - 1.0 / tau_deact);
}

/* Excitation, Rankin & Neptune (2008) eq. (1): u = A exp(-0.5 |((t - mu)/sigma)^n|), with t and
 * mu, sigma as fractions of the crank period and the periodic distance d = phase - mu wrapped
 * into [-0.5, 0.5) (|d| is continuous across the wrap). */
double co_excitation(const double p[4], double phase) {
  const double A = p[0], mu = p[1], sigma = p[2], n = p[3];
  double d = phase - mu;
  d -= floor(d + 0.5);
  const double x = fabs(d) / sigma;
  return A * exp(-0.5 * pow(x, n));
}

/* Partial derivatives of eq. (1) (derived): with d wrapped as above, x = |d|/sigma and
 * e = exp(-x^n/2),
 *   du/dA = e,  du/dmu = A e (n/2) x^(n-1) sgn(d) / sigma,  du/dsigma = A e (n/2) x^n / sigma,
 *   du/dn = -A e (x^n/2) ln x  (0 at x = 0, the limit).
 * At d = 0 du/dmu is taken as 0 (for n = 1 the pattern has a kink there, for n < 1 an integrable
 * singularity of measure zero in time; for n > 1 it is 0); at |d| = 1/2 the periodic distance has
 * a kink and the one-sided value of the branch d in [-1/2, 1/2) is returned. */
double co_excitation_grad(const double p[4], double phase, double du[4]) {
  const double A = p[0], mu = p[1], sigma = p[2], n = p[3];
  double d = phase - mu;
  d -= floor(d + 0.5);
  const double x = fabs(d) / sigma;
  const double xn = pow(x, n);
  const double e = exp(-0.5 * xn);
  du[0] = e;
  du[1] = (x > 0.0) ? A * e * 0.5 * n * (xn / x) * co_sgn(d) / sigma : 0.0;
  du[2] = A * e * 0.5 * n * xn / sigma;
  du[3] = (x > 0.0) ? -A * e * 0.5 * xn * log(x) : 0.0;
  return A * e;
}
