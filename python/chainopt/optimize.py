"""Optimize excitations (and the chainring shape) for maximal mean crank power
(Rankin & Neptune 2008, sec. 2.3): ``optimize(rider, cadence_rpm, ring="free", method=...)``.

Methods: ``"sa"`` (Goffe et al. 1994 simulated annealing, the paper's; :mod:`chainopt.anneal`);
NLopt's algorithms by name -- global ``GN_CRS2_LM``, ``GN_ISRES``, ``GN_ESCH``, ``GN_DIRECT_L``,
``G_MLSL_LDS`` (with an LN_BOBYQA local optimizer), local derivative-free ``LN_BOBYQA``,
``LN_SBPLX``, ``LN_COBYLA``, local gradient-based ``LD_SLSQP``, ``LD_MMA``, ``LD_LBFGS``; and
``"pipeline"`` (a global NLopt method, then a local one from its best point;
``method="pipeline:GN_CRS2_LM+LN_BOBYQA"`` chooses them; ``"pipeline:sa+LN_BOBYQA"`` polishes
an annealing result locally with the last 20 % of the budget, ``"pipeline:sa+LD_SLSQP"`` with a
gradient method); ``"multistart:LD_SLSQP"`` (any LD method) runs the gradient method briefly
from ``x0`` and from random perturbations of it, then continues from the best point found
(``ms_options``, :data:`MULTISTART`).  Every objective evaluation is one call into C that
releases the GIL; SA evaluates its independent chains in one batch call on several threads.  A
failed simulation scores as infeasible (it is counted in ``nfail``, never aborts the run and
never becomes the result).

Gradient-based methods take the gradient of the mean crank power from CVODES forward
sensitivities (:func:`gradient`, ``chainopt._core.simulate_grad``) whenever NLopt asks for it
(SLSQP's line search asks for values only); an evaluation with the gradient costs about as much
wall time as ``grad_cost`` simulations (:class:`OptResult`; ``bench/bench_gradient.py``).
They run in the unit box z = (x - lower) / (upper - lower) with the objective scaled so that
the first steepest-ascent step is 5 % of the box (the start Hessian of SLSQP and L-BFGS is the
identity), and by default at CVODE tolerances of ``GRADIENT_RTOL``: at looser tolerances the
mean power scatters between neighbouring designs (the step sequence changes; along a line of
designs by 5e-3 of the power about a smooth curve at 1e-4, 1e-4 at 1e-5, 2e-5 at 1e-6), which
a line search cannot follow.  The convexity of the ring (:func:`chainopt.concavity`,
exponents <= 2) holds by the design bounds (:mod:`chainopt.design`), which every NLopt method
respects.

Checkpoints (``optimize(..., checkpoint=path)``): a long run saves its complete state to a file
at most every ``checkpoint_every`` seconds, atomically, and ``resume=True`` continues a killed
run to exactly the result of an uninterrupted one (see :func:`optimize`).
"""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from . import _checkpoint as ck
from . import _core  # noqa: F401 - re-exported (tests and scripts replace the core here too)
from . import _validate as V
from .anneal import anneal
from .chainring import Chainring
from .design import DesignSpace
from .errors import OptimizationError
from .simulate import ENERGY_RESIDUAL_MAX, RTOL_MAX, check_tolerances
from .excitation import Excitation
from .rider import Rider
# the objective and the NLopt drivers live in their own modules; their public names (and the
# private ones scripts used) stay importable from here
from .objective import (DEFAULT_RTOL, FAILED, GRADIENT_MAX_STEPS, GRADIENT_RTOL,  # noqa: F401
                        _INTERRUPTED, Objective, _BudgetSpent, _gradient, _guarded,
                        _Interrupted, _sigint_stops, _stop_message, gradient, verify_power)
from ._nlopt import (MULTISTART, NLOPT_GLOBAL, NLOPT_GRADIENT, NLOPT_LOCAL,  # noqa: F401
                     _multistart, _nlopt_grad_run, _nlopt_run)

