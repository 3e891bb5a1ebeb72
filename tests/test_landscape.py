"""The power landscape of ellipses and the ratio-limit study (chainopt.study.landscape,
ratio_limit_study) on tiny budgets: the grid's layout, the circle computed once, warm starts,
the ratio limit held, resuming from the checkpoint, and their figures."""

import json
import os

import numpy as np
import pytest

import chainopt
from chainopt import Chainring, Excitation, study
from chainopt.errors import CheckpointError


@pytest.fixture(scope="module")
def rider():
    return chainopt.Rider.default()


@pytest.fixture(scope="module")
def land(rider, tmp_path_factory):
    ck = str(tmp_path_factory.mktemp("land") / "land.json")
    out = study.landscape(rider, 90, ratios=(1.0, 1.3), orientations=(80.0, 100.0),
                          start=Excitation.default(), max_evals=3, progress=False,
                          checkpoint=ck)
    return out, ck


def test_landscape_grid(land, rider):
    L, _ = land
    P = np.array(L["power_W"])
    assert P.shape == (2, 2) and np.all(np.isfinite(P))
    assert P[0, 0] == P[0, 1] == L["circular_W"]  # ratio 1: the circle, computed once
    assert len(L["points"]) == 3
    assert np.array(L["gain_percent"])[0].tolist() == [0.0, 0.0]
    b = L["best"]
    assert b["power_W"] == P.max() and b["ratio"] in (1.0, 1.3)
    # each point is the ellipse it names, with the excitation the optimizer returned
    p = L["points"]["1,1"]
    assert p["ratio"] == pytest.approx(1.3, rel=1e-9)
    assert p["orientation_deg"] == pytest.approx(100.0, abs=1e-6)
    exc = Excitation.from_vector(p["excitation"])
    ring = Chainring.ellipse(1.3, 100.0)
    res = chainopt.simulate(rider, ring, exc, cadence_rpm=90, record=False,
                            rtol=L["rtol"], atol=L["rtol"])
    # the reported power is the optimizer's verified one (rtol 1e-8) and this run's is at the
    # gradient tolerance 1e-7: for this ring and the default excitation, against rtol 1e-10,
    # measured -3.0e-6 at 1e-7 and -1.3e-7 at 1e-8; 10x the difference, rounded up
    assert res.mean_crank_power == pytest.approx(p["power_W"], rel=3e-5)


def test_landscape_resumes_from_its_checkpoint(land, rider, monkeypatch):
    L, ck = land

    def no_run(*a, **k):
        raise AssertionError("a point was optimized again")

    with monkeypatch.context() as m:
        m.setattr(study, "_warm_point", no_run)  # nothing is computed again
        again = study.landscape(rider, 90, ratios=(1.0, 1.3), orientations=(80.0, 100.0),
                                start=Excitation.default(), max_evals=3, progress=False,
                                checkpoint=ck)
    assert again["power_W"] == L["power_W"]
    with pytest.raises(CheckpointError, match="other settings"):
        study.landscape(rider, 90, ratios=(1.0, 1.4), orientations=(80.0, 100.0),
                        start=Excitation.default(), max_evals=3, progress=False,
                        checkpoint=ck)


def test_ratio_limit_study_holds_its_limits(rider, tmp_path):
    ck = str(tmp_path / "ratio.json")
    R = study.ratio_limit_study(rider, (90,), limits=(1.0, 1.1, 1.25),
                                start={90: Excitation.default()}, max_evals=6,
                                progress=False, checkpoint=ck)
    d = R["cadences"][90.0]
    assert d["limits"] == [1.0, 1.1, 1.25] and d["gain_percent"][0] == 0.0
    for lim, ratio in zip(d["limits"], d["ratio"]):
        assert ratio <= lim * (1 + 1e-6)
    saved = json.load(open(ck))
    # the upward chain's three points and the downward chain's one (1.1 from 1.25's optimum;
    # without an unconstrained optimum given, the largest limit has none)
    assert sorted(saved["points"]) == ["90:1", "90:1.1", "90:1.1:down", "90:1.25"]
    # every limit starts from the previous one's optimum: the power cannot fall by more than
    # the integration error of the values compared (rtol 1e-7 and 1e-8: measured 3.0e-6 and
    # 1.3e-7 against 1e-10 for a 1.3 ellipse at 90 rpm); 1e-4 is more than 10x that
    P = np.array(d["power_W"])
    assert np.all(np.diff(P) >= -1e-4 * P[:-1])


def test_shrink_ratio_keeps_shape_and_rotation():
    from chainopt.chainring import Chainring

    r = Chainring.superellipse(1.8, 1.0, 1.4, 1.2, 20.0)
    s = study.shrink_ratio(r, 1.3)
    assert s.ratio <= 1.3 and s.ratio == pytest.approx(1.3, rel=1e-9)
    assert (s.n1, s.n2) == (r.n1, r.n2) and s.phi == pytest.approx(r.phi, rel=1e-12)
    assert study.shrink_ratio(r, 2.0) is r


