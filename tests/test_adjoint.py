"""The mean-power gradient by the CVODES adjoint method (``_core.simulate_grad``'s default,
``method="adjoint"``, csrc/core/co_adjoint.c) against the forward sensitivities
(``method="forward"``) and against central differences of tightly integrated simulations.

Agreement with the forward sensitivities: |g_adj - g_fwd| / |g_fwd| over all 45 components at
rtol = atol = 1e-8, on the default path (steady revolutions, one leg where the symmetry holds)
and on fixed 4 cycles with both legs.  Measured on the circular ring and the paper's 90-rpm
optimum at 60, 90 and 120 rpm: at most 4.9e-4 (circle, 120 rpm, 4 cycles).  That difference is
the forward sensitivities' own error: they are not in CVODES' error test (errcon=False), and
with errcon=True the adjoint agrees with them to 3.1e-6 (circle, 90 rpm, default path;
test_adjoint_matches_error_controlled_forward; 7.8e-6 at 120 rpm on 4 cycles, 8.8e-6 at 60 rpm
on the default path).  Bounds: 10 x the largest measured value.

Against central differences: the e_i measure of tests/test_sensitivity.py (error in the unit
box of the design bounds, relative to the gradient's norm there) for VAS A, SOL mu and ring a,
with the differences and the adjoint both at rtol 1e-10.
"""

import math

import numpy as np
import pytest

import chainopt
from chainopt import _core

from test_sensitivity import SPACE, agreement, design, fd_gradient

RTOL = 1e-8
#: 10 x the largest measured |g_adj - g_fwd| / |g_fwd| (4.9e-4, module docstring)
FWD_TOL = 5e-3
#: 10 x the largest measured difference from error-controlled forward sensitivities (8.8e-6)
FWD_ERRCON_TOL = 9e-5
FD_RTOL = 1e-10
#: e_i bound against central differences: 10 x the largest measured (1.2e-5, see the test)
FD_TOL = 1.2e-4
#: the default path (the C defaults of CO_SIMOPT_LIST) and the paper's fixed 4 cycles of both legs
MODES = {"4cycles": dict(cycles=4, one_leg=0), "default": dict()}


@pytest.fixture(scope="module")
def model():
    return chainopt.Rider.default().core


@pytest.fixture(scope="module")
def exc():
    return chainopt.Excitation.default().vector


def ring_params(name):
    ring = chainopt.Chainring.circular() if name == "circle" else chainopt.paper_optimum(90)
    return ring.params


def both(model, exc, ring, rpm, rtol=RTOL, **kw):
    out = {}
    for method in ("forward", "adjoint"):
        out[method] = _core.simulate_grad(model, ring, exc, rpm, rtol=rtol, atol=rtol,
                                          method=method, **kw)
    return out


CASES = [(r, rpm, mode) for r in ("circle", "paper90") for rpm in (60.0, 90.0, 120.0)
         for mode in MODES]
FAST = {("circle", 90.0, "4cycles"), ("circle", 90.0, "default"), ("paper90", 90.0, "default")}


@pytest.mark.parametrize("ring,rpm,mode", [
    c if c in FAST else pytest.param(*c, marks=pytest.mark.slow) for c in CASES])
def test_adjoint_matches_forward(model, exc, ring, rpm, mode):
    r = both(model, exc, ring_params(ring), rpm, **MODES[mode])
    (fi, gf), (ai, ga) = r["forward"], r["adjoint"]
    assert ga.shape == gf.shape == (45,)
    assert ai["method"] == "adjoint" and fi["method"] == "forward"
    rel = np.linalg.norm(ga - gf) / np.linalg.norm(gf)
    print(f"\n{ring} {rpm:g} rpm {mode}: |g_adj - g_fwd| / |g_fwd| = {rel:.2e}")
    assert rel <= FWD_TOL
    # the same simulation: the power to the integration tolerance, the same revolutions
    assert sum(ai["mean_power"]) == pytest.approx(sum(fi["mean_power"]), rel=1e-6)
    assert ai["cycles"] == fi["cycles"]
    # one backward pass per integrated leg, with its checkpoints
    legs = ai["legs_integrated"]
    assert legs == (2 if mode == "4cycles" else 1)
    for leg in range(legs):
        assert ai["adj_steps"][leg] > 0 and ai["adj_checkpoints"][leg] >= 1
        assert ai["adj_bytes"][leg] > 0


