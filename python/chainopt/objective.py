"""The objective of the optimizations: the mean crank power of design vectors (one C call per point
or batch), its gradient by the CVODES adjoint, the re-simulation of a result at a
tighter tolerance, and the CVODE tolerances the optimizers use.

:class:`Objective` is what every optimizer of :mod:`chainopt.optimize` calls: it counts
evaluations against a hard budget, scores failed and energy-inaccurate simulations as failed
(:data:`FAILED`), keeps the best point, logs evaluations for checkpoints and replays them on
resume.  :func:`gradient` is the public gradient of one design vector.
"""

from __future__ import annotations

import collections
import contextlib
import math
import os
import signal
import threading
import time
import warnings

import numpy as np

from . import _checkpoint as ck
from . import _core
from . import _validate as V
from .design import N_EXC, DesignSpace
from .errors import AccuracyError, ChainoptError, ChainoptWarning, IntegrationError
from .simulate import DEFAULT_CYCLES, ENERGY_RESIDUAL_MAX, EnergyAccount, check_tolerances
from .rider import Rider

#: score of a point whose simulation failed [W]
FAILED = -1.0e4
_INTERRUPTED = "interrupted (Ctrl-C): best point so far"
#: CVODE rtol = atol of derivative-free methods unless given (``bench/bench_tolerance.py``)
DEFAULT_RTOL = 1e-5
#: CVODE rtol = atol of gradient-based methods (and of :func:`gradient`) unless given
GRADIENT_RTOL = 1e-6


#: largest change of the foot angle over the analysed revolution [rad] of a design an optimizer
#: accepts on the default path, cycles="steady" (larger: scored as failed, counted in
#: ``nfail``; its gradient stages keep the limit on their fixed revolutions).  A motion that
#: drifts toward another orbit can hold its power for revolutions: a 90-rpm circular design of
#: an annealing start drifted by 0.44-0.78 deg a revolution (7.7e-3 to 1.4e-2 rad) while its
#: power stayed within 1e-4 from revolution 3 to 4, then fell by 2.5 % by revolution 10.  The
#: committed optima of docs/reproduce drift by at most 0.003 deg (5e-5 rad) at revolution 4.
#: A larger change that shrinks to at most ``_core.SIMOPT_DEFAULTS["drift_decay"]`` (0.7) of
#: the revolution before's is a settling transient and passes: 120-rpm optima settle by a factor
#: 0.2-0.43 a revolution and can still move 0.057 deg over the 6th, while the drifting design
#: above changed by 0.48, 0.44, then 0.48 deg (factors 0.93 and 1.08).
DRIFT_MAX = 1e-3
#: :attr:`IntegrationError.status` of a failed backward pass of the adjoint method
#: (co_adjoint.c; chainopt.h)
ADJOINT_FAILED = "CO_ERR_ADJOINT"
#: :attr:`IntegrationError.status` of a motion that fails the drift limit (co_simulate.c;
#: chainopt.h)
NONPERIODIC = "CO_ERR_NONPERIODIC"


def path_kwargs(cycles, one_leg: bool = False, drift_max: float | None = None) -> dict:
    """The C core's keywords of an integration path: ``"steady"`` (the default path: steady
    revolutions of one leg where the symmetry holds, the C defaults; docs/model.md,
    "Integration") or a number of revolutions of both legs (4: the paper's path), or with
    ``one_leg`` of one leg where the symmetry holds (a fixed count: the smooth path of the
    gradient stage of method "converge")."""
    extra = {} if drift_max is None else {"drift_max": float(drift_max)}
    if cycles == "steady":
        return {"cycles": 0, **extra}
    return {"cycles": int(cycles), "one_leg": int(bool(one_leg)), **extra}


def check_cycles(cycles):
    """``cycles`` as "steady" or an int in [1, 1000], or ValueError/TypeError."""
    if isinstance(cycles, str):
        return V.choice("cycles", cycles, ("steady",))
    return V.integer("cycles", cycles, lo=1, hi=1000)
