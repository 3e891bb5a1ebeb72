"""The recorded channels are defined once, in C (co_model.h CO_REC_SCALARS / CO_REC_PER_ACT);
chainopt._core exports the table and simulate.py reads every channel from it."""

import sys

import numpy as np
import pytest

import chainopt
from chainopt import _core

SIM = sys.modules["chainopt.simulate"]


@pytest.mark.parametrize("table, width", [(_core.REC_SCALARS, _core.REC_WIDTH_SCALAR),
                                          (_core.REC_PER_ACT, _core.REC_WIDTH_PER_ACT)])
def test_the_table_is_contiguous_and_documented(table, width):
    off = 0
    for name, k, w, doc in table:
        assert k == off and w >= 1 and doc and name.isidentifier()
        off += w
    assert off == width
    assert len({row[0] for row in table}) == len(table)


def test_python_reads_the_c_table():
    assert SIM._SC == {n: (k, w) for n, k, w, _ in _core.REC_SCALARS}
    assert SIM._AC == {n: (k, w) for n, k, w, _ in _core.REC_PER_ACT}
    assert SIM.NS == _core.REC_WIDTH_SCALAR and SIM.NA == _core.REC_WIDTH_PER_ACT


def test_channels_land_in_their_fields():
    """Shapes from the widths, and the channels' physics: the crank power is torque x speed,
    its integral over the analysed cycle is the crank work, and the recorded musculotendon
    work integrals advance by the energy account's per-actuator work."""
    rider = chainopt.Rider.default()
    res = chainopt.simulate(rider, chainopt.paper_optimum(90), cadence_rpm=90, cycles=2,
                            samples_per_cycle=400, legs="both")
    n, na = res.time.size, rider.core.nact
    assert res.pedal_force.shape == (n, 2, 2) and res.joint_angles.shape == (n, 2, 3)
    assert res.moment_arms.shape == (n, 2, na, 3) and res.knee_intersegmental.shape == (n, 2, 2)
    assert res.excitation.shape == (n, 2, na) and res.knee_shear.shape == (n, 2)
    np.testing.assert_allclose(res.crank_torque * res.crank_velocity, res.crank_power,
                               rtol=1e-12)
    c = res.cycle()
    trap = getattr(np, "trapezoid", None) or np.trapz
    work = trap(res.leg_crank_power[c], res.time[c], axis=0)
    # the trapezoidal rule on 400 samples against the integrated work: within 1e-3 (measured
    # 2e-5 here; the rule's error, not the integrator's)
    np.testing.assert_allclose(work, res.energy.crank_work, rtol=1e-3)
    # the per-actuator work channel is the integral the energy account differences
    k, _ = SIM._AC["wmt"]
    info_rec = chainopt._core.simulate(rider.core, res.ring.params, res.excitation_pattern.vector,
                                       90.0, cycles=2, samples_per_cycle=400, rtol=1e-5,
                                       atol=1e-5, one_leg=0)[1]
    idx = SIM.NS + SIM.NA * np.arange(na) + k
    wmt = info_rec[:, :, idx]
    np.testing.assert_allclose(wmt[:, -1] - wmt[:, 400], res.energy.musculotendon_work_by_actuator,
                               rtol=1e-9, atol=1e-9)
