"""A least knee flexion as a constraint of the gradient stage: optima held by the straight knee.

At the straight knee the pedal linkage (hip, knee, ankle, spindle) has a dead point where the
leg's one coordinate, the foot angle, cannot drive the chain; a motion that runs into it cannot
be integrated (CVODE fails: "the leg cannot reach the pedal", ``co_kinematics.c``).  Where the
power rises toward it, an optimizer's steps fail there, and the starts of method ``"converge"``
end at different points of that edge: the model study's saddle +2 cm free ring at 90 rpm, 12
starts ending at least knee flexions of 3.47-3.91 deg and 967-991 W, 1 within 0.1 % of the best
(``docs/model_sensitivity``).  Given as an inequality constraint, knee flexion >= ``min_deg``
over every revolution of the gradient stage's path, the edge is one a gradient method can
follow (NLopt's SLSQP), and the starts meet at its KKT point: the study's knee stage, with the
limit at 4 deg, ends 3 of 3 starts within 0.1 % (991.04, 991.02 and 990.88 W).

Knee flexion is the negative of gait2392's ``knee_angle`` (:mod:`chainopt.joint_ranges`'
convention), in degrees.  Its least value over the path is the least recorded sample refined by
the parabola through it and its neighbours (:data:`SAMPLES` a revolution); its gradient comes
from forward differences of the design vector in the unit box (:data:`FD_STEP`): 45 simulations
a gradient, against about 5 for the power's adjoint, so the constraint is for the few runs that
need it, not a default.

:func:`knee_constrained` is the stage: SLSQP restarted from its best feasible point until a
restart gains less than ``gain_tol``, from a design and from perturbations of it, each end
judged as method ``"converge"`` judges its starts (the periodic check, the default path), and
the result an :class:`chainopt.optimize.OptResult` with the usual certificate (how many starts
ended within 0.1 % of the best).
"""

from __future__ import annotations

import math
import time

import numpy as np

from . import _core
from .design import DesignSpace
from .simulate import _SC

#: the least knee flexion the model study's constrained runs keep [deg]: the level at which
#: their motions fail (the saddle +2 cm free ring's ends: 6 of 12 at 3.47-3.48 deg on the
#: gradient stage's path, none below) with a margin of 0.5 deg
KNEE_MIN_DEG = 4.0
#: recorded samples a revolution of the least-flexion simulation (the parabola's refinement
#: leaves an error of the order of the fourth derivative times (period / SAMPLES)^4)
SAMPLES = 400
#: forward-difference step in the unit box (a step of 1e-4 across the box moves the least
#: flexion of the study's edge designs by up to 0.75 deg; CVODE's error at rtol 1e-6 is of the
#: order of 1e-5 deg)
FD_STEP = 1e-4
#: tolerance of the least-flexion simulations (value and differences alike)
KNEE_RTOL = 1e-6
#: evaluations a restart of SLSQP
ROUND_EVALS = 40
#: a point counts as feasible when its least flexion is at most this far below the limit [deg]
FEASIBLE_TOL = 1e-3

_Q = _SC["q"][0]  # first column of the recorded joint angles (hip, knee_angle, ankle)


def least_knee_flexion(rider, cadence_rpm: float, space: DesignSpace, x, *, cycles: int,
                       one_leg: bool = True, rtol: float = KNEE_RTOL) -> float:
    """Least knee flexion [deg] of design ``x`` over every revolution of the path (``cycles``
    revolutions from the rider's initial state; the right leg, which stands for both where the
    symmetry holds), nan where the simulation fails."""
    exc, ring = space.decode(np.clip(np.asarray(x, float), space.lower, space.upper))
    try:
        _, rec = _core.simulate(rider.core, ring.params, exc.vector, float(cadence_rpm),
                                cycles=int(cycles), one_leg=int(bool(one_leg)), rtol=rtol,
                                atol=rtol, samples_per_cycle=SAMPLES)
    except Exception:  # noqa: BLE001 - any failure of the simulation: no value
        return math.nan
    k = -np.degrees(rec[0, :int(cycles) * SAMPLES + 1, _Q + 1])
    i = int(np.argmin(k))
    if 0 < i < len(k) - 1:
        a, b, c = k[i - 1], k[i], k[i + 1]
        den = a - 2.0 * b + c
        if den > 0:  # the vertex of the parabola through the three samples (derived)
            return float(b - 0.125 * (a - c) ** 2 / den)
    return float(k[i])


