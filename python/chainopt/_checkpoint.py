"""Checkpoint files of long optimizations: atomic JSON files holding the complete state of one or
more runs, each entry keyed by a fingerprint of the run's settings.

A checkpoint file is ``{"format": "chainopt-checkpoint", "version": 1, "entries": {key: entry}}``.
Floats are written with their exact value (JSON ``repr``; ``Infinity``/``NaN`` for non-finite
values), numpy arrays as ``{"__ndarray__": nested list, "dtype": ..., "shape": ...}``, so a state
read back is bit-identical to the one written.  Every write goes to a temporary file in the same
folder, is flushed and fsync'ed and then replaces the file with :func:`os.replace`, so a process
killed at any moment leaves either the previous or the new checkpoint, never a torn one.

One process at a time may write a checkpoint file (entries of other runs are kept, but two
processes writing the same file concurrently would drop each other's entries); a write removes
the temporary files that killed writers left behind.
"""

from __future__ import annotations

import hashlib
import json
import os
import time

import numpy as np

from .errors import CheckpointError

FORMAT = "chainopt-checkpoint"
VERSION = 1


def encode(obj):
    """JSON-ready copy of obj (dicts, lists, tuples, numpy arrays and scalars, floats, ints)."""
    if isinstance(obj, np.ndarray):
        return {"__ndarray__": obj.tolist(), "dtype": obj.dtype.str, "shape": list(obj.shape)}
    if isinstance(obj, dict):
        return {str(k): encode(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [encode(v) for v in obj]
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    return obj


def decode(obj):
    """Inverse of :func:`encode` (tuples come back as lists)."""
    if isinstance(obj, dict):
        if "__ndarray__" in obj:
            return np.array(obj["__ndarray__"], dtype=np.dtype(obj["dtype"])).reshape(
                obj["shape"])
        return {k: decode(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [decode(v) for v in obj]
    return obj


def fingerprint(settings) -> str:
    """A stable key of a run's settings (anything :func:`encode` accepts)."""
    text = json.dumps(encode(settings), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def atomic_write_text(path: str, text: str) -> None:
    """Write text to path atomically: temporary file in the same folder, flush, fsync,
    os.replace (then fsync the folder where the system allows it)."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    tmp = os.path.join(folder, f".{os.path.basename(path)}.tmp{os.getpid()}")
    try:
        with open(tmp, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # e.g. folders cannot be opened on this system
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


class Store:
    """The entries of one checkpoint file, read once when opened and written whole by
    :meth:`put`."""

    def __init__(self, path):
        self.path = os.fspath(path)
        self.entries: dict = {}
        if os.path.exists(self.path):
            try:
                with open(self.path) as fh:
                    d = json.load(fh)
            except (OSError, ValueError) as exc:
                raise CheckpointError(f"checkpoint {self.path!r} cannot be read: {exc}") from None
            if not isinstance(d, dict) or d.get("format") != FORMAT:
                raise CheckpointError(f"{self.path!r} is not a chainopt checkpoint file")
            if d.get("version") != VERSION:
                raise CheckpointError(f"checkpoint {self.path!r} has format version "
                                      f"{d.get('version')!r}; this chainopt reads {VERSION}")
            self.entries = d.get("entries") or {}

    def get(self, key: str):
        """The decoded entry of key, or None."""
        e = self.entries.get(key)
        return None if e is None else decode(e)

    def put(self, key: str, entry) -> None:
        """Set the entry of key and write the file atomically."""
        self.entries[key] = encode(entry)
        folder = os.path.dirname(os.path.abspath(self.path))
        os.makedirs(folder, exist_ok=True)
        atomic_write_text(self.path, json.dumps(
            {"format": FORMAT, "version": VERSION, "entries": self.entries}))
        # temporary files left by writers that were killed before their os.replace
        stale = f".{os.path.basename(self.path)}.tmp"
        for name in os.listdir(folder):
            if name.startswith(stale):
                try:
                    os.unlink(os.path.join(folder, name))
                except OSError:
                    pass


def x_digest(x) -> str:
    """Short digest of a float64 vector (identifies an evaluated point when replaying)."""
    return hashlib.blake2b(np.ascontiguousarray(x, dtype=np.float64).tobytes(),
                           digest_size=8).hexdigest()


class RunCheckpoint:
    """The entry of one optimization in a checkpoint file: the annealing stage's state with the
    objective's counters (``"sa"``), the log of the NLopt stages' evaluations with the counters
    at their start (``"nlopt"``), and the result when the run is over (``"done"``)."""

    def __init__(self, path, settings: dict, every: float, resume: bool, obj):
        self.store = Store(path)
        self.key = fingerprint(settings)
        self.every, self.obj = every, obj
        self.entry = (self.store.get(self.key) if resume else None) or {}
        self.wall0 = float(self.entry.get("wall_time", 0.0))
        self.t0 = time.perf_counter()
        self.last = time.monotonic()

    def due(self) -> bool:
        return time.monotonic() - self.last >= self.every

    def write(self) -> None:
        self.entry["wall_time"] = self.wall0 + time.perf_counter() - self.t0
        self.store.put(self.key, self.entry)
        self.last = time.monotonic()

    # ---- NLopt stages: replay the logged evaluations, then log and save new ones
    def start_nlopt(self) -> bool:
        """Log the NLopt stages' evaluations from here on (True), or, when the entry already
        has a log, reset the objective's counters to its start and replay it (False)."""
        st = self.entry.get("nlopt")
        if st is None:
            self.entry["nlopt"] = {"start": self.obj.state(), "evals": []}
            self.obj.record()
        else:
            self.obj.set_state(st["start"])
            self.obj.record(st["evals"])
        self.entry["nlopt"]["evals"] = self.obj.log
        return st is None

    def after_eval(self) -> None:
        if not self.obj.replaying and self.due():
            self.write()


class SAStage:
    """anneal()'s checkpoint interface on an optimization's entry: the annealing state is
    saved together with the objective's counters (restored on load)."""

    def __init__(self, run: RunCheckpoint):
        self.run = run

    def load(self):
        st = self.run.entry.get("sa")
        if st is None:
            return None
        self.run.obj.set_state(st["objective"])
        return st["anneal"]

    def save(self, state: dict) -> None:
        self.run.entry["sa"] = {"anneal": state, "objective": self.run.obj.state()}
        self.run.write()


def optimize_settings(rider, cadence_rpm, ring, method, seed, max_evals, x0, chains, rtol, atol, mode,
              sa_options, cycles) -> dict:
    """What determines an optimization's course (not threads or progress, which do not)."""
    ring_key = ring if isinstance(ring, str) else {"params": list(ring.params),
                                                   "teeth": getattr(ring, "teeth", None)}
    return {"kind": "chainopt.optimize", "version": 1, "rider": fingerprint(rider.spec()),
            "cadence_rpm": cadence_rpm, "ring": ring_key, "method": method, "seed": seed,
            "max_evals": max_evals, "x0": x0, "chains": chains, "rtol": rtol, "atol": atol,
            "mode": mode, "cycles": cycles,
            "sa_options": {str(k): (repr(v) if callable(v) else v)
                           for k, v in sorted((sa_options or {}).items())}}
