"""Simulated annealing of Corana et al. (1987) as modified by Goffe, Ferrier & Rogers (1994),
the optimizer Rankin & Neptune (2008) used (their sec. 2.3).

Algorithm (Goffe's ``simann.f`` v3.2; notes: literature sec. 7), for maximization:

1. f_opt = f(x0); FSTAR[1..NEPS] = +inf except FSTAR[1] = f(x0).
2. One temperature = NT rounds of NS sweeps; a sweep tries each coordinate h in turn:
   x'_h = x_h + (2U - 1) VM_h (others unchanged); a trial outside [LB_h, UB_h] is redrawn
   uniformly inside (it counts as a normal trial); accept if f' >= f, else with probability
   exp((f' - f) / T) (Metropolis); count acceptances NACP_h; keep the best point.  After each
   round of NS sweeps adjust every step length with r = NACP_h / NS:
   r > 0.6: VM_h *= 1 + C (r - 0.6) / 0.4;  r < 0.4: VM_h /= 1 + C (0.4 - r) / 0.4;
   VM_h = min(VM_h, UB_h - LB_h); NACP = 0.
3. After each temperature: FSTAR[1] = f; stop if f_opt - FSTAR[1] <= EPS and
   |f - FSTAR[i]| <= EPS for all i (converged), or when the evaluation budget is spent.
4. Otherwise T *= RT, shift FSTAR, and restart from the best point (Goffe's change).

chainopt runs ``chains`` independent chains in lockstep so that each trial step evaluates one
point per chain in one batch call (on several threads in C); with ``chains = 1`` it is Goffe's
algorithm exactly.  Random numbers: numpy's PCG64 seeded per chain from ``seed`` (the original
RANMAR generator is not reproduced bit for bit; any uniform generator serves the algorithm).

Checkpoints: with ``checkpoint=`` the complete state (points, values, best points, step lengths,
temperatures, FSTAR, acceptance counts, active chains, loop positions, the generators' states,
the evaluation count and the history) is written atomically at a batch boundary at most every
``checkpoint_every`` seconds; ``resume=True`` continues from it, and a run killed at any moment
and resumed ends with exactly the result of an uninterrupted run.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

from . import _checkpoint as ck


@dataclass
class AnnealResult:
    x: np.ndarray
    f: float
    nfev: int
    message: str
    converged: bool
    history: list = field(default_factory=list)  # (nfev, best f)
    temperatures: int = 0
    interrupted: bool = False


class FileCheckpoint(ck.CheckpointFile):
    """Checkpoint of one annealing run in a checkpoint file (:mod:`chainopt._checkpoint`),
    keyed by the run's settings: ``load()`` returns the saved state (None if there is none or
    ``resume`` is false), ``save(state)`` writes it atomically.  Holds the file's lock until
    :meth:`close` (a context manager too)."""

    def __init__(self, path, settings: dict, resume: bool):
        super().__init__(path, {"kind": "chainopt.anneal", **settings}, resume)

    def load(self):
        e = self.saved
        if e is None:
            return None
        if not isinstance(e, dict) or set(e) != {"anneal"} or not isinstance(e["anneal"], dict):
            raise self.invalid('the entry is not {"anneal": state}')
        return e["anneal"]

    def save(self, state: dict) -> None:
        self.put({"anneal": state})


def _result_dict(r: AnnealResult) -> dict:
    return {"x": r.x, "f": r.f, "nfev": r.nfev, "message": r.message, "converged": r.converged,
            "history": r.history, "temperatures": r.temperatures}


def _result_from(d: dict) -> AnnealResult:
    return AnnealResult(x=np.asarray(d["x"], float), f=float(d["f"]), nfev=int(d["nfev"]),
                        message=d["message"], converged=bool(d["converged"]),
                        history=[(int(a), float(b)) for a, b in d["history"]],
                        temperatures=int(d["temperatures"]))


def _where(checkpoint) -> str:
    path = getattr(checkpoint, "path", None)
    return (f"checkpoint {path!r}" if path is not None
            else f"the checkpoint object {type(checkpoint).__name__}")


def _check_state(s, *, n, chains, ns, nt, neps, lower, upper, x0, vm) -> None:
    """Validate a loaded annealing state (or finished result) against the run: keys, types,
    shapes (chains, n), finite values, positive temperatures and step lengths, counts,
    bounds, the generators' states; raises ck.Invalid naming the first problem."""
    lo = np.minimum(lower, x0.min(axis=0))  # x0 may lie outside the bounds, the rest may not
    hi = np.maximum(upper, x0.max(axis=0))
    if not isinstance(s, dict):
        raise ck.Invalid(f"the state is {type(s).__name__}, expected an object")
    if "result" in s:
        ck.need_keys(s, "the state", ("result",))
        r = ck.need_keys(s["result"], "result", ("x", "f", "nfev", "message", "converged",
                                                 "history", "temperatures"))
        ck.check_values(ck.need_array(r["x"], "result.x", (n,)), "result.x", lo=lo, hi=hi)
        ck.need_real(r["f"], "result.f", neg_inf=True)
        nfev = ck.need_int(r["nfev"], "result.nfev", lo=0)
        ck.need_str(r["message"], "result.message")
        ck.need_bool(r["converged"], "result.converged")
        h = ck.need_history(r["history"], "result.history")
        if h and h[-1][0] > nfev:
            raise ck.Invalid(f"result.history ends at {h[-1][0]} evaluations, after nfev = {nfev}")
        ck.need_int(r["temperatures"], "result.temperatures", lo=0)
        return
    ck.need_keys(s, "the state", ("X", "F", "Xopt", "Fopt", "xopt", "fopt", "VM", "T", "fstar",
                                  "nacp", "active", "position", "nfev", "history", "rng"))
    A = {}
    for k in ("X", "Xopt"):
        A[k] = ck.check_values(ck.need_array(s[k], k, (chains, n)), k, lo=lo, hi=hi)
    for k in ("F", "Fopt"):  # failed points score -inf
        A[k] = ck.check_values(ck.need_array(s[k], k, (chains,)), k, neg_inf=True)
    bad = np.flatnonzero(A["F"] > A["Fopt"])
    if bad.size:
        raise ck.Invalid(f"F[{bad[0]}] = {A['F'][bad[0]]!r} is above the chain's best "
                         f"Fopt[{bad[0]}] = {A['Fopt'][bad[0]]!r}")
    ck.check_values(ck.need_array(s["xopt"], "xopt", (n,)), "xopt", lo=lo, hi=hi)
    fopt = ck.need_real(s["fopt"], "fopt", neg_inf=True)
    if fopt != float(A["Fopt"].max()):
        raise ck.Invalid(f"fopt = {fopt!r} is not the best of the chains' Fopt "
                         f"({float(A['Fopt'].max())!r})")
    VM = ck.check_values(ck.need_array(s["VM"], "VM", (chains, n)), "VM", lo=0.0)
    try:  # a step length may be 0 only where the run started with 0 (an empty range)
        v0 = np.broadcast_to((upper - lower) / 4 if vm is None else np.asarray(vm, float),
                             (chains, n))
    except ValueError:
        v0 = np.ones((chains, n))
    ck.check_values(np.where(v0 > 0, VM, 1.0), "VM", lo=0.0, lo_open=True)
    ck.check_values(ck.need_array(s["T"], "T", (chains,)), "T", lo=0.0, lo_open=True)
    ck.check_values(ck.need_array(s["fstar"], "fstar", (chains, neps)), "fstar",
                    neg_inf=True, pos_inf=True)
    ck.check_values(ck.need_array(s["nacp"], "nacp", (chains, n)), "nacp", lo=0.0, hi=ns,
                    integer=True)
    ck.need_array(s["active"], "active", (chains,), kind="bool")
    pos = s["position"]
    if not isinstance(pos, list) or len(pos) != 4:
        raise ck.Invalid(f"position is {pos!r}, expected [temperature, round, sweep, "
                         "coordinate]")
    ck.need_int(pos[0], "position[0] (temperature)", lo=0)
    ck.need_int(pos[1], "position[1] (round)", lo=0, hi=nt - 1)
    ck.need_int(pos[2], "position[2] (sweep)", lo=0, hi=ns - 1)
    ck.need_int(pos[3], "position[3] (coordinate)", lo=0, hi=n)
    nfev = ck.need_int(s["nfev"], "nfev", lo=0)
    h = ck.need_history(s["history"], "history")
    if h and h[-1][0] > nfev:
        raise ck.Invalid(f"history ends at {h[-1][0]} evaluations, after nfev = {nfev}")
    rng = s["rng"]
    if not isinstance(rng, list) or len(rng) != chains:
        raise ck.Invalid(f"rng is {type(rng).__name__} of "
                         f"{len(rng) if isinstance(rng, list) else '?'} generator states, "
                         f"expected {chains}")
    for k, g in enumerate(rng):
        w = f"rng[{k}]"
        ck.need_keys(g, w, ("bit_generator", "state", "has_uint32", "uinteger"))
        if g["bit_generator"] != "PCG64":
            raise ck.Invalid(f"{w}.bit_generator is {g['bit_generator']!r}, expected 'PCG64'")
        st = ck.need_keys(g["state"], f"{w}.state", ("state", "inc"))
        ck.need_int(st["state"], f"{w}.state.state", lo=0, hi=2 ** 128 - 1)
        if ck.need_int(st["inc"], f"{w}.state.inc", lo=1, hi=2 ** 128 - 1) % 2 == 0:
            raise ck.Invalid(f"{w}.state.inc is even (a PCG64 increment is odd)")
        ck.need_int(g["has_uint32"], f"{w}.has_uint32", lo=0, hi=1)
        ck.need_int(g["uinteger"], f"{w}.uinteger", lo=0, hi=2 ** 32 - 1)


