/*
 * _coremodule.c - chainopt._core, the CPython extension over the chainopt C core: the module
 * (its functions, constants and the tables of recorded channels and simulation options) and the
 * muscle-curve kernels for tests and plots.
 *
 * The extension converts and checks arguments (every message names the argument and its value;
 * co_py_args.c), releases the GIL around the C work, and returns fresh numpy arrays.  All
 * convenience lives in the Python package.  The other functions are in co_py_ring.c (rings and
 * crank motion), co_py_model.c (the Model type) and co_py_sim.c (simulations).
 */
#define CO_PY_IMPORT_ARRAY
#include "co_py.h"

#include <math.h>
#include <string.h>

static PyObject *py_sundials_version(PyObject *self, PyObject *args) {
  (void)self;
  (void)args;
  return PyUnicode_FromString(co_sundials_version());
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
    case 4: *f = co_muscle_fv_inverse(x); *df = NAN; break;
    /* the force-velocity curves by enum co_fv_curve; the third argument is the activation */
    default: *f = co_muscle_fv_curve(c->kind - 5, x, c->strain, df, NULL); break;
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
  if (!(name = PyUnicode_AsUTF8(oname))) return NULL;
  static const char *names[9] = {"fl_active", "fl_passive", "fv",        "tendon",   "fv_inverse",
                                  "fv_degroote", "fv_hill", "fv_schutte", "fv_thelen"};
  for (int i = 0; i < 9; i++)
    if (!strcmp(name, names[i])) c.kind = i;
  if (c.kind < 0 || strlen(name) != (size_t)PyUnicode_GET_LENGTH(oname)) {
    PyErr_Format(PyExc_ValueError,
                 "curve must be 'fl_active', 'fl_passive', 'fv', 'fv_inverse', 'tendon', "
                 "'fv_degroote', 'fv_hill', 'fv_schutte' or 'fv_thelen', got %R", oname);
    return NULL;
  }
  if (c.kind >= 5) { /* the fv curves' third argument: the activation, default 1 */
    c.strain = 1.0;
    if (opt_double(ostrain, "activation", &c.strain)) return NULL;
    if (!(c.strain >= 0.0 && c.strain <= 1.0)) {
      PyErr_Format(PyExc_ValueError, "activation must be in [0, 1], got %R", ostrain);
      return NULL;
    }
    return map_array2(ox, "x", curve_fn, &c);
  }
  if (opt_double(ostrain, "tendon_strain", &c.strain)) return NULL;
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
     "simulate(model, ring, exc, cadence_rpm, *, cycles=0, mode='chainline', run_angle=0, "
     "nodes=512, rtol=1e-5, atol=1e-5, max_steps=200000, samples_per_cycle=100, linsolver=0, "
     "one_leg=1, steady=None) -> (info, rec)\n\nBoth legs; rec has shape (2, "
     "co_rec_rows, width) or is None.  The options and their defaults and ranges are "
     "SIMOPT_DEFAULTS, SIMOPT_RANGES and SIMOPT_DOCS; steady=(cycles_min, cycles_max, "
     "cycle_tol) with cycles=0.  The GIL is released during the integration."},
    {"simulate_grad", (PyCFunction)(void (*)(void))py_simulate_grad, METH_VARARGS | METH_KEYWORDS,
     "simulate_grad(model, ring, exc, cadence_rpm, *, cycles=0, mode='chainline', run_angle=0, "
     "nodes=512, rtol=1e-5, atol=1e-5, max_steps=200000, one_leg=1, steady=None, perimeter=0, "
     "exc_grad=True, ring_grad=True, errcon=False, central=False, ring_step=0, threads=1, "
     "method='adjoint', checkpoint_steps=0) -> (info, grad)\n\n"
     "A simulation (info as simulate's, plus sensitivity counters and 'method') and the gradient "
     "of the mean crank power of both legs [W per unit] with respect to the 40 excitation "
     "parameters (exc_grad) and the ring parameters (a, b, n1, n2, phi [rad]) (ring_grad), by "
     "the CVODES adjoint method (method='adjoint', the default: one backward integration per "
     "integrated leg; info adds adj_steps, adj_checkpoints, adj_bytes; checkpoint_steps: steps "
     "between checkpoints, 0 = 150) or by CVODES forward sensitivities (method='forward').  "
     "perimeter > 0 normalizes the ring (and every perturbed ring) to that perimeter [m], so a "
     "and b are relative scale factors.  threads=2 integrates the legs in parallel.  The GIL "
     "is released."},
    {"simulate_batch", (PyCFunction)(void (*)(void))py_simulate_batch,
     METH_VARARGS | METH_KEYWORDS,
     "simulate_batch(model, rings, excs, cadence_rpm, *, cycles=0, mode='chainline', "
     "run_angle=0, nodes=512, rtol=1e-5, atol=1e-5, max_steps=200000, one_leg=1, steady=None, "
     "threads=1, residual=False) -> (power, status[, residual])\n\n"
     "Mean crank power [W] of m points (rings (m, 5) superellipses, one Fourier-ring dict shared "
     "by all points, or a list of m ring specs; excitations (m, 40)) on several threads in C; "
     "status 0 = ok, otherwise the failing point's co_simulate status; residual=True also returns "
     "each point's relative energy residual (nan on failure)."},
    {"curve", py_curve, METH_VARARGS,
     "curve(name, x[, p]) -> (f, df): muscle curves 'fl_active', 'fl_passive', 'fv', "
     "'fv_inverse', 'tendon' (p: tendon_strain) and the force-velocity curves 'fv_degroote', "
     "'fv_hill', 'fv_schutte', 'fv_thelen' (p: activation, default 1)."},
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
  /* the simulation options (co_model.h CO_SIMOPT_LIST): defaults, ranges, docs */
  if (add_simopt_tables(m) < 0) return -1;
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
