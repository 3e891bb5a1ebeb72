"""Steady cycles (``cycles="steady"``) and one leg where the symmetry holds (``legs="auto"``),
the default integration path, against the paper's fixed four revolutions of both legs
(``cycles=4, legs="both"``)."""

import numpy as np
import pytest

import chainopt
from chainopt import Chainring, Excitation, paper_optimum, rings, simulate

import golden
from chainopt.simulate import STEADY_CYCLES


@pytest.fixture(scope="module")
def rider():
    return chainopt.Rider.default()


@pytest.mark.parametrize("ring", [Chainring.circular(), paper_optimum(90)],
                         ids=["circle", "oval"])
def test_one_leg_equals_both_on_a_symmetric_ring(rider, ring):
    """The left leg half a cycle later: the power and the recorded left leg of the one-leg run
    against the two-leg run at rtol 1e-8.  Measured here: recorded channels within 1.3e-6 of
    each channel's range, power within 1e-6; the bounds are ten times those."""
    kw = dict(cadence_rpm=90, rtol=1e-8, atol=1e-8, samples_per_cycle=100, cycles=4)
    both = simulate(rider, ring, legs="both", **kw)
    one = simulate(rider, ring, legs="auto", **kw)
    assert both.stats["legs_integrated"] == 2 and one.stats["legs_integrated"] == 1
    assert one.mean_crank_power == pytest.approx(both.mean_crank_power, rel=1e-5)
    assert one.leg_mean_power[0] == one.leg_mean_power[1]
    assert one.stats["nsteps"][1] == 0  # the left leg was not integrated
    c = one.cycle()
    for name in ("joint_angles", "activation", "tendon_force", "leg_crank_power"):
        a, b = getattr(one, name)[c][:, 1], getattr(both, name)[c][:, 1]
        assert np.abs(a - b).max() <= 1.3e-5 * np.abs(b).max(), name
    assert one.time.shape == both.time.shape


def test_a_general_ring_integrates_both_legs(rider):
    r = simulate(rider, rings.get("osymetric"), cadence_rpm=90, cycles=1, legs="auto",
                 record=False)
    assert r.stats["legs_integrated"] == 2


@pytest.mark.parametrize("rpm", [60, 90, 120])
def test_steady_cycles_settle_and_agree(rider, rpm):
    """cycles='steady' stops once two revolutions agree to the tolerance, reports the count,
    and its power agrees with six revolutions at rtol 1e-9 (the golden reference for the
    paper's 4 differs from 6 by the transient: both within ten times the measured 4.7e-5)."""
    ring = paper_optimum(90)
    ref = simulate(rider, ring, cadence_rpm=rpm, cycles=6, rtol=1e-9, atol=1e-9,
                   record=False, legs="auto").mean_crank_power
    r = simulate(rider, ring, cadence_rpm=rpm, cycles="steady", legs="auto", record=False)
    cmin, cmax, _ = STEADY_CYCLES
    assert cmin <= r.cycles <= cmax
    # a run that has not settled by the most revolutions says so and is the paper's path (the
    # R&N ring at 90 rpm: measured unsettled after 4 at rtol 1e-5)
    assert all(r.stats["steady"]) or r.cycles == cmax
    assert r.mean_crank_power == pytest.approx(ref, rel=5e-4)
    rec = simulate(rider, ring, cadence_rpm=rpm, cycles="steady", legs="auto",
                   samples_per_cycle=20)
    assert rec.time.size == rec.cycles * 20 + 1


def test_steady_settings_are_checked(rider):
    with pytest.raises(ValueError, match="steady"):
        simulate(rider, Chainring.circular(), cycles="steady", steady=(1, 8, 1e-4))
    with pytest.raises(ValueError, match="cycles"):
        simulate(rider, Chainring.circular(), cycles="forever")
    with pytest.warns(chainopt.ChainoptWarning, match="had not settled"):
        simulate(rider, Chainring.circular(), cycles="steady", steady=(2, 2, 1e-12),
                 record=False)


def test_the_papers_path_stays_available(rider):
    """cycles=4 with both legs is the paper's path: the golden reference (that path at rtol
    1e-10) within ten times its measured error at rtol 1e-8."""
    r = simulate(rider, Chainring.circular(), cadence_rpm=90, rtol=1e-8, atol=1e-8,
                 record=False, cycles=4, legs="both")
    assert r.cycles == 4 and r.stats["cycles"] == (4, 4) and r.stats["legs_integrated"] == 2
    assert r.mean_crank_power == pytest.approx(golden.power("circular_90"),
                                               rel=golden.power_rel_tol(1e-8))


def test_the_default_path_is_steady_with_one_leg(rider):
    """simulate() without path arguments integrates steady revolutions of one leg on a
    superellipse ring, both legs on a general one, and agrees with the paper's path (the golden
    reference) within ten times the error measured at rtol 1e-8 (tests/data/golden.json: the
    default path's error there includes the path difference, at most 2.8e-7 on the designs of
    tools/path_accuracy.py)."""
    r = simulate(rider, Chainring.circular(), cadence_rpm=90, rtol=1e-8, atol=1e-8,
                 record=False)
    assert r.stats["legs_integrated"] == 1 and 2 <= r.cycles <= 8 and all(r.stats["steady"])
    assert r.mean_crank_power == pytest.approx(golden.power("circular_90"),
                                               rel=golden.power_rel_tol(1e-8))
    g = simulate(rider, rings.get("osymetric"), cadence_rpm=90, record=False)
    assert g.stats["legs_integrated"] == 2