def test_ratio_limit_study_runs_down_from_the_unconstrained_optimum(rider, monkeypatch):
    """Given a RingStudy, the downward chain starts at the largest limit from its ellipse
    optimum (its ring shrunk to the limit); a downward point that ends higher replaces the
    upward one, and every limit keeps at least the power of a smaller one."""
    st = study.optimal_ring(rider, 90, max_evals=3, ellipse=True, cycles=1, threads=2,
                            progress=False, cv_options={"starts": 1, "max_starts": 1,
                                                        "round_evals": 2, "rtol": 1e-5})
    calls = []
    real = study._first_warm_point

    def spy(rider_, cad, ring, starts, **kw):
        calls.append((ring.ratio, kw.get("max_ratio")))
        p = real(rider_, cad, ring, starts, **kw)
        if kw.get("max_ratio") == 1.1 and len(calls) > 3:
            p = dict(p, power_W=p["power_W"] + 1000.0)  # the downward point wins at 1.1
        return p

    monkeypatch.setattr(study, "_first_warm_point", spy)
    R = study.ratio_limit_study(rider, (90,), limits=(1.0, 1.1, 1.25), start={90: st},
                                max_evals=3, progress=False)
    # up: 1, 1.1, 1.25; down: 1.25 from the optimum, 1.1 from 1.25's
    assert [c[1] for c in calls] == [None, 1.1, 1.25, 1.25, 1.1]
    assert calls[3][0] <= 1.25 * (1 + 1e-9)
    d = R["cadences"][90.0]
    assert d["points"][1].get("from_above")
    # 1.25 carries the (better) 1.1 point where its own runs ended lower
    assert d["power_W"][2] >= d["power_W"][1]


def test_studies_reject_bad_arguments(rider):
    with pytest.raises(ValueError, match="ratios"):
        study.landscape(rider, 90, ratios=(0.5,), start=Excitation.default())
    with pytest.raises(ValueError, match="ring"):
        study.ratio_limit_study(rider, (90,), ring="circular", start={90: Excitation.default()})
    with pytest.raises(TypeError, match="start"):
        study.landscape(rider, 90, start="circle")


def test_landscape_and_ratio_figures(land, tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from chainopt.plotting import plot_landscape, plot_ratio_limits

    L, _ = land
    ax = plot_landscape(L, paper_ring=chainopt.paper_optimum(90))
    assert ax.get_xlabel().startswith("major axis")
    ax.figure.savefig(tmp_path / "land.png")
    plt.close(ax.figure)
    fake = {"ring": "ellipse", "cadences": {90.0: {"limits": [1.0, 1.2],
                                                   "gain_percent": [0.0, 1.5]}}}
    ax = plot_ratio_limits(fake, rings=[("ring A", Chainring.ellipse(1.15, 90))])
    assert len(ax.lines) == 2  # the cadence's line and the ring's mark
    plt.close(ax.figure)


def test_report_writers(land, tmp_path):
    from chainopt import report

    L, _ = land
    report.write_landscape(L, str(tmp_path))
    md = (tmp_path / "landscape_90rpm.md").read_text()
    assert "| 1.3 |" in md and "Best grid point" in md
    assert json.load(open(tmp_path / "landscape_90rpm.json"))["power_W"] == L["power_W"]
    assert (tmp_path / "landscape_90rpm.png").stat().st_size > 10000
    rs = {"ring": "ellipse", "cadences": {"90.0": {
        "limits": [1.0, 1.2], "gain_percent": [0.0, 1.5], "ratio": [1.0, 1.2],
        "orientation_deg": [None, 95.0]}}}
    report.write_ratio_limits(rs, str(tmp_path))
    md = (tmp_path / "ratio_limits.md").read_text()
    assert "+1.50 % (1.20, 95 deg)" in md and "q-ring" in md
    assert (tmp_path / "ratio_limits.png").stat().st_size > 10000


def test_load_ring_study_reads_the_committed_studies(tmp_path):
    root = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "docs",
                        "reproduce", "checkpoints")
    st = study.load_ring_study(os.path.join(root, "ring-90rpm-seed0.json"))
    assert st.cadence_rpm == 90.0 and st.ellipse is not None
    assert st.free.mean_crank_power > st.circular.mean_crank_power
    with pytest.raises(chainopt.CheckpointError, match="cadence_rpm"):
        study.load_ring_study(os.path.join(root, "ring-90rpm-seed0.json"), 60.0)
    bad = tmp_path / "x.json"
    bad.write_text("[1]")
    with pytest.raises(chainopt.CheckpointError, match="JSON list"):
        study.load_ring_study(str(bad))
