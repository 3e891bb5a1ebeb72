"""Parameter studies on any :class:`concurrent.futures.Executor`: one machine or a cluster.

A study is a list of *tasks* (plain dicts) and a *task function* that turns one task into one
result.  :func:`grid` builds the tasks as the Cartesian product of axes; :func:`map_study` runs
the function over them on an executor and returns the results in task order::

    from concurrent.futures import ThreadPoolExecutor
    import chainopt
    from chainopt import parallel

    tasks = parallel.grid(cadence_rpm=[60, 90, 120],
                          ring=[chainopt.Chainring.circular(), chainopt.paper_optimum(90)],
                          tau_factor=[0.5, 1.0, 1.5])
    power = parallel.map_study(parallel.simulate_task, tasks)          # local process pool
    rows = parallel.run_study(tasks, parallel.simulate_task, executor="threads")

Executors: ``None`` or ``"processes"`` (a local :class:`~concurrent.futures.ProcessPoolExecutor`
with the ``spawn`` start method, one worker per core, created and shut down by the call),
``"threads"`` (a :class:`~concurrent.futures.ThreadPoolExecutor`: the C simulation releases the
GIL, so threads run simulations in parallel), ``"serial"`` (in the calling thread), or any
executor object -- e.g. Dask's ``distributed.Client(...).get_executor()`` for a cluster
(``docs/parallel.md``).  An executor passed in is used as it is and left running.

Reproducibility: every task is computed alone from its own inputs (a simulation or an
optimization with its own seed; the optimizer's results do not depend on its thread count), so
the results are identical -- the same floats, in the same order -- on every executor.  The ready
task functions therefore return no wall times.

Task functions must be importable top-level functions and tasks must pickle (for process pools
and clusters): :class:`~chainopt.Rider`, :class:`~chainopt.Chainring` and
:class:`~chainopt.Excitation` do (a Rider is about 26 kB pickled; its C model is rebuilt in the
worker in about 2 ms).  Task keys understood by :func:`simulate_task` and
:func:`optimal_ring_task` are listed in their docstrings; keys a function does not know raise a
ValueError, so a misspelt axis is not silently ignored.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import functools
import itertools
import math
import multiprocessing
import os
from collections.abc import Callable, Iterable, Mapping

import numpy as np

from .chainring import Chainring
from ._progress import Bar
from .errors import ChainoptError
from .excitation import Excitation
from .rider import Rider

__all__ = ["grid", "map_study", "run_study", "simulate_task", "optimal_ring_task",
           "task_rider", "StudyError", "RIDER_FIELDS"]

#: Rider fields a task may set directly (applied with :meth:`Rider.with_`).
RIDER_FIELDS = tuple(f.name for f in dataclasses.fields(Rider) if f.name not in ("model", "wraps"))

_AXIS_TYPES = (list, tuple, range, np.ndarray)


# ------------------------------------------------------------------------------ building tasks
def grid(**axes) -> list[dict]:
    """The Cartesian product of the axes as a list of task dicts, the last axis varying
    fastest (``itertools.product`` order).

    Each keyword is an axis: a list, tuple, range or 1-D numpy array gives its values; any other
    value (a number, a string, a :class:`Rider`, a :class:`Chainring`, a dict ...) is the same
    in every task.  ``grid(cadence_rpm=[60, 90], seed=range(3), cycles=4)`` gives 6 tasks.
    An empty axis gives no tasks.
    """
    names, values = [], []
    for name, v in axes.items():
        names.append(name)
        if isinstance(v, np.ndarray):
            if v.ndim != 1:
                raise ValueError(f"axis {name!r} must be 1-D, got an array of shape {v.shape}")
            values.append([x.item() if isinstance(x, np.generic) else x for x in v])
        elif isinstance(v, _AXIS_TYPES):
            values.append(list(v))
        else:
            values.append([v])
    return [dict(zip(names, combo)) for combo in itertools.product(*values)]


# ------------------------------------------------------------------------------ running them
#: seconds between a pool worker's looks at whether its parent process still runs
PARENT_POLL_S = 1.0


def _exit_with_parent(parent_pid: int) -> None:
    """Pool worker initializer: a daemon thread ends the worker once its parent has gone (its
    parent pid changes), so that a study stopped by a signal the parent cannot catch (SIGTERM,
    SIGKILL) leaves no worker running on, still writing its task's checkpoints."""
    import threading
    import time

    def watch():
        while os.getppid() == parent_pid:
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="chainopt-parent-watch").start()