@pytest.mark.slow
def test_adjoint_matches_error_controlled_forward(model, exc):
    ring = ring_params("circle")
    _, gf = _core.simulate_grad(model, ring, exc, 90.0, rtol=RTOL, atol=RTOL, method="forward",
                                errcon=True, **MODES["default"])
    _, ga = _core.simulate_grad(model, ring, exc, 90.0, rtol=RTOL, atol=RTOL, method="adjoint",
                                **MODES["default"])
    rel = np.linalg.norm(ga - gf) / np.linalg.norm(gf)
    print(f"\nerror-controlled forward: {rel:.2e}")
    assert rel <= FWD_ERRCON_TOL


def adjoint_gradient(model, x, rtol):
    """dP/dx of a free-ring design vector x by the adjoint (the mapping of
    chainopt.optimize._gradient: normalized ring, phi in degrees), on the 4 revolutions of the
    differences' Objective."""
    a, b, n1, n2, phi_deg = x[40:45]
    _, g = _core.simulate_grad(model, (a, b, n1, n2, math.radians(phi_deg)),
                               SPACE.exc_vector(x), 90.0, rtol=rtol, atol=rtol, cycles=4,
                               perimeter=SPACE.teeth * SPACE.pitch, method="adjoint", threads=2)
    g = g.copy()
    g[44] *= math.pi / 180.0
    return g


@pytest.mark.parametrize("kind", ["circle", "oval"])
def test_adjoint_matches_central_differences(kind):
    """VAS A (at its bound: one-sided differences), SOL mu (the sharpest), ring a.  Measured
    worst e_i: 5.8e-6 (circle, SOL mu), 1.2e-5 (oval, VAS A)."""
    rider = chainopt.Rider.default()
    x = design(kind)
    g = adjoint_gradient(rider.core, x, FD_RTOL)
    d = fd_gradient(rider, x, (12, 21, 40), rtol=FD_RTOL)
    e = agreement(g, d)
    worst = max(e, key=e.get)
    print(f"\n{kind}: worst e = {e[worst]:.1e} ({SPACE.names[worst]})")
    assert e[worst] <= FD_TOL, (kind, SPACE.names[worst], g[worst], d[worst], e)


def test_adjoint_excitation_only_and_general_ring(model, exc):
    """Without the ring parameters (no crank-input columns), and on a fixed general ring whose
    left leg starts its pattern at t(pi): the 40 excitation components as the forward ones."""
    ring = chainopt.rings.get("martin2002-offset")
    for rp in (ring_params("circle"), ring.params):
        r = both(model, exc, rp, 90.0, rtol=1e-7, ring_grad=False)
        gf, ga = r["forward"][1], r["adjoint"][1]
        assert ga.shape == (40,)
        assert np.linalg.norm(ga - gf) <= FWD_TOL * np.linalg.norm(gf)


def test_method_argument(model, exc):
    ring = ring_params("circle")
    info, _ = _core.simulate_grad(model, ring, exc, 90.0, exc_grad=False)
    assert info["method"] == "adjoint"  # the default
    with pytest.raises(ValueError, match="method"):
        _core.simulate_grad(model, ring, exc, 90.0, method="backward")
    with pytest.raises(ValueError, match="checkpoint_steps"):
        _core.simulate_grad(model, ring, exc, 90.0, method="adjoint", checkpoint_steps=-1)
    # a longer checkpoint interval: fewer checkpoints and more interpolation memory, the same
    # gradient to the integration tolerance (CVodeF forces a new Newton matrix at each
    # checkpoint, so the forward solutions differ at that level; measured 3.1e-4 of the norm)
    a = _core.simulate_grad(model, ring, exc, 90.0, rtol=1e-6, atol=1e-6, cycles=2,
                            method="adjoint", one_leg=1)
    b = _core.simulate_grad(model, ring, exc, 90.0, rtol=1e-6, atol=1e-6, cycles=2,
                            method="adjoint", one_leg=1, checkpoint_steps=5000)
    assert b[0]["adj_checkpoints"][0] < a[0]["adj_checkpoints"][0]
    assert b[0]["adj_bytes"][0] > a[0]["adj_bytes"][0]
    assert np.linalg.norm(a[1] - b[1]) <= 3.2e-3 * np.linalg.norm(a[1])


