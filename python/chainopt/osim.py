"""Convert an OpenSim gait2392-family model into chainopt's rider description.

What it reads
-------------
``read_osim(path)`` parses an OpenSim model file (``.osim``, XML) of the gait2392 family:
``gait2392_simbody.osim`` in the OpenSim 3.x format (document version 20303, joints nested in
their child bodies) and its successor ``gait2392_thelen2003muscle.osim`` in the OpenSim 4.0
format (version 40000, a separate ``JointSet`` with ``PhysicalOffsetFrame`` sockets). Both give
the same numbers for the right leg. Only the standard library is used (``xml.etree``, ``json``,
``hashlib``).

It extracts the right leg and the pelvis: six bodies, the five CustomJoints of the chain
pelvis -> femur -> tibia -> talus -> calcn -> toes, and the paths and parameters of the chosen
right-leg muscles (by default the 21 muscles of Rankin & Neptune's groups, listed in
``DEFAULT_MUSCLES``). Nothing is computed: every number is the file's, parsed as a double.
The semantics of the data (CustomJoint transforms, SimmSpline, conditional and moving path
points) are those of OpenSim, summarised in the project's model notes ``model-data.md`` §2;
``tests/pathref.py`` evaluates them.

Schema (``"format": "chainopt-rider/1"``)
-------------------------------------------
Units are SI (m, kg, N, s, rad), as in the file. Body names lose their ``_r`` suffix; muscle
names are the file's (e.g. ``glut_max1_r``)::

    {"format": "chainopt-rider/1",
     "source": {"file": <basename>, "sha256": <hex digest of the file's bytes>,
                "document_version": <OpenSimDocument Version>, "model_name": <Model name>,
                "credits": <the model's <credits> text, stripped>,
                "license": "Creative Commons Attribution 3.0 (CC BY 3.0)"},
     "gravity": [gx, gy, gz],
     "bodies": {"pelvis"|"femur"|"tibia"|"talus"|"calcn"|"toes":
                {"name": <file name>, "mass": m, "com": [x, y, z],
                 "inertia": [xx, yy, zz, xy, xz, yz]}},          # about the COM, body frame
     "joints": {"hip"|"knee"|"ankle"|"subtalar"|"mtp":
                {"name": <file name>, "parent": <body>, "child": <body>,
                 "location_in_parent": [x, y, z],                # joint centre in the parent
                 "orientation_in_parent": [rx, ry, rz],          # body-fixed x-y-z angles
                 "coordinate": <first coordinate, e.g. "hip_flexion_r">, "range": [lo, hi],
                 "coordinates": {<name>: {"range": [lo, hi], "default_value": v}},
                 "rotation_axes": [{"axis": [ax, ay, az], "coordinate": <name> | None,
                                    "function": <function>}] * 3,   # rotation1..3
                 "translations": [{"axis": [...], "coordinate": ..., "function": ...}] * 3}},
     "muscles": {<name>: {"class": <muscle class, e.g. "Thelen2003Muscle">,
                          "max_isometric_force": F0, "optimal_fiber_length": lopt,
                          "tendon_slack_length": lts, "pennation_angle_at_optimal": alpha0,
                          "max_contraction_velocity": vmax,      # optimal fiber lengths / s
                          "properties": {<other scalar muscle properties in the file>},
                          "path": [<point>, ...]}}}               # in path order

A ``<point>`` is one of::

    {"name": .., "body": .., "kind": "fixed", "location": [x, y, z]}
    {"name": .., "body": .., "kind": "conditional", "location": [x, y, z],
     "coordinate": .., "range": [lo, hi]}
    {"name": .., "body": .., "kind": "moving",
     "x": {"coordinate": .., "function": <function>}, "y": {...}, "z": {...}}

and a ``<function>`` one of (OpenSim class in brackets)::

    {"type": "constant", "value": c}                      [Constant]          f = c
    {"type": "linear", "coefficients": [a, b]}            [LinearFunction]    f = a q + b
    {"type": "simm_spline", "x": [...], "y": [...]}       [SimmSpline]
    {"type": "natural_cubic_spline", "x": [...], "y": [...]}   [NaturalCubicSpline]
    {"type": "piecewise_linear", "x": [...], "y": [...]}  [PiecewiseLinearFunction]
    {"type": "polynomial", "coefficients": [...]}         [PolynomialFunction], highest power first
    {"type": "multiplier", "scale": s, "function": <function>}  [MultiplierFunction] f = s g(q)

Any other function class raises ``ModelError`` (a ``ValueError``). So do a malformed file, a model of another
family (e.g. PinJoints instead of CustomJoints, wrapping, path points on bodies outside the
leg chain), a missing body, joint or muscle, and non-physical values (non-positive masses,
lengths, forces or velocities, impossible inertias, muscle forces, lengths or velocities far
beyond those of any published lower-limb model). The message names the element, and the
value where there is one.

``write_rider_json(model, path)`` writes the dict as JSON (sorted keys, indent 1), and
``python -m chainopt.osim IN.osim OUT.json`` does both steps.

Credits
-------
The gait2392 model data are by Delp S.L., Loan J.P., Hoy M.G., Zajac F.E., Topp E.L., Rosen J.M.,
Thelen D.G., Anderson F.C. and Seth A.: the OpenSim port of the lower-extremity model of
Delp et al. (1990), "An interactive graphics-based model of the lower extremity to study
orthopaedic surgical procedures", IEEE Trans. Biomed. Eng. 37:757-767, with the planar knee of
Yamaguchi & Zajac (1989) and anthropometry of Anderson & Pandy (1999, 2001); distributed in
github.com/opensim-org/opensim-models under Creative Commons Attribution 3.0 (CC BY 3.0). The
converted file carries the model's own ``<credits>`` text in ``source.credits``.
"""

