"""Rigid tendons (Rider.rigid_tendon; csrc/core/co_muscle.c co_muscle_state_rigid): the fiber
follows the path, l_M = sqrt((l_MT - l_TS)^2 + h^2), dl_M/dt = cos(alpha) dl_MT/dt, and the
tendon force is F0 (a f_L f_V + f_PE + beta v) cos(alpha) (Zajac 1989's rigid-tendon limit).
Checked here: that force against its formula evaluated on its own, the static force F0
cos(alpha0) with every curve set, the structured Jacobian's entries (the fiber slot then holds
the force's activation, co_model.h) against differences, the energy balance, the adjoint
gradient against central differences and the forward sensitivities, and the approach of
stiffer and stiffer compliant tendons to the rigid result."""

import math

import numpy as np
import pytest

import chainopt
from chainopt import _core
from chainopt.rider import FV_CURVES

from test_adjoint import adjoint_gradient
from test_fv_curves import FD_TOL, worst_fd_error
from test_rider_sim import assert_structured_jacobian_entries
from test_sensitivity import SPACE, design


@pytest.fixture(scope="module")
def rigid():
    return chainopt.Rider.default(rigid_tendon=True)


def _fv(curve, v, a):
    name = "fv" if curve == "degroote" else f"fv_{curve}"
    args = (np.array([v]),) if curve != "thelen" else (np.array([v]), a)
    return float(_core.curve(name, *args)[0][0])


def rigid_force(rider, k, a, lmt, vmt):
    """The module docstring's force, from the actuator's parameters and the curve kernels."""
    p = rider.actuator_parameters()[k]
    h = p["lopt"] * math.sin(p["alpha0"])
    x = lmt - p["lts"]
    lM = math.hypot(x, h)
    cosa = x / lM
    lm, v = lM / p["lopt"], cosa * vmt / (p["lopt"] * rider.vmax)
    fl = float(_core.curve("fl_active", np.array([lm]))[0][0])
    fp = float(_core.curve("fl_passive", np.array([lm]))[0][0])
    fv = _fv(rider.fv_curve, v, a)
    return p["f0"] * (a * fl * fv + fp + rider.fiber_damping * v) * cosa, lm, v


@pytest.mark.parametrize("curve", sorted(FV_CURVES))
def test_force_is_the_fibers_along_the_path(curve):
    rider = chainopt.Rider.default(rigid_tendon=True, fv_curve=curve)
    rng = np.random.default_rng(3)
    for k, p in enumerate(rider.actuator_parameters()):
        for _ in range(4):
            a = float(rng.uniform(0.05, 1.0))
            lmt = p["lts"] + p["lopt"] * float(rng.uniform(0.7, 1.4))
            vmt = float(rng.uniform(-0.5, 0.5))
            ft, lm, v, dfa = rider.core.muscle_force_rigid(k, a, lmt, vmt)
            ref, lm_ref, v_ref = rigid_force(rider, k, a, lmt, vmt)
            assert ft == pytest.approx(ref, rel=1e-12, abs=1e-9), (curve, k)
            assert (lm, v) == pytest.approx((lm_ref, v_ref), rel=1e-13, abs=1e-15)
            h = 1e-6
            fd = (rider.core.muscle_force_rigid(k, a + h, lmt, vmt)[0]
                  - rider.core.muscle_force_rigid(k, a - h, lmt, vmt)[0]) / (2 * h)
            assert dfa == pytest.approx(fd, rel=1e-6, abs=1e-6), (curve, k)


@pytest.mark.parametrize("curve", sorted(FV_CURVES))
def test_static_tendon_force_is_f0_cos_alpha0(curve):
    """At l_MT = l_opt cos(alpha0) + l_TS the fiber is at its optimal length and pennation;
    isometric and fully active it pulls F0 cos(alpha0)."""
    rider = chainopt.Rider.default(rigid_tendon=True, fv_curve=curve)
    for k, p in enumerate(rider.actuator_parameters()):
        c0 = math.cos(p["alpha0"])
        ft, lm, v, _ = rider.core.muscle_force_rigid(k, 1.0, p["lopt"] * c0 + p["lts"], 0.0)
        assert ft == pytest.approx(p["f0"] * c0, rel=1e-12), (curve, k)
        assert lm == pytest.approx(1.0, rel=1e-14) and v == 0.0


def test_short_paths_hold_the_largest_pennation(rigid):
    """Below l_TS + h cot(alpha_max) the angle stays at alpha_max (cos 0.1, Rider.spec) and
    the fiber shortens with the path at 1 / cos(alpha_max) its speed."""
    acts = rigid.actuator_parameters()
    k = max(range(len(acts)), key=lambda i: acts[i]["alpha0"])
    p = acts[k]
    for frac in (0.99, 0.5, 0.0, -0.5):
        lmt = p["lts"] + frac * p["lopt"] * math.sin(p["alpha0"]) * 0.1 / math.sqrt(1 - 0.01)
        ft, lm, v, _ = rigid.core.muscle_force_rigid(k, 0.5, lmt, -0.1)
        x = lmt - p["lts"]
        assert lm == pytest.approx(max(0.2, x / 0.1 / p["lopt"]), rel=1e-12)
        assert v == pytest.approx(-0.1 / 0.1 / (p["lopt"] * rigid.vmax), rel=1e-12)
        assert math.isfinite(ft)


