"""Manufacturable export of a chainring: its pitch curve with the chain's roller seats spaced at
the chain pitch along it, as SVG (``export_svg``) or DXF (``export_dxf``, via ezdxf), in mm.

Drawing frame (the ring frame of :mod:`chainopt.chainring`): seen from the drive side, origin at
the bolt-circle centre (the crank axle), x along the right crank arm (centre -> pedal), y 90 deg
counterclockwise from it.  Marked: the pitch curve (closed polyline, uniform in arc length), the
roller seats (tooth gaps: where the chain's roller centres sit) and the tooth centres halfway
between them, the bolt-circle centre, the crank-arm direction, the direction of the largest
effective radius (the ring's orientation), optionally a bolt circle; and the numbers a maker needs
(teeth, pitch, perimeter, ratio, orientation, r_min, r_max) as text in the file (SVG ``<text>``
and ``<metadata>``; DXF MTEXT and header custom properties).  Both functions return those numbers
as a dict (:func:`tooth_layout` returns the geometry without writing a file).

Tooth spacing ``pitch_line``:

``"arc"`` (default, the model's)
    seats at equal arc lengths ``pitch`` along the pitch curve, whose perimeter is
    ``teeth * pitch`` -- the constraint of Rankin & Neptune (2008) that every ring in chainopt
    satisfies;
``"chord"``
    seats with equal straight-line distances ``pitch`` between neighbours, as a real chain's
    roller centres lie on a polygon of pitch-length sides: the ring is enlarged until ``teeth``
    such chords, walked from the first seat, close the polygon (bisection on the scale; for a
    42-tooth circle this gives the standard pitch-circle diameter p / sin(180 deg / N) =
    169.95 mm instead of the perimeter-equivalent 169.79 mm).  The mean gearing then differs
    from the model's by that scale (reported).

A ring whose perimeter is not a whole number of pitches cannot mesh with the chain all the way
round.  ``fit="scale"`` (default) scales it to the nearest whole number of teeth (at least 10) and
reports the factor (``"scale"`` in the result); ``fit="error"`` raises instead.

Drawings have at most :data:`EXPORT_TEETH_MAX` teeth (200): the largest chainrings made have
about 130 (most road and track rings 34-64), and the drawing's work grows with the teeth (a
200-tooth DXF takes seconds, the chord spacing tens of seconds), so a larger count is taken for
a mistake and rejected with a ValueError before any drawing work.

``export_csv`` writes the pitch curve alone as comma-separated (x, y) points in mm, the format
:meth:`chainopt.Chainring.from_file` reads back (``chainopt compare --rings ring.csv``).
"""

from __future__ import annotations

import json
import math
import os
import xml.sax.saxutils as xs

import numpy as np

from . import _core
from . import _validate as V
from .chainring import Chainring, _angle_deg

#: Roller diameter of a 1/2-inch bicycle chain [mm] (literature notes 5.1: 7.6-7.75 mm).
ROLLER_DIAMETER_MM = 7.75
#: Samples of the arc-length table (a power of two).
_NTABLE = 1 << 16
#: Most teeth a drawing may have (see the module docstring): the largest chainrings made have
#: about 130.
EXPORT_TEETH_MAX = 200


# ---------------------------------------------------------------------------------------------
# Arc length along the pitch curve
# ---------------------------------------------------------------------------------------------
def _fourier_arc(ring: Chainring, psi: np.ndarray) -> np.ndarray:
    """Exact arc length [m] from psi = 0 to psi along a Fourier ring: ds/dpsi = h + h'' (the
    radius of curvature), so s(psi) = int_0^psi h + h'(psi) - h'(0), with
    int h = a_0 psi + sum_k (a_k sin kq - b_k cos kq) / k evaluated between the limits
    (q = psi - phi; derived from the series of chainopt.chainring)."""
    a, b = ring.support_cos, ring.support_sin
    k = np.arange(1, ring.harmonics + 1)

    def prim(p):
        q = np.subtract.outer(p, ring.phi)
        kq = np.multiply.outer(q, k)
        ih = a[0] * p + (np.sin(kq) * (a[1:] / k) - np.cos(kq) * (b / k)).sum(axis=-1)
        dh = (k * (b * np.cos(kq) - a[1:] * np.sin(kq))).sum(axis=-1)
        return ih + dh

    return prim(psi) - prim(np.zeros_like(psi))


