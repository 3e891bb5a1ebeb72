#!/usr/bin/env python3
"""Sagittal hip wrap cylinders for pedaling: targets, design, data file and figure.

gait2392's straight-segment paths of iliacus_r, psoas_r and glut_max1/2/3_r lose and then
reverse their hip flexion moment arm at hip flexion of about 100-117 deg (model-data.md §0
item 5, §7.3-7.4), inside the pedaling range. This script

1. computes the target curves with OpenSim: the hip flexion moment arm
   (``Muscle.computeMomentArm(state, hip_flexion_r)``) of psoas_r, iliacus_r, glmax1_r,
   glmax2_r and glmax3_r in ``RajagopalLaiUhlrich2023.osim`` and, for comparison,
   ``Rajagopal2016.osim``, at hip flexion -10...130 deg, knee flexion 60 deg (knee_angle_r =
   +60 deg in those models: their knee range is 0...140 deg of flexion), ankle 0, all other
   coordinates 0; coordinates are set without clamping; the dependent coordinate
   knee_angle_r_beta is set equal to knee_angle_r (its CoordinateCouplerConstraint is the
   identity LinearFunction ``1 0`` in both files);
2. chooses one sagittal wrap cylinder per gait2392 muscle (model and side convention in
   ``tests/pathref.py``, ``wrap_segment``) by a grid search refined by a pattern search:
   minimise RMS(r - r_Lai) over hip flexion 90...130 deg + RMS(r - r_file) over -10...60 deg +
   RMS(L - L_file) over -10...60 deg, subject to: the anatomical sign with |r| >= 0.5 cm over
   -10...130 deg; |r - r_file| <= 0.25 cm over -10...60 deg; radius >= 3 cm (Rajagopal's
   surfaces for these muscles are 4.0-5.5 cm, model-data.md §7.5); both path points >= 5 mm
   outside the circle and the arc angle clear of the +-pi branch cut over the whole range.
   The side is the anatomical one: -1 (path anterior to the centre, clockwise seen from the
   right) for the flexors, +1 for the extensors. For iliacus and psoas the brim via points
   P2 and P3 are left out (``removed_points``) because no cylinder on the segment after P2
   can keep them flexors (``cylinder_only_check``);
3. evaluates the chosen design with the reference implementation ``tests/pathref.py`` and
   writes ``python/chainopt/data/pedaling_wraps.json`` (format ``chainopt-wraps/1``);
4. draws ``docs/figures/hip_wrap_moment_arms.png``.

With ``--fit rajagopal`` (the above is ``--fit default``) a second design is written instead:
the cylinders of iliacus_r and psoas_r (the PSOAS actuator) are re-designed so that their hip
flexion moment arm follows Rajagopal 2016 (the ``rajagopal2016`` targets) over the pedaling
range, hip flexion 20...120 deg (PEDALING_DEG to PEDALING_TDC_MAX_DEG); the default design
keeps them flexors to 130 deg and within 0.25 cm of the file's moment arm below 60 deg, so at
high flexion they stay far above Rajagopal's. Same grid and pattern search (centres within
+-10 cm of the hip centre), same side and ``removed_points``; objective RMS(r - r_Raj) over
20...120 deg; constraints: the anatomical sign with |r| >= 0.5 cm only at the angles of
-10...130 deg where Rajagopal's arm itself has it, radius >= 3 cm, clearance and branch-cut
margin as above, no bound on |r - r_file| (the rationale reports it, with the fit's RMS and
maximum deviation and the arms at 60/90/110/120 deg). glut_max1/2/3_r keep the default
design's cylinders, copied from ``pedaling_wraps.json``, which also gives the targets with
``--cached-targets`` and the default wraps for comparison. Writes
``python/chainopt/data/pedaling_wraps_rajagopal.json`` (same format; load it with
``chainopt.Rider.default(wraps=json.load(f)["wraps"])``) and
``docs/figures/hip_wrap_moment_arms_rajagopal.png``. ``pedaling_wraps.json`` is not written.

Moment arms are r = -dL/dq (model-data.md §2.5), positive = hip flexor. The gait2392 model is
the committed rider JSON (``python/chainopt/data/gait2392_rider.json``).

Run from the repository root. With the ``opensim`` package importable, step 1 runs OpenSim
(model files in ``../shared/reference/opensim-models/`` relative to the repository root);
otherwise (or with ``--cached-targets``) the targets are read from the existing wraps JSON.
The figure needs matplotlib; without it the figure is skipped::

    python tools/design_hip_wraps.py
    python tools/design_hip_wraps.py --cached-targets
    python tools/design_hip_wraps.py --cached-targets --fit rajagopal
"""

import argparse
import copy
import hashlib
import json
import math
import os
import sys

import numpy as np

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(REPO_ROOT, "tests"))

import pathref  # noqa: E402

RIDER_JSON = os.path.join(REPO_ROOT, "python", "chainopt", "data", "gait2392_rider.json")
WRAPS_JSON = os.path.join(REPO_ROOT, "python", "chainopt", "data", "pedaling_wraps.json")
FIGURE = os.path.join(REPO_ROOT, "docs", "figures", "hip_wrap_moment_arms.png")
RAJ_WRAPS_JSON = os.path.join(REPO_ROOT, "python", "chainopt", "data",
                              "pedaling_wraps_rajagopal.json")
RAJ_FIGURE = os.path.join(REPO_ROOT, "docs", "figures", "hip_wrap_moment_arms_rajagopal.png")
MODEL_DIR = os.path.join(REPO_ROOT, os.pardir, "shared", "reference", "opensim-models")
LAI_FILE = "rajagopal-RajagopalLaiUhlrich2023.osim"
RAJ_FILE = "rajagopal-Rajagopal2016.osim"

HIP_DEG = [round(-10.0 + 2.5 * i, 1) for i in range(57)]      # -10 ... 130 deg
KNEE_FLEXION_DEG = 60.0
FD_STEP = 1e-6                 # rad, as pathref.moment_arm
CM = 0.01

# gait2392 muscle -> (Rajagopal/Lai name, chainopt actuator, anatomical sign of r, removed points)
MUSCLES = {
    "iliacus_r": ("iliacus_r", "PSOAS", +1, ["iliacus_r-P2", "iliacus_r-P3"]),
    "psoas_r": ("psoas_r", "PSOAS", +1, ["psoas_r-P2", "psoas_r-P3"]),
    "glut_max1_r": ("glmax1_r", "GMAX", -1, []),
    "glut_max2_r": ("glmax2_r", "GMAX", -1, []),
    "glut_max3_r": ("glmax3_r", "GMAX", -1, []),
}

