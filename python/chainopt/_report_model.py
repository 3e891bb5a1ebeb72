"""The report of :func:`chainopt.study.model_sensitivity` (re-exported by
:mod:`chainopt.report` as ``write_model_sensitivity``): the table of every run with its
certificate, tornado charts of the ellipse's ratio, major axis and gain, the pedal angle of the
default rider's optima, and a conclusion computed from the numbers."""

from __future__ import annotations

import json
import math
import os

import numpy as np

from ._checkpoint import atomic_write_text
from .errors import ChainoptError
from .optimize import AGREE_TOL, CONVERGE, EDGE_KEPT, Certificate
from .study import PAPER_TABLE1

#: the paper's optimal ring (Table 1): the band the conclusion measures against -- ratio
#: 1.24-1.35, gain 2.9-3.0 %, major axis 84.9-91.9 deg over the three cadences
PAPER_BAND = {"ratio": (1.24, 1.35), "gain_percent": (2.9, 3.0),
              "orientation_deg": (84.9, 91.9)}
_PAPER_COL = {"ratio": 3, "gain_percent": 2, "orientation_deg": 4}
#: how close a result must come to the paper's ring to reproduce it (issue tolerances): ratio
#: within 0.05, gain within 0.5 percentage points, major axis within 5 deg
MATCH_TOL = {"ratio": 0.05, "gain_percent": 0.5, "orientation_deg": 5.0}
_QTY = (("ratio", "ratio"), ("orientation_deg", "major axis deg"), ("gain_percent", "gain %"))


def _uncertified(ms, cad, ring) -> set:
    """Alternatives whose circle or ``ring`` optimum at ``cad`` is not certified."""
    cert = {}
    for r in ms["runs"]:
        if float(r["cadence_rpm"]) == float(cad) and r["ring"] in ("circular", ring):
            cert.setdefault(r["alternative"], []).append(_certified(r))
    return {n for n, c in cert.items() if len(c) != 2 or not all(c)}


def _certified(run) -> bool:
    """model_study.run_certified of a saved run."""
    from .model_study import run_certified, saved_best_message

    return run_certified(run["certificate"], saved_best_message(run))


def _cert_label(run) -> str:
    """"yes" (converged), "edge" (at the edge of the designs that simulate), "knee" (an
    optimum with the least knee flexion of the knee stage, model_study._knee_stage) or
    "no"."""
    from .model_study import saved_best_message, stop_kind

    if not _certified(run):
        return "no"
    if (run.get("knee") or {}).get("kept") == "knee":
        return "knee"
    return "edge" if stop_kind(run["certificate"], saved_best_message(run)) == "edge" else "yes"


def _fmt(v, spec):
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else \
        format(v, spec)


def _paper(cad, qty):
    p = PAPER_TABLE1.get(int(round(cad)))
    return None if p is None else p[_PAPER_COL[qty]]


def _distance(row, cad, ring="ellipse"):
    """How far a result is from the paper's ring at ``cad``, in units of :data:`MATCH_TOL`
    (the tolerances the study asks a combination to meet)."""
    d = 0.0
    for q, s in MATCH_TOL.items():
        v, p = row.get(f"{ring}_{q}"), _paper(cad, q)
        if v is None or p is None:
            return math.nan
        d += ((v - p) / s) ** 2
    return math.sqrt(d)


