/*
 * co_muscle.c - Hill-type musculotendon kernels (Zajac 1989 structure; curves of De Groote et
 * al. 2016 with the constants of OpenSim's DeGrooteFregly2016Muscle, and the other force-velocity
 * curves a rider may select), and the musculotendon state of an actuator: the tendon force and
 * the fiber velocity that balances it (co_muscle_state).  Activation dynamics and the excitation
 * pattern are in co_activation.c, passive joint moments in co_passive.c.
 */
#include <math.h>

#include "chainopt/co_model.h"
#include "co_leg_internal.h"
#include "co_util.h"

/* ---------------------------------------------------------------------------------------------
 * Active force-length: sum of three Gaussians with a length-dependent width,
 *   f_L(l) = sum_i b1i exp(-0.5 ((l - b2i) / (b3i + b4i l))^2)
 * (De Groote et al. 2016 eq. S1; OpenSim constants, scaled so that f_L(1) = 1).
 * ------------------------------------------------------------------------------------------- */
static const double FL_B[3][4] = {
    {0.8150671134243542, 1.055033428970575, 0.162384573599574, 0.063303448465465},
    {0.433004984392647, 0.716775413397760, -0.029947116970696, 0.200356847296188},
    {0.1, 1.0, 0.353553390593274, 0.0}};

double co_muscle_fl_active(double l, double *dfl) {
  double f = 0.0, df = 0.0;
  for (int i = 0; i < 3; i++) {
    const double b1 = FL_B[i][0], b2 = FL_B[i][1], b3 = FL_B[i][2], b4 = FL_B[i][3];
    const double iden = 1.0 / (b3 + b4 * l);
    const double x = (l - b2) * iden;
    const double e = b1 * exp(-0.5 * x * x);
    f += e;
    df += e * (-x) * (b3 + b4 * b2) * (iden * iden);
  }
  if (dfl) *dfl = df;
  return f;
}

/* Passive force-length: the exponential of De Groote et al. (2016, eq. S2; kPE = 4, e0 = 0.6)
 * minus its tangent at the optimal length, so that passive force starts at l = 1 with zero force
 * and zero slope (C1; the SIMM/Zajac convention that passive force begins at the optimal
 * length) and reaches 1 at l = 1 + e0 (derived):
 *   f_PE = (e^(kPE (l-1)/e0) - 1 - kPE (l-1)/e0) / (e^kPE - 1 - kPE) for l > 1, else 0. */
double co_muscle_fl_passive(double l, double *dfp) {
  const double kpe = 4.0, e0 = 0.6;
  if (l <= 1.0) {
    if (dfp) *dfp = 0.0;
    return 0.0;
  }
  const double x = kpe * (l - 1.0) / e0;
  const double den = exp(kpe) - 1.0 - kpe;
  const double e = expm1(x);
  if (dfp) *dfp = kpe / e0 * e / den;
  return (e - x) / den;
}

/* Force-velocity, v = fiber velocity / vmax (shortening < 0):
 *   f_V = d1 asinh(d2 v + d3) + d4   (De Groote et al. 2016 eq. S4; the constants CO_FV_D1..D4
 * of co_model.h give f_V(-1) = 0, f_V(0) = 1, f_V(+1) = CO_FV_AT_VMAX, the eccentric plateau near
 * 1.8; the fiber-velocity solve of co_muscle_state below uses the same constants). */
double co_muscle_fv(double v, double *dfv) {
  const double z = CO_FV_D2 * v + CO_FV_D3;
  if (dfv) *dfv = CO_FV_D1 * CO_FV_D2 / sqrt(z * z + 1.0);
  return CO_FV_D1 * asinh(z) + CO_FV_D4;
}

double co_muscle_fv_inverse(double f) {
  return (sinh((f - CO_FV_D4) / CO_FV_D1) - CO_FV_D3) / CO_FV_D2;
}

