"""General (Fourier support-function) rings, the ring library chainopt.rings, and the crank motion
and simulation they drive, including the left crank on a ring that is not centrally symmetric."""

import math

import numpy as np
import pytest

import chainopt
from chainopt import Chainring, _core, paper_optimum, rings

import golden

P42 = 42 * 0.0127  # perimeter of a 42-tooth ring [m]
R42 = P42 / (2 * math.pi)  # its perimeter-equivalent radius [m]
LIB = rings.library()


def arc_length(ring, n=1 << 14):
    """Independent perimeter [m]: the trapezoidal rule on |dp/dt| over one period of the curve
    parameter (spectrally accurate for the smooth periodic speed of an ellipse or a Fourier
    ring)."""
    t = 2 * np.pi * np.arange(n) / n
    _, dp = _core.ring_points(ring.params, t)
    return float(np.hypot(dp[:, 0], dp[:, 1]).mean() * 2 * np.pi)


# ------------------------------------------------------------------------- representation
def test_superellipse_rings_are_unchanged_by_the_general_kind():
    ring = paper_optimum(90)
    assert ring.kind == "superellipse" and ring.support == () and ring.harmonics == 0
    assert ring.params == (ring.a, ring.b, ring.n1, ring.n2, ring.phi)
    assert ring.normalize is True and ring.note == ""
    assert Chainring(1.29, 1.0, phi=math.radians(91.8), name=ring.name) == ring


def test_eccentric_circle_support_function_is_exact():
    e, direction = 0.02, 57.0
    ring = Chainring.eccentric(e, direction)
    assert ring.kind == "fourier" and ring.harmonics == 1
    assert not ring.is_circular and not ring.centrally_symmetric
    th = np.linspace(0, 2 * np.pi, 1001)
    # a circle of centre c, radius R has the support function R + c . u (derived)
    np.testing.assert_allclose(ring.radius(th), R42 + e * np.cos(th - math.radians(direction)),
                               rtol=0, atol=1e-17)
    # the outline is the circle of radius R about the offset centre
    c = e * np.array([math.cos(math.radians(direction)), math.sin(math.radians(direction))])
    np.testing.assert_allclose(np.hypot(*(ring.outline(500) - c).T), R42, rtol=1e-15)
    assert ring.perimeter == pytest.approx(P42, rel=1e-15)
    assert ring.ratio == pytest.approx(1.0, abs=1e-14)  # widths are all 2R
    assert ring.r_max == pytest.approx(R42 + e, rel=1e-14)
    assert ring.r_min == pytest.approx(R42 - e, rel=1e-14)
    assert ring.orientation_deg == pytest.approx(direction, abs=1e-9)  # in [0, 360)
    assert Chainring.eccentric(0.02, 237.0).orientation_deg == pytest.approx(237.0, abs=1e-9)


def test_fourier_ellipse_matches_the_superellipse_kind():
    """An ellipse's support function converges geometrically: its 64-harmonic series gives the
    same crank kinematics as eq. (2) to rounding."""
    for rpm, ori in ((60, 84.9), (90, 91.8), (120, 91.9)):
        se = paper_optimum(rpm)
        fo = se.to_fourier()
        assert fo.kind == "fourier" and fo.centrally_symmetric
        assert fo.perimeter == pytest.approx(P42, rel=1e-14)
        assert fo.ratio == pytest.approx(se.ratio, rel=1e-13)
        assert fo.orientation_deg == pytest.approx(ori, abs=1e-8)
        a, b = se.crank_kinematics(rpm, n=1000), fo.crank_kinematics(rpm, n=1000)
        np.testing.assert_allclose(b.omega, a.omega, rtol=1e-13)
        np.testing.assert_allclose(b.alpha, a.alpha, rtol=0, atol=1e-11 * np.abs(a.alpha).max())
        np.testing.assert_allclose(b.time, a.time, rtol=0, atol=1e-15)
        # the curve itself: the support points lie on the ellipse
        p = fo.outline(400)
        c, s = math.cos(se.phi), math.sin(se.phi)
        x, y = p[:, 0] * c + p[:, 1] * s, -p[:, 0] * s + p[:, 1] * c
        np.testing.assert_allclose((x / se.a) ** 2 + (y / se.b) ** 2, 1.0, rtol=1e-13)