def conclusion(ms: dict, cadence_rpm: float = 90.0, ring: str = "ellipse") -> list:
    """Sentences (markdown list items) naming the alternatives that move the optimum toward
    the paper's ring, with sizes, from the study's numbers."""
    rows = {g["alternative"]: g for g in ms["gains"]
            if float(g["cadence_rpm"]) == float(cadence_rpm)}
    base = rows.get("default")
    if base is None or base.get(f"{ring}_ratio") is None:
        return [f"- No default-rider {ring} at {cadence_rpm:g} rpm yet."]
    alts = ms["alternatives"]
    out = []
    pr, pg, po = (_paper(cadence_rpm, q) for q in ("ratio", "gain_percent", "orientation_deg"))
    b = {q: base[f"{ring}_{q}"] for q, _ in _QTY}
    out.append(f"- Default rider at {cadence_rpm:g} rpm: {ring} ratio {b['ratio']:.2f}, major "
               f"axis {b['orientation_deg']:.1f} deg, gain {b['gain_percent']:+.2f} % "
               f"(paper: {pr}, {po} deg, {pg} %).")
    # only alternatives whose circle and ring optima are both certified enter the comparison
    bad = _uncertified(ms, cadence_rpm, ring)
    uncertified = [n for n in rows if n != "default" and n in bad]
    if uncertified:
        out.append("- Not certified, left out below (fewer than 3 agreeing starts on the circle "
                   f"or the {ring}): " + ", ".join(
                       f"{alts[n]['factor']} {alts[n]['label']}" for n in uncertified) + ".")
    moves = []
    for n, g in rows.items():
        if n == "default" or g.get(f"{ring}_ratio") is None or n in uncertified:
            continue
        # against the row it is measured against (an alternative on top of another one)
        vs = _versus(alts, n)
        ref = rows.get(vs)
        if ref is None or ref.get(f"{ring}_ratio") is None or vs in bad:
            continue
        r0 = {q: ref[f"{ring}_{q}"] for q, _ in _QTY}
        d = {q: g[f"{ring}_{q}"] - r0[q] for q, _ in _QTY}
        toward = abs(g[f"{ring}_ratio"] - pr) < abs(r0["ratio"] - pr)
        moves.append((abs(g[f"{ring}_ratio"] - pr) - abs(r0["ratio"] - pr), n, d, toward))
    moves.sort()
    toward = [m for m in moves if m[3]]
    if toward:
        out.append("- Toward the paper's ratio (largest first): " + "; ".join(
            f"{alts[n]['factor']} {alts[n]['label']} (ratio {d['ratio']:+.2f}, axis "
            f"{d['orientation_deg']:+.1f} deg, gain {d['gain_percent']:+.2f} points"
            f"{_against(alts, n)})" for _, n, d, _ in toward) + ".")
    away = [m for m in moves if not m[3]]
    if away:
        out.append("- Away from it or no change: " + "; ".join(
            f"{alts[n]['factor']} {alts[n]['label']} (ratio {d['ratio']:+.2f}, gain "
            f"{d['gain_percent']:+.2f} points{_against(alts, n)})" for _, n, d, _ in away)
            + ".")
    inside = [n for n, g in rows.items() if n != "default" and n not in uncertified and
              all(g.get(f"{ring}_{q}") is not None and
                  PAPER_BAND[q][0] - tol <= g[f"{ring}_{q}"] <= PAPER_BAND[q][1] + tol
                  for q, tol in MATCH_TOL.items())]
    out.append("- Alone, " + (", ".join(f"{alts[n]['factor']} {alts[n]['label']}"
                                        for n in inside) if inside else "no alternative")
               + " reaches the paper's ring (ratio 1.24-1.35, gain 2.9-3.0 %, major axis "
               "85-92 deg, within 0.05, 0.5 points and 5 deg).")
    # one alternative per factor, the effects added: a first-order estimate of the best
    # combination (to be confirmed by optimizing it)
    by_factor = {}
    for _, n, d, _ in moves:
        by_factor.setdefault(alts[n]["factor"], []).append((n, d))
    est = dict(b)
    chosen = []
    for f, opts in by_factor.items():
        best_n, best_d, best_dist = None, None, _dist_est(est, cadence_rpm)
        for n, d in opts:
            trial = {q: est[q] + d[q] for q in est}
            dist = _dist_est(trial, cadence_rpm)
            if dist < best_dist:
                best_n, best_d, best_dist = n, d, dist
        if best_n is not None:
            est = {q: est[q] + best_d[q] for q in est}
            chosen.append(best_n)
    if chosen:
        out.append("- Added to first order (one alternative per factor, chosen greedily to "
                   "approach the paper), " + ", ".join(
                       f"{alts[n]['factor']} {alts[n]['label']}" for n in chosen)
                   + f" would give ratio {est['ratio']:.2f}, major axis "
                   f"{est['orientation_deg']:.1f} deg, gain {est['gain_percent']:+.2f} %: an "
                   "estimate from one-at-a-time runs, not an optimized combination.")
    return out


def _versus(alts, name) -> str:
    """The row alternative ``name`` is measured against (the default rider unless its entry
    names another, ``Alternative.versus``)."""
    return alts.get(name, {}).get("versus", "default")


def _against(alts, name) -> str:
    vs = _versus(alts, name)
    return "" if vs == "default" else f", against {vs}"


def _dist_est(v, cad):
    return _distance({f"ellipse_{q}": v[q] for q in v}, cad)


def pedal_angle_curves(ms: dict, cadence_rpm: float, rider=None) -> list:
    """(label, crank angle [deg], right pedal angle [deg]) of the default rider's optima at
    ``cadence_rpm``, re-simulated from their design vectors on the default path."""
    from .model_study import alternative_rider
    from .study import _opt_from_json
    from .simulate import simulate

    out = []
    for run in ms["runs"]:
        if run["alternative"] != "default" or float(run["cadence_rpm"]) != float(cadence_rpm):
            continue
        r = _opt_from_json(run["result"])
        s = simulate(alternative_rider("default", rider), r.ring, r.excitation, cadence_rpm)
        k = s.cycle()  # the analysed revolution
        c = s.crank_angle_deg[k]
        out.append((f"{run['ring']} ({run['mean_crank_power_W']:.0f} W)", c - 360.0 * math.floor(
            c[0] / 360.0 + 1e-9), np.degrees(s.pedal_angle[k, 0])))
    return out