def process_pool(workers: int) -> cf.ProcessPoolExecutor:
    """A local process pool of ``workers`` processes (the ``spawn`` start method) whose workers
    end when the process that made it ends (:func:`_exit_with_parent`)."""
    return cf.ProcessPoolExecutor(max_workers=workers,
                                  mp_context=multiprocessing.get_context("spawn"),
                                  initializer=_exit_with_parent, initargs=(os.getpid(),))


def _make_executor(executor, ntasks):
    """(executor, owned) for the ``executor`` argument of :func:`map_study`."""
    workers = max(1, min(os.cpu_count() or 1, ntasks))
    if executor is None or executor == "processes":
        return process_pool(workers), True
    if executor == "threads":
        return cf.ThreadPoolExecutor(max_workers=workers), True
    if executor == "serial":
        return None, False
    if isinstance(executor, str):
        raise ValueError(f"executor must be 'processes', 'threads', 'serial', None or an "
                         f"Executor, got {executor!r}")
    if not callable(getattr(executor, "submit", None)):
        raise TypeError(f"executor must have a submit(fn, *args) method (a "
                        f"concurrent.futures.Executor), got {type(executor).__name__}")
    return executor, False


class _Bar(Bar):
    """progress=True: a tqdm bar of the finished tasks."""

    def __init__(self, total):
        super().__init__(total, "study", True, unit="task")

    def __call__(self, done, total):
        super().__call__(done)
        if done >= total:
            self.close()


def map_study(fn: Callable, tasks: Iterable, executor=None,
              progress: bool | Callable[[int, int], object] | None = None) -> list:
    """``[fn(task) for task in tasks]``, computed on ``executor``; results in task order.

    ``executor``: ``None``/``"processes"`` (local spawn process pool, one worker per core),
    ``"threads"``, ``"serial"``, or an executor object with ``submit`` (any
    :class:`concurrent.futures.Executor`, Dask's ``Client.get_executor()``, ...); an object
    passed in is not shut down.  ``progress``: ``True`` for a tqdm bar, or a callable
    ``progress(done, total)`` called in the calling thread after each finished task.

    If a task raises, the remaining unstarted tasks are cancelled and the exception is raised
    here with the index of the failing task in its message (the ready task functions catch
    integration failures themselves and return NaN power, so one bad point does not stop a
    study).
    """
    tasks = list(tasks)
    n = len(tasks)
    if progress is True:
        progress = _Bar(n)
    elif progress is not None and progress is not False and not callable(progress):
        raise TypeError(f"progress must be a bool or a callable(done, total), got {progress!r}")
    report = progress if callable(progress) else None
    if n == 0:
        return []
    ex, owned = _make_executor(executor, n)
    results = [None] * n
    if ex is None:
        for i, task in enumerate(tasks):
            results[i] = _call(fn, task, i)
            if report:
                report(i + 1, n)
        return results
    try:
        futures = {ex.submit(fn, task): i for i, task in enumerate(tasks)}
        done = 0
        try:
            for fut in cf.as_completed(futures):
                i = futures[fut]
                try:
                    results[i] = fut.result()
                except Exception as exc:
                    raise StudyError(f"task {i} failed: {type(exc).__name__}: {exc}",
                                     index=i) from exc
                done += 1
                if report:
                    report(done, n)
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise
    finally:
        if owned:
            ex.shutdown(wait=True, cancel_futures=True)
    return results


