"""The gradient of the mean crank power (:func:`chainopt.optimize.gradient`,
``_core.simulate_grad``: the CVODES adjoint method by default, forward sensitivities with
``method="forward"``) against central differences of tightly integrated simulations, and the
gradient-based optimization methods.

Agreement measure, per tested component i of the design vector x:

    e_i = |g_i - d_i| (u_i - l_i) / || g * (u - l) ||_2

with g the sensitivity gradient, d the difference quotient and (l, u) the design bounds: the
error of the gradient in the unit box of the bounds, relative to the norm of the gradient there.
The components have different units (W per unit amplitude, per cycle fraction, per degree, ...),
so the box is the common scale, and it is the one the gradient-based optimizers work in
(:func:`chainopt.optimize._nlopt_grad_run`); relative to the norm, because what an optimizer
takes from the gradient is its direction and length.  Component-wise relative errors of the
small components are not tested: the reference's own noise (the integrator's step sequence
changes with the parameters; ~1e-6 W at rtol 1e-10) divided by the step dominates them.

Reference: central differences (second-order one-sided ones where a bound is within a step,
e.g. amplitudes A = 1) of the mean power integrated at rtol = atol = 1e-10, Richardson-
extrapolated from the steps h = 4e-4 and h/2 of each variable's range, (4 D(h/2) - D(h)) / 3.
Why: a step study over 3e-3, 1e-3, 3e-4 and 1e-4 of the range (``bench/bench_gradient.py
--fd-study``) shows the truncation error of the burst timings mu still at ~3e-4 of the norm
with plain central differences at 3e-4 on the oval ring (SOL mu), and the integrator's noise at
1e-4 (~2e-5 of the norm on the amplitudes); extrapolation removes the first without going down
to the second.  The gradients are integrated at 1e-9.  The fast tests check 5 components per
ring (by gradient(), and by forward sensitivities); the slow one all 45.
"""

import math

import numpy as np
import pytest

import chainopt
from chainopt import _core
from chainopt.design import DesignSpace
from chainopt.optimize import GRADIENT_RTOL, Objective, gradient, gradient_cycles, optimize

import golden

RPM = 90.0
FD_RTOL = 1e-10
SENS_RTOL = 1e-9
STEP = 4e-4  # h, fraction of each variable's range
TOL = 1e-4   # e_i bound (module docstring)
#: fast subsets: VAS A (at its bound), SOL mu (the sharpest), GAS sigma, ring a, and ring n2 on
#: the circle (whose phi derivative is 0 by symmetry, test_gradient_identities) or phi (per
#: degree) on the oval
SUBSET = {"circle": (12, 21, 26, 40, 43), "oval": (12, 21, 26, 40, 44)}


@pytest.fixture(scope="module")
def rider():
    return chainopt.Rider.default()


SPACE = DesignSpace("free")


def design(kind: str) -> np.ndarray:
    x = SPACE.circle_start()
    if kind == "oval":  # the paper's 90-rpm optimum ring
        x[40:] = [1.29, 1.0, 1.0, 1.0, 91.8]
    return x


def grad_path_objective(rider, space, rtol):
    """The Objective on the gradient stages' path (gradient()'s own: gradient_cycles(RPM)
    revolutions, one leg where the symmetry holds): steady revolutions settle earlier (3 on the
    circle at 90 rpm) and differ from it by what is left of the transient, up to the settling
    tolerance."""
    obj = Objective(rider, RPM, space, rtol=rtol, atol=rtol, threads=2)
    obj.set_path(gradient_cycles(RPM), one_leg=True)
    return obj


