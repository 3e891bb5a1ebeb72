"""Command-line interface: ``chainopt COMMAND ...`` (also ``python -m chainopt``).

Errors never show a traceback; each kind has its exit status and a one-line message
``chainopt: error: ...`` on stderr:

- 2, usage errors: what argparse rejects, a wrong combination of options (--ratio without
  --orientation, --resume without --checkpoint, a drawing name without .svg/.dxf/.csv; these
  raise ``SystemExit(2)`` from :func:`main`, as argparse's own errors do), a bad argument value
  (ValueError, TypeError) and an input file (--rider, --from-result, --start, a --rings file)
  that is missing or cannot be read;
- 1, runtime errors: every :class:`chainopt.errors.ChainoptError` (IntegrationError,
  ModelError, AccuracyError, OptimizationError, CheckpointError) and an output that cannot be
  written.  Output files and folders (--out, --export, --checkpoint, export's FILE) are checked
  before any computation starts;
- 130, interrupted (Ctrl-C).

Any other exception is a bug in chainopt and keeps its traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import textwrap

from . import __version__
from .chainring import Chainring, paper_optimum
from .errors import ChainoptError
from .export import EXPORT_TEETH_MAX
from .optimize import DEFAULT_METHOD
from .study import DEMO_BUDGET, DEMO_CV_OPTIONS, QUICK_BUDGET

DEFAULT_OUT = "chainopt_output"
#: Exit statuses: success, runtime error, usage error, interrupted.
EXIT_OK, EXIT_RUNTIME, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
#: File name endings the drawing options take (export's FILE, ring --export).
DRAWING_EXTENSIONS = (".svg", ".dxf", ".csv")


class UsageError(SystemExit):
    """A wrong combination of options found after parsing: exit status 2, as argparse's own
    errors (which raise ``SystemExit(2)``); ``str()`` is the message."""

    def __init__(self, message: str):
        super().__init__(EXIT_USAGE)
        self.message = message

    def __str__(self) -> str:
        return self.message


class _InputError(Exception):
    """An input file that is missing or cannot be read (a usage error, exit status 2)."""


class _OutputError(Exception):
    """An output file or folder that cannot be written (a runtime error, exit status 1)."""


def _use_agg():
    import matplotlib

    if os.environ.get("MPLBACKEND") is None:
        matplotlib.use("Agg")


def _ring_from_args(args) -> Chainring:
    if getattr(args, "library", None) is not None:
        from . import rings

        return rings.get(args.library)
    if args.paper is not None:
        return paper_optimum(args.paper)
    if args.superellipse is not None:
        a, b, n1, n2, phi = args.superellipse
        return Chainring.superellipse(a, b, n1, n2, phi, teeth=args.teeth)
    if args.ratio is not None:
        if args.orientation is None:
            raise UsageError("--ratio needs --orientation (deg)")
        return Chainring.ellipse(args.ratio, args.orientation, teeth=args.teeth)
    return Chainring.circular(args.teeth)


def _ring_json(ring: Chainring, cadence: float, mode: str) -> dict:
    ck = ring.crank_kinematics(cadence, mode=mode)
    return {
        "name": ring.name, "kind": ring.kind,
        "a_m": ring.a, "b_m": ring.b, "n1": ring.n1, "n2": ring.n2,
        "phi_deg": math.degrees(ring.phi), "teeth": ring.teeth, "pitch_m": ring.pitch,
        "perimeter_m": ring.perimeter, "ratio": ring.ratio, "ovality": ring.ovality,
        "orientation_deg": None if ring.is_circular else ring.orientation_deg,
        "r_min_m": ring.r_min, "r_max_m": ring.r_max, "speed_ratio": ring.speed_ratio,
        "cadence_rpm": cadence, "mode": mode, "period_s": ck.period,
        "omega_min_rad_s": float(ck.omega.min()), "omega_max_rad_s": float(ck.omega.max()),
        "alpha_absmax_rad_s2": float(abs(ck.alpha).max()),
    }


def _drawing_ext(path: str, what: str) -> str:
    """The lower-case extension of a drawing's file name, or a UsageError."""
    ext = os.path.splitext(path)[1].lower()
    if ext not in DRAWING_EXTENSIONS:
        raise UsageError(f"{what} needs a .svg, .dxf or .csv file name (a drawing, or the "
                         f"pitch curve as comma-separated x, y in mm), got {path!r}")
    return ext


def _export_ring(ring: Chainring, path: str, ext: str) -> dict:
    """Write a drawing (.svg, .dxf) or the pitch curve (.csv) of ``ring``; make its folder."""
    from . import export

    d = os.path.dirname(path)
    if d:
        os.makedirs(d, exist_ok=True)
    fn = {".svg": export.export_svg, ".dxf": export.export_dxf, ".csv": export.export_csv}[ext]
    return fn(ring, path)


def _check_drawing_teeth(ring: Chainring, ext: str) -> None:
    """The drawing's tooth limit, checked before anything is printed or computed."""
    if ext in (".svg", ".dxf"):
        from .export import check_teeth

        check_teeth(ring.perimeter / ring.pitch)


def cmd_ring(args) -> int:
    """Describe (and plot) one ring."""
    ring = _ring_from_args(args)
    ring.check_mode(args.mode)
    ext = _drawing_ext(args.export, "--export") if args.export else None
    if ext:
        _check_drawing_teeth(ring, ext)
    if args.json:
        print(json.dumps(_ring_json(ring, args.cadence, args.mode), indent=1))
    else:
        print(ring.summary(args.cadence))
    if args.export:
        info = _export_ring(ring, args.export, ext)
        if not args.json:
            what = "pitch curve" if ext == ".csv" else "drawing"
            print(f"{what}: {args.export} ({info['teeth']} teeth, perimeter "
                  f"{info['perimeter_mm']:.3f} mm)")
    if args.plot:
        _use_agg()
        import matplotlib.pyplot as plt

        from .plotting import plot_crank_speed, plot_ring

        os.makedirs(args.out, exist_ok=True)
        fig, axs = plt.subplots(1, 2, figsize=(11, 5))
        plot_ring(ring, axs[0])
        plot_crank_speed(ring, args.cadence, axs[1], mode=args.mode)
        fig.tight_layout()
        path = os.path.join(args.out, "ring.png")
        fig.savefig(path, dpi=120)
        plt.close(fig)
        if not args.json:
            print(f"figure: {path}")
    return 0


