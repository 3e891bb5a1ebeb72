"""Method "converge", its certificate, the ellipse variant, the ratio limit and the module split
(issue 15).  Small budgets and one-cycle simulations keep the file short."""

import ast
import json
import math
import os

import numpy as np
import pytest

import chainopt
from chainopt import study
from chainopt.design import N_EXC, DesignSpace
from chainopt.objective import Objective, projected_gradient

HERE = os.path.dirname(os.path.abspath(__file__))
PKG = os.path.join(os.path.dirname(HERE), "python", "chainopt")


@pytest.fixture(scope="module")
def rider():
    return chainopt.Rider.default()


# ------------------------------------------------------------------------------ module split
def test_old_import_paths_still_work():
    from chainopt import _nlopt, objective, report
    from chainopt.optimize import (DEFAULT_RTOL, FAILED, GRADIENT_RTOL, MULTISTART,  # noqa
                                   NLOPT_GLOBAL, NLOPT_GRADIENT, NLOPT_LOCAL, Objective as O2,
                                   OptResult, _nlopt_grad_run, _nlopt_run, gradient, optimize,
                                   sa_schedule, verify_power)
    assert O2 is objective.Objective and gradient is objective.gradient
    assert verify_power is objective.verify_power and _nlopt_run is _nlopt._nlopt_run
    assert _nlopt_grad_run is _nlopt._nlopt_grad_run
    from chainopt.study import REPRODUCE_BUDGET, optimal_ring, reproduce, write_report  # noqa
    assert reproduce is report.reproduce and write_report is report.write_report
    assert chainopt.optimize is optimize and chainopt.gradient is gradient


def _imports(path):
    tree = ast.parse(open(path, encoding="utf-8").read())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            mod = node.module or ""
            out.update(f"{mod}.{a.name}" if mod else a.name for a in node.names)
            out.add(mod)
    return out


def test_study_never_imports_report():
    names = _imports(os.path.join(PKG, "study.py"))
    assert not any("report" in n for n in names), names
    src = open(os.path.join(PKG, "study.py"), encoding="utf-8").read()
    assert "importlib" not in src and "__import__" not in src
    # computing modules do not import the report either
    for mod in ("optimize.py", "objective.py", "_nlopt.py", "design.py"):
        assert not any("report" in n for n in _imports(os.path.join(PKG, mod))), mod


# ------------------------------------------------------------------------------ certificate
def test_projected_gradient_zeroes_components_held_by_bounds():
    space = DesignSpace("ellipse")
    w = space.upper - space.lower
    x = 0.5 * (space.lower + space.upper)
    g = np.zeros(space.n)
    x[0], g[0] = space.lower[0], -3.0          # at the lower bound, pointing out: zeroed
    x[1], g[1] = space.upper[1], +2.0          # at the upper bound, pointing out: zeroed
    x[2], g[2] = space.lower[2], +1.5          # at the lower bound, pointing in: kept
    g[5] = 0.7                                 # interior: kept
    i_phi = space.names.index("ring.phi_deg")
    x[i_phi], g[i_phi] = space.upper[i_phi], 0.01  # at phi's upper bound, out: zeroed
    pg, active = projected_gradient(space, x, g, 200.0)
    expect = np.linalg.norm([1.5 * w[2], 0.7 * w[5]]) / 200.0
    assert pg == pytest.approx(expect, rel=1e-12)
    assert active == (f"{space.names[0]} lower", f"{space.names[1]} upper",
                      "ring.phi_deg upper")
    # nothing at a bound: the plain scaled norm
    pg2, act2 = projected_gradient(space, 0.5 * (space.lower + space.upper), g, -200.0)
    assert act2 == () and pg2 == pytest.approx(np.linalg.norm(g * w) / 200.0, rel=1e-12)


def _fd_case(rider):
    """A one-cycle circular-ring case with SAR.A and PSOAS.A put on bounds: (space, x, power,
    CVODES gradient at rtol 1e-9, objective at rtol 1e-10 for differences)."""
    space = DesignSpace("circular")
    x = space.circle_start()
    x[0] = space.lower[0]        # SAR.A = 0
    x[4] = space.upper[4]        # PSOAS.A = 1
    p, g = chainopt.gradient(rider, 90.0, x, rtol=1e-9, cycles=1, ring="circular")
    obj = Objective(rider, 90.0, space, rtol=1e-10, atol=1e-10, cycles=1, threads=2)
    return space, x, p, g, obj


def _fd(space, x, obj, idx, h=1e-4):
    """Central differences (one-sided at a bound) of the power, step h of each range."""
    w = space.upper - space.lower
    pts, steps = [], []
    for i in idx:
        xp, xm = x.copy(), x.copy()
        xp[i] = min(space.upper[i], x[i] + h * w[i])
        xm[i] = max(space.lower[i], x[i] - h * w[i])
        pts += [xp, xm]
        steps.append(xp[i] - xm[i])
    v = obj.batch(np.array(pts))
    return (v[0::2] - v[1::2]) / np.array(steps)


