"""The model-sensitivity study (chainopt.study.model_sensitivity) on a tiny budget: every
alternative builds the rider it names, the study's runs and gains, resuming from the saved
runs (and not reusing a run of other settings), the report and its figures, and the CLI."""

import json
import math
import os

import numpy as np
import pytest

import chainopt
from chainopt import model_study as M
from chainopt import report, study
from chainopt.cli import main
from chainopt.design import DesignSpace

TINY = {"starts": 1, "max_starts": 1, "round_evals": 2, "rtol": 1e-5}


@pytest.fixture(scope="module")
def rider():
    return chainopt.Rider.default()


def test_every_alternative_changes_only_what_it_names(rider):
    base = rider
    for name, alt in M.ALTERNATIVES.items():
        r = M.alternative_rider(name, base)
        changed = {f for f in ("hip_x", "hip_y", "pelvis_tilt_deg", "spindle_x", "tendon_strain",
                               "vmax", "passive", "conditional_blend_deg", "fiber_damping",
                               "tau_act", "tau_deact", "fv_curve", "fv_eccentric_max",
                               "wrap_slack", "activation", "rigid_tendon")
                   if getattr(r, f) != getattr(base, f)}
        if r.wraps != base.wraps:
            changed.add("wraps")
        assert changed, name
        ch = alt.changes(base) if callable(alt.changes) else alt.changes
        assert changed == set(ch), (name, changed)
        assert alt.source and alt.factor and alt.label
        assert alt.versus == "default" or alt.versus in M.ALTERNATIVES, name
    assert M.alternative_rider("default", base) is base
    # the saddle moves the hip 2 cm (1 cm) along the line through it and the crank centre
    for name, dz in (("saddle+2cm", 0.02), ("saddle+1cm", 0.01), ("saddle-2cm", -0.02)):
        up = M.alternative_rider(name, base)
        d0, d1 = math.hypot(base.hip_x, base.hip_y), math.hypot(up.hip_x, up.hip_y)
        assert d1 - d0 == pytest.approx(dz, abs=1e-12)
        assert math.atan2(up.hip_y, up.hip_x) == pytest.approx(
            math.atan2(base.hip_y, base.hip_x), abs=1e-12)
    # the eccentric plateau exists on a rational curve only: measured against that curve's row
    e = M.alternative_rider("ecc1.4", base)
    assert (e.fv_curve, e.fv_eccentric_max) == ("hill", 1.4)
    assert M.ALTERNATIVES["ecc1.4"].versus == "fv-hill"
    assert M.alternative_rider("fv-hill", base).fv_curve == "hill"
    t = M.alternative_rider("tau0.5", base)
    assert (t.tau_act, t.tau_deact) == (0.005, 0.01)
    with pytest.raises(ValueError, match="unknown alternative"):
        M.alternative_rider("no-such", base)


def test_wrap_slack_scaled_keeps_the_file_proportion_at_the_standing_pose(rider):
    """Rider(wrap_slack="scaled"): each actuator's fiber and tendon slack lengths scaled by
    its wrapped / unwrapped path length at q = 0, so that (lopt + lts) / L(0) is the file's."""
    s = rider.with_(wrap_slack="scaled")
    q0 = np.zeros(3)
    lw, ls = rider.mt_lengths(q0), rider.with_(wraps={}).mt_lengths(q0)
    np.testing.assert_array_equal(s.mt_lengths(q0), lw)  # the paths are the wrapped ones
    changed = []
    for a, b, w, st in zip(rider.actuator_parameters(), s.actuator_parameters(), lw, ls):
        assert (b["lopt"] + b["lts"]) / w == pytest.approx((a["lopt"] + a["lts"]) / st,
                                                           rel=1e-14)
        assert b["lopt"] / b["lts"] == pytest.approx(a["lopt"] / a["lts"], rel=1e-14)
        if b["lopt"] != a["lopt"]:
            changed.append(a["name"])
    assert changed == ["ILIACUS", "PSOAS"]  # the gluteal wraps are not engaged at q = 0
    # without wraps there is nothing to scale
    assert rider.with_(wraps={}, wrap_slack="scaled").actuator_parameters() == \
        rider.with_(wraps={}).actuator_parameters()


@pytest.fixture(scope="module")
def ms(rider, tmp_path_factory):
    ck = str(tmp_path_factory.mktemp("ms") / "ck")
    out = study.model_sensitivity(rider, alternatives=["default", "tendon5"],
                                  rings=("circular", "ellipse"), max_evals=4, cv_options=TINY,
                                  checkpoint_dir=ck)
    return out, ck


