"""Fuzz test of the C boundary: every entry point of ``chainopt._core`` (the module functions and
the ``Model`` methods) is called with random shapes, dtypes, non-finite and extreme values,
wrong types and random ring and excitation parameters for a bounded time.

The fuzzing runs in a child process, so a crash (segfault, abort) is reported as a failure
with the seed and the input that caused it instead of taking the test runner down.  Every
input that is rejected must raise TypeError or ValueError (or a subclass; IndexError for an
index out of range, KeyError for a missing model-spec key, MemoryError for an allocation the
machine cannot make, one of chainopt's errors (``chainopt.ChainoptError``: ModelError for a
model that cannot be posed, IntegrationError for a simulation that fails), or the exception
a hostile input object raised itself); anything else (SystemError, OverflowError, ...) is a
failure.

Settings (environment): ``CHAINOPT_FUZZ_SECONDS`` time budget (default 20), ``CHAINOPT_FUZZ_SEED``
seed (default 20080601).  Case ``i`` is drawn from ``numpy.random.default_rng([seed, i])`` alone,
so ``python tests/test_fuzz.py --seed S --case I`` replays one case in the foreground.
"""

from __future__ import annotations

import argparse
import collections
import copy
import decimal
import fractions
import json
import math
import os
import subprocess
import sys
import time

import numpy as np

DEFAULT_SEED = 20080601
ACCEPTED = ("TypeError", "ValueError", "IndexError", "KeyError", "MemoryError",
            "IntegrationError", "InputError")


# ------------------------------------------------------------------------------- value pools
class InputError(Exception):
    """Raised by the hostile inputs below; it must come back to the caller unchanged."""


class _BadFloat:
    def __float__(self):
        raise InputError("__float__ raised")

    def __repr__(self):
        return "<object whose __float__ raises>"


class _BadIndex:
    def __index__(self):
        raise InputError("__index__ raised")

    def __repr__(self):
        return "<object whose __index__ raises>"


class _BadArray:
    def __array__(self, dtype=None, copy=None):
        raise InputError("__array__ raised")

    def __repr__(self):
        return "<object whose __array__ raises>"


class _LyingSequence:
    """Claims 5 items but fails to produce them."""

    def __len__(self):
        return 5

    def __getitem__(self, i):
        raise InputError("__getitem__ raised")

    def __repr__(self):
        return "<sequence of length 5 whose items raise>"


class _FloatSub(float):
    pass


class _IntSub(int):
    pass


EXTREME_FLOATS = [0.0, -0.0, 1e-320, -1e-320, 5e-324, 1e-300, 1e300, -1e300,
                  1.7976931348623157e308, -1.7976931348623157e308, 2.0 ** 53, 1e15, -1e15]
NONFINITE = [math.nan, math.inf, -math.inf, -math.nan]
EXTREME_INTS = [0, -1, 1, 2 ** 31 - 1, 2 ** 31, -2 ** 31, 2 ** 63, -2 ** 63 - 1, 2 ** 200,
                -(2 ** 200)]


def bad_scalar(rng):
    """(value, kind) of a scalar that is wrong in type."""
    pool = [
        (None, "None"), ("1.0", "str"), (b"1", "bytes"), (1 + 2j, "complex"),
        (np.complex128(1j), "complex"), (True, "bool"), (np.bool_(False), "bool"),
        ([1.0], "list"), ((1.0,), "tuple"), ({}, "dict"), (object(), "object"),
        (np.array([1.0, 2.0]), "array"), (_BadFloat(), "raising __float__"),
        (_BadIndex(), "raising __index__"), (_BadArray(), "raising __array__"),
        (np.datetime64("2008-01-01"), "datetime64"), (slice(1), "slice"),
        (decimal.Decimal("1.5"), "Decimal"), (fractions.Fraction(3, 2), "Fraction"),
        (2 ** 200, "huge int"), (-(2 ** 70), "huge int"),
    ]
    return pool[rng.integers(len(pool))]