def fd_gradient(rider, x, comps, step=STEP, rtol=FD_RTOL, space=SPACE):
    """Richardson-extrapolated difference quotients (module docstring) of the mean power for the
    components `comps` of x (a design vector of ``space``), all simulations in one batch."""
    w = space.upper - space.lower
    X, plan = [x.copy()], []
    for k in comps:
        h = step * w[k]
        if x[k] + h > space.upper[k]:
            offs, c = (-1, -2), (1.5, -2.0, 0.5)     # (3 f0 - 4 f(-h) + f(-2h)) / 2h
        elif x[k] - h < space.lower[k]:
            offs, c = (1, 2), (-1.5, 2.0, -0.5)
        else:
            offs, c = (1, -1), (0.0, 0.5, -0.5)
        for hh in (h, 0.5 * h):
            for o in offs:
                xx = x.copy()
                xx[k] += o * hh
                X.append(xx)
        plan.append((k, h, c))
    X = np.array(X)
    p = grad_path_objective(rider, space, rtol).batch(X)
    assert np.all(np.isfinite(p))
    d = {}
    for j, (k, h, c) in enumerate(plan):
        q = p[1 + 4 * j:5 + 4 * j]
        d1 = (c[0] * p[0] + c[1] * q[0] + c[2] * q[1]) / h
        d2 = (c[0] * p[0] + c[1] * q[2] + c[2] * q[3]) / (0.5 * h)
        d[k] = (4.0 * d2 - d1) / 3.0
    return d


def agreement(g, d, space=SPACE):
    """e_i of the module docstring for the components in d."""
    w = space.upper - space.lower
    nrm = np.linalg.norm(g * w)
    return {k: abs(g[k] - v) * w[k] / nrm for k, v in d.items()}


@pytest.fixture(scope="module")
def sens(rider):
    return {kind: gradient(rider, RPM, design(kind), rtol=SENS_RTOL) for kind in ("circle", "oval")}


@pytest.fixture(scope="module")
def fd_subset(rider):
    return {kind: fd_gradient(rider, design(kind), SUBSET[kind]) for kind in ("circle", "oval")}


def core_gradient(rider, x, rtol, method):
    """dP/dx of a free-ring design vector x by ``_core.simulate_grad(method=...)`` with the
    mapping of chainopt.optimize._gradient (normalized ring, phi in degrees) and its 4
    revolutions."""
    a, b, n1, n2, phi_deg = x[40:45]
    _, g = _core.simulate_grad(rider.core, (a, b, n1, n2, math.radians(phi_deg)),
                               SPACE.exc_vector(x), RPM, rtol=rtol, atol=rtol, cycles=4,
                               perimeter=SPACE.teeth * SPACE.pitch, method=method, threads=2)
    g = g.copy()
    g[44] *= math.pi / 180.0
    return g


@pytest.mark.parametrize("kind", ["circle", "oval"])
def test_gradient_matches_central_differences(rider, sens, fd_subset, kind):
    p, g = sens[kind]
    d = fd_subset[kind]
    e = agreement(g, d)
    worst = max(e, key=e.get)
    assert e[worst] <= TOL, (kind, SPACE.names[worst], g[worst], d[worst], e)


@pytest.mark.parametrize("kind", ["circle", "oval"])
def test_forward_sensitivities_match_central_differences(rider, fd_subset, kind):
    """The forward-sensitivity gradient (method="forward", no longer gradient()'s default) to
    the same bound."""
    g = core_gradient(rider, design(kind), SENS_RTOL, "forward")
    d = fd_subset[kind]
    e = agreement(g, d)
    worst = max(e, key=e.get)
    assert e[worst] <= TOL, (kind, SPACE.names[worst], g[worst], d[worst], e)


@pytest.mark.parametrize("name", ["martin2002-offset", "osymetric"])
def test_excitation_gradient_on_general_rings(rider, name):
    """Fixed general (Fourier) rings: the 40 excitation sensitivities, with the left leg's
    excitation starting at t(pi) on the asymmetric Martin ring, against central differences
    (VAS A, SOL mu, GAS sigma, HAMS n)."""
    assert chainopt.rings.get(name).support
    ring = chainopt.rings.get(name)
    space = DesignSpace(ring)
    x = space.circle_start()
    p, g = gradient(rider, RPM, x, ring=ring, rtol=SENS_RTOL)
    assert g.shape == (40,)
    assert p == pytest.approx(grad_path_objective(rider, space, FD_RTOL)(x),
                              rel=1e-6)
    e = agreement(g, fd_gradient(rider, x, (12, 21, 26, 35), space=space), space)
    worst = max(e, key=e.get)
    assert e[worst] <= TOL, (name, space.names[worst], e)
    if ring.support:  # ring sensitivities exist for the superellipse parameters only
        with pytest.raises(ValueError, match="superellipse"):
            _core.simulate_grad(rider.core, ring.params, space.exc_vector(x), RPM, ring_grad=True)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["circle", "oval"])
