"""The force-velocity curves (Rider.fv_curve; csrc/core/co_muscle.c co_muscle_fv_curve) and
activation forms (Rider.activation) a rider may use: every curve set gives the tendon force F0 cos(alpha0) at the optimal fiber
length, full activation and zero velocity; the curves through the Python kernel; a simulation's
energy balance and the adjoint gradient against central differences with each.  The curves'
published forms are checked in tests/c/test_force_velocity.c."""

import math

import numpy as np
import pytest

import chainopt
from chainopt import _core
from chainopt.rider import FV_CURVES

from test_adjoint import adjoint_gradient
from test_sensitivity import SPACE, agreement, design, fd_gradient

#: e_i bound against central differences (the measure of tests/test_sensitivity.py, rtol
#: 1e-10): 10 x the largest measured on the oval, where the tests run -- Thelen's curve 2.2e-5
#: (VAS A), De Groote's activation 1.5e-5, Schutte's 2.8e-5; with the other curves at most
#: 8.1e-5 (schutte curve, oval, SOL mu), not run here
FD_TOL = 2.8e-4


def worst_fd_error(rider):
    """The largest e_i of the adjoint gradient against central differences (VAS A, SOL mu,
    ring a) on the oval design, both at rtol 1e-10: (error, component name, every e_i)."""
    x = design("oval")
    g = adjoint_gradient(rider.core, x, 1e-10)
    e = agreement(g, fd_gradient(rider, x, (12, 21, 40), rtol=1e-10))
    worst = max(e, key=e.get)
    return e[worst], SPACE.names[worst], e


@pytest.mark.parametrize("curve", sorted(FV_CURVES))
@pytest.mark.parametrize("strain", [0.01, 0.033, 0.05])
def test_static_tendon_force_is_f0_cos_alpha0(curve, strain):
    rider = chainopt.Rider.default(fv_curve=curve, tendon_strain=strain)
    kt = math.log(6.0) / strain  # the tendon curve of co_tendon_force: f_T(strain0) = 1
    for k, a in enumerate(rider.actuator_parameters()):
        c0 = math.cos(a["alpha0"])
        e = math.log(1.0 + c0 / 0.2) / kt  # f_T(e) = cos(alpha0)
        lmt = a["lopt"] * c0 + a["lts"] * (1.0 + e)
        ft, v = rider.core.muscle_force(k, 1.0, 1.0, lmt)
        assert ft == pytest.approx(a["f0"] * c0, rel=1e-12), (curve, strain, k)
        assert v == pytest.approx(0.0, abs=1e-10)


@pytest.mark.parametrize("curve", ["hill", "schutte", "thelen"])
@pytest.mark.parametrize("ecc", [1.3, 2.2])
def test_an_eccentric_plateau_moves_only_the_lengthening_branch(curve, ecc):
    """Rider.fv_eccentric_max: isometric, the tendon force is still F0 cos(alpha0); lengthening
    under a tendon force of 1.25 F0 cos(alpha0), the fiber velocity is the root of the published
    eccentric branch (P V + K') / (V + K') + beta V = 1.25 with K' = K (P - 1) / (fmax - 1)
    (co_muscle.c; each curve's K and fmax as tests/c/test_force_velocity.c gives them), solved
    here on its own."""
    from scipy.optimize import brentq

    fmax, K = {"hill": (1.8, 0.033), "schutte": (1.4, 0.13 * 0.15 / 1.15),
               "thelen": (1.8, 0.8 / (2.0 + 2.0 / 0.25))}[curve]
    Kp = K * (ecc - 1.0) / (fmax - 1.0)
    rider = chainopt.Rider.default(fv_curve=curve, fv_eccentric_max=ecc)
    assert rider.spec()["fv_ecc"] == ecc
    kt = math.log(6.0) / rider.tendon_strain
    beta = rider.fiber_damping
    target = 1.25
    v_ref = brentq(lambda V: (ecc * V + Kp) / (V + Kp) + beta * V - target, 0.0, 1e3,
                   xtol=1e-15)
    assert v_ref > 0.01  # beyond the C1 join of the branches at |V| = 0.01
    for k, a in enumerate(rider.actuator_parameters()):
        c0 = math.cos(a["alpha0"])
        for t, v_want in ((1.0, 0.0), (target, v_ref)):
            e = math.log(1.0 + t * c0 / 0.2) / kt  # f_T(e) = t cos(alpha0)
            lmt = a["lopt"] * c0 + a["lts"] * (1.0 + e)
            ft, v = rider.core.muscle_force(k, 1.0, 1.0, lmt)
            assert ft == pytest.approx(a["f0"] * c0 * t, rel=1e-12), (curve, ecc, k)
            assert v == pytest.approx(v_want, rel=1e-9, abs=1e-10), (curve, ecc, k)


