"""Regenerate tests/data/golden.json: the reference numbers the test suite keeps, each with the
error measured for the setting a test runs at, so that tests compare with a tolerance of at
least ten times that error (never with one machine's bits).

Every reference is an integration at rtol = atol = 1e-10 on the paper's path (4 revolutions,
both legs); every error is this machine's |value(setting) / reference - 1| (or the stated norm)
for the default path at that setting, so that it includes the difference of the paths.  Run after a change of the model or of
the integration, commit the file, and say in the commit what moved:

    python tools/make_golden.py            # writes tests/data/golden.json
    python tools/make_golden.py --check    # compares with the committed file, writes nothing
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import numpy as np

import chainopt
from chainopt import Chainring, Excitation, paper_optimum
from chainopt.design import DesignSpace

REF_RTOL = 1e-10
OUT = os.path.join(os.path.dirname(__file__), os.pardir, "tests", "data", "golden.json")

#: mean crank power of the default excitation [W]: name -> (ring, cadence_rpm)
POWER_CASES = {
    "circular_90": (lambda: Chainring.circular(), 90.0),
    "paper90_90": (lambda: paper_optimum(90), 90.0),
    "circular_60": (lambda: Chainring.circular(), 60.0),
    "paper60_120": (lambda: paper_optimum(60), 120.0),
}
POWER_RTOLS = (1e-5, 1e-8)
#: energy balance at the default tolerance (tests/test_rider_sim.py::test_energy_balance)
ENERGY_CASES = {f"{ring}_{rpm}": (ring, rpm) for ring in ("circle", "oval") for rpm in (60, 120)}


def _ring(name):
    return Chainring.circular() if name == "circle" else paper_optimum(60)


def power(rider, ring, rpm, tol, paper=False):
    """The simulation a test runs: the default path, or the paper's (4 revolutions, both legs),
    on which every reference is computed."""
    path = dict(cycles=4, legs="both") if paper else {}
    return chainopt.simulate(rider, ring, Excitation.default(), cadence_rpm=rpm, rtol=tol,
                             atol=tol, record=False, **path)


def build() -> dict:
    rider = chainopt.Rider.default()
    out = {"about": "reference numbers of the test suite; regenerate with "
                    "tools/make_golden.py (see its docstring)",
           "reference_rtol": REF_RTOL, "machine": platform.machine(),
           "numpy": np.__version__, "sundials": chainopt.sundials_version(), "power": {},
           "energy_residual": {}, "gradient": {}}
    for name, (mk, rpm) in POWER_CASES.items():
        ref = power(rider, mk(), rpm, REF_RTOL, paper=True).mean_crank_power
        errs = {f"{t:g}": abs(power(rider, mk(), rpm, t).mean_crank_power / ref - 1.0)
                for t in POWER_RTOLS}
        out["power"][name] = {"cadence_rpm": rpm, "watts": ref, "error": errs}
    for name, (ring, rpm) in ENERGY_CASES.items():
        res = power(rider, _ring(ring), rpm, 1e-5)
        out["energy_residual"][name] = {"rtol": 1e-5, "relative": res.energy_residual}
    # the gradient of the 40 excitation parameters on the circle, from the circular design
    # space and from the free one (tests/test_sensitivity.py): their difference by rtol
    x = DesignSpace("free").circle_start()
    for tol in (1e-5, 1e-7):
        _, gc = chainopt.gradient(rider, 90.0, x[:40], ring="circular", rtol=tol)
        _, gf = chainopt.gradient(rider, 90.0, x, ring="free", rtol=tol)
        out["gradient"][f"{tol:g}"] = {
            "fixed_vs_free_max_abs_over_norm": float(np.max(np.abs(gc - gf[:40]))
                                                     / np.linalg.norm(gf))}
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare with the committed file")
    ap.add_argument("--out", default=OUT)
    a = ap.parse_args()
    t = time.perf_counter()
    new = build()
    print(json.dumps(new, indent=1))
    print(f"{time.perf_counter() - t:.0f} s", file=sys.stderr)
    if a.check:
        with open(a.out) as fh:
            old = json.load(fh)
        worst = 0.0
        for k, v in new["power"].items():
            d = abs(v["watts"] / old["power"][k]["watts"] - 1.0)
            worst = max(worst, d)
            print(f"{k}: {v['watts']:.9f} W, committed {old['power'][k]['watts']:.9f} W "
                  f"({d:.1e})")
        return 0 if worst < 1e-6 else 1
    with open(a.out, "w") as fh:
        json.dump(new, fh, indent=1)
        fh.write("\n")
    print(f"wrote {os.path.normpath(a.out)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
