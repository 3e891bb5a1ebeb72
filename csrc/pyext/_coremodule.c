/*
 * _coremodule.c - chainopt._core, the CPython extension over the chainopt C core.
 *
 * The only file that includes Python.h and numpy.  It converts and checks arguments (every
 * message names the argument and its value), releases the GIL around the C work, and returns
 * fresh numpy arrays.  All convenience lives in the Python package.
 */
#define PY_SSIZE_T_CLEAN
#define _POSIX_C_SOURCE 199309L
#include <Python.h>
#include <numpy/arrayobject.h>

#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "chainopt/chainopt.h"
#include "chainopt/co_model.h"

#define ERRSZ 512

/* ---------------------------------------------------------------------------------------------
 * Argument helpers
 * ------------------------------------------------------------------------------------------- */
static int parse_double(PyObject *obj, const char *name, double *out) {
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

static int parse_finite(PyObject *obj, const char *name, double *out) {
  if (parse_double(obj, name, out)) return -1;
  if (!isfinite(*out)) {
    PyErr_Format(PyExc_ValueError, "%s must be finite, got %R", name, obj);
    return -1;
  }
  return 0;
}

/* An integer (Python int, numpy integer or any object with __index__; not bool or float)
 * in [lo, hi]; out of range is a ValueError naming the argument. */
static int parse_long_range(PyObject *obj, const char *name, long lo, long hi, long *out) {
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

static int parse_int(PyObject *obj, const char *name, int *out) {
  long v;
  if (parse_long_range(obj, name, -2147483647L, 2147483647L, &v)) return -1;
  *out = (int)v;
  return 0;
}

/* optional arguments: NULL (not given) or None keeps the default */
static int opt_int(PyObject *obj, const char *name, int *out) {
  return (obj && obj != Py_None) ? parse_int(obj, name, out) : 0;
}
static int opt_double(PyObject *obj, const char *name, double *out) {
  return (obj && obj != Py_None) ? parse_double(obj, name, out) : 0;
}
static int opt_long(PyObject *obj, const char *name, long *out) {
  return (obj && obj != Py_None) ? parse_long_range(obj, name, LONG_MIN, LONG_MAX, out) : 0;
}

/* A float64 C-contiguous copy/view of a real-valued array-like with ndim dimensions, all
 * values finite (bool, complex, object, string and date dtypes are rejected). */
static PyArrayObject *get_array_nd(PyObject *obj, const char *name, int ndim) {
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
static PyArrayObject *get_array1d(PyObject *obj, const char *name) {
  return get_array_nd(obj, name, 1);
}

/* out[i] = v[i] for n integer-valued doubles in [lo, hi] (model-spec indices). */
static int doubles_to_ints(const double *v, npy_intp n, const char *name, int lo, int hi,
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

static PyArrayObject *new_array1d(npy_intp n) {
  return (PyArrayObject *)PyArray_SimpleNew(1, &n, NPY_DOUBLE);
}

/* Apply fn(ctx, x[i], &a[i], &b[i]) over a 1-D real array (GIL released); returns (a, b). */
typedef void (*map2_fn)(const void *ctx, double x, double *a, double *b);

static PyObject *map_array2(PyObject *ox, const char *name, map2_fn fn, const void *ctx) {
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
static int parse_ring(PyObject *obj, co_ring *ring) {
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

static int parse_mode(PyObject *obj, co_radius_mode *mode) {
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

/* ---------------------------------------------------------------------------------------------
 * Ring functions
 * ------------------------------------------------------------------------------------------- */
static PyObject *py_sundials_version(PyObject *self, PyObject *args) {
  (void)self;
  (void)args;
  return PyUnicode_FromString(co_sundials_version());
}

static PyObject *py_ring_check(PyObject *self, PyObject *arg) {
  (void)self;
  co_ring ring;
  if (parse_ring(arg, &ring)) return NULL;
  Py_RETURN_NONE;
}

static PyObject *py_ring_concavity(PyObject *self, PyObject *args) {
  (void)self;
  PyObject *o1, *o2;
  double n1, n2;
  if (!PyArg_ParseTuple(args, "OO", &o1, &o2)) return NULL;
  if (parse_double(o1, "n1", &n1) || parse_double(o2, "n2", &n2)) return NULL;
  if (isnan(n1) || isnan(n2)) {
    PyErr_Format(PyExc_ValueError, "exponents must not be NaN, got n1 = %R, n2 = %R", o1, o2);
    return NULL;
  }
  return PyFloat_FromDouble(co_ring_concavity(n1, n2));
}

static PyObject *py_ring_perimeter(PyObject *self, PyObject *arg) {
  (void)self;
  co_ring ring;
  if (parse_ring(arg, &ring)) return NULL;
  double p;
  Py_BEGIN_ALLOW_THREADS p = co_ring_perimeter(&ring);
  Py_END_ALLOW_THREADS return PyFloat_FromDouble(p);
}

static PyObject *py_ring_normalize(PyObject *self, PyObject *args) {
  (void)self;
  PyObject *oring, *operim;
  co_ring ring;
  double perim;
  if (!PyArg_ParseTuple(args, "OO", &oring, &operim)) return NULL;
  if (parse_ring(oring, &ring) || parse_double(operim, "perimeter", &perim)) return NULL;
  char err[ERRSZ];
  int st;
  Py_BEGIN_ALLOW_THREADS st = co_ring_normalize(&ring, perim, err, sizeof err);
  Py_END_ALLOW_THREADS if (st) {
    PyErr_SetString(PyExc_ValueError, err);
    return NULL;
  }
  if (ring.kind == CO_RING_FOURIER) {
    npy_intp nc = ring.nharm + 1, ns = ring.nharm;
    PyArrayObject *c = new_array1d(nc), *sn = new_array1d(ns);
    if (!c || !sn) {
      Py_XDECREF(c);
      Py_XDECREF(sn);
      return NULL;
    }
    memcpy(PyArray_DATA(c), ring.fc, sizeof(double) * (size_t)nc);
    if (ns) memcpy(PyArray_DATA(sn), ring.fs + 1, sizeof(double) * (size_t)ns);
    return Py_BuildValue("{s:N,s:N,s:d}", "cos", c, "sin", sn, "phi", ring.phi);
  }
  return Py_BuildValue("dd", ring.a, ring.b);
}

/* (ring, t) -> (p (n,2), dp (n,2)) */
static PyObject *py_ring_points(PyObject *self, PyObject *args) {
  (void)self;
  PyObject *oring, *ot;
  co_ring ring;
  if (!PyArg_ParseTuple(args, "OO", &oring, &ot)) return NULL;
  if (parse_ring(oring, &ring)) return NULL;
  PyArrayObject *t = get_array1d(ot, "t");
  if (!t) return NULL;
  npy_intp n = PyArray_DIM(t, 0), dims[2] = {n, 2};
  PyArrayObject *p = (PyArrayObject *)PyArray_SimpleNew(2, dims, NPY_DOUBLE);
  PyArrayObject *dp = (PyArrayObject *)PyArray_SimpleNew(2, dims, NPY_DOUBLE);
  if (!p || !dp) {
    Py_DECREF(t);
    Py_XDECREF(p);
    Py_XDECREF(dp);
    return NULL;
  }
  const double *tp = PyArray_DATA(t);
  double *pp = PyArray_DATA(p), *dpp = PyArray_DATA(dp);
  Py_BEGIN_ALLOW_THREADS for (npy_intp i = 0; i < n; i++)
      co_ring_point(&ring, tp[i], pp + 2 * i, dpp + 2 * i);
  Py_END_ALLOW_THREADS Py_DECREF(t);
  return Py_BuildValue("NN", p, dp);
}

/* (ring, psi) -> (h, dh) */
static void support_fn(const void *ctx, double psi, double *h, double *dh) {
  co_ring_support((const co_ring *)ctx, psi, h, dh);
}

static PyObject *py_ring_support(PyObject *self, PyObject *args) {
  (void)self;
  PyObject *oring, *opsi;
  co_ring ring;
  if (!PyArg_ParseTuple(args, "OO", &oring, &opsi)) return NULL;
  if (parse_ring(oring, &ring)) return NULL;
  return map_array2(opsi, "psi", support_fn, &ring);
}

static int parse_mode_run(PyObject *omode, PyObject *orun, co_radius_mode *mode, double *run) {
  if (parse_mode(omode, mode)) return -1;
  *run = 0.0;
  if (orun && orun != Py_None && parse_finite(orun, "run_angle", run)) return -1;
  return 0;
}

/* ring_fourier_min(ring) -> (h_min, psi_h, rho_min, psi_rho): smallest support value and radius of
 * curvature of a Fourier ring and the ring-frame directions where they occur */
static PyObject *py_ring_fourier_min(PyObject *self, PyObject *arg) {
  (void)self;
  co_ring ring;
  if (parse_ring(arg, &ring)) return NULL;
  if (ring.kind != CO_RING_FOURIER) {
    PyErr_SetString(PyExc_ValueError, "ring_fourier_min needs a Fourier ring (a dict)");
    return NULL;
  }
  double ph, pr, h, r;
  Py_BEGIN_ALLOW_THREADS h = co_ring_fourier_min(&ring, 0, &ph);
  r = co_ring_fourier_min(&ring, 1, &pr);
  Py_END_ALLOW_THREADS return Py_BuildValue("dddd", h, ph, r, pr);
}

/* ring_radius(ring, theta, mode='chainline', run_angle=0.0) -> (r, dr) */
typedef struct {
  co_ring ring;
  co_radius_mode mode;
  double run;
} radius_ctx;

static void radius_fn(const void *ctx, double th, double *r, double *dr) {
  const radius_ctx *c = (const radius_ctx *)ctx;
  co_ring_radius(&c->ring, c->mode, c->run, th, r, dr);
}

static PyObject *py_ring_radius(PyObject *self, PyObject *args, PyObject *kw) {
  (void)self;
  static char *kwlist[] = {"ring", "theta", "mode", "run_angle", NULL};
  PyObject *oring, *oth, *omode = NULL, *orun = NULL;
  radius_ctx c;
  if (!PyArg_ParseTupleAndKeywords(args, kw, "OO|OO", kwlist, &oring, &oth, &omode, &orun))
    return NULL;
  if (parse_ring(oring, &c.ring) || parse_mode_run(omode, orun, &c.mode, &c.run)) return NULL;
  return map_array2(oth, "theta", radius_fn, &c);
}

static PyObject *py_ring_describe(PyObject *self, PyObject *args, PyObject *kw) {
  (void)self;
  static char *kwlist[] = {"ring", "mode", "run_angle", NULL};
  PyObject *oring, *omode = NULL, *orun = NULL;
  co_ring ring;
  co_radius_mode mode;
  double run;
  if (!PyArg_ParseTupleAndKeywords(args, kw, "O|OO", kwlist, &oring, &omode, &orun)) return NULL;
  if (parse_ring(oring, &ring) || parse_mode_run(omode, orun, &mode, &run)) return NULL;
  co_ring_desc d;
  char err[ERRSZ];
  int st;
  Py_BEGIN_ALLOW_THREADS st = co_ring_describe(&ring, mode, run, &d, err, sizeof err);
  Py_END_ALLOW_THREADS if (st) {
    PyErr_SetString(PyExc_ValueError, err);
    return NULL;
  }
  return Py_BuildValue("{s:d,s:d,s:d,s:d,s:d,s:d,s:d,s:d,s:d,s:d}", "perimeter", d.perimeter,
                       "width_max", d.width_max, "width_min", d.width_min, "ratio", d.ratio,
                       "width_max_dir", d.width_max_dir, "r_max", d.r_max, "r_min", d.r_min,
                       "theta_rmax", d.theta_rmax, "theta_rmin", d.theta_rmin, "r_mean", d.r_mean);
}

/* ---------------------------------------------------------------------------------------------
 * Crank motion
 * ------------------------------------------------------------------------------------------- */
typedef struct {
  co_ring ring;
  co_radius_mode mode;
  double run, rpm, theta0;
  int nodes;
} crank_args;

static co_crank *make_crank(PyObject *oring, PyObject *orpm, PyObject *omode, PyObject *orun,
                            PyObject *onodes, PyObject *otheta0) {
  crank_args a;
  a.nodes = CO_CRANK_NDEFAULT;
  a.theta0 = 0.0;
  if (parse_ring(oring, &a.ring) || parse_double(orpm, "cadence_rpm", &a.rpm) ||
      parse_mode_run(omode, orun, &a.mode, &a.run))
    return NULL;
  if (opt_int(onodes, "nodes", &a.nodes) || opt_double(otheta0, "theta0", &a.theta0))
    return NULL;
  co_crank *c = (co_crank *)PyMem_RawMalloc(sizeof(co_crank));
  if (!c) {
    PyErr_NoMemory();
    return NULL;
  }
  char err[ERRSZ];
  int st;
  Py_BEGIN_ALLOW_THREADS st = co_crank_init(c, &a.ring, a.mode, a.run, a.rpm, a.nodes, a.theta0,
                                            err, sizeof err);
  Py_END_ALLOW_THREADS if (st) {
    PyMem_RawFree(c);
    PyErr_SetString(PyExc_ValueError, err);
    return NULL;
  }
  return c;
}

static char *crank_kwlist[] = {"ring", "cadence_rpm", "x", "mode", "run_angle", "nodes", "theta0",
                               NULL};

/* crank_info(ring, cadence_rpm, mode=, run_angle=, nodes=, theta0=) -> dict */
static PyObject *py_crank_info(PyObject *self, PyObject *args, PyObject *kw) {
  (void)self;
  static char *kwlist[] = {"ring", "cadence_rpm", "mode", "run_angle", "nodes", "theta0", NULL};
  PyObject *oring, *orpm, *omode = NULL, *orun = NULL, *onodes = NULL, *oth0 = NULL;
  if (!PyArg_ParseTupleAndKeywords(args, kw, "OO|OOOO", kwlist, &oring, &orpm, &omode, &orun,
                                   &onodes, &oth0))
    return NULL;
  co_crank *c = make_crank(oring, orpm, omode, orun, onodes, oth0);
  if (!c) return NULL;
  PyObject *res = Py_BuildValue("{s:d,s:d,s:d,s:d,s:i}", "period", c->period, "omega_c",
                                c->omega_c, "r_c", c->r_c, "chain_speed", c->chain_speed, "nodes",
                                c->n);
  PyMem_RawFree(c);
  return res;
}

/* crank_time(ring, cadence_rpm, theta, ...) -> t */
static PyObject *py_crank_time(PyObject *self, PyObject *args, PyObject *kw) {
  (void)self;
  PyObject *oring, *orpm, *ox, *omode = NULL, *orun = NULL, *onodes = NULL, *oth0 = NULL;
  if (!PyArg_ParseTupleAndKeywords(args, kw, "OOO|OOOO", crank_kwlist, &oring, &orpm, &ox, &omode,
                                   &orun, &onodes, &oth0))
    return NULL;
  PyArrayObject *th = get_array1d(ox, "theta");
  if (!th) return NULL;
  co_crank *c = make_crank(oring, orpm, omode, orun, onodes, oth0);
  if (!c) {
    Py_DECREF(th);
    return NULL;
  }
  npy_intp n = PyArray_DIM(th, 0);
  PyArrayObject *t = new_array1d(n);
  if (t) {
    const double *thp = PyArray_DATA(th);
    double *tp = PyArray_DATA(t);
    Py_BEGIN_ALLOW_THREADS for (npy_intp i = 0; i < n; i++) tp[i] = co_crank_time_at(c, thp[i]);
    Py_END_ALLOW_THREADS
  }
  PyMem_RawFree(c);
  Py_DECREF(th);
  return (PyObject *)t;
}

/* crank_motion(ring, cadence_rpm, t, ...) -> (theta, omega, alpha) */
static PyObject *py_crank_motion(PyObject *self, PyObject *args, PyObject *kw) {
  (void)self;
  PyObject *oring, *orpm, *ox, *omode = NULL, *orun = NULL, *onodes = NULL, *oth0 = NULL;
  if (!PyArg_ParseTupleAndKeywords(args, kw, "OOO|OOOO", crank_kwlist, &oring, &orpm, &ox, &omode,
                                   &orun, &onodes, &oth0))
    return NULL;
  PyArrayObject *t = get_array1d(ox, "t");
  if (!t) return NULL;
  co_crank *c = make_crank(oring, orpm, omode, orun, onodes, oth0);
  if (!c) {
    Py_DECREF(t);
    return NULL;
  }
  npy_intp n = PyArray_DIM(t, 0);
  PyArrayObject *th = new_array1d(n), *w = new_array1d(n), *al = new_array1d(n);
  if (!th || !w || !al) {
    PyMem_RawFree(c);
    Py_DECREF(t);
    Py_XDECREF(th);
    Py_XDECREF(w);
    Py_XDECREF(al);
    return NULL;
  }
  const double *tp = PyArray_DATA(t);
  double *thp = PyArray_DATA(th), *wp = PyArray_DATA(w), *ap = PyArray_DATA(al);
  Py_BEGIN_ALLOW_THREADS for (npy_intp i = 0; i < n; i++)
      co_crank_at_time(c, tp[i], thp + i, wp + i, ap + i);
  Py_END_ALLOW_THREADS PyMem_RawFree(c);
  Py_DECREF(t);
  return Py_BuildValue("NNN", th, w, al);
}

/* ---------------------------------------------------------------------------------------------
 * Model: a co_model filled from a dict built by chainopt.rider (read-only once built)
 * ------------------------------------------------------------------------------------------- */
typedef struct {
  PyObject_HEAD co_model *m;
} ModelObject;

static void Model_dealloc(ModelObject *self) {
  PyMem_RawFree(self->m);
  Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyObject *dict_item(PyObject *d, const char *key) {
  PyObject *v = PyDict_GetItemString(d, key); /* borrowed */
  if (!v) PyErr_Format(PyExc_KeyError, "model spec is missing '%s'", key);
  return v;
}

static int spec_double(PyObject *d, const char *key, double *out) {
  PyObject *v = dict_item(d, key);
  if (!v) return -1;
  return parse_finite(v, key, out);
}

static int spec_int(PyObject *d, const char *key, int *out) {
  PyObject *v = dict_item(d, key);
  if (!v) return -1;
  return parse_int(v, key, out);
}

/* exactly n finite doubles from a sequence/array */
static int spec_vec(PyObject *d, const char *key, int n, double *out) {
  PyObject *v = dict_item(d, key);
  if (!v) return -1;
  PyArrayObject *a = get_array1d(v, key);
  if (!a) return -1;
  if (PyArray_DIM(a, 0) != n) {
    PyErr_Format(PyExc_ValueError, "%s must have %d values, got %zd", key, n,
                 (Py_ssize_t)PyArray_DIM(a, 0));
    Py_DECREF(a);
    return -1;
  }
  memcpy(out, PyArray_DATA(a), sizeof(double) * (size_t)n);
  Py_DECREF(a);
  return 0;
}

static int fill_point(PyObject *pd, co_pathpt *pt) {
  if (!PyDict_Check(pd)) {
    PyErr_SetString(PyExc_TypeError, "path points must be dicts");
    return -1;
  }
  double spl[3];
  if (spec_int(pd, "body", &pt->body) || spec_int(pd, "kind", &pt->kind) ||
      spec_vec(pd, "pos", 3, pt->pos) || spec_int(pd, "coord", &pt->coord) ||
      spec_double(pd, "lo", &pt->lo) || spec_double(pd, "hi", &pt->hi) ||
      spec_double(pd, "clamp_lo", &pt->clamp_lo) || spec_double(pd, "clamp_hi", &pt->clamp_hi) ||
      spec_vec(pd, "spl", 3, spl) || doubles_to_ints(spl, 3, "spl", -1, CO_MAX_SPL - 1, pt->spl))
    return -1;
  if (pt->body < 0 || pt->body > 3 || pt->kind < 0 || pt->kind > 2 || pt->coord < 0 ||
      pt->coord > 2) {
    PyErr_Format(PyExc_ValueError, "path point body %d / kind %d / coord %d out of range",
                 pt->body, pt->kind, pt->coord);
    return -1;
  }
  return 0;
}

static int fill_model(PyObject *d, co_model *m) {
  double com[6], knee[2];
  memset(m, 0, sizeof(*m));
  if (spec_vec(d, "mass", 3, m->mass) || spec_vec(d, "com", 6, com) ||
      spec_vec(d, "izz", 3, m->izz) || spec_vec(d, "hip", 3, m->hip) ||
      spec_int(d, "knee_tx", &m->knee_tx) || spec_int(d, "knee_ty", &m->knee_ty) ||
      spec_vec(d, "ankle_in_tibia", 2, m->ankle_in_tibia) ||
      spec_vec(d, "calcn_in_talus", 3, m->calcn_in_talus) ||
      spec_vec(d, "spindle_in_calcn", 2, m->spindle_in_calcn) ||
      spec_vec(d, "knee_range", 2, knee) || spec_vec(d, "hip_world", 2, m->hip_world) ||
      spec_double(d, "pelvis_tilt", &m->pelvis_tilt) ||
      spec_double(d, "crank_length", &m->crank_length) ||
      spec_double(d, "gravity", &m->gravity) || spec_double(d, "tau_act", &m->tau_act) ||
      spec_double(d, "tau_deact", &m->tau_deact) ||
      spec_double(d, "tendon_strain", &m->tendon_strain) ||
      spec_double(d, "fiber_damping", &m->fiber_damping) || spec_double(d, "vmax", &m->vmax) ||
      spec_double(d, "pennation_max", &m->pennation_max) ||
      spec_double(d, "lm_min", &m->lm_min) || spec_double(d, "cond_width", &m->cond_width) || spec_int(d, "passive_model", &m->passive_model) ||
      spec_double(d, "joint_damping", &m->joint_damping) ||
      spec_int(d, "muscles_on", &m->muscles_on) || spec_int(d, "passive_on", &m->passive_on) ||
      spec_double(d, "pedal_angle0", &m->pedal_angle0) ||
      spec_double(d, "pedal_rate0", &m->pedal_rate0))
    return -1;
  for (int i = 0; i < 3; i++) {
    m->com[i][0] = com[2 * i];
    m->com[i][1] = com[2 * i + 1];
  }
  m->knee_lo = knee[0];
  m->knee_hi = knee[1];
  char err[ERRSZ];
  /* splines: list of (x, y) */
  PyObject *spls = dict_item(d, "splines");
  if (!spls) return -1;
  if (!PyList_Check(spls) || PyList_GET_SIZE(spls) > CO_MAX_SPL) {
    PyErr_Format(PyExc_ValueError, "splines must be a list of at most %d (x, y) pairs", CO_MAX_SPL);
    return -1;
  }
  m->nspl = (int)PyList_GET_SIZE(spls);
  for (int i = 0; i < m->nspl; i++) {
    PyObject *pair = PyList_GET_ITEM(spls, i);
    if (!PyTuple_Check(pair) || PyTuple_GET_SIZE(pair) != 2) {
      PyErr_Format(PyExc_TypeError, "splines[%d] must be a tuple (x, y)", i);
      return -1;
    }
    PyArrayObject *x = get_array1d(PyTuple_GET_ITEM(pair, 0), "spline x");
    PyArrayObject *y = x ? get_array1d(PyTuple_GET_ITEM(pair, 1), "spline y") : NULL;
    if (!x || !y) {
      Py_XDECREF(x);
      return -1;
    }
    int st = CO_ERR_MODEL;
    if (PyArray_DIM(x, 0) == PyArray_DIM(y, 0))
      st = co_spline_init(&m->spl[i], (int)PyArray_DIM(x, 0), PyArray_DATA(x), PyArray_DATA(y),
                          err, sizeof err);
    else
      snprintf(err, sizeof err, "x and y lengths differ");
    Py_DECREF(x);
    Py_DECREF(y);
    if (st) {
      PyErr_Format(PyExc_ValueError, "splines[%d]: %s", i, err);
      return -1;
    }
  }
  /* paths */
  PyObject *paths = dict_item(d, "paths");
  if (!paths) return -1;
  if (!PyList_Check(paths) || PyList_GET_SIZE(paths) > CO_MAX_PATH) {
    PyErr_Format(PyExc_ValueError, "paths must be a list of at most %d dicts", CO_MAX_PATH);
    return -1;
  }
  m->npath = (int)PyList_GET_SIZE(paths);
  for (int i = 0; i < m->npath; i++) {
    PyObject *pd = PyList_GET_ITEM(paths, i);
    co_path *pa = &m->path[i];
    PyObject *pts = PyDict_Check(pd) ? dict_item(pd, "points") : NULL;
    if (!pts || !PyList_Check(pts) || PyList_GET_SIZE(pts) < 2 ||
        PyList_GET_SIZE(pts) > CO_MAX_PTS) {
      if (!PyErr_Occurred())
        PyErr_Format(PyExc_ValueError, "paths[%d] needs a list of 2..%d points", i, CO_MAX_PTS);
      return -1;
    }
    pa->npts = (int)PyList_GET_SIZE(pts);
    for (int j = 0; j < pa->npts; j++)
      if (fill_point(PyList_GET_ITEM(pts, j), &pa->pt[j])) return -1;
    PyObject *w = dict_item(pd, "wrap");
    if (!w) return -1;
    if (w != Py_None) {
      double wv[4];
      PyArrayObject *wa = get_array1d(w, "wrap");
      if (!wa) return -1;
      if (PyArray_DIM(wa, 0) != 4) {
        Py_DECREF(wa);
        PyErr_Format(PyExc_ValueError, "paths[%d] wrap must be (cx, cy, radius, side)", i);
        return -1;
      }
      memcpy(wv, PyArray_DATA(wa), sizeof wv);
      Py_DECREF(wa);
      pa->wrap = 1;
      pa->wrap_c[0] = wv[0];
      pa->wrap_c[1] = wv[1];
      pa->wrap_r = wv[2];
      pa->wrap_side = wv[3] > 0 ? 1 : -1;
    }
    for (int j = 0; j < pa->npts; j++)
      for (int k = 0; k < 3; k++)
        if (pa->pt[j].spl[k] >= m->nspl) {
          PyErr_Format(PyExc_ValueError, "paths[%d] point %d: spline index %d out of range", i, j,
                       pa->pt[j].spl[k]);
          return -1;
        }
  }
  /* actuators */
  PyObject *acts = dict_item(d, "actuators");
  if (!acts) return -1;
  if (!PyList_Check(acts) || PyList_GET_SIZE(acts) < 1 || PyList_GET_SIZE(acts) > CO_MAX_ACT) {
    PyErr_Format(PyExc_ValueError, "actuators must be a list of 1..%d dicts", CO_MAX_ACT);
    return -1;
  }
  m->nact = (int)PyList_GET_SIZE(acts);
  for (int i = 0; i < m->nact; i++) {
    PyObject *ad = PyList_GET_ITEM(acts, i);
    co_actuator *a = &m->act[i];
    if (!PyDict_Check(ad)) {
      PyErr_Format(PyExc_TypeError, "actuators[%d] must be a dict", i);
      return -1;
    }
    PyObject *mem = dict_item(ad, "members");
    if (!mem) return -1;
    PyArrayObject *ma = get_array1d(mem, "members");
    if (!ma) return -1;
    a->nmem = (int)PyArray_DIM(ma, 0);
    if (a->nmem < 1 || a->nmem > CO_MAX_MEMBERS) {
      Py_DECREF(ma);
      PyErr_Format(PyExc_ValueError, "actuators[%d] must have 1..%d members", i, CO_MAX_MEMBERS);
      return -1;
    }
    const int bad = doubles_to_ints((const double *)PyArray_DATA(ma), a->nmem, "members", 0,
                                    CO_MAX_PATH - 1, a->mem);
    Py_DECREF(ma);
    if (bad) return -1;
    if (spec_vec(ad, "weights", a->nmem, a->w) || spec_double(ad, "f0", &a->f0) ||
        spec_double(ad, "lopt", &a->lopt) || spec_double(ad, "lts", &a->lts) ||
        spec_double(ad, "alpha0", &a->alpha0) || spec_int(ad, "group", &a->group))
      return -1;
  }
  if (co_model_check(m, err, sizeof err)) {
    PyErr_SetString(PyExc_ValueError, err);
    return -1;
  }
  return 0;
}

static PyObject *Model_new(PyTypeObject *type, PyObject *args, PyObject *kw) {
  PyObject *spec;
  static char *kwlist[] = {"spec", NULL};
  if (!PyArg_ParseTupleAndKeywords(args, kw, "O!", kwlist, &PyDict_Type, &spec)) return NULL;
  ModelObject *self = (ModelObject *)type->tp_alloc(type, 0);
  if (!self) return NULL;
  self->m = (co_model *)PyMem_RawMalloc(sizeof(co_model));
  if (!self->m) {
    Py_DECREF(self);
    return PyErr_NoMemory();
  }
  if (fill_model(spec, self->m)) {
    Py_DECREF(self);
    return NULL;
  }
  return (PyObject *)self;
}

static PyTypeObject ModelType; /* forward */

static int parse_q(PyObject *o, double q[3]) {
  PyArrayObject *a = get_array1d(o, "q");
  if (!a) return -1;
  if (PyArray_DIM(a, 0) != 3) {
    PyErr_Format(PyExc_ValueError, "q must have 3 values (hip, knee, ankle), got %zd",
                 (Py_ssize_t)PyArray_DIM(a, 0));
    Py_DECREF(a);
    return -1;
  }
  memcpy(q, PyArray_DATA(a), 3 * sizeof(double));
  Py_DECREF(a);
  return 0;
}

/* Model.path_length(p, q) -> (L, arm[3]) ; Model.actuator_length(k, q) -> (L, arm[3]) */
static PyObject *length_common(ModelObject *self, PyObject *args, int actuator) {
  PyObject *oi, *oq;
  int idx;
  double q[3], arm[3];
  if (!PyArg_ParseTuple(args, "OO", &oi, &oq)) return NULL;
  if (parse_int(oi, actuator ? "actuator" : "path", &idx) || parse_q(oq, q)) return NULL;
  const int n = actuator ? self->m->nact : self->m->npath;
  if (idx < 0 || idx >= n) {
    PyErr_Format(PyExc_IndexError, "%s index %d out of range [0, %d)",
                 actuator ? "actuator" : "path", idx, n);
    return NULL;
  }
  const double L = actuator ? co_actuator_length(self->m, idx, q, arm)
                            : co_path_length(self->m, idx, q, arm);
  return Py_BuildValue("d(ddd)", L, arm[0], arm[1], arm[2]);
}
static PyObject *Model_path_length(ModelObject *self, PyObject *args) {
  return length_common(self, args, 0);
}
static PyObject *Model_actuator_length(ModelObject *self, PyObject *args) {
  return length_common(self, args, 1);
}

/* Model.kinematics(theta, omega, beta, beta_d) -> (q, qd) or None outside the domain */
static PyObject *Model_kinematics(ModelObject *self, PyObject *args) {
  PyObject *o[4];
  double v[4], q[3], qd[3];
  static const char *names[4] = {"theta", "omega", "beta", "beta_d"};
  if (!PyArg_ParseTuple(args, "OOOO", &o[0], &o[1], &o[2], &o[3])) return NULL;
  for (int i = 0; i < 4; i++)
    if (parse_finite(o[i], names[i], &v[i])) return NULL;
  if (co_leg_kinematics(self->m, v[0], v[1], v[2], v[3], q, qd)) Py_RETURN_NONE;
  return Py_BuildValue("(ddd)(ddd)", q[0], q[1], q[2], qd[0], qd[1], qd[2]);
}

/* Model.equilibrium(k, a, lmt) -> normalized fiber length */
static PyObject *Model_equilibrium(ModelObject *self, PyObject *args) {
  PyObject *ok, *oa, *ol;
  int k;
  double a, l;
  if (!PyArg_ParseTuple(args, "OOO", &ok, &oa, &ol)) return NULL;
  if (parse_int(ok, "actuator", &k) || parse_finite(oa, "a", &a) || parse_finite(ol, "lmt", &l))
    return NULL;
  if (k < 0 || k >= self->m->nact) {
    PyErr_Format(PyExc_IndexError, "actuator index %d out of range", k);
    return NULL;
  }
  return PyFloat_FromDouble(co_muscle_equilibrium(self->m, k, a, l));
}

/* Model.muscle_force(k, a, lm, lmt) -> (tendon force [N], normalized fiber velocity) */
static PyObject *Model_muscle_force(ModelObject *self, PyObject *args) {
  PyObject *ok, *oa, *olm, *ol;
  int k;
  double a, lm, l, ft, v;
  if (!PyArg_ParseTuple(args, "OOOO", &ok, &oa, &olm, &ol)) return NULL;
  if (parse_int(ok, "actuator", &k) || parse_finite(oa, "a", &a) || parse_finite(olm, "lm", &lm) ||
      parse_finite(ol, "lmt", &l))
    return NULL;
  if (k < 0 || k >= self->m->nact) {
    PyErr_Format(PyExc_IndexError, "actuator index %d out of range", k);
    return NULL;
  }
  co_muscle_force(self->m, k, a, lm, l, &ft, &v);
  return Py_BuildValue("dd", ft, v);
}

static int parse_exc(PyObject *o, double exc[CO_NEXC]) {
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

/* Model.leg_eval(theta, omega, alpha, phase, exc, y) -> (ydot, outputs dict) or None */
static PyObject *Model_leg_eval(ModelObject *self, PyObject *args) {
  PyObject *o[4], *oexc, *oy;
  double v[4], exc[CO_NEXC];
  static const char *names[4] = {"theta", "omega", "alpha", "phase"};
  if (!PyArg_ParseTuple(args, "OOOOOO", &o[0], &o[1], &o[2], &o[3], &oexc, &oy)) return NULL;
  for (int i = 0; i < 4; i++)
    if (parse_finite(o[i], names[i], &v[i])) return NULL;
  if (parse_exc(oexc, exc)) return NULL;
  PyArrayObject *y = get_array1d(oy, "y");
  if (!y) return NULL;
  const int ny = CO_LEG_NY(self->m->nact), na = self->m->nact;
  if (PyArray_DIM(y, 0) != ny) {
    PyErr_Format(PyExc_ValueError, "y must have %d values, got %zd", ny,
                 (Py_ssize_t)PyArray_DIM(y, 0));
    Py_DECREF(y);
    return NULL;
  }
  co_legin in = {v[0], v[1], v[2], v[3], exc};
  co_legout *out = (co_legout *)PyMem_RawMalloc(sizeof(co_legout));
  PyArrayObject *yd = new_array1d(ny);
  if (!out || !yd) {
    PyMem_RawFree(out);
    Py_XDECREF(yd);
    Py_DECREF(y);
    return PyErr_NoMemory();
  }
  const int st = co_leg_eval(self->m, &in, PyArray_DATA(y), PyArray_DATA(yd), out);
  Py_DECREF(y);
  if (st) {
    PyMem_RawFree(out);
    Py_DECREF(yd);
    Py_RETURN_NONE;
  }
  npy_intp d2[2] = {na, 3};
  PyArrayObject *arm = (PyArrayObject *)PyArray_SimpleNew(2, d2, NPY_DOUBLE);
  PyArrayObject *ft = new_array1d(na), *lmt = new_array1d(na), *vmt = new_array1d(na),
                *pmt = new_array1d(na), *u = new_array1d(na), *vm = new_array1d(na),
                *dft = new_array1d(na), *dda = new_array1d(na), *ddl = new_array1d(na);
  PyObject *res = NULL;
  if (arm && ft && lmt && vmt && pmt && u && vm && dft && dda && ddl) {
    for (int i = 0; i < na; i++) {
      for (int j = 0; j < 3; j++) ((double *)PyArray_DATA(arm))[3 * i + j] = out->arm[i][j];
      ((double *)PyArray_DATA(ft))[i] = out->ft[i];
      ((double *)PyArray_DATA(lmt))[i] = out->lmt[i];
      ((double *)PyArray_DATA(vmt))[i] = out->vmt[i];
      ((double *)PyArray_DATA(pmt))[i] = out->pmt[i];
      ((double *)PyArray_DATA(u))[i] = out->u[i];
      ((double *)PyArray_DATA(vm))[i] = out->vm[i];
      ((double *)PyArray_DATA(dft))[i] = out->dft_dlm[i];
      ((double *)PyArray_DATA(dda))[i] = out->dlmd_da[i];
      ((double *)PyArray_DATA(ddl))[i] = out->dlmd_dlm[i];
    }
    res = Py_BuildValue(
        "N{s:(ddd),s:(ddd),s:(ddd),s:(ddd),s:(dd),s:d,s:d,s:d,s:(ddd),s:(ddd),s:d,s:d,s:O,s:O,"
        "s:O,s:O,s:O,s:O,s:O,s:O,s:O,s:O}",
        yd, "q", out->q[0], out->q[1], out->q[2], "qd", out->qd[0], out->qd[1], out->qd[2], "qdd",
        out->qdd[0], out->qdd[1], out->qdd[2], "g", out->g[0], out->g[1], out->g[2],
        "pedal_force", out->pedal_force[0], out->pedal_force[1], "crank_power", out->crank_power,
        "crank_torque", out->crank_torque, "energy", out->energy, "passive", out->passive[0],
        out->passive[1], out->passive[2], "mus_moment", out->mus_moment[0], out->mus_moment[1],
        out->mus_moment[2], "beta_dd", out->beta_dd, "meff", out->meff, "arm", arm, "ft", ft,
        "lmt", lmt, "vmt", vmt, "pmt", pmt, "u", u, "vm", vm, "dft_dlm", dft, "dlmd_da", dda,
        "dlmd_dlm", ddl);
    yd = NULL;
  }
  Py_XDECREF(yd);
  Py_XDECREF(arm);
  Py_XDECREF(ft);
  Py_XDECREF(lmt);
  Py_XDECREF(vmt);
  Py_XDECREF(pmt);
  Py_XDECREF(u);
  Py_XDECREF(vm);
  Py_XDECREF(dft);
  Py_XDECREF(dda);
  Py_XDECREF(ddl);
  PyMem_RawFree(out);
  return res;
}

/* Model.rhs_time(theta, omega, alpha, phase, exc, y, n) -> seconds per leg RHS evaluation,
 * timed in C over n calls (for benchmarks). */
static PyObject *Model_rhs_time(ModelObject *self, PyObject *args) {
  PyObject *o[4], *oexc, *oy, *on;
  int n;
  double v[4], exc[CO_NEXC];
  static const char *names[4] = {"theta", "omega", "alpha", "phase"};
  if (!PyArg_ParseTuple(args, "OOOOOOO", &o[0], &o[1], &o[2], &o[3], &oexc, &oy, &on))
    return NULL;
  for (int i = 0; i < 4; i++)
    if (parse_finite(o[i], names[i], &v[i])) return NULL;
  if (parse_int(on, "n", &n)) return NULL;
  if (parse_exc(oexc, exc)) return NULL;
  PyArrayObject *y = get_array1d(oy, "y");
  if (!y) return NULL;
  const int ny = CO_LEG_NY(self->m->nact);
  if (PyArray_DIM(y, 0) != ny || n < 1) {
    Py_DECREF(y);
    PyErr_Format(PyExc_ValueError, "y must have %d values and n >= 1", ny);
    return NULL;
  }
  double *yd = (double *)PyMem_RawMalloc(sizeof(double) * (size_t)ny);
  if (!yd) {
    Py_DECREF(y);
    return PyErr_NoMemory();
  }
  co_legin in = {v[0], v[1], v[2], v[3], exc};
  const double *yp = PyArray_DATA(y);
  double dt;
  Py_BEGIN_ALLOW_THREADS struct timespec t0, t1;
  clock_gettime(CLOCK_MONOTONIC, &t0);
  for (int i = 0; i < n; i++) co_leg_eval(self->m, &in, yp, yd, NULL);
  clock_gettime(CLOCK_MONOTONIC, &t1);
  dt = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
  Py_END_ALLOW_THREADS PyMem_RawFree(yd);
  Py_DECREF(y);
  return PyFloat_FromDouble(dt / n);
}

static PyObject *Model_get_nact(ModelObject *self, void *closure) {
  (void)closure;
  return PyLong_FromLong(self->m->nact);
}
static PyObject *Model_get_npath(ModelObject *self, void *closure) {
  (void)closure;
  return PyLong_FromLong(self->m->npath);
}
static PyObject *Model_get_ny(ModelObject *self, void *closure) {
  (void)closure;
  return PyLong_FromLong(CO_LEG_NY(self->m->nact));
}

static PyMethodDef Model_methods[] = {
    {"path_length", (PyCFunction)Model_path_length, METH_VARARGS,
     "path_length(p, q) -> (L [m], moment arms -dL/dq [m]) of member path p at q = (hip, knee, "
     "ankle) [rad, gait2392 signs]."},
    {"actuator_length", (PyCFunction)Model_actuator_length, METH_VARARGS,
     "actuator_length(k, q) -> (L [m], moment arms [m]) of actuator k (member-weighted)."},
    {"kinematics", (PyCFunction)Model_kinematics, METH_VARARGS,
     "kinematics(theta, omega, beta, beta_d) -> (q, qd) of the closed chain, or None."},
    {"equilibrium", (PyCFunction)Model_equilibrium, METH_VARARGS,
     "equilibrium(k, a, lmt) -> normalized fiber length at zero fiber velocity."},
    {"muscle_force", (PyCFunction)Model_muscle_force, METH_VARARGS,
     "muscle_force(k, a, lm, lmt) -> (tendon force [N], fiber velocity / vmax)."},
    {"rhs_time", (PyCFunction)Model_rhs_time, METH_VARARGS,
     "rhs_time(theta, omega, alpha, phase, exc, y, n) -> seconds per RHS call (timed in C)."},
    {"leg_eval", (PyCFunction)Model_leg_eval, METH_VARARGS,
     "leg_eval(theta, omega, alpha, phase, exc, y) -> (ydot, outputs) or None."},
    {NULL, NULL, 0, NULL}};

static PyGetSetDef Model_getset[] = {
    {"nact", (getter)Model_get_nact, NULL, "actuators per leg", NULL},
    {"npath", (getter)Model_get_npath, NULL, "member paths per leg", NULL},
    {"ny", (getter)Model_get_ny, NULL, "states per leg", NULL},
    {NULL, NULL, NULL, NULL, NULL}};

static PyTypeObject ModelType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "chainopt._core.Model",
    .tp_basicsize = sizeof(ModelObject),
    .tp_dealloc = (destructor)Model_dealloc,
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "Model(spec: dict): the rider model in C (built by chainopt.Rider).\n\n"
              "Read-only once built, and safe to share between threads: simulate(), "
              "simulate_batch() and rhs_time() release the GIL, but no call writes to the "
              "model; every call allocates its own workspace (crank table, CVODE memory, "
              "vectors, linear solver, results) and frees it before returning, so concurrent "
              "calls on one Model from several threads are independent and give the same "
              "numbers as serial calls.",
    .tp_methods = Model_methods,
    .tp_getset = Model_getset,
    .tp_new = Model_new,
};

/* ---------------------------------------------------------------------------------------------
 * Simulation
 * ------------------------------------------------------------------------------------------- */
/* chainopt.errors.IntegrationError and ModelError: the package's one exception family */
static PyObject *ChainoptError;
static PyObject *IntegrationError;
static PyObject *ModelError;

static int check_model(PyObject *obj) {
  if (!PyObject_TypeCheck(obj, &ModelType)) {
    PyErr_Format(PyExc_TypeError, "model must be a chainopt._core.Model (Rider.core), got %s",
                 Py_TYPE(obj)->tp_name);
    return -1;
  }
  return 0;
}

/* the info dict of a simulation result (steals nothing) */
static PyObject *result_info(const co_simresult *r, int na) {
  npy_intp d2[2] = {2, na};
  PyArrayObject *mtw = (PyArrayObject *)PyArray_SimpleNew(2, d2, NPY_DOUBLE);
  if (!mtw) return NULL;
  for (int leg = 0; leg < 2; leg++)
    for (int i = 0; i < na; i++) ((double *)PyArray_DATA(mtw))[leg * na + i] = r->mt_work[leg][i];
  return Py_BuildValue(
      "{s:d,s:(dd),s:(dd),s:(dd),s:N,s:(dd),s:(dd),s:(ll),s:(ll),s:(ll),s:(ll),s:(ll),s:(ll),"
      "s:(ll),s:(ll),s:l,s:l,s:(ll),s:l,s:(ii),s:(ii),s:i}",
      "period", r->period, "mean_power", r->mean_power[0], r->mean_power[1], "crank_work",
      r->crank_work[0], r->crank_work[1], "passive_work", r->passive_work[0], r->passive_work[1],
      "mt_work", mtw, "energy0", r->energy0[0], r->energy0[1], "energy1", r->energy1[0],
      r->energy1[1], "nsteps", r->nsteps[0], r->nsteps[1], "nrhs", r->nrhs[0], r->nrhs[1], "njac",
      r->njac[0], r->njac[1], "nsetups", r->nsetups[0], r->nsetups[1], "nerrfails",
      r->nerrfails[0], r->nerrfails[1], "nniters", r->nniters[0], r->nniters[1], "nncfails",
      r->nncfails[0], r->nncfails[1], "nrhs_jac", r->nrhs_jac[0], r->nrhs_jac[1],
      "warn_pennation", r->warn_pennation, "warn_lm", r->warn_lm, "workspace_bytes",
      r->workspace_bytes[0], r->workspace_bytes[1], "crank_table_bytes", r->crank_table_bytes,
      "cycles", r->cycles[0], r->cycles[1], "steady", r->steady[0], r->steady[1],
      "legs_integrated", r->legs_integrated);
}

/* raise the exception of a failed co_simulate / co_simulate_sens: ValueError for a bad argument,
 * ModelError for what the model cannot do, IntegrationError(message, time, crank angle) when the
 * integrator failed, ChainoptError otherwise */
static void raise_sim_error(int st, const char *err, const co_simresult *r) {
  if (st == CO_ERR_NOMEM) {
    PyErr_SetString(PyExc_MemoryError, err);
  } else if (st == CO_ERR_ARG) {
    PyErr_SetString(PyExc_ValueError, err);
  } else if (st == CO_ERR_MODEL) {
    PyErr_SetString(ModelError, err);
  } else if (st == CO_ERR_CVODE || st == CO_ERR_NONFINITE) {
    PyObject *e = PyObject_CallFunction(IntegrationError, "sdd", err, r->fail_t, r->fail_theta);
    if (e) {
      PyErr_SetObject(IntegrationError, e);
      Py_DECREF(e);
    }
  } else {
    PyErr_SetString(ChainoptError, err);
  }
}

/* the options of one simulation from the parsed arguments of simulate / simulate_grad */
/* steady=(cycles_min, cycles_max, cycle_tol) or None, and one_leg (0/1), into opt */
static int parse_steady(PyObject *osteady, PyObject *oone, co_simopts *opt) {
  if (osteady && osteady != Py_None &&
      !PyArg_ParseTuple(osteady, "iid;steady must be (cycles_min, cycles_max, cycle_tol)",
                        &opt->cycles_min, &opt->cycles_max, &opt->cycle_tol))
    return -1;
  return opt_int(oone, "one_leg", &opt->one_leg);
}

static int fill_simopts(co_simopts *opt, co_ring *ring, PyObject *oring, PyObject *oexc,
                        PyObject *orpm, PyObject *omode, PyObject *orun, int cycles, int nodes,
                        double rtol, double atol, long max_steps, int spc, int linsolver,
                        PyObject *osteady, PyObject *oone) {
  memset(opt, 0, sizeof *opt);
  if (parse_ring(oring, ring) || parse_exc(oexc, opt->exc) ||
      parse_double(orpm, "cadence_rpm", &opt->cadence_rpm) ||
      parse_mode_run(omode, orun, &opt->mode, &opt->run_angle) ||
      parse_steady(osteady, oone, opt))
    return -1;
  opt->cycles = cycles;
  opt->nodes = nodes;
  opt->rtol = rtol;
  opt->atol = atol;
  opt->max_steps = max_steps;
  opt->samples_per_cycle = spc;
  opt->linsolver = linsolver;
  return 0;
}

static PyObject *py_simulate(PyObject *self, PyObject *args, PyObject *kw) {
  (void)self;
  static char *kwlist[] = {"model", "ring", "exc", "cadence_rpm", "cycles", "mode", "run_angle",
                           "nodes", "rtol", "atol", "max_steps", "samples_per_cycle",
                           "linsolver", "steady", "one_leg", NULL};
  PyObject *omodel, *oring, *oexc, *orpm, *omode = NULL, *orun = NULL, *ocycles = NULL,
                                                 *onodes = NULL, *ortol = NULL, *oatol = NULL,
                                                 *osteps = NULL, *ospc = NULL, *olin = NULL,
                                                 *osteady = NULL, *oone = NULL;
  int cycles = 4, nodes = CO_CRANK_NDEFAULT, spc = 100, linsolver = 0;
  double rtol = 1e-6, atol = 1e-6;
  long max_steps = 200000;
  if (!PyArg_ParseTupleAndKeywords(args, kw, "OOOO|OOOOOOOOOOO", kwlist, &omodel, &oring,
                                   &oexc, &orpm, &ocycles, &omode, &orun, &onodes, &ortol,
                                   &oatol, &osteps, &ospc, &olin, &osteady, &oone))
    return NULL;
  if (check_model(omodel) || opt_int(ocycles, "cycles", &cycles) ||
      opt_int(onodes, "nodes", &nodes) || opt_double(ortol, "rtol", &rtol) ||
      opt_double(oatol, "atol", &atol) || opt_long(osteps, "max_steps", &max_steps) ||
      opt_int(ospc, "samples_per_cycle", &spc) || opt_int(olin, "linsolver", &linsolver))
    return NULL;
  co_simopts opt;
  co_ring ring;
  if (fill_simopts(&opt, &ring, oring, oexc, orpm, omode, orun, cycles, nodes, rtol, atol,
                   max_steps, spc, linsolver, osteady, oone))
    return NULL;
  const co_model *m = ((ModelObject *)omodel)->m;
  const int na = m->nact;
  PyArrayObject *rec = NULL;
  double *recp = NULL;
  const int ccount = cycles > 0 ? cycles : opt.cycles_max;
  if (spc > 0 && cycles >= 0 && ccount >= 1 && ccount <= 1000 && spc <= 100000 &&
      (opt.one_leg == 0 || opt.one_leg == 1)) {
    /* rows for every revolution that may run (co_rec_rows); the used ones are
     * info["cycles"][0] * spc + 1 */
    npy_intp dims[3] = {2, (npy_intp)co_rec_rows(&opt), CO_REC_WIDTH(na)};
    rec = (PyArrayObject *)PyArray_ZEROS(3, dims, NPY_DOUBLE, 0);
    if (!rec) return NULL;
    recp = PyArray_DATA(rec);
  }
  co_simresult *r = (co_simresult *)PyMem_RawMalloc(sizeof(co_simresult));
  if (!r) {
    Py_XDECREF(rec);
    return PyErr_NoMemory();
  }
  char err[ERRSZ];
  err[0] = 0;
  int st;
  Py_INCREF(omodel); /* keep the model alive while the GIL is released */
  Py_BEGIN_ALLOW_THREADS st = co_simulate(m, &ring, &opt, recp, r, err, sizeof err);
  Py_END_ALLOW_THREADS Py_DECREF(omodel);
  if (st) {
    raise_sim_error(st, err, r);
    PyMem_RawFree(r);
    Py_XDECREF(rec);
    return NULL;
  }
  PyObject *info = result_info(r, na);
  PyMem_RawFree(r);
  if (!info) {
    Py_XDECREF(rec);
    return NULL;
  }
  if (!rec) {
    Py_INCREF(Py_None);
    rec = (PyArrayObject *)Py_None;
  }
  return Py_BuildValue("NN", info, rec);
}

/* simulate_grad(model, ring, exc, cadence_rpm, ...) -> (info, grad): co_simulate_sens */
static PyObject *py_simulate_grad(PyObject *self, PyObject *args, PyObject *kw) {
  (void)self;
  static char *kwlist[] = {"model",     "ring",     "exc",       "cadence_rpm", "cycles",
                           "mode",      "run_angle", "nodes",    "rtol",        "atol",
                           "max_steps", "perimeter", "exc_grad", "ring_grad",   "errcon",
                           "central",   "ring_step", "threads",  "steady",      "one_leg",
                           NULL};
  PyObject *omodel, *oring, *oexc, *orpm, *omode = NULL, *orun = NULL, *osteady = NULL,
                                                 *oone = NULL;
  int cycles = 4, nodes = CO_CRANK_NDEFAULT, exc_grad = 1, ring_grad = 1, errcon = 0,
      central = 0, threads = 1;
  double rtol = 1e-6, atol = 1e-6, perimeter = 0.0, ring_step = 0.0;
  long max_steps = 200000;
  if (!PyArg_ParseTupleAndKeywords(args, kw, "O!OOO|iOOiddldppppdiOO", kwlist, &ModelType,
                                   &omodel, &oring, &oexc, &orpm, &cycles, &omode, &orun, &nodes,
                                   &rtol, &atol, &max_steps, &perimeter, &exc_grad, &ring_grad,
                                   &errcon, &central, &ring_step, &threads, &osteady, &oone))
    return NULL;
  co_simopts opt;
  co_ring ring;
  if (fill_simopts(&opt, &ring, oring, oexc, orpm, omode, orun, cycles, nodes, rtol, atol,
                   max_steps, 0, CO_LS_ARROW, osteady, oone))
    return NULL;
  co_sensopts so = {exc_grad, ring_grad, perimeter, errcon, central, ring_step, threads};
  const co_model *m = ((ModelObject *)omodel)->m;
  co_simresult *r = (co_simresult *)PyMem_RawMalloc(sizeof(co_simresult));
  co_sensresult *sr = (co_sensresult *)PyMem_RawMalloc(sizeof(co_sensresult));
  if (!r || !sr) {
    PyMem_RawFree(r);
    PyMem_RawFree(sr);
    return PyErr_NoMemory();
  }
  char err[ERRSZ];
  err[0] = 0;
  int st;
  Py_INCREF(omodel);
  Py_BEGIN_ALLOW_THREADS st = co_simulate_sens(m, &ring, &opt, &so, r, sr, err, sizeof err);
  Py_END_ALLOW_THREADS Py_DECREF(omodel);
  PyObject *info = NULL, *sinfo = NULL;
  PyArrayObject *grad = NULL;
  if (st) {
    raise_sim_error(st, err, r);
    goto done;
  }
  const int ns = sr->nexc + sr->nring;
  grad = new_array1d(ns);
  info = grad ? result_info(r, m->nact) : NULL;
  if (!info) goto done;
  memcpy(PyArray_DATA(grad), sr->grad, sizeof(double) * (size_t)ns);
  sinfo = Py_BuildValue("{s:(ll),s:(ll),s:(ll),s:(ll),s:(ll),s:(iiiii)}", "nfsens",
                        sr->nfsens[0], sr->nfsens[1], "nevals_sens", sr->nevals[0],
                        sr->nevals[1], "nsens_errfails", sr->nsens_errfails[0],
                        sr->nsens_errfails[1], "nsens_niters", sr->nsens_niters[0],
                        sr->nsens_niters[1], "nsens_ncfails", sr->nsens_ncfails[0],
                        sr->nsens_ncfails[1], "ring_stencil", sr->ring_stencil[0],
                        sr->ring_stencil[1], sr->ring_stencil[2], sr->ring_stencil[3],
                        sr->ring_stencil[4]);
  if (!sinfo || PyDict_Update(info, sinfo)) {
    Py_CLEAR(info);
    goto done;
  }
done:
  Py_XDECREF(sinfo);
  PyMem_RawFree(r);
  PyMem_RawFree(sr);
  if (!info) {
    Py_XDECREF(grad);
    return NULL;
  }
  return Py_BuildValue("NN", info, grad);
}

/* simulate_batch(model, rings, excs (m,40), cadence_rpm, threads=1, ...) -> (power (m,), status (m,))
 * rings: an (m, 5) array of superellipses, one Fourier-ring dict shared by every point, or a list of
 * m ring specs (5-sequences or dicts). */
static PyObject *py_simulate_batch(PyObject *self, PyObject *args, PyObject *kw) {
  (void)self;
  static char *kwlist[] = {"model", "rings", "excs",     "cadence_rpm", "threads",
                           "cycles", "mode",  "run_angle", "nodes",      "rtol",
                           "atol",  "max_steps", "residual", "steady", "one_leg", NULL};
  PyObject *omodel, *orings, *oexcs, *orpm, *omode = NULL, *orun = NULL, *othreads = NULL,
                                                   *ocycles = NULL, *onodes = NULL, *ortol = NULL,
                                                   *oatol = NULL, *osteps = NULL,
                                                   *osteady = NULL, *oone = NULL;
  int threads = 1, cycles = 4, nodes = CO_CRANK_NDEFAULT, want_resid = 0;
  double rtol = 1e-6, atol = 1e-6;
  long max_steps = 200000;
  if (!PyArg_ParseTupleAndKeywords(args, kw, "OOOO|OOOOOOOOpOO", kwlist, &omodel, &orings,
                                   &oexcs, &orpm, &othreads, &ocycles, &omode, &orun, &onodes,
                                   &ortol, &oatol, &osteps, &want_resid, &osteady, &oone))
    return NULL;
  if (check_model(omodel) || opt_int(othreads, "threads", &threads) ||
      opt_int(ocycles, "cycles", &cycles) || opt_int(onodes, "nodes", &nodes) ||
      opt_double(ortol, "rtol", &rtol) || opt_double(oatol, "atol", &atol) ||
      opt_long(osteps, "max_steps", &max_steps))
    return NULL;
  co_simopts opt;
  memset(&opt, 0, sizeof opt);
  if (parse_double(orpm, "cadence_rpm", &opt.cadence_rpm) ||
      parse_mode_run(omode, orun, &opt.mode, &opt.run_angle) ||
      parse_steady(osteady, oone, &opt))
    return NULL;
  opt.cycles = cycles;
  opt.nodes = nodes;
  opt.rtol = rtol;
  opt.atol = atol;
  opt.max_steps = max_steps;
  opt.samples_per_cycle = 0;
  opt.linsolver = CO_LS_ARROW;
  /* ring structs: a shared dict, or a sequence (list, tuple, object array) whose first item is a
   * dict: one ring spec per point */
  int structs = PyDict_Check(orings);
  PyObject *seq = NULL;
  if (!structs && !PyUnicode_Check(orings) && PySequence_Check(orings)) {
    if (PySequence_Size(orings) > 0) {
      PyObject *first = PySequence_GetItem(orings, 0);
      if (first) {
        if (PyDict_Check(first)) structs = 2;
        Py_DECREF(first);
      }
    }
    PyErr_Clear(); /* not a sequence of specs after all: the array path reports */
  }
  PyArrayObject *rings = NULL, *excs = NULL;
  if (structs == 2) {
    seq = PySequence_Fast(orings, "rings must be a sequence of ring specs");
    if (!seq) return NULL;
  } else if (!structs) {
    rings = get_array_nd(orings, "rings", 2);
    if (!rings) return NULL;
  }
  excs = get_array_nd(oexcs, "excs", 2);
  if (!excs) {
    Py_XDECREF(rings);
    Py_XDECREF(seq);
    return NULL;
  }
  if (PyArray_DIM(excs, 1) != CO_NEXC || PyArray_DIM(excs, 0) > INT_MAX ||
      (rings && (PyArray_DIM(rings, 1) != 5 || PyArray_DIM(excs, 0) != PyArray_DIM(rings, 0))) ||
      (seq && PySequence_Fast_GET_SIZE(seq) != PyArray_DIM(excs, 0))) {
    PyErr_Format(PyExc_ValueError,
                 "rings must have shape (m, 5) (or be one Fourier-ring dict, or a list of m ring "
                 "specs) and excs shape (m, %d) with the same m; got excs (%zd, %zd)",
                 CO_NEXC, (Py_ssize_t)PyArray_DIM(excs, 0), (Py_ssize_t)PyArray_DIM(excs, 1));
    Py_XDECREF(rings);
    Py_XDECREF(seq);
    Py_DECREF(excs);
    return NULL;
  }
  const npy_intp n = PyArray_DIM(excs, 0);
  char err[ERRSZ];
  const double *ep = PyArray_DATA(excs);
  co_ring *cr = NULL;
  npy_intp ncr = 0;
  if (structs) {
    ncr = structs == 1 ? 1 : n;
    cr = (co_ring *)PyMem_RawMalloc(sizeof(co_ring) * (size_t)(ncr > 0 ? ncr : 1));
    if (!cr) {
      Py_XDECREF(seq);
      Py_DECREF(excs);
      return PyErr_NoMemory();
    }
    for (npy_intp i = 0; i < ncr; i++) {
      PyObject *item = structs == 1 ? orings : PySequence_Fast_GET_ITEM(seq, i);
      if (parse_ring(item, &cr[i])) {
        if (structs == 2) {
          PyObject *et, *ev, *tb;
          PyErr_Fetch(&et, &ev, &tb);
          PyErr_Format(et ? et : PyExc_ValueError, "rings[%zd]: %S", (Py_ssize_t)i,
                       ev ? ev : Py_None);
          Py_XDECREF(et);
          Py_XDECREF(ev);
          Py_XDECREF(tb);
        }
        PyMem_RawFree(cr);
        Py_XDECREF(seq);
        Py_DECREF(excs);
        return NULL;
      }
    }
    Py_XDECREF(seq);
    seq = NULL;
  } else {
    const double *rp = PyArray_DATA(rings);
    for (npy_intp i = 0; i < n; i++) {
      co_ring r = CO_RING_SE(rp[5 * i], rp[5 * i + 1], rp[5 * i + 2], rp[5 * i + 3],
                             rp[5 * i + 4]);
      if (co_ring_check(&r, err, sizeof err)) {
        PyErr_Format(PyExc_ValueError, "rings[%zd]: %s", (Py_ssize_t)i, err);
        Py_DECREF(rings);
        Py_DECREF(excs);
        return NULL;
      }
    }
  }
  for (npy_intp i = 0; i < n; i++)
    for (int k = 0; k < CO_NEXC; k++)
      if (!isfinite(ep[CO_NEXC * i + k])) {
        PyErr_Format(PyExc_ValueError, "excs[%zd, %d] is not finite", (Py_ssize_t)i, k);
        Py_XDECREF(rings);
        Py_DECREF(excs);
        if (cr) PyMem_RawFree(cr);
        return NULL;
      }
  PyArrayObject *power = new_array1d(n);
  npy_intp dn = n;
  PyArrayObject *status = (PyArrayObject *)PyArray_SimpleNew(1, &dn, NPY_INT);
  PyArrayObject *resid = want_resid ? new_array1d(n) : NULL;
  if (!power || !status || (want_resid && !resid)) {
    Py_XDECREF(power);
    Py_XDECREF(status);
    Py_XDECREF(resid);
    Py_XDECREF(rings);
    Py_DECREF(excs);
    if (cr) PyMem_RawFree(cr);
    return NULL;
  }
  const co_model *m = ((ModelObject *)omodel)->m;
  int st;
  Py_INCREF(omodel);
  if (cr) {
    double *rd = resid ? (double *)PyArray_DATA(resid) : NULL;
    Py_BEGIN_ALLOW_THREADS st = co_simulate_batch_rings(m, &opt, (int)n, cr, (int)ncr, ep, threads,
                                                        PyArray_DATA(power), PyArray_DATA(status),
                                                        rd, err, sizeof err);
    Py_END_ALLOW_THREADS
  } else {
    const double *rp = PyArray_DATA(rings);
    double *rd = resid ? (double *)PyArray_DATA(resid) : NULL;
    Py_BEGIN_ALLOW_THREADS st = co_simulate_batch(m, &opt, (int)n, rp, ep, threads,
                                                  PyArray_DATA(power), PyArray_DATA(status), rd,
                                                  err, sizeof err);
    Py_END_ALLOW_THREADS
  }
  Py_DECREF(omodel);
  Py_XDECREF(rings);
  Py_DECREF(excs);
  if (cr) PyMem_RawFree(cr);
  if (st) {
    Py_DECREF(power);
    Py_DECREF(status);
    Py_XDECREF(resid);
    PyErr_SetString(PyExc_ValueError, err);
    return NULL;
  }
  if (resid) return Py_BuildValue("NNN", power, status, resid);
  return Py_BuildValue("NN", power, status);
}

/* curve kernels for tests and plots: curve(name, x) -> (f, df) */
typedef struct {
  int kind;
  double strain;
} curve_ctx;

static void curve_fn(const void *ctx, double x, double *f, double *df) {
  const curve_ctx *c = (const curve_ctx *)ctx;
  switch (c->kind) {
    case 0: *f = co_muscle_fl_active(x, df); break;
    case 1: *f = co_muscle_fl_passive(x, df); break;
    case 2: *f = co_muscle_fv(x, df); break;
    case 3: *f = co_tendon_force(x, c->strain, df); break;
    default: *f = co_muscle_fv_inverse(x); *df = NAN; break;
  }
}

static PyObject *py_curve(PyObject *self, PyObject *args) {
  (void)self;
  const char *name;
  PyObject *oname, *ox, *ostrain = NULL;
  curve_ctx c = {-1, 0.033};
  if (!PyArg_ParseTuple(args, "OO|O", &oname, &ox, &ostrain)) return NULL;
  if (!PyUnicode_Check(oname)) {
    PyErr_Format(PyExc_TypeError, "curve name must be a str, got %R", oname);
    return NULL;
  }
  if (!(name = PyUnicode_AsUTF8(oname)) || opt_double(ostrain, "tendon_strain", &c.strain))
    return NULL;
  static const char *names[5] = {"fl_active", "fl_passive", "fv", "tendon", "fv_inverse"};
  for (int i = 0; i < 5; i++)
    if (!strcmp(name, names[i])) c.kind = i;
  if (c.kind < 0 || strlen(name) != (size_t)PyUnicode_GET_LENGTH(oname)) {
    PyErr_Format(PyExc_ValueError,
                 "curve must be 'fl_active', 'fl_passive', 'fv', 'fv_inverse' or 'tendon', got "
                 "%R", oname);
    return NULL;
  }
  if (!(c.strain > 0) || !isfinite(c.strain)) {
    PyErr_Format(PyExc_ValueError, "tendon_strain must be finite and > 0, got %R", ostrain);
    return NULL;
  }
  return map_array2(ox, "x", curve_fn, &c);
}

/* passive_moments(model_id, q (n,3), qd (n,3), damping) -> (n,3) */
static PyObject *py_passive_moments(PyObject *self, PyObject *args) {
  (void)self;
  long model;
  PyObject *omod, *oq, *oqd, *odamp;
  double damping;
  if (!PyArg_ParseTuple(args, "OOOO", &omod, &oq, &oqd, &odamp)) return NULL;
  if (parse_long_range(omod, "passive model", 0, 3, &model) ||
      parse_finite(odamp, "damping", &damping))
    return NULL;
  PyArrayObject *q = get_array1d(oq, "q"), *qd = q ? get_array1d(oqd, "qd") : NULL;
  if (!q || !qd) {
    Py_XDECREF(q);
    return NULL;
  }
  npy_intp n = PyArray_DIM(q, 0);
  if (n % 3 || PyArray_DIM(qd, 0) != n) {
    Py_DECREF(q);
    Py_DECREF(qd);
    PyErr_SetString(PyExc_ValueError, "q and qd must be flat arrays of (hip, knee, ankle) triples");
    return NULL;
  }
  PyArrayObject *M = new_array1d(n);
  if (M) {
    const double *qp = PyArray_DATA(q), *qdp = PyArray_DATA(qd);
    double *Mp = PyArray_DATA(M);
    for (npy_intp i = 0; i < n; i += 3)
      co_passive_moments((int)model, qp + i, qdp + i, damping, Mp + i);
  }
  Py_DECREF(q);
  Py_DECREF(qd);
  return (PyObject *)M;
}

/* ---------------------------------------------------------------------------------------------
 * Module
 * ------------------------------------------------------------------------------------------- */
static PyMethodDef methods[] = {
    {"sundials_version", py_sundials_version, METH_NOARGS,
     "sundials_version() -> str\n\nVersion of the SUNDIALS library the core was built against."},
    {"ring_check", py_ring_check, METH_O,
     "ring_check(ring) -> None\n\nRaise ValueError unless the ring is valid.  A ring is a "
     "superellipse (a, b, n1, n2, phi) (a, b > 0 [m]; exponents in [1e-6, 2]; phi finite [rad]) "
     "or a Fourier ring {'cos': (a_0..a_K), 'sin': (b_1..b_K), 'phi': rad}: support function "
     "h(psi) = a_0 + sum a_k cos k(psi - phi) + b_k sin k(psi - phi) [m], K <= RING_KMAX, convex "
     "(h + h'' >= 0) with the crank centre inside (h > 0)."},
    {"ring_fourier_min", py_ring_fourier_min, METH_O,
     "ring_fourier_min(ring) -> (h_min [m], psi [rad], rho_min [m], psi [rad])\n\nSmallest "
     "support value and radius of curvature h + h'' of a Fourier ring, and the ring-frame "
     "directions where they occur."},
    {"ring_concavity", py_ring_concavity, METH_VARARGS,
     "ring_concavity(n1, n2) -> float\n\nContinuous infeasibility max(0, n1-2) + max(0, n2-2); "
     "0 iff the shape of eq. (2) is convex."},
    {"ring_perimeter", py_ring_perimeter, METH_O,
     "ring_perimeter(ring) -> float\n\nPerimeter of the curve of eq. (2) [m]."},
    {"ring_normalize", py_ring_normalize, METH_VARARGS,
     "ring_normalize(ring, perimeter) -> (a, b)\n\nScale factors giving the perimeter [m]; for "
     "a Fourier ring the normalized ring dict."},
    {"ring_points", py_ring_points, METH_VARARGS,
     "ring_points(ring, t) -> (p, dp)\n\nCurve points (n, 2) [m] at parameters t [rad] in the "
     "ring frame (x along the crank arm), and dp/dt.  For a Fourier ring t is the direction of "
     "the outward normal."},
    {"ring_support", py_ring_support, METH_VARARGS,
     "ring_support(ring, psi) -> (h, dh)\n\nSupport function [m] at ring-frame directions psi "
     "[rad] and its derivative [m/rad]."},
    {"ring_radius", (PyCFunction)(void (*)(void))py_ring_radius, METH_VARARGS | METH_KEYWORDS,
     "ring_radius(ring, theta, mode='chainline', run_angle=0.0) -> (r, dr)\n\nEffective radius "
     "[m] at crank angles theta [rad] and dr/dtheta [m/rad]."},
    {"ring_describe", (PyCFunction)(void (*)(void))py_ring_describe, METH_VARARGS | METH_KEYWORDS,
     "ring_describe(ring, mode='chainline', run_angle=0.0) -> dict\n\nPerimeter, widths, ratio, "
     "extreme radii and their crank angles."},
    {"crank_info", (PyCFunction)(void (*)(void))py_crank_info, METH_VARARGS | METH_KEYWORDS,
     "crank_info(ring, cadence_rpm, mode='chainline', run_angle=0.0, nodes=512, theta0=0.0) -> "
     "dict\n\nPeriod [s], mean crank speed omega_c [rad/s], mean radius r_c [m], chain speed "
     "[m/s]."},
    {"crank_time", (PyCFunction)(void (*)(void))py_crank_time, METH_VARARGS | METH_KEYWORDS,
     "crank_time(ring, cadence_rpm, theta, mode=..., run_angle=..., nodes=..., theta0=...) -> t\n\n"
     "Time [s] at which the crank reaches the unwrapped crank angles theta [rad] (0 at theta0)."},
    {"crank_motion", (PyCFunction)(void (*)(void))py_crank_motion, METH_VARARGS | METH_KEYWORDS,
     "crank_motion(ring, cadence_rpm, t, mode=..., run_angle=..., nodes=..., theta0=...) -> "
     "(theta, omega, alpha)\n\nCrank angle [rad], angular velocity [rad/s] and acceleration "
     "[rad/s^2] at times t [s]."},
    {"simulate", (PyCFunction)(void (*)(void))py_simulate, METH_VARARGS | METH_KEYWORDS,
     "simulate(model, ring, exc, cadence_rpm, cycles=4, mode='chainline', run_angle=0, nodes=512, "
     "rtol=1e-6, atol=1e-6, max_steps=200000, samples_per_cycle=100, linsolver=0) -> (info, "
     "rec)\n\nBoth legs; rec has shape (2, cycles*samples_per_cycle+1, width) or is None. "
     "The GIL is released during the integration."},
    {"simulate_grad", (PyCFunction)(void (*)(void))py_simulate_grad, METH_VARARGS | METH_KEYWORDS,
     "simulate_grad(model, ring, exc, cadence_rpm, cycles=4, mode='chainline', run_angle=0, "
     "nodes=512, rtol=1e-6, atol=1e-6, max_steps=200000, perimeter=0, exc_grad=True, "
     "ring_grad=True, errcon=False, central=False, ring_step=0, threads=1) -> (info, grad)\n\n"
     "A simulation (info as simulate's, plus sensitivity counters) and the gradient of the mean "
     "crank power of both legs [W per unit] with respect to the 40 excitation parameters "
     "(exc_grad) and the ring parameters (a, b, n1, n2, phi [rad]) (ring_grad), by CVODES "
     "forward sensitivities.  perimeter > 0 normalizes the ring (and every perturbed ring) to "
     "that perimeter [m], so a and b are relative scale factors.  threads=2 integrates the legs "
     "in parallel.  The GIL is released."},
    {"simulate_batch", (PyCFunction)(void (*)(void))py_simulate_batch,
     METH_VARARGS | METH_KEYWORDS,
     "simulate_batch(model, rings, excs, cadence_rpm, threads=1, cycles=4, mode='chainline', "
     "run_angle=0, nodes=512, rtol=1e-6, atol=1e-6, max_steps=200000, residual=False) -> (power, "
     "status[, residual])\n\n"
     "Mean crank power [W] of m points (rings (m, 5) superellipses, one Fourier-ring dict shared "
     "by all points, or a list of m ring specs; excitations (m, 40)) on several threads in C; "
     "status 0 = ok, otherwise the failing point's co_simulate status; residual=True also returns "
     "each point's relative energy residual (nan on failure)."},
    {"curve", py_curve, METH_VARARGS,
     "curve(name, x[, tendon_strain]) -> (f, df): muscle curves 'fl_active', 'fl_passive', 'fv', "
     "'fv_inverse', 'tendon'."},
    {"passive_moments", py_passive_moments, METH_VARARGS,
     "passive_moments(model, q, qd, damping) -> M: passive joint moments of flat (hip, knee, "
     "ankle) triples [N m]."},
    {NULL, NULL, 0, NULL}};

static int module_exec(PyObject *m) {
  if (PyArray_ImportNumPyAPI() < 0) return -1;
  if (PyType_Ready(&ModelType) < 0) return -1;
  Py_INCREF(&ModelType);
  if (PyModule_AddObject(m, "Model", (PyObject *)&ModelType) < 0) return -1;
  PyObject *errors = PyImport_ImportModule("chainopt.errors");
  if (!errors) return -1;
  ChainoptError = PyObject_GetAttrString(errors, "ChainoptError");
  IntegrationError = PyObject_GetAttrString(errors, "IntegrationError");
  ModelError = PyObject_GetAttrString(errors, "ModelError");
  Py_DECREF(errors);
  if (!ChainoptError || !IntegrationError || !ModelError) return -1;
  Py_INCREF(IntegrationError);
  if (PyModule_AddObject(m, "IntegrationError", IntegrationError) < 0) return -1;
  Py_INCREF(ModelError);
  if (PyModule_AddObject(m, "ModelError", ModelError) < 0) return -1;
  PyModule_AddIntConstant(m, "REC_WIDTH_SCALAR", CO_REC_NSCALAR);
  PyModule_AddIntConstant(m, "REC_WIDTH_PER_ACT", CO_REC_NPERACT);
  /* the recorded channels (co_model.h CO_REC_SCALARS / CO_REC_PER_ACT): (name, offset, width,
   * doc) in row order */
#define CO_REC_ROW_(name, width, doc, value) \
  Py_BuildValue("(siis)", #name, CO_REC_##name, width, doc),
#define CO_RECA_ROW_(name, width, doc, value) \
  Py_BuildValue("(siis)", #name, CO_RECA_##name, width, doc),
  PyObject *sc[] = {CO_REC_SCALARS(CO_REC_ROW_) NULL};
  PyObject *pa[] = {CO_REC_PER_ACT(CO_RECA_ROW_) NULL};
#undef CO_REC_ROW_
#undef CO_RECA_ROW_
  const Py_ssize_t nsc = (Py_ssize_t)(sizeof sc / sizeof sc[0]) - 1,
                   npa = (Py_ssize_t)(sizeof pa / sizeof pa[0]) - 1;
  PyObject *tsc = PyTuple_New(nsc), *tpa = PyTuple_New(npa);
  int bad = !tsc || !tpa;
  for (Py_ssize_t k = 0; k < nsc; k++) {
    if (!sc[k] || bad) bad = 1;
    if (bad) Py_XDECREF(sc[k]); else PyTuple_SET_ITEM(tsc, k, sc[k]);
  }
  for (Py_ssize_t k = 0; k < npa; k++) {
    if (!pa[k] || bad) bad = 1;
    if (bad) Py_XDECREF(pa[k]); else PyTuple_SET_ITEM(tpa, k, pa[k]);
  }
  if (bad || PyModule_AddObject(m, "REC_SCALARS", tsc) < 0) {
    Py_XDECREF(tsc);
    Py_XDECREF(tpa);
    return -1;
  }
  if (PyModule_AddObject(m, "REC_PER_ACT", tpa) < 0) {
    Py_DECREF(tpa);
    return -1;
  }
  PyModule_AddIntConstant(m, "NGROUP", CO_NGROUP);
  PyModule_AddIntConstant(m, "MAX_ACT", CO_MAX_ACT);
  PyModule_AddIntConstant(m, "RING_KMAX", CO_RING_KMAX);
  return 0;
}

static PyModuleDef_Slot slots[] = {{Py_mod_exec, (void *)module_exec}, {0, NULL}};

static struct PyModuleDef moduledef = {PyModuleDef_HEAD_INIT,
                                       "chainopt._core",
                                       "C core of chainopt (chainring geometry, crank motion).",
                                       0,
                                       methods,
                                       slots,
                                       NULL,
                                       NULL,
                                       NULL};

PyMODINIT_FUNC PyInit__core(void);
PyMODINIT_FUNC PyInit__core(void) { return PyModuleDef_Init(&moduledef); }
