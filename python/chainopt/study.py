"""Studies built on :func:`chainopt.optimize`.

``optimal_ring(rider, cadence_rpm, ...)`` runs the paper's comparison at one cadence
(Rankin & Neptune 2008, sec. 2.1): an excitation-only optimization on the circular ring; from its
optimum two arms with the same further budget -- the circular ring (excitation only) and the
free ring (excitation and shape, starting at the circle, so never below the first circular
optimum); the gain compares the two arms, which have had the same total budget.  It writes a
machine-readable result, a summary and figures to a folder.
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
from .errors import CheckpointError
from .excitation import Excitation
from .chainring import Chainring
from .design import DesignSpace
from .optimize import OptResult, optimize
from .rider import Rider
from .simulate import simulate

#: evaluations per optimization of the quick runs (the demo, ``optimize --quick``, ``reproduce
#: --quick``, :func:`optimal_ring`'s default): at 400 the 90-rpm free-ring arm of seed 0 ended
#: 4.4 % below the circular arm (the ring's few per cent drown in the excitation's progress); at
#: 1000 it gained 2.8 % (seed 1: -0.1 %), in 2 min on 2 cores
QUICK_BUDGET = 1000
#: Rankin & Neptune (2008) Table 1: cadence -> (circular W, optimal W, % gain, ratio, orientation)
PAPER_TABLE1 = {60: (834.6, 858.4, 2.9, 1.35, 84.9), 90: (997.4, 1027.4, 3.0, 1.29, 91.8),
                120: (1022.8, 1052.8, 2.9, 1.24, 91.9)}


@dataclass(frozen=True)
class RingStudy:
    """Circular and free-ring optima at one cadence."""

    cadence_rpm: float
    circular: OptResult
    free: OptResult
    circular_first: OptResult | None = None

    @property
    def gain_percent(self) -> float:
        """Free-ring optimum over circular optimum, percent."""
        return 100.0 * (self.free.mean_crank_power / self.circular.mean_crank_power - 1.0)

    def as_dict(self) -> dict:
        """JSON-ready summary: both arms' power [W], evaluations, wall time [s], ring and design vector."""
        def one(r: OptResult):
            ring = r.ring
            return {"mean_crank_power_W": r.mean_crank_power,
                    "objective_power_W": r.objective_power, "nfev": r.nfev, "nfail": r.nfail,
                    "wall_time_s": r.wall_time, "method": r.method, "seed": r.seed,
                    "message": r.message, "x": [float(v) for v in r.x],
                    "names": list(r.space.names),
                    "ring": {"a_m": ring.a, "b_m": ring.b, "n1": ring.n1, "n2": ring.n2,
                             "phi_deg": math.degrees(ring.phi), "ratio": ring.ratio,
                             "orientation_deg": (None if ring.is_circular
                                                 else ring.orientation_deg)}}

        return {"cadence_rpm": self.cadence_rpm, "circular": one(self.circular),
                "free": one(self.free), "gain_percent": self.gain_percent,
                "circular_first": one(self.circular_first) if self.circular_first else None,
                "paper_table1": PAPER_TABLE1.get(int(round(self.cadence_rpm)))}


def _opt_to_json(r: OptResult) -> dict:
    return {"x": [float(v) for v in r.x], "ring_mode": "free" if r.space.free_ring else "circular",
            "mean_crank_power": r.mean_crank_power, "nfev": r.nfev, "nfail": r.nfail,
            "message": r.message, "success": r.success, "history": r.history.tolist(),
            "method": r.method, "seed": r.seed, "cadence_rpm": r.cadence_rpm,
            "wall_time": r.wall_time, "objective_power": r.objective_power}


def _opt_from_json(d: dict) -> OptResult:
    space = DesignSpace(d["ring_mode"])
    x = np.asarray(d["x"], float)
    exc, ring = space.decode(x)
    return OptResult(ring=ring, excitation=exc, mean_crank_power=float(d["mean_crank_power"]),
                     x=x, nfev=int(d["nfev"]), nfail=int(d["nfail"]), message=d["message"],
                     success=bool(d["success"]), history=np.asarray(d["history"], float),
                     method=d["method"], seed=int(d["seed"]), cadence_rpm=float(d["cadence_rpm"]),
                     wall_time=float(d["wall_time"]), space=space,
                     objective_power=float(d.get("objective_power", math.nan)))