def test_certificate_bounds_against_finite_differences(rider):
    """The components the certificate zeroes are those whose finite-difference derivative
    also points out of the box; interior components agree with central differences."""
    space, x, p, g, obj = _fd_case(rider)
    pg, active = projected_gradient(space, x, g, p)
    held = [space.names.index(a.split()[0]) for a in active]
    assert {0, 4} <= set(held)
    w = space.upper - space.lower
    interior = [i for i in (1, 2, 6, 9, 13) if i not in held]
    gfd = _fd(space, x, obj, held + interior)
    for k, i in enumerate(held):  # one-sided differences: the sign decides
        assert np.sign(gfd[k]) == np.sign(g[i]) and \
            ((x[i] == space.lower[i] and g[i] < 0) or (x[i] == space.upper[i] and g[i] > 0))
    err = np.max(np.abs(gfd[len(held):] - g[interior]) * w[interior]) / np.linalg.norm(g * w)
    # measured: 2.1e-6 of the gradient's norm (rtol 1e-9 sensitivities, rtol 1e-10
    # differences, step 1e-4 of each range); tolerance 10 x larger and rounded up
    assert err <= 3e-5


@pytest.mark.slow
def test_certificate_against_finite_differences(rider):
    """The certificate's projected gradient from the CVODES gradient against the one from
    central differences of every component (about a minute)."""
    space, x, p, g, obj = _fd_case(rider)
    gfd = _fd(space, x, obj, range(space.n))
    pg, act = projected_gradient(space, x, g, p)
    pg_fd, act_fd = projected_gradient(space, x, gfd, p)
    assert act == act_fd
    # measured: |pg - pg_fd| / pg = 2.5e-6; tolerance 10 x larger and rounded up
    assert abs(pg - pg_fd) <= 3e-5 * pg


# ------------------------------------------------------------------------------ ellipse
def test_recenter_keeps_the_design_and_frees_periodic_bounds():
    """mu held at -0.25 (or 1.25) is the same burst as 0.75 (0.25): recentring wraps it into
    [0, 1) and scales (a, b) to geometric mean 1; the excitation the core sees is the same to
    the bit and the normalized ring to rounding."""
    from chainopt.optimize import _rescaled

    space = DesignSpace(ring="free")
    x = space.circle_start()
    x[1], x[5], x[9] = -0.25, 1.25, 1.1
    x[N_EXC:N_EXC + 5] = (1.6, 0.8, 1.5, 1.2, 100.0)
    xr = space.recenter(x)
    mu = xr[1:N_EXC:4]
    assert np.all((mu >= 0) & (mu < 1)) and xr[1] == 0.75 and xr[5] == 0.25
    assert np.array_equal(space.exc_vector(xr), space.exc_vector(x))
    assert math.sqrt(xr[N_EXC] * xr[N_EXC + 1]) == pytest.approx(1.0, rel=1e-14)
    np.testing.assert_allclose(space.ring_params(xr), space.ring_params(x), rtol=1e-13)
    # the gradient: dP/dmu unchanged, dP/da and dP/db scaled by s = sqrt(a b)
    g = np.arange(space.n, dtype=float) + 1.0

    class _O:
        pass
    o = _O()
    o.space = space
    xr2, g2 = _rescaled(o, x, 0.0, g)
    assert np.array_equal(xr2, xr)
    s_ = math.sqrt(1.6 * 0.8)
    np.testing.assert_allclose(g2[N_EXC:N_EXC + 2], g[N_EXC:N_EXC + 2] * s_, rtol=1e-15)
    assert np.array_equal(g2[:N_EXC], g[:N_EXC])


@pytest.mark.parametrize("kind,ring", [("ellipse", (1.3, 0.8, 20.0)),
                                       ("ellipse", (0.8, 1.3, 160.0)),
                                       ("free", (1.3, 0.8, 1.5, 0.7, 170.0))])
def test_recenter_turns_phi_away_from_its_periodic_bounds(rider, kind, ring):
    """phi outside [45, 135) deg is turned a quarter: (a, b, n1, n2, phi) -> (b, a, n2, n1,
    phi +- 90 deg) is the same ring (radius within 1e-15; measured 4e-17), so the power is the
    same and the adjoint gradient at the turned point is the mapped one, to the integration's
    noise between the two parametrizations: at rtol 1e-10 measured 4.4e-9 (power) and 9.5e-8
    of the gradient's norm (1e-4 at rtol 1e-6, 5e-6 at 1e-8: it falls with the tolerance);
    the bounds are ten times those."""
    from chainopt.objective import gradient
    from chainopt.optimize import _rescaled

    space = DesignSpace(kind)
    x = space.circle_start()
    x[N_EXC:] = ring
    xr = space.recenter(x)
    assert 45.0 <= xr[-1] < 135.0
    th = np.linspace(0, 2 * np.pi, 721)
    r0 = space.decode(x)[1].radius(th)
    r1 = space.decode(xr)[1].radius(th)
    assert np.abs(r1 - r0).max() < 1e-15 * r0.max()
    p0, g0 = gradient(rider, 90.0, x, ring=kind, cycles=4, rtol=1e-10)
    p1, g1 = gradient(rider, 90.0, xr, ring=kind, cycles=4, rtol=1e-10)
    assert p1 == pytest.approx(p0, rel=5e-8)

    class _O:
        pass
    o = _O()
    o.space = space
    xr2, g2 = _rescaled(o, x, p0, g0)
    assert np.array_equal(xr2, xr)
    assert np.abs(g2 - g1).max() <= 1e-6 * np.linalg.norm(g1)
    # inside [45, 135) nothing turns, nor does a ring that a quarter turn leaves as it is
    x[-1] = 100.0
    assert space.turn_ring(x)[1] is False
    c = space.circle_start()
    assert c[-1] < 45.0 and space.turn_ring(c)[1] is False
    assert np.array_equal(space.recenter(c), space.rescale_ring(c))


