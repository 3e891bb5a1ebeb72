"""Joint angles against the published pedaling envelope (chainopt.joint_ranges)."""
import math

import numpy as np
import pytest

import chainopt
from chainopt import Chainring, Rider, joint_ranges as J


@pytest.fixture(scope="module")
def default_cycle():
    rider = Rider.default()
    # 72 samples per cycle: on a circular ring the samples fall on the bound's 5-deg crank grid
    res = chainopt.simulate(rider, Chainring.circular(), cadence_rpm=90, samples_per_cycle=72)
    return rider, res


def test_envelope_is_the_widest_published_extremes():
    src = J.published()
    env = J.envelope()
    knee_lo = min(min(np.atleast_1d(s["knee"]["min"])) for s in src.values()
                  if "knee" in s and "min" in s["knee"])
    knee_hi = max(max(np.atleast_1d(s["knee"]["max"])) for s in src.values()
                  if "knee" in s and "max" in s["knee"])
    ank_lo = min(min(np.atleast_1d(s["ankle"]["min"])) for s in src.values()
                 if "ankle" in s and "min" in s["ankle"])
    ank_hi = max(max(np.atleast_1d(s["ankle"]["max"])) for s in src.values()
                 if "ankle" in s and "max" in s["ankle"])
    hip_rom = max(max(np.atleast_1d(s["hip"]["rom"])) for s in src.values()
                  if "hip" in s and "rom" in s["hip"])
    assert env["knee"] == (knee_lo, knee_hi) == (20, 113)
    assert env["ankle"] == (ank_lo, ank_hi) == (-10, 25)
    assert env["hip_rom_max"] == hip_rom == 43.9


def test_violation_by_hand():
    a = np.array([[50.0, 30.0, 0.0],      # inside
                  [50.0, 115.0, 0.0],     # knee 2 deg over
                  [50.0, 10.0, -14.0],    # knee 10 under, ankle 4 under
                  [200.0, 60.0, 30.0]])   # hip is not checked; ankle 5 over
    assert np.allclose(J.violation(a), [0.0, 2.0, 14.0, 5.0])


def test_to_convention_flips_the_knee_only():
    q = np.radians([[10.0, -40.0, 5.0]])
    assert np.allclose(J.to_convention(q), [[10.0, 40.0, 5.0]])


def test_compare_matches_the_time_series(default_cycle):
    _, res = default_cycle
    rows = {r.joint: r for r in J.compare(res)}
    q = np.degrees(res.joint_angles[res.cycle(), 0])
    assert rows["knee"].max == pytest.approx(-q[:, 1].min())
    assert rows["ankle"].min == pytest.approx(q[:, 2].min())
    assert rows["hip"].rom == pytest.approx(np.ptp(q[:, 0]))
    lo, hi = J.envelope()["ankle"]
    assert rows["ankle"].outside_deg == pytest.approx(max(0, lo - rows["ankle"].min)
                                                      + max(0, rows["ankle"].max - hi))
    assert J.inside(res) == all(r.outside_deg == 0 for r in rows.values())


def test_bound_is_below_the_simulated_violation(default_cycle):
    """No simulated cycle can be closer to the envelope than the kinematic bound, at every crank
    angle; and the bound's foot angle reproduces its joint angles through the rider."""
    rider, res = default_cycle
    c = res.cycle()
    th = np.round(res.crank_angle_deg[c] % 360.0, 9)
    kb = J.kinematic_bound(rider, th)
    v = J.violation(J.to_convention(res.joint_angles[c, 0]))
    assert np.all(v >= kb.min_violation_deg - 1e-7)
    # where the bound is positive the simulation cannot be inside, and it is not
    assert np.all(v[kb.min_violation_deg > 0] > 0)
    for i in range(0, len(th), 9):
        q = J.to_convention(rider.joint_angles(math.radians(th[i]),
                                               math.radians(kb.pedal_angle_deg[i])))
        assert np.allclose(q, kb.angles_deg[i])
        assert J.violation(q) == pytest.approx(kb.min_violation_deg[i], abs=1e-12)
    # the simulated foot angle itself is one candidate of the scan: at the simulated foot angle
    # the rider's kinematics give the simulated joint angles
    k = len(th) // 3
    q = J.to_convention(rider.joint_angles(math.radians(th[k]), res.pedal_angle[c][k, 0]))
    assert np.allclose(q, J.to_convention(res.joint_angles[c][k, 0]), atol=1e-6)


