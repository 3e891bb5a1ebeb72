"""The power landscape of ellipses and the ratio-limit study (chainopt.study.landscape,
ratio_limit_study) on tiny budgets: the grid's layout, the circle computed once, warm starts,
the ratio limit held, resuming from the checkpoint, and their figures."""

import json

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
    assert len(saved["points"]) == 3
    # every limit starts from the previous one's optimum: the power cannot fall by more than
    # the integration error of the values compared (rtol 1e-7 and 1e-8: measured 3.0e-6 and
    # 1.3e-7 against 1e-10 for a 1.3 ellipse at 90 rpm); 1e-4 is more than 10x that
    P = np.array(d["power_W"])
    assert np.all(np.diff(P) >= -1e-4 * P[:-1])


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
