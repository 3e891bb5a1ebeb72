"""Plotting helpers.  Each takes a result (or rings) and an optional matplotlib Axes and returns
the Axes.  Crank angles follow the paper's convention: 0 deg at top dead centre, positive
clockwise seen from the drive side.  matplotlib is imported lazily."""

from __future__ import annotations

import math

import numpy as np

from . import _validate as V
from .chainring import Chainring

#: Crank length of the paper's model [m].
CRANK_LENGTH = 0.175


def _axes(ax, **subplot_kw):
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    _, ax = plt.subplots(figsize=(5.5, 5.5), **subplot_kw)
    return ax


def _as_rings(rings):
    if isinstance(rings, Chainring):
        return [rings]
    rings = list(rings)
    for i, r in enumerate(rings):
        if not isinstance(r, Chainring):
            raise TypeError(f"rings[{i}] must be a Chainring, got {type(r).__name__}")
    return rings


def plot_ring(rings, ax=None, *, crank_angle_deg: float = 0.0, show_crank: bool = True,
              crank_length: float = CRANK_LENGTH, reference: Chainring | None = None,
              show_major_axis: bool = True, labels=None):
    """Draw chainring pitch curves in the drive-side view (x forward, y up, mm) with the right
    crank arm and pedal at ``crank_angle_deg`` (0 = top dead centre), as in the paper's Fig. 4.

    ``rings``: a Chainring or a list of them.  ``reference``: a ring drawn as a thin line
    (default: the circular ring with the first ring's teeth; ``False`` for none).
    """
    rings = _as_rings(rings)
    ax = _axes(ax)
    crank_angle_deg = V.real("crank_angle_deg", crank_angle_deg)
    if reference is None:
        reference = Chainring.circular(rings[0].teeth) if not rings[0].is_circular else False
    if reference:
        p = reference.outline_world(720, crank_angle_deg) * 1e3
        ax.plot(np.r_[p[:, 0], p[0, 0]], np.r_[p[:, 1], p[0, 1]], color="0.55", lw=0.8,
                label=reference.name or "reference")
    styles = _ring_styles(rings)
    for i, ring in enumerate(rings):
        p = ring.outline_world(720, crank_angle_deg) * 1e3
        lab = (labels[i] if labels is not None else None) or ring.name or repr(ring)
        (line,) = ax.plot(np.r_[p[:, 0], p[0, 0]], np.r_[p[:, 1], p[0, 1]], **styles[i],
                          label=lab)
        if show_major_axis and not ring.is_circular:
            # major axis: direction of the largest radius, drawn through the centre
            ang = math.radians(90.0 - crank_angle_deg + ring.orientation_deg)
            r = ring.r_max * 1e3
            ax.plot([-r * math.cos(ang), r * math.cos(ang)], [-r * math.sin(ang),
                                                              r * math.sin(ang)],
                    color=line.get_color(), lw=0.6, ls="--")
    if show_crank:
        ang = math.radians(90.0 - crank_angle_deg)
        L = crank_length * 1e3
        for sgn, col in ((1, "k"), (-1, "0.4")):
            x, y = sgn * L * math.cos(ang), sgn * L * math.sin(ang)
            ax.plot([0, x], [0, y], color=col, lw=3, solid_capstyle="round", zorder=5)
            ax.plot([x - 45 * math.cos(0), x + 45], [y, y], color=col, lw=5, zorder=5)
        ax.plot(0, 0, "o", color="k", ms=6, zorder=6)
        ax.annotate("right crank", (0.5 * L * math.cos(ang), 0.5 * L * math.sin(ang)),
                    textcoords="offset points", xytext=(6, 0), fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlabel("forward (mm)")
    ax.set_ylabel("up (mm)")
    ax.set_title(f"Chainring, drive side, crank at {crank_angle_deg:g} deg")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=1, frameon=False)
    return ax


def _ring_styles(rings) -> list:
    """Line styles of rings: circular ones thin grey, the others take the colour cycle and the
    dash styles in order, so a ring has the same colour in plot_ring and plot_crank_speed
    whether or not a circular ring is in the list."""
    dashes = ["-", "-.", ":", "--"]
    out, k = [], 0
    for ring in rings:
        if ring.is_circular:
            out.append({"color": "0.45", "lw": 1.0, "ls": "-"})
        else:
            out.append({"color": f"C{k % 10}", "lw": 1.7, "ls": dashes[k % len(dashes)]})
            k += 1
    return out


