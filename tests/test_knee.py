"""The least knee flexion and the knee-limited optimization (chainopt.knee)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

import chainopt
from chainopt import knee as K
from chainopt.design import DesignSpace
from chainopt.excitation import Excitation


@pytest.fixture(scope="module")
def rider():
    return chainopt.Rider.default()


ELLIPSE = DesignSpace("ellipse")


def _x():
    return ELLIPSE.encode(Excitation.default(), chainopt.Chainring.ellipse(1.2, 90.0))


def test_least_flexion_is_the_recorded_minimum_refined(rider):
    """The least knee flexion of a design is the least of simulate()'s recorded knee flexions
    (the negative of gait2392's knee_angle) over every revolution of the same path, refined by
    the parabola through the least sample and its neighbours: never above that sample, and
    below it by no more than the curvature allows over one sample interval."""
    x = _x()
    exc, ring = ELLIPSE.decode(x)
    res = chainopt.simulate(rider, ring, exc, 90.0, cycles=4, legs="auto",
                            samples_per_cycle=K.SAMPLES, rtol=K.KNEE_RTOL, atol=K.KNEE_RTOL)
    knee = -res.joint_angles_deg[:, 0, 1]
    assert len(knee) == 4 * K.SAMPLES + 1
    k = K.least_knee_flexion(rider, 90.0, ELLIPSE, x, cycles=4)
    i = int(np.argmin(knee))
    assert k <= knee[i]
    # |K''| h^2 / 8 bounds the refinement (derived), h one sample interval
    curv = abs(knee[i - 1] - 2 * knee[i] + knee[i + 1])
    assert knee[i] - k <= curv / 8 + 1e-12
    # a design that does not simulate has none
    assert math.isnan(K.least_knee_flexion(rider, 400.0, ELLIPSE, x, cycles=4))


def test_gradient_of_the_least_flexion_matches_directional_differences(rider):
    """The forward-difference gradient in the unit box, against central differences of the
    least flexion along random directions (tolerance: forward against central differences at
    rtol 1e-8, step 1e-4, measured 0.2-2.5 % of the derivative on this design; 25 % here, and
    a wrong column, index or scaling is off by its whole size)."""
    x = _x()
    lo, w = ELLIPSE.lower, ELLIPSE.upper - ELLIPSE.lower
    k0, g = K.least_knee_flexion_grad(rider, 90.0, ELLIPSE, x, cycles=4, rtol=1e-8)
    assert k0 == K.least_knee_flexion(rider, 90.0, ELLIPSE, x, cycles=4, rtol=1e-8)
    z = (x - lo) / w
    rng = np.random.default_rng(1)
    for _ in range(2):
        d = rng.normal(size=ELLIPSE.n)
        d /= np.linalg.norm(d)
        t = 1e-3
        kp = K.least_knee_flexion(rider, 90.0, ELLIPSE, lo + (z + t * d) * w, cycles=4,
                                  rtol=1e-8)
        km = K.least_knee_flexion(rider, 90.0, ELLIPSE, lo + (z - t * d) * w, cycles=4,
                                  rtol=1e-8)
        central = (kp - km) / (2 * t)
        assert abs(g @ d - central) <= 0.25 * abs(central)


def test_tangential_gradient_removes_the_limit_normal_only_where_it_holds():
    """On the limit, with the power rising where the flexion falls, the projected gradient is
    the power's gradient less its component along the limit's normal (KKT, one active
    constraint); off the limit, or where the power rises with the flexion, it is the whole
    gradient; all relative to the power and in the unit box, as projected_gradient."""
    space = DesignSpace("circular")
    x = 0.5 * (space.lower + space.upper)  # no bound holds
    w = space.upper - space.lower
    rng = np.random.default_rng(3)
    n = rng.normal(size=space.n)
    t = rng.normal(size=space.n)
    t -= (t @ n) / (n @ n) * n
    power = 900.0
    gz = -3.0 * n + t  # the relative gradient in the unit box
    g = gz * power / w
    pg, active = K.tangential_gradient(space, x, g, power, n, active=True)
    assert pg == pytest.approx(np.linalg.norm(t), rel=1e-12)
    assert active == ["knee flexion limit"]
    assert K.tangential_gradient(space, x, g, power, n, active=False)[0] == \
        pytest.approx(np.linalg.norm(gz), rel=1e-12)
    up = (3.0 * n + t) * power / w  # the power rises with the flexion: the limit holds nothing
    assert K.tangential_gradient(space, x, up, power, n, active=True) == \
        (pytest.approx(np.linalg.norm(3.0 * n + t), rel=1e-12), [])


def test_knee_constrained_keeps_the_limit_on_a_tiny_budget(rider):
    """From a design with the limit just below its least flexion, every start's end keeps the
    limit, is judged by its periodic power, and the result carries the method's certificate
    (its starts counted) and names the limit."""
    space = DesignSpace("circular")
    x0 = space.encode(Excitation.default())
    k0 = K.least_knee_flexion(rider, 90.0, space, x0, cycles=4)
    lim = round(k0 - 0.5, 1)
    r = K.knee_constrained(rider, 90.0, "circular", x0, min_deg=lim, starts=2,
                           max_evals_per_start=3, threads=2)
    assert r.method == "converge+knee" and r.certificate.starts == 2
    assert len(r.starts) == 2
    for e in r.starts:
        assert f"knee flexion >= {lim:g} deg" in e.message
        if math.isfinite(e.mean_crank_power):
            assert K.least_knee_flexion(rider, 90.0, space, e.x, cycles=4) >= \
                lim - K.FEASIBLE_TOL
    assert r.mean_crank_power == r.starts[0].mean_crank_power


def _record(power=990.0, certified=False):
    from chainopt.optimize import Certificate

    c = Certificate(converged=certified, starts_agreeing=3 if certified else 1, starts=12)
    return {"alternative": "saddle+2cm", "cadence_rpm": 90.0, "ring": "circular",
            "mean_crank_power_W": power, "certificate": c.as_dict(),
            "certificate_text": c.summary(), "starts": [{"message": "LD_SLSQP: ..."}],
            "result": {"x": list(DesignSpace("circular").encode(Excitation.default()))}}


def test_the_study_runs_the_knee_stage_where_the_straight_knee_holds_an_uncertified_run(
        monkeypatch):
    """model_study's knee stage: due where a run is not certified and its best design's least
    flexion is below KNEE_MIN_DEG; the limited result is kept where it is certified (the
    record says so), else the first result stands; a certified run, one above the limit and
    one that has the stage are returned as they are."""
    from chainopt import model_study as M
    from chainopt.optimize import Certificate

    flex, calls = [3.6], []
    monkeypatch.setattr(K, "least_knee_flexion", lambda *a, **k: flex[0])

    def fake(rider, cad, ring, x, **kw):
        calls.append(kw)
        ok = kw.get("_certified", certify[0])
        c = Certificate(converged=ok, starts_agreeing=3 if ok else 1, starts=3)
        return SimpleNamespace(mean_crank_power=991.9, certificate=c,
                               starts=[SimpleNamespace(message="converged")])

    certify = [True]
    monkeypatch.setattr(K, "knee_constrained", fake)
    task = {"seed": 0, "threads": 1, "cv_options": {"starts": 3}}
    out = M._knee_stage(_record(), None, task, lambda r5: {"from": r5})
    assert out["knee"]["kept"] == "knee" and out["from"].mean_crank_power == 991.9
    assert out["knee"]["min_deg"] == K.KNEE_MIN_DEG and out["knee"]["from_knee_deg"] == 3.6
    kw = calls[0]
    assert kw["min_deg"] == K.KNEE_MIN_DEG and kw["starts"] == M.KNEE_STARTS
    assert kw["spread"] == M.FINE_BASIN_SPREAD and kw["max_evals_per_start"] == M.KNEE_EVALS
    assert kw["max_starts"] == M.KNEE_MAX_STARTS
    certify[0] = False
    rec = _record()
    out = M._knee_stage(rec, None, task, lambda r5: {"from": r5})
    assert out["knee"]["kept"] == "first" and out["mean_crank_power_W"] == 990.0
    assert "knee" not in rec  # the saved record itself is not changed
    n = len(calls)
    assert M._knee_stage(out, None, task, lambda r5: {}) is out  # has the stage
    certified = _record(certified=True)
    certified["starts"] = [{"message": "LD_SLSQP: converged"}]
    assert M._knee_stage(certified, None, task, lambda r5: {}) is certified
    flex[0] = K.KNEE_MIN_DEG + 0.1
    rec = _record()
    assert M._knee_stage(rec, None, task, lambda r5: {}) is rec
    assert len(calls) == n


def test_a_start_below_the_limit_is_moved_onto_it(rider):
    """_restore: Newton steps on the least flexion bring a start below the limit to its
    feasible side; a feasible start is left where it is."""
    space = DesignSpace("circular")
    x0 = space.encode(Excitation.default())
    k0 = K.least_knee_flexion(rider, 90.0, space, x0, cycles=4)
    x1, steps = K._restore(rider, 90.0, space, x0, 4, k0 + 0.3, None)
    k1 = K.least_knee_flexion(rider, 90.0, space, x1, cycles=4)
    assert 1 <= steps <= K.RESTORE_STEPS and k1 >= k0 + 0.3
    x2, steps2 = K._restore(rider, 90.0, space, x0, 4, k0 - 0.3, None)
    # (the unit box's round trip only)
    assert steps2 == 0 and np.allclose(x2, x0, rtol=0.0, atol=1e-13)