def cmd_demo(args) -> int:
    """The main job with embedded defaults: the paper's 90-rpm optimum against a circle."""
    _use_agg()
    import matplotlib.pyplot as plt

    from .plotting import plot_crank_speed, plot_ring

    circ = Chainring.circular(42)
    opt = paper_optimum(90)
    cad = 90.0
    print(f"chainopt {__version__}: chainring evaluation at {cad:g} rpm\n")
    for ring in (circ, opt):
        print(ring.summary(cad))
        print()
    ckc = opt.crank_kinematics(cad, mode="chainline")
    sq = Chainring.superellipse(1.29, 1.0, 0.7, 0.7, 91.8, name="superellipse n=0.7")
    print("Effective-radius definitions (eq. 3), mean radius r_c and crank-speed range:")
    for ring in (opt, sq):
        for mode in ("chainline", "paper"):
            ck = ring.crank_kinematics(cad, mode=mode)
            print(f"  {ring.name:34s} {mode:9s}: r_c = {ck.r_c * 1e3:.3f} mm, omega/omega_c "
                  f"{ck.speed_ratio.min():.3f}..{ck.speed_ratio.max():.3f}, period "
                  f"{ck.period * 1e3:.3f} ms")
    print("  (for an ellipse the two definitions coincide; the period is 60/rpm in both)\n")
    # time share of the downstroke (crank 30..150 deg, the paper's Region 2)
    import numpy as np

    for ring in (circ, opt):
        t = ring.crank_time(np.radians([30.0, 150.0]), cad)
        print(f"  {ring.name}: Region 2 (30-150 deg) lasts {1e3 * (t[1] - t[0]):.1f} ms "
              f"({100 * (t[1] - t[0]) / ckc.period:.1f} % of the revolution)")
    # the main job: a quick optimization at 90 rpm (circular arm and free-ring arm)
    from .study import optimal_ring

    budget = args.budget
    print(f"\nQuick optimization at {cad:g} rpm (method {DEFAULT_METHOD}: "
          f"{DEMO_CV_OPTIONS['starts']} starts, up to {DEMO_CV_OPTIONS['max_starts']} until 3 "
          f"agree, each converged by gradient steps; {budget} "
          "evaluations per optimization; `chainopt reproduce` runs the paper's full study):")
    st = optimal_ring(cadence_rpm=cad, method=DEFAULT_METHOD, max_evals=budget, seed=args.seed,
                      out=os.path.join(args.out, "optimize_90rpm"), cv_options=DEMO_CV_OPTIONS)
    f = st.free.ring
    ori = "-" if f.is_circular else f"{f.orientation_deg:.1f} deg"
    print(f"  circular ring, optimized excitation  {st.circular.mean_crank_power:7.1f} W")
    print(f"  optimal ring                         {st.free.mean_crank_power:7.1f} W "
          f"({st.gain_percent:+.2f} %): ratio {f.ratio:.3f}, major axis {ori}, n1 = {f.n1:.2f}, "
          f"n2 = {f.n2:.2f}")
    _print_certificates(st)
    print("  (Rankin & Neptune 2008 at 90 rpm: 997.4 -> 1027.4 W, +3.0 %, ratio 1.29 at 91.8 deg)")
    _print_convergence_note(st)
    print(f"  report: {os.path.join(args.out, 'optimize_90rpm')}/")
    os.makedirs(args.out, exist_ok=True)
    fig, axs = plt.subplots(1, 2, figsize=(11.5, 5))
    plot_ring([opt], axs[0], reference=circ)
    plot_crank_speed([circ, opt], cad, axs[1], regions=(330, 30, 150, 210))
    fig.suptitle("Rankin & Neptune (2008) 90-rpm optimal ring vs circular 42T")
    fig.tight_layout()
    path = os.path.join(args.out, "demo_ring_90rpm.png")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    print(f"\nfigure: {path}")
    return 0


def _print_convergence_note(st) -> None:
    """The report's warning when the free-ring arm ended below the circular one, if it did."""
    from .study import convergence_note

    note = convergence_note(st)
    if note:
        print("  " + textwrap.fill(note, 96, subsequent_indent="  "))


def _cycles_arg(text: str):
    """--cycles: 'steady' or a positive count."""
    if text == "steady":
        return text
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be 'steady' or a count, got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {n}")
    return n


def _rider_from_args(args):
    from .rider import Rider

    path = getattr(args, "rider", None)
    if not path:
        return Rider.default()
    _check_input("--rider", path)
    return Rider.from_osim(path)


def _read_json_input(option: str, path: str):
    """The JSON content of an input file, or _InputError naming the option, the file and what
    is wrong (not UTF-8 text, not JSON, nested too deep)."""
    _check_input(option, path)
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except UnicodeDecodeError as exc:
        raise _InputError(f"{option} {path!r}: not a text file (byte {exc.start} is not UTF-8); "
                          "expected a result.json written by `chainopt optimize`") from None
    except json.JSONDecodeError as exc:
        raise _InputError(f"{option} {path!r}: not valid JSON (line {exc.lineno}, column "
                          f"{exc.colno}: {exc.msg}); expected a result.json written by "
                          "`chainopt optimize`") from None
    except RecursionError:
        raise _InputError(f"{option} {path!r}: not usable JSON (nested too deeply)") from None
    except OSError as exc:
        raise _InputError(f"{option} {path!r}: cannot be read: {exc.strerror or exc}") from None


def _design_from_result(path: str, arm: str, option: str = "--from-result"):
    """(excitation, ring) of one arm of an optimization's result.json (or of a study
    checkpoint, which holds the arms the same way); every structural problem is an _InputError
    naming the option and the file."""
    from .design import DesignSpace

    d = _read_json_input(option, path)
    what = ("expected a result.json written by `chainopt optimize` (an object with the arms "
            "'circular' and 'free', each holding its design vector 'x')")
    if not isinstance(d, dict):
        raise _InputError(f"{option} {path!r}: holds a JSON {type(d).__name__}, not an "
                          f"object; {what}")
    if arm not in d:
        raise _InputError(f"{option} {path!r}: has no arm {arm!r} with a design vector; "
                          f"{what}")
    a = d[arm]
    if not isinstance(a, dict):
        raise _InputError(f"{option} {path!r}: arm {arm!r} holds a JSON {type(a).__name__}, "
                          f"not an object with a design vector 'x'; {what}")
    if "x" not in a:
        raise _InputError(f"{option} {path!r}: has no arm {arm!r} with a design vector (the "
                          f"arm has no 'x'); {what}")
    x = a["x"]
    sizes = (DesignSpace("circular").n, DesignSpace("free").n)
    if (not isinstance(x, list) or len(x) not in sizes
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in x)):
        shown = f"a list of {len(x)} entries" if isinstance(x, list) else repr(x)[:60]
        raise _InputError(f"{option} {path!r}: {arm}.x must be a list of {sizes[0]} or "
                          f"{sizes[1]} numbers (circular or free ring), got {shown}")
    space = DesignSpace("free" if len(x) == sizes[1] else "circular")
    try:
        return space.decode(x)
    except (TypeError, ValueError) as exc:
        raise _InputError(f"{option} {path!r}: {arm}.x is not a usable design: {exc}") from None


