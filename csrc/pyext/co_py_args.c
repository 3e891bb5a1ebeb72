/*
 * co_py_args.c - argument conversion for chainopt._core: numbers, arrays, rings, excitations
 * and the simulation options of CO_SIMOPT_LIST (co_model.h).  Every message names the argument
 * and its value.
 */
#include "co_py.h"

#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

/* ---------------------------------------------------------------------------------------------
 * Argument helpers
 * ------------------------------------------------------------------------------------------- */
int parse_double(PyObject *obj, const char *name, double *out) {
  if (obj == NULL || PyBool_Check(obj) || !(PyFloat_Check(obj) || PyLong_Check(obj) ||
                                            PyArray_IsScalar(obj, Number))) {
    PyErr_Format(PyExc_TypeError, "%s must be a real number, got %R (%s)", name, obj,
                 obj ? Py_TYPE(obj)->tp_name : "NULL");
    return -1;
  }
  if (PyComplex_Check(obj) || PyArray_IsScalar(obj, ComplexFloating)) {
    PyErr_Format(PyExc_TypeError, "%s must be a real number, got %R", name, obj);
    return -1;
  }
  double v = PyFloat_AsDouble(obj);
  if (v == -1.0 && PyErr_Occurred()) {
    if (PyErr_ExceptionMatches(PyExc_OverflowError)) {
      PyErr_Clear();
      PyErr_Format(PyExc_ValueError, "%s = %R is out of the range of a double", name, obj);
    }
    return -1;
  }
  *out = v;
  return 0;
}

int parse_finite(PyObject *obj, const char *name, double *out) {
  if (parse_double(obj, name, out)) return -1;
  if (!isfinite(*out)) {
    PyErr_Format(PyExc_ValueError, "%s must be finite, got %R", name, obj);
    return -1;
  }
  return 0;
}

/* An integer (Python int, numpy integer or any object with __index__; not bool or float)
 * in [lo, hi]; out of range is a ValueError naming the argument. */
int parse_long_range(PyObject *obj, const char *name, long lo, long hi, long *out) {
  if (obj == NULL || PyBool_Check(obj) || PyArray_IsScalar(obj, Bool) || PyFloat_Check(obj) ||
      !PyIndex_Check(obj)) {
    PyErr_Format(PyExc_TypeError, "%s must be an integer, got %R (%s)", name, obj,
                 obj ? Py_TYPE(obj)->tp_name : "NULL");
    return -1;
  }
  PyObject *ix = PyNumber_Index(obj);
  if (!ix) return -1;
  int overflow = 0;
  long v = PyLong_AsLongAndOverflow(ix, &overflow);
  Py_DECREF(ix);
  if (v == -1 && PyErr_Occurred()) return -1;
  if (overflow || v < lo || v > hi) {
    PyErr_Format(PyExc_ValueError, "%s = %R is out of range [%ld, %ld]", name, obj, lo, hi);
    return -1;
  }
  *out = v;
  return 0;
}

int parse_int(PyObject *obj, const char *name, int *out) {
  long v;
  if (parse_long_range(obj, name, -2147483647L, 2147483647L, &v)) return -1;
  *out = (int)v;
  return 0;
}

/* optional arguments: NULL (not given) or None keeps the default */
int opt_int(PyObject *obj, const char *name, int *out) {
  return (obj && obj != Py_None) ? parse_int(obj, name, out) : 0;
}
int opt_double(PyObject *obj, const char *name, double *out) {
  return (obj && obj != Py_None) ? parse_double(obj, name, out) : 0;
}
int opt_long(PyObject *obj, const char *name, long *out) {
  return (obj && obj != Py_None) ? parse_long_range(obj, name, LONG_MIN, LONG_MAX, out) : 0;
}

/* A float64 C-contiguous copy/view of a real-valued array-like with ndim dimensions, all
 * values finite (bool, complex, object, string and date dtypes are rejected). */