def test_ellipse_design_space_and_gradient(rider):
    el, free = DesignSpace("ellipse"), DesignSpace("free")
    assert el.n == N_EXC + 3 and el.names[N_EXC:] == ("ring.a", "ring.b", "ring.phi_deg")
    x = el.circle_start()
    x[N_EXC:] = [1.2, 0.9, 30.0]
    exc, ring = el.decode(x)
    assert ring.n1 == 1.0 and ring.n2 == 1.0
    assert ring.ratio == pytest.approx(1.2 / 0.9, rel=1e-9)
    xf = np.r_[x[:N_EXC], 1.2, 0.9, 1.0, 1.0, 30.0]
    pe, ge = chainopt.gradient(rider, 90, x, ring="ellipse", rtol=1e-6, cycles=1)
    pf, gf = chainopt.gradient(rider, 90, xf, ring="free", rtol=1e-6, cycles=1)
    assert ge.shape == (N_EXC + 3,) and pe == pf
    np.testing.assert_array_equal(ge, np.r_[gf[:N_EXC], gf[N_EXC], gf[N_EXC + 1],
                                            gf[N_EXC + 4]])


def test_converge_on_the_ellipse_lists_every_start(rider, tmp_path):
    cv = {"starts": 3, "round_evals": 3, "rtol": 1e-5, "max_starts": 3}
    kw = dict(ring="ellipse", method="converge", max_evals=27, cycles=1, threads=2,
              progress=False, cv_options=cv)
    r = chainopt.optimize(rider, 90, checkpoint=str(tmp_path / "c.ckpt"), **kw)
    assert len(r.x) == N_EXC + 3 and r.ring.n1 == 1.0 and r.ring.n2 == 1.0
    assert r.nfev <= 27 and len(r.starts) == 3
    assert len({e.seed for e in r.starts}) == 3
    assert r.mean_crank_power == max(e.mean_crank_power for e in r.starts)
    np.testing.assert_array_equal(r.x, r.starts[0].x)
    c = r.certificate
    assert c.starts == 3 and 1 <= c.starts_agreeing <= 3
    assert math.isfinite(c.projected_gradient) and c.rtol == 1e-5
    assert math.isfinite(r.ratio) and (math.isfinite(r.orientation_deg) or r.ring.is_circular)
    # the finished run is kept in its checkpoint with the certificate and the starts
    again = chainopt.optimize(rider, 90, checkpoint=str(tmp_path / "c.ckpt"), resume=True, **kw)
    assert again.certificate == r.certificate
    np.testing.assert_array_equal([e.mean_crank_power for e in again.starts],
                                  [e.mean_crank_power for e in r.starts])  # NaN: a failed start
    # ... and in the study's JSON
    back = study._opt_from_json(json.loads(json.dumps(study._opt_to_json(r))))
    assert back.certificate == r.certificate and len(back.starts) == 3
    assert back.space.ring == "ellipse"


def test_converge_adds_starts_until_enough_agree(rider):
    """Fewer than cv_options["agree"] starts within AGREE_TOL of the best: further starts
    follow, up to max_starts; enough agreeing: none."""
    from chainopt.optimize import AGREE_TOL

    # a budget the first two starts do not spend (each stops after two restarts of 2
    # evaluations that gain less than 1e-2), so that the further ones get theirs
    kw = dict(ring="circular", method="converge", max_evals=400, cycles=1, threads=2,
              progress=False)
    base = {"round_evals": 2, "rtol": 1e-5, "global": "perturb", "starts": 2, "max_starts": 4,
            "gain_tol": 1e-2}
    one = chainopt.optimize(rider, 90, cv_options={**base, "agree": 1}, **kw)
    assert len(one.starts) == 2 and one.certificate.starts == 2
    # agreement of all four can only be known once the fourth has run
    four = chainopt.optimize(rider, 90, cv_options={**base, "agree": 4}, **kw)
    assert len(four.starts) == 4 and four.certificate.starts == 4
    assert len({e.seed for e in four.starts}) == 4
    # the first two starts are those of the run that stopped at two
    assert ({e.seed for e in one.starts} == {0, 1}
            and sorted(e.mean_crank_power for e in one.starts if math.isfinite(
                e.mean_crank_power)) == sorted(e.mean_crank_power for e in four.starts
                                               if e.seed in (0, 1) and math.isfinite(
                                                   e.mean_crank_power)))
    best = four.mean_crank_power
    assert four.certificate.starts_agreeing == sum(
        1 for e in four.starts if e.mean_crank_power >= best - AGREE_TOL * abs(best))
    with pytest.raises(ValueError, match="agree"):
        chainopt.optimize(rider, 90, cv_options={"agree": 0}, **kw)


