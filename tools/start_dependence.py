"""Whether a saved model-sensitivity run's best design has one pedaling cycle: both legs
simulated for 10 revolutions (the periodic check's path, rtol 1e-7) from the rider's initial
foot angle and from offsets of it (the start retries' -10, +10, -20 and +20 deg, docs/model.md),
each giving the mean crank power of the 10th revolution and each foot angle's change over it
(right / left leg, deg), or the failure.  A settled periodic motion gives the same power from
every start that reaches it and changes of about 1e-4 deg; a motion still settling, or leaving
its orbit, does not.

    python tools/start_dependence.py passive-davy-90rpm-free [--checkpoints DIR]

The figures of the README's paragraph on Davy & Audu's free ring come from it.
"""
import argparse
import json
import os
import warnings

import numpy as np

import chainopt
from chainopt import model_study as M
from chainopt.design import DesignSpace

OFFSETS_DEG = (0.0, -10.0, 10.0, -20.0, 20.0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", help="a run's file name without .json, e.g. passive-davy-90rpm-free")
    ap.add_argument("--checkpoints", default=os.path.join("docs", "model_sensitivity",
                                                          "checkpoints"))
    ap.add_argument("--revolutions", type=int, default=10)
    a = ap.parse_args(argv)
    with open(os.path.join(a.checkpoints, a.run + ".json"), encoding="utf-8") as fh:
        run = json.load(fh)
    rider = M.alternative_rider(run["alternative"])
    space = DesignSpace(run["ring"])
    exc, ring = space.decode(np.asarray(run["result"]["x"], float))
    cad = float(run["cadence_rpm"])
    print(f"{a.run}: saved {run['mean_crank_power_W']:.2f} W; {a.revolutions} revolutions of "
          "both legs at rtol 1e-7")
    for off in OFFSETS_DEG:
        r2 = rider.with_(pedal_angle0_deg=rider.pedal_angle0_deg + off)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                res = chainopt.simulate(r2, ring, exc, cad, cycles=a.revolutions, legs="both",
                                        rtol=1e-7, atol=1e-7, record=False)
            d = res.stats["drift_deg"]
            print(f"  initial foot angle {r2.pedal_angle0_deg:+.0f} deg: "
                  f"{res.mean_crank_power:.2f} W, foot angle changes {d[0]:+.2e} / {d[1]:+.2e} "
                  "deg")
        except chainopt.ChainoptError as e:
            print(f"  initial foot angle {r2.pedal_angle0_deg:+.0f} deg: fails: "
                  f"{str(e).split('; CVode')[0][:160]}")


if __name__ == "__main__":
    main()
