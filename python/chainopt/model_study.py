"""Which modelling choices decide the optimal ring: :func:`model_sensitivity` re-optimizes the
circular ring, the ellipse and the free ring with the default method (``"converge"``, every
result certified) for one modelling alternative at a time, each a change of the default
:class:`~chainopt.Rider` (:data:`ALTERNATIVES`), and :func:`paper_anneal` runs the paper's
optimizer at Goffe et al.'s (1994) settings to see where an annealing of the paper's length
stops.  Results are plain dicts; :func:`chainopt.report.write_model_sensitivity` writes the
table, the tornado charts and the conclusion.

Every run is saved when it finishes (``checkpoint_dir/<alternative>-<rpm>rpm-<ring>.json``) and
checkpointed while it runs (the optimizer's own checkpoint, ``.ckpt`` beside it), so that a
stopped study continues with ``resume=True`` where it stopped.

A design known to be good for a run (found by an earlier version of it) is kept in
``checkpoint_dir/known_points.json`` (:data:`KNOWN_POINTS_FILE`),
``{"<alternative>-<rpm>rpm-<ring>": [{"x": [...], "power_W": ..., "note": ...}, ...]}``: the
run starts from each of them too (one more anchor of method ``"converge"``), so that its result
is at least as good as the best design ever seen for it.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from dataclasses import dataclass

import numpy as np

from . import _validate as V
from ._checkpoint import atomic_write_text, rider_fingerprint
from .design import DesignSpace
from .optimize import optimize
from .rider import RAJAGOPAL_WRAP_FILE, Rider

__all__ = ["Alternative", "ALTERNATIVES", "DEFAULT_ORDER", "MODEL_CV_OPTIONS", "model_sensitivity",
           "load_model_sensitivity", "saved_paper_anneal", "load_paper_anneals",
           "paper_anneal", "alternative_rider", "GOFFE_SA", "ring_path", "saved_ring_path",
           "load_ring_paths", "PATH_POINTS", "edge_diagnosis", "EDGE_START_OFFSETS_DEG",
           "EDGE_LONG_REVOLUTIONS", "known_points", "KNOWN_POINTS_FILE", "run_certified",
           "stop_kind", "saved_best_message"]


@dataclass(frozen=True)
class Alternative:
    """One modelling alternative: ``factor`` (the tornado chart's row: the choice it varies),
    ``label`` (the value it takes), ``changes`` (keyword changes of the default
    :class:`~chainopt.Rider`, or a callable rider -> changes) and ``source``; ``versus``: the
    alternative its effect is measured against (the default rider, or another alternative
    where the choice exists only on top of it: an eccentric plateau needs a rational
    force-velocity curve)."""

    factor: str
    label: str
    changes: object
    source: str
    versus: str = "default"


def _rajagopal_wraps(r: Rider) -> dict:
    """The wraps fitted to Rajagopal 2016's arms, with the slack lengths scaled to the paths
    (the fit lengthens iliacus by 33-67 mm over gait2392's straight path, beyond what the
    file's slack lengths fit; data/pedaling_wraps_rajagopal.json)."""
    with open(RAJAGOPAL_WRAP_FILE, encoding="utf-8") as fh:
        return {"wraps": json.load(fh)["wraps"], "wrap_slack": "scaled"}


def _seat(dz):
    """Saddle height changed by dz [m]: the hip moved along the seat-tube line through it and
    the crank centre (the default hip lies on a 72 deg seat tube, :class:`~chainopt.Rider`)."""

    def changes(r: Rider) -> dict:
        d = math.hypot(r.hip_x, r.hip_y)
        return {"hip_x": r.hip_x * (1 + dz / d), "hip_y": r.hip_y * (1 + dz / d)}

    return changes


def _tau(f):
    def changes(r: Rider) -> dict:
        return {"tau_act": r.tau_act * f, "tau_deact": r.tau_deact * f}

    return changes


def _shift(name, delta):
    def changes(r: Rider) -> dict:
        return {name: getattr(r, name) + delta}

    return changes


_FIT = ("the default seating's knee flexion at bottom dead centre, 30-35 deg, against "
        "the bike-fit norm of 32-42 deg (notes/literature sec. 2.4): +-2 cm spans it")
#: the alternatives, one factor at a time from the default rider (name -> Alternative)
ALTERNATIVES = {
    "fv-hill": Alternative("force-velocity", "SIMM default (Hill, ecc. 1.8)",
                           {"fv_curve": "hill"},
                           "SIMM's default curve (Delp 1990), the kind of software the paper "
                           "used: Hill's hyperbola (curvature 0.25) and an eccentric asymptote "
                           "of 1.8 (notes/literature sec. 3.1)"),
    "fv-schutte": Alternative("force-velocity", "SIMM 2-state (ecc. 1.4)",
                              {"fv_curve": "schutte"},
                              "SIMM's 2-state muscle model (Schutte 1993, gmc.c): kv 0.15 and "
                              "an eccentric plateau of 1.4 (notes/literature sec. 3.1)"),
    "ecc1.4": Alternative("eccentric plateau (Hill curve)", "1.4",
                          {"fv_curve": "hill", "fv_eccentric_max": 1.4},
                          "SIMM's default curve with the eccentric plateau of SIMM's 2-state "
                          "model (Schutte 1993: 1.4) instead of its 1.8, the slope at zero "
                          "velocity kept (notes/literature sec. 3.1); measured against fv-hill",
                          versus="fv-hill"),
    "fv-thelen": Alternative("force-velocity", "Thelen 2003 (a-scaled vmax)",
                             {"fv_curve": "thelen"},
                             "Thelen 2003, gait2392's own muscle class: Af 0.25, Flen 1.8, "
                             "vmax scaled by 0.25 + 0.75 a (notes/literature sec. 3.2)"),
    "saddle+2cm": Alternative("saddle height", "+2 cm", _seat(+0.02), _FIT),
    "saddle+1cm": Alternative("saddle height", "+1 cm", _seat(+0.01),
                              _FIT + "; +1 cm: at +2 cm the optimum straightens the knee into "
                              "the straight-knee stop (3.5 deg flexion at 90 rpm), where the "
                              "leg's one coordinate cannot follow it on, so the runs there "
                              "cannot be certified"),
    "saddle-2cm": Alternative("saddle height", "-2 cm", _seat(-0.02), _FIT),
    "tilt+10": Alternative("pelvis tilt", "-10 deg (upright)",
                           _shift("pelvis_tilt_deg", +10.0),
                           "the default -20 deg of OpenSim Moco's bicycle example +-10 deg"),
    "tilt-10": Alternative("pelvis tilt", "-30 deg (forward)",
                           _shift("pelvis_tilt_deg", -10.0),
                           "the default -20 deg of OpenSim Moco's bicycle example +-10 deg"),
    "spindle+2cm": Alternative("spindle fore/aft", "+2 cm (toes)",
                               _shift("spindle_x", +0.02),
                               "cleat placement: the spindle under the 1st metatarsal head "
                               "(default) +-2 cm"),
    "spindle-2cm": Alternative("spindle fore/aft", "-2 cm (heel)",
                               _shift("spindle_x", -0.02),
                               "cleat placement: the spindle under the 1st metatarsal head "
                               "(default) +-2 cm"),
    "wraps-off": Alternative("hip wraps", "off", {"wraps": {}},
                             "gait2392's own straight paths (notes/model-data.md: they pass "
                             "through the pelvis at high hip flexion)"),
    "wraps-rajagopal": Alternative("hip wraps", "Rajagopal 2016 arms",
                                   _rajagopal_wraps,
                                   "iliacus and psoas cylinders fitted to Rajagopal 2016's hip "
                                   "flexion moment arms over 20-120 deg (RMS 0.82 and 1.21 cm, "
                                   "against 1.63 and 1.63 cm for the default wraps; "
                                   "tools/design_hip_wraps.py --fit rajagopal), slack lengths "
                                   "scaled to the paths; measured against wrap-slack",
                                   versus="wrap-slack"),
    "wrap-slack": Alternative("wrapped muscles' slack lengths", "scaled to the wrap",
                              {"wrap_slack": "scaled"},
                              "fiber and tendon slack lengths scaled with the path length at "
                              "the standing pose, as OpenSim's scale tool does (Rider."
                              "wrap_slack); the default keeps gait2392's values"),
    "tendon5": Alternative("tendon strain at F0", "5 %", {"tendon_strain": 0.05},
                           "OpenSim's De Groote-Fregly tendon, strain 0.049 at F0 "
                           "(notes/literature sec. 3.3); the default is Zajac 1989's 3.3 % "
                           "(sec. 3.1)"),
    "tendon1": Alternative("tendon strain at F0", "1 % (stiff)", {"tendon_strain": 0.01},
                           "a stiff tendon, toward the rigid tendon of simpler models"),
    "tendon-rigid": Alternative("tendon strain at F0", "0 (rigid)", {"rigid_tendon": True},
                                "inextensible tendons, Zajac 1989's rigid-tendon limit (Rider."
                                "rigid_tendon), the muscle model of simpler pedaling "
                                "simulations"),
    "vmax12": Alternative("v_max", "12 l_opt/s", {"vmax": 12.0},
                          "a faster muscle for the sensitivity (the default 10 is Zajac "
                          "1989's, the paper's Fig. 7 and Thelen 2003's, notes/literature "
                          "secs. 3.2-3.3)"),
    "passive-riener": Alternative("passive moments", "Riener & Edrich 1999",
                                  {"passive": "riener_edrich"},
                                  "Riener & Edrich 1999 (notes/literature sec. 1.2)"),
    "passive-davy": Alternative("passive moments", "Davy & Audu 1987",
                                {"passive": "davy_audu"},
                                "Davy & Audu 1987, the form the paper cites (notes/literature "
                                "sec. 1.1)"),
    "blend1": Alternative("conditional-point smoothing", "+-1 deg",
                          {"conditional_blend_deg": 1.0},
                          "narrower smoothing of gait2392's conditional path points (the "
                          "default +-3 deg distorts moment arms near the switch)"),
    "blend6": Alternative("conditional-point smoothing", "+-6 deg",
                          {"conditional_blend_deg": 6.0}, "wider smoothing, the other side"),
    "damping0.001": Alternative("fiber damping", "0.001", {"fiber_damping": 0.001},
                                "a tenth of the default 0.01 (zero leaves the fiber velocity "
                                "undefined at zero activation)"),
    "damping0.1": Alternative("fiber damping", "0.1", {"fiber_damping": 0.1},
                              "the damping of SIMM's 2-state (Schutte) muscle model, beta = 0.1 "
                              "(notes/literature sec. 3.1)"),
    "act-schutte": Alternative("activation dynamics", "Schutte (slow deactivation)",
                               {"activation": "schutte"},
                               "Dynamics Pipeline derivs.c muscle models 4-5: deactivation at "
                               "(u - a)/tau_deact (notes/literature sec. 2.1)"),
    "act-degroote": Alternative("activation dynamics", "De Groote 2016 (x(0.5+1.5a))",
                                {"activation": "degroote"},
                                "De Groote et al. 2016, tanh blend b = 10, time constants "
                                "scaled by 0.5 + 1.5 a, with the paper's 10 / 20 ms "
                                "(notes/literature sec. 2.1)"),
    "tau0.5": Alternative("activation time constants", "x0.5", _tau(0.5),
                          "Rankin & Neptune 2008 sec. 2.4 (their sensitivity)"),
    "tau1.5": Alternative("activation time constants", "x1.5", _tau(1.5),
                          "Rankin & Neptune 2008 sec. 2.4 (their sensitivity)"),
}
#: the default rider, the reference of every row
BASELINE = "default"
#: the order of a full study: the baseline, then the alternatives most likely to move the ring
DEFAULT_ORDER = (BASELINE,) + tuple(ALTERNATIVES)
#: the rings of every alternative, in the order they are run
RINGS = ("circular", "ellipse", "free")


def alternative_rider(name: str, rider: Rider | None = None) -> Rider:
    """The rider of alternative ``name`` (:data:`ALTERNATIVES`, or ``"default"``)."""
    rider = Rider.default() if rider is None else rider
    if name == BASELINE:
        return rider
    if name not in ALTERNATIVES:
        raise ValueError(f"unknown alternative {name!r}; known: "
                         f"{', '.join(DEFAULT_ORDER)}")
    ch = ALTERNATIVES[name].changes
    return rider.with_(**(ch(rider) if callable(ch) else ch))


def _run_file(ckdir, name, cad, ring):
    return os.path.join(ckdir, f"{name}-{cad:g}rpm-{ring}")


#: the file of a checkpoint directory that holds known designs per run (module docstring)
KNOWN_POINTS_FILE = "known_points.json"


def known_points(checkpoint_dir) -> dict:
    """``{run name: [x, ...]}`` of ``checkpoint_dir``'s :data:`KNOWN_POINTS_FILE` ({} without
    one): the designs each run also starts from."""
    path = os.path.join(checkpoint_dir, KNOWN_POINTS_FILE) if checkpoint_dir else None
    if not path or not os.path.exists(path):
        return {}
    with open(path, encoding="utf-8") as fh:
        raw = json.load(fh)
    return {k: [np.asarray(p["x"], float) for p in v] for k, v in raw.items()}


def _alternatives_info(names) -> dict:
    """name -> {"factor", "label", "source"} of each of ``names`` (the default rider's row
    included), as the study's result carries them."""
    return {n: ({"factor": "default", "label": "default", "source": ""} if n == BASELINE else
                {"factor": ALTERNATIVES[n].factor, "label": ALTERNATIVES[n].label,
                 "source": ALTERNATIVES[n].source, "versus": ALTERNATIVES[n].versus})
            for n in names}


def stop_kind(cert: dict, best_message: str) -> str | None:
    """How a run's best start stopped: ``"converged"`` (its certificate says so), ``"edge"``
    (at the edge of the designs that simulate, :data:`chainopt.optimize.EDGE_STALL`: every
    step along its projected gradient failed after its restarts stopped gaining, so the
    gradient cannot vanish and the edge holds the point; or
    :data:`chainopt.optimize.EDGE_KEPT`: the edge search kept it next to a design that fails
    the periodic check), else None."""
    from .optimize import EDGE_KEPT, EDGE_STALL

    if cert.get("converged"):
        return "converged"
    # a point the edge search kept lies within 2^-EDGE_BISECTIONS of its segment from a design
    # that fails the periodic check: the edge holds it, as it holds a stage's stalled end
    if EDGE_KEPT in (best_message or ""):
        return "edge"
    # the stage's own end, with the certificate of its restarts: a start whose end failed the
    # periodic check keeps its start point, or the edge point between the two, instead, with an
    # empty certificate (0 restarts, no projected gradient), though its message names where the
    # stage stopped
    pg = cert.get("projected_gradient")
    own_end = (cert.get("rounds") or 0) >= 1 and pg is not None and math.isfinite(pg)
    return "edge" if own_end and EDGE_STALL in (best_message or "") else None


def run_certified(cert: dict, best_message: str) -> bool:
    """A run's certificate holds: its best start converged or stopped at the edge
    (:func:`stop_kind`), and at least CONVERGE["agree"] starts ended within AGREE_TOL of the
    best."""
    from .optimize import CONVERGE

    return stop_kind(cert, best_message) is not None and \
        (cert.get("starts_agreeing") or 0) >= CONVERGE["agree"]


def _best_message(starts) -> str:
    return starts[0].message if starts else ""


def saved_best_message(run: dict) -> str:
    """The message of a saved run's best start (its starts are saved best first), for
    :func:`stop_kind` and :func:`run_certified`."""
    return run["starts"][0]["message"] if run.get("starts") else ""


def _certified_result(r) -> bool:
    """:func:`run_certified` of an optimization's result."""
    return run_certified(r.certificate.as_dict(), _best_message(r.starts))


def _keep_second(r, r2) -> bool:
    """Whether r2 (the effort start's optimization) is kept over r (the warm start's): where
    its power is higher, or where it is certified and within AGREE_TOL of r's."""
    from .optimize import AGREE_TOL

    p, p2 = r.mean_crank_power, r2.mean_crank_power
    if not math.isfinite(p2):
        return False
    if not math.isfinite(p) or p2 > p:
        return True
    return _certified_result(r2) and p2 >= p - AGREE_TOL * abs(p)


def _wants_basin(cert: dict, best_message: str) -> bool:
    """A run's best start converged or stopped at the edge (:func:`stop_kind`), but fewer than
    CONVERGE["agree"] starts reached it: the run's basin stage is due (a saved run without one
    gets it on resume)."""
    return stop_kind(cert, best_message) is not None and not run_certified(cert, best_message)


def _other_optimum(r):
    """The power most starts of r agree on below its best (the highest power that at least
    CONVERGE["agree"] of its starts reach within AGREE_TOL, below the best's AGREE_TOL band),
    or None: the lower optimum the starts found where the best is reached by fewer."""
    from .optimize import AGREE_TOL, CONVERGE

    p = sorted((e.mean_crank_power for e in r.starts if math.isfinite(e.mean_crank_power)),
               reverse=True)
    if not p:
        return None
    top = p[0]
    for v in p:
        if v >= top - AGREE_TOL * abs(top):
            continue
        if sum(1 for u in p if v - AGREE_TOL * abs(v) <= u <= v) >= CONVERGE["agree"]:
            return v
    return None


#: the spread (a fraction of each range) of the fine basin stage's perturbed starts: where the
#: basin stage's (the method's 5 %) does not certify a run, starts this near its best ask whether
#: it is a local optimum at all (measured on the saddle +2 cm's 90-rpm ellipse, at the straight
#: knee: of 12 starts at 5 % one came back, of 4 at 1 % three ended within 0.1 %)
FINE_BASIN_SPREAD = 0.01


def _run_record(name, cad, ring, settings, r, retry, basin) -> dict:
    """A run's saved record from its optimization result ``r`` (the one kept)."""
    from .study import _opt_to_json, start_dict

    return {"alternative": name, "cadence_rpm": cad, "ring": ring, "settings": settings,
            "mean_crank_power_W": r.mean_crank_power,
            "ratio": r.ratio, "orientation_deg": None if r.ring.is_circular
            else r.ring.orientation_deg, "n1": r.ring.n1, "n2": r.ring.n2,
            "certificate": r.certificate.as_dict(), "certificate_text": r.certificate.summary(),
            "bound_notes": r.bound_summary(), "nfev": r.nfev, "wall_time_s": r.wall_time,
            "starts": [start_dict(r, e) for e in r.starts], "result": _opt_to_json(r),
            "retry": retry, "basin": basin}


def _fine_basin(rec: dict, run, record_of) -> dict:
    """The fine basin stage of a run's record ``rec`` (``"basin_fine"`` in it): where its best
    start converged or stopped at the edge and the basin stage did not certify it, the same
    optimization once more from its best design, its further starts perturbed by
    FINE_BASIN_SPREAD; the higher power is kept, as for the basin stage (``record_of(r4)``
    builds the record of the stage's result).  A record that does not want it is returned as
    it is."""
    from types import SimpleNamespace

    if not _wants_basin(rec["certificate"], saved_best_message(rec)):
        return rec
    r4 = run(np.asarray(rec["result"]["x"], float), "-basin-fine", FINE_BASIN_SPREAD)
    stage = {"spread": FINE_BASIN_SPREAD, "from_W": rec["mean_crank_power_W"],
             "basin_W": r4.mean_crank_power, "from_certificate": rec["certificate_text"],
             "basin_certificate": r4.certificate.summary()}
    keep = _keep_second(SimpleNamespace(mean_crank_power=rec["mean_crank_power_W"]), r4)
    return _with_stage(rec, "basin_fine", stage, "fine basin", r4 if keep else None, record_of)


def _with_stage(rec: dict, key: str, stage: dict, label: str, kept, record_of) -> dict:
    """The record after a stage: ``record_of(kept)`` where the stage's result ``kept`` is kept
    (``stage["kept"] = label``), else a copy of ``rec`` (``"first"``); with ``stage`` under
    ``key``."""
    if kept is not None:
        rec = record_of(kept)
        stage["kept"] = label
    else:
        rec = dict(rec)
        stage["kept"] = "first"
    rec[key] = stage
    return rec


#: starts of the knee-limited stage (chainopt.knee.knee_constrained): the best design and 2
#: perturbations of it (FINE_BASIN_SPREAD), then more until 3 agree, KNEE_MAX_STARTS in all,
#: each with at most KNEE_EVALS evaluations (measured on the saddle +2 cm free ring at 90 rpm:
#: SLSQP with the limit from three of its ends reached 991.75, 991.85 and 991.90 W within
#: 60-100 evaluations; the stage, 3 of 3 within 0.1 % in about 23 min on one core)
KNEE_STARTS = 3
KNEE_MAX_STARTS = 6
KNEE_EVALS = 160


def _knee_stage(rec: dict, rider, task: dict, record_of) -> dict:
    """The knee-limited stage of a run's record ``rec`` (``"knee"`` in it): where the run is
    not certified after its basin stages and its best design's least knee flexion on the
    gradient stages' path is below chainopt.knee.KNEE_MIN_DEG, its optimum lies at the straight
    knee's dead point, where its starts end at different points of that edge.  The
    optimization is run once more with that least flexion as a constraint
    (:func:`chainopt.knee.knee_constrained`, from the best design); its result is kept where it
    is certified (it answers the problem with the limit: the record says so), else the first
    result stands.  A record that does not want it, or has it, is returned as it is."""
    from .knee import KNEE_MIN_DEG, knee_constrained, least_knee_flexion
    from .optimize import gradient_cycles

    if rec.get("knee") is not None or run_certified(rec["certificate"], saved_best_message(rec)):
        return rec
    cad, ring = float(rec["cadence_rpm"]), rec["ring"]
    space = DesignSpace(ring)
    x = np.asarray(rec["result"]["x"], float)
    k0 = least_knee_flexion(rider, cad, space, x, cycles=gradient_cycles(cad))
    if not (math.isfinite(k0) and k0 < KNEE_MIN_DEG):
        return rec
    r5 = knee_constrained(rider, cad, ring, x, min_deg=KNEE_MIN_DEG, starts=KNEE_STARTS,
                          max_starts=KNEE_MAX_STARTS, spread=FINE_BASIN_SPREAD, seed=task["seed"],
                          max_evals_per_start=KNEE_EVALS, threads=task["threads"],
                          cv_options=task["cv_options"])
    stage = {"min_deg": KNEE_MIN_DEG, "from_W": rec["mean_crank_power_W"],
             "from_knee_deg": k0, "knee_W": r5.mean_crank_power,
             "from_certificate": rec["certificate_text"],
             "knee_certificate": r5.certificate.summary()}
    return _with_stage(rec, "knee", stage, "knee", r5 if _certified_result(r5) else None,
                       record_of)


def continuation_order(cadences) -> dict:
    """Which cadence each cadence's optimizations continue from: the middle one of the sorted
    cadences (the lower middle for an even count) from none, every other from its neighbour
    toward it; {cadence: cadence or None}, in the order they run (chainopt.report.reproduce
    and :func:`model_sensitivity`)."""
    cs = sorted(cadences)
    m = (len(cs) - 1) // 2
    out = {cs[m]: None}
    for i in range(m + 1, len(cs)):
        out[cs[i]] = cs[i - 1]
    for i in range(m - 1, -1, -1):
        out[cs[i]] = cs[i + 1]
    return out


def _sensitivity_task(task: dict) -> dict:
    """One re-optimization of the study (a top-level function, for process pools)."""
    name, cad, ring = task["alternative"], task["cadence_rpm"], task["ring"]
    base = _run_file(task["checkpoint_dir"], name, cad, ring) if task["checkpoint_dir"] else None
    rider = alternative_rider(name, task["rider"])
    # what decides the run: a saved run of other settings is not reused
    settings = {"rider": rider_fingerprint(rider), "max_evals": task["max_evals"],
                "cv_options": task["cv_options"], "seed": task["seed"]}
    x0 = task.get("x0")
    if x0 is not None:
        settings["x0"] = np.asarray(x0, float).tolist()  # a start, or a row per anchor
    saved_ok = None
    if base and task["resume"] and os.path.exists(base + ".json"):
        with open(base + ".json", encoding="utf-8") as fh:
            saved = json.load(fh)
        if saved.get("settings") == json.loads(json.dumps(settings)):
            wants = _wants_basin(saved["certificate"], saved_best_message(saved))
            if not wants:
                return saved
            if saved.get("basin_fine") is not None:
                # its basin stages stand as saved: the knee-limited stage alone, where due
                out = _knee_stage(saved, rider, task, lambda r5: dict(
                    _run_record(name, cad, ring, settings, r5, saved.get("retry"),
                                saved.get("basin")), basin_fine=saved.get("basin_fine")))
                if out is not saved and base:
                    atomic_write_text(base + ".json", json.dumps(out, indent=1))
                return out
            if saved.get("basin") is not None:
                saved_ok = saved
    def run(start, tag, spread=None):
        cv = dict(task["cv_options"] or {})
        if spread is not None:
            cv["spread"] = spread
        return optimize(rider, cad, ring=ring, method="converge", seed=task["seed"],
                        x0=None if start is None else np.asarray(start, float),
                        max_evals=task["max_evals"], cv_options=cv,
                        threads=task["threads"], progress=False,
                        checkpoint=None if base is None else base + tag + ".ckpt",
                        resume=task["resume"])

    if saved_ok is not None:
        # saved with its basin stage, which did not certify it: the fine basin stage alone,
        # from the saved best (the first optimization and its stages stand as saved)
        out = _fine_basin(saved_ok, run, lambda r4: _run_record(
            name, cad, ring, settings, r4, saved_ok.get("retry"), saved_ok.get("basin")))
        out = _knee_stage(out, rider, task, lambda r5: dict(
            _run_record(name, cad, ring, settings, r5, out.get("retry"), out.get("basin")),
            basin_fine=out.get("basin_fine")))
        if base:
            atomic_write_text(base + ".json", json.dumps(out, indent=1))
        return out

    r = run(x0, "")
    retry = None
    if x0 is not None and not _certified_result(r):
        # the default rider's optimum is not this rider's basin (saddle +2 cm at 90 rpm: 1 of
        # 12 warm starts agreed): the same optimization from the effort start; the higher
        # power is kept, and the effort start's certified result where it is within AGREE_TOL
        # of the warm start's (a certified optimum lower than a design already found is no
        # optimum: the warm start's 1035.72 W against the effort start's certified 1029.29 W
        # on the Rajagopal-wrapped ellipse at 90 rpm)
        r2 = run(None, "-effort")
        retry = {"warm_start_W": r.mean_crank_power, "effort_start_W": r2.mean_crank_power,
                 "warm_start_certificate": r.certificate.summary(),
                 "effort_start_certificate": r2.certificate.summary()}
        if _keep_second(r, r2):
            r = r2
        retry["kept"] = "effort start" if r is r2 else "warm start"
    basin = None
    if _wants_basin(r.certificate.as_dict(), _best_message(r.starts)):
        # a converged best that no other start reached is a separate local optimum of its own
        # basin (the Rajagopal-wrapped ellipse at 90 rpm: 1035.72 W from one start, the 10
        # others agreeing on 1029.29 W), and one at the edge may be a point of the edge the
        # other starts reached elsewhere: the same optimization from the best design, its
        # further starts perturbed around it, asks whether starts near it come back to it;
        # the higher power is kept, as for the retry
        r3 = run(r.x, "-basin")
        basin = {"from_W": r.mean_crank_power, "basin_W": r3.mean_crank_power,
                 "from_certificate": r.certificate.summary(),
                 "basin_certificate": r3.certificate.summary(),
                 "other_optimum_W": _other_optimum(r)}
        if _keep_second(r, r3):
            r = r3
        basin["kept"] = "basin" if r is r3 else "first"

    out = _run_record(name, cad, ring, settings, r, retry, basin)
    if basin is not None:
        out = _fine_basin(out, run, lambda r4: _run_record(name, cad, ring, settings, r4,
                                                           retry, basin))
        out = _knee_stage(out, rider, task, lambda r5: dict(
            _run_record(name, cad, ring, settings, r5, retry, basin),
            basin_fine=out.get("basin_fine")))
    if base:
        os.makedirs(os.path.dirname(base) or ".", exist_ok=True)
        atomic_write_text(base + ".json", json.dumps(out, indent=1))
    return out


#: method "converge" settings of the study: 3 starts, then more until 3 end within 0.1 % of
#: the best (CONVERGE's agree and max_starts), the certificate every run must carry; the 6
#: starts of CONVERGE would run 3 more on the ellipse, whose starts agreed 5 of 6 at 90 rpm
MODEL_CV_OPTIONS = {"starts": 3}


def model_sensitivity(rider: Rider | None = None, alternatives=None, cadences=(90.0,),
                      rings=RINGS, *, max_evals: int = 3000, cv_options=MODEL_CV_OPTIONS,
                      seed: int = 0,
                      checkpoint_dir: str | None = None, resume: bool = False,
                      warm_start: bool = True, executor="serial", threads: int = 1,
                      progress=None) -> dict:
    """Re-optimize ``rings`` at ``cadences`` for each of ``alternatives`` (names of
    :data:`ALTERNATIVES`, and ``"default"`` for the rider as given; all of
    :data:`DEFAULT_ORDER` by default), one factor at a time from ``rider`` (default
    :meth:`Rider.default`), with method ``"converge"`` (``max_evals`` evaluations and
    ``cv_options`` per optimization, :data:`MODEL_CV_OPTIONS` updating
    :data:`chainopt.optimize.CONVERGE`).

    Returns ``{"runs": [...], "alternatives": {...}, "settings": {...}}``: one run per
    (alternative, cadence, ring), each with its power, ring, certificate and every start's end
    point, and for each alternative and cadence the gains of the ellipse and the free ring over
    its circular optimum (``"gains"``).  ``executor``: as :func:`chainopt.parallel.map_study`
    (``"serial"`` by default, ``"processes"`` one run per core); ``threads`` per run.
    ``checkpoint_dir``/``resume``: see the module docstring.

    ``warm_start``: the default rider is optimized first (it is always part of the result),
    and each alternative's starts begin at the default rider's optimum of the same ring and
    cadence (the first start there, the others perturbed around it, as
    ``cv_options["spread"]``); else from :meth:`DesignSpace.effort_start` as the default
    rider.  Measured on the default rider at 90 rpm: from the effort start the circle needed
    11 starts for 3 to agree (the others ending at 909 W, or where the leg cannot follow); from
    the default's optimum most alternatives agreed within 3-5 starts.  A warm-started run that
    is not certified is run again from the effort start (``"retry"`` in its record).  A run
    is certified when its best start converged or stopped at the edge of the designs that
    simulate, and enough starts agree with it (:func:`run_certified`).  A run whose best start
    converged or stopped at the edge but that too few starts reached is run once more from
    that best design, its further starts perturbed around it (``"basin"`` in its record):
    whether the best is an optimum starts near it come back to (the higher power kept).  The
    cadences run one after the other, the middle one first (:func:`continuation_order`); at
    each other cadence every rider, the default one too, also starts from its own optimum at
    the neighbouring cadence (a second anchor of method ``"converge"``; the default rider's
    first anchor there is the effort start)."""
    from .parallel import map_study

    names = list(DEFAULT_ORDER if alternatives is None else alternatives)
    for n in names:
        if n != BASELINE and n not in ALTERNATIVES:
            raise ValueError(f"unknown alternative {n!r}; known: {', '.join(DEFAULT_ORDER)}")
    cads = [V.real("cadence_rpm", c, lo=0, lo_open=True, hi=300.0) for c in cadences]
    for g in rings:
        V.choice("ring", g, RINGS)
    max_evals = V.integer("max_evals", max_evals, lo=1)

    def task(n, c, g, x0=None):
        return {"alternative": n, "cadence_rpm": c, "ring": g, "rider": rider, "seed": seed,
                "max_evals": max_evals, "cv_options": cv_options, "threads": threads,
                "checkpoint_dir": checkpoint_dir, "resume": bool(resume), "x0": x0}

    if warm_start:
        if BASELINE not in names:
            names.insert(0, BASELINE)
        # cadence by cadence, the middle one first (continuation_order): at the others every
        # rider also starts from its own optimum at the neighbouring cadence, one more anchor
        # of method "converge" (at 120 rpm the default rider's circle from full effort alone
        # agreed on 1010.6 W, from the 90-rpm optimum it reaches 1052.7 W; docs/reproduce)
        runs, best = [], {}
        known = known_points(checkpoint_dir)

        def anchors(n, prev, g, first, c):
            """`first`, then rider n's own optimum at cadence prev if it has one, then the
            run's known points"""
            own = best.get((n, prev, g)) if prev is not None else None
            more = ([] if own is None else [own]) + known.get(f"{n}-{c:g}rpm-{g}", [])
            if not more:
                return first
            lead = DesignSpace(g).effort_start() if first is None else first
            return np.array([lead, *more])

        for c, prev in continuation_order(cads).items():
            base = map_study(_sensitivity_task,
                             [task(BASELINE, c, g, anchors(BASELINE, prev, g, None, c))
                              for g in rings],
                             executor=executor, progress=progress)
            for r in base:
                best[(BASELINE, c, r["ring"])] = r["result"]["x"]
            rest = map_study(_sensitivity_task,
                             [task(n, c, g, anchors(n, prev, g, best[(BASELINE, c, g)], c))
                              for n in names if n != BASELINE for g in rings],
                             executor=executor, progress=progress)
            for r in rest:
                best[(r["alternative"], c, r["ring"])] = r["result"]["x"]
            runs += base + rest
    else:
        runs = map_study(_sensitivity_task, [task(n, c, g) for c in cads for n in names
                                             for g in rings],
                         executor=executor, progress=progress)
    order = {n: i for i, n in enumerate(names)}
    runs.sort(key=lambda r: (cads.index(r["cadence_rpm"]), order[r["alternative"]],
                             list(rings).index(r["ring"])))
    return {"runs": runs, "gains": _gains(runs), "alternatives": _alternatives_info(names),
            "settings": {"cadences": cads, "rings": list(rings), "max_evals": max_evals,
                         "cv_options": cv_options, "seed": seed}}


def load_model_sensitivity(checkpoint_dir: str) -> dict:
    """The study as :func:`model_sensitivity` returns it, from the runs saved in
    ``checkpoint_dir`` alone (nothing is computed): for a report of a study still running or
    stopped.  ``"settings"`` holds the saved runs' settings besides the cadences and rings."""
    runs = []
    for f in sorted(os.listdir(checkpoint_dir)):
        if f.endswith(".json") and not f.startswith("paper-anneal"):
            with open(os.path.join(checkpoint_dir, f), encoding="utf-8") as fh:
                r = json.load(fh)
            if isinstance(r, dict) and {"alternative", "cadence_rpm", "ring"} <= set(r):
                runs.append(r)
    names = [n for n in DEFAULT_ORDER if any(r["alternative"] == n for r in runs)]
    cads = sorted({float(r["cadence_rpm"]) for r in runs})
    rings = [g for g in RINGS if any(r["ring"] == g for r in runs)]
    runs.sort(key=lambda r: (cads.index(float(r["cadence_rpm"])), names.index(r["alternative"]),
                             rings.index(r["ring"])))

    def saved(key):  # one value, or the sorted distinct values where the runs differ
        vals = []
        for r in runs:
            v = r.get("settings", {}).get(key)
            if v not in vals:
                vals.append(v)
        return vals[0] if len(vals) == 1 else sorted(vals, key=json.dumps)

    return {"runs": runs, "gains": _gains(runs), "alternatives": _alternatives_info(names),
            "settings": {"cadences": cads, "rings": rings,
                         "max_evals": saved("max_evals"), "cv_options": saved("cv_options"),
                         "seed": saved("seed")}}


def _gains(runs) -> list:
    """Per (alternative, cadence): the circular power and each ring's gain over it [%]."""
    by = {}
    for r in runs:
        by.setdefault((r["alternative"], r["cadence_rpm"]), {})[r["ring"]] = r
    out = []
    for (n, c), d in by.items():
        circ = d.get("circular")
        row = {"alternative": n, "cadence_rpm": c,
               "circular_W": None if circ is None else circ["mean_crank_power_W"]}
        for g in ("ellipse", "free"):
            e = d.get(g)
            row[f"{g}_W"] = None if e is None else e["mean_crank_power_W"]
            row[f"{g}_gain_percent"] = (None if e is None or circ is None else
                                        100.0 * (e["mean_crank_power_W"]
                                                 / circ["mean_crank_power_W"] - 1.0))
            row[f"{g}_ratio"] = None if e is None else e["ratio"]
            row[f"{g}_orientation_deg"] = None if e is None else e["orientation_deg"]
        out.append(row)
    return out


#: the annealing settings Goffe et al. (1994) recommend (NS 20, NT 5, RT 0.85; notes/literature
#: sec. 7 and its quick sheet), the ones :func:`paper_anneal` runs
GOFFE_SA = {"ns": 20, "nt": 5, "rt": 0.85}


def paper_anneal(rider: Rider | None = None, cadence_rpm: float = 90.0, *,
                 max_evals: int = 10_000, seed: int = 0, checkpoint: str | None = None,
                 resume: bool = False, threads: int | None = None, progress=None) -> dict:
    """The paper's optimizer as the paper describes it: simulated annealing (method ``"sa"``,
    one chain, :data:`GOFFE_SA`: NS x NT x 45 = 4500 evaluations a temperature) of the
    excitation and the free ring from the circle with the default
    (EMG-timed) excitation, ``max_evals`` evaluations.  Returns its end point (power, ring) and
    the best point's history (the evaluations at which the best power rose, as
    ``[evaluation, power]``, and the last): where an annealing of the paper's length stops."""
    from .study import ring_dict

    rider = Rider.default() if rider is None else rider
    space = DesignSpace("free")
    r = optimize(rider, cadence_rpm, ring="free", method="sa", seed=seed, max_evals=max_evals,
                 x0=space.circle_start(), sa_options=dict(GOFFE_SA), chains=1, threads=threads,
                 progress=progress, checkpoint=checkpoint, resume=resume)
    out = {"cadence_rpm": cadence_rpm, "max_evals": max_evals, "seed": seed,
           "mean_crank_power_W": r.mean_crank_power, "ring": ring_dict(r.ring),
           "nfev": r.nfev, "message": r.message, "x": [float(v) for v in r.x],
           "history": _improvements(r.history), "wall_time_s": r.wall_time}
    return out


def _improvements(history) -> list:
    """The rows ``[evaluation, best power]`` of a run's history at which the best power
    changed, with the first and the last row."""
    rows = [[int(n), float(p)] for n, p in np.asarray(history, float).reshape(-1, 2)]
    return [r for i, r in enumerate(rows)
            if i == 0 or i == len(rows) - 1 or r[1] != rows[i - 1][1]]


def _anneal_file(checkpoint_dir, cadence_rpm, max_evals):
    tail = "" if float(cadence_rpm) == 90.0 else f"-{cadence_rpm:g}rpm"
    return os.path.join(checkpoint_dir, f"paper-anneal-{max_evals}{tail}")


def saved_paper_anneal(checkpoint_dir: str, cadence_rpm: float = 90.0,
                       max_evals: int = 10_000, *, resume: bool = True, **kw) -> dict:
    """:func:`paper_anneal` saved in ``checkpoint_dir`` (``paper-anneal-<evals>.json``, its
    annealing checkpoint beside it): with ``resume``, a saved result is returned as it is and
    a stopped annealing continues."""
    base = _anneal_file(checkpoint_dir, cadence_rpm, max_evals)
    if resume and os.path.exists(base + ".json"):
        with open(base + ".json", encoding="utf-8") as fh:
            return json.load(fh)
    os.makedirs(checkpoint_dir, exist_ok=True)
    out = paper_anneal(cadence_rpm=cadence_rpm, max_evals=max_evals, checkpoint=base + ".ckpt",
                       resume=resume, **kw)
    atomic_write_text(base + ".json", json.dumps(out, indent=1))
    return out


def load_paper_anneals(checkpoint_dir: str) -> list:
    """Every :func:`saved_paper_anneal` result in ``checkpoint_dir``, by cadence and budget."""
    out = []
    if os.path.isdir(checkpoint_dir):
        for f in sorted(os.listdir(checkpoint_dir)):
            if f.startswith("paper-anneal-") and f.endswith(".json"):
                with open(os.path.join(checkpoint_dir, f), encoding="utf-8") as fh:
                    out.append(json.load(fh))
    return sorted(out, key=lambda a: (a["cadence_rpm"], a["nfev"]))


#: ellipses on the straight line (ratio, major axis) from this model's converged ellipse to the
#: paper's ring, the points :func:`ring_path` computes (both ends included)
PATH_POINTS = 9


def ring_path(rider: Rider | None = None, cadence_rpm: float = 90.0, *, end, start=None,
              points: int = PATH_POINTS, max_evals: int = 120, checkpoint: str | None = None,
              progress=None) -> dict:
    """The optimal power along the path from this model's converged ellipse to the paper's
    ring: ``points`` fixed ellipses evenly spaced on the straight line in (ratio, major axis)
    from ``start`` (default: the converged ellipse, as ``end`` gives it) to the paper's
    (Table 1, :data:`chainopt.study.PAPER_TABLE1`), the excitation re-optimized at each by
    gradient convergence (as :func:`chainopt.study.landscape`'s points, ``max_evals``
    evaluations) warm-started from the point before, the first from ``end``'s excitation.

    ``end``: a run of :func:`model_sensitivity` (the default rider's ellipse at this cadence)
    or a dict with ``"ratio"``, ``"orientation_deg"``, ``"excitation"`` (a vector) and
    ``"circular_W"``.  The question it answers: is the paper's ring where an unfinished
    optimization stops on a flat ridge?  Returns ``{"cadence_rpm", "points": [{"t", "ratio",
    "orientation_deg", "power_W", "gain_percent", "converged", ...}], "circular_W",
    "paper"}``; ``checkpoint``: a JSON file saved after every point (resumed when its settings
    match)."""
    from .chainring import Chainring
    from .excitation import Excitation
    from .study import GRADIENT_RTOL, PAPER_TABLE1, _first_warm_point

    rider = Rider.default() if rider is None else rider
    cadence_rpm = V.real("cadence_rpm", cadence_rpm, lo=0, lo_open=True, hi=300.0)
    points = V.integer("points", points, lo=2)
    max_evals = V.integer("max_evals", max_evals, lo=1)
    paper = PAPER_TABLE1.get(int(round(cadence_rpm)))
    if paper is None:
        raise ValueError(f"the paper reports no ring at {cadence_rpm:g} rpm (Table 1: "
                         f"{', '.join(str(c) for c in PAPER_TABLE1)} rpm)")
    if "result" in end:  # a model_sensitivity run
        exc0 = DesignSpace("ellipse").exc_vector(np.asarray(end["result"]["x"], float))
        e = {"ratio": end["ratio"], "orientation_deg": end["orientation_deg"],
             "excitation": exc0, "circular_W": end.get("circular_W")}
    else:
        e = dict(end)
    r0, o0 = (e["ratio"], e["orientation_deg"]) if start is None else start
    r1, o1 = paper[3], paper[4]
    circ = e.get("circular_W")
    settings = {"cadence_rpm": cadence_rpm, "rider": rider_fingerprint(rider),
                "from": [float(r0), float(o0)], "to": [r1, o1], "points": points,
                "max_evals": max_evals, "start": [float(v) for v in e["excitation"]]}
    done = []
    if checkpoint and os.path.exists(checkpoint):
        with open(checkpoint, encoding="utf-8") as fh:
            saved = json.load(fh)
        if saved.get("settings") == json.loads(json.dumps(settings)):
            done = saved["points"]
    prev = Excitation.from_vector(np.asarray(e["excitation"], float))
    base = prev
    for i in range(points):
        if i < len(done):
            if done[i]["excitation"] is not None:
                prev = Excitation.from_vector(done[i]["excitation"])
            continue
        t = i / (points - 1)
        ratio, orient = r0 + t * (r1 - r0), o0 + t * (o1 - o0)
        ring = Chainring.ellipse(ratio, orient)
        p = _first_warm_point(rider, cadence_rpm, ring, [prev, base], max_evals=max_evals,
                              rtol=GRADIENT_RTOL, progress=progress)
        p.update(t=t, ratio=ratio, orientation_deg=orient)
        done.append(p)
        if p["excitation"] is not None:
            prev = Excitation.from_vector(p["excitation"])
        if checkpoint:
            os.makedirs(os.path.dirname(checkpoint) or ".", exist_ok=True)
            atomic_write_text(checkpoint, json.dumps({"settings": settings, "points": done},
                                                     indent=1))
    return _path_summary(settings, done, circ)


def _path_summary(settings, done, circ) -> dict:
    """:func:`ring_path`'s result from its settings, its points and the circle's power."""
    from .study import PAPER_TABLE1

    paper = PAPER_TABLE1[int(round(settings["cadence_rpm"]))]
    for p in done:
        p["gain_percent"] = (100.0 * (p["power_W"] / circ - 1.0)
                             if circ and math.isfinite(p["power_W"]) else None)
    return {"cadence_rpm": settings["cadence_rpm"], "points": done, "circular_W": circ,
            "paper": {"ratio": paper[3], "orientation_deg": paper[4],
                      "gain_percent": paper[2]},
            "settings": settings, "complete": len(done) == settings["points"]}


def _path_file(checkpoint_dir, cadence_rpm):
    return os.path.join(checkpoint_dir, f"path-to-paper-{cadence_rpm:g}rpm.json")


def saved_ring_path(checkpoint_dir: str, cadence_rpm: float = 90.0, *, rider=None,
                    progress=None, **kw) -> dict | None:
    """:func:`ring_path` from the default rider's saved ellipse and circle runs at
    ``cadence_rpm`` in ``checkpoint_dir`` (None when they are not there or the paper reports no
    ring at that cadence), checkpointed beside them (``path-to-paper-<rpm>rpm.json``)."""
    from .study import PAPER_TABLE1

    if int(round(cadence_rpm)) not in PAPER_TABLE1:
        return None
    runs = {}
    for ring in ("circular", "ellipse"):
        f = _run_file(checkpoint_dir, BASELINE, cadence_rpm, ring) + ".json"
        if not os.path.exists(f):
            return None
        with open(f, encoding="utf-8") as fh:
            runs[ring] = json.load(fh)
    end = dict(runs["ellipse"], circular_W=runs["circular"]["mean_crank_power_W"])
    return ring_path(rider, cadence_rpm, end=end, checkpoint=_path_file(checkpoint_dir,
                                                                       cadence_rpm),
                     progress=progress, **kw)


def load_ring_paths(checkpoint_dir: str) -> list:
    """Every :func:`saved_ring_path` result in ``checkpoint_dir`` (finished or not), by
    cadence, as :func:`ring_path` returns it."""
    out = []
    if os.path.isdir(checkpoint_dir):
        for f in sorted(os.listdir(checkpoint_dir)):
            if f.startswith("path-to-paper-") and f.endswith(".json"):
                with open(os.path.join(checkpoint_dir, f), encoding="utf-8") as fh:
                    d = json.load(fh)
                base = _run_file(checkpoint_dir, BASELINE, d["settings"]["cadence_rpm"],
                                 "circular") + ".json"
                circ = None
                if os.path.exists(base):
                    with open(base, encoding="utf-8") as fh:
                        circ = json.load(fh)["mean_crank_power_W"]
                out.append(_path_summary(d["settings"], d["points"], circ))
    return sorted(out, key=lambda p: p["cadence_rpm"])


#: initial pedal angles (offsets from the rider's pedal_angle0_deg) edge_diagnosis tries where the
#: step fails: the steady cycle does not depend on the start, the start transient does
EDGE_START_OFFSETS_DEG = (-20.0, -10.0, 10.0, 20.0)
#: revolutions of edge_diagnosis's periodicity check (the optimizers' objective sees at most 4,
#: or 6 at 120 rpm)
EDGE_LONG_REVOLUTIONS = 20


def edge_diagnosis(run: dict, rider: Rider | None = None, *, step: float = 1e-4) -> dict:
    """Why a run's optimum is where it is, when its optimizer stopped at the edge of the
    designs that simulate: the joint-angle extremes of its best point's analysed revolution
    (knee flexion, ankle dorsiflexion +, :mod:`chainopt.joint_ranges`' convention) and what a
    step of ``step`` (in the unit box) along its projected gradient does: the power there, or
    the failure's reason.  Where the step fails, ``other_starts`` holds, for each initial pedal
    angle of :data:`EDGE_START_OFFSETS_DEG` (in the world, deg), the stepped design's power
    started there (None where it fails too): where one simulates, that edge is the start
    transient's, not the steady cycle's.  ``long_power_W`` and ``long_drift_deg``: the best
    point's power over revolution :data:`EDGE_LONG_REVOLUTIONS` and its foot angle's change over
    that revolution (None if it fails): whether its motion is periodic, or a transient the
    optimizers' few revolutions did not see the end of.  ``run``: one of
    :func:`model_sensitivity`'s runs."""
    from . import joint_ranges
    from .errors import ChainoptError
    from .objective import bounds_held, gradient, projected_gradient
    from .simulate import simulate

    rider = alternative_rider(run["alternative"], rider)
    cad, space = float(run["cadence_rpm"]), DesignSpace(run["ring"])
    x = np.asarray(run["result"]["x"], float)
    exc, ring = space.decode(x)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        res = simulate(rider, ring, exc, cad, rtol=1e-7, atol=1e-7)
    rows = {r.joint: r for r in joint_ranges.compare(res)}
    out = {"power_W": float(res.mean_crank_power), "projected_gradient": math.nan,
           "knee_flexion_min_deg": rows["knee"].min, "knee_flexion_max_deg": rows["knee"].max,
           "ankle_min_deg": rows["ankle"].min, "ankle_max_deg": rows["ankle"].max,
           "step": step, "step_power_W": None, "step_failure": None, "step_revolution": None,
           "other_starts": None, "long_power_W": None, "long_drift_deg": None,
           "limits": [str(w.message) for w in seen if "model limits" in str(w.message)]}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            long = simulate(rider, ring, exc, cad, cycles=EDGE_LONG_REVOLUTIONS, rtol=1e-7,
                            atol=1e-7, record=False)
        out["long_power_W"] = float(long.mean_crank_power)
        out["long_drift_deg"] = float(long.stats["drift_deg"][0])
    except ChainoptError:
        pass
    try:
        p, g = gradient(rider, cad, x, ring=run["ring"], rtol=1e-7)
    except ChainoptError as exc_:
        out["step_failure"] = "the gradient fails here: " + str(exc_).split("; CVode")[0]
        return out
    out["projected_gradient"], _ = projected_gradient(space, x, g, p)
    w = space.upper - space.lower
    gz = g * w
    gz[bounds_held(space, x, gz)[0]] = 0.0  # the projected gradient in the unit box
    z = (x - space.lower) / w
    if float(gz @ gz) > 0:
        xs = np.clip(space.lower + (z + step * gz / np.linalg.norm(gz)) * w, space.lower,
                     space.upper)
        e2, r2 = space.decode(xs)
        try:
            out["step_power_W"] = float(simulate(rider, r2, e2, cad, rtol=1e-7,
                                                 atol=1e-7).mean_crank_power)
        except ChainoptError as exc_:
            out["step_failure"] = str(exc_).split("; CVode")[0]
            t = getattr(exc_, "time", math.nan)
            # the revolution it fails in (1: the start transient; the analysed one is the last)
            out["step_revolution"] = (int(t * cad / 60.0) + 1) if math.isfinite(t) else None
            out["other_starts"] = {}
            for d in EDGE_START_OFFSETS_DEG:
                a0 = rider.pedal_angle0_deg + d
                try:
                    out["other_starts"][a0] = float(simulate(
                        rider.with_(pedal_angle0_deg=a0), r2, e2, cad, rtol=1e-7,
                        atol=1e-7).mean_crank_power)
                except ChainoptError:
                    out["other_starts"][a0] = None
    return out
