"""Benchmark: a full quick optimization, as ``chainopt optimize --quick`` runs it.

    python bench/bench_optimize.py [--repeat 3] [--budget 400] [--cadence 90] [--threads 2]

One quick study at one cadence (:func:`chainopt.study.optimal_ring`: the excitation on the
circular ring, then a circular arm and a free-ring arm from it, ``--budget`` evaluations each,
simulated annealing with its chains evaluated in one batch call on ``--threads`` C threads),
repeated with the same seed: median wall time of the whole study and of each optimization,
evaluations per second, and the powers (identical in every repeat: the seed fixes the run).
No assertions; run on an idle machine.

    python bench/bench_optimize.py --certificate [--ring circular ellipse free] [--budget 3000]

The time to a certificate: :func:`chainopt.optimize` with the default method ("converge":
starts at full effort and perturbations of it, more until 3 agree, each converged by gradient
steps) at ``--cadence`` on each ring kind, once: wall
time, evaluations and gradients, the certificate (projected gradient, last restart's gain,
starts within 0.1 % of the best) and every start's power.
"""
import argparse
import os
import statistics
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import chainopt  # noqa: E402
import chainopt.study  # noqa: E402
from chainopt.study import optimal_ring  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--budget", type=int, default=400)
    ap.add_argument("--cadence", type=float, default=90.0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--method", default="sa")
    ap.add_argument("--certificate", action="store_true",
                    help="time the default method to its certificate instead")
    ap.add_argument("--ring", nargs="+", default=["circular", "ellipse"])
    args = ap.parse_args()
    if args.certificate:
        return certificate(args)
    rider = chainopt.Rider.default()
    print(f"chainopt {chainopt.__version__}: quick study at {args.cadence:g} rpm, {args.method}, "
          f"{args.budget} evaluations per optimization, {args.threads} threads, median of "
          f"{args.repeat}")
    walls, arms, powers = [], {"circular_first": [], "circular": [], "free": []}, set()
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        st = optimal_ring(rider, args.cadence, method=args.method, max_evals=args.budget, seed=0,
                          progress=False, threads=args.threads)
        walls.append(time.perf_counter() - t0)
        for k in arms:
            arms[k].append(getattr(st, k).wall_time)
        powers.add((round(st.circular.mean_crank_power, 9), round(st.free.mean_crank_power, 9)))
    nfev = st.circular_first.nfev + st.circular.nfev + st.free.nfev
    w = statistics.median(walls)
    print(f"{'optimization':16s} {'evals':>6s} {'wall s':>8s} {'evals/s':>8s} {'W':>8s}")
    for k in arms:
        r = getattr(st, k)
        t = statistics.median(arms[k])
        print(f"{k:16s} {r.nfev:6d} {t:8.1f} {r.nfev / t:8.1f} {r.mean_crank_power:8.1f}")
    print(f"{'whole study':16s} {nfev:6d} {w:8.1f} {nfev / w:8.1f}   gain {st.gain_percent:+.2f} %"
          f" (ratio {st.free.ring.ratio:.3f})")
    print(f"repeats identical: {len(powers) == 1}")


def certificate(args):
    rider = chainopt.Rider.default()
    budget = args.budget if args.budget != 400 else chainopt.study.REPRODUCE_BUDGET
    print(f"chainopt {chainopt.__version__}: time to a certificate at {args.cadence:g} rpm, "
          f"method converge, {budget} evaluations, {args.threads} threads")
    print(f"{'ring':9s} {'wall s':>7s} {'evals':>6s} {'grads':>6s} {'W':>8s} {'proj.grad':>9s} "
          f"{'last gain':>9s} {'agree':>6s} {'conv':>5s}  starts [W]")
    for ring in args.ring:
        t0 = time.perf_counter()
        r = chainopt.optimize(rider, args.cadence, ring=ring, max_evals=budget, seed=0,
                              progress=False, threads=args.threads)
        w = time.perf_counter() - t0
        c = r.certificate
        starts = ", ".join(f"{e.mean_crank_power:.2f}" for e in r.starts)
        print(f"{ring:9s} {w:7.1f} {r.nfev:6d} {r.ngrad:6d} {r.mean_crank_power:8.2f} "
              f"{c.projected_gradient:9.2e} {c.last_gain:9.1e} {c.starts_agreeing}/{c.starts:<4} "
              f"{str(c.converged):>5s}  {starts}")


if __name__ == "__main__":
    main()