def anneal(fbatch, x0, lower, upper, *, seed=0, T0=None, ns=20, nt=5, rt=0.85, c=2.0, neps=4,
           eps=1e-4, max_evals=10000, vm=None, chains=1, callback=None, log=None,
           checkpoint=None, checkpoint_every=30.0, resume=False):
    """Maximize with Goffe's simulated annealing.

    ``fbatch(X)`` evaluates the rows of X (k, n) and returns k values (NaN or -inf for failed
    points, which are never accepted).  ``x0`` (n,) or (chains, n); ``T0`` initial temperature
    (None: the standard deviation of f over 2n random single-coordinate moves of x0, a heat-up
    estimate in the spirit of Goffe's advice to choose T0 so most moves are accepted at first);
    ``vm`` initial step lengths (default a quarter of each range).  ``callback(nfev, fbest, x)``
    is called after every batch and may return True to stop.  Ctrl-C stops and returns the best
    point so far.

    ``checkpoint``: None, a file path, or an object with ``load() -> dict | None`` and
    ``save(state: dict)`` (how :func:`chainopt.optimize` stores the annealing state together
    with its own).  With a path the state is an entry of a checkpoint file keyed by this
    call's settings (x0, bounds, seed, T0, ns, nt, rt, c, neps, eps, max_evals, vm, chains; not
    ``fbatch``, which must be the same function when resuming).  The state is written
    atomically at a batch boundary at most every ``checkpoint_every`` seconds (0: after every
    batch) and, with the result, when the run ends by budget or convergence (not on Ctrl-C or a
    callback stop, after which the last checkpoint stays resumable).  ``resume``: continue from
    the saved state if there is one (a finished run returns its result without evaluating);
    otherwise start afresh and overwrite it.  A resumed run gives exactly the result (x, f,
    nfev, history) of an uninterrupted one.  A saved state is validated against this call
    (chains, n, bounds, schedule) before it is used: a tampered or corrupted one is a
    :class:`chainopt.CheckpointError`; a file path is locked for the run (one writer; see
    :mod:`chainopt._checkpoint` for the integrity check, the lock and the resume rules).
    """
    lower = np.asarray(lower, float)
    upper = np.asarray(upper, float)
    n = lower.size
    x0 = np.atleast_2d(np.asarray(x0, float))
    if x0.shape[1] != n:
        raise ValueError(f"x0 must have {n} columns, got shape {x0.shape}")
    max_evals = int(max_evals)
    if max_evals < 1:
        raise ValueError(f"max_evals must be >= 1, got {max_evals}")
    # the first evaluation of every chain is part of the budget: never more chains than it
    chains = min(max(1, int(chains)), max_evals)
    checkpoint_every = float(checkpoint_every)
    if not checkpoint_every >= 0:
        raise ValueError(f"checkpoint_every must be >= 0 seconds, got {checkpoint_every!r}")
    if isinstance(checkpoint, (str, os.PathLike)):
        # the file's lock is held for the run and released however it ends
        with FileCheckpoint(checkpoint, {
                "x0": x0, "lower": lower, "upper": upper, "seed": int(seed),
                "T0": None if T0 is None else float(T0), "ns": int(ns), "nt": int(nt),
                "rt": float(rt), "c": float(c), "neps": int(neps), "eps": float(eps),
                "max_evals": int(max_evals), "vm": None if vm is None else np.asarray(vm, float),
                "chains": chains}, bool(resume)) as fc:
            return anneal(fbatch, x0, lower, upper, seed=seed, T0=T0, ns=ns, nt=nt, rt=rt, c=c,
                          neps=neps, eps=eps, max_evals=max_evals, vm=vm, chains=chains,
                          callback=callback, log=log, checkpoint=fc,
                          checkpoint_every=checkpoint_every, resume=resume)
    elif checkpoint is not None and not (hasattr(checkpoint, "load")
                                         and hasattr(checkpoint, "save")):
        raise TypeError(f"checkpoint must be a path or an object with load() and save(), got "
                        f"{checkpoint!r}")
    state = checkpoint.load() if checkpoint is not None else None
    if state is not None:
        try:
            _check_state(state, n=n, chains=chains, ns=int(ns), nt=int(nt), neps=int(neps),
                         lower=lower, upper=upper, x0=x0, vm=vm)
        except ck.Invalid as exc:
            raise ck.CheckpointError(f"{_where(checkpoint)}: the saved annealing state is "
                                     f"invalid: {exc}; delete the file or pass resume=False to "
                                     "start afresh") from None
    if state is not None and "result" in state:
        return _result_from(state["result"])
    rngs = [np.random.default_rng([int(seed), k]) for k in range(chains)]
    nfev = 0

    def evaluate(P):
        nonlocal nfev
        v = np.asarray(fbatch(P), float)
        nfev += len(P)
        return np.where(np.isfinite(v), v, -np.inf)

    if state is None:
        X = np.repeat(x0, -(-chains // x0.shape[0]), axis=0)[:chains].copy()
        VM = np.tile((upper - lower) / 4 if vm is None else np.asarray(vm, float), (chains, 1))
        history = []
        F = evaluate(X)
        best_i = int(np.argmax(F))
        xopt, fopt = X[best_i].copy(), float(F[best_i])
        history.append((nfev, fopt))
        Xopt, Fopt = X.copy(), F.copy()
        if T0 is None:
            # the heat-up takes at most a tenth of what the budget has left (none if < 2)
            nheat = int(min(2 * n, (max_evals - nfev) // 10))
            nheat = nheat if nheat >= 2 else 0
            P = np.repeat(X[:1], nheat, axis=0)
            r0 = np.random.default_rng([int(seed), 999])
            for k in range(nheat):
                h = k % n
                P[k, h] = np.clip(P[k, h] + (2 * r0.random() - 1) * VM[0, h], lower[h],
                                  upper[h])
            d = evaluate(P) if nheat else np.empty(0)
            d = d[np.isfinite(d)]
            T0 = float(np.std(d)) if d.size > 1 and np.std(d) > 0 else 1.0
        T = np.full(chains, float(T0))
        fstar = np.full((chains, neps), np.inf)
        fstar[:, 0] = F
        active = np.ones(chains, bool)
        nacp = np.zeros((chains, n))
        ntemp, it0, js0, h0 = 0, 0, 0, 0
    else:
        try:
            X, F, Xopt, Fopt, VM, T, fstar, nacp = (
                np.array(state[k], float) for k in ("X", "F", "Xopt", "Fopt", "VM", "T",
                                                   "fstar", "nacp"))
            active = np.array(state["active"], bool)
            xopt, fopt = np.array(state["xopt"], float), float(state["fopt"])
            ntemp, it0, js0, h0 = (int(v) for v in state["position"])
            nfev = int(state["nfev"])
            history = [(int(a), float(b)) for a, b in state["history"]]
            if X.shape != (chains, n) or len(state["rng"]) != chains:
                raise ValueError(f"state of {X.shape} points for ({chains}, {n})")
            for g, st in zip(rngs, state["rng"]):
                g.bit_generator.state = st
        except (KeyError, TypeError, ValueError, OverflowError) as exc:
            raise ck.CheckpointError(f"{_where(checkpoint)}: the saved annealing state is "
                                     f"unusable: {exc}") from None

    def snapshot(position):
        return {"X": X, "F": F, "Xopt": Xopt, "Fopt": Fopt, "xopt": xopt, "fopt": fopt,
                "VM": VM, "T": T, "fstar": fstar, "nacp": nacp, "active": active,
                "position": list(position), "nfev": nfev, "history": history,
                "rng": [g.bit_generator.state for g in rngs]}

    last_save = time.monotonic()
    message, converged, interrupted = "evaluation budget reached", False, False
    try:
        while active.any():
            # a resumed run re-enters the loops at the saved position (it0, js0, h0)
            for it in range(it0, nt):
                for js in range(js0, ns):
                    for h in range(h0, n):
                        idx = np.flatnonzero(active)
                        if nfev + idx.size > max_evals:
                            raise StopIteration
                        P = X[idx].copy()
                        for j, i in enumerate(idx):
                            v = P[j, h] + (2 * rngs[i].random() - 1) * VM[i, h]
                            if v < lower[h] or v > upper[h]:
                                v = lower[h] + (upper[h] - lower[h]) * rngs[i].random()
                            P[j, h] = v
                        fp = evaluate(P)
                        for j, i in enumerate(idx):
                            if fp[j] >= F[i]:
                                ok = True
                            else:
                                ok = rngs[i].random() < math.exp(
                                    max(-745.0, (fp[j] - F[i]) / T[i])) if np.isfinite(fp[j]) \
                                    else False
                            if ok:
                                X[i], F[i] = P[j], fp[j]
                                nacp[i, h] += 1
                                if F[i] > Fopt[i]:
                                    Xopt[i], Fopt[i] = X[i].copy(), F[i]
                        bi = int(np.argmax(Fopt))
                        if Fopt[bi] > fopt:
                            xopt, fopt = Xopt[bi].copy(), float(Fopt[bi])
                        history.append((nfev, fopt))
                        if checkpoint is not None and \
                                time.monotonic() - last_save >= checkpoint_every:
                            checkpoint.save(snapshot((ntemp, it, js, h + 1)))
                            last_save = time.monotonic()
                        if callback is not None and callback(nfev, fopt, xopt):
                            message = "stopped by callback"
                            raise StopIteration
                    h0 = 0
                js0 = 0
                # step-length adjustment (Corana et al. 1987, c = 2)
                r = nacp / ns
                up = r > 0.6
                dn = r < 0.4
                VM = np.where(up, VM * (1 + c * (r - 0.6) / 0.4), VM)
                VM = np.where(dn, VM / (1 + c * (0.4 - r) / 0.4), VM)
                VM = np.minimum(VM, upper - lower)
                nacp[:] = 0
            it0 = 0
            ntemp += 1
            if log:
                log(f"temperature {ntemp}: T = {T.min():.3g}, best {fopt:.6g}, nfev {nfev}")
            # termination test per chain (Goffe: NEPS consecutive temperatures within EPS)
            for i in np.flatnonzero(active):
                fstar[i, 0] = F[i]
                if Fopt[i] - fstar[i, 0] <= eps and np.all(np.abs(F[i] - fstar[i]) <= eps):
                    active[i] = False
                    continue
                T[i] *= rt
                fstar[i, 1:] = fstar[i, :-1].copy()
                X[i], F[i] = Xopt[i].copy(), Fopt[i]  # restart from the best point (Goffe)
            if not active.any():
                message, converged = "converged (NEPS temperatures within EPS)", True
    except StopIteration:
        pass
    except KeyboardInterrupt:
        message, interrupted = "interrupted (Ctrl-C): best point so far", True
    res = AnnealResult(x=xopt, f=fopt, nfev=nfev, message=message, converged=converged,
                       history=history, temperatures=ntemp, interrupted=interrupted)
    if checkpoint is not None and not interrupted and message != "stopped by callback":
        checkpoint.save({"result": _result_dict(res)})
    return res
