"""Checkpoint and resume of a single optimization: a run killed with SIGKILL at a random moment
and resumed ends with exactly the result of an uninterrupted run with the same seed.

The algorithmic tests use cheap objectives (a Rastrigin function for anneal(), a smooth stand-in
for the simulation inside optimize()); one test runs optimize() on the real model with a tiny
budget.  The killed runs are child processes; the test kills each at a random moment (seeded)
after its checkpoint shows the stage under test.
"""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import zlib

import numpy as np
import pytest

import chainopt
from chainopt import _checkpoint as ck
from chainopt.anneal import anneal

CHILD = textwrap.dedent(r'''
    import json, sys, time
    import numpy as np

    spec = json.loads(sys.argv[1])

    def rastrigin(X):
        time.sleep(spec.get("sleep", 0.0))
        X = np.atleast_2d(X)
        return -(10 * X.shape[1] + np.sum(X ** 2 - 10 * np.cos(2 * np.pi * X), axis=1))

    class FakeCore:
        """A smooth stand-in for _core.simulate_batch (with a failing region)."""

        @staticmethod
        def simulate_batch(model, rings, excs, rpm, **kw):
            time.sleep(spec.get("sleep", 0.0))
            p = 900.0 - 50.0 * np.sum((excs - 0.35) ** 2, axis=1) \
                - 2e4 * (rings[:, 0] - rings[:, 1]) ** 2 + rpm
            st = np.where(excs[:, 1] > 0.8, -5, 0).astype(np.int32)
            p = np.where(st == 0, p, 0.0)
            return (p, st, np.where(st == 0, 0.0, np.nan)) if kw.get("residual") else (p, st)

    if spec["kind"] == "anneal":
        from chainopt.anneal import anneal
        r = anneal(rastrigin, np.full(4, 2.5), -np.full(4, 5.12), np.full(4, 5.12),
                   checkpoint=spec["checkpoint"], checkpoint_every=0, resume=True,
                   **spec["kw"])
        out = {"x": r.x.tolist(), "f": r.f, "nfev": r.nfev, "history": r.history}
    else:
        import chainopt
        O = sys.modules["chainopt.objective"]
        if spec["kind"] == "fake":
            O._core = FakeCore
        r = chainopt.optimize(chainopt.Rider.default(), 90.0, checkpoint=spec["checkpoint"],
                              checkpoint_every=0, resume=True, progress=False, **spec["kw"])
        out = {"x": r.x.tolist(), "f": r.mean_crank_power, "nfev": r.nfev}
    json.dump(out, open(spec["out"], "w"))
''')


def _entry(path):
    """The only entry of a checkpoint file (None while there is none)."""
    try:
        with open(path) as fh:
            d = json.load(fh)
    except (OSError, ValueError):
        return None
    e = list(d["entries"].values())
    return ck.decode(e[0]["state"]) if e else None


def run_and_kill(tmp_path, spec, ready, rng, max_delay=0.15, tries=4):
    """Start the child, wait until ``ready(entry)`` holds for its checkpoint, wait a random
    time and SIGKILL it; return the entry it left.  Retries (with a fresh checkpoint and a
    shorter delay) if the child finished, or had written its final checkpoint, before it
    could be killed."""
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    for _ in range(tries):
        if os.path.exists(spec["checkpoint"]):
            os.unlink(spec["checkpoint"])
        p = subprocess.Popen([sys.executable, str(script), json.dumps(spec)],
                             stderr=subprocess.PIPE, text=True)
        t0 = time.monotonic()
        while p.poll() is None and time.monotonic() - t0 < 120:
            e = _entry(spec["checkpoint"])
            if e is not None and ready(e):
                break
            time.sleep(0.005)
        time.sleep(float(rng.uniform(0.0, max_delay)))
        if p.poll() is None:
            os.kill(p.pid, signal.SIGKILL)
            p.wait()
            p.stderr.close()
            assert p.returncode == -signal.SIGKILL
            e = _entry(spec["checkpoint"])
            assert e is not None
            if "done" not in e and "result" not in e.get("anneal", {}):
                return e
            # killed after its last checkpoint, while writing its output or exiting: as if
            # it had finished, so try again sooner
        else:
            err = p.stderr.read()
            p.stderr.close()
            assert p.returncode == 0, err
        max_delay /= 4
    pytest.fail("the child always finished before it could be killed")