import argparse
import hashlib
import json
import math
import os
import sys
import xml.etree.ElementTree as ET

try:
    from .errors import ModelError
except ImportError:  # loaded as a file, outside the package (python osim.py, its tests)
    class ModelError(ValueError):
        """The file is not a usable model of the gait2392 family."""

__all__ = ["DEFAULT_MUSCLES", "FORMAT", "LICENSE", "read_osim", "write_rider_json", "main"]

FORMAT = "chainopt-rider/1"
LICENSE = "Creative Commons Attribution 3.0 (CC BY 3.0)"

#: The 21 right-leg muscles of model-data.md §5 (Rankin & Neptune 2008 groups).
DEFAULT_MUSCLES = (
    "glut_max1_r", "glut_max2_r", "glut_max3_r",
    "add_mag1_r", "add_mag2_r", "add_mag3_r",
    "iliacus_r", "psoas_r",
    "rect_fem_r",
    "vas_med_r", "vas_int_r", "vas_lat_r",
    "sar_r",
    "bifemlh_r", "bifemsh_r", "semimem_r", "semiten_r",
    "med_gas_r", "lat_gas_r",
    "soleus_r",
    "tib_ant_r",
)

# The right-leg chain (model-data.md §4): (joint, parent body, child body, key in the output).
_LEG_JOINTS = (
    ("hip_r", "pelvis", "femur_r", "hip"),
    ("knee_r", "femur_r", "tibia_r", "knee"),
    ("ankle_r", "tibia_r", "talus_r", "ankle"),
    ("subtalar_r", "talus_r", "calcn_r", "subtalar"),
    ("mtp_r", "calcn_r", "toes_r", "mtp"),
)
_LEG_BODIES = ("pelvis", "femur_r", "tibia_r", "talus_r", "calcn_r", "toes_r")
_AXES = ("rotation1", "rotation2", "rotation3", "translation1", "translation2", "translation3")
_MUSCLE_PARAMETERS = (
    "max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
    "pennation_angle_at_optimal", "max_contraction_velocity",
)
# Upper limits of physical muscle parameters, an order of magnitude or more above the largest
# of published lower-limb models (max_isometric_force, optimal_fiber_length, tendon_slack_length,
# max_contraction_velocity: gait2392_simbody.osim at most 3549 N, 0.52 m, 0.425 m, 10;
# Rajagopal2016.osim at most 6195 N, 0.403 m, 0.449 m, 10), so that a file in another unit or a typo fails at once
# instead of integrating a stiff, meaningless model for minutes.
_MUSCLE_PARAMETER_MAX = {"max_isometric_force": 5.0e4, "optimal_fiber_length": 2.0,
                         "tendon_slack_length": 2.0, "max_contraction_velocity": 100.0}