PyArrayObject *get_array_nd(PyObject *obj, const char *name, int ndim) {
  PyArrayObject *raw = (PyArrayObject *)PyArray_FROM_O(obj);
  if (!raw) {
    PyErr_Clear();
    PyErr_Format(PyExc_TypeError, "%s must be an array of real numbers, got %s", name,
                 Py_TYPE(obj)->tp_name);
    return NULL;
  }
  const int type = PyArray_TYPE(raw);
  if (!(PyTypeNum_ISINTEGER(type) || PyTypeNum_ISFLOAT(type)) || PyTypeNum_ISBOOL(type)) {
    PyErr_Format(PyExc_TypeError, "%s must be an array of real numbers, got dtype %R", name,
                 (PyObject *)PyArray_DESCR(raw));
    Py_DECREF(raw);
    return NULL;
  }
  if (PyArray_NDIM(raw) != ndim) {
    PyObject *shape = PyObject_GetAttrString((PyObject *)raw, "shape");
    PyErr_Format(PyExc_ValueError, "%s must be a %d-D array, got shape %R", name, ndim, shape);
    Py_XDECREF(shape);
    Py_DECREF(raw);
    return NULL;
  }
  PyArrayObject *arr = (PyArrayObject *)PyArray_FROM_OTF((PyObject *)raw, NPY_DOUBLE,
                                                         NPY_ARRAY_IN_ARRAY | NPY_ARRAY_FORCECAST);
  Py_DECREF(raw);
  if (!arr) return NULL;
  const double *p = (const double *)PyArray_DATA(arr);
  const npy_intp n = PyArray_SIZE(arr);
  for (npy_intp i = 0; i < n; i++) {
    if (!isfinite(p[i])) {
      char msg[ERRSZ];
      snprintf(msg, sizeof msg, "%s[%zd] = %g is not finite", name, (Py_ssize_t)i, p[i]);
      PyErr_SetString(PyExc_ValueError, msg);
      Py_DECREF(arr);
      return NULL;
    }
  }
  return arr;
}

/* A 1-D float64 C-contiguous copy/view of a real-valued array-like, all values finite. */
PyArrayObject *get_array1d(PyObject *obj, const char *name) {
  return get_array_nd(obj, name, 1);
}

/* out[i] = v[i] for n integer-valued doubles in [lo, hi] (model-spec indices). */
int doubles_to_ints(const double *v, npy_intp n, const char *name, int lo, int hi,
                           int *out) {
  for (npy_intp i = 0; i < n; i++) {
    if (!(v[i] >= lo && v[i] <= hi) || v[i] != floor(v[i])) {
      char msg[ERRSZ];
      snprintf(msg, sizeof msg, "%s[%zd] = %.17g must be an integer in [%d, %d]", name,
               (Py_ssize_t)i, v[i], lo, hi);
      PyErr_SetString(PyExc_ValueError, msg);
      return -1;
    }
    out[i] = (int)v[i];
  }
  return 0;
}

PyArrayObject *new_array1d(npy_intp n) {
  return (PyArrayObject *)PyArray_SimpleNew(1, &n, NPY_DOUBLE);
}

PyObject *map_array2(PyObject *ox, const char *name, map2_fn fn, const void *ctx) {
  PyArrayObject *x = get_array1d(ox, name);
  if (!x) return NULL;
  npy_intp n = PyArray_DIM(x, 0);
  PyArrayObject *a = new_array1d(n), *b = new_array1d(n);
  if (!a || !b) {
    Py_DECREF(x);
    Py_XDECREF(a);
    Py_XDECREF(b);
    return NULL;
  }
  const double *xp = PyArray_DATA(x);
  double *ap = PyArray_DATA(a), *bp = PyArray_DATA(b);
  Py_BEGIN_ALLOW_THREADS for (npy_intp i = 0; i < n; i++) fn(ctx, xp[i], ap + i, bp + i);
  Py_END_ALLOW_THREADS Py_DECREF(x);
  return Py_BuildValue("NN", a, b);
}