def test_study_runs_and_gains(ms):
    out, ck = ms
    assert [(r["alternative"], r["ring"]) for r in out["runs"]] == [
        ("default", "circular"), ("default", "ellipse"), ("tendon5", "circular"),
        ("tendon5", "ellipse")]
    for r in out["runs"]:
        assert math.isfinite(r["mean_crank_power_W"]) and r["nfev"] <= 4
        assert r["certificate"]["starts"] == 1
        assert os.path.exists(os.path.join(ck, f"{r['alternative']}-90rpm-{r['ring']}.json"))
    g = {x["alternative"]: x for x in out["gains"]}
    runs = {(r["alternative"], r["ring"]): r for r in out["runs"]}
    for n in ("default", "tendon5"):
        c, e = runs[(n, "circular")], runs[(n, "ellipse")]
        assert g[n]["circular_W"] == c["mean_crank_power_W"]
        assert g[n]["ellipse_gain_percent"] == pytest.approx(
            100 * (e["mean_crank_power_W"] / c["mean_crank_power_W"] - 1), rel=1e-12)
        assert g[n]["ellipse_ratio"] == e["ratio"] and g[n]["free_W"] is None
    # warm start: the alternative starts at the default rider's optimum of its ring
    for ring in ("circular", "ellipse"):
        assert runs[("tendon5", ring)]["settings"]["x0"] == runs[("default", ring)]["result"]["x"]
        assert "x0" not in runs[("default", ring)]["settings"]
        # one start cannot be certified (3 must agree): run again from the effort start
        retry = runs[("tendon5", ring)]["retry"]
        assert retry["kept"] in ("warm start", "effort start")
        assert math.isfinite(retry["warm_start_W"]) and math.isfinite(retry["effort_start_W"])
        assert runs[("default", ring)]["retry"] is None
    # a different rider: a different optimum
    assert runs[("tendon5", "circular")]["mean_crank_power_W"] != \
        runs[("default", "circular")]["mean_crank_power_W"]
    assert out["alternatives"]["tendon5"]["factor"] == "tendon strain at F0"


def test_study_resumes_from_saved_runs_of_the_same_settings(ms, rider, monkeypatch):
    out, ck = ms
    calls = []
    real = M.optimize

    def counted(*a, **k):
        calls.append(1)
        return real(*a, **k)

    monkeypatch.setattr(M, "optimize", counted)
    kw = dict(alternatives=["default", "tendon5"], rings=("circular", "ellipse"),
              max_evals=4, cv_options=TINY, checkpoint_dir=ck, resume=True)
    again = study.model_sensitivity(rider, **kw)
    assert calls == []
    assert [r["mean_crank_power_W"] for r in again["runs"]] == \
        [r["mean_crank_power_W"] for r in out["runs"]]
    # other settings: the saved run is not reused
    kw.update(alternatives=["default"], rings=("circular",), max_evals=3)
    study.model_sensitivity(rider, **kw)
    assert len(calls) == 1


def test_paper_anneal_on_a_tiny_budget(rider, tmp_path):
    a = study.paper_anneal(rider, 90.0, max_evals=12, threads=1)
    assert a["nfev"] <= 12 and math.isfinite(a["mean_crank_power_W"])
    assert a["ring"]["ratio"] >= 1.0 and len(a["x"]) == 45
    assert M.GOFFE_SA == {"ns": 20, "nt": 5, "rt": 0.85}
    # saved beside the runs, found by the report, and not run again on resume
    ck = str(tmp_path / "ck")
    s = M.saved_paper_anneal(ck, 90.0, 12, rider=rider, threads=1)
    assert os.path.exists(os.path.join(ck, "paper-anneal-12.json"))
    assert s["mean_crank_power_W"] == a["mean_crank_power_W"]  # one seed: the same run
    assert M.load_paper_anneals(ck) == [s]
    assert M.saved_paper_anneal(ck, 90.0, 12, rider=rider, threads=1) == s


def test_load_from_the_saved_runs(ms):
    out, ck = ms
    back = M.load_model_sensitivity(ck)
    assert [(r["alternative"], r["ring"]) for r in back["runs"]] == \
        [(r["alternative"], r["ring"]) for r in out["runs"]]
    assert back["gains"] == out["gains"]
    # the resume test above saved one run of 3 evaluations
    assert back["settings"]["max_evals"] in (4, [3, 4]) and back["settings"]["cv_options"] == TINY


def test_report_and_figures(ms, tmp_path):
    out, _ = ms
    fake = {"cadence_rpm": 90.0, "nfev": 10000, "mean_crank_power_W": 900.0,
            "ring": {"ratio": 1.3, "orientation_deg": 90.0}}
    report.write_model_sensitivity(out, str(tmp_path), anneals=[fake])
    text = (tmp_path / "README.md").read_text()
    assert "| tendon5 | tendon strain at F0: 5 % |" in text
    assert "Default rider at 90 rpm" in text and "reaches the paper's ring" in text
    assert "| 90 | 10000 | 900.0 | 1.300 | 90.0 | - |" in text  # no free ring in this study
    for f in ("tornado_90rpm.png", "pedal_angles.png"):
        assert (tmp_path / f).stat().st_size > 10_000
    back = json.loads((tmp_path / "model_sensitivity.json").read_text())
    assert len(back["runs"]) == 4 and "result" not in back["runs"][0]
    assert len(back["runs"][0]["x"]) == len(out["runs"][0]["result"]["x"])


def test_pedal_angle_curves_cover_the_cycle(ms):
    out, _ = ms
    from chainopt._report_model import pedal_angle_curves

    curves = pedal_angle_curves(out, 90.0)
    assert len(curves) == 2
    for label, c, p in curves:
        assert c.min() < 5 and c.max() > 355 and np.all(np.diff(c) >= 0)
        # the foot stays within a physiological range of angles in the world
        assert np.all(np.abs(p) < 90)


