"""Checkpoint files of long optimizations: atomic JSON files holding the complete state of one or
more runs, each entry keyed by a fingerprint of the run's settings.

Format (version 2)::

    {"format": "chainopt-checkpoint", "version": 2,
     "entries": {key: {"settings": {...}, "state": {...}, "sha256": "..."}}}

``key`` is :func:`fingerprint` of ``settings`` (everything that determines the run's course),
``state`` the run's saved state.  Floats are written with their exact value (JSON ``repr``;
``Infinity``/``NaN`` for non-finite values), numpy arrays as ``{"__ndarray__": nested list,
"dtype": ..., "shape": ...}``, so a state read back is bit-identical to the one written.  Every
write goes to a temporary file in the same folder (``.<name>.tmp<pid>-<thread>``), is flushed and
fsync'ed and then replaces the file with :func:`os.replace`, so a process killed at any moment
leaves either the previous or the new checkpoint, never a torn one; a write removes the
temporary files of writers that are no longer alive (the pid in the name), never a live one's.
Files of format version 1 are not resumed (a :class:`CheckpointError` says so; ``resume=False``
sets them aside).

Integrity.  ``sha256`` is the SHA-256 of the canonical JSON (sorted keys, no spaces) of
``{"key", "settings", "state"}``: an entry edited after it was written (by hand, by a tool, by a
disk error) fails the check and is refused when its run resumes ("was modified after it was
written"), as is an entry whose key does not match its settings.  A checksum recomputed by hand
still cannot feed garbage in: the state resumed is validated against the run it is for (key set,
types, array shapes matching the design-space size and the number of chains, finite and
positive temperatures and step lengths, counts that are non-negative integers, points inside the
bounds, histories of (evaluations, power) pairs, evaluation logs of [16-digit hex digest, power,
failed] with NaN exactly for the failed ones): :meth:`RunCheckpoint.__init__` checks
:func:`chainopt.optimize`'s own parts, :func:`chainopt.anneal.anneal` its annealing state.  Any
problem raises :class:`CheckpointError` naming the file and what is wrong, never another
exception.

One writer.  A :class:`CheckpointFile` (and so a :class:`RunCheckpoint`) holds an advisory lock
(``fcntl.flock``, non-blocking) on the sibling file ``<file>.lock`` from its creation until
:meth:`~CheckpointFile.close` (also a context manager; closing twice is harmless; the lock file
is removed on close, and one left by a killed process is taken over).  A second writer -- another
process, or a second open checkpoint of the same file in this process -- gets
``CheckpointError("checkpoint X is in use by another run (pid N) ...")``.  Runs that share one
file one after another (:func:`chainopt.study.optimal_ring`) each take and release the lock;
runs on different files (threads or processes of :mod:`chainopt.parallel`) do not interact.
Creating the lock file also checks, before the run starts, that the checkpoint's folder exists
(or is created) and is writable: if not, :class:`CheckpointError` gives the path and the
system's reason.  A checkpoint that is never closed releases the lock when it is garbage
collected.  (On systems without ``fcntl`` the lock is not enforced.)

Resume rules (``resume`` of :func:`chainopt.optimize` and :func:`chainopt.anneal.anneal`):

- ``resume=True``: a file that cannot be used (unreadable, not a checkpoint, another format
  version) and an entry of this run that fails the integrity check or the validation raise
  :class:`CheckpointError`; so does a file without an intact entry of this run that holds a
  damaged entry (it may be this run's, e.g. with its key edited).  Damaged entries of other runs
  do not stop a run whose own entry is intact.  Without an entry for this run's settings the
  run starts afresh; if the file holds runs of the same kind that could have been meant -- an
  unfinished one, or a finished one not written or resumed earlier in this process (so the
  later runs of a study sharing the file stay quiet) -- a :class:`ChainoptWarning` lists how
  the closest of them differs, e.g. ``"checkpoint X holds no run with these settings; the
  closest saved run (unfinished) differs in max_evals (3000 -> 4000), seed (0 -> 1); starting
  afresh"``.
- ``resume=False``: the run starts afresh and replaces its own entry at its first write; the
  intact entries of other runs are kept, damaged ones are dropped with a
  :class:`ChainoptWarning`.  A file that cannot be used is set aside as ``<file>.bad``
  (``.bad.1``, ... if taken) with a :class:`ChainoptWarning` saying its old content was
  unreadable and is replaced; a folder in its place stays a :class:`CheckpointError`.
"""

from __future__ import annotations

import errno
import hashlib
import json
import math
import numbers
import os
import re
import sys
import threading
import time
import warnings

import numpy as np

from .errors import ChainoptWarning, CheckpointError

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None

FORMAT = "chainopt-checkpoint"
VERSION = 2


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