/* The rational force-velocity curves, V = fiber velocity / (scaled) vmax, shortening < 0:
 *   concentric  f = (1 + V) / (1 - V / k)         (Hill's hyperbola; f(-1) = 0, f(0) = 1),
 *               continued below V = -1 by its tangent there, f = (1 + V) / (1 + 1 / k);
 *   eccentric   f = (fmax V + K) / (V + K)         (f(0) = 1, f -> fmax).
 * Constants (notes/literature secs. 3.1-3.2):
 *   SIMM default curve (Delp 1990 spline; these closed forms match its points within 4e-7
 *   concentric and 8.6e-5 eccentric, measured in tests/c/test_force_velocity.c):
 *     k = 0.25, fmax = 1.8, K = 0.033;
 *   SIMM 2-state model (Schutte 1993, gmc.c): k = kv = 0.15, fmax = 1.4,
 *     K = slope_k kv / (kv + 1) = 0.13 * 0.15 / 1.15;
 *   Thelen (2003), solved forward from OpenSim's inverse form v(F) (derived): k = Af = 0.25,
 *     fmax = Flen = 1.8 (gait2392's value), K = (Flen - 1) / (2 + 2 / Af) = 0.08, with V =
 *     v / (0.25 + 0.75 a).
 * The branches meet at V = 0 with different slopes (1 + 1/k against (fmax - 1)/K); over
 * |V| <= CO_FV_JOIN they are joined by cubic Hermite pieces through f(0) = 1 and the branches'
 * values and slopes at -+CO_FV_JOIN (C1, so that Newton's method and the stiff integrator see a
 * continuous derivative; tests/c/test_force_velocity.c checks it is increasing). */
typedef struct {
  double k, fmax, K;
} fv_rational;

static fv_rational fv_constants(int curve, double ecc) {
  fv_rational c;
  switch (curve) {
    case CO_FV_HILL: c = (fv_rational){0.25, 1.8, 0.033}; break;
    case CO_FV_SCHUTTE: c = (fv_rational){0.15, 1.4, 0.13 * 0.15 / 1.15}; break;
    default: c = (fv_rational){0.25, 1.8, 0.8 / (2.0 + 2.0 / 0.25)}; break; /* CO_FV_THELEN */
  }
  /* Another eccentric plateau (co_model.fv_ecc): fmax replaced, K scaled by (ecc - 1) /
   * (fmax - 1) so that the eccentric branch's slope at V = 0, (fmax - 1) / K, and with it the
   * C1 join to the concentric branch, stay the curve's own (derived from the branch above). */
  if (ecc > 0.0) {
    c.K *= (ecc - 1.0) / (c.fmax - 1.0);
    c.fmax = ecc;
  }
  return c;
}

static double fv_branch(const fv_rational *c, double V, double *df) {
  if (V >= 0.0) {
    const double d = V + c->K;
    *df = c->K * (c->fmax - 1.0) / (d * d);
    return (c->fmax * V + c->K) / d;
  }
  if (V < -1.0) {
    *df = 1.0 / (1.0 + 1.0 / c->k);
    return (1.0 + V) * *df;
  }
  const double d = 1.0 - V / c->k;
  *df = (1.0 + 1.0 / c->k) / (d * d);
  return (1.0 + V) / d;
}

static double fv_rational_curve(const fv_rational *c, double V, double *df) {
  const double h = CO_FV_JOIN;
  if (fabs(V) >= h) return fv_branch(c, V, df);
  /* two cubic Hermite pieces, [-h, 0] and [0, h], through f(0) = 1 with the mean of the two
   * branches' slopes at 0 (1 + 1/k and (fmax - 1)/K), so that the isometric force stays F0 */
  const double s0 = 0.5 * ((1.0 + 1.0 / c->k) + (c->fmax - 1.0) / c->K);
  double mb;
  const double xb = V < 0.0 ? -h : h;
  const double fb = fv_branch(c, xb, &mb);
  double f0, m0, f1, m1, x0;
  if (V < 0.0) {
    x0 = -h, f0 = fb, m0 = mb, f1 = 1.0, m1 = s0;
  } else {
    x0 = 0.0, f0 = 1.0, m0 = s0, f1 = fb, m1 = mb;
  }
  /* cubic Hermite on [x0, x0 + h] in t = (V - x0) / h */
  const double t = (V - x0) / h;
  const double t2 = t * t, t3 = t2 * t;
  const double h00 = 2 * t3 - 3 * t2 + 1, h10 = t3 - 2 * t2 + t, h01 = -2 * t3 + 3 * t2,
               h11 = t3 - t2;
  *df = ((6 * t2 - 6 * t) * f0 + (3 * t2 - 4 * t + 1) * h * m0 + (-6 * t2 + 6 * t) * f1 +
         (3 * t2 - 2 * t) * h * m1) / h;
  return h00 * f0 + h10 * h * m0 + h01 * f1 + h11 * h * m1;
}