def least_knee_flexion_grad(rider, cadence_rpm: float, space: DesignSpace, x, *, cycles: int,
                            one_leg: bool = True, rtol: float = KNEE_RTOL,
                            step: float = FD_STEP, pool=None) -> tuple[float, np.ndarray]:
    """(least knee flexion [deg], its gradient in the unit box [deg per unit of each range])
    by forward differences of ``step`` (backward at the upper bound, or where the forward point
    fails; a component whose both sides fail is 0).  ``pool``: an executor to run the columns
    on (the simulations release the GIL)."""
    x = np.asarray(x, float)
    lo, w = space.lower, space.upper - space.lower
    z = (x - lo) / w
    f = lambda xx: least_knee_flexion(rider, cadence_rpm, space, xx, cycles=cycles,  # noqa
                                      one_leg=one_leg, rtol=rtol)
    k0 = f(x)
    if not math.isfinite(k0):
        return k0, np.zeros(space.n)
    dz = np.where(z + step <= 1.0, step, -step)
    pts = []
    for j in range(space.n):
        zz = z.copy()
        zz[j] += dz[j]
        pts.append(lo + zz * w)
    vals = list(pool.map(f, pts)) if pool is not None else [f(p) for p in pts]
    g = np.zeros(space.n)
    for j, v in enumerate(vals):
        d = dz[j]
        if not math.isfinite(v):
            zz = z.copy()
            zz[j] = min(max(z[j] - d, 0.0), 1.0)
            d = zz[j] - z[j]
            v = f(lo + zz * w) if d != 0.0 else math.nan
        g[j] = (v - k0) / d if math.isfinite(v) else 0.0
    return k0, g


def tangential_gradient(space: DesignSpace, x, g, power, kgz=None, active=False):
    """The projected-gradient norm of a maximum with the knee limit (``active``: the point is
    on it; ``kgz``: the least flexion's gradient in the unit box), and the bounds that hold it:
    as :func:`chainopt.objective.projected_gradient` (relative to the power, in the unit box,
    bound-held components zeroed), with the component along the constraint's normal removed
    where the power's gradient points out of the feasible side (the multiplier of one active
    constraint, from the KKT conditions, derived)."""
    w = space.upper - space.lower
    gz = np.asarray(g, float) * w / max(abs(float(power)), 1e-300)
    pg, names = _projected(space, x, gz, kgz, active)
    return float(np.linalg.norm(pg)), names


def _projected(space: DesignSpace, x, gz, kgz, active):
    """(the unit-box gradient ``gz`` (any positive scaling) projected as in
    :func:`tangential_gradient`, the names of what holds it)."""
    from .objective import bounds_held

    hold, at_lo = bounds_held(space, x, gz)
    names = [f"{space.names[i]} {'lower' if at_lo[i] else 'upper'}" for i in np.flatnonzero(hold)]
    pg = np.where(hold, 0.0, gz)
    if active and kgz is not None:
        n = np.where(hold, 0.0, np.asarray(kgz, float))
        nn = float(n @ n)
        if nn > 0 and float(pg @ n) < 0:  # the power rises where the flexion falls
            pg = pg - (float(pg @ n) / nn) * n
            names.append("knee flexion limit")
    return pg, names


#: how far above the limit a start below it is moved [deg], and in at most how many Newton steps
RESTORE_MARGIN = 0.05
RESTORE_STEPS = 5


def _restore(rider, cad, space, x, cycles, min_deg, pool):
    """A start below the limit moved onto its feasible side: Newton steps on the least flexion
    along its gradient in the unit box, each of (min_deg + RESTORE_MARGIN - K) / |dK/dz|^2 dK/dz
    (derived: the least-norm step of the linearized limit), at most RESTORE_STEPS.  SLSQP from
    an infeasible start next to the straight knee's edge found no feasible point in a round
    (measured: the rigid tendon's 60-rpm ellipse from its best design, 3.54 deg, 40
    evaluations).  Returns (x, steps taken); x as given where it is feasible or no step helps."""
    lo, w = space.lower, space.upper - space.lower
    z = (np.asarray(x, float) - lo) / w
    steps = 0
    for _ in range(RESTORE_STEPS):
        k0, gk = least_knee_flexion_grad(rider, cad, space, lo + z * w, cycles=cycles, pool=pool)
        if not math.isfinite(k0) or k0 >= min_deg or not float(gk @ gk) > 0:
            break
        z = np.clip(z + (min_deg + RESTORE_MARGIN - k0) / float(gk @ gk) * gk, 0.0, 1.0)
        steps += 1
    return lo + z * w, steps