def test_from_support_and_normalization():
    ring = Chainring.from_support([1.0, 0.0, 0.1], [0.0, 0.02], phi_deg=30.0)
    assert ring.perimeter == pytest.approx(P42, rel=1e-15)
    assert ring.support[0] == pytest.approx(R42, rel=1e-15)
    assert ring.support_cos[2] / ring.support_cos[0] == pytest.approx(0.1, rel=1e-15)
    assert ring.centrally_symmetric  # only even harmonics
    # normalize=False keeps the size (metres); teeth is then nominal
    raw = Chainring.from_support([0.09, 0.0, 0.005], normalize=False)
    assert raw.perimeter == pytest.approx(2 * math.pi * 0.09, rel=1e-15)
    # rotation: the with_ copy turns the whole ring
    assert ring.with_(phi=0.0).orientation_deg == pytest.approx(
        (ring.orientation_deg - 30.0) % 180.0, abs=1e-8)
    assert hash(ring) == hash(Chainring.from_support([1.0, 0.0, 0.1], [0.0, 0.02],
                                                     phi_deg=30.0))


@pytest.mark.parametrize("cos,sin,pattern", [
    ([1.0, 0.0, 0.0, 1 / 6.0], [], r"not convex: radius of curvature h \+ h'' = -\d"),
    ([1.0, 0.0, 0.3], [0.0, 0.15], r"not convex.*where the outward normal points \d+\.\d+ deg"),
    ([1.0, 1.1], [0.0], r"crank centre is not inside the ring.*180\.000 deg"),
    ([-1.0], [], r"a_0 .* must be > 0"),
])
def test_convexity_and_containment_are_checked(cos, sin, pattern):
    with pytest.raises(ValueError, match=pattern):
        Chainring.from_support(cos, sin)


def test_convexity_failure_names_the_direction():
    # h = 1 + 0.2 cos 2q: rho = 1 - 0.6 cos 2q > 0; adding 0.1 cos 4q gives rho = 1 - 0.6 cos 2q
    # - 1.5 cos 4q, negative first at q = 0 (and 180 deg)
    with pytest.raises(ValueError, match=r"points (0\.000|180\.000) deg"):
        Chainring.from_support([1.0, 0.0, 0.2, 0.0, 0.1])
    h, _, rho, psi = _core.ring_fourier_min({"cos": [1.0, 0.0, 0.2], "sin": [0.0, 0.0]})
    assert rho == pytest.approx(1 - 0.6, abs=1e-15) and h == pytest.approx(0.8, abs=1e-15)
    assert math.degrees(psi) % 180 == pytest.approx(0.0, abs=1e-9)


def test_paper_mode_is_rejected_for_general_rings():
    ring = Chainring.eccentric(0.01, 90.0)
    msg = r"mode 'paper' .* defined only for superellipse rings"
    for call in (lambda: ring.radius(0.0, "paper"), lambda: ring.describe("paper"),
                 lambda: ring.crank_kinematics(90, mode="paper"),
                 lambda: ring.crank_time(1.0, 90, "paper"),
                 lambda: ring.crank_motion(0.1, 90, "paper"),
                 lambda: chainopt.simulate(chainopt.Rider.default(), ring, mode="paper")):
        with pytest.raises(ValueError, match=msg):
            call()
    with pytest.raises(ValueError, match=r"paper-mode radius is defined only for the superellipse"):
        _core.crank_info(ring.params, 90.0, mode="paper")


