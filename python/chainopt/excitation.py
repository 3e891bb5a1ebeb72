"""Muscle excitation patterns: Rankin & Neptune (2008), eq. 1, for the 10 muscle groups.

The paper's excitation of one muscle group (eq. 1) is::

    u(t) = A exp(-0.5 |((t - mu) / sigma)^n|)

with A the scaling factor (0..1, 1 = full excitation), mu the centre, sigma the duration and n the
shape factor; the paper says this covers "single block to smooth Gaussian patterns with
unconstrained timing" and that the two legs are "symmetric and 180 deg out of phase".  Four
parameters for each of the ten groups give the 40 excitation parameters of the optimization.

chainopt's reading (the paper does not state these details; literature notes section 2.2)
    * ``t`` is time, as in the paper.  With a non-circular ring crank angle is not proportional to
      time, so the pattern is defined in time.
    * ``mu`` and ``sigma`` are fractions of the crank-cycle period ``T``, so one parameter vector
      serves every cadence.  With a circular ring at constant cadence a cycle fraction is crank
      angle / 360 deg.
    * The pattern repeats every cycle.  With ``d = t/T - mu`` reduced to [-0.5, 0.5)::

          u = A exp(-0.5 |d / sigma|^n)

      |d| is continuous across the wrap (d = -0.5 and d = +0.5 give the same |d|), so u is
      continuous.  Its slope jumps at the point opposite the centre, by
      2 A n (0.5/sigma)^n exp(-0.5 (0.5/sigma)^n) per cycle: 1e-6 A for sigma = 0.2 and n = 4,
      2.4 A for the widest default burst (RF, sigma = 0.32, n = 4) -- a kink in u, not a jump,
      so the activation state stays smooth.  For n = 1 u also has a cusp at the centre.
    * ``|x^n|`` is read as ``|x|^n``: equal for every integer n, and real for non-integer n.
    * The left leg is the right leg half a cycle later: ``u_left(t) = u_right(t - T/2)``.

Properties of eq. 1 used below: u(mu) = A; u = A e^-0.5 at |d| = sigma; n = 2 is a Gaussian with
standard deviation sigma; u = level * A at |d| = sigma (-2 ln level)^(1/n), hence u = A/2 at
``|d| = sigma (2 ln 2)^(1/n)`` (so the half-maximum window is 2 sigma (2 ln 2)^(1/n) long).

Bounds (:data:`BOUNDS`; none are given in the paper)
    ``A`` in [0, 1]
        the paper's range of the scaling factor.
    ``mu`` in [0, 1) cycle fraction
        the centre is periodic, so [0, 1) holds every pattern exactly once.  An optimizer whose
        bounds are hard walls (Goffe's simulated annealing redraws a trial that leaves
        [LB, UB] uniformly inside it; literature notes section 7) cannot step a centre across
        the cycle start on [0, 1), and several default centres lie near it (RF 0.96, TA 0.01,
        VAS 0.11).  Use :func:`search_bounds` (mu in [-0.25, 1.25]) and build patterns with
        ``wrap_mu=True``: the objective is then periodic in mu and steps cross 0 freely; each
        pattern is reached from two mu values in the overlap, which does no harm to a
        stochastic search.
    ``sigma`` in [0.02, 0.5] cycle fraction
        lower: 0.02 cycle = 7.2 deg of crank (13 ms at 90 rpm; with n = 4 the half-maximum
        window is 2 x 1.085 sigma = 15.6 deg), shorter than any pedaling EMG burst (the shortest
        window in ``data/emg_timing.json`` is 140 deg); upper: half a cycle, at which
        (n = 4) u stays above A/2 over the whole cycle, i.e. a tonic excitation.
    ``n`` in [1, 12]
        1 is a Laplace-like peak (a cusp at the centre); 2 is a Gaussian; at 12 u falls from
        0.87 A to 0.21 A between |d| = 0.9 sigma and 1.1 sigma, i.e. nearly a block.  So the
        paper's "single block to smooth Gaussian" range is covered, with a margin on the peaked
        side.

Default pattern (:meth:`Excitation.default`)
    Built by :meth:`Excitation.from_onset_offset` from the crank-angle windows in
    ``data/emg_timing.json``: approximate onset -> offset windows at ~90 rpm of Neptune, Kautz &
    Hull (1997, J Biomech 30:1051; 250 W), as quoted in the literature notes section 6
    (confidence L, +-20-30 deg; neither table values nor digitized data).  Where a range is
    quoted its midpoint is used.  SAR and PSOAS are not in the EMG data: both get a hip-flexor
    upstroke burst (assumption; Raasch et al. 1997, J Biomech 30:595 and Raasch & Zajac 1999,
    J Neurophysiol 82:515 put the antagonists of the uniarticular hip extensors in the upstroke;
    Rankin & Neptune 2008 find PSOAS work in Region 4, 210-330 deg, literature notes section 4).
    BFsh uses the surface biceps-femoris window (long-head dominated; surrogate).  HAMS (medial
    hamstrings + biceps femoris long head, paper Fig. 1) uses the mean of the SM/ST and BF
    onsets.  The windows assume a circular ring: cycle fraction = crank angle / 360 deg.

    Per group: mu = window centre / 360; sigma = (half-width / 360) / (2 ln 2)^(1/n), so that
    u = A/2 at the window's onset and offset (derivation above); n = 4 (:data:`DEFAULT_N`, a
    flat-topped burst between a Gaussian and a block); A = 1 for the prime movers VAS, GMAX,
    SOL, GAS, PSOAS (the groups whose work Rankin & Neptune 2008 find to carry the power gain in
    Regions 2 and 4) and HAMS (downstroke/bottom hip extension, Raasch et al. 1997), and
    A = 0.7 (:data:`DEFAULT_AMPLITUDE`) for the smaller or transition groups SAR, RF, TA and
    BFsh: a starting guess in the middle of the 0.6-0.8 range, not a measured amplitude
    (normalized EMG amplitudes do not give A).

    ======  =====================  =====  =======  =======  ===  ==========================
    group   window (deg)           A      mu       sigma    n    window source
    ======  =====================  =====  =======  =======  ===  ==========================
    SAR     200 -> 340             0.7    0.7500   0.1792   4    assumption (upstroke)
    PSOAS   200 -> 340             1.0    0.7500   0.1792   4    assumption (upstroke)
    RF      220 -> 110             0.7    0.9583   0.3200   4    Neptune 1997: RF
    VAS     310 -> 130             1.0    0.1111   0.2304   4    Neptune 1997: VM/VL
    TA      285 -> 80              0.7    0.0069   0.1984   4    Neptune 1997: TA
    SOL     355 -> 190             1.0    0.2569   0.2496   4    Neptune 1997: SOL
    GAS     25 -> 270              1.0    0.4097   0.3136   4    Neptune 1997: GAS
    BFsh    20 -> 250              0.7    0.3750   0.2944   4    Neptune 1997: BF
    HAMS    10 -> 250              1.0    0.3611   0.3072   4    Neptune 1997: SM/ST + BF
    GMAX    340 -> 130             1.0    0.1528   0.1920   4    Neptune 1997: GMAX
    ======  =====================  =====  =======  =======  ===  ==========================
"""

