#!/usr/bin/env python3
"""Bad-input probe of chainopt: the public API and the ``chainopt`` command fed wrong types,
non-finite numbers, out-of-range values, tiny budgets, corrupt checkpoints and unwritable
paths, each case in its own subprocess.

Every outcome is classified as

- ``ok``: the expected success, with a plausibility check where one exists (a finite power in
  a plausible range, nfev <= max_evals, a file that reads back, two equivalent inputs giving the
  same answer);
- ``clear error``: an exception of the expected family (TypeError, ValueError or a
  chainopt.ChainoptError subclass; OSError where a file-system path is the problem, KeyError
  for an unknown ``rings.get`` key, as tested in tests/test_rings.py) whose message names the
  argument or the problem (one of the case's keywords); for the CLI the documented exit status
  (2 usage, 1 runtime, 130 Ctrl-C), exactly one line ``chainopt[ COMMAND]: error: ...`` naming
  the problem and no ``Traceback`` on stderr;
- ``finding``: a crash (a signal), a traceback in the CLI, an unexpected exception type
  (AttributeError, KeyError, IndexError, ZeroDivisionError, SystemError, ...), a message that
  names neither the argument nor the problem, a silently accepted bad input or silently wrong
  answer, a budget overrun (nfev > max_evals), a hang (the case's timeout).

Usage::

    python tools/bad_input_probe.py                  # every class, a table per class
    python tools/bad_input_probe.py --only budgets   # one class (repeatable)
    python tools/bad_input_probe.py --json out.json  # also write every result
    python tools/bad_input_probe.py --list           # the classes and cases
    python tools/bad_input_probe.py --run-case ID    # one API case in this process, in the
                                                     # current folder (what the probe runs)

At most 2 cases run at once (``--jobs``); each has a timeout (``--timeout``, default 60 s).
Cases that start a process of their own (two writers, kill -9) run alone, at the end.  Every
case runs in a fresh temporary folder, which is removed afterwards.  The heavy cases are kept
tiny: one-cycle simulations, the circular ring, budgets of a few evaluations, one C thread.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import datetime
import hashlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
import traceback

HERE = os.path.abspath(__file__)
REPO = os.path.dirname(os.path.dirname(HERE))
MARK = "@@PROBE-RESULT@@"
FAMILY = ("TypeError", "ValueError", "ChainoptError")
DEFAULT_TIMEOUT = 60.0

# code run before every API case (the reproducers assume it)
PRELUDE = """\
import math, os, json, warnings
import numpy as np
import chainopt as c
R = c.Rider.default()
CIRC = c.Chainring.circular()
"""

# extra code of the checkpoint cases: real checkpoints of a short annealing run
CK_HELPERS = r'''
from chainopt import _checkpoint as ck
SA_KW = dict(ring="circular", method="sa", max_evals=24, seed=0, cycles=1, threads=1,
             progress=False)
def capture_run(path, **kw):
    """Run optimize with a checkpoint written after every batch; the texts of every write."""
    texts, orig = [], ck.atomic_write_text
    def spy(p, text):
        orig(p, text)
        texts.append(text)
    ck.atomic_write_text = spy
    try:
        res = c.optimize(R, 90.0, checkpoint=path, checkpoint_every=0, **{**SA_KW, **kw})
    finally:
        ck.atomic_write_text = orig
    return res, texts
def state_of(text):
    (e,) = json.loads(text)["entries"].values()
    return ck.decode(e["state"])
def base_text(which="unfinished", **kw):
    """A checkpoint text of the SA run: an unfinished state (mid-run) or the finished one."""
    res, texts = capture_run("base.ckpt", **kw)
    os.remove("base.ckpt")
    if which == "finished":
        return texts[-1], res
    mids = [t for t in texts if "done" not in state_of(t) and "sa" in state_of(t)]
    return mids[len(mids) // 2], res
def resign(d):
    for key, e in d["entries"].items():
        e["sha256"] = ck.checksum(key, e["settings"], e["state"])
def edit_state(text, fn, sign=True):
    d = json.loads(text)
    (key,) = d["entries"]
    e = d["entries"][key]
    st = ck.decode(e["state"])
    fn(st)
    e["state"] = ck.encode(st)
    if sign:
        resign(d)
    return json.dumps(d)
def edit_raw(text, fn, sign=False):
    d = json.loads(text)
    fn(d)
    if sign:
        resign(d)
    return json.dumps(d)
def read(path):
    with open(path) as fh:
        return fh.read()
def write(path, text):
    with open(path, "w" if isinstance(text, str) else "wb") as fh:
        fh.write(text)
def resume(path, **kw):
    return c.optimize(R, 90.0, checkpoint=path, resume=True, checkpoint_every=0,
                      **{**SA_KW, **kw})
def entry0(d):
    (e,) = d["entries"].values()
    return e
'''


# =============================================================================== the cases
class Case:
    """One probe case.  API cases: ``code`` (run after PRELUDE, sets ``result``), ``expect``
    "ok", "error" or "either", ``errors`` accepted exception class names (matched against the
    MRO), ``keys`` words of which the message must contain one (case-insensitive), ``check``
    (result, namespace) -> (bool, detail) for a success, ``warn`` a regex a warning must
    match.  CLI cases: ``args``, ``setup`` (Python run in the case folder first), ``exit``
    the expected status(es), ``keys`` for the error line, ``check`` (stdout, stderr,
    folder) -> (bool, detail), ``sigint`` seconds after which Ctrl-C is sent, ``max_seconds``
    how long a clear error may take (an output checked before the work)."""

    def __init__(self, cls, cid, kind, **kw):
        self.cls, self.id, self.kind = cls, cid, kind
        self.code = kw.get("code", "")
        self.expect = kw.get("expect", "error")
        self.errors = tuple(kw.get("errors", FAMILY))
        self.keys = tuple(kw.get("keys", ()))
        self.check = kw.get("check")
        self.warn = kw.get("warn")
        self.helpers = kw.get("helpers", "")
        self.args = list(kw.get("args", ()))
        self.setup = kw.get("setup", "")
        self.exit = kw.get("exit")
        self.sigint = kw.get("sigint")
        self.max_seconds = kw.get("max_seconds")
        self.timeout = kw.get("timeout", None)
        self.exclusive = kw.get("exclusive", False)
        self.note = kw.get("note", "")
        self.err_check = kw.get("err_check")


CASES: list[Case] = []
CLASS_DOC: dict[str, str] = {}


def api(cls, cid, code, expect="error", **kw):
    CASES.append(Case(cls, cid, "api", code=code, expect=expect, **kw))


def cli(cls, cid, args, exit, **kw):
    CASES.append(Case(cls, cid, "cli", args=args, exit=exit, **kw))


# ------------------------------------------------------------------ plausibility checks
def finite_power(p, lo=50.0, hi=3000.0):
    import math
    return isinstance(p, float) and math.isfinite(p) and lo < p < hi


def chk_sim(res, ns):
    p = res.mean_crank_power
    r = res.energy_residual
    ok = finite_power(p) and r == r and r < 1e-2
    return ok, f"mean_crank_power {p!r} W, energy_residual {r!r}"


def chk_power(p, ns):
    return finite_power(float(p)), f"power {p!r} W"


def chk_true(v, ns):
    return bool(v), f"value {v!r}"


def chk_opt(k):
    def check(r, ns):
        import math
        import numpy as np
        h = np.asarray(r.history)
        ok = (1 <= r.nfev <= k and finite_power(float(r.mean_crank_power))
              and math.isfinite(r.objective_power) and h.ndim == 2 and h.shape[1] == 2
              and float(h[-1, 0]) <= k and len(r.x) == r.space.n)
        return ok, (f"nfev {r.nfev} (max_evals {k}), nfail {r.nfail}, power "
                    f"{r.mean_crank_power!r} W, objective {r.objective_power!r} W, history end "
                    f"{h[-1].tolist() if h.size else None}, message {r.message!r}")
    return check


def err_budget(k):
    """An OptimizationError of a budget-k run must not count more than k evaluations."""
    def check(msg):
        m = re.search(r"every one of the (\d+) evaluations", msg)
        n = int(m.group(1)) if m else 0
        return n <= k, f"{n} evaluations counted, max_evals {k}"
    return check


def chk_grad(v, ns):
    import numpy as np
    p, g = v
    ok = finite_power(float(p)) and np.all(np.isfinite(g)) and g.shape in ((40,), (45,))
    return bool(ok), f"power {p!r}, gradient shape {np.shape(g)}, finite {bool(np.all(np.isfinite(g)))}"


def chk_ring(r, ns):
    import math
    p = r.perimeter
    return (math.isfinite(p) and p > 0 and math.isfinite(r.ratio) and r.ratio >= 1.0 - 1e-12,
            f"perimeter {p!r} m, ratio {r.ratio!r}")


def chk_eq(v, ns):
    """A pair (a, b) that must be equal (the same answer for equivalent inputs)."""
    a, b = v
    return a == b, f"{a!r} vs {b!r}"


def chk_close(rel):
    def check(v, ns):
        a, b = v
        ok = abs(a - b) <= rel * max(abs(a), abs(b))
        return ok, f"{a!r} vs {b!r} (relative tolerance {rel:g})"
    return check


def chk_nfev_pair(v, ns):
    """(resumed, uninterrupted) OptResults: identical x, power, nfev."""
    import numpy as np
    a, b = v
    ok = (np.array_equal(a.x, b.x) and a.mean_crank_power == b.mean_crank_power
          and a.nfev == b.nfev and a.nfail == b.nfail)
    return ok, (f"resumed: nfev {a.nfev}, power {a.mean_crank_power!r}; uninterrupted: nfev "
                f"{b.nfev}, power {b.mean_crank_power!r}; x equal {np.array_equal(a.x, b.x)}")


# =============================================================================== API classes
S = "simulate_args"
CLASS_DOC[S] = "chainopt.simulate: wrong types, non-finite and out-of-range arguments"
SIM = "c.simulate(R, CIRC, cycles=1"
api(S, "ok: circular ring, 1 cycle", "result = c.simulate(R, CIRC, cycles=1)", "ok", check=chk_sim)
api(S, "ok: numpy scalars", "result = c.simulate(R, CIRC, None, np.float64(90), np.int64(1))",
    "ok", check=chk_sim)
api(S, "ok: dense linear solver", f"result = {SIM}, linear_solver='dense')", "ok", check=chk_sim)
api(S, "ok: record=False power = recorded power",
    f"result = ({SIM}, record=False).mean_crank_power, {SIM}).mean_crank_power)", "ok",
    check=chk_close(2e-4))
api(S, "ok: paper mode on an ellipse",
    "result = c.simulate(R, c.paper_optimum(90), cycles=1, mode='paper')", "ok", check=chk_sim)
api(S, "ok: ring of 10**6 teeth gives the power of 42 (isokinetic)",
    "result = (c.simulate(R, c.Chainring.circular(10**6), cycles=1).mean_crank_power, "
    "c.simulate(R, CIRC, cycles=1).mean_crank_power)", "ok", check=chk_close(1e-6))
for name, val, keys in [("rider", "None", ["rider"]), ("rider", "'gait2392'", ["rider"]),
                        ("rider", "{}", ["rider"])]:
    api(S, f"rider={val}", f"result = c.simulate({val}, CIRC, cycles=1)", keys=keys)
for val in ("None", "'circular'", "42", "(1, 1, 1, 1, 0)"):
    api(S, f"ring={val}", f"result = c.simulate(R, {val}, cycles=1)", keys=["ring"])
for val in ("c.Excitation.default().vector", "'default'", "5"):
    api(S, f"excitation={val}", f"result = c.simulate(R, CIRC, {val}, cycles=1)",
        keys=["excitation"])
for val in ("'90'", "None", "float('nan')", "float('inf')", "-float('inf')", "0", "-1",
            "400.0001", "1e308", "True", "1j", "[90]"):
    api(S, f"cadence_rpm={val}", f"result = {SIM}, cadence_rpm={val})", keys=["cadence"])
api(S, "cadence_rpm=1e-300 (accepted: must fail clearly)", f"result = {SIM}, cadence_rpm=1e-300)",
    "either", check=chk_sim, keys=["cvode", "integrat", "cadence"])
api(S, "cadence_rpm=400 (the maximum; the leg cannot follow)", f"result = {SIM}, cadence_rpm=400)",
    "either", check=chk_sim, keys=["cvode", "reach", "cadence"])
for val in ("0", "-1", "1.5", "'4'", "True", "1001", "None", "float('nan')"):
    api(S, f"cycles={val}", f"result = c.simulate(R, CIRC, cycles={val})", keys=["cycles"])
for val in ("'x'", "None", "'PAPER'", "5"):
    api(S, f"mode={val}", f"result = {SIM}, mode={val})", keys=["mode"])
api(S, "mode='paper' on a Fourier ring",
    "result = c.simulate(R, c.rings.get('osymetric'), cycles=1, mode='paper')",
    keys=["paper", "mode"])
for name, val in [("samples_per_cycle", "0"), ("samples_per_cycle", "10**6"),
                  ("samples_per_cycle", "2.5"), ("max_steps", "5"), ("max_steps", "'x'"),
                  ("linear_solver", "'lu'"), ("linear_solver", "None"), ("nodes", "8"),
                  ("nodes", "10**5"), ("run_angle_deg", "float('nan')"),
                  ("run_angle_deg", "'0'"), ("record", "'yes'"), ("record", "1")]:
    api(S, f"{name}={val}", f"result = {SIM}, {name}={val})", keys=[name])
api(S, "max_steps=10 (too few: must fail clearly)", f"result = {SIM}, max_steps=10)", "either",
    check=chk_sim, keys=["step", "cvode"])
api(S, "SimResult.actuator('XX')", f"result = {SIM}).actuator('XX')", keys=["actuator"])

G = "gradient_args"
CLASS_DOC[G] = "chainopt.gradient: wrong types and values"
X40 = "c.DesignSpace('circular').circle_start()"
GR = f"c.gradient(R, 90, {X40}, 'circular', cycles=1"
api(G, "ok: circular ring, 1 cycle", f"result = {GR})", "ok", check=chk_grad)
api(G, "ok: power equals simulate at the same tolerance",
    f"result = ({GR})[0], c.simulate(R, CIRC, cycles=1, rtol=1e-6, atol=1e-6).mean_crank_power)",
    "ok", check=chk_close(1e-4))
for val in ("None", "'x'"):
    api(G, f"rider={val}", f"result = c.gradient({val}, 90, {X40}, 'circular', cycles=1)",
        keys=["rider"])
for val in ("'90'", "float('nan')", "0", "401", "None"):
    api(G, f"cadence_rpm={val}", f"result = c.gradient(R, {val}, {X40}, 'circular', cycles=1)",
        keys=["cadence"])
for val, keys in [("'abc'", ["x "]), ("None", ["x "]), ("[1, 2, 3]", ["x "]),
                  ("np.full(40, np.nan)", ["x", "finite"]), ("np.full(40, 1e6)", ["x["]),
                  (f"{X40}.tolist() + [1.0]", ["x "]), ("np.zeros((40, 1))", ["x "])]:
    api(G, f"x={val}", f"result = c.gradient(R, 90, {val}, 'circular', cycles=1)", keys=keys)
for val in ("5", "'oval'", "None"):
    api(G, f"ring={val}", f"result = c.gradient(R, 90, {X40}, {val}, cycles=1)", keys=["ring"])
for name, val in [("cycles", "0"), ("threads", "0"), ("threads", "3"), ("threads", "'2'"),
                  ("max_steps", "0"), ("mode", "'x'")]:
    api(G, f"{name}={val}", f"result = c.gradient(R, 90, {X40}, 'circular', "
        f"**{{'cycles': 1, {name!r}: {val}}})", keys=[name])

O = "optimize_args"
CLASS_DOC[O] = "chainopt.optimize: wrong types and values of every argument"
OP = "c.optimize(R, 90, 'circular', 'sa', max_evals=2, cycles=1, threads=1, progress=False"
api(O, "ok: sa, 2 evaluations", f"result = {OP})", "ok", check=chk_opt(2))
api(O, "ok: free ring, sa, 3 evaluations",
    "result = c.optimize(R, 90, 'free', 'sa', max_evals=3, cycles=1, threads=1)", "ok",
    check=chk_opt(3))
api(O, "ok: fixed Fourier ring (biopace), LN_BOBYQA, 3 evaluations",
    "result = c.optimize(R, 90, c.rings.get('biopace'), 'LN_BOBYQA', max_evals=3, cycles=1,"
    " threads=1)", "ok", check=chk_opt(3))
for val in ("None", "'R'"):
    api(O, f"rider={val}", f"result = c.optimize({val}, 90, 'circular', 'sa', max_evals=2)",
        keys=["rider"])
for val in ("'90'", "float('nan')", "float('inf')", "0", "-90", "401", "None"):
    api(O, f"cadence_rpm={val}", f"result = c.optimize(R, {val}, 'circular', 'sa', max_evals=2)",
        keys=["cadence"])
for val in ("5", "'oval'", "None", "c.Excitation.default()"):
    api(O, f"ring={val}", f"result = c.optimize(R, 90, {val}, 'sa', max_evals=2)", keys=["ring"])
for val in ("None", "5", "'SA'", "'nelder-mead'", "'pipeline:foo+LN_BOBYQA'",
            "'pipeline:sa'", "'pipeline:sa+LN_BOBYQA+LN_SBPLX'", "'pipeline:LN_BOBYQA+sa'",
            "'sa:fast'", "'multistart:LN_BOBYQA'", "'pipeline:'", "''"):
    api(O, f"method={val}",
        f"result = c.optimize(R, 90, 'circular', {val}, max_evals=2, cycles=1, threads=1)",
        keys=["method"])
for name, val in [("seed", "-1"), ("seed", "1.5"), ("seed", "'0'"), ("seed", "None"),
                  ("max_evals", "0"), ("max_evals", "-3"), ("max_evals", "'5'"),
                  ("max_evals", "2.5"), ("max_evals", "None"), ("max_evals", "float('inf')"),
                  ("chains", "0"), ("chains", "2000"), ("chains", "'2'"), ("chains", "2.0"),
                  ("threads", "0"), ("threads", "1000"), ("threads", "'1'"),
                  ("mode", "'x'"), ("progress", "'yes'"), ("cycles", "0"), ("cycles", "'1'"),
                  ("checkpoint_every", "-1"), ("checkpoint_every", "float('nan')"),
                  ("checkpoint", "5"), ("resume", "'yes'"), ("resume", "1")]:
    code = (f"result = c.optimize(R, 90, 'circular', 'sa', cycles=1, threads=1, "
            f"**{{'max_evals': 2, {name!r}: {val}}})")
    api(O, f"{name}={val}", code, keys=[name])
api(O, "resume=True without checkpoint", f"result = {OP}, resume=True)",
    keys=["checkpoint", "resume"])
api(O, "checkpoint with a gradient method (LD_SLSQP)",
    "result = c.optimize(R, 90, 'circular', 'LD_SLSQP', max_evals=2, cycles=1, "
    "checkpoint='x.ckpt')", keys=["checkpoint", "gradient"])
for val, keys in [("'abc'", ["x0"]), ("[0.5] * 39", ["x0"]), ("np.full(40, np.nan)", ["x0"]),
                  ("np.full(40, 1e3)", ["x0"]), ("5", ["x0"]),
                  ("c.DesignSpace('free').circle_start()", ["x0"])]:
    api(O, f"x0={val}", f"result = {OP}, x0={val})", keys=keys)
for val, keys in [("'x'", ["sa_options"]), ("{'foo': 1}", ["sa_options", "foo"]),
                  ("{'rt': 2}", ["rt"]), ("{'rt': 0}", ["rt"]), ("{'ns': 0}", ["ns"]),
                  ("{'nt': 1.5}", ["nt"]), ("{'T0': -1}", ["t0"]), ("{'c': float('nan')}", ["'c'"]),
                  ("{'vm': [1, 2]}", ["vm"]), ("{'vm': np.zeros(40)}", ["vm"]),
                  ("{'vm_fraction': 2}", ["vm_fraction"]), ("{'eps': -1}", ["eps"]),
                  ("{'neps': 0}", ["neps"])]:
    api(O, f"sa_options={val}", f"result = {OP}, sa_options={val})", keys=keys)
MS = ("c.optimize(R, 90, 'circular', 'multistart:LD_SLSQP', max_evals=3, cycles=1, threads=1, "
      "progress=False")
for val, keys in [("'x'", ["ms_options"]), ("{'foo': 1}", ["ms_options", "foo"]),
                  ("{'starts': 0}", ["starts"]), ("{'starts': 1.5}", ["starts"]),
                  ("{'screen': 2}", ["screen"]), ("{'screen': 0}", ["screen"]),
                  ("{'spread': -1}", ["spread"]), ("{'spread': float('nan')}", ["spread"]),
                  ("{'spread': 'x'}", ["spread"])]:
    api(O, f"ms_options={val}", f"result = {MS}, ms_options={val})", keys=keys)

C = "chainring_args"
CLASS_DOC[C] = "Chainring constructors and methods, paper_optimum, concavity"
api(C, "ok: circular(42)", "result = c.Chainring.circular(42)", "ok", check=chk_ring)
api(C, "ok: ellipse ratio 100 (the limit)", "result = c.Chainring.ellipse(100, 0)", "ok",
    check=chk_ring)
api(C, "ok: superellipse n 1e-6 (the limit)",
    "result = c.Chainring.superellipse(1.2, 1, 1e-6, 1e-6, 0)", "ok", check=chk_ring)
api(C, "ok: circular(10**9) perimeter = teeth x pitch",
    "result = c.Chainring.circular(10**9).perimeter, 10**9 * c.CHAIN_PITCH", "ok",
    check=chk_close(1e-9))
api(C, "circular(10**30, 1e300): perimeter overflows",
    "r = c.Chainring.circular(10**30, 1e300); result = r", "either", check=chk_ring,
    keys=["pitch", "teeth", "perimeter", "finite"])
for val in ("'42'", "9", "4.5", "True", "None", "-1", "0"):
    api(C, f"circular(teeth={val})", f"result = c.Chainring.circular({val})", keys=["teeth"])
for val in ("0", "-1", "float('nan')", "'x'", "float('inf')"):
    api(C, f"circular(pitch={val})", f"result = c.Chainring.circular(42, {val})", keys=["pitch"])
for val in ("0.5", "0.999", "100.01", "float('nan')", "float('inf')", "'1.2'", "None", "1j"):
    api(C, f"ellipse(ratio={val})", f"result = c.Chainring.ellipse({val}, 0)", keys=["ratio"])
for val in ("float('nan')", "float('inf')", "None", "'90'"):
    api(C, f"ellipse(orientation_deg={val})", f"result = c.Chainring.ellipse(1.2, {val})",
        keys=["orientation"])
for args, keys in [("0, 1, 1, 1, 0", ["a "]), ("-1, 1, 1, 1, 0", ["a "]),
                   ("float('nan'), 1, 1, 1, 0", ["a "]), ("1, 0, 1, 1, 0", ["b "]),
                   ("1.2, 1, 0, 1, 0", ["n1"]), ("1.2, 1, 2.1, 1, 0", ["n1", "concave"]),
                   ("1.2, 1, 1, 1e-7, 0", ["n2"]), ("1.2, 1, 1, float('inf'), 0", ["n2"]),
                   ("1.2, 1, 1, 1, float('nan')", ["phi"]), ("1000, 1, 1, 1, 0", ["a/b"]),
                   ("1, 1000, 1, 1, 0", ["a/b"]), ("'1', 1, 1, 1, 0", ["a "])]:
    api(C, f"superellipse({args})", f"result = c.Chainring.superellipse({args})", keys=keys)
for args, keys in [("-0.001", ["offset"]), ("0.0849", ["offset"]),
                   ("float('nan')", ["offset"]), ("0.01, float('inf')", ["direction"]),
                   ("'0.01'", ["offset"])]:
    api(C, f"eccentric({args})", f"result = c.Chainring.eccentric({args})", keys=keys)
for args, keys in [("[]", ["cos", "a_0"]), ("[0]", ["a_0"]), ("[-1]", ["a_0"]),
                   ("'abc'", ["cos"]), ("[1, float('nan')]", ["cos", "finite"]),
                   ("[[1, 2], [3, 4]]", ["cos", "shape", "support"]),
                   ("[1, 0, 0.9]", ["convex"]), ("[1] + [0.0] * 200", ["harmonic"]),
                   ("[1], [float('inf')]", ["sin", "finite"]), ("[1], 'x'", ["sin"]),
                   ("[1], phi_deg=float('nan')", ["phi"]), ("None", ["cos"])]:
    api(C, f"from_support({args})", f"result = c.Chainring.from_support({args})", keys=keys)
PTS = "np.c_[np.cos(np.linspace(0, 2 * np.pi, 36, endpoint=False)), " \
      "np.sin(np.linspace(0, 2 * np.pi, 36, endpoint=False))] * 0.085"
api(C, "ok: from_points(36 points of a circle)", f"result = c.Chainring.from_points({PTS})", "ok",
    check=lambda r, ns: (abs(r.ratio - 1) < 1e-3, f"ratio {r.ratio!r}"))
for args, keys in [("np.zeros((3, 2)) + 1", ["points"]), ("np.zeros((10, 3))", ["points"]),
                   (f"np.where(np.arange(72).reshape(36, 2) == 5, np.nan, {PTS})",
                    ["points", "finite"]),
                   ("'points'", ["points"]), (f"{PTS} + 1.0", ["axle", "gap", "inside"]),
                   (f"{PTS}, unit='cm'", ["unit"]), (f"{PTS}, center=(0, 0, 0)", ["center"]),
                   (f"{PTS}, harmonics=0", ["harmonics"]), (f"{PTS}, harmonics=1000", ["harmonics"]),
                   (f"{PTS}, teeth=5", ["teeth"]),
                   (f"{PTS}, crank_arm_deg=float('nan')", ["crank_arm"]),
                   ("np.c_[np.linspace(0, 350, 36), -np.ones(36)], polar=True", ["radius"]),
                   ("np.c_[np.cos(np.linspace(0, 2*np.pi, 40, endpoint=False)) * "
                    "(1 + 0.5 * np.cos(4 * np.linspace(0, 2*np.pi, 40, endpoint=False))), "
                    "np.sin(np.linspace(0, 2*np.pi, 40, endpoint=False)) * "
                    "(1 + 0.5 * np.cos(4 * np.linspace(0, 2*np.pi, 40, endpoint=False)))]",
                    ["convex", "concave"])]:
    api(C, "from_points(" + args.replace(PTS, "PTS") + ")", f"result = c.Chainring.from_points({args})", keys=keys)
api(C, "from_file(missing file)", "result = c.Chainring.from_file('missing.csv')",
    errors=FAMILY + ("OSError",), keys=["missing.csv"])
api(C, "from_file(empty file)", "open('e.csv', 'w').close(); result = c.Chainring.from_file('e.csv')",
    keys=["e.csv", "column", "points", "empty"])
api(C, "from_file(binary garbage)",
    "open('g.csv', 'wb').write(bytes(range(256)) * 4); result = c.Chainring.from_file('g.csv')",
    keys=["g.csv", "convert", "decode", "column"])
api(C, "from_file(one column)",
    "open('o.csv', 'w').write('\\n'.join(str(i) for i in range(20))); "
    "result = c.Chainring.from_file('o.csv')", keys=["o.csv", "column"])
api(C, "from_file(a folder)", "os.mkdir('d'); result = c.Chainring.from_file('d')",
    errors=FAMILY + ("OSError",), keys=["'d'", "directory", "folder"])
for args, keys in [("-1", ["harmonics"]), ("1000", ["harmonics"]), ("'x'", ["harmonics"]),
                   ("8, samples=1", ["samples"])]:
    api(C, f"to_fourier({args})", f"result = c.paper_optimum(90).to_fourier({args})", keys=keys)
for args, keys in [("1.2, 1, phi=float('nan')", ["phi"]), ("1.2, 1, name=5", ["name"]),
                   ("1.2, 1, note=5", ["note"]), ("1.2, 1, normalize='yes'", ["normalize"]),
                   ("1, 1, support='x'", ["support"]), ("1, 1, support=(1.0, 0.1)", ["support"]),
                   ("1, 1, support=(-1.0,)", ["support", "a_0"]), ("1.2, 1, teeth=10.5", ["teeth"])]:
    api(C, f"Chainring({args})", f"result = c.Chainring({args})", keys=keys)
api(C, "with_(bogus=1)", "result = CIRC.with_(bogus=1)", keys=["bogus"])
api(C, "with_(teeth=5)", "result = CIRC.with_(teeth=5)", keys=["teeth"])
for meth, keys in [("radius(float('nan'))", ["theta"]), ("radius('x')", ["theta"]),
                   ("radius(0, mode='x')", ["mode"]), ("outline(2)", ["n "]),
                   ("outline('x')", ["n "]), ("crank_kinematics(0)", ["cadence"]),
                   ("crank_kinematics(float('nan'))", ["cadence"]),
                   ("crank_kinematics(-1)", ["cadence"]), ("crank_kinematics(90, n=1)", ["n "]),
                   ("crank_kinematics(90, nodes=4)", ["nodes"]),
                   ("crank_motion(float('inf'), 90)", ["t "]),
                   ("crank_time(float('inf'), 90)", ["theta"]),
                   ("describe(mode='x')", ["mode"]), ("summary(float('nan'))", ["cadence"]),
                   ("summary('90')", ["cadence"])]:
    api(C, f"paper_optimum(90).{meth}", f"result = c.paper_optimum(90).{meth}", keys=keys)
api(C, "crank_kinematics(1e308): a period", "k = CIRC.crank_kinematics(1e308); "
    "result = k.period, 60.0 / 1e308", "either", check=chk_close(1e-9), keys=["cadence"])
api(C, "crank_kinematics(1e-308): a period", "k = CIRC.crank_kinematics(1e-308); "
    "result = k.period, 60.0 / 1e-308", "either", check=chk_close(1e-9), keys=["cadence"])
for val, keys in [("75", ["cadence"]), ("'90'", ["cadence"]), ("None", ["cadence"]),
                  ("[90]", ["cadence"]), ("float('nan')", ["cadence"])]:
    api(C, f"paper_optimum({val})", f"result = c.paper_optimum({val})", keys=keys)
api(C, "ok: paper_optimum(90.0) = paper_optimum(90)",
    "result = c.paper_optimum(90.0).params, c.paper_optimum(90).params", "ok", check=chk_eq)
for val, keys in [("float('nan'), 1", ["n1"]), ("'x', 1", ["n1"])]:
    api(C, f"concavity({val})", f"result = c.concavity({val})", keys=keys)

RD = "rider_args"
CLASS_DOC[RD] = "Rider fields, Rider.from_osim, Rider geometry queries"
api(RD, "ok: pedal_angle0_deg=340 is stored as -20",
    "result = c.Rider.default(pedal_angle0_deg=340).pedal_angle0_deg, -20.0", "ok", check=chk_eq)
api(RD, "ok: pedal_angle0_deg=340 simulates as -20",
    "result = (c.simulate(c.Rider.default(pedal_angle0_deg=340), CIRC, cycles=1).mean_crank_power,"
    " c.simulate(c.Rider.default(pedal_angle0_deg=-20), CIRC, cycles=1).mean_crank_power)", "ok",
    check=chk_eq)
api(RD, "ok: pedal_angle0_deg=-360 is 0",
    "result = c.Rider.default(pedal_angle0_deg=-360).pedal_angle0_deg, 0.0", "ok", check=chk_eq)
for name, val in [("hip_x", "float('nan')"), ("hip_x", "'0'"), ("hip_x", "3"), ("hip_x", "None"),
                  ("hip_y", "float('inf')"), ("pelvis_tilt_deg", "200"),
                  ("crank_length", "0"), ("crank_length", "1"), ("spindle_x", "1"),
                  ("tau_act", "0"), ("tau_act", "-0.01"), ("tau_deact", "2"),
                  ("tendon_strain", "0"), ("fiber_damping", "0"), ("vmax", "0"),
                  ("passive", "'foo'"), ("passive", "5"), ("joint_damping", "-1"),
                  ("conditional_blend_deg", "30"), ("pedal_angle0_deg", "361"),
                  ("pedal_angle0_deg", "1e9"), ("pedal_angle0_deg", "float('nan')"),
                  ("pedal_rate0", "1e4"), ("muscles_on", "'yes'"), ("muscles_on", "1"),
                  ("passive_on", "None"), ("gravity", "-9.8"), ("name", "5"),
                  ("wraps", "[1]")]:
    api(RD, f"Rider.default({name}={val})", f"result = c.Rider.default({name}={val})", keys=[name])
api(RD, "Rider(model={})", "result = c.Rider(model={})", keys=["model"])
api(RD, "Rider(model={'muscles': {}}) simulated",
    "result = c.simulate(c.Rider(model={'muscles': {}}), CIRC, cycles=1)", keys=["model"])
api(RD, "Rider.default(wraps={'vas_med_r': 1}) simulated",
    "result = c.simulate(c.Rider.default(wraps={'vas_med_r': 1}), CIRC, cycles=1)",
    keys=["wrap", "vas_med_r"])
api(RD, "Rider.default(wraps={'nonexistent_muscle': {}}) simulated",
    "result = c.simulate(c.Rider.default(wraps={'nonexistent_muscle': {}}), CIRC, cycles=1)",
    keys=["wrap", "nonexistent_muscle"])
api(RD, "with_(bogus=1)", "result = R.with_(bogus=1)", keys=["bogus"])
api(RD, "with_(tau_act=float('nan'))", "result = R.with_(tau_act=float('nan'))", keys=["tau_act"])
api(RD, "from_osim(missing file)", "result = c.Rider.from_osim('missing.osim')",
    errors=FAMILY + ("OSError",), keys=["missing.osim"])
api(RD, "from_osim(text that is not XML)",
    "open('bad.osim', 'w').write('hello'); result = c.Rider.from_osim('bad.osim')",
    keys=["bad.osim", "xml"])
api(RD, "from_osim(XML of another kind)",
    "open('other.osim', 'w').write('<OpenSimDocument><Model name=\"x\"/></OpenSimDocument>'); "
    "result = c.Rider.from_osim('other.osim')", keys=["other.osim", "body", "joint", "muscle",
                                                      "model"])
api(RD, "from_osim(a folder)", "os.mkdir('m.osim'); result = c.Rider.from_osim('m.osim')",
    errors=FAMILY + ("OSError",), keys=["m.osim", "directory"])
for meth, keys in [("moment_arms([1, 2])", ["q "]), ("moment_arms([np.nan, 0, 0])", ["q "]),
                   ("moment_arms('abc')", ["q "]), ("mt_lengths([0, 0])", ["q "]),
                   ("joint_angles('abc', 0)", ["crank_angle"]),
                   ("joint_angles(float('nan'), 0)", ["crank_angle", "theta"]),
                   ("passive_moments([1, 2])", ["q"]),
                   ("passive_moments([0, 0, 0], [1, 2])", ["qd"])]:
    api(RD, f"R.{meth}", f"result = R.{meth}", keys=keys)

E = "excitation_args"
CLASS_DOC[E] = "Excitation constructors and methods, excitation.pattern/half_width/load_emg_timing"
EX = "c.Excitation.default()"
api(E, "ok: default round-trips through from_vector",
    f"result = c.Excitation.from_vector({EX}.vector) == {EX}, True", "ok", check=chk_eq)
for val, keys in [("np.zeros((10, 3))", ["shape"]), ("np.full((10, 4), np.nan)", ["finite"]),
                  ("'x'", ["params", "real"]), ("None", ["params", "real"]),
                  ("[[1, 2], [3]]", ["rectangular", "params"]),
                  (f"np.where(np.arange(40).reshape(10, 4) == 0, 2.0, {EX}.params)", ["A", "SAR"]),
                  (f"np.where(np.arange(40).reshape(10, 4) == 1, 1.0, {EX}.params)", ["mu"]),
                  (f"np.where(np.arange(40).reshape(10, 4) == 2, 0.0, {EX}.params)", ["sigma"]),
                  ("np.ones((10, 4), dtype=bool)", ["real", "params"])]:
    api(E, "Excitation(" + val.replace(EX, "default") + ")", f"result = c.Excitation({val})", keys=keys)
for val, keys in [("np.zeros(39)", ["shape", "vector"]), ("np.full(40, np.inf)", ["finite"]),
                  ("'abc'", ["vector", "real"]), ("[{}] * 40", ["vector", "real"])]:
    api(E, f"from_vector({val})", f"result = c.Excitation.from_vector({val})", keys=keys)
for val, keys in [("5", ["groups", "mapping"]), ("{'XX': (1, 0, 0.1, 2)}", ["group", "XX"]),
                  ("{'SAR': (1, 0, 0.1, 2)}", ["missing"]),
                  (f"{{'SAR': {{'A': 1}}}}, base={EX}", ["keys", "SAR"]),
                  (f"{{'SAR': (1, 0, 0.1)}}, base={EX}", ["SAR", "4 values"]),
                  (f"{{'SAR': (1, 0, 0.1, 2)}}, base=5", ["base"]),
                  (f"{{5: (1, 0, 0.1, 2)}}, base={EX}", ["group"])]:
    api(E, "from_dict(" + val.replace(EX, "default") + ")", f"result = c.Excitation.from_dict({val})", keys=keys)
for val, keys in [("5", ["windows"]), (f"{{'SAR': (10, 10)}}, base={EX}", ["zero length", "SAR"]),
                  (f"{{'SAR': (10, 100)}}, base={EX}, n=0", ["n "]),
                  (f"{{'SAR': (10, 100)}}, base={EX}, level=1", ["level"]),
                  (f"{{'SAR': (10, 100)}}, base={EX}, amplitude={{'VAS': 1}}", ["amplitude"]),
                  (f"{{'SAR': (10, 100)}}, base={EX}, amplitude='x'", ["amplitude"]),
                  (f"{{'SAR': (10, float('nan'))}}, base={EX}", ["SAR", "finite"]),
                  (f"{{'SAR': (10,)}}, base={EX}", ["SAR window"])]:
    api(E, "from_onset_offset(" + val.replace(EX, "default") + ")", f"result = c.Excitation.from_onset_offset({val})",
        keys=keys)
for meth, keys in [("with_group('XX', A=1)", ["group"]), ("with_group('SAR', Z=1)", ["Z"]),
                   ("with_group('SAR', A=float('nan'))", ["SAR A", "finite"]),
                   ("with_group('SAR', A=2)", ["SAR", "A"]), ("group(5)", ["group"]),
                   ("__call__(np.nan, 1.0)", ["t "]), ("__call__(0.1, 0)", ["period"]),
                   ("__call__(0.1, 1.0, leg='middle')", ["leg"]),
                   ("on_windows(threshold=float('nan'))", ["threshold"]),
                   ("on_windows(leg='x')", ["leg"])]:
    api(E, f"default().{meth}", f"result = {EX}.{meth}", keys=keys)
api(E, "excitation.pattern(sigma=0)",
    "from chainopt.excitation import pattern; result = pattern(0.1, 1, 0.5, 0, 2)",
    keys=["sigma"])
api(E, "excitation.half_width(level=2)",
    "from chainopt.excitation import half_width; result = half_width(0.1, 2, 2)", keys=["level"])
api(E, "excitation.load_emg_timing(missing file)",
    "from chainopt.excitation import load_emg_timing; result = load_emg_timing('missing.json')",
    errors=FAMILY + ("OSError",), keys=["missing.json"])
api(E, "excitation.load_emg_timing(a JSON list)",
    "from chainopt.excitation import load_emg_timing; open('l.json', 'w').write('[1]'); "
    "result = load_emg_timing('l.json')", keys=["l.json", "groups"])

RG = "rings_args"
CLASS_DOC[RG] = "chainopt.rings.get and the ring library"
api(RG, "ok: every library ring is valid",
    "result = all(r.perimeter > 0 and r.ratio >= 1 for r in c.rings.library().values()), True",
    "ok", check=chk_eq)
api(RG, "ok: get is case- and space-insensitive",
    "result = c.rings.get(' Q-RING-OCP3 ').params == c.rings.get('q-ring-ocp3').params, True",
    "ok", check=chk_eq)
for val, keys, errs in [("'nope'", ["nope"], FAMILY + ("KeyError",)), ("5", ["name"], FAMILY),
                        ("None", ["name"], FAMILY), ("''", ["ring"], FAMILY + ("KeyError",))]:
    api(RG, f"rings.get({val})", f"result = c.rings.get({val})", errors=errs, keys=keys)
for args, keys in [("ocp=0", ["ocp"]), ("ratio=float('nan')", ["ratio"]), ("ratio=0.5", ["ratio"])]:
    api(RG, f"rings.q_ring({args})", f"result = c.rings.q_ring({args})", "either",
        check=chk_ring, keys=keys)

X = "export_args"
CLASS_DOC[X] = "export_svg / export_dxf / export_csv / tooth_layout / check_teeth"
api(X, "ok: svg of the 90-rpm ring parses as XML",
    "import xml.etree.ElementTree as ET; i = c.export.export_svg(c.paper_optimum(90), 'r.svg');"
    " ET.parse('r.svg'); result = i['teeth'], 42", "ok", check=chk_eq)
api(X, "ok: dxf of a Fourier ring reads back",
    "import ezdxf; c.export.export_dxf(c.rings.get('osymetric'), 'r.dxf'); "
    "result = len(list(ezdxf.readfile('r.dxf').modelspace())) > 42, True", "ok", check=chk_eq)
api(X, "ok: csv round trip keeps the ratio",
    "r = c.paper_optimum(90); c.export.export_csv(r, 'r.csv'); "
    "result = c.Chainring.from_file('r.csv').ratio, r.ratio", "ok", check=chk_close(1e-3))
api(X, "ok: 200 teeth (the limit) seats one pitch apart",
    "lay = c.export.tooth_layout(c.Chainring.circular(200)); "
    "result = float(np.max(np.abs(lay['chord_mm'] - 12.7))) < 0.01, True", "ok", check=chk_eq)
api(X, "ok: csv of a 100000-tooth ring (no drawing limit)",
    "i = c.export.export_csv(c.Chainring.circular(100000), 'big.csv'); "
    "result = i['teeth'], 100000", "ok", check=chk_eq)
api(X, "ok: first_seat_deg=360 gives the seats of 0",
    "a = c.export.tooth_layout(c.paper_optimum(90), first_seat_deg=360)['seats_mm']; "
    "b = c.export.tooth_layout(c.paper_optimum(90), first_seat_deg=0)['seats_mm']; "
    "result = float(np.max(np.abs(a - b))) < 1e-6, True", "ok", check=chk_eq)
for fn in ("export_svg", "export_dxf"):
    pre = f"c.export.{fn}"
    ext = fn[-3:]
    for args, keys, errs in [
            ("'ring', 'x.EXT'", ["ring"], FAMILY),
            ("c.Chainring.circular(100000), 'x.EXT'", ["teeth", "200"], FAMILY),
            ("c.Chainring.circular(201), 'x.EXT'", ["teeth", "200"], FAMILY),
            ("CIRC, 'nodir/x.EXT'", ["nodir"], FAMILY + ("OSError",)),
            ("CIRC, '.'", ["'.'", "directory"], FAMILY + ("OSError",)),
            ("CIRC, 5", ["path"], FAMILY),
            ("CIRC, 'x.EXT', first_seat_deg=float('nan')", ["first_seat"], FAMILY),
            ("CIRC, 'x.EXT', fit='x'", ["fit"], FAMILY),
            ("CIRC, 'x.EXT', pitch_line='x'", ["pitch_line"], FAMILY),
            ("CIRC, 'x.EXT', points_per_tooth=3", ["points_per_tooth"], FAMILY),
            ("CIRC, 'x.EXT', points_per_tooth='x'", ["points_per_tooth"], FAMILY),
            ("CIRC, 'x.EXT', bcd_mm=0", ["bcd"], FAMILY),
            ("CIRC, 'x.EXT', bcd_mm=float('nan')", ["bcd"], FAMILY),
            ("CIRC, 'x.EXT', bcd_mm=10, bolts=13", ["bolts"], FAMILY),
            ("CIRC, 'x.EXT', bolt_offset_deg=float('inf')", ["bolt_offset"], FAMILY)]:
        a = args.replace("EXT", ext)
        api(X, f"{fn}({a})", f"result = {pre}({a})", errors=errs, keys=keys)
for args, keys, errs in [("'ring', 'x.csv'", ["ring"], FAMILY),
                         ("CIRC, 'x.csv', points=7", ["points"], FAMILY),
                         ("CIRC, 'x.csv', points='x'", ["points"], FAMILY),
                         ("CIRC, 'nodir/x.csv'", ["nodir"], FAMILY + ("OSError",))]:
    api(X, f"export_csv({args})", f"result = c.export.export_csv({args})", errors=errs, keys=keys)
for val, keys in [("'x'", ["teeth"]), ("None", ["teeth"]), ("float('nan')", ["teeth"]),
                  ("201", ["teeth", "200"])]:
    api(X, f"check_teeth({val})", f"result = c.export.check_teeth({val})", keys=keys)

ST = "study_args"
CLASS_DOC[ST] = "chainopt.study (optimal_ring, reproduce, sensitivity, robustness, " \
                "compare_rings) and chainopt.parallel with tiny budgets"
TINY = "max_evals=1, cycles=1, threads=1, progress=False"
api(ST, "ok: optimal_ring, 1 evaluation per arm",
    f"st = c.study.optimal_ring(R, 90, {TINY}); result = st.free",
    "ok", check=chk_opt(1))
api(ST, "ok: optimal_ring writes its report",
    f"st = c.study.optimal_ring(R, 90, {TINY}, out='rep'); "
    "result = sorted(os.listdir('rep'))[:3], ['cycle_circular.png', 'cycle_free.png', "
    "'optimal_ring.png']", "ok", check=chk_eq)
for args, keys in [("rider='R'", ["rider"]), ("method=5", ["method"]), ("max_evals=0", ["max_evals"]),
                   ("cadence_rpm=float('nan')", ["cadence"]), ("seed=-1", ["seed"])]:
    api(ST, f"optimal_ring({args})",
        f"result = c.study.optimal_ring(**{{'rider': R, 'cycles': 1, 'threads': 1, "
        f"'max_evals': 1, **dict({args})}})", keys=keys)
api(ST, "optimal_ring(out=<an existing file>)",
    f"open('f', 'w').close(); result = c.study.optimal_ring(R, 90, {TINY}, out='f')",
    errors=FAMILY + ("OSError",), keys=["'f'", "out"])
REP = "c.study.reproduce(R, cadences=(90,), max_evals=1, seeds=1, sensitivity=(), cycles=1, " \
      "threads=1, out='rp', progress=False"
api(ST, "ok: reproduce at one cadence, 1 evaluation",
    f"r = {REP}); result = os.path.exists('rp/summary.md') and os.path.exists('rp/table1.csv'), True",
    "ok", check=chk_eq, timeout=90)
for args, keys in [("seeds=0", ["seeds"]), ("seeds='abc'", ["seeds"]), ("seeds=None", ["seeds"]),
                   ("seeds=1.5", ["seeds"]), ("cadences=[]", ["cadences"]),
                   ("cadences=90", ["cadences"]), ("cadences=['90']", ["cadence"]),
                   ("cadences=(401,)", ["cadence"]), ("sensitivity=(0,)", ["tau_act", "sensitivity"]),
                   ("sensitivity='x'", ["sensitivity"]), ("method='nope'", ["method"])]:
    code = (f"result = c.study.reproduce(**{{'rider': R, 'cadences': (90,), 'max_evals': 1, "
            f"'seeds': 1, 'sensitivity': (), 'cycles': 1, 'threads': 1, 'out': 'rp', "
            f"'progress': False, **dict({args})}})")
    api(ST, f"reproduce({args})", code, keys=keys, timeout=90)
for args, keys in [("factors=[0]", ["tau_act", "factor"]), ("factors=[-1]", ["tau_act", "factor"]),
                   ("factors=['a']", ["factor"]), ("factors=5", ["factor"])]:
    api(ST, f"time_constant_sensitivity({args})",
        f"result = c.study.time_constant_sensitivity(R, 90, {TINY}, {args})", keys=keys)
api(ST, "ok: robustness, 2 seeds, 1 evaluation",
    f"r = c.study.robustness(R, 90, seeds=(0, 1), {TINY}); result = len(r['runs']), 2", "ok",
    check=chk_eq)
for args, keys in [("seeds=5", ["seeds"]), ("seeds=[-1]", ["seed"]), ("seeds=['a']", ["seed"])]:
    api(ST, f"robustness({args})", f"result = c.study.robustness(R, 90, {TINY}, {args})",
        keys=keys)
CR = "c.study.compare_rings(R, [('circular-42', CIRC), ('rn90', c.paper_optimum(90))], 90, " \
     "budget=1, threads=1, progress=False"
api(ST, "ok: compare_rings, budget 1",
    f"rows = {CR}); result = len(rows) == 2 and all(np.isfinite(r['mean_crank_power_W']) "
    "for r in rows), True", "ok", check=chk_eq)
for args, keys in [("budget=0", ["budget", "got 0"]), ("budget='1'", ["budget", "got '1' "]),
                   ("ring_method='nope'", ["method"]), ("method='nope'", ["method"]),
                   ("start='x'", ["start", "excitation"])]:
    api(ST, f"compare_rings(..., {args})",  # the budget's own name or value
        f"result = c.study.compare_rings(R, [('circular-42', CIRC)], 90, threads=1, "
        f"progress=False, **{{'budget': 1, **dict({args})}})", keys=keys)
for val, keys in [("5", ["ring_list"]), ("[CIRC]", ["ring_list", "pair"]),
                  ("[('x', 'notaring')]", ["ring must", "notaring"])]:
    api(ST, f"compare_rings(ring_list={val})",
        f"result = c.study.compare_rings(R, {val}, 90, budget=1, threads=1, progress=False)",
        keys=keys)
api(ST, "ok: parallel.simulate_task",
    "from chainopt import parallel as pl; result = pl.simulate_task({'cycles': 1})"
    "['mean_crank_power']", "ok", check=chk_power)
api(ST, "ok: parallel.run_study of 2 tasks in threads",
    "from chainopt import parallel as pl; from concurrent.futures import ThreadPoolExecutor; "
    "ex = ThreadPoolExecutor(2); rs = pl.run_study(pl.grid(cadence_rpm=[60, 90], cycles=1), "
    "executor=ex); result = [np.isfinite(r['mean_crank_power']) for r in rs], [True, True]",
    "ok", check=chk_eq)
for val, keys in [("5", ["task"]), ("{'bogus': 1}", ["bogus"]), ("{'tau_factor': 0}", ["tau_factor"]),
                  ("{'excitation': 'abc'}", ["excitation"]), ("{'ring': 'x'}", ["ring"]),
                  ("{'cadence_rpm': 'x'}", ["cadence"]), ("{'rider': 'x'}", ["rider"]),
                  ("{'hip_x': float('nan')}", ["hip_x"]), ("{'rtol': 1e-3}", ["rtol"])]:
    api(ST, f"parallel.simulate_task({val})",
        f"from chainopt import parallel as pl; result = pl.simulate_task({val})", keys=keys)
api(ST, "parallel.grid(a=np.zeros((2, 2)))",
    "from chainopt import parallel as pl; result = pl.grid(a=np.zeros((2, 2)))", keys=["axis"])
api(ST, "ok: parallel.optimal_ring_task, 1 evaluation",
    "from chainopt import parallel as pl; "
    "result = pl.optimal_ring_task({'max_evals': 1, 'cycles': 1})['optimal_W']", "ok",
    check=chk_power)
api(ST, "joint_ranges.compare(5)", "result = c.joint_ranges.compare(5)", keys=["res", "SimResult"])
api(ST, "joint_ranges.kinematic_bound('R')", "result = c.joint_ranges.kinematic_bound('R')",
    keys=["rider"])
api(ST, "joint_ranges.violation('x')", "result = c.joint_ranges.violation('x')",
    keys=["angles"])
api(ST, "study.knee_loads(5)", "result = c.study.knee_loads(5)", keys=["res", "SimResult"])

T = "tolerances"
CLASS_DOC[T] = "rtol/atol of simulate, gradient, optimize, simulate_task (cap RTOL_MAX = " \
               "ATOL_MAX = 1e-4), the energy residual"
api(T, "ok: rtol = atol = RTOL_MAX simulates accurately",
    "r = c.simulate(R, CIRC, cycles=1, rtol=c.RTOL_MAX, atol=c.ATOL_MAX); "
    "result = r.accurate and r.energy_residual <= c.ENERGY_RESIDUAL_MAX, True", "ok", check=chk_eq)
api(T, "ok: RTOL_MAX power within 1.1e-3 of rtol 1e-8",
    "result = (c.simulate(R, c.paper_optimum(90), cycles=1, rtol=1e-4, atol=1e-4).mean_crank_power,"
    " c.simulate(R, c.paper_optimum(90), cycles=1, rtol=1e-8, atol=1e-8).mean_crank_power)", "ok",
    check=chk_close(1.1e-3))
for fn, pre in [("simulate", "c.simulate(R, CIRC, cycles=1, "),
                ("gradient", f"c.gradient(R, 90, {X40}, 'circular', cycles=1, "),
                ("optimize", "c.optimize(R, 90, 'circular', 'sa', max_evals=2, cycles=1, threads=1, ")]:
    for name in ("rtol", "atol"):
        for val in ("1.0001e-4", "1e-3", "1", "0", "-1e-5", "float('nan')", "float('inf')",
                    "'1e-5'", "True", "1e-14"):
            if fn == "optimize" and val == "True":
                continue
            api(T, f"{fn}({name}={val})", f"result = {pre}{name}={val})", keys=[name])
api(T, "simulate(rtol=1e-13): the tightest accepted", "result = c.simulate(R, CIRC, cycles=1, "
    "rtol=1e-13, atol=1e-13)", "either", check=chk_sim, keys=["cvode", "step"], timeout=60)
api(T, "simulate(atol=None)", "result = c.simulate(R, CIRC, cycles=1, atol=None)", keys=["atol"])
api(T, "ok: optimize(rtol=1e-4)", "result = c.optimize(R, 90, 'circular', 'sa', max_evals=2, "
    "cycles=1, threads=1, rtol=1e-4)", "ok", check=chk_opt(2))
api(T, "parallel.simulate_task(atol=1e-2)",
    "from chainopt import parallel as pl; result = pl.simulate_task({'cycles': 1, 'atol': 1e-2})",
    keys=["atol"])

A = "angles"
CLASS_DOC[A] = "periodic and huge angle arguments (reduced mod 360, rejected above 1e9 deg)"
for k in (1, -1, 1000, -2777777):
    api(A, f"ellipse(1.29, 91.8 + 360 x {k}) = ellipse(1.29, 91.8)",
        f"result = c.Chainring.ellipse(1.29, 91.8 + 360 * {k}).orientation_deg, "
        "c.Chainring.ellipse(1.29, 91.8).orientation_deg", "ok", check=chk_close(1e-9 * abs(k) + 1e-12))
api(A, "ellipse(1.29, 1e9): accepted, orientation 1e9 mod 180",
    "result = c.Chainring.ellipse(1.29, 1e9).orientation_deg, 1e9 % 180.0", "ok",
    check=chk_close(1e-9))
for fn, keys in [("c.Chainring.ellipse(1.29, 1e9 + 1)", ["orientation_deg"]),
                 ("c.Chainring.ellipse(1.29, 1e20)", ["orientation_deg"]),
                 ("c.Chainring.ellipse(1.29, -1e20)", ["orientation_deg"]),
                 ("c.Chainring.superellipse(1.2, 1, 1, 1, 1e12)", ["phi_deg"]),
                 ("c.Chainring.eccentric(0.01, 1e15)", ["direction_deg"]),
                 ("c.Chainring.from_support([1, 0.05], phi_deg=1e10)", ["phi_deg"]),
                 (f"c.Chainring.from_points({PTS}, crank_arm_deg=1e10)", ["crank_arm_deg"]),
                 ("c.Chainring(1.2, 1, phi=1e8)", ["phi"]),
                 ("c.paper_optimum(90).radius(0.0, run_angle_deg=1e10)", ["run_angle_deg"]),
                 ("c.paper_optimum(90).outline_world(crank_angle_deg=1e10)", ["crank_angle_deg"]),
                 ("c.paper_optimum(90).crank_kinematics(90, run_angle_deg=1e12)", ["run_angle_deg"]),
                 ("c.simulate(R, c.paper_optimum(90), cycles=1, run_angle_deg=1e20)", ["run_angle_deg"]),
                 ("c.paper_optimum(90).crank_motion(0.1, 90, theta0_deg=1e20)", ["theta0_deg"]),
                 ("c.export.tooth_layout(c.paper_optimum(90), first_seat_deg=1e20)", ["first_seat_deg"]),
                 ("c.export.export_svg(CIRC, 'x.svg', bcd_mm=100, bolt_offset_deg=1e20)", ["bolt_offset_deg"]),
                 ("c.Rider.default(pedal_angle0_deg=1e20)", ["pedal_angle0_deg"]),
                 ("c.Rider.default(pelvis_tilt_deg=1e20)", ["pelvis_tilt_deg"])]:
    api(A, fn.replace("c.", "", 1).replace(PTS, "PTS"), f"result = {fn}", keys=keys)
api(A, "simulate(run_angle_deg=360) = run_angle_deg=0",
    "result = (c.simulate(R, c.paper_optimum(90), cycles=1, run_angle_deg=360).mean_crank_power, "
    "c.simulate(R, c.paper_optimum(90), cycles=1, run_angle_deg=0).mean_crank_power)", "ok",
    check=chk_close(1e-6))
api(A, "radius(run_angle_deg=720) = radius(run_angle_deg=0)",
    "r = c.paper_optimum(90); result = r.radius(1.0, run_angle_deg=720), r.radius(1.0)", "ok",
    check=chk_close(1e-12))
api(A, "outline_world(crank_angle_deg=-360) = outline_world(0)",
    "r = c.paper_optimum(90); result = float(np.max(np.abs(r.outline_world(crank_angle_deg=-360)"
    " - r.outline_world()))) < 1e-15, True", "ok", check=chk_eq)
api(A, "Rider(pedal_angle0_deg=180) and -180 are the same direction",
    "result = c.Rider.default(pedal_angle0_deg=-180).pedal_angle0_deg, "
    "c.Rider.default(pedal_angle0_deg=180).pedal_angle0_deg", "ok", check=chk_eq)

B = "budgets"
CLASS_DOC[B] = "optimize(max_evals=k): nfev <= k for every method, k = 0..4, chains > budget"
METHODS = ["sa", "pipeline", "pipeline:sa+LN_BOBYQA", "pipeline:sa+LD_SLSQP",
           "pipeline:GN_ISRES+LN_COBYLA", "pipeline:GN_DIRECT_L+LD_MMA", "multistart:LD_SLSQP",
           "multistart:LD_LBFGS", "GN_CRS2_LM", "GN_ISRES", "GN_ESCH", "GN_DIRECT_L",
           "G_MLSL_LDS", "LN_BOBYQA", "LN_SBPLX", "LN_COBYLA", "LD_SLSQP", "LD_MMA", "LD_LBFGS"]
for m in METHODS:
    api(B, f"{m}, max_evals=0",
        f"result = c.optimize(R, 90, 'circular', {m!r}, max_evals=0, cycles=1, threads=1)",
        keys=["max_evals"])
    for k in (1, 2, 3, 4):
        api(B, f"{m}, max_evals={k}",
            f"result = c.optimize(R, 90, 'circular', {m!r}, max_evals={k}, cycles=1, threads=1)",
            "either", check=chk_opt(k), errors=("OptimizationError",),
            keys=["evaluations failed", "evaluated no point"], err_check=err_budget(k))
for m, k, extra in [("sa", 50, "chains=64"), ("sa", 3, "chains=8"), ("sa", 1, "chains=1024"),
                    ("pipeline:sa+LN_BOBYQA", 4, "chains=16"), ("pipeline:sa+LN_BOBYQA", 1, "chains=3"),
                    ("sa", 7, "ring='free', chains=3"), ("pipeline:sa+LN_BOBYQA", 5, "ring='free'"),
                    ("LN_BOBYQA", 3, "ring='free'"), ("GN_CRS2_LM", 2, "ring='free'"),
                    ("multistart:LD_MMA", 2, "ms_options={'starts': 8}"),
                    ("sa", 9, "sa_options={'ns': 1, 'nt': 1}")]:
    ring = "" if "ring=" in extra else "ring='circular', "
    api(B, f"{m}, max_evals={k}, {extra}",
        f"result = c.optimize(R, 90, method={m!r}, max_evals={k}, cycles=1, threads=1, {ring}{extra})",
        "ok", check=chk_opt(k), timeout=90)
api(B, "sa, max_evals=4, checkpoint: nfev <= 4 and the saved result is the same",
    "a = c.optimize(R, 90, 'circular', 'sa', max_evals=4, cycles=1, threads=1, checkpoint='b.ckpt');"
    " b = c.optimize(R, 90, 'circular', 'sa', max_evals=4, cycles=1, threads=1, "
    "checkpoint='b.ckpt', resume=True); result = (a.nfev, a.mean_crank_power) == "
    "(b.nfev, b.mean_crank_power) and a.nfev <= 4, True", "ok", check=chk_eq)

K = "checkpoints"
CLASS_DOC[K] = "tampered/corrupt checkpoints (resume must raise CheckpointError), resume=False " \
               "over a corrupt file, two writers, unwritable paths, kill -9 and resume"
CKE = dict(errors=("CheckpointError",), helpers=CK_HELPERS)
api(K, "ok: resume of an unfinished SA state = uninterrupted run",
    "t, full = base_text(); write('u.ckpt', t); result = resume('u.ckpt'), full", "ok",
    check=chk_nfev_pair, helpers=CK_HELPERS)
api(K, "ok: resume of a finished run returns it at once",
    "t, full = base_text('finished'); write('f.ckpt', t); result = resume('f.ckpt'), full", "ok",
    check=chk_nfev_pair, helpers=CK_HELPERS)
for cid, make, keys in [
        ("truncated to half", "t[:len(t) // 2]", ["cannot be read"]),
        ("truncated to 10 bytes", "t[:10]", ["cannot be read"]),
        ("empty file", "''", ["cannot be read"]),
        ("binary garbage", "bytes(range(256))", ["cannot be read"]),
        ("a JSON list", "'[1, 2]'", ["not a chainopt checkpoint"]),
        ("wrong format name", "edit_raw(t, lambda d: d.update(format='other'))",
         ["not a chainopt checkpoint"]),
        ("version 1", "edit_raw(t, lambda d: d.update(version=1))", ["version"]),
        ("version 3", "edit_raw(t, lambda d: d.update(version=3))", ["version"]),
        ("version '2'", "edit_raw(t, lambda d: d.update(version='2'))", ["version"]),
        ("entries missing", "edit_raw(t, lambda d: d.pop('entries'))", ["entries", "damaged"]),
        ("nfev edited (not re-signed)",
         "edit_raw(t, lambda d: entry0(d)['state']['sa']['objective'].update(nfev=3))",
         ["modified"]),
        ("a number in the points edited (not re-signed)",
         "edit_raw(t, lambda d: entry0(d)['state']['sa']['anneal']['X']['__ndarray__'][0]"
         ".__setitem__(0, 0.5))", ["modified"]),
        ("NaN temperature (not re-signed)",
         "edit_raw(t, lambda d: entry0(d)['state']['sa']['anneal']['T']['__ndarray__']"
         ".__setitem__(0, float('nan')))", ["modified"]),
        ("NaN temperature (re-signed)",
         "edit_state(t, lambda st: st['sa']['anneal']['T'].__setitem__(0, float('nan')))",
         ["nan", "T["]),
        ("negative temperature (re-signed)",
         "edit_state(t, lambda st: st['sa']['anneal']['T'].__setitem__(0, -1.0))", ["T["]),
        ("point outside the bounds (re-signed)",
         "edit_state(t, lambda st: st['sa']['anneal']['X'].__setitem__((0, 0), 1e6))", ["X["]),
        ("temperatures of 5 chains (re-signed)",
         "edit_state(t, lambda st: st['sa']['anneal'].update(T=np.ones(5)))", ["shape"]),
        ("nfev a string (re-signed)",
         "edit_state(t, lambda st: st['sa']['anneal'].update(nfev='7'))", ["nfev"]),
        ("objective nfev beyond the budget (re-signed)",
         "edit_state(t, lambda st: st['sa']['objective'].update(nfev=10**9))", ["nfev"]),
        ("settings edited (re-signed)",
         "edit_raw(t, lambda d: entry0(d)['settings'].update(seed=5), sign=True)", ["settings"]),
        ("entry moved to another key",
         "edit_raw(t, lambda d: d.update(entries={'0' * 32: entry0(d)}))", ["intact entry"]),
        ("deeply nested JSON", "'[' * 100000 + ']' * 100000", ["cannot be read", "checkpoint"])]:
    api(K, f"resume: {cid}",
        f"t, _ = base_text(); write('t.ckpt', {make}); result = resume('t.ckpt')",
        keys=keys, **CKE)
for cid, make, keys in [
        ("finished: power edited (not re-signed)",
         "edit_raw(t, lambda d: entry0(d)['state']['done'].update(mean_crank_power=900.0))",
         ["modified"]),
        ("finished: x of 39 values (re-signed)",
         "edit_state(t, lambda st: st['done'].update(x=np.zeros(39)))", ["shape", "x"]),
        ("finished: NaN power (re-signed)",
         "edit_state(t, lambda st: st['done'].update(mean_crank_power=float('nan')))",
         ["mean_crank_power", "nan"])]:
    api(K, f"resume: {cid}",
        f"t, _ = base_text('finished'); write('t.ckpt', {make}); result = resume('t.ckpt')",
        keys=keys, **CKE)
api(K, "resume=False over a truncated file: set aside as .bad, run ok",
    "t, full = base_text(); write('t.ckpt', t[:100]); r = c.optimize(R, 90.0, checkpoint='t.ckpt',"
    " checkpoint_every=0, **SA_KW); result = (os.path.exists('t.ckpt.bad') and "
    "r.mean_crank_power == full.mean_crank_power and resume('t.ckpt').nfev == r.nfev), True",
    "ok", check=chk_eq, warn="unreadable", helpers=CK_HELPERS)
api(K, "resume=False twice over corrupt files: .bad and .bad.1",
    "write('t.ckpt', 'x'); c.optimize(R, 90.0, checkpoint='t.ckpt', **SA_KW); "
    "write('t.ckpt', 'y'); c.optimize(R, 90.0, checkpoint='t.ckpt', **SA_KW); "
    "result = sorted(f for f in os.listdir('.') if f.startswith('t.ckpt')), "
    "['t.ckpt', 't.ckpt.bad', 't.ckpt.bad.1']", "ok", check=chk_eq, warn="unreadable",
    helpers=CK_HELPERS)
api(K, "resume=False over a version-1 file: set aside",
    "t, _ = base_text(); write('t.ckpt', edit_raw(t, lambda d: d.update(version=1))); "
    "c.optimize(R, 90.0, checkpoint='t.ckpt', **SA_KW); result = os.path.exists('t.ckpt.bad'), True",
    "ok", check=chk_eq, warn="version", helpers=CK_HELPERS)
api(K, "resume with other settings: warns and starts afresh",
    "t, _ = base_text(); write('t.ckpt', t); r = resume('t.ckpt', seed=3); "
    "result = r.nfev <= 24 and np.isfinite(r.mean_crank_power), True", "ok", check=chk_eq,
    warn="seed", helpers=CK_HELPERS)
api(K, "ok: resume=True without a file starts afresh",
    "r = resume('new.ckpt'); result = r.nfev <= 24 and os.path.exists('new.ckpt'), True", "ok",
    check=chk_eq, helpers=CK_HELPERS)
api(K, "checkpoint is a folder", "os.mkdir('d.ckpt'); result = resume('d.ckpt')",
    keys=["folder"], **CKE)
api(K, "checkpoint is a folder (resume=False)",
    "os.mkdir('d.ckpt'); result = c.optimize(R, 90.0, checkpoint='d.ckpt', **SA_KW)",
    keys=["folder"], **CKE)
api(K, "checkpoint under a regular file (unwritable)",
    "open('afile', 'w').close(); result = c.optimize(R, 90.0, checkpoint='afile/x.ckpt', **SA_KW)",
    keys=["afile"], **CKE)
api(K, "checkpoint=''", "result = c.optimize(R, 90.0, checkpoint='', **SA_KW)",
    errors=FAMILY, keys=["checkpoint"], helpers=CK_HELPERS)
api(K, "ok: checkpoint in new nested folders is created",
    "r = c.optimize(R, 90.0, checkpoint='a/b/c.ckpt', **SA_KW); "
    "result = os.path.exists('a/b/c.ckpt'), True", "ok", check=chk_eq, helpers=CK_HELPERS)
api(K, "ok: the lock is released after a run (a second run may write)",
    "c.optimize(R, 90.0, checkpoint='l.ckpt', **SA_KW); c.optimize(R, 90.0, checkpoint='l.ckpt', "
    "**{**SA_KW, 'seed': 1}); result = os.path.exists('l.ckpt.lock'), False", "ok", check=chk_eq,
    helpers=CK_HELPERS)
api(K, "two writers, threads of one process",
    "import threading, time; box = {}\n"
    "def first():\n"
    "    try:\n"
    "        box['r'] = c.optimize(R, 90.0, checkpoint='w.ckpt', **{**SA_KW, 'max_evals': 150})\n"
    "    except BaseException as e:\n"
    "        box['e'] = e\n"
    "th = threading.Thread(target=first); th.start()\n"
    "while not os.path.exists('w.ckpt.lock') and th.is_alive(): time.sleep(0.01)\n"
    "try:\n"
    "    result = c.optimize(R, 90.0, checkpoint='w.ckpt', **{**SA_KW, 'seed': 1})\n"
    "finally:\n"
    "    th.join()\n", keys=["in use"], **CKE)
api(K, "two writers, two processes",
    "import subprocess, sys, time\n"
    "holder = subprocess.Popen([sys.executable, '-c', 'import chainopt as c; "
    "c.optimize(c.Rider.default(), 90.0, ring=\"circular\", max_evals=10**6, cycles=1, threads=1,"
    " checkpoint=\"w.ckpt\")'])\n"
    "try:\n"
    "    t0 = time.time()\n"
    "    while not os.path.exists('w.ckpt.lock') and time.time() - t0 < 30: time.sleep(0.05)\n"
    "    time.sleep(0.3)\n"
    "    result = c.optimize(R, 90.0, checkpoint='w.ckpt', **SA_KW)\n"
    "finally:\n"
    "    holder.kill(); holder.wait()\n", keys=["in use"], exclusive=True, **CKE)
api(K, "kill -9 mid-run, then resume = uninterrupted run (stale lock taken over)",
    "import subprocess, sys, time, signal\n"
    "KW = dict(ring='circular', method='sa', max_evals=60, seed=0, cycles=1, threads=1, progress=False)\n"
    "p = subprocess.Popen([sys.executable, '-c', 'import chainopt as c; c.optimize(c.Rider.default(),"
    " 90.0, checkpoint=\"k.ckpt\", checkpoint_every=0, **%r)' % KW])\n"
    "try:\n"
    "    t0 = time.time()\n"
    "    while time.time() - t0 < 40:\n"
    "        try:\n"
    "            if state_of(read('k.ckpt'))['sa']['objective']['nfev'] >= 20: break\n"
    "        except (OSError, ValueError, KeyError): pass\n"
    "        time.sleep(0.01)\n"
    "    os.kill(p.pid, signal.SIGKILL)\n"
    "finally:\n"
    "    p.wait()\n"
    "killed_mid = 'done' not in state_of(read('k.ckpt'))\n"
    "a = c.optimize(R, 90.0, checkpoint='k.ckpt', resume=True, checkpoint_every=0, **KW)\n"
    "b = c.optimize(R, 90.0, **KW)\n"
    "assert killed_mid, 'the run ended before it was killed'\n"
    "result = a, b\n", "ok", check=chk_nfev_pair, exclusive=True, helpers=CK_HELPERS, timeout=90)
api(K, "anneal(): corrupt checkpoint file on resume",
    "from chainopt.anneal import anneal\n"
    "f = lambda X: -np.sum((X - 0.3) ** 2, axis=1)\n"
    "anneal(f, np.full(3, 0.5), np.zeros(3), np.ones(3), max_evals=40, checkpoint='a.ckpt')\n"
    "t = read('a.ckpt'); write('a.ckpt', t[: len(t) // 2])\n"
    "result = anneal(f, np.full(3, 0.5), np.zeros(3), np.ones(3), max_evals=40, "
    "checkpoint='a.ckpt', resume=True)", keys=["cannot be read"], **CKE)


# =============================================================================== CLI classes
def _out_has(*words):
    def check(out, err, d):
        ok = all(w in out for w in words)
        return ok, f"stdout has {words}: {ok}"
    return check


def _json_out(fn):
    def check(out, err, d):
        try:
            j = json.loads(out)
        except ValueError as exc:
            return False, f"stdout is not JSON: {exc}"
        return fn(j, d)
    return check


def _finite_ok(j, d):
    import math
    p = j.get("mean_crank_power_W")
    return (isinstance(p, float) and math.isfinite(p) and 50 < p < 3000,
            f"mean_crank_power_W {p!r}")


def _no_nan(out, err, d):
    bad = re.findall(r"\b(nan|inf)\b", out, flags=re.I)
    return not bad, f"non-finite numbers in the output: {bad[:3]}" if bad else "finite output"


def _files(*names):
    def check(out, err, d):
        missing = [n for n in names if not os.path.exists(os.path.join(d, n))]
        return not missing, f"missing {missing}" if missing else f"wrote {list(names)}"
    return check


RESULT_JSON = ("import json, chainopt as c\n"
               "d = {a: {'x': c.DesignSpace(a).circle_start().tolist()} for a in ('free', 'circular')}\n"
               "json.dump(d, open('result.json', 'w'))\n")
AFILE = "open('afile', 'w').close()\n"

CR_ = "cli_ring"
CLASS_DOC[CR_] = "chainopt ring: bad values, huge rings, unwritable outputs"
cli(CR_, "ok: default circle", ["ring"], 0, check=_out_has("perimeter"))
cli(CR_, "ok: --json", ["ring", "--paper", "60", "--json"], 0,
    check=_json_out(lambda j, d: (abs(j["ratio"] - 1.35) < 1e-9, f"ratio {j['ratio']}")))
cli(CR_, "ok: ratio-100 ellipse", ["ring", "--ratio", "100", "--orientation", "0"], 0, check=_no_nan)
cli(CR_, "ok: 100000 teeth described", ["ring", "--teeth", "100000"], 0, check=_no_nan)
cli(CR_, "ok: --cadence 400", ["ring", "--cadence", "400"], 0, check=_no_nan)
cli(CR_, "ok: --export rn.csv", ["ring", "--paper", "90", "--export", "rn.csv"], 0,
    check=_files("rn.csv"))
cli(CR_, "ok: --plot", ["ring", "--paper", "90", "--plot", "--out", "o"], 0,
    check=_files("o/ring.png"))
for args, keys in [(["--ratio", "0.5", "--orientation", "0"], ["ratio"]),
                   (["--ratio", "100.5", "--orientation", "0"], ["ratio"]),
                   (["--ratio", "nan", "--orientation", "0"], ["ratio"]),
                   (["--ratio", "inf", "--orientation", "0"], ["ratio"]),
                   (["--ratio", "abc", "--orientation", "0"], ["--ratio"]),
                   (["--ratio", "1.2"], ["--orientation"]),
                   (["--ratio", "1.2", "--orientation", "1e20"], ["orientation"]),
                   (["--ratio", "1.2", "--orientation", "nan"], ["orientation"]),
                   (["--teeth", "5"], ["teeth"]), (["--teeth", "-1"], ["teeth"]),
                   (["--teeth", "4.5"], ["--teeth"]), (["--cadence", "0"], ["cadence"]),
                   (["--cadence", "-1"], ["cadence"]), (["--cadence", "nan"], ["cadence"]),
                   (["--cadence", "inf"], ["cadence"]), (["--library", "nope"], ["nope"]),
                   (["--paper", "75"], ["--paper"]),
                   (["--superellipse", "1", "1", "3", "1", "0"], ["n1"]),
                   (["--superellipse", "1", "1", "1", "1"], ["--superellipse"]),
                   (["--superellipse", "0", "1", "1", "1", "0"], ["a "]),
                   (["--library", "osymetric", "--mode", "paper"], ["paper"]),
                   (["--mode", "x"], ["--mode"]), (["--export", "x.txt"], ["x.txt"]),
                   (["--export", "big.svg", "--teeth", "100000"], ["teeth"]),
                   (["--export", "big.dxf", "--teeth", "100000"], ["teeth"]),
                   (["--bogus"], ["--bogus", "unrecognized"]),
                   (["--ratio", "1.2", "--orientation", "0", "--paper", "90"], ["not allowed"])]:
    cli(CR_, "ring " + " ".join(args), ["ring", *args], 2, keys=keys)
cli(CR_, "ring --cadence 1e308", ["ring", "--cadence", "1e308"], (0, 2), check=_no_nan,
    keys=["cadence"])
cli(CR_, "ring --export under a regular file", ["ring", "--export", "afile/x.svg"], 1,
    setup=AFILE, keys=["afile"])
cli(CR_, "ring --export to a folder", ["ring", "--export", "d.svg"], 1,
    setup="import os; os.mkdir('d.svg')\n", keys=["d.svg"])
cli(CR_, "ring --plot --out under a regular file", ["ring", "--plot", "--out", "afile/o"], 1,
    setup=AFILE, keys=["afile"])

CS = "cli_simulate"
CLASS_DOC[CS] = "chainopt simulate: impossible cadences, bad values and files"
SIMC = ["simulate", "--cycles", "1", "--no-plot"]
cli(CS, "ok: ellipse, 1 cycle, --json", SIMC + ["--ratio", "1.29", "--orientation", "91.8", "--json"],
    0, check=_json_out(_finite_ok))
cli(CS, "ok: --from-result (synthetic result.json)", SIMC + ["--from-result", "result.json", "--json"],
    0, setup=RESULT_JSON, check=_json_out(_finite_ok))
cli(CS, "ok: --csv and the figure", ["simulate", "--cycles", "1", "--csv", "--out", "o"], 0,
    check=_files("o/cycle.csv", "o/cycle.png"))
cli(CS, "ok: --library q-ring-ocp3", SIMC + ["--library", "q-ring-ocp3", "--json"], 0,
    check=_json_out(_finite_ok))
cli(CS, "simulate --cadence 400 (leg cannot follow)", SIMC + ["--cadence", "400"], (0, 1),
    keys=["cvode", "reach"], check=_no_nan)
cli(CS, "simulate ratio-100 ellipse", SIMC + ["--ratio", "100", "--orientation", "90"], (0, 1),
    keys=["cvode", "reach"], check=_no_nan)
for args, keys in [(["--cadence", "401"], ["cadence"]), (["--cadence", "0"], ["cadence"]),
                   (["--cadence", "-90"], ["cadence"]), (["--cadence", "nan"], ["cadence"]),
                   (["--cycles", "0"], ["cycles"]), (["--cycles", "-1"], ["cycles"]),
                   (["--cycles", "x"], ["--cycles"]), (["--samples", "0"], ["samples"]),
                   (["--rtol", "1e-3"], ["rtol"]), (["--rtol", "0"], ["rtol"]),
                   (["--rtol", "nan"], ["rtol"]), (["--rtol", "-1e-5"], ["rtol"]),
                   (["--rider", "missing.osim"], ["missing.osim"]),
                   (["--from-result", "missing.json"], ["missing.json"]),
                   (["--arm", "both"], ["--arm"]), (["--library", "nope"], ["nope"])]:
    cli(CS, "simulate " + " ".join(args), SIMC + args, 2, keys=keys)
cli(CS, "simulate --rider (a folder)", SIMC + ["--rider", "m.osim"], 2,
    setup="import os; os.mkdir('m.osim')\n", keys=["m.osim"])
cli(CS, "simulate --rider (not XML)", SIMC + ["--rider", "bad.osim"], (1, 2),
    setup="open('bad.osim', 'w').write('hello')\n", keys=["bad.osim"])
for name, content, keys in [
        ("truncated JSON", "{\"free\": {\"x\": [0.1,", ["r.json"]),
        ("a JSON list", "[\"free\"]", ["r.json", "arm"]),
        ("arm not an object", "{\"free\": 5}", ["r.json", "arm", "free"]),
        ("x null", "{\"free\": {\"x\": null}}", ["r.json", "x must", "design vector"]),
        ("x of 3 values", "{\"free\": {\"x\": [1, 2, 3]}}", ["r.json", "shape"]),
        ("x of strings", "{\"free\": {\"x\": [\"a\", \"b\"]}}", ["r.json", "x must"]),
        ("x of NaN", "{\"free\": {\"x\": [NaN, NaN, NaN, NaN, NaN, NaN, NaN, NaN, NaN, NaN, NaN, "
         "NaN, NaN, NaN, NaN, NaN, NaN, NaN, NaN, NaN, NaN, NaN, NaN, NaN, NaN, NaN, NaN, NaN, "
         "NaN, NaN, NaN, NaN, NaN, NaN, NaN, NaN, NaN, NaN, NaN, NaN]}}", ["r.json", "finite"]),
        ("no arm free", "{\"circular\": {\"x\": []}}", ["r.json", "free"]),
        ("binary garbage", None, ["r.json"])]:
    setup = ("open('r.json', 'wb').write(bytes(range(256)))\n" if content is None else
             f"open('r.json', 'w').write({content!r})\n")
    cli(CS, f"simulate --from-result: {name}", SIMC + ["--from-result", "r.json"], 2,
        setup=setup, keys=keys)
cli(CS, "simulate --out under a regular file", ["simulate", "--cycles", "1", "--out", "afile/o"], 1,
    setup=AFILE, keys=["afile"])
cli(CS, "simulate --csv --out is a file", ["simulate", "--cycles", "1", "--csv", "--no-plot",
                                            "--out", "afile"], 1, setup=AFILE, keys=["afile"])

CC = "cli_compare"
CLASS_DOC[CC] = "chainopt compare: ring files (comma CSV and others), bad keys and values"
CMP = ["compare", "--budget", "1", "--threads", "1", "--out", "o"]
cli(CC, "ok: comma CSV from `chainopt export`", CMP + ["--rings", "rn90.csv", "--json"], 0,
    setup="import chainopt as c; c.export.export_csv(c.paper_optimum(90), 'rn90.csv')\n",
    check=_json_out(lambda j, d: (len(j["ranking"]) == 2 and all(
        abs(r["ratio"] - (1.29 if r["key"] == "rn90.csv" else 1.0)) < 2e-3 for r in j["ranking"]),
        f"rows {[(r['key'], r['ratio'], r['mean_crank_power_W']) for r in j['ranking']]}")),
    timeout=90)
cli(CC, "ok: whitespace-separated file", CMP + ["--rings", "ws.txt", "circular-42", "--json"], 0,
    setup="import numpy as np, chainopt as c\n"
          "np.savetxt('ws.txt', c.paper_optimum(60).outline(360) * 1e3)\n",
    check=_json_out(lambda j, d: (len(j["ranking"]) == 2, f"{len(j['ranking'])} rows")), timeout=90)
cli(CC, "ok: two library keys", CMP + ["--rings", "circular-42", "rn08-90"], 0,
    check=_files("o/ranking.csv", "o/ranking.json", "o/ranking.png"), timeout=90)
for name, setup, keys in [
        ("empty file", "open('e.csv', 'w').close()\n", ["e.csv"]),
        ("binary garbage", "open('g.csv', 'wb').write(bytes(range(256)) * 8)\n", ["g.csv"]),
        ("3 points", "open('p.csv', 'w').write('85,0\\n0,85\\n-85,0\\n')\n", ["p.csv", "points"]),
        ("semicolon-separated", "import numpy as np, chainopt as c\n"
         "np.savetxt('s.csv', c.paper_optimum(90).outline(90) * 1e3, delimiter=';')\n", ["s.csv"]),
        ("header line without #", "import numpy as np, chainopt as c\n"
         "np.savetxt('h.csv', c.paper_optimum(90).outline(90) * 1e3, delimiter=',', "
         "header='x,y', comments='')\n", ["h.csv"]),
        ("a concave outline", "import numpy as np\n"
         "t = np.linspace(0, 2 * np.pi, 90, endpoint=False); r = 85 * (1 + 0.3 * np.cos(4 * t))\n"
         "np.savetxt('cc.csv', np.c_[r * np.cos(t), r * np.sin(t)], delimiter=',')\n",
         ["cc.csv", "convex"]),
        ("one column", "open('one.csv', 'w').write('\\n'.join(str(i) for i in range(20)))\n",
         ["one.csv", "column"]),
        ("NaN in a row", "import numpy as np, chainopt as c\n"
         "p = c.paper_optimum(90).outline(90) * 1e3; p[5, 0] = np.nan\n"
         "np.savetxt('n.csv', p, delimiter=',')\n", ["n.csv", "finite"]),
        ("a folder", "import os; os.mkdir('dir.csv')\n", ["dir.csv"])]:
    fname = re.findall(r"'([\w.]+\.csv)'", setup)[0] if "csv" in setup else "?"
    cli(CC, f"compare --rings: {name}", CMP + ["--rings", fname], 2, setup=setup, keys=keys)
for args, keys in [(["--rings", "nope"], ["nope"]), (["--budget", "-1"], ["budget", "got -1"]),
                   (["--method", "nope"], ["method"]), (["--ring-method", "nope"], ["method"]),
                   (["--threads", "0"], ["threads"]), (["--cadence", "401"], ["cadence"]),
                   (["--cadence", "nan"], ["cadence"]), (["--start", "missing.json"], ["missing.json"]),
                   (["--arm", "x"], ["--arm"])]:
    cli(CC, "compare " + " ".join(args), CMP + args, 2, keys=keys)
cli(CC, "compare --cadence 400 (every evaluation fails)", CMP + ["--rings", "circular-42",
                                                                 "--cadence", "400"], 1,
    keys=["fail", "cvode", "reach"])
cli(CC, "compare --start: a JSON list", CMP + ["--start", "l.json"], 2,
    setup="open('l.json', 'w').write('[\"circular\"]')\n", keys=["l.json", "arm"])
cli(CC, "ok: compare --start result.json", CMP + ["--start", "ck.json", "--rings",
                                                                    "rn08-90"], 0,
    setup=RESULT_JSON + "import os; os.rename('result.json', 'ck.json')\n",
    check=_files("o/ranking.json"))
cli(CC, "compare --out under a regular file (checked first)",
    ["compare", "--budget", "100000", "--threads", "1", "--out", "afile/o"], 1, setup=AFILE,
    keys=["afile"], max_seconds=20)

CE = "cli_export"
CLASS_DOC[CE] = "chainopt export: tooth limit, file names, unwritable outputs"
cli(CE, "ok: svg", ["export", "x.svg", "--paper", "90"], 0, check=_files("x.svg"))
cli(CE, "ok: dxf of a library ring", ["export", "q.dxf", "--library", "q-ring-ocp3"], 0,
    check=_files("q.dxf"))
cli(CE, "ok: csv of a 100000-tooth ring", ["export", "big.csv", "--teeth", "100000"], 0,
    check=_files("big.csv"))
cli(CE, "ok: 200 teeth (the limit)", ["export", "t200.svg", "--teeth", "200"], 0,
    check=_files("t200.svg"))
cli(CE, "ok: --from-result", ["export", "m.dxf", "--from-result", "result.json"], 0,
    setup=RESULT_JSON, check=_files("m.dxf"))
cli(CE, "export a ratio-100 ellipse", ["export", "e100.svg", "--ratio", "100", "--orientation", "0"],
    (0, 1, 2), keys=["ratio", "teeth"], check=_files("e100.svg"))
for args, keys in [(["big.svg", "--teeth", "100000"], ["teeth", "200"]),
                   (["big.dxf", "--teeth", "100000"], ["teeth", "200"]),
                   (["t201.svg", "--teeth", "201"], ["teeth", "200"]),
                   (["x.txt"], ["x.txt"]), (["x"], ["'x'"]), (["x.SVG.bak"], ["x.svg.bak"]),
                   (["x.svg", "--teeth", "5"], ["teeth"]),
                   (["x.svg", "--from-result", "missing.json"], ["missing.json"]),
                   (["x.svg", "--ratio", "1.2"], ["--orientation"]), ([], ["file"])]:
    cli(CE, "export " + " ".join(args), ["export", *args], 2, keys=keys)
cli(CE, "export into a regular file's folder", ["export", "afile/x.svg"], 1, setup=AFILE,
    keys=["afile"])
cli(CE, "export to a folder", ["export", "d.dxf"], 1, setup="import os; os.mkdir('d.dxf')\n",
    keys=["d.dxf"])
cli(CE, "export --from-result: x of 3 values", ["export", "x.svg", "--from-result", "r.json"], 2,
    setup="open('r.json', 'w').write('{\"free\": {\"x\": [1, 2, 3]}}')\n", keys=["r.json", "shape"])

CO = "cli_optimize"
CLASS_DOC[CO] = "chainopt optimize: bad values, checkpoints, unwritable outputs, Ctrl-C"
OPT = ["optimize", "--budget", "1", "--threads", "1", "--out", "o"]
cli(CO, "ok: --budget 1 --json", OPT + ["--json"], 0,
    check=_json_out(lambda j, d: (all(j[a]["nfev"] <= 1 for a in ("circular", "free",
                                                                  "circular_first")),
                                  f"nfev {[j[a]['nfev'] for a in ('circular', 'free')]}")),
    timeout=90)
cli(CO, "ok: --checkpoint then --resume gives the same result",
    OPT + ["--checkpoint", "o.ckpt", "--resume", "--json"], 0,
    setup="import subprocess, sys\nsubprocess.run([sys.executable, '-m', 'chainopt', 'optimize', "
          "'--budget', '1', '--threads', '1', '--out', 'o0', '--checkpoint', 'o.ckpt'], "
          "check=True, capture_output=True)\n",
    check=lambda out, err, d: (json.loads(out)["free"]["mean_crank_power_W"] == json.load(
        open(os.path.join(d, "o0", "result.json")))["free"]["mean_crank_power_W"],
        "resumed free-arm power equals the first run's"), timeout=120, exclusive=True)
for args, keys in [(["--method", "nope"], ["method"]), (["--method", "pipeline:sa"], ["method"]),
                   (["--budget", "-1"], ["max_evals", "budget"]), (["--cadence", "401"], ["cadence"]),
                   (["--cadence", "0"], ["cadence"]), (["--cadence", "inf"], ["cadence"]),
                   (["--seed", "-1"], ["seed"]), (["--threads", "0"], ["threads"]),
                   (["--resume"], ["--checkpoint"]),
                   (["--method", "LD_SLSQP", "--checkpoint", "c.ckpt"], ["checkpoint", "gradient"]),
                   (["--rider", "missing.osim"], ["missing.osim"]), (["--budget", "1.5"], ["--budget"])]:
    cli(CO, "optimize " + " ".join(args), OPT + args, 2, keys=keys)
cli(CO, "optimize --cadence 400 (every evaluation fails)", OPT + ["--cadence", "400"], 1,
    keys=["fail", "cvode", "reach"])
cli(CO, "optimize --checkpoint is a folder", OPT + ["--checkpoint", "d.ckpt"], 1,
    setup="import os; os.mkdir('d.ckpt')\n", keys=["d.ckpt"])
cli(CO, "optimize --checkpoint under a regular file", OPT + ["--checkpoint", "afile/c.ckpt"], 1,
    setup=AFILE, keys=["afile"])
cli(CO, "optimize --resume over a truncated checkpoint", OPT + ["--checkpoint", "t.ckpt", "--resume"],
    1, setup="open('t.ckpt', 'w').write('{\"format\": \"chainopt-checkpoint\", \"vers')\n",
    keys=["t.ckpt", "cannot be read"])
cli(CO, "optimize --resume over a checkpoint of version 1", OPT + ["--checkpoint", "v.ckpt", "--resume"],
    1, setup="open('v.ckpt', 'w').write('{\"format\": \"chainopt-checkpoint\", \"version\": 1, "
             "\"entries\": {}}')\n", keys=["v.ckpt", "version"])
cli(CO, "ok: optimize over a corrupt checkpoint without --resume (set aside)",
    OPT + ["--checkpoint", "t.ckpt"], 0, setup="open('t.ckpt', 'w').write('garbage')\n",
    check=_files("t.ckpt.bad", "o/result.json"), timeout=90)
cli(CO, "optimize --out under a regular file (checked first)",
    ["optimize", "--budget", "100000", "--threads", "1", "--out", "afile/o"], 1, setup=AFILE,
    keys=["afile"], max_seconds=20)
cli(CO, "optimize --out is a file (checked first)",
    ["optimize", "--budget", "100000", "--threads", "1", "--out", "afile"], 1, setup=AFILE,
    keys=["afile"], max_seconds=20)
cli(CO, "optimize: Ctrl-C exits 130 without a traceback",
    ["optimize", "--budget", "100000", "--threads", "1", "--out", "o"], 130, sigint=4.0,
    keys=["interrupted"])

CP = "cli_reproduce_demo"
CLASS_DOC[CP] = "chainopt reproduce and demo, the bare command"
REPC = ["reproduce", "--cadences", "90", "--budget", "1", "--seeds", "1", "--no-sensitivity",
        "--threads", "1", "--out", "rp"]
cli(CP, "ok: reproduce at 90 rpm, budget 1", REPC, 0, check=_files("rp/summary.md", "rp/table1.csv"),
    timeout=90)
cli(CP, "ok: demo --budget 1", ["demo", "--budget", "1", "--out", "dm"], 0,
    check=_files("dm/demo_ring_90rpm.png"), timeout=90)
for args, keys in [(["--cadences", "abc"], ["--cadences"]), (["--cadences", "401"], ["cadence"]),
                   (["--cadences", "nan"], ["cadence"]), (["--seeds", "0"], ["seeds"]),
                   (["--seeds", "-1"], ["seeds"]), (["--budget", "-1"], ["budget", "max_evals"]),
                   (["--method", "nope"], ["method"]), (["--threads", "0"], ["threads"])]:
    cli(CP, "reproduce " + " ".join(args), REPC + args, 2, keys=keys)
# a study checkpoint that cannot be used is a runtime error (CheckpointError, exit 1), as for
# optimize --resume
cli(CP, "reproduce --resume over a truncated study checkpoint", REPC + ["--resume"], 1,
    setup="import os; os.makedirs('rp/checkpoints'); "
          "open('rp/checkpoints/ring-90rpm-seed0.json', 'w').write('{\"cadence_rpm\": 90, ')\n",
    keys=["ring-90rpm-seed0.json", "checkpoint"])
cli(CP, "reproduce --resume over a study checkpoint without its arms", REPC + ["--resume"], 1,
    setup="import os; os.makedirs('rp/checkpoints'); "
          "open('rp/checkpoints/ring-90rpm-seed0.json', 'w').write('{\"cadence_rpm\": 90}')\n",
    keys=["ring-90rpm-seed0.json", "checkpoint"])
cli(CP, "reproduce --out under a regular file (checked first)",
    ["reproduce", "--budget", "100000", "--threads", "1", "--out", "afile/rp"], 1, setup=AFILE,
    keys=["afile"], max_seconds=20)
cli(CP, "demo --budget 0", ["demo", "--budget", "0", "--out", "dm"], 2, keys=["max_evals", "budget"])
cli(CP, "demo --budget x", ["demo", "--budget", "x"], 2, keys=["--budget"])
cli(CP, "demo --out under a regular file", ["demo", "--out", "afile/dm"], 1, setup=AFILE,
    keys=["afile"], max_seconds=20)
cli(CP, "bare command: help, exit 2", [], 2, check=_out_has("usage"))
cli(CP, "unknown command", ["frobnicate"], 2, keys=["frobnicate", "invalid choice"])
cli(CP, "ok: --version", ["--version"], 0, check=_out_has("chainopt"))


# =============================================================================== running
def _cases_by_id():
    d = {}
    for case in CASES:
        key = f"{case.cls}/{case.id}"
        if key in d:
            raise SystemExit(f"duplicate case id {key}")
        d[key] = case
    return d


def run_case_here(key: str) -> int:
    """Run one API case in this process and print its outcome as a marked JSON line."""
    case = _cases_by_id()[key]
    out = {"status": None, "warnings": []}
    import warnings
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        ns: dict = {}
        exec(PRELUDE + case.helpers, ns)  # noqa: S102 - the probe's own code
        try:
            exec(compile(case.code, f"<case {key}>", "exec"), ns)  # noqa: S102
            out["status"] = "returned"
            val = ns.get("result")
            out["value"] = repr(val)[:600]
            if case.check is not None:
                try:
                    ok, detail = case.check(val, ns)
                    out["check"] = [bool(ok), str(detail)[:1500]]
                except Exception as exc:  # noqa: BLE001
                    out["check"] = [False, f"check raised {type(exc).__name__}: {exc}"]
        except BaseException as exc:  # noqa: BLE001 - everything is an outcome here
            out["status"] = "raised"
            out["type"] = type(exc).__name__
            out["mro"] = [k.__name__ for k in type(exc).__mro__]
            out["message"] = str(exc)[:1500]
            tb = traceback.format_exception(type(exc), exc, exc.__traceback__)
            out["traceback"] = "".join(tb[-3:])[-1500:]
        out["warnings"] = [f"{x.category.__name__}: {x.message}"[:400] for x in w]
    sys.stdout.flush()
    print(MARK + json.dumps(out), flush=True)
    return 0


def _api_reproducer(case):
    body = PRELUDE + ("# + the checkpoint helpers of tools/bad_input_probe.py (CK_HELPERS)\n"
                      if case.helpers else "") + case.code
    return body + ("" if body.endswith("\n") else "\n") + "print(repr(result))\n"


def _cli_reproducer(case):
    cmd = "chainopt " + " ".join(_shquote(a) for a in case.args)
    if case.setup:
        return f"python - <<'EOF'\n{case.setup.rstrip()}\nEOF\n{cmd}"
    return cmd


def _shquote(a):
    return a if re.fullmatch(r"[\w./:+=,-]+", a) else "'" + a.replace("'", "'\\''") + "'"


def _has_key(text, keys):
    low = text.lower()
    return not keys or any(k.lower() in low for k in keys)


def classify_api(case, rc, stdout, stderr, seconds, timed_out):
    rec = {}
    if timed_out:
        return "finding", f"hang: no result within {case.timeout or DEFAULT_TIMEOUT:g} s", rec
    line = next((ln for ln in stdout.splitlines() if ln.startswith(MARK)), None)
    if line is None:
        sig = f" (signal {-rc})" if rc < 0 else ""
        return "finding", f"crash: exit status {rc}{sig} without a result; stderr: " \
                          f"{stderr.strip()[-800:]}", rec
    r = json.loads(line[len(MARK):])
    rec.update(r)
    warn_txt = " | ".join(r.get("warnings", []))
    if r["status"] == "returned":
        chk = r.get("check")
        if case.expect == "error":
            return "finding", f"silently accepted: returned {r.get('value', '')[:300]}" + (
                f" (check: {chk[1]})" if chk else ""), rec
        if chk is not None and not chk[0]:
            return "finding", f"implausible result: {chk[1]}", rec
        if case.warn and not re.search(case.warn, warn_txt, flags=re.I):
            return "finding", f"expected a warning matching {case.warn!r}, got {warn_txt or 'none'}", rec
        return "ok", (chk[1] if chk else r.get("value", ""))[:300], rec
    # raised
    typ, msg, mro = r["type"], r["message"], r["mro"]
    if case.expect == "ok":
        return "finding", f"expected success, raised {typ}: {msg[:500]}", rec
    accepted = any(e in mro for e in case.errors)
    if not accepted:
        return "finding", f"unexpected exception type {typ}: {msg[:500]}", rec
    if not _has_key(msg, case.keys):
        return "finding", (f"unclear message: {typ}: {msg[:500]!r} names neither the argument "
                           f"nor the problem (looked for {list(case.keys)})"), rec
    if case.err_check is not None:
        ok, detail = case.err_check(msg)
        if not ok:
            return "finding", f"{typ}: {msg[:300]} ({detail})", rec
    return "clear error", f"{typ}: {msg[:300]}", rec


ERR_LINE = re.compile(r"^chainopt( [\w-]+)?: error: ")


def classify_cli(case, rc, stdout, stderr, seconds, timed_out, folder):
    rec = {"exit": rc, "stdout_tail": stdout[-600:], "stderr_tail": stderr[-1200:]}
    exits = case.exit if isinstance(case.exit, tuple) else (case.exit,)
    if timed_out:
        return "finding", f"hang: no exit within {case.timeout or DEFAULT_TIMEOUT:g} s", rec
    if rc < 0:
        return "finding", f"crash: killed by signal {-rc}; stderr: {stderr.strip()[-600:]}", rec
    if "Traceback" in stderr:
        last = [ln for ln in stderr.strip().splitlines() if ln.strip()][-1:]
        return "finding", f"traceback (exit {rc}): {last[0] if last else ''}", rec
    err_lines = [ln for ln in stderr.splitlines() if ERR_LINE.match(ln)]
    if rc == 0:
        if 0 not in exits:
            return "finding", f"silently accepted: exit 0 (expected {exits}); stdout: " \
                              f"{stdout.strip()[-300:]}", rec
        if case.check is not None:
            try:
                ok, detail = case.check(stdout, stderr, folder)
            except Exception as exc:  # noqa: BLE001
                ok, detail = False, f"check raised {type(exc).__name__}: {exc}"
            if not ok:
                return "finding", f"implausible result: {detail}", rec
            return "ok", detail, rec
        return "ok", "exit 0", rec
    if rc not in exits:
        return "finding", f"exit {rc}, expected {exits}; stderr: {stderr.strip()[-400:]}", rec
    if case.args == [] and rc == 2:  # the bare command prints the help
        ok, detail = case.check(stdout, stderr, folder) if case.check else (True, "")
        return ("clear error", "help printed, exit 2", rec) if ok else ("finding", detail, rec)
    if case.sigint is not None:
        ok = "interrupted" in stderr
        return ("clear error", f"exit {rc}, 'chainopt: interrupted'", rec) if ok else (
            "finding", f"exit {rc} without 'chainopt: interrupted'", rec)
    if len(err_lines) != 1:
        return "finding", f"exit {rc} with {len(err_lines)} 'chainopt: error:' lines; stderr: " \
                          f"{stderr.strip()[-400:]}", rec
    if not _has_key(err_lines[0], case.keys):
        return "finding", (f"unclear message (exit {rc}): {err_lines[0][:400]!r} names neither "
                           f"the option/file nor the problem (looked for {list(case.keys)})"), rec
    if case.max_seconds is not None and seconds > case.max_seconds:
        return "finding", f"the error came after {seconds:.1f} s (> {case.max_seconds} s): the " \
                          f"output was not checked before the work", rec
    return "clear error", f"exit {rc}: {err_lines[0][:300]}", rec


def run_one(case, python):
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONDONTWRITEBYTECODE="1")
    env.pop("PYTHONWARNINGS", None)
    timeout = case.timeout or DEFAULT_TIMEOUT
    folder = tempfile.mkdtemp(prefix="chainopt-probe-")
    t0 = time.perf_counter()
    try:
        if case.kind == "cli" and case.setup:
            s = subprocess.run([python, "-c", case.setup], cwd=folder, env=env, timeout=timeout,
                               capture_output=True, text=True)
            if s.returncode != 0:
                return _record(case, "finding", f"probe setup failed: {s.stderr[-600:]}", {},
                               time.perf_counter() - t0)
        if case.kind == "api":
            cmd = [python, HERE, "--run-case", f"{case.cls}/{case.id}"]
        else:
            cmd = [python, "-m", "chainopt", *case.args]
        t0 = time.perf_counter()
        p = subprocess.Popen(cmd, cwd=folder, env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, start_new_session=True)
        timed_out = False
        try:
            if case.sigint is not None:
                try:
                    out, err = p.communicate(timeout=case.sigint)
                except subprocess.TimeoutExpired:
                    p.send_signal(signal.SIGINT)
                    out, err = p.communicate(timeout=timeout)
            else:
                out, err = p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            timed_out = True
            os.killpg(p.pid, signal.SIGKILL)  # the case's own process group
            out, err = p.communicate()
        secs = time.perf_counter() - t0
        if case.kind == "api":
            outcome, why, rec = classify_api(case, p.returncode, out, err, secs, timed_out)
        else:
            outcome, why, rec = classify_cli(case, p.returncode, out, err, secs, timed_out, folder)
        return _sanitize(_record(case, outcome, why, rec, secs), folder)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _sanitize(obj, folder):
    """The case folder and the temporary directory replaced by placeholders (no machine paths
    in the results)."""
    if isinstance(obj, str):
        for p, rep in ((os.path.realpath(folder), "<case>"), (folder, "<case>"),
                       (os.path.realpath(tempfile.gettempdir()), "<tmp>"),
                       (tempfile.gettempdir(), "<tmp>"), (REPO, "<repo>")):
            obj = obj.replace(p, rep)
        return re.sub(r"(/[\w.+-]+)+/site-packages/", "<site-packages>/", obj)
    if isinstance(obj, list):
        return [_sanitize(x, folder) for x in obj]
    if isinstance(obj, dict):
        return {k: _sanitize(v, folder) for k, v in obj.items()}
    return obj


def _record(case, outcome, why, rec, secs):
    d = {"class": case.cls, "id": case.id, "kind": case.kind, "outcome": outcome, "why": why,
         "seconds": round(secs, 2),
         "reproducer": _api_reproducer(case) if case.kind == "api" else _cli_reproducer(case),
         "run_case": (f"python tools/bad_input_probe.py --run-case {_shquote(case.cls + '/' + case.id)}"
                      if case.kind == "api" else None)}
    for k in ("type", "message", "warnings", "exit", "stderr_tail", "stdout_tail", "traceback"):
        if k in rec and rec[k]:
            d[k] = rec[k]
    return d


def _package_digest():
    """SHA-256 over the imported chainopt package's files (.py, the extension, data): the probe
    warns when the installed package changed while it ran."""
    try:
        import chainopt
    except ImportError:
        return None
    pkg = os.path.dirname(chainopt.__file__)
    h = hashlib.sha256()
    for root, dirs, files in os.walk(pkg):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for name in sorted(files):
            if name.endswith((".py", ".so", ".pyd", ".json", ".osim")):
                path = os.path.join(root, name)
                h.update(os.path.relpath(path, pkg).encode())
                try:
                    with open(path, "rb") as fh:
                        h.update(fh.read())
                except OSError:
                    h.update(b"<unreadable>")
    return h.hexdigest()[:16]


def _package_matches_tree():
    """True if the imported chainopt's .py files are those of this repository's python/chainopt
    (the probe tests the installed package); None if that cannot be told."""
    try:
        import chainopt
    except ImportError:
        return None
    pkg = os.path.dirname(chainopt.__file__)
    src = os.path.join(REPO, "python", "chainopt")
    if not os.path.isdir(src):
        return None
    for name in sorted(os.listdir(src)):
        if name.endswith(".py"):
            a, b = os.path.join(src, name), os.path.join(pkg, name)
            if not os.path.exists(b):
                return False
            with open(a, "rb") as fa, open(b, "rb") as fb:
                if hashlib.sha256(fa.read()).digest() != hashlib.sha256(fb.read()).digest():
                    return False
    return True


def _git(*args, strip=True):
    try:
        out = subprocess.run(["git", *args], cwd=REPO, capture_output=True, text=True,
                             timeout=10).stdout
        return out.strip() if strip else out
    except (OSError, subprocess.SubprocessError):
        return ""


def main(argv=None) -> int:
    global DEFAULT_TIMEOUT
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", action="append", metavar="CLASS", help="run only this class")
    ap.add_argument("--json", metavar="FILE", help="write every result to FILE")
    ap.add_argument("--jobs", type=int, default=2, help="cases at once (1 or 2; default 2)")
    ap.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT,
                    help="seconds per case (default %(default)s; a few heavy cases get 90-120)")
    ap.add_argument("--list", action="store_true", help="list the classes and cases")
    ap.add_argument("--run-case", metavar="ID", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.run_case:
        return run_case_here(a.run_case)
    DEFAULT_TIMEOUT = a.timeout
    classes = list(dict.fromkeys(c_.cls for c_ in CASES))
    if a.only:
        bad = [x for x in a.only if x not in classes]
        if bad:
            ap.error(f"unknown class(es) {bad}; classes: {', '.join(classes)}")
        classes = [x for x in classes if x in a.only]
    todo = [c_ for c_ in CASES if c_.cls in classes]
    if a.list:
        for k in classes:
            n = sum(1 for c_ in todo if c_.cls == k)
            print(f"{k} ({n}): {CLASS_DOC.get(k, '')}")
            for c_ in todo:
                if c_.cls == k:
                    print(f"    {c_.id}")
        return 0
    jobs = max(1, min(2, a.jobs))
    python = sys.executable
    commit = _git("rev-parse", "--short", "HEAD")
    modified = [ln[3:] for ln in _git("status", "--porcelain", "--untracked-files=no", "--",
                                      "python", "csrc", "CMakeLists.txt",
                                      strip=False).splitlines() if ln.strip()]
    dirty = bool(modified)
    match = _package_matches_tree()
    digest0 = _package_digest()
    started = datetime.datetime.now(datetime.timezone.utc)
    t0 = time.perf_counter()
    print(f"chainopt bad-input probe: {len(todo)} cases in {len(classes)} classes, {jobs} at a "
          f"time, timeout {DEFAULT_TIMEOUT:g} s; commit {commit}{' (modified)' if dirty else ''}; "
          f"installed package .py files match the tree: {match}"
          + (f"; modified: {', '.join(modified)}" if modified else ""), flush=True)
    results = []
    lock = threading.Lock()
    done = [0]

    def one(case):
        r = run_one(case, python)
        with lock:
            results.append(r)
            done[0] += 1
            if r["outcome"] == "finding":
                print(f"  [{done[0]}/{len(todo)}] FINDING {r['class']}/{r['id']}: "
                      f"{r['why'][:160]}", flush=True)
            elif done[0] % 25 == 0:
                print(f"  [{done[0]}/{len(todo)}] {time.perf_counter() - t0:.0f} s", flush=True)
        return r

    shared = [c_ for c_ in todo if not c_.exclusive]
    alone = [c_ for c_ in todo if c_.exclusive]
    with cf.ThreadPoolExecutor(max_workers=jobs) as ex:
        list(ex.map(one, shared))
    for case in alone:  # cases that start a process of their own run one at a time
        one(case)
    wall = time.perf_counter() - t0
    digest1 = _package_digest()
    stable = digest0 == digest1
    if not stable:
        print(f"WARNING: the installed chainopt package changed during the run ({digest0} -> "
              f"{digest1}): the results mix two versions; run the probe again", flush=True)
    order = {(c_.cls, c_.id): i for i, c_ in enumerate(CASES)}
    results.sort(key=lambda r: order[(r["class"], r["id"])])

    rows, tot = [], [0, 0, 0, 0]
    for k in classes:
        rs = [r for r in results if r["class"] == k]
        n = [len(rs), sum(r["outcome"] == "ok" for r in rs),
             sum(r["outcome"] == "clear error" for r in rs),
             sum(r["outcome"] == "finding" for r in rs)]
        rows.append((k, *n))
        tot = [x + y for x, y in zip(tot, n)]
    w = max(len(r[0]) for r in rows + [("total",)])
    print()
    print(f"{'class':{w}s} {'cases':>6s} {'ok':>5s} {'clear':>6s} {'findings':>9s}")
    for r in rows + [("total", *tot)]:
        print(f"{r[0]:{w}s} {r[1]:6d} {r[2]:5d} {r[3]:6d} {r[4]:9d}")
    print(f"\nrun time {wall:.0f} s ({started:%Y-%m-%d %H:%M} UTC, commit {commit})")
    findings = [r for r in results if r["outcome"] == "finding"]
    if findings:
        print(f"\n{len(findings)} findings:")
        for i, r in enumerate(findings, 1):
            print(f"\n[{i}] {r['class']} / {r['id']}\n    {r['why']}")
            print(textwrap.indent(r["reproducer"].rstrip(), "    | "))
            if r.get("traceback"):
                print(textwrap.indent(r["traceback"].rstrip(), "    > "))
            elif r["kind"] == "cli" and r.get("stderr_tail"):
                tail = r["stderr_tail"].rstrip().splitlines()[-4:]
                print(textwrap.indent("\n".join(tail), "    > "))
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"commit": commit, "modified_tree": dirty, "modified_files": modified,
                       "package_matches_tree": match, "package_digest": digest0,
                       "package_stable_during_run": stable,
                       "date_utc": started.isoformat(timespec="seconds"),
                       "run_time_s": round(wall, 1), "jobs": jobs, "timeout_s": DEFAULT_TIMEOUT,
                       "table": [dict(zip(("class", "cases", "ok", "clear_errors", "findings"), r))
                                 for r in rows],
                       "total": dict(zip(("cases", "ok", "clear_errors", "findings"), tot)),
                       "results": results}, fh, indent=1)
        print(f"\nresults: {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