# ------------------------------------------------------------------------- user rings
def test_user_ring_from_points_round_trip():
    ell = Chainring.ellipse(1.29, 91.8)
    pts = ell.outline(360)
    for ring in (Chainring.from_points(pts),
                 Chainring.from_points(pts[::-1] * 1e3, unit="mm"),  # order does not matter
                 Chainring.from_points(np.c_[np.degrees(np.arctan2(pts[:, 1], pts[:, 0])),
                                             1e3 * np.hypot(pts[:, 0], pts[:, 1])],
                                       polar=True, unit="mm")):
        assert ring.kind == "fourier"
        assert ring.perimeter == pytest.approx(P42, rel=1e-12)
        assert ring.ratio == pytest.approx(1.29, rel=1e-7)
        assert ring.orientation_deg % 180 == pytest.approx(91.8, abs=1e-5)
        th = np.linspace(0, 2 * np.pi, 997)
        np.testing.assert_allclose(ring.radius(th), ell.radius(th), rtol=0, atol=2e-9)
    # the size as given (teeth=None): the perimeter of the sampled ellipse
    raw = Chainring.from_points(pts, teeth=None)
    assert raw.normalize is False and raw.teeth == 42
    assert raw.perimeter == pytest.approx(P42, rel=1e-8)
    # shifted centre and rotated crank arm give the same ring
    rot = math.radians(30.0)
    m = np.array([[math.cos(rot), -math.sin(rot)], [math.sin(rot), math.cos(rot)]])
    moved = pts @ m.T + [0.01, -0.02]
    ring = Chainring.from_points(moved, center=(0.01, -0.02), crank_arm_deg=30.0)
    assert ring.orientation_deg % 180 == pytest.approx(91.8, abs=1e-5)


def test_user_ring_from_file(tmp_path):
    ring = rings.get("osymetric")
    p = ring.outline(720) * 1e3
    f = tmp_path / "my_ring.txt"
    np.savetxt(f, p, header="x_mm y_mm of an O.symetric-like ring", fmt="%.9f")
    user = Chainring.from_file(f)
    assert user.name == "my_ring.txt"
    assert user.perimeter == pytest.approx(P42, rel=1e-12)
    assert user.ratio == pytest.approx(ring.ratio, rel=1e-5)
    assert user.orientation_deg == pytest.approx(ring.orientation_deg, abs=1e-2)


def test_concave_points_are_rejected_or_hulled():
    ang = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    # three lobes with dents between them: the polar curvature r^2 + 2 r'^2 - r r'' < 0 at
    # cos 3 theta = -1 for an amplitude above 1/10
    r = 0.085 * (1 + 0.15 * np.cos(3 * ang))
    pts = np.c_[r * np.cos(ang), r * np.sin(ang)]
    with pytest.raises(ValueError, match=r"not convex near polar angle (60|180|300)\.\d\d deg"):
        Chainring.from_points(pts)
    hulled = Chainring.from_points(pts, hull=True, taper=True)
    assert hulled.perimeter == pytest.approx(P42, rel=1e-12)
    assert _core.ring_fourier_min(hulled.params)[2] >= 0
    with pytest.raises(ValueError, match=r"gap of"):
        Chainring.from_points(pts[:90])  # the points do not go round the axle


# ------------------------------------------------------------------------- the library
def test_library_entries_and_lookup():
    assert list(LIB)[:4] == ["circular-42", "rn08-60", "rn08-90", "rn08-120"]
    assert {f"q-ring-ocp{k}" for k in range(1, 6)} <= set(LIB)
    for key in ("rotor-qxl", "absoluteblack-oval", "osymetric", "biopace",
                "martin2002-offset", "wrong-way-ellipse"):
        assert key in LIB
    assert rings.get("Q-RING-OCP3") is LIB["q-ring-ocp3"]
    assert rings.get("O.symetric (Harmonic)") is LIB["osymetric"]
    with pytest.raises(KeyError, match="no ring 'nope'"):
        rings.get("nope")