def real_scalar(rng, lo=-1e3, hi=1e3):
    """(value, kind) of a real scalar, sometimes extreme or non-finite."""
    u = rng.random()
    if u < 0.45:
        v = float(rng.uniform(lo, hi))
        cast = rng.integers(6)
        if cast == 0:
            return np.float32(v), "float32 scalar"
        if cast == 1:
            return np.longdouble(v), "longdouble scalar"
        if cast == 2:
            return _FloatSub(v), "float subclass"
        if cast == 3:
            return int(round(v)), "int"
        if cast == 4:
            return np.int64(round(v)), "int64 scalar"
        return v, "float"
    if u < 0.65:
        return EXTREME_FLOATS[rng.integers(len(EXTREME_FLOATS))], "extreme"
    if u < 0.8:
        return NONFINITE[rng.integers(len(NONFINITE))], "nan/inf"
    if u < 0.88:
        return EXTREME_INTS[rng.integers(len(EXTREME_INTS))], "extreme int"
    return bad_scalar(rng)


def int_scalar(rng, lo, hi):
    u = rng.random()
    if u < 0.5:
        v = int(rng.integers(lo, hi + 1))
        c = rng.integers(3)
        return (v, "int") if c == 0 else (np.int32(v), "int32 scalar") if c == 1 else (
            _IntSub(v), "int subclass")
    if u < 0.75:
        return EXTREME_INTS[rng.integers(len(EXTREME_INTS))], "extreme int"
    if u < 0.85:
        return float(rng.integers(lo, hi + 1)) + 0.5, "float for int"
    return bad_scalar(rng)


DTYPES = ["float64", "float32", "float16", "longdouble", "int8", "int32", "int64", "uint64",
          "bool", "complex128", "complex64", "object", "U3", "S3", "datetime64[s]",
          "timedelta64[s]", ">f8", "<i2"]


def values(rng, n, scale):
    """n floats of typical magnitude ``scale`` with occasional extremes."""
    v = rng.normal(0.0, scale, n)
    if n and rng.random() < 0.3:
        k = rng.integers(1, n + 1)
        idx = rng.integers(0, n, k)
        v[idx] = rng.choice(EXTREME_FLOATS + NONFINITE, k)
    return v


def array_arg(rng, n=None, scale=3.0, fixed_len=None):
    """(value, kind) of an array-like argument: mostly 1-D real arrays of random length,
    dtype and layout; sometimes wrong shapes or types."""
    u = rng.random()
    if fixed_len is not None and u < 0.45:
        n = fixed_len
    elif n is None:
        n = int(rng.choice([0, 1, 2, 3, 7, 40, 100, 1000]))
    if u < 0.5:
        return values(rng, n, scale), "float64 array"
    if u < 0.62:
        dt = DTYPES[rng.integers(len(DTYPES))]
        base = values(rng, n, scale)
        with np.errstate(all="ignore"):
            try:
                if dt.startswith(("U", "S")):
                    a = np.array([str(round(x, 2))[:3] for x in base], dtype=dt)
                elif dt.startswith(("datetime", "timedelta")):
                    a = np.zeros(n, dtype=dt)
                elif dt == "object":
                    a = np.array(list(base) + [None] * int(rng.integers(2)), dtype=object)
                else:
                    a = np.nan_to_num(base).astype(dt) if dt not in ("float32", "float16",
                                                                    "longdouble", ">f8",
                                                                    "complex128",
                                                                    "complex64") \
                        else base.astype(dt)
            except (ValueError, OverflowError):
                a = base
        return a, f"dtype {dt}"
    if u < 0.7:
        step = int(rng.choice([2, 3, -1, -2]))
        big = values(rng, abs(step) * max(n, 1), scale)
        a = big[::step][:n]
        return a, "non-contiguous"
    if u < 0.74:
        return np.float64(rng.normal()), "0-d"
    if u < 0.77:
        return np.array(rng.normal()), "0-d"
    if u < 0.8:
        return np.zeros(0), "empty"
    if u < 0.83:
        shape = tuple(int(s) for s in rng.integers(0, 4, rng.integers(2, 4)))
        return rng.normal(size=shape), "wrong ndim"
    if u < 0.85:
        return rng.normal(0, scale, 200_000), "huge"
    if u < 0.87:
        buf = np.zeros(8 * n + 1, np.uint8)
        a = np.frombuffer(buf.data, dtype=np.float64, count=n, offset=1)
        return a, "unaligned"
    if u < 0.89:
        a = values(rng, n, scale)
        a.setflags(write=False)
        return a, "read-only"
    if u < 0.92:
        return [float(x) for x in values(rng, n, scale)], "list"
    if u < 0.94:
        return [[1.0, 2.0], [3.0]], "ragged"
    if u < 0.96:
        return np.ma.masked_array(values(rng, n, scale), mask=rng.random(n) < 0.5), "masked"
    return bad_scalar(rng)