def test_gradient_falls_back_to_forward_sensitivities_where_the_adjoint_fails(monkeypatch):
    """Where the adjoint's backward pass fails, chainopt.gradient takes the forward
    sensitivities' gradient (the same call with method="forward", bit for bit); any other
    failure is raised."""
    from chainopt import objective as Ob
    from chainopt.errors import IntegrationError

    rider = chainopt.Rider.default()
    x = SPACE.effort_start()
    real, methods = _core.simulate_grad, []

    def adjoint_fails(*a, method="adjoint", **k):
        methods.append(method)
        if method == "adjoint":
            raise IntegrationError("right leg: the adjoint (backward) integration failed near "
                                   "t = 0 s: CVodeB", status=Ob.ADJOINT_FAILED)
        return real(*a, method=method, **k)

    monkeypatch.setattr(_core, "simulate_grad", adjoint_fails)
    p, g = chainopt.gradient(rider, 90, x, cycles=2, rtol=1e-6)
    assert methods == ["adjoint", "forward"]
    monkeypatch.setattr(_core, "simulate_grad", real)
    a, b, n1, n2, phi_deg = SPACE.ring5(x)
    info, gf = _core.simulate_grad(rider.core, (a, b, n1, n2, math.radians(phi_deg)),
                                   SPACE.exc_vector(x), 90.0, **Ob.path_kwargs(2),
                                   mode="chainline", rtol=1e-6, atol=1e-6,
                                   perimeter=SPACE.teeth * SPACE.pitch, ring_grad=True,
                                   threads=2, max_steps=200000, method="forward")
    assert p == sum(info["mean_power"])
    assert np.array_equal(g[:40], gf[:40])  # the excitation's 40 components, unmapped

    def other_failure(*a, **k):
        # the status decides, not the text
        raise IntegrationError("right leg: CVODE failed at t = 0.1 s (not the adjoint (backward) "
                               "integration failed)", 0.1, 0.5, "CO_ERR_CVODE")

    monkeypatch.setattr(_core, "simulate_grad", other_failure)
    with pytest.raises(IntegrationError, match="CVODE failed"):
        chainopt.gradient(rider, 90, x, cycles=2, rtol=1e-6)


#: the model study's saddle +2 cm free ring at 90 rpm: its best design before the forward
#: sensitivities stood in (docs/model_sensitivity/checkpoints/known_points.json), whose
#: adjoint's backward pass fails at rtol 1e-7 on 4 revolutions of one leg (measured: in
#: 6.6 s; 9.5 s while the failure still set off the 4 start retries of the forward pass)
def _saddle_backward_failure():
    import json
    import os

    from chainopt.model_study import alternative_rider

    path = os.path.join(os.path.dirname(__file__), os.pardir, "docs", "model_sensitivity",
                        "checkpoints", "known_points.json")
    with open(path, encoding="utf-8") as fh:
        x = np.asarray(json.load(fh)["saddle+2cm-90rpm-free"][0]["x"], float)
    return alternative_rider("saddle+2cm"), x


def test_a_failed_backward_pass_carries_its_status_and_is_not_retried(monkeypatch):
    """A backward pass that fails raises IntegrationError with status CO_ERR_ADJOINT (the
    forward pass ran: its time is nan, and the start retries, which retry CO_ERR_CVODE, do not
    run), and the optimizers' gradient is then the forward sensitivities' (their own call)."""
    from chainopt import objective as Ob
    from chainopt.errors import IntegrationError

    rider, x = _saddle_backward_failure()
    real, raised = _core.simulate_grad, []

    def spy(*a, **k):
        try:
            return real(*a, **k)
        except IntegrationError as e:
            raised.append((k.get("method"), e))
            raise

    monkeypatch.setattr(_core, "simulate_grad", spy)
    p, g, _ = Ob._gradient(rider, SPACE, 90.0, x, rtol=1e-7, atol=1e-7, cycles=4,
                           mode="chainline", threads=1, one_leg=True)
    monkeypatch.setattr(_core, "simulate_grad", real)
    [(method, e)] = raised
    assert method is None and e.status == Ob.ADJOINT_FAILED and math.isnan(e.time)
    assert "adjoint (backward) integration failed" in str(e)
    a, b, n1, n2, phi_deg = SPACE.ring5(x)
    info, gf = _core.simulate_grad(rider.core, (a, b, n1, n2, math.radians(phi_deg)),
                                   SPACE.exc_vector(x), 90.0, **Ob.path_kwargs(4, one_leg=True),
                                   mode="chainline", rtol=1e-7, atol=1e-7,
                                   perimeter=SPACE.teeth * SPACE.pitch, ring_grad=True,
                                   threads=1, max_steps=200000, method="forward")
    assert p == sum(info["mean_power"])
    assert np.array_equal(g[:40], gf[:40])