# Design limits (see the module docstring).
LOW_MAX_DEG = 60.0             # "below the onset of the failure"
LAI_MIN_DEG = 90.0             # "close to Lai" range 90...130 deg
LOW_TOL = 0.25 * CM            # design tolerance on |r - r_file| below 60 deg (test: 0.3 cm)
SIGN_MARGIN = 0.5 * CM         # |r| >= this with the anatomical sign
R_MIN = 0.03                   # m
CLEARANCE = 0.005              # m, points outside the circle
BRANCH_MARGIN = 0.3            # rad, arc angle away from +-pi
PEDALING_DEG = (20.0, 110.0)   # model-data.md §7.4
PEDALING_TDC_MAX_DEG = 120.0   # top dead centre with the pelvis tilted forward (§2.2)
RAJ_FIT_DEG = (PEDALING_DEG[0], PEDALING_TDC_MAX_DEG)   # --fit rajagopal: "follow Rajagopal"
RAJ_MUSCLES = ("iliacus_r", "psoas_r")   # --fit rajagopal re-designs these, copies the others
GRID_SPAN = {"default": 0.07, "rajagopal": 0.10}   # m, grid of centres around the hip centre

REFERENCE = ("OpenSim 4.6, RajagopalLaiUhlrich2023.osim (Rajagopal et al. 2016; Lai et al. "
             "2017; Uhlrich et al. 2022)")
RAJ_REFERENCE = ("OpenSim 4.6, Rajagopal2016.osim (Rajagopal et al. 2016) for iliacus_r and "
                 "psoas_r; RajagopalLaiUhlrich2023.osim (Rajagopal et al. 2016; Lai et al. "
                 "2017; Uhlrich et al. 2022) for glut_max1/2/3_r, as in pedaling_wraps.json")


def rad(deg):
    return math.radians(deg)


def load_rider():
    with open(RIDER_JSON, encoding="utf-8") as f:
        return json.load(f)


