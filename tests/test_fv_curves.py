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