def ring_arg(rng):
    """(value, kind) of a ring argument (a, b, n1, n2, phi)."""
    u = rng.random()
    if u < 0.45:
        ring = (float(10 ** rng.uniform(-6, 2)), float(10 ** rng.uniform(-6, 2)),
                float(rng.uniform(1e-6, 2.0)), float(rng.uniform(1e-6, 2.0)),
                float(rng.normal(0, 10)))
        if rng.random() < 0.3:
            ring = (0.0849, 0.0849 * float(rng.uniform(0.7, 1.0)), float(rng.uniform(0.3, 2.0)),
                    float(rng.uniform(0.3, 2.0)), float(rng.uniform(-4, 4)))
        if rng.random() < 0.2:
            ring = np.array(ring)
        return ring, "random valid ring"
    if u < 0.55:
        edge = [1e-6, 2.0, 1e-300, 1.7e308, 5e-324]
        return (float(rng.choice(edge)), float(rng.choice(edge)), float(rng.choice([1e-6, 2.0])),
                float(rng.choice([1e-6, 2.0, 1.0])), float(rng.choice([0.0, 1e300, -1e300]))), \
            "edge ring"
    if u < 0.8:
        ring = [0.0849, 0.08, 1.0, 1.0, 0.3]
        k = int(rng.integers(5))
        ring[k], kind = real_scalar(rng)
        return tuple(ring), f"ring with {kind} field"
    if u < 0.85:
        return tuple(float(x) for x in rng.normal(size=int(rng.choice([0, 4, 6])))), \
            "ring of wrong length"
    if u < 0.88:
        return _LyingSequence(), "lying sequence"
    if u < 0.9:
        return "abcde", "str"
    if u < 0.93:
        return np.array([[0.0849], [0.08], [1.0], [1.0], [0.3]]), "ring (5, 1) array"
    if u < 0.95:
        return {"a": 1}, "dict"
    return bad_scalar(rng)


def exc_arg(rng):
    """(value, kind) of a 40-parameter excitation."""
    u = rng.random()
    p = np.empty(40)
    p[0::4] = rng.uniform(0, 1, 10)
    p[1::4] = rng.uniform(-2, 2, 10)
    p[2::4] = 10 ** rng.uniform(-3, 1, 10)
    p[3::4] = 10 ** rng.uniform(-1, 1.5, 10)
    if u < 0.5:
        return p, "random valid excitation"
    if u < 0.6:
        p[rng.integers(40)] = rng.choice(EXTREME_FLOATS)
        return p, "excitation with extreme value"
    if u < 0.7:
        p[rng.integers(40)] = rng.choice(NONFINITE)
        return p, "excitation with nan/inf"
    if u < 0.75:
        p[0::4] = rng.choice([-0.1, 1.1, 0.0, 1.0], 10)
        return p, "excitation amplitude out of range"
    if u < 0.8:
        p[2::4] = rng.choice([0.0, -1.0, 1e-300], 10)
        return p, "excitation sigma <= 0 or tiny"
    return array_arg(rng, fixed_len=40, scale=1.0)


def mode_arg(rng):
    u = rng.random()
    if u < 0.6:
        return ("chainline", "paper")[rng.integers(2)], "valid mode"
    if u < 0.7:
        return None, "None"
    if u < 0.8:
        return "polar", "unknown mode"
    if u < 0.85:
        return "chain\0line", "str with NUL"
    return bad_scalar(rng)


# ------------------------------------------------------------------------------- the cases
def valid_ring(rng):
    if rng.random() < 0.5:  # near the rider's rings
        return (0.0849, 0.0849 * float(rng.uniform(0.7, 1.0)), float(rng.uniform(0.3, 2.0)),
                float(rng.uniform(0.3, 2.0)), float(rng.uniform(-4, 4)))
    return (float(10 ** rng.uniform(-6, 2)), float(10 ** rng.uniform(-6, 2)),
            float(rng.uniform(1e-6, 2.0)), float(rng.uniform(1e-6, 2.0)),
            float(rng.normal(0, 10)))


