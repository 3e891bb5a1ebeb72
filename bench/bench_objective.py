"""Benchmark: evaluations per second of the optimization objective (mean crank power of a
4-cycle simulation at 90 rpm), one thread and two, through the batch call that runs the points
on several threads in C.  Prints medians; no assertions.

    python bench/bench_objective.py [--points N] [--repeat R]
"""
import argparse
import os
import statistics
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import chainopt  # noqa: E402
from chainopt.design import DesignSpace  # noqa: E402
from chainopt.optimize import Objective  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=16)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    rider = chainopt.Rider.default()
    space = DesignSpace("free")
    rng = np.random.default_rng(0)
    x0 = space.circle_start()
    X = np.array([np.clip(x0 + 0.05 * (space.upper - space.lower) * rng.standard_normal(space.n),
                          space.lower, space.upper) for _ in range(args.points)])
    obj_rtol = Objective(rider, 90.0, space).rtol
    print(f"objective: 4-cycle simulation at 90 rpm, rtol = atol = {obj_rtol:g} (the optimizer's "
          f"default), {args.points} random points near the default design, median of "
          f"{args.repeat}")
    sets = {"random points": X, "the default design repeated": np.array([x0] * args.points)}
    for label, pts in sets.items():
        rates = {}
        print(f" {label}:")
        for threads in (1, 2):
            obj = Objective(rider, 90.0, space, threads=threads)
            walls = []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                p = obj.batch(pts)
                walls.append(time.perf_counter() - t0)
            rates[threads] = args.points / statistics.median(walls)
            print(f"  {threads} thread(s): {rates[threads]:6.2f} evaluations/s "
                  f"({1e3 * statistics.median(walls) / args.points:.1f} ms each), failed "
                  f"{int(np.sum(~np.isfinite(p)))}")
        print(f"  speed-up with 2 threads: {rates[2] / rates[1]:.2f}x")
    # the points' own costs: a batch ends when its slowest thread does
    one = Objective(rider, 90.0, space, threads=1)
    cost = []
    for x in X:
        t0 = time.perf_counter()
        one.batch(x[None, :])
        cost.append(1e3 * (time.perf_counter() - t0))
    print(f" cost of the random points alone: {min(cost):.0f}-{max(cost):.0f} ms (median "
          f"{statistics.median(cost):.0f}): the threads of a batch of {args.points} wait for "
          "its last, slowest points")

if __name__ == "__main__":
    main()