from __future__ import annotations

import json
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

#: The 10 muscle groups, in the order of Rankin & Neptune (2008), Fig. 1 caption.
GROUPS = ("SAR", "PSOAS", "RF", "VAS", "TA", "SOL", "GAS", "BFsh", "HAMS", "GMAX")
#: The 4 parameters of eq. 1, the columns of :attr:`Excitation.params`.
PARAMS = ("A", "mu", "sigma", "n")
#: Names of the 40 entries of :attr:`Excitation.vector` (group-major).
PARAM_NAMES = tuple(f"{g}.{p}" for g in GROUPS for p in PARAMS)

#: Closed bounds [lo, hi] of each parameter, the same for every group; mu is half-open [0, 1).
#: Justification in the module docstring.
BOUNDS = {
    "A": (0.0, 1.0),
    "mu": (0.0, 1.0),
    "sigma": (0.02, 0.5),
    "n": (1.0, 12.0),
}
#: Parameters whose upper bound is excluded.
_UPPER_OPEN = frozenset({"mu"})
#: Units, for error messages.
_UNITS = {"A": "fraction of full excitation", "mu": "cycle fraction",
          "sigma": "cycle fraction", "n": "shape exponent"}
#: How far :func:`search_bounds` extends the mu interval on each side [cycle fraction].
MU_SEARCH_MARGIN = 0.25