def _call(fn, task, i):
    try:
        return fn(task)
    except Exception as exc:
        raise StudyError(f"task {i} failed: {type(exc).__name__}: {exc}", index=i) from exc


class StudyError(ChainoptError, RuntimeError):
    """A task of a study raised; ``index`` is its position in the task list, ``__cause__`` the
    original exception."""

    def __init__(self, message, index):
        super().__init__(message)
        self.index = index


def run_study(tasks: Iterable, fn: Callable = None, executor=None, progress=None) -> list[dict]:
    """:func:`map_study` with each result merged into its task: a list of records
    ``{**task, **result}`` when ``fn`` returns a dict (result keys win), else
    ``{**task, "result": result}``.  ``fn`` defaults to :func:`simulate_task`."""
    tasks = list(tasks)
    fn = simulate_task if fn is None else fn
    out = []
    for task, res in zip(tasks, map_study(fn, tasks, executor=executor, progress=progress)):
        rec = dict(task)
        if isinstance(res, Mapping):
            rec.update(res)
        else:
            rec["result"] = res
        out.append(rec)
    return out


# ------------------------------------------------------------------------------ task functions
@functools.lru_cache(maxsize=1)
def _default_rider() -> Rider:
    return Rider.default()


def _check_keys(task, allowed, fname):
    if not isinstance(task, Mapping):
        raise TypeError(f"{fname}: a task must be a dict, got {type(task).__name__}")
    extra = sorted(set(task) - set(allowed) - set(RIDER_FIELDS))
    if extra:
        raise ValueError(f"{fname}: unknown task keys {extra}; allowed: {sorted(allowed)} and "
                         f"the Rider fields {list(RIDER_FIELDS)}")


def task_rider(task: Mapping) -> Rider:
    """The rider of a task: ``task["rider"]`` (default :meth:`Rider.default`), with any
    :data:`RIDER_FIELDS` keys of the task applied by :meth:`Rider.with_` (e.g. ``tau_act`` [s],
    ``hip_y`` [m], ``passive``), then both time constants scaled by ``tau_factor`` (default 1;
    the paper's sensitivity analysis scales both)."""
    rider = task.get("rider")
    if rider is None:
        rider = _default_rider()
    if not isinstance(rider, Rider):
        raise TypeError(f"task['rider'] must be a chainopt.Rider, got {type(rider).__name__}")
    changes = {k: task[k] for k in RIDER_FIELDS if k in task}
    f = task.get("tau_factor", 1.0)
    if isinstance(f, bool) or not isinstance(f, (int, float)) or not (f > 0 and math.isfinite(f)):
        raise ValueError(f"tau_factor must be a finite number > 0, got {f!r}")
    if f != 1.0:
        changes["tau_act"] = changes.get("tau_act", rider.tau_act) * f
        changes["tau_deact"] = changes.get("tau_deact", rider.tau_deact) * f
    return rider.with_(**changes) if changes else rider


_SIM_KEYS = ("rider", "tau_factor", "ring", "excitation", "cadence_rpm", "cycles", "rtol",
             "atol", "mode", "linear_solver", "label", "seed")


