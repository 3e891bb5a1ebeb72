"""Benchmark: the latency of the explorer's update at a fixed excitation (chainopt.explore()),
from a slider change to the new figure (PNG) and printed power, median of many changes.

    python bench/bench_explore.py [--changes 30] [--samples 72] [--dpi 80]

The explorer is driven as the tests drive it (debounce 0: the update runs in the caller's
thread), over random changes of each slider in turn (ratio, orientation, n1, n2, cadence; the
cadence only every fifth change, so the circular ring's power, cached per cadence, is
recomputed as often as a user moving that slider would).  Printed: the median, 90th percentile
and maximum update time, and its parts (the simulation at the explorer's settings, the drawing);
the debounce of the interactive path (0.15 s) comes on top.  No assertions.  Needs ipywidgets
(pip install chainopt[jupyter]).
"""
import argparse
import os
import statistics
import time
import warnings

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import matplotlib  # noqa: E402

matplotlib.use("Agg")

import numpy as np  # noqa: E402

import chainopt  # noqa: E402
from chainopt.explorer import SLIDERS, Explorer  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--changes", type=int, default=30)
    ap.add_argument("--samples", type=int, default=72, help="samples per cycle (explorer's)")
    ap.add_argument("--dpi", type=int, default=80)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    warnings.simplefilter("ignore", chainopt.ChainoptWarning)
    rng = np.random.default_rng(a.seed)
    ex = Explorer(debounce=0, samples_per_cycle=a.samples, dpi=a.dpi)
    names = ["ratio", "orientation", "n1", "n2", "ratio"]
    lat, sims, draws, fails, inaccurate = [], [], [], 0, 0
    for k in range(a.changes):
        name = "cadence" if k % 5 == 4 else names[k % 5]
        lo, hi, step = SLIDERS[name]
        v = float(np.round(rng.uniform(lo, hi) / step) * step)
        t0 = time.perf_counter()
        ex.widgets[name].value = v
        lat.append(time.perf_counter() - t0)
        d = ex.data
        fails += bool(d["error"])
        inaccurate += not d.get("accurate", True)
        t1 = time.perf_counter()
        ex._simulate(d["ring"], d["cadence_rpm"]) if not d["error"] else None
        sims.append(time.perf_counter() - t1)
        t2 = time.perf_counter()
        ex._draw(d)
        draws.append(time.perf_counter() - t2)
    q = lambda x, p: float(np.percentile(x, p)) * 1e3  # noqa: E731
    print(f"explorer update at fixed excitation, {a.changes} slider changes "
          f"({fails} without a cycle, {inaccurate} flagged inaccurate), samples/cycle "
          f"{a.samples}, dpi {a.dpi}, chainopt {chainopt.__version__}")
    print(f"  update (change -> figure and power)  median {statistics.median(lat) * 1e3:6.1f} ms"
          f"   p90 {q(lat, 90):6.1f} ms   max {max(lat) * 1e3:6.1f} ms")
    print(f"  of which the simulation              median {statistics.median(sims) * 1e3:6.1f} ms")
    print(f"  of which the drawing (PNG)           median {statistics.median(draws) * 1e3:6.1f} ms")
    print("  plus the debounce of the interactive path: 150 ms after the last slider move")


if __name__ == "__main__":
    main()