def _atomic_json(path: str, obj) -> None:
    atomic_write_text(path, json.dumps(obj, indent=1))


def _load_study_checkpoint(path: str, cadence_rpm: float) -> RingStudy:
    """The RingStudy saved in a study checkpoint, or CheckpointError naming the file and what
    is wrong with it (unreadable, not JSON, an arm missing or malformed, another cadence)."""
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
            or float(cad) != float(cadence_rpm)):
        raise bad(f"it is of cadence_rpm {cad!r}, not {cadence_rpm!r}")
    arms = {}
    for arm, mode in (("circular", "circular"), ("free", "free"),
                      ("circular_first", "circular")):
        a = d[arm]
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
    return RingStudy(float(cad), arms["circular"], arms["free"], arms["circular_first"])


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
                        "circular_first": _opt_to_json(st.circular_first)})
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


def optimal_ring(rider: Rider | None = None, cadence_rpm: float = 90.0, *, method: str = "sa",
                 max_evals: int = QUICK_BUDGET, seed: int = 0, out: str | None = None,
                 progress: bool | None = None, **kw) -> RingStudy:
    """Circular optimum (``max_evals``), then from it a circular and a free-ring arm
    (``max_evals`` each); figures and ``result.json`` in ``out`` when given."""
    rider = _rider_arg(rider)
    if out:
        _check_out_folder(out)
    first = optimize(rider, cadence_rpm, ring="circular", method=method, max_evals=max_evals,
                     seed=seed, progress=progress, **kw)
    _stop_if_interrupted(first)
    # both arms then get the same further budget from the same point: the circular arm keeps
    # optimizing the excitation, the free arm also moves the ring (the circle is its start, so
    # it cannot end below the first circular optimum)
    # the arms continue from an optimum: SA starts with small steps (5 % of each range), so
    # its heat-up temperature reflects local moves instead of a random restart
    if method == "sa" or method.startswith("pipeline:sa+"):
        kw = dict(kw)
        kw["sa_options"] = {"vm_fraction": 0.05, **(kw.get("sa_options") or {})}
    circ = optimize(rider, cadence_rpm, ring="circular", method=method, max_evals=max_evals,
                    seed=seed + 1, x0=first.x, progress=progress, **kw)
    _stop_if_interrupted(circ)
    if circ.mean_crank_power < first.mean_crank_power:
        circ = first
    space = DesignSpace("free")
    x0 = space.encode(first.excitation, Chainring.circular())
    free = optimize(rider, cadence_rpm, ring="free", method=method, max_evals=max_evals,
                    seed=seed + 1, x0=x0, progress=progress, **kw)
    _stop_if_interrupted(free)
    st = RingStudy(cadence_rpm, circ, free, first)
    if out:
        write_report(rider, st, out)
    return st


def write_report(rider: Rider, st: RingStudy, out: str) -> None:
    """result.json, summary.md and figures (ring, crank speed, cycles) in ``out``."""
    import matplotlib

    if os.environ.get("MPLBACKEND") is None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plotting import plot_crank_speed, plot_cycle, plot_ring

    os.makedirs(out, exist_ok=True)
    atomic_write_text(os.path.join(out, "result.json"), json.dumps(st.as_dict(), indent=1))
    ring = st.free.ring.with_(name=f"optimum {st.cadence_rpm:g} rpm")
    fig, axs = plt.subplots(1, 2, figsize=(11.5, 5))
    plot_ring([ring], axs[0], reference=Chainring.circular())
    plot_crank_speed([Chainring.circular(), ring], st.cadence_rpm, axs[1],
                     regions=(330, 30, 150, 210))
    fig.tight_layout()
    fig.savefig(os.path.join(out, "optimal_ring.png"), dpi=110)
    plt.close(fig)
    for label, r in (("circular", st.circular), ("free", st.free)):
        res = simulate(rider, r.ring, r.excitation, cadence_rpm=st.cadence_rpm)
        axes = plot_cycle(res)
        axes[0].figure.tight_layout()
        axes[0].figure.savefig(os.path.join(out, f"cycle_{label}.png"), dpi=100)
        plt.close(axes[0].figure)
    p = PAPER_TABLE1.get(int(round(st.cadence_rpm)))
    lines = [f"# Optimal chainring at {st.cadence_rpm:g} rpm", "",
             "| | circular W | optimal W | gain % | ratio | orientation deg | evaluations |",
             "| --- | --- | --- | --- | --- | --- | --- |",
             f"| chainopt | {st.circular.mean_crank_power:.1f} | {st.free.mean_crank_power:.1f} | "
             f"{st.gain_percent:.2f} | {st.free.ring.ratio:.3f} | "
             f"{'-' if st.free.ring.is_circular else f'{st.free.ring.orientation_deg:.1f}'} | "
             f"{st.circular.nfev} + {st.free.nfev} |"]
    if p:
        lines.append(f"| Rankin & Neptune 2008 | {p[0]} | {p[1]} | {p[2]} | {p[3]} | {p[4]} | - |")
    lines += ["", f"Method {st.free.method}, seed {st.free.seed}; wall time "
              f"{st.circular.wall_time + st.free.wall_time:.0f} s.", ""]
    note = convergence_note(st)
    if note:
        lines += [note, ""]
    atomic_write_text(os.path.join(out, "summary.md"), "\n".join(lines))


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


