/*
 * co_simopts.c - the options of a simulation: defaults and range checks, both generated from
 * CO_SIMOPT_LIST (co_model.h), and the checks that relate options to each other.
 */
#include <math.h>
#include <string.h>

#include "chainopt/co_model.h"
#include "co_util.h"

co_simopts co_simopts_default(void) {
  co_simopts o;
  memset(&o, 0, sizeof o);
#define CO_SIMOPT_DEFAULT_(name, type, parse, def, lo, hi, bounds, when, kw, doc) \
  o.name = (type)(def);
  CO_SIMOPT_LIST(CO_SIMOPT_DEFAULT_)
#undef CO_SIMOPT_DEFAULT_
  return o;
}

/* "name = value must be in [lo, hi] (doc)" */
static int range_error(char *err, size_t errsz, const char *name, double v, int integer,
                       const char *left, double lo, double hi, const char *right,
                       const char *doc) {
  return co_seterr(err, errsz, CO_ERR_ARG, integer ? "%s = %.17g must be in %s%g, %g%s (%s)"
                                                   : "%s = %g must be in %s%g, %g%s (%s)",
                   name, v, left, lo, hi, right, doc);
}

#define CO_SIMOPT_INTEGER_REAL 0
#define CO_SIMOPT_INTEGER_INT 1
#define CO_SIMOPT_INTEGER_LONG 1
#define CO_SIMOPT_INTEGER_MODE 1

int co_simopts_check(const co_model *m, const co_simopts *opt, char *err, size_t errsz) {
  int st = co_model_check(m, err, errsz);
  if (st) return st;
  if (!opt) return co_seterr(err, errsz, CO_ERR_ARG, "options are NULL");
#define CO_SIMOPT_CHECK_(name, type, parse, def, lo, hi, bounds, when, kw, doc)                 \
  if ((when) && !CO_IN_BOUNDS_##bounds((double)opt->name, (double)(lo), (double)(hi)))         \
    return range_error(err, errsz, #name, (double)opt->name, CO_SIMOPT_INTEGER_##parse,         \
                       CO_BOUNDS_LEFT_##bounds, (double)(lo), (double)(hi),                     \
                       CO_BOUNDS_RIGHT_##bounds, doc);
  CO_SIMOPT_LIST(CO_SIMOPT_CHECK_)
#undef CO_SIMOPT_CHECK_
  if (opt->cycles == 0 && opt->cycles_max < opt->cycles_min)
    return co_seterr(err, errsz, CO_ERR_ARG,
                     "steady cycles need cycles_min = %d <= cycles_max = %d", opt->cycles_min,
                     opt->cycles_max);
  for (int g = 0; g < CO_NGROUP; g++) {
    const double *p = opt->exc + 4 * g;
    if (!isfinite(p[0]) || p[0] < 0 || p[0] > 1 || !isfinite(p[1]) || !isfinite(p[2]) ||
        !(p[2] > 0) || !isfinite(p[3]) || !(p[3] > 0))
      return co_seterr(err, errsz, CO_ERR_ARG,
                       "excitation group %d (A, mu, sigma, n) = (%g, %g, %g, %g): need 0 <= A <= "
                       "1, sigma > 0, n > 0, all finite",
                       g, p[0], p[1], p[2], p[3]);
  }
  return CO_OK;
}
