/*
 * co_py_ring.c - chainopt._core's chainring and crank-motion functions: checks, perimeter and
 * normalization, curve points, support function, effective radius, descriptors, and the crank
 * motion of a ring (crank_info, crank_time, crank_motion).  The GIL is released around the C
 * work.
 */
#include "co_py.h"

#include <math.h>
#include <string.h>

/* ---------------------------------------------------------------------------------------------
 * Ring functions
 * ------------------------------------------------------------------------------------------- */
PyObject *py_ring_check(PyObject *self, PyObject *arg) {
  (void)self;
  co_ring ring;
  if (parse_ring(arg, &ring)) return NULL;
  Py_RETURN_NONE;
}

PyObject *py_ring_concavity(PyObject *self, PyObject *args) {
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

PyObject *py_ring_perimeter(PyObject *self, PyObject *arg) {
  (void)self;
  co_ring ring;
  if (parse_ring(arg, &ring)) return NULL;
  double p;
  Py_BEGIN_ALLOW_THREADS p = co_ring_perimeter(&ring);
  Py_END_ALLOW_THREADS return PyFloat_FromDouble(p);
}

PyObject *py_ring_normalize(PyObject *self, PyObject *args) {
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
PyObject *py_ring_points(PyObject *self, PyObject *args) {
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

PyObject *py_ring_support(PyObject *self, PyObject *args) {
  (void)self;
  PyObject *oring, *opsi;
  co_ring ring;
  if (!PyArg_ParseTuple(args, "OO", &oring, &opsi)) return NULL;
  if (parse_ring(oring, &ring)) return NULL;
  return map_array2(opsi, "psi", support_fn, &ring);
}

/* ring_fourier_min(ring) -> (h_min, psi_h, rho_min, psi_rho): smallest support value and radius of
 * curvature of a Fourier ring and the ring-frame directions where they occur */
PyObject *py_ring_fourier_min(PyObject *self, PyObject *arg) {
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

PyObject *py_ring_radius(PyObject *self, PyObject *args, PyObject *kw) {
  (void)self;
  static char *kwlist[] = {"ring", "theta", "mode", "run_angle", NULL};
  PyObject *oring, *oth, *omode = NULL, *orun = NULL;
  radius_ctx c;
  if (!PyArg_ParseTupleAndKeywords(args, kw, "OO|OO", kwlist, &oring, &oth, &omode, &orun))
    return NULL;
  if (parse_ring(oring, &c.ring) || parse_mode_run(omode, orun, &c.mode, &c.run)) return NULL;
  return map_array2(oth, "theta", radius_fn, &c);
}

PyObject *py_ring_describe(PyObject *self, PyObject *args, PyObject *kw) {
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
PyObject *py_crank_info(PyObject *self, PyObject *args, PyObject *kw) {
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
PyObject *py_crank_time(PyObject *self, PyObject *args, PyObject *kw) {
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
PyObject *py_crank_motion(PyObject *self, PyObject *args, PyObject *kw) {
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
