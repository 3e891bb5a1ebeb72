"""Robustness of checkpoint files (chainopt._checkpoint): tampered and corrupted checkpoints are
refused with a CheckpointError naming the file and the problem (never another exception, never
a resumed run fed with garbage); resume=False replaces an unusable file; a resume whose settings
differ says so; one writer per file (a lock, tested across processes and within one); stale
temporary files are removed only when their writer is dead; an unwritable path fails at once.

The corruption battery starts from real checkpoints of short runs on the model (an unfinished
annealing state, an unfinished NLopt log, a finished run); the other tests use a cheap stand-in
for the simulation.
"""

import json
import os
import re
import subprocess
import sys
import textwrap
import time
import warnings
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import chainopt
from chainopt import _checkpoint as ck
from chainopt.anneal import anneal
from chainopt.errors import ChainoptWarning, CheckpointError

O = sys.modules["chainopt.objective"]

# short real runs (the model, 2 cycles): a few seconds each
SA = dict(ring="circular", method="sa", max_evals=24, seed=0, cycles=2)
PIPE = dict(ring="circular", method="pipeline:sa+LN_BOBYQA", max_evals=24, seed=0, cycles=2)


@pytest.fixture(scope="module")
def rider():
    return chainopt.Rider.default()


class _FakeCore:
    """A smooth stand-in for _core.simulate_batch (with a failing region)."""

    calls = 0

    @staticmethod
    def simulate_batch(model, rings, excs, rpm, **kw):
        _FakeCore.calls += 1
        p = 900.0 - 50.0 * np.sum((excs - 0.35) ** 2, axis=1) \
            - 2e4 * (rings[:, 0] - rings[:, 1]) ** 2 + rpm
        st = np.where(excs[:, 1] > 0.8, -5, 0).astype(np.int32)
        p = np.where(st == 0, p, 0.0)
        return (p, st, np.where(st == 0, 0.0, np.nan)) if kw.get("residual") else (p, st)


class _NoCore:
    """A core that must not be called (a refused checkpoint is refused before any simulation)."""

    @staticmethod
    def simulate_batch(*a, **kw):
        pytest.fail("simulated although the checkpoint should have been refused")


def _capture(run):
    """The texts of every checkpoint write made by run()."""
    texts = []
    orig = ck.atomic_write_text

    def spy(path, text):
        orig(path, text)
        texts.append(text)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(ck, "atomic_write_text", spy)
        result = run()
    return result, texts


def _state(text):
    """The decoded state of the only entry of a checkpoint text."""
    (e,) = json.loads(text)["entries"].values()
    return ck.decode(e["state"])


