"""How far the default integration path (steady revolutions, one leg where the symmetry holds)
is from the paper's path (4 revolutions, both legs).

For each design the reference is the paper's path at rtol = atol = 1e-9.  Against it:

- ``structural``: the default path at rtol 1e-9, so that only the path differs (the cycle count
  and the one-leg symmetry), not the integration error;
- ``default``: the default path at the default tolerance (what users and optimizers get);
- ``paper@rtol``: the paper's path at the same default tolerance, for comparison.

The default path integrates one leg only where its power settled within the steady-cycle cap
(otherwise both, as the paper's path does); the table says for how many designs it did.

Design sets, at 60, 90 and 120 rpm:

- ``bench``: the six cases of ``bench/bench_tolerance.py`` (circular and Rankin & Neptune rings,
  default excitation);
- ``near``: the default excitation and a circle, each design variable moved uniformly by up to
  +-10 % of its range (clipped to the bounds) -- designs an optimizer visits;
- ``box``: uniform in the free-ring design box, kept when the reference simulates (about a third
  of the box does; the others fail for reach or stiffness) -- the hard cases.

Prints, per set and cadence, the median and largest relative difference of mean crank power for
each comparison, the revolutions the default path used, how many designs the default path
integrated with one leg, and the energy residuals; ``--json`` writes every design's figures.

    python tools/path_accuracy.py [--n 50] [--seed 3] [--threads 2] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import chainopt
from chainopt import _core
from chainopt.design import DesignSpace
from chainopt.simulate import STEADY_CYCLES

CADENCES = (60.0, 90.0, 120.0)
REF_TOL = 1e-9


STEADY = list(STEADY_CYCLES)


def _batch(rider, rings, excs, rpm, threads, tol, path):
    """(power, status, residual) of every design on ``path``: 'paper' (4 revolutions, both legs)
    or 'default' (the C core's defaults, with ``STEADY`` as the steady-cycle settings)."""
    kw = (dict(cycles=4, one_leg=0) if path == "paper"
          else dict(cycles=0, steady=tuple(STEADY), one_leg=1))
    p, st, res = _core.simulate_batch(rider.core, rings, excs, rpm, threads=threads, rtol=tol,
                                      atol=tol, residual=True, **kw)
    return np.asarray(p), np.asarray(st), np.asarray(res)


def _designs(kind, rpm, n, rng, space, rider, threads):
    if kind == "bench":
        exc = chainopt.Excitation.default()
        rings = [chainopt.Chainring.circular(), chainopt.paper_optimum(90)]
        X = np.array([space.encode(exc, r) for r in rings])
        return X
    if kind == "near":
        x0 = space.circle_start(chainopt.Excitation.default())
        width = space.upper - space.lower
        X = x0 + rng.uniform(-0.1, 0.1, (n, space.n)) * width
        return np.clip(X, space.lower, space.upper)
    # box: draw until n designs simulate at the reference tolerance (or 8n draws)
    kept = []
    for _ in range(8):
        X = rng.uniform(space.lower, space.upper, (2 * n, space.n))
        rings = np.array([space.ring_params(x) for x in X])
        excs = np.array([space.exc_vector(x) for x in X])
        _, st, _ = _batch(rider, rings, excs, rpm, threads, 1e-6, "paper")
        kept.extend(X[st == 0])
        if len(kept) >= n:
            break
    return np.array(kept[:n])


def scan(n, seed, threads, kinds=("bench", "near", "box"), cadences=CADENCES):
    rider = chainopt.Rider.default()
    space = DesignSpace("free")
    rng = np.random.default_rng(seed)
    default_tol = 1e-5  # chainopt.simulate's rtol = atol
    out = []
    for kind in kinds:
        for rpm in cadences:
            t0 = time.perf_counter()
            X = _designs(kind, rpm, n, rng, space, rider, threads)
            rings = np.array([space.ring_params(x) for x in X])
            excs = np.array([space.exc_vector(x) for x in X])
            ref, sref, _ = _batch(rider, rings, excs, rpm, threads, REF_TOL, "paper")
            st9, sst9, _ = _batch(rider, rings, excs, rpm, threads, REF_TOL, "default")
            new, snew, rnew = _batch(rider, rings, excs, rpm, threads, default_tol, "default")
            old, sold, rold = _batch(rider, rings, excs, rpm, threads, default_tol, "paper")
            # revolutions and legs of the default path, design by design (the batch does not
            # report them)
            revs, legs = [], []
            for r, e, ok in zip(rings, excs, sref == 0):
                if not ok:
                    revs.append(0)
                    legs.append(0)
                    continue
                try:
                    info, _ = _core.simulate(rider.core, r, e, rpm, cycles=0,
                                             steady=tuple(STEADY), one_leg=1, rtol=default_tol,
                                             atol=default_tol, samples_per_cycle=0)
                    revs.append(int(info["cycles"][0]))
                    legs.append(int(info["legs_integrated"]))
                except chainopt.ChainoptError:
                    revs.append(-1)
                    legs.append(0)
            for i in range(len(X)):
                if sref[i] != 0:
                    continue
                row = {"set": kind, "rpm": rpm, "x": X[i].tolist(), "ref": float(ref[i]),
                       "revolutions": revs[i], "legs_integrated": legs[i]}
                for name, p, s in (("structural", st9, sst9), ("default", new, snew),
                                   ("paper@rtol", old, sold)):
                    row[name] = float(p[i] / ref[i] - 1.0) if s[i] == 0 else None
                row["residual_default"] = float(rnew[i]) if snew[i] == 0 else None
                row["residual_paper"] = float(rold[i]) if sold[i] == 0 else None
                out.append(row)
            print(f"  {kind} {rpm:g} rpm: {int(np.sum(sref == 0))} designs "
                  f"({time.perf_counter() - t0:.0f} s)", flush=True)
    return out


def report(rows) -> None:
    print(f"{'set':6s} {'rpm':>4s} {'n':>3s}  {'structural (1e-9)':>22s}  "
          f"{'default (1e-5)':>22s}  {'paper path (1e-5)':>22s}  revolutions  one leg  "
          f"residual max")
    keys = sorted({(r["set"], r["rpm"]) for r in rows}, key=lambda k: (
        ("bench", "near", "box").index(k[0]), k[1]))
    for kind, rpm in keys:
        sel = [r for r in rows if r["set"] == kind and r["rpm"] == rpm]
        cells = []
        for name in ("structural", "default", "paper@rtol"):
            v = np.abs([r[name] for r in sel if r[name] is not None])
            nf = sum(r[name] is None for r in sel)
            cells.append(f"med {np.median(v):.1e} max {np.max(v):.1e}"
                         + (f" ({nf} failed)" if nf else "") if v.size else "none")
        revs = [r["revolutions"] for r in sel if r["revolutions"] > 0]
        one = sum(r["legs_integrated"] == 1 for r in sel)
        res = [r["residual_default"] for r in sel if r["residual_default"] is not None]
        print(f"{kind:6s} {rpm:4.0f} {len(sel):3d}  {cells[0]:>22s}  {cells[1]:>22s}  "
              f"{cells[2]:>22s}  {min(revs)}-{max(revs)} (med {np.median(revs):.0f})  "
              f"{one:3d}/{len(sel)}  {max(res):.1e}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=50, help="designs per set and cadence (near, box)")
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--sets", default="bench,near,box")
    ap.add_argument("--steady-tol", type=float, default=STEADY_CYCLES[2],
                    help="the default path's steady-cycle tolerance (chainopt.STEADY_CYCLES)")
    ap.add_argument("--json", help="write every design's figures here")
    args = ap.parse_args()
    STEADY[2] = args.steady_tol
    rows = scan(args.n, args.seed, args.threads, kinds=tuple(args.sets.split(",")))
    report(rows)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"steady": STEADY, "reference_rtol": REF_TOL,
                       "chainopt": chainopt.__version__, "rows": rows}, fh, indent=1)


if __name__ == "__main__":
    main()
