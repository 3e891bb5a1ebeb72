"""chainopt.explore(): the widgets driven from code, the recomputed figure data and printed
power, the background re-optimization with Stop, and the error without ipywidgets."""

import math
import sys
import threading

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import chainopt  # noqa: E402

from chainopt.explorer import CUSTOM, Explorer  # noqa: E402  (ipywidgets: the test extra)

SPC = 36  # samples per cycle: the mean power does not depend on it (a work integral)


@pytest.fixture(scope="module")
def rider():
    return chainopt.Rider.default()


@pytest.fixture
def ex(rider):
    return Explorer(rider, debounce=0, samples_per_cycle=SPC, dpi=40)


def test_without_ipywidgets_the_error_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "ipywidgets", None)
    with pytest.raises(ImportError, match=r"pip install chainopt\[jupyter\]"):
        chainopt.explore()


def test_slider_change_recomputes_the_figure_and_the_power(ex, rider):
    w = ex.widgets
    png0 = w["figure"].value
    assert png0[:8] == b"\x89PNG\r\n\x1a\n"
    w["n1"].value = 1.0
    w["n2"].value = 1.0
    w["orientation"].value = 90.0
    w["ratio"].value = 1.3
    d = ex.data
    assert w["library"].value == CUSTOM
    assert d["ring"] == chainopt.Chainring.ellipse(1.3, 90.0, name="explorer ring")
    assert d["ring"].ratio == pytest.approx(1.3, rel=1e-9)
    # the crank-speed profile: slowest at the orientation (eq. 3 on an ellipse), range by ratio
    ck = d["ring"].crank_kinematics(90, n=360)
    assert np.array_equal(d["speed_ratio"], ck.speed_ratio)
    assert d["theta_deg"][np.argmin(d["speed_ratio"]) % 180] == pytest.approx(90.0, abs=1.0)
    # the power: the simulation of this ring at the default excitation, the same path
    res = chainopt.simulate(rider, chainopt.Chainring.ellipse(1.3, 90.0), cadence_rpm=90,
                            samples_per_cycle=SPC)
    assert d["mean_crank_power"] == res.mean_crank_power
    assert np.array_equal(d["crank_power"], res.crank_power[res.cycle()])
    assert f"{res.mean_crank_power:.1f} W" in w["power"].value
    circ = chainopt.simulate(rider, chainopt.Chainring.circular(), cadence_rpm=90,
                             samples_per_cycle=SPC).mean_crank_power
    assert f"circular ring {circ:.1f} W" in w["power"].value
    # the drawn lines are the data
    assert np.array_equal(ex._l_speed.get_ydata()[:-1], d["speed_ratio"])
    assert np.array_equal(ex._l_power.get_ydata(), d["crank_power"])
    assert np.array_equal(ex._l_ring.get_xdata()[:-1], d["outline"][:, 0] * 1e3)
    assert w["figure"].value != png0
    # cadence: a new period and a new power
    w["cadence"].value = 120.0
    assert ex.data["cadence_rpm"] == 120.0
    res120 = chainopt.simulate(rider, chainopt.Chainring.ellipse(1.3, 90.0), cadence_rpm=120,
                               samples_per_cycle=SPC)
    assert ex.data["mean_crank_power"] == res120.mean_crank_power
    assert "120 rpm" in w["power"].value


def test_a_circle_on_the_sliders_is_the_circular_ring(ex):
    w = ex.widgets
    w["n1"].value, w["n2"].value, w["ratio"].value = 1.0, 1.0, 1.0
    d = ex.data
    assert np.allclose(d["speed_ratio"], 1.0, atol=1e-12)
    # a circle turned by the orientation: the same ring up to rounding; the powers agree to the
    # integration's scatter (1e-4 relative at rtol 1e-5 along a line of designs, README)
    assert d["mean_crank_power"] == pytest.approx(d["circular_power"], rel=1e-3)
    gain = 100 * (d["mean_crank_power"] / d["circular_power"] - 1)
    assert abs(gain) < 0.1 and f"({gain:+.2f} %)" in w["power"].value


