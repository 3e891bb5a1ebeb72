"""The design vector of the optimization, defined once and read everywhere else.

x = [40 excitation parameters | 5 ring parameters]  (Rankin & Neptune 2008, sec. 2.3)

Excitation part (paper eq. 1), group-major in :data:`chainopt.GROUPS` order: A, mu, sigma, n of
SAR, then PSOAS, ...  Bounds from :func:`chainopt.excitation.search_bounds` (A in [0, 1]; mu in
[-0.25, 1.25] cycle fractions, so that a burst centre can move across the cycle start -- mu is
periodic and is wrapped into [0, 1) when decoded; sigma in [0.02, 0.5]; n in [1, 12]).

Ring part (paper eq. 2), ``ring="free"``: ``ring.a``, ``ring.b`` in [0.5, 2] (relative scale
factors; the perimeter is normalized to the 42-tooth value, so only a/b matters -- a dP/da +
b dP/db = 0 -- and a/b from 0.25 to 4 is reachable in either orientation.  These bounds are not
physical: they are wide enough that a ring's aspect is never what stops an optimizer (the
largest ratio an optimum has reached is 2.5), and :func:`chainopt.optimize`'s gradient stage
rescales (a, b) to geometric mean 1 between restarts -- the same ring -- so neither drifts onto
its bound along the flat direction); ``ring.n1``, ``ring.n2`` in [0.5, 2] (0.5: "smooth
squares", the least exponent for which the paper-mode radius has a finite slope; 2: the
convexity limit, so every point inside the bounds is a convex ring -- the convexity constraint
of the paper is satisfied by construction, and :func:`chainopt.concavity` measures the violation
when wider exponent bounds are given; n <= 2 is a physical limit, the others are not);
``ring.phi_deg`` in [0, 180) deg (eq. 2 is symmetric under a half turn).  The circular ring
(a = b, n1 = n2 = 1) lies inside.

``ring="ellipse"``: the ellipse variant, ``ring.a``, ``ring.b``, ``ring.phi_deg`` with
n1 = n2 = 1 (43 variables), whose ratio Dmax / Dmin is max(a, b) / min(a, b) and whose
orientation is phi (or phi + 90 deg): a ring that can be named by two numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import _validate as V
from .chainring import Chainring
from .excitation import GROUPS, PARAM_NAMES, Excitation, search_bounds

RING_NAMES = ("ring.a", "ring.b", "ring.n1", "ring.n2", "ring.phi_deg")
RING_LOWER = np.array([0.5, 0.5, 0.5, 0.5, 0.0])
RING_UPPER = np.array([2.0, 2.0, 2.0, 2.0, 180.0])
#: which of the 5 ring parameters each ring kind optimizes (the others: n1 = n2 = 1)
RING_KINDS = {"free": (0, 1, 2, 3, 4), "ellipse": (0, 1, 4)}
#: why a ring bound is where it is, for reports of optima that end on one
BOUND_NOTES = {"ring.n1 upper": "the convexity limit (physical)",
               "ring.n2 upper": "the convexity limit (physical)",
               "ring.phi_deg lower": "periodic (phi and phi + 180 deg are the same ring)",
               "ring.phi_deg upper": "periodic (phi and phi + 180 deg are the same ring)"}
N_EXC = 4 * len(GROUPS)


@dataclass(frozen=True)
class DesignSpace:
    """Layout, names and bounds of the design vector.

    ``ring``: ``"free"`` (45 variables), ``"ellipse"`` (43: a, b, phi; n1 = n2 = 1),
    ``"circular"`` (40; the 42-tooth circle) or a :class:`Chainring` of either kind (40; that
    ring fixed, e.g. one of :mod:`chainopt.rings`).
    ``teeth`` and ``pitch`` set the perimeter of free rings.
    """

    ring: object = "free"
    teeth: int = 42
    pitch: float = 0.0127
    names: tuple = field(init=False)
    lower: np.ndarray = field(init=False, repr=False)
    upper: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        if isinstance(self.ring, str):
            V.choice("ring", self.ring, ("free", "ellipse", "circular"))
        elif not isinstance(self.ring, Chainring):
            raise TypeError(f"ring must be 'free', 'ellipse', 'circular' or a Chainring, got "
                            f"{self.ring!r}")
        lo, hi = search_bounds()
        names = tuple(PARAM_NAMES)
        if self.free_ring:
            k = list(RING_KINDS[self.ring])
            lo, hi = np.r_[lo, RING_LOWER[k]], np.r_[hi, RING_UPPER[k]]
            names = names + tuple(RING_NAMES[i] for i in k)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "lower", np.asarray(lo, float))
        object.__setattr__(self, "upper", np.asarray(hi, float))

    @property
    def free_ring(self) -> bool:
        """True when ring parameters are part of the design vector (``"free"``: 5,
        ``"ellipse"``: 3)."""
        return isinstance(self.ring, str) and self.ring in RING_KINDS

    @property
    def ring_index(self) -> tuple:
        """Positions in (a, b, n1, n2, phi) of the ring parameters in the design vector."""
        return RING_KINDS[self.ring] if self.free_ring else ()

    @property
    def n(self) -> int:
        """Length of the design vector (40, 43 or 45)."""
        return len(self.names)

    def ring5(self, x) -> np.ndarray:
        """(a, b, n1, n2, phi_deg) of the ring of x (n1 = n2 = 1 for an ellipse); a free or
        ellipse ring only."""
        r = np.array([1.0, 1.0, 1.0, 1.0, 0.0])
        r[list(self.ring_index)] = np.asarray(x, float)[N_EXC:]
        return r

    def ring_ratio(self, x) -> float:
        """Dmax / Dmin of the ring of x, as :attr:`Chainring.ratio` computes it (the widths
        between parallel tangents, by the C core)."""
        return self.decode_ring(x).ratio

    def decode_ring(self, x) -> Chainring:
        """The Chainring of design vector x."""
        if not self.free_ring:
            return self.fixed_ring()
        a, b, n1, n2, phi = self.ring5(x)
        return Chainring.superellipse(a, b, n1, n2, phi % 180.0, teeth=self.teeth,
                                      pitch=self.pitch)

    def rescale_ring(self, x) -> np.ndarray:
        """x with (a, b) scaled to geometric mean 1, clipped to the bounds: the same ring (only
        a/b survives the perimeter normalization of eq. 2), away from the scale bounds."""
        x = np.array(x, float)
        if self.free_ring:
            s = math.sqrt(x[N_EXC] * x[N_EXC + 1])
            x[N_EXC:N_EXC + 2] /= s
            x = np.clip(x, self.lower, self.upper)
        return x

    def recenter(self, x) -> np.ndarray:
        """The same design away from bounds that are not limits: each mu wrapped into [0, 1)
        (the excitation is periodic in mu, :meth:`exc_vector`), so that a burst centre held at
        -0.25 or 1.25 can move on, the ring's phi in [45, 135) deg (:meth:`turn_ring`), so
        that an orientation near 0 or 180 deg is not held at phi's bounds, and (a, b) at
        geometric mean 1 (:meth:`rescale_ring`).  The power is the same at both points and
        the gradient maps as :func:`chainopt.optimize` derives."""
        x = np.array(x, float)
        mu = np.arange(len(GROUPS)) * 4 + 1
        x[mu] = np.mod(x[mu], 1.0)
        return self.rescale_ring(self.turn_ring(x)[0])

    def turn_ring(self, x) -> tuple[np.ndarray, bool]:
        """(x with the ring's phi in [45, 135) deg, whether it turned): eq. (2) turned by a
        quarter turn with its axes exchanged is the same ring, (a, b, n1, n2, phi) ->
        (b, a, n2, n1, phi + 90 deg) (its radius agrees to 1e-16, tests/test_converge.py), and
        phi is periodic over 180 deg; the ellipse exchanges a and b.  A ring with a = b and
        n1 = n2 (the circle) is left as it is: phi does not change it, and the turned one
        would be computed along other rounding (the circular start of a free ring keeps its
        power to the bit)."""
        x = np.array(x, float)
        if not self.free_ring:
            return x, False
        i = self._ring_slots()
        phi = x[i["phi"]]
        if 45.0 <= phi < 135.0:
            return x, False
        if x[i["a"]] == x[i["b"]] and ("n1" not in i or x[i["n1"]] == x[i["n2"]]):
            return x, False  # a quarter turn is this ring's symmetry: phi does not act
        x[i["phi"]] = phi + 90.0 if phi < 45.0 else phi - 90.0
        x[[i["a"], i["b"]]] = x[[i["b"], i["a"]]]
        if "n1" in i:
            x[[i["n1"], i["n2"]]] = x[[i["n2"], i["n1"]]]
        return x, True

    def turn_gradient(self, g) -> np.ndarray:
        """dP/dx at the turned point (:meth:`turn_ring`) from dP/dx before the turn: the
        exchanged variables exchange their derivatives, dP/dphi is unchanged (a shift)."""
        g = np.array(g, float)
        i = self._ring_slots()
        g[[i["a"], i["b"]]] = g[[i["b"], i["a"]]]
        if "n1" in i:
            g[[i["n1"], i["n2"]]] = g[[i["n2"], i["n1"]]]
        return g

    def _ring_slots(self) -> dict:
        """{"a", "b", ("n1", "n2",) "phi": index in x} of the ring's optimized parameters."""
        k = list(self.ring_index)
        return {name: N_EXC + k.index(j) for j, name in enumerate(("a", "b", "n1", "n2", "phi"))
                if j in k}

    def fixed_ring(self) -> Chainring | None:
        """The ring when it is not optimized (None for a free ring)."""
        if self.free_ring:
            return None
        if isinstance(self.ring, Chainring):
            return self.ring
        return Chainring.circular(self.teeth, self.pitch)

    def check(self, x, name: str = "x") -> np.ndarray:
        """x as a float array of shape (n,) inside the bounds, or ValueError/TypeError naming
        ``name``, the entry and the allowed range."""
        try:
            x = V.real_array(name, x)
        except ValueError as exc:
            if "finite" in str(exc):
                raise
            raise TypeError(f"{name} must be an array of {self.n} real numbers, got {x!r}") \
                from None
        if x.shape != (self.n,):
            raise ValueError(f"{name} must have shape ({self.n},), got {x.shape}")
        bad = np.flatnonzero((x < self.lower - 1e-12) | (x > self.upper + 1e-12))
        if bad.size:
            i = bad[0]
            raise ValueError(f"{name}[{i}] ({self.names[i]}) = {float(x[i])!r} is outside "
                             f"[{self.lower[i]}, {self.upper[i]}]")
        return x

    def exc_vector(self, x) -> np.ndarray:
        """The 40 excitation parameters with mu wrapped into [0, 1)."""
        e = np.array(x[:N_EXC], float).reshape(len(GROUPS), 4)
        e[:, 1] = np.mod(e[:, 1], 1.0)
        return e.ravel()

    def ring_params(self, x):
        """(a, b, n1, n2, phi) of the ring of x, normalized to the perimeter [m, rad]; for a
        fixed Fourier ring its C-core dict (:attr:`Chainring.params`)."""
        if not self.free_ring:
            return self.fixed_ring().params
        a, b, n1, n2, phi = self.ring5(x)
        from . import _core

        phi = math.radians(phi)
        na, nb = _core.ring_normalize((a, b, n1, n2, phi), self.teeth * self.pitch)
        return (na, nb, n1, n2, phi)

    def decode(self, x) -> tuple:
        """(Excitation, Chainring) of a design vector."""
        x = self.check(x)
        exc = Excitation.from_vector(self.exc_vector(x))
        return exc, self.decode_ring(x)

    def encode(self, excitation: Excitation, ring: Chainring | None = None) -> np.ndarray:
        """Design vector of an excitation (and, for a free or ellipse ring, a superellipse
        ring; an ellipse design keeps a, b and phi of it)."""
        x = np.array(excitation.vector, float)
        if self.free_ring:
            ring = ring or Chainring.circular(self.teeth, self.pitch)
            phi = math.degrees(ring.phi) % 180.0
            scale = math.sqrt(ring.a * ring.b)  # geometric mean 1 (see rescale_ring)
            r5 = np.array([ring.a / scale, ring.b / scale, ring.n1, ring.n2, phi])
            x = np.r_[x, r5[list(self.ring_index)]]
        return np.clip(x, self.lower, self.upper)

    def circle_start(self, excitation: Excitation | None = None) -> np.ndarray:
        """A start point: the given (default) excitation on the circular ring."""
        return self.encode(excitation or Excitation.default(), None)

    def effort_start(self) -> np.ndarray:
        """The start of method "converge": full effort at the default excitation's timing --
        the default (EMG-timed, :meth:`Excitation.default`) burst centres and widths, with
        every amplitude A and exponent n at its upper bound (full excitation, flat-topped
        bursts), on the circular ring.  Maximal power is found there: the 90-rpm optima of
        every start end with A and n at these bounds in nearly every group, and gradient
        convergence from here reached 951.15 W, against 820-897 W after 3000 evaluations of
        annealing from the default excitation (433.7 W) on the same budget of gradient steps."""
        x = self.circle_start()
        lo, hi = self.lower, self.upper
        for g in range(len(GROUPS)):
            x[4 * g] = hi[4 * g]
            x[4 * g + 3] = hi[4 * g + 3]
        return np.clip(x, lo, hi)