def test_converge_resumes_after_its_finished_starts(rider, tmp_path):
    """A run killed after two of its three starts continues with the third and ends where an
    uninterrupted run ends."""
    cv = {"starts": 3, "round_evals": 2, "rtol": 1e-5, "global": "perturb"}
    kw = dict(ring="circular", method="converge", max_evals=12, cycles=1, threads=2,
              progress=False, cv_options=cv)
    full = chainopt.optimize(rider, 90, **kw)
    path = str(tmp_path / "k.ckpt")
    import sys

    from chainopt import _checkpoint as ck

    O = sys.modules["chainopt.optimize"]

    real = O._converge_local
    calls = []

    def killed_in_third(obj, *a, **k):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(obj, *a, **k)

    O._converge_local = killed_in_third
    try:
        with pytest.raises(KeyboardInterrupt):
            chainopt.optimize(rider, 90, checkpoint=path, **kw)
    finally:
        O._converge_local = real
    with open(path, encoding="utf-8") as fh:
        (entry,) = [ck.decode(e["state"]) for e in json.load(fh)["entries"].values()]
    assert len(entry["converge"]["starts"]) == 2
    resumed = chainopt.optimize(rider, 90, checkpoint=path, resume=True, **kw)
    assert resumed.mean_crank_power == full.mean_crank_power and resumed.nfev == full.nfev
    np.testing.assert_array_equal(resumed.x, full.x)


# ------------------------------------------------------------------------------ ratio limit
def test_annealing_rejects_rings_beyond_max_ratio(rider):
    space = DesignSpace("free")
    obj = Objective(rider, 90, space, cycles=1, max_ratio=1.2)
    x = space.circle_start()
    bad = x.copy()
    bad[N_EXC:N_EXC + 2] = [1.5, 1.0]          # ratio 1.5
    p = obj.batch(np.array([x, bad]))
    assert np.isfinite(p[0]) and np.isnan(p[1]) and obj.nfail == 1
    r = chainopt.optimize(rider, 90, ring="free", method="sa", max_ratio=1.2, max_evals=40,
                          cycles=1, threads=2, progress=False)
    assert r.ring.ratio <= 1.2 * (1 + 1e-6) and r.max_ratio == 1.2


def test_gradient_stage_meets_max_ratio(rider):
    """SLSQP with the ratio as an inequality constraint, from an ellipse of ratio 1.049 whose
    power rises with the ratio (from 1.04 the same run without a limit within reach ends at
    1.048): the result is within the limit (NLopt's constraint tolerance 1e-9 and the
    feasibility slack RATIO_TOL = 1e-6, relative) and has moved towards it."""
    space = DesignSpace("ellipse")
    x0 = space.circle_start()
    x0[N_EXC:] = [1.049, 1.0, 90.0]
    p, g = chainopt.gradient(rider, 90, x0, ring="ellipse", rtol=1e-5, cycles=1)
    r = chainopt.optimize(rider, 90, ring="ellipse", method="LD_SLSQP", max_ratio=1.05,
                          x0=x0, max_evals=8, rtol=1e-5, cycles=1, threads=2, progress=False)
    assert 1.049 < r.ring.ratio <= 1.05 * (1 + 1e-6)
    assert r.objective_power >= p - 1e-9 * abs(p)


def test_max_ratio_arguments(rider):
    with pytest.raises(ValueError, match="max_ratio must be >= 1"):
        chainopt.optimize(rider, 90, max_ratio=0.5, max_evals=1)
    with pytest.raises(ValueError, match="max_ratio limits an optimized ring"):
        chainopt.optimize(rider, 90, ring="circular", max_ratio=1.3, max_evals=1)
    with pytest.raises(ValueError, match="unknown cv_options"):
        chainopt.optimize(rider, 90, cv_options={"bogus": 1}, max_evals=1)
    x0 = DesignSpace("free").circle_start()
    x0[N_EXC:N_EXC + 2] = [1.6, 1.0]
    with pytest.raises(ValueError, match="beyond max_ratio"):
        chainopt.optimize(rider, 90, x0=x0, max_ratio=1.3, max_evals=1)


def test_default_method_is_converge():
    import inspect

    from chainopt.optimize import CONVERGE, DEFAULT_METHOD, METHODS

    assert DEFAULT_METHOD == "converge" and "sa" in METHODS and "converge" in METHODS
    assert inspect.signature(chainopt.optimize).parameters["method"].default == "converge"
    assert inspect.signature(study.optimal_ring).parameters["method"].default == "converge"
    assert study.REPRODUCE_METHOD == "converge" and CONVERGE["starts"] >= 3


def test_certifying_line_search_stays_within_the_ratio_limit(rider, monkeypatch):
    """On the ratio limit the line search steps along it: every step is evaluated (none is
    beyond the limit), and each one's ring is within it."""
    from chainopt.optimize import LINE_STEPS, _line_probe

    space = DesignSpace(ring="ellipse")
    x = space.circle_start()
    x[N_EXC:] = (1.2, 1.0, 95.0)  # an ellipse of ratio 1.2, on the limit
    obj = Objective(rider, 90, space, rtol=1e-5, atol=1e-5, cycles=1, max_ratio=1.2)
    v, g = obj.value_and_grad(x)
    assert space.ring_ratio(x) == pytest.approx(1.2, rel=1e-9)
    seen = []
    call = Objective.__call__

    def spy(self, xx):
        seen.append(np.array(xx))
        return call(self, xx)

    monkeypatch.setattr(Objective, "__call__", spy)
    best, xb = _line_probe(obj, x, v, g)
    assert len(seen) == len(LINE_STEPS)
    assert xb is not None and math.isfinite(best)
    for xx in seen:
        assert space.ring_ratio(xx) <= 1.2 * (1 + 1e-6)
        assert not np.array_equal(xx, x)