def _design_from_args(args):
    """(excitation, ring): those of ``--from-result`` (a ring option given beside it replaces
    its ring), or the default excitation and the ring of the ring options."""
    from .excitation import Excitation

    if not args.from_result:
        return Excitation.default(), _ring_from_args(args)
    exc, ring = _design_from_result(args.from_result, args.arm)
    if any(getattr(args, k, None) is not None
           for k in ("ratio", "paper", "superellipse", "library")):
        ring = _ring_from_args(args)
    return exc, ring


def cmd_simulate(args) -> int:
    """One forward simulation: mean crank power, power-meter reading, energy balance."""
    from . import joint_ranges
    from .simulate import simulate

    rider = _rider_from_args(args)
    exc, ring = _design_from_args(args)
    res = simulate(rider, ring, exc, cadence_rpm=args.cadence, cycles=args.cycles,
                   legs="auto" if args.cycles == "steady" else "both",
                   samples_per_cycle=args.samples, rtol=args.rtol, atol=args.rtol)
    pm = res.power_meter()
    c = res.cycle()
    q = res.joint_angles_deg[c, 0]
    out = {"ring": _ring_json(ring, args.cadence, "chainline"), "cadence_rpm": args.cadence,
           "cycles": res.cycles, "legs_integrated": res.stats["legs_integrated"],
           "rider": rider.name,
           "mean_crank_power_W": res.mean_crank_power,
           "leg_mean_power_W": [float(v) for v in res.leg_mean_power],
           "power_meter": pm, "energy_relative_residual": res.energy.relative_residual,
           "joint_range_deg": {n: [float(q[:, j].min()), float(q[:, j].max())]
                               for j, n in enumerate(("hip_flexion", "knee_angle",
                                                      "ankle_angle"))},
           "outside_published_range_deg": {r.joint: r.outside_deg
                                           for r in joint_ranges.compare(res)},
           "stats": {k: (v.tolist() if hasattr(v, "tolist") else v)
                     for k, v in res.stats.items()}}
    files = []
    if not args.no_plot:
        _use_agg()
        import matplotlib.pyplot as plt

        from .plotting import plot_cycle

        os.makedirs(args.out, exist_ok=True)
        axes = plot_cycle(res)
        axes[0].figure.tight_layout()
        path = os.path.join(args.out, "cycle.png")
        axes[0].figure.savefig(path, dpi=110)
        plt.close(axes[0].figure)
        files.append(path)
    if args.csv:
        os.makedirs(args.out, exist_ok=True)
        path = os.path.join(args.out, "cycle.csv")
        import numpy as np

        cols = [res.time, res.crank_angle_deg, res.crank_velocity, res.crank_torque,
                res.crank_power, *(res.joint_angles_deg[:, 0, j] for j in range(3))]
        np.savetxt(path, np.column_stack(cols), delimiter=",", fmt="%.9g", comments="",
                   header="time_s,crank_angle_deg,crank_velocity_rad_s,crank_torque_Nm,"
                          "crank_power_W,hip_flexion_deg,knee_angle_deg,ankle_angle_deg")
        files.append(path)
    out["files"] = files
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    print(f"{ring.name} at {args.cadence:g} rpm, rider {rider.name}, {res.cycles} cycles "
          "(the last analysed):")
    print(f"  mean crank power          {res.mean_crank_power:8.1f} W (right {res.leg_mean_power[0]:.1f}"
          f", left {res.leg_mean_power[1]:.1f})")
    print(f"  power-meter reading       {pm['time_averaged_torque_W']:8.1f} W "
          f"({pm['reading_error_percent']:+.2f} %: time-averaged torque x mean cadence)")
    print(f"  energy balance residual   {res.energy.relative_residual:.1e} of the crank work")
    for (n, (lo, hi)), (j, off) in zip(out["joint_range_deg"].items(),
                                       out["outside_published_range_deg"].items()):
        where = "inside" if off == 0 else f"{off:.1f} deg outside"
        what = "hip range of motion" if j == "hip" else f"{j} range"
        print(f"  {n:25s} {lo:7.1f} .. {hi:6.1f} deg  ({where} the published {what})")
    for f in files:
        print(f"  wrote {f}")
    return 0


def cmd_animate(args) -> int:
    """A stick-figure animation of the rider over the analysed cycle (GIF, or MP4 with
    ffmpeg)."""
    from .animate import ffmpeg_available
    from .simulate import simulate

    if args.file.lower().endswith(".mp4") and not ffmpeg_available():
        raise UsageError("FILE .mp4 needs ffmpeg, which was not found on PATH; write a .gif")
    if not 2 <= args.frames <= args.samples:
        raise UsageError(f"--frames must be between 2 and --samples ({args.samples}), got "
                         f"{args.frames}")
    _use_agg()
    rider = _rider_from_args(args)
    exc, ring = _design_from_args(args)
    res = simulate(rider, ring, exc, cadence_rpm=args.cadence, samples_per_cycle=args.samples)
    d = os.path.dirname(args.file)
    if d:
        os.makedirs(d, exist_ok=True)
    anim = res.animate(args.file, frames=args.frames, fps=args.fps, dpi=args.dpi)
    out = {"file": args.file, "frames": anim.n_frames, "fps": args.fps,
           "bytes": os.path.getsize(args.file), "ring": ring.name,
           "cadence_rpm": args.cadence, "mean_crank_power_W": res.mean_crank_power}
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print(f"{ring.name} at {args.cadence:g} rpm, {res.mean_crank_power:.1f} W: wrote "
              f"{args.file} ({anim.n_frames} frames, {out['bytes'] / 1e3:.0f} kB)")
    return 0