_MUSCLE_PARAMETER_WHY = {
    "max_isometric_force": "N; the strongest lower-limb muscles are below 7000 N",
    "optimal_fiber_length": "m", "tendon_slack_length": "m",
    "max_contraction_velocity": "optimal fiber lengths per second; published values are 10-12",
}
# Scalar muscle properties copied into "properties" when present (Thelen2003Muscle names,
# model-data.md §2.6, plus the common Muscle/Millard ones).
_MUSCLE_PROPERTIES = (
    "optimal_force", "activation_time_constant", "deactivation_time_constant",
    "FmaxTendonStrain", "FmaxMuscleStrain", "KshapeActive", "KshapePassive", "Af", "Flen",
    "minimum_activation", "fv_linear_extrap_threshold", "maximum_pennation_angle",
    "default_activation", "fiber_damping",
)
_FUNCTION_TAGS = frozenset((
    "Constant", "LinearFunction", "SimmSpline", "NaturalCubicSpline",
    "PiecewiseLinearFunction", "PolynomialFunction", "MultiplierFunction",
))
_LICENSE_MARKERS = ("ccby 3.0", "cc by 3.0", "creativecommons.org/licenses/by/3.0")


def _short(body):
    """Body name in the output: the file's name without the right-side suffix."""
    return body[:-2] if body.endswith("_r") else body


def _last(ref):
    """Last component of an OpenSim 4 socket path ("/jointset/knee_r/knee_angle_r")."""
    return ref.rstrip("/").rsplit("/", 1)[-1]


def _num(x):
    """A finite Python float; -0.0 becomes 0.0 (no meaning in model data)."""
    return float(x) + 0.0