def _chord_table(ring: Chainring, n: int) -> tuple:
    """(t, s, p): n + 1 equal steps of the curve parameter over one turn, the arc length from
    t = 0 by the chord sum with one Richardson step against the sum over every other point (the
    chord error of a smooth curve is O(step^2)), and the points (every other one of the 2n)."""
    t = np.linspace(0.0, 2 * np.pi, 2 * n + 1)
    p, _ = _core.ring_points(ring.params, t)
    s_fine = np.r_[0.0, np.cumsum(np.hypot(*np.diff(p, axis=0).T))]
    s_coarse = np.r_[0.0, np.cumsum(np.hypot(*np.diff(p[::2], axis=0).T))]
    return t[::2], s_fine[::2] + (s_fine[::2] - s_coarse) / 3.0, p[::2]


class _ArcTable:
    """Curve parameter t <-> arc length s on a ring (t as in Chainring.outline).  Fourier kind:
    exact s(t) on 4096 steps, the inverse by interpolation and Newton steps on the exact s.
    Superellipse: the Richardson chord table on 2^15 steps; the inverse inside a step by
    bisection on the chord from the step's start (chord and arc differ there by
    step^3 / (24 rho^2), negligible), which stays exact where an exponent < 1 makes the speed
    |dp/dt| singular."""

    def __init__(self, ring: Chainring):
        self.ring = ring
        if ring.support:
            t = np.linspace(0.0, 2 * np.pi, 4097)
            s = _fourier_arc(ring, t)
            p = None
        else:
            t, s, p = _chord_table(ring, _NTABLE // 2)
        self.t, self.s, self.p = t, s, p
        self.length = float(s[-1])

    def t_at(self, s: np.ndarray) -> np.ndarray:
        """Curve parameter(s) at arc length(s) s [m] (wrapped into one turn)."""
        s = np.mod(s, self.length)
        params = self.ring.params
        if self.ring.support:
            t = np.interp(s, self.s, self.t)
            for _ in range(4):  # Newton on the exact s(t), ds/dt = |dp/dt| = h + h''
                _, dp = _core.ring_points(params, t)
                t = t - (_fourier_arc(self.ring, t) - s) / np.hypot(dp[:, 0], dp[:, 1])
            return t
        i = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, len(self.s) - 2)
        lo, hi = self.t[i].copy(), self.t[i + 1].copy()
        want = s - self.s[i]
        p0 = self.p[i]
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            q, _ = _core.ring_points(params, mid)
            short = np.hypot(q[:, 0] - p0[:, 0], q[:, 1] - p0[:, 1]) < want
            lo = np.where(short, mid, lo)
            hi = np.where(short, hi, mid)
        return 0.5 * (lo + hi)

    def s_at(self, t: np.ndarray) -> np.ndarray:
        """Arc length(s) [m] from t = 0 to the curve parameter(s) t in [0, 2 pi] (superellipse:
        the table's arc to the step's start plus the chord from there, the inverse of t_at)."""
        t = np.asarray(t, float)
        if self.ring.support:
            return _fourier_arc(self.ring, t)
        i = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 2)
        q, _ = _core.ring_points(self.ring.params, t)
        return self.s[i] + np.hypot(q[:, 0] - self.p[i, 0], q[:, 1] - self.p[i, 1])


def _polar_start(ring: Chainring, table: _ArcTable, angle_deg: float) -> float:
    """Arc length from t = 0 to the curve point in the polar direction ``angle_deg`` (ring
    frame): the polar angle increases along a convex curve around an interior point, so the
    crossing is found on the table and refined by bisection."""
    target = math.radians(angle_deg) % (2 * np.pi)
    p, _ = _core.ring_points(ring.params, table.t)
    ang = np.unwrap(np.arctan2(p[:, 1], p[:, 0]))
    ang -= ang[0]
    a0 = math.atan2(p[0, 1], p[0, 0]) % (2 * np.pi)
    rel = (target - a0) % (2 * np.pi)
    i = int(np.clip(np.searchsorted(ang, rel) - 1, 0, len(ang) - 2))
    lo, hi = table.t[i], table.t[i + 1]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        q, _ = _core.ring_points(ring.params, np.array([mid]))
        am = (math.atan2(q[0, 1], q[0, 0]) - a0) % (2 * np.pi)
        if am > rel + np.pi:  # wrapped below zero
            am -= 2 * np.pi
        if am < rel:
            lo = mid
        else:
            hi = mid
    return float(table.s_at(np.array([0.5 * (lo + hi)]))[0])