/* Fourier ring: a dict {"cos": (a_0..a_K), "sin": (b_1..b_K), "phi": rotation} [m, rad] */
static int parse_fourier_ring(PyObject *obj, co_ring *ring) {
  PyObject *key, *value;
  Py_ssize_t pos = 0;
  while (PyDict_Next(obj, &pos, &key, &value)) {
    const char *k = PyUnicode_Check(key) ? PyUnicode_AsUTF8(key) : NULL;
    if (!k || (strcmp(k, "cos") && strcmp(k, "sin") && strcmp(k, "phi"))) {
      PyErr_Format(PyExc_ValueError,
                   "Fourier ring dict has an unknown key %R (keys: 'cos', 'sin', 'phi')", key);
      return -1;
    }
  }
  PyObject *oc = PyDict_GetItemString(obj, "cos"), *os = PyDict_GetItemString(obj, "sin");
  PyObject *op = PyDict_GetItemString(obj, "phi");
  if (!oc) {
    PyErr_SetString(PyExc_ValueError,
                    "Fourier ring dict needs 'cos': the cosine coefficients (a_0, ..., a_K) [m]");
    return -1;
  }
  double phi = 0.0;
  if (op && parse_finite(op, "ring phi", &phi)) return -1;
  PyArrayObject *ac = get_array1d(oc, "ring cos");
  if (!ac) return -1;
  PyArrayObject *as = os ? get_array1d(os, "ring sin") : NULL;
  if (os && !as) {
    Py_DECREF(ac);
    return -1;
  }
  const npy_intp nc = PyArray_DIM(ac, 0), nsn = as ? PyArray_DIM(as, 0) : 0;
  int st = 0;
  if (nc < 1 || nc > CO_RING_KMAX + 1) {
    PyErr_Format(PyExc_ValueError, "ring cos must have 1 to %d values (a_0, ..., a_K), got %zd",
                 CO_RING_KMAX + 1, (Py_ssize_t)nc);
    st = -1;
  } else if (nsn != nc - 1 && !(nsn == 0 && !as)) {
    PyErr_Format(PyExc_ValueError, "ring sin must have K = %zd values (b_1, ..., b_K), got %zd",
                 (Py_ssize_t)(nc - 1), (Py_ssize_t)nsn);
    st = -1;
  }
  if (!st) {
    double zeros[CO_RING_KMAX] = {0};
    char err[ERRSZ];
    const double *sp = as ? (const double *)PyArray_DATA(as) : zeros;
    if (co_ring_fourier_init(ring, (int)(nc - 1), PyArray_DATA(ac), sp, phi, err, sizeof err)) {
      PyErr_SetString(PyExc_ValueError, err);
      st = -1;
    }
  }
  Py_DECREF(ac);
  Py_XDECREF(as);
  return st;
}

/* ring: a sequence (a, b, n1, n2, phi) (superellipse) or a Fourier-ring dict */
int parse_ring(PyObject *obj, co_ring *ring) {
  memset(ring, 0, sizeof(*ring));
  if (obj && PyDict_Check(obj)) return parse_fourier_ring(obj, ring);
  if (!obj || !PySequence_Check(obj) || PyUnicode_Check(obj) || PySequence_Size(obj) != 5) {
    PyErr_Format(PyExc_TypeError,
                 "ring must be a sequence (a, b, n1, n2, phi) of 5 numbers or a dict {'cos': "
                 "(a_0, ..., a_K), 'sin': (b_1, ..., b_K), 'phi': rotation}, got %R",
                 obj);
    return -1;
  }
  static const char *names[5] = {"ring a", "ring b", "ring n1", "ring n2", "ring phi"};
  double v[5];
  for (int i = 0; i < 5; i++) {
    PyObject *item = PySequence_GetItem(obj, i);
    if (!item) return -1;
    int st = parse_double(item, names[i], &v[i]);
    Py_DECREF(item);
    if (st) return -1;
  }
  ring->a = v[0];
  ring->b = v[1];
  ring->n1 = v[2];
  ring->n2 = v[3];
  ring->phi = v[4];
  char err[ERRSZ];
  if (co_ring_check(ring, err, sizeof err)) {
    PyErr_SetString(PyExc_ValueError, err);
    return -1;
  }
  return 0;
}

int parse_mode(PyObject *obj, co_radius_mode *mode) {
  if (obj == NULL || obj == Py_None) {
    *mode = CO_RADIUS_CHAINLINE;
    return 0;
  }
  if (!PyUnicode_Check(obj)) {
    PyErr_Format(PyExc_TypeError, "mode must be 'paper' or 'chainline', got %R", obj);
    return -1;
  }
  const char *s = PyUnicode_AsUTF8(obj);
  if (!s) return -1;
  if (strcmp(s, "paper") == 0)
    *mode = CO_RADIUS_PAPER;
  else if (strcmp(s, "chainline") == 0)
    *mode = CO_RADIUS_CHAINLINE;
  else {
    PyErr_Format(PyExc_ValueError, "mode must be 'paper' or 'chainline', got %R", obj);
    return -1;
  }
  return 0;
}

