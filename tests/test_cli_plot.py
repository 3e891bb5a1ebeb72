"""The command line, the plotting helpers and the notebooks (executed in a Jupyter kernel)."""

import json
import os

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import chainopt  # noqa: E402
from chainopt.cli import main  # noqa: E402
from chainopt.plotting import plot_crank_speed, plot_ring  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_demo_writes_the_figure_and_summary(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--budget", "6"]) == 0
    out = capsys.readouterr().out
    assert "ratio Dmax/Dmin    1.2900" in out and "91.8 deg" in out
    assert "optimal ring" in out and (tmp_path / "optimize_90rpm" / "result.json").exists()
    png = tmp_path / "demo_ring_90rpm.png"
    assert png.exists() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_ring_json(capsys):
    assert main(["ring", "--ratio", "1.29", "--orientation", "91.8", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["ratio"] == pytest.approx(1.29, rel=1e-12)
    assert d["orientation_deg"] == pytest.approx(91.8, abs=1e-9)
    assert d["perimeter_m"] == pytest.approx(0.5334, rel=1e-12)
    assert d["period_s"] == pytest.approx(60 / 90, rel=1e-15)


def test_ring_plot_and_examples_from_help(tmp_path, capsys):
    assert main(["ring", "--paper", "60", "--plot", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "ring.png").exists()
    assert main(["ring", "--superellipse", "1.2", "1", "0.8", "1.1", "95", "--cadence",
                 "120"]) == 0
    assert "superellipse" not in capsys.readouterr().err


def test_cli_reports_bad_input_without_a_traceback(capsys):
    assert main(["ring", "--ratio", "0.8", "--orientation", "90"]) == 2
    assert "ratio must be >= 1.0, got 0.8" in capsys.readouterr().err
    assert main(["ring", "--superellipse", "1", "1", "3", "1", "0"]) == 2
    assert "n1 = 3.0" in capsys.readouterr().err
    with pytest.raises(SystemExit) as ei:
        main(["ring", "--ratio", "1.2"])  # needs --orientation: a usage error, status 2
    assert ei.value.code == 2
    assert capsys.readouterr().err == "chainopt: error: --ratio needs --orientation (deg)\n"


def test_plot_helpers_return_their_axes():
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(1, 2)
    rings = [chainopt.paper_optimum(r) for r in (60, 90, 120)]
    assert plot_ring(rings, axs[0]) is axs[0]
    assert plot_crank_speed(rings, 90, axs[1], regions=(330, 30, 150, 210)) is axs[1]
    # the plotted speed curve is omega/omega_c of the ring
    line = axs[1].get_lines()[0]
    ck = rings[0].crank_kinematics(90, n=721)
    np.testing.assert_allclose(line.get_ydata()[:-1], ck.speed_ratio)
    ax = plot_ring(chainopt.Chainring.circular())
    assert ax.get_aspect() == 1.0
    plt.close("all")
    with pytest.raises(TypeError, match=r"rings\[1\] must be a Chainring"):
        plot_ring([rings[0], "ring"])


def _notebooks():
    folder = os.path.join(REPO, "notebooks")
    return sorted(os.path.join(folder, f) for f in os.listdir(folder) if f.endswith(".ipynb"))


@pytest.mark.parametrize("path", _notebooks(), ids=os.path.basename)
def test_notebook_runs_in_a_kernel_and_is_stored_without_outputs(path, monkeypatch):
    # as Jupyter runs it: every cell through an IPython kernel (display calls, magics and
    # widgets included), from the notebooks/ folder, matplotlib's inline backend; the
    # optimizations with a tiny budget; any cell's error fails the test
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.get("outputs", []) == [] and cell.get("execution_count") is None
    monkeypatch.setenv("CHAINOPT_NOTEBOOK_BUDGET", "12")
    monkeypatch.delenv("MPLBACKEND", raising=False)
    client = NotebookClient(nb, timeout=600, kernel_name="python3", allow_errors=False,
                            resources={"metadata": {"path": os.path.dirname(path)}})
    client.execute()
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            assert out.get("output_type") != "error", out
    shown = {k for cell in nb.cells for out in cell.get("outputs", [])
             for k in out.get("data", {})}
    if os.path.basename(path) == "07_explore.ipynb":
        # the explorer widget and the animation (an inline GIF) were displayed
        assert "application/vnd.jupyter.widget-view+json" in shown and "text/html" in shown


def test_optimize_command_writes_a_report(tmp_path, capsys):
    out = tmp_path / "opt"
    assert main(["optimize", "--budget", "8", "--seed", "1", "--out", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d) >= {"cadence_rpm", "circular", "free", "gain_percent", "paper_table1"}
    # both arms had the same total budget; the free one started at the first circular optimum
    assert d["free"]["nfev"] <= 8 + 2 and d["circular"]["nfev"] <= 8 + 2
    # method "converge" has no separate first circular optimum: the free arm starts from the
    # circular one
    first = d["circular_first"] or d["circular"]
    assert d["free"]["mean_crank_power_W"] >= first["mean_crank_power_W"]
    from chainopt.optimize import CONVERGE

    k = CONVERGE["starts"]
    assert d["free"]["certificate"]["starts"] == k and len(d["free"]["starts"]) == k
    assert d["paper_table1"] == [997.4, 1027.4, 3.0, 1.29, 91.8]
    for f in ("result.json", "summary.md", "optimal_ring.png", "cycle_circular.png",
              "cycle_free.png"):
        assert (out / f).exists(), f
    assert json.loads((out / "result.json").read_text()) == d


def test_reproduce_command_writes_table1_and_figures(tmp_path, capsys):
    out = tmp_path / "rep"
    assert main(["reproduce", "--cadences", "90", "--budget", "6", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "Table 1" in text and "997.4 / 1027.4" in text
    rows = (out / "table1.csv").read_text().strip().splitlines()
    assert rows[0].startswith("cadence_rpm,circular_W,optimal_W") and len(rows) == 2
    for f in ("results.json", "fig3_crank_speed.png", "fig4_rings.png", "fig5_region_work.png",
              "fig6_excitation_timing.png", "fig7_fiber_states.png", "knee_loads.png"):
        assert (out / f).exists(), f
    res = json.loads((out / "results.json").read_text())
    rw = np.array(res["cadences"]["90.0"]["region_work_J"]["circular"])
    assert rw.shape == (4, 15)
    kl = res["cadences"]["90.0"]["knee_loads"]
    assert len(kl["circular"]["compression"]["impulse_Ns"]) == 4
    assert kl["circular"]["compression"]["peak_N"] > 0
    # joint ranges of the optima, in results.json and in the summary
    assert (out / "joint_ranges.png").exists()
    jr = res["cadences"]["90.0"]["joint_ranges_deg"]["free"]
    assert set(jr) == {"hip", "knee", "ankle"}
    for j in jr.values():
        assert j["max"] - j["min"] == pytest.approx(j["rom"])
        assert j["outside_deg"] >= 0
    assert res["joint_range_bound_deg"]["worst"] == pytest.approx(4.12, abs=0.05)
    summary = (out / "summary.md").read_text()
    assert "## Joint ranges of the optima" in summary
    assert f"{jr['knee']['min']:.1f}-{jr['knee']['max']:.1f}" in summary
    assert res["optimizations_wall_time_s"] > 0


def test_region_work_sums_to_the_musculotendon_work():
    from chainopt.study import region_work

    r = chainopt.Rider.default()
    res = chainopt.simulate(r, chainopt.Chainring.circular(), samples_per_cycle=720)
    rw = region_work(res)
    # regions tile the cycle; trapezoid on 720 samples vs the integrated work state
    np.testing.assert_allclose(rw.sum(axis=0), res.energy.musculotendon_work_by_actuator[0],
                               rtol=2e-3, atol=0.05)