def test_tornado_needs_the_default(ms):
    out, _ = ms
    import matplotlib
    matplotlib.use("Agg")
    from chainopt.plotting import plot_tornado

    ax = plot_tornado(out, "ratio", ring="ellipse", paper=1.29)
    assert len(ax.patches) == 1  # one alternative, one bar
    with pytest.raises(ValueError, match="no default-rider result"):
        plot_tornado(out, "ratio", cadence_rpm=60.0)


def test_cli_model_sensitivity(tmp_path, capsys):
    out = str(tmp_path / "ms")
    assert main(["model-sensitivity", "--alternatives", "default", "--rings", "circular",
                 "--budget", "2", "--starts", "1", "--out", out, "--json"]) == 0
    gains = json.loads(capsys.readouterr().out)
    assert gains[0]["alternative"] == "default" and gains[0]["circular_W"] > 0
    assert os.path.exists(os.path.join(out, "README.md"))
    with pytest.raises(SystemExit):
        main(["model-sensitivity", "--workers", "0", "--out", out])
    with pytest.raises(SystemExit):
        main(["model-sensitivity", "--anneal", "0", "--out", out])
    os.remove(os.path.join(out, "README.md"))
    assert main(["model-sensitivity", "--report-only", "--out", out]) == 0
    assert "| default |" in open(os.path.join(out, "README.md")).read()


def test_ring_path_from_the_saved_runs_resumes(ms, rider, monkeypatch):
    out, ck = ms
    runs = {(r["alternative"], r["ring"]): r for r in out["runs"]}
    e = runs[("default", "ellipse")]
    p = M.saved_ring_path(ck, 90.0, rider=rider, points=3, max_evals=3)
    pts = p["points"]
    assert len(pts) == 3 and p["complete"]
    # from the converged ellipse to the paper's ring (Table 1 at 90 rpm), evenly spaced
    assert pts[0]["ratio"] == pytest.approx(e["ratio"], rel=1e-12)
    assert pts[0]["orientation_deg"] == pytest.approx(e["orientation_deg"], rel=1e-12)
    assert (pts[-1]["ratio"], pts[-1]["orientation_deg"]) == (1.29, 91.8)
    assert pts[1]["ratio"] == pytest.approx((e["ratio"] + 1.29) / 2, rel=1e-12)
    circ = runs[("default", "circular")]["mean_crank_power_W"]
    for q in pts:
        assert math.isfinite(q["power_W"]) and q["nfev"] <= 3
        assert q["gain_percent"] == pytest.approx(100 * (q["power_W"] / circ - 1), rel=1e-12)
    assert os.path.exists(os.path.join(ck, "path-to-paper-90rpm.json"))
    # resumed: nothing is optimized again, and the loaded path is the same
    calls = []
    monkeypatch.setattr(study, "_first_warm_point", lambda *a, **k: calls.append(1))
    again = M.saved_ring_path(ck, 90.0, rider=rider, points=3, max_evals=3)
    same = json.dumps(pts)  # (a tiny run's projected gradient can be nan: compare as text)
    assert calls == [] and json.dumps(again["points"]) == same
    (loaded,) = M.load_ring_paths(ck)
    assert json.dumps(loaded["points"]) == same and loaded["paper"]["ratio"] == 1.29
    # no ring of the paper's at 75 rpm: no path
    assert M.saved_ring_path(ck, 75.0, rider=rider) is None
    with pytest.raises(ValueError, match="reports no ring"):
        M.ring_path(rider, 75.0, end=e)


def _fake_path(gains):
    n = len(gains)
    pts = [{"t": i / (n - 1), "ratio": 2.0 + i * (1.29 - 2.0) / (n - 1),
            "orientation_deg": 104.0 + i * (91.8 - 104.0) / (n - 1),
            "power_W": 900.0 * (1 + g / 100), "gain_percent": g, "converged": True} for i, g in enumerate(gains)]
    return {"cadence_rpm": 90.0, "points": pts, "circular_W": 900.0, "complete": True,
            "paper": {"ratio": 1.29, "orientation_deg": 91.8, "gain_percent": 3.0}}


def test_path_section_says_whether_the_ridge_is_flat():
    from chainopt._report_model import _path_lines

    steep = "\n".join(_path_lines([_fake_path([4.4, 3.9, 3.2, 2.4])], []))
    assert "falls by 2.00 points, steadily" in steep and "not on a flat ridge" in steep
    flat = "\n".join(_path_lines([_fake_path([4.4, 4.3, 4.2, 4.1])], []))
    assert "falls by 0.30 points" in flat and "flat enough" in flat
    ann = {"cadence_rpm": 90.0, "nfev": 10000, "mean_crank_power_W": 505.5,
           "ring": {"ratio": 1.64}}
    t = "\n".join(_path_lines([_fake_path([4.4, 2.4])], [ann]))
    assert "505.5 W (-43.8 % against the circular optimum; ratio 1.64) after 10000" in t
    assert "short of the circular optimum itself" in t


