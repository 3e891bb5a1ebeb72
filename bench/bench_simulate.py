"""Benchmark: one 4-cycle pedaling simulation (both legs), median of repeated runs, and the
paths with one leg and steady cycles beside it.

    python bench/bench_simulate.py [--repeat N] [--cadence RPM ...]

Prints a table of medians: wall time per simulation, CVODE steps and RHS evaluations per leg,
Jacobian evaluations, and the cost of one leg right-hand-side evaluation timed in C; then the
memory of a simulation (C heap while integrating, recorded result, resident set over many).  No
assertions: the figures are for the record (see the project's closing notes).  Set
OPENBLAS_NUM_THREADS=1 so numpy's BLAS threads do not compete with the timing.
"""
import argparse
import math
import os
import statistics
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import chainopt  # noqa: E402


def rhs_cost(rider, ring, exc, rpm):
    res = chainopt.simulate(rider, ring, exc, cadence_rpm=rpm, cycles=1, samples_per_cycle=8)
    m = rider.core
    na = m.nact
    times = []
    for k in range(0, 8, 2):
        y = np.zeros(m.ny)
        y[0] = res.pedal_angle[k, 0] - math.radians(rider.pelvis_tilt_deg)
        y[1] = 0.0
        y[2:2 + na] = res.activation[k, 0]
        y[2 + na:2 + 2 * na] = res.fiber_length[k, 0]
        times.append(m.rhs_time(res.crank_angle[k], res.crank_velocity[k], 0.0, k / 8,
                                exc.vector, y, 20000))
    return statistics.median(times)


def split(rider, exc, us, args):
    """Where the time of one 90-rpm circular simulation goes: the model evaluations (right-hand
    sides, the Jacobian's two difference columns and its one evaluation with derivatives, each
    priced at one timed right-hand side) against the rest (CVODES' step control, Newton
    iterations and vector operations, the arrow linear solve, the Python call)."""
    ring = chainopt.Chainring.circular()
    walls = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        res = chainopt.simulate(rider, ring, exc, cadence_rpm=90.0, record=False,
                                rtol=args.rtol, atol=args.rtol)
        walls.append(time.perf_counter() - t0)
    st = res.stats
    nev = sum(st["nrhs"]) + sum(st["nrhs_jac"]) + sum(st["njac"])
    wall = 1e3 * statistics.median(walls)
    model = nev * us * 1e-3
    print(f"where the time goes (90 rpm, circular, both legs): {wall:.1f} ms = {nev} model "
          f"evaluations x {us:.2f} us = {model:.1f} ms + {wall - model:.1f} ms outside the model "
          f"(CVODES, linear solve, call) over {sum(st['nsteps'])} steps")