# --------------------------------------------------------------------------- anneal()
def rastrigin(X):
    """The child's objective (maximum 0 at the origin)."""
    X = np.atleast_2d(X)
    return -(10 * X.shape[1] + np.sum(X ** 2 - 10 * np.cos(2 * np.pi * X), axis=1))


ANNEAL_KW = dict(seed=3, chains=3, ns=4, nt=2, max_evals=2500)


def test_anneal_killed_twice_and_resumed_equals_an_uninterrupted_run(tmp_path):
    rng = np.random.default_rng(11)
    ref = anneal(rastrigin, np.full(4, 2.5), -np.full(4, 5.12), np.full(4, 5.12), **ANNEAL_KW)
    path = str(tmp_path / "anneal.ckpt")
    spec = {"kind": "anneal", "checkpoint": path, "out": str(tmp_path / "out.json"),
            "kw": ANNEAL_KW, "sleep": 0.002}
    first = run_and_kill(tmp_path, spec, lambda e: "anneal" in e, rng)
    n1 = first["anneal"]["nfev"]
    # the second child resumes from the first's checkpoint and is killed later in the run
    script = tmp_path / "child.py"
    p = subprocess.Popen([sys.executable, str(script), json.dumps(spec)])
    t0 = time.monotonic()
    while p.poll() is None and time.monotonic() - t0 < 120:
        e = _entry(path)
        if e and "nfev" in e["anneal"] and e["anneal"]["nfev"] > n1 + 300:
            break
        time.sleep(0.005)
    time.sleep(float(rng.uniform(0, 0.05)))
    if p.poll() is None:
        os.kill(p.pid, signal.SIGKILL)
    p.wait()
    # finish in this process
    res = anneal(rastrigin, np.full(4, 2.5), -np.full(4, 5.12), np.full(4, 5.12),
                 checkpoint=path, resume=True, **ANNEAL_KW)
    assert 0 < n1 < ref.nfev
    np.testing.assert_array_equal(res.x, ref.x)
    assert res.f == ref.f and res.nfev == ref.nfev and res.message == ref.message
    assert res.history == ref.history and res.temperatures == ref.temperatures
    # a finished run's checkpoint returns the result without evaluating anything
    again = anneal(lambda X: pytest.fail("evaluated"), np.full(4, 2.5), -np.full(4, 5.12),
                   np.full(4, 5.12), checkpoint=path, resume=True, **ANNEAL_KW)
    assert again.history == ref.history and again.f == ref.f
    assert not [f for f in os.listdir(tmp_path) if ".tmp" in f]


def test_anneal_checkpoint_is_keyed_by_the_settings(tmp_path):
    path = tmp_path / "a.ckpt"
    f = lambda X: -np.sum((np.atleast_2d(X) - 0.2) ** 2, axis=1)  # noqa: E731
    a = anneal(f, np.zeros(2), -np.ones(2), np.ones(2), seed=1, max_evals=100,
               checkpoint=path, checkpoint_every=0)
    # another seed is another run: it starts afresh instead of picking up seed 1's state
    b = anneal(f, np.zeros(2), -np.ones(2), np.ones(2), seed=2, max_evals=100,
               checkpoint=path, resume=True)
    c = anneal(f, np.zeros(2), -np.ones(2), np.ones(2), seed=2, max_evals=100)
    assert b.history == c.history and not np.array_equal(a.x, b.x)
    assert len(json.loads(path.read_text())["entries"]) == 2