def test_edge_diagnosis_reports_joint_extremes_and_the_step(ms, rider):
    out, _ = ms
    run = out["runs"][0]
    d = M.edge_diagnosis(run, rider)
    assert d["power_W"] == pytest.approx(run["mean_crank_power_W"], rel=1e-3)
    assert 0 < d["knee_flexion_min_deg"] < d["knee_flexion_max_deg"] < 150
    assert -60 < d["ankle_min_deg"] < d["ankle_max_deg"] < 60
    # a step of 1e-4 in the unit box either simulates (and gains, to first order) or fails
    # with the reason
    assert (d["step_power_W"] is None) != (d["step_failure"] is None)
    if d["step_power_W"] is not None:
        assert d["step_power_W"] >= d["power_W"] - 1e-3 * abs(d["power_W"])
        assert d["other_starts"] is None  # tried only where the step fails
    # the periodicity check: revolution 20 of the best point against the same run at the
    # cycles' own count (a tiny-budget design near the default excitation settles: measured
    # 5.9e-7 relative and a change of 1.3e-4 deg at rtol 1e-7; bounds 1e-5 and 2e-3 deg)
    assert d["long_power_W"] == pytest.approx(d["power_W"], rel=1e-5)
    assert abs(d["long_drift_deg"]) < 2e-3


def test_edge_lines_say_which_other_starts_simulate(ms):
    """A failed step is tried from the other initial pedal angles of
    model_study.EDGE_START_OFFSETS_DEG; the table names those that simulate, or says that all
    fail."""
    from chainopt._report_model import _edge_lines

    out, _ = ms
    run = out["runs"][0]
    key = (run["alternative"], float(run["cadence_rpm"]), run["ring"])
    e = {"knee_flexion_min_deg": 10.0, "ankle_min_deg": -5.0, "ankle_max_deg": 30.0,
         "step_power_W": None, "step_failure": "right leg: CVODE failed", "step_revolution": 1}
    some = dict(e, other_starts={-40.0: None, -30.0: 812.864, -10.0: None, 0.0: 812.863})
    t = "\n".join(_edge_lines(out, {key: some}))
    assert "| right leg: CVODE failed (revolution 1) | -30 deg: 812.86 W; 0 deg: 812.86 W; " \
        "the others fail |" in t
    none = dict(e, other_starts={-40.0: None, -30.0: None})
    assert "| fails from -40, -30 deg too | - |" in "\n".join(_edge_lines(out, {key: none}))
    # the periodicity column: power and foot-angle change at revolution 20, or that it fails
    drift = dict(none, long_power_W=979.5304, long_drift_deg=-1.702)
    assert "| 979.53 W, -1.7 deg |" in "\n".join(_edge_lines(out, {key: drift}))
    failed = dict(none, long_power_W=None, long_drift_deg=None)
    assert "| fails |" in "\n".join(_edge_lines(out, {key: failed}))
    assert M.EDGE_START_OFFSETS_DEG == (-20.0, -10.0, 10.0, 20.0)


def test_report_with_a_path_and_unexplained_runs(ms, tmp_path):
    out, _ = ms
    report.write_model_sensitivity(out, str(tmp_path), paths=[_fake_path([4.4, 3.0, 2.4])],
                                   edges={})
    text = (tmp_path / "README.md").read_text()
    assert "## Is the paper's ring on a flat ridge of this model?" in text
    assert (tmp_path / "path_to_paper_90rpm.png").stat().st_size > 10_000
    # the tiny runs have one start each: none is certified, each is listed with its reason
    assert "## Runs that are not certified" in text
    assert text.count("| default | 90 | circular |") == 2  # this section and the certificates


def test_report_names_the_commands_that_make_it(ms):
    from chainopt._report_model import _reproduce_lines

    out, _ = ms
    ann = [{"cadence_rpm": 90.0, "max_evals": 12}]
    lines = _reproduce_lines(out, ann, [_fake_path([4.4, 2.4])], "docs/ms")
    assert ("chainopt model-sensitivity --out docs/ms --resume --cadences 90 --rings circular "
            "ellipse --alternatives default tendon5 --anneal 12 --path") in lines
    assert lines[lines.index("```", 3) - 1] == \
        "chainopt model-sensitivity --out docs/ms --report-only"
    assert any("known_points.json" in ln for ln in lines)  # the runs' extra anchors
    # every command parses
    from chainopt.cli import build_parser
    for cmd in lines:
        if cmd.startswith("chainopt "):
            build_parser().parse_args(cmd.split()[1:])


def test_anneal_section_follows_the_ring_over_budgets(ms):
    from chainopt._report_model import _anneal_lines

    out, _ = ms
    e = [r for r in out["runs"] if r["alternative"] == "default" and r["ring"] == "ellipse"][0]
    far = {"cadence_rpm": 90.0, "nfev": 10, "mean_crank_power_W": 1.0,
           "ring": {"ratio": 1.29, "orientation_deg": 91.8}}
    near = {"cadence_rpm": 90.0, "nfev": 100, "mean_crank_power_W": 2.0,
            "ring": {"ratio": e["ratio"], "orientation_deg": e["orientation_deg"]}}
    text = "\n".join(_anneal_lines([far, near], out))
    assert "from 10 to 100 evaluations" in text and ", toward this model's" in text
    assert "ends nearer it than the paper's ring" in text
    text = "\n".join(_anneal_lines([near, far], out))
    assert ", away from this model's" in text and "nearer the paper's ring than it" in text