def test_the_foot_angle_must_return_for_a_steady_revolution(rider):
    """Steady cycles settle only when the foot angle also comes back over a revolution (a
    drifting motion can hold its power for revolutions, chainopt.objective.DRIFT_MAX), and
    drift_max fails a motion that is not periodic with a clear message."""
    ring = Chainring.circular()
    r = simulate(rider, ring, cadence_rpm=90, record=False)
    assert all(r.stats["steady"])
    # the default excitation on the circle: 0.031 deg from revolution 1 to 2, 1e-4 deg from
    # 2 to 3 at rtol 1e-8; within the settling test's 2e-4 rad here
    assert max(map(abs, r.stats["drift_deg"])) < np.degrees(2e-4)
    # the warning names the tolerance the run used
    with pytest.warns(chainopt.ChainoptWarning, match="foot angle to 0 deg"):
        never = simulate(rider, ring, cadence_rpm=90, record=False, steady=(2, 3, 1e-4),
                         drift_tol=0.0)
    assert never.cycles == 3 and not any(never.stats["steady"])
    with pytest.raises(chainopt.IntegrationError, match="not periodic") as ei:
        chainopt._core.simulate(rider.core, ring.params, Excitation.default().vector, 90.0,
                                cycles=3, samples_per_cycle=0, drift_max=1e-9, drift_decay=0.0)
    assert ei.value.status == "CO_ERR_NONPERIODIC"  # what the optimizers' path test reads
    # a change beyond drift_max that shrinks (here from 5.9 deg over the first revolution to
    # 0.03 deg over the second) is a settling transient, not a failure
    r2 = simulate(rider, ring, cadence_rpm=90, record=False, cycles=2, drift_max=1e-9)
    assert 0.0 < abs(r2.stats["drift_deg"][0]) < 0.1


@pytest.mark.parametrize("rpm", [60, 90, 120])
def test_steady_cycles_estimate_what_is_left_of_the_transient(rider, rpm):
    """The settling test judges the last revolution's power by its change from the one before
    shrunk by the transient's measured contraction per revolution.  On the circle at rtol 1e-9
    the second revolution's power is 1.4e-4 and 2.0e-4 from the periodic value at 90 and 120 rpm
    (so the change from the second to the third is more than the tolerance 1e-4) while the
    transient shrinks about 200x a revolution: 3 revolutions settle, with the estimated factor
    reported.  Measured against 8 revolutions at rtol 1e-9:
    1.4e-7, 6.0e-7 and 1.4e-6 at 60, 90 and 120 rpm; the bound is ten times the largest."""
    ring = Chainring.circular()
    ref = simulate(rider, ring, cadence_rpm=rpm, cycles=8, rtol=1e-9, atol=1e-9,
                   record=False).mean_crank_power
    r = simulate(rider, ring, cadence_rpm=rpm, rtol=1e-8, atol=1e-8, record=False)
    assert r.cycles == 3 and all(r.stats["steady"]) and r.stats["legs_integrated"] == 1
    # measured 4.2e-5, 5.0e-3 and 5.4e-3 at 60, 90 and 120 rpm: well inside contraction_max
    assert 0.0 < r.stats["contraction"][0] < 0.02
    assert r.mean_crank_power == pytest.approx(ref, rel=1.4e-5)
    # two revolutions are not enough: no contraction to estimate yet, and the plain change is
    # 1.6-3.8 % after the first
    with pytest.warns(chainopt.ChainoptWarning, match="had not settled"):
        two = simulate(rider, ring, cadence_rpm=rpm, rtol=1e-8, atol=1e-8, record=False,
                       steady=(2, 2, 1e-4))
    assert two.stats["steady"] == (False, False)


@pytest.mark.parametrize("ring", [Chainring.circular(), Chainring.ellipse(1.3, 100.0)],
                         ids=["circle", "ellipse"])
def test_an_unsettled_steady_run_is_the_papers_path(rider, ring):
    """Where the power has not settled within cycles_max, the leg is integrated again without
    the spin-up revolution, and both legs run: the result is the paper's path over that many
    revolutions, in every figure (one machine, one build: the same steps)."""
    with pytest.warns(chainopt.ChainoptWarning, match="had not settled"):
        r = simulate(rider, ring, cadence_rpm=90, record=False, steady=(3, 3, 1e-12))
    p = simulate(rider, ring, cadence_rpm=90, record=False, cycles=3, legs="both")
    assert r.stats["legs_integrated"] == 2 and r.stats["steady"] == (False, False)
    assert r.mean_crank_power == p.mean_crank_power
    assert np.array_equal(r.leg_mean_power, p.leg_mean_power)
    assert r.stats["drift_deg"] == p.stats["drift_deg"]
    # the right leg's first attempt is counted too; the left leg, integrated after it, runs
    # without the spin-up at once
    assert r.stats["nsteps"][0] > p.stats["nsteps"][0]
    assert r.stats["nsteps"][1] == p.stats["nsteps"][1]