def valid_exc(rng):
    p = np.empty(40)
    p[0::4] = rng.uniform(0, 1, 10)
    p[1::4] = rng.uniform(-2, 2, 10)
    p[2::4] = 10 ** rng.uniform(-3, 1, 10)
    p[3::4] = 10 ** rng.uniform(-1, 1.5, 10)
    return p


class Draw:
    """Draws the arguments of one case in one of three styles: ``valid`` (every argument
    valid, so the deep code paths run), ``single`` (one argument from the hostile pools, the
    rest valid) or ``chaos`` (every argument from the hostile pools)."""

    def __init__(self, rng):
        self.rng = rng
        u = rng.random()
        self.style = "valid" if u < 0.3 else "single" if u < 0.65 else "chaos"
        self.bad_index = int(rng.integers(0, 6)) if self.style == "single" else -1
        self.count = 0
        self.kinds: list[str] = []

    def __call__(self, valid, hostile, label="", p_chaos=0.7):
        """valid(rng) -> value; hostile(rng) -> (value, kind); in the chaos style an argument
        is hostile with probability p_chaos."""
        k = self.count
        self.count += 1
        if (self.style == "chaos" and self.rng.random() < p_chaos) or k == self.bad_index:
            v, kind = hostile(self.rng)
            self.kinds.append(f"{label}{kind}" if label else kind)
            return v
        return valid(self.rng)

    def options(self, names, defaults=None):
        """Optional keyword arguments, each present with probability 1/2."""
        kw = dict(defaults or {})
        for name in names:
            if self.rng.random() < 0.5:
                valid, hostile = OPTIONS[name]
                kw[name] = self(valid, hostile, f"{name}: ")
        return kw


def _u(lo, hi):
    return lambda r: float(r.uniform(lo, hi))


def _i(lo, hi):
    return lambda r: int(r.integers(lo, hi + 1))


OPTIONS = {
    "mode": (lambda r: ("chainline", "paper")[r.integers(2)], mode_arg),
    "run_angle": (_u(-0.5, 0.5), lambda r: real_scalar(r, -1, 1)),
    "nodes": (_i(16, 1024), lambda r: int_scalar(r, 8, 2048)),
    "theta0": (_u(-10, 10), lambda r: real_scalar(r, -10, 10)),
    "cycles": (_i(1, 2), lambda r: int_scalar(r, 0, 2)),
    "rtol": (lambda r: float(10 ** r.uniform(-5, -2)), lambda r: real_scalar(r, 1e-6, 1e-2)),
    "atol": (lambda r: float(10 ** r.uniform(-5, -2)), lambda r: real_scalar(r, 1e-6, 1e-2)),
    "max_steps": (_i(10, 500), lambda r: int_scalar(r, 5, 400)),
    "samples_per_cycle": (_i(0, 50), lambda r: int_scalar(r, -2, 50)),
    "linsolver": (_i(0, 1), lambda r: int_scalar(r, -1, 2)),
    "threads": (_i(1, 3), lambda r: int_scalar(r, 0, 3)),
}
CHEAP_SIM = {"cycles": 1, "max_steps": 300, "rtol": 1e-3, "atol": 1e-3}


