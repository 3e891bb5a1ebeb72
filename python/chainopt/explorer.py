"""A live chainring explorer for JupyterLab and Notebook: ``chainopt.explore()``.

Sliders set the ring of eq. (2) (a/b ratio, orientation, exponents n1, n2) and the cadence, or a
ring of the library (:mod:`chainopt.rings`) is chosen; every change redraws the ring with the
crank, the crank-speed profile (eq. 3) and the simulated cycle's crank power and torque at a
fixed excitation (the default one, or one given or loaded from a result file), and prints the
mean crank power beside the circular ring's at the same excitation and cadence.  A button
re-optimizes the excitation for the current ring in a background thread (the C core releases
the GIL, so the kernel stays free), with a progress bar and Stop.

The logic is :class:`Explorer`: ``widgets`` (a dict of the controls), :meth:`Explorer.update`
(state -> figure data and printed power, synchronously; the sliders call it after a debounce),
``data`` (what the last update drew) and :meth:`Explorer.reoptimize`.  ipywidgets is an optional
dependency: ``pip install chainopt[jupyter]``.
"""

from __future__ import annotations

import io
import math
import threading
import time

import numpy as np

from . import _validate as V
from .chainring import EXPONENT_MAX, Chainring
from .errors import ChainoptError
from .excitation import Excitation
from .rider import Rider

#: the slider that sets the ring (the custom ring of eq. 2), in the library choice
CUSTOM = "custom (sliders)"
#: (min, max, step) of the sliders; ratio is eq. (2)'s a/b, orientation its rotation phi [deg]
SLIDERS = {"ratio": (1.0, 1.6, 0.01), "orientation": (0.0, 180.0, 1.0),
           "n1": (0.5, EXPONENT_MAX, 0.05), "n2": (0.5, EXPONENT_MAX, 0.05),
           "cadence": (40.0, 160.0, 5.0)}


def _require_ipywidgets():
    try:
        import ipywidgets
    except ImportError:
        raise ImportError("chainopt.explore() needs ipywidgets, the 'jupyter' extra: "
                          "pip install chainopt[jupyter]") from None
    return ipywidgets


def _excitation_from(excitation, result, arm):
    """The fixed excitation: given, from a result file (an optimization's result.json, or an
    OptResult), or the default."""
    if excitation is not None and result is not None:
        raise ValueError("give excitation or result, not both")
    if result is not None:
        if hasattr(result, "excitation") and isinstance(result.excitation, Excitation):
            return result.excitation
        from .cli import _design_from_result, _InputError

        try:
            exc, _ = _design_from_result(str(result), arm, "result")
        except _InputError as e:
            raise ValueError(str(e)) from None
        return exc
    if excitation is None:
        return Excitation.default()
    if not isinstance(excitation, Excitation):
        raise TypeError(f"excitation must be a chainopt.Excitation, got "
                        f"{type(excitation).__name__}")
    return excitation