#: the study's default optimizer: the paper's simulated annealing, then a local BOBYQA polish
REPRODUCE_METHOD = "pipeline:sa+LN_BOBYQA"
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


def reproduce(rider: Rider | None = None, cadences=(60.0, 90.0, 120.0), *,
              method: str = REPRODUCE_METHOD, max_evals: int = REPRODUCE_BUDGET, seed: int = 0,
              seeds: int = 3, sensitivity=(0.5, 1.5), out: str = "chainopt_output/reproduce",
              quick: bool = False, resume: bool = False, progress: bool | None = None,
              **kw) -> dict:
    """Rankin & Neptune's study (their secs. 2-3): at each cadence the circular optimum and the
    free-ring optimum (:func:`optimal_ring`) from ``seeds`` seeds (``seed``, ``seed + 100``, ...),
    the time-constant sensitivity at 90 rpm (activation and deactivation time constants scaled
    by each factor of ``sensitivity``), the knee loads, and the report in ``out``:
    ``results.json``, ``table1.csv``, ``summary.md`` and the paper's Figs. 3-7.  Table 1 takes,
    per cadence, the best circular and the best free-ring arm over the seeds (every arm had the
    same budget); the seeds' spread is reported beside it.  Every finished optimization is saved
    under ``out/checkpoints``; ``resume=True`` reuses them, so a stopped study continues where it
    stopped and ends with the same numbers.  ``quick``: QUICK_BUDGET evaluations, one seed, no
    sensitivity -- a report in minutes."""
    rider = _rider_arg(rider)
    quick = V.boolean("quick", quick)
    resume = V.boolean("resume", resume)
    cadences = _cadences_arg("cadences", cadences)
    if quick:
        max_evals, seeds, sensitivity = QUICK_BUDGET, 1, ()
    method = _method_arg("method", method)
    max_evals = V.integer("max_evals", max_evals, lo=1)
    seed = V.integer("seed", seed)
    seeds = V.integer("seeds", seeds, lo=1)
    sensitivity = _factors_arg("sensitivity", sensitivity, empty=True)
    if not isinstance(out, (str, os.PathLike)):
        raise TypeError(f"out must be a folder name (str), got {out!r} ({type(out).__name__})")
    out = os.fspath(out)
    ckdir = os.path.join(out, "checkpoints")
    t0 = time.perf_counter()
    common = dict(method=method, max_evals=max_evals, progress=progress, **kw)
    # seed by seed (every cadence, then the sensitivity after the first seed), so that a study
    # stopped early already holds a complete one-seed study to resume from
    runs = {cad: [] for cad in cadences}
    sens_runs = {}
    for k in range(seeds):
        for cad in cadences:
            runs[cad].append(_checkpointed_study(rider, cad, ckdir,
                                                 f"ring-{cad:g}rpm-seed{seed + 100 * k}", resume,
                                                 seed=seed + 100 * k, **common))
        if k == 0:
            for f in sorted(set(sensitivity) - {1.0}):
                r = rider.with_(tau_act=rider.tau_act * f, tau_deact=rider.tau_deact * f)
                sens_runs[f] = _checkpointed_study(r, 90.0, ckdir, f"tau{f:g}-90rpm-seed{seed}",
                                                   resume, seed=seed, **common)
    studies = {}
    for cad, rs in runs.items():
        bc = max(rs, key=lambda r: r.circular.mean_crank_power)
        bf = max(rs, key=lambda r: r.free.mean_crank_power)
        studies[cad] = RingStudy(cad, bc.circular, bf.free, bf.circular_first)
    sens = []
    if sensitivity:
        cad = 90.0
        base = runs.get(cad, [None])[0]
        for f in sorted(set([1.0, *sensitivity])):
            if f == 1.0:
                if base is None:
                    continue
                st = base
            else:
                st = sens_runs[f]
            ring = st.free.ring
            sens.append({"factor": f, "tau_act_s": rider.tau_act * f,
                         "tau_deact_s": rider.tau_deact * f,
                         "circular_W": st.circular.mean_crank_power,
                         "optimal_W": st.free.mean_crank_power, "gain_percent": st.gain_percent,
                         "ratio": ring.ratio, "orientation_deg": _orientation(ring),
                         "nfev": st.circular.nfev + st.free.nfev + st.circular_first.nfev})
    os.makedirs(out, exist_ok=True)
    sims = {cad: {k: simulate(rider, getattr(st, k).ring, getattr(st, k).excitation,
                              cadence_rpm=cad, samples_per_cycle=360)
                  for k in ("circular", "free")} for cad, st in studies.items()}
    results = {"method": method, "budget_per_optimization": max_evals, "seed": seed,
               "seeds": [seed + 100 * k for k in range(seeds)],
               "wall_time_s": time.perf_counter() - t0,
               "optimizations_wall_time_s": sum(
                   o.wall_time for st in [*(r for rs in runs.values() for r in rs),
                                          *sens_runs.values()]
                   for o in (st.circular_first, st.circular, st.free)),
               "cadences": {str(c): st.as_dict() for c, st in studies.items()},
               "sensitivity_90rpm": sens}
    for cad, rs in runs.items():
        results["cadences"][str(cad)]["seeds"] = {
            "runs": [{"seed": r.circular_first.seed, "circular_W": r.circular.mean_crank_power,
                      "optimal_W": r.free.mean_crank_power, "gain_percent": r.gain_percent,
                      "ratio": r.free.ring.ratio, "orientation_deg": _orientation(r.free.ring),
                      "optimizations": [{"arm": arm, "nfev": o.nfev, "nfail": o.nfail,
                                         "wall_time_s": o.wall_time,
                                         "mean_crank_power_W": o.mean_crank_power}
                                        for arm, o in (("circular first", r.circular_first),
                                                       ("circular", r.circular),
                                                       ("free", r.free))]}
                     for r in rs],
            "ratio": _spread([r.free.ring.ratio for r in rs]),
            "orientation_deg": _spread([_orientation(r.free.ring) for r in rs]),
            "optimal_W": _spread([r.free.mean_crank_power for r in rs]),
            "circular_W": _spread([r.circular.mean_crank_power for r in rs]),
            "gain_percent": _spread([r.gain_percent for r in rs])}
    for cad, s_ in sims.items():
        rw = {k: region_work(v).tolist() for k, v in s_.items()}
        results["cadences"][str(cad)]["region_work_J"] = rw
        kl = {k: knee_loads(v) for k, v in s_.items()}
        for part in ("compression", "shear"):
            ci, fi = kl["circular"][part]["impulse_Ns"], kl["free"][part]["impulse_Ns"]
            kl[f"{part}_impulse_change_percent"] = [
                100.0 * (f / c - 1.0) if abs(c) > 1e-9 else None for c, f in zip(ci, fi)]
        results["cadences"][str(cad)]["knee_loads"] = kl
        results["cadences"][str(cad)]["joint_ranges_deg"] = {
            k: {r.joint: {"min": r.min, "max": r.max, "rom": r.rom,
                          "outside_deg": r.outside_deg} for r in joint_ranges.compare(v)}
            for k, v in s_.items()}
    kb = joint_ranges.kinematic_bound(rider)
    results["joint_range_bound_deg"] = {"worst": kb.worst_deg, "at_crank_angle": kb.worst_at_deg}
    _atomic_json(os.path.join(out, "results.json"), results)
    _write_table1(studies, out, results)
    _reproduce_figures(rider, studies, sims, out)
    return results