#: Shape factor of the default pattern.
DEFAULT_N = 4.0
#: Scaling factor A of the default pattern (module docstring: 1 for prime movers, else 0.7).
DEFAULT_AMPLITUDE = {"SAR": 0.7, "PSOAS": 1.0, "RF": 0.7, "VAS": 1.0, "TA": 0.7,
                     "SOL": 1.0, "GAS": 1.0, "BFsh": 0.7, "HAMS": 1.0, "GMAX": 1.0}

#: EMG onset/offset windows used by :meth:`Excitation.default`.
EMG_TIMING_PATH = Path(__file__).resolve().parent / "data" / "emg_timing.json"

LEGS = ("right", "left")


def _bounds_array(col: int) -> np.ndarray:
    arr = np.array([[BOUNDS[p][col] for p in PARAMS]] * len(GROUPS), dtype=np.float64)
    arr.setflags(write=False)
    return arr


#: Lower and upper bounds as (10, 4) arrays in GROUPS x PARAMS order (read-only views of BOUNDS).
BOUNDS_LOWER = _bounds_array(0)
BOUNDS_UPPER = _bounds_array(1)


def bounds_vector() -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of :attr:`Excitation.vector`, two (40,) arrays (mu's upper bound 1
    is excluded)."""
    return BOUNDS_LOWER.reshape(-1).copy(), BOUNDS_UPPER.reshape(-1).copy()


def search_bounds(mu_margin: float = MU_SEARCH_MARGIN) -> tuple[np.ndarray, np.ndarray]:
    """Bounds for an optimizer over :attr:`Excitation.vector`: :func:`bounds_vector` with mu
    widened to [-mu_margin, 1 + mu_margin].  Build patterns from such vectors with
    ``Excitation.from_vector(x, wrap_mu=True)``; see the module docstring."""
    m = _real("mu_margin", mu_margin)
    if not 0.0 <= m <= 0.5:
        raise ValueError(f"mu_margin must be in [0, 0.5] cycle fraction, got {mu_margin!r}")
    lo, hi = bounds_vector()
    k = PARAMS.index("mu")
    lo[k::4] = -m
    hi[k::4] = 1.0 + m
    return lo, hi


# ------------------------------------------------------------------------- input checks
def _real(name: str, value) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {value!r} ({type(value).__name__})")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def _real_array(name: str, value) -> np.ndarray:
    """Float64 copy of real-valued array-like input; TypeError for anything non-numeric."""
    if isinstance(value, (str, bytes)) or value is None:
        raise TypeError(f"{name} must contain real numbers, got {value!r}")
    try:
        arr = np.asarray(value)
    except (ValueError, TypeError) as exc:          # ragged nesting
        raise ValueError(f"{name} must be a rectangular array of real numbers: {exc}") from None
    if arr.dtype == np.bool_ or not (np.issubdtype(arr.dtype, np.integer)
                                     or np.issubdtype(arr.dtype, np.floating)):
        raise TypeError(f"{name} must contain real numbers, got dtype {arr.dtype}")
    return arr.astype(np.float64)


def _fmt(x: float) -> str:
    return f"{x:g}"


def _wrap_unit(x):
    """x reduced to [0, 1) (np.mod can return 1.0 for tiny negative x)."""
    y = np.mod(x, 1.0)
    return np.where(y >= 1.0, 0.0, y)


def _check_params(params, *, wrap_mu: bool = False) -> np.ndarray:
    """A read-only (10, 4) float64 copy of ``params`` after the shape, finiteness and bounds
    checks; mu is reduced to [0, 1) first when ``wrap_mu``."""
    arr = _real_array("excitation params", params)
    if arr.shape != (len(GROUPS), len(PARAMS)):
        raise ValueError(f"excitation params must have shape (10, 4) (groups {', '.join(GROUPS)} "
                         f"x A, mu, sigma, n), got shape {arr.shape}")
    for i, g in enumerate(GROUPS):
        for j, p in enumerate(PARAMS):
            if not math.isfinite(arr[i, j]):
                raise ValueError(f"{g} {p} = {float(arr[i, j])!r} is not finite")
    k = PARAMS.index("mu")
    if wrap_mu:
        arr[:, k] = _wrap_unit(arr[:, k])
    for i, g in enumerate(GROUPS):
        for j, p in enumerate(PARAMS):
            lo, hi = BOUNDS[p]
            v = float(arr[i, j])
            upper_open = p in _UPPER_OPEN
            if v < lo or v > hi or (upper_open and v == hi):
                close = ")" if upper_open else "]"
                raise ValueError(f"{g} {p} = {v!r} is outside [{_fmt(lo)}, {_fmt(hi)}{close} "
                                 f"({_UNITS[p]})")
    arr.setflags(write=False)
    return arr


def _group_index(name) -> int:
    if not isinstance(name, str):
        raise TypeError(f"muscle group must be a string, one of {', '.join(GROUPS)}; got {name!r}")
    if name not in GROUPS:
        raise ValueError(f"unknown muscle group {name!r}; expected one of {', '.join(GROUPS)}")
    return GROUPS.index(name)


# ------------------------------------------------------------------------- eq. 1
def pattern(phase, A, mu, sigma, n):
    """Eq. 1 of Rankin & Neptune (2008) in chainopt's periodic form (module docstring).

    ``phase`` is t/T (any real; whole cycles are removed), ``mu`` and ``sigma`` are cycle
    fractions; all arguments broadcast.  Returns ``A exp(-0.5 |d/sigma|^n)`` with
    ``d = phase - mu`` reduced to [-0.5, 0.5).  Only sigma > 0 and n > 0 are checked here;
    :class:`Excitation` applies :data:`BOUNDS`.
    """
    phase = _real_array("phase", phase)
    A, mu, sigma, n = (_real_array(k, v) for k, v in
                       (("A", A), ("mu", mu), ("sigma", sigma), ("n", n)))
    if np.any(~(sigma > 0)) or np.any(~(n > 0)):
        raise ValueError("sigma and n must be > 0")
    d = phase - mu
    d = d - np.floor(d + 0.5)
    return A * np.exp(-0.5 * np.abs(d / sigma) ** n)


def half_width(sigma, n, level: float = 0.5):
    """Half-width (cycle fraction) of the window where eq. 1 exceeds ``level * A``:
    ``sigma (-2 ln level)^(1/n)``, from A exp(-0.5 (h/sigma)^n) = level A.  0 < level < 1."""
    lv = _real("level", level)
    if not 0.0 < lv < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level!r}")
    return np.asarray(sigma, dtype=np.float64) * (-2.0 * math.log(lv)) ** (1.0 / np.asarray(
        n, dtype=np.float64))


# ------------------------------------------------------------------------- data
def load_emg_timing(path=None) -> dict:
    """The EMG timing table (``data/emg_timing.json``, or ``path``) as a new dict."""
    p = EMG_TIMING_PATH if path is None else Path(path)
    try:
        with open(p, encoding="utf-8") as fh:
            data = json.load(fh)
    except UnicodeDecodeError as exc:
        raise ValueError(f"{p}: not a text file (byte {exc.start} is not UTF-8); expected an "
                         "EMG timing table (JSON)") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{p}: not valid JSON (line {exc.lineno}, column {exc.colno}: "
                         f"{exc.msg}); expected an EMG timing table") from None
    if not isinstance(data, dict):
        raise ValueError(f"{p}: holds a JSON {type(data).__name__}, not an object with the "
                         f"'groups' table (one entry per group: {', '.join(GROUPS)})")
    groups = data.get("groups")
    if not isinstance(groups, dict) or set(groups) != set(GROUPS):
        raise ValueError(f"{p.name}: 'groups' must hold exactly {', '.join(GROUPS)}")
    for g in GROUPS:
        e = groups[g]
        if not isinstance(e, dict) or not all(
                isinstance(e.get(k), (int, float)) and not isinstance(e.get(k), bool)
                and math.isfinite(e.get(k)) for k in ("on_deg", "off_deg")):
            raise ValueError(f"{p.name}: groups[{g!r}] must be an object with finite numbers "
                             f"'on_deg' and 'off_deg', got {e!r}"[:300])
    return data


@lru_cache(maxsize=1)
def _default() -> "Excitation":
    data = load_emg_timing()
    windows = {g: (data["groups"][g]["on_deg"], data["groups"][g]["off_deg"]) for g in GROUPS}
    return Excitation.from_onset_offset(windows, amplitude=DEFAULT_AMPLITUDE, n=DEFAULT_N)


# ------------------------------------------------------------------------- the pattern
@dataclass(frozen=True, eq=False)
class Excitation:
    """Excitation patterns of the 10 groups of one leg (the other leg is half a cycle later).

    ``params`` is a read-only (10, 4) float array, rows in :data:`GROUPS` order, columns
    (A, mu, sigma, n) of eq. 1 with mu and sigma in cycle fractions.  Every constructor checks
    shape, finiteness and :data:`BOUNDS` (ValueError naming group, parameter and value) and
    rejects non-numeric input with TypeError.
    """

    params: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "params", _check_params(self.params))

    # ---- constructors
    @classmethod
    def default(cls) -> "Excitation":
        """Plausible maximal-power pattern at ~90 rpm from published EMG timing (module
        docstring: sources, table and formulas)."""
        return _default()

    @classmethod
    def from_vector(cls, x, *, wrap_mu: bool = False) -> "Excitation":
        """From 40 values, group-major: A, mu, sigma, n of SAR, then PSOAS, ... (PARAM_NAMES).
        ``wrap_mu=True`` reduces every mu to [0, 1) first (for :func:`search_bounds`)."""
        arr = _real_array("excitation vector", x)
        if arr.shape != (len(PARAM_NAMES),):
            raise ValueError(f"excitation vector must have shape (40,) (10 groups x A, mu, "
                             f"sigma, n), got shape {arr.shape}")
        return cls._make(arr.reshape(len(GROUPS), len(PARAMS)), wrap_mu)

    @classmethod
    def from_dict(cls, groups, *, base: "Excitation | None" = None,
                  wrap_mu: bool = False) -> "Excitation":
        """From ``{group: (A, mu, sigma, n)}`` (a 4-sequence or a mapping with keys A, mu, sigma,
        n).  Every group is required unless ``base`` supplies the missing ones."""
        if not isinstance(groups, Mapping):
            raise TypeError(f"groups must be a mapping {{group: (A, mu, sigma, n)}}, "
                            f"got {type(groups).__name__}")
        if base is not None and not isinstance(base, Excitation):
            raise TypeError(f"base must be an Excitation, got {type(base).__name__}")
        for name in groups:
            _group_index(name)
        missing = [g for g in GROUPS if g not in groups]
        if missing and base is None:
            raise ValueError(f"missing muscle groups: {', '.join(missing)}")
        arr = np.array(base.params) if base is not None else np.zeros((len(GROUPS), len(PARAMS)))
        for name, value in groups.items():
            if isinstance(value, Mapping):
                keys = set(value)
                if keys != set(PARAMS):
                    raise ValueError(f"{name}: expected keys {', '.join(PARAMS)}, "
                                     f"got {', '.join(map(str, value))}")
                value = [value[p] for p in PARAMS]
            row = _real_array(f"{name} parameters", value)
            if row.shape != (len(PARAMS),):
                raise ValueError(f"{name}: expected 4 values (A, mu, sigma, n), "
                                 f"got shape {row.shape}")
            arr[GROUPS.index(name)] = row
        return cls._make(arr, wrap_mu)

    @classmethod
    def from_onset_offset(cls, windows, *, amplitude=None, n: float = DEFAULT_N,
                          level: float = 0.5, base: "Excitation | None" = None) -> "Excitation":
        """From crank-angle windows ``{group: (on_deg, off_deg)}`` on a circular ring.

        A window runs clockwise from on to off and may cross 0 deg (340 -> 130 is 150 deg long).
        With a circular ring at constant cadence, cycle fraction = crank angle / 360 for every
        cadence, so no cadence is needed.  Each group gets mu = window centre / 360 and
        sigma = (half-width / 360) / (-2 ln level)^(1/n), so that u = level * A exactly at onset
        and offset (module docstring).  ``amplitude`` is one A for all groups or a mapping
        {group: A}; default :data:`DEFAULT_AMPLITUDE`.  Groups not in ``windows`` come from
        ``base`` (required then).
        """
        if not isinstance(windows, Mapping):
            raise TypeError(f"windows must be a mapping {{group: (on_deg, off_deg)}}, "
                            f"got {type(windows).__name__}")
        n_ = _real("n", n)
        if n_ <= 0:
            raise ValueError(f"n must be > 0, got {n!r}")
        lv = _real("level", level)
        if not 0.0 < lv < 1.0:
            raise ValueError(f"level must be in (0, 1), got {level!r}")
        if amplitude is None:
            amplitude = DEFAULT_AMPLITUDE
        if isinstance(amplitude, Mapping):
            amps = {}
            for g in windows:
                if g not in amplitude:
                    raise ValueError(f"amplitude has no value for group {g!r}")
                amps[g] = _real(f"{g} A", amplitude[g])
        else:
            a = _real("amplitude", amplitude)
            amps = {g: a for g in windows}
        table = {}
        for g, win in windows.items():
            _group_index(g)
            w = _real_array(f"{g} window", win)
            if w.shape != (2,):
                raise ValueError(f"{g} window must be (on_deg, off_deg), got shape {w.shape}")
            on, off = float(w[0]), float(w[1])
            length = (off - on) % 360.0
            if length <= 0.0:
                raise ValueError(f"{g} window {on!r} -> {off!r} deg has zero length")
            centre = (on + 0.5 * length) % 360.0
            mu = float(_wrap_unit(centre / 360.0))
            sigma = (0.5 * length / 360.0) / (-2.0 * math.log(lv)) ** (1.0 / n_)
            table[g] = (amps[g], mu, sigma, n_)
        return cls.from_dict(table, base=base)

    @classmethod
    def _make(cls, arr, wrap_mu):
        obj = object.__new__(cls)
        object.__setattr__(obj, "params", _check_params(arr, wrap_mu=wrap_mu))
        return obj

    # ---- views
    @property
    def vector(self) -> np.ndarray:
        """The 40 parameters, group-major (:data:`PARAM_NAMES` order); a new writable array."""
        return self.params.reshape(-1).copy()

    def as_dict(self) -> dict:
        """``{group: (A, mu, sigma, n)}`` with Python floats; ``from_dict`` inverts it."""
        return {g: tuple(float(v) for v in self.params[i]) for i, g in enumerate(GROUPS)}

    def group(self, name: str) -> tuple:
        """``(A, mu, sigma, n)`` of one group."""
        return tuple(float(v) for v in self.params[_group_index(name)])

    def with_group(self, name: str, **changes) -> "Excitation":
        """A copy with some of one group's parameters replaced, e.g.
        ``ex.with_group("GAS", A=0.5, sigma=0.2)``."""
        i = _group_index(name)
        bad = [k for k in changes if k not in PARAMS]
        if bad:
            raise TypeError(f"with_group() got unexpected parameter(s) {', '.join(map(repr, bad))};"
                            f" expected {', '.join(PARAMS)}")
        arr = np.array(self.params)
        for k, v in changes.items():
            arr[i, PARAMS.index(k)] = _real(f"{name} {k}", v)
        return Excitation._make(arr, False)

    # ---- evaluation
    def __call__(self, t, period, leg: str = "right") -> np.ndarray:
        """Excitations at times ``t`` [s] for crank period ``period`` [s]: shape
        ``t.shape + (10,)`` (``(len(t), 10)`` for 1-D t), columns in GROUPS order.  The left leg
        is the right leg delayed by half a period (paper: 180 deg out of phase)."""
        t = _real_array("t", t)
        if not np.all(np.isfinite(t)):
            raise ValueError("t must be finite")
        T = _real("period", period)
        if T <= 0:
            raise ValueError(f"period must be > 0 s, got {period!r}")
        shift = self._leg_shift(leg)
        phase = t / T - shift
        p = self.params
        return pattern(phase[..., None], p[:, 0], p[:, 1], p[:, 2], p[:, 3])

    def on_windows(self, *, threshold: float = 0.1, relative: bool = False,
                   leg: str = "right") -> dict:
        """Where each group's excitation exceeds ``threshold``: ``{group: [(start, end), ...]}``
        in cycle fractions (× 360 = crank angle on a circular ring).

        Exact, from eq. 1: u > thr on the open interval |d| < sigma (-2 ln(thr/A))^(1/n).
        ``start`` and ``end`` are in [0, 1); ``end < start`` means the window crosses the cycle
        start (e.g. GMAX, 0.94 -> 0.36).  A group never above the threshold gets ``[]``, one
        always above it ``[(0.0, 1.0)]``.  ``relative=True`` takes ``threshold`` as a fraction
        of each group's A.  The left leg's windows are shifted by half a cycle.
        """
        thr = _real("threshold", threshold)
        shift = self._leg_shift(leg)
        out = {}
        for i, g in enumerate(GROUPS):
            A, mu, sigma, n = (float(v) for v in self.params[i])
            th = thr * A if relative else thr
            if th >= A:
                out[g] = []
                continue
            if th <= 0.0:
                out[g] = [(0.0, 1.0)]
                continue
            h = sigma * (-2.0 * math.log(th / A)) ** (1.0 / n)
            if h >= 0.5:
                out[g] = [(0.0, 1.0)]
                continue
            c = mu + shift
            out[g] = [(float(_wrap_unit(c - h)), float(_wrap_unit(c + h)))]
        return out

    @staticmethod
    def _leg_shift(leg) -> float:
        if leg not in LEGS:
            raise ValueError(f"leg must be 'right' or 'left', got {leg!r}")
        return 0.0 if leg == "right" else 0.5

    # ---- dunder
    def __eq__(self, other):
        if not isinstance(other, Excitation):
            return NotImplemented
        return bool(np.array_equal(self.params, other.params))

    def __hash__(self):
        return hash(self.params.tobytes())

    def __reduce__(self):
        return (Excitation, (np.array(self.params),))

    def __repr__(self):
        rows = ", ".join(f"{g}=({a:.3g}, {m:.4g}, {s:.4g}, {n:.3g})"
                         for g, (a, m, s, n) in self.as_dict().items())
        return f"Excitation({rows})"


__all__ = [
    "BOUNDS",
    "BOUNDS_LOWER",
    "BOUNDS_UPPER",
    "DEFAULT_AMPLITUDE",
    "DEFAULT_N",
    "EMG_TIMING_PATH",
    "Excitation",
    "GROUPS",
    "LEGS",
    "MU_SEARCH_MARGIN",
    "PARAMS",
    "PARAM_NAMES",
    "bounds_vector",
    "half_width",
    "load_emg_timing",
    "pattern",
    "search_bounds",
]
