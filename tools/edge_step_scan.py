"""Where the gradient stage of method "converge" goes from a run's best design, and what lies
between: one start's gradient stage (``chainopt.optimize._converge_local``, the study's
settings) from the best design of a saved model-sensitivity run, then the mean crank power along
the straight line from that design to where the stage ended, on the periodic check's path (both
legs, 10 revolutions), on the gradient stage's (one leg, 4 revolutions, or
``--gradient-cycles``) and on the default path (``chainopt.simulate``'s steady revolutions), all
at rtol 1e-7, with the initial foot angle offset the start retries used (docs/model.md) and the
foot angle's change over the last revolution (right / left leg).

    python tools/edge_step_scan.py tendon1-60rpm-ellipse [--checkpoints DIR] [--from-known]
    python tools/edge_step_scan.py passive-davy-90rpm-ellipse --gradient-cycles 8

Prints the stage's end and message, the length of the step in the unit box (and its largest
component), and the scan.  The figures of docs/model.md's start retries on the 1 % and rigid
tendons' 60-rpm ellipses come from it (with --from-known).
"""
import argparse
import json
import math
import os
import sys

import numpy as np

import chainopt
import chainopt.optimize  # noqa: F401  (the module, not the function chainopt.optimize)
from chainopt import model_study as M
from chainopt.design import DesignSpace
from chainopt.objective import Objective

O = sys.modules["chainopt.optimize"]
SCAN = (0.0, 0.01, 0.03, 0.1, 0.2, 0.4, 0.6, 0.8, 0.9, 1.0)


def power(rider, space, x, cad, **kw):
    exc, ring = space.decode(x)
    try:
        r = chainopt.simulate(rider, ring, exc, cadence_rpm=cad, record=False, mode="chainline",
                              rtol=1e-7, atol=1e-7, **kw)
    except chainopt.ChainoptError as e:
        return f"fails ({str(e)[:70]})"
    d = r.stats["drift_deg"]
    return (f"{r.mean_crank_power:.2f} W (start offset {r.stats['start_offset_deg'][0]:+.0f} deg, "
            f"foot angle's change over the last revolution {d[0]:+.2g} / {d[1]:+.2g} deg)")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", help="<alternative>-<rpm>rpm-<ring>, a saved run of the study")
    ap.add_argument("--checkpoints", default=os.path.join("docs", "model_sensitivity",
                                                          "checkpoints"))
    ap.add_argument("--from-known", action="store_true",
                    help="start from the run's first known point (checkpoints/known_points.json: "
                         "the best design of an earlier version of the run), not its best design")
    ap.add_argument("--gradient-cycles", type=int, default=None,
                    help="revolutions of the gradient stage's path (default: the optimizer's, "
                         "chainopt.optimize.gradient_cycles)")
    a = ap.parse_args()
    with open(os.path.join(a.checkpoints, a.run + ".json"), encoding="utf-8") as fh:
        run = json.load(fh)
    rider = M.alternative_rider(run["alternative"])
    cad, space = float(run["cadence_rpm"]), DesignSpace(run["ring"])
    # the stage recentres its points (DesignSpace.recenter: mu wrapped, the ring's phi turned
    # into [45, 135) deg with its axes exchanged); the saved design is put in the same encoding,
    # so that the step and the scan compare one ring with itself, not two encodings of it
    x0 = space.recenter(np.asarray(run["result"]["x"], float))
    start = f"best design {run['mean_crank_power_W']:.2f} W"
    if a.from_known:
        x0 = space.recenter(M.known_points(a.checkpoints)[a.run][0])
        start = "known point (its periodic check at t = 0 below)"
    cv = dict(O.CONVERGE, **run["settings"]["cv_options"])
    obj = Objective(rider, cad, space, threads=1, mode="chainline", cycles="steady")
    obj.rtol = obj.atol = cv["rtol"]
    obj.best, obj.reject_infeasible = (-math.inf, None), False
    ncyc = a.gradient_cycles or O.gradient_cycles(cad)
    obj.set_path(ncyc, one_leg=True)
    out = O._converge_local(obj, x0, 300, cv, [])
    obj.set_path("steady")
    if out is None:
        one = power(rider, space, x0, cad, cycles=ncyc, legs="auto")
        print(f"{a.run}: the gradient stage fails at its start, the {start}; simulated on "
              f"that path: {one}")
        return
    x1, v1, _, msg = out
    dz = (x1 - x0) / (space.upper - space.lower)
    print(f"{a.run}: {start}; the gradient stage ends at "
          f"{v1:.2f} W on its path ({msg}); step {np.linalg.norm(dz):.3f} in the unit box, "
          f"largest component {np.max(np.abs(dz)):.3f}")
    for t in SCAN:
        x = x0 + t * (x1 - x0)
        both = power(rider, space, x, cad, cycles=10, legs="both")
        one = power(rider, space, x, cad, cycles=ncyc, legs="auto")
        dflt = power(rider, space, x, cad)
        print(f"  t = {t:4.2f}: periodic check {both}; gradient path {one}; default path "
              f"{dflt}")


if __name__ == "__main__":
    main()
