"""Benchmark: the gradient of the mean crank power (the CVODES adjoint, and forward
sensitivities, on the paper's path and on the default one) against one simulation, and
gradient-based optimization against simulated annealing at 90 rpm (free ring, 45 variables,
from the default excitation on the circular ring).  Prints medians; no assertions.

    python bench/bench_gradient.py [--repeat R] [--sa-evals N] [--grad-evals N] [--starts K]
                                   [--methods M1,M2,...] [--seed S] [--fd-study]

Part 1: side by side in one run, one thread, on the default design and on the paper's 90-rpm
ring: today's path (4 revolutions of both legs, forward sensitivities), the paper's path with
the adjoint, and the new one (the default path, the adjoint); each gradient's wall time, its
cost in simulations of the same path, and its speed-up over today's; then
``chainopt.gradient`` with the legs on two threads.

Part 2: simulated annealing (``method="sa"``, ``--sa-evals`` evaluations at the default
tolerance 1e-5), its best design re-simulated at rtol 1e-8 (the reference power P_SA: the best
of many evaluations at a looser tolerance is biased upwards); then each gradient-based method with
``--grad-evals`` evaluations (each simulates and differentiates, at ``GRADIENT_RTOL``), and for
every method the evaluations, simulation-equivalents and wall time until its best power first
reached 99.8 % of P_SA, or by how much it missed; every final design is re-simulated at 1e-8.

``--fd-study``: the difference steps of the reference in tests/test_sensitivity.py: central
differences at rtol 1e-10 with steps 3e-3, 1e-3, 3e-4 and 1e-4 of each variable's range against
the sensitivity gradient at 1e-9, for a few components (slow: ~100 simulations at 1e-10).
"""
import argparse
import math
import os
import statistics
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import chainopt  # noqa: E402
from chainopt import _core  # noqa: E402
from chainopt.design import DesignSpace  # noqa: E402
from chainopt.optimize import (DEFAULT_RTOL, GRADIENT_RTOL, NLOPT_GRADIENT,  # noqa: E402
                               gradient, optimize)

RPM = 90.0
TARGET = 0.998
REF_RTOL = 1e-8


def designs(space):
    x = space.circle_start()
    oval = x.copy()
    oval[40:] = [1.29, 1.0, 1.0, 1.0, 91.8]
    return {"default (circular)": x, "paper 90-rpm ring": oval}


def sim_power(rider, space, x, rtol):
    info, _ = _core.simulate(rider.core, space.ring_params(x), space.exc_vector(x), RPM,
                             rtol=rtol, atol=rtol, samples_per_cycle=0)
    return sum(info["mean_power"])


def timed(fn, repeat):
    walls = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls)


def _grad_core(rider, space, x, rt, method, path, threads=1):
    """One gradient by _core.simulate_grad on a path: 'paper' (4 revolutions, both legs) or
    'default' (the C defaults: steady revolutions, one leg where the symmetry holds)."""
    a, b, n1, n2, phi = space.ring5(x)
    kw = dict(cycles=4, one_leg=0) if path == "paper" else {}
    return _core.simulate_grad(rider.core, (a, b, n1, n2, math.radians(phi)),
                               space.exc_vector(x), RPM, rtol=rt, atol=rt,
                               perimeter=space.teeth * space.pitch, ring_grad=True,
                               threads=threads, method=method, **kw)


def part_timing(rider, space, repeat):
    print(f"1. one simulation vs one gradient evaluation (90 rpm, 45 variables), median of "
          f"{repeat}, one thread: today's path (4 revolutions of both legs, forward "
          f"sensitivities) beside the new one (the default path, the adjoint)")
    for name, x in designs(space).items():
        for rt in (DEFAULT_RTOL, GRADIENT_RTOL):
            cells = []
            for label, path, method in (("today: paper path, forward", "paper", "forward"),
                                        ("paper path, adjoint", "paper", "adjoint"),
                                        ("new: default path, adjoint", "default", "adjoint")):
                kw = dict(cycles=4, one_leg=0) if path == "paper" else {}
                sim = timed(lambda: _core.simulate(rider.core, space.ring_params(x),
                                                   space.exc_vector(x), RPM, rtol=rt, atol=rt,
                                                   samples_per_cycle=0, **kw), repeat)
                tg = timed(lambda: _grad_core(rider, space, x, rt, method, path), repeat)
                cells.append((label, sim, tg))
            today = cells[0][2]
            print(f"  {name:20s} rtol {rt:5.0e}: " + "; ".join(
                f"{label} {1e3 * tg:7.1f} ms = {tg / sim:4.1f} of its simulations "
                f"({today / tg:4.1f}x today)" for label, sim, tg in cells))
        tg2 = timed(lambda: gradient(rider, RPM, x, rtol=GRADIENT_RTOL, threads=2), repeat)
        print(f"  {name:20s} chainopt.gradient at rtol {GRADIENT_RTOL:g}, two threads: "
              f"{1e3 * tg2:7.1f} ms")
    print("  (central differences would cost 90 simulations, forward differences 45)")