def plot_crank_speed(rings, cadence_rpm: float = 90.0, ax=None, *, mode: str = "chainline",
                     labels=None, regions=None):
    """omega / omega_c against crank angle for one or more rings (the paper's Fig. 3).

    ``regions``: optional crank-angle boundaries in degrees to shade, e.g. the paper's
    (330, 30, 150, 210).
    """
    rings = _as_rings(rings)
    ax = _axes(ax)
    styles = _ring_styles(rings)
    for i, ring in enumerate(rings):
        ck = ring.crank_kinematics(cadence_rpm, n=721, mode=mode)
        th = np.r_[ck.theta_deg, 360.0]
        v = np.r_[ck.speed_ratio, ck.speed_ratio[0]]
        lab = (labels[i] if labels is not None else None) or ring.name or repr(ring)
        ax.plot(th, v, **styles[i], label=lab)
    if regions:
        # regions R1..Rn between consecutive boundaries; odd-numbered ones shaded
        b = [float(x) % 360 for x in regions]
        for k in range(len(b)):
            lo, hi = b[k], b[(k + 1) % len(b)]
            mid = (lo + ((hi - lo) % 360) / 2) % 360
            if lo > hi:  # wraps through 0: label it inside the axes
                mid = hi / 2 if hi >= 360 - lo else (lo + 360) / 2
            ax.annotate(f"R{k + 1}", (mid, 1.0), xycoords=("data", "axes fraction"),
                        xytext=(0, -12), textcoords="offset points", ha="center", fontsize=8,
                        color="0.35")
            if k % 2:
                continue
            if lo > hi:
                ax.axvspan(lo, 360, color="0.92", zorder=0)
                ax.axvspan(0, hi, color="0.92", zorder=0)
            else:
                ax.axvspan(lo, hi, color="0.92", zorder=0)
    ax.axhline(1.0, color="0.5", lw=0.6)
    ax.set_xlim(0, 360)
    ax.set_xticks(np.arange(0, 361, 45))
    ax.set_xlabel("crank angle (deg; 0 = TDC, clockwise)")
    ax.set_ylabel(r"$\omega / \omega_c$")
    ax.set_title(f"Crank angular velocity at {cadence_rpm:g} rpm ({mode} radius)")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8, loc="lower right")
    return ax


def _cycle_axes(res, k=-1):
    c = res.cycle(k)
    th = np.degrees(res.crank_angle[c] - res.crank_angle[c][0])
    return c, th


def plot_cycle(res, axes=None, *, leg: int = 0, groups=None):
    """One analysed cycle of a :class:`~chainopt.SimResult`: crank torque and power (both legs
    and this leg), joint angles, pedal angle, and activations by muscle group, against the right
    crank angle.  ``axes``: four Axes or None (a new 4 x 1 figure).  Returns the axes."""
    if axes is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(4, 1, figsize=(7.5, 10.5), sharex=True)
    c, th = _cycle_axes(res)
    ax = axes[0]
    ax.plot(th, res.crank_power[c], color="k", lw=1.8, label="crank power, both legs")
    ax.plot(th, res.leg_crank_power[c, leg], color="C0", lw=1.2,
            label=f"{'right' if leg == 0 else 'left'} leg")
    ax.axhline(res.mean_crank_power, color="k", ls=":", lw=1,
               label=f"mean {res.mean_crank_power:.0f} W")
    ax.set_ylabel("power (W)")
    ax2 = ax.twinx()
    ax2.plot(th, res.crank_torque[c], color="C3", lw=1, ls="--")
    ax2.set_ylabel("crank torque (N m)", color="C3")
    ax.legend(fontsize=8, loc="upper right")
    ring = res.ring
    if ring is None:
        rname = ""
    elif ring.name:
        rname = ring.name
    elif ring.is_circular:
        rname = "circular ring"
    else:
        rname = f"ring ratio {ring.ratio:.2f}, major axis {ring.orientation_deg:.0f} deg"
    ax.set_title(f"{res.cadence_rpm:g} rpm, {rname}: analysed cycle")
    ax = axes[1]
    q = np.degrees(res.joint_angles[c, leg])
    ax.plot(th, q[:, 0], label="hip flexion")
    ax.plot(th, -q[:, 1], label="knee flexion")
    ax.plot(th, q[:, 2], label="ankle dorsiflexion")
    _envelope_lines(ax)
    ax.set_ylabel("joint angle (deg)")
    ax.legend(fontsize=8, ncol=3, loc="upper center")
    ax = axes[2]
    ax.plot(th, np.degrees(res.pedal_angle[c, leg]), color="C4")
    ax.set_ylabel("pedal angle (deg,\n+ toe up)")
    ax = axes[3]
    groups = groups or list(dict.fromkeys(res.actuator_groups))
    for g in groups:
        idx = [i for i, gg in enumerate(res.actuator_groups) if gg == g]
        ax.plot(th, res.activation[c, leg, idx[0]], label=g, lw=1.2)
    ax.set_ylabel("activation")
    ax.set_ylim(-0.02, 1.05)
    ax.legend(fontsize=7, ncol=5, loc="upper center", bbox_to_anchor=(0.5, -0.25))
    _crank_axis(axes)
    return axes