def test_other_cadences_continue_from_each_riders_neighbouring_optimum(rider, tmp_path):
    """Cadence by cadence, the middle one first: at 120 rpm the default rider starts from the
    effort start and from its own 90-rpm optimum, the alternative from the default rider's
    120-rpm optimum and from its own 90-rpm optimum (anchors of method "converge")."""
    out = study.model_sensitivity(rider, alternatives=["default", "tendon5"], cadences=(120, 90),
                                  rings=("circular",), max_evals=4, cv_options=TINY,
                                  checkpoint_dir=str(tmp_path / "ck"))
    runs = {(r["alternative"], r["cadence_rpm"]): r for r in out["runs"]}
    # reported in the order the cadences were given; run 90 rpm first
    assert [(r["cadence_rpm"], r["alternative"]) for r in out["runs"]] == [
        (120.0, "default"), (120.0, "tendon5"), (90.0, "default"), (90.0, "tendon5")]
    assert "x0" not in runs[("default", 90.0)]["settings"]
    assert runs[("tendon5", 90.0)]["settings"]["x0"] == runs[("default", 90.0)]["result"]["x"]
    effort = DesignSpace("circular").effort_start().tolist()
    assert runs[("default", 120.0)]["settings"]["x0"] == [
        pytest.approx(effort, abs=0), runs[("default", 90.0)]["result"]["x"]]
    assert runs[("tendon5", 120.0)]["settings"]["x0"] == [
        runs[("default", 120.0)]["result"]["x"], runs[("tendon5", 90.0)]["result"]["x"]]


def test_the_retry_keeps_the_higher_power_unless_a_certified_one_agrees():
    """After an uncertified warm start, the effort start's result is kept where its power is
    higher, or where it is certified and within AGREE_TOL (0.1 %) of the warm start's; a
    certified optimum lower than a design already found is not kept."""
    from types import SimpleNamespace as NS

    from chainopt.optimize import AGREE_TOL

    from chainopt.optimize import Certificate

    def res(p, certified):
        cert = Certificate(converged=certified, starts_agreeing=3 if certified else 1,
                           starts=3)
        return NS(mean_crank_power=p, certificate=cert, starts=[NS(message="LD_SLSQP: x")])

    warm = res(1035.72, False)
    assert not M._keep_second(warm, res(1029.29, True))  # 0.62 % lower: the warm one stays
    assert M._keep_second(warm, res(1035.72 * (1 - 0.5 * AGREE_TOL), True))
    assert not M._keep_second(warm, res(1035.72 * (1 - 0.5 * AGREE_TOL), False))
    assert M._keep_second(warm, res(1040.0, False))  # higher, certified or not
    assert M._keep_second(res(math.nan, False), res(900.0, False))
    assert not M._keep_second(warm, res(math.nan, False))


def test_a_run_also_starts_from_its_known_points(rider, tmp_path):
    """known_points.json in the checkpoint directory adds anchors to the runs it names, and
    only to them: one of the run's starts begins at the known point."""
    ck = tmp_path / "ck"
    ck.mkdir()
    space = DesignSpace("circular")
    x_known = space.effort_start() * 0.97 + space.lower * 0.03
    (ck / M.KNOWN_POINTS_FILE).write_text(json.dumps(
        {"tendon5-90rpm-circular": [{"x": x_known.tolist(), "power_W": None,
                                      "note": "a test point"}]}))
    assert list(M.known_points(str(ck))) == ["tendon5-90rpm-circular"]
    assert M.known_points(str(tmp_path / "none")) == {}
    two = dict(TINY, starts=2, max_starts=2)  # a start per anchor
    out = study.model_sensitivity(rider, alternatives=["default", "tendon5"], cadences=(90,),
                                  rings=("circular",), max_evals=4, cv_options=two,
                                  checkpoint_dir=str(ck))
    runs = {r["alternative"]: r for r in out["runs"]}
    assert "x0" not in runs["default"]["settings"]
    assert runs["tendon5"]["settings"]["x0"] == [runs["default"]["result"]["x"],
                                                 pytest.approx(x_known.tolist(), abs=0)]
    anchors = {s["anchor"] for s in runs["tendon5"]["result"]["starts"]}
    assert 1 in anchors


def test_report_commands_name_the_cadence_a_group_continues_from():
    """A group of cadences without the middle one (60 and 120 rpm with fewer alternatives than
    at 90) is resumed with 90 rpm named too: else 60 rpm would be the middle of its own command
    and every run would start from other anchors."""
    from chainopt._report_model import _reproduce_lines

    runs = [{"cadence_rpm": c, "alternative": a, "ring": "circular"}
            for c in (60.0, 90.0, 120.0) for a in ("default", "tendon5")]
    runs += [{"cadence_rpm": 90.0, "alternative": "tendon1", "ring": "circular"}]
    lines = _reproduce_lines({"runs": runs}, [], [], "ms")
    assert ("chainopt model-sensitivity --out ms --resume --cadences 60 90 120 --rings circular "
            "--alternatives default tendon5") in lines
    assert ("chainopt model-sensitivity --out ms --resume --cadences 90 --rings circular "
            "--alternatives default tendon5 tendon1") in lines