def sha256_of(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


# -- 1. targets (OpenSim) --------------------------------------------------------------------

def opensim_targets():
    """{"lai2023"|"rajagopal2016": {gait2392 muscle: [r (cm) at HIP_DEG]}} and model info."""
    import opensim as osim
    osim.Logger.setLevelString("error")
    out, info = {}, {}
    for key, fname in (("lai2023", LAI_FILE), ("rajagopal2016", RAJ_FILE)):
        path = os.path.join(MODEL_DIR, fname)
        model = osim.Model(path)
        state = model.initSystem()
        cs = model.getCoordinateSet()
        coords = {cs.get(i).getName(): cs.get(i) for i in range(cs.getSize())}
        base = {}
        for name, c in coords.items():
            c.setClamped(state, False)
            c.setLocked(state, False)
            on_ground = c.getJoint().getParentFrame().findBaseFrame().getName() == "ground"
            base[name] = c.getDefaultValue() if on_ground else 0.0
        arms = {m: [] for m in MUSCLES}
        for hip in HIP_DEG:
            pose = dict(base, hip_flexion_r=rad(hip), knee_angle_r=rad(KNEE_FLEXION_DEG),
                        knee_angle_r_beta=rad(KNEE_FLEXION_DEG), ankle_angle_r=0.0)
            for name, v in pose.items():
                coords[name].setValue(state, v, False)
            model.realizePosition(state)
            for name, v in pose.items():
                got = coords[name].getValue(state)
                if got != v:
                    raise RuntimeError(f"{fname}: {name} read back {got!r}, set {v!r}")
            for m, (raj, _, _, _) in MUSCLES.items():
                mus = model.getMuscles().get(raj)
                arms[m].append(mus.computeMomentArm(state, coords["hip_flexion_r"]) / CM)
        out[key] = arms
        info[key] = {"file": fname, "sha256": sha256_of(path)}
    try:
        version = osim.GetVersionAndDate()
    except AttributeError:
        version = getattr(osim, "__version__", "unknown")
    return out, info, version


def cached_targets():
    with open(WRAPS_JSON, encoding="utf-8") as f:
        doc = json.load(f)
    tab = doc["target_moment_arms_cm"]
    for m in MUSCLES:
        if tab[m]["hip_flexion_deg"] != HIP_DEG:
            raise SystemExit(f"cached targets of {m} are on another hip grid; rerun with OpenSim")
    out = {k: {m: tab[m][k] for m in MUSCLES} for k in ("lai2023", "rajagopal2016")}
    return out, doc["target_models"], doc["opensim_version"]


# -- 2. design ------------------------------------------------------------------------------

def _pose_q(model, hip):
    return pathref.leg_coordinates(model, hip, -rad(KNEE_FLEXION_DEG), 0.0)


def crossing_samples(model, muscle, removed, hips_rad, h=FD_STEP):
    """The pelvis->femur segment's end points at each hip angle (and hip +- h), the active
    set frozen at the unperturbed pose (pathref.moment_arm's convention), plus the rest of the
    path length (segments that do not cross the hip)."""
    wraps = {muscle: {"removed_points": removed}}
    path = model["muscles"][muscle]["path"]
    P, Q0, Qp, Qm, rest = [], [], [], [], []
    for th in hips_rad:
        q = _pose_q(model, th)
        active = pathref.active_points(model, muscle, q, wraps)
        k = pathref.wrapped_segment(model, muscle, active)
        on = [p for p, a in zip(path, active) if a]
        ends = []
        for dq in (0.0, h, -h):
            qq = dict(q, hip_flexion_r=th + dq)
            poses = pathref.body_poses(model, qq)
            ends.append([pathref.point_in_pelvis(p, qq, poses) for p in on])
        pts = np.array(ends[0])
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        P.append(pts[k])
        Q0.append(pts[k + 1])
        Qp.append(ends[1][k + 1])
        Qm.append(ends[2][k + 1])
        rest.append(float(np.sum(seg) - seg[k]))
    return {"P": np.array(P), "Q0": np.array(Q0), "Qp": np.array(Qp), "Qm": np.array(Qm),
            "rest": np.array(rest), "h": h}


def wrap_lengths(P, Q, cx, cy, R, s):
    """Vectorised ``pathref.wrap_segment``: P, Q (n, 3); parameters (N,) -> lengths (N, n),
    arc angle Delta (N, n), unreduced arc angle (N, n), min distance margin (N,)."""
    px = P[None, :, 0] - cx[:, None]
    py = P[None, :, 1] - cy[:, None]
    qx = Q[None, :, 0] - cx[:, None]
    qy = Q[None, :, 1] - cy[:, None]
    dp, dq = np.hypot(px, py), np.hypot(qx, qy)
    r, sd = R[:, None], s[:, None]
    inside = (dp <= r) | (dq <= r)
    gp = np.arccos(np.clip(r / dp, -1.0, 1.0))
    gq = np.arccos(np.clip(r / dq, -1.0, 1.0))
    raw = sd * ((np.arctan2(qy, qx) - sd * gq) - (np.arctan2(py, px) + sd * gp))
    delta = np.pi - np.mod(np.pi - raw, 2.0 * np.pi)
    straight = np.linalg.norm(Q - P, axis=1)[None, :]
    lxy = (np.sqrt(np.maximum(dp * dp - r * r, 0.0)) + r * delta
           + np.sqrt(np.maximum(dq * dq - r * r, 0.0)))
    wrapped = np.hypot(lxy, (Q[:, 2] - P[:, 2])[None, :])
    on = ~inside & (delta > 0.0)
    margin = np.minimum(dp, dq).min(axis=1) - R
    return np.where(on, wrapped, straight), delta, raw, margin


def _evaluate(S, cx, cy, R, s):
    lp = wrap_lengths(S["P"], S["Qp"], cx, cy, R, s)[0]
    lm = wrap_lengths(S["P"], S["Qm"], cx, cy, R, s)[0]
    l0, delta, raw, margin = wrap_lengths(S["P"], S["Q0"], cx, cy, R, s)
    return -(lp - lm) / (2.0 * S["h"]), l0 + S["rest"][None, :], delta, raw, margin


def _file_curves(model, muscle, hips_rad):
    r = np.array([pathref.moment_arm(model, muscle, "hip", (th, -rad(KNEE_FLEXION_DEG), 0.0))
                  for th in hips_rad])
    L = np.array([pathref.path_length(model, muscle, th, -rad(KNEE_FLEXION_DEG), 0.0)
                  for th in hips_rad])
    return r, L


class Design:
    """Objective and constraints of one muscle's cylinder (module docstring, step 2).

    ``fit`` "default": ``target_cm`` is the Lai 2023 curve and the objective and constraints
    are those of step 2. ``fit`` "rajagopal": ``target_cm`` is the Rajagopal 2016 curve; the
    objective is RMS(r - r_Raj) over RAJ_FIT_DEG, the anatomical sign (|r| >= SIGN_MARGIN) is
    required only where r_Raj itself has it, and |r - r_file| is not bounded below
    LOW_MAX_DEG; radius, clearance and branch-cut limits are the default's."""

    def __init__(self, model, muscle, target_cm, fit="default"):
        _, _, self.sign, self.removed = MUSCLES[muscle]
        self.side = -1 if self.sign > 0 else +1
        self.deg = np.array(HIP_DEG)
        hips = np.radians(self.deg)
        self.S = crossing_samples(model, muscle, self.removed, hips)
        self.r_file, self.L_file = _file_curves(model, muscle, hips)
        self.target = np.array(target_cm) * CM
        self.low = self.deg <= LOW_MAX_DEG
        if fit == "default":
            high = self.deg >= LAI_MIN_DEG
            # (quantity, hip angles, target) of each RMS term of the objective
            self.terms = [("r", high, self.target), ("r", self.low, self.r_file),
                          ("L", self.low, self.L_file)]
            self.signed = np.ones(self.deg.shape, dtype=bool)
            self.low_tol = LOW_TOL
        elif fit == "rajagopal":
            fit_range = (self.deg >= RAJ_FIT_DEG[0]) & (self.deg <= RAJ_FIT_DEG[1])
            self.terms = [("r", fit_range, self.target)]
            self.signed = self.sign * self.target >= SIGN_MARGIN
            self.low_tol = None
        else:
            raise ValueError(f"unknown fit {fit!r}")

    def score(self, cx, cy, R):
        cx, cy, R = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (cx, cy, R))
        s = np.full(cx.shape, float(self.side))
        r, L, delta, raw, margin = _evaluate(self.S, cx, cy, R, s)
        ok = ((self.sign * r[:, self.signed]).min(axis=1) >= SIGN_MARGIN) & (R >= R_MIN)
        if self.low_tol is not None:
            low_err = np.abs(r[:, self.low] - self.r_file[self.low]).max(axis=1)
            ok &= low_err <= self.low_tol
        ok &= margin >= CLEARANCE
        # The arc angle stays off the branch cut of the (-pi, pi] reduction: no jump.
        ok &= (np.abs(delta) < np.pi - BRANCH_MARGIN).all(axis=1)
        ok &= (np.abs(np.diff(delta, axis=1)) < 1.0).all(axis=1)
        rms = lambda e: np.sqrt(np.mean(e * e, axis=1))
        j = None
        for quantity, sel, target in self.terms:
            term = rms((r if quantity == "r" else L)[:, sel] - target[sel])
            j = term if j is None else j + term
        return np.where(ok, j, np.inf)

    def search(self, hip_centre, span=0.07):
        """Grid (centre 2 mm, radius 1 mm) within +-span (default 7 cm) of the hip centre,
        radius up to 7 cm, then a pattern search with steps of 1 mm down to about 0.1 mm;
        returns (cx, cy, R) rounded to 0.1 mm."""
        offs = np.arange(-span, span + 1e-9, 0.002)
        radii = np.arange(R_MIN, 0.07 + 1e-9, 0.001)
        gx, gy, gr = np.meshgrid(hip_centre[0] + offs, hip_centre[1] + offs, radii, indexing="ij")
        gx, gy, gr = gx.ravel(), gy.ravel(), gr.ravel()
        best_j, best = np.inf, None
        for i in range(0, gx.size, 40000):
            j = self.score(gx[i:i + 40000], gy[i:i + 40000], gr[i:i + 40000])
            k = int(np.argmin(j))
            if j[k] < best_j:
                best_j, best = j[k], np.array([gx[i + k], gy[i + k], gr[i + k]])
        if best is None:
            raise RuntimeError("no feasible cylinder")
        step = 0.001
        moves = np.array([[a, b, c] for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)],
                         dtype=float)
        while step >= 1e-4 - 1e-12:
            while True:
                cand = best[None, :] + step * moves
                j = self.score(cand[:, 0], cand[:, 1], cand[:, 2])
                k = int(np.argmin(j))
                if j[k] < best_j - 1e-12:
                    best_j, best = j[k], cand[k]
                else:
                    break
            step /= 2.0 if step > 2e-4 else 10.0
        best = np.round(best, 4)
        if not np.isfinite(self.score(*best)[0]):
            raise RuntimeError("rounded design is infeasible")
        return tuple(float(v) for v in best)


