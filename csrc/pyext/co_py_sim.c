/*
 * co_py_sim.c - chainopt._core.simulate, simulate_grad and simulate_batch: the options from the
 * keywords of CO_SIMOPT_LIST (co_py_args.c), the integration with the GIL released, and the
 * results as a dict and numpy arrays; failures raise the package's exceptions.
 */
#include "co_py.h"

#include <limits.h>
#include <math.h>
#include <string.h>

/* ---------------------------------------------------------------------------------------------
 * Simulation
 * ------------------------------------------------------------------------------------------- */
/* chainopt.errors.IntegrationError and ModelError: the package's one exception family */
PyObject *ChainoptError;
PyObject *IntegrationError;
PyObject *ModelError;

/* the info dict of a simulation result (steals nothing) */
static PyObject *result_info(const co_simresult *r, int na) {
  npy_intp d2[2] = {2, na};
  PyArrayObject *mtw = (PyArrayObject *)PyArray_SimpleNew(2, d2, NPY_DOUBLE);
  if (!mtw) return NULL;
  for (int leg = 0; leg < 2; leg++)
    for (int i = 0; i < na; i++) ((double *)PyArray_DATA(mtw))[leg * na + i] = r->mt_work[leg][i];
  return Py_BuildValue(
      "{s:d,s:(dd),s:(dd),s:(dd),s:N,s:(dd),s:(dd),s:(ll),s:(ll),s:(ll),s:(ll),s:(ll),s:(ll),"
      "s:(ll),s:(ll),s:l,s:l,s:(ll),s:l,s:(ii),s:(ii),s:i,s:(dd),s:(dd),s:(dd)}",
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
      "legs_integrated", r->legs_integrated, "drift", r->drift[0], r->drift[1], "contraction",
      r->contraction[0], r->contraction[1], "start_offset", r->start_offset[0],
      r->start_offset[1]);
}

/* raise the exception of a failed co_simulate / co_simulate_sens: ValueError for a bad argument,
 * ModelError for what the model cannot do, IntegrationError(message, time, crank angle, status
 * name) when the integrator failed (the forward pass, the periodic test or the adjoint's
 * backward pass: callers tell them apart by the status, not the text), ChainoptError otherwise */
static void raise_sim_error(int st, const char *err, const co_simresult *r) {
  if (st == CO_ERR_NOMEM) {
    PyErr_SetString(PyExc_MemoryError, err);
  } else if (st == CO_ERR_ARG) {
    PyErr_SetString(PyExc_ValueError, err);
  } else if (st == CO_ERR_MODEL) {
    PyErr_SetString(ModelError, err);
  } else if (st == CO_ERR_CVODE || st == CO_ERR_NONFINITE || st == CO_ERR_NONPERIODIC ||
             st == CO_ERR_ADJOINT) {
    PyObject *e = PyObject_CallFunction(IntegrationError, "sdds", err, r->fail_t, r->fail_theta,
                                        co_status_name(st));
    if (e) {
      PyErr_SetObject(IntegrationError, e);
      Py_DECREF(e);
    }
  } else {
    PyErr_SetString(ChainoptError, err);
  }
}

