"""Chainring geometry and the crank motion it prescribes on an isokinetic ergometer.

Two kinds of ring share one class, :class:`Chainring`:

``"superellipse"``
    the paper's shape (eq. 2), built by :meth:`Chainring.circular`, :meth:`Chainring.ellipse`
    and :meth:`Chainring.superellipse`;
``"fourier"``
    any convex ring, stored as the Fourier series of its support function (below), built by
    :meth:`Chainring.eccentric`, :meth:`Chainring.from_support`, :meth:`Chainring.from_points`,
    :meth:`Chainring.from_file` or :meth:`Chainring.to_fourier`.  Commercial rings are in
    :mod:`chainopt.rings`.

Shape (Rankin & Neptune 2008, eq. 2), curve parameter t in [0, 2 pi)::

    X(t) = A sgn(cos t) |cos t|^n1,     Y(t) = B sgn(sin t) |sin t|^n2,

rotated so that its X axis lies ``phi`` counterclockwise from the crank arm, and scaled so that
its perimeter equals ``teeth * pitch`` (533.4 mm for 42 teeth on a 12.7 mm chain).

Crank motion at constant chain speed (eq. 3)::

    omega(theta) = omega_c * r_c / r(theta)

with two definitions of the effective radius ``r`` (``mode``):

``"chainline"`` (default, exact)
    the perpendicular distance from the crank centre to the chain's tight run: the support
    function of the convex ring in the direction normal to the run (horizontal by default).
``"paper"``
    the radius as the paper states it: the distance from the centre to the curve's point at
    parameter t = theta - phi.

``r_c`` is the mean effective radius over a revolution, so the revolution period is exactly
``60 / cadence_rpm`` in both modes.  In chainline mode this mean is perimeter / 2 pi by Cauchy's
formula.  For an ellipse (n1 = n2 = 1) the two modes coincide, because the distance to the point
at parameter t, sqrt(A^2 cos^2 t + B^2 sin^2 t), is also the ellipse's support function in the
direction t; for other exponents they differ.  (Neither is the polar radius in the direction
theta, ab / sqrt(b^2 cos^2 + a^2 sin^2), whose mean is 1.6 % smaller than r_c for ratio 1.29.)

Conventions, used everywhere in chainopt
    Crank angle theta is 0 at top dead centre of the right crank and positive clockwise seen from
    the drive side with the bicycle moving to the right.  The ring's shape is described in a frame
    fixed to the ring with x along the right crank arm and angles counterclockwise from it.  At
    crank angle theta the chain's tight run touches the ring in the ring-frame direction theta, so
    a ring whose major axis lies phi counterclockwise from the crank arm is slowest at crank angle
    phi (and phi + 180 deg) -- the paper's "major axis rotated counterclockwise 91.8 deg relative
    to the crank arm".  Rotor's "orientation" (clockwise angle from the crank arm to Dmax as they
    draw it) is the same number; Rotor's "ovality" is ratio - 1.

General (Fourier) rings
    A convex ring is determined by its support function h(psi): the distance from the crank
    centre to its tangent line with outward normal psi (ring frame).  chainopt stores::

        h(psi) = a_0 + sum_{k=1..K} (a_k cos k(psi - phi) + b_k sin k(psi - phi)),  K <= 64,

    and uses the classical identities of convex geometry (e.g. Schneider, "Convex Bodies",
    sec. 1.7 and 2.5): the curve is the envelope ``p(psi) = h u + h' u_perp`` with
    ``u = (cos psi, sin psi)``; its radius of curvature is ``h + h''`` (convex iff >= 0
    everywhere, checked, with the failing direction named); its perimeter is ``2 pi a_0``
    (Cauchy's formula).  The chainline radius at crank angle theta is ``h(theta)`` exactly, as for
    the superellipse; the paper-mode radius needs eq. (2)'s parameter t and is rejected.  An
    eccentric circle of radius R offset e from the crank centre is exactly
    ``R + e cos(psi - psi0)``.
    Rings that are not centrally symmetric (h(psi + pi) != h(psi), e.g. an eccentric circle) give
    the two cranks different speed profiles: the left crank, half a turn behind, turns at the
    speed the ring sets for the right crank's angle.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import os
import warnings
from dataclasses import dataclass

import numpy as np

from . import _core
from . import _validate as V
from .errors import ModelError

#: Bicycle chain pitch, 1/2 inch [m].
CHAIN_PITCH = 0.0127
#: Teeth of the reference chainring of Rankin & Neptune (2008).
REFERENCE_TEETH = 42
#: Radius modes of eq. (3).
RADIUS_MODES = ("chainline", "paper")
#: Largest exponent without concave regions: the curvature of eq. (2) has the sign of
#: (2 - n2) cos^2 t + (2 - n1) sin^2 t.
EXPONENT_MAX = 2.0
#: Smallest exponent accepted.
EXPONENT_MIN = 1e-6
#: Largest number of harmonics of a Fourier ring (the C core's CO_RING_KMAX).
HARMONICS_MAX = _core.RING_KMAX
#: Ring kinds.
RING_KINDS = ("superellipse", "fourier")
#: Relative size below which a Fourier coefficient counts as zero (for is_circular and
#: centrally_symmetric): 1e-9 of the mean radius, 0.1 nm on a 42-tooth ring.
_COEF_ZERO = 1e-9


def _jackson_taper(k_max: int) -> np.ndarray:
    """Jackson-kernel factors sigma_0..sigma_K (sigma_0 = 1) for a degree-K trigonometric series.

    The Jackson kernel is the square of the Fejer kernel of order m = K // 2 + 1, so it is
    non-negative and has degree 2 (m - 1) <= K; its coefficients are the autocorrelation of
    Fejer's triangle 1 - |k| / m (derived).  Multiplying the support coefficients by them
    convolves h, and so the radius of curvature h + h'', with a non-negative kernel of unit mass:
    a convex ring stays convex and the perimeter (a_0) is unchanged."""
    m = k_max // 2 + 1
    tri = 1.0 - np.abs(np.arange(-(m - 1), m)) / m
    acf = np.convolve(tri, tri)  # lags -(2m-2) .. 2m-2
    mid = len(acf) // 2
    sig = np.zeros(k_max + 1)
    half = acf[mid:mid + k_max + 1] / acf[mid]
    sig[:len(half)] = half
    return sig


def _fourier_fit(h: np.ndarray, k_max: int) -> np.ndarray:
    """Flat support coefficients (a_0, a_1, b_1, ..., a_K, b_K) of M equally spaced samples
    h_j = h(2 pi j / M) (discrete Fourier transform; M > 2 K)."""
    m = len(h)
    c = np.fft.rfft(h) / m
    out = np.empty(2 * k_max + 1)
    out[0] = c[0].real
    out[1::2] = 2.0 * c[1:k_max + 1].real
    out[2::2] = -2.0 * c[1:k_max + 1].imag
    return out


def _periodic_spline(x: np.ndarray, y: np.ndarray, xe: np.ndarray) -> np.ndarray:
    """Periodic (period 2 pi) cubic interpolating spline through (x_i, y_i), x increasing in
    [x_0, x_0 + 2 pi), evaluated at xe.  Second derivatives M_i from the standard continuity
    equations h_{i-1} M_{i-1} + 2 (h_{i-1} + h_i) M_i + h_i M_{i+1} = 6 (d_i - d_{i-1}), d the
    divided differences, with cyclic indices, solved by the cyclic Thomas algorithm
    (Sherman-Morrison); see e.g. de Boor, "A Practical Guide to Splines", ch. IV."""
    n = len(x)
    hh = np.diff(np.r_[x, x[0] + 2 * np.pi])
    dd = np.diff(np.r_[y, y[0]]) / hh
    sub = np.roll(hh, 1)            # h_{i-1}: coefficient of M_{i-1}
    diag = 2.0 * (sub + hh)
    sup = hh.copy()                 # h_i: coefficient of M_{i+1}
    rhs = 6.0 * (dd - np.roll(dd, 1))
    # cyclic tridiagonal: A = T + u v^T with corner terms (Sherman-Morrison)
    gamma = -diag[0]
    dmod = diag.copy()
    dmod[0] -= gamma
    dmod[-1] -= sub[0] * sup[-1] / gamma
    u = np.zeros(n)
    u[0], u[-1] = gamma, sup[-1]

    def thomas(dg, r):
        c = np.empty(n)
        z = np.empty(n)
        c[0] = sup[0] / dg[0]
        z[0] = r[0] / dg[0]
        for i in range(1, n):
            den = dg[i] - sub[i] * c[i - 1]
            c[i] = sup[i] / den
            z[i] = (r[i] - sub[i] * z[i - 1]) / den
        for i in range(n - 2, -1, -1):
            z[i] -= c[i] * z[i + 1]
        return z

    yv = thomas(dmod, rhs)
    q = thomas(dmod, u)
    vdot = lambda w: w[0] + sub[0] * w[-1] / gamma  # noqa: E731
    mm = yv - q * vdot(yv) / (1.0 + vdot(q))
    xe = x[0] + np.mod(xe - x[0], 2 * np.pi)
    i = np.clip(np.searchsorted(x, xe, side="right") - 1, 0, n - 1)
    t = xe - x[i]
    hi = hh[i]
    m0, m1 = mm[i], mm[(i + 1) % n]
    y0, y1 = y[i], y[(i + 1) % n]
    return (m0 * (hi - t) ** 3 / (6 * hi) + m1 * t ** 3 / (6 * hi)
            + (y0 / hi - m0 * hi / 6) * (hi - t) + (y1 / hi - m1 * hi / 6) * t)


def _sniff_delimiter(path, skiprows: int = 0):
    """"," if the first data line of a text file (after ``skiprows`` lines, ignoring blank
    lines and ``#`` comments) contains a comma, else None (whitespace), for np.loadtxt."""
    with open(path, encoding="utf-8", errors="replace") as fh:
        for i, line in enumerate(fh):
            data = line.split("#", 1)[0].strip()
            if i >= skiprows and data:
                return "," if "," in data else None
    return None


def _first_data_line(path, skiprows: int = 0):
    """The first data line of a text file (after ``skiprows`` lines, blank lines and ``#``
    comments stripped), or None."""
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            for i, line in enumerate(fh):
                data = line.split("#", 1)[0].strip()
                if i >= skiprows and data:
                    return data
    except OSError:
        return None
    return None


def _convex_hull(p: np.ndarray) -> np.ndarray:
    """Counterclockwise convex hull of points (n, 2) (Andrew's monotone chain)."""
    pts = np.unique(p, axis=0)
    if len(pts) < 3:
        return pts

    def half(seq):
        out = []
        for q in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (q[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (q[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(tuple(q))
        return out

    lower = half(pts)
    upper = half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def _polygon_support(v: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """Support function of the convex polygon with counterclockwise vertices v (n, 2) at the
    directions psi: the vertex whose two edges' outward normals bracket psi is the support point
    (derived: for a convex polygon the outward edge normals increase around the boundary)."""
    e = np.roll(v, -1, axis=0) - v                      # edge i: v_i -> v_{i+1}
    alpha = np.arctan2(e[:, 1], e[:, 0]) - 0.5 * np.pi  # its outward normal
    k0 = int(np.argmin(np.mod(alpha, 2 * np.pi)))
    order = (k0 + np.arange(len(v))) % len(v)
    a = np.unwrap(alpha[order])
    a0 = a[0]
    q = a0 + np.mod(psi - a0, 2 * np.pi)
    j = np.searchsorted(a, q, side="left") % len(v)     # first edge whose normal >= psi
    vert = v[order[j]]                                  # that edge's start vertex
    return vert[:, 0] * np.cos(psi) + vert[:, 1] * np.sin(psi)
#: Largest aspect a/b (or b/a) of the scale factors accepted.
ASPECT_MAX = 100.0
#: Largest |angle| [deg] accepted by every angle argument in degrees (orientation_deg, phi_deg,
#: direction_deg, crank_arm_deg, run_angle_deg, crank_angle_deg).  Such arguments are periodic:
#: they are reduced modulo 360 deg exactly (math.fmod), so 91.8 + 360 k gives the ring of 91.8
#: to the rounding of the argument itself.  Beyond 1e9 deg (2.8 million turns) neighbouring
#: floats are more than 1.2e-7 deg apart, and at 1e20 deg 16384 deg apart: such a number no
#: longer names a direction, and it is rejected rather than silently turned into some angle.
ANGLE_MAX_DEG = 1e9
#: The same bound for the rotation ``phi`` [rad] given directly (Chainring(..., phi=...)): a
#: multiple of 2 pi cannot be removed exactly in radians, so phi is kept as given but bounded
#: (float spacing <= 3.7e-9 rad there).
ANGLE_MAX_RAD = math.radians(ANGLE_MAX_DEG)
#: Cadences [rpm] the crank kinematics accept (crank_kinematics, crank_motion, crank_time,
#: summary): above 0 and at most CADENCE_MAX_RPM, the bound of :func:`chainopt.simulate`; at
#: least CADENCE_MIN_RPM (one revolution in 1000 min), below which nothing is pedaling and
#: the times and accelerations reach the ends of the float range (at 1e-308 rpm the period
#: overflows, at 1e308 it underflows to 0).
CADENCE_MIN_RPM = 1e-3
CADENCE_MAX_RPM = 400.0


def _cadence(value) -> float:
    """``cadence_rpm`` of the kinematics: a finite real in [CADENCE_MIN_RPM, CADENCE_MAX_RPM]."""
    v = V.real("cadence_rpm", value, lo=0, lo_open=True, hi=CADENCE_MAX_RPM)
    if v < CADENCE_MIN_RPM:
        raise ValueError(f"cadence_rpm must be >= CADENCE_MIN_RPM = {CADENCE_MIN_RPM:g} rpm, got "
                         f"{value!r}")
    return v


def _angle_deg(name: str, value) -> float:
    """A periodic angle argument [deg]: a finite real with |value| <= ANGLE_MAX_DEG, reduced
    exactly modulo 360 (math.fmod: the result has the sign of ``value`` and |result| < 360)."""
    v = V.real(name, value)
    if abs(v) > ANGLE_MAX_DEG:
        raise ValueError(
            f"{name} = {value!r} deg is too large to name a direction: floats that large are "
            f"{math.ulp(v):g} deg apart; give an angle within +-{ANGLE_MAX_DEG:g} deg (reduce it "
            f"modulo 360 first)")
    return math.fmod(v, 360.0)


def _angle_rad(name: str, value) -> float:
    """A rotation argument [rad]: a finite real with |value| <= ANGLE_MAX_RAD (kept as given)."""
    v = V.real(name, value)
    if abs(v) > ANGLE_MAX_RAD:
        raise ValueError(
            f"{name} = {value!r} rad is too large to name a direction: floats that large are "
            f"{math.ulp(v):g} rad apart; give a rotation within +-{ANGLE_MAX_RAD:.6g} rad "
            f"(reduce it modulo 2 pi first, or use the constructors taking degrees, which "
            f"reduce exactly)")
    return v


def concavity(n1: float, n2: float) -> float:
    """Continuous infeasibility measure of eq. (2): max(0, n1 - 2) + max(0, n2 - 2).

    Zero exactly when the shape has no concave region; grows linearly with the excess exponent,
    so an optimizer can use it as a penalty or constraint.
    """
    n1 = V.real("n1", n1, lo=0, lo_open=True)
    n2 = V.real("n2", n2, lo=0, lo_open=True)
    return _core.ring_concavity(n1, n2)


@dataclass(frozen=True)
class CrankKinematics:
    """Crank motion over one revolution, sampled at equally spaced crank angles.

    Attributes (SI; angles in rad): ``theta`` crank angle, ``time`` time to reach it from
    crank angle 0, ``omega`` angular velocity [rad/s], ``alpha`` angular acceleration
    [rad/s^2], ``radius`` effective radius [m]; ``period`` [s], ``omega_c`` mean crank speed
    [rad/s], ``r_c`` mean effective radius [m], ``cadence_rpm``, ``mode``.
    """

    theta: np.ndarray
    time: np.ndarray
    omega: np.ndarray
    alpha: np.ndarray
    radius: np.ndarray
    period: float
    omega_c: float
    r_c: float
    cadence_rpm: float
    mode: str

    @property
    def theta_deg(self) -> np.ndarray:
        """Crank angle [deg]."""
        return np.degrees(self.theta)

    @property
    def speed_ratio(self) -> np.ndarray:
        """omega / omega_c, the paper's V_nc / V_c (Fig. 3)."""
        return self.omega / self.omega_c


@dataclass(frozen=True)
class Chainring:
    """An immutable, perimeter-normalized chainring: the shape of eq. (2) or a general convex ring.

    Build one with :meth:`circular`, :meth:`ellipse` or :meth:`superellipse` (kind
    ``"superellipse"``), or :meth:`eccentric`, :meth:`from_support`, :meth:`from_points`,
    :meth:`from_file`, :meth:`to_fourier` (kind ``"fourier"``).  Direct construction is allowed
    too; ``a`` and ``b`` are then rescaled (keeping ``a/b``) so that the perimeter equals
    ``teeth * pitch``.

    Attributes: ``a``, ``b`` scale factors A, B of eq. (2) after normalization [m];
    ``n1``, ``n2`` shape exponents; ``phi`` rotation of the X axis (Fourier kind: of the series),
    counterclockwise from the crank arm [rad]; ``teeth``; ``pitch`` chain pitch [m]; ``name``;
    ``support`` the Fourier kind's support coefficients (a_0, a_1, b_1, ..., a_K, b_K) [m] (empty
    for a superellipse; when given, ``a = b = a_0`` and ``n1 = n2 = 1`` describe the circle of the
    same perimeter); ``note`` free text returned by :attr:`description`; ``normalize`` False keeps
    the size as given (the perimeter is then not ``teeth * pitch``; ``teeth`` is nominal).
    """

    a: float
    b: float
    n1: float = 1.0
    n2: float = 1.0
    phi: float = 0.0
    teeth: int = REFERENCE_TEETH
    pitch: float = CHAIN_PITCH
    name: str = ""
    support: tuple = ()
    note: str = ""
    normalize: bool = True

    def __post_init__(self):
        if not isinstance(self.support, (tuple, list, np.ndarray)):
            raise TypeError(f"support must be a sequence of coefficients (a_0, a_1, b_1, ...), "
                            f"got {self.support!r}")
        if len(self.support):
            self._init_fourier()
            return
        a = V.real("a", self.a, lo=0, lo_open=True)
        b = V.real("b", self.b, lo=0, lo_open=True)
        n1 = V.real("n1", self.n1, lo=0, lo_open=True)
        n2 = V.real("n2", self.n2, lo=0, lo_open=True)
        for nm, n in (("n1", n1), ("n2", n2)):
            if n > EXPONENT_MAX:
                raise ValueError(
                    f"{nm} = {n!r} > {EXPONENT_MAX} gives the ring concave regions (the curvature "
                    f"of eq. 2 has the sign of (2 - n2) cos^2 t + (2 - n1) sin^2 t); a chain "
                    f"cannot follow a concave ring")
            if n < EXPONENT_MIN:
                raise ValueError(f"{nm} = {n!r} must be >= {EXPONENT_MIN}")
        phi = _angle_rad("phi", self.phi)
        if not 1.0 / ASPECT_MAX <= a / b <= ASPECT_MAX:
            raise ValueError(f"a/b = {a / b!r} (a = {self.a!r}, b = {self.b!r}) must be in "
                             f"[{1 / ASPECT_MAX:g}, {ASPECT_MAX:g}]")
        teeth = V.integer("teeth", self.teeth, lo=10)
        pitch = V.real("pitch", self.pitch, lo=0, lo_open=True)
        if not isinstance(self.name, str):
            raise TypeError(f"name must be a str, got {self.name!r}")
        self._check_text_flags()
        if self.normalize:
            na, nb = _core.ring_normalize((a, b, n1, n2, phi), teeth * pitch)
        else:
            _core.ring_check((a, b, n1, n2, phi))
            na, nb = a, b
        for field, value in (("a", na), ("b", nb), ("n1", n1), ("n2", n2), ("phi", phi),
                             ("teeth", teeth), ("pitch", pitch), ("support", ())):
            object.__setattr__(self, field, value)

    def _check_text_flags(self):
        if not isinstance(self.name, str):
            raise TypeError(f"name must be a str, got {self.name!r}")
        if not isinstance(self.note, str):
            raise TypeError(f"note must be a str, got {self.note!r}")
        if not isinstance(self.normalize, (bool, np.bool_)):
            raise TypeError(f"normalize must be True or False, got {self.normalize!r}")
        object.__setattr__(self, "normalize", bool(self.normalize))

    def _init_fourier(self):
        c = V.real_array("support", self.support)
        if c.ndim != 1 or len(c) % 2 != 1 or len(c) > 2 * HARMONICS_MAX + 1:
            raise ValueError(f"support must be a flat sequence (a_0, a_1, b_1, ..., a_K, b_K) of "
                             f"2K + 1 coefficients with K <= {HARMONICS_MAX}, got shape {c.shape}")
        if not c[0] > 0:
            raise ValueError(f"support coefficient a_0 (the perimeter / 2 pi) must be > 0, got "
                             f"{float(c[0])!r}")
        phi = _angle_rad("phi", self.phi)
        teeth = V.integer("teeth", self.teeth, lo=10)
        pitch = V.real("pitch", self.pitch, lo=0, lo_open=True)
        self._check_text_flags()
        if self.normalize:
            c = c * (teeth * pitch / (2.0 * math.pi * c[0]))  # P = 2 pi a_0 (Cauchy)
        spec = {"cos": c[0::2][:1].tolist() + c[1::2].tolist(), "sin": c[2::2].tolist(),
                "phi": phi}
        _core.ring_check(spec)
        for field, value in (("a", float(c[0])), ("b", float(c[0])), ("n1", 1.0), ("n2", 1.0),
                             ("phi", phi), ("teeth", teeth), ("pitch", pitch),
                             ("support", tuple(float(v) for v in c))):
            object.__setattr__(self, field, value)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def circular(cls, teeth: int = REFERENCE_TEETH, pitch: float = CHAIN_PITCH) -> "Chainring":
        """A circular ring of ``teeth`` teeth (perimeter = teeth x pitch)."""
        teeth = V.integer("teeth", teeth, lo=10)
        return cls(1.0, 1.0, 1.0, 1.0, 0.0, teeth, pitch, name=f"circular {teeth}T")

    @classmethod
    def ellipse(cls, ratio: float, orientation_deg: float, teeth: int = REFERENCE_TEETH,
                pitch: float = CHAIN_PITCH, name: str = "") -> "Chainring":
        """An ellipse with major/minor axis ratio ``ratio`` (>= 1) whose major axis lies
        ``orientation_deg`` counterclockwise from the crank arm (= the crank angle at which the
        crank is slowest).  Angles are periodic: ``orientation_deg`` is reduced exactly modulo
        360 (|orientation_deg| <= :data:`ANGLE_MAX_DEG`), as every angle in degrees is."""
        ratio = V.real("ratio", ratio, lo=1.0, hi=ASPECT_MAX)
        orientation_deg = _angle_deg("orientation_deg", orientation_deg)
        return cls(ratio, 1.0, 1.0, 1.0, math.radians(orientation_deg), teeth, pitch,
                   name=name or f"ellipse {ratio:g} @ {orientation_deg:g} deg")

    @classmethod
    def superellipse(cls, a: float, b: float, n1: float, n2: float, phi_deg: float,
                     teeth: int = REFERENCE_TEETH, pitch: float = CHAIN_PITCH,
                     name: str = "") -> "Chainring":
        """The shape of eq. (2) with scale factors ``a``, ``b`` (any positive unit: only a/b
        survives normalization), exponents ``n1``, ``n2`` in (0, 2] and rotation ``phi_deg``
        counterclockwise from the crank arm."""
        phi_deg = _angle_deg("phi_deg", phi_deg)
        return cls(a, b, n1, n2, math.radians(phi_deg), teeth, pitch, name=name)

    @classmethod
    def eccentric(cls, offset: float, direction_deg: float = 90.0, teeth: int = REFERENCE_TEETH,
                  pitch: float = CHAIN_PITCH, name: str = "", note: str = "") -> "Chainring":
        """A circle of ``teeth`` teeth (radius R = teeth pitch / 2 pi) mounted with its centre
        ``offset`` [m] (0 <= offset < R) from the crank centre, so that the effective radius is
        largest, R + offset, at crank angle ``direction_deg`` (counterclockwise from the crank arm
        in the ring frame) and smallest, R - offset, half a turn later.

        Support function (derived: a circle of centre c and radius R has h(psi) = R + c . u):
        ``h(psi) = R + offset cos(psi - direction)``, one harmonic, exact.  Not centrally
        symmetric: the half-revolution starting at crank angle ``direction - 90 deg`` takes the
        fraction ``1/2 + offset / (pi R)`` of the period (the integral of h over that half-turn
        divided by the integral over the whole turn, 2 pi R)."""
        teeth = V.integer("teeth", teeth, lo=10)
        pitch = V.real("pitch", pitch, lo=0, lo_open=True)
        radius = teeth * pitch / (2.0 * math.pi)
        offset = V.real("offset", offset, lo=0.0, hi=radius, hi_open=True)
        direction_deg = _angle_deg("direction_deg", direction_deg)
        return cls(radius, radius, phi=math.radians(direction_deg), teeth=teeth, pitch=pitch,
                   name=name or f"eccentric circle {teeth}T, offset {offset * 1e3:g} mm @ "
                                f"{direction_deg:g} deg",
                   support=(radius, offset, 0.0), note=note)

    @classmethod
    def from_support(cls, cos, sin=(), phi_deg: float = 0.0, teeth: int = REFERENCE_TEETH,
                     pitch: float = CHAIN_PITCH, name: str = "", note: str = "",
                     normalize: bool = True) -> "Chainring":
        """A general convex ring from the Fourier coefficients of its support function
        h(psi) = a_0 + sum_k a_k cos k(psi - phi) + b_k sin k(psi - phi):
        ``cos`` = (a_0, ..., a_K), ``sin`` = (b_1, ..., b_K) (missing ones are 0) [any length
        unit when ``normalize`` (only the shape survives), else m], rotation ``phi_deg``
        counterclockwise from the crank arm.  K <= :data:`HARMONICS_MAX`.  Raises ValueError if
        the ring is not convex (h + h'' < 0 somewhere; the direction is named) or does not
        contain the crank centre."""
        ca = V.real_array("cos", cos).ravel()
        sa = V.real_array("sin", sin).ravel()
        if len(ca) < 1:
            raise ValueError("cos must have at least a_0")
        k = max(len(ca) - 1, len(sa))
        if k > HARMONICS_MAX:
            raise ValueError(f"at most {HARMONICS_MAX} harmonics, got {k}")
        flat = np.zeros(2 * k + 1)
        flat[0] = ca[0]
        flat[1:2 * (len(ca) - 1):2] = ca[1:]
        flat[2:2 * len(sa) + 1:2] = sa
        phi = math.radians(_angle_deg("phi_deg", phi_deg))
        teeth = V.integer("teeth", teeth, lo=10)
        return cls(float(ca[0]), float(ca[0]), phi=phi, teeth=teeth, pitch=pitch,
                   name=name, support=tuple(flat), note=note, normalize=normalize)

    @classmethod
    def from_points(cls, points, *, polar: bool = False, degrees: bool = True,
                    unit: str = "m", center=(0.0, 0.0), crank_arm_deg: float = 0.0,
                    teeth: int | None = REFERENCE_TEETH, pitch: float = CHAIN_PITCH,
                    harmonics: int = HARMONICS_MAX, interpolate: bool = True,
                    hull: bool = False, taper: bool = False, name: str = "",
                    note: str = "") -> "Chainring":
        """A user ring from points of its pitch curve.

        ``points`` (n, 2), n >= 8: (x, y) in the ring frame (x along the crank arm, y 90 deg
        counterclockwise from it, seen from the drive side; origin at the bolt-circle centre =
        crank axle), or with ``polar=True`` (angle, radius) with the angle counterclockwise from
        the crank arm (``degrees``).  ``unit`` "m" or "mm" for lengths; ``center`` the crank
        axle in the points' coordinates; ``crank_arm_deg`` the direction of the crank arm in
        them.  ``teeth``: normalize the perimeter to ``teeth * pitch`` (None keeps the size;
        ``teeth`` is then the nearest whole number).

        Method (each step checkable): points sorted by polar angle about the axle (a convex ring
        containing the axle is star-shaped about it); with ``interpolate`` a periodic cubic
        spline of the polar radius r(angle) through them, sampled at 32768 angles; the
        boundary must turn counterclockwise everywhere (else ValueError naming the angle of the
        concavity, unless ``hull=True``, which replaces the curve by its convex hull, what a chain
        would span); the support function of that polygon at 4096 directions; its first
        ``harmonics`` Fourier coefficients (``taper=True`` applies the Jackson kernel so that a
        ring with corners stays convex).  The fitted series must be convex (checked)."""
        pts = V.real_array("points", points)
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 8:
            raise ValueError(f"points must have shape (n, 2) with n >= 8, got {pts.shape}")
        V.choice("unit", unit, ("m", "mm"))
        scale = 1e-3 if unit == "mm" else 1.0
        cen = V.real_array("center", center).ravel()
        if cen.shape != (2,):
            raise ValueError(f"center must be (x, y), got {center!r}")
        rot = math.radians(_angle_deg("crank_arm_deg", crank_arm_deg))
        harmonics = V.integer("harmonics", harmonics, lo=1, hi=HARMONICS_MAX)
        if polar:
            ang = np.radians(pts[:, 0]) if degrees else pts[:, 0]
            rad = pts[:, 1]
            if np.any(rad <= 0):
                i = int(np.flatnonzero(rad <= 0)[0])
                raise ValueError(f"points[{i}]: radius {rad[i]!r} must be > 0")
            xy = np.c_[rad * np.cos(ang), rad * np.sin(ang)] * scale
            xy -= cen * scale
        else:
            xy = (pts - cen) * scale
        c, s_ = math.cos(rot), math.sin(rot)
        xy = xy @ np.array([[c, -s_], [s_, c]])  # rotate by -crank_arm_deg
        th = np.arctan2(xy[:, 1], xy[:, 0])
        r = np.hypot(xy[:, 0], xy[:, 1])
        if np.any(r <= 0):
            raise ValueError("a point lies on the crank axle: the axle must be inside the ring")
        order = np.argsort(th)
        th, r = th[order], r[order]
        keep = np.r_[True, np.diff(th) > 1e-12]
        th, r = th[keep], r[keep]
        gaps = np.diff(np.r_[th, th[0] + 2 * np.pi])
        if gaps.max() >= np.pi:
            raise ValueError(f"the points leave a gap of {math.degrees(gaps.max()):.1f} deg "
                             f"around the crank axle: the axle must be inside the ring and the "
                             f"points must go all the way round it")
        nd = 32768
        if interpolate:
            the = np.linspace(-np.pi, np.pi, nd, endpoint=False)
            re = _periodic_spline(th, r, the)
            if np.any(re <= 0):
                raise ValueError("the spline through the points reaches the crank axle")
            dense = np.c_[re * np.cos(the), re * np.sin(the)]
        else:
            dense = np.c_[r * np.cos(th), r * np.sin(th)]
        e = np.roll(dense, -1, axis=0) - dense
        cross = e[:, 0] * np.roll(e, 1, axis=0)[:, 1] - e[:, 1] * np.roll(e, 1, axis=0)[:, 0]
        cross = -cross  # e_{i-1} x e_i at vertex i
        tol = 1e-9 * np.max(np.sum(e * e, axis=1))
        if np.any(cross < -tol):
            if not hull:
                i = int(np.argmin(cross))
                ang = math.degrees(math.atan2(dense[i, 1], dense[i, 0])) % 360.0
                raise ValueError(
                    f"the outline is not convex near polar angle {ang:.2f} deg (counterclockwise "
                    f"from the crank arm): a chain cannot follow a concave ring; pass hull=True "
                    f"to use the convex hull (the chain's path) instead")
            poly = _convex_hull(dense)
        else:
            poly = dense
        m = 4096
        psi = 2 * np.pi * np.arange(m) / m
        coef = _fourier_fit(_polygon_support(poly, psi), harmonics)
        if taper:
            sig = _jackson_taper(harmonics)
            coef[1::2] *= sig[1:]
            coef[2::2] *= sig[1:]
        perim = 2.0 * math.pi * coef[0]
        pitch = V.real("pitch", pitch, lo=0, lo_open=True)
        if teeth is None:
            ring_teeth, normalize = max(10, int(round(perim / pitch))), False
        else:
            ring_teeth, normalize = V.integer("teeth", teeth, lo=10), True
        try:
            return cls(coef[0], coef[0], phi=0.0, teeth=ring_teeth, pitch=pitch,
                       name=name or "user ring", support=tuple(coef), note=note,
                       normalize=normalize)
        except ValueError as exc:
            raise ValueError(f"{exc} (after fitting {harmonics} harmonics to the points: try "
                             f"fewer harmonics or taper=True)") from None

    @classmethod
    def from_file(cls, path, *, polar: bool = False, unit: str = "mm", delimiter=None,
                  skiprows: int = 0, **kw) -> "Chainring":
        """A user ring from a text file of two columns, (x, y) or with ``polar=True``
        (angle [deg], radius), in ``unit`` ("mm" by default here, as CAD exports are); ``#``
        starts a comment.  ``delimiter`` None (default) detects it: a comma if the first data
        line has one (CSV, e.g. what ``chainopt export ring.csv`` writes), else whitespace
        (an open file is not sniffed: whitespace).  Other keywords as :meth:`from_points`."""
        named = isinstance(path, (str, os.PathLike))
        if delimiter is None and named:
            delimiter = _sniff_delimiter(path, skiprows)
        expected = ("expected two columns of numbers, (x, y) or (angle, radius), separated by "
                    "commas or whitespace, '#' starting a comment")
        try:
            with warnings.catch_warnings():  # an empty file: the message below says so
                warnings.simplefilter("ignore", UserWarning)
                data = np.loadtxt(path, delimiter=delimiter, skiprows=skiprows, comments="#",
                                  ndmin=2, encoding="utf-8")
        except UnicodeDecodeError as exc:
            raise ValueError(f"{path}: not a text file (byte {exc.start} is not UTF-8); "
                             f"{expected}") from None
        except ValueError as exc:
            msg = " ".join(str(exc).split())
            hint = ""
            if named:
                first = _first_data_line(path, skiprows)
                if first is not None and ";" in first:
                    hint = " (the file is semicolon-separated: pass delimiter=';')"
                elif first is not None and not any(ch.isdigit() for ch in first):
                    hint = (f" (its first line {first[:40]!r} is not numbers: mark a header "
                            "line with '#', or pass skiprows=1)")
            raise ValueError(f"{path}: not a table of numbers: {msg}{hint}; {expected}") \
                from None
        if data.size == 0:
            raise ValueError(f"{path}: holds no points; {expected}")
        if data.shape[1] < 2:
            raise ValueError(f"{path}: need two columns, got shape {data.shape}")
        if not np.all(np.isfinite(data[:, :2])):
            i = int(np.flatnonzero(~np.all(np.isfinite(data[:, :2]), axis=1))[0])
            raise ValueError(f"{path}: row {i + 1} of the data is not finite: "
                             f"{data[i, :2].tolist()}")
        kw.setdefault("name", str(path).replace("\\", "/").rsplit("/", 1)[-1])
        try:
            return cls.from_points(data[:, :2], polar=polar, unit=unit, **kw)
        except ValueError as exc:
            if type(exc) not in (ValueError, ModelError) or not named:
                raise
            raise type(exc)(f"{path}: {exc}") from None

    def to_fourier(self, harmonics: int = HARMONICS_MAX, *, taper: bool = False,
                   samples: int = 8192) -> "Chainring":
        """This ring as a Fourier ring of ``harmonics`` harmonics (same rotation ``phi``): the
        discrete Fourier transform of the exact support function at ``samples`` directions
        (an ellipse converges geometrically; a superellipse with exponents < 1 slowly, then
        ``taper=True`` keeps the truncated series convex)."""
        harmonics = V.integer("harmonics", harmonics, lo=0, hi=HARMONICS_MAX)
        samples = V.integer("samples", samples, lo=4 * harmonics + 4, hi=1 << 20)
        psi = self.phi + 2 * np.pi * np.arange(samples) / samples
        h, _ = _core.ring_support(self.params, psi)
        coef = _fourier_fit(h, harmonics)
        if taper:
            sig = _jackson_taper(harmonics)
            coef[1::2] *= sig[1:]
            coef[2::2] *= sig[1:]
        return Chainring(coef[0], coef[0], phi=self.phi, teeth=self.teeth, pitch=self.pitch,
                         name=self.name, support=tuple(coef), note=self.note,
                         normalize=self.normalize)

    # ------------------------------------------------------------------ helpers
    @property
    def kind(self) -> str:
        """"superellipse" (eq. 2) or "fourier" (support-function series)."""
        return "fourier" if self.support else "superellipse"

    @property
    def harmonics(self) -> int:
        """Number of harmonics K of a Fourier ring (0 for a superellipse)."""
        return (len(self.support) - 1) // 2 if self.support else 0

    @property
    def support_cos(self) -> np.ndarray:
        """Fourier kind: cosine coefficients a_0..a_K of the support function [m]."""
        c = np.asarray(self.support, float)
        return np.r_[c[:1], c[1::2]] if c.size else c

    @property
    def support_sin(self) -> np.ndarray:
        """Fourier kind: sine coefficients b_1..b_K of the support function [m]."""
        return np.asarray(self.support, float)[2::2]

    @property
    def params(self):
        """What the C core takes: (a, b, n1, n2, phi) for a superellipse, a dict
        {"cos", "sin", "phi"} for a Fourier ring."""
        if self.support:
            return {"cos": self.support_cos.tolist(), "sin": self.support_sin.tolist(),
                    "phi": self.phi}
        return (self.a, self.b, self.n1, self.n2, self.phi)

    def check_mode(self, mode: str) -> str:
        """Validate a radius mode for this ring: "paper" needs the superellipse (eq. 2)."""
        mode = V.choice("mode", mode, RADIUS_MODES)
        if mode == "paper" and self.support:
            raise ValueError(
                f"mode 'paper' (the distance to the curve point at parameter t of eq. 2) is "
                f"defined only for superellipse rings; {self.name or 'this ring'} is a general "
                f"(Fourier) ring: use mode='chainline', the exact chain-line radius")
        return mode

    @property
    def description(self) -> str:
        """What the ring is: ``note`` if given, else generated from the shape."""
        if self.note:
            return self.note
        if self.is_circular:
            return f"circular ring, {self.teeth} teeth, perimeter {self.perimeter * 1e3:.1f} mm"
        if self.kind == "superellipse":
            shape = ("ellipse" if self.n1 == 1.0 and self.n2 == 1.0
                     else f"superellipse (eq. 2) n1 = {self.n1:g}, n2 = {self.n2:g}")
        else:
            shape = (f"general convex ring, support function of {self.harmonics} "
                     f"harmonic{'' if self.harmonics == 1 else 's'}, "
                     + ("centrally symmetric" if self.centrally_symmetric
                        else "not centrally symmetric"))
        return (f"{shape}; ratio Dmax/Dmin {self.ratio:.4f} (Rotor ovality "
                f"{100 * self.ovality:.1f} %); largest effective radius (slowest crank) at crank "
                f"angle {self.orientation_deg:.1f} deg (= Rotor orientation); perimeter "
                f"{self.perimeter * 1e3:.2f} mm")

    def with_(self, **changes) -> "Chainring":
        """A copy with some fields replaced (and the perimeter normalized again)."""
        names = tuple(f.name for f in dataclasses.fields(self))
        bad = [k for k in changes if k not in names]
        if bad:
            raise TypeError(f"Chainring.with_() got unknown field(s) {', '.join(map(repr, bad))}; "
                            f"fields: {', '.join(names)}")
        return dataclasses.replace(self, **changes)

    def describe(self, mode: str = "chainline", run_angle_deg: float = 0.0) -> dict:
        """Descriptors in SI units: perimeter [m], widths Dmax/Dmin [m] and ratio, extreme
        effective radii [m] and the crank angles [rad] where they occur, mean radius [m]."""
        mode = self.check_mode(mode)
        run = math.radians(_angle_deg("run_angle_deg", run_angle_deg))
        return _core.ring_describe(self.params, mode=mode, run_angle=run)

    @property
    def _desc(self) -> dict:
        d = self.__dict__.get("_desc_cache")
        if d is None:
            d = self.describe()
            object.__setattr__(self, "_desc_cache", d)
        return d

    @property
    def perimeter(self) -> float:
        """Perimeter of the pitch curve [m]."""
        return self._desc["perimeter"]

    @property
    def ratio(self) -> float:
        """Dmax / Dmin, the paper's "eccentricity" (widths between parallel tangents)."""
        return self._desc["ratio"]

    @property
    def ovality(self) -> float:
        """Rotor-style ovality, ratio - 1."""
        return self.ratio - 1.0

    @property
    def is_circular(self) -> bool:
        """True for a circle centred on the crank axle (a = b, n1 = n2 = 1; Fourier kind: every
        harmonic below 1e-9 a_0), i.e. a constant effective radius.  An eccentric circle is
        not."""
        if self.support:
            return bool(np.all(np.abs(self.support[1:]) <= _COEF_ZERO * self.support[0]))
        return self.n1 == 1.0 and self.n2 == 1.0 and abs(self.a - self.b) <= 1e-15 * self.a

    @property
    def centrally_symmetric(self) -> bool:
        """True if the ring is symmetric about the crank axle (h(psi + pi) = h(psi)), so both
        cranks see the same effective-radius profile half a revolution apart: every shape of
        eq. (2); a Fourier ring whose odd harmonics are all below 1e-9 a_0."""
        if self.support:
            c = np.asarray(self.support)
            k = np.repeat(np.arange(1, self.harmonics + 1), 2)
            return bool(np.all(np.abs(c[1:][k % 2 == 1]) <= _COEF_ZERO * c[0]))
        return True

    @property
    def orientation_deg(self) -> float:
        """Crank angle of the slowest crank speed (largest effective radius, chainline mode) [deg]:
        the orientation of the major axis counterclockwise from the crank arm.  In [0, 180) for a
        centrally symmetric ring (it is slowest again 180 deg later); NaN for a circle."""
        if self.is_circular:
            return float("nan")
        th = math.degrees(self._desc["theta_rmax"])
        period = 180.0 if self.centrally_symmetric else 360.0
        th %= period
        return 0.0 if period - th < 1e-9 else th

    @property
    def r_min(self) -> float:
        """Smallest effective radius (chainline) [m]."""
        return self._desc["r_min"]

    @property
    def r_max(self) -> float:
        """Largest effective radius (chainline) [m]."""
        return self._desc["r_max"]

    @property
    def speed_ratio(self) -> float:
        """omega_max / omega_min = r_max / r_min (chainline)."""
        return self.r_max / self.r_min

    # ------------------------------------------------------------------ geometry
    def radius(self, theta, mode: str = "chainline", *, derivative: bool = False,
               run_angle_deg: float = 0.0):
        """Effective radius [m] at crank angle(s) ``theta`` [rad] (see the module docstring for
        the modes); with ``derivative=True`` also dr/dtheta [m/rad]."""
        mode = self.check_mode(mode)
        run = math.radians(_angle_deg("run_angle_deg", run_angle_deg))
        th = V.real_array("theta", theta)
        r, dr = _core.ring_radius(self.params, th.ravel(), mode=mode, run_angle=run)
        r, dr = r.reshape(th.shape), dr.reshape(th.shape)
        if th.ndim == 0:
            r, dr = float(r), float(dr)
        return (r, dr) if derivative else r

    def outline(self, n: int = 720) -> np.ndarray:
        """``n`` points (n, 2) of the pitch curve in the ring frame [m] (x along the crank arm,
        y 90 deg counterclockwise from it, seen from the drive side), counterclockwise, at equal
        steps of the curve parameter t (Fourier kind: of the normal direction)."""
        n = V.integer("n", n, lo=3)
        t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
        p, _ = _core.ring_points(self.params, t)
        return p

    def outline_world(self, n: int = 720, crank_angle_deg: float = 0.0) -> np.ndarray:
        """Pitch curve (n, 2) [m] in the drive-side view (x forward, y up) with the right crank
        at ``crank_angle_deg``."""
        p = self.outline(n)
        ang = math.radians(90.0 - _angle_deg("crank_angle_deg", crank_angle_deg))
        c, s = math.cos(ang), math.sin(ang)
        return p @ np.array([[c, s], [-s, c]])

    # ------------------------------------------------------------------ kinematics
    def crank_kinematics(self, cadence_rpm: float, n: int = 360, mode: str = "chainline", *,
                         nodes: int = 512, run_angle_deg: float = 0.0) -> CrankKinematics:
        """Crank motion over one revolution at ``n`` equally spaced crank angles from 0.

        ``omega = omega_c r_c / r`` and ``alpha = -omega^2 r' / r`` are evaluated from the
        interpolated radius table (``nodes`` per revolution, cubic Hermite with exact slopes)
        that the simulation uses; ``time`` is its exact integral.
        """
        cadence_rpm = _cadence(cadence_rpm)
        n = V.integer("n", n, lo=2)
        mode = self.check_mode(mode)
        nodes = V.integer("nodes", nodes, lo=16, hi=8192)
        run = math.radians(_angle_deg("run_angle_deg", run_angle_deg))
        theta = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
        kw = dict(mode=mode, run_angle=run, nodes=nodes, theta0=0.0)
        t = _core.crank_time(self.params, cadence_rpm, theta, **kw)
        th, w, al = _core.crank_motion(self.params, cadence_rpm, t, **kw)
        info = _core.crank_info(self.params, cadence_rpm, **kw)
        return CrankKinematics(theta=theta, time=t, omega=w, alpha=al,
                               radius=info["chain_speed"] / w, period=info["period"],
                               omega_c=info["omega_c"], r_c=info["r_c"],
                               cadence_rpm=cadence_rpm, mode=mode)

    def crank_motion(self, t, cadence_rpm: float, mode: str = "chainline", *,
                     theta0_deg: float = 0.0, nodes: int = 512, run_angle_deg: float = 0.0):
        """Crank angle [rad, unwrapped], angular velocity [rad/s] and acceleration [rad/s^2] at
        time(s) ``t`` [s], starting at ``theta0_deg`` at t = 0: theta(t) of the simulation."""
        cadence_rpm = _cadence(cadence_rpm)
        mode = self.check_mode(mode)
        nodes = V.integer("nodes", nodes, lo=16, hi=8192)
        run = math.radians(_angle_deg("run_angle_deg", run_angle_deg))
        # theta0_deg is an angle (bounded by ANGLE_MAX_DEG): the motion is computed from its
        # exact reduction modulo 360 and the whole turns are added back to the unwrapped theta
        th0_deg = _angle_deg("theta0_deg", theta0_deg)
        turns = math.radians(V.real("theta0_deg", theta0_deg) - th0_deg)  # 2 pi k (exact k)
        tt = V.real_array("t", t)
        th, w, al = _core.crank_motion(self.params, cadence_rpm, tt.ravel(), mode=mode,
                                       run_angle=run, nodes=nodes,
                                       theta0=math.radians(th0_deg))
        if turns:
            th = th + turns
        shp = tt.shape
        return th.reshape(shp), w.reshape(shp), al.reshape(shp)

    def crank_time(self, theta, cadence_rpm: float, mode: str = "chainline", *,
                   nodes: int = 512, run_angle_deg: float = 0.0):
        """Time [s] the crank needs to turn from crank angle 0 to (unwrapped) ``theta`` [rad]."""
        cadence_rpm = _cadence(cadence_rpm)
        mode = self.check_mode(mode)
        nodes = V.integer("nodes", nodes, lo=16, hi=8192)
        run = math.radians(_angle_deg("run_angle_deg", run_angle_deg))
        th = V.real_array("theta", theta)
        t = _core.crank_time(self.params, cadence_rpm, th.ravel(), mode=mode, run_angle=run,
                             nodes=nodes, theta0=0.0)
        return t.reshape(th.shape)

    def summary(self, cadence_rpm: float = 90.0) -> str:
        """A few human-readable lines describing the ring."""
        ck = self.crank_kinematics(cadence_rpm)
        ori = "-" if self.is_circular else f"{self.orientation_deg:.1f} deg"
        if self.support:
            sym = ("centrally symmetric" if self.centrally_symmetric
                   else "not centrally symmetric: the left crank sees another profile")
            return "\n".join([
                f"{self.name or 'chainring'}",
                f"  kind               support-function series, {self.harmonics} "
                f"harmonic{'' if self.harmonics == 1 else 's'}, {sym}",
                f"  perimeter          {self.perimeter * 1e3:.3f} mm ({self.teeth} teeth x "
                f"{self.pitch * 1e3:g} mm)",
                f"  ratio Dmax/Dmin    {self.ratio:.4f}  (ovality {100 * self.ovality:.1f} %)",
                f"  largest radius at  crank angle {ori} (slowest crank)",
                f"  effective radius   {self.r_min * 1e3:.2f} .. {self.r_max * 1e3:.2f} mm "
                f"(mean {ck.r_c * 1e3:.2f} mm)",
                f"  crank speed at {cadence_rpm:g} rpm  {ck.speed_ratio.min():.3f} .. "
                f"{ck.speed_ratio.max():.3f} x mean; |alpha| <= {np.abs(ck.alpha).max():.1f} "
                f"rad/s^2",
            ])
        lines = [
            f"{self.name or 'chainring'}",
            f"  perimeter          {self.perimeter * 1e3:.3f} mm ({self.teeth} teeth x "
            f"{self.pitch * 1e3:g} mm)",
            f"  ratio Dmax/Dmin    {self.ratio:.4f}  (ovality {100 * self.ovality:.1f} %)",
            f"  major axis         {ori} counterclockwise from the crank arm",
            f"  effective radius   {self.r_min * 1e3:.2f} .. {self.r_max * 1e3:.2f} mm "
            f"(mean {ck.r_c * 1e3:.2f} mm)",
            f"  crank speed at {cadence_rpm:g} rpm  {ck.speed_ratio.min():.3f} .. "
            f"{ck.speed_ratio.max():.3f} x mean; |alpha| <= {np.abs(ck.alpha).max():.1f} rad/s^2",
        ]
        return "\n".join(lines)

    def __repr__(self) -> str:
        if self.support:
            return (f"Chainring.from_support(K={self.harmonics}, phi_deg="
                    f"{math.degrees(self.phi):.6g}, teeth={self.teeth}"
                    + (f", name={self.name!r})" if self.name else ")"))
        if self.is_circular:
            return f"Chainring.circular(teeth={self.teeth})"
        return (f"Chainring(a={self.a:.6g}, b={self.b:.6g}, n1={self.n1:g}, n2={self.n2:g}, "
                f"phi_deg={math.degrees(self.phi):.6g}, teeth={self.teeth}"
                + (f", name={self.name!r})" if self.name else ")"))


def paper_optimum(cadence_rpm: int) -> Chainring:
    """The optimal ring of Rankin & Neptune (2008) at 60, 90 or 120 rpm as an ellipse (Table 1
    and Results: ratio 1.35 / 1.29 / 1.24, major axis 84.9 / 91.8 / 91.9 deg counterclockwise
    from the crank arm).  The paper reports the optimal shapes as "elliptical" and gives no
    exponents, so n1 = n2 = 1."""
    table = {60: (1.35, 84.9), 90: (1.29, 91.8), 120: (1.24, 91.9)}
    if isinstance(cadence_rpm, bool) or not isinstance(cadence_rpm, numbers.Real):
        raise TypeError(f"cadence_rpm must be one of 60, 90, 120 (the paper's), got "
                        f"{cadence_rpm!r} ({type(cadence_rpm).__name__})")
    if cadence_rpm not in table:
        raise ValueError(f"cadence_rpm must be one of 60, 90, 120 (the paper's), got "
                         f"{cadence_rpm!r}")
    ratio, ori = table[cadence_rpm]
    return Chainring.ellipse(ratio, ori, name=f"Rankin & Neptune {cadence_rpm} rpm optimum")