int parse_mode_run(PyObject *omode, PyObject *orun, co_radius_mode *mode, double *run) {
  if (parse_mode(omode, mode)) return -1;
  *run = 0.0;
  if (orun && orun != Py_None && parse_finite(orun, "run_angle", run)) return -1;
  return 0;
}

int parse_exc(PyObject *o, double exc[CO_NEXC]) {
  PyArrayObject *a = get_array1d(o, "excitation");
  if (!a) return -1;
  if (PyArray_DIM(a, 0) != CO_NEXC) {
    PyErr_Format(PyExc_ValueError, "excitation must have %d values, got %zd", CO_NEXC,
                 (Py_ssize_t)PyArray_DIM(a, 0));
    Py_DECREF(a);
    return -1;
  }
  memcpy(exc, PyArray_DATA(a), sizeof(double) * CO_NEXC);
  Py_DECREF(a);
  return 0;
}

/* ---------------------------------------------------------------------------------------------
 * Simulation options (CO_SIMOPT_LIST): one reader per `parse` kind, and the conversion of a
 * default or bound to Python
 * ------------------------------------------------------------------------------------------- */
static int get_REAL(PyObject *obj, const char *name, double *out) {
  return parse_double(obj, name, out);
}
static int get_INT(PyObject *obj, const char *name, int *out) { return parse_int(obj, name, out); }
static int get_LONG(PyObject *obj, const char *name, long *out) {
  return parse_long_range(obj, name, LONG_MIN, LONG_MAX, out);
}
static int get_MODE(PyObject *obj, const char *name, co_radius_mode *out) {
  (void)name;
  return parse_mode(obj, out);
}

static PyObject *to_REAL(double v) { return PyFloat_FromDouble(v); }
static PyObject *to_INT(long v) { return PyLong_FromLong(v); }
static PyObject *to_LONG(long v) { return PyLong_FromLong(v); }
static PyObject *to_MODE(long v) {
  return PyUnicode_FromString(v == CO_RADIUS_PAPER ? "paper" : "chainline");
}

int parse_simopts(const py_simopt_args *a, PyObject *orpm, co_simopts *opt) {
  *opt = co_simopts_default();
  if (parse_double(orpm, "cadence_rpm", &opt->cadence_rpm)) return -1;
#define CO_PY_SIMOPT_GET_(name, type, parse, def, lo, hi, bounds, when, kw, doc) \
  if (a->name && a->name != Py_None && get_##parse(a->name, #name, &opt->name)) return -1;
  CO_SIMOPT_LIST(CO_PY_SIMOPT_GET_)
#undef CO_PY_SIMOPT_GET_
  if (a->steady && a->steady != Py_None &&
      !PyArg_ParseTuple(a->steady, "iid;steady must be (cycles_min, cycles_max, cycle_tol)",
                        &opt->cycles_min, &opt->cycles_max, &opt->cycle_tol))
    return -1;
  return 0;
}

/* d[key] = value (stolen); -1 on failure */
static int put(PyObject *d, const char *key, PyObject *value) {
  if (!value) return -1;
  const int st = PyDict_SetItemString(d, key, value);
  Py_DECREF(value);
  return st;
}

int add_simopt_tables(PyObject *module) {
  PyObject *defaults = PyDict_New(), *ranges = PyDict_New(), *docs = PyDict_New();
  int st = (defaults && ranges && docs) ? 0 : -1;
#define CO_PY_SIMOPT_TABLE_(name, type, parse, def, lo, hi, bounds, when, kw, doc)      \
  if (!st) st = put(defaults, #name, to_##parse(def));                                  \
  if (!st) st = put(ranges, #name, Py_BuildValue("NN", to_##parse(lo), to_##parse(hi))); \
  if (!st) st = put(docs, #name, PyUnicode_FromString(doc));
  CO_SIMOPT_LIST(CO_PY_SIMOPT_TABLE_)
#undef CO_PY_SIMOPT_TABLE_
  if (!st && PyModule_AddObject(module, "SIMOPT_DEFAULTS", defaults) == 0) {
    defaults = NULL;
    if (PyModule_AddObject(module, "SIMOPT_RANGES", ranges) == 0) {
      ranges = NULL;
      if (PyModule_AddObject(module, "SIMOPT_DOCS", docs) == 0) return 0;
    }
  }
  Py_XDECREF(defaults);
  Py_XDECREF(ranges);
  Py_XDECREF(docs);
  return -1;
}
