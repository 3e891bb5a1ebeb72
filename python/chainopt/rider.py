"""The musculoskeletal rider: a planar, bipedal model of the Delp et al. (1990) lower limb as
ported to OpenSim's gait2392, seated on an isokinetic ergometer.

Per leg: thigh (femur), shank (tibia; the knee is gait2392's CustomJoint whose tibia translations
are splines of the knee angle, Yamaguchi & Zajac 1989), foot (talus + calcaneus + toes, subtalar
and MTP joints fixed at 0), all joint axes sagittal (the ankle's oblique gait2392 axis is
replaced by the tibia z axis, as in OpenSim's gait10dof18musc: a foot clipped to a pedal whose
spindle is perpendicular to the sagittal plane cannot follow an oblique axis).  The pelvis is
fixed; the foot is fixed to the pedal and rotates with it about the spindle.

15 musculotendon actuators per leg in the paper's 10 groups (Rankin & Neptune 2008, Fig. 1):

=========  =====================  ===================================================
group      actuator               gait2392 muscles (lumped)
=========  =====================  ===================================================
SAR        SAR                    sar_r
PSOAS      ILIACUS, PSOAS         iliacus_r; psoas_r
RF         RF                     rect_fem_r
VAS        VASMED, VASINT, VASLAT vas_med_r; vas_int_r; vas_lat_r
TA         TA                     tib_ant_r
SOL        SOL                    soleus_r
GAS        GAS                    med_gas_r + lat_gas_r
BFsh       BFSH                   bifemsh_r
HAMS       MEDHAMS, BFLH          semimem_r + semiten_r; bifemlh_r
GMAX       GMAX, ADDMAG           glut_max1_r + glut_max2_r + glut_max3_r; add_mag1_r + 2 + 3
=========  =====================  ===================================================

Lumping rule (chainopt's choice; nobody prescribes one): a lumped actuator's maximum isometric
force is the sum of its members'; with weights w_i = F0_i / sum F0, its optimal fiber length,
tendon slack length and pennation angle are the w-weighted means, and its musculotendon length
is the w-weighted mean of the member path lengths -- so its moment arms are the w-weighted means
of the members' and sum(F0) times them equals the members' summed moment capacity.

Model data credit: Delp SL et al. (1990) IEEE Trans Biomed Eng 37:757-767, OpenSim gait2392
(opensim-org/opensim-models), Creative Commons Attribution 3.0.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
from dataclasses import dataclass, field

import numpy as np

from . import _core
from . import _validate as V

DATA_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data")
DEFAULT_MODEL_FILE = os.path.join(DATA_DIR, "gait2392_rider.json")
DEFAULT_WRAP_FILE = os.path.join(DATA_DIR, "pedaling_wraps.json")
#: iliacus and psoas cylinders fitted to Rajagopal 2016's hip flexion moment arms over 20-120 deg
#: (the gluteal ones as the default's), tools/design_hip_wraps.py --fit rajagopal
RAJAGOPAL_WRAP_FILE = os.path.join(DATA_DIR, "pedaling_wraps_rajagopal.json")
#: OpenSim's gait2392 model (Delp et al. 1990 lower limb; CC BY 3.0, credits in the file's
#: <credits> element and data/README.md), the source of DEFAULT_MODEL_FILE: a starting point for
#: your own rider (edit or scale it, then ``Rider.from_osim(path)``)
GAIT2392_OSIM = os.path.join(DATA_DIR, "gait2392_simbody.osim")

#: Muscle groups in the paper's order (Fig. 1); the excitation parameters follow it.
GROUPS = ("SAR", "PSOAS", "RF", "VAS", "TA", "SOL", "GAS", "BFsh", "HAMS", "GMAX")

#: (actuator, group, gait2392 member muscles) -- see the module docstring.
ACTUATORS = (
    ("SAR", "SAR", ("sar_r",)),
    ("ILIACUS", "PSOAS", ("iliacus_r",)),
    ("PSOAS", "PSOAS", ("psoas_r",)),
    ("RF", "RF", ("rect_fem_r",)),
    ("VASMED", "VAS", ("vas_med_r",)),
    ("VASINT", "VAS", ("vas_int_r",)),
    ("VASLAT", "VAS", ("vas_lat_r",)),
    ("TA", "TA", ("tib_ant_r",)),
    ("SOL", "SOL", ("soleus_r",)),
    ("GAS", "GAS", ("med_gas_r", "lat_gas_r")),
    ("BFSH", "BFsh", ("bifemsh_r",)),
    ("MEDHAMS", "HAMS", ("semimem_r", "semiten_r")),
    ("BFLH", "HAMS", ("bifemlh_r",)),
    ("GMAX", "GMAX", ("glut_max1_r", "glut_max2_r", "glut_max3_r")),
    ("ADDMAG", "GMAX", ("add_mag1_r", "add_mag2_r", "add_mag3_r")),
)

#: Passive joint-moment models (notes: literature sec. 1).
PASSIVE_MODELS = {"none": 0, "anderson": 1, "riener_edrich": 2, "davy_audu": 3}
#: force-velocity curves (the C core's enum co_fv_curve, csrc/core/co_muscle.c):
#: ``"degroote"`` De Groote et al. 2016 (default, smooth), ``"hill"`` SIMM's default curve (Delp
#: 1990: Hill's hyperbola, eccentric asymptote 1.8), ``"schutte"`` SIMM's 2-state model
#: (Schutte 1993: eccentric asymptote 1.4), ``"thelen"`` Thelen 2003 (gait2392's own muscle
#: class: Af 0.25, Flen 1.8, vmax scaled by 0.25 + 0.75 a); notes/literature secs. 3.1-3.3
FV_CURVES = {"degroote": 0, "hill": 1, "schutte": 2, "thelen": 3}
#: activation dynamics (the C core's enum co_activation_form; notes/literature sec. 2.1):
#: ``"raasch"`` Raasch et al. 1997 as Dynamics Pipeline's derivs.c codes it for its muscle
#: models 1-3 (default), ``"schutte"`` its models 4-5 (deactivation (u - a)/tau_deact),
#: ``"degroote"`` De Groote et al. 2016 (tanh blend, time constants scaled by 0.5 + 1.5 a)
ACTIVATION_FORMS = {"raasch": 0, "schutte": 1, "degroote": 2}
#: slack lengths of the wrapped muscles: ``"file"`` the model file's optimal fiber and tendon
#: slack lengths (default); ``"scaled"`` both scaled by the ratio of the actuator's wrapped to
#: its unwrapped (file) path length at the standing pose (all coordinates 0), as OpenSim's
#: scale tool keeps them in proportion to the path length (at that pose the wrapped iliacus is
#: 1.98 mm and psoas 0.69 mm shorter, the gluteal wraps not yet engaged)
WRAP_SLACK = ("file", "scaled")

_BODY = {"pelvis": 0, "femur": 1, "tibia": 2, "calcn": 3}
_KIND = {"fixed": 0, "conditional": 1, "moving": 2}
_COORD = {"hip_flexion_r": 0, "knee_angle_r": 1, "ankle_angle_r": 2}


def _periodic_deg(angle: float) -> float:
    """The angle [deg] equivalent to ``angle`` in (-180, 180], computed exactly: math.fmod is
    exact, and so is the one subtraction or addition of 360 (Sterbenz: the operands are within a
    factor 2 of each other)."""
    r = math.fmod(angle, 360.0)
    if r > 180.0:
        r -= 360.0
    elif r <= -180.0:
        r += 360.0
    return r + 0.0  # -0.0 -> 0.0


def _load_json(path):
    with open(path) as fh:
        return json.load(fh)


@functools.lru_cache(maxsize=4)
def _default_model_dict():
    return _load_json(DEFAULT_MODEL_FILE)


def _default_wraps():
    if not os.path.exists(DEFAULT_WRAP_FILE):
        return {}
    return _load_json(DEFAULT_WRAP_FILE).get("wraps", {})


#: Bodies and joints of the model dict a Rider needs (what chainopt.osim.read_osim returns).
_MODEL_BODIES = ("femur", "tibia", "talus", "calcn", "toes")
_MODEL_JOINTS = {"hip": ("location_in_parent",), "knee": ("translations", "range"),
                 "ankle": ("location_in_parent",), "subtalar": ("location_in_parent",),
                 "mtp": ("location_in_parent",)}
_MUSCLE_KEYS = ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
                "pennation_angle_at_optimal", "path")
#: Fields of a wrap entry (``Rider.wraps[muscle]``): required, optional and descriptive ones.
WRAP_FIELDS = {"center": "required", "radius": "required", "side": "required",
               "removed_points": "optional", "segment": "descriptive",
               "rationale": "descriptive"}


def _member_muscles() -> tuple:
    return tuple(dict.fromkeys(m for _, _, members in ACTUATORS for m in members))


def _check_model(model) -> None:
    """The structure of a rider model dict: ModelError naming what is missing or malformed."""
    from .errors import ModelError

    def need(where, d, keys, what):
        if not isinstance(d, dict):
            raise ModelError(f"rider model: {where} must be a dict, got {type(d).__name__}")
        missing = [k for k in keys if k not in d]
        if missing:
            raise ModelError(f"rider model: {where} has no {what} {', '.join(map(repr, missing))} "
                             f"(expected a dict from chainopt.osim.read_osim)")

    need("the model", model, ("muscles", "joints", "bodies"), "entry")
    need("model['bodies']", model["bodies"], _MODEL_BODIES, "body")
    for b in _MODEL_BODIES:
        need(f"model['bodies'][{b!r}]", model["bodies"][b], ("mass", "com", "inertia"), "field")
    need("model['joints']", model["joints"], tuple(_MODEL_JOINTS), "joint")
    for jn, keys in _MODEL_JOINTS.items():
        need(f"model['joints'][{jn!r}]", model["joints"][jn], keys, "field")
    tr = model["joints"]["knee"]["translations"]
    if not isinstance(tr, (list, tuple)) or len(tr) < 2 or not all(
            isinstance(t, dict) and isinstance(t.get("function"), dict) for t in tr[:2]):
        raise ModelError("rider model: model['joints']['knee']['translations'] must list the "
                         "knee's x and y translations, each with a 'function'")
    need("model['muscles']", model["muscles"], _member_muscles(), "muscle")
    for m in _member_muscles():
        need(f"model['muscles'][{m!r}]", model["muscles"][m], _MUSCLE_KEYS, "field")
        path = model["muscles"][m]["path"]
        if not isinstance(path, list) or len(path) < 2 or not all(
                isinstance(p, dict) and "name" in p and "body" in p and "kind" in p
                for p in path):
            raise ModelError(f"rider model: model['muscles'][{m!r}]['path'] must be a list of "
                             "at least 2 path points, each a dict with 'name', 'body' and "
                             "'kind'")


def _check_wraps(wraps, model) -> None:
    """Every wrap entry: a known muscle (a member of :data:`ACTUATORS` in the model), a dict of
    the fields of :data:`WRAP_FIELDS` with usable values; TypeError/ValueError naming it."""
    members = _member_muscles()
    for m, w in wraps.items():
        where = f"wraps[{m!r}]"
        if m not in members:
            raise ValueError(f"{where}: no such muscle; wraps apply to the model's muscles "
                             f"{', '.join(members)}")
        if not isinstance(w, dict):
            raise TypeError(f"{where} must be a dict with 'center' (x, y) [m], 'radius' [m] and "
                            f"'side' (+1 or -1), got {w!r} ({type(w).__name__})")
        unknown = [k for k in w if k not in WRAP_FIELDS]
        if unknown:
            raise ValueError(f"{where}: unknown field(s) {', '.join(map(repr, unknown))}; "
                             f"fields: {', '.join(WRAP_FIELDS)}")
        missing = [k for k, kind in WRAP_FIELDS.items() if kind == "required" and k not in w]
        if missing:
            raise ValueError(f"{where}: missing field(s) {', '.join(map(repr, missing))}")
        c = V.real_array(f"{where}['center']", w["center"])
        if c.shape != (2,):
            raise ValueError(f"{where}['center'] must be (x, y) [m], got {w['center']!r}")
        V.real(f"{where}['radius']", w["radius"], lo=0, lo_open=True, hi=0.5)
        side = V.real(f"{where}['side']", w["side"])
        if side not in (-1.0, 1.0):
            raise ValueError(f"{where}['side'] must be +1 or -1, got {w['side']!r}")
        rp = w.get("removed_points", ())
        if isinstance(rp, (str, bytes)) or not isinstance(rp, (list, tuple)) or not all(
                isinstance(p, str) for p in rp):
            raise TypeError(f"{where}['removed_points'] must be a list of path point names, "
                            f"got {rp!r}")
        names = {p["name"] for p in model["muscles"][m]["path"]}
        bad = [p for p in rp if p not in names]
        if bad:
            raise ValueError(f"{where}['removed_points']: {', '.join(map(repr, bad))} is not a "
                             f"path point of {m} ({', '.join(sorted(names))})")


@dataclass(frozen=True)
class Rider:
    """The rider model: geometry and muscles from a gait2392-family model plus the seating and
    the muscle-model constants.  Immutable; ``with_(...)`` returns a changed copy.

    Seating (not given by the paper): ``hip_x``, ``hip_y`` hip centre relative to the crank
    centre in the drive-side world frame (x forward, y up) [m]; default 0.76 m from the crank
    centre on a 72 deg seat-tube line (bike-fit practice: 72-75 deg; the distance gives a knee
    flexion of about 30-35 deg at bottom dead centre, the bike-fit norm of 32-42 deg, notes
    literature sec. 2.4); ``pelvis_tilt_deg`` pelvis rotation about the sagittal axis, OpenSim
    sign (negative = anterior tilt, leaning forward; default -20 deg as in OpenSim Moco's
    bicycle example); ``spindle_x``,
    ``spindle_y`` pedal spindle in the calcaneus frame [m] (default under the first metatarsal
    head: gait2392's MTP joint location, 3.5 cm below it for sole, cleat and pedal).

    Muscle model: ``tau_act``, ``tau_deact`` [s] (paper: 10 and 20 ms); ``activation`` the
    activation dynamics, one of ``ACTIVATION_FORMS``; ``tendon_strain`` at F0
    (0.033, gait2392 FmaxTendonStrain = Zajac's generic tendon); ``rigid_tendon`` True for
    inextensible tendons (Zajac 1989's rigid-tendon limit: the fiber follows the path, its
    length and velocity from the musculotendon length and speed; ``tendon_strain`` is then
    unused); ``fiber_damping`` (normalized,
    makes the fiber velocity well defined at zero activation); ``vmax`` [optimal fiber lengths /
    s] (10, Zajac 1989 and the paper's Fig. 7); ``fv_curve`` the force-velocity curve, one of
    ``FV_CURVES``; ``fv_eccentric_max`` the eccentric plateau of a rational curve (``"hill"``,
    ``"schutte"``, ``"thelen"``; f_V as the lengthening velocity grows), None for the curve's
    own (1.8, 1.4, 1.8), else in (1, 3]: the eccentric branch's slope at zero velocity is kept,
    so only the plateau moves.  Passive joint moments: ``passive`` one of
    ``PASSIVE_MODELS``; ``joint_damping`` [N m s / rad].  ``conditional_blend_deg``: half-width
    of the smoothed switch of gait2392's conditional path points (0 = the exact switch).
    ``wrap_slack``: the wrapped muscles' slack lengths, one of ``WRAP_SLACK``.
    Initial state: the foot at ``pedal_angle0_deg`` in the world (default 20 deg toe down)
    turning at ``pedal_rate0`` [rad/s].  ``pedal_angle0_deg`` is a direction: any value in
    [-360, 360] is accepted and stored as its equivalent in (-180, 180] (340 becomes -20,
    exactly), the range the model's initial pose is solved in.

    Model and wraps: ``model`` the dict :func:`chainopt.osim.read_osim` returns (its bodies,
    joints and the 21 member muscles of :data:`ACTUATORS` are checked on construction, a
    :class:`~chainopt.errors.ModelError` naming what is missing); ``wraps`` maps a member
    muscle to its sagittal wrap cylinder, a dict with ``center`` (x, y) [m], ``radius`` [m],
    ``side`` (+1 or -1) and optionally ``removed_points`` (names of that muscle's path points
    the cylinder replaces), see :data:`WRAP_FIELDS`.  ``wraps`` **replaces** the default set
    (``data/pedaling_wraps.json``, 5 hip-flexor and gluteal muscles) as a whole: a muscle not
    in it is a straight-segment path; ``wraps={}`` removes every wrap.  To change one wrap, edit
    a copy: ``w = dict(Rider.default().wraps); w["psoas_r"] = {...}; Rider.default(wraps=w)``.
    An unknown muscle or field is rejected (ValueError), a wrap that is not a dict too
    (TypeError).

    Every field is checked on construction and by ``with_`` (TypeError or ValueError naming
    the field, its value and the allowed range; seating within 2 m of the crank, the spindle
    within 0.5 m of the calcaneus origin).
    """

    model: dict = field(repr=False)
    wraps: dict = field(default_factory=dict, repr=False)
    hip_x: float = -0.2349
    hip_y: float = 0.7228
    pelvis_tilt_deg: float = -20.0
    crank_length: float = 0.175
    spindle_x: float = 0.1788
    spindle_y: float = -0.035
    tau_act: float = 0.010
    tau_deact: float = 0.020
    activation: str = "raasch"
    tendon_strain: float = 0.033
    rigid_tendon: bool = False
    fiber_damping: float = 0.01
    vmax: float = 10.0
    fv_curve: str = "degroote"
    fv_eccentric_max: float | None = None
    passive: str = "anderson"
    joint_damping: float = 0.1
    conditional_blend_deg: float = 3.0
    wrap_slack: str = "file"
    pedal_angle0_deg: float = -20.0
    pedal_rate0: float = 0.0
    muscles_on: bool = True
    passive_on: bool = True
    gravity: float = 9.80665
    name: str = "gait2392"

    # ------------------------------------------------------------------ construction
    @classmethod
    def default(cls, **changes) -> "Rider":
        """The generic gait2392 rider (75 kg, 1.8 m) with chainopt's seating and wraps."""
        changes.setdefault("wraps", _default_wraps())
        return cls(model=_default_model_dict(), **changes)

    @classmethod
    def from_osim(cls, path, **changes) -> "Rider":
        """A rider from an OpenSim model of the gait2392 family (e.g. a scaled subject), read
        with :func:`chainopt.osim.read_osim`; the project's wraps and seating apply."""
        from . import osim

        changes.setdefault("wraps", _default_wraps())
        changes.setdefault("name", os.path.basename(os.fspath(path)))
        return cls(model=osim.read_osim(os.fspath(path)), **changes)

    def with_(self, **changes) -> "Rider":
        """A copy with some fields replaced (checked like the constructor's)."""
        names = tuple(f.name for f in dataclasses.fields(self) if f.init)
        bad = [k for k in changes if k not in names]
        if bad:
            raise TypeError(f"Rider.with_() got unknown field(s) {', '.join(map(repr, bad))}; "
                            f"fields: {', '.join(names)}")
        return dataclasses.replace(self, **changes)

    def __post_init__(self):
        # seating and initial state: generous physical limits (a leg is about 1 m long)
        V.real("hip_x", self.hip_x, lo=-2.0, hi=2.0)
        V.real("hip_y", self.hip_y, lo=-2.0, hi=2.0)
        V.real("pelvis_tilt_deg", self.pelvis_tilt_deg, lo=-180.0, hi=180.0)
        V.real("spindle_x", self.spindle_x, lo=-0.5, hi=0.5)
        V.real("spindle_y", self.spindle_y, lo=-0.5, hi=0.5)
        pa = V.real("pedal_angle0_deg", self.pedal_angle0_deg, lo=-360.0, hi=360.0)
        object.__setattr__(self, "pedal_angle0_deg", _periodic_deg(pa))
        V.real("pedal_rate0", self.pedal_rate0, lo=-1000.0, hi=1000.0)
        V.boolean("muscles_on", self.muscles_on)
        V.boolean("passive_on", self.passive_on)
        if not isinstance(self.name, str):
            raise TypeError(f"name must be a str, got {self.name!r}")
        if not isinstance(self.wraps, dict):
            raise TypeError(f"wraps must be a dict (muscle -> wrap), got {self.wraps!r}")
        V.real("crank_length", self.crank_length, lo=0.05, hi=0.4)
        V.real("tau_act", self.tau_act, lo=0, lo_open=True, hi=1.0)
        V.real("tau_deact", self.tau_deact, lo=0, lo_open=True, hi=1.0)
        V.real("tendon_strain", self.tendon_strain, lo=0.005, hi=0.2)
        V.boolean("rigid_tendon", self.rigid_tendon)
        V.real("fiber_damping", self.fiber_damping, lo=0, lo_open=True, hi=10.0)
        V.real("vmax", self.vmax, lo=0, lo_open=True, hi=100.0)
        V.real("joint_damping", self.joint_damping, lo=0.0, hi=100.0)
        V.real("conditional_blend_deg", self.conditional_blend_deg, lo=0.0, hi=20.0)
        V.real("gravity", self.gravity, lo=0.0, hi=100.0)
        V.choice("passive", self.passive, tuple(PASSIVE_MODELS))
        V.choice("fv_curve", self.fv_curve, tuple(FV_CURVES))
        if self.fv_eccentric_max is not None:
            V.real("fv_eccentric_max", self.fv_eccentric_max, lo=1.0, lo_open=True, hi=3.0)
            if self.fv_curve == "degroote":
                raise ValueError("fv_eccentric_max needs a rational force-velocity curve "
                                 "(fv_curve 'hill', 'schutte' or 'thelen'); De Groote's curve "
                                 "has no plateau to set")
        V.choice("wrap_slack", self.wrap_slack, WRAP_SLACK)
        V.choice("activation", self.activation, tuple(ACTIVATION_FORMS))
        if not isinstance(self.model, dict) or "muscles" not in self.model:
            raise TypeError("model must be a dict from chainopt.osim.read_osim")
        _check_model(self.model)
        _check_wraps(self.wraps, self.model)

    # ------------------------------------------------------------------ derived data
    @property
    def actuator_names(self) -> tuple:
        """Names of the 15 actuators of one leg, in the order of every per-actuator array."""
        return tuple(a[0] for a in ACTUATORS)

    @property
    def actuator_groups(self) -> tuple:
        """The paper's muscle group (one of GROUPS) of each actuator."""
        return tuple(a[1] for a in ACTUATORS)

    @property
    def hip_world(self) -> tuple:
        """Hip centre (x forward, y up) relative to the crank centre [m]."""
        return (self.hip_x, self.hip_y)

    @property
    def seat_tube_angle_deg(self) -> float:
        """Angle of the crank-centre-to-hip line from the horizontal (behind the crank)."""
        return math.degrees(math.atan2(self.hip_y, -self.hip_x))

    @property
    def saddle_distance(self) -> float:
        """Distance from the crank centre to the hip centre [m]."""
        return math.hypot(self.hip_x, self.hip_y)

    def segments(self) -> dict:
        """Planar segment data: mass [kg], COM in the segment frame [m], Izz about the COM
        [kg m^2].  The foot lumps talus, calcaneus and toes (MTP at 0) in the talus frame."""
        b = self.model["bodies"]
        j = self.model["joints"]
        calcn_off = np.array(j["subtalar"]["location_in_parent"][:2])
        toes_off = calcn_off + np.array(j["mtp"]["location_in_parent"][:2])
        parts = [(b["talus"], np.zeros(2)), (b["calcn"], calcn_off), (b["toes"], toes_off)]
        M = sum(p["mass"] for p, _ in parts)
        c = sum(p["mass"] * (np.array(p["com"][:2]) + off) for p, off in parts) / M
        izz = sum(p["inertia"][2] + p["mass"] * np.sum((np.array(p["com"][:2]) + off - c) ** 2)
                  for p, off in parts)
        return {
            "thigh": (b["femur"]["mass"], tuple(b["femur"]["com"][:2]), b["femur"]["inertia"][2]),
            "shank": (b["tibia"]["mass"], tuple(b["tibia"]["com"][:2]), b["tibia"]["inertia"][2]),
            "foot": (M, tuple(c), izz),
        }

    def actuator_parameters(self) -> list:
        """Per actuator: dict(name, group, members, weights, f0, lopt, lts, alpha0)."""
        out = []
        mus = self.model["muscles"]
        for name, group, members in ACTUATORS:
            for mname in members:
                if mname not in mus:
                    raise ValueError(f"rider model {self.name!r} has no muscle {mname!r} "
                                     f"(needed by actuator {name})")
            f0 = np.array([mus[n]["max_isometric_force"] for n in members], float)
            w = f0 / f0.sum()
            avg = lambda key: float(np.dot(w, [mus[n][key] for n in members]))  # noqa: E731
            out.append(dict(name=name, group=group, members=members, weights=tuple(w),
                            f0=float(f0.sum()), lopt=avg("optimal_fiber_length"),
                            lts=avg("tendon_slack_length"),
                            alpha0=avg("pennation_angle_at_optimal")))
        if self.wrap_slack == "scaled" and self.wraps:
            q0 = np.zeros(3)
            wrapped = self.with_(wrap_slack="file").mt_lengths(q0)
            straight = self.with_(wrap_slack="file", wraps={}).mt_lengths(q0)
            for a, lw, ls in zip(out, wrapped, straight):
                a["lopt"] *= lw / ls
                a["lts"] *= lw / ls
        return out

    def spec(self) -> dict:
        """The dict the C core's Model is built from."""
        j = self.model["joints"]
        splines = []

        def add_spline(fn):
            t = fn["type"]
            if t == "constant":
                return -1, fn["value"]
            if t in ("simm_spline", "natural_cubic_spline", "piecewise_linear"):
                x = np.asarray(fn["x"], float)
                y = np.asarray(fn["y"], float)
                if t == "piecewise_linear" and len(x) > 2:
                    raise ValueError("piecewise-linear path functions with more than 2 points "
                                     "are not supported")
                splines.append((x, y))
                return len(splines) - 1, 0.0
            raise ValueError(f"unsupported function type {t!r} in the rider model")

        knee_tr = j["knee"]["translations"]
        ktx, _ = add_spline(knee_tr[0]["function"])
        kty, _ = add_spline(knee_tr[1]["function"])
        knee_range = j["knee"]["range"]
        paths, index = [], {}
        for name, _, members in ACTUATORS:
            for mname in members:
                if mname in index:
                    continue
                mus = self.model["muscles"][mname]
                wrap = self.wraps.get(mname)
                removed = set(wrap.get("removed_points", ())) if wrap else set()
                pts = []
                for p in mus["path"]:
                    if p["name"] in removed:
                        continue
                    body = _BODY.get(p["body"])
                    if body is None:
                        raise ValueError(f"muscle {mname}: path point {p['name']} on body "
                                         f"{p['body']!r} is not on the leg")
                    d = dict(body=body, kind=_KIND[p["kind"]], pos=[0.0, 0.0, 0.0], coord=0,
                             lo=0.0, hi=0.0, clamp_lo=-10.0, clamp_hi=10.0, spl=[-1, -1, -1])
                    if p["kind"] in ("fixed", "conditional"):
                        d["pos"] = list(p["location"])
                    if p["kind"] == "conditional":
                        d["coord"] = _COORD[p["coordinate"]]
                        d["lo"], d["hi"] = p["range"]
                    if p["kind"] == "moving":
                        coord = p["x"]["coordinate"]
                        d["coord"] = _COORD[coord]
                        # OpenSim clamps the coordinate of a moving point to its range; the
                        # project extrapolates the splines linearly instead (identical inside
                        # the range, and no moment-arm jump at 120 deg knee flexion)
                        d["clamp_lo"], d["clamp_hi"] = -10.0, 10.0
                        for i, ax in enumerate("xyz"):
                            idx, const = add_spline(p[ax]["function"])
                            d["spl"][i] = idx
                            d["pos"][i] = const
                    pts.append(d)
                wv = None
                if wrap:
                    wv = [wrap["center"][0], wrap["center"][1], wrap["radius"], wrap["side"]]
                index[mname] = len(paths)
                paths.append(dict(points=pts, wrap=wv))
        acts = []
        for a in self.actuator_parameters():
            acts.append(dict(members=[index[m] for m in a["members"]], weights=list(a["weights"]),
                             f0=a["f0"], lopt=a["lopt"], lts=a["lts"], alpha0=a["alpha0"],
                             group=GROUPS.index(a["group"])))
        seg = self.segments()
        hip = j["hip"]["location_in_parent"]
        return dict(
            mass=[seg[s][0] for s in ("thigh", "shank", "foot")],
            com=[c for s in ("thigh", "shank", "foot") for c in seg[s][1]],
            izz=[seg[s][2] for s in ("thigh", "shank", "foot")],
            hip=list(hip), knee_tx=ktx, knee_ty=kty,
            ankle_in_tibia=list(j["ankle"]["location_in_parent"][:2]),
            calcn_in_talus=list(j["subtalar"]["location_in_parent"]),
            spindle_in_calcn=[self.spindle_x, self.spindle_y],
            knee_range=[-2.4, 0.0 if knee_range[1] > 0 else knee_range[1]],
            hip_world=[self.hip_x, self.hip_y], pelvis_tilt=math.radians(self.pelvis_tilt_deg),
            crank_length=self.crank_length, gravity=self.gravity, tau_act=self.tau_act,
            tau_deact=self.tau_deact, tendon_strain=self.tendon_strain,
            rigid_tendon=int(bool(self.rigid_tendon)),
            fiber_damping=self.fiber_damping, vmax=self.vmax,
            fv_curve=FV_CURVES[self.fv_curve],
            fv_ecc=0.0 if self.fv_eccentric_max is None else float(self.fv_eccentric_max),
            activation_form=ACTIVATION_FORMS[self.activation],
            pennation_max=math.acos(0.1), lm_min=0.2,
            cond_width=math.radians(self.conditional_blend_deg),
            passive_model=PASSIVE_MODELS[self.passive], joint_damping=self.joint_damping,
            muscles_on=int(bool(self.muscles_on)), passive_on=int(bool(self.passive_on)),
            pedal_angle0=math.radians(self.pedal_angle0_deg), pedal_rate0=self.pedal_rate0,
            splines=splines, paths=paths, actuators=acts,
        )

    def _coordinate_range(self, coord):
        for jt in self.model["joints"].values():
            if coord in jt.get("coordinates", {}):
                return tuple(jt["coordinates"][coord]["range"])
        return (-10.0, 10.0)

    def __getstate__(self):
        state = self.__dict__.copy()
        state.pop("_core_model", None)  # the C model is rebuilt on demand
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)

    @property
    def core(self):
        """The C model (built once per Rider and cached)."""
        c = self.__dict__.get("_core_model")
        if c is None:
            c = _core.Model(self.spec())
            object.__setattr__(self, "_core_model", c)
        return c

    def path_index(self) -> dict:
        """gait2392 muscle name -> index of its member path in the C model."""
        idx, out = 0, {}
        for _, _, members in ACTUATORS:
            for m in members:
                if m not in out:
                    out[m] = idx
                    idx += 1
        return out

    # ------------------------------------------------------------------ geometry queries
    def moment_arms(self, q) -> np.ndarray:
        """Moment arms -dL/dq [m] of every actuator (nact, 3) at joint angles q = (hip flexion,
        knee angle, ankle angle) [rad, gait2392 signs: knee negative in flexion]."""
        q = V.real_array("q", q)
        return np.array([self.core.actuator_length(k, q)[1]
                         for k in range(len(ACTUATORS))])

    def mt_lengths(self, q) -> np.ndarray:
        """Musculotendon lengths [m] of every actuator at joint angles q."""
        q = V.real_array("q", q)
        return np.array([self.core.actuator_length(k, q)[0] for k in range(len(ACTUATORS))])

    def joint_angles(self, crank_angle, pedal_angle) -> np.ndarray:
        """(hip, knee, ankle) [rad, gait2392 signs] with the crank at ``crank_angle`` [rad] and
        the foot at world angle ``pedal_angle`` [rad]; NaN where the leg cannot reach."""
        crank_angle = V.real("crank_angle", crank_angle)
        pedal_angle = V.real("pedal_angle", pedal_angle)
        res = self.core.kinematics(crank_angle, 0.0,
                                   pedal_angle - math.radians(self.pelvis_tilt_deg), 0.0)
        return np.array(res[0]) if res else np.full(3, np.nan)

    #: names of the rows of :meth:`leg_points`
    LEG_POINTS = ("hip", "knee", "ankle", "heel", "spindle", "pelvis")

    def leg_points(self, q) -> np.ndarray:
        """Points of one leg at joint angles q (hip, knee, ankle) [rad], the model's own forward
        kinematics (C core, ``co_leg_points``): rows :attr:`LEG_POINTS` -- hip centre, knee
        (tibia origin), ankle centre, heel (calcaneus origin), pedal spindle and the pelvis
        origin (fixed; the pelvis segment from it to the hip shows the tilt) -- as (x, y)
        [m] in the drive-side world frame (x forward, y up, origin at the crank centre).  At
        the joint angles of a simulation the spindle lies on the crank circle at the crank's
        angle (loop closure)."""
        q = V.real_array("q", q)
        return self.core.leg_points(q)

    def muscle_paths(self, q) -> list:
        """The lines of every actuator at joint angles q, as drawn: per actuator (in
        :attr:`actuator_names` order) a list of (k, 2) arrays [m, world frame as
        :meth:`leg_points`], one per member muscle, through the points its path uses (the
        exact conditional-point switches; a wrapped path through its two tangent points)."""
        q = V.real_array("q", q)
        idx = self.path_index()
        return [[self.core.path_points(idx[m], q) for m in members]
                for _, _, members in ACTUATORS]

    def passive_moments(self, q, qd=None) -> np.ndarray:
        """Passive joint moments [N m] on (hip, knee, ankle) for angles q (..., 3)."""
        q = V.real_array("q", q)
        qd = np.zeros_like(q) if qd is None else V.real_array("qd", qd)
        flat = _core.passive_moments(PASSIVE_MODELS[self.passive], q.ravel(), qd.ravel(),
                                     self.joint_damping)
        return flat.reshape(q.shape)
