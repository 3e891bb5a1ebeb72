"""CLI commands simulate, compare and export: exit codes, files written, JSON schema."""
import json
import math
import xml.etree.ElementTree as ET

import pytest

from chainopt.cli import build_parser, main


def test_every_command_has_help_with_examples(capsys):
    p = build_parser()
    sub = next(a for a in p._actions if a.dest == "command")
    for name, sp in sub.choices.items():
        text = sp.format_help()
        assert "usage: chainopt " + name in text
        if name != "demo":
            assert "examples:" in text, name


def test_simulate_json_and_files(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["simulate", "--paper", "90", "--cycles", "2", "--samples", "90", "--csv",
                 "--out", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d) >= {"ring", "cadence_rpm", "mean_crank_power_W", "leg_mean_power_W",
                      "power_meter", "energy_relative_residual", "joint_range_deg",
                      "outside_published_range_deg", "files"}
    assert d["mean_crank_power_W"] > 100
    pm = d["power_meter"]
    assert pm["true_W"] == pytest.approx(d["mean_crank_power_W"])
    assert pm["reading_error_percent"] > 0  # the oval ring: the meter over-reads
    assert d["energy_relative_residual"] < 5e-3
    assert (out / "cycle.png").exists() and (out / "cycle.csv").exists()
    rows = (out / "cycle.csv").read_text().splitlines()
    assert rows[0].startswith("time_s,crank_angle_deg") and len(rows) == 2 * 90 + 2


def test_simulate_from_an_optimization_result(tmp_path, capsys):
    opt = tmp_path / "opt"
    assert main(["optimize", "--budget", "6", "--out", str(opt), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert main(["simulate", "--from-result", str(opt / "result.json"), "--no-plot", "--json",
                 "--out", str(tmp_path / "s")]) == 0
    s = json.loads(capsys.readouterr().out)
    # the reported optimum is the design re-simulated at a tight tolerance
    assert s["mean_crank_power_W"] == pytest.approx(d["free"]["mean_crank_power_W"], rel=2e-4)


def test_compare_ranks_rings(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", "--rings", "circular-42", "rn08-90", "wrong-way-ellipse",
                 "--budget", "4", "--out", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["budget_per_ring"] == 4 and d["cadence_rpm"] == 90.0
    rows = d["ranking"]
    assert [r["rank"] for r in rows] == [1, 2, 3]
    assert {r["key"] for r in rows} == {"circular-42", "rn08-90", "wrong-way-ellipse"}
    p = [r["mean_crank_power_W"] for r in rows]
    assert p == sorted(p, reverse=True)
    circ = next(r for r in rows if r["key"] == "circular-42")
    assert circ["gain_percent"] == pytest.approx(0.0, abs=1e-12)
    for r in rows:
        assert set(r) >= {"name", "power_meter_W", "ratio", "orientation_deg", "nfev"}
    for f in ("ranking.csv", "ranking.json", "ranking.png"):
        assert (out / f).exists()
    assert len((out / "ranking.csv").read_text().splitlines()) == 4


def test_compare_rejects_an_unknown_ring(tmp_path, capsys):
    assert main(["compare", "--rings", "no-such-ring", "--budget", "2",
                 "--out", str(tmp_path)]) == 2
    assert "no-such-ring" in capsys.readouterr().err


@pytest.mark.parametrize("ext", ["svg", "dxf"])
def test_export_writes_a_drawing(tmp_path, capsys, ext):
    f = tmp_path / f"q3.{ext}"
    assert main(["export", str(f), "--library", "q-ring-ocp3", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert f.exists()
    assert info["teeth"] == 42
    assert info["perimeter_mm"] == pytest.approx(533.4, rel=1e-6)
    if ext == "svg":
        ET.parse(f)
    else:
        ezdxf = pytest.importorskip("ezdxf")
        doc = ezdxf.readfile(f)
        assert len(list(doc.modelspace())) > 0


def test_export_rejects_other_extensions(tmp_path, capsys):
    with pytest.raises(SystemExit) as ei:  # a usage error, as argparse's: status 2
        main(["export", str(tmp_path / "ring.png"), "--paper", "90"])
    assert ei.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("chainopt: error: FILE needs a .svg, .dxf or .csv file name")
    assert "ring.png" in err and not (tmp_path / "ring.png").exists()


def test_compare_reads_a_comma_separated_ring_written_by_export(tmp_path, capsys):
    """README: `chainopt compare --rings circular-42 rn08-90 my_ring.csv`.  A ring's pitch curve
    written by `chainopt export my_ring.csv` (comma-separated x, y in mm) is read back with the
    delimiter detected (cmd_compare used to read whitespace only)."""
    csv = tmp_path / "my_ring.csv"
    assert main(["export", str(csv), "--ratio", "1.35", "--orientation", "84.9", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["format"] == "csv" and "," in csv.read_text().splitlines()[-1]
    out = tmp_path / "cmp"
    assert main(["compare", "--rings", "circular-42", "rn08-90", str(csv), "--budget", "2",
                 "--out", str(out), "--json"]) == 0
    rows = {r["key"]: r for r in json.loads(capsys.readouterr().out)["ranking"]}
    assert set(rows) == {"circular-42", "rn08-90", str(csv)}
    assert rows[str(csv)]["ratio"] == pytest.approx(1.35, rel=1e-7)
    assert rows[str(csv)]["orientation_deg"] == pytest.approx(84.9, abs=1e-4)
    # whitespace-separated files still read
    ws = tmp_path / "ring.txt"
    ws.write_text(csv.read_text().replace(",", " "))
    assert main(["compare", "--rings", str(ws), "--budget", "2", "--out", str(out),
                 "--json"]) == 0
    rows = {r["key"]: r for r in json.loads(capsys.readouterr().out)["ranking"]}
    assert rows[str(ws)]["ratio"] == pytest.approx(1.35, rel=1e-7)
    # a name that is neither a file nor a library key: a usage error naming it
    assert main(["compare", "--rings", str(tmp_path / "missing.csv"), "--budget", "2",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "missing.csv" in err and "neither a file nor a ring of the library" in err