def cmd_compare(args) -> int:
    """Rank rings for one rider and cadence, excitations re-optimized per ring."""
    from . import rings

    from .study import compare_rings

    rider = _rider_from_args(args)
    keys = args.rings or list(rings.library())
    ring_list = []
    for k in keys:
        if os.path.exists(k):
            # (x, y) mm of the pitch curve, comma- or whitespace-separated (detected)
            if os.path.isdir(k):
                raise _InputError(f"--rings {k!r}: cannot be read: it is a folder, not a file "
                                  "of (x, y) points")
            try:
                ring_list.append((k, Chainring.from_file(k)))
            except ChainoptError:
                raise
            except (ValueError, TypeError) as exc:  # the message starts with the file name
                raise _InputError(f"--rings {exc}") from None
            except OSError as exc:
                raise _InputError(f"--rings {k!r}: cannot be read: "
                                  f"{exc.strerror or exc}") from None
        else:
            try:
                ring_list.append((k, rings.get(k)))
            except KeyError:
                raise ValueError(f"--rings {k!r}: neither a file nor a ring of the library "
                                 f"(keys: {', '.join(rings.library())})") from None
    if "circular-42" not in keys:
        ring_list.insert(0, ("circular-42", rings.get("circular-42")))
    budget = args.budget or (60 if args.quick else 600)
    start = None
    if args.start:
        start, _ = _design_from_result(args.start, args.arm, "--start")
    rows = compare_rings(rider, ring_list, args.cadence, budget=budget, seed=args.seed,
                         method=args.method, threads=args.threads, start=start,
                         ring_method=args.ring_method)
    os.makedirs(args.out, exist_ok=True)
    out = {"cadence_rpm": args.cadence, "rider": rider.name, "method": args.method,
           "ring_method": args.ring_method, "start": args.start,
           "budget_per_ring": budget, "seed": args.seed, "ranking": rows}
    with open(os.path.join(args.out, "ranking.csv"), "w") as fh:
        fh.write("rank,key,name,mean_crank_power_W,gain_percent,power_meter_W,"
                 "power_meter_error_percent,ratio,orientation_deg,evaluations,wall_time_s\n")
        for r in rows:
            ori = "" if r["orientation_deg"] is None else f"{r['orientation_deg']:.2f}"
            fh.write(f"{r['rank']},{r['key']},\"{r['name']}\",{r['mean_crank_power_W']:.3f},"
                     f"{r['gain_percent']:.3f},{r['power_meter_W']:.3f},"
                     f"{r['power_meter_error_percent']:.3f},{r['ratio']:.4f},{ori},{r['nfev']},"
                     f"{r['wall_time_s']:.1f}\n")
    with open(os.path.join(args.out, "ranking.json"), "w") as fh:
        json.dump(out, fh, indent=1)
    _use_agg()
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 0.35 * len(rows) + 1.5))
    y = range(len(rows))[::-1]
    ax.barh(list(y), [r["gain_percent"] for r in rows], color="tab:blue")
    ax.set_yticks(list(y), [r["key"] for r in rows])
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_xlabel(f"mean crank power vs circular ring at {args.cadence:g} rpm (%)")
    ax.set_title(f"excitations optimized per ring ({budget} evaluations each)")
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "ranking.png"), dpi=120)
    plt.close(fig)
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    print(f"{args.cadence:g} rpm, rider {rider.name}, {args.method}, {budget} evaluations per "
          "ring (excitation re-optimized for each):")
    print(f"{'#':>3s} {'ring':22s} {'W':>8s} {'vs circ':>8s} {'meter W':>8s} {'ratio':>6s} "
          f"{'orient':>7s}")
    for r in rows:
        ori = "-" if r["orientation_deg"] is None else f"{r['orientation_deg']:.0f}"
        print(f"{r['rank']:3d} {r['key']:22s} {r['mean_crank_power_W']:8.1f} "
              f"{r['gain_percent']:+7.2f}% {r['power_meter_W']:8.1f} {r['ratio']:6.3f} {ori:>7s}")
    print(f"report: {args.out}/ (ranking.csv, ranking.json, ranking.png)")
    return 0


def cmd_export(args) -> int:
    """A manufacturable drawing of a ring (SVG or DXF, mm), or its pitch curve (CSV)."""
    ext = _drawing_ext(args.file, "FILE")
    _, ring = _design_from_args(args)
    _check_drawing_teeth(ring, ext)
    info = _export_ring(ring, args.file, ext)
    if args.json:
        print(json.dumps(info, indent=1, default=float))
    else:
        print(f"{args.file}: {ring.name}")
        for k, v in info.items():
            if isinstance(v, (int, float, str)):
                print(f"  {k:28s} {v}")
    return 0


def cmd_optimize(args) -> int:
    """Circular optimum and free-ring optimum at one cadence."""
    from .study import optimal_ring

    budget = args.budget if args.budget else (QUICK_BUDGET if args.quick else 2000)
    ck = {"checkpoint": args.checkpoint, "resume": args.resume} if args.checkpoint else {}
    st = optimal_ring(rider=_rider_from_args(args), cadence_rpm=args.cadence,
                      method=args.method,
                      max_evals=budget, seed=args.seed, out=args.out, threads=args.threads,
                      **ck)
    d = st.as_dict()
    if args.json:
        print(json.dumps(d, indent=1))
        return 0
    f = st.free.ring
    print(f"{args.cadence:g} rpm, {args.method}, {budget} evaluations per optimization:")
    print(f"  circular ring optimum   {st.circular.mean_crank_power:8.1f} W "
          f"({st.circular.nfev} evals, {st.circular.wall_time:.0f} s)")
    print(f"  free ring optimum       {st.free.mean_crank_power:8.1f} W "
          f"({st.free.nfev} evals, {st.free.wall_time:.0f} s), gain {st.gain_percent:+.2f} %")
    ori = "-" if f.is_circular else f"{f.orientation_deg:.1f} deg"
    print(f"  optimal ring: ratio {f.ratio:.3f}, major axis {ori}, n1 = {f.n1:.3f}, "
          f"n2 = {f.n2:.3f}")
    _print_certificates(st)
    _print_convergence_note(st)
    print(f"  report: {args.out}/ (result.json, summary.md, optimal_ring.png, cycle_*.png)")
    return 0


def _print_certificates(st) -> None:
    """The circular and optimal-ring certificates of a ring study, with their bound notes."""
    for label, r in (("circular", st.circular), ("optimal ring", st.free)):
        print("  " + textwrap.fill(f"certificate, {label}: {r.certificate.summary()}", 96,
                                   subsequent_indent="    "))
        for note in r.bound_summary():
            print("  " + textwrap.fill(f"  on bounds: {note}", 96, subsequent_indent="      "))


def cmd_reproduce(args) -> int:
    """The paper's study at 60, 90 and 120 rpm."""
    from .report import REPRODUCE_BUDGET, reproduce

    kw = {}
    if args.seeds is not None:
        kw["seeds"] = args.seeds
    if args.no_sensitivity:
        kw["sensitivity"] = ()
    res = reproduce(rider=_rider_from_args(args), cadences=args.cadences, method=args.method,
                    max_evals=args.budget or REPRODUCE_BUDGET, seed=args.seed, out=args.out,
                    quick=args.quick and not args.budget, threads=args.threads,
                    resume=args.resume, workers=args.workers, **kw)
    if args.json:
        print(json.dumps(res, indent=1))
    else:
        with open(os.path.join(args.out, "summary.md")) as fh:
            print(fh.read())
        print(f"report: {args.out}/ (results.json, table1.csv, summary.md; Figs. 3-7, knee "
              f"loads and joint ranges as PNG); {res['wall_time_s']:.0f} s")
    return 0