def test_gradient_matches_central_differences_all_components(rider, sens, kind):
    p, g = sens[kind]
    d = fd_gradient(rider, design(kind), range(SPACE.n))
    e = agreement(g, d)
    worst = max(e, key=e.get)
    print(f"\n{kind}: worst e = {e[worst]:.1e} ({SPACE.names[worst]}), |e| = "
          f"{np.linalg.norm(list(e.values())):.1e}")
    assert e[worst] <= TOL, e
    # the error vector as a whole, and the optimizer's tolerance (GRADIENT_RTOL) an order looser
    assert np.linalg.norm(list(e.values())) <= 2 * TOL
    _, g6 = gradient(rider, RPM, design(kind), rtol=GRADIENT_RTOL)
    e6 = agreement(g6, d)
    print(f"{kind} at rtol {GRADIENT_RTOL:g}: worst e = {max(e6.values()):.1e}, |e| = "
          f"{np.linalg.norm(list(e6.values())):.1e}")
    assert max(e6.values()) <= 10 * TOL


def test_gradient_identities(sens):
    """Exact properties: only a/b matters after the perimeter normalization (the normalized
    ring is homogeneous of degree 0 in (a, b), so a dP/da + b dP/db = 0), and rotating a circle
    changes nothing."""
    for kind in ("circle", "oval"):
        x = design(kind)
        _, g = sens[kind]
        assert abs(x[40] * g[40] + x[41] * g[41]) <= 1e-6 * np.linalg.norm(g)
    _, g = sens["circle"]
    assert abs(g[44]) <= 1e-9 * np.linalg.norm(g)
    assert abs(g[40] + g[41]) <= 1e-9 * np.linalg.norm(g)  # a = b = 1 on the circle


def test_power_of_the_gradient_run_is_the_simulated_power(rider, sens):
    for kind in ("circle", "oval"):
        x = design(kind)
        info, _ = _core.simulate(rider.core, SPACE.ring_params(x), SPACE.exc_vector(x), RPM,
                                 rtol=SENS_RTOL, atol=SENS_RTOL, samples_per_cycle=0)
        # two integrations at rtol 1e-9 (the adjoint's forward pass takes its own steps):
        # against rtol 1e-11, the circle's power was off by 4.0e-8 (simulate) and 7.4e-8 (the
        # adjoint run); ten times the larger, rounded up
        assert sens[kind][0] == pytest.approx(sum(info["mean_power"]), rel=1e-6)


def test_fixed_ring_gradient_and_objective(rider):
    """A fixed ring has the 40 excitation components, the same as the free ring's; the
    Objective's gradient is gradient()'s and counts as an evaluation.

    The two design spaces integrate different sensitivity systems (40 and 45), so their step
    sequences differ: at rtol 1e-5 their gradients were 6.6e-4 of the norm apart here and 2.2e-3
    with another CPU's libm paths; at 1e-7 3.8e-9 (tests/data/golden.json).  The bound, 1e-3 of
    the norm at 1e-7, is ten times the gradient's own error at 1e-6 against central differences
    (4e-4, test_gradient_matches_central_differences), which bounds both."""
    x = SPACE.circle_start()
    pc, gc = gradient(rider, RPM, x[:40], ring="circular", rtol=1e-7)
    pf, gf = gradient(rider, RPM, x, ring="free", rtol=1e-7)
    assert gc.shape == (40,) and gf.shape == (45,)
    assert pc == pytest.approx(pf, rel=golden.power_rel_tol(1e-8))
    np.testing.assert_allclose(gc, gf[:40], atol=1e-3 * np.linalg.norm(gf))
    # the Objective calls gradient() with the same settings: one machine, equal bits
    obj = Objective(rider, RPM, DesignSpace("circular"), rtol=1e-7, atol=1e-7)
    v, g = obj.value_and_grad(x[:40])
    assert obj.nfev == 1 and obj.ngrad == 1 and obj.best[0] == v
    np.testing.assert_array_equal(g, gc)