METHODS = ("sa", "pipeline", "multistart") + NLOPT_GLOBAL + NLOPT_LOCAL + NLOPT_GRADIENT




@dataclass(frozen=True)
class OptResult:
    """Result of :func:`optimize`: the best ``ring`` and ``excitation``, their
    ``mean_crank_power`` [W] (re-simulated at a tolerance ten times tighter than the objective's,
    at most 1e-6: an optimizer favours points whose integration error is in its favour, so the
    objective's own value ``objective_power`` can be optimistic), the design vector ``x``,
    ``nfev`` evaluations (``nfail`` of them failed), ``message``, ``success``, ``history`` (array
    (k, 2) of evaluations and best objective value), ``method``, ``seed``, ``cadence_rpm``,
    ``wall_time`` [s]; for gradient-based methods ``ngrad``, ``grad_cost``, ``trace`` and
    ``sim_equivalents``."""

    ring: Chainring
    excitation: Excitation
    mean_crank_power: float
    x: np.ndarray
    nfev: int
    nfail: int
    message: str
    success: bool
    history: np.ndarray
    method: str
    seed: int
    cadence_rpm: float
    wall_time: float
    space: DesignSpace = field(repr=False, default=None)
    objective_power: float = math.nan
    interrupted: bool = False
    #: evaluations that also computed the gradient (gradient-based methods)
    ngrad: int = 0
    #: median wall time of this run's (successful) gradient evaluations / that of one simulation
    #: at the result (timed after the run at the same tolerances) [simulations]; nan without
    #: gradients
    grad_cost: float = math.nan
    #: (k, 4): evaluations, gradient evaluations, wall time [s] and best power [W] so far
    trace: np.ndarray = field(repr=False, default=None)
    #: evaluations rejected (scored as failed, counted in nfail) because their energy residual
    #: exceeded :data:`chainopt.simulate.ENERGY_RESIDUAL_MAX`
    ninaccurate: int = 0

    @property
    def sim_equivalents(self) -> float:
        """Cost of the run in simulations: plain evaluations + ngrad x grad_cost."""
        if self.ngrad == 0:
            return float(self.nfev)
        return float(self.nfev - self.ngrad + self.ngrad * self.grad_cost)


class _Progress:
    """A one-line progress report on stderr (terminal) or stdout (notebook)."""

    def __init__(self, total, label, enabled):
        self.total, self.label, self.enabled = total, label, enabled
        self.t0 = time.perf_counter()
        self.last = 0.0

    def __call__(self, nfev, fbest, x=None):
        if not self.enabled:
            return False
        now = time.perf_counter()
        if now - self.last < 0.5 and nfev < self.total:
            return False
        self.last = now
        frac = min(1.0, nfev / max(self.total, 1))
        bar = "#" * int(30 * frac)
        el = now - self.t0
        eta = el / frac - el if frac > 0 else float("nan")
        stream = sys.stdout if "ipykernel" in sys.modules else sys.stderr
        stream.write(f"\r{self.label} [{bar:30s}] {nfev}/{self.total} evals, best "
                     f"{fbest:8.2f} W, {el:6.0f} s elapsed, ~{eta:5.0f} s left")
        stream.flush()
        return False

    def close(self):
        if self.enabled:
            (sys.stdout if "ipykernel" in sys.modules else sys.stderr).write("\n")