def _canonical(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"))


def fingerprint(settings) -> str:
    """A stable key of a run's settings (anything :func:`encode` accepts)."""
    return hashlib.sha256(_canonical(encode(settings)).encode()).hexdigest()[:32]


#: model-spec fields added after runs were first saved, left out of a rider's fingerprint while
#: they hold these values (the physics of the runs saved before them), so that those runs stay
#: valid; any other value is part of the fingerprint
SPEC_ADDED = {"fv_curve": 0, "activation_form": 0, "fv_ecc": 0.0, "rigid_tendon": 0}


def rider_fingerprint(rider) -> str:
    """:func:`fingerprint` of ``rider.spec()`` without the :data:`SPEC_ADDED` fields at their
    values."""
    spec = {k: v for k, v in rider.spec().items()
            if not (k in SPEC_ADDED and v == SPEC_ADDED[k])}
    return fingerprint(spec)


def checksum(key: str, settings, state) -> str:
    """The integrity checksum of an entry: SHA-256 of the canonical JSON of its key and its
    encoded settings and state."""
    text = _canonical({"key": key, "settings": encode(settings), "state": encode(state)})
    return hashlib.sha256(text.encode()).hexdigest()


def atomic_write_text(path: str, text: str) -> None:
    """Write text to path atomically: temporary file in the same folder (named after the pid and
    thread), flush, fsync, os.replace (then fsync the folder where the system allows it)."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    tmp = os.path.join(folder, f".{os.path.basename(path)}.tmp{os.getpid()}-"
                               f"{threading.get_ident()}")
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


def _alive(pid: int) -> bool:
    """Whether a process with this pid exists (a zombie counts as alive)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # e.g. PermissionError: it exists, owned by someone else
        return True
    return True


def remove_stale_tmp(path) -> list:
    """Remove the temporary files of path left by writers that are no longer alive (the pid is
    in the name); return the names removed.  This process's own files and those of live
    processes are kept."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    pat = re.compile(r"\." + re.escape(os.path.basename(path)) + r"\.tmp(\d+)(?:-\d+)?")
    removed = []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    for name in names:
        m = pat.fullmatch(name)
        if m is None:
            continue
        pid = int(m.group(1))
        if pid == os.getpid() or _alive(pid):
            continue
        try:
            os.unlink(os.path.join(folder, name))
            removed.append(name)
        except OSError:
            pass
    return removed


def _pkg_stacklevel() -> int:
    """stacklevel of warnings.warn called from a function of this package: the first frame
    outside the package (the user's call)."""
    pkg = os.path.dirname(os.path.abspath(__file__))
    f, level = sys._getframe(1), 1
    while f is not None and os.path.dirname(os.path.abspath(f.f_code.co_filename)) == pkg:
        f, level = f.f_back, level + 1
    return level


def _warn(message: str) -> None:
    warnings.warn(message, ChainoptWarning, stacklevel=_pkg_stacklevel())


# --------------------------------------------------------------------------- validation helpers
class Invalid(Exception):
    """A saved state does not fit the run (the message says where and why); turned into a
    CheckpointError naming the file by the caller."""


def _what(v) -> str:
    r = repr(v)
    if len(r) > 40:
        r = r[:37] + "..."
    return f"{r} ({type(v).__name__})"


def need_keys(d, name: str, required, optional=()) -> dict:
    """d must be a dict with every key of required and no keys outside required + optional."""
    if not isinstance(d, dict):
        raise Invalid(f"{name} is {_what(d)}, expected an object")
    missing = [k for k in required if k not in d]
    if missing:
        raise Invalid(f"{name} lacks {', '.join(map(repr, missing))}")
    extra = sorted(set(d) - set(required) - set(optional))
    if extra:
        raise Invalid(f"{name} has unexpected key(s) {', '.join(map(repr, extra))}")
    return d


def need_int(v, name: str, lo=None, hi=None) -> int:
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Integral):
        raise Invalid(f"{name} is {_what(v)}, expected an integer")
    v = int(v)
    if lo is not None and v < lo:
        raise Invalid(f"{name} = {v} is below {lo}")
    if hi is not None and v > hi:
        raise Invalid(f"{name} = {v} is above {hi}")
    return v


def need_bool(v, name: str) -> bool:
    if not isinstance(v, (bool, np.bool_)):
        raise Invalid(f"{name} is {_what(v)}, expected true or false")
    return bool(v)


def need_str(v, name: str) -> str:
    if not isinstance(v, str):
        raise Invalid(f"{name} is {_what(v)}, expected a string")
    return v


def need_real(v, name: str, *, nan=False, neg_inf=False, pos_inf=False, lo=None,
              lo_open=False) -> float:
    """v must be a real number (not a bool), finite unless nan/neg_inf/pos_inf allow those
    values; lo (with lo_open) bounds it from below."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real):
        raise Invalid(f"{name} is {_what(v)}, expected a number")
    v = float(v)
    if math.isnan(v) and not nan:
        raise Invalid(f"{name} is NaN")
    if (v == math.inf and not pos_inf) or (v == -math.inf and not neg_inf):
        raise Invalid(f"{name} is {v!r}")
    if lo is not None and math.isfinite(v) and (v < lo or (lo_open and v == lo)):
        raise Invalid(f"{name} = {v!r} is not {'>' if lo_open else '>='} {lo}")
    return v


def need_array(v, name: str, shape, *, kind="real") -> np.ndarray:
    """v as a float64 array (kind "real") or bool array (kind "bool") of exactly this shape
    (None: any 1-d shape)."""
    try:
        a = np.asarray(v)
    except Exception as exc:  # noqa: BLE001 - whatever numpy makes of garbage
        raise Invalid(f"{name} is not an array ({exc})") from None
    if kind == "bool":
        if a.dtype != np.bool_:
            raise Invalid(f"{name} has dtype {a.dtype}, expected bool")
    elif a.dtype == np.bool_ or a.dtype.kind not in "iuf":
        raise Invalid(f"{name} has dtype {a.dtype}, expected real numbers")
    if shape is None:
        if a.ndim != 1:
            raise Invalid(f"{name} has shape {a.shape}, expected a vector")
    elif a.shape != tuple(shape):
        raise Invalid(f"{name} has shape {a.shape}, expected {tuple(shape)}")
    return a if kind == "bool" else a.astype(np.float64)


def check_values(a: np.ndarray, name: str, *, nan=False, neg_inf=False, pos_inf=False,
                 lo=None, lo_open=False, hi=None, integer=False) -> np.ndarray:
    """Elementwise checks of a float array (finite unless nan/neg_inf/pos_inf allow those
    values; lo/hi scalars or arrays broadcast to a's shape); the message names the first bad
    element."""
    flat = a.ravel()

    def check(bad, why):
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            idx = np.unravel_index(i, a.shape) if a.ndim else ()
            where = "[" + ", ".join(str(int(j)) for j in idx) + "]" if idx else ""
            raise Invalid(f"{name}{where} = {float(flat[i])!r} "
                          f"{why(i) if callable(why) else why}")

    if not nan:
        check(np.isnan(flat), "is NaN")
    if not pos_inf:
        check(np.isposinf(flat), "is infinite")
    if not neg_inf:
        check(np.isneginf(flat), "is infinite")
    fin = np.isfinite(flat)
    if lo is not None:
        lo_b = np.broadcast_to(np.asarray(lo, float), a.shape).ravel()
        check(fin & ((flat <= lo_b) if lo_open else (flat < lo_b)),
              lambda i: f"is not {'>' if lo_open else '>='} {float(lo_b[i])!r}")
    if hi is not None:
        hi_b = np.broadcast_to(np.asarray(hi, float), a.shape).ravel()
        check(fin & (flat > hi_b), lambda i: f"is above {float(hi_b[i])!r}")
    if integer:
        check(fin & (flat != np.round(flat)), "is not a whole number")
    return a


def need_history(v, name: str) -> list:
    """A history: a list of [evaluations (int >= 0, non-decreasing), best power (a number,
    -inf before any success, never NaN or +inf)] pairs, i.e. a (k, 2) table."""
    if not isinstance(v, list):
        raise Invalid(f"{name} is {_what(v)}, expected a list of [evaluations, power] pairs")
    last = 0
    for i, e in enumerate(v):
        if not isinstance(e, (list, tuple)) or len(e) != 2:
            raise Invalid(f"{name}[{i}] is {_what(e)}, expected an [evaluations, power] pair")
        k = need_int(e[0], f"{name}[{i}][0]", lo=0)
        if k < last:
            raise Invalid(f"{name}[{i}][0] = {k} is below the previous count {last}")
        last = k
        need_real(e[1], f"{name}[{i}][1]", neg_inf=True)
    return v


def bounds_tolerance(lower, upper):
    """Slack of the bounds checks of saved points (NLopt may step a rounding error outside)."""
    return 1e-6 * np.abs(np.asarray(upper, float) - np.asarray(lower, float)) + 1e-12


def _check_objective_state(d, name, n, lower, upper) -> None:
    """The counters of chainopt.optimize's Objective: {nfev, nfail, ninaccurate, best_f,
    best_x}."""
    need_keys(d, name, ("nfev", "nfail", "ninaccurate", "best_f", "best_x"))
    nfev = need_int(d["nfev"], f"{name}.nfev", lo=0)
    nfail = need_int(d["nfail"], f"{name}.nfail", lo=0, hi=nfev)
    need_int(d["ninaccurate"], f"{name}.ninaccurate", lo=0, hi=nfail)
    best = need_real(d["best_f"], f"{name}.best_f", neg_inf=True)
    if d["best_x"] is None:
        if best != -math.inf:
            raise Invalid(f"{name}.best_x is null although best_f = {best!r}")
        return
    if best == -math.inf:
        raise Invalid(f"{name}.best_x is set although best_f is -inf (no success yet)")
    if n is not None:
        x = need_array(d["best_x"], f"{name}.best_x", (n,))
        _check_point(x, f"{name}.best_x", lower, upper)


def _check_point(x, name, lower, upper) -> None:
    check_values(x, name)
    if lower is not None:
        tol = bounds_tolerance(lower, upper)
        check_values(x, name, lo=np.asarray(lower) - tol, hi=np.asarray(upper) + tol)


_DIGEST = re.compile(r"[0-9a-f]{16}")


def _check_nlopt(d, name, n, lower, upper) -> None:
    need_keys(d, name, ("start", "evals"))
    _check_objective_state(d["start"], f"{name}.start", n, lower, upper)
    ev = d["evals"]
    if not isinstance(ev, list):
        raise Invalid(f"{name}.evals is {_what(ev)}, expected a list")
    for i, e in enumerate(ev):
        w = f"{name}.evals[{i}]"
        if not isinstance(e, list) or len(e) != 3:
            raise Invalid(f"{w} is {_what(e)}, expected [digest, power, failed]")
        dg, v, failed = e
        if not isinstance(dg, str) or not _DIGEST.fullmatch(dg):
            raise Invalid(f"{w}[0] is {_what(dg)}, expected a 16-digit hex digest string")
        # failed: true, false, or "inaccurate" (simulated, but scored as failed for its energy
        # residual)
        if failed != "inaccurate":
            failed = need_bool(failed, f"{w}[2]")
        if failed:
            if not (isinstance(v, float) and math.isnan(v)):
                raise Invalid(f"{w} is a failed evaluation with power {_what(v)}, expected NaN")
        else:
            need_real(v, f"{w}[1]")


def _check_done(d, name, n, lower, upper) -> None:
    need_keys(d, name, ("x", "mean_crank_power", "nfev", "nfail", "message", "success",
                        "history"), ("verified_power", "ninaccurate", "certificate", "starts"))
    if "certificate" in d:
        _check_certificate(d["certificate"], f"{name}.certificate")
    if "starts" in d:
        if not isinstance(d["starts"], list):
            raise Invalid(f"{name}.starts is {_what(d['starts'])}, expected a list")
        for i, e in enumerate(d["starts"]):
            _check_start(e, f"{name}.starts[{i}]", n, lower, upper)
    if "ninaccurate" in d:
        need_int(d["ninaccurate"], f"{name}.ninaccurate", lo=0)
    if n is not None:
        _check_point(need_array(d["x"], f"{name}.x", (n,)), f"{name}.x", lower, upper)
    else:
        check_values(need_array(d["x"], f"{name}.x", None), f"{name}.x")
    need_real(d["mean_crank_power"], f"{name}.mean_crank_power")
    nfev = need_int(d["nfev"], f"{name}.nfev", lo=1)
    need_int(d["nfail"], f"{name}.nfail", lo=0, hi=nfev)
    need_str(d["message"], f"{name}.message")
    need_bool(d["success"], f"{name}.success")
    need_history(d["history"], f"{name}.history")
    if d.get("verified_power") is not None:
        need_real(d["verified_power"], f"{name}.verified_power", nan=True)


def _check_certificate(d, name) -> None:
    """A convergence certificate (chainopt.optimize.Certificate.as_dict)."""
    need_keys(d, name, ("projected_gradient", "active_bounds", "last_gain", "rounds",
                        "converged", "rtol", "starts_agreeing", "starts"), ("line_gain",))
    for k in ("projected_gradient", "last_gain", "rtol"):
        need_real(d[k], f"{name}.{k}", nan=True)
    if d.get("line_gain") is not None:
        need_real(d["line_gain"], f"{name}.line_gain", nan=True)
    if not isinstance(d["active_bounds"], list) or \
            not all(isinstance(b, str) for b in d["active_bounds"]):
        raise Invalid(f"{name}.active_bounds is {_what(d['active_bounds'])}, expected a list of "
                      "strings")
    need_int(d["rounds"], f"{name}.rounds", lo=0)
    need_bool(d["converged"], f"{name}.converged")
    for k in ("starts_agreeing", "starts"):
        if d[k] is not None:
            need_int(d[k], f"{name}.{k}", lo=0)


def _check_start(d, name, n, lower, upper) -> None:
    """One start's end point of method "converge" (chainopt.optimize.StartEnd.as_dict)."""
    need_keys(d, name, ("x", "mean_crank_power", "certificate", "seed", "nfev", "message"),
              ("anchor", "path_power"))
    if n is not None:
        _check_point(need_array(d["x"], f"{name}.x", (n,)), f"{name}.x", lower, upper)
    need_real(d["mean_crank_power"], f"{name}.mean_crank_power", nan=True)
    _check_certificate(d["certificate"], f"{name}.certificate")
    need_int(d["seed"], f"{name}.seed", lo=0)
    need_int(d["nfev"], f"{name}.nfev", lo=0)
    need_str(d["message"], f"{name}.message")
    if "anchor" in d:
        need_int(d["anchor"], f"{name}.anchor", lo=0)
    if "path_power" in d:
        need_real(d["path_power"], f"{name}.path_power", nan=True)


def check_run_entry(entry, *, n=None, lower=None, upper=None, method=None,
                    max_evals=None) -> None:
    """Validate a :class:`RunCheckpoint` entry (chainopt.optimize's state): its keys, the
    objective's counters (never more evaluations than the run's ``max_evals``), the NLopt log,
    the result; raises :class:`Invalid`.  The annealing state inside ``"sa"`` is checked by
    anneal() when it loads it (it knows the chains and the schedule)."""
    need_keys(entry, "the entry", (), ("sa", "nlopt", "converge", "done", "wall_time"))
    if isinstance(max_evals, int):
        for part, obj_key in (("sa", "objective"), ("nlopt", "start"), ("done", None)):
            d = entry.get(part)
            d = d.get(obj_key) if isinstance(d, dict) and obj_key else d
            v = d.get("nfev") if isinstance(d, dict) else None
            if isinstance(v, int) and not isinstance(v, bool) and v > max_evals:
                where = f"{part}.{obj_key}.nfev" if obj_key else f"{part}.nfev"
                raise Invalid(f"{where} = {v} is more than the run's max_evals = {max_evals}")
        nl = entry.get("nlopt")
        if isinstance(nl, dict) and isinstance(nl.get("evals"), list) \
                and isinstance(nl.get("start"), dict) and isinstance(nl["start"].get("nfev"), int) \
                and nl["start"]["nfev"] + len(nl["evals"]) > max_evals:
            raise Invalid(f"nlopt logs {len(nl['evals'])} evaluations after "
                          f"{nl['start']['nfev']}, more than the run's max_evals = {max_evals}")
    if "wall_time" in entry:
        need_real(entry["wall_time"], "wall_time", lo=0.0)
    if "done" in entry:
        extra = sorted(set(entry) - {"done", "wall_time"})
        if extra:
            raise Invalid(f"a finished run's entry also has {', '.join(map(repr, extra))}")
        _check_done(entry["done"], "done", n, lower, upper)
        return
    uses_sa = method is None or method == "sa" or method.startswith("pipeline:sa+")
    if "sa" in entry:
        if not uses_sa:
            raise Invalid(f"the entry has an annealing state but the method is {method!r}")
        sa = need_keys(entry["sa"], "sa", ("anneal", "objective"))
        if not isinstance(sa["anneal"], dict):
            raise Invalid(f"sa.anneal is {_what(sa['anneal'])}, expected an object")
        _check_objective_state(sa["objective"], "sa.objective", n, lower, upper)
        a = sa["anneal"].get("result", sa["anneal"])
        if isinstance(a, dict) and isinstance(a.get("nfev"), int) \
                and a["nfev"] > sa["objective"]["nfev"]:
            raise Invalid(f"sa.anneal counts {a['nfev']} evaluations but sa.objective only "
                          f"{sa['objective']['nfev']}")
    if "nlopt" in entry:
        if method == "sa":
            raise Invalid("the entry has an NLopt log but the method is 'sa'")
        _check_nlopt(entry["nlopt"], "nlopt", n, lower, upper)
    if "converge" in entry:
        if method is not None and not method.startswith("converge"):
            raise Invalid(f"the entry has starts of method 'converge' but the method is "
                          f"{method!r}")
        cv = need_keys(entry["converge"], "converge", ("starts", "objective", "ngrad",
                                                       "history"))
        if not isinstance(cv["starts"], list):
            raise Invalid(f"converge.starts is {_what(cv['starts'])}, expected a list")
        for i, e in enumerate(cv["starts"]):
            _check_start(e, f"converge.starts[{i}]", n, lower, upper)
        _check_objective_state(cv["objective"], "converge.objective", n, lower, upper)
        need_int(cv["ngrad"], "converge.ngrad", lo=0, hi=cv["objective"]["nfev"])
        need_history(cv["history"], "converge.history")


# --------------------------------------------------------------------------- the file
def _entry_problem(key, e) -> str | None:
    """Why the stored entry e of key cannot be trusted (None if it can)."""
    if not isinstance(e, dict) or set(e) != {"settings", "state", "sha256"}:
        return "is damaged (not an object of settings, state and sha256)"
    if not isinstance(e["sha256"], str):
        return f"is damaged (its sha256 is {_what(e['sha256'])})"
    try:
        ok = checksum(key, e["settings"], e["state"]) == e["sha256"]
    except (TypeError, ValueError) as exc:
        return f"is damaged ({exc})"
    if not ok:
        return "was modified after it was written (its sha256 checksum does not match)"
    if fingerprint(e["settings"]) != key:
        return "is stored under a key that does not match its settings"
    return None


def _finished(state) -> bool:
    """Whether a raw (encoded) state is a finished run's."""
    if not isinstance(state, dict):
        return False
    a = state.get("anneal")
    return "done" in state or (isinstance(a, dict) and "result" in a)


def _diff(old, new, prefix=""):
    """[(name, old, new)] of the settings that differ (dicts one level into sub-keys)."""
    out = []
    for k in sorted(set(old) | set(new)):
        a, b = old.get(k, "<unset>"), new.get(k, "<unset>")
        name = f"{prefix}{k}"
        if isinstance(a, dict) and isinstance(b, dict) and "__ndarray__" not in a \
                and "__ndarray__" not in b and not prefix:
            out.extend(_diff(a, b, name + "."))
        elif _canonical(a) != _canonical(b):
            out.append((name, a, b))
    return out


def _short(v) -> str | None:
    if v == "<unset>":
        return "unset"
    s = _canonical(v)
    return s if len(s) <= 24 else None


def _describe(diffs) -> str:
    parts = []
    for name, a, b in diffs:
        sa, sb = _short(a), _short(b)
        parts.append(f"{name} ({sa} -> {sb})" if sa is not None and sb is not None else name)
    return ", ".join(parts)


class Store:
    """The entries of one checkpoint file, read once when opened and written whole by
    :meth:`put`.  ``replace_unusable``: a file that cannot be used is set aside as
    ``<file>.bad`` with a :class:`ChainoptWarning` (instead of a :class:`CheckpointError`)."""

    def __init__(self, path, *, replace_unusable: bool = False):
        self.path = os.fspath(path)
        self.entries: dict = {}
        self._settings: dict = {}
        if os.path.isdir(self.path):
            raise CheckpointError(f"checkpoint {self.path!r} is a folder, not a file")
        if not os.path.exists(self.path):
            return
        problem = self._read()
        if problem is None:
            return
        if not replace_unusable:
            raise CheckpointError(f"checkpoint {self.path!r} {problem}; delete it or pass "
                                  "resume=False to set it aside and start afresh")
        bad = self._set_aside()
        self.entries = {}
        _warn(f"checkpoint {self.path!r} {problem}: its old content was unreadable and is "
              f"replaced (kept as {os.path.basename(bad)!r})")

    def _read(self) -> str | None:
        try:
            with open(self.path, encoding="utf-8") as fh:
                d = json.load(fh)
        except (OSError, ValueError, RecursionError) as exc:
            return f"cannot be read: {exc}"
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            return 'is not a chainopt checkpoint file (no "format": "chainopt-checkpoint")'
        if d.get("version") != VERSION or isinstance(d.get("version"), bool):
            return (f"has format version {d.get('version')!r}; this chainopt reads {VERSION} "
                    "(a file of another version cannot be resumed)")
        if set(d) != {"format", "version", "entries"}:
            extra = sorted(set(d) - {"format", "version", "entries"})
            return ("is damaged: " + ('it lacks "entries"' if "entries" not in d else
                                      f"unexpected key(s) {', '.join(map(repr, extra))}"))
        if not isinstance(d["entries"], dict):
            return f"is damaged: its \"entries\" is {_what(d['entries'])}, not an object"
        self.entries = d["entries"]
        return None

    def _set_aside(self) -> str:
        bad, k = f"{self.path}.bad", 0
        while os.path.lexists(bad):
            k += 1
            bad = f"{self.path}.bad.{k}"
        try:
            os.replace(self.path, bad)
        except OSError as exc:
            raise CheckpointError(f"checkpoint {self.path!r} cannot be used and cannot be set "
                                  f"aside as {bad!r}: {exc.strerror or exc}") from None
        return bad

    def get(self, key: str):
        """The decoded state of key's entry, None if there is none; CheckpointError if the
        entry fails the integrity check or cannot be decoded."""
        e = self.entries.get(key)
        if e is None:
            return None
        problem = _entry_problem(key, e)
        if problem is None:
            try:
                return decode(e["state"])
            except (TypeError, ValueError, KeyError, OverflowError, AttributeError,
                    RecursionError) as exc:
                problem = f"cannot be decoded ({type(exc).__name__}: {exc})"
        raise CheckpointError(f"checkpoint {self.path!r}: the entry of this run {problem}; "
                              "delete the file or pass resume=False to start afresh")

    def closest(self, settings, exclude=()):
        """(finished, diffs) of the saved run whose settings differ least from settings, among
        the intact entries of the same kind that are unfinished or whose key is not in exclude;
        None if there is none."""
        new = encode(settings)
        best = None
        for i, (key, e) in enumerate(self.entries.items()):
            if _entry_problem(key, e) is not None or not isinstance(e["settings"], dict) \
                    or e["settings"].get("kind") != new.get("kind"):
                continue  # damaged, or a run of another kind (anneal() vs optimize())
            fin = _finished(e["state"])
            if fin and key in exclude:
                continue
            d = _diff(e["settings"], new)
            if not d:
                continue
            rank = (len(d), fin, i)
            if best is None or rank < best[0]:
                best = (rank, fin, d)
        return None if best is None else (best[1], best[2])

    def put(self, key: str, state, settings) -> None:
        """Set the entry of key (with its settings and checksum) and write the file
        atomically; then remove the temporary files of writers no longer alive."""
        s = self._settings.get(key)
        if s is None:
            s = self._settings[key] = encode(settings)
        st = encode(state)
        self.entries[key] = {"settings": s, "state": st,
                             "sha256": hashlib.sha256(_canonical(
                                 {"key": key, "settings": s, "state": st}).encode()).hexdigest()}
        folder = os.path.dirname(os.path.abspath(self.path))
        os.makedirs(folder, exist_ok=True)
        atomic_write_text(self.path, json.dumps(
            {"format": FORMAT, "version": VERSION, "entries": self.entries}))
        remove_stale_tmp(self.path)


# --------------------------------------------------------------------------- the lock
class Lock:
    """An exclusive advisory lock (flock, non-blocking) on ``<path>.lock``, which holds the
    owner's pid; :class:`CheckpointError` when another writer holds it or the file cannot be
    created.  The lock file is removed on release (a leftover of a killed owner is taken
    over)."""

    def __init__(self, path):
        self.target = os.fspath(path)
        self.path = f"{self.target}.lock"
        self.fd = None
        self.pid = os.getpid()
        folder = os.path.dirname(os.path.abspath(self.target))
        try:
            os.makedirs(folder, exist_ok=True)
        except OSError as exc:
            raise CheckpointError(f"checkpoint {self.target!r} cannot be written: its folder "
                                  f"{folder!r} cannot be created ({exc.strerror or exc})") \
                from None
        if not os.access(folder, os.W_OK | os.X_OK):
            raise CheckpointError(f"checkpoint {self.target!r} cannot be written: its folder "
                                  f"{folder!r} is not writable ({os.strerror(errno.EACCES)})")
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise CheckpointError(f"checkpoint {self.target!r} cannot be written: the lock "
                                      f"file {self.path!r} cannot be created "
                                      f"({exc.strerror or exc})") from None
            if fcntl is None:  # pragma: no cover
                break
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                if exc.errno not in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EACCES):
                    os.close(fd)
                    raise CheckpointError(f"checkpoint {self.target!r} cannot be locked for "
                                          f"writing: {self.path!r}: {exc.strerror or exc}") \
                        from None
                holder = self._holder(fd)
                os.close(fd)
                mine = " -- this process: close the other run's checkpoint first" \
                    if holder == str(os.getpid()) else ""
                raise CheckpointError(
                    f"checkpoint {self.target!r} is in use by another run (pid {holder}{mine}); "
                    "only one run at a time may write a checkpoint file: wait for it to end or "
                    "use another file") from None
            # the previous owner may have removed the file between our open and flock
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(self.path))
            except OSError:
                same = False
            if same:
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self.fd = fd

    @staticmethod
    def _holder(fd) -> str:
        try:
            os.lseek(fd, 0, os.SEEK_SET)
            text = os.read(fd, 64).decode("ascii", "replace").strip()
        except OSError:
            text = ""
        return text if text.isdigit() else "unknown"

    def release(self) -> None:
        """Remove the lock file and release the lock (only in the process that took it);
        calling it again does nothing."""
        fd, self.fd = self.fd, None
        if fd is None or os.getpid() != self.pid:
            return
        try:
            os.unlink(self.path)
        except OSError:
            pass
        try:
            os.close(fd)  # closing the descriptor releases the flock
        except OSError:
            pass