def _spec_mutation(rng, spec):
    """A deep copy of the model spec with one random change (kind)."""
    s = copy.deepcopy(spec)
    u = rng.random()
    keys = sorted(s)
    if u < 0.15:
        k = keys[rng.integers(len(keys))]
        del s[k]
        return s, "spec key missing"
    if u < 0.4:
        k = keys[rng.integers(len(keys))]
        if isinstance(s[k], (int, float)):
            s[k], kind = real_scalar(rng) if rng.random() < 0.7 else int_scalar(rng, -5, 100)
        else:
            s[k], kind = array_arg(rng, n=int(rng.integers(0, 8)))
        return s, f"spec {k}: {kind}"
    if u < 0.55:
        i = int(rng.integers(len(s["splines"])))
        x, y = s["splines"][i]
        choice = rng.integers(5)
        if choice == 0:
            s["splines"][i] = (list(x)[::-1], list(y))
        elif choice == 1:
            s["splines"][i] = (list(x) * 3, list(y) * 3)
        elif choice == 2:
            s["splines"][i] = (list(x)[:1], list(y)[:1])
        elif choice == 3:
            s["splines"][i] = (list(x), [float(v) * 1e6 for v in y])
        else:
            s["splines"][i] = "spline"
        return s, "spec spline corrupted"
    if u < 0.75:
        p = s["paths"][int(rng.integers(len(s["paths"])))]
        pt = p["points"][int(rng.integers(len(p["points"])))]
        field = ("body", "kind", "coord", "spl", "pos", "lo", "clamp_hi")[rng.integers(7)]
        if field == "spl":
            pt["spl"] = [float(rng.choice([-7, -1, 0, 1e6, 1e300, 2.5, 95])) for _ in range(3)]
        elif field == "pos":
            pt["pos"], _ = array_arg(rng, fixed_len=3)
        else:
            pt[field], _ = (int_scalar(rng, -3, 5) if field in ("body", "kind", "coord")
                            else real_scalar(rng))
        if rng.random() < 0.3:
            p["wrap"] = [float(v) for v in rng.normal(0, 0.1, 4)] if rng.random() < 0.5 \
                else [0.0, 0.0, float(rng.choice([0.0, -0.05, 1e-300])), 1.0]
        return s, f"spec path point {field} corrupted"
    if u < 0.9:
        a = s["actuators"][int(rng.integers(len(s["actuators"])))]
        field = ("members", "weights", "f0", "lopt", "lts", "alpha0", "group")[rng.integers(7)]
        if field == "members":
            a["members"] = [float(rng.choice([-1, 0.5, 1e300, -1e300, 39, 40, 2 ** 31]))
                            for _ in range(int(rng.integers(0, 6)))]
        elif field == "weights":
            a["weights"], _ = array_arg(rng, fixed_len=len(a["members"]))
        else:
            a[field], _ = int_scalar(rng, -2, 12) if field == "group" else real_scalar(rng)
        return s, f"spec actuator {field} corrupted"
    if u < 0.95:
        k = ("mass", "izz", "crank_length", "hip_world", "gravity", "vmax", "tau_act")[
            rng.integers(7)]
        s[k] = (np.asarray(s[k], float) * float(10 ** rng.uniform(-6, 6))).tolist() \
            if isinstance(s[k], list) else float(s[k]) * float(10 ** rng.uniform(-6, 6))
        return s, f"spec {k} rescaled"
    s["paths"] = s["paths"] * 2 if rng.random() < 0.5 else []
    return s, "spec path list resized"


ENTRIES = ["sundials_version", "ring_check", "ring_concavity", "ring_perimeter", "ring_normalize",
           "ring_points", "ring_support", "ring_radius", "ring_describe", "crank_info",
           "crank_time", "crank_motion", "simulate", "simulate_batch", "curve", "passive_moments",
           "Model", "Model.path_length", "Model.actuator_length", "Model.kinematics",
           "Model.equilibrium", "Model.muscle_force", "Model.rhs_time", "Model.leg_eval",
           "Model.attributes", "wrong arity"]


