"""The energy residual every simulation carries, the warning above ENERGY_RESIDUAL_MAX, the
optimizers' refusal of such points, the tolerance caps shared by simulate, gradient and
optimize, and the one exception family (errors raised by the C core included)."""

import math
import sys
import warnings

import numpy as np
import pytest

import chainopt
from chainopt import Chainring, ChainoptError, ChainoptWarning, IntegrationError
from chainopt.design import DesignSpace
from chainopt.optimize import Objective

SIM = sys.modules["chainopt.simulate"]
OPT = sys.modules["chainopt.objective"]


@pytest.fixture(scope="module")
def rider():
    return chainopt.Rider.default()


@pytest.fixture(scope="module")
def res90(rider):
    return chainopt.simulate(rider, Chainring.circular(), cadence_rpm=90, record=False)


def test_the_residual_is_the_energy_account(res90):
    e = res90.energy
    by_hand = abs(np.sum(e.crank_work) - (np.sum(e.musculotendon_work) + np.sum(e.passive_work)
                                          - np.sum(e.delta_mechanical_energy)))
    assert res90.energy_residual == pytest.approx(by_hand / abs(np.sum(e.crank_work)),
                                                  rel=1e-9)
    assert res90.accurate and 0 < res90.energy_residual < chainopt.ENERGY_RESIDUAL_MAX


def test_the_batch_residual_is_simulates(rider):
    """_core.simulate_batch(residual=True) computes the same quantity in C (one machine, the
    same integration: equal to rounding)."""
    ring = chainopt.paper_optimum(90)
    space = DesignSpace(ring=ring)
    x = space.circle_start()
    p, st, r = chainopt._core.simulate_batch(rider.core, np.array([space.ring_params(x)]),
                                             np.array([space.exc_vector(x)]), 90.0, rtol=1e-5,
                                             atol=1e-5, residual=True)
    res = chainopt.simulate(rider, ring, cadence_rpm=90, record=False)
    assert st[0] == 0 and p[0] == res.mean_crank_power
    assert r[0] == pytest.approx(res.energy_residual, rel=1e-9, abs=1e-15)


def test_a_large_residual_warns(rider, monkeypatch):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        chainopt.simulate(rider, Chainring.circular(), cadence_rpm=90, cycles=1, record=False)
    monkeypatch.setattr(SIM, "ENERGY_RESIDUAL_MAX", 1e-12)
    with pytest.warns(ChainoptWarning, match="energy balance .* closes only to"):
        r = chainopt.simulate(rider, Chainring.circular(), cadence_rpm=90, cycles=1,
                              record=False)
    assert not r.accurate


def test_optimizers_refuse_inaccurate_points(rider, monkeypatch):
    """With a threshold no simulation meets, every evaluation is scored as failed and counted
    in ninaccurate; the run then has no point to report."""
    monkeypatch.setattr(OPT, "ENERGY_RESIDUAL_MAX", 1e-12)
    obj = Objective(rider, 90, DesignSpace("circular"), threads=1)
    x = DesignSpace("circular").circle_start()
    assert obj(x) == OPT.FAILED and obj.ninaccurate == 1 and obj.nfail == 1
    with pytest.raises(chainopt.OptimizationError, match="every one of the 3 evaluations"):
        chainopt.optimize(rider, 90, ring="circular", method="LN_BOBYQA", max_evals=3,
                          progress=False)


def test_optimize_reports_ninaccurate(rider):
    r = chainopt.optimize(rider, 90, ring="circular", method="LN_BOBYQA", max_evals=3,
                          progress=False)
    assert r.ninaccurate == 0 and "energy residual" not in r.message


@pytest.mark.parametrize("call", ["simulate", "gradient", "optimize"])
@pytest.mark.parametrize("kw", [{"rtol": 1e-3}, {"atol": 1e-2}, {"rtol": 1.0}, {"rtol": 0.0},
                                {"rtol": 1e-14}])
def test_tolerances_are_capped_alike(rider, call, kw):
    """One documented maximum (RTOL_MAX = ATOL_MAX = 1e-4) for every entry point; atol = 1e-2
    used to give 563.6 W for the default design's 433.7 W."""
    x = DesignSpace("circular").circle_start()
    with pytest.raises(ValueError, match="tol"):
        if call == "simulate":
            chainopt.simulate(rider, Chainring.circular(), **kw)
        elif call == "gradient":
            chainopt.gradient(rider, 90, x, ring="circular", **kw)
        else:
            chainopt.optimize(rider, 90, ring="circular", max_evals=2, progress=False, **kw)


def test_the_cap_is_accepted(rider):
    r = chainopt.simulate(rider, Chainring.circular(), cycles=1, rtol=chainopt.RTOL_MAX,
                          atol=chainopt.ATOL_MAX, record=False)
    assert math.isfinite(r.mean_crank_power)


def test_one_exception_family(rider):
    """The C core raises chainopt's own classes: IntegrationError (a ChainoptError and a
    RuntimeError) with a readable message, time and crank angle; from simulate and from
    gradient alike."""
    assert chainopt._core.IntegrationError is IntegrationError
    assert issubclass(chainopt.ModelError, ChainoptError) and issubclass(chainopt.ModelError,
                                                                         ValueError)
    for f in (lambda: chainopt.simulate(rider, Chainring.circular(), cadence_rpm=400),
              lambda: chainopt.gradient(rider, 400, DesignSpace("circular").circle_start(),
                                        ring="circular", rtol=1e-5)):
        with pytest.raises(IntegrationError) as ei:
            f()
        e = ei.value
        assert isinstance(e, ChainoptError) and isinstance(e, RuntimeError)
        assert str(e).startswith("right leg: CVODE failed") and "(" not in str(e)[:5]
        assert math.isfinite(e.time) and math.isfinite(e.crank_angle)
        assert e.status == "CO_ERR_CVODE"  # which failure: the forward integration
    import pickle
    back = pickle.loads(pickle.dumps(e))
    assert type(back) is IntegrationError and back.time == e.time and str(back) == str(e)
    assert back.status == e.status
    assert IntegrationError("raised outside the core").status is None