PyObject *py_simulate(PyObject *self, PyObject *args, PyObject *kw) {
  (void)self;
  static char *kwlist[] = {"model", "ring", "exc", "cadence_rpm",
                           CO_SIMOPT_LIST(CO_PY_KWNAMES_SIM_) "steady", NULL};
  PyObject *omodel, *oring, *oexc, *orpm;
  py_simopt_args sa;
  memset(&sa, 0, sizeof sa);
  if (!PyArg_ParseTupleAndKeywords(args, kw, "OOOO|$" CO_SIMOPT_LIST(CO_PY_KWFMT_SIM_) "O", kwlist,
                                   &omodel, &oring, &oexc, &orpm,
                                   CO_SIMOPT_LIST(CO_PY_KWPTR_SIM_) & sa.steady))
    return NULL;
  co_simopts opt;
  co_ring ring;
  if (check_model(omodel) || parse_simopts(&sa, orpm, &opt) || parse_ring(oring, &ring) ||
      parse_exc(oexc, opt.exc))
    return NULL;
  const int cycles = opt.cycles, spc = opt.samples_per_cycle;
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
PyObject *py_simulate_grad(PyObject *self, PyObject *args, PyObject *kw) {
  (void)self;
  static char *kwlist[] = {"model",     "ring",      "exc",      "cadence_rpm",
                           CO_SIMOPT_LIST(CO_PY_KWNAMES_OPT_) "steady",
                           "perimeter", "exc_grad",  "ring_grad", "errcon",
                           "central",   "ring_step", "threads",  "method",
                           "checkpoint_steps",       NULL};
  PyObject *omodel, *oring, *oexc, *orpm;
  py_simopt_args sa;
  memset(&sa, 0, sizeof sa);
  int exc_grad = 1, ring_grad = 1, errcon = 0, central = 0, threads = 1, checkpoint_steps = 0;
  double perimeter = 0.0, ring_step = 0.0;
  const char *method = "adjoint";
  if (!PyArg_ParseTupleAndKeywords(
          args, kw, "O!OOO|$" CO_SIMOPT_LIST(CO_PY_KWFMT_OPT_) "O" "dppppdi" "si", kwlist,
          &ModelType, &omodel, &oring, &oexc, &orpm, CO_SIMOPT_LIST(CO_PY_KWPTR_OPT_) & sa.steady,
          &perimeter, &exc_grad, &ring_grad, &errcon, &central, &ring_step, &threads, &method,
          &checkpoint_steps))
    return NULL;
  /* method: the adjoint (default: one backward integration per leg) or forward sensitivities */
  int adjoint;
  if (!strcmp(method, "adjoint")) {
    adjoint = 1;
  } else if (!strcmp(method, "forward")) {
    adjoint = 0;
  } else {
    PyErr_Format(PyExc_ValueError, "method = '%s' must be 'adjoint' or 'forward'", method);
    return NULL;
  }
  co_simopts opt;
  co_ring ring;
  if (parse_simopts(&sa, orpm, &opt) || parse_ring(oring, &ring) || parse_exc(oexc, opt.exc))
    return NULL;
  opt.samples_per_cycle = 0;
  opt.linsolver = CO_LS_ARROW;
  co_sensopts so = {exc_grad, ring_grad, perimeter, errcon,  central,
                    ring_step, threads,  adjoint,   checkpoint_steps};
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
  if (sinfo && adjoint) {
    PyObject *ainfo = Py_BuildValue("{s:s,s:(ll),s:(ll),s:(ll)}", "method", "adjoint",
                                    "adj_steps", sr->adj_steps[0], sr->adj_steps[1],
                                    "adj_checkpoints", sr->adj_checkpoints[0],
                                    sr->adj_checkpoints[1], "adj_bytes", sr->adj_bytes[0],
                                    sr->adj_bytes[1]);
    if (!ainfo || PyDict_Update(sinfo, ainfo)) Py_CLEAR(sinfo);
    Py_XDECREF(ainfo);
  } else if (sinfo) {
    PyObject *mname = PyUnicode_FromString("forward");
    if (!mname || PyDict_SetItemString(sinfo, "method", mname)) Py_CLEAR(sinfo);
    Py_XDECREF(mname);
  }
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
PyObject *py_simulate_batch(PyObject *self, PyObject *args, PyObject *kw) {
  (void)self;
  static char *kwlist[] = {"model", "rings", "excs", "cadence_rpm",
                           CO_SIMOPT_LIST(CO_PY_KWNAMES_OPT_) "steady", "threads", "residual",
                           NULL};
  PyObject *omodel, *orings, *oexcs, *orpm, *othreads = NULL;
  py_simopt_args sa;
  memset(&sa, 0, sizeof sa);
  int threads = 1, want_resid = 0;
  if (!PyArg_ParseTupleAndKeywords(args, kw, "OOOO|$" CO_SIMOPT_LIST(CO_PY_KWFMT_OPT_) "OOp",
                                   kwlist, &omodel, &orings, &oexcs, &orpm,
                                   CO_SIMOPT_LIST(CO_PY_KWPTR_OPT_) & sa.steady, &othreads,
                                   &want_resid))
    return NULL;
  co_simopts opt;
  if (check_model(omodel) || opt_int(othreads, "threads", &threads) ||
      parse_simopts(&sa, orpm, &opt))
    return NULL;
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