def make_case(seed: int, i: int, model, spec):
    """Case i: (entry name, callable taking no arguments, description, kinds of input)."""
    rng = np.random.default_rng([seed, i])
    from chainopt import _core

    weights = np.ones(len(ENTRIES))
    weights[ENTRIES.index("sundials_version")] = 0.1
    weights[ENTRIES.index("simulate")] = 2.0
    name = ENTRIES[rng.choice(len(ENTRIES), p=weights / weights.sum())]
    d = Draw(rng)
    ring = lambda: d(valid_ring, ring_arg, "ring: ")  # noqa: E731
    rpm = lambda: d(_u(30, 200), lambda r: real_scalar(r, 30, 200), "cadence: ")  # noqa: E731
    exc = lambda: d(valid_exc, exc_arg, "excitation: ")  # noqa: E731

    def arr(scale=3.0, n=None):
        def valid(r):
            return r.normal(0, scale, int(r.choice([0, 1, 5, 100])) if n is None else n)
        return d(valid, lambda r: array_arg(r, scale=scale, fixed_len=n), "array: ")

    args: tuple = ()
    kw: dict = {}
    fn = None
    if name == "sundials_version":
        fn = _core.sundials_version
    elif name in ("ring_check", "ring_perimeter", "ring_describe"):
        fn = getattr(_core, name)
        args = (ring(),)
        if name == "ring_describe":
            kw = d.options(["mode", "run_angle"])
    elif name == "ring_concavity":
        fn = _core.ring_concavity
        args = tuple(d(_u(0, 3), lambda r: real_scalar(r, 0, 3), "exponent: ") for _ in "12")
    elif name == "ring_normalize":
        fn = _core.ring_normalize
        args = (ring(), d(_u(0.01, 2), lambda r: real_scalar(r, 0, 2), "perimeter: "))
    elif name in ("ring_points", "ring_support", "ring_radius"):
        fn = getattr(_core, name)
        args = (ring(), arr(10))
        if name == "ring_radius":
            kw = d.options(["mode", "run_angle"])
    elif name == "crank_info":
        fn = _core.crank_info
        args = (ring(), rpm())
        kw = d.options(["mode", "run_angle", "nodes", "theta0"])
    elif name in ("crank_time", "crank_motion"):
        fn = getattr(_core, name)
        args = (ring(), rpm(), arr(100))
        kw = d.options(["mode", "run_angle", "nodes", "theta0"])
    elif name == "simulate":
        fn = _core.simulate
        m = model
        if rng.random() < 0.1:  # a mutated but accepted model
            try:
                m = _core.Model(_spec_mutation(rng, spec)[0])
                d.kinds.append("mutated model")
            except Exception:  # noqa: BLE001 - the spec was rejected; use the default model
                m = model
        args = (d(lambda r: m, bad_scalar, "model: ", 0.1), ring(), exc(), rpm())
        kw = d.options(["cycles", "mode", "run_angle", "nodes", "rtol", "atol", "max_steps",
                        "samples_per_cycle", "linsolver"], CHEAP_SIM)
    elif name == "simulate_batch":
        fn = _core.simulate_batch
        m = int(rng.choice([0, 1, 2, 3]))

        def valid_rings(r):
            return np.array([valid_ring(r) if r.random() < 0.3 else
                             (0.0849, 0.0849 * r.uniform(0.7, 1.0), r.uniform(0.3, 2),
                              r.uniform(0.3, 2), r.uniform(-4, 4)) for _ in range(m)]
                            ).reshape(m, 5)

        def hostile_rings(r):
            u = r.random()
            a = valid_rings(r)
            if u < 0.3 and m:
                a[r.integers(m), r.integers(5)] = r.choice(NONFINITE + EXTREME_FLOATS)
                return a, "batch ring extreme"
            if u < 0.4:
                return a.T, "batch rings transposed"
            if u < 0.6:
                dt = str(r.choice(["float32", "int64", "complex128", "object", "bool", ">f8"]))
                return a.astype(dt), f"batch rings dtype {dt}"
            if u < 0.7:
                return np.asfortranarray(a), "batch rings Fortran order"
            return array_arg(r)

        def valid_excs(r):
            return np.array([valid_exc(r) for _ in range(m)]).reshape(m, 40)

        def hostile_excs(r):
            u = r.random()
            a = valid_excs(r)
            if u < 0.3 and m:
                a[r.integers(m), r.integers(40)] = r.choice(NONFINITE + EXTREME_FLOATS)
                return a, "batch excitation extreme"
            if u < 0.45 and m:
                a[r.integers(m), 0] = 1.5
                return a, "batch excitation amplitude > 1"
            if u < 0.55:
                return a[:, ::2], "batch excitation wrong width"
            if u < 0.65:
                return a[:max(m - 1, 0)], "batch excitation wrong count"
            if u < 0.75:
                return np.asfortranarray(a), "batch excitation Fortran order"
            return array_arg(r)

        args = (d(lambda r: model, bad_scalar, "model: ", 0.1),
                d(valid_rings, hostile_rings), d(valid_excs, hostile_excs), rpm())
        kw = d.options(["threads", "cycles", "mode", "run_angle", "nodes", "rtol", "atol",
                        "max_steps"], CHEAP_SIM)
    elif name == "curve":
        fn = _core.curve
        names = ["fl_active", "fl_passive", "fv", "tendon", "fv_inverse"]
        args = (d(lambda r: names[r.integers(5)],
                  lambda r: (("nope", "unknown curve") if r.random() < 0.3 else
                             ("", "empty name") if r.random() < 0.2 else bad_scalar(r)),
                  "curve name: "), arr(2))
        if rng.random() < 0.4:
            args += (d(_u(0.005, 0.1), lambda r: real_scalar(r, 0, 0.1), "strain: "),)
    elif name == "passive_moments":
        fn = _core.passive_moments
        n = int(rng.choice([0, 3, 6, 30]))
        args = (d(_i(0, 3), lambda r: int_scalar(r, -1, 4), "passive model: "), arr(1.5, n),
                arr(5, n), d(_u(0, 2), lambda r: real_scalar(r, 0, 2), "damping: "))
    elif name == "Model":
        fn = _core.Model

        def hostile_spec(r):
            return _spec_mutation(r, spec) if r.random() < 0.9 else bad_scalar(r)
        args = (d(lambda r: spec, hostile_spec),)
    elif name in ("Model.path_length", "Model.actuator_length"):
        fn = getattr(model, name.split(".")[1])
        hi = model.npath if name.endswith("path_length") else model.nact
        args = (d(_i(0, hi - 1), lambda r: int_scalar(r, -2, hi + 1), "index: "),
                d(lambda r: r.uniform(-1.5, 1.5, 3), lambda r: array_arg(r, fixed_len=3),
                  "q: "))
    elif name == "Model.kinematics":
        fn = model.kinematics
        args = tuple(d(_u(-7, 7), lambda r: real_scalar(r, -7, 7)) for _ in range(4))
    elif name in ("Model.equilibrium", "Model.muscle_force"):
        fn = getattr(model, name.split(".")[1])
        args = (d(_i(0, model.nact - 1), lambda r: int_scalar(r, -1, model.nact), "index: "),
                d(_u(0, 1), lambda r: real_scalar(r, 0, 1), "activation: "))
        if name.endswith("muscle_force"):
            args += (d(_u(0.3, 2), lambda r: real_scalar(r, 0, 2), "lm: "),)
        args += (d(_u(0.05, 1), lambda r: real_scalar(r, 0, 1), "lmt: "),)
    elif name in ("Model.rhs_time", "Model.leg_eval"):
        fn = getattr(model, name.split(".")[1])

        def valid_y(r):
            na = model.nact
            return np.concatenate([[r.normal(0, 1), r.normal(0, 5)], r.uniform(0, 1, na),
                                   r.uniform(0.3, 1.7, na), r.normal(0, 10, na + 2)])
        args = tuple(d(_u(-7, 7), lambda r: real_scalar(r, -7, 7)) for _ in range(4))
        args += (exc(), d(valid_y, lambda r: array_arg(r, fixed_len=model.ny), "y: "))
        if name.endswith("rhs_time"):
            # the call count is a benchmark length: a huge valid count only takes long
            n = d(_i(1, 50), lambda r: int_scalar(r, -2, 50), "n: ")
            if isinstance(n, (int, np.integer)) and 50 < n < 2 ** 31:
                n = 50
            args += (n,)
    elif name == "Model.attributes":
        attr = ("nact", "npath", "ny", "set")[rng.integers(4)]

        def fn(attr=attr):
            if attr == "set":
                try:
                    model.nact = 3
                except AttributeError:
                    raise TypeError("read-only attribute") from None
                raise AssertionError("Model.nact could be set")
            return getattr(model, attr)
        d.kinds.append("attribute")
    else:  # wrong arity or unknown keywords on a random module function
        target = ENTRIES[rng.integers(1, 16)]
        fn = getattr(_core, target)
        args = tuple(real_scalar(rng)[0] for _ in range(int(rng.integers(0, 8))))
        d.kinds.append("random arity")
        if rng.random() < 0.4:
            kw = {"bogus": 1.0}
            d.kinds.append("unknown keyword")
        name = f"{target} (random arity)"

    def call():
        return fn(*args, **kw)

    desc = f"{name}(*{_short(args)}, **{_short(kw)})"
    return name, call, desc, d.kinds or [f"all valid ({d.style})"]


