"""Benchmark: one pedaling simulation on the paper's path (4 revolutions, both legs) and on the
default path (steady revolutions, one leg where the symmetry holds), side by side in one run,
median of repeated runs.

    python bench/bench_simulate.py [--repeat N] [--cadence RPM ...] [--no-perf]

Prints a table of medians: wall time per simulation on each path and their ratio, CVODE steps,
RHS and Jacobian evaluations per integrated leg; the four combinations of the two levers (cycles,
legs) with their power difference from 6 revolutions at rtol 1e-9; the cost of one leg
right-hand-side evaluation timed in C; where the time of a default-path simulation goes (shares
by library and by function from ``perf record`` when ``perf`` is installed, otherwise the
model-evaluation count times the timed RHS); and the memory of a simulation (C heap while
integrating, recorded result, resident set over many).  No assertions: the figures are for the
record (see the project's closing notes).  Set OPENBLAS_NUM_THREADS=1 so numpy's BLAS threads do
not compete with the timing.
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
    """Where the time of one 90-rpm circular simulation goes, on each path: the model evaluations
    (right-hand sides, the Jacobian's two difference columns and its one evaluation with
    derivatives, each priced at one timed right-hand side) against the rest (CVODES' step
    control, Newton iterations and vector operations, the arrow linear solve, the Python call).
    The timed right-hand side runs hot in a loop, so the model's share in a simulation is a
    lower bound."""
    ring = chainopt.Chainring.circular()
    for label, kw in (("paper path", dict(cycles=4, legs="both")), ("default path", {})):
        walls = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            res = chainopt.simulate(rider, ring, exc, cadence_rpm=90.0, record=False,
                                    rtol=args.rtol, atol=args.rtol, **kw)
            walls.append(time.perf_counter() - t0)
        st = res.stats
        nev = sum(st["nrhs"]) + sum(st["nrhs_jac"]) + sum(st["njac"])
        wall = 1e3 * statistics.median(walls)
        model = nev * us * 1e-3
        print(f"where the time goes (90 rpm, circular, {label}): {wall:.1f} ms = {nev} model "
              f"evaluations x {us:.2f} us = {model:.1f} ms + {wall - model:.1f} ms outside the "
              f"model (CVODES, linear solve, call) over {sum(st['nsteps'])} steps")


_PERF_LOOP = """
import chainopt
rider, exc, ring = chainopt.Rider.default(), chainopt.Excitation.default(), \
    chainopt.Chainring.circular()
rider.core
for _ in range({n}):
    chainopt.simulate(rider, ring, exc, cadence_rpm=90.0, record=False, rtol={rtol}, atol={rtol})