def test_structured_jacobian_entries(rigid):
    """The slot y[2+na+i] is the force's activation: d(slot')/d(slot) is the activation rate's
    derivative, d(slot')/da = 0, and d(beta_dd)/d(slot) = (arm . g) dF/da / M_eff, against
    central differences of the right-hand side."""
    m = rigid.core
    exc = chainopt.Excitation.default()
    res = chainopt.simulate(rigid, chainopt.Chainring.circular(), exc, cadence_rpm=90, cycles=1,
                            samples_per_cycle=20)
    na, k = m.nact, 7
    y = np.zeros(m.ny)
    y[0] = res.pedal_angle[k, 0] - math.radians(rigid.pelvis_tilt_deg)
    y[2:2 + na] = res.activation[k, 0]
    y[2 + na:2 + 2 * na] = res.activation[k, 0]
    args = (res.crank_angle[k], res.crank_velocity[k], 0.0, k / 20, exc.vector)
    assert_structured_jacobian_entries(m, args, y)


def test_simulation_closes_its_energy_balance(rigid):
    """Energy residual 2.0e-5 at rtol 1e-5 on this design (measured; the compliant default
    1.2e-5); less power than with the compliant tendon, fiber lengths from the path."""
    sp = chainopt.DesignSpace("circular")
    exc, ring = sp.decode(sp.effort_start())
    s = chainopt.simulate(rigid, ring, exc, 90.0)
    d = chainopt.simulate(chainopt.Rider.default(), ring, exc, 90.0, record=False)
    assert s.energy_residual < 2e-4
    assert 100.0 < s.mean_crank_power < d.mean_crank_power
    assert np.all(s.fiber_length > 0.2 - 1e-12)


def test_stiffer_tendons_approach_the_rigid_result():
    """Mean power at 90 rpm with tendon strains 3.3, 1 and 0.5 % against the rigid tendon
    (measured at rtol 1e-8, this design: 556.6, 524.0, 517.9 and 511.2 W; the error falls
    with the strain and 2 P(0.5 %) - P(1 %) is within 0.10 % of the rigid result, at 60 and
    120 rpm within 0.24 and 0.52 %)."""
    sp = chainopt.DesignSpace("circular")
    exc, ring = sp.decode(sp.effort_start())

    def power(**kw):
        return chainopt.simulate(chainopt.Rider.default(**kw), ring, exc, 90.0, record=False,
                                 cycles=4, rtol=1e-8, atol=1e-8).mean_crank_power

    pr = power(rigid_tendon=True)
    e = [power(tendon_strain=s) - pr for s in (0.033, 0.01, 0.005)]
    assert e[0] > e[1] > e[2] > 0
    assert abs(2 * (e[2] + pr) - (e[1] + pr) - pr) < 1e-2 * pr


def test_adjoint_gradient_matches_central_differences(rigid):
    """Measured e_i 1.8e-5 on the circle and 6.8e-6 on the oval (VAS A; SOL mu and ring a
    below 5e-6), the level of the compliant curves: FD_TOL (10 x the largest of those)."""
    err, name, e = worst_fd_error(rigid)
    assert err <= FD_TOL, (name, e)


def test_forward_sensitivities_agree_with_the_adjoint(rigid):
    """The slot's explicit excitation term and its initial sensitivity are in both methods:
    measured max |g_fwd - g_adj| w / |g w| 1.2e-5 on the oval at rtol 1e-10."""
    x = design("oval")
    g = adjoint_gradient(rigid.core, x, 1e-10)
    a, b, n1, n2, phi_deg = x[40:45]
    _, gf = _core.simulate_grad(rigid.core, (a, b, n1, n2, math.radians(phi_deg)),
                                SPACE.exc_vector(x), 90.0, rtol=1e-10, atol=1e-10, cycles=4,
                                perimeter=SPACE.teeth * SPACE.pitch, method="forward")
    gf = gf.copy()
    gf[44] *= math.pi / 180.0
    w = SPACE.upper - SPACE.lower
    assert np.max(np.abs(gf - g) * w) / np.linalg.norm(g * w) < 2e-4


def test_rigid_tendon_is_checked_and_keeps_old_fingerprints():
    from chainopt._checkpoint import rider_fingerprint

    with pytest.raises(TypeError, match="rigid_tendon"):
        chainopt.Rider.default(rigid_tendon=1)
    d = chainopt.Rider.default()
    assert d.spec()["rigid_tendon"] == 0
    assert rider_fingerprint(d) == rider_fingerprint(chainopt.Rider.default(rigid_tendon=False))
    assert rider_fingerprint(d) != rider_fingerprint(chainopt.Rider.default(rigid_tendon=True))
