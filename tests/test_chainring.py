"""Chainring geometry (Rankin & Neptune 2008, eq. 2) and crank kinematics (eq. 3): facts."""

import math

import mpmath
import numpy as np
import pytest

import chainopt
from chainopt import Chainring, paper_optimum

P42 = 42 * 0.0127  # perimeter of a 42-tooth ring on a 1/2-inch chain [m]


def random_rings(n, seed=1):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        out.append(Chainring.superellipse(rng.uniform(0.7, 1.5), rng.uniform(0.7, 1.5),
                                          rng.uniform(0.3, 2.0), rng.uniform(0.3, 2.0),
                                          rng.uniform(-180, 180)))
    return out


def mp_perimeter(a, b, n1, n2):
    """Independent perimeter: mpmath's tanh-sinh quadrature at 30 digits of one quadrant of the
    arc-length integrand of eq. (2), times four."""
    mpmath.mp.dps = 30
    a, b, n1, n2 = map(mpmath.mpf, (a, b, n1, n2))

    def speed(t):
        c, s = mpmath.cos(t), mpmath.sin(t)
        return mpmath.sqrt((a * n1 * c ** (n1 - 1) * s) ** 2 + (b * n2 * s ** (n2 - 1) * c) ** 2)

    return float(4 * mpmath.quad(speed, [0, mpmath.pi / 4, mpmath.pi / 2]))


# ------------------------------------------------------------------------------- shape
def test_circle_gives_constant_crank_speed_equal_to_the_cadence():
    ring = Chainring.circular()
    for rpm in (60, 90, 120):
        ck = ring.crank_kinematics(rpm, n=720)
        # a circle's effective radius is constant to rounding: omega is exactly omega_c
        np.testing.assert_allclose(ck.omega, rpm * 2 * np.pi / 60, rtol=1e-14)
        np.testing.assert_allclose(ck.alpha, 0.0, atol=1e-9)
        np.testing.assert_allclose(ck.time, ck.theta / ck.omega_c, rtol=1e-13, atol=1e-15)
    assert ring.ratio == pytest.approx(1.0, abs=1e-14)
    assert math.isnan(ring.orientation_deg)


@pytest.mark.parametrize("ring", [Chainring.circular(), paper_optimum(60), paper_optimum(90),
                                  paper_optimum(120)] + random_rings(6))
def test_every_normalized_shape_has_the_42_tooth_perimeter(ring):
    # the core's own perimeter after normalization: exact to rounding
    assert ring.perimeter == pytest.approx(P42, rel=1e-12)
    # an independent 30-digit quadrature of the normalized a, b: the 1e-9 the issue asks for
    assert mp_perimeter(ring.a, ring.b, ring.n1, ring.n2) == pytest.approx(P42, rel=1e-9)


def test_ellipse_perimeter_matches_the_complete_elliptic_integral():
    from scipy.special import ellipe

    ring = Chainring.ellipse(1.29, 0.0)
    a, b = ring.a, ring.b
    assert 4 * a * ellipe(1 - (b / a) ** 2) == pytest.approx(P42, rel=1e-13)
    assert (a, b) == pytest.approx((0.0952616, 0.0738462), abs=5e-8)


def test_teeth_and_pitch_set_the_perimeter():
    ring = Chainring.ellipse(1.1, 100.0, teeth=53, pitch=0.0127)
    assert ring.perimeter == pytest.approx(53 * 0.0127, rel=1e-12)
    assert Chainring.circular(36).r_max == pytest.approx(36 * 0.0127 / (2 * np.pi), rel=1e-12)


def test_ellipse_ratio_and_slowest_crank_angles():
    ring = Chainring.ellipse(1.29, 91.8)
    # widths between parallel tangents: exact for an ellipse (2a, 2b)
    assert ring.ratio == pytest.approx(1.29, rel=1e-12)
    assert ring.ovality == pytest.approx(0.29, rel=1e-11)
    # the extremum is located by bisection on the exact derivative: 1e-9 deg
    assert ring.orientation_deg == pytest.approx(91.8, abs=1e-9)
    ck = ring.crank_kinematics(90, n=3600)
    slow = np.sort(ck.theta_deg[np.argsort(ck.omega)[:2]])
    # two minima of omega, half a revolution apart, within the 0.1 deg grid
    assert slow == pytest.approx([91.8, 271.8], abs=0.051)
    # slowest speed is omega_c r_c / a, fastest omega_c r_c / b
    assert ck.omega.min() == pytest.approx(ck.omega_c * ck.r_c / ring.a, rel=1e-9)
    assert ck.omega.max() == pytest.approx(ck.omega_c * ck.r_c / ring.b, rel=1e-6)
    assert ring.speed_ratio == pytest.approx(1.29, rel=1e-12)