class _Reader:
    """One parse of one file; ``where`` strings name the elements in error messages."""

    def __init__(self, path):
        self.path = os.fspath(path)
        self.file = os.path.basename(self.path)
        with open(self.path, "rb") as f:
            data = f.read()
        self.sha256 = hashlib.sha256(data).hexdigest()
        try:
            self.root = ET.fromstring(data)
        except ET.ParseError as exc:
            raise ModelError(f"malformed XML in {self.file}: {exc}") from None
        if self.root.tag != "OpenSimDocument":
            raise ModelError(
                f"{self.file} is not an OpenSim model: root element <{self.root.tag}>, "
                "expected <OpenSimDocument>")
        self.model = self.root.find("Model")
        if self.model is None:
            raise ModelError(f"<OpenSimDocument> in {self.file} has no <Model> element")
        self.version = self.root.get("Version", "")

    # -- low-level helpers -------------------------------------------------------------
    def text(self, el, tag, where, required=True):
        child = el.find(tag)
        if child is None or child.text is None or not child.text.strip():
            if required:
                raise ModelError(f"{where} in {self.file}: missing <{tag}>")
            return None
        return child.text.strip()

    def floats(self, text, where, n=None):
        try:
            vals = [float(t) for t in text.split()]
        except ValueError:
            raise ModelError(f"{where} in {self.file}: not a list of numbers: {text!r}") from None
        if n is not None and len(vals) != n:
            raise ModelError(f"{where} in {self.file}: expected {n} numbers, got {len(vals)}")
        for v in vals:
            if not math.isfinite(v):
                raise ModelError(f"{where} in {self.file}: non-finite value {v}")
        return [_num(v) for v in vals]

    def vec(self, el, tag, where, n=3):
        return self.floats(self.text(el, tag, where), f"{where} <{tag}>", n)

    def scalar(self, el, tag, where, required=True):
        t = self.text(el, tag, where, required)
        return None if t is None else self.floats(t, f"{where} <{tag}>", 1)[0]

    # -- functions (OpenSim Function classes) --------------------------------------------
    def function_of(self, parent, prop, where):
        """The Function held by property ``prop`` of ``parent``.

        OpenSim 3.x wraps it (``<function><SimmSpline>``); OpenSim 4.0 either wraps it
        (``<x_location><SimmSpline>``) or names it (``<SimmSpline name="function">``).
        """
        wrapper = parent.find(prop)
        if wrapper is not None:
            inner = list(wrapper)
            if len(inner) != 1:
                raise ModelError(
                    f"{where} in {self.file}: <{prop}> must hold exactly one function, "
                    f"found {len(inner)}")
            return self.function(inner[0], where)
        for child in parent:
            if child.get("name") == prop:
                return self.function(child, where)
        raise ModelError(f"{where} in {self.file}: missing function <{prop}>")

    def function(self, el, where):
        tag = el.tag
        if tag not in _FUNCTION_TAGS:
            raise ModelError(
                f"{where} in {self.file}: unsupported function type <{tag}>; supported: "
                + ", ".join(sorted(_FUNCTION_TAGS)))
        w = f"{where} <{tag}>"
        if tag == "Constant":
            return {"type": "constant", "value": self.scalar(el, "value", w)}
        if tag == "LinearFunction":
            # OpenSim LinearFunction: f(q) = coefficients[0]*q + coefficients[1].
            return {"type": "linear", "coefficients": self.vec(el, "coefficients", w, 2)}
        if tag == "PolynomialFunction":
            # SimTK::Function::Polynomial, coefficients of the highest power first.
            c = self.floats(self.text(el, "coefficients", w), f"{w} <coefficients>")
            if not c:
                raise ModelError(f"{w} in {self.file}: empty <coefficients>")
            return {"type": "polynomial", "coefficients": c}
        if tag == "MultiplierFunction":
            return {"type": "multiplier", "scale": self.scalar(el, "scale", w),
                    "function": self.function_of(el, "function", w)}
        # Tabulated functions: SimmSpline, NaturalCubicSpline, PiecewiseLinearFunction.
        x = self.floats(self.text(el, "x", w), f"{w} <x>")
        y = self.floats(self.text(el, "y", w), f"{w} <y>")
        if len(x) != len(y):
            raise ModelError(f"{w} in {self.file}: {len(x)} x values but {len(y)} y values")
        if len(x) < 2:
            raise ModelError(f"{w} in {self.file}: needs at least 2 points, got {len(x)}")
        for a, b in zip(x, x[1:]):
            if not b > a:
                raise ModelError(
                    f"{w} in {self.file}: x must increase strictly, got {a} then {b}")
        kind = {"SimmSpline": "simm_spline", "NaturalCubicSpline": "natural_cubic_spline",
                "PiecewiseLinearFunction": "piecewise_linear"}[tag]
        return {"type": kind, "x": x, "y": y}

    # -- bodies ------------------------------------------------------------------------
    def body_elements(self):
        objs = self.model.find("BodySet/objects")
        if objs is None:
            raise ModelError(f"model in {self.file} has no <BodySet>")
        return {b.get("name"): b for b in objs.findall("Body")}

    def body(self, el, name):
        where = f"body '{name}'"
        mass = self.scalar(el, "mass", where)
        if not mass > 0:
            raise ModelError(f"{where} in {self.file}: non-physical mass {mass} kg (must be > 0)")
        com = self.vec(el, "mass_center", where)
        if el.find("inertia") is not None:                     # OpenSim 4.0: Vec6
            inertia = self.vec(el, "inertia", where, 6)
        else:                                                  # OpenSim 3.x: six scalars
            inertia = [self.scalar(el, f"inertia_{c}", where)
                       for c in ("xx", "yy", "zz", "xy", "xz", "yz")]
        ixx, iyy, izz = inertia[:3]
        if not (ixx > 0 and iyy > 0 and izz > 0):
            raise ModelError(
                f"{where} in {self.file}: non-physical inertia {inertia} "
                "(moments about the COM must be > 0)")
        # Moments of inertia of a rigid body obey the triangle inequality in any frame.
        tol = 1e-9 * (ixx + iyy + izz)
        if ixx + iyy < izz - tol or iyy + izz < ixx - tol or izz + ixx < iyy - tol:
            raise ModelError(
                f"{where} in {self.file}: non-physical inertia {inertia} "
                "(violates the triangle inequality Ixx + Iyy >= Izz, ...)")
        return {"name": name, "mass": mass, "com": com, "inertia": inertia}

    # -- joints ------------------------------------------------------------------------
    def joint_elements(self, body_els):
        """{joint name: (element, parent ref info, child ref info)} for both formats."""
        joints = {}
        jointset = self.model.find("JointSet/objects")
        if jointset is not None and len(jointset):           # OpenSim 4.0
            for el in jointset:
                name = el.get("name")
                where = f"joint '{name}'"
                frames = {f.get("name"): f for f in el.findall("frames/PhysicalOffsetFrame")}
                sides = []
                for sock in ("socket_parent_frame", "socket_child_frame"):
                    ref = _last(self.text(el, sock, where))
                    if ref in frames:
                        fr = frames[ref]
                        fw = f"{where} frame '{ref}'"
                        sides.append((_last(self.text(fr, "socket_parent", fw)),
                                      self.vec(fr, "translation", fw),
                                      self.vec(fr, "orientation", fw)))
                    else:
                        sides.append((ref, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]))
                coords = el.findall("coordinates/Coordinate")
                joints[name] = (el, sides[0], sides[1], coords)
        else:                                                  # OpenSim 3.x
            for bname, b in body_els.items():
                holder = b.find("Joint")
                if holder is None or not len(holder):
                    continue
                el = list(holder)[0]
                name = el.get("name")
                where = f"joint '{name}'"
                parent = (self.text(el, "parent_body", where),
                          self.vec(el, "location_in_parent", where),
                          self.vec(el, "orientation_in_parent", where))
                child = (bname, self.vec(el, "location", where),
                         self.vec(el, "orientation", where))
                coords = el.findall("CoordinateSet/objects/Coordinate")
                if (self.text(el, "reverse", where, required=False) or "false") == "true":
                    raise ModelError(f"{where} in {self.file}: reversed joints are not supported")
                joints[name] = (el, parent, child, coords)
        return joints

    def coordinate(self, el, where):
        name = el.get("name")
        w = f"{where} coordinate '{name}'"
        lo, hi = self.vec(el, "range", w, 2)
        if not lo < hi:
            raise ModelError(f"{w} in {self.file}: empty range [{lo}, {hi}]")
        default = self.scalar(el, "default_value", w, required=False)
        return name, {"range": [lo, hi], "default_value": 0.0 if default is None else default}

    def joint(self, name, info, parent_name, child_name):
        el, parent, child, coord_els = info
        where = f"joint '{name}'"
        if el.tag != "CustomJoint":
            raise ModelError(
                f"{where} in {self.file} is a {el.tag}; the gait2392 family uses CustomJoints "
                "(another model family?)")
        if parent[0] != parent_name or child[0] != child_name:
            raise ModelError(
                f"{where} in {self.file} connects '{parent[0]}' -> '{child[0]}', "
                f"expected '{parent_name}' -> '{child_name}'")
        if any(child[1]) or any(child[2]):
            raise ModelError(
                f"{where} in {self.file}: a joint frame offset in the child body "
                f"(location {child[1]}, orientation {child[2]}) is not supported")
        coords = dict(self.coordinate(c, where) for c in coord_els)
        if not coords:
            raise ModelError(f"{where} in {self.file} has no coordinates")
        first = next(iter(coords))
        st = el.find("SpatialTransform")
        if st is None:
            raise ModelError(f"{where} in {self.file}: missing <SpatialTransform>")
        by_name = {ta.get("name"): ta for ta in st.findall("TransformAxis")}
        axes = []
        for ax_name in _AXES:
            ta = by_name.get(ax_name)
            w = f"{where} TransformAxis '{ax_name}'"
            if ta is None:
                raise ModelError(f"{where} in {self.file}: missing TransformAxis '{ax_name}'")
            axis = self.vec(ta, "axis", w)
            if not any(axis):
                raise ModelError(f"{w} in {self.file}: zero axis {axis}")
            cnames = (self.text(ta, "coordinates", w, required=False) or "").split()
            if len(cnames) > 1:
                raise ModelError(
                    f"{w} in {self.file}: functions of several coordinates {cnames} "
                    "are not supported")
            cname = cnames[0] if cnames else None
            if cname is not None and cname not in coords:
                raise ModelError(
                    f"{w} in {self.file}: coordinate '{cname}' is not a coordinate of the joint")
            func = self.function_of(ta, "function", w)
            if cname is None and func["type"] != "constant":
                raise ModelError(
                    f"{w} in {self.file}: a {func['type']} function needs a coordinate")
            axes.append({"axis": axis, "coordinate": cname, "function": func})
        return {
            "name": name,
            "parent": _short(parent_name), "child": _short(child_name),
            "location_in_parent": parent[1], "orientation_in_parent": parent[2],
            "coordinate": first, "range": list(coords[first]["range"]),
            "coordinates": coords,
            "rotation_axes": axes[:3], "translations": axes[3:],
        }

    # -- constraints -------------------------------------------------------------------
    def check_constraints(self, leg_coords):
        objs = self.model.find("ConstraintSet/objects")
        if objs is None:
            return
        for c in objs:
            where = f"constraint '{c.get('name')}'"
            disabled = (self.text(c, "isDisabled", where, required=False) or "false") == "true"
            enforced = (self.text(c, "isEnforced", where, required=False) or "true") == "true"
            if disabled or not enforced:
                continue
            if c.tag == "CoordinateCouplerConstraint":
                dep = self.text(c, "dependent_coordinate_name", where, required=False)
                if dep in leg_coords:
                    raise ModelError(
                        f"{where} in {self.file} drives leg coordinate '{dep}'; "
                        "coupled coordinates are not supported")
            else:
                tokens = {_last(t) for e in c.iter() if e.text for t in e.text.split()}
                hit = tokens.intersection(_LEG_BODIES)
                if hit:
                    raise ModelError(
                        f"{where} ({c.tag}) in {self.file} acts on leg bodies {sorted(hit)}; "
                        "constraints are not supported")

    # -- muscles -----------------------------------------------------------------------
    def muscle(self, name, forces, leg_coords):
        el = forces.get(name)
        if el is None:
            raise ModelError(f"muscle '{name}' not found in {self.file}")
        where = f"muscle '{name}'"
        gp = el.find("GeometryPath")
        if gp is None:
            raise ModelError(f"{where} in {self.file} has no <GeometryPath>")
        wraps = gp.find("PathWrapSet/objects")
        if wraps is not None and len(wraps):
            raise ModelError(
                f"{where} in {self.file} wraps over "
                f"{[w.get('name') or w.findtext('wrap_object') for w in wraps]}; "
                "wrapping is not part of the gait2392 family and is not supported")
        pts = gp.find("PathPointSet/objects")
        if pts is None or len(pts) < 2:
            raise ModelError(f"{where} in {self.file}: a path needs at least 2 points")
        path = [self.path_point(p, where, leg_coords) for p in pts]

        out = {"class": el.tag}
        for key in _MUSCLE_PARAMETERS:
            v = self.scalar(el, key, where)
            if key == "pennation_angle_at_optimal":
                if not 0 <= v < math.pi / 2:
                    raise ModelError(
                        f"{where} in {self.file}: non-physical {key} {v} rad "
                        "(must be in [0, pi/2))")
            elif not v > 0:
                raise ModelError(f"{where} in {self.file}: non-physical {key} {v} (must be > 0)")
            elif v > _MUSCLE_PARAMETER_MAX.get(key, math.inf):
                raise ModelError(
                    f"{where} in {self.file}: non-physical {key} {v:g} (at most "
                    f"{_MUSCLE_PARAMETER_MAX[key]:g}: {_MUSCLE_PARAMETER_WHY[key]})")
            out[key] = v
        out["properties"] = {}
        for key in _MUSCLE_PROPERTIES:
            v = self.scalar(el, key, where, required=False)
            if v is not None:
                out["properties"][key] = v
        out["path"] = path
        return out

    def _point_coordinate(self, p, tag3, tag4, where, leg_coords):
        ref = self.text(p, tag3, where, required=False)
        if ref is None:
            ref = self.text(p, tag4, where, required=False)
        if ref is None:
            raise ModelError(f"{where} in {self.file}: missing <{tag3}> / <{tag4}>")
        cname = _last(ref)
        if cname not in leg_coords:
            raise ModelError(
                f"{where} in {self.file}: coordinate '{cname}' is not a right-leg coordinate")
        return cname

    def path_point(self, p, mwhere, leg_coords):
        pname = p.get("name")
        where = f"{mwhere} path point '{pname}'"
        body = self.text(p, "body", where, required=False)             # OpenSim 3.x
        if body is None:
            body = self.text(p, "socket_parent_frame", where, required=False)   # OpenSim 4.0
        if body is None:
            raise ModelError(f"{where} in {self.file}: missing <body> / <socket_parent_frame>")
        body = _last(body)
        if body not in _LEG_BODIES:
            raise ModelError(
                f"{where} in {self.file} is on body '{body}', which is not in the right-leg "
                f"chain {list(_LEG_BODIES)}")
        out = {"name": pname, "body": _short(body)}
        if p.tag == "PathPoint":
            out.update(kind="fixed", location=self.vec(p, "location", where))
        elif p.tag == "ConditionalPathPoint":
            lo, hi = self.vec(p, "range", where, 2)
            if not lo <= hi:
                raise ModelError(f"{where} in {self.file}: empty range [{lo}, {hi}]")
            out.update(kind="conditional", location=self.vec(p, "location", where),
                       coordinate=self._point_coordinate(
                           p, "coordinate", "socket_coordinate", where, leg_coords),
                       range=[lo, hi])
        elif p.tag == "MovingPathPoint":
            # The static <location> of a MovingPathPoint is unused (model-data.md §6).
            out["kind"] = "moving"
            for c in "xyz":
                out[c] = {
                    "coordinate": self._point_coordinate(
                        p, f"{c}_coordinate", f"socket_{c}_coordinate", where, leg_coords),
                    "function": self.function_of(p, f"{c}_location", f"{where} {c}_location"),
                }
        else:
            raise ModelError(f"{where} in {self.file}: unsupported path point type <{p.tag}>")
        return out

    # -- the whole model ---------------------------------------------------------------
    def read(self, muscles):
        gravity = self.vec(self.model, "gravity", "model")

        body_els = self.body_elements()
        bodies = {}
        for name in _LEG_BODIES:
            if name not in body_els:
                raise ModelError(f"body '{name}' not found in {self.file}")
            bodies[_short(name)] = self.body(body_els[name], name)

        joint_els = self.joint_elements(body_els)
        joints = {}
        for jname, parent, child, key in _LEG_JOINTS:
            if jname not in joint_els:
                raise ModelError(f"joint '{jname}' not found in {self.file}")
            joints[key] = self.joint(jname, joint_els[jname], parent, child)
        leg_coords = {c for j in joints.values() for c in j["coordinates"]}
        self.check_constraints(leg_coords)

        forceset = self.model.find("ForceSet/objects")
        forces = {} if forceset is None else {f.get("name"): f for f in forceset}
        names = DEFAULT_MUSCLES if muscles is None else muscles
        if isinstance(names, str):
            names = [names]
        out_muscles = {n: self.muscle(n, forces, leg_coords) for n in names}

        # The output must carry the model's credits and licence (CC BY 3.0 asks for credit).
        credits = (self.model.findtext("credits") or "").strip()
        if not any(m in credits.lower() for m in _LICENSE_MARKERS):
            raise ModelError(
                f"the <credits> of {self.file} do not state the CC BY 3.0 licence of the "
                "gait2392 family; not converting a model of unknown licence")

        return {
            "format": FORMAT,
            "source": {"file": self.file, "sha256": self.sha256,
                       "document_version": self.version,
                       "model_name": self.model.get("name"),
                       "credits": credits, "license": LICENSE},
            "gravity": gravity,
            "bodies": bodies,
            "joints": joints,
            "muscles": out_muscles,
        }


