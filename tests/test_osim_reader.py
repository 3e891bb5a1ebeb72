"""Tests of chainopt.osim, the OpenSim gait2392 reader.

The model files are read from ``../shared/reference/opensim-models/`` relative to the
repository root.  gait2392_simbody.osim falls back to the verbatim copy shipped in
``python/chainopt/data/`` (same sha256), so the tests on it always run; those that need another
reference model (the OpenSim 4.0 gait2392, other model families) are skipped when that folder is
absent.
"""

import importlib.util
import json
import math
import os
import xml.etree.ElementTree as ET

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
REF = os.path.join(REPO, "..", "shared", "reference", "opensim-models")
SHIPPED = os.path.join(REPO, "python", "chainopt", "data", "gait2392_simbody.osim")
SIMBODY = os.path.join(REF, "gait2392_simbody.osim")              # OpenSim 3.x format
if not os.path.exists(SIMBODY):
    SIMBODY = SHIPPED
THELEN = os.path.join(REF, "gait2392_thelen2003muscle.osim")      # OpenSim 4.0 format
RIDER_JSON = os.path.join(REPO, "python", "chainopt", "data", "gait2392_rider.json")
OSIM_SOURCE = os.path.join(REPO, "python", "chainopt", "osim.py")


def _import_osim():
    """The reader from the source tree, ``python/chainopt/osim.py``, loaded as a file.

    osim.py needs only the standard library, so this works without building or installing
    chainopt, and it tests the source even when another chainopt is installed or imported.
    """
    spec = importlib.util.spec_from_file_location("chainopt_osim_source", OSIM_SOURCE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


osim = _import_osim()

needs_ref = pytest.mark.skipif(
    not os.path.isdir(REF), reason="reference models (../shared/reference/opensim-models) absent")

# sha256 of the reference copies (opensim-models PROVENANCE.md).
SHA256 = {
    "gait2392_simbody.osim": "1b76ecb0444ae54c9e262e04d4def7ca58ce4a1b8157cdf1c39431ad49b6c177",
    "gait2392_thelen2003muscle.osim":
        "3af1ca20aa87bc88b0b8cd54f2504331afa2aa03537cc868f1175fa1f50f3c0f",
}


@pytest.fixture(scope="module")
def simbody():
    return osim.read_osim(SIMBODY)


@pytest.fixture(scope="module")
def thelen():
    return osim.read_osim(THELEN)


def _differences(a, b, path="", tol=1e-12):
    """Paths at which two JSON-like values differ (numbers to ``tol``, relative or absolute)."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{path}.{k}" for k in set(a) ^ set(b)]
        for k in set(a) & set(b):
            out += _differences(a[k], b[k], f"{path}.{k}", tol)
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path} (length {len(a)} vs {len(b)})"]
        return [d for i, (x, y) in enumerate(zip(a, b))
                for d in _differences(x, y, f"{path}[{i}]", tol)]
    if isinstance(a, float) or isinstance(b, float):
        ok = (isinstance(a, (int, float)) and isinstance(b, (int, float))
              and math.isclose(a, b, rel_tol=tol, abs_tol=tol))
        return [] if ok else [path]
    return [] if a == b else [path]


# -- the two formats agree ------------------------------------------------------------------

@needs_ref
def test_both_formats_give_the_same_right_leg(simbody, thelen):
    # model-data.md §0 item 1: identical for the right leg. The known differences (pelvis_ty
    # default, the unused <location> of MovingPathPoints, left-side fixes) are not in the dict,
    # so only the description of the source may differ.
    diffs = _differences(simbody, thelen)
    assert sorted(diffs) == [".source.credits", ".source.document_version", ".source.file",
                             ".source.sha256"]
    # The credits are the same text; the 4.0 file has it on one line.
    assert " ".join(simbody["source"]["credits"].split()) == \
        " ".join(thelen["source"]["credits"].split())
    assert simbody["source"]["document_version"] == "20303"
    assert thelen["source"]["document_version"] == "40000"


@pytest.mark.parametrize("path", [SIMBODY, pytest.param(THELEN, marks=needs_ref)])
def test_source_description(path):
    d = osim.read_osim(path)
    src = d["source"]
    assert src["file"] == os.path.basename(path)
    assert src["sha256"] == SHA256[src["file"]]
    assert src["model_name"] == "3DGaitModel2392"
    assert src["credits"].startswith("Delp S.L., Loan J.P., Hoy M.G., Zajac F.E.")
    assert "CCBY 3.0" in src["credits"]
    assert src["license"] == "Creative Commons Attribution 3.0 (CC BY 3.0)"
    assert d["format"] == "chainopt-rider/1"


# -- the values are the file's (model-data.md §3-§6) ------------------------------------------

def test_bodies_joints_and_muscles_match_the_notes(simbody):
    d = simbody
    assert d["gravity"] == [0.0, -9.80665, 0.0]
    assert set(d["bodies"]) == {"pelvis", "femur", "tibia", "talus", "calcn", "toes"}
    assert d["bodies"]["femur"] == {"name": "femur_r", "mass": 9.3014, "com": [0.0, -0.17, 0.0],
                                    "inertia": [0.1339, 0.0351, 0.1412, 0.0, 0.0, 0.0]}
    assert d["bodies"]["toes"]["inertia"] == [0.0001, 0.0002, 0.0001, 0.0, 0.0, 0.0]

    hip = d["joints"]["hip"]
    assert (hip["parent"], hip["child"], hip["coordinate"]) == ("pelvis", "femur", "hip_flexion_r")
    assert hip["location_in_parent"] == [-0.0707, -0.0661, 0.0835]
    assert hip["range"] == [-2.0943951, 2.0943951]
    assert [a["coordinate"] for a in hip["rotation_axes"]] == \
        ["hip_flexion_r", "hip_adduction_r", "hip_rotation_r"]
    assert hip["rotation_axes"][0] == {"axis": [0.0, 0.0, 1.0], "coordinate": "hip_flexion_r",
                                       "function": {"type": "linear", "coefficients": [1.0, 0.0]}}
    knee = d["joints"]["knee"]
    assert knee["range"] == [-2.0943951, 0.17453293]
    assert knee["translations"][1]["function"] == {
        "type": "simm_spline",
        "x": [-2.0944, -1.22173, -0.523599, -0.349066, -0.174533, 0.159149, 2.0944],
        "y": [-0.4226, -0.4082, -0.399, -0.3976, -0.3966, -0.395264, -0.396]}
    assert d["joints"]["ankle"]["rotation_axes"][0]["axis"] == \
        [-0.10501355, -0.17402245, 0.97912632]
    assert d["joints"]["ankle"]["location_in_parent"] == [0.0, -0.43, 0.0]
    assert d["joints"]["subtalar"]["coordinate"] == "subtalar_angle_r"
    assert d["joints"]["mtp"]["location_in_parent"] == [0.1788, -0.002, 0.00108]

    assert list(d["muscles"]) == list(osim.DEFAULT_MUSCLES) and len(d["muscles"]) == 21
    sol = d["muscles"]["soleus_r"]
    assert (sol["max_isometric_force"], sol["optimal_fiber_length"], sol["tendon_slack_length"],
            sol["pennation_angle_at_optimal"], sol["max_contraction_velocity"]) == \
        (3549.0, 0.05, 0.25, 0.43633231, 10.0)
    assert sol["class"] == "Thelen2003Muscle"
    assert sol["properties"]["activation_time_constant"] == 0.01
    assert sol["path"] == [
        {"name": "soleus_r-P1", "body": "tibia", "kind": "fixed",
         "location": [-0.0024, -0.1533, 0.0071]},
        {"name": "soleus_r-P2", "body": "calcn", "kind": "fixed",
         "location": [0.0, 0.031, -0.0053]}]
    kinds = [p["kind"] for m in d["muscles"].values() for p in m["path"]]
    assert kinds.count("conditional") == 12      # model-data.md §0 item 2
    assert kinds.count("moving") == 4            # the quadriceps insertions, §6.1
    rf = d["muscles"]["rect_fem_r"]["path"]
    assert rf[1] == {"name": "rect_fem_r-P2", "body": "femur", "kind": "conditional",
                     "location": [0.0334, -0.403, 0.0019], "coordinate": "knee_angle_r",
                     "range": [-2.61799, -1.45997]}
    assert rf[2]["kind"] == "moving" and "location" not in rf[2]
    assert rf[2]["z"] == {"coordinate": "knee_angle_r",
                          "function": {"type": "simm_spline", "x": [-2.0944, 0.1745],
                                       "y": [0.0014, 0.0014]}}


def test_muscle_selection(simbody):
    d = osim.read_osim(SIMBODY, muscles=["tib_ant_r", "glut_med1_r"])
    assert list(d["muscles"]) == ["tib_ant_r", "glut_med1_r"]
    assert d["muscles"]["tib_ant_r"] == simbody["muscles"]["tib_ant_r"]


def test_committed_json_is_up_to_date(simbody, tmp_path):
    with open(RIDER_JSON, encoding="utf-8") as f:
        committed = json.load(f)
    assert committed == json.loads(json.dumps(simbody))
    out = tmp_path / "rider.json"
    osim.write_rider_json(simbody, out)
    with open(RIDER_JSON, encoding="utf-8") as f:
        assert out.read_text(encoding="utf-8") == f.read()


def test_command_line(tmp_path, capsys):
    out = tmp_path / "out.json"
    assert osim.main([SIMBODY, str(out), "--muscles", "soleus_r,tib_ant_r"]) == 0
    d = json.loads(out.read_text(encoding="utf-8"))
    assert sorted(d["muscles"]) == ["soleus_r", "tib_ant_r"]
    assert osim.main([str(tmp_path / "missing.osim"), str(out)]) == 1
    assert "missing.osim" in capsys.readouterr().err


def test_json_round_trip_is_exact(tmp_path):
    d = {"b": [0.1, 1e-17, -2.0944], "a": {"x": 0.033, "n": None}}
    osim.write_rider_json(d, tmp_path / "r.json")
    text = (tmp_path / "r.json").read_text(encoding="utf-8")
    assert json.loads(text) == d
    assert text.index('"a"') < text.index('"b"') and text.endswith("}\n")


# -- errors ---------------------------------------------------------------------------------

def test_truncated_xml(tmp_path):
    bad = tmp_path / "truncated.osim"
    bad.write_text('<?xml version="1.0"?>\n<OpenSimDocument Version="40000">\n'
                   '  <Model name="m">\n    <BodySet>\n      <objects>\n        <Body name="pel',
                   encoding="utf-8")
    with pytest.raises(ValueError, match=r"malformed XML in truncated\.osim"):
        osim.read_osim(bad)


def test_not_an_opensim_document(tmp_path):
    bad = tmp_path / "other.xml"
    bad.write_text("<Model name='x'/>", encoding="utf-8")
    with pytest.raises(ValueError, match=r"other\.xml is not an OpenSim model"):
        osim.read_osim(bad)


def _mutated(src, tmp_path, edit, name="mutated.osim"):
    """Write a copy of ``src`` with ``edit(model_element)`` applied; return its path."""
    tree = ET.parse(src)
    edit(tree.getroot().find("Model"))
    out = tmp_path / name
    tree.write(out, encoding="UTF-8", xml_declaration=True)
    return out


def _body(model, name):
    return next(b for b in model.iter("Body") if b.get("name") == name)


def _force(model, name):
    objs = model.find("ForceSet/objects")
    return objs, next(f for f in objs if f.get("name") == name)


@pytest.mark.parametrize("src", [SIMBODY, pytest.param(THELEN, marks=needs_ref)])
def test_missing_muscle(src, tmp_path):
    def drop(model):
        objs, el = _force(model, "soleus_r")
        objs.remove(el)
    path = _mutated(src, tmp_path, drop)
    with pytest.raises(ValueError, match=r"muscle 'soleus_r' not found in mutated\.osim"):
        osim.read_osim(path)


@pytest.mark.parametrize("src", [SIMBODY, pytest.param(THELEN, marks=needs_ref)])
def test_negative_mass(src, tmp_path):
    def negate(model):
        _body(model, "femur_r").find("mass").text = "-9.3014"
    path = _mutated(src, tmp_path, negate)
    with pytest.raises(ValueError, match=r"body 'femur_r'.*mass -9\.3014"):
        osim.read_osim(path)


@needs_ref
def test_missing_body_and_joint(tmp_path):
    def rename_body(model):
        _body(model, "talus_r").set("name", "astragalus_r")
    with pytest.raises(ValueError, match=r"body 'talus_r' not found"):
        osim.read_osim(_mutated(THELEN, tmp_path, rename_body, "a.osim"))

    def rename_joint(model):
        next(j for j in model.iter("CustomJoint") if j.get("name") == "knee_r").set("name", "k")
    with pytest.raises(ValueError, match=r"joint 'knee_r' not found"):
        osim.read_osim(_mutated(THELEN, tmp_path, rename_joint, "b.osim"))


@pytest.mark.parametrize("src", [SIMBODY, pytest.param(THELEN, marks=needs_ref)])
def test_zero_fiber_length(src, tmp_path):
    def zero(model):
        _force(model, "vas_lat_r")[1].find("optimal_fiber_length").text = "0"
    with pytest.raises(ValueError, match=r"muscle 'vas_lat_r'.*optimal_fiber_length 0\.0"):
        osim.read_osim(_mutated(src, tmp_path, zero))


def test_non_physical_inertia(tmp_path):
    def old_toes(model):   # the pre-2013 toe inertia (model-data.md §3)
        values = (("inertia_xx", "0.0001"), ("inertia_yy", "0.0002"), ("inertia_zz", "0.001"))
        for tag, v in values:
            _body(model, "toes_r").find(tag).text = v
    with pytest.raises(ValueError, match=r"body 'toes_r'.*non-physical inertia"):
        osim.read_osim(_mutated(SIMBODY, tmp_path, old_toes))


@pytest.mark.parametrize("src", [SIMBODY, pytest.param(THELEN, marks=needs_ref)])
def test_unknown_function_type(src, tmp_path):
    def gcv(model):
        for el in model.iter("SimmSpline"):
            el.tag = "GCVSpline"
            return
    with pytest.raises(ValueError, match=r"joint 'knee_r' TransformAxis 'translation1'.*"
                                         r"unsupported function type <GCVSpline>"):
        osim.read_osim(_mutated(src, tmp_path, gcv))


def test_spline_must_increase(tmp_path):
    def swap(model):
        _, el = _force(model, "vas_int_r")
        x = el.find(".//MovingPathPoint/x_location/SimmSpline/x")
        vals = x.text.split()
        vals[1], vals[2] = vals[2], vals[1]
        x.text = " ".join(vals)
    with pytest.raises(ValueError, match=r"muscle 'vas_int_r' path point 'vas_int_r-P4'.*"
                                         r"x must increase strictly"):
        osim.read_osim(_mutated(SIMBODY, tmp_path, swap))


@needs_ref
def test_another_model_family():
    # gait10dof18musc: PinJoint hip and ankle, lumped muscles (model-data.md §9).
    with pytest.raises(ValueError, match=r"joint 'hip_r' in gait10dof18musc\.osim is a PinJoint"):
        osim.read_osim(os.path.join(REF, "gait10dof18musc.osim"))
    # Rajagopal 2016: a different knee ("walker_knee_r") and wrapping.
    with pytest.raises(ValueError, match=r"joint 'knee_r' not found"):
        osim.read_osim(os.path.join(REF, "rajagopal-Rajagopal2016.osim"))