# ------------------------------------------------------------------------------ anchors
def test_start_anchor_goes_round_then_follows_the_best():
    from chainopt.optimize import Certificate, StartEnd, _start_anchor

    def end(p, a):
        return StartEnd(np.zeros(3), p, Certificate(), 0, 1, "", a)

    # the first K starts go round the anchors in turn ...
    assert [_start_anchor(k, [], 3, 6) for k in range(6)] == [0, 1, 2, 0, 1, 2]
    # ... a further one goes around the best start's anchor (failed starts do not count)
    ends = [end(900.0, 0), end(950.0, 1), end(math.nan, 2), end(940.0, 2)]
    assert _start_anchor(6, ends, 3, 6) == 1
    assert _start_anchor(6, [end(math.nan, 2)], 3, 6) == 0
    # one anchor: every start around it, as before anchors existed
    one = [end(900.0, 0), end(950.0, 0)]
    assert {_start_anchor(k, one, 1, 6) for k in range(12)} == {0}


def test_converge_starts_at_each_anchor(rider):
    """x0 with one row per anchor: start k < anchors begins at anchor k (a start that cannot
    move ends there), the further ones around them; every start says its anchor."""
    space = DesignSpace("ellipse")
    a0, a1 = space.circle_start(), space.effort_start()
    cv = {"starts": 3, "max_starts": 3, "round_evals": 2, "rtol": 1e-5}
    r = chainopt.optimize(rider, 90, ring="ellipse", x0=np.array([a0, a1]), max_evals=9,
                          cycles=1, threads=2, progress=False, cv_options=cv)
    by_seed = {e.seed: e for e in r.starts}
    assert sorted(by_seed) == [0, 1, 2]
    assert [by_seed[k].anchor for k in range(3)] == [0, 1, 0]
    # a fixed count of revolutions asked for: the starts are judged on that path
    assert all(e.mean_crank_power == e.path_power for e in r.starts
               if math.isfinite(e.mean_crank_power))
    # the anchors are checked row by row
    bad = a1.copy()
    bad[0] = space.upper[0] + 1.0
    with pytest.raises(ValueError, match=r"x0\[1\]"):
        chainopt.optimize(rider, 90, ring="ellipse", x0=np.array([a0, bad]), max_evals=3,
                          cycles=1, progress=False, cv_options=cv)
    far = a0.copy()
    far[N_EXC:] = (1.5, 1.0, 95.0)
    with pytest.raises(ValueError, match=r"x0\[1\]'s ring has ratio"):
        chainopt.optimize(rider, 90, ring="ellipse", x0=np.array([a0, far]), max_evals=3,
                          cycles=1, progress=False, cv_options=cv, max_ratio=1.2)


def test_periodic_power_is_both_legs_over_ten_revolutions(rider):
    """The independent check of method "converge" is simulate's power with both legs, 10
    revolutions, rtol 1e-7 (same integration: equal to rounding; the drift limit it adds
    changes no step)."""
    from chainopt.objective import PERIODIC_CYCLES, PERIODIC_RTOL, periodic_power

    space = DesignSpace("ellipse")
    x = space.effort_start()
    x[N_EXC:] = (1.3, 1.0, 100.0)
    obj = Objective(rider, 90, space)
    exc, ring = space.decode(x)
    ref = chainopt.simulate(rider, ring, exc, 90, cycles=PERIODIC_CYCLES, legs="both",
                            rtol=PERIODIC_RTOL, atol=PERIODIC_RTOL, record=False)
    assert periodic_power(obj, x) == pytest.approx(ref.mean_crank_power, rel=1e-12)


def test_periodic_check_fails_a_leg_that_leaves_its_orbit():
    """The periodic check holds both legs to the drift limit: on a design whose right leg
    settles and whose left leg leaves the orbit (tests/data: its foot drifting 0.12, 0.22, 1.57
    deg over revolutions 8, 10, 14), the check fails, while simulate's 10 revolutions without
    the limit still give a power."""
    from chainopt.model_study import alternative_rider
    from chainopt.objective import DRIFT_MAX, PERIODIC_CYCLES, PERIODIC_RTOL, periodic_power

    with open(os.path.join(HERE, "data", "davy_ellipse_left_leg_drifts.json")) as f:
        case = json.load(f)
    r = alternative_rider(case["alternative"])
    space = DesignSpace(case["ring"])
    x = np.array(case["x"])
    exc, ring = space.decode(x)
    res = chainopt.simulate(r, ring, exc, case["cadence_rpm"], cycles=PERIODIC_CYCLES,
                            legs="both", rtol=PERIODIC_RTOL, atol=PERIODIC_RTOL, record=False)
    right, left = res.stats["drift_deg"]
    assert abs(right) < math.degrees(DRIFT_MAX) < abs(left)
    assert math.isnan(periodic_power(Objective(r, case["cadence_rpm"], space), x))