def test_an_alternative_on_top_of_another_is_measured_against_it():
    """Alternative.versus: the eccentric plateau's row (on SIMM's Hill curve) is compared with
    the Hill curve's row, in the tornado and in the conclusion; the others with the default."""
    import matplotlib
    matplotlib.use("Agg")
    from chainopt._report_model import _row_delta, conclusion
    from chainopt.plotting import plot_tornado

    def gain(name, ratio, axis, g):
        return {"alternative": name, "cadence_rpm": 90.0, "ellipse_ratio": ratio,
                "ellipse_orientation_deg": axis, "ellipse_gain_percent": g}

    ms = {"runs": [], "gains": [gain("default", 2.0, 104.0, 4.4), gain("fv-hill", 1.9, 106.0, 3.9),
                                gain("ecc1.4", 1.7, 100.0, 3.5)],
          "alternatives": M._alternatives_info(["default", "fv-hill", "ecc1.4"])}
    assert ms["alternatives"]["ecc1.4"]["versus"] == "fv-hill"
    assert _row_delta(ms, 90.0, "ecc1.4") == pytest.approx((-0.2, -6.0, -0.4))
    assert _row_delta(ms, 90.0, "fv-hill") == pytest.approx((-0.1, 2.0, -0.5))
    ax = plot_tornado(ms, "ratio", ring="ellipse")
    widths = sorted(round(p.get_width(), 12) for p in ax.patches)
    assert widths == [-0.2, -0.1]
    assert any("vs fv-hill" in t.get_text() for t in ax.texts)
    text = "\n".join(conclusion(ms, 90.0))
    assert "(ratio -0.20, axis -6.0 deg, gain -0.40 points, against fv-hill)" in text
    # without the row it is measured against, it is left out
    ms["gains"] = [g for g in ms["gains"] if g["alternative"] != "fv-hill"]
    assert _row_delta(ms, 90.0, "ecc1.4") is None
    assert "against fv-hill" not in "\n".join(conclusion(ms, 90.0))


def _study_with_optimize_wrapped(monkeypatch, tmp_path, uncertified_unless):
    """The study's optimizer wrapped: each call is recorded as (checkpoint file name, x0,
    result's x, cv_options' spread), and every result whose checkpoint does not end with
    ``uncertified_unless`` is marked converged but reached by 1 of 3 starts (a basin stage
    due); returns (calls, the model_sensitivity keywords of a one-run study)."""
    import dataclasses

    from chainopt.optimize import Certificate

    calls = []
    real = M.optimize

    def fake(rider_, cad, *, x0=None, checkpoint=None, **kw):
        r = real(rider_, cad, x0=x0, checkpoint=checkpoint, **kw)
        calls.append((os.path.basename(checkpoint), None if x0 is None
                      else np.asarray(x0, float), r.x, kw["cv_options"].get("spread")))
        if not checkpoint.endswith(uncertified_unless):
            cert = Certificate(1e-4, (), 0.0, 2, True, 1e-5, 1, 3)
            r = dataclasses.replace(r, certificate=cert)
        return r

    monkeypatch.setattr(M, "optimize", fake)
    kw = dict(cadences=(90,), rings=("circular",), max_evals=4, cv_options=TINY,
              checkpoint_dir=str(tmp_path / "ck"), warm_start=False)
    return calls, kw


def _resave_without(ck, stage) -> dict:
    """The one-run study's saved record in checkpoint dir ``ck`` without ``stage``, marked
    converged but reached by 1 of 3 starts (as an earlier version's record), saved again."""
    from chainopt.optimize import Certificate

    path = os.path.join(ck, "default-90rpm-circular.json")
    saved = json.load(open(path))
    saved.pop(stage)
    saved["certificate"] = Certificate(1e-4, (), 0.0, 2, True, 1e-5, 1, 3).as_dict()
    json.dump(saved, open(path, "w"))
    return saved


def test_a_converged_best_no_other_start_reached_gets_a_basin_stage(rider, tmp_path,
                                                                     monkeypatch):
    """A run whose best start converged but that fewer than CONVERGE["agree"] starts reached
    is optimized once more from that best design ("basin" in its record, its own checkpoint);
    the higher power is kept as for the retry; a saved run without the stage gets it on resume
    and one with it is reused as saved."""
    # the first: converged, reached once
    calls, kw = _study_with_optimize_wrapped(monkeypatch, tmp_path, "-basin.ckpt")
    ck = kw["checkpoint_dir"]
    out = study.model_sensitivity(rider, alternatives=["default"], resume=True, **kw)
    (run,) = out["runs"]
    basin = run["basin"]
    # the fine stage follows only where the basin stage was not kept (its result is the
    # optimizer's own, not marked)
    assert [c[0] for c in calls] == ["default-90rpm-circular.ckpt",
                                     "default-90rpm-circular-basin.ckpt"] + (
        ["default-90rpm-circular-basin-fine.ckpt"] if run["basin"]["kept"] == "first" else [])
    # from the first optimization's best design
    np.testing.assert_array_equal(calls[1][1], calls[0][2])
    assert os.path.exists(os.path.join(ck, "default-90rpm-circular-basin.ckpt"))
    assert basin["kept"] in ("first", "basin")
    assert math.isfinite(basin["from_W"]) and math.isfinite(basin["basin_W"])
    kept_w = basin["basin_W"] if basin["kept"] == "basin" else basin["from_W"]
    assert run["mean_crank_power_W"] == kept_w
    assert "1 of 3 starts" in basin["from_certificate"]
    # resumed with the stage on record: reused as saved, nothing optimized
    calls.clear()
    again = study.model_sensitivity(rider, alternatives=["default"], resume=True, **kw)
    assert calls == [] and again["runs"][0] == run
    # a saved run without the stage (an earlier version's record) gets it on resume (and the
    # fine stage after it where the basin stage is not kept)
    _resave_without(ck, "basin")
    study.model_sensitivity(rider, alternatives=["default"], resume=True, **kw)
    assert [c[0] for c in calls][:2] == ["default-90rpm-circular.ckpt",
                                         "default-90rpm-circular-basin.ckpt"]
    np.testing.assert_array_equal(calls[1][1], calls[0][2])


