"""Benchmark: the gradient of the mean crank power by the CVODES adjoint method against the
forward sensitivities and one simulation.  Prints medians; no assertions.

    python bench/bench_adjoint.py [--repeat R] [--rtol 1e-5 1e-7] [--checkpoint-steps N ...]

For the default excitation on the circular ring at 90 rpm, one thread, at each rtol = atol:
median wall time of one simulation (``_core.simulate``, no time series), one gradient by
forward sensitivities (``method="forward"``) and one by the adjoint method (``method="adjoint"``,
the default, with each checkpoint interval given), on the default path (the C defaults: steady
revolutions, one leg standing for both where the symmetry holds) and on the paper's fixed 4
cycles with both legs.  The figure is the ratio gradient / simulation; the table also gives the legs
integrated and the revolutions of each run (on the default path a gradient run may need the
left leg where its right leg's power did not settle, and the plain simulation not), the forward
and backward steps of the right leg, its checkpoints and its checkpoint and interpolation memory
(``info["adj_bytes"]``).
"""
import argparse
import os
import statistics
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import chainopt  # noqa: E402
from chainopt import _core  # noqa: E402

MODES = {"default path": dict(), "4 cycles, both legs": dict(cycles=4, one_leg=0)}


def median_time(fn, repeat):
    ts, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts), out


def bench_adjoint(repeat=3, rtols=(1e-5, 1e-7), checkpoint_steps=(0, 5000), rpm=90.0):
    """Print the table of the module docstring; return its rows as dicts."""
    model = chainopt.Rider.default().core
    exc = chainopt.Excitation.default().vector
    ring = chainopt.Chainring.circular().params
    rows = []
    print(f"{'mode':22s} {'rtol':>6s} {'method':>14s} {'time [s]':>9s} {'/ sim':>6s} "
          f"{'legs':>4s} {'rev':>3s} {'steps':>6s} {'back':>6s} {'ckpts':>5s} {'ckpt kB':>8s}")
    for mode, kw in MODES.items():
        for rtol in rtols:
            tol = dict(rtol=rtol, atol=rtol, threads=1)
            ts, (info, _) = median_time(
                lambda: _core.simulate(model, ring, exc, rpm, rtol=rtol, atol=rtol,
                                       samples_per_cycle=0, **kw), repeat)
            print(f"{mode:22s} {rtol:6.0e} {'simulation':>14s} {ts:9.3f} {1.0:6.2f} "
                  f"{info['legs_integrated']:4d} {info['cycles'][0]:3d} {info['nsteps'][0]:6d}")
            runs = [("forward", dict(method="forward"))]
            runs += [(f"adjoint/{n or 150}", dict(method="adjoint", checkpoint_steps=n))
                     for n in checkpoint_steps]
            for name, extra in runs:
                tg, (gi, _) = median_time(
                    lambda: _core.simulate_grad(model, ring, exc, rpm, **tol, **kw, **extra),
                    repeat)
                adj = extra["method"] == "adjoint"
                back = gi["adj_steps"][0] if adj else 0
                ck = gi["adj_checkpoints"][0] if adj else 0
                kb = gi["adj_bytes"][0] / 1e3 if adj else 0.0
                print(f"{'':22s} {'':6s} {name:>14s} {tg:9.3f} {tg / ts:6.2f} "
                      f"{gi['legs_integrated']:4d} {gi['cycles'][0]:3d} "
                      f"{gi['nsteps'][0]:6d} {back:6d} {ck:5d} {kb:8.0f}")
                rows.append(dict(mode=mode, rtol=rtol, method=name, sim=ts, grad=tg,
                                 ratio=tg / ts, legs=gi["legs_integrated"],
                                 adj_bytes=gi.get("adj_bytes")))
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--rtol", type=float, nargs="+", default=[1e-5, 1e-7])
    ap.add_argument("--checkpoint-steps", type=int, nargs="+", default=[0, 5000])
    a = ap.parse_args()
    bench_adjoint(a.repeat, a.rtol, a.checkpoint_steps)


if __name__ == "__main__":
    main()