def test_gradient_arguments(rider):
    x = SPACE.circle_start()
    with pytest.raises(ValueError):
        gradient(rider, RPM, x[:44])
    with pytest.raises(ValueError):
        gradient(rider, RPM, x, threads=3)
    with pytest.raises(TypeError):
        gradient("rider", RPM, x)
    with pytest.raises(ValueError):
        _core.simulate_grad(rider.core, (1, 1, 1, 1, 0), SPACE.exc_vector(x), RPM, threads=0)


@pytest.mark.parametrize("method", ["LD_SLSQP", "LD_MMA", "LD_LBFGS"])
def test_gradient_methods_improve_and_count(rider, method):
    """A few evaluations raise the power and are counted: those for which NLopt asks for the
    gradient in ngrad (SLSQP's line search asks for values only).  At the optimizers' own
    tolerance, GRADIENT_RTOL: at 1e-4 the energy residual of the points these runs visit
    scatters from 1e-4 to 1.4e-3 of the crank work, by the adjoint, the forward sensitivities
    and plain simulations alike, about ENERGY_RESIDUAL_MAX = 1e-3, so whether a point is refused
    (nfail) depends on the step sequence; at 1e-6 it stays below 2.2e-5."""
    x0 = SPACE.circle_start()[:40]
    r = optimize(rider, RPM, ring="circular", method=method, max_evals=4, progress=False)
    p0 = Objective(rider, RPM, DesignSpace("circular"), rtol=GRADIENT_RTOL,
                   atol=GRADIENT_RTOL)(x0)
    assert r.nfev <= 4 and 1 <= r.ngrad <= r.nfev and r.nfail == 0
    assert r.mean_crank_power > p0 + 1.0
    assert math.isfinite(r.grad_cost) and r.grad_cost > 1.0
    assert r.sim_equivalents > r.nfev
    assert r.trace.shape == (r.nfev, 4) and np.all(np.diff(r.trace[:, 3]) >= 0)


def test_multistart_is_seeded_and_shares_the_budget(rider):
    """At GRADIENT_RTOL, as the optimizers run by default (a start point refused for its energy
    residual at rtol 1e-4 would fail the message check: test_gradient_methods_improve_and_count
    gives the residuals)."""
    kw = dict(ring="circular", method="multistart:LD_SLSQP", max_evals=6, progress=False,
              ms_options={"starts": 3, "spread": 0.05}, seed=3)
    a = optimize(rider, RPM, **kw)
    b = optimize(rider, RPM, **kw)
    assert a.nfev <= 6 and a.message.count("start") == 1 and "x 3 starts" in a.message
    np.testing.assert_array_equal(a.x, b.x)
    assert a.mean_crank_power == b.mean_crank_power
    with pytest.raises(ValueError):
        optimize(rider, RPM, ring="circular", method="multistart:LN_BOBYQA", max_evals=2)
    with pytest.raises(ValueError):
        optimize(rider, RPM, ring="circular", method="multistart:LD_SLSQP", max_evals=2,
                 ms_options={"starts": 2, "width": 1})


def test_annealing_then_gradient_pipeline(rider):
    """The gradient stage re-evaluates its start at its own tolerance (GRADIENT_RTOL) and its
    best (an evaluation with or without the gradient) becomes the result."""
    r = optimize(rider, RPM, ring="circular", method="pipeline:sa+LD_SLSQP", max_evals=14,
                 progress=False, seed=1)
    assert r.nfev <= 14 and r.ngrad >= 1
    assert r.message.startswith("sa: ") and "; LD_SLSQP: " in r.message
    v, _ = gradient(rider, RPM, r.x, ring="circular")  # at GRADIENT_RTOL
    plain = grad_path_objective(rider, DesignSpace("circular"), GRADIENT_RTOL)(r.x)
    assert r.objective_power in (pytest.approx(v, rel=1e-12), pytest.approx(plain, rel=1e-12))
    # the reported power is the best point re-simulated ten times tighter
    assert r.mean_crank_power == pytest.approx(plain, rel=2e-4)


def test_gradient_runs_refuse_checkpoints(rider, tmp_path):
    for method in ("LD_SLSQP", "multistart:LD_MMA", "pipeline:sa+LD_SLSQP"):
        with pytest.raises(ValueError, match="gradients"):
            optimize(rider, RPM, ring="circular", method=method, max_evals=4,
                     checkpoint=tmp_path / "run.ckpt", progress=False)
    assert not (tmp_path / "run.ckpt").exists()
