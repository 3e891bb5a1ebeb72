/*
 * co_model.c - checking a filled rider model (co_model_check: the plain fields from
 * CO_MODEL_FIELDS in co_model.h, then the structured parts) and the text of the model's domain
 * errors.
 */
#include <math.h>
#include <stdio.h>

#include "chainopt/co_model.h"
#include "co_util.h"

const char *co_domain_text(int code) {
  switch (code) {
    case CO_DOMAIN_REACH:
      return " (the leg cannot reach the pedal: the foot angle took the ankle beyond the leg's "
             "length; the ankle muscles did not hold the foot)";
    case CO_DOMAIN_FOLD:
      return " (the knee would flex past its limit: the hip is too close to the pedal)";
    case CO_DOMAIN_SINGULAR:
      return " (the leg reached its straight, singular pose)";
    case CO_DOMAIN_NONFINITE:
      return " (a state or force became non-finite)";
    default:
      return "";
  }
}

/* "name[i] = value [unit] must be finite and in [lo, hi] (doc)" (i < 0: a scalar) */
static int field_error(char *err, size_t errsz, const char *name, int i, double v,
                       const char *unit, const char *left, double lo, double hi,
                       const char *right, const char *doc) {
  char nm[64];
  if (i >= 0)
    snprintf(nm, sizeof nm, "%s[%d]", name, i);
  else
    snprintf(nm, sizeof nm, "%s", name);
  return co_seterr(err, errsz, CO_ERR_MODEL, "%s = %g%s%s must be finite and in %s%g, %g%s (%s)",
                   nm, v, *unit ? " " : "", unit, left, lo, hi, right, doc);
}

int co_model_check(const co_model *m, char *err, size_t errsz) {
  if (!m) return co_seterr(err, errsz, CO_ERR_ARG, "model is NULL");
  if (m->nact < 1 || m->nact > CO_MAX_ACT)
    return co_seterr(err, errsz, CO_ERR_MODEL, "nact = %d must be in [1, %d]", m->nact,
                     CO_MAX_ACT);
  /* plain fields: finite and in range (every component of a vector) */
#define CO_MODEL_VALUE_REAL(name, i) (m->name)
#define CO_MODEL_VALUE_INT(name, i) ((double)m->name)
#define CO_MODEL_VALUE_VEC(name, i) (m->name[i])
#define CO_MODEL_CHECK_(name, kind, n, unit, lo, hi, bounds, doc)                                \
  for (int i = 0; i < (n); i++) {                                                                \
    const double v = CO_MODEL_VALUE_##kind(name, i);                                             \
    if (!isfinite(v) || !CO_IN_BOUNDS_##bounds(v, (double)(lo), (double)(hi)))                  \
      return field_error(err, errsz, #name, (n) > 1 ? i : -1, v, unit, CO_BOUNDS_LEFT_##bounds,  \
                         (double)(lo), (double)(hi), CO_BOUNDS_RIGHT_##bounds, doc);            \
  }
  CO_MODEL_FIELDS(CO_MODEL_CHECK_)
#undef CO_MODEL_CHECK_
#undef CO_MODEL_VALUE_REAL
#undef CO_MODEL_VALUE_INT
#undef CO_MODEL_VALUE_VEC
  if (m->fv_ecc != 0.0 && (m->fv_curve == CO_FV_DEGROOTE || !(m->fv_ecc > 1.0)))
    return co_seterr(err, errsz, CO_ERR_MODEL,
                     "fv_ecc = %g: an eccentric plateau other than the curve's own (0) must be "
                     "> 1 and needs a rational force-velocity curve (hill, schutte, thelen), "
                     "not De Groote's",
                     m->fv_ecc);
  if (m->knee_tx >= m->nspl || m->knee_ty >= m->nspl)
    return co_seterr(err, errsz, CO_ERR_MODEL, "knee spline indices out of range");
  for (int k = 0; k < m->nact; k++) {
    const co_actuator *a = &m->act[k];
    if (!(a->f0 > 0) || !(a->lopt > 0) || !(a->lts > 0) || !(a->alpha0 >= 0) ||
        !(a->alpha0 < 1.4))
      return co_seterr(err, errsz, CO_ERR_MODEL,
                       "actuator %d: F0 = %g N, lopt = %g m, lts = %g m must be > 0 and alpha0 = "
                       "%g rad in [0, 1.4)",
                       k, a->f0, a->lopt, a->lts, a->alpha0);
    if (a->group < 0 || a->group >= CO_NGROUP || a->nmem < 1 || a->nmem > CO_MAX_MEMBERS)
      return co_seterr(err, errsz, CO_ERR_MODEL, "actuator %d: group %d / members %d invalid", k,
                       a->group, a->nmem);
    for (int i = 0; i < a->nmem; i++)
      if (a->mem[i] < 0 || a->mem[i] >= m->npath)
        return co_seterr(err, errsz, CO_ERR_MODEL, "actuator %d: member path %d out of range",
                         k, a->mem[i]);
  }
  return CO_OK;
}