@pytest.mark.parametrize("key", list(LIB))
def test_library_ring_perimeter_descriptors_and_description(key):
    ring, spec = LIB[key], rings.specs()[key]
    assert ring.perimeter == pytest.approx(P42, rel=1e-9)
    # independent: the arc length of the pitch curve itself
    assert arc_length(ring) == pytest.approx(P42, rel=1e-9)
    assert ring.ratio == pytest.approx(spec.ratio, rel=1e-9)
    if spec.orientation_deg is None:
        assert ring.is_circular and math.isnan(ring.orientation_deg)
    else:
        assert ring.orientation_deg == pytest.approx(spec.orientation_deg, abs=1e-6)
    d = ring.description
    assert "Source:" in d and "Confidence:" in d and spec.confidence in d
    if spec.orientation_deg is not None:
        assert "ovality" in d and "Rotor's orientation" in d


@pytest.mark.parametrize("key", list(LIB))
def test_library_ring_period_is_60_over_rpm(key):
    ring = LIB[key]
    for rpm in (60.0, 90.0, 120.0):
        t = ring.crank_time(np.array([2 * np.pi, 4 * np.pi]), rpm)
        np.testing.assert_allclose(t, [60 / rpm, 120 / rpm], rtol=1e-13)
        th, _, _ = ring.crank_motion(np.array([60 / rpm]), rpm)
        assert th[0] == pytest.approx(2 * np.pi, rel=1e-12)


def test_q_ring_positions_and_assumed_angles():
    ori = [LIB[f"q-ring-ocp{k}"].orientation_deg for k in range(1, 6)]
    np.testing.assert_allclose(np.diff(ori), rings.Q_RING_STEP_DEG, atol=1e-9)
    assert ori[2] == pytest.approx(rings.Q_RING_OCP3_DEG, abs=1e-9)
    assert 108.0 <= ori[2] <= 110.0  # literature notes: OCP3 ~108-110 deg
    assert rings.q_ring(5, step_deg=2.0).orientation_deg == pytest.approx(113.0, abs=1e-9)
    assert LIB["q-ring-ocp3"].ovality == pytest.approx(0.10, rel=1e-9)


def test_martin_offset_ring_extension_fraction():
    """Derived: the half-revolution from crank angle 0 to 180 deg takes
    int_0^pi h / int_0^2pi h = 1/2 + e sin(90 deg) / (pi R) of the period; e = 0.08 pi R gives
    the 58 % of Martin et al. (2002)."""
    ring = LIB["martin2002-offset"]
    e = ring.support[1]
    assert e / R42 == pytest.approx(0.08 * math.pi, rel=1e-12)
    assert e * 1e3 == pytest.approx(21.336, abs=1e-3)
    for rpm in (60.0, 90.0, 120.0):
        T = 60 / rpm
        t = ring.crank_time(np.array([np.pi, 2 * np.pi]), rpm)
        # to the crank table's interpolation error (512 Hermite nodes)
        assert t[0] / T == pytest.approx(0.58, rel=1e-10)   # right leg: extension 58 %
        assert (t[1] - t[0]) / T == pytest.approx(0.42, rel=1e-10)  # left leg's: 42 %
    assert ring.speed_ratio == pytest.approx((1 + 0.08 * math.pi) / (1 - 0.08 * math.pi),
                                             rel=1e-12)


def test_biopace_axes_are_not_perpendicular_and_osymetric_is_not_an_ellipse():
    bio = LIB["biopace"]
    d = bio.describe()
    assert math.degrees(d["theta_rmax"]) % 180 == pytest.approx(10.0, abs=1e-6)
    assert math.degrees(d["theta_rmin"]) % 180 == pytest.approx(75.0, abs=1e-6)
    assert bio.centrally_symmetric
    osy = LIB["osymetric"]
    ell = Chainring.ellipse(1.215, 78.0)
    th = np.linspace(0, 2 * np.pi, 3601)
    assert np.abs(osy.radius(th) - ell.radius(th)).max() > 1e-3  # millimetres from an ellipse
    # convex, with the small end arcs as the tightest curvature (~0.3 of the minor semi-axis)
    h_min, _, rho_min, psi = _core.ring_fourier_min(osy.params)
    assert rho_min == pytest.approx(0.30 * osy.r_min, rel=0.05)
    assert math.degrees(psi) % 180 == pytest.approx(78.0, abs=16.0)  # on an end arc