def _gradient_settling_after(monkeypatch, revolutions):
    """Make the objective's gradients fail on the drift limit on paths shorter than
    ``revolutions`` (as a slowly settling motion does); returns the list of the revolutions
    of every gradient evaluation."""
    import sys

    from chainopt.errors import IntegrationError
    from chainopt.objective import NONPERIODIC

    Ob = sys.modules["chainopt.objective"]
    real, seen = Ob._gradient, []

    def fake(*a, cycles, **k):
        seen.append(cycles)
        if cycles != "steady" and cycles < revolutions:
            raise IntegrationError("right leg: the motion is not periodic: the foot angle "
                                   "changed", status=NONPERIODIC)
        return real(*a, cycles=cycles, **k)

    monkeypatch.setattr(Ob, "_gradient", fake)
    return seen


def test_gradient_stage_lengthens_its_path_for_a_slowly_settling_motion(rider, monkeypatch):
    """Where the gradient stage's gradient fails on the drift limit, the stage doubles its
    revolutions (4 -> 8 at 90 rpm) and goes on there; without ``lengthen``, or beyond
    GRADIENT_LENGTHEN_MAX times the count, the start point fails."""
    import sys

    O = sys.modules["chainopt.optimize"]
    seen = _gradient_settling_after(monkeypatch, 8)
    space = DesignSpace("circular")
    x0 = space.effort_start()
    cv = dict(O.CONVERGE, round_evals=2)
    obj = Objective(rider, 90, space, rtol=1e-5, atol=1e-5)
    assert O._use_gradient_path(obj) and obj.cycles == 4
    out = O._converge_local(obj, x0, 8, cv, [], lengthen=True)
    assert out is not None and math.isfinite(out[1])
    assert seen[:2] == [4, 8] and set(seen[1:]) == {8} and obj.cycles == 8 and obj.one_leg
    obj.set_path(4, one_leg=True)
    assert O._converge_local(obj, x0, 8, cv, [], lengthen=False) is None
    seen.clear()
    _gradient_settling_after(monkeypatch, 10 ** 6)
    obj.set_path(4, one_leg=True)
    assert O._converge_local(obj, x0, 8, cv, [], lengthen=True) is None
    assert obj.cycles == O.GRADIENT_LENGTHEN_MAX * O.gradient_cycles(90)


def test_converge_starts_again_on_the_gradient_stages_own_path(rider, monkeypatch):
    """Each start of method "converge" begins on gradient_cycles' revolutions, whatever the
    start before lengthened its path to, and the default path is back after the run."""
    seen = _gradient_settling_after(monkeypatch, 8)
    cv = {"starts": 2, "max_starts": 2, "round_evals": 2, "rtol": 1e-5}
    r = chainopt.optimize(rider, 90, ring="circular", max_evals=8, threads=2, progress=False,
                          cv_options=cv)
    assert all(math.isfinite(e.mean_crank_power) for e in r.starts)
    assert seen.count(4) == 2 and 8 in seen  # once per start, then lengthened


def test_converge_judges_starts_by_the_periodic_power(rider, monkeypatch):
    """On the default path a start's power is its periodic power, the gradient path's kept
    beside it; a start whose two differ by more than AGREE_TOL says it settles slowly."""
    import sys

    O = sys.modules["chainopt.optimize"]
    real = O.periodic_power
    calls = []

    def low(obj, x, *a, **k):
        calls.append(1)
        return real(obj, x, *a, **k) * (0.99 if len(calls) == 1 else 1.0)

    monkeypatch.setattr(O, "periodic_power", low)
    cv = {"starts": 2, "max_starts": 2, "round_evals": 2, "rtol": 1e-5}
    r = chainopt.optimize(rider, 90, ring="circular", max_evals=6, threads=2, progress=False,
                          cv_options=cv)
    assert len(calls) == sum(1 for e in r.starts if math.isfinite(e.path_power))
    first = next(e for e in r.starts if e.seed == 0)
    assert math.isfinite(first.path_power)
    assert first.mean_crank_power == pytest.approx(0.99 * real(
        Objective(rider, 90, DesignSpace("circular")), first.x), rel=1e-12)
    assert "settles slowly" in first.message
    assert r.mean_crank_power == max(e.mean_crank_power for e in r.starts)


def test_converge_drops_a_start_whose_periodic_check_fails(rider, monkeypatch):
    """A start whose end and start point both fail the periodic check (both legs from the
    rider's start) is no result: its power is nan, its gradient-path power kept, and the best
    start is another one."""
    import sys

    O = sys.modules["chainopt.optimize"]
    real = O.periodic_power
    calls = []

    def fail_first_two(obj, x, *a, **k):
        calls.append(1)
        return math.nan if len(calls) <= 2 else real(obj, x, *a, **k)

    monkeypatch.setattr(O, "periodic_power", fail_first_two)
    cv = {"starts": 2, "max_starts": 2, "round_evals": 2, "rtol": 1e-5}
    r = chainopt.optimize(rider, 90, ring="circular", max_evals=6, threads=2, progress=False,
                          cv_options=cv)
    first = next(e for e in r.starts if e.seed == 0)
    assert math.isnan(first.mean_crank_power)
    assert math.isfinite(first.path_power)
    assert "periodic check failed" in first.message and "not used" in first.message
    assert "start point kept" not in first.message
    other = next(e for e in r.starts if e.seed != 0)
    assert math.isfinite(other.mean_crank_power)
    assert r.mean_crank_power == other.mean_crank_power
    assert r.starts[0] is other


