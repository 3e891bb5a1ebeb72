"""Start retries (``_core.SIMOPT_DEFAULTS["start_retries"]``): a leg whose integration fails
within its first revolution starts again from other initial foot angles, and the run that
succeeds is the steady cycle's, whatever the start."""

import math

import numpy as np
import pytest

import chainopt
from chainopt import Chainring, IntegrationError, simulate
from chainopt._core import SIMOPT_DEFAULTS, SIMOPT_RANGES
from chainopt.design import DesignSpace
from chainopt.objective import _gradient

# The default excitation on the circle at 90 rpm fails in revolution 1 from an initial foot
# angle of 20 deg (the leg cannot reach the pedal at 72 deg crank angle), and from 10 deg and
# 30 deg (the first two retries); it simulates from 0 deg (the third, -20 deg off).  Measured
# on the default rider, rtol 1e-5.
BAD_START_DEG = 20.0


@pytest.fixture(scope="module")
def rider():
    return chainopt.Rider.default().with_(pedal_angle0_deg=BAD_START_DEG)


@pytest.fixture(scope="module")
def reference():
    """The steady cycle from the rider's own start: 6 revolutions at rtol 1e-9."""
    return simulate(chainopt.Rider.default(), Chainring.circular(), cadence_rpm=90, cycles=6,
                    rtol=1e-9, atol=1e-9, record=False, legs="auto").mean_crank_power


def test_the_defaults_and_range():
    assert SIMOPT_DEFAULTS["start_retries"] == 4
    assert SIMOPT_RANGES["start_retries"] == (0, 4)
    with pytest.raises(ValueError):
        simulate(chainopt.Rider.default(), Chainring.circular(), start_retries=5, record=False)


def test_without_retries_the_start_transient_fails(rider):
    with pytest.raises(IntegrationError, match="cannot reach the pedal") as e:
        simulate(rider, Chainring.circular(), cadence_rpm=90, record=False, start_retries=0)
    assert e.value.time < 60.0 / 90  # in revolution 1


def test_a_retry_gives_the_steady_cycle(rider, reference):
    """The retried run settles on the same cycle: its power against six revolutions at rtol 1e-9
    from a start that works (measured 1.1e-4: the steady test's cycle_tol 1e-4 at rtol 1e-5
    bounds the estimated error, and the remainders of the two starts' transients differ; the
    bound is test_cycles_legs' 5e-4)."""
    r = simulate(rider, Chainring.circular(), cadence_rpm=90, record=True)
    assert r.stats["start_offset_deg"] == pytest.approx((-20.0, -20.0))
    assert all(r.stats["steady"])
    assert r.mean_crank_power == pytest.approx(reference, rel=5e-4)
    # the same run started there directly (it has the spin-up, the retry has not): measured
    # 1.9e-6 apart; both are within cycle_tol of the steady cycle
    direct = simulate(rider.with_(pedal_angle0_deg=BAD_START_DEG - 20.0), Chainring.circular(),
                      cadence_rpm=90, record=False, start_retries=0)
    assert direct.stats["start_offset_deg"] == (0.0, 0.0)
    assert r.mean_crank_power == pytest.approx(direct.mean_crank_power, rel=1e-4)


def test_a_fixed_count_retries_only_where_it_had_no_result(rider, reference):
    """A fixed count of revolutions (the paper's 4; the optimizers' gradient path) retries a
    start that fails; a start that works is kept as it was, bit for bit."""
    r = simulate(rider, Chainring.circular(), cadence_rpm=90, cycles=4, legs="auto",
                 record=False)
    assert r.stats["start_offset_deg"][0] == pytest.approx(-20.0)
    assert r.mean_crank_power == pytest.approx(reference, rel=5e-4)
    kw = dict(cadence_rpm=90, cycles=4, legs="both", record=False)
    ok = simulate(chainopt.Rider.default(), Chainring.circular(), **kw)
    off = simulate(chainopt.Rider.default(), Chainring.circular(), start_retries=0, **kw)
    assert ok.stats["start_offset_deg"] == (0.0, 0.0)
    assert ok.mean_crank_power == off.mean_crank_power
    assert ok.stats["nsteps"] == off.stats["nsteps"]


def test_the_gradient_retries_too(rider):
    """The adjoint gradient on the optimizers' gradient path (4 revolutions of one leg;
    optimize._use_gradient_path) of the retried start: finite, and its power that of the same
    path simulated (both retry from -20 deg off; measured 5.8e-6 apart at rtol 1e-6: the
    adjoint's forward pass runs without the fiber warm starts, so its steps differ)."""
    space = DesignSpace("circular")
    x = space.encode(chainopt.Excitation.default(), Chainring.circular())
    p, g, _ = _gradient(rider, space, 90.0, x, rtol=1e-6, atol=1e-6, cycles=4,
                        mode="chainline", threads=1, one_leg=True)
    assert np.all(np.isfinite(g)) and np.abs(g).max() > 0
    sim = simulate(rider, Chainring.circular(), cadence_rpm=90, cycles=4, rtol=1e-6, atol=1e-6,
                   legs="auto", record=False)
    assert sim.stats["start_offset_deg"][0] == pytest.approx(-20.0)
    assert p == pytest.approx(sim.mean_crank_power, rel=1e-4)


def test_an_unsettled_retry_is_a_result_where_none_settles():
    """In steady mode the first retry that settles is kept; where none settles within the most
    revolutions, the first that ran through is the result, unsettled (``stats["steady"]``
    False), as a run from the rider's own start that does not settle is, and not the start's
    failure.  The case (measured on the default rider, rtol 1e-5): the default excitation
    without the gastrocnemius, from an initial foot angle of -5 deg, fails in revolution 1
    (t = 0.38 s); from -15 and -25 deg (retries -10 and -20) it runs through 4 revolutions
    without settling, from 5 and 15 deg it fails."""
    from chainopt.design import GROUPS

    v = np.array(chainopt.Excitation.default().vector, float)
    v[4 * GROUPS.index("GAS")] = 0.0
    exc = chainopt.Excitation.from_vector(v)
    rider = chainopt.Rider.default().with_(pedal_angle0_deg=-5.0)
    kw = dict(cadence_rpm=90, record=False)
    with pytest.raises(IntegrationError, match="cannot reach the pedal") as e:
        simulate(rider, Chainring.circular(), exc, start_retries=0, **kw)
    assert e.value.time < 60.0 / 90
    r = simulate(rider, Chainring.circular(), exc, **kw)
    assert r.stats["start_offset_deg"] == pytest.approx((-10.0, 0.0))
    assert not any(r.stats["steady"])
    assert r.cycles == 4
    # unsettled, the run is the paper's path (both legs, 4 revolutions), retried alike: the
    # same motion, bit for bit
    paper = simulate(rider, Chainring.circular(), exc, cycles=4, legs="both", **kw)
    assert paper.stats["start_offset_deg"] == r.stats["start_offset_deg"]
    assert r.mean_crank_power == paper.mean_crank_power