# ---------------------------------------------------------------------------------------------
# Layout
# ---------------------------------------------------------------------------------------------
def check_teeth(teeth) -> int:
    """``teeth`` (rounded to a whole number) if a drawing may have that many
    (<= :data:`EXPORT_TEETH_MAX`), else ValueError naming the number and the limit."""
    n = V.real("teeth", teeth)
    if not n <= EXPORT_TEETH_MAX + 0.5:
        raise ValueError(f"the ring has {n:.6g} teeth; drawings are limited to EXPORT_TEETH_MAX = "
                         f"{EXPORT_TEETH_MAX} teeth (the largest chainrings made have about 130)")
    return max(10, int(round(n)))


def _fitted_ring(ring: Chainring, fit: str) -> tuple:
    """(ring with a whole number of teeth, scale factor, teeth)."""
    perim = ring.perimeter
    n_exact = perim / ring.pitch
    check_teeth(n_exact)
    n = max(10, int(round(n_exact)))
    if abs(n_exact - n) <= 1e-9 * n and ring.normalize:
        return ring, 1.0, n
    if fit == "error" and abs(n_exact - n) > 1e-9 * n:
        raise ValueError(f"the ring's perimeter {perim * 1e3:.4f} mm is {n_exact:.4f} chain "
                         f"pitches ({ring.pitch * 1e3:g} mm), not a whole number: it cannot mesh "
                         f"all the way round; pass fit='scale' to scale it to {n} teeth")
    scaled = ring.with_(teeth=n, normalize=True)
    return scaled, scaled.perimeter / perim, n


def _scaled(ring: Chainring, factor: float) -> Chainring:
    """The ring enlarged by ``factor`` (size kept as given: normalize=False)."""
    if ring.support:
        return ring.with_(support=tuple(factor * c for c in ring.support), normalize=False)
    return ring.with_(a=ring.a * factor, b=ring.b * factor, normalize=False)