def _short(obj):
    with np.printoptions(threshold=12, edgeitems=3, precision=17):
        r = repr(obj)
    return r if len(r) < 3000 else r[:3000] + "..."


# ------------------------------------------------------------------------------- the worker
def _worker(seed: int, seconds: float, status_path: str | None, single: int | None) -> int:
    import faulthandler
    import warnings

    import chainopt
    from chainopt import _core

    faulthandler.enable()  # a crash prints the Python stack of the failing call
    # a complex value accepted with its imaginary part dropped is a silent wrong answer
    warnings.simplefilter("error", getattr(np, "exceptions", np).ComplexWarning)
    rider = chainopt.Rider.default()
    model, spec = rider.core, rider.spec()
    fd = os.open(status_path, os.O_RDWR | os.O_CREAT, 0o644) if status_path else None
    counts = collections.Counter()
    kinds = collections.Counter()
    bad = []
    t0 = time.perf_counter()
    i = single if single is not None else 0
    while True:
        if fd is not None:
            os.pwrite(fd, f"{i:12d}".encode(), 0)
        name, call, desc, ks = make_case(seed, i, model, spec)
        base = name.split(" ")[0]
        try:
            out = call()
            outcome = "ok"
            if base == "Model" and not isinstance(out, _core.Model):
                raise AssertionError("Model() returned a non-Model")
        except Exception as e:  # noqa: BLE001 - classify every outcome
            outcome = type(e).__name__
            # chainopt's own errors (ModelError is a ValueError, IntegrationError a
            # RuntimeError) count by their family; any other class by its name
            accepted = outcome in ACCEPTED or isinstance(e, chainopt.ChainoptError)
            if not accepted or not str(e):
                bad.append({"case": i, "input": desc, "error": f"{outcome}: {e}"})
        counts[(base, outcome)] += 1
        for k in ks or ["(no argument)"]:
            kinds[(k, outcome)] += 1
        i += 1
        if single is not None or time.perf_counter() - t0 > seconds or len(bad) > 20:
            break
    n = sum(counts.values())
    summary = {"seed": seed, "cases": n, "seconds": time.perf_counter() - t0, "bad": bad,
               "by_entry": {f"{a} -> {b}": c for (a, b), c in sorted(counts.items())},
               "by_kind": {f"{a} -> {b}": c for (a, b), c in sorted(kinds.items())}}
    print("FUZZ-SUMMARY " + json.dumps(summary))
    return 0


