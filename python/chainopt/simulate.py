"""Forward-dynamic simulation of the rider on an isokinetic ergometer (Rankin & Neptune 2008,
sec. 2.2 and 2.4): ``simulate(rider, ring, excitation, cadence_rpm=90)``.

The legs are integrated in C (SUNDIALS CVODES, BDF) with the GIL released.  The crank motion is
prescribed by the chainring (eq. 3); the left crank is half a revolution behind the right and,
being the same rigid crank, turns at the speed the ring sets for the right crank's angle.  Each
leg's excitation pattern starts when its own crank passes top dead centre: for the left leg half
a cycle later on a centrally symmetric ring (every superellipse of eq. 2), at t(pi) otherwise
(e.g. an eccentric circle, where the two half-revolutions take unequal times).

Integration path.  By default (``cycles="steady"``, ``legs="auto"``) revolutions are integrated
until the mean crank power has settled (:data:`STEADY_CYCLES`) and the last one is analysed; on a
centrally symmetric ring with the left excitation half a cycle after the right (every superellipse
ring with the default excitation layout) only the right leg is integrated and the left leg's
series is the right one's shifted by half a cycle.  The paper's path -- four revolutions from the
initial state below, the fourth analysed, both legs integrated -- is ``cycles=4, legs="both"``.
The default is the faster of the two at the same accuracy: against the paper's path at rtol
1e-9 it differs by at most 2.8e-7 on the designs of ``tools/path_accuracy.py`` (docs/model.md,
"Integration"), far below the integration error of either path at the default rtol 1e-5.

Initial state (both legs): foot at the world angle ``rider.pedal_angle0_deg`` turning at
``rider.pedal_rate0``; activations equal to the excitations at t = 0; fiber lengths in static
equilibrium (zero fiber velocity) with the musculotendon lengths of that pose.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from . import _core
from . import _validate as V
from .chainring import RADIUS_MODES, Chainring, _angle_deg
from .errors import ChainoptError, ChainoptWarning, IntegrationError, ModelError  # noqa: F401
from .excitation import Excitation
from .rider import Rider


NS = _core.REC_WIDTH_SCALAR
NA = _core.REC_WIDTH_PER_ACT
#: the recorded channels, from the C core's one definition (co_model.h CO_REC_SCALARS and
#: CO_REC_PER_ACT): name -> (offset in a row, width); per-actuator offsets within an actuator's
#: block of NA values, which follow the NS scalars
_SC = {name: (off, w) for name, off, w, _doc in _core.REC_SCALARS}
_AC = {name: (off, w) for name, off, w, _doc in _core.REC_PER_ACT}


@dataclass(frozen=True)
class EnergyAccount:
    """Energy over the analysed cycle, per leg (right, left) [J].  The balance
    ``crank_work = musculotendon_work + passive_work - delta_mechanical_energy`` holds to the
    integration error (``residual``)."""

    crank_work: np.ndarray
    musculotendon_work: np.ndarray
    passive_work: np.ndarray
    delta_mechanical_energy: np.ndarray
    musculotendon_work_by_actuator: np.ndarray  # (2, nact)

    @classmethod
    def from_info(cls, info) -> "EnergyAccount":
        """The account of the info dict of ``_core.simulate`` / ``_core.simulate_grad``."""
        mtw = np.asarray(info["mt_work"])
        return cls(crank_work=np.array(info["crank_work"]),
                   musculotendon_work=mtw.sum(axis=1),
                   passive_work=np.array(info["passive_work"]),
                   delta_mechanical_energy=np.array(info["energy1"]) - np.array(info["energy0"]),
                   musculotendon_work_by_actuator=mtw)

    @property
    def residual(self) -> np.ndarray:
        """crank_work - (musculotendon_work + passive_work - delta_mechanical_energy) [J]."""
        return self.crank_work - (self.musculotendon_work + self.passive_work
                                  - self.delta_mechanical_energy)

    @property
    def relative_residual(self) -> float:
        """|residual| / |crank_work| for both legs together."""
        return float(abs(self.residual.sum()) / max(abs(self.crank_work.sum()), 1e-12))


@dataclass(frozen=True)
class SimResult:
    """Result of :func:`simulate`.  Time series are sampled ``samples_per_cycle`` times per
    revolution over all cycles; leg-resolved arrays have a leg axis (0 right, 1 left) and
    actuator arrays an actuator axis in ``actuator_names`` order.  SI units; angles in rad.

    Scalars: ``mean_crank_power`` [W] of the analysed (last) cycle, both legs;
    ``leg_mean_power`` (2,) [W]; ``period`` [s]; ``energy`` (:class:`EnergyAccount`);
    ``stats`` (CVODE counters per leg, wall time [s], and the C heap of the integration [bytes]:
    ``workspace_bytes`` per leg, CVODE's own count plus chainopt's allocations, and
    ``crank_table_bytes``; the legs integrate one after the other; ``drift_deg`` per leg, the
    change of the foot angle over the analysed revolution, 0 for a periodic motion: steady
    cycles settle only once it is within ``_core.SIMOPT_DEFAULTS["drift_tol"]``;
    ``contraction`` per leg, the settling transient's estimated factor per revolution at the
    analysed one, NaN where it could not be estimated).

    Series (n samples): ``time``, ``crank_angle`` (right crank, unwrapped), ``crank_velocity``,
    ``crank_acceleration``, ``crank_torque`` and ``crank_power`` (both legs),
    ``leg_crank_power`` (n, 2), ``pedal_force`` (n, 2, 2) foot on pedal in the world frame
    [N], ``joint_angles`` / ``joint_velocities`` (n, 2, 3) (hip flexion, knee angle, ankle angle;
    gait2392 signs), ``pedal_angle`` (n, 2) foot angle in the world, ``passive_moments`` and
    ``muscle_moments`` (n, 2, 3) [N m], ``leg_energy`` (n, 2) [J]; per actuator (n, 2, nact):
    ``excitation``, ``activation``, ``fiber_length`` (normalized by the optimal length),
    ``fiber_velocity`` (normalized by vmax; shortening < 0), ``tendon_force`` [N],
    ``musculotendon_length`` [m], ``musculotendon_power`` [W, delivered to the skeleton],
    ``moment_arms`` (n, 2, nact, 3) [m]; knee loads (n, 2): ``knee_compression`` and
    ``knee_shear`` (tibiofemoral contact force along / across the shank in the tibia frame,
    intersegmental force minus the pulls of the muscles crossing the knee; + compressive,
    + anterior on the tibia) [N], ``knee_intersegmental`` (n, 2, 2) [N, tibia frame].
    """

    time: np.ndarray
    crank_angle: np.ndarray
    crank_velocity: np.ndarray
    crank_acceleration: np.ndarray
    crank_torque: np.ndarray
    crank_power: np.ndarray
    leg_crank_power: np.ndarray
    pedal_force: np.ndarray
    joint_angles: np.ndarray
    joint_velocities: np.ndarray
    pedal_angle: np.ndarray
    passive_moments: np.ndarray
    muscle_moments: np.ndarray
    leg_energy: np.ndarray
    excitation: np.ndarray
    activation: np.ndarray
    fiber_length: np.ndarray
    fiber_velocity: np.ndarray
    tendon_force: np.ndarray
    musculotendon_length: np.ndarray
    musculotendon_power: np.ndarray
    moment_arms: np.ndarray
    knee_compression: np.ndarray
    knee_shear: np.ndarray
    knee_intersegmental: np.ndarray
    mean_crank_power: float
    leg_mean_power: np.ndarray
    period: float
    cadence_rpm: float
    cycles: int
    samples_per_cycle: int
    energy: EnergyAccount
    actuator_names: tuple
    actuator_groups: tuple
    stats: dict = field(default_factory=dict)
    ring: Chainring | None = None
    excitation_pattern: Excitation | None = None
    rider: Rider | None = field(default=None, repr=False, compare=False)

    @property
    def energy_residual(self) -> float:
        """Relative energy residual of the analysed cycle, |crank work - (musculotendon work +
        passive work - change of mechanical energy)| / |crank work|, both legs: zero for the
        model's equations, so a measure of the integration error.  Above
        :data:`ENERGY_RESIDUAL_MAX` :func:`simulate` warns."""
        return self.energy.relative_residual

    @property
    def accurate(self) -> bool:
        """True if :attr:`energy_residual` is at most :data:`ENERGY_RESIDUAL_MAX`."""
        return bool(self.energy_residual <= ENERGY_RESIDUAL_MAX)

    @property
    def joint_angles_deg(self) -> np.ndarray:
        """``joint_angles`` in degrees (n, 2, 3)."""
        return np.degrees(self.joint_angles)

    @property
    def crank_angle_deg(self) -> np.ndarray:
        """``crank_angle`` in degrees (unwrapped, 0 at top dead centre)."""
        return np.degrees(self.crank_angle)

    def cycle(self, k: int = -1) -> slice:
        """Sample slice of revolution k (default: the analysed, last one), both ends included."""
        k = k % self.cycles
        spc = self.samples_per_cycle
        return slice(k * spc, (k + 1) * spc + 1)

    def power_meter(self) -> dict:
        """Mean crank power of the analysed cycle as a crank-based power meter reports it.

        Meters that multiply the time-averaged crank torque by the mean cadence assume a
        constant crank speed within the revolution: P_meter = (1/T int tau dt) (2 pi / T),
        while the true power is (1/T) int tau omega dt; they differ by the covariance of torque
        and crank speed over the cycle, which a non-circular ring makes non-zero (it slows the
        crank where the torque is high).  A meter that averages torque over crank *angle*
        reads exactly: (1/2 pi) int tau d theta (2 pi / T) = W / T.  Returns (W, %): ``true_W``
        (the work integral, = ``mean_crank_power``), ``time_averaged_torque_W`` (the reading),
        ``reading_error_percent``, ``mean_torque_Nm``, and ``true_from_samples_W`` (the same
        trapezoidal rule applied to tau omega, to show the sampling error)."""
        c = self.cycle()
        t, tau, w = self.time[c], self.crank_torque[c], self.crank_velocity[c]
        T = t[-1] - t[0]
        trap = getattr(np, "trapezoid", None) or np.trapz
        tau_mean = float(trap(tau, t) / T)
        reading = float(tau_mean * 2.0 * math.pi / T)
        true = float(self.mean_crank_power)
        return {"true_W": true, "time_averaged_torque_W": reading,
                "reading_error_percent": float(100.0 * (reading / true - 1.0)) if true else math.nan,
                "mean_torque_Nm": tau_mean,
                "true_from_samples_W": float(trap(tau * w, t) / T)}

    def animate(self, path=None, **kw):
        """A stick-figure animation of the analysed cycle: pelvis, thigh, shank, foot, crank and
        ring, the muscle lines coloured by activation, and the crank-power trace; drawn with the
        rider's own forward kinematics (:meth:`Rider.leg_points`).  Writes ``path`` (.gif with
        pillow, .mp4 where ffmpeg is installed) if given; returns a
        :class:`chainopt.animate.RiderAnimation`, which shows itself inline in a notebook.
        Options: see :func:`chainopt.animate.animate`."""
        from .animate import animate

        return animate(self, path, **kw)

    def actuator(self, name: str) -> int:
        """Index of an actuator by name (e.g. 'VASLAT', 'GMAX')."""
        if name not in self.actuator_names:
            raise ValueError(f"actuator must be one of {', '.join(self.actuator_names)}, "
                             f"got {name!r}")
        return self.actuator_names.index(name)


LINEAR_SOLVERS = {"arrow": 0, "dense": 1}

#: the C core's simulation defaults (CO_SIMOPT_LIST, csrc/include/chainopt/co_model.h), the one
#: set every simulating function reads: tolerances, the steady-cycle settings, one leg
SIMOPT_DEFAULTS = dict(_core.SIMOPT_DEFAULTS)
#: CVODE rtol = atol of simulate, the optimizers' evaluations and studies (the C default)
DEFAULT_RTOL = SIMOPT_DEFAULTS["rtol"]
#: ``cycles="steady"``: (fewest, most revolutions, tolerance): revolutions are integrated until
#: the mean power of the last is estimated to be within ``tolerance`` of the periodic value, and
#: the last is analysed (the C defaults cycles_min, cycles_max, cycle_tol).  The estimate is the
#: change from the revolution before, |P_k - P_(k-1)|, shrunk by the transient's measured
#: contraction per revolution rho (from the third revolution, rho <= 0.1: by max(rho / (1 - rho),
#: 0.1)); docs/model.md "Integration".  Measured (``tools/path_accuracy.py``): at rtol 1e-5 the
#: circle settles after 3 revolutions at 60, 90 and 120 rpm, within the integration error of the
#: paper's 4 revolutions; a tolerance of 2e-5 is below the revolution-to-revolution scatter of
#: the integration at rtol 1e-5 and runs to the cap more often.
STEADY_CYCLES = (SIMOPT_DEFAULTS["cycles_min"], SIMOPT_DEFAULTS["cycles_max"],
                 SIMOPT_DEFAULTS["cycle_tol"])
#: the default ``cycles``: "steady" (the C default cycles = 0), or the C default count
DEFAULT_CYCLES = "steady" if SIMOPT_DEFAULTS["cycles"] == 0 else SIMOPT_DEFAULTS["cycles"]
#: ``legs``: "both" integrates both legs; "auto" integrates the right leg only where the left
#: leg's motion is the right one's half a cycle later (a superellipse ring, centrally symmetric,
#: with the left excitation half a cycle after the right) and takes the left leg from it; both
#: otherwise.  One leg takes half the time; the left leg's analysed cycle then equals the right
#: one's, where integrating it gives a value within 1.3e-6 (recorded series, rtol 1e-8, 4 cycles).
LEGS = ("both", "auto")
#: the default ``legs`` (the C default one_leg)
DEFAULT_LEGS = "auto" if SIMOPT_DEFAULTS["one_leg"] else "both"

#: largest CVODE rtol and atol the API accepts (simulate, gradient, optimize, studies).  Measured
#: (``tools/accuracy_scan.py`` and the six cases of ``bench/bench_tolerance.py``: circular and
#: Rankin & Neptune rings at 60/90/120 rpm against rtol 1e-9): at rtol = atol = 1e-4 the mean
#: power is within 1.1e-3 and the energy residual below 7.4e-4 of the crank work; at 3e-4 the
#: power is off by up to 1.4e-2 (residual 2.5e-2), at 1e-3 by up to 2.1e-1, and atol = 1e-2 gave
#: 563.6 W for the 433.7 W of the default design.
RTOL_MAX = 1e-4
ATOL_MAX = 1e-4
#: a simulation whose relative energy residual (:attr:`SimResult.energy_residual`) exceeds this
#: warns (:class:`ChainoptWarning`); the optimizers score such a point as failed.  The balance
#: holds for the model's equations, so the residual measures integration error.  It is a
#: necessary check, not a sufficient one (``tools/accuracy_scan.py``, 600 random designs of the
#: free-ring box at 60/90/120 rpm, 198 of them feasible, rtol 1e-5 against 1e-8): above 1e-3 it
#: flags 18 designs, 12 of them with a power error above 1e-3, while 24 designs with such errors
#: (up to 0.21) have residuals below it; at 1e-4 it would flag 114 of the 198.  At rtol 1e-8
#: the residual stays below 8.4e-5 on all of them.
ENERGY_RESIDUAL_MAX = 1e-3


def check_tolerances(rtol, atol, *, rtol_name="rtol", atol_name="atol") -> tuple[float, float]:
    """(rtol, atol) as floats in (0, RTOL_MAX] and (0, ATOL_MAX], or ValueError/TypeError
    naming the argument, its value and the documented maximum."""
    rtol = V.real(rtol_name, rtol, lo=0, lo_open=True)
    atol = V.real(atol_name, atol, lo=0, lo_open=True)
    for name, v, hi, const in ((rtol_name, rtol, RTOL_MAX, "RTOL_MAX"),
                               (atol_name, atol, ATOL_MAX, "ATOL_MAX")):
        if v > hi:
            raise ValueError(f"{name} must be <= {hi:g} (chainopt.{const}: the largest tolerance "
                             f"that keeps the mean crank power within about 1e-3 and the energy "
                             f"residual small), got {v!r}")
        if v < 1e-13:
            raise ValueError(f"{name} must be >= 1e-13 (below that CVODE cannot meet it in "
                             f"double precision), got {v!r}")
    return rtol, atol


def simulate(rider: Rider, ring: Chainring, excitation: Excitation | None = None,
             cadence_rpm: float = 90.0, cycles: int | str = DEFAULT_CYCLES, *,
             mode: str = "chainline",
             rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_RTOL,
             samples_per_cycle: int = 100,
             max_steps: int = 200000, linear_solver: str = "arrow", nodes: int = 512,
             run_angle_deg: float = 0.0, record: bool = True, legs: str = DEFAULT_LEGS,
             steady=None, drift_tol: float | None = None,
             drift_max: float | None = None, start_retries: int | None = None) -> SimResult:
    """Simulate crank revolutions of both legs until the power has settled (or ``cycles`` of
    them) and analyse the last one.

    ``rider``: :class:`Rider`; ``ring``: :class:`Chainring` of either kind; ``excitation``:
    :class:`Excitation` (default pattern if None); ``cadence_rpm`` mean cadence; ``cycles``:
    ``"steady"`` (default): until the mean power has settled (``steady`` = (fewest, most,
    tolerance), :data:`STEADY_CYCLES` if None; the count that ran is ``SimResult.cycles``,
    ``stats["steady"]`` whether it settled), or a number of revolutions (the paper's path: 4);
    ``legs``: ``"auto"`` (default: one leg where the symmetry holds and, in steady mode, the
    power settled, :data:`LEGS`; ``stats["legs_integrated"]`` says which) or ``"both"``.  With
    the defaults a simulation runs at most the paper's 4 revolutions (the first of them at 10x
    looser tolerances, a spin-up toward the periodic motion), and where the power has not
    settled by then both legs are integrated over the 4 without the spin-up, which is the
    paper's path; that path itself is
    ``cycles=4, legs="both"``; ``mode``
    effective-radius definition ('chainline' or 'paper'); ``rtol``, ``atol`` CVODE tolerances
    (atol on angles [rad], activations and normalized fiber lengths; x10 on rates, x1000 on work
    integrals [J]), each at most :data:`RTOL_MAX` / :data:`ATOL_MAX` = 1e-4; ``linear_solver``
    'arrow' (structured, default) or 'dense' (SUNDIALS dense with difference-quotient Jacobian,
    a reference); ``record=False`` skips the time series; ``drift_tol`` [rad]: steady
    cycles also need the foot angle back within it after a revolution (default
    ``_core.SIMOPT_DEFAULTS["drift_tol"]``, 2e-4); ``drift_max`` [rad]: raise IntegrationError
    ("not periodic") where the foot angle changes by more over the analysed revolution (default:
    no limit; optimizers use :data:`chainopt.objective.DRIFT_MAX`); ``start_retries``: where a
    leg's integration fails within its first revolution (the start transient), start it again
    from the initial foot angle -10, +10, -20, +20 deg off (rider's ``pedal_angle0_deg``, up to
    this many of them, in that order) and keep the first run that succeeds and, in steady mode,
    settles (where none settles, the first that ran through, ``stats["steady"]`` False; default
    ``_core.SIMOPT_DEFAULTS["start_retries"]``, 4; 0: never);
    ``stats["start_offset_deg"]`` says where each leg started.

    Raises :class:`IntegrationError` if CVODE fails (with time and crank angle),
    :class:`ModelError` for what the model cannot do (e.g. a seating the leg cannot reach) and
    ValueError/TypeError for bad arguments.  Warns (:class:`ChainoptWarning`) when the energy
    residual of the analysed cycle (:attr:`SimResult.energy_residual`) exceeds
    :data:`ENERGY_RESIDUAL_MAX`, when the muscles reached model limits, or, with ``steady``
    given, when the power did not settle.
    """
    if not isinstance(rider, Rider):
        raise TypeError(f"rider must be a chainopt.Rider, got {type(rider).__name__}")
    if not isinstance(ring, Chainring):
        raise TypeError(f"ring must be a chainopt.Chainring, got {type(ring).__name__}")
    if excitation is None:
        excitation = Excitation.default()
    if not isinstance(excitation, Excitation):
        raise TypeError(f"excitation must be a chainopt.Excitation, got "
                        f"{type(excitation).__name__}")
    cadence_rpm = V.real("cadence_rpm", cadence_rpm, lo=0, lo_open=True, hi=400.0)
    if isinstance(cycles, str):
        V.choice("cycles", cycles, ("steady",))
        cmin, cmax, ctol = STEADY_CYCLES if steady is None else steady
        cmin = V.integer("steady[0] (fewest cycles)", cmin, lo=2, hi=1000)
        cmax = V.integer("steady[1] (most cycles)", cmax, lo=cmin, hi=1000)
        ctol = V.real("steady[2] (tolerance)", ctol, lo=0, lo_open=True, hi=1, hi_open=True)
        ccode, steady_arg = 0, (cmin, cmax, ctol)
    else:
        ccode = cycles = V.integer("cycles", cycles, lo=1, hi=1000)
        steady_arg = None
    V.choice("legs", legs, LEGS)
    mode = ring.check_mode(V.choice("mode", mode, RADIUS_MODES))
    rtol, atol = check_tolerances(rtol, atol)
    samples_per_cycle = V.integer("samples_per_cycle", samples_per_cycle, lo=1, hi=100000)
    max_steps = V.integer("max_steps", max_steps, lo=10)
    V.choice("linear_solver", linear_solver, tuple(LINEAR_SOLVERS))
    nodes = V.integer("nodes", nodes, lo=16, hi=8192)
    run = math.radians(_angle_deg("run_angle_deg", run_angle_deg))  # periodic, exactly reduced
    V.boolean("record", record)
    given = {}  # options passed only when given (else the C defaults)
    if drift_tol is not None:
        given["drift_tol"] = V.real("drift_tol", drift_tol, lo=0)
    if drift_max is not None:
        given["drift_max"] = V.real("drift_max", drift_max, lo=0)
    if start_retries is not None:
        given["start_retries"] = V.integer("start_retries", start_retries, lo=0, hi=4)
    spc = samples_per_cycle if record else 0
    t0 = time.perf_counter()
    try:
        info, rec = _core.simulate(rider.core, ring.params, excitation.vector, cadence_rpm,
                                   cycles=ccode, steady=steady_arg,
                                   one_leg=int(legs == "auto"), mode=mode, run_angle=run,
                                   nodes=nodes,
                                   rtol=rtol, atol=atol, max_steps=max_steps,
                                   samples_per_cycle=spc,
                                   linsolver=LINEAR_SOLVERS[linear_solver], **given)
    except ChainoptError as exc:  # raised by the C core: drop the C frame from the traceback
        raise exc.with_traceback(None) from None
    wall = time.perf_counter() - t0
    nwarn = info["warn_pennation"] + info["warn_lm"]
    if nwarn:
        warnings.warn(f"simulation reached model limits at {info['warn_pennation']} recorded "
                      f"samples (pennation angle at its maximum) and {info['warn_lm']} (fiber "
                      f"length below 0.2 optimal lengths)", ChainoptWarning, stacklevel=2)
    energy = EnergyAccount.from_info(info)
    if energy.relative_residual > ENERGY_RESIDUAL_MAX:
        warnings.warn(f"the energy balance of the analysed cycle closes only to "
                      f"{energy.relative_residual:.2e} of the crank work (more than "
                      f"ENERGY_RESIDUAL_MAX = {ENERGY_RESIDUAL_MAX:g}): the integration is not "
                      f"accurate here, and the mean crank power {sum(info['mean_power']):.2f} W "
                      f"may be off by more than 0.1 %; simulate with a tighter rtol/atol "
                      f"(now {rtol:g}/{atol:g})", ChainoptWarning, stacklevel=2)
    stats = {k: info[k] for k in ("nsteps", "nrhs", "njac", "nsetups", "nerrfails", "nniters",
                                  "nncfails", "nrhs_jac", "workspace_bytes",
                                  "crank_table_bytes")}
    stats["wall_time"] = wall
    stats["cycles"] = tuple(info["cycles"])
    stats["steady"] = tuple(bool(v) for v in info["steady"])
    stats["legs_integrated"] = info["legs_integrated"]
    # the foot angle's change over the analysed revolution (0 for a periodic motion)
    stats["drift_deg"] = tuple(math.degrees(v) for v in info["drift"])
    stats["contraction"] = tuple(info["contraction"])
    # the initial foot angle's offset from the rider's of the run kept (start_retries)
    stats["start_offset_deg"] = tuple(math.degrees(v) for v in info["start_offset"])
    if ccode == 0 and steady is not None and not all(stats["steady"]):
        legs_off = " and ".join(n for n, ok in zip(("right", "left"), stats["steady"]) if not ok)
        warnings.warn(f"the {legs_off} leg's motion had not settled (mean crank power to "
                      f"{steady_arg[2]:g}, foot angle to "
                      f"{math.degrees(given.get('drift_tol', SIMOPT_DEFAULTS['drift_tol'])):.2g}"
                      f" deg a revolution; "
                      f"it changed by {max(map(abs, stats['drift_deg'])):.2g} deg over the "
                      f"last) after {stats['cycles'][0]} revolutions (cycles="
                      f"'steady'; the left leg runs as many as the right; at most "
                      f"{steady_arg[1]}); the last is analysed", ChainoptWarning, stacklevel=2)
    cycles = int(info["cycles"][0])
    na = rider.core.nact
    T = info["period"]
    if rec is None:
        rec = np.zeros((2, 0, NS + NA * na))
    else:
        rec = rec[:, :cycles * spc + 1]  # the rows of the revolutions that ran
    n = rec.shape[1]
    tt = np.arange(n) * T / max(spc, 1)
    tl = lambda a: np.moveaxis(a, 0, 1)  # (2, n, ...) -> (n, 2, ...)  # noqa: E731

    def s(name):
        """Scalar channel `name` of both legs: (n, 2), or (n, 2, width)."""
        k, w = _SC[name]
        if n == 0:  # record=False: empty series, built directly
            return np.empty((0, 2) if w == 1 else (0, 2, w))
        return tl(rec[:, :, k] if w == 1 else rec[:, :, k:k + w])

    def act(name):
        """Per-actuator channel `name`: (n, 2, nact), or (n, 2, nact, width)."""
        k, w = _AC[name]
        if n == 0:
            return np.empty((0, 2, na) if w == 1 else (0, 2, na, w))
        idx = NS + NA * np.arange(na)[:, None] + k + np.arange(w)[None, :]
        a = rec[:, :, idx]  # (2, n, na, w)
        return tl(a[..., 0] if w == 1 else a)

    leg_p = s("power")
    omega = rec[0, :, _SC["omega"][0]]
    return SimResult(
        time=tt, crank_angle=rec[0, :, _SC["theta"][0]].copy(), crank_velocity=omega.copy(),
        crank_acceleration=rec[0, :, _SC["alpha"][0]].copy(),
        crank_torque=leg_p.sum(axis=1) / np.where(omega > 0, omega, np.nan),
        crank_power=leg_p.sum(axis=1), leg_crank_power=leg_p,
        pedal_force=s("pedal_force"), joint_angles=s("q"), joint_velocities=s("qd"),
        pedal_angle=s("beta") + math.radians(rider.pelvis_tilt_deg),
        passive_moments=s("passive"), muscle_moments=s("mus"), leg_energy=s("energy"),
        excitation=act("u"), activation=act("a"), fiber_length=act("lm"),
        fiber_velocity=act("vm"), tendon_force=act("ft"), musculotendon_length=act("lmt"),
        musculotendon_power=act("pmt"), moment_arms=act("arm"),
        knee_compression=s("knee_comp"), knee_shear=s("knee_shear"),
        knee_intersegmental=s("knee_is"),
        mean_crank_power=float(sum(info["mean_power"])),
        leg_mean_power=np.array(info["mean_power"]), period=T, cadence_rpm=cadence_rpm,
        cycles=cycles, samples_per_cycle=max(spc, 1), energy=energy,
        actuator_names=rider.actuator_names, actuator_groups=rider.actuator_groups,
        stats=stats, ring=ring, excitation_pattern=excitation, rider=rider)