def test_the_eccentric_plateau_is_checked():
    with pytest.raises(ValueError, match="rational force-velocity curve"):
        chainopt.Rider.default(fv_eccentric_max=1.4)  # De Groote's curve has no plateau
    with pytest.raises(ValueError, match="fv_eccentric_max"):
        chainopt.Rider.default(fv_curve="hill", fv_eccentric_max=1.0)
    # the C core checks it as well (a spec written by hand)
    spec = chainopt.Rider.default().spec()
    spec["fv_ecc"] = 1.4
    with pytest.raises(ValueError, match="fv_ecc"):
        _core.Model(spec)
    spec["fv_curve"], spec["fv_ecc"] = FV_CURVES["hill"], 0.5
    with pytest.raises(ValueError, match="fv_ecc"):
        _core.Model(spec)
    assert chainopt.Rider.default().spec()["fv_ecc"] == 0.0


def test_a_lower_eccentric_plateau_simulates_and_changes_the_power():
    """A run with the Hill curve at plateau 1.4 closes its energy balance and differs from the
    curve's own plateau (residuals 2.2e-6 at 1.4 and 9.6e-6 at the curve's 1.8, measured on this
    design at the default rtol 1e-5; the bound is the test above's, over 10x both)."""
    sp = chainopt.DesignSpace("circular")
    exc, ring = sp.decode(sp.effort_start())
    p = {}
    for ecc in (None, 1.4):
        s = chainopt.simulate(chainopt.Rider.default(fv_curve="hill", fv_eccentric_max=ecc),
                              ring, exc, 90.0, record=False)
        assert s.energy_residual < 5e-4
        p[ecc] = s.mean_crank_power
    assert p[None] != p[1.4] and p[1.4] > 100.0


def test_curve_kernels():
    v = np.array([-1.0, -0.5, 0.0, 0.5])
    f, _ = _core.curve("fv_degroote", v)
    np.testing.assert_array_equal(f, _core.curve("fv", v)[0])
    f, _ = _core.curve("fv_hill", v)
    # SIMM's default spline at -0.5 and 0.5 (notes/literature sec. 3.1): 0.166667, 1.750490
    np.testing.assert_allclose(f, [0.0, 0.166667, 1.0, 1.750490], atol=1e-4)
    # Thelen's vmax scales with activation: at a = 0.2 the curve reaches 0 at v = -0.4
    f, _ = _core.curve("fv_thelen", np.array([-0.4, -1.0]), 0.2)
    assert f[0] == pytest.approx(0.0, abs=1e-15) and f[1] < 0
    with pytest.raises(ValueError, match="activation"):
        _core.curve("fv_thelen", v, 1.5)
    with pytest.raises(ValueError, match="fv_thelen"):
        _core.curve("fv_nope", v)


def test_rider_checks_the_curve():
    with pytest.raises(ValueError, match="fv_curve"):
        chainopt.Rider.default(fv_curve="zajac")
    assert chainopt.Rider.default().fv_curve == "degroote"


@pytest.mark.parametrize("curve", ["hill", "schutte", "thelen"])
def test_simulation_with_each_curve_closes_its_energy_balance(curve):
    """The energy residual of the default path stays at the default curve's level (4.5e-5 at
    rtol 1e-5 on this design, measured; 1.2e-5 to 4.7e-5 with these curves)."""
    rider = chainopt.Rider.default(fv_curve=curve)
    sp = chainopt.DesignSpace("circular")
    exc, ring = sp.decode(sp.effort_start())
    s = chainopt.simulate(rider, ring, exc, 90.0, record=False)
    assert s.mean_crank_power > 100.0
    assert s.energy_residual < 5e-4
    p = {c: chainopt.simulate(chainopt.Rider.default(fv_curve=c), ring, exc, 90.0,
                              record=False).mean_crank_power for c in ("degroote", curve)}
    assert p["degroote"] != p[curve]


def test_thelen_gradient_matches_central_differences():
    """The curve whose f_V depends on activation (the adjoint's d f_V / d a term): measured
    e_i at most 2.2e-5 (oval, VAS A)."""
    err, name, e = worst_fd_error(chainopt.Rider.default(fv_curve="thelen"))
    assert err <= FD_TOL, (name, e)


@pytest.mark.parametrize("form", ["schutte", "degroote"])
def test_activation_forms_simulate_and_differ(form):
    """Rider.activation: the alternative forms of activation dynamics give a different power
    and close the energy balance as the default does (residuals 1.2e-5 to 4.7e-5 measured on
    this design with the default form and the curves above)."""
    sp = chainopt.DesignSpace("circular")
    exc, ring = sp.decode(sp.effort_start())
    s = chainopt.simulate(chainopt.Rider.default(activation=form), ring, exc, 90.0, record=False)
    d = chainopt.simulate(chainopt.Rider.default(), ring, exc, 90.0, record=False)
    assert s.energy_residual < 5e-4 and s.mean_crank_power != d.mean_crank_power
    with pytest.raises(ValueError, match="activation"):
        chainopt.Rider.default(activation="hill")


def test_activation_form_gradient_matches_central_differences():
    """De Groote's activation form (its d(da/dt)/da and d/du in the adjoint): measured e_i
    1.5e-5 on the oval (VAS A); with Schutte's form at most 2.8e-5, on the circle at most
    3.4e-5.  FD_TOL is 10 x the largest of these and the curves' measures above."""
    err, name, e = worst_fd_error(chainopt.Rider.default(activation="degroote"))
    print(f"\nactivation degroote: worst e = {err:.1e} ({name})")
    assert err <= FD_TOL, (name, e)