def _crank_axis(axes):
    """Grid and a 0-360 deg crank-angle axis on every panel, labelled on the last."""
    for a in axes:
        a.grid(True, lw=0.3)
        a.set_xlim(0, 360)
        a.set_xticks(np.arange(0, 361, 45))
    axes[-1].set_xlabel("right crank angle (deg; 0 = TDC, clockwise)")


def _envelope_lines(ax, colors=("C1", "C2")):
    """Dotted lines at the published knee and ankle envelope (chainopt.joint_ranges)."""
    from .joint_ranges import envelope

    env = envelope()
    for name, col in zip(("knee", "ankle"), colors):
        for i, v in enumerate(env[name]):
            ax.axhline(v, color=col, ls=":", lw=0.9,
                       label=f"published {name} range" if i == 0 else None)


def plot_joint_ranges(rider, res=None, axes=None, *, bound=None):
    """The leg's kinematic room against the published pedaling envelope, over the crank cycle.

    Top: the foot (pedal) world angles that keep knee and ankle inside the envelope
    (:func:`chainopt.joint_ranges.kinematic_bound`, shaded), the foot angle that comes closest
    where none does, and the simulated foot angle of ``res`` (if given).  Bottom: the least
    envelope violation any foot angle allows -- a lower bound for every excitation -- and the
    simulated cycle's violation.  Returns the two axes."""
    import matplotlib.pyplot as plt

    from .joint_ranges import envelope, kinematic_bound, to_convention, violation

    if axes is None:
        _, axes = plt.subplots(2, 1, figsize=(7.5, 6.0), sharex=True)
    kb = bound if bound is not None else kinematic_bound(rider)
    th = kb.crank_angle_deg
    ax = axes[0]
    ax.fill_between(th, kb.feasible_lo_deg, kb.feasible_hi_deg, color="C2", alpha=0.3,
                    lw=0, label="foot angles inside the envelope")
    none = np.isnan(kb.feasible_lo_deg)
    ax.plot(th[none], kb.pedal_angle_deg[none], "x", color="C3", ms=5,
            label="none: least-violation foot angle")
    ax1 = axes[1]
    ax1.plot(th, kb.min_violation_deg, color="C3", lw=1.6,
             label=f"least possible (max {kb.worst_deg:.1f} deg at {kb.worst_at_deg:.0f} deg)")
    if res is not None:
        c, tr = _cycle_axes(res)
        ax.plot(tr, np.degrees(res.pedal_angle[c, 0]), color="k", lw=1.2,
                label="simulated foot angle")
        v = violation(to_convention(res.joint_angles[c, 0]))
        ax1.plot(tr, v, color="k", lw=1.2, label=f"simulated (max {v.max():.1f} deg)")
    ax.set_ylabel("foot world angle (deg, + toe up)")
    ax.legend(fontsize=8, loc="lower left")
    env = envelope()
    ax.set_title(f"Knee {env['knee'][0]:g}-{env['knee'][1]:g} deg flexion, ankle "
                 f"{-env['ankle'][0]:g} PF - {env['ankle'][1]:g} DF (published pedaling envelope)",
                 fontsize=9)
    ax1.set_ylabel("outside the envelope (deg)")
    ax1.legend(fontsize=8, loc="upper center")
    _crank_axis(axes)
    return axes