double co_muscle_fv_curve(int curve, double v, double a, double *dfv, double *dfa) {
  return co_muscle_fv_curve_ecc(curve, 0.0, v, a, dfv, dfa);
}

double co_muscle_fv_curve_ecc(int curve, double ecc, double v, double a, double *dfv,
                              double *dfa) {
  double d, f;
  if (curve == CO_FV_DEGROOTE) {
    f = co_muscle_fv(v, &d);
    if (dfv) *dfv = d;
    if (dfa) *dfa = 0.0;
    return f;
  }
  const fv_rational c = fv_constants(curve, ecc);
  /* Thelen 2003: the maximal velocity scales with activation, (0.25 + 0.75 a) vmax */
  const int scaled = curve == CO_FV_THELEN;
  const double ac = co_clip(a, 0.0, 1.0);
  const double s = scaled ? 0.25 + 0.75 * ac : 1.0;
  const double V = v / s;
  f = fv_rational_curve(&c, V, &d);
  if (dfv) *dfv = d / s;
  if (dfa) *dfa = (scaled && a >= 0.0 && a <= 1.0) ? d * (-V / s) * 0.75 : 0.0;
  return f;
}

/* The fiber velocity of a rational curve: the root of the increasing
 *   F(v) = A f_V(v; a) + beta v - target
 * by Newton's method kept inside a bracket that is widened until it holds the root (F is
 * asymptotically linear, slope beta > 0, so the root exists and is unique).  Returns v; *fv,
 * *dfv, *dfa as co_muscle_fv_curve at the root; *vstart is the warm start (v), updated. */
static double fiber_velocity_rational(int curve, double ecc, double A, double a, double beta,
                                      double target, double *vstart, double *fv, double *dfv,
                                      double *dfa) {
  double v = (vstart && fabs(*vstart) < 1e6) ? *vstart : 0.0; /* false for NaN */
  double vl = -HUGE_VAL, vh = HUGE_VAL, d, da;
  for (int it = 0; it < 100; it++) {
    const double f = co_muscle_fv_curve_ecc(curve, ecc, v, a, &d, &da);
    const double F = A * f + beta * v - target, dF = A * d + beta;
    const double step = -F / dF;
    if (fabs(step) <= 1e-12 * (1.0 + fabs(v))) {
      v += step;
      break;
    }
    if (F > 0)
      vh = v;
    else
      vl = v;
    double vn = v + step;
    if (!(vn > vl && vn < vh)) {
      if (isfinite(vl) && isfinite(vh))
        vn = 0.5 * (vl + vh);
      else
        vn = (F > 0) ? v - (1.0 + fabs(v)) : v + (1.0 + fabs(v));
    }
    v = vn;
  }
  if (vstart) *vstart = isfinite(v) ? v : NAN;
  *fv = co_muscle_fv_curve_ecc(curve, ecc, v, a, dfv, dfa);
  return v;
}

/* Tendon force-length, l = tendon length / slack length:
 *   f_T = c1 (exp(kT (l - 1)) - 1) for l > 1, 0 when slack, c1 = 0.2, kT = ln(1 + 1/c1) / eps0
 * so that f_T = 1 at the strain eps0 (De Groote et al. 2016 eq. S3 with OpenSim's c2 = 1,
 * c3 = c1: zero force at zero strain).  The slope jump at l = 1 (0 to c1 kT) is replaced by the
 * cubic Hermite interpolant on |l - 1| < delta = CO_TENDON_TOE eps0 that matches f_T and its
 * slope at both ends (C1; monotone while kT delta < 0.8): a slack/taut transition is then no
 * longer a kink in the ODE right-hand side, which roughly halves the integrator's steps at the
 * same accuracy (bench/).  Changed forces: below 0.09 F0, within 0.66 % strain of slack. */