@pytest.fixture(scope="module")
def real(rider, tmp_path_factory):
    """Checkpoint texts of real runs: "sa" an unfinished annealing state, "nlopt" an unfinished
    NLopt log after the annealing stage, "done" a finished run; with the runs' results."""
    d = tmp_path_factory.mktemp("real")
    sa_res, sa_texts = _capture(lambda: chainopt.optimize(
        rider, 90.0, progress=False, checkpoint=d / "sa.ckpt", checkpoint_every=0, **SA))
    pipe_res, pipe_texts = _capture(lambda: chainopt.optimize(
        rider, 90.0, progress=False, checkpoint=d / "pipe.ckpt", checkpoint_every=0, **PIPE))
    mid_sa = [t for t in sa_texts if "sa" in _state(t)
              and "result" not in _state(t)["sa"]["anneal"]
              and _state(t)["sa"]["anneal"]["nfev"] >= 10]
    mid_nlopt = [t for t in pipe_texts if "done" not in _state(t)
                 and len(_state(t).get("nlopt", {}).get("evals", ())) >= 2]
    assert mid_sa and mid_nlopt and "done" in _state(sa_texts[-1])
    return {"texts": {"sa": mid_sa[len(mid_sa) // 2], "nlopt": mid_nlopt[0],
                      "done": sa_texts[-1]},
            "results": {"sa": sa_res, "nlopt": pipe_res, "done": sa_res},
            "kw": {"sa": SA, "nlopt": PIPE, "done": SA}}


# --------------------------------------------------------------------------- the battery
def _resign(d):
    """Recompute every entry's checksum (a tamperer who knows the scheme)."""
    for key, e in d["entries"].items():
        e["sha256"] = ck.checksum(key, e["settings"], e["state"])


def _edit_state(fn):
    """A corruption of the decoded state, then re-signed: the validation must catch it."""
    def apply(d):
        (key,) = d["entries"]
        e = d["entries"][key]
        st = ck.decode(e["state"])
        fn(st)  # in place
        e["state"] = ck.encode(st)
        e["sha256"] = ck.checksum(key, e["settings"], e["state"])
    return apply


def _edit_raw(fn, resign=True):
    """A corruption of the raw (JSON) file dict, re-signed unless told otherwise."""
    def apply(d):
        fn(d)
        if resign and isinstance(d.get("entries"), dict):
            for key, e in d["entries"].items():
                if isinstance(e, dict) and isinstance(e.get("settings"), dict) \
                        and "state" in e:
                    e["sha256"] = ck.checksum(key, e["settings"], e["state"])
    return apply


def _entry(d):
    (e,) = d["entries"].values()
    return e


def _an(st):
    return st["sa"]["anneal"]


def _set(path, value):
    """fn setting st[path...] = value (value may be a function of the old value)."""
    def fn(st):
        obj = st
        for k in path[:-1]:
            obj = obj[k]
        obj[path[-1]] = value(obj[path[-1]]) if callable(value) else value
    return fn


def _setitem(path, index, value):
    def fn(st):
        obj = st
        for k in path:
            obj = obj[k]
        obj[index] = value
    return fn


A = ("sa", "anneal")
OBJ = ("sa", "objective")
NAN, INF = float("nan"), float("inf")

# (base, id, kind, corruption, expected fragment of the message)
#   kind "text": the file's text -> bytes; "raw": the parsed file dict; "state": the decoded
#   state of the entry (re-signed)
CASES = [
    # ---- the file
    ("sa", "truncated file", "text", lambda t: t[: len(t) // 2].encode(), "cannot be read"),
    ("sa", "empty file", "text", lambda t: b"", "cannot be read"),
    ("sa", "not JSON (binary)", "text", lambda t: b"\x00\xff\xfegarbage", "cannot be read"),
    ("sa", "not JSON (text)", "text", lambda t: b"{not json", "cannot be read"),
    ("sa", "JSON list", "text", lambda t: b"[1, 2]", "is not a chainopt checkpoint"),
    ("sa", "wrong format", "raw", _edit_raw(lambda d: d.update(format="other")),
     "is not a chainopt checkpoint"),
    ("sa", "old format version 1", "raw", _edit_raw(lambda d: d.update(version=1)),
     "format version 1; this chainopt reads 2"),
    ("sa", "version a string", "raw", _edit_raw(lambda d: d.update(version="2")),
     "format version '2'"),
    ("sa", "version true", "raw", _edit_raw(lambda d: d.update(version=True)),
     "format version True"),
    ("sa", "entries missing", "raw", _edit_raw(lambda d: d.pop("entries")), 'lacks "entries"'),
    ("sa", "entries a list", "raw", _edit_raw(lambda d: d.update(entries=[1])),
     '"entries" is'),
    ("sa", "entries null", "raw", _edit_raw(lambda d: d.update(entries=None)),
     '"entries" is'),
    ("sa", "unexpected top-level key", "raw", _edit_raw(lambda d: d.update(extra=1)),
     "unexpected key"),
    # ---- the entry's integrity
    ("sa", "entry not an object", "raw",
     _edit_raw(lambda d: d["entries"].update({k: [1] for k in d["entries"]})), "damaged"),
    ("sa", "entry without sha256", "raw", _edit_raw(lambda d: _entry(d).pop("sha256"), False),
     "damaged"),
    ("sa", "sha256 not a string", "raw",
     _edit_raw(lambda d: _entry(d).update(sha256=123), False), "damaged"),
    ("sa", "NaN temperature, not re-signed", "raw",
     _edit_raw(lambda d: _entry(d)["state"]["sa"]["anneal"]["T"]["__ndarray__"]
               .__setitem__(0, NAN), False), "was modified after it was written"),
    ("sa", "nfev edited, not re-signed", "raw",
     _edit_raw(lambda d: _entry(d)["state"]["sa"]["objective"].update(nfev=3), False),
     "was modified after it was written"),
    ("done", "power edited, not re-signed", "raw",
     _edit_raw(lambda d: _entry(d)["state"]["done"].update(mean_crank_power=900.0), False),
     "was modified after it was written"),
    ("sa", "entry moved to another key", "raw",
     _edit_raw(lambda d: d.update(entries={"0" * 32: _entry(d)}), False),
     "holds no intact entry for this run"),
    ("sa", "settings edited and re-signed", "raw",
     _edit_raw(lambda d: _entry(d)["settings"].update(seed=5)),
     "does not match its settings"),
    ("sa", "array of a bad dtype", "raw",
     _edit_raw(lambda d: _entry(d)["state"]["sa"]["anneal"]["T"].update(dtype="nonsense")),
     "cannot be decoded"),
    ("sa", "array data and shape disagree", "raw",
     _edit_raw(lambda d: _entry(d)["state"]["sa"]["anneal"]["X"].update(shape=[7, 7])),
     "cannot be decoded"),
    # ---- the entry's structure (re-signed)
    ("sa", "state a list", "raw", _edit_raw(lambda d: _entry(d).update(state=[1, 2])),
     r"the entry is \[1, 2\] \(list\), expected an object"),
    ("sa", "unknown key in the entry", "state", _set(("bogus",), 1), "unexpected key"),
    ("sa", "wall_time NaN", "state", _set(("wall_time",), NAN), "wall_time is NaN"),
    ("sa", "wall_time negative", "state", _set(("wall_time",), -1.0), "wall_time = -1.0"),
    ("sa", "sa a number", "state", _set(("sa",), 5), "sa is 5"),
    ("sa", "sa without objective", "state", lambda st: st["sa"].pop("objective"),
     "lacks 'objective'"),
    ("sa", "anneal not an object", "state", _set(A, [1]), "sa.anneal is"),
    ("sa", "anneal without T", "state", lambda st: _an(st).pop("T"), "lacks 'T'"),
    ("sa", "NaN temperature", "state", _setitem(A + ("T",), 0, NAN), r"T\[0\] = nan is NaN"),
    ("sa", "infinite temperature", "state", _setitem(A + ("T",), 1, INF),
     r"T\[1\] = inf is infinite"),
    ("sa", "negative temperature", "state", _setitem(A + ("T",), 0, -3.0),
     r"T\[0\] = -3.0 is not > 0"),
    ("sa", "zero temperature", "state", _setitem(A + ("T",), 0, 0.0), r"T\[0\] = 0.0 is not >"),
    ("sa", "temperatures of 3 chains", "state", _set(A + ("T",), np.ones(3)),
     r"T has shape \(3,\), expected \(2,\)"),
    ("sa", "temperature a string", "state", _set(A + ("T",), "hot"), "T has dtype"),
    ("sa", "temperatures of objects", "state", _set(A + ("T",), [{"a": 1}, 2]), "T has dtype"),
    ("sa", "points of a smaller space", "state", _set(A + ("X",), lambda X: X[:, :-1]),
     r"X has shape \(2, 39\), expected \(2, 40\)"),
    ("sa", "NaN point", "state", _setitem(A + ("X",), (0, 3), NAN), r"X\[0, 3\] = nan"),
    ("sa", "point outside the bounds", "state", _setitem(A + ("Xopt",), (1, 0), 1e6),
     r"Xopt\[1, 0\] = 1000000.0 is above"),
    ("sa", "best point outside the bounds", "state", _setitem(A + ("xopt",), 2, -1e6),
     r"xopt\[2\] = -1000000.0 is not >="),
    ("sa", "zero step length", "state", _setitem(A + ("VM",), (0, 0), 0.0),
     r"VM\[0, 0\] = 0.0 is not > 0"),
    ("sa", "negative step length", "state", _setitem(A + ("VM",), (1, 5), -0.1),
     r"VM\[1, 5\] = -0.1"),
    ("sa", "NaN value", "state", _setitem(A + ("F",), 0, NAN), r"F\[0\] = nan is NaN"),
    ("sa", "infinite value", "state", _setitem(A + ("Fopt",), 0, INF), r"Fopt\[0\] = inf"),
    ("sa", "value above the chain's best", "state", _set(A + ("F",), lambda F: F + 1.0),
     "is above the chain's best"),
    ("sa", "fopt a string", "state", _set(A + ("fopt",), "500"), "fopt is '500'"),
    ("sa", "fopt not the best", "state", _set(A + ("fopt",), 5000.0),
     "is not the best of the chains"),
    ("sa", "FSTAR NaN", "state", _setitem(A + ("fstar",), (0, 1), NAN), r"fstar\[0, 1\] = nan"),
    ("sa", "negative acceptance count", "state", _setitem(A + ("nacp",), (0, 0), -1.0),
     r"nacp\[0, 0\] = -1.0"),
    ("sa", "fractional acceptance count", "state", _setitem(A + ("nacp",), (0, 0), 0.5),
     "is not a whole number"),
    ("sa", "active flags of floats", "state", _set(A + ("active",), np.ones(2)),
     "active has dtype float64, expected bool"),
    ("sa", "position of 3 numbers", "state", _set(A + ("position",), [0, 0, 0]),
     "position is"),
    ("sa", "position past the rounds", "state", _setitem(A + ("position",), 1, 99),
     r"position\[1\] \(round\) = 99 is above"),
    ("sa", "negative nfev", "state", _set(A + ("nfev",), -5), "nfev = -5 is below 0"),
    ("sa", "fractional nfev", "state", _set(A + ("nfev",), 3.5), "nfev is 3.5"),
    ("sa", "nfev true", "state", _set(A + ("nfev",), True), "nfev is True"),
    ("sa", "history of triples", "state", _set(A + ("history",), [[1, 2.0, 3]]),
     r"history\[0\] is"),
    ("sa", "history not a list", "state", _set(A + ("history",), 7), "history is 7"),
    ("sa", "history past nfev", "state", _set(A + ("history",), [[10 ** 6, 1.0]]),
     "history ends at 1000000 evaluations"),
    ("sa", "one generator for two chains", "state", _set(A + ("rng",), lambda r: r[:1]),
     "expected 2"),
    ("sa", "generator state a string", "state", _setitem(A + ("rng",), 0, "x"),
     r"rng\[0\] is 'x'"),
    ("sa", "other generator", "state",
     lambda st: _an(st)["rng"][0].update(bit_generator="MT19937"), "expected 'PCG64'"),
    ("sa", "even PCG64 increment", "state",
     lambda st: _an(st)["rng"][0]["state"].update(inc=2), "is even"),
    ("sa", "negative PCG64 state", "state",
     lambda st: _an(st)["rng"][1]["state"].update(state=-1), r"rng\[1\].state.state = -1"),
    ("sa", "objective nfev negative", "state", _set(OBJ + ("nfev",), -1),
     "sa.objective.nfev = -1 is below 0"),
    ("sa", "objective nfail above nfev", "state", _set(OBJ + ("nfail",), 10 ** 6),
     "sa.objective.nfail = 1000000 is above"),
    ("sa", "objective best NaN", "state", _set(OBJ + ("best_f",), NAN),
     "sa.objective.best_f is NaN"),
    ("sa", "objective best point of 3 numbers", "state", _set(OBJ + ("best_x",), np.ones(3)),
     r"sa.objective.best_x has shape \(3,\)"),
    ("sa", "objective best point missing", "state", _set(OBJ + ("best_x",), None),
     "best_x is null although"),
    ("sa", "objective counts fewer than the annealing", "state",
     lambda st: st["sa"]["objective"].update(nfev=1, nfail=0), "but sa.objective only 1"),
    ("sa", "NLopt log in an 'sa' run", "state",
     lambda st: st.update(nlopt={"start": st["sa"]["objective"], "evals": []}),
     "NLopt log but the method is 'sa'"),
    # ---- the NLopt log
    ("nlopt", "log digest not a string", "state", _setitem(("nlopt", "evals", 0), 0, 12345),
     r"nlopt.evals\[0\]\[0\] is 12345 \(int\), expected a 16-digit hex digest string"),
    ("nlopt", "log digest too short", "state", _setitem(("nlopt", "evals", 0), 0, "abc"),
     "16-digit hex digest"),
    ("nlopt", "log entry of 2 items", "state", _setitem(("nlopt", "evals"), 1, ["0" * 16, 1.0]),
     r"nlopt.evals\[1\] is"),
    ("nlopt", "log failed flag 0", "state", _setitem(("nlopt", "evals", 0), 2, 0),
     r"nlopt.evals\[0\]\[2\] is 0 \(int\)"),
    ("nlopt", "log power infinite", "state",
     lambda st: st["nlopt"]["evals"][0].__setitem__(slice(1, 3), [INF, False]),
     r"nlopt.evals\[0\]\[1\] is inf"),
    ("nlopt", "log power a string", "state",
     lambda st: st["nlopt"]["evals"][0].__setitem__(slice(1, 3), ["500", False]),
     "expected a number"),
    ("nlopt", "failed evaluation with a power", "state",
     lambda st: st["nlopt"]["evals"][0].__setitem__(slice(1, 3), [800.0, True]),
     "failed evaluation with power 800.0"),
    ("nlopt", "log not a list", "state", _set(("nlopt", "evals"), {"a": 1}),
     "nlopt.evals is"),
    ("nlopt", "log without start", "state", lambda st: st["nlopt"].pop("start"),
     "lacks 'start'"),
    ("nlopt", "log start nfail above nfev", "state",
     lambda st: st["nlopt"]["start"].update(nfail=10 ** 6), "nlopt.start.nfail"),
    # ---- the finished run
    ("done", "result of a smaller space", "state", _set(("done", "x"), np.zeros(39)),
     r"done.x has shape \(39,\), expected \(40,\)"),
    ("done", "result NaN", "state", _setitem(("done", "x"), 0, NAN), r"done.x\[0\] = nan"),
    ("done", "result outside the bounds", "state", _setitem(("done", "x"), 0, 99.0),
     r"done.x\[0\] = 99.0 is above"),
    ("done", "result power NaN", "state", _set(("done", "mean_crank_power"), NAN),
     "done.mean_crank_power is NaN"),
    ("done", "result nfev negative", "state", _set(("done", "nfev"), -1), "done.nfev = -1"),
    ("done", "result nfail above nfev", "state", _set(("done", "nfail"), 10 ** 6),
     "done.nfail = 1000000 is above"),
    ("done", "result message a number", "state", _set(("done", "message"), 3),
     "done.message is 3"),
    ("done", "result success a string", "state", _set(("done", "success"), "yes"),
     "done.success is 'yes'"),
    ("done", "result history of triples", "state", _set(("done", "history"), [[1, 2.0, 3]]),
     r"done.history\[0\] is"),
    ("done", "result verified power a string", "state", _set(("done", "verified_power"), "x"),
     "done.verified_power is 'x'"),
    ("done", "result without x", "state", lambda st: st["done"].pop("x"), "lacks 'x'"),
    ("done", "result with an unknown key", "state", _set(("done", "bogus"), 1),
     "unexpected key"),
    ("done", "result and an annealing state", "state", _set(("sa",), {}),
     "a finished run's entry also has 'sa'"),
]


@pytest.mark.parametrize("base,name,kind,corrupt,expected", CASES, ids=[c[1] for c in CASES])
def test_every_corruption_is_a_checkpoint_error(real, rider, tmp_path, monkeypatch, base, name,
                                                kind, corrupt, expected):
    text = real["texts"][base]
    p = tmp_path / "run.ckpt"
    if kind == "text":
        p.write_bytes(corrupt(text))
    elif kind == "raw":
        d = json.loads(text)
        corrupt(d)
        p.write_text(json.dumps(d))
    else:
        d = json.loads(text)
        _edit_state(corrupt)(d)
        p.write_text(json.dumps(d))
    monkeypatch.setattr(O, "_core", _NoCore)
    with pytest.raises(CheckpointError) as ei:
        chainopt.optimize(rider, 90.0, progress=False, checkpoint=p, resume=True,
                          **real["kw"][base])
    msg = str(ei.value)
    assert repr(str(p)) in msg, msg
    assert re.search(expected, msg), msg


@pytest.mark.parametrize("base", ["sa", "nlopt", "done"])
def test_the_untouched_checkpoints_resume_exactly(real, rider, tmp_path, base):
    """The control of the battery: the real checkpoints pass the validation and resume to the
    uninterrupted run's result."""
    p = tmp_path / "run.ckpt"
    p.write_text(real["texts"][base])
    with warnings.catch_warnings():
        warnings.simplefilter("error", ChainoptWarning)
        res = chainopt.optimize(rider, 90.0, progress=False, checkpoint=p, resume=True,
                                **real["kw"][base])
    ref = real["results"][base]
    np.testing.assert_array_equal(res.x, ref.x)
    assert (res.objective_power, res.nfev, res.nfail) == (ref.objective_power, ref.nfev,
                                                          ref.nfail)
    np.testing.assert_array_equal(res.history, ref.history)


def test_single_character_edits_are_refused(real, rider, tmp_path, monkeypatch):
    """Random one-character edits anywhere in a real checkpoint: every one that changes the
    content is a CheckpointError (nothing else, and nothing resumed)."""
    text = real["texts"]["sa"]
    rng = np.random.default_rng(5)
    monkeypatch.setattr(O, "_core", _NoCore)
    ref = ck._canonical(json.loads(text))
    pos = [i for i, ch in enumerate(text) if not ch.isspace()]
    tried = 0
    for i in rng.choice(pos, size=60, replace=False):
        new = chr(int(rng.integers(33, 127)))
        edited = text[:i] + new + text[i + 1:]
        try:
            if ck._canonical(json.loads(edited)) == ref:
                continue  # e.g. 1e-05 -> 1E-05: the same content
        except ValueError:
            pass
        p = tmp_path / f"e{i}.ckpt"
        p.write_text(edited)
        with pytest.raises(CheckpointError, match="checkpoint"):
            chainopt.optimize(rider, 90.0, progress=False, checkpoint=p, resume=True, **SA)
        tried += 1
    assert tried >= 50


def test_anneal_refuses_an_invalid_state_of_its_own_file(tmp_path):
    """anneal() with a path validates what it loads too (against its chains and bounds)."""
    f = lambda X: -np.sum((np.atleast_2d(X) - 0.2) ** 2, axis=1)  # noqa: E731
    p = tmp_path / "a.ckpt"
    kw = dict(seed=1, max_evals=200, chains=2, checkpoint=p, checkpoint_every=0)
    _, texts = _capture(lambda: anneal(f, np.zeros(2), -np.ones(2), np.ones(2), **kw))
    mid = next(t for t in texts if "result" not in _state(t)["anneal"])
    d = json.loads(mid)
    (key,) = d["entries"]
    e = d["entries"][key]
    st = ck.decode(e["state"])
    st["anneal"]["T"][:] = np.nan
    e["state"] = ck.encode(st)
    e["sha256"] = ck.checksum(key, e["settings"], e["state"])
    p.write_text(json.dumps(d))
    with pytest.raises(CheckpointError, match=r"a.ckpt'.*annealing state is invalid: "
                                              r"T\[0\] = nan is NaN"):
        anneal(f, np.zeros(2), -np.ones(2), np.ones(2), resume=True, **kw)
    # an object checkpoint whose load() returns garbage
    class Bad:
        def load(self):
            return {"X": 1}

        def save(self, state):
            pass

    with pytest.raises(CheckpointError, match="checkpoint object Bad.*lacks"):
        anneal(f, np.zeros(2), -np.ones(2), np.ones(2), checkpoint=Bad())


# --------------------------------------------------------------------------- resume=False
def _fake_opt(rider, path, resume, **kw):
    args = dict(ring="circular", method="sa", seed=0, max_evals=150)
    args.update(kw)
    return chainopt.optimize(rider, 90.0, progress=False, checkpoint=path, checkpoint_every=0,
                             resume=resume, **args)


@pytest.mark.parametrize("content", [b"{not json", b"", b"\x00\xff", b'{"format": "chainopt-'
                                     b'checkpoint", "version": 1, "entries": {}}'])
def test_resume_false_replaces_an_unusable_file(rider, tmp_path, monkeypatch, content):
    monkeypatch.setattr(O, "_core", _FakeCore)
    p = tmp_path / "run.ckpt"
    p.write_bytes(content)
    with pytest.warns(ChainoptWarning, match=r"run.ckpt'.*its old content was unreadable and "
                                             r"is replaced \(kept as 'run.ckpt.bad'\)"):
        res = _fake_opt(rider, p, False)
    assert (tmp_path / "run.ckpt.bad").read_bytes() == content
    d = json.loads(p.read_text())
    assert d["version"] == ck.VERSION and len(d["entries"]) == 1
    assert _fake_opt(rider, p, True).x.tolist() == res.x.tolist()
    # a second unusable file does not overwrite the first one set aside
    p.write_bytes(b"again")
    with pytest.warns(ChainoptWarning, match="kept as 'run.ckpt.bad.1'"):
        _fake_opt(rider, p, False)
    assert (tmp_path / "run.ckpt.bad").read_bytes() == content


def test_resume_false_keeps_other_runs_and_replaces_its_own(rider, tmp_path, monkeypatch):
    monkeypatch.setattr(O, "_core", _FakeCore)
    p = tmp_path / "run.ckpt"
    a = _fake_opt(rider, p, False, seed=0)
    _fake_opt(rider, p, False, seed=1)
    d0 = json.loads(p.read_text())
    (ka,) = [k for k, e in d0["entries"].items() if e["settings"]["seed"] == 0]
    (kb,) = [k for k in d0["entries"] if k != ka]
    # seed 0's entry, tampered, is replaced by a fresh run without complaint
    d0["entries"][ka]["state"]["done"]["mean_crank_power"] = 1.0
    p.write_text(json.dumps(d0))
    with warnings.catch_warnings():
        warnings.simplefilter("error", ChainoptWarning)
        again = _fake_opt(rider, p, False, seed=0)
    assert again.x.tolist() == a.x.tolist()
    d1 = json.loads(p.read_text())
    assert d1["entries"][kb] == d0["entries"][kb]
    assert ck.Store(p).get(ka)["done"]["mean_crank_power"] == a.objective_power
    # a damaged entry of another run: a run that might be its own refuses to start ...
    d1["entries"][kb]["state"]["done"]["nfev"] = 1
    p.write_text(json.dumps(d1))
    with pytest.raises(CheckpointError, match="holds no intact entry for this run, and its "
                                              "entry .* was modified after it was written"):
        _fake_opt(rider, p, True, seed=2)
    # ... which resume=True of a run whose own entry is intact ignores ...
    with warnings.catch_warnings():
        warnings.simplefilter("error", ChainoptWarning)
        assert _fake_opt(rider, p, True, seed=0).x.tolist() == a.x.tolist()
    # ... and resume=False drops (with a warning)
    with pytest.warns(ChainoptWarning, match=r"the entry '.{12}'\.\.\. of another run was "
                                             r"modified after it was written \(its sha256 "
                                             r"checksum does not match\); it is dropped"):
        _fake_opt(rider, p, False, seed=2)
    assert kb not in json.loads(p.read_text())["entries"]


# --------------------------------------------------------------------------- settings differ
def _unfinished(rider, path, **kw):
    """Leave only an unfinished entry in path (a write in the middle of the run)."""
    if path.exists():
        path.unlink()
    _, texts = _capture(lambda: _fake_opt(rider, path, False, **kw))
    mid = [t for t in texts if "done" not in _state(t)]
    path.write_text(mid[len(mid) // 2])


def test_resume_with_other_settings_says_what_differs(rider, tmp_path, monkeypatch):
    monkeypatch.setattr(O, "_core", _FakeCore)
    p = tmp_path / "run.ckpt"
    _unfinished(rider, p, max_evals=300, seed=0)
    with pytest.warns(ChainoptWarning) as w:
        _fake_opt(rider, p, True, max_evals=400, seed=1)
    (rec,) = [x for x in w if issubclass(x.category, ChainoptWarning)]
    assert str(rec.message) == (
        f"checkpoint {str(p)!r} holds no run with these settings; the closest saved run "
        "(unfinished) differs in max_evals (300 -> 400), seed (0 -> 1); starting afresh")
    assert rec.filename == __file__  # points at the caller
    # the settings of each entry are stored: both runs are in the file now
    assert sorted(e["settings"]["max_evals"] for e in
                  json.loads(p.read_text())["entries"].values()) == [300, 400]
    # nested settings are named by their key
    _unfinished(rider, p, max_evals=300, sa_options={"ns": 3})
    with pytest.warns(ChainoptWarning, match=r"differs in sa_options.ns \(3 -> 4\); starting"):
        _fake_opt(rider, p, True, max_evals=300, sa_options={"ns": 4})


def test_resume_of_a_study_sharing_one_file_stays_quiet(rider, tmp_path, monkeypatch):
    """Runs one after another on one file (as chainopt.study.optimal_ring does): a later run's
    resume finds the earlier runs' entries, finished in this process, and does not warn; in a
    new process (simulated by forgetting what this one wrote) a run whose settings changed
    does."""
    monkeypatch.setattr(O, "_core", _FakeCore)
    monkeypatch.setattr(ck, "_used", {})
    p = tmp_path / "study.ckpt"
    with warnings.catch_warnings():
        warnings.simplefilter("error", ChainoptWarning)
        for seed in (0, 1, 2):
            _fake_opt(rider, p, True, seed=seed)
        ck._used.clear()  # a new process resumes the whole study
        for seed in (0, 1, 2, 3):
            _fake_opt(rider, p, True, seed=seed)
    ck._used.clear()
    with pytest.warns(ChainoptWarning, match=r"closest saved run \(finished\) differs in "
                                             r"max_evals \(150 -> 160\); starting afresh"):
        _fake_opt(rider, p, True, seed=0, max_evals=160)


# --------------------------------------------------------------------------- one writer
def _settings(n=0):
    return {"kind": "test", "n": n}


def test_a_second_writer_in_this_process_is_refused(rider, tmp_path, monkeypatch):
    monkeypatch.setattr(O, "_core", _FakeCore)
    p = tmp_path / "run.ckpt"
    with ck.RunCheckpoint(p, _settings(), 0.0, False, None) as run:
        assert os.path.exists(f"{p}.lock")
        with pytest.raises(CheckpointError, match=rf"run.ckpt' is in use by another run "
                                                  rf"\(pid {os.getpid()} -- this process"):
            ck.RunCheckpoint(p, _settings(1), 0.0, False, None)
        with pytest.raises(CheckpointError, match="is in use by another run"):
            _fake_opt(rider, p, False)
        f = lambda X: -np.sum(np.atleast_2d(X) ** 2, axis=1)  # noqa: E731
        with pytest.raises(CheckpointError, match="is in use by another run"):
            anneal(f, np.zeros(2), -np.ones(2), np.ones(2), max_evals=20, checkpoint=p)
        run.entry["wall_time"] = 0.0
        run.write()
    assert not os.path.exists(f"{p}.lock")
    run.close()  # closing twice is harmless
    with pytest.raises(CheckpointError, match="was closed"):
        run.write()
    # released: the next run on the file goes ahead, and releases it when it ends
    _fake_opt(rider, p, False)
    _fake_opt(rider, p, True)
    r = ck.RunCheckpoint(p, _settings(), 0.0, True, None)
    r.close()
    # a refused resume (an unreadable file) does not keep the lock
    p.write_text("garbage")
    with pytest.raises(CheckpointError, match="cannot be read"):
        ck.RunCheckpoint(p, _settings(), 0.0, True, None)
    with pytest.warns(ChainoptWarning, match="replaced"):
        ck.RunCheckpoint(p, _settings(), 0.0, False, None).close()


HOLDER = textwrap.dedent(r'''
    import sys, time
    from chainopt import _checkpoint as ck
    c = ck.CheckpointFile(sys.argv[1], {"kind": "holder"}, False)
    print("locked", flush=True)
    time.sleep(60)
''')

WRITER = textwrap.dedent(r'''
    import sys, time
    import numpy as np
    from chainopt.anneal import anneal
    from chainopt.errors import CheckpointError

    def f(X):
        time.sleep(0.01)
        return -np.sum((np.atleast_2d(X) - 0.2) ** 2, axis=1)

    try:
        anneal(f, np.zeros(3), -np.ones(3), np.ones(3), seed=int(sys.argv[2]), chains=1,
               max_evals=int(sys.argv[3]), checkpoint=sys.argv[1], checkpoint_every=0)
    except CheckpointError as exc:
        print(exc)
        sys.exit(3)
''')


def test_another_process_holding_the_file_is_named(rider, tmp_path, monkeypatch):
    monkeypatch.setattr(O, "_core", _FakeCore)
    p = tmp_path / "run.ckpt"
    child = subprocess.Popen([sys.executable, "-c", HOLDER, str(p)], stdout=subprocess.PIPE,
                             text=True)
    try:
        assert child.stdout.readline().strip() == "locked"
        with pytest.raises(CheckpointError, match=rf"run.ckpt' is in use by another run "
                                                  rf"\(pid {child.pid}\)"):
            _fake_opt(rider, p, True)
    finally:
        child.kill()
        child.wait()
        child.stdout.close()
    # the killed holder's lock is gone with it: its lock file is taken over
    assert os.path.exists(f"{p}.lock")
    _fake_opt(rider, p, True)


def test_two_processes_writing_one_file(tmp_path):
    """The probe's crash (FileNotFoundError on each other's temporary file) is now a clear
    refusal of the second writer; the first finishes normally."""
    p = tmp_path / "run.ckpt"
    first = subprocess.Popen([sys.executable, "-c", WRITER, str(p), "0", "400"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while not p.exists() and time.monotonic() - t0 < 60:
        time.sleep(0.01)
    second = subprocess.run([sys.executable, "-c", WRITER, str(p), "1", "50"],
                            capture_output=True, text=True, timeout=120)
    out, err = first.communicate(timeout=120)
    assert first.returncode == 0, err
    assert second.returncode == 3, second.stderr
    assert f"is in use by another run (pid {first.pid})" in second.stdout
    assert "Traceback" not in second.stderr
    assert not [f for f in os.listdir(tmp_path) if ".tmp" in f or f.endswith(".lock")]


def test_runs_on_different_files_in_threads_do_not_interact(tmp_path):
    f = lambda X: -np.sum((np.atleast_2d(X) - 0.3) ** 2, axis=1)  # noqa: E731

    def run(k, path=None):
        return anneal(f, np.zeros(3), -np.ones(3), np.ones(3), seed=k, max_evals=300,
                      checkpoint=path, checkpoint_every=0)

    with ThreadPoolExecutor(4) as ex:
        got = list(ex.map(lambda k: run(k, tmp_path / f"r{k}.ckpt"), range(4)))
    for k, r in enumerate(got):
        assert r.history == run(k).history
    assert sorted(os.listdir(tmp_path)) == [f"r{k}.ckpt" for k in range(4)]


def test_stale_temporary_files_are_removed_only_for_dead_writers(tmp_path):
    p = tmp_path / "run.ckpt"
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        names = {"dead": f".run.ckpt.tmp{dead.pid}-123", "dead_old": f".run.ckpt.tmp{dead.pid}",
                 "live": f".run.ckpt.tmp{live.pid}-456", "mine": f".run.ckpt.tmp{os.getpid()}-7",
                 "other": f".other.ckpt.tmp{dead.pid}-1"}
        for n in names.values():
            (tmp_path / n).write_text("partial")
        s = ck.Store(p)
        s.put(ck.fingerprint(_settings()), {"a": 1}, _settings())
        left = set(os.listdir(tmp_path))
        assert names["dead"] not in left and names["dead_old"] not in left
        assert {names["live"], names["mine"], names["other"], "run.ckpt"} <= left
    finally:
        live.kill()
        live.wait()


# --------------------------------------------------------------------------- unwritable paths
def test_an_unwritable_path_fails_before_the_run(rider, tmp_path, monkeypatch):
    monkeypatch.setattr(O, "_core", _NoCore)
    (tmp_path / "afile").write_text("x")
    bad = tmp_path / "afile" / "run.ckpt"
    with pytest.raises(CheckpointError, match=r"afile/run.ckpt' cannot be written: its folder "
                                              r".*afile' cannot be created \(.+\)"):
        _fake_opt(rider, bad, False)
    with pytest.raises(CheckpointError, match="cannot be written"):
        anneal(lambda X: pytest.fail("evaluated"), np.zeros(2), -np.ones(2), np.ones(2),
               checkpoint=bad)
    with pytest.raises(CheckpointError, match=r"dir.ckpt' is a folder, not a file"):
        (tmp_path / "dir.ckpt").mkdir()
        _fake_opt(rider, tmp_path / "dir.ckpt", True)
    # a folder that does not exist yet is created
    monkeypatch.setattr(O, "_core", _FakeCore)
    _fake_opt(rider, tmp_path / "new" / "sub" / "run.ckpt", False)
    assert (tmp_path / "new" / "sub" / "run.ckpt").exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_folder_fails_before_the_run(rider, tmp_path, monkeypatch):
    monkeypatch.setattr(O, "_core", _NoCore)
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(CheckpointError, match=r"ro/run.ckpt' cannot be written: its folder "
                                                  r".*is not writable"):
            _fake_opt(rider, ro / "run.ckpt", False)
    finally:
        ro.chmod(0o700)