JOINT_LABELS = ("hip (+ flexion)", "knee (+ extension)", "ankle (+ dorsiflexion)")


def plot_moment_arms(rider, res=None, axes=None, *, min_arm: float = 0.002):
    """Moment arms -dL/dq [cm] of every actuator of ``rider``.  Top row: along the analysed
    cycle of ``res`` (a :class:`~chainopt.SimResult`; simulated with the default excitation at
    90 rpm if None), i.e. over the reachable range, against crank angle.  Bottom row: against each
    joint's own angle (hip at knee flexion 60 deg, knee at hip flexion 70 deg, ankle at hip 70 /
    knee flexion 60 deg), with gait2392's straight paths dashed where chainopt wraps them.
    Actuators whose arm at a joint never exceeds ``min_arm`` [m] are left out.  Returns the
    2 x 3 axes."""
    import matplotlib.pyplot as plt

    from .rider import Rider
    from .simulate import simulate

    if res is None:
        from .chainring import Chainring

        res = simulate(rider, Chainring.circular(), cadence_rpm=90)
    if axes is None:
        _, axes = plt.subplots(2, 3, figsize=(15, 8.5))
    names = rider.actuator_names
    c, th = _cycle_axes(res)
    arms = res.moment_arms[c, 0]  # (n, nact, 3)
    colors = plt.get_cmap("tab20")(np.linspace(0, 1, 20))
    straight = Rider.default(wraps={})
    for j in range(3):
        ax = axes[0][j]
        for k, name in enumerate(names):
            a = arms[:, k, j]
            if np.abs(a).max() < min_arm:
                continue
            ax.plot(th, 100 * a, color=colors[k % 20], lw=1.4, label=name)
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xlim(0, 360)
        ax.set_xticks(np.arange(0, 361, 90))
        ax.set_xlabel("right crank angle (deg)")
        ax.set_ylabel(f"moment arm, {JOINT_LABELS[j]} (cm)")
        ax.set_title(f"{JOINT_LABELS[j].split()[0]}: along the simulated cycle")
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=6.5, ncol=2)
    sweeps = (np.radians(np.linspace(-10, 130, 141)), np.radians(np.linspace(0, -125, 126)),
              np.radians(np.linspace(-40, 40, 81)))
    base = np.radians([70.0, -60.0, 0.0])
    fixed = (np.radians([0.0, -60.0, 0.0]), np.radians([70.0, 0.0, 0.0]), base)
    xlabels = ("hip flexion (deg)", "knee flexion (deg)", "ankle dorsiflexion (deg)")
    for j in range(3):
        ax = axes[1][j]
        for k, name in enumerate(names):
            qs = np.tile(fixed[j], (len(sweeps[j]), 1))
            qs[:, j] = sweeps[j]
            a = np.array([rider.core.actuator_length(k, q)[1][j] for q in qs])
            if np.abs(a).max() < min_arm:
                continue
            x = np.degrees(sweeps[j]) * (-1 if j == 1 else 1)
            ax.plot(x, 100 * a, color=colors[k % 20], lw=1.4, label=name)
            members = [m for m in (rider.actuator_parameters()[k]["members"]) if m in rider.wraps]
            if members:
                b = np.array([straight.core.actuator_length(k, q)[1][j] for q in qs])
                ax.plot(x, 100 * b, color=colors[k % 20], lw=1.0, ls="--")
        lo, hi = np.degrees(res.joint_angles[c, 0, j].min()), np.degrees(res.joint_angles[c, 0, j].max())
        if j == 1:
            lo, hi = -hi, -lo
        ax.axvspan(lo, hi, color="0.9", zorder=0, label="pedaling range")
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xlabel(xlabels[j])
        ax.set_ylabel("moment arm (cm)")
        ax.set_title("sweep of the joint (dashed: gait2392 straight path)", fontsize=9)
        ax.grid(True, lw=0.3)
    return axes