/* the tendon curve's constants (the function below): kT = ln(1 + 1/c1) / strain at F0 and, for
 * the toe region, with e1 = e^(kT dl), f1 = c1 (e1 - 1) and hg1 = 2 dl c1 kT e1 */
static void tendon_constants(double strain0, co_legconst *k) {
  const double c1 = 0.2, dl = CO_TENDON_TOE * strain0;
  k->kt = log(1.0 + 1.0 / c1) / strain0;
  const double e1 = exp(k->kt * dl);
  k->toe_f1 = c1 * (e1 - 1.0);
  k->toe_hg1 = 2.0 * dl * c1 * k->kt * e1;
}

/* the constants of co_legconst that do not depend on the actuator */
static void model_constants(const co_model *m, co_legconst *k) {
  k->smax = sin(m->pennation_max);
  k->cmax = cos(m->pennation_max);
  tendon_constants(m->tendon_strain, k);
}

static double tendon_force_k(double l, double strain0, const co_legconst *k, double *dft) {
  const double c1 = 0.2, kt = k->kt, x = l - 1.0, dl = CO_TENDON_TOE * strain0;
  if (x <= -dl) {
    if (dft) *dft = 0.0;
    return 0.0;
  }
  if (x < dl) {
    const double f1 = k->toe_f1, hg1 = k->toe_hg1;
    const double s = (x + dl) / (2.0 * dl);
    if (dft) *dft = (6.0 * s * (1.0 - s) * f1 + s * (3.0 * s - 2.0) * hg1) / (2.0 * dl);
    return s * s * ((3.0 - 2.0 * s) * f1 + (s - 1.0) * hg1);
  }
  const double e = exp(kt * x);
  if (dft) *dft = c1 * kt * e;
  return c1 * (e - 1.0);
}

double co_tendon_force(double l, double strain0, double *dft) {
  co_legconst k;
  tendon_constants(strain0, &k);
  return tendon_force_k(l, strain0, &k, dft);
}

void co_muscle_constants(const co_model *m, co_legconst *k) {
  model_constants(m, k);
  for (int i = 0; i < m->nact && i < CO_MAX_ACT; i++)
    k->h[i] = m->act[i].lopt * sin(m->act[i].alpha0);
}

/* ---------------------------------------------------------------------------------------------
 * Musculotendon state (compliant tendon, pennation at constant thickness: l_M sin(alpha) =
 * l_opt sin(alpha0), Zajac 1989): tendon force and the fiber velocity that balances it,
 *   F_T / (F0 cos alpha) = a f_L(l) f_V(v) + f_PE(l) + beta_d v,
 * solved for v by safeguarded Newton (the left side is increasing in v for beta_d > 0), in
 * w = asinh(d2 v + d3) for De Groote's curve and in v for the rational ones (m->fv_curve); the
 * warm start *wstart is w or v accordingly.
 * ------------------------------------------------------------------------------------------- */
static double fiber_velocity_degroote(double A, double beta, double target, double *wstart,
                                      double *fv_out, double *dfv_out);

void co_muscle_state(const co_model *m, const co_actuator *ac, double a, double lm,
                     double lmt, double *wstart, mus *o) {
  co_legconst k; /* this actuator's part of co_muscle_constants */
  const int i = (int)(ac - m->act);
  model_constants(m, &k);
  k.h[i] = ac->lopt * sin(ac->alpha0);
  co_muscle_state_k(m, &k, i, a, lm, lmt, wstart, o);
}

