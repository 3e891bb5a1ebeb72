/*
 * co_py_model.c - chainopt._core.Model: a co_model filled from the spec dict of chainopt.Rider
 * (the plain fields of CO_MODEL_FIELDS, co_model.h, and by hand the structured parts) and its
 * methods for checks and plots (lengths, kinematics, muscle state, leg evaluation).
 */
#include "co_py.h"

#include <math.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

/* ---------------------------------------------------------------------------------------------
 * Model: a co_model filled from a dict built by chainopt.rider (read-only once built)
 * ------------------------------------------------------------------------------------------- */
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
  /* the plain fields, each under its own name */
#define CO_PY_SPEC_REAL(name, n) spec_double(d, #name, &m->name)
#define CO_PY_SPEC_INT(name, n) spec_int(d, #name, &m->name)
#define CO_PY_SPEC_VEC(name, n) spec_vec(d, #name, n, m->name)
#define CO_PY_FILL_(name, kind, n, unit, lo, hi, bounds, doc) \
  if (CO_PY_SPEC_##kind(name, n)) return -1;
  CO_MODEL_FIELDS(CO_PY_FILL_)
#undef CO_PY_FILL_
#undef CO_PY_SPEC_REAL
#undef CO_PY_SPEC_INT
#undef CO_PY_SPEC_VEC
  /* com: (x, y) of each segment, flat; knee_range: (knee_lo, knee_hi) */
  if (spec_vec(d, "com", 6, com) || spec_vec(d, "knee_range", 2, knee)) return -1;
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

/* Model.leg_points(q) -> (6, 2) array: hip, knee, ankle, heel, spindle, pelvis origin, world
 * frame [m] */
static PyObject *Model_leg_points(ModelObject *self, PyObject *arg) {
  double q[3];
  if (parse_q(arg, q)) return NULL;
  npy_intp dims[2] = {CO_LEG_NPOINTS, 2};
  PyObject *out = PyArray_SimpleNew(2, dims, NPY_DOUBLE);
  if (!out) return NULL;
  co_leg_points(self->m, q, (double(*)[2])PyArray_DATA((PyArrayObject *)out));
  return out;
}

/* Model.path_points(p, q) -> (k, 2) array: the points member path p passes through [m] */
static PyObject *Model_path_points(ModelObject *self, PyObject *args) {
  PyObject *oi, *oq;
  int idx;
  double q[3], X[3 * CO_MAX_PTS][2];
  if (!PyArg_ParseTuple(args, "OO", &oi, &oq)) return NULL;
  if (parse_int(oi, "path", &idx) || parse_q(oq, q)) return NULL;
  if (idx < 0 || idx >= self->m->npath) {
    PyErr_Format(PyExc_IndexError, "path index %d out of range [0, %d)", idx, self->m->npath);
    return NULL;
  }
  const int n = co_path_points(self->m, idx, q, X);
  npy_intp dims[2] = {n, 2};
  PyObject *out = PyArray_SimpleNew(2, dims, NPY_DOUBLE);
  if (!out) return NULL;
  memcpy(PyArray_DATA((PyArrayObject *)out), X, sizeof(double) * 2 * (size_t)n);
  return out;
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

/* Model.muscle_force_rigid(k, a, lmt, vmt) -> (tendon force [N], normalized fiber length,
 * normalized fiber velocity, d(force)/da [N]) with a rigid tendon */
static PyObject *Model_muscle_force_rigid(ModelObject *self, PyObject *args) {
  PyObject *ok, *oa, *ol, *ov;
  int k;
  double a, l, vmt, ft, lm, v, dfa;
  if (!PyArg_ParseTuple(args, "OOOO", &ok, &oa, &ol, &ov)) return NULL;
  if (parse_int(ok, "actuator", &k) || parse_finite(oa, "a", &a) || parse_finite(ol, "lmt", &l) ||
      parse_finite(ov, "vmt", &vmt))
    return NULL;
  if (k < 0 || k >= self->m->nact) {
    PyErr_Format(PyExc_IndexError, "actuator index %d out of range", k);
    return NULL;
  }
  co_muscle_force_rigid(self->m, k, a, l, vmt, &ft, &lm, &v, &dfa);
  return Py_BuildValue("dddd", ft, lm, v, dfa);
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
  co_legconst kc; /* the kernel constants, as a simulation holds them */
  co_legconst_init(self->m, &kc, 0);
  co_legin in = {v[0], v[1], v[2], v[3], exc, NULL, &kc, NULL};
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
  co_legconst kc; /* the kernel constants, as a simulation holds them */
  co_legconst_init(self->m, &kc, 1);
  co_legin in = {v[0], v[1], v[2], v[3], exc, NULL, &kc, NULL};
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
    {"leg_points", (PyCFunction)Model_leg_points, METH_O,
     "leg_points(q) -> (6, 2) array [m]: hip, knee, ankle, heel (calcaneus origin), pedal "
     "spindle and pelvis origin at joint angles q, world frame (x forward, y up, crank centre "
     "origin)."},
    {"path_points", (PyCFunction)Model_path_points, METH_VARARGS,
     "path_points(p, q) -> (k, 2) array [m]: the points member path p passes through at q "
     "(wrap tangent points included), world frame."},
    {"equilibrium", (PyCFunction)Model_equilibrium, METH_VARARGS,
     "equilibrium(k, a, lmt) -> normalized fiber length at zero fiber velocity."},
    {"muscle_force", (PyCFunction)Model_muscle_force, METH_VARARGS,
     "muscle_force(k, a, lm, lmt) -> (tendon force [N], fiber velocity / vmax)."},
    {"muscle_force_rigid", (PyCFunction)Model_muscle_force_rigid, METH_VARARGS,
     "muscle_force_rigid(k, a, lmt, vmt) -> (tendon force [N], fiber length / lopt, fiber "
     "velocity / vmax, d(force)/da [N]) of a rigid tendon (lmt [m], vmt [m/s])."},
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

PyTypeObject ModelType = {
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

int check_model(PyObject *obj) {
  if (!PyObject_TypeCheck(obj, &ModelType)) {
    PyErr_Format(PyExc_TypeError, "model must be a chainopt._core.Model (Rider.core), got %s",
                 Py_TYPE(obj)->tp_name);
    return -1;
  }
  return 0;
}