def paths(rider, exc, args):
    """Today's path (the paper's 4 revolutions, both legs) beside the new options, side by side
    in one run: one leg where the symmetry holds (legs='auto'), steady cycles (cycles='steady'),
    both; median wall time and the power's relative difference from 6 revolutions at rtol 1e-9."""
    print("\npaths (median wall ms | revolutions | difference from 6 revolutions at rtol 1e-9):")
    variants = (("4 cycles, both legs", dict(cycles=4, legs="both")),
                ("4 cycles, one leg", dict(cycles=4, legs="auto")),
                ("steady, both legs", dict(cycles="steady", legs="both")),
                ("steady, one leg", dict(cycles="steady", legs="auto")))
    for rpm in args.cadence:
        for ring in (chainopt.Chainring.circular(), chainopt.paper_optimum(90)):
            ref = chainopt.simulate(rider, ring, exc, cadence_rpm=rpm, cycles=6, rtol=1e-9,
                                    atol=1e-9, record=False).mean_crank_power
            cells = []
            for label, kw in variants:
                walls = []
                for _ in range(args.repeat):
                    t0 = time.perf_counter()
                    res = chainopt.simulate(rider, ring, exc, cadence_rpm=rpm, record=False,
                                            rtol=args.rtol, atol=args.rtol, **kw)
                    walls.append(time.perf_counter() - t0)
                cells.append(f"{label}: {1e3 * statistics.median(walls):6.1f} | {res.cycles} | "
                             f"{res.mean_crank_power / ref - 1:+.1e}")
            print(f"  {rpm:g} rpm {ring.name[:10]:10s}  " + ";  ".join(cells))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--cadence", type=float, nargs="+", default=[60.0, 90.0, 120.0])
    ap.add_argument("--rtol", type=float, default=1e-5)
    args = ap.parse_args()
    rider = chainopt.Rider.default()
    exc = chainopt.Excitation.default()
    rider.core
    print(f"chainopt {chainopt.__version__}, SUNDIALS {chainopt.sundials_version()}, "
          f"rtol = atol = {args.rtol:g}, median of {args.repeat} runs, one thread")
    hdr = (f"{'case':34s} {'wall ms':>8s} {'steps/leg':>10s} {'RHS/leg':>8s} {'Jac/leg':>8s} "
           f"{'P (W)':>8s}")
    print(hdr)
    print("-" * len(hdr))
    for rpm in args.cadence:
        for ring in (chainopt.Chainring.circular(), chainopt.paper_optimum(90)):
            for solver in ("arrow", "dense"):
                if solver == "dense" and rpm != 90.0:
                    continue
                walls, res = [], None
                for _ in range(args.repeat if solver == "arrow" else max(3, args.repeat // 5)):
                    t0 = time.perf_counter()
                    res = chainopt.simulate(rider, ring, exc, cadence_rpm=rpm, record=False,
                                            rtol=args.rtol, atol=args.rtol, linear_solver=solver)
                    walls.append(time.perf_counter() - t0)
                st = res.stats
                name = f"{rpm:g} rpm {ring.name[:18]} {solver}"
                print(f"{name:34s} {1e3 * statistics.median(walls):8.1f} "
                      f"{statistics.mean(st['nsteps']):10.0f} "
                      f"{statistics.mean(st['nrhs']) + statistics.mean(st['nrhs_jac']):8.0f} "
                      f"{statistics.mean(st['njac']):8.0f} {res.mean_crank_power:8.1f}")
    paths(rider, exc, args)
    us = 1e6 * rhs_cost(rider, chainopt.Chainring.circular(), exc, 90.0)
    print(f"\none leg right-hand side (15 actuators, timed in C): {us:.2f} us")
    split(rider, exc, us, args)
    rec = chainopt.simulate(rider, chainopt.Chainring.circular(), exc, cadence_rpm=90)
    nbytes = sum(getattr(rec, f).nbytes for f in rec.__dataclass_fields__
                 if isinstance(getattr(rec, f), np.ndarray))
    print(f"recorded result, 4 cycles x 100 samples: {nbytes / 1e6:.2f} MB")
    memory(rider, exc)


def _rss_kb():
    with open("/proc/self/status") as fh:  # Linux: the current resident set
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return -1


def memory(rider, exc, n=300):
    """Memory per simulation: the C heap an integration holds (CVODE's own workspace count plus
    chainopt's allocations, per leg, and the crank table; the legs run one after the other),
    and the resident set before and after n further simulations (a leak would grow it)."""
    print("\nmemory per simulation (90 rpm, circular ring):")
    for solver in ("arrow", "dense"):
        st = chainopt.simulate(rider, chainopt.Chainring.circular(), exc, cadence_rpm=90,
                               record=False, linear_solver=solver).stats
        ws = max(st["workspace_bytes"])
        print(f"  C heap while integrating, {solver:5s} solver: {ws / 1e3:6.1f} kB per leg + "
              f"{st['crank_table_bytes'] / 1e3:.1f} kB crank table = "
              f"{(ws + st['crank_table_bytes']) / 1e3:.1f} kB")
    rss0 = _rss_kb()
    for _ in range(n):
        chainopt.simulate(rider, chainopt.Chainring.circular(), exc, cadence_rpm=90, record=False)
    print(f"  resident set: {rss0 / 1e3:.1f} MB before, {_rss_kb() / 1e3:.1f} MB after {n} more "
          "simulations")


if __name__ == "__main__":
    main()