#: CVODE step limit per leg of the optimizers' gradient evaluations: ~15 times the steps of a
#: normal one at GRADIENT_RTOL (~1200 per leg), so that a design whose dynamics turn very stiff
#: fails in seconds instead of integrating 45 sensitivities over 200 000 tiny steps
GRADIENT_MAX_STEPS = 20000
#: CVODE rtol = atol of the gradient stage of method "converge": the restarts stop on a relative
#: gain of 1e-5, which needs the power's scatter between neighbouring designs well below it
#: (about 2e-5 at 1e-6, see chainopt.optimize's module notes; tighter at 1e-7)
CONVERGE_RTOL = 1e-7
#: relative slack of the max_ratio constraint: a point whose ratio exceeds max_ratio by more
#: than this fraction is infeasible (NLopt's SLSQP meets its constraints to about 1e-8)
RATIO_TOL = 1e-6


class _BudgetSpent(Exception):
    """An evaluation was asked for beyond the budget of the run or of its current stage."""


class _Interrupted(KeyboardInterrupt):
    """Ctrl-C was pressed during an optimization (raised at the next evaluation)."""


@contextlib.contextmanager
def _sigint_stops(obj):
    """While active, Ctrl-C (SIGINT) does not raise wherever the interpreter happens to be
    (inside NLopt's wrapper that leaves the optimizer calling on with an exception set: NLopt's
    CRS2 keeps evaluating its population after a forced stop) but sets ``obj.interrupt``; the
    next evaluation then raises :class:`_Interrupted`, which every driver turns into a clean
    stop with the best point so far.  A second Ctrl-C raises KeyboardInterrupt at once.  Only
    in the main thread (elsewhere Python delivers no signals), and not where SIGINT is ignored
    (a background job)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    prev = signal.getsignal(signal.SIGINT)
    if prev in (signal.SIG_IGN, None):
        yield
        return

    def handler(signum, frame):
        if obj.interrupt:
            signal.signal(signal.SIGINT, prev)
            raise KeyboardInterrupt
        obj.interrupt = True

    signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, prev)


def _guarded(obj, fn):
    """The NLopt callback around ``fn(z, grad)``: an exhausted budget or Ctrl-C stops NLopt
    (nlopt.ForcedStop), and any later call is answered at once without simulating (some NLopt
    methods call on after a forced stop)."""
    import nlopt

    halted = [False]

    def f(z, grad):
        if halted[0]:
            return 0.0
        try:
            return fn(z, grad)
        except (_BudgetSpent, _Interrupted) as exc:
            halted[0] = True
            raise nlopt.ForcedStop(str(exc) or type(exc).__name__) from None
        except BaseException:
            halted[0] = True  # NLopt re-raises it when it returns
            raise

    return f


def _stop_message(obj) -> str:
    return _INTERRUPTED if obj.interrupt else "maxeval reached"



class Objective:
    """Mean crank power of design vectors, one C call per point or batch.

    ``limit``: the number of evaluations after which any further one raises
    :class:`_BudgetSpent` (None: no limit); :meth:`stage` narrows it for one stage of a run.

    ``max_ratio``: the largest ring ratio Dmax / Dmin allowed (None: any).  A point beyond it
    (by more than :data:`RATIO_TOL`) never becomes the best point; while ``reject_infeasible``
    (the annealing and derivative-free methods) it is not simulated at all but scored as failed
    (counted in nfail), while a gradient stage (which hands NLopt the constraint itself) gets its
    value."""

    def __init__(self, rider: Rider, cadence_rpm: float, space: DesignSpace, *, rtol=1e-5,
                 atol=1e-5, cycles=DEFAULT_CYCLES, mode="chainline", threads=None,
                 max_ratio=None):
        self.rider, self.space = rider, space
        self.max_ratio = None if max_ratio is None or not space.free_ring else float(max_ratio)
        self.reject_infeasible = True
        #: (x, power, gradient) of the last successful gradient evaluation
        self.last_grad = None
        #: whether the last gradient evaluation failed on the drift limit (DRIFT_MAX)
        self.last_nonperiodic = False
        self.cadence_rpm, self.rtol, self.atol, self.cycles, self.mode = (
            cadence_rpm, rtol, atol, check_cycles(cycles), mode)
        self.one_leg = False
        # on the default path only: a count of revolutions given is analysed as it is (one
        # revolution from the initial state is a transient by definition)
        self.drift_max = DRIFT_MAX if self.cycles == "steady" else None
        self._path = path_kwargs(self.cycles, drift_max=self.drift_max)
        self.threads = threads or os.cpu_count() or 1
        fixed = None if space.free_ring else space.fixed_ring()
        if fixed is not None:
            fixed.check_mode(mode)
        # a fixed general ring is passed once, shared by every point of a batch; superellipse
        # rings (free, circular, fixed) go as an (m, 5) array as they always have
        self._shared_ring = fixed.params if fixed is not None and fixed.support else None
        self.nfev = 0
        self.nfail = 0
        self.ngrad = 0
        self.ninaccurate = 0    # evaluations rejected for their energy residual (in nfail)
        self.limit = None      # hard cap on nfev (the run's max_evals)
        self.interrupt = False  # Ctrl-C seen (set by _sigint_stops)
        self.stop = None  # an object with is_set() (threading.Event): set, it stops as Ctrl-C
        self.on_eval = None  # called as on_eval(nfev, best power) after each evaluation
        self.time_grad = 0.0
        self.grad_times = []  # wall time of each successful gradient evaluation [s]
        self.best = (-math.inf, None)
        self.t0 = time.perf_counter()
        self.trace = []  # (nfev, ngrad, seconds since t0, best power)
        self.log = None  # [digest of x, power, failed] per evaluation while recording
        self._replay = collections.deque()

    @contextlib.contextmanager
    def stage(self, budget: int):
        """Within the block at most ``budget`` more evaluations (and never past ``limit``)."""
        outer = self.limit
        cap = self.nfev + int(budget)
        self.limit = cap if outer is None else min(outer, cap)
        try:
            yield
        finally:
            self.limit = outer

    def left(self) -> int | None:
        """Evaluations left under ``limit`` (None: no limit)."""
        return None if self.limit is None else max(0, self.limit - self.nfev)

    def _admit(self, k: int) -> None:
        if self.stop is not None and self.stop.is_set():
            self.interrupt = True
        if self.interrupt:
            raise _Interrupted("interrupted (Ctrl-C)")
        if self.limit is not None and self.nfev + k > self.limit:
            raise _BudgetSpent(f"evaluation budget spent ({self.limit})")

    def _record(self):
        self.trace.append((self.nfev, self.ngrad, time.perf_counter() - self.t0, self.best[0]))
        if self.on_eval is not None:
            self.on_eval(self.nfev, self.best[0])

    def _rings(self, X):
        """The rings argument of a batch call for the points X."""
        if self._shared_ring is not None:
            return self._shared_ring
        return np.array([self.space.ring_params(x) for x in X])

    # ---- counters and the evaluation log (checkpoints)
    def state(self) -> dict:
        return {"nfev": self.nfev, "nfail": self.nfail, "ninaccurate": self.ninaccurate,
                "best_f": self.best[0], "best_x": self.best[1]}

    def set_state(self, d: dict) -> None:
        self.nfev, self.nfail = int(d["nfev"]), int(d["nfail"])
        self.ninaccurate = int(d["ninaccurate"])
        self.best = (float(d["best_f"]),
                     None if d["best_x"] is None else np.array(d["best_x"], float))

    def record(self, replay=()) -> None:
        """Log every evaluation from now on; the first ones are taken from ``replay`` (the log
        of an interrupted run) instead of being simulated, after checking that they are asked
        for the same points."""
        self.log = [list(e) for e in replay]
        self._replay = collections.deque(self.log)

    @property
    def replaying(self) -> bool:
        return bool(self._replay)

    def _replayed(self, X):
        if len(self._replay) < len(X):
            raise ck.CheckpointError("the checkpoint's evaluation log ends inside a batch")
        p, st = np.empty(len(X)), np.zeros(len(X), int)
        for i, x in enumerate(X):
            digest, value, failed = self._replay.popleft()
            self.ninaccurate += failed == "inaccurate"
            if digest != ck.x_digest(x):
                raise ck.CheckpointError(
                    f"resuming from the checkpoint: evaluation {self.nfev + i + 1} asks for a "
                    "different point than the interrupted run did, so the optimizer did not "
                    "repeat itself (another NLopt version?); delete the checkpoint file or pass "
                    "resume=False")
            p[i], st[i] = float(value), int(bool(failed))
        return p, st

    def batch(self, X) -> np.ndarray:
        X = np.atleast_2d(np.asarray(X, float))
        self._admit(len(X))
        feasible = np.array([self.feasible(x) for x in X], bool)
        if self._replay:
            p, st = self._replayed(X)
        else:
            p, st = np.full(len(X), np.nan), np.full(len(X), -200)
            # points beyond max_ratio are scored as failed without simulating them (status -200)
            run = feasible if self.reject_infeasible else np.ones(len(X), bool)
            if run.any():
                p[run], st[run] = self._simulate(X[run])
            if self.log is not None:
                self.log.extend([ck.x_digest(x), float(v),
                                 "inaccurate" if s == -100 else bool(s != 0)]
                                for x, v, s in zip(X, p, st))
        self.nfev += len(X)
        self.nfail += int(np.sum(st != 0))
        ok = np.isfinite(p) & feasible
        i = int(np.argmax(np.where(ok, p, -np.inf))) if ok.any() else -1
        if i >= 0 and p[i] > self.best[0]:
            self.best = (float(p[i]), X[i].copy())
        self._record()
        return p

    def feasible(self, x) -> bool:
        """True unless the ring of x exceeds ``max_ratio`` by more than :data:`RATIO_TOL`."""
        if self.max_ratio is None:
            return True
        return self.space.ring_ratio(x) <= self.max_ratio * (1.0 + RATIO_TOL)

    def _simulate(self, X):
        """(power with NaN for failures, status) of the points X, simulated in one batch call;
        status -100 marks a point whose energy residual is too large."""
        rings = self._rings(X)
        excs = np.array([self.space.exc_vector(x) for x in X])
        p, st, resid = _core.simulate_batch(self.rider.core, rings, excs, self.cadence_rpm,
                                            threads=self.threads, **self._path,
                                            mode=self.mode, rtol=self.rtol, atol=self.atol,
                                            residual=True)
        # a point whose energy balance does not close is not trusted: an optimizer would
        # favour its integration error (scored as failed, counted in ninaccurate)
        bad = (st == 0) & ~(resid <= ENERGY_RESIDUAL_MAX)
        self.ninaccurate += int(bad.sum())
        st = np.where(bad, -100, st)
        return np.where(st == 0, p, np.nan), st

    def __call__(self, x) -> float:
        v = self.batch(np.asarray(x)[None, :])[0]
        return float(v) if np.isfinite(v) else FAILED

    def set_path(self, cycles, one_leg: bool = False) -> None:
        """Switch the integration path of later evaluations (:func:`path_kwargs`)."""
        self.cycles, self.one_leg = check_cycles(cycles), bool(one_leg)
        self._path = path_kwargs(self.cycles, self.one_leg, self.drift_max)

    def value_and_grad(self, x) -> tuple[float, np.ndarray]:
        """Mean crank power [W] of design vector x and its gradient dP/dx [W per unit of each
        design variable: per unit A, per cycle fraction of mu and sigma, per unit n, per unit
        relative scale a and b, per unit ring exponent, per degree of phi] by the CVODES
        adjoint (:func:`gradient`).  A failed simulation returns (FAILED, zeros)."""
        x = np.asarray(x, float)
        self._admit(1)
        t = time.perf_counter()
        try:
            p, g, resid = _gradient(self.rider, self.space, self.cadence_rpm, x,
                                    rtol=self.rtol, atol=self.atol, cycles=self.cycles,
                                    one_leg=self.one_leg, drift_max=self.drift_max,
                                    mode=self.mode, threads=min(2, self.threads),
                                    max_steps=GRADIENT_MAX_STEPS)
            if resid > ENERGY_RESIDUAL_MAX:
                self.ninaccurate += 1
                p = math.nan
            self.last_nonperiodic = False
        except (ChainoptError, ValueError) as e:
            p, g = math.nan, None
            # the drift limit's error: the motion has not settled within the path's revolutions
            self.last_nonperiodic = getattr(e, "status", None) == NONPERIODIC
        dt = time.perf_counter() - t
        self.time_grad += dt
        self.nfev += 1
        self.ngrad += 1
        if not np.isfinite(p):
            self.nfail += 1
            self._record()
            return FAILED, np.zeros(self.space.n)
        self.grad_times.append(dt)
        self.last_grad = (x.copy(), float(p), g)
        if p > self.best[0] and self.feasible(x):
            self.best = (float(p), x.copy())
        self._record()
        return float(p), g

    def sim_time(self, x, repeat: int = 3) -> float:
        """Median wall time [s] of one plain simulation of x (not counted in nfev)."""
        rings, exc = self._rings([x]), self.space.exc_vector(x)
        ts = []
        for _ in range(repeat):
            t = time.perf_counter()
            _core.simulate_batch(self.rider.core, rings, np.array([exc]),
                                 self.cadence_rpm, threads=1, **self._path, mode=self.mode,
                                 rtol=self.rtol, atol=self.atol)
            ts.append(time.perf_counter() - t)
        return float(np.median(ts))


def _gradient(rider, space, cadence_rpm, x, *, rtol, atol, cycles, mode, threads,
              max_steps=200000, one_leg=False, drift_max=None):
    """(power [W], dP/dx) of design vector x of `space` (chain rule in :func:`gradient`)."""
    x = space.check(x)
    exc = space.exc_vector(x)  # mu wrapped into [0, 1): d(wrapped)/dmu = 1
    if space.free_ring:
        a, b, n1, n2, phi_deg = space.ring5(x)
        raw, perimeter = (a, b, n1, n2, math.radians(phi_deg)), space.teeth * space.pitch
    else:
        raw, perimeter = space.fixed_ring().params, 0.0
    kw = dict(**path_kwargs(cycles, one_leg, drift_max), mode=mode, rtol=rtol, atol=atol,
              perimeter=perimeter, ring_grad=space.free_ring, threads=threads,
              max_steps=max_steps)
    try:
        info, g = _core.simulate_grad(rider.core, raw, exc, cadence_rpm, **kw)
    except IntegrationError as e:
        if e.status != ADJOINT_FAILED:
            raise
        # where the adjoint's backward pass fails (co_adjoint.c), its cross-check, the forward
        # sensitivities, gives the gradient: docs/model_sensitivity's saddle +2 cm free ring at
        # 90 rpm, whose best design's backward pass failed in the spin-up revolutions at
        # rtol 1e-7 (4 revolutions of one leg), where the forward one ran (2.6 s against the
        # adjoint's 8.8 s to fail)
        info, g = _core.simulate_grad(rider.core, raw, exc, cadence_rpm, **kw, method="forward")
    if space.free_ring:
        g = g.copy()
        g[N_EXC + 4] *= math.pi / 180.0  # phi in degrees in x, radians in C
        # the ellipse keeps dP/da, dP/db, dP/dphi (n1 = n2 = 1 are not design variables)
        g = np.r_[g[:N_EXC], g[N_EXC:][list(space.ring_index)]]
    return (float(sum(info["mean_power"])), g,
            EnergyAccount.from_info(info).relative_residual)


def gradient(rider: Rider, cadence_rpm: float, x, ring="free", *, rtol: float = GRADIENT_RTOL,
             atol: float | None = None, cycles=DEFAULT_CYCLES, mode: str = "chainline",
             threads: int = 2, max_steps: int = 200000) -> tuple[float, np.ndarray]:
    """Mean crank power [W] of design vector ``x`` (:class:`chainopt.design.DesignSpace` of
    ``ring``: ``"free"``, ``"circular"`` or a fixed :class:`Chainring`) and its gradient
    dP/dx (same layout as x) [W per unit of each variable; per degree for ``ring.phi_deg``].

    The gradient comes from the CVODES adjoint of the simulation (one backward pass for all 40
    or 45 parameters; ``_core.simulate_grad(method="forward")`` gives forward sensitivities,
    the cross-check, and stands in where the adjoint's backward pass fails); through the
    design mapping it includes the perimeter normalization of free rings (only a/b matters:
    a dP/da + b dP/db = 0) and the wrap of mu into [0, 1).
    ``rtol``/``atol``: CVODE tolerances (atol defaults to rtol); the gradient agrees with
    central differences of tightly integrated powers to 4.4e-5 of its norm (worst component)
    at rtol 1e-9 and to 4.0e-4 at the default 1e-6 (``tests/test_sensitivity.py``,
    ``tests/test_adjoint.py``).  ``cycles``: "steady" (the default path) or a number of
    revolutions of both legs (4: the paper's path).  ``threads``: 1 or 2 (the legs in
    parallel).
    ``max_steps``: CVODE step limit per leg.  Raises ``chainopt._core.IntegrationError`` if the
    simulation fails.
    """
    if not isinstance(rider, Rider):
        raise TypeError(f"rider must be a chainopt.Rider, got {type(rider).__name__}")
    cadence_rpm = V.real("cadence_rpm", cadence_rpm, lo=0, lo_open=True, hi=400.0)
    rtol, atol = check_tolerances(rtol, rtol if atol is None else atol)
    cycles = check_cycles(cycles)
    threads = V.integer("threads", threads, lo=1, hi=2)
    max_steps = V.integer("max_steps", max_steps, lo=10)
    space = DesignSpace(ring=ring)
    p, g, resid = _gradient(rider, space, cadence_rpm, space.check(x), rtol=rtol,
                            atol=atol, cycles=cycles, mode=mode, threads=threads,
                            max_steps=max_steps)
    if resid > ENERGY_RESIDUAL_MAX:
        warnings.warn(f"the energy balance of the analysed cycle closes only to {resid:.2e} of "
                      f"the crank work (more than ENERGY_RESIDUAL_MAX = "
                      f"{ENERGY_RESIDUAL_MAX:g}): power and gradient may be inaccurate; use a "
                      f"tighter rtol (now {rtol:g})", ChainoptWarning, stacklevel=2)
    return p, g


def verify_power(obj: "Objective", x) -> float:
    """Mean crank power of design ``x`` re-simulated at rtol = atol = min(obj.rtol / 10, 1e-6)
    (nan if that simulation fails).  Raises :class:`chainopt.AccuracyError` if even that
    simulation's energy balance does not close to :data:`ENERGY_RESIDUAL_MAX`: its power would
    mislead."""
    rt = min(obj.rtol / 10.0, 1e-6)
    return _resimulate(obj, x, rt, obj._path, f"the best point re-simulated at rtol = {rt:g}")


def _resimulate(obj: "Objective", x, rtol: float, path: dict, what: str) -> float:
    """Mean crank power of design ``x`` on the integration ``path`` (the C core's keywords) at
    rtol = atol ``rtol``, one point alone (nan if the simulation fails); AccuracyError naming
    ``what`` when its energy balance does not close to ENERGY_RESIDUAL_MAX."""
    space = obj.space
    rings = (obj._shared_ring if obj._shared_ring is not None
             else np.array([space.ring_params(x)]))
    p, st, resid = _core.simulate_batch(obj.rider.core, rings,
                                        np.array([space.exc_vector(x)]), obj.cadence_rpm,
                                        threads=1, **path, mode=obj.mode, rtol=rtol,
                                        atol=rtol, residual=True)
    if st[0] != 0:
        return math.nan
    if not resid[0] <= ENERGY_RESIDUAL_MAX:
        raise AccuracyError(f"{what} gives {float(p[0]):.2f} W, but its energy balance closes "
                            f"only to {resid[0]:.2e} of the crank work (ENERGY_RESIDUAL_MAX = "
                            f"{ENERGY_RESIDUAL_MAX:g}): the result cannot be trusted")
    return float(p[0])


#: the periodic power of method "converge"'s start ends (:func:`periodic_power`): both legs
#: integrated, each from the paper's initial state, for this many revolutions at CVODE rtol =
#: atol PERIODIC_RTOL, the last one analysed.  Measured on docs/reproduce's former 120-rpm
#: ellipse optimum (ratio 2.23), whose left leg settles slowly from its initial state: 1055.6,
#: 1068.2, 1073.9, 1073.7 and 1073.6 W after 4, 6, 8, 10 and 14 revolutions (rtol 1e-7); 10
#: is within 1e-4 of 14 there, and 4 to 14 agree within 2e-6 on motions that settle.  The
#: check holds both legs to the drift limit (DRIFT_MAX, a settling transient passing): the
#: former best of docs/model_sensitivity's Davy & Audu ellipse at 90 rpm (999.75 W after 10
#: revolutions) has a right leg that settles and a left leg that leaves the orbit -- its foot
#: angle changed by 0.12, 0.22 and 1.57 deg over the 8th, 10th and 14th revolutions, and the
#: leg could not reach the pedal in the 15th; every other run's best of that study passes
PERIODIC_CYCLES = 10
PERIODIC_RTOL = 1e-7


def periodic_power(obj: "Objective", x, cycles: int = PERIODIC_CYCLES,
                   rtol: float = PERIODIC_RTOL) -> float:
    """Mean crank power of design ``x`` on an independent path: both legs integrated (no
    symmetry assumed), ``cycles`` revolutions at rtol = atol ``rtol``, the last analysed (nan
    if the simulation fails).  What a start of method "converge" is judged by: a motion that
    settles slowly from its initial state scores its settled power, whatever path its gradient
    stage used; a leg whose foot angle changes by more than :data:`DRIFT_MAX` over the last
    revolution, not shrinking like a settling transient, fails it (nan).  Raises
    :class:`chainopt.AccuracyError` when the energy balance does not close to
    :data:`ENERGY_RESIDUAL_MAX`."""
    return _resimulate(obj, x, rtol, {"cycles": int(cycles), "one_leg": 0,
                                      "drift_max": DRIFT_MAX},
                       f"the periodic check ({cycles} revolutions, rtol = {rtol:g})")


#: a variable within this fraction of its range from a bound is at that bound (certificates)
BOUND_TOL = 1e-6


def bounds_held(space, x, gz):
    """``(hold, at_lower)``: which variables of ``x`` sit on a bound (within
    :data:`BOUND_TOL` of their range) with the gradient ``gz`` (any positive scaling)
    pointing out of the box, and which of the bounds is the lower one."""
    z = (np.asarray(x, float) - space.lower) / (space.upper - space.lower)
    at_lo, at_hi = z <= BOUND_TOL, z >= 1.0 - BOUND_TOL
    return (at_lo & (gz < 0)) | (at_hi & (gz > 0)), at_lo


def projected_gradient(space, x, g, power, *, max_ratio=None, constraint_grad=None):
    """The projected-gradient norm of a maximum and the bounds that hold it:
    ``(norm, active)``.

    Scaling (derived): the gradient in the unit box, dP/dz_i = dP/dx_i (upper_i - lower_i),
    divided by |P|; so the norm is the relative power gain per unit step across the box, and a
    step of 1 % of every range along the projected gradient gains about 0.01 x norm of the power
    (to first order).  Projection: a component whose variable is at a bound (within
    :data:`BOUND_TOL` of its range) and whose gradient points out of the box is zeroed (the
    bound holds it; it is listed in ``active`` as ``"NAME lower"`` / ``"NAME upper"``).  With
    ``max_ratio`` and the ring's ratio at it (within 1e-6) and the constraint's gradient
    ``constraint_grad`` (in the unit box) pointing along the power's, the component along the
    constraint gradient is removed as well (``"ratio <= MAX"`` in ``active``; the
    multiplier of one active constraint, derived from the KKT conditions)."""
    x = np.asarray(x, float)
    w = space.upper - space.lower
    gz = np.asarray(g, float) * w / max(abs(float(power)), 1e-300)
    hold, at_lo = bounds_held(space, x, gz)
    active = [f"{space.names[i]} {'lower' if at_lo[i] else 'upper'}" for i in np.flatnonzero(hold)]
    pg = np.where(hold, 0.0, gz)
    if max_ratio is not None and constraint_grad is not None and space.free_ring:
        c = np.where(hold, 0.0, np.asarray(constraint_grad, float))
        at_limit = space.ring_ratio(x) >= max_ratio * (1.0 - 1e-6)
        if at_limit and float(c @ c) > 0 and float(pg @ c) > 0:
            pg = pg - (float(pg @ c) / float(c @ c)) * c
            active.append(f"ratio <= {max_ratio:g}")
    return float(np.linalg.norm(pg)), tuple(active)
