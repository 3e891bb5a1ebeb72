"""Studies built on :func:`chainopt.optimize`.

``optimal_ring(rider, cadence_rpm, ...)`` runs the paper's comparison at one cadence
(Rankin & Neptune 2008, sec. 2.1): an excitation-only optimization on the circular ring; from its
optimum two arms with the same further budget -- the circular ring (excitation only) and the
free ring (excitation and shape, starting at the circle, so never below the first circular
optimum); the gain compares the two arms, which have had the same total budget.  Given a folder
it also writes a machine-readable result, a summary and figures there, through
:func:`chainopt.report.write_report`.

This module computes; :mod:`chainopt.report` writes (Table 1, figures, :func:`reproduce`) and
imports this one, never the other way round.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass

import numpy as np

from ._checkpoint import atomic_write_text
from . import _validate as V
from . import joint_ranges
from .errors import CheckpointError, OptimizationError
from .excitation import Excitation
from .chainring import Chainring
from .design import DesignSpace
from .optimize import (DEFAULT_METHOD, GRADIENT_RTOL, Certificate, OptResult, StartEnd,
                       optimize)
from .rider import Rider
from .simulate import simulate
from .model_study import ALTERNATIVES, model_sensitivity, paper_anneal  # noqa: F401

#: evaluations per optimization of the quick runs (the demo, ``optimize --quick``, ``reproduce
#: --quick``, :func:`optimal_ring`'s default): at 400 the 90-rpm free-ring arm of seed 0 ended
#: 4.4 % below the circular arm (the ring's few per cent drown in the excitation's progress); at
#: 1000 it gained 2.8 % (seed 1: -0.1 %), in 2 min on 2 cores
QUICK_BUDGET = 1000
#: evaluations per optimization of ``chainopt demo`` and its method "converge" options: three
#: starts of at most 300 evaluations (two more where fewer than 3 agree, within what is left of
#: the budget), gradient steps at rtol 1e-6, so that the demo stays within about 3 minutes on 2
#: cores; its certificate says how far from converged it is
DEMO_BUDGET = 900
DEMO_CV_OPTIONS = {"starts": 3, "rtol": 1e-6, "max_starts": 5}
#: Rankin & Neptune (2008) Table 1: cadence -> (circular W, optimal W, % gain, ratio, orientation)
PAPER_TABLE1 = {60: (834.6, 858.4, 2.9, 1.35, 84.9), 90: (997.4, 1027.4, 3.0, 1.29, 91.8),
                120: (1022.8, 1052.8, 2.9, 1.24, 91.9)}


@dataclass(frozen=True)
class RingStudy:
    """Circular and free-ring optima at one cadence (and the ellipse's, when it was run)."""

    cadence_rpm: float
    circular: OptResult
    free: OptResult
    circular_first: OptResult | None = None
    ellipse: OptResult | None = None

    @property
    def ellipse_gain_percent(self) -> float | None:
        """Ellipse optimum over circular optimum, percent (None without an ellipse arm)."""
        if self.ellipse is None:
            return None
        return 100.0 * (self.ellipse.mean_crank_power / self.circular.mean_crank_power - 1.0)

    @property
    def gain_percent(self) -> float:
        """Free-ring optimum over circular optimum, percent."""
        return 100.0 * (self.free.mean_crank_power / self.circular.mean_crank_power - 1.0)

    def as_dict(self) -> dict:
        """JSON-ready summary: both arms' power [W], evaluations, wall time [s], ring and design vector."""
        def one(r: OptResult):
            return {"mean_crank_power_W": r.mean_crank_power,
                    "objective_power_W": r.objective_power, "nfev": r.nfev, "nfail": r.nfail,
                    "wall_time_s": r.wall_time, "method": r.method, "seed": r.seed,
                    "message": r.message, "x": [float(v) for v in r.x],
                    "names": list(r.space.names), "ring": ring_dict(r.ring),
                    "max_ratio": r.max_ratio, "certificate": r.certificate.as_dict(),
                    "bound_notes": r.bound_notes(),
                    "starts": [start_dict(r, e) for e in r.starts]}

        return {"cadence_rpm": self.cadence_rpm, "circular": one(self.circular),
                "free": one(self.free), "gain_percent": self.gain_percent,
                "ellipse": one(self.ellipse) if self.ellipse else None,
                "ellipse_gain_percent": self.ellipse_gain_percent,
                "circular_first": one(self.circular_first) if self.circular_first else None,
                "paper_table1": PAPER_TABLE1.get(int(round(self.cadence_rpm)))}


def ring_dict(ring: Chainring) -> dict:
    """JSON-ready ring: scale factors [m], exponents, rotation [deg], ratio Dmax / Dmin and
    orientation of the major axis [deg] (None for a circle)."""
    return {"a_m": ring.a, "b_m": ring.b, "n1": ring.n1, "n2": ring.n2,
            "phi_deg": math.degrees(ring.phi), "ratio": ring.ratio,
            "orientation_deg": None if ring.is_circular else ring.orientation_deg}


def start_dict(r: OptResult, e: StartEnd) -> dict:
    """JSON-ready end point of one start of ``r``: power [W] (method "converge": periodic),
    the gradient stage's own power, ring (ratio, orientation), certificate, anchor, seed,
    evaluations, message."""
    return {"mean_crank_power_W": e.mean_crank_power,
            "path_power_W": None if math.isnan(e.path_power) else e.path_power,
            "anchor": e.anchor, "seed": e.seed, "nfev": e.nfev,
            "ring": ring_dict(r.space.decode_ring(np.clip(e.x, r.space.lower, r.space.upper))),
            "certificate": e.certificate.as_dict(), "message": e.message}


def _opt_to_json(r: OptResult) -> dict:
    mode = r.space.ring if isinstance(r.space.ring, str) else "circular"
    return {"x": [float(v) for v in r.x], "ring_mode": mode,
            "mean_crank_power": r.mean_crank_power, "nfev": r.nfev, "nfail": r.nfail,
            "message": r.message, "success": r.success, "history": r.history.tolist(),
            "method": r.method, "seed": r.seed, "cadence_rpm": r.cadence_rpm,
            "wall_time": r.wall_time, "objective_power": r.objective_power,
            "certificate": r.certificate.as_dict(), "starts": [e.as_dict() for e in r.starts],
            "max_ratio": r.max_ratio}


def _opt_from_json(d: dict) -> OptResult:
    space = DesignSpace(d["ring_mode"])
    x = np.asarray(d["x"], float)
    exc, ring = space.decode(x)
    cert = d.get("certificate")
    return OptResult(ring=ring, excitation=exc, mean_crank_power=float(d["mean_crank_power"]),
                     x=x, nfev=int(d["nfev"]), nfail=int(d["nfail"]), message=d["message"],
                     success=bool(d["success"]), history=np.asarray(d["history"], float),
                     method=d["method"], seed=int(d["seed"]), cadence_rpm=float(d["cadence_rpm"]),
                     wall_time=float(d["wall_time"]), space=space,
                     objective_power=float(d.get("objective_power", math.nan)),
                     certificate=Certificate.from_dict(cert) if cert else Certificate(),
                     starts=tuple(StartEnd.from_dict(e) for e in d.get("starts", ())),
                     max_ratio=None if d.get("max_ratio") is None else float(d["max_ratio"]))


def _atomic_json(path: str, obj) -> None:
    atomic_write_text(path, json.dumps(obj, indent=1))


def _load_study_checkpoint(path: str, cadence_rpm: float | None) -> RingStudy:
    """The RingStudy saved in a study checkpoint, or CheckpointError naming the file and what
    is wrong with it (unreadable, not JSON, an arm missing or malformed, another cadence than
    ``cadence_rpm`` when that is given)."""
    def bad(what):
        return CheckpointError(f"study checkpoint {path!r} cannot be used: {what} (remove it to "
                               "run this optimization again)")

    try:
        with open(path, encoding="utf-8") as fh:
            d = json.load(fh)
    except UnicodeDecodeError as exc:
        raise bad(f"not a text file (byte {exc.start} is not UTF-8)") from None
    except json.JSONDecodeError as exc:
        raise bad(f"not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") \
            from None
    except RecursionError:
        raise bad("not usable JSON (nested too deeply)") from None
    except OSError as exc:
        raise bad(f"cannot be read: {exc.strerror or exc}") from None
    if not isinstance(d, dict):
        raise bad(f"it holds a JSON {type(d).__name__}, not an object")
    missing = [k for k in ("cadence_rpm", "circular", "free", "circular_first") if k not in d]
    if missing:
        raise bad(f"it has no {', '.join(map(repr, missing))}")
    cad = d["cadence_rpm"]
    if (isinstance(cad, bool) or not isinstance(cad, (int, float))
            or (cadence_rpm is not None and float(cad) != float(cadence_rpm))):
        raise bad(f"it is of cadence_rpm {cad!r}"
                  + ("" if cadence_rpm is None else f", not {cadence_rpm!r}"))
    arms = {}
    for arm, mode in (("circular", "circular"), ("free", "free"),
                      ("circular_first", "circular"), ("ellipse", "ellipse")):
        a = d.get(arm)
        if a is None and arm in ("circular_first", "ellipse"):
            arms[arm] = None  # method "converge" has no separate first circular optimum
            continue
        if not isinstance(a, dict):
            raise bad(f"arm {arm!r} holds a JSON {type(a).__name__}, not an object")
        if a.get("ring_mode") != mode:
            raise bad(f"arm {arm!r} has ring_mode {a.get('ring_mode')!r}, expected {mode!r}")
        try:
            arms[arm] = _opt_from_json(a)
        except KeyError as exc:
            raise bad(f"arm {arm!r} has no {exc.args[0]!r}") from None
        except (TypeError, ValueError) as exc:
            raise bad(f"arm {arm!r}: {' '.join(str(exc).split())}") from None
    return RingStudy(float(cad), arms["circular"], arms["free"], arms["circular_first"],
                     arms["ellipse"])


def load_ring_study(path: str, cadence_rpm: float | None = None) -> RingStudy:
    """The :class:`RingStudy` a study saved (``chainopt reproduce``'s
    ``checkpoints/ring-<rpm>rpm-seed<k>.json``), of ``cadence_rpm`` if given (else the
    file's); :class:`chainopt.CheckpointError` when the file cannot be used."""
    return _load_study_checkpoint(path, cadence_rpm)


def _checkpointed_study(rider, cadence_rpm, ckdir, tag, resume, **kw) -> RingStudy:
    """optimal_ring(...), or its saved result when ``resume`` and ``ckdir/tag.json`` exists
    (results are stored with every float's exact value, so a resumed study is identical)."""
    path = os.path.join(ckdir, f"{tag}.json")
    if resume and os.path.exists(path):
        return _load_study_checkpoint(path, cadence_rpm)
    st = optimal_ring(rider, cadence_rpm, **kw)
    os.makedirs(ckdir, exist_ok=True)
    _atomic_json(path, {"cadence_rpm": cadence_rpm, "circular": _opt_to_json(st.circular),
                        "free": _opt_to_json(st.free),
                        "circular_first": (_opt_to_json(st.circular_first)
                                           if st.circular_first else None),
                        "ellipse": _opt_to_json(st.ellipse) if st.ellipse else None})
    return st


def convergence_note(st: "RingStudy") -> str:
    """A warning sentence when the free-ring arm ended below the circular arm ('' otherwise):
    the circle is inside the free-ring search space, so that only happens when the budget was
    too small for the optimizer to separate the ring's effect (a few per cent) from its own
    progress on the excitation."""
    if st.free.mean_crank_power >= st.circular.mean_crank_power:
        return ""
    return (f"At {st.cadence_rpm:g} rpm the free-ring optimization ended "
            f"{-st.gain_percent:.2f} % below the circular one although the circle is inside its "
            f"search space: {st.free.nfev} evaluations per arm did not converge (the ring's "
            "effect is a few per cent, less than what a short run leaves on the excitation); "
            "raise the budget (the full study uses 3000 per optimization).")


#: the report functions (:mod:`chainopt.report`), registered by that module when it is imported:
#: studies compute and reports write, and this module never imports the report module
_REPORT = {}


def _register_report(**functions) -> None:
    """Called by :mod:`chainopt.report`: its writers, also reachable here by their names
    (``chainopt.study.write_report``, ``chainopt.study.reproduce``)."""
    _REPORT.update(functions)
    globals().update(functions)


def _report(name: str):
    if name not in _REPORT:  # only when chainopt.study was loaded without the package
        raise RuntimeError(f"chainopt.report is not loaded: import chainopt.report to use {name}")
    return _REPORT[name]


def _stop_if_interrupted(r: OptResult) -> None:
    if r.interrupted:  # Ctrl-C: stop the study (finished optimizations are checkpointed)
        raise KeyboardInterrupt


def _rider_arg(rider) -> Rider:
    """``rider`` (None: the default rider), or TypeError naming the argument."""
    if rider is None:
        return Rider.default()
    if not isinstance(rider, Rider):
        raise TypeError(f"rider must be a chainopt.Rider or None, got {rider!r} "
                        f"({type(rider).__name__})")
    return rider


def _sequence_arg(name: str, value, *, empty: bool = False) -> list:
    """``value`` as a list (any iterable but a str, bytes or mapping), or TypeError/ValueError
    naming the argument."""
    if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__iter__"):
        raise TypeError(f"{name} must be a sequence (list or tuple), got {value!r} "
                        f"({type(value).__name__})")
    out = list(value)
    if not out and not empty:
        raise ValueError(f"{name} must not be empty")
    return out


def _cadences_arg(name: str, value) -> list:
    """A non-empty list of distinct cadences [rpm] in (0, 400], as simulate accepts."""
    out = [V.real(f"{name}[{i}]", v, lo=0, lo_open=True, hi=400.0)
           for i, v in enumerate(_sequence_arg(name, value))]
    if len(set(out)) != len(out):
        raise ValueError(f"{name} must not repeat a cadence, got {value!r}")
    return out


def _factors_arg(name: str, value, *, empty: bool) -> list:
    """A list of time-constant factors, each a finite real > 0."""
    return [V.real(f"{name}[{i}]", v, lo=0, lo_open=True)
            for i, v in enumerate(_sequence_arg(name, value, empty=empty))]


def _method_arg(name: str, value) -> str:
    if not isinstance(value, str):
        raise TypeError(f"{name} must be a str (an optimizer name), got {value!r} "
                        f"({type(value).__name__})")
    return value


def _check_out_folder(out) -> None:
    """Fail before any optimization if the report folder ``out`` cannot be made: an existing
    path that is not a folder, or a parent that is a file (OSError naming the path)."""
    path = os.path.abspath(os.fspath(out))
    probe = path
    while not os.path.exists(probe):
        parent = os.path.dirname(probe)
        if parent == probe:
            break
        probe = parent
    if not os.path.isdir(probe):
        raise FileExistsError(f"report folder {os.fspath(out)!r} cannot be made: {probe!r} is a "
                              f"file, not a folder")
    if not os.access(probe, os.W_OK):
        raise PermissionError(f"report folder {os.fspath(out)!r} cannot be made: {probe!r} is "
                              f"not writable")


#: the anchors of :func:`optimal_ring`'s optimizations with method "converge", by ring
#: (``StartEnd.anchor`` indexes them): where each one's starts begin or are perturbed around
RING_ANCHORS = {"circular": ("full effort",),
                "ellipse": ("circular optimum", "full effort"),
                "free": ("circular optimum", "full effort", "ellipse optimum")}
#: the anchor ``warm_from`` adds to each arm, after those of RING_ANCHORS
WARM_ANCHOR = "warm_from's optimum"


def anchor_names(kind: str, ellipse: bool = True) -> tuple:
    """Names of the anchors of :func:`optimal_ring`'s ``kind`` arm (``StartEnd.anchor``
    indexes them): :data:`RING_ANCHORS`, without the ellipse optimum in a study without the
    ellipse arm, then :data:`WARM_ANCHOR`."""
    base = RING_ANCHORS[kind]
    if kind == "free" and not ellipse:
        base = base[:2]
    return base + (WARM_ANCHOR,)


def optimal_ring(rider: Rider | None = None, cadence_rpm: float = 90.0, *,
                 method: str = DEFAULT_METHOD, max_evals: int = QUICK_BUDGET, seed: int = 0,
                 out: str | None = None, progress: bool | None = None, ellipse: bool = False,
                 max_ratio: float | None = None, warm_from: "RingStudy | None" = None,
                 **kw) -> RingStudy:
    """The circular optimum and the free-ring optimum (and with ``ellipse`` the ellipse's) at
    one cadence, ``max_evals`` evaluations per optimization; figures and ``result.json`` in
    ``out`` when given.  ``max_ratio`` limits the optimized rings' ratio.

    Method ``"converge"`` (the default): the circular optimum, then the ellipse and the free
    ring, each with several anchors for its starts (the circular optimum's excitation on the
    circle, the full-effort start, and for the free ring the ellipse optimum;
    :data:`RING_ANCHORS`); each optimization carries its certificate.  ``warm_from``: a
    RingStudy (another cadence's, or another rider's) whose optimum of each arm is one more
    anchor of the same arm -- a continuation: at 120 rpm the circle's starts from full effort
    agreed on 1010.6 W, while from the 60- or 90-rpm circular optimum they reach 1052.7 W.
    Other methods (e.g. the paper's ``"sa"``): a first circular optimum, then from it a
    circular and a free-ring arm with the same further budget each, as the paper's
    comparison."""
    rider = _rider_arg(rider)
    ellipse = V.boolean("ellipse", ellipse)
    if out:
        _check_out_folder(out)
    ring_kw = {} if max_ratio is None else {"max_ratio": max_ratio}
    converge = isinstance(method, str) and method.split(":")[0] == "converge"
    if warm_from is not None and not isinstance(warm_from, RingStudy):
        raise TypeError(f"warm_from must be a RingStudy or None, got {warm_from!r} "
                        f"({type(warm_from).__name__})")
    if warm_from is not None and not converge:
        raise ValueError("warm_from gives further anchors of method 'converge'; method "
                         f"{method!r} has one start point")

    def further(kind):  # warm_from's optimum of this arm, in this arm's design space
        o = None if warm_from is None else getattr(warm_from, kind)
        if o is None:
            return []
        return [DesignSpace(kind).encode(o.excitation, None if kind == "circular" else o.ring)]

    x0c = None
    if converge and warm_from is not None:
        x0c = np.array([DesignSpace("circular").effort_start(), *further("circular")])
    first = optimize(rider, cadence_rpm, ring="circular", method=method, max_evals=max_evals,
                     seed=seed, progress=progress, x0=x0c, **kw)
    _stop_if_interrupted(first)
    # the arms continue from an optimum: SA starts with small steps (5 % of each range), so
    # its heat-up temperature reflects local moves instead of a random restart
    if method == "sa" or method.startswith("pipeline:sa+") or converge:
        kw = dict(kw)
        kw["sa_options"] = {"vm_fraction": 0.05, **(kw.get("sa_options") or {})}
    if converge:
        circ, first = first, None
    else:
        # both arms then get the same further budget from the same point: the circular arm
        # keeps optimizing the excitation, the free arm also moves the ring (the circle is its
        # start, so it cannot end below the first circular optimum)
        circ = optimize(rider, cadence_rpm, ring="circular", method=method,
                        max_evals=max_evals, seed=seed + 1, x0=first.x, progress=progress,
                        **kw)
        _stop_if_interrupted(circ)
        if circ.mean_crank_power < first.mean_crank_power:
            circ = first
    base = circ if converge else first
    arms = {}
    for kind in (("ellipse",) if ellipse else ()) + ("free",):
        space = DesignSpace(kind)
        x0 = space.encode(base.excitation, Chainring.circular())
        if converge:
            # several anchors: the circular optimum's excitation on the circle, the full-effort
            # start (at 120 rpm the ellipse's starts around the former agreed on ratio 2.23,
            # 1073.7 W; perturbations of the latter reached ratio 1.64, 1085.2 W, in
            # docs/model_sensitivity), and for the free ring the ellipse optimum, so that the
            # free ring (a superset) cannot end below the ellipse
            x0 = [x0, space.effort_start()]  # RING_ANCHORS
            if kind == "free" and arms.get("ellipse") is not None:
                e = arms["ellipse"]
                x0.append(space.encode(e.excitation, e.ring))
            x0 = np.array(x0 + further(kind))
        arms[kind] = optimize(rider, cadence_rpm, ring=kind, method=method,
                              max_evals=max_evals, seed=seed + 1, x0=x0, progress=progress,
                              **ring_kw, **kw)
        _stop_if_interrupted(arms[kind])
    st = RingStudy(cadence_rpm, circ, arms["free"], first, arms.get("ellipse"))
    if out:
        _report("write_report")(rider, st, out)
    return st


# ---------------------------------------------------------------------------------------------
# The paper's study at several cadences
# ---------------------------------------------------------------------------------------------
#: Crank regions of the paper's Fig. 2 (notes: literature sec. 4), degrees, clockwise from TDC.
REGIONS = ((330.0, 30.0), (30.0, 150.0), (150.0, 210.0), (210.0, 330.0))


def region_work(res, regions=REGIONS, leg: int = 0) -> np.ndarray:
    """Musculotendon work [J] of every actuator of one leg within each crank region of the
    analysed cycle: the time integral of musculotendon power (paper sec. 2.4), trapezoidal rule
    on the recorded samples; regions by the right crank angle.  Shape (nregions, nact)."""
    c = res.cycle()
    t = res.time[c]
    th = np.mod(np.degrees(res.crank_angle[c]), 360.0)
    P = res.musculotendon_power[c, leg]
    out = np.zeros((len(regions), P.shape[1]))
    for r, (lo, hi) in enumerate(regions):
        inside = ((th >= lo) & (th < hi)) if lo < hi else ((th >= lo) | (th < hi))
        w = np.where(inside, 1.0, 0.0)
        mid = 0.5 * (w[1:] + w[:-1])[:, None]
        out[r] = np.sum(mid * 0.5 * (P[1:] + P[:-1]) * np.diff(t)[:, None], axis=0)
    return out


#: the study's default optimizer: the package's default (starts at full effort and
#: perturbations of it, each converged by gradient steps, with a certificate;
#: "pipeline:sa+LN_BOBYQA" was the earlier study's)
REPRODUCE_METHOD = DEFAULT_METHOD
#: default evaluations per optimization; with 3 seeds x 3 cadences x 3 optimizations and the
#: time-constant sensitivity (2 x 3 more) the full study is 99 000 simulations: 98 min on 2
#: cores of the reference machine, partly shared with other jobs (docs/reproduce/README.md)
REPRODUCE_BUDGET = 3000


def _spread(a) -> dict:
    a = np.asarray([v for v in a if v is not None and np.isfinite(v)], float)
    if a.size == 0:  # e.g. every optimum circular: no orientation
        return {"mean": None, "std": None, "min": None, "max": None}
    return {"mean": float(a.mean()), "std": float(a.std()), "min": float(a.min()),
            "max": float(a.max())}


def _orientation(ring) -> float | None:
    return None if ring.is_circular else float(ring.orientation_deg)


def time_constant_sensitivity(rider: Rider | None = None, cadence_rpm: float = 90.0,
                              factors=(0.5, 1.0, 1.5), *, method: str = DEFAULT_METHOD,
                              max_evals: int = 2000, seed: int = 0, progress=None,
                              **kw) -> list:
    """The paper's sensitivity analysis (Discussion): optimal ring and power with the activation
    and deactivation time constants scaled by each factor (1 = 10 / 20 ms).  Returns a list of
    dicts (factor, tau_act, tau_deact, circular and optimal power, gain, ratio, orientation)."""
    rider = _rider_arg(rider)
    factors = _factors_arg("factors", factors, empty=False)
    rows = []
    for f in factors:
        r = rider.with_(tau_act=rider.tau_act * f, tau_deact=rider.tau_deact * f)
        st = optimal_ring(r, cadence_rpm, method=method, max_evals=max_evals, seed=seed,
                          progress=progress, **kw)
        ring = st.free.ring
        rows.append({"factor": f, "tau_act_s": r.tau_act, "tau_deact_s": r.tau_deact,
                     "circular_W": st.circular.mean_crank_power,
                     "optimal_W": st.free.mean_crank_power, "gain_percent": st.gain_percent,
                     "ratio": ring.ratio,
                     "orientation_deg": None if ring.is_circular else ring.orientation_deg})
    return rows


def robustness(rider: Rider | None = None, cadence_rpm: float = 90.0, seeds=(0, 1, 2), *,
               method: str = DEFAULT_METHOD, max_evals: int = 2000, progress=None,
               **kw) -> dict:
    """Several seeds at one cadence: the spread of ratio, orientation and power (the paper
    found "similar chainring shapes regardless of the initial starting parameters")."""
    rider = _rider_arg(rider)
    seeds = [V.integer(f"seeds[{i}]", v) for i, v in enumerate(_sequence_arg("seeds", seeds))]
    runs = [optimal_ring(rider, cadence_rpm, method=method, max_evals=max_evals, seed=s,
                         progress=progress, **kw) for s in seeds]
    ratio = np.array([r.free.ring.ratio for r in runs])
    ori = np.array([np.nan if r.free.ring.is_circular else r.free.ring.orientation_deg
                    for r in runs])
    p = np.array([r.free.mean_crank_power for r in runs])
    g = np.array([r.gain_percent for r in runs])
    def spread(a):
        a = a[np.isfinite(a)]
        if a.size == 0:  # e.g. every optimum circular: no orientation
            return {"mean": None, "std": None, "min": None, "max": None}
        return {"mean": float(a.mean()), "std": float(a.std()), "min": float(a.min()),
                "max": float(a.max())}

    return {"cadence_rpm": cadence_rpm, "seeds": list(seeds), "ratio": spread(ratio),
            "orientation_deg": spread(ori), "optimal_W": spread(p), "gain_percent": spread(g),
            "runs": [r.as_dict() for r in runs]}


def knee_loads(res, regions=REGIONS, leg: int = 0) -> dict:
    """Tibiofemoral compressive and shear force of the analysed cycle (see
    :class:`~chainopt.SimResult`): mean, peak, and impulse [N s] within each crank region
    (trapezoidal rule on the recorded samples), as in the paper's knee-load analysis (methods of
    Neptune & Kautz 2000)."""
    res = joint_ranges._sim_result("res", res)
    leg = V.integer("leg", leg, lo=0, hi=1)
    c = res.cycle()
    t = res.time[c]
    th = np.mod(np.degrees(res.crank_angle[c]), 360.0)
    out = {}
    for name, F in (("compression", res.knee_compression[c, leg]),
                    ("shear", res.knee_shear[c, leg])):
        imp = []
        for lo, hi in regions:
            inside = ((th >= lo) & (th < hi)) if lo < hi else ((th >= lo) | (th < hi))
            w = 0.5 * (inside[1:].astype(float) + inside[:-1])
            imp.append(float(np.sum(w * 0.5 * (F[1:] + F[:-1]) * np.diff(t))))
        trap = getattr(np, "trapezoid", None) or np.trapz
        out[name] = {"mean_N": float(trap(F, t) / (t[-1] - t[0])),
                     "peak_N": float(np.max(np.abs(F))), "impulse_Ns": imp}
    return out


def compare_rings(rider, ring_list, cadence_rpm: float, *, budget: int, seed: int = 0,
                  method: str = DEFAULT_METHOD, threads=None, progress=None, start=None,
                  base_budget: int | None = None, ring_method: str | None = None) -> list:
    """Each ring with the excitation optimized for it, ranked by mean crank power.

    ``ring_list``: (key, Chainring) pairs.  Every ring starts from the same excitation:
    ``start`` (an :class:`Excitation`, e.g. the circular optimum of a saved study), or else the
    circular ring's optimum found with ``base_budget`` evaluations (default 4 x ``budget``) of
    ``method``.  From it each ring gets ``budget`` evaluations of ``ring_method`` (default
    ``LN_BOBYQA``: a local refinement, which is what a good common start needs; pass ``"sa"``
    for annealing with small steps); a ring on which the common start does not simulate starts
    from the default pattern.  Returns dicts (key, name, power [W], gain over the circular
    ring [%], power-meter reading [W] and its error [%], ratio, orientation [deg], evaluations,
    wall time [s], rank), best first.

    Every argument is checked before the first optimization (TypeError/ValueError naming it);
    ``budget`` by its own name, before the base budget derived from it."""
    rider = _rider_arg(rider)
    pairs = _sequence_arg("ring_list", ring_list)
    ring_list = []
    for i, item in enumerate(pairs):
        if (not isinstance(item, (tuple, list)) or len(item) != 2
                or not isinstance(item[0], str) or not isinstance(item[1], Chainring)):
            raise TypeError(f"ring_list[{i}] must be a (key, Chainring) pair, got {item!r}"[:300])
        ring_list.append((item[0], item[1]))
    cadence_rpm = V.real("cadence_rpm", cadence_rpm, lo=0, lo_open=True, hi=400.0)
    budget = V.integer("budget", budget, lo=1)
    seed = V.integer("seed", seed)
    method = _method_arg("method", method)
    if ring_method is not None:
        ring_method = _method_arg("ring_method", ring_method)
    if base_budget is not None:
        base_budget = V.integer("base_budget", base_budget, lo=1)
    if start is not None and not isinstance(start, Excitation):
        raise TypeError(f"start must be a chainopt.Excitation or None, got {start!r} "
                        f"({type(start).__name__})")
    if start is None:
        base = optimize(rider, cadence_rpm, ring="circular", method=method,
                        max_evals=base_budget or 4 * budget, seed=seed, threads=threads,
                        progress=progress)
        _stop_if_interrupted(base)
        start = base.excitation
    ring_method = ring_method or "LN_BOBYQA"
    rows = []
    for key, ring in ring_list:
        t0 = time.perf_counter()
        space = DesignSpace(ring)
        sa = {"vm_fraction": 0.05} if ring_method == "sa" else None
        try:
            r = optimize(rider, cadence_rpm, ring=ring, method=ring_method, max_evals=budget,
                         seed=seed + 1, x0=space.encode(start), threads=threads,
                         progress=progress, sa_options=sa)
        except OptimizationError:
            # the common start does not simulate on this ring (the leg cannot follow it, or
            # the motion is not periodic): the default pattern instead
            r = optimize(rider, cadence_rpm, ring=ring, method=ring_method, max_evals=budget,
                         seed=seed + 1, x0=space.encode(Excitation.default()),
                         threads=threads, progress=progress, sa_options=sa)
        _stop_if_interrupted(r)
        res = simulate(rider, ring, r.excitation, cadence_rpm=cadence_rpm, samples_per_cycle=360,
                       rtol=1e-6, atol=1e-6)
        pm = res.power_meter()
        rows.append({"key": key, "name": ring.name, "mean_crank_power_W": r.mean_crank_power,
                     "power_meter_W": pm["time_averaged_torque_W"],
                     "power_meter_error_percent": pm["reading_error_percent"],
                     "ratio": ring.ratio,
                     "orientation_deg": None if ring.is_circular else ring.orientation_deg,
                     "nfev": r.nfev, "wall_time_s": time.perf_counter() - t0})
    circ = next((row["mean_crank_power_W"] for row in rows if row["key"] == "circular-42"),
                math.nan)
    for row in rows:
        row["gain_percent"] = 100.0 * (row["mean_crank_power_W"] / circ - 1.0)
    rows.sort(key=lambda row: -row["mean_crank_power_W"])
    for k, row in enumerate(rows):
        row["rank"] = k + 1
    return rows


# ---------------------------------------------------------------------------------------------
# Landscape and ratio limit: optimal power of fixed ellipses, and of the best ellipse under a
# ratio limit, with the excitation re-optimized at every point by gradient convergence
# ---------------------------------------------------------------------------------------------
#: gradient convergence from a warm start (method "converge", no annealing): one start from
#: it, and perturbed ones after it only where too few agree (CONVERGE's agree, max_starts);
#: the excitation of a neighbouring point is already near the optimum of this one
WARM_CV_OPTIONS = {"starts": 1, "global": "perturb"}
#: ratios and orientations [deg] of :func:`landscape`'s default grid at 90 rpm (the paper's
#: optimum, 1.29 at 91.8 deg, and this model's, beyond 1.5 near 100 deg, both inside)
LANDSCAPE_RATIOS = (1.0, 1.15, 1.3, 1.45, 1.6, 1.8, 2.0, 2.2)
LANDSCAPE_ORIENTATIONS = (60.0, 70.0, 80.0, 90.0, 100.0, 110.0, 120.0, 130.0)
#: largest allowed ratios of :func:`ratio_limit_study`
RATIO_LIMITS = (1.0, 1.1, 1.2, 1.3, 1.4, 1.6, 1.8, 2.0, 2.5)


def _load_points(path, settings) -> dict:
    """The points saved in ``path`` by a study with the same settings ({} when there is none)."""
    if not path or not os.path.exists(path):
        return {}
    try:
        with open(path, encoding="utf-8") as fh:
            d = json.load(fh)
    except (OSError, ValueError) as exc:
        raise CheckpointError(f"study checkpoint {path!r} cannot be read: {exc} (remove it to "
                              "start again)") from None
    if not isinstance(d, dict) or d.get("settings") != settings:
        raise CheckpointError(f"study checkpoint {path!r} was written with other settings "
                              f"({d.get('settings') if isinstance(d, dict) else d!r}); remove "
                              "it or pass another checkpoint")
    return d.get("points", {})


def _warm_point(rider, cadence_rpm, ring, start: Excitation, *, max_evals, rtol, progress,
                max_ratio=None, kind=None) -> dict:
    """The excitation (and, for ``kind``, the ring) optimized by gradient convergence from
    ``start``; a JSON-ready dict with the power, the ring and the certificate."""
    target = kind if kind is not None else ring
    space = DesignSpace(target)
    x0 = space.encode(start, ring if kind is not None else None)
    kw = {"max_ratio": max_ratio} if max_ratio is not None else {}
    r = optimize(rider, cadence_rpm, ring=target, method="converge", max_evals=max_evals,
                 x0=x0, progress=progress, rtol=rtol, cv_options=WARM_CV_OPTIONS, **kw)
    _stop_if_interrupted(r)
    c = r.certificate
    return {"power_W": r.mean_crank_power, "ratio": r.ring.ratio,
            "orientation_deg": _orientation(r.ring), "ring": ring_dict(r.ring),
            "excitation": [float(v) for v in r.excitation.vector], "nfev": r.nfev,
            "ngrad": r.ngrad, "wall_time_s": r.wall_time,
            "projected_gradient": c.projected_gradient, "converged": bool(c.converged),
            "active_bounds": list(c.active_bounds), "message": r.message}


def _first_warm_point(rider, cadence_rpm, ring, starts, **kw) -> dict:
    """:func:`_warm_point` from the first of ``starts`` whose optimization runs (a start can
    fail on a ring it was not made for: the leg cannot follow, or the motion is not periodic);
    a point with power nan and the reason when every start fails."""
    why = ""
    for exc in starts:
        try:
            return _warm_point(rider, cadence_rpm, ring, exc, **kw)
        except OptimizationError as exc_:
            why = str(exc_)
    return {"power_W": math.nan, "ratio": ring.ratio, "orientation_deg": _orientation(ring),
            "ring": ring_dict(ring), "excitation": None, "nfev": 0, "ngrad": 0,
            "wall_time_s": 0.0, "projected_gradient": math.nan, "converged": False,
            "active_bounds": [], "message": f"every start failed: {why}"}


def _base_excitation(rider, cadence_rpm, start, max_evals, progress, seed=0):
    """The circular optimum the warm starts begin from: ``start`` (an Excitation, or a
    :class:`RingStudy`/:class:`OptResult` whose circular excitation is used) or a converged
    circular optimum of the default method."""
    if isinstance(start, RingStudy):
        return start.circular.excitation, start.circular.mean_crank_power
    if isinstance(start, OptResult):
        return start.excitation, start.mean_crank_power
    if isinstance(start, Excitation):
        return start, None
    if start is not None:
        raise TypeError("start must be an Excitation, an OptResult, a RingStudy or None, got "
                        f"{start!r} ({type(start).__name__})")
    r = optimize(rider, cadence_rpm, ring="circular", max_evals=max_evals, seed=seed,
                 progress=progress)
    _stop_if_interrupted(r)
    return r.excitation, r.mean_crank_power


def shrink_ratio(ring: Chainring, limit: float) -> Chainring:
    """``ring`` (a superellipse, Rankin & Neptune 2008 eq. 2) with its scale factors' ratio
    a/b drawn toward 1 until its
    ratio Dmax/Dmin is at most ``limit`` (the ring itself if it is): the same exponents and
    rotation, by bisection on the exponent t of (a/b)^t."""
    if ring.ratio <= limit:
        return ring
    a, b, g = ring.a, ring.b, math.sqrt(ring.a * ring.b)
    q = a / b

    def at(t):
        return Chainring.superellipse(g * q ** (t / 2), g * q ** (-t / 2), ring.n1, ring.n2,
                                      math.degrees(ring.phi), ring.teeth, ring.pitch)

    lo, hi = 0.0, 1.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if at(mid).ratio <= limit else (lo, mid)
    return at(lo)


def _ring_of(p) -> Chainring:
    rd = p["ring"]
    return Chainring.superellipse(rd["a_m"], rd["b_m"], rd["n1"], rd["n2"], rd["phi_deg"])


def _downward_chain(rider, c, limits, rows, points, top, settings, checkpoint, **kw) -> None:
    """The second chain of :func:`ratio_limit_study`, down from the largest limit: each limit
    above 1 also from the next larger limit's optimum (at the largest, from ``top``, the
    unconstrained optimum, when given), its ring shrunk to this limit (:func:`shrink_ratio`);
    where that ends higher, it replaces the upward chain's point (``"from_above"``).  At 120
    rpm, from the 1010.6-W circle of a local optimum, the upward chain alone ended at 1065 W
    (ratio 1.98) where an ellipse of ratio 1.64 gives 1085.2 W: a continuation in the limit
    loses an optimum that appears away from the previous one."""
    ring = kw.pop("ring")
    for i in range(len(limits) - 1, -1, -1):
        lim = limits[i]
        if lim <= 1.0:
            break
        if i == len(limits) - 1:
            if top is None:
                continue
            exc, above = top.excitation, top.ring
        else:
            if rows[i + 1]["excitation"] is None:
                continue
            exc, above = Excitation.from_vector(rows[i + 1]["excitation"]), _ring_of(rows[i + 1])
        k = f"{c:g}:{lim:g}:down"
        if k not in points:
            points[k] = _first_warm_point(rider, c, shrink_ratio(above, lim), [exc],
                                          max_ratio=lim, kind=ring, **kw)
            if checkpoint:
                _atomic_json(checkpoint, {"settings": settings, "points": points})
        p = points[k]
        if math.isfinite(p["power_W"]) and not p["power_W"] <= rows[i]["power_W"]:
            rows[i] = dict(p, from_above=True)


def _below(prev: dict, p: dict) -> bool:
    """A limit's point ``p`` ended below the previous (smaller) limit's ``prev``, whose optimum
    is within this limit too (or ``p`` failed)."""
    return math.isfinite(prev["power_W"]) and not p["power_W"] >= prev["power_W"]


def _carried(prev: dict, p: dict) -> dict:
    """The previous limit's point standing for ``p``, which ended below it."""
    return dict(prev, carried=True,
                message=f"the previous limit's optimum stands (this limit's best ended at "
                        f"{p['power_W']:.2f} W: {p['message']})")


def landscape(rider: Rider | None = None, cadence_rpm: float = 90.0, *,
              ratios=LANDSCAPE_RATIOS, orientations=LANDSCAPE_ORIENTATIONS, start=None,
              max_evals: int = 120, base_evals: int = 3000, rtol: float | None = None,
              checkpoint: str | None = None, progress=None) -> dict:
    """The power landscape of ellipses: at every (ratio, orientation) of the grid, the optimal
    mean crank power of that fixed ellipse (:meth:`Chainring.ellipse`), the excitation
    re-optimized by gradient convergence (method "converge" with :data:`WARM_CV_OPTIONS`, at
    most ``max_evals`` evaluations) from the best already computed neighbour's excitation (the
    circular optimum's at the first point).  Points are visited row by row in a serpentine, so
    that every point has a computed neighbour.

    ``start``: the circular optimum's excitation (an Excitation, OptResult or RingStudy);
    default: the default method's circular optimum with ``base_evals`` evaluations.
    ``checkpoint``: a JSON file saved after every point; a run with the same settings resumes
    from it.  Returns a dict: ``ratios``, ``orientations``, ``power_W`` and ``gain_percent``
    (len(ratios) x len(orientations); ratio 1 is the circle, computed once), the circle's power,
    the best point and every point's certificate (projected gradient, converged)."""
    rider = _rider_arg(rider)
    cadence_rpm = V.real("cadence_rpm", cadence_rpm, lo=0, lo_open=True, hi=400.0)
    ratios = [V.real(f"ratios[{i}]", v, lo=1.0, hi=4.0)
              for i, v in enumerate(_sequence_arg("ratios", ratios))]
    orientations = [V.real(f"orientations[{i}]", v, lo=-360.0, hi=360.0)
                    for i, v in enumerate(_sequence_arg("orientations", orientations))]
    max_evals = V.integer("max_evals", max_evals, lo=1)
    base_evals = V.integer("base_evals", base_evals, lo=1)
    rtol = GRADIENT_RTOL if rtol is None else V.real("rtol", rtol, lo=0, lo_open=True, hi=0.1)
    t0 = time.perf_counter()
    exc0, _ = _base_excitation(rider, cadence_rpm, start, base_evals, progress)
    settings = {"cadence_rpm": cadence_rpm, "ratios": ratios, "orientations": orientations,
                "max_evals": max_evals, "rtol": rtol, "start": [float(v) for v in exc0.vector]}
    points = _load_points(checkpoint, settings)
    nr, no = len(ratios), len(orientations)

    def key(i, j):
        return f"{i},{j}" if ratios[i] > 1.0 else f"{i},0"

    def computed_neighbours(i, j):
        """The finished points beside (i, j), best first."""
        near = [points[key(a, b)] for a, b in ((i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1))
                if 0 <= a < nr and 0 <= b < no and key(a, b) in points
                and math.isfinite(points[key(a, b)]["power_W"])]
        return sorted(near, key=lambda p: -p["power_W"])

    order = []
    for i in range(nr):
        js = range(no) if i % 2 == 0 else range(no - 1, -1, -1)
        order += [(i, j) for j in (js if ratios[i] > 1.0 else [0])]
    for i, j in order:
        k = key(i, j)
        if k in points:
            continue
        near = computed_neighbours(i, j)
        starts = [Excitation.from_vector(p["excitation"]) for p in near] + [exc0]
        ring = (Chainring.ellipse(ratios[i], orientations[j]) if ratios[i] > 1.0
                else Chainring.circular())
        points[k] = _first_warm_point(rider, cadence_rpm, ring, starts, max_evals=max_evals,
                                      rtol=rtol, progress=progress)
        if checkpoint:
            _atomic_json(checkpoint, {"settings": settings, "points": points})
    # a point that failed from the neighbours computed before it gets the others' excitations
    # (the serpentine reaches a point's other neighbours later), twice over the grid
    for _ in range(2):
        for i, j in order:
            k = key(i, j)
            if math.isfinite(points[k]["power_W"]):
                continue
            near = computed_neighbours(i, j)
            if not near:
                continue
            ring = Chainring.ellipse(ratios[i], orientations[j])
            tries = points[k].get("retried", 0) + 1  # over every run that resumed
            kw = dict(max_evals=max_evals, rtol=rtol, progress=progress)
            p = _first_warm_point(rider, cadence_rpm, ring,
                                  [Excitation.from_vector(q["excitation"]) for q in near], **kw)
            if not math.isfinite(p["power_W"]):
                # a bridge: the ellipse halfway from the best neighbour, optimized from its
                # excitation, gives this point its start (a 10-deg step can take the foot
                # beyond the leg's reach where 5 deg does not)
                q = near[0]
                qo = q["orientation_deg"] if q["orientation_deg"] is not None else orientations[j]
                mid = Chainring.ellipse(0.5 * (q["ratio"] + ratios[i]),
                                        0.5 * (qo + orientations[j]))
                pm = _first_warm_point(rider, cadence_rpm, mid,
                                       [Excitation.from_vector(q["excitation"])], **kw)
                if math.isfinite(pm["power_W"]):
                    p = _first_warm_point(rider, cadence_rpm, ring,
                                          [Excitation.from_vector(pm["excitation"])], **kw)
                    p["bridge"] = {"ratio": pm["ratio"], "orientation_deg": pm["orientation_deg"],
                                   "power_W": pm["power_W"], "nfev": pm["nfev"]}
            points[k] = p
            points[k]["retried"] = tries
            if checkpoint:
                _atomic_json(checkpoint, {"settings": settings, "points": points})
    P = np.array([[points[key(i, j)]["power_W"] for j in range(no)] for i in range(nr)])
    circle = [points[key(i, 0)]["power_W"] for i in range(nr) if ratios[i] == 1.0]
    p_circ = circle[0] if circle else math.nan
    ib, jb = np.unravel_index(int(np.nanargmax(P)), P.shape)
    return {"cadence_rpm": cadence_rpm, "ratios": ratios, "orientations": orientations,
            "power_W": P.tolist(), "circular_W": p_circ,
            "gain_percent": (100.0 * (P / p_circ - 1.0)).tolist(),
            "best": {"ratio": ratios[ib], "orientation_deg": orientations[jb],
                     "power_W": float(P[ib, jb])},
            "projected_gradient": [[points[key(i, j)]["projected_gradient"] for j in range(no)]
                                   for i in range(nr)],
            "converged": [[points[key(i, j)]["converged"] for j in range(no)]
                          for i in range(nr)],
            "max_evals": max_evals, "rtol": rtol, "wall_time_s": time.perf_counter() - t0,
            "start_excitation": settings["start"], "points": points}


def ratio_limit_study(rider: Rider | None = None, cadences=(60.0, 90.0, 120.0), *,
                      limits=RATIO_LIMITS, ring: str = "ellipse", start=None,
                      max_evals: int = 300, base_evals: int = 3000, rtol: float | None = None,
                      checkpoint: str | None = None, progress=None) -> dict:
    """The gain against the largest allowed ratio: at each cadence the optimal ``ring``
    (``"ellipse"`` or ``"free"``) with ``max_ratio`` = each of ``limits`` (ascending; 1.0 is
    the circle), excitation and ring optimized by gradient convergence (method "converge" with
    :data:`WARM_CV_OPTIONS`, at most ``max_evals`` evaluations) from the previous limit's optimum
    (a continuation in the limit; the first from the circular optimum, ``start`` = {cadence:
    Excitation, OptResult or RingStudy} or the default method's with ``base_evals``).
    Answers "what does a 1.1, 1.2 or 1.3 ring give me?".  The previous limit's optimum is
    within every larger limit: where a run ends lower, it stands (``carried`` in the point).
    A second chain runs down from the largest limit (:func:`_downward_chain`; from the
    unconstrained optimum when ``start`` gives a RingStudy), and each limit keeps the higher
    of the two chains' points.
    ``checkpoint``: a JSON file saved after every point, resumed with the same settings.
    Returns {"cadences": {rpm: {"limits", "power_W", "gain_percent", "ratio",
    "orientation_deg", "points"}}, ...}."""
    rider = _rider_arg(rider)
    cadences = _cadences_arg("cadences", cadences)
    limits = sorted(V.real(f"limits[{i}]", v, lo=1.0, hi=4.0)
                    for i, v in enumerate(_sequence_arg("limits", limits)))
    V.choice("ring", ring, ("ellipse", "free"))
    max_evals = V.integer("max_evals", max_evals, lo=1)
    rtol = GRADIENT_RTOL if rtol is None else V.real("rtol", rtol, lo=0, lo_open=True, hi=0.1)
    start = start or {}
    if not isinstance(start, dict):
        raise TypeError(f"start must be a dict {{cadence: Excitation, OptResult or RingStudy}}, "
                        f"got {start!r}")
    t0 = time.perf_counter()
    given = {c: start.get(c, start.get(int(c))) for c in cadences}
    base = {c: _base_excitation(rider, c, given[c], base_evals, progress) for c in cadences}
    # the unconstrained optimum of this ring, where a RingStudy gives it: the top of the
    # downward chain
    top = {c: (getattr(given[c], ring, None) if isinstance(given[c], RingStudy) else None)
           for c in cadences}
    settings = {"cadences": cadences, "limits": limits, "ring": ring, "max_evals": max_evals,
                "rtol": rtol, "start": {str(c): [float(v) for v in base[c][0].vector]
                                        for c in cadences}}
    if any(t is not None for t in top.values()):
        settings["top"] = {str(c): [float(v) for v in t.x] for c, t in top.items()
                           if t is not None}
    points = _load_points(checkpoint, settings)
    out = {}
    for c in cadences:
        prev_exc, prev_ring = base[c][0], Chainring.circular()
        rows = []
        for lim in limits:
            k = f"{c:g}:{lim:g}"
            if k not in points:
                if lim <= 1.0:
                    p = _first_warm_point(rider, c, Chainring.circular(), [prev_exc, base[c][0]],
                                          max_evals=max_evals, rtol=rtol, progress=progress)
                else:
                    p = _first_warm_point(rider, c, prev_ring, [prev_exc, base[c][0]],
                                          max_evals=max_evals, rtol=rtol, progress=progress,
                                          max_ratio=lim, kind=ring)
                if rows and _below(rows[-1], p):
                    # the previous limit's optimum is within this limit too: a run that ended
                    # lower (or failed) lost its way, and the previous optimum stands
                    p = _carried(rows[-1], p)
                points[k] = p
                if checkpoint:
                    _atomic_json(checkpoint, {"settings": settings, "points": points})
            p = points[k]
            rows.append(p)
            if p["excitation"] is None:
                continue  # every start failed: the next limit starts where this one did
            prev_exc = Excitation.from_vector(p["excitation"])
            rd = p["ring"]
            if p["ratio"] > 1.0 + 1e-9:
                prev_ring = Chainring.superellipse(rd["a_m"], rd["b_m"], rd["n1"], rd["n2"],
                                                   rd["phi_deg"])
        _downward_chain(rider, c, limits, rows, points, top[c], settings, checkpoint,
                        ring=ring, max_evals=max_evals, rtol=rtol, progress=progress)
        for i in range(1, len(rows)):  # where the downward chain raised a smaller limit
            if _below(rows[i - 1], rows[i]):
                rows[i] = _carried(rows[i - 1], rows[i])
        p_circ = rows[0]["power_W"] if limits[0] <= 1.0 else base[c][1]
        P = np.array([r["power_W"] for r in rows])
        out[c] = {"limits": limits, "power_W": P.tolist(), "circular_W": p_circ,
                  "gain_percent": (100.0 * (P / p_circ - 1.0)).tolist() if p_circ else None,
                  "ratio": [r["ratio"] for r in rows],
                  "orientation_deg": [r["orientation_deg"] for r in rows], "points": rows}
    return {"ring": ring, "cadences": out, "max_evals": max_evals, "rtol": rtol,
            "wall_time_s": time.perf_counter() - t0, "start_excitation": settings["start"]}