def test_bound_feasible_interval_is_inside():
    rider = Rider.default()
    kb = J.kinematic_bound(rider, [45.0, 90.0, 270.0])
    for t, lo, hi in zip(kb.crank_angle_deg, kb.feasible_lo_deg, kb.feasible_hi_deg):
        assert lo < hi
        for b in np.linspace(lo, hi, 7):
            q = J.to_convention(rider.joint_angles(math.radians(t), math.radians(b)))
            assert J.violation(q) == 0.0
        # just outside the interval the foot leaves the envelope (grid 1 deg)
        for b in (lo - 1.0, hi + 1.0):
            q = J.to_convention(rider.joint_angles(math.radians(t), math.radians(b)))
            assert np.isnan(q).any() or J.violation(q) > 0.0


def test_wide_envelope_is_feasible():
    kb = J.kinematic_bound(Rider.default(), np.arange(0, 360, 30.0),
                           env={"knee": (0, 180), "ankle": (-90, 90), "hip_rom_max": 180})
    assert kb.feasible and kb.worst_deg == 0.0


def test_default_rider_cannot_pedal_inside_the_envelope():
    """The documented limitation (docs/model.md, 'Joint ranges'): with the generic gait2392 leg on
    a 175-mm crank and the spindle under the first metatarsal head, no foot motion keeps knee and
    ankle inside the published envelope near top dead centre; the least violation is 4.1 deg at
    340 deg.  Moving the saddle along the seat tube only makes it worse (0.75 m: 5.9 deg,
    0.77 m: 6.4 deg); the seatings that free knee and ankle force the hip's range of motion
    above the published one (test_hip_range_bound_holds_for_admissible_foot_paths).  When the
    default rider changes, this test says so."""
    rider = Rider.default()
    kb = J.kinematic_bound(rider)
    assert kb.worst_deg == pytest.approx(4.12, abs=0.05)
    assert 320 <= kb.worst_at_deg <= 355
    a = math.radians(rider.seat_tube_angle_deg)
    for d in (rider.saddle_distance - 0.01, rider.saddle_distance + 0.01):
        r = rider.with_(hip_x=-d * math.cos(a), hip_y=d * math.sin(a))
        assert J.kinematic_bound(r, np.arange(0, 360, 10.0)).worst_deg > kb.worst_deg


@pytest.mark.parametrize("kw", [{"crank_angles_deg": []}, {"crank_angles_deg": [float("nan")]},
                                {"crank_angles_deg": "0"}, {"grid_deg": 0.0},
                                {"pedal_range_deg": (10.0, -10.0)},
                                {"pedal_range_deg": (0.0, 1.0, 2.0)}])
def test_bound_rejects_bad_arguments(kw):
    with pytest.raises((TypeError, ValueError)):
        J.kinematic_bound(Rider.default(), **kw)


def test_plot_joint_ranges(default_cycle):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from chainopt.plotting import plot_joint_ranges

    rider, res = default_cycle
    kb = J.kinematic_bound(rider)
    axes = plot_joint_ranges(rider, res, bound=kb)
    assert len(axes) == 2
    # the bound curve and the simulated violation are drawn with the bound's numbers
    y = axes[1].lines[0].get_ydata()
    assert np.allclose(y, kb.min_violation_deg)
    assert axes[1].lines[1].get_ydata().max() > kb.worst_deg
    plt.close(axes[0].figure)


def test_hip_range_bound_holds_for_admissible_foot_paths():
    """Where knee and ankle can stay inside (a mid-foot, deep spindle), every foot path that does
    so has a hip range of motion of at least hip_rom_lower_deg: check it on three such paths."""
    r0 = Rider.default()
    a = math.radians(r0.seat_tube_angle_deg)
    rider = r0.with_(spindle_x=0.10, spindle_y=-0.06, hip_x=-0.75 * math.cos(a),
                     hip_y=0.75 * math.sin(a))
    kb = J.kinematic_bound(rider)
    assert kb.feasible
    assert kb.hip_rom_lower_deg > J.envelope()["hip_rom_max"]      # the documented finding
    for pick in (kb.feasible_lo_deg, kb.feasible_hi_deg,
                 np.where(np.arange(kb.crank_angle_deg.size) % 2, kb.feasible_lo_deg,
                          kb.feasible_hi_deg)):
        q = np.array([J.to_convention(rider.joint_angles(math.radians(t), math.radians(b)))
                      for t, b in zip(kb.crank_angle_deg, pick)])
        assert np.all(J.violation(q) == 0.0)
        assert np.ptp(q[:, 0]) >= kb.hip_rom_lower_deg - 1e-9
    assert math.isnan(J.kinematic_bound(r0).hip_rom_lower_deg)      # infeasible: no hip bound


def test_report_sentence_of_the_bound():
    from chainopt.report import _bound_sentence

    assert _bound_sentence({"worst": 0.0, "at_crank_angle": 0.0}) == ""
    assert "4.1 deg, at 340 deg" in _bound_sentence({"worst": 4.12, "at_crank_angle": 340.0})
    assert "cannot reach" in _bound_sentence({"worst": math.inf, "at_crank_angle": 160.0})