_used_lock = threading.Lock()
_used: dict = {}  # real path of a checkpoint file -> keys written or resumed in this process


def _used_keys(path) -> set:
    with _used_lock:
        return set(_used.get(os.path.realpath(path), ()))


def _mark_used(path, key) -> None:
    with _used_lock:
        _used.setdefault(os.path.realpath(path), set()).add(key)


class CheckpointFile:
    """One run's entry in a checkpoint file, with the file's lock held from creation until
    :meth:`close` (a context manager too).  ``saved`` is the entry's decoded state when
    ``resume`` and the file holds it (checked for integrity), else None.  See the module
    docstring for the resume rules."""

    def __init__(self, path, settings, resume: bool):
        self.path = os.fspath(path)
        self.settings = settings
        self.key = fingerprint(settings)
        self.resume = bool(resume)
        self.closed = False
        self._lock = None
        if os.path.isdir(self.path):
            raise CheckpointError(f"checkpoint {self.path!r} is a folder, not a file")
        self._lock = Lock(self.path)
        try:
            self.store = Store(self.path, replace_unusable=not self.resume)
            damaged = {k: p for k, p in ((k, _entry_problem(k, e))
                                         for k, e in self.store.entries.items()) if p}
            self.saved = self.store.get(self.key) if self.resume else None
            if self.resume and self.saved is None and damaged:
                k, p = next(iter(damaged.items()))
                raise CheckpointError(
                    f"checkpoint {self.path!r} holds no intact entry for this run, and its entry "
                    f"{k[:12]!r}... {p}: it may be this run's; delete the file or pass "
                    "resume=False to start afresh (which drops the damaged entries)")
            if not self.resume:
                for k, p in damaged.items():
                    del self.store.entries[k]
                    if k != self.key:
                        _warn(f"checkpoint {self.path!r}: the entry {k[:12]!r}... of another "
                              f"run {p}; it is dropped")
            if self.resume and self.saved is None and self.store.entries:
                near = self.store.closest(settings, exclude=_used_keys(self.path))
                if near is not None:
                    fin, diffs = near
                    _warn(f"checkpoint {self.path!r} holds no run with these settings; the "
                          f"closest saved run ({'finished' if fin else 'unfinished'}) differs "
                          f"in {_describe(diffs)}; starting afresh")
            _mark_used(self.path, self.key)
        except BaseException:
            self.close()
            raise

    def invalid(self, problem: str) -> CheckpointError:
        """The CheckpointError of a saved state that does not fit the run."""
        return CheckpointError(f"checkpoint {self.path!r}: the saved state of this run is "
                               f"invalid: {problem}; delete the file or pass resume=False to "
                               "start afresh")

    def put(self, state) -> None:
        """Write state as this run's entry (atomically)."""
        if self.closed:
            raise CheckpointError(f"checkpoint {self.path!r} was closed: this run can no longer "
                                  "write it")
        self.store.put(self.key, state, self.settings)

    def close(self) -> None:
        """Release the file's lock; safe to call more than once."""
        self.closed = True
        lock, self._lock = self._lock, None
        if lock is not None:
            lock.release()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass


def x_digest(x) -> str:
    """Short digest of a float64 vector (identifies an evaluated point when replaying)."""
    return hashlib.blake2b(np.ascontiguousarray(x, dtype=np.float64).tobytes(),
                           digest_size=8).hexdigest()


class RunCheckpoint(CheckpointFile):
    """The entry of one optimization in a checkpoint file: the annealing stage's state with the
    objective's counters (``"sa"``), the log of the NLopt stages' evaluations with the counters
    at their start (``"nlopt"``), and the result when the run is over (``"done"``).  A resumed
    entry is validated against the run (``obj.space``: the design-space size and bounds;
    ``settings["method"]``: which parts it may have).  Holds the file's lock until
    :meth:`close`."""

    def __init__(self, path, settings: dict, every: float, resume: bool, obj):
        super().__init__(path, settings, resume)
        self.every, self.obj = every, obj
        try:
            if self.saved is not None:
                space = getattr(obj, "space", None)
                method = settings.get("method") if isinstance(settings, dict) else None
                try:
                    check_run_entry(self.saved, n=getattr(space, "n", None),
                                    lower=getattr(space, "lower", None),
                                    upper=getattr(space, "upper", None),
                                    method=method if isinstance(method, str) else None,
                                    max_evals=settings.get("max_evals")
                                    if isinstance(settings, dict) else None)
                except Invalid as exc:
                    raise self.invalid(str(exc)) from None
        except BaseException:
            self.close()
            raise
        self.entry = self.saved or {}
        self.wall0 = float(self.entry.get("wall_time", 0.0))
        self.t0 = time.perf_counter()
        self.last = time.monotonic()

    def due(self) -> bool:
        return time.monotonic() - self.last >= self.every

    def write(self) -> None:
        self.entry["wall_time"] = self.wall0 + time.perf_counter() - self.t0
        self.put(self.entry)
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
        self.path = run.path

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
    return {"kind": "chainopt.optimize", "version": 1, "rider": rider_fingerprint(rider),
            "cadence_rpm": cadence_rpm, "ring": ring_key, "method": method, "seed": seed,
            "max_evals": max_evals, "x0": x0, "chains": chains, "rtol": rtol, "atol": atol,
            "mode": mode, "cycles": cycles,
            "sa_options": {str(k): (repr(v) if callable(v) else v)
                           for k, v in sorted((sa_options or {}).items())}}