def test_major_axis_along_the_crank_is_slowest_at_top_dead_centre():
    """Convention: at crank angle theta the chain touches the ring theta counterclockwise from
    the crank arm, so orientation 0 means slowest at TDC and BDC."""
    ck = Chainring.ellipse(1.3, 0.0).crank_kinematics(90, n=360)
    assert ck.theta_deg[np.argmin(ck.omega)] % 180 == pytest.approx(0.0, abs=1e-9)
    assert ck.theta_deg[np.argmax(ck.omega)] == pytest.approx(90.0, abs=1e-9)


@pytest.mark.parametrize("mode", ["chainline", "paper"])
@pytest.mark.parametrize("ring", [paper_optimum(60),
                                  Chainring.superellipse(1.3, 1, 0.6, 1.4, 80),
                                  Chainring.superellipse(1, 1.2, 1.8, 0.7, 10)])
def test_mean_period_is_60_over_rpm_in_both_modes(ring, mode):
    for rpm in (60.0, 90.0, 120.0):
        T = 60.0 / rpm
        # time for one and for three revolutions: the Hermite table's exact integral
        t = ring.crank_time(np.array([2 * np.pi, 6 * np.pi]), rpm, mode)
        np.testing.assert_allclose(t, [T, 3 * T], rtol=1e-13)
        # and the inverse: theta(T) = 2 pi
        th, w, _ = ring.crank_motion(np.array([T, 2.5 * T]), rpm, mode)
        np.testing.assert_allclose(th, [2 * np.pi, 5 * np.pi], rtol=1e-12)
        # mean angular velocity over time = omega_c: average omega over uniform times
        tt = np.linspace(0, T, 20001)
        _, ww, _ = ring.crank_motion(tt, rpm, mode)
        trap = getattr(np, "trapezoid", None) or np.trapz
        mean = trap(ww, tt) / T
        assert mean == pytest.approx(2 * np.pi / T, rel=1e-8)


@pytest.mark.parametrize("ring", random_rings(8, seed=7))
def test_cauchy_chainline_radius_integrates_to_the_perimeter(ring):
    """Cauchy's formula: for a convex curve the integral of the support function over a turn is
    the perimeter.  Trapezoid over 40000 exact samples; the support function is C1 with an
    integrable h'' singularity for n < 1, which bounds the quadrature error near 1e-9."""
    th = np.linspace(0, 2 * np.pi, 40000, endpoint=False)
    r = ring.radius(th, "chainline")
    assert r.mean() * 2 * np.pi == pytest.approx(ring.perimeter, rel=2e-9)


def test_paper_and_chainline_radius_coincide_for_ellipses_and_differ_otherwise():
    th = np.linspace(0, 2 * np.pi, 97)
    e = paper_optimum(90)
    np.testing.assert_allclose(e.radius(th, "paper"), e.radius(th, "chainline"), rtol=1e-14)
    s = Chainring.superellipse(1.2, 1.0, 0.6, 0.6, 30)
    diff = s.radius(th, "paper") - s.radius(th, "chainline")
    assert np.max(np.abs(diff)) > 1e-3  # millimetres apart
    # the support function is never smaller than the distance to any curve point in that
    # direction... and at the axis directions both equal the semi-axis
    assert s.radius(np.radians(30.0), "paper") == pytest.approx(s.a, rel=1e-14)
    assert s.radius(np.radians(30.0), "chainline") == pytest.approx(s.a, rel=1e-12)


@pytest.mark.parametrize("mode", ["chainline", "paper"])
@pytest.mark.parametrize("ring", [paper_optimum(90), Chainring.superellipse(1.4, 1, 0.8, 1.3, 75)])
def test_angular_acceleration_matches_finite_differences_of_omega(ring, mode):
    rpm = 90.0
    t = np.linspace(0.0, 60 / rpm, 157)
    dt = 1e-6
    th, w, al = ring.crank_motion(t, rpm, mode)
    _, wp, _ = ring.crank_motion(t + dt, rpm, mode)
    _, wm, _ = ring.crank_motion(t - dt, rpm, mode)
    thp, _, _ = ring.crank_motion(t + dt, rpm, mode)
    thm, _, _ = ring.crank_motion(t - dt, rpm, mode)
    # central differences: truncation ~dt^2 |omega'''|, rounding ~1e-16 |omega| / dt
    np.testing.assert_allclose((wp - wm) / (2 * dt), al, atol=1e-6 * np.abs(al).max())
    np.testing.assert_allclose((thp - thm) / (2 * dt), w, rtol=1e-8)