def reach(r, target):
    """(nfev, ngrad, sim-equivalents, wall) when r.trace first reached target, or None."""
    tr = r.trace
    hit = np.flatnonzero(tr[:, 3] >= target)
    if hit.size == 0:
        return None
    nfev, ngrad, wall, _ = tr[hit[0]]
    cost = r.grad_cost if r.ngrad else 0.0
    return int(nfev), int(ngrad), (nfev - ngrad) + ngrad * cost, wall


def part_optimize(rider, space, args):
    print(f"\n2. 90 rpm, free ring: simulated annealing ({args.sa_evals} evaluations) vs "
          f"gradient-based methods ({args.grad_evals} evaluations each)")
    sa = optimize(rider, RPM, ring="free", method="sa", max_evals=args.sa_evals, seed=args.seed,
                  progress=False)
    p_sa = sim_power(rider, space, sa.x, REF_RTOL)
    target = TARGET * p_sa
    print(f"  sa: best {sa.objective_power:.2f} W at rtol {DEFAULT_RTOL:g}, {p_sa:.2f} W "
          f"re-simulated at {REF_RTOL:g} (= P_SA); {sa.nfev} evaluations, {sa.wall_time:.0f} s")
    own = reach(sa, TARGET * sa.objective_power)
    if own:
        print(f"      within 0.2 % of its own best after {own[0]} evaluations, {own[3]:.0f} s")
    rate = sa.nfev / sa.wall_time  # SA's evaluations per second (its chains on all cores)
    print(f"  target: {100 * TARGET:.1f} % of P_SA = {target:.2f} W; wall times below are also "
          f"given as SA evaluations at SA's rate in this run ({rate:.1f}/s)")
    rows = []
    for method in args.methods:
        r = optimize(rider, RPM, ring="free", method=method, max_evals=args.grad_evals,
                     seed=args.seed, progress=False, ms_options={"starts": args.starts})
        p_ref = sim_power(rider, space, r.x, REF_RTOL)
        hit = reach(r, target)
        if hit:
            how = (f"reached after {hit[0]} evaluations ({hit[1]} gradients, "
                   f"{hit[2]:.0f} simulation-equivalents at rtol {GRADIENT_RTOL:g}), "
                   f"{hit[3]:.0f} s = {hit[3] * rate:.0f} SA evaluations")
        else:
            how = f"missed by {100 * (1 - p_ref / target):.2f} %"
        rows.append((method, r, p_ref, how))
        print(f"  {method}: best {p_ref:.2f} W ({100 * (p_ref / p_sa - 1):+.2f} % vs P_SA); "
              f"{r.nfev} evaluations, {r.ngrad} gradients at {r.grad_cost:.1f} simulations "
              f"each = {r.sim_equivalents:.0f} simulation-equivalents, {r.wall_time:.0f} s; "
              f"target {how}; {r.message}")
    print(f"  for comparison sa: {sa.nfev} simulations, {sa.wall_time:.0f} s")
    return rows


def part_fd_study(rider, space):
    print("\n3. difference steps of the reference (rtol 1e-10) vs the sensitivity gradient "
          "(1e-9); error relative to the scaled gradient norm (tests/test_sensitivity.py)")
    w = space.upper - space.lower
    comps = (13, 21, 22, 40, 42, 44)
    for name, x in designs(space).items():
        _, g = gradient(rider, RPM, x, rtol=1e-9)
        nrm = np.linalg.norm(g * w)
        for step in (3e-3, 1e-3, 3e-4, 1e-4):
            X = []
            for k in comps:
                for o in (1, -1):
                    xx = x.copy()
                    xx[k] += o * step * w[k]
                    X.append(xx)
            X = np.array(X)
            p, st = _core.simulate_batch(rider.core, np.array([space.ring_params(v) for v in X]),
                                         np.array([space.exc_vector(v) for v in X]), RPM,
                                         threads=2, rtol=1e-10, atol=1e-10)
            d = (p[0::2] - p[1::2]) / (2 * step * w[list(comps)])
            e = np.abs(d - g[list(comps)]) * w[list(comps)] / nrm
            print(f"  {name:20s} step {step:6.0e}: worst {e.max():.1e} "
                  f"({space.names[comps[int(e.argmax())]]})")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--sa-evals", type=int, default=3000)
    ap.add_argument("--grad-evals", type=int, default=150)
    ap.add_argument("--starts", type=int, default=3, help="starts of multistart methods")
    ap.add_argument("--methods", default="LD_SLSQP,LD_MMA,LD_LBFGS,multistart:LD_SLSQP",
                    help="comma-separated gradient-based methods")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--fd-study", action="store_true")
    ap.add_argument("--skip-timing", action="store_true")
    args = ap.parse_args()
    args.methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    for m in args.methods:
        base = m.split(":")[-1].split("+")[-1]
        if base not in NLOPT_GRADIENT:
            ap.error(f"{m} is not a gradient-based method ({', '.join(NLOPT_GRADIENT)})")
    rider = chainopt.Rider.default()
    space = DesignSpace("free")
    print(f"chainopt gradient benchmark: {os.cpu_count()} CPUs; wall times depend on the load")
    if not args.skip_timing:
        part_timing(rider, space, args.repeat)
    part_optimize(rider, space, args)
    if args.fd_study:
        part_fd_study(rider, space)


if __name__ == "__main__":
    main()