class _Walker:
    """Points of a ring at arc lengths: two turns of a 2^15-step Richardson chord table, linear
    interpolation between its points (error ~ step^2 / (8 radius of curvature) < 1e-11 m)."""

    def __init__(self, ring: Chainring, table: _ArcTable):
        _, s, p = _chord_table(ring, _NTABLE // 2)
        s = s * (table.length / s[-1])  # the two tables agree to ~1e-12; use one length
        self.length = table.length
        self.s = np.ascontiguousarray(np.r_[s, s[1:] + table.length])
        self.px = np.ascontiguousarray(np.r_[p[:, 0], p[1:, 0]])
        self.py = np.ascontiguousarray(np.r_[p[:, 1], p[1:, 1]])
        self.p = np.c_[self.px, self.py]

    def at(self, s: float) -> np.ndarray:
        """The point at arc length s: cubic Lagrange interpolation through the four nearest
        table points (error ~ step^4 / rho^3)."""
        s = s % self.length
        i = int(np.clip(np.searchsorted(self.s, s) - 2, 0, len(self.s) - 4))
        xs = self.s[i:i + 4]
        w = np.ones(4)
        for a in range(4):
            for b in range(4):
                if a != b:
                    w[a] *= (s - xs[b]) / (xs[a] - xs[b])
        return np.array([w @ self.px[i:i + 4], w @ self.py[i:i + 4]])

    def walk(self, s0: float, n: int, chord: float) -> np.ndarray:
        """Arc positions of n + 1 points from s0, each the next point along the curve at the
        straight distance ``chord`` from the previous one (the distance from a point of a convex
        curve grows monotonically along it, up to the far side)."""
        out = [s0]
        s = s0
        for _ in range(n):
            p0 = self.at(s)
            base = s - (s % self.length)
            sl = s % self.length
            i0 = int(np.searchsorted(self.s, sl))
            i1 = int(np.searchsorted(self.s, sl + 3.0 * chord)) + 1
            d = np.hypot(self.p[i0:i1, 0] - p0[0], self.p[i0:i1, 1] - p0[1])
            j = int(np.argmax(d >= chord))
            if d[j] < chord:
                raise RuntimeError("chord walk: no point at the pitch distance")
            if j == 0:
                snew = self.s[i0]
            else:
                w = (chord - d[j - 1]) / (d[j] - d[j - 1])
                snew = self.s[i0 + j - 1] + w * (self.s[i0 + j] - self.s[i0 + j - 1])
            for _ in range(3):  # secant steps on the interpolated curve, |d'(s)| ~ 1
                q = self.at(snew)
                dq = math.hypot(q[0] - p0[0], q[1] - p0[1])
                q2 = self.at(snew + 1e-7)
                slope = (math.hypot(q2[0] - p0[0], q2[1] - p0[1]) - dq) / 1e-7
                snew -= (dq - chord) / slope
            s = base + snew
            out.append(s)
        return np.array(out)


def tooth_layout(ring: Chainring, *, first_seat_deg: float = 0.0, fit: str = "scale",
                 pitch_line: str = "arc", points_per_tooth: int = 50) -> dict:
    """The exported geometry without writing a file (see the module docstring).

    ``first_seat_deg``: polar direction (ring frame, counterclockwise from the crank arm) of the
    first roller seat (an angle: reduced modulo 360 exactly, rejected beyond
    ``chainring.ANGLE_MAX_DEG``, as ``bolt_offset_deg`` of the drawings).  Returns a dict: ``ring`` (the ring drawn, after any scaling), ``teeth``,
    ``pitch_mm``, ``scale`` (drawn size / given size), ``pitch_line``, ``perimeter_mm``
    (pitch-curve length), ``seats_mm`` (teeth, 2), ``seat_t`` (their curve parameters) and
    ``seat_s_mm`` (their arc positions from the curve's parameter origin), ``tips_mm`` and
    ``tip_t`` (tooth centres, halfway in arc length), ``curve_mm``
    (points, 2) the closed polyline (uniform in arc length, first point = first seat),
    ``chord_mm`` the straight distances between neighbouring seats, ``first_seat_deg``."""
    if not isinstance(ring, Chainring):
        raise TypeError(f"ring must be a chainopt.Chainring, got {type(ring).__name__}")
    V.choice("fit", fit, ("scale", "error"))
    V.choice("pitch_line", pitch_line, ("arc", "chord"))
    first = _angle_deg("first_seat_deg", first_seat_deg)
    ppt = V.integer("points_per_tooth", points_per_tooth, lo=4, hi=2000)
    ring2, scale, n = _fitted_ring(ring, fit)
    table = _ArcTable(ring2)
    s0 = _polar_start(ring2, table, first)
    if pitch_line == "chord":
        # enlarge by sigma until n chords of one pitch close the polygon: the walk of chords
        # pitch / sigma on the given ring must cover exactly one perimeter (it covers more at
        # sigma = 1, since a chord is shorter than its arc, and less as sigma grows)
        wk = _Walker(ring2, table)
        cover = lambda sg: wk.walk(s0, n, ring2.pitch / sg)[-1] - s0  # noqa: E731
        lo_s, hi_s = 1.0, 1.0 + 1.0 / n
        while cover(hi_s) > table.length:
            hi_s = 1.0 + 2.0 * (hi_s - 1.0)
        for _ in range(44):  # relative precision of sigma ~ 1e-15
            mid = 0.5 * (lo_s + hi_s)
            if cover(mid) > table.length:
                lo_s = mid
            else:
                hi_s = mid
        sigma = 0.5 * (lo_s + hi_s)
        ring2 = _scaled(ring2, sigma)
        scale *= sigma
        table = _ArcTable(ring2)
        s0 *= sigma
        wk = _Walker(ring2, table)
        s_seat = wk.walk(s0, n - 1, ring2.pitch)
        s_next = np.r_[s_seat[1:], s0 + table.length]
        s_tip = 0.5 * (s_seat + s_next)
    else:
        s_seat = s0 + table.length * np.arange(n) / n
        s_tip = s_seat + 0.5 * table.length / n
    length = table.length
    t_seat = table.t_at(s_seat)
    t_tip = table.t_at(s_tip)
    t_curve = table.t_at(s0 + length * np.arange(n * ppt) / (n * ppt))
    seats = _core.ring_points(ring2.params, t_seat)[0] * 1e3
    tips = _core.ring_points(ring2.params, t_tip)[0] * 1e3
    curve = _core.ring_points(ring2.params, t_curve)[0] * 1e3
    chord = np.hypot(*(np.roll(seats, -1, axis=0) - seats).T)
    return {"ring": ring2, "teeth": n, "pitch_mm": ring2.pitch * 1e3, "scale": scale,
            "pitch_line": pitch_line, "perimeter_mm": length * 1e3, "seats_mm": seats,
            "seat_s_mm": np.mod(s_seat, length) * 1e3, "seat_t": t_seat, "tip_t": t_tip,
            "tips_mm": tips,
            "curve_mm": curve, "chord_mm": chord, "first_seat_deg": first}


def _info(ring: Chainring, lay: dict, fmt: str, path: str) -> dict:
    r2 = lay["ring"]
    sc = lay["scale"]
    circ = r2.is_circular
    return {
        "format": fmt, "path": path, "name": ring.name or "chainring", "kind": r2.kind,
        "teeth": lay["teeth"], "pitch_mm": lay["pitch_mm"], "pitch_line": lay["pitch_line"],
        "perimeter_mm": lay["perimeter_mm"], "ratio": r2.ratio,
        "ovality_percent": 100.0 * r2.ovality,
        "orientation_deg": None if circ else r2.orientation_deg,
        "r_min_mm": r2.r_min * 1e3, "r_max_mm": r2.r_max * 1e3,
        "speed_ratio": r2.speed_ratio, "centrally_symmetric": r2.centrally_symmetric,
        "scale": sc, "source_perimeter_mm": ring.perimeter * 1e3,
        "first_seat_deg": lay["first_seat_deg"],
        "seat_spacing_mm": lay["perimeter_mm"] / lay["teeth"],
        "chord_min_mm": float(lay["chord_mm"].min()), "chord_max_mm": float(lay["chord_mm"].max()),
        "roller_diameter_mm": ROLLER_DIAMETER_MM,
        "frame": ("drive-side view; origin at the bolt-circle centre (crank axle); x along the "
                  "right crank arm; y 90 deg counterclockwise; mm"),
        "orientation_convention": ("crank angle of the largest effective radius (slowest crank), "
                                   "counterclockwise from the crank arm in the ring frame = Rotor "
                                   "orientation; ovality = ratio - 1"),
        "description": ring.description,
        "seats_mm": lay["seats_mm"].tolist(), "tips_mm": lay["tips_mm"].tolist(),
    }


def _text_lines(info: dict) -> list:
    ori = "-" if info["orientation_deg"] is None else f"{info['orientation_deg']:.2f} deg"
    lines = [
        f"{info['name']}",
        f"teeth {info['teeth']}, chain pitch {info['pitch_mm']:g} mm ({info['pitch_line']} "
        f"spacing {info['seat_spacing_mm']:.4f} mm)",
        f"pitch-curve perimeter {info['perimeter_mm']:.4f} mm",
        f"ratio Dmax/Dmin {info['ratio']:.4f} (ovality {info['ovality_percent']:.2f} %)",
        f"orientation {ori} (largest radius, CCW from crank arm = Rotor orientation)",
        f"r_min {info['r_min_mm']:.3f} mm, r_max {info['r_max_mm']:.3f} mm",
        "drive side view; origin = bolt-circle centre; x = crank arm; units mm",
    ]
    if abs(info["scale"] - 1.0) > 1e-12:
        lines.append(f"scaled by {info['scale']:.8f} from perimeter "
                     f"{info['source_perimeter_mm']:.4f} mm")
    return lines


def _marks(info: dict, bcd_mm, bolts, bolt_offset_deg) -> dict:
    r_max = info["r_max_mm"]
    arm = r_max + 20.0
    ori = info["orientation_deg"]
    rays = []
    if ori is not None:
        for a in ([ori, ori + 180.0] if info["centrally_symmetric"] else [ori]):
            rays.append((math.cos(math.radians(a)) * (r_max + 8.0),
                         math.sin(math.radians(a)) * (r_max + 8.0)))
    holes = []
    if bcd_mm is not None:
        for k in range(bolts):
            a = math.radians(bolt_offset_deg + 360.0 * k / bolts)
            holes.append((0.5 * bcd_mm * math.cos(a), 0.5 * bcd_mm * math.sin(a)))
    return {"arm": arm, "rays": rays, "holes": holes}


def _check_bcd(bcd_mm, bolts, bolt_offset_deg):
    if bcd_mm is not None:
        bcd_mm = V.real("bcd_mm", bcd_mm, lo=0, lo_open=True)
    bolts = V.integer("bolts", bolts, lo=1, hi=12)
    bolt_offset_deg = _angle_deg("bolt_offset_deg", bolt_offset_deg)
    return bcd_mm, bolts, bolt_offset_deg


# ---------------------------------------------------------------------------------------------
# SVG
# ---------------------------------------------------------------------------------------------
def _drawing(ring, path, fmt, first_seat_deg, fit, pitch_line, points_per_tooth, bcd_mm, bolts,
             bolt_offset_deg) -> tuple:
    """The checked bolt-circle diameter, the tooth layout, the numbers and the marks both
    drawings are made of."""
    bcd_mm, bolts, bolt_offset_deg = _check_bcd(bcd_mm, bolts, bolt_offset_deg)
    lay = tooth_layout(ring, first_seat_deg=first_seat_deg, fit=fit, pitch_line=pitch_line,
                       points_per_tooth=points_per_tooth)
    info = _info(ring, lay, fmt, path)
    return bcd_mm, lay, info, _marks(info, bcd_mm, bolts, bolt_offset_deg)


def export_svg(ring: Chainring, path, *, first_seat_deg: float = 0.0, fit: str = "scale",
               pitch_line: str = "arc", points_per_tooth: int = 50, bcd_mm=None,
               bolts: int = 5, bolt_offset_deg: float = 0.0) -> dict:
    """Write the ring as an SVG drawing in mm (1 user unit = 1 mm; y up inside the drawing
    group) to ``path``; returns the numbers (see :func:`tooth_layout` and the module
    docstring).  ``bcd_mm``: optionally draw a bolt circle of that diameter with ``bolts`` holes,
    the first ``bolt_offset_deg`` counterclockwise from the crank arm."""
    path = os.fspath(path)
    bcd_mm, lay, info, mk = _drawing(ring, path, "svg", first_seat_deg, fit, pitch_line,
                                     points_per_tooth, bcd_mm, bolts, bolt_offset_deg)
    lines = _text_lines(info)
    half = mk["arm"] + 12.0
    line_h = 5.0
    text_h = line_h * (len(lines) + 1)
    width, height = 2 * half, 2 * half + text_h
    f = lambda v: f"{v:.4f}"  # noqa: E731
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           f'<svg xmlns="http://www.w3.org/2000/svg" version="1.1" width="{f(width)}mm" '
           f'height="{f(height)}mm" viewBox="{f(-half)} {f(-half)} {f(width)} {f(height)}">',
           f"<title>{xs.escape(info['name'])}</title>",
           f"<desc>{xs.escape(' | '.join(lines))}</desc>",
           "<metadata>" + xs.escape(json.dumps({k: v for k, v in info.items()
                                                 if k not in ("seats_mm", "tips_mm")})) +
           "</metadata>",
           '<g id="drawing" transform="scale(1,-1)" fill="none" stroke="black" '
           'stroke-width="0.25">']
    d = "M " + " L ".join(f"{f(x)} {f(y)}" for x, y in lay["curve_mm"]) + " Z"
    out.append(f'<path id="pitch-curve" d="{d}"/>')
    out.append('<g id="roller-seats" stroke="blue">')
    for k, (x, y) in enumerate(lay["seats_mm"]):
        out.append(f'<circle id="seat-{k + 1}" cx="{f(x)}" cy="{f(y)}" '
                   f'r="{f(0.5 * ROLLER_DIAMETER_MM)}" stroke-dasharray="1,1"/>')
        out.append(f'<circle cx="{f(x)}" cy="{f(y)}" r="0.3" fill="blue"/>')
    out.append("</g>")
    out.append('<g id="tooth-centres" stroke="red">')
    for x, y in lay["tips_mm"]:
        out.append(f'<circle cx="{f(x)}" cy="{f(y)}" r="0.3" fill="red"/>')
    out.append("</g>")
    out.append('<g id="bolt-circle-centre">'
               '<line x1="-6" y1="0" x2="6" y2="0"/><line x1="0" y1="-6" x2="0" y2="6"/>'
               '<circle cx="0" cy="0" r="2"/></g>')
    arm = mk["arm"]
    out.append(f'<g id="crank-arm" stroke="green"><line x1="0" y1="0" x2="{f(arm)}" y2="0"/>'
               f'<polygon points="{f(arm)},0 {f(arm - 5)},2 {f(arm - 5)},-2" fill="green"/></g>')
    if mk["rays"]:
        out.append('<g id="orientation" stroke="gray" stroke-dasharray="3,2">')
        for x, y in mk["rays"]:
            out.append(f'<line x1="0" y1="0" x2="{f(x)}" y2="{f(y)}"/>')
        out.append("</g>")
    if bcd_mm is not None:
        out.append(f'<g id="bolt-circle" stroke="purple"><circle cx="0" cy="0" '
                   f'r="{f(0.5 * bcd_mm)}" stroke-dasharray="4,2"/>')
        for x, y in mk["holes"]:
            out.append(f'<circle cx="{f(x)}" cy="{f(y)}" r="1"/>')
        out.append("</g>")
    out.append("</g>")
    # labels (y down, outside the flipped group)
    out.append(f'<text x="{f(arm - 30)}" y="-2" font-size="3" font-family="sans-serif">crank arm'
               f'</text>')
    out.append('<text x="3" y="5" font-size="3" font-family="sans-serif">bolt-circle centre'
               '</text>')
    out.append('<g id="numbers" font-size="3.5" font-family="sans-serif">')
    for i, ln in enumerate(lines):
        out.append(f'<text x="{f(-half + 4)}" y="{f(half + line_h * (i + 1))}">'
                   f'{xs.escape(ln)}</text>')
    out.append("</g>")
    out.append("</svg>")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("\n".join(out) + "\n")
    return info