def cylinder_only_check(model, muscle, hip_centre):
    """Can a cylinder on the file's own pelvis->femur segment (brim points kept) keep the
    muscle a flexor? Over centres within +-8 cm of the hip centre (2 mm grid), radii 1-9 cm
    (1 mm), both sides, and keeping |r - r_file| <= 0.3 cm below 60 deg: the largest hip
    flexion up to which r > 0 holds at every grid angle, and the same for the straight path."""
    deg = np.array(HIP_DEG)
    hips = np.radians(deg)
    S = crossing_samples(model, muscle, [], hips)
    r_file, _ = _file_curves(model, muscle, hips)
    low = deg <= LOW_MAX_DEG

    def reach(r):
        bad = r <= 0.0
        first = np.where(bad.any(axis=1), np.argmax(bad, axis=1), len(deg))
        return np.where(first > 0, deg[np.maximum(first - 1, 0)], -np.inf)

    offs = np.arange(-0.08, 0.08 + 1e-9, 0.002)
    radii = np.arange(0.01, 0.09 + 1e-9, 0.001)
    best = -np.inf
    for side in (-1.0, 1.0):
        gx, gy, gr = np.meshgrid(hip_centre[0] + offs, hip_centre[1] + offs, radii, indexing="ij")
        gx, gy, gr = gx.ravel(), gy.ravel(), gr.ravel()
        for i in range(0, gx.size, 40000):
            sl = slice(i, i + 40000)
            r, _, _, _, margin = _evaluate(S, gx[sl], gy[sl], gr[sl], np.full(gx[sl].size, side))
            ok = (np.abs(r[:, low] - r_file[low]).max(axis=1) <= 0.3 * CM) & (margin > 0.0)
            if ok.any():
                best = max(best, float(reach(r[ok]).max()))
    straight = float(reach(r_file[None, :])[0])
    # Closest sagittal approach of the femoral point to the pelvis point P2 (file path).
    d = np.hypot(*(S["Q0"][:, :2] - S["P"][:, :2]).T)
    k = int(np.argmin(np.where(deg > LOW_MAX_DEG, d, np.inf)))
    return {"max_positive_deg_any_cylinder": best, "max_positive_deg_straight": straight,
            "closest_sagittal_approach_cm": float(d[k] / CM), "at_hip_deg": float(deg[k])}


# -- 3. evaluation with pathref, JSON ---------------------------------------------------------

def wrapped_columns(model, wraps, hip_deg=HIP_DEG):
    cols = {}
    for m in MUSCLES:
        cols[m] = {
            "gait2392_straight": [
                pathref.moment_arm(model, m, "hip", (rad(t), -rad(KNEE_FLEXION_DEG), 0.0)) / CM
                for t in hip_deg],
            "chainopt_wrapped": [
                pathref.moment_arm(model, m, "hip", (rad(t), -rad(KNEE_FLEXION_DEG), 0.0),
                                   wraps=wraps) / CM for t in hip_deg],
        }
    return cols


def wrap_events(model, muscle, wraps, lo=-10.0, hi=130.0, step=0.5):
    """Hip angles (deg) where the wrap switches on or off (bisection to 1e-9 rad)."""
    def on(t):
        q = _pose_q(model, t)
        active = pathref.active_points(model, muscle, q, wraps)
        k = pathref.wrapped_segment(model, muscle, active)
        poses = pathref.body_poses(model, q)
        pts = [pathref.point_in_pelvis(p, q, poses)
               for p, a in zip(model["muscles"][muscle]["path"], active) if a]
        return pathref.wrap_segment(pts[k], pts[k + 1], pathref.muscle_wrap(wraps, muscle))[1][
            "active"]
    events = []
    grid = np.radians(np.arange(lo, hi + 1e-9, step))
    states = [on(t) for t in grid]
    for a, b, sa, sb in zip(grid[:-1], grid[1:], states[:-1], states[1:]):
        if sa != sb:
            while b - a > 1e-9:
                c = 0.5 * (a + b)
                if on(c) == sa:
                    a = c
                else:
                    b = c
            events.append((math.degrees(0.5 * (a + b)), "on" if sb else "off"))
    return events


def _at(cols, key, deg):
    return cols[key][HIP_DEG.index(deg)]


def _rationale_head(muscle, wrap, events, check, hip_centre):
    """The cylinder, its contact events and (iliacus, psoas) why the brim points go."""
    raj, actuator, sign, removed = MUSCLES[muscle]
    cx, cy = wrap["center"]
    off = ((cx - hip_centre[0]) / CM, (cy - hip_centre[1]) / CM)
    ev = ", ".join(f"{'onset' if s == 'on' else 'lift-off'} at {a:.1f} deg" for a, s in events)
    text = (f"{actuator} part ({raj} in the Lai/Rajagopal models). Centre {off[0]:+.1f} cm "
            f"anterior, {off[1]:+.1f} cm superior of the hip centre, R = "
            f"{wrap['radius'] / CM:.1f} cm, side {wrap['side']:+d} (path "
            f"{'anterior' if wrap['side'] < 0 else 'posterior'} to the centre). ")
    if events:
        text += f"Wrap {ev}. "
    else:
        text += f"The path stays on the cylinder over {HIP_DEG[0]:.0f}-{HIP_DEG[-1]:.0f} deg. "
    if removed:
        text += (f"The brim via points {removed[0]} and {removed[1]} are left out: the "
                 f"femoral point passes {check['closest_sagittal_approach_cm']:.1f} cm from P2 "
                 f"in the sagittal plane at {check['at_hip_deg']:.1f} deg, so the segment after "
                 f"P2 has almost no sagittal extent there, and no cylinder on it (centres "
                 f"within 8 cm of the hip centre, R 1-9 cm, either side, moment arm within 0.3 "
                 f"cm of the file's below {LOW_MAX_DEG:.0f} deg) keeps the moment arm positive "
                 f"beyond {check['max_positive_deg_any_cylinder']:.1f} deg, the last positive "
                 f"grid angle of the straight path. The cylinder stands in for "
                 f"both brim points (they are a piecewise-linear stand-in for wrapping, "
                 f"model-data.md §7.2)")
        if any(state == "off" for _, state in events):
            text += " and the path leaves it once the straight line from P1 clears it"
        text += ". "
    return text


