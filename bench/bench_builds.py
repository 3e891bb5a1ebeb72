"""Two builds of the C core side by side in one process: the paper's path (4 revolutions, both
legs) of a reference build against the default path of another, alternating call by call, one
thread, medians.

Each build is a directory holding a ``chainopt._core`` extension module (the ``_core*.so`` of
a build tree or of an installed chainopt); both are loaded into this process and called
directly, so that the two are timed under the same conditions (the installed package supplies
the rider and rings).  A reference build from before one-leg integration (no ``one_leg``
option) integrates both legs anyway.  ``bench_simulate.py`` puts the two paths of one
build side by side; this script measures what a change of the core gained.

    python bench/bench_builds.py REFERENCE_DIR [NEW_DIR] [--repeat 15] [--cadence 60 90 120]

NEW_DIR defaults to the installed chainopt's own ``_core``.
"""

from __future__ import annotations

import argparse
import glob
import importlib.util
import os
import statistics
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

#: the tolerances of chainopt.simulate's default, passed to both builds: older builds' _core had
#: its own default (rtol 1e-6)
TOL = {"rtol": 1e-5, "atol": 1e-5}


def load_core(directory: str):
    """The ``_core`` extension module in ``directory``, loaded as ``chainopt._core``."""
    found = sorted(glob.glob(os.path.join(directory, "_core*.so")) +
                   glob.glob(os.path.join(directory, "_core*.pyd")))
    if not found:
        raise SystemExit(f"no _core extension module in {directory}")
    spec = importlib.util.spec_from_file_location("chainopt._core", found[0])
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("reference", help="directory of the reference build's _core")
    ap.add_argument("new", nargs="?", help="directory of the new build's _core (default: the "
                    "installed chainopt's)")
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--cadence", type=float, nargs="+", default=[60.0, 90.0, 120.0])
    args = ap.parse_args()

    ref = load_core(args.reference)
    import chainopt  # noqa: E402
    # the new build is timed through its own module (the package keeps its installed _core)
    new = load_core(args.new) if args.new else chainopt._core

    rider, exc = chainopt.Rider.default(), chainopt.Excitation.default()
    spec = rider.spec()
    m_ref, m_new = ref.Model(spec), new.Model(spec)
    rings = {"circular": chainopt.Chainring.circular(),
             "Rankin & Neptune 90": chainopt.paper_optimum(90)}
    # builds from before one-leg integration have no one_leg option: they always integrate both
    ref_kw = {"one_leg": 0}
    try:
        ref.simulate(m_ref, rings["circular"].params, exc.vector, 90.0, cycles=1,
                     samples_per_cycle=0, **ref_kw)
    except TypeError:
        ref_kw = {}
    print(f"reference {args.reference}: the paper's path (4 revolutions, both legs); new "
          f"{args.new or 'installed chainopt'}: the default path; rtol 1e-5, one thread, "
          f"median of {args.repeat} alternating calls")
    print(f"{'case':30s} {'reference ms':>12s} {'new ms':>8s} {'ratio':>6s}  revs/legs  "
          f"P reference / new (W)")
    for rpm in args.cadence:
        for name, ring in rings.items():
            t_ref, t_new = [], []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                a, _ = ref.simulate(m_ref, ring.params, exc.vector, float(rpm), cycles=4,
                                    samples_per_cycle=0, **TOL, **ref_kw)
                t1 = time.perf_counter()
                b, _ = new.simulate(m_new, ring.params, exc.vector, float(rpm),
                                    samples_per_cycle=0, **TOL)
                t2 = time.perf_counter()
                t_ref.append(t1 - t0)
                t_new.append(t2 - t1)
            mr, mn = statistics.median(t_ref) * 1e3, statistics.median(t_new) * 1e3
            print(f"{rpm:3.0f} rpm {name:22s} {mr:12.1f} {mn:8.1f} {mr / mn:5.1f}x  "
                  f"{b['cycles'][0]}/{b['legs_integrated']}        "
                  f"{sum(a['mean_power']):.2f} / {sum(b['mean_power']):.2f}")


if __name__ == "__main__":
    main()