def test_table_lists_every_ring():
    rows = rings.table()
    assert [r["key"] for r in rows] == list(LIB)
    for r in rows:
        assert r["perimeter_mm"] == pytest.approx(533.4, rel=1e-9)


# ------------------------------------------------------------------------- simulation
@pytest.fixture(scope="module")
def rider():
    return chainopt.Rider.default()


def test_circular_and_paper_ring_power_unchanged(rider):
    """Mean crank power of the default excitation on the circle and the paper's 90-rpm ring
    against the references of tests/data/golden.json (rtol 1e-10), at rtol 1e-8 and at the
    default 1e-5, each within ten times the error measured for that setting (golden.py); the
    optimizer's batch path gives the same bits as simulate for the same ring on this machine."""
    from chainopt.design import DesignSpace
    from chainopt.optimize import Objective
    for name, ring in (("circular_90", Chainring.circular()), ("paper90_90", paper_optimum(90))):
        for tol in (1e-8, 1e-5):
            res = chainopt.simulate(rider, ring, cadence_rpm=90, rtol=tol, atol=tol,
                                    record=False)
            assert res.mean_crank_power == pytest.approx(golden.power(name),
                                                         rel=golden.power_rel_tol(tol)), tol
    # the optimizer's batch path: the design space's ring of a fixed ring is that ring, so
    # both paths do the same arithmetic (two runs on one machine: equal bits)
    ring = paper_optimum(90)
    space = DesignSpace(ring=ring)
    obj = Objective(rider, 90, space, rtol=1e-5, atol=1e-5, threads=1)
    direct = chainopt.simulate(rider, ring, cadence_rpm=90, rtol=1e-5, atol=1e-5, record=False)
    assert obj.batch(space.circle_start()[None, :])[0] == direct.mean_crank_power


def test_fourier_and_superellipse_ellipse_simulate_alike(rider):
    se = paper_optimum(90)
    kw = dict(cadence_rpm=90, rtol=1e-8, atol=1e-8, record=False)
    a = chainopt.simulate(rider, se, **kw).mean_crank_power
    b = chainopt.simulate(rider, se.to_fourier(), **kw).mean_crank_power
    assert b == pytest.approx(a, rel=2e-6)


def test_left_crank_on_an_asymmetric_ring(rider):
    """Both cranks are one rigid body: at every instant the left leg turns at the speed the ring
    sets for the right crank's angle theta, its own angle being theta + 180 deg.  Hand values for
    Martin's ring, h = R (1 + eps cos(theta - 90 deg)), eps = 0.08 pi, omega = omega_c R / h:
    right crank at 90 deg (its mid-downstroke) omega_c / (1 + eps) = 7.5318 rad/s, the left
    crank at its own 90 deg (right crank at 270 deg) omega_c / (1 - eps) = 12.5887 rad/s at
    90 rpm.  The left leg's excitation starts at its own top dead centre, 0.58 T after the
    right one's."""
    ring = LIB["martin2002-offset"]
    res = chainopt.simulate(rider, ring, cadence_rpm=90, rtol=1e-5, atol=1e-5,
                            samples_per_cycle=100)
    wc = 3 * math.pi
    eps = 0.08 * math.pi
    assert wc / (1 + eps) == pytest.approx(7.5318, abs=1e-4)
    assert wc / (1 - eps) == pytest.approx(12.5887, abs=1e-4)
    cyc = res.cycle()
    th = res.crank_angle[cyc] - res.crank_angle[cyc][0]
    w = res.crank_velocity[cyc]
    np.testing.assert_allclose(w, wc / (1 + eps * np.cos(th - math.pi / 2)), rtol=1e-9)
    right_mid = np.interp(math.pi / 2, th, w)
    left_mid = np.interp(3 * math.pi / 2, th, w)  # left crank at its own 90 deg
    assert right_mid == pytest.approx(wc / (1 + eps), rel=1e-4)
    assert left_mid == pytest.approx(wc / (1 - eps), rel=1e-4)
    # the left leg's recorded crank angle is the right one + 180 deg, at the same speed
    # (sample 58 of the analysed cycle is t = 0.58 T: the right crank at 180 deg, the left at TDC)
    k0 = cyc.start
    assert math.degrees(th[58]) == pytest.approx(180.0, abs=1e-6)
    u = res.excitation
    np.testing.assert_allclose(u[k0 + 58, 1], u[k0, 0], atol=1e-9)  # left at its TDC = right
    assert np.abs(u[k0 + 50, 1] - u[k0, 0]).max() > 0.1  # half a period is not its TDC here
    assert res.leg_mean_power[0] != pytest.approx(res.leg_mean_power[1], rel=0.05)


