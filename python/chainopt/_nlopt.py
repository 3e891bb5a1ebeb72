"""NLopt drivers of :func:`chainopt.optimize`: derivative-free and global methods in the design
box (:func:`_nlopt_run`), gradient-based methods in the unit box with the CVODES gradient
(:func:`_nlopt_grad_run`), and the multistart of a gradient method (:func:`_multistart`).  Each
counts its evaluations through an :class:`chainopt.objective.Objective` and stops cleanly at the
budget or at Ctrl-C (the best point is the objective's)."""

from __future__ import annotations

import numpy as np

from . import _checkpoint as ck
from . import _validate as V
from .objective import FAILED, _INTERRUPTED, _BudgetSpent, _Interrupted, _guarded, _stop_message

NLOPT_GLOBAL = ("GN_CRS2_LM", "GN_ISRES", "GN_ESCH", "GN_DIRECT_L", "G_MLSL_LDS")
NLOPT_LOCAL = ("LN_BOBYQA", "LN_SBPLX", "LN_COBYLA")
NLOPT_GRADIENT = ("LD_SLSQP", "LD_MMA", "LD_LBFGS")
#: multistart defaults: starts; the standard deviation of the start perturbations as a fraction
#: of each variable's range (None: uniformly random starts); the share of the budget spent on
#: the starts (evenly) before the best point found is polished with the rest
MULTISTART = {"starts": 4, "spread": 0.1, "screen": 0.5}


def ratio_constraint(space, max_ratio, lo, hi):
    """NLopt inequality constraint c(z) = ratio(x) / max_ratio - 1 <= 0 in the unit box, with its
    gradient by central differences of the ratio (step 1e-6 of each ring variable's range;
    derived: the ratio, Dmax / Dmin by the C core, depends on the ring variables only and is
    smooth away from the circle, where it is far inside any max_ratio > 1)."""
    w = hi - lo
    ring = range(len(lo) - len(space.ring_index), len(lo))

    def c(z, grad):
        x = lo + np.clip(z, 0.0, 1.0) * w
        v = space.ring_ratio(x) / max_ratio - 1.0
        if grad.size > 0:
            grad[:] = 0.0
            for i in ring:
                h = 1e-6
                xp, xm = x.copy(), x.copy()
                xp[i] = min(hi[i], x[i] + h * w[i])
                xm[i] = max(lo[i], x[i] - h * w[i])
                grad[i] = ((space.ring_ratio(xp) - space.ring_ratio(xm)) / max_ratio
                           / ((xp[i] - xm[i]) / w[i]))
        return v

    return c


def _nlopt_grad_run(alg, obj, x0, lo, hi, budget, hist, xtol_rel=1e-6, ftol_rel=1e-9,
                    start=None):
    """A gradient-based NLopt method in the unit box z = (x - lo) / (hi - lo), the objective
    divided by s = 20 |dP/dz(x0)| (so the first steepest-ascent step, the scaled gradient, is
    0.05 long: derived from the identity start Hessian of SLSQP and L-BFGS), with at most
    ``budget`` evaluations (the start included).  ``start``: (power, gradient) of x0 already
    evaluated (then not evaluated again).  With ``obj.max_ratio`` the ratio limit is an NLopt
    inequality constraint (:func:`ratio_constraint`; LD_SLSQP and LD_MMA take constraints,
    LD_LBFGS does not).  Returns (x, message, success) as :func:`_nlopt_run`."""
    import nlopt

    budget = int(budget)
    if budget < 1 or obj.interrupt:
        return None, _stop_message(obj) if obj.interrupt else "no evaluations left", False
    if obj.max_ratio is not None and alg == "LD_LBFGS":
        raise ValueError("max_ratio needs a gradient method that takes constraints (LD_SLSQP "
                         "or LD_MMA), not LD_LBFGS")
    with obj.stage(budget):
        w = hi - lo
        x0 = np.clip(np.asarray(x0, float), lo, hi)
        if start is not None:
            v0, g0 = start
        else:
            try:
                v0, g0 = obj.value_and_grad(x0)
            except (_BudgetSpent, _Interrupted):
                return None, _stop_message(obj), False
            hist.append((obj.nfev, obj.best[0]))
        if (budget == 1 and start is None) or v0 == FAILED:
            return x0, "start point failed" if v0 == FAILED else "maxeval reached", False
        gz0 = float(np.linalg.norm(g0 * w))
        scale = 20.0 * gz0 if gz0 > 0 else 1.0
        cache = {"z": (x0 - lo) / w, "v": v0, "g": g0}
        opt = nlopt.opt(getattr(nlopt, alg), len(x0))
        opt.set_lower_bounds(np.zeros(len(x0)))
        opt.set_upper_bounds(np.ones(len(x0)))
        opt.set_maxeval(budget + (start is not None))  # the start is reused once, below
        opt.set_xtol_rel(xtol_rel)
        opt.set_ftol_rel(ftol_rel)

        def f(z, grad):
            z = np.asarray(z, float)
            if cache["z"] is not None and np.array_equal(z, cache["z"]):
                v, g = cache["v"], cache["g"]  # NLopt starts at x0, evaluated above
                cache["z"] = None
            else:
                # the stage's limit is the hard cap (NLopt's LBFGS may overrun maxeval)
                x = lo + np.clip(z, 0.0, 1.0) * w
                if grad.size > 0:
                    v, g = obj.value_and_grad(x)
                else:
                    v, g = obj(x), None
                hist.append((obj.nfev, obj.best[0]))
            if grad.size > 0:
                grad[:] = g * w / scale
            return v / scale

        opt.set_max_objective(_guarded(obj, f))
        if obj.max_ratio is not None:
            opt.add_inequality_constraint(ratio_constraint(obj.space, obj.max_ratio, lo, hi),
                                          1e-9)
        try:
            z = opt.optimize((x0 - lo) / w)
            code = opt.last_optimize_result()
            msg = {1: "success", 2: "stopval reached", 3: "ftol reached", 4: "xtol reached",
                   5: "maxeval reached", 6: "maxtime reached"}.get(code, "finished")
            return lo + np.clip(z, 0, 1) * w, msg, code in (1, 2, 3, 4)
        except nlopt.ForcedStop:
            return None, _stop_message(obj), False
        except KeyboardInterrupt:
            obj.interrupt = True
            return None, _INTERRUPTED, False
        except nlopt.RoundoffLimited:
            return None, "roundoff limited", True
        except RuntimeError as exc:
            return None, f"NLopt failure: {exc}", False