def test_a_basin_stage_that_does_not_certify_gets_a_fine_basin_stage(rider, tmp_path,
                                                                    monkeypatch):
    """Where the basin stage leaves the run uncertified (its best converged, fewer than
    CONVERGE["agree"] starts reached it), the same optimization runs once more from the best
    design with its further starts perturbed by FINE_BASIN_SPREAD ("basin_fine" in the record,
    its own checkpoint); on resume a saved run with the basin stage but without the fine one
    gets the fine one alone, from the saved best, and one with both is reused as saved."""
    # the first and the basin stage: converged, reached once
    calls, kw = _study_with_optimize_wrapped(monkeypatch, tmp_path, "-basin-fine.ckpt")
    ck = kw["checkpoint_dir"]
    out = study.model_sensitivity(rider, alternatives=["default"], resume=True, **kw)
    (run,) = out["runs"]
    assert [c[0] for c in calls] == ["default-90rpm-circular.ckpt",
                                     "default-90rpm-circular-basin.ckpt",
                                     "default-90rpm-circular-basin-fine.ckpt"]
    assert calls[1][3] is None and calls[2][3] == M.FINE_BASIN_SPREAD
    fine = run["basin_fine"]
    assert fine["spread"] == M.FINE_BASIN_SPREAD and fine["kept"] in ("first", "fine basin")
    kept_w = fine["basin_W"] if fine["kept"] == "fine basin" else fine["from_W"]
    assert run["mean_crank_power_W"] == kept_w
    assert "1 of 3 starts" in fine["from_certificate"]
    assert run["basin"]["kept"] in ("first", "basin")
    # resumed with both stages on record: reused as saved, nothing optimized
    calls.clear()
    again = study.model_sensitivity(rider, alternatives=["default"], resume=True, **kw)
    assert calls == [] and again["runs"][0] == run
    # a saved run with the basin stage but not the fine one: the fine one alone, from its best
    saved = _resave_without(ck, "basin_fine")
    path = os.path.join(ck, "default-90rpm-circular.json")
    study.model_sensitivity(rider, alternatives=["default"], resume=True, **kw)
    assert [c[0] for c in calls] == ["default-90rpm-circular-basin-fine.ckpt"]
    np.testing.assert_array_equal(calls[0][1], np.asarray(saved["result"]["x"], float))
    assert json.load(open(path))["basin_fine"]["from_W"] == saved["mean_crank_power_W"]


def test_other_optimum_is_the_power_most_starts_agree_on_below_the_best():
    from types import SimpleNamespace as NS

    def res(*p):
        return NS(starts=[NS(mean_crank_power=v) for v in p])

    # the Rajagopal-wrapped ellipse at 90 rpm: one start at 1035.72 W, the others 1029.29 W
    assert M._other_optimum(res(1035.72, 1029.294, 1029.293, 1029.29, 606.8)) == 1029.294
    assert M._other_optimum(res(1035.72, 1029.29, 1000.0, math.nan)) is None
    assert M._other_optimum(res(1035.72, 1035.5, 1035.4)) is None  # all within the best's band
    assert M._other_optimum(res()) is None
    from chainopt.optimize import EDGE_STALL

    edge = f"LD_SLSQP: {EDGE_STALL}: every step along the projected gradient failed"
    assert M._wants_basin({"converged": True, "starts_agreeing": 1}, "LD_SLSQP: converged")
    assert M._wants_basin({"converged": False, "starts_agreeing": 1, "rounds": 5,
                           "projected_gradient": 2.41}, edge)
    assert not M._wants_basin({"converged": False, "starts_agreeing": 1, "rounds": 0,
                               "projected_gradient": None}, edge)
    assert not M._wants_basin({"converged": True, "starts_agreeing": 3}, "")
    assert not M._wants_basin({"converged": False, "starts_agreeing": 1},
                              "LD_SLSQP: the gradient at the best point failed")


def test_a_run_is_certified_where_its_best_converged_or_stopped_at_the_edge():
    """run_certified: 3 starts within AGREE_TOL, and the best start converged or stopped at
    the edge of the designs that simulate (saddle +2 cm's circle at 90 rpm: 3 of 10 starts
    agree at the edge, where the leg cannot follow the pedal on)."""
    from chainopt.optimize import EDGE_STALL

    edge = f"LD_SLSQP: {EDGE_STALL}: every step along the projected gradient failed"
    three = {"converged": False, "starts_agreeing": 3, "starts": 10, "rounds": 4,
             "projected_gradient": 1.86}
    assert M.stop_kind(three, edge) == "edge" and M.run_certified(three, edge)
    # a start point kept for a stage that stopped at the edge where the periodic check then
    # failed (the rigid tendon's 60-rpm ellipse): its empty certificate is no edge's
    kept = dict(three, rounds=0, projected_gradient=math.nan)
    assert M.stop_kind(kept, edge + "; the periodic check failed (...); its start point kept: "
                       "818.28 W") is None
    # the edge search's point, next to a design that fails the periodic check, is one
    from chainopt.optimize import EDGE_KEPT
    searched = (edge + "; the periodic check failed (...); its start point: 818.28 W; "
                f"{EDGE_KEPT} 0.734 of the way to the end: 820.64 W kept")
    assert M.stop_kind(kept, searched) == "edge" and M.run_certified(kept, searched)
    assert not M.run_certified(dict(kept, starts_agreeing=1), searched)
    assert M.stop_kind(dict(three, converged=True), "") == "converged"
    assert M.run_certified(dict(three, converged=True), "")
    assert M.stop_kind(three, "LD_SLSQP: the gradient at the best point failed") is None
    assert not M.run_certified(three, "LD_SLSQP: the gradient at the best point failed")
    assert not M.run_certified(dict(three, starts_agreeing=2), edge)