def _anneal_lines(anneals, ms) -> list:
    """The section on the paper's optimizer: where annealing of each budget stopped, against
    the converged free ring of the default rider at the same cadence."""
    lines = ["## The paper's optimizer", "",
             "Simulated annealing as the paper describes it (Goffe et al. 1994: NS 20, NT 5, RT "
             "0.85, one chain, 4500 evaluations a temperature for 45 variables) of the "
             "excitation and the free ring, from the circle with the default EMG-timed "
             "excitation (`chainopt.study.paper_anneal`), against the converged free ring of "
             "the default rider.", "",
             "| rpm | evaluations | W | ratio | major axis deg | converged free ring W, ratio |",
             "| --- | --- | --- | --- | --- | --- |"]
    conv = {float(r["cadence_rpm"]): r for r in ms["runs"]
            if r["alternative"] == "default" and r["ring"] == "free"}
    for a in anneals:
        c = conv.get(float(a["cadence_rpm"]))
        o = a["ring"].get("orientation_deg")
        lines.append(f"| {float(a['cadence_rpm']):g} | {a['nfev']} | "
                     f"{a['mean_crank_power_W']:.1f} | {a['ring']['ratio']:.3f} | "
                     f"{_fmt(o, '.1f')} | " +
                     ("-" if c is None else f"{c['mean_crank_power_W']:.1f}, {c['ratio']:.3f}")
                     + " |")
    lines.append("")
    ell = {float(r["cadence_rpm"]): r for r in ms["runs"]
           if r["alternative"] == "default" and r["ring"] == "ellipse"}

    def dist(a, r, o):  # of an annealing's ring from ratio r at o deg, in units of MATCH_TOL
        ao = a["ring"].get("orientation_deg")
        return math.hypot((a["ring"]["ratio"] - r) / MATCH_TOL["ratio"],
                          ((ao if ao is not None else o) - o) / MATCH_TOL["orientation_deg"])

    for cad in sorted({float(a["cadence_rpm"]) for a in anneals}):
        seq = [a for a in anneals if float(a["cadence_rpm"]) == cad]
        e, p = ell.get(cad), PAPER_TABLE1.get(int(round(cad)))
        if len(seq) < 2 or e is None or p is None:
            continue
        first, last = seq[0], seq[-1]
        toward = dist(last, e["ratio"], e["orientation_deg"]) < dist(first, e["ratio"],
                                                                      e["orientation_deg"])
        nearer = dist(last, e["ratio"], e["orientation_deg"]) < dist(last, p[3], p[4])
        lines.append(
            f"At {cad:g} rpm, from {first['nfev']} to {last['nfev']} evaluations the annealing's "
            f"ring moves from ratio {first['ring']['ratio']:.2f} at "
            f"{_fmt(first['ring'].get('orientation_deg'), '.1f')} deg to "
            f"{last['ring']['ratio']:.2f} at {_fmt(last['ring'].get('orientation_deg'), '.1f')}"
            f" deg, " + ("toward" if toward else "away from") + " this model's converged "
            f"ellipse ({e['ratio']:.2f} at {e['orientation_deg']:.1f} deg), and ends nearer "
            + ("it than the paper's ring" if nearer else "the paper's ring than it")
            + f" ({p[3]} at {p[4]} deg); its power rises from "
            f"{first['mean_crank_power_W']:.1f} to {last['mean_crank_power_W']:.1f} W.")
        lines.append("")
    return lines + [""]


def _row_delta(ms, cad, name, ring="ellipse"):
    """(ratio, major axis, gain) of alternative ``name``'s ``ring`` minus that of the row it is
    measured against (the default rider's, ``Alternative.versus``) at ``cad``, or None when
    either is missing or not certified."""
    rows = {g["alternative"]: g for g in ms["gains"] if float(g["cadence_rpm"]) == float(cad)}
    vs = _versus(ms["alternatives"], name)
    bad = _uncertified(ms, cad, ring)
    if name not in rows or vs not in rows or name in bad or vs in bad:
        return None
    a, b = rows[name], rows[vs]
    if a.get(f"{ring}_ratio") is None or b.get(f"{ring}_ratio") is None:
        return None
    return tuple(a[f"{ring}_{q}"] - b[f"{ring}_{q}"] for q, _ in _QTY)


def hip_flexion_range(ms: dict, cadence_rpm: float = 90.0, rider=None):
    """(min, max) hip flexion [deg] over the analysed revolution of the default rider's
    ellipse optimum at ``cadence_rpm`` (None when the study has none)."""
    from . import joint_ranges
    from .model_study import alternative_rider
    from .simulate import simulate
    from .study import _opt_from_json

    for run in ms["runs"]:
        if run["alternative"] == "default" and run["ring"] == "ellipse" and \
                float(run["cadence_rpm"]) == float(cadence_rpm):
            r = _opt_from_json(run["result"])
            s = simulate(alternative_rider("default", rider), r.ring, r.excitation, cadence_rpm)
            hip = joint_ranges.compare(s)[0]
            return hip.min, hip.max
    return None