def cmd_model_sensitivity(args) -> int:
    """Which modelling choices move the optimal ring (chainopt.study.model_sensitivity)."""
    from .model_study import (DEFAULT_ORDER, MODEL_CV_OPTIONS, load_model_sensitivity,
                              load_paper_anneals, load_ring_paths, model_sensitivity,
                              saved_paper_anneal, saved_ring_path)
    from .parallel import process_pool
    from .report import write_model_sensitivity

    cv = dict(MODEL_CV_OPTIONS)
    if args.starts:
        cv["starts"] = args.starts
    ex = "serial"
    if args.workers > 1:
        ex = process_pool(args.workers)
    rider = _rider_from_args(args)
    ck = os.path.join(args.out, "checkpoints")
    if not args.report_only:
        for n in args.anneal or ():
            for cad in args.cadences:
                saved_paper_anneal(ck, cad, n, resume=args.resume, rider=rider,
                                   threads=args.threads, progress=not args.json)
    anneals = load_paper_anneals(ck)
    if args.report_only:
        if not os.path.isdir(ck):
            raise UsageError(f"--report-only needs saved runs in {ck}")
        write_model_sensitivity(load_model_sensitivity(ck), args.out, rider=rider,
                                anneals=anneals, paths=load_ring_paths(ck))
        print(f"report: {args.out}/README.md (from the runs saved in {ck})")
        return 0
    try:
        ms = model_sensitivity(rider, alternatives=args.alternatives or list(DEFAULT_ORDER),
                               cadences=args.cadences, rings=args.rings,
                               max_evals=args.budget, cv_options=cv,
                               checkpoint_dir=os.path.join(args.out, "checkpoints"),
                               resume=args.resume, executor=ex, threads=args.threads,
                               progress=None if args.json else True)
    finally:
        if ex != "serial":
            ex.shutdown(wait=True, cancel_futures=True)
    if args.path:
        for cad in args.cadences:
            saved_ring_path(ck, cad, rider=rider)
    # the report covers every run saved in the folder: this command's and earlier ones'
    write_model_sensitivity(load_model_sensitivity(ck), args.out, rider=rider, anneals=anneals,
                            paths=load_ring_paths(ck))
    if args.json:
        print(json.dumps(ms["gains"], indent=1))
    else:
        with open(os.path.join(args.out, "README.md")) as fh:
            print(fh.read())
        print(f"report: {args.out}/ (README.md, model_sensitivity.json, tornado charts, "
              "pedal angles)")
    return 0


# ---------------------------------------------------------------------------------------------
# Checks before any computation: options, input files, outputs
# ---------------------------------------------------------------------------------------------
def _check_input(option: str, path: str) -> None:
    """An input file must exist and be readable (else _InputError, a usage error)."""
    try:
        with open(path, "rb"):
            pass
    except OSError as exc:
        hint = (" (an OpenSim .osim model of the gait2392 family)" if option == "--rider"
                else "")
        raise _InputError(f"{option} {path!r}: cannot be read: "
                          f"{exc.strerror or exc}{hint}") from None


def _check_folder(option: str, path: str, shown: str | None = None) -> None:
    """An output folder must be a folder we can write in, or be creatable: its nearest existing
    ancestor a folder we can write in.  Probed by creating and removing a temporary file; the
    folder itself is not created here (else _OutputError, a runtime error).  ``shown``: the
    path the message names (an output file in that folder)."""
    shown = path if shown is None else shown
    if os.path.exists(path) and not os.path.isdir(path):
        what = "it is" if shown == path else f"{path!r} is"
        raise _OutputError(f"{option} {shown!r}: cannot be written: {what} a file, not a "
                           f"folder")
    base = path
    while base and not os.path.exists(base):  # up to the nearest existing ancestor
        base = os.path.dirname(base.rstrip(os.sep))
    base = base or os.curdir
    if not os.path.isdir(base):
        raise _OutputError(f"{option} {shown!r}: cannot be created: {base!r} is a file, not a "
                           f"folder")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".chainopt-write-check-", dir=base)
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise _OutputError(f"{option} {shown!r}: cannot be written in {base!r}: "
                           f"{exc.strerror or exc}") from None


def _check_file(option: str, path: str, *, replaced: bool = False) -> None:
    """An output file must not be a folder, must be writable if it exists (unless it is
    ``replaced`` by a rename, as a checkpoint is), and its folder must be writable or creatable
    (else _OutputError)."""
    if os.path.isdir(path):
        raise _OutputError(f"{option} {path!r}: cannot be written: it is a folder")
    if os.path.exists(path) and not replaced and not os.access(path, os.W_OK):
        raise _OutputError(f"{option} {path!r}: cannot be written: the file is read-only")
    _check_folder(option, os.path.dirname(path) or os.curdir, shown=path)


def _check_options(args) -> None:
    """Combinations of options argparse cannot check (UsageError)."""
    if getattr(args, "ratio", None) is not None and getattr(args, "orientation", None) is None:
        raise UsageError("--ratio needs --orientation (deg)")
    if args.command == "ring" and args.export:
        _drawing_ext(args.export, "--export")
    if args.command == "export":
        _drawing_ext(args.file, "FILE")
    if args.command == "animate" and os.path.splitext(args.file)[1].lower() not in (".gif",
                                                                                      ".mp4"):
        raise UsageError(f"FILE must end in .gif or .mp4, got {args.file!r}")
    if args.command == "optimize" and args.resume and not args.checkpoint:
        raise UsageError("--resume needs --checkpoint PATH")
    if args.command == "model-sensitivity":
        for opt, v, lo in (("--workers", args.workers, 1), ("--threads", args.threads, 1),
                           ("--budget", args.budget, 1), ("--starts", args.starts, 0),
                           *(("--anneal", n, 1) for n in args.anneal or ())):
            if v < lo:
                raise UsageError(f"{opt} must be at least {lo}, got {v}")
    if args.command == "reproduce" and args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be at least 1, got {args.workers}")


def _check_inputs(args) -> None:
    """Every input file named by an option must be readable (_InputError)."""
    for attr, option in (("rider", "--rider"), ("from_result", "--from-result"),
                         ("start", "--start")):
        path = getattr(args, attr, None)
        if path:
            _check_input(option, path)
    for k in getattr(args, "rings", None) or ():
        if os.path.exists(k):
            _check_input("--rings", k)


