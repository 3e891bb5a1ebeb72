"""Arguments of simulate, gradient and optimize that a bad-input probe found unchecked: an empty
checkpoint path, a negative multistart spread, huge or periodic run angles, a non-numeric design
vector, and a re-signed checkpoint whose counters exceed the run's budget."""

import json
import sys

import numpy as np
import pytest

import chainopt
from chainopt import _checkpoint as ck
from chainopt.design import DesignSpace


@pytest.fixture(scope="module")
def rider():
    return chainopt.Rider.default()


def test_an_empty_checkpoint_path_is_refused_before_the_run(rider):
    with pytest.raises(ValueError, match="checkpoint must name a file"):
        chainopt.optimize(rider, 90, ring="circular", max_evals=4, cycles=1, threads=1,
                          checkpoint="")


@pytest.mark.parametrize("spread", [-1, 0.0, float("nan"), "x"])
def test_multistart_spread_is_checked(rider, spread):
    with pytest.raises((ValueError, TypeError), match=r"ms_options\['spread'\]"):
        chainopt.optimize(rider, 90, "circular", "multistart:LD_SLSQP", max_evals=3, cycles=1,
                          threads=1, ms_options={"spread": spread})


def test_run_angle_is_periodic_and_bounded(rider):
    ring = chainopt.Chainring.circular()
    kw = dict(cycles=1, record=False)
    a = chainopt.simulate(rider, ring, run_angle_deg=0.0, **kw).mean_crank_power
    b = chainopt.simulate(rider, ring, run_angle_deg=360.0, **kw).mean_crank_power
    assert a == b  # fmod(360, 360) is exactly 0: the same arithmetic
    with pytest.raises(ValueError, match="run_angle_deg"):
        chainopt.simulate(rider, ring, run_angle_deg=1e20, **kw)


def test_gradient_checks_its_design_vector(rider):
    with pytest.raises(TypeError, match="x must"):
        chainopt.gradient(rider, 90, "abc", ring="circular", cycles=1)
    with pytest.raises(ValueError, match="shape"):
        chainopt.gradient(rider, 90, np.zeros(3), ring="circular", cycles=1)


class _FakeCore:
    @staticmethod
    def simulate_batch(model, rings, excs, rpm, **kw):
        p = 900.0 - 50.0 * np.sum((excs - 0.35) ** 2, axis=1) + rpm
        st = np.zeros(len(excs), np.int32)
        return (p, st, np.zeros(len(excs))) if kw.get("residual") else (p, st)


def test_counters_beyond_the_budget_are_a_checkpoint_error(rider, tmp_path, monkeypatch):
    """A re-signed checkpoint whose objective counted more evaluations than the run may make
    used to leak the optimizer's private budget exception on resume."""
    O = sys.modules["chainopt.objective"]
    monkeypatch.setattr(O, "_core", _FakeCore)
    path = tmp_path / "opt.ckpt"
    kw = dict(method="sa", seed=0, max_evals=40, ring="circular", progress=False,
              checkpoint=path, checkpoint_every=0)

    class Stop(Exception):
        pass

    calls = {"n": 0}
    orig = O.Objective.batch

    def batch(self, X):
        calls["n"] += 1
        if calls["n"] > 6:
            raise Stop
        return orig(self, X)

    monkeypatch.setattr(O.Objective, "batch", batch)
    with pytest.raises(Stop):
        chainopt.optimize(rider, 90.0, **kw)
    monkeypatch.setattr(O.Objective, "batch", orig)
    d = json.loads(path.read_text())
    (key,) = d["entries"]
    e = d["entries"][key]
    state = ck.decode(e["state"])
    state["sa"]["objective"]["nfev"] = 999
    state = ck.encode(state)
    e["state"], e["sha256"] = state, ck.checksum(key, e["settings"], state)
    path.write_text(json.dumps(d))
    with pytest.raises(chainopt.CheckpointError, match="max_evals"):
        chainopt.optimize(rider, 90.0, resume=True, **kw)
    assert DesignSpace("circular").n == 40


def test_a_report_folder_that_cannot_be_made_fails_before_the_optimizations(rider, tmp_path,
                                                                           monkeypatch):
    afile = tmp_path / "afile"
    afile.write_text("x")

    def no_optimize(*a, **k):
        raise AssertionError("optimized although the report folder cannot be made")

    monkeypatch.setattr(chainopt.study, "optimize", no_optimize)
    for out in (afile, afile / "sub"):
        with pytest.raises(FileExistsError, match="is a file, not a folder"):
            chainopt.study.optimal_ring(rider, 90, method="sa", max_evals=4, out=str(out))
