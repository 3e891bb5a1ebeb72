"""Optimizers apart from the physics (known optima), and optimize() on the model (small budgets)."""

import numpy as np
import pytest

import chainopt
from chainopt.anneal import anneal
from chainopt.design import DesignSpace
from chainopt.optimize import NLOPT_GLOBAL, NLOPT_LOCAL, Objective, _nlopt_run


def quad(X):
    X = np.atleast_2d(X)
    return -np.sum((X - 0.3) ** 2, axis=1)


def rastrigin(X):
    """Maximum 0 at the origin; local maxima on the integer lattice."""
    X = np.atleast_2d(X)
    return -(10 * X.shape[1] + np.sum(X ** 2 - 10 * np.cos(2 * np.pi * X), axis=1))


class FakeObjective(Objective):
    """The optimizers' view of an Objective (counters, budget stages, Ctrl-C flag) on a plain
    function."""

    def __init__(self, f):
        self.f, self.nfev, self.best = f, 0, (-np.inf, None)
        self.limit, self.interrupt = None, False

    def __call__(self, x):
        v = float(self.f(np.asarray(x)[None, :])[0])
        self.nfev += 1
        if v > self.best[0]:
            self.best = (v, np.array(x, float))
        return v


def test_sa_finds_the_maximum_of_a_quadratic():
    r = anneal(quad, np.zeros(4), -np.ones(4), np.ones(4), seed=1, max_evals=40000, T0=0.1)
    np.testing.assert_allclose(r.x, 0.3, atol=2e-3)
    assert r.f > -1e-5


def test_sa_escapes_local_maxima_of_rastrigin():
    """From (3, 3) the nearest local maxima are far below the global one at the origin."""
    r = anneal(rastrigin, np.full((1, 2), 3.0), -np.full(2, 5.12), np.full(2, 5.12), seed=4,
               max_evals=30000, T0=20.0, rt=0.85, eps=1e-6)
    np.testing.assert_allclose(r.x, 0.0, atol=0.05)
    assert r.f > -0.5


def test_sa_is_reproducible_by_seed_and_respects_bounds():
    lo, hi = -np.ones(3), np.ones(3)
    seen = []

    def f(X):
        seen.append(np.array(X))
        return quad(X)

    a = anneal(f, np.zeros(3), lo, hi, seed=7, max_evals=2000, chains=3)
    b = anneal(quad, np.zeros(3), lo, hi, seed=7, max_evals=2000, chains=3)
    np.testing.assert_array_equal(a.x, b.x)
    assert a.nfev == b.nfev and a.f == b.f
    allx = np.concatenate(seen)
    assert np.all(allx >= lo) and np.all(allx <= hi)
    c = anneal(quad, np.zeros(3), lo, hi, seed=8, max_evals=2000, chains=3)
    assert not np.array_equal(a.x, c.x)


def test_sa_terminates_by_the_neps_criterion_on_a_flat_function():
    r = anneal(lambda X: np.zeros(len(np.atleast_2d(X))), np.zeros(2), -np.ones(2),
               np.ones(2), seed=0, max_evals=10 ** 6, T0=1.0, neps=4, eps=1e-6)
    assert r.converged and r.temperatures == 4
    assert r.nfev == 1 + 4 * 5 * 20 * 2  # x0, then temperatures x NT x NS x n (T0 given)


def test_sa_never_accepts_failed_points_and_stops_on_ctrl_c():
    calls = {"n": 0}

    def f(X):
        calls["n"] += 1
        if calls["n"] > 50:
            raise KeyboardInterrupt
        v = quad(X)
        v[np.atleast_2d(X)[:, 0] > 0.5] = np.nan  # "failed simulations"
        return v

    r = anneal(f, np.zeros(2), -np.ones(2), np.ones(2), seed=0, max_evals=10000, T0=1.0)
    assert r.interrupted and np.isfinite(r.f) and r.x[0] <= 0.5


@pytest.mark.parametrize("alg", NLOPT_LOCAL + NLOPT_GLOBAL)
def test_nlopt_algorithms_on_a_quadratic(alg):
    obj = FakeObjective(quad)
    lo, hi = -np.ones(3), np.ones(3)
    hist = []
    budget = 400 if alg.startswith("LN") else 6000
    _nlopt_run(alg, obj, np.zeros(3), lo, hi, budget, 1, hist)
    assert obj.nfev <= budget + 1
    tol = 2e-2 if alg in ("GN_ESCH", "GN_ISRES") else 5e-3
    np.testing.assert_allclose(obj.best[1], 0.3, atol=tol)


def test_design_space_layout_and_round_trip():
    free = DesignSpace("free")
    assert free.n == 45 and free.names[40:] == ("ring.a", "ring.b", "ring.n1", "ring.n2",
                                                 "ring.phi_deg")
    assert DesignSpace("circular").n == 40
    exc = chainopt.Excitation.default()
    ring = chainopt.Chainring.ellipse(1.29, 91.8)
    x = free.encode(exc, ring)
    e2, r2 = free.decode(x)
    np.testing.assert_allclose(e2.vector, exc.vector, atol=1e-12)
    assert r2.ratio == pytest.approx(1.29, rel=1e-9)
    assert r2.orientation_deg == pytest.approx(91.8, abs=1e-6)
    # the circle is inside the search space
    c = free.circle_start()
    assert free.decode(c)[1].is_circular
    with pytest.raises(ValueError, match=r"x\[44\] \(ring.phi_deg\) = 200"):
        free.check(np.r_[c[:44], 200.0])


