"""Reports of the studies: a ring study's folder (:func:`write_report`: result.json, summary.md,
figures), the paper's study (:func:`reproduce`: Table 1, the seeds, the time-constant
sensitivity, knee loads, joint ranges and Figs. 3-7).

The studies compute (:mod:`chainopt.study`); this module writes.  It imports the study module,
never the other way round; the names it defines are also reachable as ``chainopt.study.NAME``
(``write_report``, ``reproduce``), where scripts found them before the reports had their own
module, and :func:`chainopt.study.optimal_ring` writes its folder through :func:`write_report`
(registered with the study module when this module is imported, which ``import chainopt`` does).
"""

from __future__ import annotations

import json
import math
import os
import time

import numpy as np

from . import _validate as V
from . import joint_ranges
from . import study
from ._checkpoint import atomic_write_text
from .chainring import Chainring
from .model_study import continuation_order
from .rider import Rider
from .simulate import simulate
from .study import (PAPER_TABLE1, QUICK_BUDGET, REGIONS, REPRODUCE_BUDGET,  # noqa: F401
                    REPRODUCE_METHOD, RingStudy, _atomic_json, _cadences_arg,
                    _checkpointed_study, _factors_arg, _method_arg, _orientation, _rider_arg,
                    _spread, convergence_note, knee_loads, region_work)