def _details_lines(ms, hip_range, cad=90.0) -> list:
    """The four model details of the OpenSim cross-check: what each does to the optimum."""
    from .rider import DEFAULT_WRAP_FILE

    def effect(name):
        d = _row_delta(ms, cad, name)
        if d is not None:
            return (f"ellipse ratio {d[0]:+.3f}, major axis {d[1]:+.1f} deg, gain {d[2]:+.2f} "
                    "points")
        runs = [r for r in ms["runs"] if r["alternative"] == name and r["ring"] == "ellipse"
                and float(r["cadence_rpm"]) == float(cad)]
        if not runs or _certified(runs[0]):
            return "not in this study"
        r, c = runs[0], Certificate.from_dict(runs[0]["certificate"])
        return (f"an amount this study cannot give: that ellipse is not certified (best found "
                f"ratio {r['ratio']:.3f} at {r['orientation_deg']:.1f} deg, "
                f"{r['mean_crank_power_W']:.2f} W, {c.starts_agreeing} of {c.starts} starts "
                "agreeing)")

    lines = [f"## The four model details of the OpenSim cross-check ({cad:g} rpm)", ""]
    lines.append("- **Smoothing at the conditional path points** (+-3 deg, kept): +-1 deg "
                 f"moves the optimum by {effect('blend1')}, +-6 deg by {effect('blend6')}.  "
                 "The moment-arm distortion near the switches (up to 6.9 mm on med_gas) is "
                 "local in the knee angle and does not reach the optimum.")
    with open(DEFAULT_WRAP_FILE, encoding="utf-8") as fh:
        t = json.load(fh)["target_moment_arms_cm"]
    if hip_range is not None:
        lo, hi = hip_range
        arms = []
        for m in ("iliacus_r", "psoas_r"):
            h = np.asarray(t[m]["hip_flexion_deg"], float)
            v = {k: np.interp(hi, h, t[m][k]) for k in ("chainopt_wrapped", "rajagopal2016",
                                                         "gait2392_straight")}
            arms.append(f"{m} {v['chainopt_wrapped']:.1f} cm wrapped, "
                        f"{v['rajagopal2016']:.1f} Rajagopal 2016, "
                        f"{v['gait2392_straight']:.1f} straight")
        reach = ("so the wraps' departure from Rajagopal 2016 at 120 deg (+4.5 to 5.4 cm "
                 "against +0.1 to 1.0) is never reached" if hi < 110.0 else
                 "into the range where the wraps depart from Rajagopal 2016 (+4.5 to 5.4 cm "
                 "against +0.1 to 1.0 at 120 deg)")
        lines.append(
            f"- **Iliacus and psoas wraps** (kept): the default optimum's hip flexion spans "
            f"{lo:.0f}-{hi:.0f} deg, {reach}.  At {hi:.0f} deg the "
            "hip flexion moment arms are " + "; ".join(arms) + ": Rajagopal's lie between "
            f"the wrapped and the straight paths there.  Without the wraps the optimum moves "
            f"by {effect('wraps-off')}.  With iliacus and psoas cylinders fitted to "
            "Rajagopal's arms over 20-120 deg instead (`wraps-rajagopal`: RMS 0.82 and 1.21 cm "
            "from them, the default wraps 1.63 and 1.63 cm; "
            "`docs/figures/hip_wrap_moment_arms_rajagopal.png`), and the slack lengths scaled "
            "to those longer paths, it moves against the default wraps with scaled slack "
            f"lengths by {effect('wraps-rajagopal')}.")
    lines.append("- **Wrapped muscles' slack lengths** (file values kept): scaled to the "
                 f"wrapped path, the optimum moves by {effect('wrap-slack')}.")
    lines.append("- **Ankle axis** (sagittal, kept): the pedal spindle's axis is perpendicular "
                 "to the sagittal plane and the leg is planar, so the foot turns about a "
                 "sagittal axis; gait2392's oblique axis would move tib_ant by up to 2.2 mm and "
                 "med_gas by 1.2 mm.  Moving the spindle itself by +-2 cm under the foot moves "
                 f"the optimum by {effect('spindle+2cm')} (toes) and {effect('spindle-2cm')} "
                 "(heel).")
    return lines + [""]


def edge_diagnoses(ms: dict, rider=None) -> dict:
    """(alternative, rpm, ring) -> :func:`chainopt.model_study.edge_diagnosis` of every run
    that is not certified and ran at least 3 starts (fewer cannot be)."""
    from .model_study import edge_diagnosis

    out = {}
    for r in ms["runs"]:
        if not _certified(r) and (r["certificate"].get("starts") or 0) >= 3:
            try:
                out[(r["alternative"], float(r["cadence_rpm"]), r["ring"])] = \
                    edge_diagnosis(r, rider)
            except ChainoptError:  # its best point no longer simulates: no diagnosis
                continue
    return out


