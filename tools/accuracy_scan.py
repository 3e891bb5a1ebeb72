"""How well the energy residual of a simulation flags an inaccurate mean crank power.

Random designs uniform in the free-ring design box (seeded) at 60, 90 and 120 rpm are simulated
at the optimizers' default tolerance (rtol = atol = 1e-5) and again at 1e-8; for every design
both simulate, the relative power error |P(1e-5) / P(1e-8) - 1| is set against the relative
energy residual of the 1e-5 run (chainopt.SimResult.energy_residual).  Prints, per cadence, the
feasible count, how many have a power error above 1e-3, and for candidate residual thresholds
how many of those the threshold flags and how many accurate designs it flags too.

    python tools/accuracy_scan.py [--n 200] [--seed 1] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import chainopt
from chainopt import _core
from chainopt.design import DesignSpace


def scan(n: int, seed: int, cadences=(60.0, 90.0, 120.0), loose=1e-5, tight=1e-8):
    rider = chainopt.Rider.default()
    space = DesignSpace("free")
    rng = np.random.default_rng(seed)
    out = {}
    for rpm in cadences:
        X = rng.uniform(space.lower, space.upper, (n, space.n))
        rings = np.array([space.ring_params(x) for x in X])
        excs = np.array([space.exc_vector(x) for x in X])
        p, st, res = _core.simulate_batch(rider.core, rings, excs, rpm, threads=1, rtol=loose,
                                          atol=loose, residual=True)
        ok = np.flatnonzero(st == 0)
        pt, stt, rest = _core.simulate_batch(rider.core, rings[ok], excs[ok], rpm, threads=1,
                                             rtol=tight, atol=tight, residual=True)
        good = stt == 0
        err = np.abs(p[ok][good] / pt[good] - 1.0)
        out[rpm] = {"n": n, "feasible": int(ok.size), "both": int(good.sum()),
                    "error": err.tolist(), "residual": res[ok][good].tolist(),
                    "residual_tight": rest[good].tolist()}
    return out


def report(out) -> None:
    for rpm, d in out.items():
        err, res = np.array(d["error"]), np.array(d["residual"])
        bad = err > 1e-3
        print(f"{rpm:g} rpm: {d['feasible']}/{d['n']} feasible, {d['both']} also at 1e-8; "
              f"power error > 1e-3: {bad.sum()}; residual median {np.median(res):.2e}, "
              f"max {res.max():.2e}; error median {np.median(err):.2e}, max {err.max():.2e}; "
              f"residual at 1e-8 max {np.max(d['residual_tight']):.2e}")
        for thr in (1e-4, 3e-4, 1e-3, 3e-3, 1e-2):
            flag = res > thr
            print(f"   residual > {thr:.0e}: flags {flag.sum():3d} designs, {np.sum(flag & bad)} "
                  f"of the {bad.sum()} inaccurate; inaccurate not flagged: "
                  f"{np.sum(~flag & bad)} (worst error {err[~flag].max() if (~flag).any() else 0:.2e})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json")
    a = ap.parse_args()
    t = time.perf_counter()
    out = scan(a.n, a.seed)
    report(out)
    print(f"wall time {time.perf_counter() - t:.0f} s")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({str(k): v for k, v in out.items()}, fh)


if __name__ == "__main__":
    main()