# ---------------------------------------------------------------------------------------------
# DXF
# ---------------------------------------------------------------------------------------------
def export_dxf(ring: Chainring, path, *, first_seat_deg: float = 0.0, fit: str = "scale",
               pitch_line: str = "arc", points_per_tooth: int = 50, bcd_mm=None,
               bolts: int = 5, bolt_offset_deg: float = 0.0) -> dict:
    """Write the ring as a DXF drawing (R2010, units mm) to ``path``; returns the numbers (see
    :func:`tooth_layout`).  Layers: PITCH_CURVE (closed LWPOLYLINE), ROLLER_SEATS (points and
    roller circles), TOOTH_CENTRES (points), CENTRE, CRANK_ARM, ORIENTATION, BOLT_CIRCLE (with
    ``bcd_mm``), TEXT (MTEXT with the numbers); the numbers are also header custom properties
    ("chainopt_teeth", "chainopt_perimeter_mm", ...)."""
    import ezdxf

    path = os.fspath(path)
    bcd_mm, lay, info, mk = _drawing(ring, path, "dxf", first_seat_deg, fit, pitch_line,
                                     points_per_tooth, bcd_mm, bolts, bolt_offset_deg)
    doc = ezdxf.new("R2010")
    doc.units = ezdxf.units.MM
    doc.header["$MEASUREMENT"] = 1
    for name, color in (("PITCH_CURVE", 7), ("ROLLER_SEATS", 5), ("TOOTH_CENTRES", 1),
                        ("CENTRE", 7), ("CRANK_ARM", 3), ("ORIENTATION", 8),
                        ("BOLT_CIRCLE", 6), ("TEXT", 7)):
        doc.layers.add(name, color=color)
    msp = doc.modelspace()
    msp.add_lwpolyline([tuple(p) for p in lay["curve_mm"]], format="xy", close=True,
                       dxfattribs={"layer": "PITCH_CURVE"})
    for x, y in lay["seats_mm"]:
        msp.add_point((x, y), dxfattribs={"layer": "ROLLER_SEATS"})
        msp.add_circle((x, y), 0.5 * ROLLER_DIAMETER_MM, dxfattribs={"layer": "ROLLER_SEATS"})
    for x, y in lay["tips_mm"]:
        msp.add_point((x, y), dxfattribs={"layer": "TOOTH_CENTRES"})
    msp.add_line((-6, 0), (6, 0), dxfattribs={"layer": "CENTRE"})
    msp.add_line((0, -6), (0, 6), dxfattribs={"layer": "CENTRE"})
    msp.add_circle((0, 0), 2.0, dxfattribs={"layer": "CENTRE"})
    arm = mk["arm"]
    msp.add_line((0, 0), (arm, 0), dxfattribs={"layer": "CRANK_ARM"})
    msp.add_lwpolyline([(arm, 0), (arm - 5, 2), (arm - 5, -2)], format="xy", close=True,
                       dxfattribs={"layer": "CRANK_ARM"})
    msp.add_text("CRANK ARM", height=3.0, dxfattribs={"layer": "CRANK_ARM"}).set_placement(
        (arm - 30, 2))
    msp.add_text("BOLT-CIRCLE CENTRE", height=2.5, dxfattribs={"layer": "CENTRE"}).set_placement(
        (3, -5))
    for x, y in mk["rays"]:
        msp.add_line((0, 0), (x, y), dxfattribs={"layer": "ORIENTATION"})
    if bcd_mm is not None:
        msp.add_circle((0, 0), 0.5 * bcd_mm, dxfattribs={"layer": "BOLT_CIRCLE"})
        for x, y in mk["holes"]:
            msp.add_circle((x, y), 1.0, dxfattribs={"layer": "BOLT_CIRCLE"})
    mt = msp.add_mtext("\\P".join(_text_lines(info)), dxfattribs={"layer": "TEXT",
                                                                   "char_height": 3.5})
    mt.set_location((-arm, -arm - 10))
    cv = doc.header.custom_vars
    for key in ("name", "teeth", "pitch_mm", "pitch_line", "perimeter_mm", "ratio",
                "ovality_percent", "orientation_deg", "r_min_mm", "r_max_mm", "speed_ratio",
                "scale", "first_seat_deg"):
        v = info[key]
        cv.append(f"chainopt_{key}", v if isinstance(v, str) else
                  ("none" if v is None else (f"{v:.10g}" if isinstance(v, float) else str(v))))
    doc.saveas(path)
    return info


