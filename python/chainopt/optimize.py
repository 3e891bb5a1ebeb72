"""Optimize excitations (and the chainring shape) for maximal mean crank power
(Rankin & Neptune 2008, sec. 2.3): ``optimize(rider, cadence_rpm, ring="free", method=...)``.

The default method, ``"converge"`` (:data:`CONVERGE`), runs several starts (6: full effort at
the EMG timing, :meth:`DesignSpace.effort_start`, and seeded 5 % perturbations of it; the
paper's annealing before each with ``cv_options={"global": "sa"}``; more, up to 12, until 3
end within 0.1 % of the best), each converged by
``LD_SLSQP`` on the CVODES gradient at rtol 1e-7, restarted until the last restart gains less
than 1e-5 of the power and either the projected gradient on the bounds is below 1e-3 or no step
along it gains 1e-5 (a certifying line search); the best start is the result, and every
result carries a :class:`Certificate` (projected gradient, active bounds, last gain, starts
within 0.1 % of the best) and the end point of every start (:class:`StartEnd`).
``ring="ellipse"`` optimizes an ellipse (a, b, phi; n1 = n2 = 1); ``max_ratio`` limits the
ring's ratio Dmax / Dmin (an inequality constraint of the gradient methods, a rejection of
points beyond it for the others).  The objective lives in :mod:`chainopt.objective`, the NLopt
drivers in :mod:`chainopt._nlopt`; their names are importable from here as well.

Other methods: ``"sa"`` (Goffe et al. 1994 simulated annealing, the paper's; :mod:`chainopt.anneal`);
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

import dataclasses
import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

from . import _checkpoint as ck
from . import _core  # noqa: F401 - re-exported (tests and scripts replace the core here too)
from . import _validate as V
from .anneal import anneal
from .chainring import Chainring
from .design import N_EXC, DesignSpace
from .errors import AccuracyError, OptimizationError
from .simulate import ENERGY_RESIDUAL_MAX, RTOL_MAX, SIMOPT_DEFAULTS, check_tolerances
from .excitation import Excitation
from .rider import Rider
# the objective and the NLopt drivers live in their own modules; their public names (and the
# private ones scripts used) stay importable from here
from .objective import (CONVERGE_RTOL, DEFAULT_RTOL, FAILED, GRADIENT_MAX_STEPS,  # noqa: F401
                        GRADIENT_RTOL, RATIO_TOL, _INTERRUPTED, Objective, _BudgetSpent,
                        _gradient, _guarded, _Interrupted, _sigint_stops, _stop_message,
                        PERIODIC_RTOL, _resimulate, check_cycles, gradient, path_kwargs,
                        periodic_power, projected_gradient, verify_power)
from ._progress import Bar, interactive
from ._nlopt import (MULTISTART, NLOPT_GLOBAL, NLOPT_GRADIENT, NLOPT_LOCAL,  # noqa: F401
                     _multistart, _nlopt_grad_run, _nlopt_run, ratio_constraint)

METHODS = ("converge", "sa", "pipeline", "multistart") + NLOPT_GLOBAL + NLOPT_LOCAL + \
    NLOPT_GRADIENT
#: the default method of :func:`optimize` and of the studies
DEFAULT_METHOD = "converge"
#: method "converge" (``cv_options``): ``starts`` starts (6 by default), the first from x0
#: (default: :meth:`DesignSpace.effort_start`, full effort at the EMG timing), the others from
#: x0 + N(0, ``spread`` x range) (seeded, clipped to the bounds); each a global stage --
#: ``"perturb"`` (default): none, the perturbation is the global search; ``"sa"``: the paper's
#: annealing with seed ``seed + k`` and the share ``global_share`` of the start's budget -- then
#: the gradient method ``local`` at CVODE rtol = atol ``rtol``, restarted (``round_evals``
#: evaluations a round) until the last restart gained less than ``gain_tol`` (relative) and
#: either the projected gradient (:func:`projected_gradient`) is below ``pg_tol`` or no step of
#: :data:`LINE_STEPS` along it gains ``gain_tol`` (the certifying line search), or until two
#: restarts in a row gained less than ``gain_tol`` (stalled), or the start's budget is spent.
#: pg_tol = gain_tol / 0.01: a step of 1 % of every range along the projected gradient would
#: gain at most gain_tol to first order.  The starts share the budget evenly (what one leaves
#: goes to the next); the best start is the result.  Measured at 90 rpm on the circle (the
#: defaults but one start each): from the effort start 951.15 W; from 5 % perturbations 951.12,
#: 951.14 and 774.54 W (seeds 1, 3, 4; the last stopped at the edge of the designs that
#: simulate); from 10 % perturbations 951.01 and 766.26 W; annealing starts (3000 evaluations
#: from the default excitation, then the gradient stage) ended at 820.9-897.5 W.  With 4
#: starts, 2 to 4 of them agreed within 0.1 % (60 and 90 rpm, circle, free ring and ellipse),
#: hence 6.  Where fewer than ``agree`` of them end within 0.1 % of the best (:data:`AGREE_TOL`),
#: further perturbed starts follow, one at a time, until ``agree`` do or ``max_starts`` have
#: run (docs/reproduce at 6 starts: 2 of 6 agreed on the 90-rpm circle, 3 stopping where the
#: leg cannot follow and one on a separate optimum 4.4 % lower).
CONVERGE = {"starts": 6, "global": "perturb", "global_share": 0.5, "local": "LD_SLSQP",
            "rtol": CONVERGE_RTOL, "round_evals": 40, "gain_tol": 1e-5, "pg_tol": 1e-3,
            "spread": 0.05, "agree": 3, "max_starts": 12}
#: revolutions of the gradient stages (of every gradient method) when ``cycles="steady"``: a
#: fixed count of one leg where the symmetry holds, because steady cycles make the power jump
#: (by up to 1e-4, the settling tolerance) where the count of revolutions changes with the
#: design, and a gradient method's line searches stall on such jumps.  The count is the
#: paper's 4 up to 90 rpm and the same simulated time (2.67 s) above (:func:`gradient_cycles`):
#: the foot's transient decays in time, not per revolution -- a 120-rpm circular optimum's foot
#: angle still changed by 0.056 deg over the 4th revolution (shrinking by a factor 0.2 a
#: revolution, a settling motion) and by 0.0025 deg over the 6th, so that 4 revolutions put it
#: at the drift limit DRIFT_MAX (0.057 deg) and its neighbours beyond
GRADIENT_CYCLES = 4
GRADIENT_SECONDS = GRADIENT_CYCLES * 60.0 / 90.0


def gradient_cycles(cadence_rpm: float) -> int:
    """Revolutions of the gradient stages at ``cadence_rpm`` (:data:`GRADIENT_CYCLES`): 4, or
    as many as last GRADIENT_SECONDS at higher cadences (6 at 120 rpm)."""
    return max(GRADIENT_CYCLES, math.ceil(GRADIENT_SECONDS * cadence_rpm / 60.0 - 1e-9))


#: most revolutions of a gradient stage of method "converge", as a multiple of
#: :func:`gradient_cycles`: where a gradient fails on the drift limit (DRIFT_MAX) -- the motion
#: has not settled within the path's revolutions -- the start goes on from that point on twice
#: the revolutions, up to this many times the count (:func:`_lengthen_gradient_path`).
#: Measured on docs/model_sensitivity's Davy & Audu free ring at 90 rpm, whose foot settles by
#: a factor 0.75-0.88 a revolution: its best start's one-leg foot angle changed by 0.103, 0.059,
#: 0.038, 0.026 and 0.014 deg over the 4th, 6th, 8th, 10th and 14th revolutions (rtol 1e-7),
#: so that 4 revolutions fail the drift limit (0.057 deg, shrinking by more than 0.7 a
#: revolution) and 8 pass it
GRADIENT_LENGTHEN_MAX = 4


def _lengthen_gradient_path(obj) -> bool:
    """Double the revolutions of the gradient stage's path (:data:`GRADIENT_LENGTHEN_MAX`)
    when the objective's last gradient failed on the drift limit; True if it did.  The cached
    gradient is dropped: it belongs to the shorter path."""
    if not obj.last_nonperiodic or obj.cycles == "steady" or not obj.one_leg:
        return False
    n = 2 * int(obj.cycles)
    if n > GRADIENT_LENGTHEN_MAX * gradient_cycles(obj.cadence_rpm):
        return False
    obj.set_path(n, one_leg=True)
    obj.last_grad = None
    return True


def _grad_lengthened(obj, x, v, g, lengthen):
    """(power, gradient, lengthened) at x from its failed or successful evaluation (v, g): with
    ``lengthen``, a failure on the drift limit evaluated again on longer paths
    (:func:`_lengthen_gradient_path`) until one succeeds or the longest fails."""
    longer = False
    while v == FAILED and lengthen and _lengthen_gradient_path(obj):
        v, g = obj.value_and_grad(x)
        longer = True
    return v, g, longer


def _use_gradient_path(obj) -> bool:
    """Put the objective on the gradient stages' path (:data:`GRADIENT_CYCLES`) when it is on
    the default one; True if it switched (``obj.set_path("steady")`` switches back)."""
    if obj.cycles != "steady":
        return False
    obj.set_path(gradient_cycles(obj.cadence_rpm), one_leg=True)
    return True


#: draws of a perturbed start of method "converge" that does not simulate, after the first
START_REDRAWS = 3
#: starts whose verified power is within this fraction of the best one's agree
AGREE_TOL = 1e-3
#: steps of the certifying line search, in the unit box of the bounds along the unit projected
#: gradient: where the restarts gain less than gain_tol but the projected gradient is above
#: pg_tol, the power's curvature can leave no first-order gain worth having (at a 90-rpm
#: circular optimum: projected gradient 7.4e-3, predicted gain 7e-7 at a step of 1e-4 and a
#: loss of 2.3 W at 1e-2); the point is converged when none of these steps gains gain_tol
LINE_STEPS = (1e-4, 3e-4, 1e-3, 3e-3, 1e-2)




@dataclass(frozen=True)
class Certificate:
    """How sure an optimum is (:attr:`OptResult.certificate`).

    ``projected_gradient``: norm of the power's gradient in the unit box, relative to the power,
    with the components that a bound holds zeroed (:func:`projected_gradient`; nan when no
    gradient was computed at the point); ``active_bounds``: the bounds (and the ratio limit)
    that hold it, e.g. ``("ring.n2 upper",)``; ``last_gain``: relative power gain of the last
    restart of the gradient stage (nan without restarts); ``rounds``: restarts; ``converged``:
    the stopping test held (method ``"converge"``: last gain < gain_tol and projected gradient
    < pg_tol; other methods: the projected gradient alone); ``rtol``: CVODE tolerance of the
    gradient; ``starts_agreeing`` of ``starts``: how many starts ended within
    :data:`AGREE_TOL` (0.1 %) of the best power (None for one start's own certificate);
    ``line_gain``: the best relative gain of the line search along the projected gradient that
    certified the point (:data:`LINE_STEPS`; None when none ran)."""

    projected_gradient: float = math.nan
    active_bounds: tuple = ()
    last_gain: float = math.nan
    rounds: int = 0
    converged: bool = False
    rtol: float = math.nan
    starts_agreeing: int | None = None
    starts: int | None = None
    line_gain: float | None = None

    def as_dict(self) -> dict:
        return {"projected_gradient": self.projected_gradient,
                "active_bounds": list(self.active_bounds), "last_gain": self.last_gain,
                "rounds": self.rounds, "converged": self.converged, "rtol": self.rtol,
                "starts_agreeing": self.starts_agreeing, "starts": self.starts,
                "line_gain": self.line_gain}

    @classmethod
    def from_dict(cls, d: dict) -> "Certificate":
        def real(v):
            return math.nan if v is None else float(v)

        return cls(real(d.get("projected_gradient")), tuple(d.get("active_bounds", ())),
                   real(d.get("last_gain")), int(d.get("rounds", 0)),
                   bool(d.get("converged", False)), real(d.get("rtol")),
                   None if d.get("starts_agreeing") is None else int(d["starts_agreeing"]),
                   None if d.get("starts") is None else int(d["starts"]),
                   None if d.get("line_gain") is None else float(d["line_gain"]))

    def summary(self) -> str:
        """One line: the certificate's numbers."""
        agree = ("" if self.starts is None else
                 f"; {self.starts_agreeing} of {self.starts} starts within "
                 f"{100 * AGREE_TOL:g} % of the best")
        bounds = (", ".join(self.active_bounds) or "none") if len(self.active_bounds) <= 4 \
            else f"{len(self.active_bounds)} (OptResult.bound_summary() names them)"
        line = ("" if self.line_gain is None else
                f", best gain along the projected gradient {self.line_gain:.1e}")
        return (f"{'converged' if self.converged else 'NOT converged'}: projected gradient "
                f"{self.projected_gradient:.2e}, last restart's gain {self.last_gain:.1e} "
                f"({self.rounds} restarts){line}, active bounds: {bounds}{agree}")


@dataclass(frozen=True)
class StartEnd:
    """Where one start of a multi-start method ended: its design vector ``x``, its power
    ``mean_crank_power`` [W] (method "converge" on the default path: the periodic power,
    :func:`periodic_power`), its ``certificate``, its ``seed``, the evaluations it used
    (``nfev``), a ``message``, the start point it began at or around (``anchor``: index of the
    rows of :func:`optimize`'s ``x0``) and the gradient stage's own verified power
    (``path_power``, nan if none)."""

    x: np.ndarray
    mean_crank_power: float
    certificate: Certificate
    seed: int
    nfev: int
    message: str
    anchor: int = 0
    path_power: float = math.nan

    def as_dict(self) -> dict:
        return {"x": [float(v) for v in self.x], "mean_crank_power": self.mean_crank_power,
                "certificate": self.certificate.as_dict(), "seed": self.seed, "nfev": self.nfev,
                "message": self.message, "anchor": self.anchor, "path_power": self.path_power}

    @classmethod
    def from_dict(cls, d: dict) -> "StartEnd":
        pp = d.get("path_power")
        return cls(np.asarray(d["x"], float), float(d["mean_crank_power"]),
                   Certificate.from_dict(d["certificate"]), int(d["seed"]), int(d["nfev"]),
                   str(d["message"]), int(d.get("anchor", 0)),
                   math.nan if pp is None else float(pp))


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
    #: how sure the optimum is (:class:`Certificate`)
    certificate: Certificate = field(default_factory=Certificate)
    #: every start's end point (:class:`StartEnd`), best first (method "converge"; empty for
    #: single-start methods)
    starts: tuple = ()
    #: the ratio limit the run enforced (None: none)
    max_ratio: float | None = None

    @property
    def ratio(self) -> float:
        """Dmax / Dmin of the result's ring."""
        return self.ring.ratio

    @property
    def orientation_deg(self) -> float:
        """Orientation of the result ring's major axis [deg] (nan for a circle)."""
        return self.ring.orientation_deg

    def bound_notes(self) -> list:
        """Sentences for the active bounds of the certificate: which bound holds the optimum,
        and whether it is physical (:data:`chainopt.design.BOUND_NOTES`) or a limit of the
        search (an arbitrary bound or the requested max_ratio)."""
        from .design import BOUND_NOTES

        out = []
        for b in self.certificate.active_bounds:
            why = BOUND_NOTES.get(b)
            if why is None and b.split()[0].endswith(".A"):
                why = "an excitation of 0 or 1 (physical)"
            if why is None and b == f"{b.split()[0]} upper" and b.split()[0].endswith(".n"):
                why = ("the block end of eq. 1's shapes (at n = 12 the burst falls from 0.87 A "
                       "to 0.21 A within +-0.1 sigma of its edge; chainopt.excitation)")
            if why is None and b.startswith("knee flexion"):
                why = ("the least knee flexion required (chainopt.knee): below it lies the "
                       "straight knee's dead point, where the motion cannot be integrated")
            if why is None:
                why = ("the requested ratio limit" if b.startswith("ratio") else
                       "a bound of the search space, not of the physics: the optimum may lie "
                       "beyond it")
            out.append(f"{b}: {why}")
        return out

    def bound_summary(self) -> list:
        """:meth:`bound_notes` grouped by reason: one line per reason, naming its bounds."""
        groups = {}
        for note in self.bound_notes():
            name, why = note.split(": ", 1)
            groups.setdefault(why, []).append(name)
        return [f"{', '.join(names)}: {why}" for why, names in groups.items()]

    @property
    def sim_equivalents(self) -> float:
        """Cost of the run in simulations: plain evaluations + ngrad x grad_cost."""
        if self.ngrad == 0:
            return float(self.nfev)
        return float(self.nfev - self.ngrad + self.ngrad * self.grad_cost)


class _Progress(Bar):
    """The run's tqdm bar (evaluations, best power); ``progress`` a callable instead: it is
    called as ``progress(nfev, max_evals, best_W)`` after each evaluation."""

    def __init__(self, total, label, progress):
        self.report = progress if callable(progress) else None
        super().__init__(total, label, bool(progress) and self.report is None)

    def __call__(self, nfev, fbest, x=None):
        if self.report is not None:
            self.report(nfev, self.total, fbest)
        return super().__call__(nfev, fbest)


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


def _cv_options(cv_options) -> dict:
    """CONVERGE updated by ``cv_options``, checked (ValueError/TypeError naming the key)."""
    if cv_options is not None and not isinstance(cv_options, dict):
        raise TypeError(f"cv_options must be a dict or None, got {cv_options!r}")
    opts = dict(CONVERGE)
    opts.update(cv_options or {})
    unknown = sorted(set(opts) - set(CONVERGE), key=str)
    if unknown:
        raise ValueError(f"unknown cv_options {unknown}; known: {sorted(CONVERGE)}")
    opts["starts"] = V.integer("cv_options['starts']", opts["starts"], lo=1, hi=1000)
    opts["max_starts"] = V.integer("cv_options['max_starts']", opts["max_starts"], lo=1,
                                   hi=1000)
    # max_starts below starts: no further starts (a caller asking for fewer starts than the
    # default's max_starts is not refused)
    opts["max_starts"] = max(opts["max_starts"], opts["starts"])
    opts["agree"] = V.integer("cv_options['agree']", opts["agree"], lo=1, hi=1000)
    V.choice("cv_options['global']", opts["global"], ("sa", "perturb"))
    opts["global_share"] = V.real("cv_options['global_share']", opts["global_share"], lo=0,
                                  hi=1, hi_open=True)
    V.choice("cv_options['local']", opts["local"], ("LD_SLSQP", "LD_MMA", "LD_LBFGS"))
    opts["rtol"] = check_tolerances(opts["rtol"], opts["rtol"])[0]
    opts["round_evals"] = V.integer("cv_options['round_evals']", opts["round_evals"], lo=2)
    for k in ("gain_tol", "pg_tol", "spread"):
        opts[k] = V.real(f"cv_options['{k}']", opts[k], lo=0, lo_open=True)
    return opts


def _certify(obj, x, v, g, *, gain=math.nan, rounds=0, converged=None, pg_tol=None):
    """Certificate of the point x of power v and gradient g (None: not computed)."""
    if g is None or not math.isfinite(v) or v == FAILED:
        return Certificate(last_gain=gain, rounds=rounds, converged=False, rtol=obj.rtol)
    cg = None
    if obj.max_ratio is not None:
        cg = np.zeros(obj.space.n)
        ratio_constraint(obj.space, obj.max_ratio, obj.space.lower, obj.space.upper)(
            (x - obj.space.lower) / (obj.space.upper - obj.space.lower), cg)
    pg, active = projected_gradient(obj.space, x, g, v, max_ratio=obj.max_ratio,
                                    constraint_grad=cg)
    if converged is None:
        converged = pg < (pg_tol if pg_tol is not None else CONVERGE["pg_tol"])
    return Certificate(pg, active, gain, rounds, bool(converged), obj.rtol)


def _line_probe(obj, x, v, g):
    """(best relative gain, its point) of :data:`LINE_STEPS` along the projected gradient of
    the power at x (components pushing into a bound they sit on zeroed; points beyond
    max_ratio skipped)."""
    space = obj.space
    lo, hi = space.lower, space.upper
    w = hi - lo
    gs = np.asarray(g, float) * w
    held = ((x <= lo + 1e-12) & (gs < 0)) | ((x >= hi - 1e-12) & (gs > 0))
    gs = np.where(held, 0.0, gs)
    if obj.max_ratio is not None:
        # on the ratio limit: along it (the gradient's component across it removed)
        cg = np.zeros(space.n)
        c = ratio_constraint(space, obj.max_ratio, lo, hi)((x - lo) / w, cg)
        if c > -1e-4 and gs @ cg > 0 and cg @ cg > 0:
            gs = gs - (gs @ cg) / (cg @ cg) * cg
    n = np.linalg.norm(gs)
    best, xbest = -math.inf, None
    if not n > 0:
        return best, xbest
    d = gs / n * w
    ring = slice(N_EXC, space.n)
    for t in LINE_STEPS:
        xt = np.clip(x + t * d, lo, hi)
        if not obj.feasible(xt):
            # the limit curves away from the step: the ring's part of it shortened until the
            # ring is within the limit (bisection on the ring's share of the step)
            a, b = 0.0, 1.0
            for _ in range(30):
                s_ = 0.5 * (a + b)
                xs_ = xt.copy()
                xs_[ring] = x[ring] + s_ * (xt[ring] - x[ring])
                a, b = (s_, b) if obj.feasible(xs_) else (a, s_)
            xt = xt.copy()
            xt[ring] = x[ring] + a * (xt[ring] - x[ring])
            if not obj.feasible(xt):
                continue
        vt = obj(xt)
        if vt != FAILED and (vt - v) / abs(v) > best:
            best, xbest = (vt - v) / abs(v), xt
    return best, xbest


def _value_grad_at(obj, x):
    """(power, gradient) at x: the objective's last gradient evaluation when it was at x,
    else a new one."""
    lg = obj.last_grad
    if lg is not None and np.array_equal(lg[0], x):
        return lg[1], lg[2]
    return obj.value_and_grad(x)


def _rescaled(obj, x, v, g):
    """x recentred (:meth:`DesignSpace.recenter`: mu wrapped into [0, 1), the ring's phi in
    [45, 135) deg, its (a, b) at geometric mean 1; the same design) and its gradient: mu's
    shift leaves dP/dmu as it is (P is periodic in mu), as phi's does; a quarter turn exchanges
    dP/da and dP/db (and dP/dn1, dP/dn2; :meth:`DesignSpace.turn_gradient`); with a' = a / s,
    dP/da' = s dP/da (derived: P depends on a/b only)."""
    space = obj.space
    xr = space.recenter(x)
    if g is None:
        return xr, g
    g = np.array(g, float)
    x, turned = space.turn_ring(x)
    if turned:
        g = space.turn_gradient(g)
    if space.free_ring:
        s_ = math.sqrt(x[N_EXC] * x[N_EXC + 1])
        if not np.allclose(xr[N_EXC:N_EXC + 2] * s_, x[N_EXC:N_EXC + 2], rtol=1e-12):
            xr[N_EXC:N_EXC + 2] = x[N_EXC:N_EXC + 2]  # clipped: keep (a, b) as they were
        else:
            g[N_EXC:N_EXC + 2] *= s_
    return xr, g


#: how a start of method "converge" that stopped at the edge of the designs that simulate says
#: so (its restarts stopped gaining, and every step of the line search along its projected
#: gradient failed): the gradient cannot vanish there, the edge holds the point
EDGE_STALL = "stalled at the edge of the designs that simulate"


def _converge_local(obj, xs, budget, cv, hist, lengthen=False):
    """The gradient stage of one start of method "converge", from xs with at most ``budget``
    evaluations: ``cv['local']`` restarted from its best point until the stopping test holds
    (:data:`CONVERGE`).  With ``lengthen`` (on the gradient stages' own path), a gradient at
    the start point or at a round's best point that fails on the drift limit is evaluated again
    on a path of twice the revolutions (:func:`_lengthen_gradient_path`), and the stage goes on
    from that point on the longer path as from a new start (its restarts counted afresh: gains
    across two paths are not comparable).  Returns (x, power, Certificate, message) or None if
    the start point failed."""
    space = obj.space
    lo, hi = space.lower, space.upper
    stop_at = obj.nfev + int(budget)
    gain, prev_gain, rounds = math.nan, math.nan, 0
    round_evals, m = cv["round_evals"], ""
    x = np.clip(np.asarray(xs, float), lo, hi)
    v = -math.inf
    cert = Certificate(rtol=obj.rtol)
    try:
        with obj.stage(budget):
            v, g, _ = _grad_lengthened(obj, x, *obj.value_and_grad(x), lengthen)
            hist.append((obj.nfev, obj.best[0]))
            if v == FAILED:
                return None
            x, g = _rescaled(obj, x, v, g)
            cert = _certify(obj, x, v, g, converged=False)
            while True:
                if rounds >= 1 and gain < cv["gain_tol"] and \
                        cert.projected_gradient < cv["pg_tol"]:
                    cert = _certify(obj, x, v, g, gain=gain, rounds=rounds, converged=True)
                    return x, v, cert, "converged"
                if rounds >= 1 and gain < cv["gain_tol"] and g is not None and \
                        stop_at - obj.nfev > len(LINE_STEPS):
                    # the restarts stopped gaining with a gradient above pg_tol: certify by a
                    # line search along it, or go on from its best point
                    lg, xl = _line_probe(obj, x, v, g)
                    if xl is None:
                        return x, v, cert, (f"{EDGE_STALL}: every step along the projected "
                                            "gradient failed")
                    if lg < cv["gain_tol"]:
                        cert = dataclasses.replace(
                            _certify(obj, x, v, g, gain=gain, rounds=rounds, converged=True),
                            line_gain=lg)
                        return x, v, cert, ("converged: no step along the projected gradient "
                                            f"gains {cv['gain_tol']:g} (best {lg:.1e})")
                    v1, g1 = _value_grad_at(obj, xl)
                    if v1 != FAILED:
                        rounds += 1
                        prev_gain, gain = gain, (v1 - v) / abs(v)
                        x, g = _rescaled(obj, xl, v1, g1)
                        v = v1
                        cert = _certify(obj, x, v, g, gain=gain, rounds=rounds,
                                        converged=False)
                        continue
                if rounds >= 1 and gain == 0.0:
                    # a restart from the same point with the same gradient repeats the round:
                    # one cut short by its budget gets twice the budget, else it is the end
                    if m != "maxeval reached" or round_evals >= stop_at - obj.nfev:
                        return x, v, cert, (f"stalled: the last restart gained nothing; "
                                            f"projected gradient {cert.projected_gradient:.2e} "
                                            f"(pg_tol {cv['pg_tol']:g})")
                    round_evals *= 2
                if rounds >= 2 and 0 < gain < cv["gain_tol"] and prev_gain < cv["gain_tol"]:
                    return x, v, cert, (f"stalled: two restarts gained < {cv['gain_tol']:g}; "
                                        f"projected gradient {cert.projected_gradient:.2e} "
                                        f"(pg_tol {cv['pg_tol']:g})")
                left = stop_at - obj.nfev
                if left < 2 or obj.interrupt:
                    return x, v, cert, (_INTERRUPTED if obj.interrupt
                                        else "budget spent before convergence")
                obj.best = (v, x.copy())
                _, m, _ = _nlopt_grad_run(cv["local"], obj, x, lo, hi,
                                          min(round_evals, left), hist, start=(v, g))
                rounds += 1
                prev_gain = gain
                vb, xb = obj.best
                if not vb > v:
                    gain = 0.0
                else:
                    # the round's best point, with its gradient (evaluated again if the round
                    # found it by a value-only evaluation; that value then stands)
                    v1, g1, longer = _grad_lengthened(obj, xb, *_value_grad_at(obj, xb),
                                                      lengthen)
                    if v1 == FAILED:
                        cert = Certificate(last_gain=(vb - v) / abs(v), rounds=rounds,
                                           rtol=obj.rtol)
                        return xb, vb, cert, "the gradient at the best point failed"
                    if longer:
                        # a new start from xb on the longer path
                        gain, prev_gain, rounds = math.nan, math.nan, 0
                        round_evals = cv["round_evals"]
                    else:
                        gain = (v1 - v) / abs(v)
                    x, g = _rescaled(obj, xb, v1, g1)
                    v = v1
                cert = _certify(obj, x, v, g, gain=gain, rounds=rounds, converged=False)
                if m == _INTERRUPTED:
                    return x, v, cert, _INTERRUPTED
    except (_BudgetSpent, _Interrupted):
        msg = _INTERRUPTED if obj.interrupt else "budget spent before convergence"
        if obj.best[1] is not None and obj.best[0] > v:  # found after the last certified point
            vb, xb = obj.best
            return xb, vb, Certificate(last_gain=(vb - v) / abs(v) if math.isfinite(v)
                                       else math.nan, rounds=rounds, rtol=obj.rtol), msg
        return x, v, cert, msg


#: bisection steps of :func:`_edge_search` (the edge found to 2^-6 of the segment)
EDGE_BISECTIONS = 6
#: how the message of a start names a point the edge search kept: within 2^-EDGE_BISECTIONS of
#: its segment from a design that fails the periodic check, so at the edge of the designs whose
#: periodic motion simulates
EDGE_KEPT = "the periodic check and the default path pass"


def _default_path_simulates(obj, x) -> bool:
    """Whether design x simulates on the default path (``chainopt.simulate``'s steady
    revolutions) at its default rtol and at the periodic check's: a start's end, or a point the
    edge search keeps, must be one a user can simulate as it is.  Raises AccuracyError as
    :func:`periodic_power` does."""
    return all(math.isfinite(_resimulate(obj, x, rt, path_kwargs("steady"), "the default path"))
               for rt in (SIMOPT_DEFAULTS["rtol"], PERIODIC_RTOL))


def _edge_passes(obj, x) -> float:
    """The periodic power of x (:func:`periodic_power`) where x is feasible, passes the periodic
    check and :func:`_default_path_simulates`, else nan: a design kept at the edge must be one
    a user can simulate as it is (measured before the start retries kept an unsettled run,
    docs/model.md: 0.953 of the way along the 1 % tendon's 60-rpm segment below, the periodic
    check passed and the default path failed)."""
    if not obj.feasible(x):
        return math.nan
    try:
        p = periodic_power(obj, x)
        if math.isfinite(p) and not _default_path_simulates(obj, x):
            return math.nan
    except AccuracyError:
        return math.nan
    return p


def _edge_search(obj, xa, pa, xb):
    """The best point that passes :func:`_edge_passes` on the segment from ``xa`` (it passes,
    power ``pa``) to ``xb`` (it fails the periodic check), by bisection on where the check
    starts to fail: (x, power, fraction of the way) or (None, nan, 0) if no point beyond xa
    passes and gains.  Points beyond ``obj.max_ratio`` count as failing."""
    lo_t, hi_t = 0.0, 1.0
    best, best_p, best_t = None, pa, 0.0
    for _ in range(EDGE_BISECTIONS):
        t = 0.5 * (lo_t + hi_t)
        xt = xa + t * (xb - xa)
        pt = _edge_passes(obj, xt)
        if math.isfinite(pt):
            lo_t = t
            if pt > best_p:
                best, best_p, best_t = xt, pt, t
        else:
            hi_t = t
    return (None, math.nan, 0.0) if best is None else (best, best_p, best_t)


def _start_anchor(k, ends, n_anchors, K) -> int:
    """The anchor (row of optimize's x0) of start ``k`` of method "converge": the first
    ``n_anchors`` starts begin at their anchors, the rest of the first ``K`` go round them in
    turn (perturbed), and a further start, run because too few agreed, goes around the anchor
    of the best start so far -- where more agreeing starts are to be found."""
    if k < K or not ends:
        return k % n_anchors
    best = max((e for e in ends if math.isfinite(e.mean_crank_power)),
               key=lambda e: e.mean_crank_power, default=None)
    return 0 if best is None else best.anchor


def _converge(obj, space, x0, max_evals, seed, chains, sa_options, bar, cv, free_tol, hist,
              ckpt=None):
    """Method "converge" (:data:`CONVERGE`): the starts one after another; returns (StartEnd
    list, best first; message).  ``x0``: the anchors, an array (a, n) (:func:`_start_anchor`).
    On the default path (``cycles="steady"``) each start's end is judged by its periodic power
    (:func:`periodic_power`), else on the objective's own path.  With a
    checkpoint, each finished start is saved (with the objective's counters and the history),
    and a resumed run continues with the next start; the start in progress when a run was
    killed is run again from its beginning."""
    anchors = np.atleast_2d(np.asarray(x0, float))
    A = len(anchors)
    K, M = max(cv["starts"], A), max(cv["max_starts"], A)
    ends = []
    if ckpt is not None:
        st = ckpt.entry.get("converge")
        if st is not None:
            ends = [StartEnd.from_dict(d) for d in st["starts"]]
            obj.set_state(st["objective"])
            obj.ngrad = int(st["ngrad"])
            hist[:] = [tuple(h) for h in st["history"]]
    rng = np.random.default_rng(seed)
    # drawn in order, so that the first K - 1 are those of a run with max_starts = starts
    perturb = [None] + [rng.normal(0.0, cv["spread"], space.n) for _ in range(M - 1)]
    for k in range(len(ends), M):
        if k >= K and _agreeing(ends) >= cv["agree"]:
            break
        left = max_evals - obj.nfev
        if left < 1 or obj.interrupt:
            break
        # the first K starts share the budget evenly, a further one what is left over the
        # starts that could still follow; below one evaluation a start: fewer starts
        per = max(1, left // ((K if k < K else M) - k))
        n0 = obj.nfev
        obj.rtol, obj.atol = free_tol
        obj.best = (-math.inf, None)
        obj.reject_infeasible = True
        # start k < A from anchor k, the others from an anchor + N(0, spread x range)
        # (clipped; the anchor itself if that is beyond max_ratio), so that the starts differ
        # even when annealing gets few evaluations
        a = _start_anchor(k, ends, A, K)
        xa = anchors[a]
        xs = xa
        if k >= A:
            xs = np.clip(xa + perturb[k] * (space.upper - space.lower), space.lower,
                         space.upper)
            if not obj.feasible(xs):
                xs = xa
        gmsg = ""
        if cv["global"] == "sa" and per >= 4:
            gb = max(2, int(round(per * cv["global_share"])))
            res = _run_sa(obj, space, xs, gb, seed + k, chains, sa_options, bar)
            hist.extend((n0 + int(e[0]), e[1]) for e in res.history)
            gmsg = f"sa (seed {seed + k}, {obj.nfev - n0} evaluations): {res.message}; "
            if obj.best[1] is not None:
                xs = obj.best[1]
        if obj.interrupt:
            if obj.best[1] is not None:
                v = obj.best[0]
                ends.append(StartEnd(obj.best[1].copy(), v, Certificate(rtol=obj.rtol),
                                     seed + k, obj.nfev - n0, gmsg + _INTERRUPTED, a))
            break
        obj.rtol = obj.atol = cv["rtol"]
        obj.best = (-math.inf, None)
        obj.reject_infeasible = False
        steady = _use_gradient_path(obj)
        try:
            out = _converge_local(obj, xs, per - (obj.nfev - n0), cv, hist, lengthen=steady)
            # a perturbed start that does not simulate (the leg cannot follow, or the motion
            # is not periodic) is drawn again, up to START_REDRAWS times (seeded by the start)
            redraw = np.random.default_rng([seed, k])
            for _ in range(START_REDRAWS if k >= A and cv["global"] == "perturb" else 0):
                if out is not None or per - (obj.nfev - n0) < 2 or obj.interrupt:
                    break
                xs = np.clip(xa + redraw.normal(0.0, cv["spread"], space.n)
                             * (space.upper - space.lower), space.lower, space.upper)
                if obj.feasible(xs):
                    if steady:  # a redrawn start begins on the gradient stages' own path
                        obj.set_path(gradient_cycles(obj.cadence_rpm), one_leg=True)
                    out = _converge_local(obj, xs, per - (obj.nfev - n0), cv, hist,
                                          lengthen=steady)
            pv = math.nan
            if out is not None:
                try:  # on the gradient stage's path, as its certificate
                    pv = verify_power(obj, out[0])
                except AccuracyError:
                    pass
        finally:
            if steady:
                obj.set_path("steady")
        if out is None:
            ends.append(StartEnd(np.asarray(xs, float), math.nan,
                                 Certificate(rtol=obj.rtol), seed + k, obj.nfev - n0,
                                 gmsg + f"{cv['local']}: the start point failed", a))
        else:
            x, v, cert, m = out
            # on the default path, judged by the periodic power (both legs, PERIODIC_CYCLES
            # revolutions): the gradient stage's path can stop before a slowly settling motion
            # has settled (docs/reproduce's former 120-rpm ellipse optimum: 1.7 % on the
            # paper's 4 revolutions of both legs); a fixed count of revolutions asked for is
            # the path the starts are judged on
            pp = pv if math.isfinite(pv) else v
            per_p, default_fails = pp, False
            if steady:
                try:
                    per_p = periodic_power(obj, x)
                    # and simulate()'s defaults must reproduce it (docs/model_sensitivity's
                    # rigid-tendon 60-rpm ellipse, 820.94 W, passed the periodic check and
                    # failed in revolution 1 at rtol 1e-5 from every start retry)
                    if math.isfinite(per_p) and not _default_path_simulates(obj, x):
                        per_p, default_fails = math.nan, True
                except AccuracyError:
                    per_p = math.nan
            m = f"{cv['local']}: {m}"
            p0 = math.nan
            if not math.isfinite(per_p):
                # both legs from the rider's initial state do not simulate (a leg that cannot
                # follow the pedal, a foot that drifts, or a failed energy balance): the
                # gradient stage's path (one leg where the symmetry holds) found a motion the
                # other leg does not reach, so the end is no pedaling cycle of the rider and
                # takes no part in the ranking (measured: a 60-rpm circle of 772.9 W on that
                # path whose left leg fails from the rider's start, above the 755.7-W optimum
                # of docs/model_sensitivity); nor does one the default path cannot simulate
                m += (f"; the default path does not simulate it: not used, {pp:.2f} W on the "
                      "gradient stage's path" if default_fails else
                      f"; the periodic check failed (both legs from the rider's start do not "
                      f"simulate): not used, {pp:.2f} W on the gradient stage's path")
                # its start point, where that passes, stands for the start instead (not
                # converged): a start never ranks below the design it began at (a known point
                # of docs/model_sensitivity, 812.69 W, whose start climbed to 814.19 W where
                # the periodic check fails, would otherwise leave the run at 803.64 W)
                if steady:
                    p0 = _edge_passes(obj, xs)
                if math.isfinite(p0):
                    # between the two lies the edge of the designs whose periodic motion
                    # simulates: the best point of a bisection along the segment stands for
                    # the start (tools/edge_step_scan.py --from-known: on the 1 % and rigid
                    # tendons' 60-rpm ellipses the power rises along it to 813.94 and 820.88 W
                    # at 0.9 of the way, and of the points scanned only the end fails)
                    xe, pe, te = _edge_search(obj, space.recenter(xs), p0, x)
                    if xe is not None:
                        m += (f"; its start point: {p0:.2f} W; {EDGE_KEPT} {te:.3f} of "
                              f"the way to the end: {pe:.2f} W kept")
                        xs, p0 = xe, pe
                    else:
                        m += f"; its start point kept: {p0:.2f} W"
            elif abs(per_p / pp - 1.0) > AGREE_TOL:
                m += (f"; periodic power {per_p:.2f} W against {pp:.2f} W on the gradient "
                      f"stage's path: the motion settles slowly")
            if math.isfinite(p0):
                ends.append(StartEnd(np.asarray(xs, float), p0, Certificate(rtol=obj.rtol),
                                     seed + k, obj.nfev - n0, gmsg + m, a))
            else:
                ends.append(StartEnd(np.asarray(x, float), per_p, cert, seed + k,
                                     obj.nfev - n0, gmsg + m, a, pp))
        if ckpt is not None and not obj.interrupt:
            ckpt.entry["converge"] = {"starts": [e.as_dict() for e in ends],
                                      "objective": obj.state(), "ngrad": obj.ngrad,
                                      "history": [list(h) for h in hist]}
            ckpt.write()
        if obj.interrupt:
            break
    ok = [e for e in ends if math.isfinite(e.mean_crank_power)]
    ok.sort(key=lambda e: -e.mean_crank_power)
    ends = ok + [e for e in ends if not math.isfinite(e.mean_crank_power)]
    msg = f"converge: {len(ends)} of {K} starts" if len(ends) < K else \
        f"converge: {len(ends)} starts"
    if len(ends) > K:
        msg += f" ({K}, then more until {cv['agree']} agreed)"
    if ends:
        msg += "; best start: " + ends[0].message
    return ends, msg


def optimize(rider: Rider, cadence_rpm: float = 90.0, ring="free",
             method: str = DEFAULT_METHOD, *, seed: int = 0, max_evals: int = 5000, x0=None,
             chains: int | None = None, threads: int | None = None, rtol: float | None = None,
             atol: float | None = None, mode: str = "chainline", progress: bool | None = None,
             sa_options=None, cycles="steady", checkpoint=None, checkpoint_every: float = 30.0,
             resume: bool = False, ms_options=None, cv_options=None, max_ratio=None,
             certify: bool = False, stop=None) -> OptResult:
    """Maximize the mean crank power of the analysed cycle over the excitation (and ring).

    ``ring``: ``"free"`` (the paper's 45 variables), ``"circular"`` or a fixed
    :class:`Chainring` of either kind (e.g. ``chainopt.rings.get("q-ring-ocp3")``); a fixed
    general (Fourier) ring needs ``mode="chainline"``.  ``method``: see :data:`METHODS`.
    ``max_evals``: evaluation budget.
    ``x0``: start design vector (default: the default excitation on the circular ring; method
    ``"converge"``: :meth:`DesignSpace.effort_start`).  Method ``"converge"`` also takes
    several (an array, one per row): its first starts begin at each, the others around them
    in turn, and a start added because too few agreed goes around the best start's
    (``StartEnd.anchor`` says which).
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
    Method ``"converge"`` checkpoints each finished start (its end point, the objective's
    counters and the history); a resumed run continues with the next start, and the start that
    was running when the run was killed is run again from its beginning, so the result equals an
    uninterrupted run's.

    ``cv_options``: settings of method ``"converge"`` (:data:`CONVERGE`; ``"converge:LD_MMA"``
    chooses its gradient method).  A given ``rtol`` holds for all its stages.
    ``max_ratio``: the largest ring ratio Dmax / Dmin (:attr:`Chainring.ratio`) allowed, for
    ``ring="free"`` or ``"ellipse"``: an NLopt inequality constraint of the gradient methods
    (LD_SLSQP, LD_MMA), a rejection (scored as failed, not simulated) of points beyond it for
    annealing and the derivative-free methods; the result's ratio is within
    :data:`chainopt.objective.RATIO_TOL` (relative) of it.  ``certify``: compute the
    certificate's projected gradient of methods other than ``"converge"`` (one gradient at the
    result, at most GRADIENT_RTOL, not counted in nfev) when the run has none there.

    ``progress``: a tqdm bar of the evaluations (True; None: on a terminal or in a notebook
    only), or a callable ``progress(nfev, max_evals, best_W)`` called after each evaluation (in
    the thread that runs the optimization).  ``stop``: a :class:`threading.Event` (anything with
    ``is_set()``); once set, the run stops at the end of the evaluation in flight and returns
    the best point so far, as at Ctrl-C -- the way to stop a run from another thread (e.g. a
    Stop button).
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
    elif m == "converge":
        cv = _cv_options(cv_options)
        if ":" in method:
            cv["local"] = V.choice("converge method", method.split(":", 1)[1], NLOPT_GRADIENT)
    elif ":" in method:
        raise ValueError(f"method {m!r} takes no ':' options, got {method!r}")
    if ms_options is not None and not isinstance(ms_options, dict):
        raise TypeError(f"ms_options must be a dict or None, got {ms_options!r}")
    if chains is not None:
        chains = V.integer("chains", chains, lo=1, hi=1024)
    if threads is not None:
        threads = V.integer("threads", threads, lo=1, hi=256)
    # the derivative-free tolerances, and those of the gradient-based methods and stages
    rtol_given = rtol is not None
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
    if max_ratio is not None:
        max_ratio = V.real("max_ratio", max_ratio, lo=1.0)
    certify = V.boolean("certify", certify)
    V.choice("mode", mode, ("chainline", "paper"))
    cycles = check_cycles(cycles)
    if progress is not None and not callable(progress):
        V.boolean("progress", progress)
    if stop is not None and not callable(getattr(stop, "is_set", None)):
        raise TypeError(f"stop must have an is_set() method (a threading.Event), got {stop!r}")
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
    if m == "converge" and rtol_given:
        cv["rtol"] = grad_rtol  # a given rtol holds for every stage
    if checkpoint is not None and uses_grad:
        raise ValueError(f"method {method!r} uses gradients, whose runs do not checkpoint: "
                         "pass checkpoint=None")
    space = DesignSpace(ring=ring)
    if max_ratio is not None and not space.free_ring:
        raise ValueError(f"max_ratio limits an optimized ring: pass ring='free' or 'ellipse', "
                         f"not {ring!r}")
    if max_ratio is not None and (method.endswith("LD_LBFGS") or (
            m == "converge" and cv["local"] == "LD_LBFGS")):
        raise ValueError("max_ratio needs a gradient method that takes constraints (LD_SLSQP "
                         "or LD_MMA), not LD_LBFGS")
    if x0 is None:
        x0 = space.effort_start() if m == "converge" else space.circle_start()
    elif m == "converge" and np.ndim(x0) == 2:
        if np.shape(x0)[1] != space.n or not len(x0):
            raise ValueError(f"x0 must have shape ({space.n},), or (k, {space.n}) for several "
                             f"start points of method 'converge', got {np.shape(x0)}")
        x0 = np.array([space.check(r, f"x0[{i}]") for i, r in enumerate(x0)])
    else:
        x0 = space.check(x0, "x0")
    if sa_options and sa_options.get("vm") is not None and \
            np.shape(sa_options["vm"]) not in ((space.n,), ()):
        raise ValueError(f"sa_options['vm'] must have shape ({space.n},), got "
                         f"{np.shape(sa_options['vm'])}")
    threads = threads or os.cpu_count() or 1
    obj = Objective(rider, cadence_rpm, space, rtol=rtol, atol=atol, threads=threads, mode=mode,
                    cycles=cycles, max_ratio=max_ratio)
    if only_grad:
        _use_gradient_path(obj)
    for i, xi in enumerate(np.atleast_2d(x0)):
        if not obj.feasible(xi):
            name = "x0" if np.ndim(x0) == 1 else f"x0[{i}]"
            raise ValueError(f"{name}'s ring has ratio {space.ring_ratio(xi):.4g}, beyond "
                             f"max_ratio = {max_ratio:g}")
    ckpt = None
    try:
        if checkpoint is not None:
            settings = ck.optimize_settings(rider, cadence_rpm, ring, method, seed, max_evals, x0,
                                            chains, rtol, atol, mode, sa_options, cycles)
            if m == "converge":
                settings["cv_options"] = dict(cv)
            if max_ratio is not None:
                settings["max_ratio"] = max_ratio
            ckpt = ck.RunCheckpoint(checkpoint, settings, checkpoint_every, bool(resume), obj)
            done = ckpt.entry.get("done")
            if done is not None:
                obj.ninaccurate = int(done.get("ninaccurate", 0))
                return _result(obj, space, np.asarray(done["x"], float),
                               float(done["mean_crank_power"]),
                               int(done["nfev"]), int(done["nfail"]), done["message"],
                               bool(done["success"]), done["history"], method, seed, cadence_rpm,
                               float(ckpt.entry.get("wall_time", 0.0)),
                               done.get("verified_power"),
                               certificate=(Certificate.from_dict(done["certificate"])
                                            if done.get("certificate") else None),
                               starts=tuple(StartEnd.from_dict(e)
                                            for e in done.get("starts", ())))
        if progress is None:
            progress = interactive()
        bar = _Progress(max_evals, f"{method} {cadence_rpm:g} rpm", progress)
        obj.on_eval, obj.stop = bar, stop
        obj.limit = max_evals  # a hard cap for every method and stage
        with _sigint_stops(obj):
            t0 = time.perf_counter()
            hist = []
            success, msg = False, ""
            after = ckpt.after_eval if ckpt is not None else None
            ends = ()
            if m == "converge":
                ends, msg = _converge(obj, space, x0, max_evals, seed, chains, sa_options, bar,
                                      cv, (free_rtol, free_atol), hist, ckpt)
                interrupted = obj.interrupt
                good = [e for e in ends if math.isfinite(e.mean_crank_power)]
                success = bool(good) and good[0].certificate.converged
                if good:
                    obj.best = (good[0].mean_crank_power, good[0].x)
                obj.rtol = obj.atol = cv["rtol"]
            elif m == "sa":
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
                        _use_gradient_path(obj)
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
        verified = ends[0].mean_crank_power if ends else verify_power(obj, xbest)
        cert = _final_certificate(obj, xbest, ends, certify, cv if m == "converge" else None)
        if ckpt is not None:
            wall = ckpt.wall0 + time.perf_counter() - ckpt.t0
            if not interrupted:
                h = [tuple(e) for e in hist] if hist else [(obj.nfev, fbest)]
                ckpt.entry = {"done": {"x": xbest, "mean_crank_power": fbest, "nfev": obj.nfev,
                                       "nfail": obj.nfail, "message": msg,
                                       "success": bool(success), "history": h,
                                       "verified_power": verified,
                                       "ninaccurate": obj.ninaccurate,
                                       "certificate": cert.as_dict(),
                                       "starts": [e.as_dict() for e in ends]}}
                ckpt.write()
                wall = ckpt.entry["wall_time"]
        grad_cost = math.nan
        if obj.grad_times:
            grad_cost = float(np.median(obj.grad_times)) / obj.sim_time(xbest)
        return _result(obj, space, xbest, fbest, obj.nfev, obj.nfail, msg, success, hist, method,
                       seed, cadence_rpm, wall, verified, ngrad=obj.ngrad, grad_cost=grad_cost,
                       trace=np.array(obj.trace, float).reshape(-1, 4), certificate=cert,
                       starts=tuple(ends))

    finally:
        if ckpt is not None:
            ckpt.close()  # the checkpoint file's lock


def _agreeing(ends) -> int:
    """How many of the start ends are within AGREE_TOL of the best one's power."""
    p = [e.mean_crank_power for e in ends if math.isfinite(e.mean_crank_power)]
    if not p:
        return 0
    best = max(p)
    return sum(1 for v in p if v >= best - AGREE_TOL * abs(best))


def _final_certificate(obj, xbest, ends, certify, cv) -> Certificate:
    """The result's certificate: method "converge": the best start's, with how many starts
    agree; other methods: from a gradient at the best point when the run computed one there
    (or, with ``certify``, one computed now at the gradient tolerance, not counted in nfev),
    else without a projected gradient."""
    if ends:
        c = ends[0].certificate
        return Certificate(c.projected_gradient, c.active_bounds, c.last_gain, c.rounds,
                           c.converged, c.rtol, _agreeing(ends),
                           max(cv["starts"], len(ends)) if cv else len(ends))
    lg = obj.last_grad
    if lg is not None and np.array_equal(lg[0], xbest):
        c = _certify(obj, xbest, lg[1], lg[2])
    elif certify:
        save = (obj.rtol, obj.atol, obj.limit, obj.nfev, obj.nfail, obj.ngrad, obj.best)
        obj.rtol, obj.atol, obj.limit = min(obj.rtol, GRADIENT_RTOL), min(obj.atol,
                                                                          GRADIENT_RTOL), None
        try:
            v, g = obj.value_and_grad(xbest)
            c = _certify(obj, xbest, v, g if v != FAILED else None)
        finally:
            (obj.rtol, obj.atol, obj.limit, obj.nfev, obj.nfail, obj.ngrad, obj.best) = save
    else:
        c = Certificate(rtol=obj.rtol)
    return Certificate(c.projected_gradient, c.active_bounds, c.last_gain, c.rounds,
                       c.converged, c.rtol, 1, 1)


def _result(obj, space, xbest, fbest, nfev, nfail, msg, success, hist, method, seed, cadence_rpm,
            wall, verified=None, ngrad=0, grad_cost=math.nan, trace=None, certificate=None,
            starts=()) -> OptResult:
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
                     trace=trace, ninaccurate=obj.ninaccurate,
                     certificate=certificate if certificate is not None else Certificate(),
                     starts=tuple(starts), max_ratio=obj.max_ratio)