def _edge_lines(ms, edges) -> list:
    """The section on the runs that are not certified: where each optimizer stopped and why."""
    from .model_study import EDGE_LONG_REVOLUTIONS

    bad = [r for r in ms["runs"] if not _certified(r)]
    if not bad:
        return []
    lines = ["## Runs that are not certified", "",
             "For each run below, the last column says what a step along the projected "
             "gradient of its best point does.  Where it fails, the optimum lies at the edge "
             "of the designs that simulate: the gradient cannot vanish there and the starts "
             "end at different points of that edge.  Where it simulates, the optimizer "
             "stopped for the reason its certificate gives.  The joint angles of the best "
             "point (knee flexion, ankle dorsiflexion +) show which edge it is; the "
             "published pedaling envelope is knee flexion 20-113 "
             "deg, ankle -10 to +25 deg (`chainopt.joint_ranges`).  A failure in revolution 1 "
             "is one of the start transient, before the analysed revolution; the simulation "
             "has then started again from initial foot angles 10 and 20 deg either side of the "
             "rider's -20 deg (start retries, `docs/model.md`), and failed from each.  Where "
             "the step fails later, the next column starts the same stepped design from those "
             "initial foot angles: the steady cycle does not depend on the start, so where one "
             "of them simulates, that edge is the start transient's.  The last column runs "
             f"the best point for {EDGE_LONG_REVOLUTIONS} revolutions (the optimizers' "
             "objective sees 4, 6 at 120 rpm): its power then and its foot angle's change over "
             "that revolution, 0 for a periodic motion (`model_study.edge_diagnosis`).", "",
             "| alternative | rpm | ring | W | starts agreeing | knee flexion min deg | ankle "
             "deg | a step of 1e-4 along the projected gradient | the step from other initial "
             f"pedal angles | revolution {EDGE_LONG_REVOLUTIONS}: W, foot angle's change |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in bad:
        c = Certificate.from_dict(r["certificate"])
        e = edges.get((r["alternative"], float(r["cadence_rpm"]), r["ring"]))
        other = long = "-"
        if e is None:
            knee = ankle = "-"
            step = r["result"].get("message", "")
        else:
            knee = f"{e['knee_flexion_min_deg']:.1f}"
            ankle = f"{e['ankle_min_deg']:.1f} to {e['ankle_max_deg']:.1f}"
            step = (f"{e['step_power_W']:.2f} W" if e["step_failure"] is None
                    else e["step_failure"].replace("|", "/"))
            if e.get("step_revolution"):
                step += f" (revolution {e['step_revolution']})"
            tried = e.get("other_starts") or {}
            ok = [f"{float(a):g} deg: {p:.2f} W" for a, p in tried.items() if p is not None]
            if tried and not ok:
                other = "fails from " + ", ".join(f"{float(a):g}" for a in tried) + " deg too"
            elif ok:
                other = "; ".join(ok) + ("; the others fail" if len(ok) < len(tried) else "")
            if e.get("long_power_W") is not None:
                long = f"{e['long_power_W']:.2f} W, {e['long_drift_deg']:+.3g} deg"
            elif "long_power_W" in e:
                long = "fails"
        lines.append(f"| {r['alternative']} | {float(r['cadence_rpm']):g} | {r['ring']} | "
                     f"{r['mean_crank_power_W']:.2f} | {c.starts_agreeing}/{c.starts} | "
                     f"{knee} | {ankle} | {step} | {other} | {long} |")
    return lines + [""]


def _path_lines(paths, anneals) -> list:
    """The section on the path from this model's converged ellipse to the paper's ring."""
    lines = ["## Is the paper's ring on a flat ridge of this model?", "",
             "Fixed ellipses on the straight line in (ratio, major axis) from the default "
             "rider's converged ellipse to the paper's ring, the excitation re-optimized at "
             "each by gradient convergence warm-started from the point before "
             "(`chainopt.model_study.ring_path`); gains over the default rider's circular "
             "optimum.", ""]
    for path in paths:
        pts = [p for p in path["points"] if p.get("gain_percent") is not None]
        if not pts:
            continue
        lines += [f"### {path['cadence_rpm']:g} rpm", "",
                  "| ratio | major axis deg | W | gain % | certified |",
                  "| --- | --- | --- | --- | --- |"]
        lines += [f"| {p['ratio']:.3f} | {p['orientation_deg']:.1f} | {p['power_W']:.2f} | "
                  f"{p['gain_percent']:+.2f} | {'yes' if p['converged'] else 'no'} |"
                  for p in pts]
        first, last = pts[0], pts[-1]
        drop = first["gain_percent"] - last["gain_percent"]
        gains = [p["gain_percent"] for p in pts]
        mono = all(a >= b - 0.02 for a, b in zip(gains, gains[1:]))
        pp = path["paper"]
        text = (f"From the converged ellipse ({first['gain_percent']:+.2f} %) to the paper's "
                f"ring ({last['ratio']:.2f} at {last['orientation_deg']:.1f} deg: "
                f"{last['gain_percent']:+.2f} % in this model, {pp['gain_percent']:+.1f} % in "
                f"the paper) the gain falls by {drop:.2f} points"
                + (", steadily" if mono else ", not monotonically") + ".  ")
        if not path.get("complete", True):
            text += "The path is not finished; "
        tol = MATCH_TOL["gain_percent"]
        text += (f"That is more than the {tol:g} points a ring of the paper's would have to be "
                 "within: in this model the paper's ring is not on a flat ridge, and an "
                 "optimizer that stopped there would still see a gradient toward the "
                 "converged ellipse." if drop > tol else
                 f"That is within the {tol:g} points of the comparison: along this path the "
                 "landscape is flat enough for an unfinished optimization to stop anywhere "
                 "on it.")
        ann = [a for a in anneals if float(a["cadence_rpm"]) == float(path["cadence_rpm"])]
        circ = path["circular_W"]
        if ann and circ:
            text += "  The paper's annealing stopped at " + "; ".join(
                f"{a['mean_crank_power_W']:.1f} W "
                f"({100 * (a['mean_crank_power_W'] / circ - 1):+.1f} % "
                f"against the circular optimum; ratio {a['ring']['ratio']:.2f}) after "
                f"{a['nfev']} evaluations" for a in ann) + (
                ": short of the circular optimum itself, so none of them is a converged "
                "optimum." if all(a["mean_crank_power_W"] < circ for a in ann)
                else ".")
        lines += ["", text, "", f"Figure: `path_to_paper_{path['cadence_rpm']:g}rpm.png`.",
                  ""]
    return lines


def _reproduce_lines(ms, anneals, paths, out) -> list:
    """The commands that make this report from nothing, or resume it from its checkpoints:
    one ``chainopt model-sensitivity`` per group of cadences that share their alternatives
    and rings, then ``--report-only``.  A group's command also names the cadences its own
    continue from (model_study.continuation_order over the study's cadences), so that it runs
    them in the same order from the same anchors; their saved runs are resumed."""
    from .model_study import DEFAULT_ORDER, RINGS, continuation_order

    grid = {}
    for r in ms["runs"]:
        c = float(r["cadence_rpm"])
        a, g = grid.setdefault(c, (set(), set()))
        a.add(r["alternative"])
        g.add(r["ring"])
    groups = {}
    for c, (a, g) in sorted(grid.items()):
        key = (tuple(n for n in DEFAULT_ORDER if n in a), tuple(x for x in RINGS if x in g))
        groups.setdefault(key, []).append(c)
    budgets = {}
    for an in anneals:
        budgets.setdefault(float(an["cadence_rpm"]), []).append(int(an.get("max_evals",
                                                                         an.get("nfev"))))
    path_cads = {float(p["cadence_rpm"]) for p in paths}
    after = continuation_order(list(grid))
    cmds = []
    for (alts, rings), cads in groups.items():
        named = set(cads)
        for c in cads:
            while after.get(c) is not None:
                c = after[c]
                named.add(c)
        cmd = f"chainopt model-sensitivity --out {out} --resume --cadences " + " ".join(
            f"{c:g}" for c in sorted(named))
        if rings != tuple(RINGS):
            cmd += " --rings " + " ".join(rings)
        if alts != tuple(DEFAULT_ORDER):
            cmd += " --alternatives " + " ".join(alts)
        b = sorted({n for c in cads for n in budgets.get(c, ())})
        if b and all(sorted(set(budgets.get(c, ()))) == b for c in cads):
            cmd += " --anneal " + " ".join(str(n) for n in b)
        if any(c in path_cads for c in cads):
            cmd += " --path"
        cmds.append(cmd)
    cmds.append(f"chainopt model-sensitivity --out {out} --report-only")
    return (["To make this report, or continue it from its checkpoints (each run and the "
             "annealing resume where they stopped):", "", "```"] + cmds + ["```", "",
             "A run also starts from the designs `checkpoints/known_points.json` holds for it "
             "(`chainopt.model_study.known_points`): the best designs earlier versions of "
             "those runs found, so that a run ends at least as high.", ""])


def _edge_note(run) -> str:
    """The certificate table's note on a run certified at the edge: which edge holds its best
    start (model_study.stop_kind)."""
    from .model_study import saved_best_message

    if EDGE_KEPT in saved_best_message(run):
        return ("; certified at the edge: the best start's end failed the periodic check (or "
                "the default path), and the best point between its start and that end that "
                "passes both was kept, next to one that fails")
    return ("; certified at the edge: the best start stopped where every step along its "
            "projected gradient failed")


def _agreeing_rings_note(run) -> str:
    """The certificate table's note on how far the rings of the starts that agree with a run's
    best (within AGREE_TOL in power) lie apart: the power can agree along a ridge on which the
    ring moves."""
    if run.get("ring") == "circular" or not run.get("starts"):
        return ""
    best = run["mean_crank_power_W"]
    rings = [s["ring"] for s in run["starts"] if s.get("ring") and s.get("mean_crank_power_W")
             is not None and s["mean_crank_power_W"] >= best * (1.0 - AGREE_TOL)]
    if len(rings) < 2:
        return ""
    r = [g["ratio"] for g in rings]
    o = [g["orientation_deg"] for g in rings]
    return (f"; the agreeing starts' rings: ratio {min(r):.3f}-{max(r):.3f}, major axis "
            f"{min(o):.1f}-{max(o):.1f} deg")


def _not_kept(stage: str, power: float, certificate: str) -> str:
    """The note on a stage whose result was not kept: its power and how many starts agreed."""
    return f"; {stage} from it: {power:.2f} W, {certificate.rsplit('; ', 1)[-1]}"


def _basin_note(run) -> str:
    """The certificate table's note on a run's basin stages (model_study, "basin" and
    "basin_fine"): where each was kept, from which first result, and the lower optimum the
    first starts agreed on."""
    b = run.get("basin")
    if not b:
        return ""
    if b.get("kept") != "basin":
        note = _not_kept("basin stage", b["basin_W"], b["basin_certificate"])
    else:
        first = b["from_certificate"].rsplit("; ", 1)[-1]
        other = b.get("other_optimum_W")
        note = (f"; basin stage, from the first optimization's best {b['from_W']:.2f} W "
                f"({first})" + ("" if other is None
                                else f", whose other starts agree on {other:.2f} W"))
    f = run.get("basin_fine")
    if f:
        pct = f"{100 * f['spread']:g} %"
        if f.get("kept") != "fine basin":
            note += _not_kept(f"fine basin stage ({pct})", f["basin_W"], f["basin_certificate"])
        else:
            note += (f"; fine basin stage (starts perturbed by {pct}), from "
                     f"{f['from_W']:.2f} W ({f['from_certificate'].rsplit('; ', 1)[-1]})")
    kn = run.get("knee")
    if kn:
        lim = f"knee flexion >= {kn['min_deg']:g} deg"
        if kn.get("kept") != "knee":
            note += _not_kept(f"knee stage ({lim})", kn["knee_W"], kn["knee_certificate"])
        else:
            first = kn["from_certificate"].rsplit("; ", 1)[-1]
            note += (f"; **with the {lim}** (knee stage), from {kn['from_W']:.2f} W at "
                     f"{kn['from_knee_deg']:.2f} deg ({first})")
    return note


def write_model_sensitivity(ms: dict, out: str, *, rider=None, anneals=(), paths=(),
                            edges=None, command_out: str | None = None) -> None:
    """``out/model_sensitivity.json`` (the study without the optimizers' histories),
    ``tornado_<rpm>rpm.png`` (ratio, major axis and gain of the ellipse, and the free ring's
    gain), ``pedal_angles.png``, ``path_to_paper_<rpm>rpm.png`` (for each of ``paths``,
    :func:`chainopt.model_study.load_ring_paths`) and ``README.md`` (every run with its
    certificate, the gains, the conclusion, the paper's annealing ``anneals``, and why the
    runs that are not certified stopped where they did: ``edges``, by default
    :func:`edge_diagnoses`, which simulates their best points, and the commands that make it,
    with ``--out command_out``, default ``out``)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from .knee import KNEE_MIN_DEG
    from .model_study import FINE_BASIN_SPREAD, KNEE_STARTS
    from .plotting import plot_pedal_angles, plot_ring_path, plot_tornado

    os.makedirs(out, exist_ok=True)
    slim = dict(ms)
    slim["runs"] = [{k: v for k, v in r.items() if k != "result"} |
                    {"x": r["result"]["x"]} for r in ms["runs"]]
    atomic_write_text(os.path.join(out, "model_sensitivity.json"), json.dumps(slim, indent=1))
    cads = sorted({float(g["cadence_rpm"]) for g in ms["gains"]})
    figs = []
    for cad in cads:
        have = [g for g in ms["gains"] if float(g["cadence_rpm"]) == cad
                and g["alternative"] != "default" and g.get("ellipse_ratio") is not None]
        base = [g for g in ms["gains"] if float(g["cadence_rpm"]) == cad
                and g["alternative"] == "default" and g.get("ellipse_ratio") is not None]
        if not have or not base:
            continue
        panels = [("ellipse", "ratio"), ("ellipse", "orientation_deg"),
                  ("ellipse", "gain_percent")]
        # the free ring's panel once most alternatives have one
        if sum(g.get("free_gain_percent") is not None for g in have) * 2 >= len(have) and \
                base[0].get("free_gain_percent") is not None:
            panels.append(("free", "gain_percent"))
        factors = {ms["alternatives"][g["alternative"]]["factor"] for g in have}
        fig, axs = plt.subplots(1, len(panels), figsize=(5.6 * len(panels),
                                                         max(5.4, 1.5 + 0.55 * len(factors))))
        for ax, (ring, q) in zip(np.atleast_1d(axs), panels):
            plot_tornado(ms, q, ax, ring=ring, cadence_rpm=cad, paper=_paper(cad, q),
                         exclude=_uncertified(ms, cad, ring))
            ax.set_title(f"{ring}: " + ax.get_title(), fontsize=9)
        fig.suptitle(f"Which modelling choices move the optimal ring ({cad:g} rpm; one "
                     "factor at a time from the default rider; certified runs only)",
                     fontsize=10)
        fig.tight_layout()
        name = f"tornado_{cad:g}rpm.png"
        fig.savefig(os.path.join(out, name), dpi=110)
        plt.close(fig)
        figs.append(name)
    curves = []
    for cad in cads:
        curves += [(f"{cad:g} rpm, {lab}", c, p)
                   for lab, c, p in pedal_angle_curves(ms, cad, rider)]
    if curves:
        fig, ax = plt.subplots(figsize=(7.5, 4.6))
        plot_pedal_angles(curves, ax)
        ax.set_title("Pedal angle of the default rider's optima (right foot, in the world)",
                     fontsize=9)
        fig.tight_layout()
        fig.savefig(os.path.join(out, "pedal_angles.png"), dpi=110)
        plt.close(fig)
        figs.append("pedal_angles.png")
    for path in paths:
        if not any(p.get("gain_percent") is not None for p in path["points"]):
            continue
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        plot_ring_path(path, ax)
        fig.tight_layout()
        name = f"path_to_paper_{path['cadence_rpm']:g}rpm.png"
        fig.savefig(os.path.join(out, name), dpi=110)
        plt.close(fig)
        figs.append(name)
    if edges is None:
        edges = edge_diagnoses(ms, rider)
    alts = ms["alternatives"]
    lines = ["# Which modelling choices decide the optimal ring", "",
             "Each row re-optimizes the circular ring, the ellipse and the free ring with the "
             "default method (`converge`) for one modelling alternative, all else as the "
             "default rider (`chainopt.study.model_sensitivity`; settings "
             f"`{json.dumps(ms['settings'])}`).  A run is certified when its line search or "
             f"projected gradient says converged and at least 3 starts end within "
             f"{100 * AGREE_TOL:g} % of its best, or when its best start stopped at the "
             "edge of the designs that simulate (its restarts stopped gaining and every step "
             "along its projected gradient failed, so that the gradient cannot vanish: the edge "
             "holds the point; or its end failed the periodic check or `simulate()`'s "
             "default path and the best point between it and its start that passes both was "
             "kept, next to one that fails) and at "
             f"least 3 starts end within {100 * AGREE_TOL:g} % of it (`edge` in the tables).  "
             "A run whose best start converged or stopped at the edge but that fewer starts "
             "reached is optimized once more from that best design, its further starts "
             f"perturbed around it by the method's {100 * CONVERGE['spread']:g} % of each "
             "range (the basin stage, `basin` "
             "in the run's record), and where that leaves it uncertified, once more with "
             f"starts perturbed by {100 * FINE_BASIN_SPREAD:g} % (the fine basin stage, "
             "`basin_fine`: whether it is a local optimum that starts near it come back to); "
             "where a stage is kept, the run's certificate is that stage's, and the table of "
             "certificates names the first result and the lower optimum the first starts "
             "agreed on.  A run still uncertified whose best design's least knee flexion lies "
             f"below {KNEE_MIN_DEG:g} deg is held by the straight knee's dead point, where the "
             "motion cannot be integrated and the starts end at different points of that "
             f"edge: it is optimized once more with the knee flexion kept at {KNEE_MIN_DEG:g} "
             "deg or more, a constraint the gradient stage follows (`chainopt.knee`, "
             f"{KNEE_STARTS} starts from the best design and perturbations of it by "
             f"{100 * FINE_BASIN_SPREAD:g} %; the knee stage, `knee` in the run's record), and "
             "where that is certified it is the run's result, an optimum with the limit.", ""]
    lines += _reproduce_lines(ms, anneals, paths, command_out or out)
    for cad in cads:
        lines += [f"## {cad:g} rpm", ""] + conclusion(ms, cad) + [""]
        lines += ["| alternative | factor | circular W | ellipse W (gain) | ratio | major axis "
                  "deg | free W (gain) | ratio | certified (c / e / f) |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        runs = {(r["alternative"], r["ring"]): r for r in ms["runs"]
                if float(r["cadence_rpm"]) == cad}
        for g in ms["gains"]:
            if float(g["cadence_rpm"]) != cad:
                continue
            n = g["alternative"]
            cert = []
            for ring in ("circular", "ellipse", "free"):
                r = runs.get((n, ring))
                if r is None:
                    cert.append("-")
                    continue
                c = Certificate.from_dict(r["certificate"])
                cert.append(_cert_label(r) +
                            f" {c.starts_agreeing}/{c.starts}")
            lines.append(
                f"| {n} | {alts[n]['factor']}: {alts[n]['label']} "
                f"| {_fmt(g['circular_W'], '.1f')} "
                f"| {_fmt(g['ellipse_W'], '.1f')} ({_fmt(g['ellipse_gain_percent'], '+.2f')} %) "
                f"| {_fmt(g['ellipse_ratio'], '.3f')} "
                f"| {_fmt(g['ellipse_orientation_deg'], '.1f')} "
                f"| {_fmt(g['free_W'], '.1f')} ({_fmt(g['free_gain_percent'], '+.2f')} %) "
                f"| {_fmt(g['free_ratio'], '.3f')} | {' / '.join(cert)} |")
        lines.append("")
    if anneals:
        lines += _anneal_lines(anneals, ms)
    if paths:
        lines += _path_lines(paths, anneals)
    lines += _edge_lines(ms, edges)
    if any(float(r["cadence_rpm"]) == 90.0 for r in ms["runs"]):
        lines += _details_lines(ms, hip_flexion_range(ms, 90.0, rider))
    lines += ["## Every run's certificate", "",
              "| alternative | rpm | ring | W | certificate |", "| --- | --- | --- | --- | --- |"]
    for r in ms["runs"]:
        lines.append(f"| {r['alternative']} | {float(r['cadence_rpm']):g} | {r['ring']} | "
                     f"{r['mean_crank_power_W']:.2f} | {r['certificate_text']}"
                     + (_edge_note(r) if _cert_label(r) == "edge" else "")
                     + f"{_agreeing_rings_note(r)}{_basin_note(r)} |")
    if curves:
        lines += ["", "## Pedal angle", "",
                  "`pedal_angles.png`: the right foot's angle in the world over the cycle for the "
                  "default rider's optima.  The paper checks its pedal kinematics against Neptune "
                  "& Herzog (1999) within 2 SD; those data are not among this project's sources "
                  "(notes/literature sec. 6 lists them as not retrieved), so no published band "
                  "is drawn.  Range of each curve: " + "; ".join(
                      f"{lab} {np.min(p):.1f} to {np.max(p):.1f} deg" for lab, _, p in curves)
                  + "."]
    lines += ["", "## Sources of the alternatives", ""]
    lines += [f"- `{n}` ({a['factor']}: {a['label']}): {a['source']}"
              for n, a in alts.items() if n != "default"]
    lines += ["", "Figures: " + ", ".join(f"`{f}`" for f in figs) + "." if figs else ""]
    atomic_write_text(os.path.join(out, "README.md"), "\n".join(lines) + "\n")