def _describe_case(seed: int, i: int) -> str:
    import chainopt

    rider = chainopt.Rider.default()
    return make_case(seed, i, rider.core, rider.spec())[2]


# ------------------------------------------------------------------------------- the test
def test_fuzz_core_boundary(tmp_path, capsys):
    seconds = float(os.environ.get("CHAINOPT_FUZZ_SECONDS", "20"))
    seed = int(os.environ.get("CHAINOPT_FUZZ_SEED", str(DEFAULT_SEED)))
    status = tmp_path / "case"
    cmd = [sys.executable, os.path.abspath(__file__), "--seed", str(seed), "--seconds",
           str(seconds), "--status", str(status)]
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=seconds + 240)
        died = f"died (exit status {p.returncode})" if p.returncode != 0 else ""
        stderr = p.stderr
    except subprocess.TimeoutExpired as exc:
        died, stderr = "hung (killed after the time budget + 240 s)", str(exc.stderr or "")
    if died:
        last = int(status.read_text()) if status.exists() else -1
        desc = _describe_case(seed, last) if last >= 0 else "?"
        raise AssertionError(
            f"the fuzz worker {died} at seed {seed}, case {last}:\n"
            f"  {desc}\nreplay: python tests/test_fuzz.py --seed {seed} --case {last}\n"
            f"stderr:\n{stderr[-4000:]}")
    line = [ln for ln in p.stdout.splitlines() if ln.startswith("FUZZ-SUMMARY ")][-1]
    s = json.loads(line[len("FUZZ-SUMMARY "):])
    outcomes = collections.Counter()
    for k, v in s["by_entry"].items():
        outcomes[k.split(" -> ")[1]] += v
    with capsys.disabled():
        print(f"\nfuzz: {s['cases']} inputs in {s['seconds']:.1f} s (seed {seed}); outcomes: "
              + ", ".join(f"{k} {v}" for k, v in sorted(outcomes.items())))
    assert s["cases"] > 100
    assert not s["bad"], "bad errors (seed {}):\n{}".format(
        seed, "\n".join(f"  case {b['case']}: {b['input']}\n    -> {b['error']}"
                        for b in s["bad"]))


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=DEFAULT_SEED)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--status", default=None)
    ap.add_argument("--case", type=int, default=None, help="replay this case only")
    a = ap.parse_args()
    if a.case is not None:
        print(_describe_case(a.seed, a.case), flush=True)
    sys.exit(_worker(a.seed, a.seconds, a.status, a.case))