def rationale(muscle, wrap, cols, lai, events, check, hip_centre):
    r_w, r_f = np.array(cols["chainopt_wrapped"]), np.array(cols["gait2392_straight"])
    deg = np.array(HIP_DEG)
    low = deg <= LOW_MAX_DEG
    hi = deg >= LAI_MIN_DEG
    dev = np.array(r_w) - np.array(lai)
    text = _rationale_head(muscle, wrap, events, check, hip_centre)
    text += (f"Max |change| of the moment arm below {LOW_MAX_DEG:.0f} deg: "
             f"{np.abs(r_w[low] - r_f[low]).max():.2f} cm. At 90/110/130 deg: "
             f"{_at(cols, 'chainopt_wrapped', 90.0):+.2f}/"
             f"{_at(cols, 'chainopt_wrapped', 110.0):+.2f}/"
             f"{_at(cols, 'chainopt_wrapped', 130.0):+.2f} cm (Lai 2023 "
             f"{lai[HIP_DEG.index(90.0)]:+.2f}/{lai[HIP_DEG.index(110.0)]:+.2f}/"
             f"{lai[HIP_DEG.index(130.0)]:+.2f}); deviation from Lai over 90-130 deg: RMS "
             f"{np.sqrt(np.mean(dev[hi] ** 2)):.2f} cm, max {np.abs(dev[hi]).max():.2f} cm.")
    return text


def _deg_runs(deg):
    """'a-b deg' for each run of consecutive HIP_DEG grid angles in ``deg``."""
    idx = [HIP_DEG.index(float(t)) for t in deg]
    runs, start = [], 0
    for i in range(1, len(idx) + 1):
        if i == len(idx) or idx[i] != idx[i - 1] + 1:
            runs.append(f"{HIP_DEG[idx[start]]:.1f}-{HIP_DEG[idx[i - 1]]:.1f}")
            start = i
    return ", ".join(runs) + " deg"


def fit_deviation(r_cm, target_cm, lo=RAJ_FIT_DEG[0], hi=RAJ_FIT_DEG[1]):
    """RMS and max |r - target| (cm) over lo...hi deg of HIP_DEG, and where the max is."""
    deg = np.array(HIP_DEG)
    sel = (deg >= lo) & (deg <= hi)
    dev = np.array(r_cm)[sel] - np.array(target_cm)[sel]
    k = int(np.argmax(np.abs(dev)))
    return float(np.sqrt(np.mean(dev ** 2))), float(abs(dev[k])), float(deg[sel][k])


def rationale_rajagopal(muscle, wrap, cols, raj, default_r, events, check, hip_centre,
                        dl_mm):
    """``--fit rajagopal``: the fit to Rajagopal 2016 over RAJ_FIT_DEG, the arms at
    60/90/110/120 deg, the default design's fit for comparison, the change from the file's arm
    below LOW_MAX_DEG and the length change."""
    r_w, r_f = np.array(cols["chainopt_wrapped"]), np.array(cols["gait2392_straight"])
    deg = np.array(HIP_DEG)
    low = deg <= LOW_MAX_DEG
    rms, mx, at = fit_deviation(r_w, raj)
    rms_d, mx_d, at_d = fit_deviation(default_r, raj)
    k = int(np.argmax(np.abs(r_w[low] - r_f[low])))
    signed = deg[np.array(raj) * MUSCLES[muscle][2] >= SIGN_MARGIN / CM]
    lo, hi = RAJ_FIT_DEG
    text = _rationale_head(muscle, wrap, events, check, hip_centre)
    text += (f"Designed to follow Rajagopal 2016 (Rajagopal2016.osim) over hip flexion "
             f"{lo:.0f}-{hi:.0f} deg (pedaling, to top dead centre with forward pelvic tilt): "
             f"deviation RMS {rms:.2f} cm, max {mx:.2f} cm at {at:.1f} deg (pedaling_wraps.json: "
             f"RMS {rms_d:.2f} cm, max {mx_d:.2f} cm at {at_d:.1f} deg). At 60/90/110/120 deg: "
             + "/".join(f"{_at(cols, 'chainopt_wrapped', t):+.2f}" for t in
                        (60.0, 90.0, 110.0, 120.0))
             + " cm (Rajagopal 2016 "
             + "/".join(f"{raj[HIP_DEG.index(t)]:+.2f}" for t in (60.0, 90.0, 110.0, 120.0))
             + f"). Flexor sign (r >= {SIGN_MARGIN / CM:.1f} cm) required where Rajagopal's "
             f"arm has it ({_deg_runs(signed)}); the moment arm below {LOW_MAX_DEG:.0f} deg is "
             f"not held to the file's: max |change| {np.abs(r_w[low] - r_f[low]).max():.2f} cm "
             f"at {deg[low][k]:.1f} deg. Length minus gait2392's straight path: "
             f"{min(dl_mm):+.1f} to {max(dl_mm):+.1f} mm over {HIP_DEG[0]:.0f}-"
             f"{HIP_DEG[-1]:.0f} deg.")
    return text


def length_change_mm(model, wraps, muscle, hip_deg):
    return [1000.0 * (pathref.path_length(model, muscle, rad(t), -rad(KNEE_FLEXION_DEG), 0.0,
                                          wraps=wraps)
                      - pathref.path_length(model, muscle, rad(t), -rad(KNEE_FLEXION_DEG), 0.0))
            for t in hip_deg]