def test_library_rings_and_back_to_the_sliders(ex):
    w = ex.widgets
    assert w["library"].value == "rn08-90" and ex.data["ring"] == chainopt.rings.get("rn08-90")
    # a browser's slider sends back the library ring's orientation rounded to its step (91.8
    # -> 92): the ring stays the library's
    w["orientation"].value = round(w["orientation"].value)
    assert w["library"].value == "rn08-90" and ex.data["ring"] == chainopt.rings.get("rn08-90")
    w["library"].value = "q-ring-ocp3"
    q3 = chainopt.rings.get("q-ring-ocp3")
    assert ex.data["ring"] == q3
    assert w["ratio"].value == pytest.approx(min(q3.a / q3.b, 1.6), abs=0.01)
    w["library"].value = "osymetric"  # a general (Fourier) ring
    assert ex.data["ring"].kind == "fourier"
    assert "O.symetric" in ex.axes[0].get_title()
    w["n2"].value = 0.8  # a shape slider: the sliders' ring again
    assert w["library"].value == CUSTOM
    assert ex.data["ring"].n2 == pytest.approx(0.8)


def test_a_failed_simulation_is_shown_not_raised(ex, monkeypatch):
    def fail(ring, cadence):
        raise chainopt.IntegrationError("CVODE failed (test)")

    monkeypatch.setattr(ex, "_simulate", fail)
    ex._circular_cache.clear()
    ex.widgets["ratio"].value = 1.2
    assert ex.data["error"] and "CVODE failed" in ex.widgets["power"].value
    assert ex.data["crank_power"].size == 0


def test_debounced_sliders_update_once_quiet(rider):
    ex = Explorer(rider, debounce=0.05, samples_per_cycle=SPC, dpi=40)
    calls = []
    real = ex.update
    ex.update = lambda: calls.append(1) or real()
    for v in (1.1, 1.2, 1.3, 1.4):
        ex.widgets["ratio"].value = v
    ex.wait()
    assert ex.data["ring"].a / ex.data["ring"].b == pytest.approx(1.4)
    assert 1 <= len(calls) <= 4


def test_reoptimize_runs_in_the_background_and_stops(rider):
    ex = Explorer(rider, debounce=0, samples_per_cycle=SPC, dpi=40, budget=400,
                  method="LN_BOBYQA")
    before = ex.data["mean_crank_power"]
    seen = threading.Event()
    w = ex.widgets
    w["progress"].observe(lambda ch: ch["new"] >= 3 and seen.set(), names="value")
    w["optimize"].click()
    assert w["optimize"].disabled and not w["stop"].disabled
    assert seen.wait(120), "the optimization made no progress"
    w["stop"].click()
    ex.wait(120)
    assert not ex.running
    res = ex.last_optimization
    assert res.interrupted and 3 <= res.nfev < 400
    assert w["status"].value.startswith("stopped")
    assert ex.excitation == res.excitation
    # the figure now shows the optimized excitation; OptResult's power is re-simulated at a
    # tighter tolerance: within 1e-4 of it at rtol 1e-5 (bench/bench_tolerance.py), 1e-3 here
    assert ex.data["mean_crank_power"] == pytest.approx(res.mean_crank_power, rel=1e-3)
    assert ex.data["mean_crank_power"] >= before - 1e-3 * abs(before)
    assert not w["optimize"].disabled and w["stop"].disabled


def test_reoptimize_to_the_end_of_its_budget(rider):
    ex = Explorer(rider, debounce=0, samples_per_cycle=SPC, dpi=40, budget=6)
    ex.reoptimize()
    ex.wait(120)
    assert ex.last_optimization.nfev == 6 and ex.widgets["progress"].value == 6
    assert ex.widgets["status"].value.startswith("done")


def test_fixed_excitation_from_a_result(rider, tmp_path):
    import json

    from chainopt.design import DesignSpace

    exc = chainopt.Excitation.default().with_group("VAS", A=0.5)
    x = DesignSpace("circular").encode(exc)
    path = tmp_path / "result.json"
    path.write_text(json.dumps({"circular": {"x": x.tolist()}}))
    ex = Explorer(rider, result=path, arm="circular", debounce=0, samples_per_cycle=SPC,
                  dpi=40)
    assert ex.excitation.group("VAS") == pytest.approx(exc.group("VAS"))
    with pytest.raises(ValueError, match="no arm 'free'"):
        Explorer(rider, result=path, arm="free")
    with pytest.raises(ValueError, match="not both"):
        Explorer(rider, result=path, excitation=exc)
    assert not math.isnan(ex.data["mean_crank_power"])