def _first_start_of_short_run(rider, x0):
    """The first start (seed 0, from x0) of a 2-start, 6-evaluation run of method "converge"
    on the 90-rpm circle."""
    cv = {"starts": 2, "max_starts": 2, "round_evals": 2, "rtol": 1e-5}
    r = chainopt.optimize(rider, 90, ring="circular", max_evals=6, threads=2, progress=False,
                          cv_options=cv, x0=x0)
    return next(e for e in r.starts if e.seed == 0)


def test_converge_keeps_the_start_point_where_only_the_end_fails_the_check(rider, monkeypatch):
    """Where the end of a start fails the periodic check but its start point passes, and no
    point between them passes, the start point stands for the start (its periodic power, not
    converged): a start never ranks below the design it began at."""
    import sys

    O = sys.modules["chainopt.optimize"]
    real = O.periodic_power
    calls = []

    def fail_first(obj, x, *a, **k):
        # the end (the first call) and the edge search's points (after the start point's)
        calls.append(np.array(x, float))
        return real(obj, x, *a, **k) if len(calls) == 2 else math.nan

    monkeypatch.setattr(O, "periodic_power", fail_first)
    x0 = DesignSpace("circular").effort_start()
    first = _first_start_of_short_run(rider, x0)
    assert np.array_equal(first.x, x0)  # the first start begins at its anchor
    assert np.array_equal(calls[1], x0)
    assert first.mean_crank_power == real(Objective(rider, 90, DesignSpace("circular")), x0)
    assert not first.certificate.converged
    assert "periodic check failed" in first.message and "start point kept" in first.message
    assert math.isnan(first.path_power)
    assert len(calls) >= 2 + O.EDGE_BISECTIONS


def test_converge_does_not_rank_an_end_the_default_path_cannot_simulate(rider, monkeypatch):
    """An end that passes the periodic check but that simulate()'s default path does not
    simulate takes no part in the ranking: its message says so, and its start point (or the
    edge search's point) stands for the start."""
    import sys

    O = sys.modules["chainopt.optimize"]
    real = O._resimulate
    ends = []

    def default_fails_at_first_end(obj, x, rtol, path, what):
        if what == "the default path" and (not ends or np.array_equal(ends[0], x)):
            ends[:1] = [np.array(x, float)]
            return math.nan
        return real(obj, x, rtol, path, what)

    monkeypatch.setattr(O, "_resimulate", default_fails_at_first_end)
    first = _first_start_of_short_run(rider, DesignSpace("circular").effort_start())
    assert "the default path does not simulate it: not used" in first.message
    assert not np.array_equal(first.x, ends[0])
    assert math.isfinite(first.mean_crank_power) and math.isnan(first.path_power)
    assert not first.certificate.converged


def test_edge_search_finds_where_the_periodic_check_starts_to_fail(monkeypatch):
    """The edge search keeps the best passing point of its bisection: along a segment whose
    power rises linearly and whose points fail the periodic check beyond 0.7 of the way (or
    the default path beyond 0.4), it ends within 2^-EDGE_BISECTIONS below 0.7 (0.4) at that
    point's power; where everything beyond the start fails, nothing is kept."""
    import sys

    O = sys.modules["chainopt.optimize"]
    xa, xb = np.zeros(3), np.ones(3)

    class Obj:
        def feasible(self, x):
            return True

    def fake(obj, x, *a, **k):
        t = float(x[0])
        return 100.0 + 10.0 * t if t < 0.7 else math.nan

    monkeypatch.setattr(O, "periodic_power", fake)
    monkeypatch.setattr(O, "_resimulate", lambda obj, x, *a: 1.0)
    x, p, t = O._edge_search(Obj(), xa, 100.0, xb)
    assert 0.7 - 2.0 ** -O.EDGE_BISECTIONS <= t < 0.7
    assert np.allclose(x, t * xb)
    assert p == pytest.approx(100.0 + 10.0 * t, rel=1e-15)
    # a point must also simulate on the default path: where that fails beyond 0.4, the edge
    # is found there
    monkeypatch.setattr(O, "_resimulate",
                        lambda obj, x, *a: 1.0 if x[0] < 0.4 else math.nan)
    x, p, t = O._edge_search(Obj(), xa, 100.0, xb)
    assert 0.4 - 2.0 ** -O.EDGE_BISECTIONS <= t < 0.4
    monkeypatch.setattr(O, "periodic_power", lambda obj, x, *a, **k: math.nan)
    x, p, t = O._edge_search(Obj(), xa, 100.0, xb)
    assert x is None and math.isnan(p)