def _probe(obj, space, x, v, cycles, min_deg, pool, line=True) -> dict:
    """At the feasible point ``x`` (power ``v`` on the stage's path): the projected gradient
    (:func:`tangential_gradient`) and, with ``line``, the best relative gain of the steps of
    :data:`chainopt.optimize.LINE_STEPS` along it, each step brought back onto the limit by
    Newton steps along the limit's normal where it leaves the feasible side (at most 3), and
    counted only where it then keeps the limit and simulates."""
    from .optimize import LINE_STEPS
    from .objective import FAILED

    rider, cad = obj.rider, obj.cadence_rpm
    lo, hi = space.lower, space.upper
    w = hi - lo
    vg, gg = obj.value_and_grad(x)
    kx, gk = least_knee_flexion_grad(rider, cad, space, x, cycles=cycles, pool=pool)
    out = {"at": np.asarray(x, float), "pg": math.nan, "active": [], "knee": kx,
           "gain": math.inf, "x": None, "v": v, "line": line}
    if vg == FAILED or not math.isfinite(kx):
        return out
    on_limit = kx <= min_deg + 1e-2
    out["pg"], out["active"] = tangential_gradient(space, x, gg, vg, gk, on_limit)
    if not line:
        return out
    d, _ = _projected(space, x, gg * w, gk, on_limit)
    if not float(np.linalg.norm(d)) > 0:
        return out
    d = d / np.linalg.norm(d)
    z = (np.asarray(x, float) - lo) / w
    best, xbest = -math.inf, None
    for t in LINE_STEPS:
        zt = np.clip(z + t * d, 0.0, 1.0)
        kt = least_knee_flexion(rider, cad, space, lo + zt * w, cycles=cycles)
        for _ in range(3):  # back onto the limit along its normal at x
            if not math.isfinite(kt) or kt >= min_deg or not float(gk @ gk) > 0:
                break
            zt = np.clip(zt + (min_deg - kt) / float(gk @ gk) * gk, 0.0, 1.0)
            kt = least_knee_flexion(rider, cad, space, lo + zt * w, cycles=cycles)
        if not (math.isfinite(kt) and kt >= min_deg - FEASIBLE_TOL):
            continue
        xt = lo + zt * w
        vt = obj(xt)
        if vt != FAILED and (vt - v) / abs(v) > best:
            best, xbest = (vt - v) / abs(v), xt
    out["gain"], out["x"] = best, xbest
    if xbest is not None:
        out["v"] = v * (1.0 + best)
    return out