def _f(v, fmt=".1f") -> str:
    return "-" if v is None else format(v, fmt)


def _write_table1(studies, out, results=None):
    rows = ["cadence_rpm,circular_W,optimal_W,increase_percent,ratio,orientation_deg,"
            "paper_circular_W,paper_optimal_W,paper_increase_percent,paper_ratio,"
            "paper_orientation_deg,evaluations,wall_time_s"]
    md = ["# Table 1: chainopt beside Rankin & Neptune (2008)", ""]
    if results:
        opt_min = results.get("optimizations_wall_time_s")
        md += [f"Method `{results['method']}`, {results['budget_per_optimization']} evaluations "
               f"per optimization, seeds {results['seeds']}; wall time of this run "
               f"{results['wall_time_s'] / 60:.1f} min"
               + (f", of the study's optimizations {opt_min / 60:.1f} min (resumed ones counted "
                  "by their own times, listed below)." if opt_min is not None else ".")]
        md += [""]
    md += ["| rpm | circular W | optimal W | % increase | ratio | orientation deg | paper: circular"
           " / optimal W, %, ratio, orientation |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for cad, st in studies.items():
        f = st.free.ring
        ori = float("nan") if f.is_circular else f.orientation_deg
        p = PAPER_TABLE1.get(int(round(cad)), (float("nan"),) * 5)
        rows.append(f"{cad:g},{st.circular.mean_crank_power:.2f},{st.free.mean_crank_power:.2f},"
                    f"{st.gain_percent:.3f},{f.ratio:.4f},{ori:.2f},{p[0]},{p[1]},{p[2]},{p[3]},"
                    f"{p[4]},{st.circular.nfev + st.free.nfev},"
                    f"{st.circular.wall_time + st.free.wall_time:.1f}")
        md.append(f"| {cad:g} | {st.circular.mean_crank_power:.1f} | "
                  f"{st.free.mean_crank_power:.1f} | {st.gain_percent:.2f} | {f.ratio:.3f} | "
                  f"{ori:.1f} | {p[0]} / {p[1]}, {p[2]}, {p[3]}, {p[4]} |")
    notes = [n for n in map(convergence_note, studies.values()) if n]
    if notes:
        md += [""] + [f"**Not converged.** {n}" for n in notes]
    if results:
        md += ["", "## Seeds (robustness)", "",
               "| rpm | seed | circular W | optimal W | % increase | ratio | orientation deg |",
               "| --- | --- | --- | --- | --- | --- | --- |"]
        for cad, c in results["cadences"].items():
            for r in c["seeds"]["runs"]:
                md.append(f"| {float(cad):g} | {r['seed']} | {r['circular_W']:.1f} | "
                          f"{r['optimal_W']:.1f} | {r['gain_percent']:.2f} | {r['ratio']:.3f} | "
                          f"{_f(r['orientation_deg'])} |")
            sp = c["seeds"]
            md.append(f"| {float(cad):g} | spread (std) | {_f(sp['circular_W']['std'])} | "
                      f"{_f(sp['optimal_W']['std'])} | {_f(sp['gain_percent']['std'], '.2f')} | "
                      f"{_f(sp['ratio']['std'], '.3f')} | {_f(sp['orientation_deg']['std'])} |")
        if results.get("sensitivity_90rpm"):
            md += ["", "## Activation / deactivation time constants at 90 rpm", "",
                   "| factor | tau_act ms | tau_deact ms | circular W | optimal W | % increase | "
                   "ratio | orientation deg |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
            for r in results["sensitivity_90rpm"]:
                md.append(f"| {r['factor']:g} | {1e3 * r['tau_act_s']:.0f} | "
                          f"{1e3 * r['tau_deact_s']:.0f} | {r['circular_W']:.1f} | "
                          f"{r['optimal_W']:.1f} | {r['gain_percent']:.2f} | {r['ratio']:.3f} | "
                          f"{_f(r['orientation_deg'])} |")
        md += ["", "## Knee loads at each cadence (optimal vs circular, impulse change per crank "
               "region %)", "", "| rpm | force | " + " | ".join(
                   f"{lo:g}-{hi:g} deg" for lo, hi in REGIONS) + " |",
               "| --- | --- |" + " --- |" * len(REGIONS)]
        for cad, c in results["cadences"].items():
            for part in ("compression", "shear"):
                ch = c["knee_loads"][f"{part}_impulse_change_percent"]
                md.append(f"| {float(cad):g} | {part} | " + " | ".join(_f(v) for v in ch) + " |")
        md += _joint_range_section(results)
        md += ["", "## Optimizations (evaluations, failed simulations, wall time)", "",
               "| rpm | seed | arm | evaluations | failed | wall s | W |",
               "| --- | --- | --- | --- | --- | --- | --- |"]
        for cad, c in results["cadences"].items():
            for r in c["seeds"]["runs"]:
                for o in r["optimizations"]:
                    md.append(f"| {float(cad):g} | {r['seed']} | {o['arm']} | {o['nfev']} | "
                              f"{o['nfail']} | {o['wall_time_s']:.0f} | "
                              f"{o['mean_crank_power_W']:.1f} |")
    atomic_write_text(os.path.join(out, "table1.csv"), "\n".join(rows) + "\n")
    atomic_write_text(os.path.join(out, "summary.md"), "\n".join(md) + "\n")


def _bound_sentence(b: dict) -> str:
    w = b.get("worst")
    if w is None or w == 0:
        return ""
    if not math.isfinite(w):
        return (f"At {b['at_crank_angle']:.0f} deg crank angle this rider's foot cannot reach the "
                "pedal at any scanned foot angle.")
    return (f"No excitation can keep this rider inside it: the least violation any foot motion "
            f"allows is {w:.1f} deg, at {b['at_crank_angle']:.0f} deg crank angle.")


def _joint_range_section(results) -> list:
    """summary.md lines: the optima's joint ranges (right leg) against the published envelope
    (:mod:`chainopt.joint_ranges`) and the rider's kinematic bound."""
    if not any("joint_ranges_deg" in c for c in results["cadences"].values()):
        return []
    env = joint_ranges.envelope()
    b = results.get("joint_range_bound_deg", {})
    md = ["", "## Joint ranges of the optima (right leg, analysed cycle)", "",
          f"Published envelope: knee flexion {env['knee'][0]:g}-{env['knee'][1]:g} deg, ankle "
          f"{-env['ankle'][0]:g} deg plantarflexion to {env['ankle'][1]:g} deg dorsiflexion, hip "
          f"range of motion up to {env['hip_rom_max']:g} deg (`chainopt.joint_ranges`). "
          + _bound_sentence(b), "",
          "| rpm | ring | hip deg (range) | knee flexion deg | ankle deg (+ dorsiflexion) | "
          "outside: hip range / knee / ankle deg |", "| --- | --- | --- | --- | --- | --- |"]
    for cad, c in results["cadences"].items():
        for arm, label in (("circular", "circular"), ("free", "optimal")):
            j = c["joint_ranges_deg"][arm]
            h, k, a = j["hip"], j["knee"], j["ankle"]
            md.append(f"| {float(cad):g} | {label} | {h['min']:.1f}-{h['max']:.1f} "
                      f"({h['rom']:.1f}) | {k['min']:.1f}-{k['max']:.1f} | "
                      f"{a['min']:.1f} to {a['max']:.1f} | {h['outside_deg']:.1f} / "
                      f"{k['outside_deg']:.1f} / {a['outside_deg']:.1f} |")
    return md


def _reproduce_figures(rider, studies, sims, out):
    import matplotlib

    if os.environ.get("MPLBACKEND") is None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .excitation import load_emg_timing
    from .plotting import plot_crank_speed, plot_ring

    rings = [st.free.ring.with_(name=f"{cad:g} rpm") for cad, st in studies.items()]
    # Fig. 3: crank speed of the optimal rings
    ax = plot_crank_speed(rings, 90.0, regions=(330, 30, 150, 210))
    ax.set_title("Fig. 3: optimal-ring crank speed (omega / omega_c)")
    ax.figure.savefig(os.path.join(out, "fig3_crank_speed.png"), dpi=110)
    plt.close(ax.figure)
    # Fig. 4: ring outlines with the crank
    ax = plot_ring(rings)
    ax.set_title("Fig. 4: optimal rings (thin: circular 42T)")
    ax.figure.savefig(os.path.join(out, "fig4_rings.png"), dpi=110, bbox_inches="tight")
    plt.close(ax.figure)
    # Fig. 5: per-muscle work differences by region, one leg
    names = rider.actuator_names
    groups = list(dict.fromkeys(rider.actuator_groups))
    fig, axs = plt.subplots(1, 4, figsize=(16, 4.5), sharey=True)
    width = 0.8 / max(len(sims), 1)
    for ci, (cad, s) in enumerate(sims.items()):
        d = region_work(s["free"]) - region_work(s["circular"])
        dg = np.array([[d[r, [i for i, g in enumerate(rider.actuator_groups) if g == grp]].sum()
                        for grp in groups] for r in range(4)])
        for r in range(4):
            axs[r].bar(np.arange(len(groups)) + ci * width, dg[r], width,
                       label=f"{cad:g} rpm", color=("0.1", "0.5", "0.85")[ci % 3],
                       edgecolor="k", lw=0.5)
    for r, (lo, hi) in enumerate(REGIONS):
        axs[r].set_xticks(np.arange(len(groups)) + 0.4 - width / 2)
        axs[r].set_xticklabels(groups, rotation=60, fontsize=8)
        axs[r].axhline(0, color="k", lw=0.6)
        axs[r].set_title(f"Region {r + 1} ({lo:g}-{hi:g} deg)")
        axs[r].grid(True, axis="y", lw=0.3)
    axs[0].set_ylabel("work, optimal - circular (J, one leg)")
    axs[0].legend(fontsize=8)
    fig.suptitle("Fig. 5: muscle work differences by crank region")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "fig5_region_work.png"), dpi=110)
    plt.close(fig)
    # Fig. 6: excitation timing of the circular optimum at 90 rpm vs EMG windows
    cad6 = 90.0 if 90.0 in studies else list(studies)[0]
    res = sims[cad6]["circular"]
    c = res.cycle()
    th = np.mod(np.degrees(res.crank_angle[c]), 360.0)
    emg = load_emg_timing()["groups"]
    fig, ax = plt.subplots(figsize=(8, 5))
    for gi, grp in enumerate(groups):
        k = [i for i, g in enumerate(rider.actuator_groups) if g == grp][0]
        u = res.excitation[c, 0, k]
        on = u > 0.5 * max(u.max(), 1e-9)
        ax.scatter(th[on], np.full(on.sum(), gi + 0.15), s=6, color="0.55", marker="s")
        e = emg.get(grp)
        if e:
            a0, a1 = e["on_deg"], e["off_deg"]
            segs = [(a0, a1)] if a0 < a1 else [(a0, 360.0), (0.0, a1)]
            for s0, s1 in segs:
                ax.plot([s0, s1], [gi - 0.15, gi - 0.15], color="k", lw=5)
    ax.set_yticks(range(len(groups)))
    ax.set_yticklabels(groups)
    ax.set_xlim(0, 360)
    ax.set_xticks(np.arange(0, 361, 45))
    ax.set_xlabel("crank angle (deg)")
    ax.set_title(f"Fig. 6: excitation > 50 % of peak, circular optimum at {cad6:g} rpm (grey) "
                 "vs EMG windows (black)", fontsize=9)
    ax.grid(True, axis="x", lw=0.3)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "fig6_excitation_timing.png"), dpi=110)
    plt.close(fig)
    # knee loads at the Fig. 6 cadence, circular vs optimal
    fig, axs = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for label, ls in (("circular", "-."), ("free", "-")):
        r = sims[cad6][label]
        c = r.cycle()
        t = np.mod(np.degrees(r.crank_angle[c]), 360.0)
        o = np.argsort(t)
        axs[0].plot(t[o], r.knee_compression[c, 0][o], ls=ls, label=label)
        axs[1].plot(t[o], r.knee_shear[c, 0][o], ls=ls, label=label)
    for a, lab in zip(axs, ("tibiofemoral compression (N)", "tibiofemoral shear (N, + anterior)")):
        a.set_ylabel(lab)
        a.grid(True, lw=0.3)
        for lo, hi in (REGIONS[0], REGIONS[2]):
            if lo > hi:
                a.axvspan(lo, 360, color="0.92", zorder=0)
                a.axvspan(0, hi, color="0.92", zorder=0)
            else:
                a.axvspan(lo, hi, color="0.92", zorder=0)
    axs[0].legend(fontsize=8)
    axs[0].set_title(f"Knee loads at {cad6:g} rpm (shaded: Regions 1 and 3)")
    axs[1].set_xlabel("crank angle (deg)")
    axs[1].set_xlim(0, 360)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "knee_loads.png"), dpi=110)
    plt.close(fig)
    # joint angles of the optima at every cadence against the published envelope
    fig, axs = plt.subplots(1, len(sims), figsize=(5.2 * len(sims), 4.2), sharey=True,
                            squeeze=False)
    env = joint_ranges.envelope()
    for ax, (cad, s) in zip(axs[0], sims.items()):
        for label, ls in (("circular", "-."), ("free", "-")):
            r = s[label]
            c = r.cycle()
            t = np.mod(np.degrees(r.crank_angle[c]), 360.0)
            o = np.argsort(t)
            a = joint_ranges.to_convention(r.joint_angles[c, 0])[o]
            for j, (name, col) in enumerate((("hip flexion", "C0"), ("knee flexion", "C1"),
                                             ("ankle dorsiflexion", "C2"))):
                ax.plot(t[o], a[:, j], color=col, ls=ls,
                        label=f"{name}, {'optimal' if label == 'free' else label}")
        for name, col in (("knee", "C1"), ("ankle", "C2")):
            for v in env[name]:
                ax.axhline(v, color=col, ls=":", lw=0.9)
        ax.set_title(f"{cad:g} rpm")
        ax.set_xlim(0, 360)
        ax.set_xticks(np.arange(0, 361, 90))
        ax.set_xlabel("crank angle (deg)")
        ax.grid(True, lw=0.3)
    axs[0][0].set_ylabel("joint angle (deg)")
    axs[0][0].legend(fontsize=7, ncol=2)
    fig.suptitle("Joint angles of the optima, right leg (dash-dot: circular ring; dotted: "
                 "published knee and ankle envelope)", fontsize=10)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "joint_ranges.png"), dpi=110)
    plt.close(fig)
    # Fig. 7: normalized fiber velocity and length, VAS, GMAX, GAS, SOL
    fig, axs = plt.subplots(2, 4, figsize=(16, 6.5), sharex=True)
    for j, name in enumerate(("VASLAT", "GMAX", "GAS", "SOL")):
        k = names.index(name)
        for label, ls in (("circular", "-."), ("free", "-")):
            r = sims[cad6][label]
            c = r.cycle()
            t = np.mod(np.degrees(r.crank_angle[c]), 360.0)
            o = np.argsort(t)
            axs[0][j].plot(t[o], r.fiber_velocity[c, 0, k][o], ls=ls, label=label)
            axs[1][j].plot(t[o], r.fiber_length[c, 0, k][o], ls=ls, label=label)
            act = r.activation[c, 0, k][o] > 0.5
            axs[1][j].scatter(t[o][act], np.full(act.sum(), 0.45 if label == "free" else 0.42),
                              s=3, color="0.5")
        axs[0][j].axhline(-1 / 3, color="k", ls=":", lw=0.8)
        axs[0][j].set_title(name)
        axs[1][j].set_xlabel("crank angle (deg)")
    axs[0][0].set_ylabel("fiber velocity / vmax")
    axs[1][0].set_ylabel("fiber length / optimal")
    axs[0][0].legend(fontsize=8)
    fig.suptitle(f"Fig. 7: fiber states at {cad6:g} rpm (dotted: -vmax/3; grey: activation > "
                 "0.5)")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "fig7_fiber_states.png"), dpi=110)
    plt.close(fig)