DESCRIPTION_BODY = (
    "Each cylinder's axis is the pelvis z axis; 'center' (m) and 'radius' "
    "(m) are in the pelvis frame; 'side' +1/-1: the path goes counterclockwise/"
    "clockwise around the centre seen from the right (+z toward the viewer, x "
    "anterior, y superior). The wrap acts on the segment from the last active pelvis "
    "point to the next active (femur) point, after leaving out 'removed_points'; "
    "geometry and length in tests/pathref.py (wrap_segment). glut_max1/2/3_r form "
    "the GMAX actuator, iliacus_r and psoas_r the PSOAS one; each has its own "
    "cylinder. target_moment_arms_cm: hip flexion moment arm (cm, + = flexor) at knee "
    "flexion 60 deg, ankle 0, other coordinates 0; lai2023/rajagopal2016 from OpenSim "
    "(computeMomentArm about hip_flexion_r), gait2392_straight/chainopt_wrapped from "
    "tests/pathref.py on python/chainopt/data/gait2392_rider.json; length_change_mm = "
    "wrapped minus straight musculotendon length. ")


def build_document(model, targets, target_info, version, params, checks, fit="default",
                   base=None):
    """The chainopt-wraps/1 document. ``fit`` "default": ``params`` has every muscle.
    ``fit`` "rajagopal": ``params`` has RAJ_MUSCLES; the other wraps are copied from ``base``,
    the default document, whose ``chainopt_wrapped`` column the rationale compares with."""
    hip_centre = model["joints"]["hip"]["location_in_parent"][:2]
    wraps = {}
    for m in MUSCLES:
        if m not in params:
            wraps[m] = copy.deepcopy(base["wraps"][m])
            continue
        cx, cy, R = params[m]
        wraps[m] = {"center": [cx, cy], "radius": R, "side": -1 if MUSCLES[m][2] > 0 else 1,
                    "segment": "pelvis->femur", "removed_points": list(MUSCLES[m][3]),
                    "rationale": ""}
    cols = wrapped_columns(model, wraps)
    dl = {m: length_change_mm(model, wraps, m, HIP_DEG) for m in MUSCLES}
    for m in params:
        if fit == "default":
            wraps[m]["rationale"] = rationale(m, wraps[m], cols[m], targets["lai2023"][m],
                                              wrap_events(model, m, wraps), checks.get(m),
                                              hip_centre)
        else:
            wraps[m]["rationale"] = rationale_rajagopal(
                m, wraps[m], cols[m], targets["rajagopal2016"][m],
                base["target_moment_arms_cm"][m]["chainopt_wrapped"],
                wrap_events(model, m, wraps), checks.get(m), hip_centre, dl[m])
    table = {}
    for m in MUSCLES:
        table[m] = {"hip_flexion_deg": HIP_DEG,
                    "lai2023": [round(v, 4) for v in targets["lai2023"][m]],
                    "rajagopal2016": [round(v, 4) for v in targets["rajagopal2016"][m]],
                    "gait2392_straight": [round(v, 4) for v in cols[m]["gait2392_straight"]],
                    "chainopt_wrapped": [round(v, 4) for v in cols[m]["chainopt_wrapped"]],
                    "length_change_mm": [round(v, 3) for v in dl[m]]}
    if fit == "default":
        description = (
            "Sagittal wrap cylinders for the hip muscles of gait2392 whose straight-segment "
            "paths reverse their hip flexion moment arm in the pedaling range (model-data.md "
            "§7.3-7.4). " + DESCRIPTION_BODY + "Generated by tools/design_hip_wraps.py.")
        reference = REFERENCE
    else:
        description = (
            "Alternative to pedaling_wraps.json: sagittal wrap cylinders for the hip muscles "
            "of gait2392 whose straight-segment paths reverse their hip flexion moment arm in "
            "the pedaling range (model-data.md §7.3-7.4), with the cylinders of iliacus_r and "
            "psoas_r designed so that their hip flexion moment arm follows Rajagopal 2016 "
            f"(rajagopal2016 column) over hip flexion {RAJ_FIT_DEG[0]:.0f}-"
            f"{RAJ_FIT_DEG[1]:.0f} deg, the pedaling range to top dead centre with forward "
            "pelvic tilt (pedaling_wraps.json keeps them flexors to 130 deg and their moment "
            f"arm within {LOW_TOL / CM:.2f} cm of the file's below {LOW_MAX_DEG:.0f} deg); "
            "the glut_max1/2/3_r cylinders are those of pedaling_wraps.json. "
            + DESCRIPTION_BODY
            + "Generated by tools/design_hip_wraps.py --fit rajagopal.")
        reference = RAJ_REFERENCE
    return {
        "format": "chainopt-wraps/1",
        "description": description,
        "frame": "pelvis (gait2392)",
        "wraps": wraps,
        "reference": reference,
        "opensim_version": version,
        "target_models": target_info,
        "target_pose": {"knee_flexion_deg": KNEE_FLEXION_DEG,
                        "gait2392_knee_angle_r_deg": -KNEE_FLEXION_DEG,
                        "rajagopal_knee_angle_r_deg": KNEE_FLEXION_DEG,
                        "ankle_angle_r_deg": 0.0},
        "target_names": {m: v[0] for m, v in MUSCLES.items()},
        "target_moment_arms_cm": table,
    }


# -- 4. figure ---------------------------------------------------------------------------------

def _arm_curve(model, m, hip_deg, wraps=None):
    """Hip flexion moment arm (cm) of ``m`` at ``hip_deg`` (pathref), straight or wrapped."""
    return [pathref.moment_arm(model, m, "hip", (rad(t), -rad(KNEE_FLEXION_DEG), 0.0),
                               wraps=wraps) / CM for t in hip_deg]


def _shade_pedaling(ax):
    ax.axvspan(*PEDALING_DEG, color="#fde9c9", zorder=0)
    ax.axvspan(PEDALING_DEG[1], PEDALING_TDC_MAX_DEG, color="#fdf4e6", zorder=0)
    ax.axhline(0.0, color="0.3", lw=0.8, zorder=1)


def _mark_events(ax, model, m, wraps, color):
    for a, _ in wrap_events(model, m, wraps):
        r = pathref.moment_arm(model, m, "hip", (rad(a), -rad(KNEE_FLEXION_DEG), 0.0),
                               wraps=wraps) / CM
        ax.plot([a], [r], "o", ms=6, mfc="white", mec=color, mew=1.8, zorder=5,
                label="wrap onset / lift-off")


def _hip_axis(ax, ylabel):
    ax.set_xlim(-10, 130)
    ax.set_xticks(range(-10, 131, 20))
    ax.grid(True, color="0.88", lw=0.6)
    ax.set_xlabel("hip flexion (deg)")
    ax.set_ylabel(ylabel)