# --------------------------------------------------------------------------- optimize()
class _FakeCore:
    """The same stand-in as the child's (the parent's reference runs use it)."""

    @staticmethod
    def simulate_batch(model, rings, excs, rpm, **kw):
        p = 900.0 - 50.0 * np.sum((excs - 0.35) ** 2, axis=1) \
            - 2e4 * (rings[:, 0] - rings[:, 1]) ** 2 + rpm
        st = np.where(excs[:, 1] > 0.8, -5, 0).astype(np.int32)
        p = np.where(st == 0, p, 0.0)
        return (p, st, np.where(st == 0, 0.0, np.nan)) if kw.get("residual") else (p, st)


@pytest.fixture(scope="module")
def rider():
    return chainopt.Rider.default()


def _same(a, b):
    np.testing.assert_array_equal(a.x, b.x)
    assert a.mean_crank_power == b.mean_crank_power
    assert (a.nfev, a.nfail, a.message, a.success) == (b.nfev, b.nfail, b.message, b.success)
    np.testing.assert_array_equal(a.history, b.history)


def _nlopt_evals(e):
    return len(e.get("nlopt", {}).get("evals", ()))


@pytest.mark.parametrize("method,kill_in", [
    ("sa", "sa"),
    ("pipeline:sa+LN_BOBYQA", "sa"),
    ("pipeline:sa+LN_BOBYQA", "nlopt"),
    ("GN_CRS2_LM", "nlopt"),
    ("pipeline:GN_CRS2_LM+LN_BOBYQA", "local"),
])
def test_optimize_killed_and_resumed_equals_an_uninterrupted_run(tmp_path, monkeypatch, rider,
                                                                  method, kill_in):
    O = sys.modules["chainopt.objective"]

    kw = dict(method=method, seed=4, max_evals=400, ring="free")
    monkeypatch.setattr(O, "_core", _FakeCore)
    ref = chainopt.optimize(rider, 90.0, progress=False, **kw)
    assert ref.nfail > 0  # the failing region is visited, so nfail is part of the state
    path = str(tmp_path / "opt.ckpt")
    spec = {"kind": "fake", "checkpoint": path, "out": str(tmp_path / "out.json"), "kw": kw,
            "sleep": 0.002}
    rng = np.random.default_rng(zlib.crc32(f"{method} {kill_in}".encode()))
    ready = {"sa": lambda e: "sa" in e and "nlopt" not in e,
             "nlopt": lambda e: _nlopt_evals(e) >= 5,
             "local": lambda e: _nlopt_evals(e) >= 205}[kill_in]
    left = run_and_kill(tmp_path, spec, ready, rng, max_delay=0.1)
    if kill_in == "sa":
        assert "sa" in left
    res = chainopt.optimize(rider, 90.0, progress=False, checkpoint=path, resume=True, **kw)
    _same(res, ref)
    # the finished run is stored: resuming again returns it at once
    monkeypatch.setattr(O, "_core", None)
    _same(chainopt.optimize(rider, 90.0, progress=False, checkpoint=path, resume=True, **kw),
          ref)


def test_optimize_replay_that_diverges_raises(tmp_path, monkeypatch, rider):
    O = sys.modules["chainopt.objective"]

    monkeypatch.setattr(O, "_core", _FakeCore)
    path = tmp_path / "opt.ckpt"
    kw = dict(method="LN_BOBYQA", seed=0, max_evals=30, ring="circular", progress=False,
              checkpoint=path, checkpoint_every=0)
    chainopt.optimize(rider, 90.0, **kw)
    # turn the finished entry into an unfinished run whose log no longer matches the points
    # the optimizer asks for
    # (signed with a valid checksum: the edit passes the integrity check and the validation)
    d = json.loads(path.read_text())
    (key,) = d["entries"]
    state = ck.encode({"nlopt": {
        "start": {"nfev": 0, "nfail": 0, "ninaccurate": 0, "best_f": -np.inf, "best_x": None},
        "evals": [["0123456789abcdef", 500.0, False]]}})
    e = d["entries"][key]
    e["state"], e["sha256"] = state, ck.checksum(key, e["settings"], state)
    path.write_text(json.dumps(d))
    with pytest.raises(chainopt.CheckpointError, match="different point"):
        chainopt.optimize(rider, 90.0, resume=True, **kw)


