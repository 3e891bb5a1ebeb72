"""An independent check of a study's optima: LD_SLSQP from each committed optimum, a further
``--evals`` evaluations (default 40) at rtol ``--rtol`` (default 1e-7), and the end point
re-simulated at ``--verify-rtol`` (default 1e-8) against the optimum re-simulated there too.
A converged optimum gains less than 0.05 %.

    python tools/polish_check.py [docs/reproduce/results.json] [--evals 40] [--arms circular ...]

Prints, per cadence and arm, the optimum's power and the polished point's (both at the
verification tolerance), the gain and the ring's move.  No assertions.
"""
import argparse
import json
import os
import sys

import numpy as np

import chainopt
from chainopt.design import DesignSpace
from chainopt.objective import Objective


def power(rider, cad, space, x, rtol, cycles):
    obj = Objective(rider, cad, space, rtol=rtol, atol=rtol)
    obj.set_path(cycles, one_leg=True)
    return obj(x)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", nargs="?", default=os.path.join("docs", "reproduce",
                                                               "results.json"))
    ap.add_argument("--evals", type=int, default=40)
    ap.add_argument("--rtol", type=float, default=1e-7)
    ap.add_argument("--verify-rtol", type=float, default=1e-8)
    ap.add_argument("--arms", nargs="+", default=["circular", "ellipse", "free"])
    args = ap.parse_args()
    with open(args.results, encoding="utf-8") as fh:
        res = json.load(fh)
    rider = chainopt.Rider.default()
    from chainopt.optimize import gradient_cycles

    print(f"chainopt {chainopt.__version__}: LD_SLSQP, {args.evals} evaluations at rtol "
          f"{args.rtol:g} from each optimum of {args.results}; powers at rtol "
          f"{args.verify_rtol:g}")
    print(f"{'rpm':>5s} {'arm':9s} {'optimum W':>11s} {'polished W':>11s} {'gain %':>8s} "
          f"{'ratio':>13s} {'major axis deg':>15s}")
    worst = 0.0
    for cad_s, st in sorted(res["cadences"].items(), key=lambda kv: float(kv[0])):
        cad = float(cad_s)
        cyc = gradient_cycles(cad)
        for arm in args.arms:
            a = st.get(arm)
            if not a:
                continue
            space = DesignSpace(arm)
            x = np.asarray(a["x"], float)
            p0 = power(rider, cad, space, x, args.verify_rtol, cyc)
            r = chainopt.optimize(rider, cad, ring=arm, method="LD_SLSQP", x0=x,
                                  max_evals=args.evals, rtol=args.rtol, progress=False)
            p1 = power(rider, cad, space, r.x, args.verify_rtol, cyc)
            g = 100.0 * (p1 / p0 - 1.0)
            worst = max(worst, g)
            ring0 = space.decode(x)[1]
            ring1 = r.ring
            rr = "-" if ring0.is_circular else f"{ring0.ratio:.3f}->{ring1.ratio:.3f}"
            oo = ("-" if ring0.is_circular else
                  f"{ring0.orientation_deg:.1f}->{ring1.orientation_deg:.1f}")
            print(f"{cad:5.0f} {arm:9s} {p0:11.3f} {p1:11.3f} {g:+8.4f} {rr:>13s} {oo:>15s}",
                  flush=True)
    print(f"largest gain: {worst:+.4f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