def test_radius_derivative_matches_finite_differences():
    ring = Chainring.superellipse(1.3, 1.0, 0.7, 1.5, 40)
    th = np.linspace(0.01, 6.2, 83)
    for mode in ("chainline", "paper"):
        r, dr = ring.radius(th, mode, derivative=True)
        fd = (ring.radius(th + 1e-7, mode) - ring.radius(th - 1e-7, mode)) / 2e-7
        np.testing.assert_allclose(dr, fd, atol=1e-7)


def test_crank_motion_interpolation_matches_the_exact_radius():
    # an ellipse's radius is analytic: 512 Hermite nodes interpolate it to O(h^4 r'''') ~ 1e-11 m
    ring = paper_optimum(60)
    ck = ring.crank_kinematics(60, n=1000)
    np.testing.assert_allclose(ck.radius, ring.radius(ck.theta), atol=1e-10)
    # n2 = 1.2 gives pointed ends (curvature -> infinity) where r''' is unbounded: the error
    # concentrates there, stays far below a micrometre and falls with more nodes
    ring = Chainring.superellipse(1.35, 1.0, 0.9, 1.2, 85)
    err = []
    for nodes in (512, 2048):
        ck = ring.crank_kinematics(60, n=1000, nodes=nodes)
        err.append(np.abs(ck.radius - ring.radius(ck.theta)).max())
    assert err[0] < 1e-6 and err[1] < err[0] / 4


def test_descriptors_of_the_paper_optima():
    for rpm, ratio, ori in ((60, 1.35, 84.9), (90, 1.29, 91.8), (120, 1.24, 91.9)):
        ring = paper_optimum(rpm)
        assert ring.ratio == pytest.approx(ratio, rel=1e-12)
        assert ring.orientation_deg == pytest.approx(ori, abs=1e-9)
    # literature/notes: for 1.29 omega/omega_c spans 0.891..1.150 (r_c = 84.89 mm)
    ck = paper_optimum(90).crank_kinematics(90, n=3600)
    assert ck.speed_ratio.min() == pytest.approx(0.891, abs=5e-4)
    assert ck.speed_ratio.max() == pytest.approx(1.150, abs=5e-4)
    assert ck.r_c == pytest.approx(0.084893, abs=5e-7)


def test_superellipse_ratio_from_widths():
    # n1 = n2 = 2 is the rhombus |x|/A + |y|/B = 1: widths 2A (along X) and the altitude
    # 2AB / sqrt(A^2 + B^2) across the edges
    ring = Chainring.superellipse(1.5, 1.0, 2.0, 2.0, 0.0)
    A, B = ring.a, ring.b
    assert ring.ratio == pytest.approx(2 * A / (2 * A * B / math.hypot(A, B)), rel=1e-9)


def test_outline_lies_on_the_curve_and_world_view_rotates_with_the_crank():
    ring = paper_optimum(90)
    p = ring.outline(400)
    # back in the curve frame the points satisfy (x/A)^2 + (y/B)^2 = 1
    c, s = math.cos(ring.phi), math.sin(ring.phi)
    x, y = p[:, 0] * c + p[:, 1] * s, -p[:, 0] * s + p[:, 1] * c
    np.testing.assert_allclose((x / ring.a) ** 2 + (y / ring.b) ** 2, 1.0, rtol=1e-12)
    # crank at TDC: the ring-frame x axis (crank arm) points up in the world view
    w = Chainring.ellipse(1.3, 0.0).outline_world(8, 0.0)
    assert w[0] == pytest.approx([0.0, Chainring.ellipse(1.3, 0.0).a], abs=1e-15)
    # crank at 90 deg (forward): the arm points forward (+x)
    w = Chainring.ellipse(1.3, 0.0).outline_world(8, 90.0)
    assert w[0] == pytest.approx([Chainring.ellipse(1.3, 0.0).a, 0.0], abs=1e-15)


def test_concavity_measure_is_zero_iff_convex_and_continuous():
    assert chainopt.concavity(1.0, 2.0) == 0.0
    assert chainopt.concavity(2.0 + 1e-9, 1.0) == pytest.approx(1e-9, rel=1e-6)
    assert chainopt.concavity(2.5, 3.0) == pytest.approx(1.5)
    # the curvature sign (2 - n2) cos^2 t + (2 - n1) sin^2 t: for n1 = 2.3 the curve's cross
    # product x' y'' - y' x'' goes negative near t = pi/2 (a concave region)
    a, b, n1, n2 = 1.0, 1.0, 2.3, 1.0
    t = np.linspace(0.05, np.pi / 2 - 0.05, 2001)
    x = a * np.cos(t) ** n1
    y = b * np.sin(t) ** n2
    dx, dy = np.gradient(x, t), np.gradient(y, t)
    cross = dx * np.gradient(dy, t) - dy * np.gradient(dx, t)
    assert cross.min() < 0 < cross.max()


