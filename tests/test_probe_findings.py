"""Regression tests of the bad-input probe's findings (docs/reliability.md, tools/bad_input_probe.py):
CLI input files, study checkpoints, Rider model and wraps, angles, cadences, the study
functions' own arguments and the type checks of SimResult / Rider arguments."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

import chainopt as c
from chainopt import export, joint_ranges, parallel, study
from chainopt.cli import main
from chainopt.errors import CheckpointError, ModelError

R = c.Rider.default()
CIRC = c.Chainring.circular()


def run_cli(capsys, *argv):
    """(exit status, stderr) of ``chainopt ARGV``; usage errors of argparse raise SystemExit."""
    try:
        rc = main(list(argv))
    except SystemExit as exc:
        rc = exc.code
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return rc, err


def one_error_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("chainopt: error: "), err
    return lines[0]


# ------------------------------------------------------------------ 1, 2: CLI input files
RESULT_CASES = [
    ("a JSON list", '["free"]', ["holds a JSON list", "not an object"]),
    ("truncated JSON", '{"free": {"x": [0.1,', ["not valid JSON"]),
    ("arm not an object", '{"free": 5}', ["arm 'free'", "JSON int"]),
    ("x null", '{"free": {"x": null}}', ["free.x must be a list"]),
    ("x of 3 values", '{"free": {"x": [1, 2, 3]}}', ["free.x must be a list", "3 entries"]),
    ("x of strings", '{"free": {"x": ["a", "b"]}}', ["free.x must be a list"]),
    ("no arm", '{"circular": {"x": []}}', ["no arm 'free'"]),
    ("x outside the bounds", json.dumps({"free": {"x": [99.0] * 45}}), ["not a usable design"]),
]


@pytest.mark.parametrize("name,content,keys", RESULT_CASES, ids=[c[0] for c in RESULT_CASES])
def test_from_result_file_problems_name_the_file(tmp_path, capsys, monkeypatch, name, content,
                                                 keys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "r.json").write_text(content)
    rc, err = run_cli(capsys, "simulate", "--cycles", "1", "--no-plot", "--from-result", "r.json")
    line = one_error_line(err)
    assert rc == 2
    assert "--from-result 'r.json'" in line
    for k in keys:
        assert k in line, line


def test_from_result_binary_file(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "r.json").write_bytes(bytes(range(256)))
    rc, err = run_cli(capsys, "simulate", "--cycles", "1", "--no-plot", "--from-result", "r.json")
    line = one_error_line(err)
    assert rc == 2 and "'r.json'" in line and "not a text file" in line


def test_compare_start_json_list(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "l.json").write_text('["circular"]')
    rc, err = run_cli(capsys, "compare", "--budget", "1", "--threads", "1", "--out", "o",
                      "--start", "l.json")
    line = one_error_line(err)
    assert rc == 2 and "--start 'l.json'" in line and "not an object" in line


def _outline_file(path, **kw):
    np.savetxt(path, c.paper_optimum(90).outline(90) * 1e3, **kw)


RING_FILE_CASES = [
    ("semicolon", lambda p: _outline_file(p, delimiter=";"), ["semicolon-separated"]),
    ("header without #", lambda p: p.write_text("x,y\n85,0\n0,85\n-85,0\n0,-85\n"),
     ["'x,y' is not numbers", "'#'"]),
    ("binary", lambda p: p.write_bytes(bytes(range(256)) * 8), ["not a text file"]),
    ("empty", lambda p: p.write_text(""), ["holds no points"]),
    ("NaN", lambda p: p.write_text("85,0\n0,nan\n-85,0\n0,-85\n"), ["not finite"]),
    ("3 points", lambda p: p.write_text("85,0\n0,85\n-85,0\n"), ["points"]),
]


@pytest.mark.parametrize("name,make,keys", RING_FILE_CASES, ids=[c[0] for c in RING_FILE_CASES])
def test_compare_rings_file_problems_name_the_file(tmp_path, capsys, monkeypatch, name, make,
                                                   keys):
    monkeypatch.chdir(tmp_path)
    make(tmp_path / "f.csv")
    rc, err = run_cli(capsys, "compare", "--budget", "1", "--threads", "1", "--out", "o",
                      "--rings", "f.csv")
    line = one_error_line(err)
    assert rc == 2 and "--rings f.csv" in line, line
    for k in keys:
        assert k in line, line
    # the API names the file too
    with pytest.raises(ValueError, match=r"f\.csv"):
        c.Chainring.from_file("f.csv")


def test_compare_rings_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    os.mkdir("d.csv")
    rc, err = run_cli(capsys, "compare", "--budget", "1", "--threads", "1", "--out", "o",
                      "--rings", "d.csv")
    assert rc == 2 and "d.csv" in one_error_line(err)


def test_from_file_still_reads_comma_and_whitespace(tmp_path):
    _outline_file(tmp_path / "a.csv", delimiter=",")
    _outline_file(tmp_path / "b.txt")
    _outline_file(tmp_path / "h.csv", delimiter=",", header="x,y")  # '#'-marked header
    ratios = [c.Chainring.from_file(tmp_path / f).ratio for f in ("a.csv", "b.txt", "h.csv")]
    assert ratios == pytest.approx([1.29] * 3, abs=2e-3)


# ------------------------------------------------------------------ 3: study checkpoints
REPRO = ["reproduce", "--cadences", "90", "--budget", "1", "--seeds", "1", "--no-sensitivity",
         "--threads", "1", "--out", "rp", "--resume"]


@pytest.mark.parametrize("content,key", [
    ('{"cadence_rpm": 90}', "has no 'circular'"),
    ('{"cadence_rpm": 90, "circ', "not valid JSON"),
    ('[1, 2]', "JSON list"),
    ('{"cadence_rpm": 60, "circular": {}, "free": {}, "circular_first": {}}', "cadence_rpm 60"),
    ('{"cadence_rpm": 90, "circular": 5, "free": {}, "circular_first": {}}', "arm 'circular'"),
    ('{"cadence_rpm": 90, "circular": {"ring_mode": "circular"}, "free": {}, '
     '"circular_first": {}}', "arm 'circular' has no 'x'"),
])
def test_reproduce_resume_rejects_a_bad_study_checkpoint(tmp_path, capsys, monkeypatch,
                                                         content, key):
    monkeypatch.chdir(tmp_path)
    os.makedirs("rp/checkpoints")
    path = os.path.join("rp", "checkpoints", "ring-90rpm-seed0.json")
    with open(path, "w") as fh:
        fh.write(content)
    rc, err = run_cli(capsys, *REPRO)
    line = one_error_line(err)
    assert rc == 1 and "ring-90rpm-seed0.json" in line and key in line, line
    with pytest.raises(CheckpointError, match="ring-90rpm-seed0.json"):
        study._load_study_checkpoint(path, 90.0)


def test_study_checkpoint_round_trip(tmp_path):
    kw = dict(method="sa", max_evals=2, seed=0, cycles=1, threads=1, progress=False)
    st = study._checkpointed_study(R, 90.0, str(tmp_path), "t", False, **kw)
    back = study._checkpointed_study(R, 90.0, str(tmp_path), "t", True, **kw)
    for arm in ("circular", "free", "circular_first"):
        a, b = getattr(st, arm), getattr(back, arm)
        assert np.array_equal(a.x, b.x) and a.mean_crank_power == b.mean_crank_power
        assert a.nfev == b.nfev
    with pytest.raises(CheckpointError, match="cadence_rpm 90.0, not 60.0"):
        study._load_study_checkpoint(str(tmp_path / "t.json"), 60.0)


# ------------------------------------------------------------------ 4: Rider model and wraps
def test_rider_model_structure_is_checked():
    with pytest.raises(ModelError, match="has no entry 'joints', 'bodies'"):
        c.Rider(model={"muscles": {}})
    m = json.loads(json.dumps(R.model))
    del m["muscles"]["soleus_r"]["path"]
    with pytest.raises(ModelError, match=r"model\['muscles'\]\['soleus_r'\] has no field 'path'"):
        c.Rider(model=m)
    m = json.loads(json.dumps(R.model))
    del m["muscles"]["vas_lat_r"]
    with pytest.raises(ModelError, match="has no muscle 'vas_lat_r'"):
        c.Rider(model=m)
    m = json.loads(json.dumps(R.model))
    del m["joints"]["knee"]["translations"]
    with pytest.raises(ModelError, match=r"model\['joints'\]\['knee'\] has no field"):
        c.Rider(model=m)
    with pytest.raises(TypeError, match="model must be a dict"):  # unchanged
        c.Rider(model={})


@pytest.mark.parametrize("wraps,exc,pattern", [
    ({"vas_med_r": 1}, TypeError, r"wraps\['vas_med_r'\] must be a dict"),
    ({"nonexistent_muscle": {}}, ValueError, r"wraps\['nonexistent_muscle'\]: no such muscle"),
    ({"psoas_r": {"center": [0, 0]}}, ValueError, "missing field.*'radius', 'side'"),
    ({"psoas_r": {"center": [0, 0], "radius": 0.03, "side": 2}}, ValueError, "side.*-1"),
    ({"psoas_r": {"center": [0, 0], "radius": -1, "side": 1}}, ValueError, "radius"),
    ({"psoas_r": {"center": [0], "radius": 0.03, "side": 1}}, ValueError, "center"),
    ({"psoas_r": {"center": [0, 0], "radius": 0.03, "side": 1, "colour": 1}}, ValueError,
     "unknown field.*'colour'"),
    ({"psoas_r": {"center": [0, 0], "radius": 0.03, "side": 1, "removed_points": ["zz"]}},
     ValueError, "'zz' is not a path point of psoas_r"),
    ({"psoas_r": {"center": [0, 0], "radius": 0.03, "side": 1, "removed_points": "P2"}},
     TypeError, "removed_points"),
])
def test_rider_wraps_are_checked(wraps, exc, pattern):
    with pytest.raises(exc, match=pattern):
        c.Rider.default(wraps=wraps)


def test_rider_wraps_default_and_edited_copy_accepted():
    w = dict(R.wraps)
    assert set(w) == {"iliacus_r", "psoas_r", "glut_max1_r", "glut_max2_r", "glut_max3_r"}
    w["psoas_r"] = {**w["psoas_r"], "radius": 0.031}
    assert c.Rider.default(wraps=w).wraps["psoas_r"]["radius"] == 0.031
    assert c.Rider.default(wraps={}).wraps == {}
    assert "replaces" in c.Rider.__doc__


# ------------------------------------------------------------------ 5: angles
@pytest.mark.parametrize("call", [
    lambda: c.paper_optimum(90).crank_motion(0.1, 90, theta0_deg=1e20),
    lambda: export.tooth_layout(c.paper_optimum(90), first_seat_deg=1e20),
    lambda: export.export_svg(CIRC, "x.svg", bcd_mm=100, bolt_offset_deg=1e20),
    lambda: export.export_dxf(CIRC, "x.dxf", first_seat_deg=-1e20),
], ids=["theta0_deg", "first_seat_deg", "bolt_offset_deg", "dxf first_seat_deg"])
def test_huge_angles_rejected(tmp_path, monkeypatch, call):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match="too large to name a direction"):
        call()
    assert not os.listdir(tmp_path)


def test_angles_reduce_mod_360():
    ring = c.paper_optimum(90)
    a = export.tooth_layout(ring, first_seat_deg=30.0)
    b = export.tooth_layout(ring, first_seat_deg=30.0 + 360.0 * 7)
    assert np.array_equal(a["seats_mm"], b["seats_mm"]) and b["first_seat_deg"] == 30.0
    t = np.array([0.05, 0.3])
    th, w, al = ring.crank_motion(t, 90, theta0_deg=30.0)
    th2, w2, al2 = ring.crank_motion(t, 90, theta0_deg=30.0 + 720.0)
    assert np.array_equal(w, w2) and np.array_equal(al, al2)
    assert th2 - th == pytest.approx(4 * math.pi, abs=1e-12)  # theta stays unwrapped


# ------------------------------------------------------------------ 6: cadences
@pytest.mark.parametrize("rpm,pattern", [(1e308, r"cadence_rpm must be <= 400"),
                                         (400.0001, r"cadence_rpm must be <= 400"),
                                         (1e-308, r"cadence_rpm must be >= CADENCE_MIN_RPM"),
                                         (0.0, r"cadence_rpm must be > 0")])
def test_kinematics_cadence_bounds(rpm, pattern):
    for call in (lambda: CIRC.crank_kinematics(rpm), lambda: CIRC.crank_motion(0.1, rpm),
                 lambda: CIRC.crank_time(1.0, rpm), lambda: CIRC.summary(rpm)):
        with pytest.raises(ValueError, match=pattern):
            call()


def test_kinematics_at_the_cadence_bounds():
    from chainopt.chainring import CADENCE_MAX_RPM, CADENCE_MIN_RPM

    for rpm in (CADENCE_MIN_RPM, CADENCE_MAX_RPM):
        assert CIRC.crank_kinematics(rpm).period == pytest.approx(60.0 / rpm, rel=1e-12)


def test_ring_cli_huge_cadence(capsys):
    rc, err = run_cli(capsys, "ring", "--cadence", "1e308")
    assert rc == 2 and "cadence_rpm" in one_error_line(err)


# ------------------------------------------------------------------ 7, 8: study arguments
REP = dict(max_evals=1, seeds=1, sensitivity=(), cycles=1, threads=1, out="rp")


@pytest.mark.parametrize("kw,exc,pattern", [
    (dict(cadences=[]), ValueError, "cadences must not be empty"),
    (dict(cadences=90), TypeError, "cadences must be a sequence"),
    (dict(cadences=["90"]), TypeError, r"cadences\[0\] must be a real number"),
    (dict(cadences=[90, 500]), ValueError, r"cadences\[1\] must be <= 400"),
    (dict(cadences=[90, 90]), ValueError, "cadences must not repeat"),
    (dict(cadences=[90], seeds=1.5), TypeError, "seeds must be an integer, got 1.5"),
    (dict(cadences=[90], seeds="abc"), TypeError, "seeds must be an integer"),
    (dict(cadences=[90], seeds=[1]), TypeError, "seeds must be an integer"),
    (dict(cadences=[90], seeds=0), ValueError, "seeds must be >= 1"),
    (dict(cadences=[90], sensitivity="x"), TypeError, "sensitivity must be a sequence"),
    (dict(cadences=[90], sensitivity=[-1]), ValueError, r"sensitivity\[0\] must be > 0"),
    (dict(cadences=[90], max_evals="1"), TypeError, "max_evals must be an integer"),
    (dict(cadences=[90], quick=1), TypeError, "quick must be True or False"),
    (dict(cadences=[90], out=5), TypeError, "out must be a folder name"),
])
def test_reproduce_checks_its_arguments_first(tmp_path, monkeypatch, kw, exc, pattern):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(exc, match=pattern):
        study.reproduce(R, **{**REP, **kw})
    assert not os.path.exists("rp")


def test_study_functions_check_their_arguments():
    with pytest.raises(TypeError, match=r"factors\[0\] must be a real number"):
        study.time_constant_sensitivity(R, factors=["a"], max_evals=1)
    with pytest.raises(TypeError, match="factors must be a sequence"):
        study.time_constant_sensitivity(R, factors=5, max_evals=1)
    with pytest.raises(ValueError, match="factors must not be empty"):
        study.time_constant_sensitivity(R, factors=[], max_evals=1)
    with pytest.raises(TypeError, match="seeds must be a sequence"):
        study.robustness(R, seeds=5, max_evals=1)
    with pytest.raises(TypeError, match=r"seeds\[0\] must be an integer"):
        study.robustness(R, seeds=[0.5], max_evals=1)
    with pytest.raises(TypeError, match="rider must be a chainopt.Rider or None"):
        study.optimal_ring("R", max_evals=1)


@pytest.mark.parametrize("args,kw,exc,pattern", [
    ((5,), {}, TypeError, "ring_list must be a sequence"),
    (([CIRC],), {}, TypeError, r"ring_list\[0\] must be a \(key, Chainring\) pair"),
    (([],), {}, ValueError, "ring_list must not be empty"),
    (([("c", CIRC)],), dict(start="x"), TypeError, "start must be a chainopt.Excitation"),
    (([("c", CIRC)],), dict(budget="1"), TypeError, "budget must be an integer, got '1'"),
    (([("c", CIRC)],), dict(budget=-1), ValueError, "budget must be >= 1, got -1"),
    (([("c", CIRC)],), dict(base_budget=0), ValueError, "base_budget must be >= 1"),
    (([("c", CIRC)],), dict(ring_method=5), TypeError, "ring_method must be a str"),
])
def test_compare_rings_checks_its_arguments_first(monkeypatch, args, kw, exc, pattern):
    def no_optimization(*a, **k):
        raise AssertionError("an optimization ran before the arguments were checked")

    monkeypatch.setattr(study, "optimize", no_optimization)
    with pytest.raises(exc, match=pattern):
        study.compare_rings(R, *args, 90, **{"budget": 1, "threads": 1, **kw})


def test_compare_cli_budget_named(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, err = run_cli(capsys, "compare", "--budget", "-1", "--threads", "1", "--out", "o")
    line = one_error_line(err)
    assert rc == 2 and "budget must be >= 1, got -1" in line


# ------------------------------------------------------------------ 9: SimResult / Rider types
def test_sim_result_and_rider_arguments_typed():
    with pytest.raises(TypeError, match="res must be a chainopt.SimResult"):
        joint_ranges.compare(5)
    with pytest.raises(TypeError, match="res must be a chainopt.SimResult"):
        joint_ranges.inside("x")
    with pytest.raises(TypeError, match="rider must be a chainopt.Rider"):
        joint_ranges.kinematic_bound("R")
    with pytest.raises(TypeError, match="res must be a chainopt.SimResult"):
        study.knee_loads(5)
    with pytest.raises(TypeError, match="angles_deg must be real numbers"):
        joint_ranges.violation("x")
    with pytest.raises(ValueError, match=r"angles_deg must have shape \(\.\.\., 3\)"):
        joint_ranges.violation([1.0, 2.0])
    with pytest.raises(ValueError, match=r"env must have a 'ankle' entry"):
        joint_ranges.violation([0.0, 30.0, 0.0], env={"knee": (20, 113)})
    assert np.isnan(joint_ranges.violation([0.0, np.nan, 0.0]))


# ------------------------------------------------------------------ 10: conversions
def test_conversions_name_the_argument(tmp_path):
    with pytest.raises(TypeError, match="crank_angle must be a real number, got 'abc'"):
        R.joint_angles("abc", 0)
    with pytest.raises(TypeError, match="pedal_angle must be a real number"):
        R.joint_angles(0.0, None)
    with pytest.raises(TypeError, match="teeth must be a real number, got 'x'"):
        export.check_teeth("x")
    with pytest.raises(TypeError, match="teeth must be a real number, got None"):
        export.check_teeth(None)
    assert export.check_teeth(42.2) == 42
    with pytest.raises(TypeError, match=r"cadence_rpm must be one of 60, 90, 120.*\[90\]"):
        c.paper_optimum([90])
    with pytest.raises(TypeError, match=r"task\['excitation'\].*excitation vector"):
        parallel.simulate_task({"excitation": "abc"})
    with pytest.raises(TypeError, match=r"task\['ring'\] must be a chainopt.Chainring"):
        parallel.simulate_task({"ring": "circular"})
    from chainopt.excitation import load_emg_timing

    p = tmp_path / "l.json"
    p.write_text("[1]")
    with pytest.raises(ValueError, match=r"l\.json: holds a JSON list.*'groups'"):
        load_emg_timing(p)
    p.write_text("{")
    with pytest.raises(ValueError, match=r"l\.json: not valid JSON"):
        load_emg_timing(p)
    d = load_emg_timing()
    d["groups"]["SAR"] = 5
    p.write_text(json.dumps(d))
    with pytest.raises(ValueError, match=r"groups\['SAR'\] must be an object"):
        load_emg_timing(p)
