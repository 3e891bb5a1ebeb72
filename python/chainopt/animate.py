"""The rider in motion: a stick-figure animation of a simulated cycle (:meth:`SimResult.animate`,
``chainopt animate``).

Each frame is one recorded sample of the analysed revolution (the samples are equally spaced in
time, so a non-circular ring shows as a crank that slows and speeds up).  The figure is drawn
from the simulation and the rider's own kinematics, nothing re-derived here: the joint angles of
the sample give the leg's points (:meth:`Rider.leg_points`: hip, knee, ankle, heel, pedal
spindle, pelvis origin) and the muscle lines (:meth:`Rider.muscle_paths`), coloured by the
actuator's activation of the sample; the crank arms end at the spindles; the ring is the
chainring's pitch curve turned with the crank (:meth:`Chainring.outline_world`).  A side panel
traces the crank power against crank angle.

Output: GIF through pillow (matplotlib's PillowWriter), MP4 through ffmpeg where it is
installed; in a notebook the returned :class:`RiderAnimation` shows itself as an inline GIF.
"""

from __future__ import annotations

import base64
import math
import os
import shutil
import tempfile

import numpy as np

from . import _validate as V

#: file endings :meth:`RiderAnimation.save` writes
FORMATS = (".gif", ".mp4")
_PT = {name: i for i, name in enumerate(("hip", "knee", "ankle", "heel", "spindle", "pelvis"))}


def ffmpeg_available() -> bool:
    """True where matplotlib finds an ffmpeg executable (needed for MP4)."""
    from matplotlib import animation

    return animation.writers.is_available("ffmpeg")