void co_muscle_state_k(const co_model *m, const co_legconst *k, int i, double a, double lm,
                       double lmt, double *wstart, mus *o) {
  if (!k) {
    co_muscle_state(m, &m->act[i], a, lm, lmt, wstart, o);
    return;
  }
  const co_actuator *ac = &m->act[i];
  o->warn_penn = o->warn_lm = 0;
  const double ac_ = co_clip(a, 0.0, 1.0);
  if (lm < m->lm_min) {
    lm = m->lm_min;
    o->warn_lm = 1;
  }
  const double lopt = ac->lopt, h = k->h[i];
  double lM = lm * lopt;
  double sina = h / lM, dsec_dlm = 0.0; /* d(1/cos alpha)/d lm */
  const double smax = k->smax;
  double cosa, lmcos_d; /* cos alpha and d(l_M cos alpha)/d lm */
  if (sina > smax) {
    o->warn_penn = 1;
    sina = smax;
    cosa = k->cmax;
    lmcos_d = lopt * cosa;
  } else {
    cosa = sqrt(1.0 - sina * sina);
    lmcos_d = lopt / cosa; /* d sqrt(l_M^2 - h^2) / d lm */
    const double dd = lM * lM - h * h;
    dsec_dlm = -lopt * h * h / (dd * sqrt(dd));
  }
  const double ltn = (lmt - lM * cosa) / ac->lts;
  double dfT;
  const double fT = tendon_force_k(ltn, m->tendon_strain, k, &dfT);
  const double dltn_dlm = -lmcos_d / ac->lts, dltn_dlmt = 1.0 / ac->lts;
  double dfl, dfp;
  const double fl = co_muscle_fl_active(lm, &dfl);
  const double fp = co_muscle_fl_passive(lm, &dfp);
  const double sec = 1.0 / cosa;
  const double target = fT * sec - fp; /* = a fl fv(v) + beta v */
  const double A = ac_ * fl, beta = m->fiber_damping;
  double v, fv, dfv, dfa = 0.0;
  if (m->fv_curve != CO_FV_DEGROOTE) {
    v = fiber_velocity_rational(m->fv_curve, m->fv_ecc, A, a, beta, target, wstart, &fv, &dfv,
                                &dfa);
  } else {
    v = fiber_velocity_degroote(A, beta, target, wstart, &fv, &dfv);
  }
  const double dphi = A * dfv + beta;
  /* implicit derivatives of phi(v; a, lm, lmt) = 0 */
  const double dtarget_dlm = dfT * dltn_dlm * sec + fT * dsec_dlm - dfp;
  const double dtarget_dlmt = dfT * dltn_dlmt * sec;
  /* d(a f_L f_V(v; a))/da: f_L f_V, and Thelen's scaled vmax through d f_V/d a */
  const double dphi_da = (a >= 0.0 && a <= 1.0) ? fl * fv + A * dfa : 0.0;
  const double dphi_dlm = ac_ * dfl * fv - dtarget_dlm;
  o->ft = ac->f0 * fT;
  o->lm = lm;
  o->v = v;
  o->cosa = cosa;
  o->dft_dlm = ac->f0 * dfT * dltn_dlm;
  o->dft_dlmt = ac->f0 * dfT * dltn_dlmt;
  const double idphi = 1.0 / dphi;
  o->dv_da = -dphi_da * idphi;
  o->dv_dlm = -dphi_dlm * idphi;
  o->dv_dlmt = dtarget_dlmt * idphi;
}

/* The fiber velocity of De Groote's curve: the root of A f_V(v) + beta v = target, returned
 * with f_V and d f_V / d v there; *wstart is the warm start (w below), updated. */