def test_chainring_is_immutable_and_hashable():
    ring = paper_optimum(90)
    with pytest.raises(Exception):
        ring.a = 1.0
    assert hash(ring) == hash(paper_optimum(90))
    assert ring == paper_optimum(90)
    assert ring.with_(phi=0.0).orientation_deg == pytest.approx(0.0, abs=1e-9)


# --------------------------------------------------------------------------- periodic angles
def _same_ring(r, ref, ori_tol):
    """Same shape and orientation: the normalized scale factors exactly (they do not depend on
    the rotation), the descriptors and the effective radius all round to rounding."""
    assert (r.a, r.b, r.n1, r.n2) == (ref.a, ref.b, ref.n1, ref.n2)
    assert r.ratio == pytest.approx(ref.ratio, rel=1e-12)
    assert r.orientation_deg == pytest.approx(ref.orientation_deg, abs=ori_tol)
    th = np.linspace(0.0, 2 * np.pi, 73)
    assert np.allclose(r.radius(th), ref.radius(th), rtol=0, atol=1e-12 + ori_tol * 1e-3)


@pytest.mark.parametrize("k", [1, -1, 2, -3, 10, 1000, -1000, 10**6])
def test_orientation_is_periodic_and_reduced_exactly(k):
    """ellipse(1.29, 91.8 + 360 k) is ellipse(1.29, 91.8): the orientation is reduced with
    math.fmod (exact), so the only difference left is the rounding of 91.8 + 360 k itself
    (half a float spacing of 360 k, 6e-8 deg at k = 1e6)."""
    ref = Chainring.ellipse(1.29, 91.8)
    deg = 91.8 + 360.0 * k
    tol = 1e-12 + math.ulp(deg)
    r = Chainring.ellipse(1.29, deg)
    assert abs(math.degrees(r.phi) - math.fmod(deg, 360.0)) < 1e-12
    assert math.degrees(r.phi) % 360.0 == pytest.approx(91.8, abs=tol)
    _same_ring(r, ref, tol)
    _same_ring(Chainring.superellipse(1.2, 1.0, 0.8, 1.1, deg),
               Chainring.superellipse(1.2, 1.0, 0.8, 1.1, 91.8), tol)
    e, e0 = Chainring.eccentric(0.01, deg), Chainring.eccentric(0.01, 91.8)
    assert e.orientation_deg == pytest.approx(e0.orientation_deg, abs=tol)
    f = Chainring.from_support([1.0, 0.0, 0.1], phi_deg=deg)
    f0 = Chainring.from_support([1.0, 0.0, 0.1], phi_deg=91.8)
    assert f.orientation_deg == pytest.approx(f0.orientation_deg, abs=tol)


def test_huge_angles_are_rejected_never_a_circle():
    """The probe's ellipse(1.29, 1e20) came out a circle (ratio 1.0): radians(1e20) = 1.7e18,
    and the C core's directions theta - phi lost every digit.  Floats that large are 16384 deg
    apart, so no angle is meant: a clear ValueError (the bound is 1e9 deg, 1.2e-7 deg spacing)."""
    for deg in (1e20, -1e20, 1e12, 1.0000001e9):
        with pytest.raises(ValueError, match=r"orientation_deg = .* too large to name a direction"):
            Chainring.ellipse(1.29, deg)
    with pytest.raises(ValueError, match="phi_deg = 1e"):
        Chainring.superellipse(1.2, 1.0, 1.0, 1.0, 1e20)
    with pytest.raises(ValueError, match="direction_deg"):
        Chainring.eccentric(0.01, 1e20)
    with pytest.raises(ValueError, match="phi = 1e"):
        Chainring(1.29, 1.0, phi=1e20)          # radians given directly: bounded too
    with pytest.raises(ValueError, match="run_angle_deg"):
        paper_optimum(90).radius(0.0, run_angle_deg=1e20)
    # the largest accepted angle still gives the exactly reduced ring, not a circle
    big = Chainring.ellipse(1.29, chainopt.chainring.ANGLE_MAX_DEG)
    assert big.ratio == pytest.approx(1.29, rel=1e-12)
    assert big.orientation_deg == pytest.approx(math.fmod(1e9, 180.0), abs=1e-6)


@pytest.mark.parametrize("sep", [",", " ", "\t", ", "])
def test_from_file_detects_comma_or_whitespace(tmp_path, sep):
    ref = Chainring.ellipse(1.29, 91.8)
    xy = ref.outline(360) * 1e3
    path = tmp_path / "ring.txt"
    path.write_text("# x_mm y_mm\n\n" + "".join(f"{x:.9f}{sep}{y:.9f}\n" for x, y in xy))
    r = Chainring.from_file(path)
    assert r.ratio == pytest.approx(1.29, rel=1e-8)
    assert r.orientation_deg == pytest.approx(91.8, abs=1e-5)