def knee_constrained(rider, cadence_rpm: float, ring: str, x0, *, min_deg: float = KNEE_MIN_DEG,
                     starts: int = 3, max_starts: int | None = None, spread: float = 0.01,
                     seed: int = 0,
                     max_evals_per_start: int = 160, threads: int = 1, cv_options=None):
    """Maximize the mean crank power of designs of ``ring`` (``"free"``, ``"ellipse"`` or
    ``"circular"``) at ``cadence_rpm`` with the least knee flexion (:func:`least_knee_flexion`,
    every revolution of the gradient stages' path) >= ``min_deg``: from ``x0`` and from
    ``starts - 1`` perturbations of it (N(0, ``spread`` x range), seeded, drawn again up to
    3 times where the start does not simulate), then further perturbed starts, one at a time,
    until ``agree`` (:data:`chainopt.optimize.CONVERGE`) end within 0.1 % of the best or
    ``max_starts`` have run (as method ``"converge"`` adds its starts).  A start below the
    limit is first moved onto it (:func:`_restore`); then SLSQP, restarted from its best
    feasible point (:data:`ROUND_EVALS` evaluations a round) until a round gains less than
    ``gain_tol`` and the point is certified (below), or ``max_evals_per_start`` are spent.

    Each start's end is judged as method ``"converge"`` judges its starts: by its periodic
    power (:func:`chainopt.objective.periodic_power`), which, and the default path
    (``chainopt.simulate``'s defaults), must simulate, or the end is not used.  It is converged
    when its last round gained less than ``gain_tol`` and its projected gradient
    (:func:`tangential_gradient`, the limit's normal removed where it holds the point) is below
    ``pg_tol``, or no step along that gradient gains ``gain_tol`` (:func:`_probe`); where no
    such step keeps the limit and simulates, it stopped at the edge of the designs that
    simulate (:data:`chainopt.optimize.EDGE_STALL`), as a start of method "converge" can.
    Returns an :class:`chainopt.optimize.OptResult` (method
    ``"converge+knee"``) whose certificate counts the starts within 0.1 % of the best."""
    import nlopt

    from .optimize import (CONVERGE, EDGE_STALL, Certificate, StartEnd, _agreeing,
                           _default_path_simulates, _result, gradient_cycles)
    from .errors import AccuracyError
    from .objective import FAILED, Objective, periodic_power

    cv = dict(CONVERGE, **(cv_options or {}))
    space = DesignSpace(ring)
    lo, hi = space.lower, space.upper
    w = hi - lo
    cycles = gradient_cycles(cadence_rpm)
    obj = Objective(rider, cadence_rpm, space, rtol=cv["rtol"], atol=cv["rtol"],
                    threads=threads)
    t0 = time.perf_counter()
    pool = None
    if threads > 1:
        from concurrent.futures import ThreadPoolExecutor
        pool = ThreadPoolExecutor(threads)
    rng = np.random.default_rng(seed)
    # drawn in order, so that the first starts - 1 are those of a run with max_starts = starts
    M = max(starts, max_starts or starts)
    perturb = [None] + [rng.normal(0.0, spread, space.n) for _ in range(max(0, M - 1))]
    hist, ends = [], []
    label = f"knee flexion >= {min_deg:g} deg"

    def knee(x):
        return least_knee_flexion(rider, cadence_rpm, space, x, cycles=cycles)

    try:
        for k in range(M):
            if k >= starts and _agreeing(ends) >= cv["agree"]:
                break
            n0 = obj.nfev
            x00 = np.clip(np.asarray(x0, float), lo, hi)
            xs = x00
            if k > 0:
                draw = np.random.default_rng([seed, k])
                for d in range(4):
                    p = perturb[k] if d == 0 else draw.normal(0.0, spread, space.n)
                    xs = np.clip(x00 + p * w, lo, hi)
                    if math.isfinite(knee(xs)):
                        break
            obj.set_path(cycles, one_leg=True)
            seen = {}  # z bytes -> [power, least flexion]

            def f(z, grad):
                x = lo + np.clip(z, 0.0, 1.0) * w
                v, g = obj.value_and_grad(x)
                hist.append((obj.nfev, obj.best[0]))
                seen.setdefault(np.asarray(z).tobytes(), [math.nan, math.nan])[0] = v
                if grad.size:
                    grad[:] = g * w / scale
                return v / scale

            def c(z, grad):
                kz, gk = least_knee_flexion_grad(rider, cadence_rpm, space,
                                                 lo + np.clip(z, 0.0, 1.0) * w,
                                                 cycles=cycles, pool=pool)
                seen.setdefault(np.asarray(z).tobytes(), [math.nan, math.nan])[1] = kz
                if not math.isfinite(kz):
                    if grad.size:
                        grad[:] = 0.0
                    return 1.0
                if grad.size:
                    grad[:] = -gk / 10.0
                return (min_deg - kz) / 10.0  # in units of 10 deg, as the power's scale

            xs, restored = _restore(rider, cadence_rpm, space, xs, cycles, min_deg, pool)
            v0, g0 = obj.value_and_grad(xs)
            if v0 == FAILED:
                ends.append(StartEnd(xs, math.nan, Certificate(rtol=obj.rtol), seed + k,
                                       obj.nfev - n0, f"LD_SLSQP with {label}: the start "
                                       "point failed", 0))
                continue
            scale = 20.0 * float(np.linalg.norm(g0 * w)) or 1.0
            x, v, kx = xs, v0, knee(xs)
            best_feasible = (v, x) if kx >= min_deg - FEASIBLE_TOL else (-math.inf, None)
            gain, rounds, msg, probe = math.nan, 0, "", None
            while obj.nfev - n0 < max_evals_per_start:
                opt = nlopt.opt(nlopt.LD_SLSQP, space.n)
                opt.set_lower_bounds(np.zeros(space.n))
                opt.set_upper_bounds(np.ones(space.n))
                opt.set_max_objective(f)
                opt.add_inequality_constraint(c, 1e-6)
                opt.set_ftol_rel(1e-9)
                opt.set_xtol_rel(1e-9)
                opt.set_maxeval(int(min(ROUND_EVALS, max_evals_per_start - (obj.nfev - n0))))
                seen.clear()
                try:
                    opt.optimize((x - lo) / w)
                except (nlopt.RoundoffLimited, ValueError, RuntimeError):
                    pass
                rounds += 1
                feas = [(pv, np.frombuffer(zb)) for zb, (pv, kv) in seen.items()
                        if math.isfinite(pv) and pv != FAILED and math.isfinite(kv)
                        and kv >= min_deg - FEASIBLE_TOL]
                if not feas:
                    msg = "no feasible point in the round"
                    break
                pv, zb = max(feas, key=lambda t: t[0])
                if pv > best_feasible[0]:
                    prev_v = best_feasible[0]
                    best_feasible = (pv, lo + zb * w)
                    gain = (pv - prev_v) / abs(prev_v) if math.isfinite(prev_v) else math.inf
                else:
                    gain = 0.0
                x = best_feasible[1] if best_feasible[1] is not None else lo + zb * w
                if gain < cv["gain_tol"]:
                    msg = f"a restart gained {gain:.1e} < gain_tol {cv['gain_tol']:g}"
                    if best_feasible[1] is None:
                        break
                    # the certificate at the point: the projected gradient, else a line
                    # search along it, as method "converge" certifies its starts
                    probe = _probe(obj, space, best_feasible[1], best_feasible[0], cycles,
                                   min_deg, pool)
                    if probe["pg"] < cv["pg_tol"] or probe["gain"] < cv["gain_tol"]:
                        break
                    best_feasible, x = (probe["v"], probe["x"]), probe["x"]
                    gain = probe["gain"]
            else:
                msg = "the start's evaluations are spent"
                probe = None
            if restored:
                msg = f"its start moved onto the limit ({restored} Newton steps); " + msg
            vb, xb = best_feasible
            if xb is None:
                ends.append(StartEnd(xs, math.nan, Certificate(rtol=obj.rtol), seed + k,
                                     obj.nfev - n0, f"LD_SLSQP with {label}: {msg}", 0))
                continue
            if probe is None or not np.array_equal(probe["at"], xb):
                probe = _probe(obj, space, xb, vb, cycles, min_deg, pool, line=False)
            pg, active, kb = probe["pg"], probe["active"], probe["knee"]
            line = probe.get("gain") if probe.get("line") else None
            if line is not None and not math.isfinite(line):
                # no step kept the limit and simulated: the edge of the designs that simulate
                # holds the point, as it holds a stalled start of method "converge"
                msg += f"; {EDGE_STALL}: every step along the projected gradient failed"
                line = None
            conv = gain < cv["gain_tol"] and (pg < cv["pg_tol"] or
                                               (line is not None and line < cv["gain_tol"]))
            cert = Certificate(pg, tuple(active), gain, rounds, bool(conv), obj.rtol,
                               line_gain=line)
            if line is not None and conv and pg >= cv["pg_tol"]:
                msg += (f"; no feasible step along the projected gradient gains "
                        f"{cv['gain_tol']:g} (best {line:.1e})")
            try:
                per = periodic_power(obj, xb)
                if math.isfinite(per) and not _default_path_simulates(obj, xb):
                    per, msg = math.nan, msg + "; the default path does not simulate it"
            except AccuracyError:
                per = math.nan
            state = "converged" if conv else "not converged"
            m = (f"LD_SLSQP with {label}: {state}: {msg}; least flexion {kb:.3f} deg; "
                 f"projected gradient {pg:.2e} (pg_tol {cv['pg_tol']:g})")
            if not math.isfinite(per):
                m += f"; the periodic check failed: not used, {vb:.2f} W on the stage's path"
            ends.append(StartEnd(np.asarray(xb, float), per, cert, seed + k, obj.nfev - n0,
                                   m, 0, vb))
    finally:
        if pool is not None:
            pool.shutdown()
    ok = sorted((e for e in ends if math.isfinite(e.mean_crank_power)),
                key=lambda e: -e.mean_crank_power)
    ends = ok + [e for e in ends if not math.isfinite(e.mean_crank_power)]
    if not ok:
        from .errors import OptimizationError
        raise OptimizationError(f"no start of the {label} stage ended at a design that "
                                "simulates: " + "; ".join(e.message for e in ends))
    b = ends[0]
    c0 = b.certificate
    cert = Certificate(c0.projected_gradient, c0.active_bounds, c0.last_gain, c0.rounds,
                         c0.converged, c0.rtol, _agreeing(ends), len(ends))
    obj.set_path("steady")
    msg = f"converge+knee: {len(ends)} starts; best start: {b.message}"
    return _result(obj, space, b.x, b.path_power, obj.nfev, obj.nfail, msg, c0.converged,
                     hist, "converge+knee", seed, cadence_rpm, time.perf_counter() - t0,
                     b.mean_crank_power, ngrad=obj.ngrad, certificate=cert, starts=tuple(ends))