def simulate_task(task: Mapping) -> dict:
    """Mean crank power of one simulation (:func:`chainopt.simulate`, ``record=False``).

    Task keys (all optional): ``rider`` (:class:`Rider`) and Rider fields / ``tau_factor`` (see
    :func:`task_rider`); ``ring`` (:class:`Chainring`, default circular 42T); ``excitation``
    (:class:`Excitation` or a 40-vector, default pattern); ``cadence_rpm`` (90); ``cycles`` (4);
    ``rtol``, ``atol`` (1e-5); ``mode`` ('chainline'); ``linear_solver`` ('arrow'); ``label``
    and ``seed`` are carried along and ignored.

    Returns ``{"mean_crank_power": W, "leg_mean_power": [right, left] W, "period": s,
    "nsteps": [right, left], "error": None}``; when the integration fails the powers are NaN and
    ``error`` holds the message (bad arguments still raise).
    """
    from .simulate import IntegrationError, simulate

    _check_keys(task, _SIM_KEYS, "simulate_task")
    rider = task_rider(task)
    ring = task.get("ring")
    ring = Chainring.circular() if ring is None else ring
    exc = task.get("excitation")
    if exc is not None and not isinstance(exc, Excitation):
        try:
            exc = Excitation.from_vector(exc)
        except (TypeError, ValueError) as err:
            raise type(err)(f"task['excitation'] must be an Excitation or its 40 parameters: "
                            f"{err}") from None
    if not isinstance(ring, Chainring):
        raise TypeError(f"task['ring'] must be a chainopt.Chainring or None, got {ring!r} "
                        f"({type(ring).__name__})"[:300])
    kw = {k: task[k] for k in ("cycles", "rtol", "atol", "mode", "linear_solver") if k in task}
    try:
        res = simulate(rider, ring, exc, cadence_rpm=task.get("cadence_rpm", 90.0),
                       record=False, **kw)
    except IntegrationError as err:
        return {"mean_crank_power": math.nan, "leg_mean_power": [math.nan, math.nan],
                "period": math.nan, "nsteps": [0, 0], "error": str(err)}
    return {"mean_crank_power": res.mean_crank_power,
            "leg_mean_power": [float(v) for v in res.leg_mean_power], "period": res.period,
            "nsteps": [int(v) for v in res.stats["nsteps"]], "error": None}


_OPT_KEYS = ("rider", "tau_factor", "cadence_rpm", "method", "max_evals", "seed", "threads",
             "chains", "rtol", "atol", "cycles", "mode", "sa_options", "label")


def optimal_ring_task(task: Mapping) -> dict:
    """The paper's comparison at one cadence (:func:`chainopt.study.optimal_ring`): circular
    optimum, then a circular and a free-ring arm with the same further budget.

    Task keys (all optional): ``rider`` and Rider fields / ``tau_factor`` (:func:`task_rider`);
    ``cadence_rpm`` (90); ``method`` ('sa'); ``max_evals`` (400 per arm); ``seed`` (0);
    ``threads`` (C threads per batch, default 1 -- one per worker process; results do not depend
    on it); ``chains``, ``rtol``, ``atol``, ``cycles``, ``mode``, ``sa_options`` as in
    :func:`chainopt.optimize`; ``label`` is ignored.

    Returns a dict of plain values: ``circular_W``, ``optimal_W`` [W], ``gain_percent``,
    ``ratio``, ``orientation_deg`` (None for a circle), ``ring`` (a, b [m], n1, n2, phi_deg),
    ``x_circular``, ``x_free`` (design vectors), ``nfev``, ``nfail`` (all three optimizations).
    """
    from .study import optimal_ring

    _check_keys(task, _OPT_KEYS, "optimal_ring_task")
    rider = task_rider(task)
    kw = {k: task[k] for k in ("chains", "rtol", "atol", "cycles", "mode", "sa_options")
          if k in task}
    st = optimal_ring(rider, task.get("cadence_rpm", 90.0), method=task.get("method", "sa"),
                      max_evals=task.get("max_evals", 400), seed=task.get("seed", 0),
                      progress=False, threads=task.get("threads", 1), **kw)
    ring = st.free.ring
    runs = [r for r in (st.circular_first, st.circular, st.free) if r is not None]
    return {"circular_W": st.circular.mean_crank_power, "optimal_W": st.free.mean_crank_power,
            "gain_percent": st.gain_percent, "ratio": ring.ratio,
            "orientation_deg": None if ring.is_circular else ring.orientation_deg,
            "ring": {"a": ring.a, "b": ring.b, "n1": ring.n1, "n2": ring.n2,
                     "phi_deg": math.degrees(ring.phi)},
            "x_circular": [float(v) for v in st.circular.x],
            "x_free": [float(v) for v in st.free.x],
            "nfev": sum(r.nfev for r in runs), "nfail": sum(r.nfail for r in runs)}
