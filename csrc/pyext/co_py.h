/*
 * co_py.h - what the files of the CPython extension chainopt._core share:
 *   _coremodule.c  the module: method table, constants and tables, muscle-curve kernels
 *   co_py_args.c   argument conversion and checks (every message names the argument), rings,
 *                  excitations and the simulation options of CO_SIMOPT_LIST
 *   co_py_ring.c   chainring and crank-motion functions
 *   co_py_model.c  the Model type (a co_model filled from the spec dict of chainopt.Rider)
 *   co_py_sim.c    simulate, simulate_grad, simulate_batch
 * Only these files include Python.h and numpy.
 */
#ifndef CHAINOPT_CO_PY_H
#define CHAINOPT_CO_PY_H

#define PY_SSIZE_T_CLEAN
#define _POSIX_C_SOURCE 199309L
#include <Python.h>
/* one numpy C-API table for the whole extension, imported by _coremodule.c */
#define PY_ARRAY_UNIQUE_SYMBOL chainopt_core_ARRAY_API
#ifndef CO_PY_IMPORT_ARRAY
#define NO_IMPORT_ARRAY
#endif
#include <numpy/arrayobject.h>

#include "chainopt/chainopt.h"
#include "chainopt/co_model.h"

#define ERRSZ 512

/* ---- argument helpers (co_py_args.c) -------------------------------------------------------- */
int parse_double(PyObject *obj, const char *name, double *out);
int parse_finite(PyObject *obj, const char *name, double *out);
int parse_long_range(PyObject *obj, const char *name, long lo, long hi, long *out);
int parse_int(PyObject *obj, const char *name, int *out);
/* optional arguments: NULL (not given) or None keeps the default */
int opt_int(PyObject *obj, const char *name, int *out);
int opt_double(PyObject *obj, const char *name, double *out);
int opt_long(PyObject *obj, const char *name, long *out);
PyArrayObject *get_array_nd(PyObject *obj, const char *name, int ndim);
PyArrayObject *get_array1d(PyObject *obj, const char *name);
int doubles_to_ints(const double *v, npy_intp n, const char *name, int lo, int hi, int *out);
PyArrayObject *new_array1d(npy_intp n);
/* Apply fn(ctx, x[i], &a[i], &b[i]) over a 1-D real array (GIL released); returns (a, b). */
typedef void (*map2_fn)(const void *ctx, double x, double *a, double *b);
PyObject *map_array2(PyObject *ox, const char *name, map2_fn fn, const void *ctx);
/* ring: a sequence (a, b, n1, n2, phi) (superellipse) or a Fourier-ring dict */
int parse_ring(PyObject *obj, co_ring *ring);
int parse_mode(PyObject *obj, co_radius_mode *mode);
int parse_mode_run(PyObject *omode, PyObject *orun, co_radius_mode *mode, double *run);
int parse_exc(PyObject *o, double exc[CO_NEXC]);

/* ---- the simulation options of CO_SIMOPT_LIST as keyword arguments (co_py_args.c) ----------- */
/* the objects given for each option's keyword (NULL: not given), and steady=(cycles_min,
 * cycles_max, cycle_tol) */
typedef struct py_simopt_args {
#define CO_PY_SIMOPT_SLOT_(name, type, parse, def, lo, hi, bounds, when, kw, doc) PyObject *name;
  CO_SIMOPT_LIST(CO_PY_SIMOPT_SLOT_)
#undef CO_PY_SIMOPT_SLOT_
  PyObject *steady;
} py_simopt_args;

/* The keywords of one function class, for PyArg_ParseTupleAndKeywords: the names
 * (CO_PY_KWNAMES_SIM_), the format letters (CO_PY_KWFMT_SIM_) and the pointers into a
 * py_simopt_args named `sa` (CO_PY_KWPTR_SIM_); SIM: simulate (every keyword of the list), OPT:
 * simulate_grad and simulate_batch (kw ALL only). */
#define CO_PY_IF_SIM_ALL(...) __VA_ARGS__
#define CO_PY_IF_SIM_SIM(...) __VA_ARGS__
#define CO_PY_IF_SIM_NONE(...)
#define CO_PY_IF_OPT_ALL(...) __VA_ARGS__
#define CO_PY_IF_OPT_SIM(...)
#define CO_PY_IF_OPT_NONE(...)
#define CO_PY_KWNAMES_SIM_(name, type, parse, def, lo, hi, bounds, when, kw, doc) \
  CO_PY_IF_SIM_##kw(#name, )
#define CO_PY_KWFMT_SIM_(name, type, parse, def, lo, hi, bounds, when, kw, doc) \
  CO_PY_IF_SIM_##kw("O")
#define CO_PY_KWPTR_SIM_(name, type, parse, def, lo, hi, bounds, when, kw, doc) \
  CO_PY_IF_SIM_##kw(&sa.name, )
#define CO_PY_KWNAMES_OPT_(name, type, parse, def, lo, hi, bounds, when, kw, doc) \
  CO_PY_IF_OPT_##kw(#name, )
#define CO_PY_KWFMT_OPT_(name, type, parse, def, lo, hi, bounds, when, kw, doc) \
  CO_PY_IF_OPT_##kw("O")
#define CO_PY_KWPTR_OPT_(name, type, parse, def, lo, hi, bounds, when, kw, doc) \
  CO_PY_IF_OPT_##kw(&sa.name, )

/* opt = co_simopts_default() with cadence_rpm and every option given in `a` (None keeps the
 * default); the ranges are checked by the core (co_simopts_check) */
int parse_simopts(const py_simopt_args *a, PyObject *orpm, co_simopts *opt);
/* module attributes SIMOPT_DEFAULTS (name -> default), SIMOPT_RANGES (name -> (lo, hi)) and
 * SIMOPT_DOCS (name -> doc) of every option */
int add_simopt_tables(PyObject *module);

/* ---- the Model type (co_py_model.c) --------------------------------------------------------- */
typedef struct {
  PyObject_HEAD co_model *m;
} ModelObject;
extern PyTypeObject ModelType;
int check_model(PyObject *obj);

/* ---- simulation (co_py_sim.c) --------------------------------------------------------------- */
/* chainopt.errors.ChainoptError, IntegrationError and ModelError (set by the module) */
extern PyObject *ChainoptError;
extern PyObject *IntegrationError;
extern PyObject *ModelError;
PyObject *py_simulate(PyObject *self, PyObject *args, PyObject *kw);
PyObject *py_simulate_grad(PyObject *self, PyObject *args, PyObject *kw);
PyObject *py_simulate_batch(PyObject *self, PyObject *args, PyObject *kw);

/* ---- ring and crank functions (co_py_ring.c) ------------------------------------------------ */
PyObject *py_ring_check(PyObject *self, PyObject *arg);
PyObject *py_ring_concavity(PyObject *self, PyObject *args);
PyObject *py_ring_perimeter(PyObject *self, PyObject *arg);
PyObject *py_ring_normalize(PyObject *self, PyObject *args);
PyObject *py_ring_points(PyObject *self, PyObject *args);
PyObject *py_ring_support(PyObject *self, PyObject *args);
PyObject *py_ring_fourier_min(PyObject *self, PyObject *arg);
PyObject *py_ring_radius(PyObject *self, PyObject *args, PyObject *kw);
PyObject *py_ring_describe(PyObject *self, PyObject *args, PyObject *kw);
PyObject *py_crank_info(PyObject *self, PyObject *args, PyObject *kw);
PyObject *py_crank_time(PyObject *self, PyObject *args, PyObject *kw);
PyObject *py_crank_motion(PyObject *self, PyObject *args, PyObject *kw);

#endif