static double fiber_velocity_degroote(double A, double beta, double target, double *wstart,
                                      double *fv_out, double *dfv_out) {
  /* Solve in w = asinh(d2 v + d3), where f_V = d1 w + d4 (De Groote et al. 2016 eq. S4):
   *   F(w) = A (d1 w + d4) + beta (sinh w - d3) / d2 - target = 0,
   * F is strictly decreasing (d1, d2 < 0), convex for w < 0 and concave for w > 0; Newton from
   * the undamped inverse, kept inside a bracket (derived). */
  const double d1 = CO_FV_D1, d2 = CO_FV_D2, d3 = CO_FV_D3, d4 = CO_FV_D4; /* co_model.h */
  double w, sh, ch; /* sinh w and cosh w from one exponential: (e -+ 1/e) / 2 */
  if (wstart && fabs(*wstart) < 30.0) { /* false for NaN */
    /* warm start: this actuator's previous solve (co_legin.wfib); the start changes only the
     * iteration count, the safeguarded Newton below converges from any finite start */
    w = *wstart;
    const double e0 = exp(w);
    sh = 0.5 * (e0 - 1.0 / e0);
    ch = 0.5 * (e0 + 1.0 / e0);
  } else {
    /* cold start: the undamped inverse, or the damping-dominated solution with f_V at its
     * nearer bound (0, or f_V(+1) once the target is above 0.9 A), whichever leaves the
     * smaller residual; the undamped inverse is clipped just inside (0, f_V(+1)) */
    w = asinh(d2 * (target - A * (target > 0.9 * A ? CO_FV_AT_VMAX : 0.0)) / beta + d3);
    const double e0 = exp(w);
    sh = 0.5 * (e0 - 1.0 / e0);
    ch = 0.5 * (e0 + 1.0 / e0);
    if (A > 1e-6) {
      const double wu = (co_clip(target / A, 1e-3, CO_FV_GUESS_MAX) - d4) / d1;
      const double eu = exp(wu), shu = 0.5 * (eu - 1.0 / eu);
      const double Fu = A * (d1 * wu + d4) + beta * (shu - d3) / d2 - target;
      const double Fd = A * (d1 * w + d4) + beta * (sh - d3) / d2 - target;
      if (fabs(Fu) < fabs(Fd)) {
        w = wu;
        sh = shu;
        ch = 0.5 * (eu + 1.0 / eu);
      }
    }
  }
  double wl = -HUGE_VAL, wh = HUGE_VAL;
  const double bd2 = beta / d2;
  for (int it = 0; it < 60; it++) {
    const double F = A * (d1 * w + d4) + bd2 * (sh - d3) - target;
    const double dF = A * d1 + bd2 * ch;
    const double step = -F / dF;
    if (fabs(step) <= 1e-12 * (1.0 + fabs(w))) {
      /* the last step's sinh and cosh by their Taylor expansion: the step is at most 1e-12
       * (1 + |w|), so the omitted terms are below 1e-24 of cosh w */
      w += step;
      const double sh0 = sh;
      sh += ch * step;
      ch += sh0 * step;
      break;
    }
    if (F > 0)
      wl = w;
    else
      wh = w;
    /* at most 4 units of w per step (sinh w changes by e^4 at most): a start far from the
     * root (a warm start from another state) would otherwise step into overflow */
    double wn = w + co_clip(step, -4.0, 4.0);
    if (!(wn > wl && wn < wh)) {
      if (isfinite(wl) && isfinite(wh))
        wn = 0.5 * (wl + wh);
      else
        wn = (F > 0) ? w + 1.0 : w - 1.0;
    }
    w = wn;
    const double e = exp(w);
    sh = 0.5 * (e - 1.0 / e);
    ch = 0.5 * (e + 1.0 / e);
  }
  /* the solution is the next start only when it is an ordinary one: a state far outside the
   * model (a difference-quotient probe can stretch a tendon to 1e22 F0) gives w ~ -1e7, from
   * which the next solve would start in overflow */
  if (wstart) *wstart = (fabs(w) < 30.0) ? w : NAN;
  *fv_out = d1 * w + d4;
  *dfv_out = d1 * d2 / ch; /* d f_V / d v */
  return (sh - d3) / d2;
}

/* ---------------------------------------------------------------------------------------------
 * Rigid tendon (co_model.rigid_tendon): the tendon keeps its slack length, so the fiber follows
 * the path (Zajac 1989, the rigid-tendon limit; pennation at constant thickness as above):
 *   l_M cos(alpha) = l_MT - l_TS,  l_M sin(alpha) = l_opt sin(alpha0) = h,
 *   l_M = sqrt((l_MT - l_TS)^2 + h^2),  dl_M/dt = cos(alpha) dl_MT/dt          (derived),
 * and past the largest pennation angle (l_MT - l_TS < h cot(alpha_max), or a path no longer
 * than the tendon) the angle stays at alpha_max: l_M = (l_MT - l_TS) / cos(alpha_max),
 * dl_M/dt = (dl_MT/dt) / cos(alpha_max), l_M below lm_min l_opt held there as in
 * co_muscle_state.  The tendon force is the fiber's force along the tendon at that length and
 * velocity,
 *   F_T = F0 (a f_L(l) f_V(v; a) + f_PE(l) + beta_d v) cos(alpha),
 * the balance of co_muscle_state with the velocity given instead of solved for.
 * ------------------------------------------------------------------------------------------- */