def test_checkpoint_arguments_and_bad_files(tmp_path, rider):
    with pytest.raises(ValueError, match="resume=True needs checkpoint"):
        chainopt.optimize(rider, 90.0, resume=True)
    with pytest.raises(ValueError, match=r"checkpoint_every must be >= 0.0, got -1"):
        chainopt.optimize(rider, 90.0, checkpoint=tmp_path / "x", checkpoint_every=-1)
    with pytest.raises(TypeError, match="checkpoint must be a file path or None, got 3"):
        chainopt.optimize(rider, 90.0, checkpoint=3)
    bad = tmp_path / "bad.ckpt"
    bad.write_text("{not json")
    with pytest.raises(chainopt.CheckpointError, match="cannot be read"):
        chainopt.optimize(rider, 90.0, checkpoint=bad, resume=True, max_evals=2)
    bad.write_text(json.dumps({"some": "file"}))
    with pytest.raises(chainopt.CheckpointError, match="is not a chainopt checkpoint"):
        chainopt.optimize(rider, 90.0, checkpoint=bad, resume=True, max_evals=2)
    bad.write_text(json.dumps({"format": ck.FORMAT, "version": 99, "entries": {}}))
    with pytest.raises(chainopt.CheckpointError, match="format version 99"):
        chainopt.optimize(rider, 90.0, checkpoint=bad, resume=True, max_evals=2)


def test_checkpoint_values_round_trip_exactly(tmp_path):
    state = {"a": np.array([[0.1, -np.inf], [np.inf, 5e-324]]), "b": np.zeros((0, 3)),
             "t": (1, 2.5), "big": 2 ** 127 + 3, "flag": np.array([True, False]),
             "nan": float("nan"), "neg0": -0.0}
    settings = {"run": 1}
    s = ck.Store(tmp_path / "s")
    s.put(ck.fingerprint(settings), state, settings)
    back = ck.Store(tmp_path / "s").get(ck.fingerprint(settings))
    np.testing.assert_array_equal(back["a"], state["a"])
    assert back["b"].shape == (0, 3) and back["flag"].dtype == bool
    assert back["big"] == state["big"] and back["t"] == [1, 2.5]
    assert np.isnan(back["nan"]) and str(back["neg0"]) == "-0.0"


# --------------------------------------------------------------------------- the real model
def test_optimize_on_the_model_killed_and_resumed_is_exact(tmp_path, rider):
    kw = dict(method="pipeline:sa+LN_BOBYQA", seed=1, max_evals=120, ring="free", cycles=2)
    ref = chainopt.optimize(rider, 90.0, progress=False, **kw)
    path = str(tmp_path / "model.ckpt")
    spec = {"kind": "model", "checkpoint": path, "out": str(tmp_path / "out.json"), "kw": kw}
    rng = np.random.default_rng(7)
    left = run_and_kill(tmp_path, spec, lambda e: "sa" in e or "nlopt" in e, rng, max_delay=0.5)
    assert left["sa"]["objective"]["nfev"] < ref.nfev
    res = chainopt.optimize(rider, 90.0, progress=False, checkpoint=path, resume=True, **kw)
    _same(res, ref)


def test_cli_optimize_takes_checkpoint_and_resume(monkeypatch, tmp_path):
    from chainopt import cli

    a = cli.build_parser().parse_args(["optimize", "--checkpoint", str(tmp_path / "c"),
                                       "--resume"])
    assert a.checkpoint == str(tmp_path / "c") and a.resume
    seen = {}

    def fake_optimal_ring(**kw):
        seen.update(kw)
        raise SystemExit(0)

    monkeypatch.setattr(chainopt.study, "optimal_ring", fake_optimal_ring)
    with pytest.raises(SystemExit):
        cli.main(["optimize", "--budget", "10", "--checkpoint", str(tmp_path / "c"), "--resume"])
    assert seen["checkpoint"] == str(tmp_path / "c") and seen["resume"] is True
    with pytest.raises(SystemExit, match="--resume needs --checkpoint"):
        cli.main(["optimize", "--resume"])