def plot_passive_moments(rider, res=None, axes=None, models=("anderson", "riener_edrich",
                                                             "davy_audu")):
    """Passive joint moments [N m] of the selectable models over the pedaling range: each joint
    swept over its range in the analysed cycle of ``res`` (default simulation if None) with the
    other joints at their cycle means.  Returns the three axes."""
    import matplotlib.pyplot as plt

    from .simulate import simulate

    if res is None:
        from .chainring import Chainring

        res = simulate(rider, Chainring.circular(), cadence_rpm=90)
    if axes is None:
        _, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    c = res.cycle()
    q = res.joint_angles[c, 0]
    mean = q.mean(axis=0)
    for j in range(3):
        ax = axes[j]
        lo, hi = q[:, j].min(), q[:, j].max()
        pad = 0.15 * (hi - lo)
        x = np.linspace(lo - pad, hi + pad, 200)
        qs = np.tile(mean, (len(x), 1))
        qs[:, j] = x
        for mname in models:
            M = rider.with_(passive=mname).passive_moments(qs)[:, j]
            lab = mname + (" (ankle: riener_edrich)" if mname == "davy_audu" and j == 2 else "")
            if np.abs(M).max() > 40:
                i = int(np.argmax(np.abs(M)))
                lab += f" (off scale: {M[i]:.0f} N m at {abs(np.degrees(x[i])):.0f} deg)"
            ax.plot(np.degrees(x) * (-1 if j == 1 else 1), M, label=lab,
                    lw=2.0 if mname == rider.passive else 1.2)
        ax.set_ylim(-40, 40)
        ax.axvspan(*sorted(np.degrees([lo, hi]) * (-1 if j == 1 else 1)), color="0.9", zorder=0)
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xlabel(("hip flexion", "knee flexion", "ankle dorsiflexion")[j] + " (deg)")
        ax.set_ylabel(f"passive moment on {('hip flexion', 'knee angle', 'ankle angle')[j]} (N m)")
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=8)
    axes[1].set_title(f"passive joint moments (shaded: pedaling range; bold: {rider.passive}, "
                      "the default)", fontsize=9)
    return axes


def plot_landscape(land: dict, ax=None, *, paper_ring=None, optimum_ring=None,
                   levels: int = 14):
    """Contours of :func:`chainopt.study.landscape`: gain over the circular optimum [%] of
    ellipses against ratio and orientation of the major axis, the best grid point marked
    (x) and, when given, the paper's ring (a Chainring, e.g. ``chainopt.paper_optimum(90)``,
    marked +) and the optimized ellipse (``optimum_ring``, marked *).  Returns the axes."""
    ax = _axes(ax)
    R = np.asarray(land["ratios"], float)
    O = np.asarray(land["orientations"], float)
    G = np.asarray(land["gain_percent"], float)
    cs = ax.contourf(O, R, G, levels=levels, cmap="viridis")
    ax.contour(O, R, G, levels=cs.levels, colors="k", linewidths=0.4, alpha=0.5)
    ax.figure.colorbar(cs, ax=ax, label="gain over the circular optimum [%]")
    bad = ~np.isfinite(G)
    if bad.any():
        oo, rr = np.meshgrid(O, R)
        ax.plot(oo[bad], rr[bad], "o", mfc="none", mec="0.4", ms=6,
                label="every warm start failed (the leg could not follow)")
    b = land["best"]
    ax.plot(b["orientation_deg"], b["ratio"], "x", color="w", ms=10, mew=2,
            label=f"best grid point ({b['ratio']:.2f}, {b['orientation_deg']:.0f} deg)")
    if optimum_ring is not None:
        ax.plot(optimum_ring.orientation_deg, optimum_ring.ratio, "*", color="w", mec="k",
                ms=13, label=f"optimal ellipse ({optimum_ring.ratio:.2f}, "
                             f"{optimum_ring.orientation_deg:.1f} deg)")
    if paper_ring is not None:
        ax.plot(paper_ring.orientation_deg, paper_ring.ratio, "+", color="r", ms=12, mew=2,
                label=f"Rankin & Neptune 2008 ({paper_ring.ratio:.2f}, "
                      f"{paper_ring.orientation_deg:.1f} deg)")
    ax.set_xlabel("major axis, counterclockwise from the crank arm [deg]")
    ax.set_ylabel("ratio Dmax / Dmin")
    ax.set_title(f"Ellipses at {land['cadence_rpm']:g} rpm, excitation re-optimized at each "
                 "point", fontsize=10)
    ax.legend(loc="upper left", fontsize=8)
    return ax