void co_muscle_state_rigid(const co_model *m, const co_legconst *k, int i, double a, double lmt,
                           double vmt, mus *o) {
  co_legconst kl;
  const co_actuator *ac = &m->act[i];
  if (!k) {
    model_constants(m, &kl);
    kl.h[i] = ac->lopt * sin(ac->alpha0);
    k = &kl;
  }
  o->warn_penn = o->warn_lm = 0;
  const double lopt = ac->lopt, h = k->h[i], x = lmt - ac->lts;
  double lM, cosa, lMd;
  if (x > 0.0 && x >= h * k->cmax / k->smax) {
    lM = sqrt(x * x + h * h);
    cosa = x / lM;
    lMd = cosa * vmt;
  } else {
    o->warn_penn = 1;
    cosa = k->cmax;
    lM = x / cosa;
    lMd = vmt / cosa;
  }
  double lm = lM / lopt;
  const double v = lMd / (lopt * m->vmax);
  if (lm < m->lm_min) {
    lm = m->lm_min;
    o->warn_lm = 1;
  }
  const double ac_ = co_clip(a, 0.0, 1.0);
  double dfa; /* d f_V / d a (Thelen's activation-scaled vmax) */
  const double fl = co_muscle_fl_active(lm, NULL), fp = co_muscle_fl_passive(lm, NULL);
  const double fv = co_muscle_fv_curve_ecc(m->fv_curve, m->fv_ecc, v, a, NULL, &dfa);
  o->ft = ac->f0 * (ac_ * fl * fv + fp + m->fiber_damping * v) * cosa;
  o->dft_dlm = (a >= 0.0 && a <= 1.0) ? ac->f0 * (fl * fv + ac_ * fl * dfa) * cosa : 0.0;
  o->lm = lm;
  o->v = v;
  o->cosa = cosa;
  o->dft_dlmt = o->dv_da = o->dv_dlm = o->dv_dlmt = 0.0;
}

void co_muscle_force_rigid(const co_model *m, int k, double a, double lmt, double vmt,
                           double *ft, double *lm, double *v, double *dft_da) {
  mus o;
  co_muscle_state_rigid(m, NULL, k, a, lmt, vmt, &o);
  if (ft) *ft = o.ft;
  if (lm) *lm = o.lm;
  if (v) *v = o.v;
  if (dft_da) *dft_da = o.dft_dlm;
}

void co_muscle_force(const co_model *m, int k, double a, double lm, double lmt, double *ft,
                     double *v) {
  mus o;
  co_muscle_state(m, &m->act[k], a, lm, lmt, NULL, &o);
  if (ft) *ft = o.ft;
  if (v) *v = o.v;
}

double co_muscle_equilibrium(const co_model *m, int k, double a, double lmt) {
  /* root of F_T(lm) - F0 (a f_L + f_PE) cos(alpha) on [lm_min, lm at zero tendon strain] */
  const co_actuator *ac = &m->act[k];
  const double lopt = ac->lopt, h = lopt * sin(ac->alpha0);
  const double ac_ = co_clip(a, 0.0, 1.0);
#define CO_EQ_RES(lm, out)                                                     \
  do {                                                                         \
    const double lM_ = (lm)*lopt;                                              \
    double sa_ = h / lM_;                                                      \
    if (sa_ > sin(m->pennation_max)) sa_ = sin(m->pennation_max);              \
    const double ca_ = sqrt(1.0 - sa_ * sa_);                                  \
    const double ft_ = co_tendon_force((lmt - lM_ * ca_) / ac->lts, m->tendon_strain, NULL); \
    const double fm_ = ac_ * co_muscle_fl_active(lm, NULL) + co_muscle_fl_passive(lm, NULL); \
    (out) = ft_ - fm_ * ca_;                                                   \
  } while (0)
  double lo = m->lm_min, hi = 2.0, flo, fhi;
  CO_EQ_RES(lo, flo);
  CO_EQ_RES(hi, fhi);
  if (flo <= 0) return lo;  /* even the shortest fiber leaves the tendon force below */
  if (fhi > 0) return hi;   /* tendon stretched beyond what the fibers can hold */
  for (int it = 0; it < 100 && hi - lo > 1e-14; it++) {
    const double mid = 0.5 * (lo + hi);
    double f;
    CO_EQ_RES(mid, f);
    if (f > 0)
      lo = mid;
    else
      hi = mid;
  }
#undef CO_EQ_RES
  return 0.5 * (lo + hi);
}