def sa_schedule(n: int, max_evals: int, chains: int = 2, temperatures: int = 12) -> dict:
    """SA settings that fit a budget: Goffe's algorithm evaluates n NS NT points per
    temperature (NS = 20, NT = 5 recommended, i.e. 4500 for the paper's 45 variables), so a
    budget of a few thousand would never leave the first temperature.  chainopt scales NS and
    NT so that about ``temperatures`` temperatures fit the budget (per chain) and picks RT so the
    temperature falls by 100 over them; pass ``sa_options`` to :func:`optimize` to set them
    yourself (e.g. Goffe's NS = 20, NT = 5, RT = 0.85)."""
    per_temp = max(n, (max_evals // max(chains, 1)) // temperatures)
    nt = 2 if per_temp >= 4 * n else 1
    ns = max(1, per_temp // (n * nt))
    return {"ns": int(ns), "nt": int(nt), "rt": float(0.01 ** (1.0 / temperatures))}


#: sa_options keys: anneal() settings and vm_fraction (initial step lengths as a fraction of
#: each variable's range)
SA_OPTIONS = ("ns", "nt", "rt", "c", "neps", "eps", "T0", "vm", "vm_fraction")


def _check_sa_options(opts) -> None:
    if opts is None:
        return
    if not isinstance(opts, dict):
        raise TypeError(f"sa_options must be a dict or None, got {opts!r}")
    bad = sorted(set(opts) - set(SA_OPTIONS), key=str)
    if bad:
        raise TypeError(f"sa_options has unknown key(s) {', '.join(map(repr, bad))}; allowed: "
                        f"{', '.join(SA_OPTIONS)}")
    for k in ("ns", "nt", "neps"):
        if k in opts:
            V.integer(f"sa_options['{k}']", opts[k], lo=1)
    if "rt" in opts:
        V.real("sa_options['rt']", opts["rt"], lo=0, lo_open=True, hi=1, hi_open=True)
    if "c" in opts:
        V.real("sa_options['c']", opts["c"], lo=0, lo_open=True)
    if "eps" in opts:
        V.real("sa_options['eps']", opts["eps"], lo=0)
    if opts.get("T0") is not None:
        V.real("sa_options['T0']", opts["T0"], lo=0, lo_open=True)
    if opts.get("vm_fraction") is not None:
        V.real("sa_options['vm_fraction']", opts["vm_fraction"], lo=0, lo_open=True, hi=1)
    if opts.get("vm") is not None:
        vm = V.real_array("sa_options['vm']", opts["vm"])
        if np.any(vm <= 0):
            raise ValueError(f"sa_options['vm'] must be > 0, got {opts['vm']!r}")


def _global_share(global_method: str) -> float:
    """Share of a pipeline's budget given to its global stage: half after an NLopt global
    method; 80 % after simulated annealing, whose end point is already near an optimum."""
    return 0.8 if global_method == "sa" else 0.5


def _run_sa(obj, space, x0, budget, seed, chains, sa_options, bar, ckpt=None):
    opts = dict(sa_options or {})
    frac = opts.pop("vm_fraction", None)
    if frac is not None:
        opts["vm"] = float(frac) * (space.upper - space.lower)
    opts.update({k: v for k, v in sa_schedule(space.n, budget, chains or 2).items()
                 if k not in opts})
    if ckpt is not None:
        opts.update(checkpoint=ck.SAStage(ckpt), checkpoint_every=ckpt.every)
    return anneal(obj.batch, x0, space.lower, space.upper, seed=seed, max_evals=budget,
                  chains=chains or 2, callback=bar, **opts)


def optimize(rider: Rider, cadence_rpm: float = 90.0, ring="free", method: str = "sa", *,
             seed: int = 0, max_evals: int = 5000, x0=None, chains: int | None = None,
             threads: int | None = None, rtol: float | None = None, atol: float | None = None,
             mode: str = "chainline", progress: bool | None = None, sa_options=None,
             cycles: int = 4, checkpoint=None, checkpoint_every: float = 30.0,
             resume: bool = False, ms_options=None) -> OptResult:
    """Maximize the mean crank power of the analysed cycle over the excitation (and ring).

    ``ring``: ``"free"`` (the paper's 45 variables), ``"circular"`` or a fixed
    :class:`Chainring` of either kind (e.g. ``chainopt.rings.get("q-ring-ocp3")``); a fixed
    general (Fourier) ring needs ``mode="chainline"``.  ``method``: see :data:`METHODS`.
    ``max_evals``: evaluation budget.
    ``x0``: start design vector (default: the default excitation on the circular ring).
    ``chains``: independent SA chains run in lockstep, evaluated in one batch call (default 2;
    the result does not depend on ``threads``).
    ``rtol``/``atol``: CVODE tolerances of each evaluation (default :data:`DEFAULT_RTOL` =
    1e-5, which keeps the mean power within 1e-4 of a 1e-9 reference for circular and oval
    rings at 60-120 rpm, ``bench/bench_tolerance.py``; at 1e-4 the annealing found points whose
    power was 2-3 % above their true value: it optimizes the integration error; gradient-based
    methods and stages default to :data:`GRADIENT_RTOL`; atol defaults to rtol).
    ``max_evals`` counts evaluations, with or without a gradient: see ``OptResult.ngrad``,
    ``grad_cost`` and ``sim_equivalents`` for the cost of gradient-based runs.
    ``ms_options``: ``{"starts": k, "spread": s, "screen": f}`` of ``"multistart:..."``
    (:data:`MULTISTART`).  Reproducible for a given seed and thread
    count-independent (each point is simulated alone).  ``max_evals`` is a hard limit for
    every method and stage: ``nfev <= max_evals`` always (NLopt's own maxeval is backed by a cap
    in the objective).  Ctrl-C returns the best point so far, for every method, at the end of
    the evaluation in flight (in a pipeline it also skips the later stages; a second Ctrl-C
    raises KeyboardInterrupt at once).  Evaluations whose energy residual exceeds
    :data:`chainopt.ENERGY_RESIDUAL_MAX` score as failed (``OptResult.ninaccurate``).  ``sa_options``: simulated-annealing
    settings, a dict with keys from :data:`SA_OPTIONS` (``ns``, ``nt``, ``neps`` >= 1;
    ``0 < rt < 1``; ``c`` > 0; ``eps`` >= 0; ``T0`` > 0; ``vm`` > 0 per variable or
    ``vm_fraction`` in (0, 1] of each range); unset ones come from :func:`sa_schedule`.

    ``checkpoint``: path of a checkpoint file (None: no checkpoints).  The run's complete state
    is written to it atomically at a batch boundary at most every ``checkpoint_every`` seconds
    (default 30; 0 writes after every batch), and its result when it ends.  ``resume``: if the
    file holds this run, continue from it; a killed run resumed ends with exactly the result
    (x, power, nfev, nfail, history) of an uninterrupted run with the same seed, and a
    finished run returns its saved result at once.  Without a saved state the run starts
    afresh (and with ``resume=False`` it always does, replacing its saved state).  A file can
    hold several runs: each is stored under a key of everything that determines its course
    (rider, cadence, ring, method, seed, budget, x0, chains, tolerances, mode, cycles,
    ``sa_options``; not ``threads``), so a sequence of optimizations such as
    :func:`chainopt.study.optimal_ring` can share one file, and a run whose settings changed
    never picks up another run's state.  The file is locked while a run writes it: a second
    writer gets :class:`chainopt.CheckpointError` ("in use by another run (pid N)").  A tampered
    or corrupted checkpoint is a CheckpointError on resume; with ``resume=False`` an unusable
    file is set aside as ``<file>.bad`` with a :class:`chainopt.ChainoptWarning`; a resume that
    finds no entry for its settings warns how the closest saved run differs
    (:mod:`chainopt._checkpoint`).

    What is resumable: simulated annealing (``"sa"`` and the first stage of
    ``"pipeline:sa+..."``) from its saved state (points, values, step lengths, temperatures,
    acceptance counts, loop positions, random generator states, history and the objective's
    counters).  NLopt keeps its state inside the library, so NLopt methods and stages are
    resumed by replay: the saved log of their evaluations (a digest of each point and its
    power) is fed back to a fresh NLopt run with the same seed, which repeats the interrupted
    run's steps without simulating, then continues.  If the replayed run asks for a different
    point (e.g. another NLopt version), :class:`chainopt.CheckpointError` is raised instead
    of continuing a different run.  Ctrl-C does not write a checkpoint: the last periodic
    one stays resumable.  Gradient-based methods and stages (``LD_*``, ``"multistart"``,
    ``"pipeline:...+LD_..."``) do not checkpoint: ``checkpoint`` with them is a ValueError.
    """
    if not isinstance(rider, Rider):
        raise TypeError(f"rider must be a chainopt.Rider, got {type(rider).__name__}")
    cadence_rpm = V.real("cadence_rpm", cadence_rpm, lo=0, lo_open=True, hi=400.0)
    seed = V.integer("seed", seed, lo=0)
    max_evals = V.integer("max_evals", max_evals, lo=1)
    if not isinstance(method, str):
        raise TypeError(f"method must be a str, one of {', '.join(map(repr, METHODS))} "
                        f"(optionally 'pipeline:GLOBAL+LOCAL'), got {method!r}")
    m = method.split(":")[0]
    V.choice("method", m, METHODS)
    uses_grad = m in NLOPT_GRADIENT
    if m == "pipeline":
        stages = method.split(":")[1].split("+") if ":" in method else ["GN_CRS2_LM",
                                                                          "LN_BOBYQA"]
        if len(stages) != 2 or ":" in method[len("pipeline:"):]:
            raise ValueError(f"method must be 'pipeline' or 'pipeline:GLOBAL+LOCAL' (GLOBAL one "
                             f"of {', '.join(NLOPT_GLOBAL + ('sa',))}; LOCAL one of "
                             f"{', '.join(NLOPT_LOCAL + NLOPT_GRADIENT)}), got {method!r}")
        V.choice("pipeline global method", stages[0], NLOPT_GLOBAL + ("sa",))
        V.choice("pipeline local method", stages[1], NLOPT_LOCAL + NLOPT_GRADIENT)
        uses_grad = stages[1] in NLOPT_GRADIENT
    elif m == "multistart":
        ms_alg = method.split(":", 1)[1] if ":" in method else "LD_SLSQP"
        V.choice("multistart method", ms_alg, NLOPT_GRADIENT)
        uses_grad = True
    elif ":" in method:
        raise ValueError(f"method {m!r} takes no ':' options, got {method!r}")
    if ms_options is not None and not isinstance(ms_options, dict):
        raise TypeError(f"ms_options must be a dict or None, got {ms_options!r}")
    if chains is not None:
        chains = V.integer("chains", chains, lo=1, hi=1024)
    if threads is not None:
        threads = V.integer("threads", threads, lo=1, hi=256)
    # the derivative-free tolerances, and those of the gradient-based methods and stages
    if rtol is None:
        free_rtol, grad_rtol = DEFAULT_RTOL, GRADIENT_RTOL
    else:
        free_rtol = grad_rtol = check_tolerances(rtol, RTOL_MAX)[0]
    if atol is None:
        free_atol, grad_atol = free_rtol, grad_rtol
    else:
        free_atol = grad_atol = check_tolerances(RTOL_MAX, atol)[1]
    only_grad = m in NLOPT_GRADIENT or m == "multistart"
    rtol, atol = (grad_rtol, grad_atol) if only_grad else (free_rtol, free_atol)
    V.choice("mode", mode, ("chainline", "paper"))
    cycles = V.integer("cycles", cycles, lo=1, hi=1000)
    if progress is not None:
        V.boolean("progress", progress)
    _check_sa_options(sa_options)
    checkpoint_every = V.real("checkpoint_every", checkpoint_every, lo=0.0)
    if checkpoint is not None and not isinstance(checkpoint, (str, os.PathLike)):
        raise TypeError(f"checkpoint must be a file path or None, got {checkpoint!r}")
    if checkpoint is not None and not os.fspath(checkpoint).strip():
        raise ValueError(f"checkpoint must name a file, got {checkpoint!r}")
    if not isinstance(resume, (bool, np.bool_)):
        raise TypeError(f"resume must be True or False, got {resume!r}")
    if resume and checkpoint is None:
        raise ValueError("resume=True needs checkpoint=<path of the checkpoint file>")
    if checkpoint is not None and uses_grad:
        raise ValueError(f"method {method!r} uses gradients, whose runs do not checkpoint: "
                         "pass checkpoint=None")
    space = DesignSpace(ring=ring)
    x0 = space.circle_start() if x0 is None else space.check(x0, "x0")
    if sa_options and sa_options.get("vm") is not None and \
            np.shape(sa_options["vm"]) not in ((space.n,), ()):
        raise ValueError(f"sa_options['vm'] must have shape ({space.n},), got "
                         f"{np.shape(sa_options['vm'])}")
    threads = threads or os.cpu_count() or 1
    obj = Objective(rider, cadence_rpm, space, rtol=rtol, atol=atol, threads=threads, mode=mode,
                    cycles=cycles)
    ckpt = None
    try:
        if checkpoint is not None:
            settings = ck.optimize_settings(rider, cadence_rpm, ring, method, seed, max_evals, x0,
                                            chains, rtol, atol, mode, sa_options, cycles)
            ckpt = ck.RunCheckpoint(checkpoint, settings, checkpoint_every, bool(resume), obj)
            done = ckpt.entry.get("done")
            if done is not None:
                obj.ninaccurate = int(done.get("ninaccurate", 0))
                return _result(obj, space, np.asarray(done["x"], float),
                               float(done["mean_crank_power"]),
                               int(done["nfev"]), int(done["nfail"]), done["message"],
                               bool(done["success"]), done["history"], method, seed, cadence_rpm,
                               float(ckpt.entry.get("wall_time", 0.0)),
                               done.get("verified_power"))
        if progress is None:
            progress = sys.stderr.isatty() or "ipykernel" in sys.modules
        bar = _Progress(max_evals, f"{method} {cadence_rpm:g} rpm", progress)
        obj.limit = max_evals  # a hard cap for every method and stage
        with _sigint_stops(obj):
            t0 = time.perf_counter()
            hist = []
            success, msg = False, ""
            after = ckpt.after_eval if ckpt is not None else None
            if m == "sa":
                res = _run_sa(obj, space, x0, max_evals, seed, chains, sa_options, bar, ckpt)
                msg, success = res.message, res.converged
                hist = res.history
                interrupted = res.interrupted
            elif m == "pipeline":
                g, loc = stages
                gbudget = int(round(max_evals * _global_share(g)))
                if g == "sa":
                    res = _run_sa(obj, space, x0, gbudget, seed, chains, sa_options, bar, ckpt)
                    msg1, interrupted = res.message, res.interrupted
                    hist.extend(res.history)
                    if ckpt is not None and not interrupted and ckpt.start_nlopt():
                        # the annealing stage is over: a resumed run does not repeat it
                        ckpt.write()
                else:
                    if ckpt is not None:
                        ckpt.start_nlopt()
                    _, msg1, _ = _nlopt_run(g, obj, x0, space.lower, space.upper, gbudget, seed,
                                            hist, after_eval=after)
                    interrupted = msg1 == _INTERRUPTED
                if interrupted:
                    msg, success = f"{g}: {msg1}; {loc} skipped", False
                else:
                    start = obj.best[1] if obj.best[1] is not None else x0
                    if loc in NLOPT_GRADIENT:
                        # the local stage re-evaluates its start at its own tolerances: the
                        # global stage's best value (a maximum over evaluations at looser
                        # tolerances) is not comparable with its values
                        obj.rtol, obj.atol = grad_rtol, grad_atol
                        global_best, obj.best = obj.best, (-math.inf, None)
                        xl, msg2, ok = _nlopt_grad_run(loc, obj, start, space.lower, space.upper,
                                                       max_evals - obj.nfev, hist)
                        if obj.best[1] is None:
                            obj.best = global_best
                    else:
                        xl, msg2, ok = _nlopt_run(loc, obj, start, space.lower, space.upper,
                                                  max_evals - obj.nfev, seed, hist,
                                                  after_eval=after)
                    msg, success = f"{g}: {msg1}; {loc}: {msg2}", ok
                    interrupted = msg2 == _INTERRUPTED
            elif m == "multistart":
                msg, success = _multistart(ms_alg, obj, space, x0, max_evals, seed, hist,
                                           ms_options)
                interrupted = _INTERRUPTED in msg
            elif m in NLOPT_GRADIENT:
                _, msg, success = _nlopt_grad_run(m, obj, x0, space.lower, space.upper,
                                                  max_evals, hist)
                interrupted = msg == _INTERRUPTED
            else:
                if ckpt is not None:
                    ckpt.start_nlopt()
                _, msg, success = _nlopt_run(m, obj, x0, space.lower, space.upper, max_evals,
                                             seed, hist, after_eval=after)
                interrupted = msg == _INTERRUPTED
        bar.close()
        wall = time.perf_counter() - t0
        fbest, xbest = obj.best
        if xbest is None:
            if obj.nfev == 0:
                raise OptimizationError(
                    "the optimization evaluated no point" + (" (interrupted by Ctrl-C before the "
                                                             "first evaluation)" if obj.interrupt
                                                             else f" ({msg})"))
            raise OptimizationError(f"every one of the {obj.nfev} evaluations failed (each "
                                    "simulation of a design failed; see chainopt.simulate for why)")
        verified = verify_power(obj, xbest)
        if ckpt is not None:
            wall = ckpt.wall0 + time.perf_counter() - ckpt.t0
            if not interrupted:
                h = [tuple(e) for e in hist] if hist else [(obj.nfev, fbest)]
                ckpt.entry = {"done": {"x": xbest, "mean_crank_power": fbest, "nfev": obj.nfev,
                                       "nfail": obj.nfail, "message": msg,
                                       "success": bool(success), "history": h,
                                       "verified_power": verified,
                                       "ninaccurate": obj.ninaccurate}}
                ckpt.write()
                wall = ckpt.entry["wall_time"]
        grad_cost = math.nan
        if obj.grad_times:
            grad_cost = float(np.median(obj.grad_times)) / obj.sim_time(xbest)
        return _result(obj, space, xbest, fbest, obj.nfev, obj.nfail, msg, success, hist, method,
                       seed, cadence_rpm, wall, verified, ngrad=obj.ngrad, grad_cost=grad_cost,
                       trace=np.array(obj.trace, float).reshape(-1, 4))

    finally:
        if ckpt is not None:
            ckpt.close()  # the checkpoint file's lock

def _result(obj, space, xbest, fbest, nfev, nfail, msg, success, hist, method, seed, cadence_rpm,
            wall, verified=None, ngrad=0, grad_cost=math.nan, trace=None) -> OptResult:
    exc, best_ring = space.decode(np.clip(xbest, space.lower, space.upper))
    h = np.array(hist if len(hist) else [(nfev, fbest)], float).reshape(-1, 2)
    if verified is None:
        verified = verify_power(obj, xbest)
    verified = float(verified)
    if not math.isfinite(verified):
        verified = fbest
        msg += "; the re-simulation of the best point at a tighter tolerance failed"
    elif abs(verified / fbest - 1.0) > 1e-3:
        msg += (f"; the best point re-simulated at a tighter tolerance gives {verified:.2f} W, "
                f"not {fbest:.2f} W: rtol = {obj.rtol:g} is too loose for it")
    if obj.ninaccurate:
        msg += (f"; {obj.ninaccurate} evaluations scored as failed because their energy "
                f"residual exceeded {ENERGY_RESIDUAL_MAX:g} (rtol = {obj.rtol:g} too loose there)")
    return OptResult(ring=best_ring, excitation=exc, mean_crank_power=verified, x=xbest,
                     nfev=nfev, nfail=nfail, message=msg, success=bool(success),
                     history=h, method=method, seed=seed, cadence_rpm=cadence_rpm,
                     wall_time=wall, space=space, objective_power=fbest,
                     interrupted=_INTERRUPTED in msg, ngrad=ngrad, grad_cost=grad_cost,
                     trace=trace, ninaccurate=obj.ninaccurate)