def plot_ratio_limits(study: dict, ax=None, *, rings=None):
    """:func:`chainopt.study.ratio_limit_study`: gain over the circular optimum [%] against
    the largest allowed ratio, one line per cadence; ``rings``: (label, Chainring) pairs (e.g.
    the library's commercial rings) marked at their ratios.  Returns the axes."""
    ax = _axes(ax)
    for k, (c, d) in enumerate(sorted(study["cadences"].items(), key=lambda kv: float(kv[0]))):
        ax.plot(d["limits"], d["gain_percent"], "o-", color=f"C{k}", label=f"{float(c):g} rpm")
        pts = d.get("points") or []
        open_ = [i for i, p in enumerate(pts) if not p.get("converged", True)]
        if open_:
            ax.plot(np.asarray(d["limits"])[open_], np.asarray(d["gain_percent"])[open_], "o",
                    mfc="w", mec=f"C{k}", label=f"{float(c):g} rpm, not certified")
    marked = sorted(rings or (), key=lambda lr: lr[1].ratio)
    for label, ring in marked:
        ax.axvline(ring.ratio, color="0.55", lw=0.8, ls=":")
    if marked:
        ax.text(0.02, 0.97, "rings on sale (dotted, ratio):\n" + "\n".join(
            f"  {label} {ring.ratio:.2f}" for label, ring in marked), transform=ax.transAxes,
            va="top", ha="left", fontsize=7, color="0.3",
            bbox={"fc": "w", "ec": "0.8", "alpha": 0.9})
    ax.set_xlabel("largest allowed ratio Dmax / Dmin")
    ax.set_ylabel("gain over the circular optimum [%]")
    ax.set_title(f"Optimal {study['ring']} under a ratio limit", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    return ax


def plot_tornado(study: dict, quantity: str = "ratio", ax=None, *, ring: str = "ellipse",
                 cadence_rpm: float = 90.0, paper=None, exclude=()):
    """:func:`chainopt.study.model_sensitivity`: one bar per alternative, the change of
    ``quantity`` (``"ratio"``, ``"orientation_deg"`` or ``"gain_percent"`` of ``ring``) from
    the default rider's optimum (from another alternative's where its entry names one as
    ``"versus"``: the bar is then labelled "vs" it), grouped by factor and sorted by the
    factor's largest change;
    ``paper``: the paper's value, drawn as a dashed line at its difference from the default.
    Alternatives without a result at ``cadence_rpm``, and those in ``exclude`` (e.g. not
    certified), are left out.  Returns the axes."""
    ax = _axes(ax)
    key = f"{ring}_{quantity}"
    rows = {(g["alternative"], float(g["cadence_rpm"])): g for g in study["gains"]}
    base = rows.get(("default", float(cadence_rpm)))
    if base is None or base.get(key) is None:
        raise ValueError(f"no default-rider result for {ring} at {cadence_rpm:g} rpm")
    b = float(base[key])
    alts = study["alternatives"]
    by_factor = {}
    for (name, c), g in rows.items():
        if (c != float(cadence_rpm) or name == "default" or g.get(key) is None
                or name in exclude):
            continue
        vs = alts[name].get("versus", "default")
        ref = rows.get((vs, float(cadence_rpm)))
        if ref is None or ref.get(key) is None or vs in exclude:
            continue
        label = alts[name]["label"] + ("" if vs == "default" else f" vs {vs}")
        by_factor.setdefault(alts[name]["factor"], []).append(
            (label, float(g[key]) - float(ref[key])))
    order = sorted(by_factor, key=lambda f: max(abs(d) for _, d in by_factor[f]))
    y = np.arange(len(order))
    for i, f in enumerate(order):
        alts_f = sorted(by_factor[f])
        h = 0.8 / len(alts_f)
        for j, (label, d) in enumerate(alts_f):
            yj = i - 0.4 + h * (j + 0.5)
            ax.barh(yj, d, height=0.9 * h, color="C3" if d > 0 else "C0", alpha=0.75,
                    edgecolor="k", lw=0.5)
            ax.text(d, yj, f" {label} ", va="center", ha="left" if d >= 0 else "right",
                    fontsize=6.5)
    ax.set_yticks(y)
    ax.set_yticklabels(order, fontsize=8)
    ax.axvline(0.0, color="k", lw=0.8)
    if paper is not None:
        ax.axvline(float(paper) - b, color="C2", ls="--", lw=1.2,
                   label=f"paper: {float(paper):.3g}")
        ax.legend(loc="lower right", fontsize=7)
    names = {"ratio": "ratio Dmax / Dmin", "orientation_deg": "major axis [deg]",
             "gain_percent": "gain over the circle [%]"}
    ax.set_xlabel(f"change from the default rider's {b:.3g}", fontsize=8)
    ax.set_title(f"{names.get(quantity, quantity)}, {cadence_rpm:g} rpm", fontsize=9)
    lo, hi = ax.get_xlim()
    pad = 0.6 * (hi - lo)  # room for the bars' labels
    ax.set_xlim(lo - pad, hi + pad)
    ax.grid(axis="x", alpha=0.3)
    return ax


def plot_pedal_angles(curves, ax=None, *, ranges=None):
    """Pedal (foot) angle in the world [deg] over the crank cycle, one line per
    ``(label, crank_angle_deg, pedal_angle_deg)``; ``ranges``: optional published bands
    ``(label, crank_deg, low_deg, high_deg)`` shaded.  Returns the axes."""
    ax = _axes(ax)
    for label, lo_c, lo_v, hi_v in ranges or ():
        ax.fill_between(lo_c, lo_v, hi_v, color="0.85", label=label)
    for k, (label, c, p) in enumerate(curves):
        ax.plot(c, p, color=f"C{k % 10}", lw=1.2, label=label)
    ax.set_xlabel("crank angle from top dead centre [deg]")
    ax.set_ylabel("pedal angle [deg] (positive: toe up)")
    ax.set_xlim(0, 360)
    ax.set_xticks(range(0, 361, 90))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return ax


def plot_ring_path(path: dict, ax=None):
    """Gain over the circle along :func:`chainopt.model_study.ring_path` (this model's
    converged ellipse to the paper's ring), against the ellipse's ratio; the paper's own gain
    at its ring marked.  Points whose optimization is not certified are drawn hollow."""
    import matplotlib.pyplot as plt

    ax = ax or plt.gca()
    pts = [p for p in path["points"] if p.get("gain_percent") is not None]
    r = np.array([p["ratio"] for p in pts])
    g = np.array([p["gain_percent"] for p in pts])
    ok = np.array([bool(p.get("converged")) for p in pts])
    ax.plot(r, g, color="C0", lw=1.2)
    ax.plot(r[ok], g[ok], "o", color="C0", ms=5, label="this model, excitation re-optimized")
    if (~ok).any():
        ax.plot(r[~ok], g[~ok], "o", mfc="none", color="C0", ms=5, label="not certified")
    p = pts[0]  # the converged ellipse
    ax.annotate(f"converged ellipse\n{p['ratio']:.2f} at {p['orientation_deg']:.1f} deg",
                (p["ratio"], p["gain_percent"]), textcoords="offset points", xytext=(-10, -28),
                ha="right", fontsize=7)
    pp = path["paper"]
    ax.plot([pp["ratio"]], [pp["gain_percent"]], "*", color="C3", ms=11,
            label=f"paper's ring and gain ({pp['ratio']:.2f} at {pp['orientation_deg']:.1f} deg, "
                  f"+{pp['gain_percent']:.1f} %)")
    ax.set_xlabel("ellipse ratio along the path (major axis varies linearly with it)")
    ax.set_ylabel("gain over the circular optimum [%]")
    ax.set_title(f"{path['cadence_rpm']:g} rpm: from this model's optimum to the paper's ring",
                 fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    return ax
