"""Joint angles of a simulation against published pedaling ranges, and what the geometry allows.

Published ranges (``data/pedaling_joint_ranges.json``, sources cited there): Ericson, Nisell &
Nemeth (1988), the Sensors 2021 bike-fit table, Priego Quesada et al. (2016) and BMC Musculoskelet
Disord 22:1044 (2021).  Their widest extremes form the envelope the checks use:
knee flexion 20..113 deg, ankle 10 deg plantarflexion .. 25 deg dorsiflexion, hip range of motion
at most 43.9 deg (the hip's absolute angle depends on the posture, so only its range is compared).

Conventions here: hip flexion +, knee **flexion** + (the negative of gait2392's ``knee_angle``),
ankle dorsiflexion +, all in degrees.

:func:`kinematic_bound` answers a question the simulation cannot: with the crank at angle theta the
leg has one free coordinate, the foot (pedal) angle, so the joint angles at theta are a one-
parameter family.  The smallest envelope violation over that family, maximized over the cycle,
is a lower bound on the violation of *every* simulated cycle of that rider, whatever the
excitation: a rider whose bound is positive cannot pedal inside the envelope at all.  Where it
is zero, :attr:`KinematicBound.hip_rom_lower_deg` bounds the hip's range of motion of every cycle
that keeps knee and ankle inside.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from . import _validate as V

RANGES_PATH = Path(__file__).resolve().parent / "data" / "pedaling_joint_ranges.json"
JOINTS = ("hip", "knee", "ankle")


@lru_cache(maxsize=1)
def _data() -> dict:
    with open(RANGES_PATH, encoding="utf-8") as fh:
        return json.load(fh)


def published() -> dict:
    """The published ranges by source (a copy of the data file's ``sources``)."""
    return json.loads(json.dumps(_data()["sources"]))


def envelope() -> dict:
    """``{"knee": (lo, hi), "ankle": (lo, hi), "hip_rom_max": r}`` in degrees."""
    e = _data()["envelope"]
    return {"knee": tuple(e["knee"]), "ankle": tuple(e["ankle"]),
            "hip_rom_max": float(e["hip_rom_max"])}


def to_convention(q_rad) -> np.ndarray:
    """gait2392 joint angles (..., 3) [rad] -> (hip flexion, knee flexion, ankle dorsiflexion)
    [deg]."""
    q = np.degrees(np.asarray(q_rad, float))
    return np.stack([q[..., 0], -q[..., 1], q[..., 2]], axis=-1)


def _sim_result(name: str, res):
    """``res`` if it is a SimResult, else TypeError naming the argument."""
    from .simulate import SimResult

    if not isinstance(res, SimResult):
        raise TypeError(f"{name} must be a chainopt.SimResult (what chainopt.simulate returns), "
                        f"got {res!r} ({type(res).__name__})"[:300])
    return res


def _leg(leg) -> int:
    return V.integer("leg", leg, lo=0, hi=1)


def _env(env) -> dict:
    """``env`` (None: :func:`envelope`) with finite (lo, hi) knee and ankle bounds."""
    if env is None:
        return envelope()
    if not isinstance(env, dict):
        raise TypeError(f"env must be a dict like envelope() returns, got {env!r}")
    for name in ("knee", "ankle"):
        if name not in env:
            raise ValueError(f"env must have a {name!r} entry (lo, hi) [deg], got {env!r}")
        b = V.real_array(f"env[{name!r}]", env[name])
        if b.shape != (2,) or not b[0] <= b[1]:
            raise ValueError(f"env[{name!r}] must be (lo, hi) with lo <= hi [deg], got "
                             f"{env[name]!r}")
    return env


def violation(angles_deg, env=None) -> np.ndarray:
    """Degrees by which (hip, knee flexion, ankle) angles (..., 3) leave the knee and ankle
    envelope, summed over the two joints (0 inside; NaN where an angle is NaN)."""
    env = _env(env)
    a = np.asarray(angles_deg)
    if a.dtype == object or not (np.issubdtype(a.dtype, np.integer)
                                 or np.issubdtype(a.dtype, np.floating)):
        raise TypeError(f"angles_deg must be real numbers [deg], shape (..., 3), got "
                        f"{angles_deg!r} (dtype {a.dtype})"[:300])
    a = a.astype(float)  # NaN (a pose the leg cannot reach) gives NaN
    if a.ndim < 1 or a.shape[-1] != 3:
        raise ValueError(f"angles_deg must have shape (..., 3) (hip, knee flexion, ankle "
                         f"[deg]), got shape {a.shape}")
    out = np.zeros(a.shape[:-1])
    for j, name in ((1, "knee"), (2, "ankle")):
        lo, hi = env[name]
        out = out + np.maximum(0.0, lo - a[..., j]) + np.maximum(0.0, a[..., j] - hi)
    return out


@dataclass(frozen=True)
class RangeRow:
    """One joint of :func:`compare`: simulated extremes and range of motion [deg], the envelope
    (lo, hi) of the angle -- for the hip (None, largest range of motion) -- and how far outside it
    the simulation goes (0 inside)."""
    joint: str
    min: float
    max: float
    rom: float
    envelope: tuple
    outside_deg: float


def compare(res, leg: int = 0) -> list:
    """The analysed cycle of a :class:`~chainopt.SimResult` against the envelope: a
    :class:`RangeRow` per joint (hip compared by its range of motion only)."""
    res = _sim_result("res", res)
    leg = _leg(leg)
    a = to_convention(res.joint_angles[res.cycle(), leg])
    env = envelope()
    rows = []
    for j, name in enumerate(JOINTS):
        lo, hi, rom = float(a[:, j].min()), float(a[:, j].max()), float(np.ptp(a[:, j]))
        if name == "hip":
            e = (None, env["hip_rom_max"])          # range of motion only
            out = max(0.0, rom - env["hip_rom_max"])
        else:
            e = env[name]
            out = max(0.0, e[0] - lo) + max(0.0, hi - e[1])
        rows.append(RangeRow(name, lo, hi, rom, e, out))
    return rows


def inside(res, leg: int = 0) -> bool:
    """True when every joint of the analysed cycle is inside the envelope."""
    return all(r.outside_deg == 0.0 for r in compare(res, leg))


@dataclass(frozen=True)
class KinematicBound:
    """Result of :func:`kinematic_bound`, per crank angle (right crank, deg): the least envelope
    violation any foot angle gives (``min_violation_deg``), the foot world angle that gives it,
    and the joint angles there; ``feasible_lo_deg`` / ``feasible_hi_deg`` bound the foot angles on
    the scan grid that are inside the envelope (NaN where none is), ``hip_lo_deg`` /
    ``hip_hi_deg`` the hip angles over those foot angles; ``worst_deg`` is the maximum
    of ``min_violation_deg`` over the cycle, ``worst_at_deg`` where."""
    crank_angle_deg: np.ndarray
    min_violation_deg: np.ndarray
    pedal_angle_deg: np.ndarray
    angles_deg: np.ndarray
    feasible_lo_deg: np.ndarray
    feasible_hi_deg: np.ndarray
    hip_lo_deg: np.ndarray
    hip_hi_deg: np.ndarray
    worst_deg: float
    worst_at_deg: float

    @property
    def hip_rom_lower_deg(self) -> float:
        """Least hip range of motion of any cycle that keeps knee and ankle inside the envelope:
        max over crank angles of the lowest admissible hip angle minus min of the highest
        (NaN unless :attr:`feasible`).  Every such cycle has hip(theta) in [hip_lo, hip_hi], so
        its range is at least this; on the scan grid, good to the hip's change over one grid
        step of the foot angle."""
        if not self.feasible:
            return float("nan")
        return float(np.nanmax(self.hip_lo_deg) - np.nanmin(self.hip_hi_deg))

    @property
    def feasible(self) -> bool:
        """True when some foot motion keeps the knee and ankle inside the envelope all cycle."""
        return self.worst_deg == 0.0


def kinematic_bound(rider, crank_angles_deg=None, *, env=None,
                    pedal_range_deg=(-100.0, 60.0), grid_deg: float = 1.0) -> KinematicBound:
    """Least envelope violation reachable at each crank angle by choosing the foot angle.

    For each crank angle (default every 5 deg) the foot world angle is scanned over
    ``pedal_range_deg`` on a ``grid_deg`` grid, then refined by golden-section search
    (to 1e-6 deg) around the best grid point; foot angles at which the leg cannot reach are
    skipped.  The refinement makes the bound exact for a violation that is unimodal within one
    grid cell either side of the best grid point."""
    from .rider import Rider

    if not isinstance(rider, Rider):
        raise TypeError(f"rider must be a chainopt.Rider, got {rider!r} "
                        f"({type(rider).__name__})"[:300])
    env = _env(env)
    th = np.arange(0.0, 360.0, 5.0) if crank_angles_deg is None else \
        V.real_array("crank_angles_deg", crank_angles_deg).ravel()
    if not np.isfinite(th).all() or th.size == 0:
        raise ValueError("crank_angles_deg must be one or more finite angles [deg]")
    step = V.real("grid_deg", grid_deg, lo=0.01, hi=30.0)
    pr = V.real_array("pedal_range_deg", pedal_range_deg)
    if pr.shape != (2,) or not (np.isfinite(pr).all() and pr[0] + step <= pr[1]):
        raise ValueError(f"pedal_range_deg must be (lo, hi) with lo + grid_deg <= hi [deg], "
                         f"got {pedal_range_deg!r}")
    grid = np.arange(pr[0], pr[1] + 0.5 * step, step)
    n = len(th)
    best_v = np.full(n, np.inf)
    best_b = np.full(n, np.nan)
    best_q = np.full((n, 3), np.nan)
    flo = np.full(n, np.nan)
    fhi = np.full(n, np.nan)
    hlo = np.full(n, np.nan)
    hhi = np.full(n, np.nan)
    gr = (math.sqrt(5.0) - 1.0) / 2.0

    def f(t, b):
        q = to_convention(rider.joint_angles(t, math.radians(b)))
        if np.isnan(q).any():
            return math.inf, q
        return float(violation(q, env)), q

    for i, tdeg in enumerate(th):
        t = math.radians(tdeg)
        scan = [f(t, b) for b in grid]
        vals = np.array([v for v, _ in scan])
        if not np.isfinite(vals).any():
            continue
        k = int(np.argmin(vals))
        ok = vals == 0.0
        if ok.any():
            flo[i], fhi[i] = grid[ok].min(), grid[ok].max()
            hips = [q[0] for (v, q), inside in zip(scan, ok) if inside]
            hlo[i], hhi[i] = min(hips), max(hips)
            best_v[i], best_b[i], best_q[i] = 0.0, grid[k], scan[k][1]
            continue                            # inside: nothing lower to refine toward
        lo = grid[max(k - 1, 0)]
        hi = grid[min(k + 1, len(grid) - 1)]
        c, d = hi - gr * (hi - lo), lo + gr * (hi - lo)
        fc, fd = f(t, c)[0], f(t, d)[0]
        while hi - lo > 1e-6:                                   # golden-section search
            if fc <= fd:
                hi, d, fd = d, c, fc
                c = hi - gr * (hi - lo)
                fc = f(t, c)[0]
            else:
                lo, c, fc = c, d, fd
                d = lo + gr * (hi - lo)
                fd = f(t, d)[0]
        cands = [(vals[k], grid[k]), (fc, c), (fd, d)]
        v, b = min(cands, key=lambda x: x[0])
        best_v[i], best_b[i] = v, b
        best_q[i] = f(t, b)[1]
    w = int(np.argmax(best_v))
    return KinematicBound(th, best_v, best_b, best_q, flo, fhi, hlo, hhi, float(best_v[w]),
                          float(th[w]))