def read_osim(path, muscles=None):
    """Read the right leg of a gait2392-family OpenSim model.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.osim`` file (OpenSim 3.x or 4.0 XML).
    muscles : iterable of str, optional
        Muscle names as in the file (e.g. ``"soleus_r"``). ``None`` means the 21 muscles of
        ``DEFAULT_MUSCLES`` (model-data.md §5).

    Returns
    -------
    dict
        The rider description; see the module docstring for the schema. JSON-serialisable.

    Raises
    ------
    ValueError
        Malformed XML, another model family, a missing body, joint or muscle, an unsupported
        function or path element, or a non-physical value. The message names the element.
    """
    return _Reader(path).read(muscles)


def write_rider_json(model_dict, path):
    """Write ``model_dict`` to ``path`` as JSON: sorted keys, indent 1, floats as ``json`` writes
    them (shortest repr, which reads back to the same double), and a final newline."""
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        json.dump(model_dict, f, sort_keys=True, indent=1, allow_nan=False)
        f.write("\n")


def main(argv=None):
    """Command line: ``python -m chainopt.osim IN.osim OUT.json [--muscles a,b,...]``."""
    parser = argparse.ArgumentParser(
        prog="python -m chainopt.osim",
        description="Convert the right leg of a gait2392-family OpenSim model to chainopt's "
                    "rider JSON (" + FORMAT + ").")
    parser.add_argument("input", help="OpenSim model file (.osim)")
    parser.add_argument("output", help="JSON file to write")
    parser.add_argument("--muscles", default=None,
                        help="comma-separated muscle names (default: the 21 of DEFAULT_MUSCLES)")
    args = parser.parse_args(argv)
    muscles = None if args.muscles is None else [m for m in args.muscles.split(",") if m]
    try:
        model = read_osim(args.input, muscles)
    except (ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    write_rider_json(model, args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