@pytest.fixture(scope="module")
def rider():
    return chainopt.Rider.default()


def test_optimize_is_reproducible_and_thread_independent(rider):
    kw = dict(method="sa", seed=5, max_evals=24, progress=False)
    a = chainopt.optimize(rider, 90, ring="free", threads=1, **kw)
    b = chainopt.optimize(rider, 90, ring="free", threads=2, **kw)
    np.testing.assert_array_equal(a.x, b.x)
    assert a.mean_crank_power == b.mean_crank_power
    assert a.nfev == b.nfev and a.nfev <= 24 + 2
    # the objective's value is what a direct simulation of the decoded design gives at the
    # optimizer's tolerance; the reported power is its re-simulation at 1e-6
    res = chainopt.simulate(rider, a.ring, a.excitation, cadence_rpm=90, rtol=1e-5, atol=1e-5,
                            record=False)
    assert res.mean_crank_power == pytest.approx(a.objective_power, rel=1e-9)
    tight = chainopt.simulate(rider, a.ring, a.excitation, cadence_rpm=90, rtol=1e-6,
                              atol=1e-6, record=False)
    assert tight.mean_crank_power == pytest.approx(a.mean_crank_power, rel=1e-9)
    assert a.mean_crank_power == pytest.approx(a.objective_power, rel=1e-3)


def test_optimize_improves_on_the_start_and_reports(rider):
    start = chainopt.simulate(rider, chainopt.Chainring.circular(), cadence_rpm=90, rtol=1e-5,
                              atol=1e-5, record=False).mean_crank_power
    r = chainopt.optimize(rider, 90, ring="circular", method="LN_BOBYQA", max_evals=30,
                          progress=False)
    assert r.ring.is_circular and r.objective_power >= start
    assert r.history.shape[1] == 2 and np.all(np.diff(r.history[:, 1]) >= 0)
    assert r.nfail == 0 and isinstance(r.message, str)


def test_optimize_rejects_bad_arguments(rider):
    with pytest.raises(ValueError, match=r"method must be one of"):
        chainopt.optimize(rider, 90, method="LN_FOO")
    with pytest.raises(ValueError, match=r"ring must be one of 'free', 'ellipse', 'circular'"):
        chainopt.optimize(rider, 90, ring="oval")
    with pytest.raises(ValueError, match=r"cadence_rpm must be > 0"):
        chainopt.optimize(rider, -5)
    with pytest.raises(ValueError, match=r"x0 must have shape \(45,\)"):
        chainopt.optimize(rider, 90, x0=np.zeros(3))


def test_time_constant_sensitivity_and_robustness_run(rider):
    from chainopt import study

    rows = study.time_constant_sensitivity(rider, 90, factors=(0.5, 1.5), max_evals=6,
                                           method="sa", progress=False)
    assert [r["factor"] for r in rows] == [0.5, 1.5]
    assert rows[0]["tau_act_s"] == pytest.approx(0.005) and rows[1]["tau_deact_s"] == \
        pytest.approx(0.03)
    rob = study.robustness(rider, 90, seeds=(0, 1), max_evals=6, method="sa", progress=False)
    assert rob["optimal_W"]["min"] <= rob["optimal_W"]["max"] and len(rob["runs"]) == 2


@pytest.mark.slow
def test_an_oval_ring_slowing_the_downstroke_beats_the_circle_at_90rpm(rider):
    """The paper's direction of effect with a small budget (about a minute on two cores): the
    free-ring arm beats the circular arm and its ring is oval with the slow crank in the
    downstroke (major axis 45-135 deg counterclockwise from the crank arm)."""
    from chainopt import study

    st = study.optimal_ring(rider, 90, method="sa", max_evals=400, seed=0, progress=False)
    assert st.free.mean_crank_power > st.circular.mean_crank_power
    assert st.free.ring.ratio > 1.05
    assert 45 < st.free.ring.orientation_deg < 135


def test_convergence_note_flags_a_free_arm_below_the_circular_one():
    """The circle is inside the free-ring space: a free arm below the circular arm means the
    budget was too small, and the report says so (nothing when it is not below)."""
    from types import SimpleNamespace

    from chainopt.study import RingStudy, convergence_note

    circ = SimpleNamespace(mean_crank_power=700.0, nfev=400)
    assert convergence_note(RingStudy(90.0, circ, SimpleNamespace(mean_crank_power=700.0,
                                                                   nfev=400))) == ""
    note = convergence_note(RingStudy(90.0, circ, SimpleNamespace(mean_crank_power=672.0,
                                                                   nfev=400)))
    assert "4.00 % below the circular one" in note and "400 evaluations" in note