def time_constant_sensitivity(rider: Rider | None = None, cadence_rpm: float = 90.0,
                              factors=(0.5, 1.0, 1.5), *, method: str = "sa",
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
               method: str = "sa", max_evals: int = 2000, progress=None, **kw) -> dict:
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
                  method: str = "sa", threads=None, progress=None, start=None,
                  base_budget: int | None = None, ring_method: str | None = None) -> list:
    """Each ring with the excitation optimized for it, ranked by mean crank power.

    ``ring_list``: (key, Chainring) pairs.  Every ring starts from the same excitation:
    ``start`` (an :class:`Excitation`, e.g. the circular optimum of a saved study), or else the
    circular ring's optimum found with ``base_budget`` evaluations (default 4 x ``budget``) of
    ``method``.  From it each ring gets ``budget`` evaluations of ``ring_method`` (default
    ``LN_BOBYQA``: a local refinement, which is what a good common start needs; pass ``"sa"``
    for annealing with small steps).  Returns dicts (key, name, power [W], gain over the circular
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
        x0 = space.encode(start)
        sa = {"vm_fraction": 0.05} if ring_method == "sa" else None
        r = optimize(rider, cadence_rpm, ring=ring, method=ring_method, max_evals=budget,
                     seed=seed + 1, x0=x0, threads=threads, progress=progress, sa_options=sa)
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