class Explorer:
    """The explorer app.  ``widgets``: dict of the controls -- sliders ``"ratio"``,
    ``"orientation"``, ``"n1"``, ``"n2"``, ``"cadence"``; ``"library"`` (the ring choice,
    :data:`CUSTOM` for the sliders' ring); buttons ``"optimize"`` and ``"stop"``;
    ``"progress"`` (IntProgress); ``"power"`` and ``"status"`` (HTML); ``"figure"`` (Image,
    PNG).  ``app``: the laid-out widget (what a notebook displays).

    :meth:`update` recomputes from the widgets' values and redraws; ``data`` holds what it drew:
    ``ring`` (Chainring), ``cadence_rpm``, ``outline`` (n, 2) [m, crank at top dead centre],
    ``theta_deg`` and ``speed_ratio`` (omega / omega_c), ``cycle_deg``, ``crank_power`` [W] and
    ``crank_torque`` [N m] of the analysed cycle, ``mean_crank_power`` and
    ``circular_power`` [W], ``accurate`` and ``energy_residual`` (:attr:`SimResult.accurate`;
    an inaccurate cycle is flagged under the power), ``error`` (text, or None), ``latency`` [s].  Slider changes call it after
    ``debounce`` seconds of quiet (0: at once, in the caller's thread).

    :meth:`reoptimize` (the button) optimizes the excitation for the current ring with
    :func:`chainopt.optimize` (``method``, ``budget`` evaluations, from the current excitation)
    in a background thread; Stop ends it at the next evaluation with the best point so far,
    which becomes the fixed excitation.
    """

    def __init__(self, rider: Rider | None = None, *, excitation: Excitation | None = None,
                 result=None, arm: str = "free", ring: Chainring | str | None = None,
                 cadence_rpm: float = 90.0, method: str = "LN_BOBYQA", budget: int = 150,
                 debounce: float = 0.15, samples_per_cycle: int = 72, dpi: int = 80):
        widgets = _require_ipywidgets()
        self.rider = Rider.default() if rider is None else rider
        if not isinstance(self.rider, Rider):
            raise TypeError(f"rider must be a chainopt.Rider, got {type(rider).__name__}")
        self.excitation = _excitation_from(excitation, result, V.choice("arm", arm,
                                                                         ("free", "circular")))
        self.method = method
        self.budget = V.integer("budget", budget, lo=1)
        self.debounce = V.real("debounce", debounce, lo=0.0, hi=10.0)
        self.samples_per_cycle = V.integer("samples_per_cycle", samples_per_cycle, lo=8,
                                           hi=3600)
        self.dpi = V.integer("dpi", dpi, lo=30, hi=300)
        cadence_rpm = V.real("cadence_rpm", cadence_rpm, lo=SLIDERS["cadence"][0],
                             hi=SLIDERS["cadence"][1])
        from . import rings

        self._library = dict(rings.library())
        if ring is None:
            ring = self._library["rn08-90"]
        if isinstance(ring, str):
            ring = rings.get(ring)
        if not isinstance(ring, Chainring):
            raise TypeError(f"ring must be a chainopt.Chainring or a library key, got "
                            f"{type(ring).__name__}")
        key = next((k for k, r in self._library.items() if r == ring), None)
        if key is None:  # a ring of the caller's: one more choice
            key = ring.name or "given ring"
            self._library[key] = ring
        self._lock = threading.Lock()
        self._timer = None
        self._circular_cache = {}
        self._thread = None
        self._stop = threading.Event()
        self._quiet = False
        self.data = {}
        self.last_optimization = None
        w = {}
        style = {"description_width": "90px"}
        lay = widgets.Layout(width="360px")
        labels = {"ratio": "ratio a/b", "orientation": "orientation", "n1": "n1", "n2": "n2",
                  "cadence": "cadence rpm"}
        for name, (lo, hi, step) in SLIDERS.items():
            w[name] = widgets.FloatSlider(value=lo, min=lo, max=hi, step=step,
                                          description=labels[name], continuous_update=True,
                                          readout_format=".2f" if step < 1 else ".0f",
                                          style=style, layout=lay)
        w["cadence"].value = cadence_rpm
        w["library"] = widgets.Dropdown(options=[CUSTOM] + list(self._library), value=key,
                                        description="ring", style=style, layout=lay)
        w["optimize"] = widgets.Button(description="Re-optimize excitation", icon="cogs",
                                       layout=widgets.Layout(width="230px"))
        w["stop"] = widgets.Button(description="Stop", icon="stop", disabled=True,
                                   layout=widgets.Layout(width="90px"))
        w["progress"] = widgets.IntProgress(value=0, min=0, max=self.budget,
                                            description="evaluations", style=style,
                                            layout=widgets.Layout(width="360px"))
        w["power"] = widgets.HTML(layout=widgets.Layout(width="360px"))
        w["status"] = widgets.HTML(layout=widgets.Layout(width="360px"))
        w["figure"] = widgets.Image(format="png")
        self.widgets = w
        self._set_sliders(ring)
        for name in SLIDERS:
            w[name].observe(self._on_change, names="value")
        w["library"].observe(self._on_library, names="value")
        w["optimize"].on_click(lambda _b: self.reoptimize())
        w["stop"].on_click(lambda _b: self.stop())
        controls = widgets.VBox([w["library"]] + [w[n] for n in SLIDERS] +
                                [w["power"], widgets.HBox([w["optimize"], w["stop"]]),
                                 w["progress"], w["status"]],
                                layout=widgets.Layout(min_width="370px", width="370px",
                                                      flex="0 0 auto"))
        # shrinks with the page (a flex item's min-width is its content's unless set to 0)
        w["figure"].layout = widgets.Layout(flex="1 1 auto", width="100%", min_width="0",
                                            height="auto")
        self.app = widgets.HBox([controls, w["figure"]],
                                layout=widgets.Layout(align_items="flex-start"))
        self._build_figure()
        self.update()

    # ---------------------------------------------------------------- state
    def _set_sliders(self, ring: Chainring) -> None:
        """Show a superellipse ring's a/b, rotation and exponents on the sliders (without
        triggering updates); a general ring leaves them as they are."""
        if ring.kind != "superellipse":
            return
        self._quiet = True
        try:
            w = self.widgets
            ratio, phi = ring.a / ring.b, math.degrees(ring.phi)
            if ratio < 1.0:
                # eq. (2) with (a, b, n1, n2, phi) and with (b, a, n2, n1, phi + 90 deg) is the
                # same curve (X and Y exchanged by the quarter turn; the shape is symmetric
                # about both axes)
                ratio, phi = 1.0 / ratio, phi + 90.0
            w["ratio"].value = float(np.clip(ratio, *SLIDERS["ratio"][:2]))
            w["orientation"].value = float(phi % 180.0)  # eq. (2) is centrally symmetric
            w["n1"].value = float(np.clip(ring.n1 if ring.a >= ring.b else ring.n2,
                                          *SLIDERS["n1"][:2]))
            w["n2"].value = float(np.clip(ring.n2 if ring.a >= ring.b else ring.n1,
                                          *SLIDERS["n2"][:2]))
        finally:
            self._quiet = False

    def ring(self) -> Chainring:
        """The ring the controls select."""
        w = self.widgets
        if w["library"].value != CUSTOM:
            return self._library[w["library"].value]
        return Chainring.superellipse(w["ratio"].value, 1.0, w["n1"].value, w["n2"].value,
                                      w["orientation"].value, name="explorer ring")

    def _on_library(self, change) -> None:
        if change["new"] != CUSTOM:
            self._set_sliders(self._library[change["new"]])
        self._schedule()

    def _on_change(self, change) -> None:
        if self._quiet:
            return
        owner = change["owner"]
        shape = owner is not self.widgets["cadence"]
        if shape and self.widgets["library"].value != CUSTOM:
            # a browser's slider rounds a library ring's value to its step and sends it back:
            # not a move of the user's
            if abs(change["new"] - change["old"]) <= 0.5 * owner.step * (1 + 1e-9):
                return
            self._quiet = True  # a shape slider moved: the ring is the sliders' now
            try:
                self.widgets["library"].value = CUSTOM
            finally:
                self._quiet = False
        self._schedule()

    def _schedule(self) -> None:
        if self._quiet:
            return
        if self.debounce == 0:
            self.update()
            return
        if self._timer is not None:
            self._timer.cancel()
        self._timer = threading.Timer(self.debounce, self._update_logged)
        self._timer.daemon = True
        self._timer.start()

    def _update_logged(self) -> None:
        try:
            self.update()
        except Exception as exc:  # a timer thread has nobody to raise to: show it
            self.widgets["status"].value = f"<span style='color:#b00'>update failed: {exc}</span>"

    # ---------------------------------------------------------------- computing and drawing
    def _simulate(self, ring, cadence):
        from .simulate import simulate

        return simulate(self.rider, ring, self.excitation, cadence_rpm=cadence,
                        samples_per_cycle=self.samples_per_cycle)

    def _circular_power(self, cadence) -> float:
        key = (cadence, self.excitation)
        if key not in self._circular_cache:
            try:
                p = self._simulate(Chainring.circular(), cadence).mean_crank_power
            except ChainoptError:
                p = math.nan
            self._circular_cache[key] = p
        return self._circular_cache[key]

    def compute(self, ring: Chainring, cadence: float) -> dict:
        """The figure data and powers of a ring and cadence at the fixed excitation."""
        d = {"ring": ring, "cadence_rpm": cadence, "error": None}
        d["outline"] = ring.outline_world(360, 0.0)
        ck = ring.crank_kinematics(cadence, n=360)
        d["theta_deg"], d["speed_ratio"] = ck.theta_deg, ck.speed_ratio
        try:
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                res = self._simulate(ring, cadence)
            c = res.cycle()
            d["cycle_deg"] = np.degrees(res.crank_angle[c] - res.crank_angle[c.start])
            d["crank_power"] = res.crank_power[c]
            d["crank_torque"] = res.crank_torque[c]
            d["mean_crank_power"] = res.mean_crank_power
            d["accurate"] = res.accurate
            d["energy_residual"] = res.energy_residual
        except (ChainoptError, ValueError) as exc:
            d["cycle_deg"] = d["crank_power"] = d["crank_torque"] = np.zeros(0)
            d["mean_crank_power"] = math.nan
            d["error"] = f"{type(exc).__name__}: {exc}"
        d["circular_power"] = self._circular_power(cadence)
        return d

    def _build_figure(self) -> None:
        from matplotlib.figure import Figure

        fig = self.figure = Figure(figsize=(10.5, 3.6), dpi=self.dpi)
        gs = fig.add_gridspec(1, 3, width_ratios=(0.8, 1, 1), wspace=0.38, left=0.04,
                              right=0.93, bottom=0.15, top=0.86)
        ax0, ax1, ax2 = (fig.add_subplot(gs[i]) for i in range(3))
        self.axes = (ax0, ax1, ax2)
        circ = Chainring.circular().outline_world(360, 0.0) * 1e3
        ax0.plot(np.r_[circ[:, 0], circ[0, 0]], np.r_[circ[:, 1], circ[0, 1]], color="0.7",
                 lw=0.8)
        (self._l_ring,) = ax0.plot([], [], color="C0", lw=1.8)
        (self._l_axis,) = ax0.plot([], [], color="C0", lw=0.7, ls="--")
        L = self.rider.crank_length * 1e3
        ax0.plot([0, 0], [0, L], color="k", lw=3, solid_capstyle="round")
        ax0.plot([0, 0], [0, -L], color="0.5", lw=3, solid_capstyle="round")
        ax0.plot(0, 0, "o", color="k", ms=5)
        lim = L + 15
        ax0.set_xlim(-lim, lim)
        ax0.set_ylim(-lim, lim)
        ax0.set_aspect("equal")

        ax0.tick_params(labelsize=7)
        ax0.set_xlabel("forward (mm); crank at top dead centre", fontsize=8)
        ax1.axhline(1.0, color="0.6", lw=0.7)
        (self._l_speed,) = ax1.plot([], [], color="C0", lw=1.5)
        ax1.set_xlim(0, 360)
        ax1.set_ylim(0.8, 1.25)
        ax1.set_xticks(np.arange(0, 361, 90))
        ax1.set_xlabel("crank angle (deg)", fontsize=8)
        ax1.set_ylabel(r"$\omega / \omega_c$", fontsize=8)
        ax1.tick_params(labelsize=7)
        ax1.grid(True, lw=0.3)
        (self._l_power,) = ax2.plot([], [], color="C1", lw=1.5, label="power")
        self._ax_torque = ax2.twinx()
        (self._l_torque,) = self._ax_torque.plot([], [], color="C2", lw=1.1, ls="--",
                                                 label="torque")
        ax2.set_xlim(0, 360)
        ax2.set_xticks(np.arange(0, 361, 90))
        ax2.set_xlabel("crank angle (deg)", fontsize=8)
        ax2.set_ylabel("crank power (W)", fontsize=8, color="C1")
        self._ax_torque.set_ylabel("crank torque (N m)", fontsize=8, color="C2")
        for a in (ax2, self._ax_torque):
            a.tick_params(labelsize=7)
        ax2.grid(True, lw=0.3)
        self._t_speed = ax1.set_title("", fontsize=9)
        self._t_power = ax2.set_title("", fontsize=9)

    def _draw(self, d: dict) -> bytes:
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        ring = d["ring"]
        p = d["outline"] * 1e3
        self._l_ring.set_data(np.r_[p[:, 0], p[0, 0]], np.r_[p[:, 1], p[0, 1]])
        if ring.is_circular:
            self._l_axis.set_data([], [])
        else:
            ang = math.radians(90.0 + ring.orientation_deg)
            r = ring.r_max * 1e3
            self._l_axis.set_data([-r * math.cos(ang), r * math.cos(ang)],
                                  [-r * math.sin(ang), r * math.sin(ang)])
        self.axes[0].set_title(f"{ring.name or 'ring'}\nratio {ring.ratio:.3f}", fontsize=8)
        th = np.r_[d["theta_deg"], 360.0]
        v = np.r_[d["speed_ratio"], d["speed_ratio"][0]]
        self._l_speed.set_data(th, v)
        self.axes[1].set_ylim(min(0.8, v.min() - 0.02), max(1.25, v.max() + 0.02))
        self._t_speed.set_text(f"crank speed at {d['cadence_rpm']:g} rpm")
        self._l_power.set_data(d["cycle_deg"], d["crank_power"])
        self._l_torque.set_data(d["cycle_deg"], d["crank_torque"])
        if d["crank_power"].size:
            for ax, y in ((self.axes[2], d["crank_power"]), (self._ax_torque, d["crank_torque"])):
                lo, hi = float(np.nanmin(y)), float(np.nanmax(y))
                pad = 0.06 * (hi - lo or 1.0)
                ax.set_ylim(lo - pad, hi + pad)
            self._t_power.set_text(f"cycle at fixed excitation: {d['mean_crank_power']:.1f} W")
        else:
            self._t_power.set_text("simulation failed")
        canvas = FigureCanvasAgg(self.figure)
        buf = io.BytesIO()
        canvas.print_png(buf)
        return buf.getvalue()

    def power_text(self, d: dict) -> str:
        """The printed power line of figure data ``d``."""
        if d["error"]:
            return f"<b>no cycle</b>: {d['error']}"
        P, Pc = d["mean_crank_power"], d["circular_power"]
        gain = f" ({100 * (P / Pc - 1):+.2f} %)" if math.isfinite(Pc) and Pc else ""
        note = ("" if d.get("accurate", True) else
                f"<br><i>inaccurate here: the energy balance closes only to "
                f"{d['energy_residual']:.1e} of the crank work</i>")
        return (f"mean crank power <b>{P:.1f} W</b>; circular ring {Pc:.1f} W{gain} at the same "
                f"excitation, {d['cadence_rpm']:g} rpm{note}")

    def update(self) -> dict:
        """Recompute from the controls and redraw (synchronously); returns :attr:`data`."""
        with self._lock:
            t0 = time.perf_counter()
            d = self.compute(self.ring(), float(self.widgets["cadence"].value))
            png = self._draw(d)
            self.widgets["figure"].value = png
            self.widgets["power"].value = self.power_text(d)
            d["latency"] = time.perf_counter() - t0
            self.data = d
            return d

    # ---------------------------------------------------------------- re-optimizing
    @property
    def running(self) -> bool:
        """True while a re-optimization runs."""
        return self._thread is not None and self._thread.is_alive()

    def reoptimize(self) -> threading.Thread:
        """Start optimizing the excitation for the current ring in a background thread (the
        Re-optimize button); returns the thread (:meth:`wait` joins it)."""
        if self.running:
            return self._thread
        from .design import DesignSpace
        from .optimize import optimize

        ring, cadence = self.ring(), float(self.widgets["cadence"].value)
        space = DesignSpace(ring=ring)
        x0 = space.encode(self.excitation)
        if not (np.all(x0 >= space.lower) and np.all(x0 <= space.upper)):
            x0 = None
        w = self.widgets
        self._stop.clear()
        w["optimize"].disabled, w["stop"].disabled = True, False
        w["progress"].max, w["progress"].value = self.budget, 0
        w["status"].value = f"optimizing the excitation ({self.method}, {self.budget} evaluations)"

        def progress(nfev, total, best):
            w["progress"].value = min(nfev, total)

        def run():
            before = self.data.get("mean_crank_power", math.nan)
            try:
                res = optimize(self.rider, cadence, ring=ring, method=self.method,
                               max_evals=self.budget, x0=x0, progress=progress,
                               stop=self._stop)
            except KeyboardInterrupt:  # annealing stopped before its first evaluation
                w["status"].value = "stopped before the first evaluation"
            except Exception as exc:
                w["status"].value = (f"<span style='color:#b00'>optimization failed: "
                                     f"{type(exc).__name__}: {exc}</span>")
            else:
                self.last_optimization = res
                self.excitation = res.excitation
                how = "stopped" if res.interrupted else "done"
                w["status"].value = (f"{how}: {res.mean_crank_power:.1f} W after {res.nfev} "
                                     f"evaluations (was {before:.1f} W); this excitation is "
                                     f"now the fixed one")
                try:
                    self.update()
                except Exception as exc:
                    w["status"].value += f"; redraw failed: {exc}"
            finally:
                w["optimize"].disabled, w["stop"].disabled = False, True

        self._thread = threading.Thread(target=run, name="chainopt-explore-optimize",
                                        daemon=True)
        self._thread.start()
        return self._thread

    def stop(self) -> None:
        """Stop a running re-optimization at its next evaluation (the Stop button)."""
        self._stop.set()

    def wait(self, timeout: float | None = None) -> None:
        """Wait for a running re-optimization and for a pending debounced update."""
        if self._thread is not None:
            self._thread.join(timeout)
        t = self._timer
        if t is not None:
            t.join(timeout)

    def _ipython_display_(self):
        from IPython.display import display

        display(self.app)


def explore(rider: Rider | None = None, **kw) -> Explorer:
    """The live ring explorer in a notebook cell: ``chainopt.explore()`` (displayed when it is
    the cell's last expression).  Keyword arguments as :class:`Explorer`: ``excitation`` or
    ``result`` (an :class:`OptResult`, or the path of an optimization's result.json, with
    ``arm`` "free" or "circular") for the fixed excitation (default: the default pattern);
    ``ring`` (a Chainring or a library key; default the paper's 90-rpm optimum);
    ``cadence_rpm``; ``method`` and ``budget`` of the Re-optimize button; ``debounce`` [s].
    Needs ipywidgets: ``pip install chainopt[jupyter]`` (ImportError naming it otherwise)."""
    _require_ipywidgets()
    return Explorer(rider, **kw)