def _multistart(alg, obj, space, x0, budget, seed, hist, ms_options):
    """``alg`` from x0 and from ``starts - 1`` random points, x0 + N(0, spread (hi - lo))
    clipped to the bounds (uniform in the bounds if spread is None), seeded; the starts share
    the fraction ``screen`` of the budget evenly, then ``alg`` continues from the best point
    found with the rest.  Returns (message, success)."""
    opts = dict(MULTISTART)
    opts.update(ms_options or {})
    unknown = set(opts) - set(MULTISTART)
    if unknown:
        raise ValueError(f"unknown ms_options {sorted(unknown)}; known: {sorted(MULTISTART)}")
    k = V.integer("ms_options['starts']", opts["starts"], lo=1)
    screen = V.real("ms_options['screen']", opts["screen"], lo=0, lo_open=True, hi=1.0)
    if opts["spread"] is not None:
        opts["spread"] = V.real("ms_options['spread']", opts["spread"], lo=0, lo_open=True)
    rng = np.random.default_rng(seed)
    lo, hi = space.lower, space.upper
    per = budget if k == 1 else max(2, int(budget * screen) // k)
    msgs, ok = [], False
    for j in range(k):
        if j == 0:
            xs = np.asarray(x0, float)
        elif opts["spread"] is None:
            xs = rng.uniform(lo, hi)
        else:
            xs = np.clip(x0 + rng.normal(0.0, float(opts["spread"]), len(x0)) * (hi - lo), lo, hi)
        left = budget - obj.nfev
        if left < 1:
            break
        _, m, s = _nlopt_grad_run(alg, obj, xs, lo, hi, min(per, left), hist)
        msgs.append(m)
        ok = ok or s
        if obj.interrupt:  # Ctrl-C: no further starts, no polish
            break
    msg = f"{alg} x {len(msgs)} starts: " + ", ".join(msgs)
    left = budget - obj.nfev
    if k > 1 and left >= 2 and obj.best[1] is not None and not obj.interrupt:
        _, m, ok = _nlopt_grad_run(alg, obj, obj.best[1], lo, hi, left, hist)
        msg += f"; from the best: {m}"
    return msg, ok


def _nlopt_run(alg, obj, x0, lo, hi, budget, seed, hist, local=None, after_eval=None):
    """NLopt method ``alg`` from x0 with at most ``budget`` evaluations (the objective's stage
    limit is the hard cap: NLopt takes a maxeval of 0 or less as no limit, and MLSL's local
    runs may overrun it).  Returns (x or None, message, success); the run's best point is the
    objective's, ``obj.best``."""
    import nlopt

    budget = int(budget)
    if budget < 1 or obj.interrupt:
        return None, _stop_message(obj) if obj.interrupt else "no evaluations left", False
    with obj.stage(budget):
        opt = nlopt.opt(getattr(nlopt, alg), len(x0))
        nlopt.srand(int(seed))
        opt.set_lower_bounds(lo)
        opt.set_upper_bounds(hi)
        opt.set_maxeval(budget)
        if alg == "G_MLSL_LDS":
            loc = nlopt.opt(nlopt.LN_BOBYQA, len(x0))
            loc.set_xtol_rel(1e-4)
            loc.set_maxeval(max(50, budget // 10))
            opt.set_local_optimizer(loc)

        def f(x, grad):
            v = obj(x)
            hist.append((obj.nfev, obj.best[0]))
            if after_eval is not None:
                after_eval()
            return v

        opt.set_max_objective(_guarded(obj, f))
        if alg.startswith("LN"):
            opt.set_xtol_rel(1e-6)
            opt.set_initial_step((hi - lo) * 0.05)
        try:
            if alg.startswith("LN"):
                # a local method starts from x0, but BOBYQA moves a start that lies within its
                # initial step of a bound before the first evaluation (Powell 2009): evaluate
                # x0 itself first, so a refinement never ends below its starting point
                f(np.clip(x0, lo, hi), None)
                if budget == 1:
                    return np.clip(x0, lo, hi), "maxeval reached", False
                opt.set_maxeval(budget - 1)
            x = opt.optimize(np.clip(x0, lo, hi))
            code = opt.last_optimize_result()
            msg = {1: "success", 2: "stopval reached", 3: "ftol reached", 4: "xtol reached",
                   5: "maxeval reached", 6: "maxtime reached"}.get(code, "finished")
            return x, msg, code in (1, 2, 3, 4)
        except (nlopt.ForcedStop, _BudgetSpent, _Interrupted):
            return None, _stop_message(obj), False
        except KeyboardInterrupt:
            obj.interrupt = True
            return None, _INTERRUPTED, False
        except ck.CheckpointError:
            raise
        except nlopt.RoundoffLimited:
            return None, "roundoff limited", True
        except RuntimeError as exc:
            return None, f"NLopt failure: {exc}", False