# ---------------------------------------------------------------------------------------------
# CSV (the pitch curve alone)
# ---------------------------------------------------------------------------------------------
def export_csv(ring: Chainring, path, *, points: int = 720) -> dict:
    """Write the ring's pitch curve to ``path`` as ``points`` comma-separated (x, y) rows in mm
    (ring frame, as the drawings; counterclockwise, at equal steps of the curve parameter, as
    :meth:`Chainring.outline`), after ``#`` comment lines naming the ring and the columns:
    the file :meth:`Chainring.from_file` (and ``chainopt compare --rings FILE``) reads back.
    Returns the numbers of the ring (``format``, ``path``, ``name``, ``kind``, ``teeth``,
    ``pitch_mm``, ``perimeter_mm``, ``ratio``, ``orientation_deg``, ``r_min_mm``, ``r_max_mm``,
    ``points``)."""
    if not isinstance(ring, Chainring):
        raise TypeError(f"ring must be a chainopt.Chainring, got {type(ring).__name__}")
    points = V.integer("points", points, lo=8, hi=1 << 20)
    path = os.fspath(path)
    xy = ring.outline(points) * 1e3
    circ = ring.is_circular
    info = {"format": "csv", "path": path, "name": ring.name or "chainring", "kind": ring.kind,
            "teeth": ring.teeth, "pitch_mm": ring.pitch * 1e3,
            "perimeter_mm": ring.perimeter * 1e3, "ratio": ring.ratio,
            "orientation_deg": None if circ else ring.orientation_deg,
            "r_min_mm": ring.r_min * 1e3, "r_max_mm": ring.r_max * 1e3, "points": points}
    ori = "-" if circ else f"{info['orientation_deg']:.4f} deg"
    name = " ".join(info["name"].split())  # one comment line
    head = [f"{name}: pitch curve of chainopt ({ring.kind} ring)",
            f"teeth {ring.teeth}, chain pitch {info['pitch_mm']:g} mm, perimeter "
            f"{info['perimeter_mm']:.6f} mm, ratio {info['ratio']:.6f}, orientation {ori}",
            "ring frame: origin at the bolt-circle centre (crank axle), x along the right crank "
            "arm, y 90 deg counterclockwise, drive-side view; mm",
            "x_mm,y_mm"]
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("".join(f"# {ln}\n" for ln in head))
        fh.write("".join(f"{x:.9f},{y:.9f}\n" for x, y in xy))
    return info