def test_converge_keeps_the_edge_point_between_start_and_failed_end(rider, monkeypatch):
    """Where the end of a start fails the periodic check, its start point passes and points
    between pass, the best of them (the edge search) stands for the start, with its periodic
    power and the message saying how far along it lies."""
    import sys

    O = sys.modules["chainopt.optimize"]
    real = O.periodic_power
    calls = []

    def fail_end(obj, x, *a, **k):
        calls.append(np.array(x, float))
        return math.nan if len(calls) == 1 else real(obj, x, *a, **k)

    monkeypatch.setattr(O, "periodic_power", fail_end)
    cv = {"starts": 2, "max_starts": 2, "round_evals": 2, "rtol": 1e-5}
    space = DesignSpace("circular")
    x0 = space.effort_start()
    r = chainopt.optimize(rider, 90, ring="circular", max_evals=6, threads=2, progress=False,
                          cv_options=cv, x0=x0)
    first = next(e for e in r.starts if e.seed == 0)
    p0 = real(Objective(rider, 90, space), x0)
    # the gradient stage climbed from x0 to the end: the points between gain over x0
    assert "the default path pass" in first.message and "start point kept" not in first.message
    assert any(np.array_equal(first.x, c) for c in calls[2:2 + O.EDGE_BISECTIONS])
    assert first.mean_crank_power == real(Objective(rider, 90, space), first.x)
    assert first.mean_crank_power > p0
    assert not first.certificate.converged
    assert math.isnan(first.path_power)


def _spy_on_x0(monkeypatch) -> dict:
    """{ring kind: the x0 that optimal_ring passed to optimize}, filled as it runs."""
    seen = {}
    real = study.optimize

    def spy(rider_, cad, ring="free", **kw):
        seen[ring] = kw.get("x0")
        return real(rider_, cad, ring=ring, **kw)

    monkeypatch.setattr(study, "optimize", spy)
    return seen


def test_optimal_ring_anchors_its_ring_arms(rider, monkeypatch):
    """optimal_ring (method "converge"): the circle from full effort; the ellipse from the
    circular optimum's excitation and from full effort; the free ring also from the ellipse
    optimum (RING_ANCHORS)."""
    seen = _spy_on_x0(monkeypatch)
    cv = {"starts": 1, "max_starts": 1, "round_evals": 2, "rtol": 1e-5}
    st = study.optimal_ring(rider, 90, max_evals=3, ellipse=True, cycles=1, threads=2,
                            progress=False, cv_options=cv)
    assert seen["circular"] is None
    for ring in ("ellipse", "free"):
        assert len(seen[ring]) == len(study.RING_ANCHORS[ring])
        space = DesignSpace(ring)
        np.testing.assert_array_equal(seen[ring][0], space.encode(st.circular.excitation))
        np.testing.assert_array_equal(seen[ring][1], space.effort_start())
    np.testing.assert_array_equal(seen["free"][2], DesignSpace("free").encode(
        st.ellipse.excitation, st.ellipse.ring))
    # every anchor gets a start, however few starts are asked for
    assert sorted(e.anchor for e in st.free.starts) == [0, 1, 2]
    # the report's start tables name them
    from chainopt.report import _study_certificates

    md = "\n".join(_study_certificates(st))
    for name in ("full effort", "circular optimum", "ellipse optimum"):
        assert f"| {name} |" in md
    assert "perturbed" not in md  # one start per anchor: none perturbed


def test_optimal_ring_warm_from_adds_an_anchor_per_arm(rider, monkeypatch):
    """warm_from (a continuation from another cadence's study): each arm gets that study's
    optimum of the same arm as one more anchor, last."""
    cv = {"starts": 1, "max_starts": 1, "round_evals": 2, "rtol": 1e-5}
    kw = dict(max_evals=3, ellipse=True, cycles=1, threads=2, progress=False, cv_options=cv)
    prev = study.optimal_ring(rider, 90, **kw)
    seen = _spy_on_x0(monkeypatch)
    st = study.optimal_ring(rider, 100, warm_from=prev, **kw)
    np.testing.assert_array_equal(seen["circular"][-1],
                                  DesignSpace("circular").encode(prev.circular.excitation))
    for ring in ("ellipse", "free"):
        o = getattr(prev, ring)
        assert len(seen[ring]) == len(study.RING_ANCHORS[ring]) + 1
        np.testing.assert_array_equal(seen[ring][-1],
                                      DesignSpace(ring).encode(o.excitation, o.ring))
        names = study.anchor_names(ring)
        assert names[len(seen[ring]) - 1] == study.WARM_ANCHOR
    assert study.anchor_names("free", ellipse=False) == (
        "circular optimum", "full effort", study.WARM_ANCHOR)
    assert max(e.anchor for e in st.circular.starts) == 1
    with pytest.raises(TypeError, match="warm_from"):
        study.optimal_ring(rider, 90, warm_from="x", **kw)
    with pytest.raises(ValueError, match="warm_from"):
        study.optimal_ring(rider, 90, warm_from=prev, method="sa", max_evals=3)


def test_reproduce_continues_outward_from_the_middle_cadence():
    from chainopt.model_study import continuation_order as _continuation

    assert _continuation([60.0, 90.0, 120.0]) == {90.0: None, 120.0: 90.0, 60.0: 90.0}
    assert _continuation([120.0, 60.0, 75.0, 90.0]) == {75.0: None, 90.0: 75.0, 120.0: 90.0,
                                                       60.0: 75.0}
    assert _continuation([90.0]) == {90.0: None}