def write_report(rider: Rider, st: RingStudy, out: str) -> None:
    """result.json, summary.md and figures (ring, crank speed, cycles) in ``out``."""
    import matplotlib

    if os.environ.get("MPLBACKEND") is None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plotting import plot_crank_speed, plot_cycle, plot_ring

    os.makedirs(out, exist_ok=True)
    atomic_write_text(os.path.join(out, "result.json"), json.dumps(st.as_dict(), indent=1))
    rings = [st.free.ring.with_(name=f"optimum {st.cadence_rpm:g} rpm")]
    if st.ellipse is not None:
        rings.append(st.ellipse.ring.with_(name=f"ellipse optimum {st.cadence_rpm:g} rpm"))
    fig, axs = plt.subplots(1, 2, figsize=(11.5, 5))
    plot_ring(rings, axs[0], reference=Chainring.circular())
    plot_crank_speed([Chainring.circular(), *rings], st.cadence_rpm, axs[1],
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
    if st.ellipse is not None:
        e = st.ellipse
        lines.append(f"| chainopt, ellipse | {st.circular.mean_crank_power:.1f} | "
                     f"{e.mean_crank_power:.1f} | {st.ellipse_gain_percent:.2f} | "
                     f"{e.ring.ratio:.3f} | {_ori(e.ring)} | {st.circular.nfev} + {e.nfev} |")
    lines += ["", f"Method {st.free.method}, seed {st.free.seed}; wall time "
              f"{sum(o.wall_time for o in _arms(st)):.0f} s.", "", "## Certificates", ""]
    lines += _study_certificates(st)
    lines.append("")
    note = convergence_note(st)
    if note:
        lines += [note, ""]
    atomic_write_text(os.path.join(out, "summary.md"), "\n".join(lines))


def _reproduce_task(job: dict) -> str:
    """One study of :func:`reproduce` in a worker process; returns its checkpoint's path.
    ``job["after"]``: the tag of the study whose optima are its further anchors (read from
    that study's checkpoint), or None."""
    kw = dict(job["kw"])
    if job.get("after"):
        kw["warm_from"] = study._load_study_checkpoint(
            os.path.join(job["ckdir"], f"{job['after'][0]}.json"), job["after"][1])
    _checkpointed_study(job["rider"], job["cadence_rpm"], job["ckdir"], job["tag"],
                        job["resume"], **kw)
    return os.path.join(job["ckdir"], f"{job['tag']}.json")


def reproduce(rider: Rider | None = None, cadences=(60.0, 90.0, 120.0), *,
              method: str = REPRODUCE_METHOD, max_evals: int = REPRODUCE_BUDGET, seed: int = 0,
              seeds: int | None = None, sensitivity=(0.5, 1.5),
              out: str = "chainopt_output/reproduce", quick: bool = False, resume: bool = False,
              progress: bool | None = None, ellipse: bool = True, workers: int | None = None,
              **kw) -> dict:
    """Rankin & Neptune's study (their secs. 2-3): at each cadence the circular optimum and the
    free-ring optimum (:func:`optimal_ring`; with ``ellipse`` also the ellipse's) from ``seeds``
    seeds (``seed``, ``seed + 100``, ...; default 1 for method "converge", whose optimizations
    run several starts each, else 3),
    the time-constant sensitivity at 90 rpm (activation and deactivation time constants scaled
    by each factor of ``sensitivity``), the knee loads, and the report in ``out``:
    ``results.json``, ``table1.csv``, ``summary.md`` and the paper's Figs. 3-7.  Table 1 takes,
    per cadence, the best circular and the best free-ring arm over the seeds (every arm had the
    same budget); the seeds' spread is reported beside it.  Every finished optimization is saved
    under ``out/checkpoints``; ``resume=True`` reuses them, so a stopped study continues where it
    stopped and ends with the same numbers.  ``quick``: QUICK_BUDGET evaluations, one seed, no
    sensitivity -- a report in minutes.  ``workers``: the studies (each cadence and seed, each
    time-constant factor) run in this many processes at once (default: one per core, at most
    one per study; 1: in this process); every study is deterministic, so the numbers do not
    depend on it."""
    rider = _rider_arg(rider)
    quick = V.boolean("quick", quick)
    resume = V.boolean("resume", resume)
    cadences = _cadences_arg("cadences", cadences)
    if quick:
        max_evals, seeds, sensitivity = QUICK_BUDGET, 1, ()
    method = _method_arg("method", method)
    max_evals = V.integer("max_evals", max_evals, lo=1)
    seed = V.integer("seed", seed)
    if seeds is None:
        seeds = 1 if method.split(":")[0] == "converge" else 3
    seeds = V.integer("seeds", seeds, lo=1)
    ellipse = V.boolean("ellipse", ellipse)
    sensitivity = _factors_arg("sensitivity", sensitivity, empty=True)
    if not isinstance(out, (str, os.PathLike)):
        raise TypeError(f"out must be a folder name (str), got {out!r} ({type(out).__name__})")
    out = os.fspath(out)
    ckdir = os.path.join(out, "checkpoints")
    t0 = time.perf_counter()
    common = dict(method=method, max_evals=max_evals, progress=progress, ellipse=ellipse, **kw)
    # seed by seed (every cadence, then the sensitivity after the first seed), so that a study
    # stopped early already holds a complete one-seed study to resume from.  With method
    # "converge" the studies continue from each other (optimal_ring's warm_from): the middle
    # cadence first, each other cadence from its neighbour toward it, the time-constant
    # studies from the 90-rpm one.  At 120 rpm, without it, the circle's starts (from full
    # effort) agreed on 1010.6 W and the ellipse's on 1073.7 W (ratio 2.23); from the 60- or
    # 90-rpm circular optimum the circle reaches 1052.7 W.
    converge = method.split(":")[0] == "converge"
    after = continuation_order(cadences) if converge else {}
    tasks = []  # (kind, cadence or factor, rider, tag, seed, tag of the study it continues)
    for k in range(seeds):
        s = seed + 100 * k
        tag = {c: f"ring-{c:g}rpm-seed{s}" for c in cadences}
        for cad in cadences:
            prev = after.get(cad)
            tasks.append(("ring", cad, rider, tag[cad], s,
                          None if prev is None else (tag[prev], prev)))
        if k == 0:
            for f in sorted(set(sensitivity) - {1.0}):
                r = rider.with_(tau_act=rider.tau_act * f, tau_deact=rider.tau_deact * f)
                tasks.append(("tau", f, r, f"tau{f:g}-90rpm-seed{seed}", seed,
                              (tag[90.0], 90.0) if converge and 90.0 in tag else None))
    # waves: a study runs once the study it continues from has finished
    done_tags, waves, left = set(), [], list(tasks)
    while left:
        wave = [t for t in left if t[5] is None or t[5][0] in done_tags]
        waves.append(wave)
        done_tags |= {t[3] for t in wave}
        left = [t for t in left if t[3] not in done_tags]
    workers = min(max(map(len, waves)), os.cpu_count() or 1) if workers is None else \
        V.integer("workers", workers, lo=1)
    results_by_tag = {}
    if workers > 1 and len(tasks) > 1:
        # one study per process: each is deterministic, so the numbers do not depend on how
        # the studies are spread over the workers; the parent reads each from its checkpoint
        from .parallel import _Bar, map_study, process_pool

        prog = True if progress is None else progress
        bar = _Bar(len(tasks)) if prog is True else (prog if callable(prog) else None)
        ndone = 0
        with process_pool(workers) as ex:
            for wave in waves:
                jobs = [{"rider": t[2], "cadence_rpm": 90.0 if t[0] == "tau" else t[1],
                         "ckdir": ckdir, "tag": t[3], "resume": resume, "after": t[5],
                         "kw": dict(common, seed=t[4], progress=False)} for t in wave]
                done = map_study(_reproduce_task, jobs, executor=ex,
                                 progress=None if bar is None else
                                 (lambda i, n, base=ndone: bar(base + i, len(tasks))))
                ndone += len(wave)
                for path, j in zip(done, jobs):
                    results_by_tag[j["tag"]] = study._load_study_checkpoint(path,
                                                                            j["cadence_rpm"])
    else:
        for wave in waves:
            for t in wave:
                warm = {} if t[5] is None else {"warm_from": results_by_tag[t[5][0]]}
                results_by_tag[t[3]] = _checkpointed_study(
                    t[2], 90.0 if t[0] == "tau" else t[1], ckdir, t[3], resume, seed=t[4],
                    **common, **warm)
    results_ = [results_by_tag[t[3]] for t in tasks]
    runs = {cad: [] for cad in cadences}
    sens_runs = {}
    for t, st in zip(tasks, results_):
        if t[0] == "ring":
            runs[t[1]].append(st)
        else:
            sens_runs[t[1]] = st
    studies = {}
    for cad, rs in runs.items():
        bc = max(rs, key=lambda r: r.circular.mean_crank_power)
        bf = max(rs, key=lambda r: r.free.mean_crank_power)
        be = max(rs, key=lambda r: -math.inf if r.ellipse is None
                 else r.ellipse.mean_crank_power)
        studies[cad] = RingStudy(cad, bc.circular, bf.free, bf.circular_first, be.ellipse)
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
                         "nfev": sum(o.nfev for o in _arms(st))})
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
                   for o in _arms(st)),
               "cadences": {str(c): st.as_dict() for c, st in studies.items()},
               "sensitivity_90rpm": sens}
    for cad, rs in runs.items():
        results["cadences"][str(cad)]["seeds"] = {
            "runs": [{"seed": r.circular.seed if r.circular_first is None
                      else r.circular_first.seed, "circular_W": r.circular.mean_crank_power,
                      "optimal_W": r.free.mean_crank_power, "gain_percent": r.gain_percent,
                      "ratio": r.free.ring.ratio, "orientation_deg": _orientation(r.free.ring),
                      "optimizations": [{"arm": arm, "nfev": o.nfev, "nfail": o.nfail,
                                         "wall_time_s": o.wall_time,
                                         "mean_crank_power_W": o.mean_crank_power}
                                        for arm, o in (("circular first", r.circular_first),
                                                       ("circular", r.circular),
                                                       ("free", r.free),
                                                       ("ellipse", r.ellipse))
                                        if o is not None]}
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


def _arms(st: RingStudy) -> list:
    """The optimizations of a ring study that ran (first circular, circular, free, ellipse)."""
    return [o for o in (st.circular_first, st.circular, st.free, st.ellipse) if o is not None]


def _ori(ring) -> str:
    return "-" if ring.is_circular else f"{ring.orientation_deg:.1f}"


def _study_certificates(st: RingStudy, prefix: str = "") -> list:
    """_certificate_lines of each arm of a ring study, its starts named by their anchors."""
    out = []
    for label, kind, r in (("circular", "circular", st.circular), ("free ring", "free", st.free),
                           ("ellipse", "ellipse", st.ellipse)):
        if r is not None:
            out += _certificate_lines(prefix + label, r,
                                      study.anchor_names(kind, st.ellipse is not None))
    return out


def _certificate_lines(label: str, r, names=()) -> list:
    """summary.md lines: an optimization's certificate, its bound notes and every start's end
    point (its anchor, of ``names``; power, ring ratio and orientation, projected gradient,
    message)."""
    c = r.certificate
    lines = [f"- **{label}** ({r.method}{'' if r.max_ratio is None else f', max_ratio {r.max_ratio:g}'}): "
             f"{c.summary()}"]
    lines += [f"  - on bounds: {n}" for n in r.bound_summary()]
    if r.starts:
        lines += ["", "  | start (seed) | from | W | ratio | orientation deg | projected "
                  "gradient | last gain | evaluations | end |",
                  "  | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for e in r.starts:
            ring = r.space.decode_ring(np.clip(e.x, r.space.lower, r.space.upper))
            ec = e.certificate
            frm = names[e.anchor] if e.anchor < len(names) else f"anchor {e.anchor}"
            if e.seed - r.seed != e.anchor:  # start k (seed + k) < anchors: at anchor k
                frm += ", perturbed"
            lines.append(f"  | {e.seed} | {frm} | {e.mean_crank_power:.2f} | {ring.ratio:.3f} | "
                         f"{_ori(ring)} | {ec.projected_gradient:.1e} | {ec.last_gain:.1e} | "
                         f"{e.nfev} | {e.message} |")
        lines.append("")
    return lines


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
        if st.ellipse is not None:
            e = st.ellipse.ring
            md.append(f"| {cad:g}, ellipse | {st.circular.mean_crank_power:.1f} | "
                      f"{st.ellipse.mean_crank_power:.1f} | {st.ellipse_gain_percent:.2f} | "
                      f"{e.ratio:.3f} | {_ori(e)} | |")
    notes = [n for n in map(convergence_note, studies.values()) if n]
    if notes:
        md += [""] + [f"**Not converged.** {n}" for n in notes]
    md += ["", "## Certificates and starts", "",
           "Projected gradient: the power's gradient in the unit box relative to the power, with "
           "components held by a bound zeroed (a step of 1 % of every range along it gains about "
           "0.01 x this); starts agree within 0.1 % of the best power.", ""]
    for cad, st in studies.items():
        md += _study_certificates(st, f"{cad:g} rpm, ")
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


# the study module's names for the report functions (it never imports this module)
from ._report_model import write_model_sensitivity  # noqa: E402

study._register_report(write_report=write_report, reproduce=reproduce,
                       write_model_sensitivity=write_model_sensitivity)


# ---------------------------------------------------------------------------------------------
# The power landscape of ellipses and the gain against the largest allowed ratio
# ---------------------------------------------------------------------------------------------
#: the library's rings on sale (one Q-Ring: its OCP positions share the ratio), by key
COMMERCIAL = ("q-ring-ocp3", "rotor-qxl", "absoluteblack-oval", "osymetric", "biopace")


def commercial_rings() -> list:
    """(label, ring) of the library's commercial rings (:data:`COMMERCIAL`), for marking their
    ratios."""
    from . import rings

    lib = rings.library()
    return [(key.replace("-ocp3", ""), lib[key]) for key in COMMERCIAL if key in lib]


def write_landscape(land: dict, out: str, *, paper_ring=None, optimum_ring=None) -> None:
    """``out/landscape_<rpm>rpm.json`` and ``.png`` (:func:`chainopt.plotting.plot_landscape`)
    and ``.md`` (the grid of gains, the best point, the certificates) of
    :func:`chainopt.study.landscape`."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from .chainring import paper_optimum
    from .plotting import plot_landscape

    os.makedirs(out, exist_ok=True)
    rpm = land["cadence_rpm"]
    tag = os.path.join(out, f"landscape_{rpm:g}rpm")
    _atomic_json(tag + ".json", land)
    if paper_ring is None and int(round(rpm)) in PAPER_TABLE1:
        paper_ring = paper_optimum(int(round(rpm)))
    fig, ax = plt.subplots(figsize=(7.5, 5.2))
    plot_landscape(land, ax, paper_ring=paper_ring, optimum_ring=optimum_ring)
    fig.tight_layout()
    fig.savefig(tag + ".png", dpi=110)
    plt.close(fig)
    G = np.asarray(land["gain_percent"], float)
    conv = np.asarray(land["converged"], bool)
    lines = [f"# Power landscape of ellipses at {rpm:g} rpm", "",
             f"Gain [%] of each fixed ellipse over the circular optimum ({land['circular_W']:.2f} "
             "W), the excitation re-optimized at every point by gradient convergence from the best "
             "computed neighbour (`chainopt.study.landscape`); `*`: not certified (the restarts "
             "stopped gaining, but the line search along the projected gradient did not run or "
             "found a gain), `--`: every start failed.", "",
             "| ratio \\ major axis [deg] | " + " | ".join(f"{o:g}" for o in land["orientations"])
             + " |", "| --- |" + " --- |" * len(land["orientations"])]
    for i, r in enumerate(land["ratios"]):
        cells = ["--" if not np.isfinite(G[i, j]) else
                 f"{G[i, j]:+.2f}" + ("" if conv[i, j] else "*")
                 for j in range(G.shape[1])]
        lines.append(f"| {r:g} | " + " | ".join(cells) + " |")
    b = land["best"]
    lines += ["", f"Best grid point: ratio {b['ratio']:g}, major axis {b['orientation_deg']:g} deg, "
              f"{b['power_W']:.2f} W ({100 * (b['power_W'] / land['circular_W'] - 1):+.2f} %).",
              f"{int(conv.sum())} of {conv.size} points certified; "
              f"{int((~np.isfinite(G)).sum())} failed; {land['max_evals']} evaluations at most "
              f"per point at rtol {land['rtol']:g}; "
              f"{sum(p.get('wall_time_s', 0.0) for p in land['points'].values()) / 60:.1f} min "
              "of optimization at the grid points (one core; the bridges not counted)."]
    atomic_write_text(tag + ".md", "\n".join(lines) + "\n")


def write_ratio_limits(rs: dict, out: str) -> None:
    """``out/ratio_limits.json``, ``.png`` (:func:`chainopt.plotting.plot_ratio_limits`, the
    library's commercial rings marked) and ``.md`` (the table) of
    :func:`chainopt.study.ratio_limit_study`."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from .plotting import plot_ratio_limits

    os.makedirs(out, exist_ok=True)
    tag = os.path.join(out, "ratio_limits")
    _atomic_json(tag + ".json", rs)
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    plot_ratio_limits(rs, ax, rings=commercial_rings())
    fig.tight_layout()
    fig.savefig(tag + ".png", dpi=110)
    plt.close(fig)
    cads = sorted(rs["cadences"], key=float)
    lines = [f"# Gain against the largest allowed ratio ({rs['ring']})", "",
             "Optimal ring under `max_ratio`, excitation and ring optimized by gradient "
             "convergence, each limit from the previous limit's optimum and, in a second chain "
             "down from the unconstrained optimum, from the next larger limit's with its ring "
             "shrunk to this limit (`chainopt.study.ratio_limit_study`; the higher of the two "
             "stands): gain [%] over the circular optimum, with the ratio and major axis "
             "reached; `v`: from the downward chain, `*`: not certified, `=`: a smaller "
             "limit's optimum stands (the runs under this limit ended lower).", "",
             "| largest ratio | " + " | ".join(f"{float(c):g} rpm" for c in cads) + " |",
             "| --- |" + " --- |" * len(cads)]
    lims = rs["cadences"][cads[0]]["limits"]
    for k, lim in enumerate(lims):
        cells = []
        for c in cads:
            d = rs["cadences"][c]
            g, r, o = d["gain_percent"][k], d["ratio"][k], d["orientation_deg"][k]
            pt = d["points"][k] if "points" in d else {}
            mark = ("=" if pt.get("carried") else
                    ("v" if pt.get("from_above") else "")
                    + ("" if pt.get("converged", True) else "*"))
            if g is None or not np.isfinite(g):
                cells.append("--")
            else:
                cells.append(f"{g:+.2f} %{mark} ({r:.2f}" + (f", {o:.0f} deg)" if o is not None
                                                               else ")"))
        lines.append(f"| {lim:g} | " + " | ".join(cells) + " |")
    lines += ["", "Commercial rings of the library, at their ratios: "
              + ", ".join(f"{k} {ring.ratio:.3f}" for k, ring in commercial_rings()) + "."]
    atomic_write_text(tag + ".md", "\n".join(lines) + "\n")