def test_the_report_labels_edge_certificates_and_basin_stages():
    """The report's certified column says "edge" for a run certified at the edge, and the
    table of certificates names a basin stage: the first result and the lower optimum where
    the stage was kept, the stage's agreement where it was not."""
    from chainopt import _report_model as R
    from chainopt.optimize import EDGE_STALL, Certificate

    def run(converged, agree, message, basin=None, rounds=0):
        cert = Certificate(projected_gradient=1.0 if rounds else math.nan, rounds=rounds,
                           converged=converged, starts_agreeing=agree, starts=12)
        return {"certificate": cert.as_dict(), "starts": [{"message": message}],
                "basin": basin}

    edge = f"LD_SLSQP: {EDGE_STALL}: every step along the projected gradient failed"
    assert R._cert_label(run(False, 3, edge, rounds=4)) == "edge"
    assert R._cert_label(run(False, 3, edge)) == "no"  # 0 restarts: a start point kept
    assert R._cert_label(run(True, 3, "LD_SLSQP: converged")) == "yes"
    assert R._cert_label(run(False, 3, "LD_SLSQP: the gradient at the best point failed")) == "no"
    assert R._cert_label(run(True, 2, "LD_SLSQP: converged")) == "no"
    kept = {"from_W": 1035.72, "basin_W": 1035.7206, "kept": "basin",
            "from_certificate": "converged: ...; 1 of 12 starts within 0.1 % of the best",
            "basin_certificate": "converged: ...; 3 of 3 starts within 0.1 % of the best",
            "other_optimum_W": 1029.29}
    note = R._basin_note(run(True, 3, "", kept, rounds=4))
    assert note == ("; basin stage, from the first optimization's best 1035.72 W (1 of 12 "
                    "starts within 0.1 % of the best), whose other starts agree on 1029.29 W")
    first = dict(kept, kept="first", basin_W=987.01,
                 basin_certificate="NOT converged: ...; 1 of 12 starts within 0.1 % of the best")
    assert R._basin_note(run(False, 1, edge, first, rounds=5)) == (
        "; basin stage from it: 987.01 W, 1 of 12 starts within 0.1 % of the best")
    assert R._basin_note(run(True, 3, "")) == ""
    from chainopt.optimize import EDGE_KEPT
    assert "every step along" in R._edge_note(run(False, 3, edge, rounds=4))
    kept_edge = run(False, 3, edge + f"; its start point: 987.01 W; {EDGE_KEPT} 0.562 of the "
                    "way to the end: 987.02 W kept")
    assert R._cert_label(kept_edge) == "edge"
    assert "failed the periodic check" in R._edge_note(kept_edge)
    # the fine basin stage after a basin stage that was not kept
    r = run(True, 3, "", first, rounds=4)
    r["basin_fine"] = {"spread": 0.01, "from_W": 987.02, "basin_W": 987.0157,
                       "kept": "fine basin",
                       "from_certificate": "NOT converged: ...; 1 of 12 starts within 0.1 % "
                                           "of the best",
                       "basin_certificate": "NOT converged: ...; 3 of 4 starts within 0.1 % "
                                            "of the best"}
    assert R._basin_note(r) == (
        "; basin stage from it: 987.01 W, 1 of 12 starts within 0.1 % of the best; fine basin "
        "stage (starts perturbed by 1 %), from 987.02 W (1 of 12 starts within 0.1 % of the "
        "best)")
    r["basin_fine"]["kept"] = "first"
    assert R._basin_note(r).endswith(
        "; fine basin stage (1 %) from it: 987.02 W, 3 of 4 starts within 0.1 % of the best")


def test_report_notes_how_far_the_agreeing_starts_rings_lie_apart():
    """The certificate table names the ratio and major-axis range of the starts within
    AGREE_TOL of a run's best (none for the circle or a single agreeing start)."""
    from chainopt._report_model import _agreeing_rings_note

    def start(p, ratio, axis):
        return {"mean_crank_power_W": p, "ring": {"ratio": ratio, "orientation_deg": axis}}

    run = {"ring": "ellipse", "mean_crank_power_W": 1000.0,
           "starts": [start(1000.0, 1.9, 100.0), start(999.5, 2.2, 110.0),
                      start(998.9, 3.0, 80.0), {"mean_crank_power_W": None, "ring": None}]}
    assert _agreeing_rings_note(run) == ("; the agreeing starts' rings: ratio 1.900-2.200, "
                                         "major axis 100.0-110.0 deg")
    assert _agreeing_rings_note(dict(run, starts=run["starts"][:1])) == ""
    assert _agreeing_rings_note(dict(run, ring="circular")) == ""