def _pedaling_patches(mpatches):
    return ([mpatches.Patch(color="#fde9c9"), mpatches.Patch(color="#fdf4e6")],
            [f"pedaling range {PEDALING_DEG[0]:.0f}-{PEDALING_DEG[1]:.0f} deg",
             f"top dead centre with forward pelvic tilt, to {PEDALING_TDC_MAX_DEG:.0f} deg"])


def _share_ylim_and_legend(axes, cells, nlines, mpatches):
    """One y range per row over the panels at `cells` (row, column) of the 2 x 3 grid, and the
    legend (the first `nlines` curves of panel (0, 0) and the pedaling-range patches) in the
    otherwise empty panel (0, 2), which is returned."""
    for row in (0, 1):
        cols = [j for j in range(3) if (row, j) in cells]
        lo = min(axes[row][j].get_ylim()[0] for j in cols)
        hi = max(axes[row][j].get_ylim()[1] for j in cols)
        for j in cols:
            axes[row][j].set_ylim(lo, hi)
    leg = axes[0][2]
    leg.axis("off")
    handles, labels = axes[0][0].get_legend_handles_labels()
    more_h, more_l = _pedaling_patches(mpatches)
    leg.legend(handles[:nlines] + more_h, labels[:nlines] + more_l, loc="upper left",
               fontsize=10.5, frameon=False)
    return leg