class RiderAnimation:
    """Frames of a rider animation and the matplotlib figure that draws them.

    Data per frame ``i`` (``n_frames`` of them, the analysed cycle's samples ``sample[i]`` of
    the :class:`SimResult`): ``crank_angle[i]`` [rad, unwrapped, increasing], ``time[i]`` [s from
    the start of the cycle], ``points[i, leg]`` (6, 2) [m] the rows of
    :data:`chainopt.Rider.LEG_POINTS`, ``activation[i, leg]`` (nact,), ``crank_power[i]`` [W].
    :meth:`draw_frame` sets the figure to frame ``i`` (``artists`` holds its lines: ``"legs"``
    and ``"cranks"`` per leg, ``"muscles"`` per leg and actuator and member).
    :meth:`save` writes a .gif or .mp4; in Jupyter the object displays as an inline GIF.
    """

    def __init__(self, res, rider, *, frames, fps, dpi, figsize, legs, cmap):
        import matplotlib.pyplot as plt
        from matplotlib import colormaps
        from matplotlib.figure import Figure

        self.result, self.rider, self.fps, self.dpi = res, rider, fps, dpi
        c = res.cycle()
        idx = np.arange(c.start, c.stop - 1)  # one revolution, without the repeated end point
        pick = np.unique(np.round(np.linspace(0, len(idx), frames, endpoint=False)).astype(int))
        self.sample = idx[pick]
        self.legs = legs
        self.n_frames = len(self.sample)
        t0 = res.time[c.start]
        self.time = res.time[self.sample] - t0
        self.crank_angle = res.crank_angle[self.sample]
        self.crank_power = res.crank_power[self.sample]
        self.activation = res.activation[self.sample]
        q = res.joint_angles[self.sample]  # (nf, 2, 3)
        self.points = np.array([[rider.leg_points(q[i, k]) for k in range(2)]
                                for i in range(self.n_frames)])
        self._q = q
        self.cmap = colormaps[cmap]
        self.figure = fig = Figure(figsize=figsize, dpi=dpi)
        gs = fig.add_gridspec(1, 2, width_ratios=(0.62, 1.0), wspace=0.45, left=0.01,
                              right=0.98, bottom=0.14, top=0.9)
        ax = self.ax_rider = fig.add_subplot(gs[0])
        axp = self.ax_power = fig.add_subplot(gs[1])
        ring = res.ring
        L = rider.crank_length
        # the view: the leg's reach over the cycle, the ring and the crank circle
        allp = np.vstack([self.points.reshape(-1, 2)] + [
            pts for i in (0, self.n_frames // 2) for k in range(2)
            for members in rider.muscle_paths(q[i, k]) for pts in members])
        r_ring = ring.r_max if ring is not None else 0.1
        lo = np.minimum(allp.min(axis=0), -max(L, r_ring)) - 0.05
        hi = np.maximum(allp.max(axis=0), max(L, r_ring)) + 0.05
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        for s in ax.spines.values():
            s.set_visible(False)
        th = np.linspace(0, 2 * math.pi, 181)
        ax.plot(L * np.sin(th), L * np.cos(th), color="0.85", lw=0.8, zorder=0)
        ax.plot([0], [0], "o", color="k", ms=4, zorder=6)
        (self._ring_line,) = ax.plot([], [], color="0.35", lw=1.4, zorder=1)
        self.artists = {"legs": [], "cranks": [], "muscles": []}
        self._legs_drawn = (0, 1) if legs == "both" else (0,)
        shade = {0: "k", 1: "0.6"}
        for k in (1, 0):  # the left (far) leg first, the right drawn over it
            if k not in self._legs_drawn:
                self.artists["legs"].insert(0, None)
                self.artists["cranks"].insert(0, None)
                self.artists["muscles"].insert(0, None)
                continue
            mus = [[ax.plot([], [], lw=1.6 if k == 0 else 1.0, alpha=0.9,
                            solid_capstyle="round", zorder=2 + (k == 0))[0]
                    for _ in members] for members in rider.muscle_paths(q[0, k])]
            (leg,) = ax.plot([], [], "-o", color=shade[k], lw=2.6 if k == 0 else 2.0, ms=3,
                             zorder=4 + (k == 0), solid_joinstyle="round")
            (crank,) = ax.plot([], [], color=shade[k], lw=3.5, solid_capstyle="round",
                               zorder=5)
            self.artists["legs"].insert(0, leg)
            self.artists["cranks"].insert(0, crank)
            self.artists["muscles"].insert(0, mus)
        sm = plt.cm.ScalarMappable(cmap=self.cmap, norm=plt.Normalize(0, 1))
        cb = fig.colorbar(sm, ax=ax, location="right", fraction=0.05, pad=0.02, shrink=0.6)
        cb.set_label("activation", fontsize=7, labelpad=1)
        cb.ax.tick_params(labelsize=7)
        self._title = ax.set_title("", fontsize=9)
        # the power trace over the analysed revolution
        cyc = np.arange(c.start, c.stop)
        deg = np.degrees(res.crank_angle[cyc] - res.crank_angle[c.start]) + \
            math.degrees(res.crank_angle[c.start] % (2 * math.pi))
        self._deg0 = math.degrees(res.crank_angle[c.start])
        axp.plot(deg, res.crank_power[cyc], color="C0", lw=1.4, label="both legs")
        axp.plot(deg, res.leg_crank_power[cyc, 0], color="C1", lw=0.8, ls="--",
                 label="right leg")
        axp.axhline(res.mean_crank_power, color="0.5", lw=0.7, ls=":")
        axp.set_xlim(deg[0], deg[-1])
        axp.set_xticks(np.arange(math.ceil(deg[0] / 90) * 90, deg[-1] + 1, 90))
        axp.set_xlabel("crank angle (deg)", fontsize=8)
        axp.set_ylabel("crank power (W)", fontsize=8)
        axp.tick_params(labelsize=7)
        axp.grid(True, lw=0.3)
        axp.legend(fontsize=7, loc="upper right", frameon=False)
        axp.set_title(f"mean {res.mean_crank_power:.0f} W at {res.cadence_rpm:g} rpm",
                      fontsize=9)
        (self._marker,) = axp.plot([], [], "o", color="C3", ms=6, zorder=5)
        self._deg = self._deg_of(self.crank_angle)
        self.draw_frame(0)

    def _deg_of(self, theta):
        c = self.result.cycle()
        return (np.degrees(theta - self.result.crank_angle[c.start])
                + math.degrees(self.result.crank_angle[c.start] % (2 * math.pi)))

    def draw_frame(self, i: int):
        """Set the figure to frame ``i``; returns the changed artists."""
        i = V.integer("i", i, lo=0, hi=self.n_frames - 1)
        changed = []
        theta = float(self.crank_angle[i])
        ring = self.result.ring
        if ring is not None:
            p = ring.outline_world(360, math.degrees(theta))
            self._ring_line.set_data(np.r_[p[:, 0], p[0, 0]], np.r_[p[:, 1], p[0, 1]])
            changed.append(self._ring_line)
        for k in self._legs_drawn:
            P = self.points[i, k]
            chain = P[[_PT["pelvis"], _PT["hip"], _PT["knee"], _PT["ankle"], _PT["heel"],
                       _PT["spindle"], _PT["ankle"]]]
            self.artists["legs"][k].set_data(chain[:, 0], chain[:, 1])
            self.artists["cranks"][k].set_data([0.0, P[_PT["spindle"], 0]],
                                               [0.0, P[_PT["spindle"], 1]])
            paths = self.rider.muscle_paths(self._q[i, k])
            for a, members in enumerate(paths):
                col = self.cmap(float(np.clip(self.activation[i, k, a], 0.0, 1.0)))
                for line, pts in zip(self.artists["muscles"][k][a], members):
                    line.set_data(pts[:, 0], pts[:, 1])
                    line.set_color(col)
                    changed.append(line)
            changed += [self.artists["legs"][k], self.artists["cranks"][k]]
        self._marker.set_data([self._deg[i]], [self.crank_power[i]])
        deg = math.degrees(theta) % 360.0
        self._title.set_text(f"crank {deg:5.1f} deg, t = {self.time[i]:.3f} s")
        return changed + [self._marker, self._title]

    def frame_image(self, i: int):
        """Frame ``i`` as a pillow RGB image."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from PIL import Image

        self.draw_frame(i)
        canvas = FigureCanvasAgg(self.figure)
        canvas.draw()
        return Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba(),
                                "raw", "RGBA", 0, 1).convert("RGB")

    def save(self, path) -> str:
        """Write the animation: ``.gif`` (pillow; each frame reduced to a palette of 64
        colours, the first frame's, which keeps a 36-frame revolution near 200 kB) or ``.mp4`` (ffmpeg, where
        installed); returns the path."""
        path = os.fspath(path)
        ext = os.path.splitext(path)[1].lower()
        if ext not in FORMATS:
            raise ValueError(f"path must end in .gif or .mp4, got {path!r}")
        if ext == ".mp4":
            if not ffmpeg_available():
                raise RuntimeError("writing an .mp4 needs ffmpeg, which was not found on PATH "
                                   "(install it, e.g. apt-get install ffmpeg), or write a .gif")
            from matplotlib.animation import FFMpegWriter, FuncAnimation

            anim = FuncAnimation(self.figure, self.draw_frame, frames=self.n_frames,
                                 interval=1000.0 / self.fps, blit=False)
            # yuv420p (what players expect) needs even frame sizes: pad by a pixel if odd
            anim.save(path, writer=FFMpegWriter(fps=self.fps, codec="h264",
                                                extra_args=["-pix_fmt", "yuv420p", "-vf",
                                                            "pad=ceil(iw/2)*2:ceil(ih/2)*2"]),
                      dpi=self.dpi)
        else:
            from PIL import Image

            first = self.frame_image(0).quantize(colors=48, method=Image.Quantize.MEDIANCUT,
                                                 dither=Image.Dither.NONE)
            ims = [first] + [self.frame_image(i).quantize(palette=first,
                                                          dither=Image.Dither.NONE)
                             for i in range(1, self.n_frames)]
            ims[0].save(path, save_all=True, append_images=ims[1:], loop=0, optimize=True,
                        duration=int(round(1000.0 / self.fps)), disposal=1)
        self.draw_frame(0)
        return path

    def to_gif(self) -> bytes:
        """The GIF's bytes."""
        d = tempfile.mkdtemp(prefix="chainopt-anim-")
        try:
            p = self.save(os.path.join(d, "rider.gif"))
            with open(p, "rb") as fh:
                return fh.read()
        finally:
            shutil.rmtree(d, ignore_errors=True)

    def _repr_html_(self) -> str:
        data = base64.b64encode(self.to_gif()).decode("ascii")
        return f'<img src="data:image/gif;base64,{data}" alt="rider animation"/>'

    def __repr__(self) -> str:
        return (f"<RiderAnimation: {self.n_frames} frames at {self.fps:g} fps, "
                f"{self.result.cadence_rpm:g} rpm>")


def animate(res, path=None, *, rider=None, frames: int = 36, fps: float = 15.0,
            dpi: int = 72, figsize=(6.4, 3.4), legs: str = "both",
            cmap: str = "plasma") -> RiderAnimation:
    """A :class:`RiderAnimation` of the analysed cycle of ``res`` (a :class:`SimResult`).

    ``rider``: the rider simulated (default: the one ``res`` was simulated with); ``frames``:
    frames per revolution, taken from the recorded samples (at most ``res.samples_per_cycle``),
    equally spaced in time; ``fps``: frames per second of the file (15: one revolution in 2.4 s
    with 36 frames, slow motion at 90 rpm); ``dpi``, ``figsize`` [inches]: the frame size
    (the defaults give 547 x 259 pixels); ``legs``: ``"both"`` or ``"right"``; ``cmap``: the
    matplotlib colour map of activation 0..1.  ``path``: write the file (.gif or .mp4) too.
    """
    from .simulate import SimResult

    if not isinstance(res, SimResult):
        raise TypeError(f"res must be a chainopt.SimResult, got {type(res).__name__}")
    rider = res.rider if rider is None else rider
    from .rider import Rider

    if not isinstance(rider, Rider):
        raise TypeError("rider must be the chainopt.Rider the result was simulated with (the "
                        f"result does not carry one), got {type(rider).__name__}")
    if res.time.size < 2:
        raise ValueError("the result has no recorded time series (simulate with record=True)")
    frames = V.integer("frames", frames, lo=2, hi=res.samples_per_cycle)
    fps = V.real("fps", fps, lo=0, lo_open=True, hi=100.0)
    dpi = V.integer("dpi", dpi, lo=20, hi=600)
    V.choice("legs", legs, ("both", "right"))
    anim = RiderAnimation(res, rider, frames=frames, fps=fps, dpi=dpi, figsize=tuple(figsize),
                          legs=legs, cmap=cmap)
    if path is not None:
        anim.save(path)
    return anim