def _check_outputs(args) -> None:
    """Every output the command will write must be writable (_OutputError), checked before
    the computation so that a bad path fails at once, not after an optimization."""
    cmd = args.command
    if cmd in ("demo", "compare", "optimize", "reproduce", "model-sensitivity") or (
            cmd == "ring" and args.plot) or (
            cmd == "simulate" and (not args.no_plot or args.csv)):
        _check_folder("--out", args.out)
    if cmd == "ring" and args.export:
        _check_file("--export", args.export)
    if cmd in ("export", "animate"):
        _check_file("FILE", args.file)
    if cmd == "optimize" and args.checkpoint:
        _check_file("--checkpoint", args.checkpoint, replaced=True)


def _one_line(exc) -> str:
    """An exception's message on one line (KeyError: its text, without the quotes repr adds;
    OSError: the file and the reason)."""
    if isinstance(exc, KeyError) and exc.args:
        msg = str(exc.args[0])
    elif isinstance(exc, OSError) and exc.filename is not None:
        msg = f"{exc.filename!r}: {exc.strerror or exc}"
    else:
        msg = str(exc) or type(exc).__name__
    return " ".join(msg.split())


def _error(exc) -> None:
    print(f"chainopt: error: {_one_line(exc)}", file=sys.stderr)


def _ring_options(p) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument("--ratio", type=float, help="ellipse major/minor ratio (>= 1)")
    g.add_argument("--paper", type=int, choices=(60, 90, 120),
                   help="the paper's optimum at this cadence")
    g.add_argument("--superellipse", type=float, nargs=5, metavar=("A", "B", "N1", "N2", "PHI"),
                   help="eq. (2) parameters; PHI in deg counterclockwise from the crank arm")
    g.add_argument("--library", metavar="KEY",
                   help="a ring of chainopt.rings, e.g. q-ring-ocp3, osymetric, biopace, "
                        "martin2002-offset (see docs/rings.md)")
    p.add_argument("--orientation", type=float,
                   help="major axis, deg counterclockwise from the crank arm (with --ratio)")
    p.add_argument("--teeth", type=int, default=42, help="teeth (default: %(default)s)")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``chainopt`` command."""
    p = argparse.ArgumentParser(
        prog="chainopt",
        description="Muscle-driven maximal-power pedaling and non-circular chainring "
                    "optimization (Rankin & Neptune 2008).")
    p.add_argument("--version", action="version", version=f"chainopt {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    d = sub.add_parser("demo", help="the main job with embedded defaults",
                       description="Describe the paper's 90-rpm optimal ring beside a circular "
                                   "42-tooth ring, then run a quick 90-rpm optimization of the "
                                   "excitation and the ring; print a summary, write figures.")
    d.add_argument("--out", default=DEFAULT_OUT, help="output folder (default: %(default)s)")
    d.add_argument("--budget", type=int, default=DEMO_BUDGET,
                   help="evaluations per optimization arm (default: %(default)s)")
    d.add_argument("--seed", type=int, default=0)
    d.set_defaults(func=cmd_demo)

    r = sub.add_parser(
        "ring", help="describe and plot a chainring",
        description="Describe a chainring (circular by default) and optionally plot it.",
        epilog="examples:\n  chainopt ring --ratio 1.29 --orientation 91.8 --plot\n"
               "  chainopt ring --paper 60 --json\n"
               "  chainopt ring --superellipse 1.2 1 0.8 1.1 95 --cadence 120\n"
               "  chainopt ring --library q-ring-ocp3 --export q3.dxf",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    _ring_options(r)
    r.add_argument("--cadence", type=float, default=90.0, help="rpm (default: %(default)s)")
    r.add_argument("--mode", choices=("chainline", "paper"), default="chainline",
                   help="effective-radius definition (default: %(default)s)")
    r.add_argument("--plot", action="store_true", help="write ring.png to --out")
    r.add_argument("--out", default=DEFAULT_OUT, help="output folder (default: %(default)s)")
    r.add_argument("--json", action="store_true", help="machine-readable output")
    r.add_argument("--export", metavar="FILE",
                   help="write a manufacturable drawing (.svg or .dxf, mm) of the ring, or its "
                        "pitch curve (.csv, x, y in mm)")
    r.set_defaults(func=cmd_ring)

    sm = sub.add_parser(
        "simulate", help="simulate the rider on a ring: power, power-meter reading, figure",
        description="One forward-dynamic simulation (default excitation, or the optimum of a "
                    "saved optimization) on a chosen ring; prints mean crank power, what a "
                    "crank power meter would read, the energy balance and joint ranges.",
        epilog="examples:\n  chainopt simulate --ratio 1.29 --orientation 91.8\n"
               "  chainopt simulate --paper 120 --cadence 120 --json\n"
               "  chainopt simulate --from-result chainopt_output/optimize/result.json --csv",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    _ring_options(sm)
    sm.add_argument("--cadence", type=float, default=90.0, help="rpm (default: %(default)s)")
    sm.add_argument("--rider", help="an OpenSim .osim model of the gait2392 family "
                                    "(default: the shipped gait2392 rider)")
    sm.add_argument("--from-result", metavar="RESULT_JSON",
                    help="use the excitation (and ring) of a `chainopt optimize` result.json")
    sm.add_argument("--arm", choices=("free", "circular"), default="free",
                    help="which optimum of --from-result (default: %(default)s)")
    sm.add_argument("--cycles", type=_cycles_arg, default="steady",
                    help="revolutions, or 'steady': until the power settles, at most 4, one leg "
                         "where the symmetry holds (default: %(default)s; 4: the paper's path "
                         "with both legs)")
    sm.add_argument("--samples", type=int, default=360,
                    help="samples per revolution (default: %(default)s)")
    sm.add_argument("--rtol", type=float, default=1e-5,
                    help="CVODE rtol = atol (default: %(default)s)")
    sm.add_argument("--csv", action="store_true", help="write cycle.csv (time series)")
    sm.add_argument("--no-plot", action="store_true", help="do not write cycle.png")
    sm.add_argument("--out", default=os.path.join(DEFAULT_OUT, "simulate"),
                    help="output folder (default: %(default)s)")
    sm.add_argument("--json", action="store_true", help="machine-readable output")
    sm.set_defaults(func=cmd_simulate)

    an = sub.add_parser(
        "animate", help="an animated stick figure of the rider on a ring (GIF or MP4)",
        description="Simulate the rider (default excitation, or the optimum of a saved "
                    "optimization) and write an animation of the analysed revolution: pelvis, "
                    "thigh, shank, foot, crank and ring, the muscle lines coloured by "
                    "activation, and the crank-power trace. GIF through pillow; MP4 where "
                    "ffmpeg is installed.",
        epilog="examples:\n  chainopt animate rider.gif --paper 90\n"
               "  chainopt animate q3.gif --library q-ring-ocp3 --frames 24 --fps 12\n"
               "  chainopt animate opt.mp4 --from-result chainopt_output/optimize/result.json",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    an.add_argument("file", metavar="FILE", help="output file, .gif or .mp4")
    _ring_options(an)
    an.add_argument("--cadence", type=float, default=90.0, help="rpm (default: %(default)s)")
    an.add_argument("--rider", help="an OpenSim .osim model of the gait2392 family")
    an.add_argument("--from-result", metavar="RESULT_JSON",
                    help="use the excitation (and ring) of a `chainopt optimize` result.json")
    an.add_argument("--arm", choices=("free", "circular"), default="free",
                    help="which optimum of --from-result (default: %(default)s)")
    an.add_argument("--frames", type=int, default=36,
                    help="frames per revolution (default: %(default)s)")
    an.add_argument("--fps", type=float, default=15.0,
                    help="frames per second (default: %(default)s)")
    an.add_argument("--dpi", type=int, default=72, help="resolution (default: %(default)s)")
    an.add_argument("--samples", type=int, default=144,
                    help="recorded samples per revolution (default: %(default)s)")
    an.add_argument("--json", action="store_true", help="machine-readable output")
    an.set_defaults(func=cmd_animate)

    cp = sub.add_parser(
        "compare", help="rank rings, excitations re-optimized per ring",
        description="Evaluate a set of rings (default: the whole library of chainopt.rings) for "
                    "one rider and cadence; the excitation is optimized for each ring (from the "
                    "circular ring's optimum, the same budget each), so each ring is judged at "
                    "its best. Writes ranking.csv, ranking.json and ranking.png.",
        epilog="examples:\n  chainopt compare --quick\n"
               "  chainopt compare --rings circular-42 rn08-90 q-ring-ocp3 osymetric --budget 1500\n"
               "  chainopt compare --start report/checkpoints/ring-90rpm-seed0.json --budget 300\n"
               "  chainopt compare --rings my_ring.csv circular-42 --cadence 110 --json",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    cp.add_argument("--rings", nargs="+", metavar="KEY_OR_FILE",
                    help="library keys (chainopt ring --library KEY) or (x, y) / (angle, radius) "
                         "files; default: every library ring")
    cp.add_argument("--cadence", type=float, default=90.0, help="rpm (default: %(default)s)")
    cp.add_argument("--rider", help="an OpenSim .osim model of the gait2392 family")
    cp.add_argument("--method", default=DEFAULT_METHOD,
                    help="optimizer of the common start, the circular ring's optimum with 4 x "
                         "BUDGET evaluations (default: %(default)s)")
    cp.add_argument("--start", metavar="RESULT_JSON",
                    help="start every ring from the excitation of a saved result instead (a "
                         "`chainopt optimize` result.json, or a study checkpoint)")
    cp.add_argument("--arm", choices=("circular", "free"), default="circular",
                    help="which arm of --start (default: %(default)s)")
    cp.add_argument("--ring-method", default="LN_BOBYQA",
                    help="optimizer of each ring from the start (default: %(default)s)")
    cp.add_argument("--budget", type=int, default=0,
                    help="evaluations per ring (default 600; 60 with --quick)")
    cp.add_argument("--quick", action="store_true", help="a small budget: a ranking in minutes")
    cp.add_argument("--seed", type=int, default=0)
    cp.add_argument("--threads", type=int, default=None, help="threads (default: all cores)")
    cp.add_argument("--out", default=os.path.join(DEFAULT_OUT, "compare"),
                    help="output folder (default: %(default)s)")
    cp.add_argument("--json", action="store_true", help="machine-readable output")
    cp.set_defaults(func=cmd_compare)

    ex = sub.add_parser(
        "export",
        help="a manufacturable drawing of a ring (SVG or DXF), or its pitch curve (CSV)",
        description="The ring's pitch curve with the tooth seats one chain pitch apart along "
                    "it, the bolt-circle centre and the crank-arm direction marked, and the "
                    "numbers a maker needs (perimeter, ratio, orientation, r_min, r_max), in mm "
                    f"(at most {EXPORT_TEETH_MAX} teeth). A .csv FILE gets the pitch curve "
                    "alone, comma-separated x, y in mm, the file `chainopt compare --rings "
                    "FILE` and Chainring.from_file read.",
        epilog="examples:\n  chainopt export q3.dxf --library q-ring-ocp3\n"
               "  chainopt export rn90.svg --paper 90\n"
               "  chainopt export rn90.csv --paper 90   (then: chainopt compare --rings "
               "rn90.csv)\n"
               "  chainopt export mine.dxf --from-result chainopt_output/optimize/result.json",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    ex.add_argument("file", metavar="FILE", help="output file, .svg, .dxf or .csv")
    _ring_options(ex)
    ex.add_argument("--from-result", metavar="RESULT_JSON",
                    help="the optimal ring of a `chainopt optimize` result.json")
    ex.add_argument("--arm", choices=("free", "circular"), default="free")
    ex.add_argument("--json", action="store_true", help="machine-readable output")
    ex.set_defaults(func=cmd_export)

    o = sub.add_parser(
        "optimize", help="optimize excitations and the ring at one cadence",
        description="Optimize the excitation on the circular ring, then excitation and ring "
                    "shape from there (Rankin & Neptune 2008); write a report folder.",
        epilog="examples:\n  chainopt optimize --quick\n"
               "  chainopt optimize --cadence 120 --budget 3000 --method sa --seed 2\n"
               "  chainopt optimize --method pipeline:GN_CRS2_LM+LN_BOBYQA --budget 1000\n"
               "  chainopt optimize --checkpoint opt.ckpt            (killed? run it again with"
               " --resume)\n"
               "  chainopt optimize --checkpoint opt.ckpt --resume",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    o.add_argument("--cadence", type=float, default=90.0, help="rpm (default: %(default)s)")
    o.add_argument("--rider", help="an OpenSim .osim model of the gait2392 family")
    o.add_argument("--method", default=DEFAULT_METHOD,
                   help="converge (starts at full effort and perturbations of it, each "
                        "converged by gradient steps, with a certificate), sa (the paper's "
                        "annealing), pipeline[:GLOBAL+LOCAL], "
                        "multistart[:LD_...], or an NLopt algorithm name (default: "
                        "%(default)s)")
    o.add_argument("--budget", type=int, default=0,
                   help=f"evaluations per optimization (default 2000; {QUICK_BUDGET} with "
                        "--quick)")
    o.add_argument("--quick", action="store_true", help="a small budget: a report in minutes")
    o.add_argument("--seed", type=int, default=0)
    o.add_argument("--threads", type=int, default=None, help="threads (default: all cores)")
    o.add_argument("--out", default=os.path.join(DEFAULT_OUT, "optimize"),
                   help="report folder (default: %(default)s)")
    o.add_argument("--json", action="store_true", help="machine-readable output")
    o.add_argument("--checkpoint", metavar="PATH", default=None,
                   help="checkpoint file: the state of each of the three optimizations is saved "
                        "to it (atomically, at most every 30 s) and its result when it ends")
    o.add_argument("--resume", action="store_true",
                   help="continue from --checkpoint: finished optimizations are taken from it, "
                        "an interrupted one continues where it was saved (same result as an "
                        "uninterrupted run with the same options)")
    o.set_defaults(func=cmd_optimize)

    rp = sub.add_parser(
        "reproduce", help="the paper's study at 60, 90 and 120 rpm",
        description="Circular and free-ring optima at each cadence; Table 1 and Figs. 3-7 of "
                    "Rankin & Neptune (2008) in a report folder.",
        epilog="examples:\n  chainopt reproduce --quick\n"
               "  chainopt reproduce --out report            # the full study, one study per core\n"
               "  chainopt reproduce --out report --resume   # continue a stopped study\n"
               "  chainopt reproduce --budget 6000 --seeds 2 --method sa --out report",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    rp.add_argument("--cadences", type=float, nargs="+", default=[60.0, 90.0, 120.0])
    rp.add_argument("--rider", help="an OpenSim .osim model of the gait2392 family")
    rp.add_argument("--method", default=DEFAULT_METHOD,
                    help="optimizer (default: %(default)s: starts at full effort and "
                         "perturbations of it, each converged by gradient steps, with a "
                         "certificate)")
    rp.add_argument("--budget", type=int, default=0,
                    help=f"evaluations per optimization (default 3000; {QUICK_BUDGET} with "
                         "--quick)")
    rp.add_argument("--seeds", type=int, default=None,
                    help="seeds per cadence (default 1 for method converge, whose "
                         "optimizations run several starts each, else 3; 1 with --quick)")
    rp.add_argument("--no-sensitivity", action="store_true",
                    help="skip the time-constant sensitivity at 90 rpm")
    rp.add_argument("--resume", action="store_true",
                    help="reuse the optimizations already saved in OUT/checkpoints")
    rp.add_argument("--quick", action="store_true",
                    help=f"{QUICK_BUDGET} evaluations, one seed, no sensitivity: a report in "
                         "minutes")
    rp.add_argument("--seed", type=int, default=0)
    rp.add_argument("--workers", type=int, default=None,
                    help="studies run at once, one process each (default: one per core; 1: "
                         "one after the other in this process)")
    rp.add_argument("--threads", type=int, default=None)
    rp.add_argument("--out", default=os.path.join(DEFAULT_OUT, "reproduce"))
    rp.add_argument("--json", action="store_true")
    rp.set_defaults(func=cmd_reproduce)

    from .model_study import DEFAULT_ORDER, RINGS

    ms = sub.add_parser(
        "model-sensitivity", help="which modelling choices move the optimal ring",
        description="Re-optimize the circular ring, the ellipse and the free ring for one "
                    "modelling alternative at a time (seating, wraps, tendon, muscle settings, "
                    "passive moments, smoothing, time constants); a report with every run's "
                    "certificate, tornado charts and a conclusion.",
        epilog="examples:\n  chainopt model-sensitivity --out docs/model_sensitivity --resume\n"
               "  chainopt model-sensitivity --out docs/model_sensitivity --report-only\n"
               "  chainopt model-sensitivity --out docs/model_sensitivity --resume "
               "--anneal 10000 100000 --path\n"
               "  chainopt model-sensitivity --alternatives default wraps-off --rings ellipse\n"
               "alternatives: " + " ".join(DEFAULT_ORDER),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    ms.add_argument("--alternatives", nargs="+", choices=DEFAULT_ORDER, metavar="NAME",
                    help="alternatives to run (default: all, 'default' first)")
    ms.add_argument("--cadences", type=float, nargs="+", default=[90.0])
    ms.add_argument("--rings", nargs="+", choices=RINGS, default=list(RINGS))
    ms.add_argument("--rider", help="an OpenSim .osim model of the gait2392 family")
    ms.add_argument("--budget", type=int, default=3000, help="evaluations per optimization")
    ms.add_argument("--starts", type=int, default=0,
                    help="starts of each optimization before more are added until 3 agree "
                         "(default 3)")
    ms.add_argument("--workers", type=int, default=1,
                    help="optimizations run at once, one process each")
    ms.add_argument("--threads", type=int, default=1, help="threads per optimization")
    ms.add_argument("--resume", action="store_true",
                    help="reuse the runs already saved in OUT/checkpoints")
    ms.add_argument("--anneal", type=int, nargs="+", metavar="EVALS",
                    help="also run the paper's annealing (study.paper_anneal) with these "
                         "budgets at each cadence, saved beside the runs (the committed study: "
                         "--anneal 10000 100000)")
    ms.add_argument("--path", action="store_true",
                    help="also the optimal power along the path from the default rider's "
                         "converged ellipse to the paper's ring (model_study.ring_path), at "
                         "each cadence the paper reports")
    ms.add_argument("--report-only", action="store_true",
                    help="write the report from the runs saved in OUT/checkpoints, optimizing "
                         "nothing (a study still running or stopped)")
    ms.add_argument("--out", default=os.path.join(DEFAULT_OUT, "model_sensitivity"))
    ms.add_argument("--json", action="store_true")
    ms.set_defaults(func=cmd_model_sensitivity)
    return p


def main(argv=None) -> int:
    """Entry point of ``chainopt`` / ``python -m chainopt``; returns the exit status (see the
    module docstring): 0, 1 for a runtime error, 2 for a usage error, 130 when interrupted.
    Usage errors of the options themselves raise ``SystemExit(2)`` (argparse's, and
    :class:`UsageError` for the combinations it cannot check) after printing the message."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if not getattr(args, "command", None):
            parser.print_help()
            return EXIT_USAGE
        _check_options(args)
        _check_inputs(args)
        _check_outputs(args)
        return args.func(args)
    except UsageError as exc:
        print(f"chainopt: error: {exc.message}", file=sys.stderr)
        raise
    except KeyboardInterrupt:
        print("chainopt: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except _InputError as exc:
        _error(exc)
        return EXIT_USAGE
    except _OutputError as exc:
        _error(exc)
        return EXIT_RUNTIME
    except ChainoptError as exc:  # before ValueError: a ModelError is also a ValueError
        _error(exc)
        return EXIT_RUNTIME
    except (ValueError, TypeError, KeyError) as exc:
        _error(exc)
        return EXIT_USAGE
    except OSError as exc:  # a file written during the run (disk full, removed folder, ...)
        _error(exc)
        return EXIT_RUNTIME


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