def draw_figure(model, doc, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.patches as mpatches
    import matplotlib.pyplot as plt

    fine = np.arange(-10.0, 130.0 + 1e-9, 0.5)
    fig, axes = plt.subplots(2, 3, figsize=(13.5, 8.2), constrained_layout=True)
    layout = {"iliacus_r": (0, 0), "psoas_r": (0, 1), "glut_max1_r": (1, 0),
              "glut_max2_r": (1, 1), "glut_max3_r": (1, 2)}
    wraps = doc["wraps"]
    for m, (i, j) in layout.items():
        ax = axes[i][j]
        tab = doc["target_moment_arms_cm"][m]
        straight = _arm_curve(model, m, fine)
        wrapped = _arm_curve(model, m, fine, wraps)
        _shade_pedaling(ax)
        ax.plot(fine, straight, ls="--", color="#7f7f7f", lw=1.8, label="gait2392, straight")
        ax.plot(fine, wrapped, ls="-", color="#1f5fa8", lw=2.2, label="chainopt, wrapped")
        ax.plot(tab["hip_flexion_deg"], tab["lai2023"], ls=":", color="#c0392b", lw=2.4,
                label="Lai 2023 (OpenSim)")
        _mark_events(ax, model, m, wraps, "#1f5fa8")
        w = wraps[m]
        ax.set_title(f"{m}  ({MUSCLES[m][1]}):  R = {w['radius'] / CM:.1f} cm, "
                     f"side {w['side']:+d}", fontsize=11)
        _hip_axis(ax, "hip flexion moment arm (cm)\n+ flexor, - extensor")
    leg = _share_ylim_and_legend(axes, set(layout.values()), 4, mpatches)
    leg.text(0.0, 0.38,
             "Knee flexion 60 deg, ankle 0 deg, other coordinates 0.\n"
             "Wrap cylinders: python/chainopt/data/pedaling_wraps.json.\n"
             "iliacus_r, psoas_r: brim via points P2, P3 replaced\nby the cylinder.\n"
             "Lai 2023 = RajagopalLaiUhlrich2023.osim\n"
             "(identical to Rajagopal2016 for these muscles).\n"
             "The wrapped moment arm has a corner where the wrap\nstarts or ends "
             "(the length is C1 there).\n"
             "side -1: path anterior to the cylinder centre (clockwise\nseen from the right); "
             "+1: posterior.",
             transform=leg.transAxes, fontsize=10, va="top")
    fig.suptitle("Hip flexion moment arm of the gait2392 hip muscles: straight segments vs "
                 "sagittal wrap cylinders vs Lai 2023", fontsize=13)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def draw_figure_rajagopal(model, doc, base, path):
    """``--fit rajagopal``: iliacus_r and psoas_r, moment arms (top) and their deviation from
    Rajagopal 2016 (bottom): straight path, the default wraps (``base``) and the fit."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.patches as mpatches
    import matplotlib.pyplot as plt

    fine = np.arange(-10.0, 130.0 + 1e-9, 0.5)
    fig, axes = plt.subplots(2, 3, figsize=(13.5, 8.2), constrained_layout=True)
    wraps = doc["wraps"]
    styles = (("gait2392_straight", "gait2392, straight", "--", "#7f7f7f", 1.8),
              ("default", "chainopt default wraps (pedaling_wraps.json)", "-", "#8fb3de", 2.0),
              ("chainopt_wrapped", "chainopt, fitted to Rajagopal", "-", "#1f5fa8", 2.4))
    notes = []
    for j, m in enumerate(RAJ_MUSCLES):
        ax, dax = axes[0][j], axes[1][j]
        tab = doc["target_moment_arms_cm"][m]
        grid, raj = np.array(tab["hip_flexion_deg"]), np.array(tab["rajagopal2016"])
        grid_cols = {"gait2392_straight": tab["gait2392_straight"],
                     "default": base["target_moment_arms_cm"][m]["chainopt_wrapped"],
                     "chainopt_wrapped": tab["chainopt_wrapped"]}
        curves = {"gait2392_straight": _arm_curve(model, m, fine),
                  "default": _arm_curve(model, m, fine, base["wraps"]),
                  "chainopt_wrapped": _arm_curve(model, m, fine, wraps)}
        for a in (ax, dax):
            _shade_pedaling(a)
        for key, label, ls, color, lw in styles:
            ax.plot(fine, curves[key], ls=ls, color=color, lw=lw, label=label)
            dax.plot(grid, np.array(grid_cols[key]) - raj, ls=ls, color=color, lw=lw)
        ax.plot(grid, raj, ls=":", color="#c0392b", lw=2.4, label="Rajagopal 2016 (OpenSim)")
        _mark_events(ax, model, m, wraps, "#1f5fa8")
        w = wraps[m]
        ax.set_title(f"{m}  ({MUSCLES[m][1]}):  fit R = {w['radius'] / CM:.1f} cm, "
                     f"side {w['side']:+d}", fontsize=11)
        dax.set_title(f"{m}: deviation from Rajagopal 2016", fontsize=11)
        _hip_axis(ax, "hip flexion moment arm (cm)\n+ flexor, - extensor")
        _hip_axis(dax, "moment arm minus Rajagopal 2016 (cm)")
        for a in (ax, dax):
            a.axvline(RAJ_FIT_DEG[0], color="0.45", lw=0.8, ls="-.")
            a.axvline(RAJ_FIT_DEG[1], color="0.45", lw=0.8, ls="-.")
        dev = [fit_deviation(grid_cols[k], raj) for k in ("chainopt_wrapped", "default",
                                                          "gait2392_straight")]
        dl = tab["length_change_mm"]
        notes.append(f"{m}: RMS / max |dev.| fit {dev[0][0]:.2f} / {dev[0][1]:.2f} cm,\n"
                     f"   default {dev[1][0]:.2f} / {dev[1][1]:.2f}, straight "
                     f"{dev[2][0]:.2f} / {dev[2][1]:.2f} cm;\n"
                     f"   fit's length minus straight {min(dl):+.0f} to {max(dl):+.0f} mm")
    _share_ylim_and_legend(axes, {(r, j) for r in (0, 1) for j in (0, 1)}, 5, mpatches)
    txt = axes[1][2]
    txt.axis("off")
    txt.text(0.0, 1.0,
             f"Fit range {RAJ_FIT_DEG[0]:.0f}-{RAJ_FIT_DEG[1]:.0f} deg (dash-dot lines):\n"
             + "\n".join(notes) + "\n\n"
             "Knee flexion 60 deg, ankle 0 deg, other coordinates 0.\n"
             "Fitted cylinders: python/chainopt/data/\npedaling_wraps_rajagopal.json "
             "(glut_max1/2/3_r as in\npedaling_wraps.json). Brim via points P2, P3\n"
             "replaced by the cylinder in both designs.\n"
             "Rajagopal 2016 = Rajagopal2016.osim (identical to\n"
             "RajagopalLaiUhlrich2023.osim for these muscles).\n"
             + ("Circles: onset / lift-off of the fitted wrap." if any(
                 wrap_events(model, m, wraps) for m in RAJ_MUSCLES) else
                "The fitted wraps stay in contact over -10-130 deg."),
             transform=txt.transAxes, fontsize=10, va="top")
    fig.suptitle("Hip flexion moment arm of iliacus_r and psoas_r: sagittal wrap cylinders "
                 f"fitted to Rajagopal 2016 over {RAJ_FIT_DEG[0]:.0f}-{RAJ_FIT_DEG[1]:.0f} deg",
                 fontsize=13)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)


# -- main ---------------------------------------------------------------------------------------

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cached-targets", action="store_true",
                    help="read the OpenSim targets from the existing wraps JSON")
    ap.add_argument("--no-figure", action="store_true")
    ap.add_argument("--fit", choices=("default", "rajagopal"), default="default",
                    help="default: pedaling_wraps.json; rajagopal: iliacus_r and psoas_r "
                         "fitted to Rajagopal 2016 over %g-%g deg, "
                         "pedaling_wraps_rajagopal.json" % RAJ_FIT_DEG)
    args = ap.parse_args(argv)

    model = load_rider()
    if args.cached_targets:
        targets, info, version = cached_targets()
    else:
        try:
            targets, info, version = opensim_targets()
        except ImportError:
            print("opensim not importable: using the cached targets of", WRAPS_JSON)
            targets, info, version = cached_targets()
    # The JSON stores the targets to 1e-4 cm; use the same numbers for the design.
    targets = {k: {m: [round(v, 4) for v in col] for m, col in tab.items()}
               for k, tab in targets.items()}
    hip_centre = model["joints"]["hip"]["location_in_parent"][:2]
    if args.fit == "default":
        redesign, target_key, base = MUSCLES, "lai2023", None
        out_json, out_fig = WRAPS_JSON, FIGURE
    else:
        # The gluteal cylinders and the comparison come from the default design's file.
        with open(WRAPS_JSON, encoding="utf-8") as f:
            base = json.load(f)
        redesign, target_key = RAJ_MUSCLES, "rajagopal2016"
        out_json, out_fig = RAJ_WRAPS_JSON, RAJ_FIGURE
    params, checks = {}, {}
    for m in redesign:
        if MUSCLES[m][3]:
            checks[m] = cylinder_only_check(model, m, hip_centre)
            print(m, "cylinder-only check:", checks[m])
        params[m] = Design(model, m, targets[target_key][m], args.fit).search(
            hip_centre, GRID_SPAN[args.fit])
        print(m, "centre (%.4f, %.4f) m, R %.4f m" % params[m])
    doc = build_document(model, targets, info, version, params, checks, args.fit, base)
    if args.fit == "rajagopal":
        low = np.array(HIP_DEG) <= LOW_MAX_DEG
        for m in RAJ_MUSCLES:
            tab = doc["target_moment_arms_cm"][m]
            dev = fit_deviation(tab["chainopt_wrapped"], tab["rajagopal2016"])
            dev0 = fit_deviation(base["target_moment_arms_cm"][m]["chainopt_wrapped"],
                                 tab["rajagopal2016"])
            low_dev = np.abs(np.subtract(tab["chainopt_wrapped"], tab["gait2392_straight"]))
            print(f"{m} minus Rajagopal over {RAJ_FIT_DEG[0]:.0f}-{RAJ_FIT_DEG[1]:.0f} deg: "
                  f"RMS {dev[0]:.3f} cm, max {dev[1]:.3f} cm at {dev[2]:.1f} deg (default "
                  f"wraps: RMS {dev0[0]:.3f}, max {dev0[1]:.3f} cm); max |r - r_file| below "
                  f"{LOW_MAX_DEG:.0f} deg: {low_dev[low].max():.3f} cm")
    with open(out_json, "w", encoding="utf-8") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    print("wrote", os.path.relpath(out_json, REPO_ROOT))
    if not args.no_figure:
        try:
            if args.fit == "default":
                draw_figure(model, doc, out_fig)
            else:
                draw_figure_rajagopal(model, doc, base, out_fig)
            print("wrote", os.path.relpath(out_fig, REPO_ROOT))
        except ImportError:
            print("matplotlib not importable: figure skipped")
    return 0


if __name__ == "__main__":
    sys.exit(main())