def test_optimizer_accepts_a_fixed_general_ring(rider):
    from chainopt.design import DesignSpace
    from chainopt.optimize import Objective
    ring = LIB["osymetric"]
    space = DesignSpace(ring=ring)
    assert space.n == 40 and space.fixed_ring() is ring
    x = space.circle_start()
    obj = Objective(rider, 90, space, rtol=1e-4, atol=1e-4, threads=2)
    p = obj.batch(np.vstack([x, x]))
    ref = chainopt.simulate(rider, ring, cadence_rpm=90, rtol=1e-4, atol=1e-4, record=False)
    # the batch path (two threads) and simulate do the same arithmetic on the same ring: two
    # runs on one machine, equal bits
    np.testing.assert_array_equal(p, ref.mean_crank_power)
    res = chainopt.optimize(rider, 90, ring=ring, method="LN_BOBYQA", max_evals=3, threads=1,
                            progress=False)
    assert res.ring is ring and res.nfev == 3 and res.nfail == 0
    with pytest.raises(ValueError, match="mode 'paper'"):
        chainopt.optimize(rider, 90, ring=ring, mode="paper", max_evals=1, progress=False)


def test_simulate_batch_takes_shared_and_per_point_general_rings(rider):
    exc = chainopt.Excitation.default().vector
    ecc = Chainring.eccentric(0.01, 90.0).params
    osy = LIB["osymetric"].params
    se = paper_optimum(90).params
    kw = dict(cycles=2, rtol=1e-4, atol=1e-4)
    shared, st = _core.simulate_batch(rider.core, ecc, np.array([exc, exc]), 90.0, **kw)
    assert list(st) == [0, 0] and shared[0] == shared[1]
    mixed, st = _core.simulate_batch(rider.core, [ecc, osy, se], np.array([exc] * 3), 90.0, **kw)
    assert list(st) == [0, 0, 0] and mixed[0] == shared[0]
    array, _ = _core.simulate_batch(rider.core, np.array([se]), np.array([exc]), 90.0, **kw)
    assert mixed[2] == array[0]
    objs = np.empty(1, dtype=object)  # as np.array([ring.params]) makes of one dict
    objs[0] = osy
    one, st = _core.simulate_batch(rider.core, objs, np.array([exc]), 90.0, **kw)
    assert st[0] == 0 and one[0] == mixed[1]
    assert _core.simulate_batch(rider.core, np.array([osy]), np.array([exc]), 90.0,
                                **kw)[0][0] == mixed[1]
    with pytest.raises(ValueError, match=r"rings\[1\]: .*not convex"):
        _core.simulate_batch(rider.core, [ecc, {"cos": [1, 0, 0, 1 / 6.0], "sin": [0, 0, 0]}],
                             np.array([exc] * 2), 90.0, **kw)
    with pytest.raises(ValueError, match=r"unknown key 'coef'"):
        _core.ring_check({"coef": [1.0]})