"""


def perf_shares(args, n=150):
    """Shares of a default-path simulation's time by library and by function, from ``perf
    record`` of a child process running ``n`` of them (the child's start-up, about 1 s of Python
    imports against 5-10 s of simulations, is in the Python share).  Skipped when perf is not
    installed or not permitted."""
    import shutil
    import subprocess
    import sys
    import tempfile
    perf = shutil.which("perf")
    if args.no_perf or not perf:
        print("\nperf shares: skipped (" + ("--no-perf" if args.no_perf else "perf not found")
              + ")")
        return
    with tempfile.TemporaryDirectory() as tmp:
        data = os.path.join(tmp, "perf.data")
        code = _PERF_LOOP.format(n=n, rtol=args.rtol)
        rec = subprocess.run([perf, "record", "-q", "-o", data, "--", sys.executable, "-c", code],
                             capture_output=True, text=True)
        if rec.returncode != 0:
            print(f"\nperf shares: skipped (perf record failed: {rec.stderr.strip()[:120]})")
            return
        groups = {}
        for sort in ("dso", "symbol"):
            rep = subprocess.run([perf, "report", "-i", data, "--no-children", "--sort", sort,
                                  "--stdio"], capture_output=True, text=True)
            rows = []
            for line in rep.stdout.splitlines():
                parts = line.split()
                if len(parts) >= 2 and parts[0].endswith("%") and not line.startswith("#"):
                    name = parts[-1] if sort == "dso" else (parts[2] if len(parts) > 2 else "?")
                    rows.append((float(parts[0][:-1]), name))
            groups[sort] = rows
    lib = {"chainopt C": 0.0, "libm": 0.0, "CVODES/NVector": 0.0, "Python": 0.0, "other": 0.0}
    for pct, name in groups["dso"]:
        key = ("chainopt C" if "_core" in name else "libm" if name.startswith("libm") else
               "CVODES/NVector" if "sundials" in name else
               "Python" if "python" in name else "other")
        lib[key] += pct
    print(f"\nperf shares of {n} default-path simulations (90 rpm, circular) by library: "
          + ", ".join(f"{k} {v:.0f} %" for k, v in lib.items()))
    top = [f"{name} {pct:.1f} %" for pct, name in groups["symbol"][:10]]
    print("  top functions: " + "; ".join(top))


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
    ap.add_argument("--no-perf", action="store_true", help="skip the perf shares")
    args = ap.parse_args()
    rider = chainopt.Rider.default()
    exc = chainopt.Excitation.default()
    rider.core
    print(f"chainopt {chainopt.__version__}, SUNDIALS {chainopt.sundials_version()}, "
          f"rtol = atol = {args.rtol:g}, median of {args.repeat} runs, one thread")
    print("paper path = 4 revolutions, both legs; default = steady revolutions, one leg where "
          "the symmetry holds\n(revs/legs of the default path; steps, RHS and Jacobians per "
          "integrated leg, paper/default)")
    hdr = (f"{'case':34s} {'paper ms':>8s} {'default':>8s} {'ratio':>7s} {'revs':>6s} "
           f"{'steps':>11s} {'RHS':>11s} {'Jac':>8s} {'P (W) paper/default':>16s}")
    print(hdr)
    print("-" * len(hdr))
    paper, default = dict(cycles=4, legs="both"), dict()
    for rpm in args.cadence:
        for ring in (chainopt.Chainring.circular(), chainopt.paper_optimum(90)):
            for solver in ("arrow", "dense"):
                if solver == "dense" and rpm != 90.0:
                    continue
                row = []
                for kw in (paper, default):
                    walls, res = [], None
                    for _ in range(args.repeat if solver == "arrow" else max(3, args.repeat // 5)):
                        t0 = time.perf_counter()
                        res = chainopt.simulate(rider, ring, exc, cadence_rpm=rpm, record=False,
                                                rtol=args.rtol, atol=args.rtol,
                                                linear_solver=solver, **kw)
                        walls.append(time.perf_counter() - t0)
                    st = res.stats
                    legs = 2 if st["legs_integrated"] == 2 else 1
                    row.append((1e3 * statistics.median(walls), res.cycles, legs,
                                sum(st["nsteps"][:legs]) / legs,
                                sum(st["nrhs"][:legs]) / legs + sum(st["nrhs_jac"][:legs]) / legs,
                                sum(st["njac"][:legs]) / legs, res.mean_crank_power))
                name = f"{rpm:g} rpm {ring.name[:18]} {solver}"
                (w0, *_), (w1, c1, l1, s1, r1, j1, p1) = row
                print(f"{name:34s} {w0:8.1f} {w1:8.1f} {w0 / w1:6.2f}x {c1:4d}/{l1} "
                      f"{row[0][3]:6.0f}/{s1:4.0f} {row[0][4]:6.0f}/{r1:4.0f} "
                      f"{row[0][5]:4.0f}/{j1:3.0f} {row[0][6]:8.2f}/{p1:7.2f}")
    paths(rider, exc, args)
    us = 1e6 * rhs_cost(rider, chainopt.Chainring.circular(), exc, 90.0)
    print(f"\none leg right-hand side (15 actuators, timed in C): {us:.2f} us")
    split(rider, exc, us, args)
    perf_shares(args)
    for label, kw in (("paper path", dict(cycles=4, legs="both")), ("default path", {})):
        rec = chainopt.simulate(rider, chainopt.Chainring.circular(), exc, cadence_rpm=90, **kw)
        nbytes = sum(getattr(rec, f).nbytes for f in rec.__dataclass_fields__
                     if isinstance(getattr(rec, f), np.ndarray))
        print(f"recorded result, {label}, {rec.cycles} cycles x 100 samples: "
              f"{nbytes / 1e6:.2f} MB")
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
    for label, kw in (("paper path", dict(cycles=4, legs="both")), ("default path", {})):
        for solver in ("arrow", "dense"):
            st = chainopt.simulate(rider, chainopt.Chainring.circular(), exc, cadence_rpm=90,
                                   record=False, linear_solver=solver, **kw).stats
            ws = max(st["workspace_bytes"])
            print(f"  C heap while integrating, {label:12s} {solver:5s} solver: "
                  f"{ws / 1e3:6.1f} kB per leg + {st['crank_table_bytes'] / 1e3:.1f} kB crank "
                  f"table = {(ws + st['crank_table_bytes']) / 1e3:.1f} kB")
    rss0 = _rss_kb()
    for _ in range(n):
        chainopt.simulate(rider, chainopt.Chainring.circular(), exc, cadence_rpm=90, record=False)
    print(f"  resident set: {rss0 / 1e3:.1f} MB before, {_rss_kb() / 1e3:.1f} MB after {n} more "
          "simulations")


if __name__ == "__main__":
    main()
