"""Regressions of the bad-input probe: the command line never shows a traceback for a user
error, with one exit status per kind (2 usage, 1 runtime, 130 interrupted) and a one-line
``chainopt: error: ...``; outputs are checked before any computation.  Also the probe's periodic
pedal angle of the rider (340 deg = -20 deg)."""

import json
import os
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import pytest

import chainopt
from chainopt import errors
from chainopt.cli import UsageError, main


def _one_error_line(err: str, *needles) -> str:
    """stderr is exactly one line ``chainopt: error: ...`` containing every needle."""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("chainopt: error: "), err
    assert "Traceback" not in err
    for n in needles:
        assert n in lines[0], (n, err)
    return lines[0]


@pytest.fixture
def a_file(tmp_path):
    """A regular file: any path under it can be neither written nor created (even as root)."""
    f = tmp_path / "afile"
    f.write_text("not a folder\n")
    return f


@pytest.fixture(scope="module")
def huge_force_osim(tmp_path_factory):
    """gait2392 with every max_isometric_force absurd: the integration fails (1e12 N fails
    too, after minutes of tiny steps; 1e300 N overflows at t = 0 and fails in a second)."""
    tree = ET.parse(chainopt.rider.GAIT2392_OSIM)
    for el in tree.iter("max_isometric_force"):
        el.text = "1e300"
    path = tmp_path_factory.mktemp("osim") / "huge_force.osim"
    tree.write(path, encoding="UTF-8", xml_declaration=True)
    return path


# --------------------------------------------------------------------------- runtime errors: 1
@pytest.mark.parametrize("argv", [
    ["--cadence", "400"],                          # the leg cannot follow the crank
    ["--ratio", "100", "--orientation", "90"],     # nor a ratio-100 ellipse
], ids=["cadence-400", "ratio-100"])
def test_integration_errors_exit_1_with_one_line(argv, tmp_path, capsys):
    assert main(["simulate", *argv, "--cycles", "1", "--no-plot", "--out", str(tmp_path)]) == 1
    _one_error_line(capsys.readouterr().err, "CVODE failed at t = ", "crank angle")


def test_a_huge_force_rider_exits_1(huge_force_osim, tmp_path, capsys):
    """The reader refuses muscle forces far beyond any published model (a ModelError, before
    any integration), so the run fails at once with exit 1."""
    assert main(["simulate", "--rider", str(huge_force_osim), "--cycles", "1", "--no-plot",
                 "--out", str(tmp_path)]) == 1
    _one_error_line(capsys.readouterr().err, "non-physical max_isometric_force")


@pytest.mark.parametrize("exc, status", [
    (errors.IntegrationError("CVODE failed\nat t = 1", 1.0, 0.5), 1),
    (errors.ModelError("the leg cannot reach the pedal"), 1),   # a ValueError too: still 1
    (errors.CheckpointError("checkpoint 'c' is in use by another run"), 1),
    (errors.OptimizationError("no usable point"), 1),
    (errors.AccuracyError("energy residual 0.3"), 1),
    (ValueError("cadence_rpm must be > 0, got -1"), 2),
    (TypeError("seed must be an integer, got 'x'"), 2),
    (PermissionError(13, "Permission denied", "report/summary.md"), 1),
    (KeyboardInterrupt(), 130),
], ids=lambda v: type(v).__name__ if isinstance(v, BaseException) else str(v))
def test_every_error_kind_has_its_status(monkeypatch, tmp_path, capsys, exc, status):
    def fail(**kw):
        raise exc

    monkeypatch.setattr(chainopt.study, "optimal_ring", fail)
    assert main(["optimize", "--budget", "4", "--out", str(tmp_path / "o")]) == status
    err = capsys.readouterr().err
    if status == 130:
        assert err == "chainopt: interrupted\n"
    else:
        line = _one_error_line(err)
        if isinstance(exc, OSError):
            assert "report/summary.md" in line and "Permission denied" in line
        else:
            assert line == "chainopt: error: " + " ".join(str(exc).split())


def test_a_genuine_bug_keeps_its_traceback(monkeypatch, tmp_path):
    def bug(**kw):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(chainopt.study, "optimal_ring", bug)
    with pytest.raises(ZeroDivisionError):
        main(["optimize", "--budget", "4", "--out", str(tmp_path / "o")])


# --------------------------------------------------------------------------- outputs: 1, at once
@pytest.mark.parametrize("argv, option", [
    (["simulate", "--cycles", "1", "--out", "{f}/sub"], "--out"),
    (["simulate", "--csv", "--no-plot", "--out", "{f}/sub"], "--out"),
    (["ring", "--plot", "--out", "{f}/sub"], "--out"),
    (["ring", "--export", "{f}/x.svg"], "--export"),
    (["export", "{f}/x.dxf", "--paper", "90"], "FILE"),
    (["export", "{f}/x.csv", "--paper", "90"], "FILE"),
    (["compare", "--budget", "100000", "--out", "{f}/sub"], "--out"),
    (["optimize", "--budget", "100000", "--out", "{f}/sub"], "--out"),
    (["optimize", "--budget", "100000", "--out", "{t}/o", "--checkpoint", "{f}/c.ckpt"],
     "--checkpoint"),
    (["optimize", "--budget", "100000", "--out", "{t}/o", "--checkpoint", "{t}"],
     "--checkpoint"),
    (["reproduce", "--budget", "100000", "--out", "{f}/sub"], "--out"),
    (["demo", "--budget", "100000", "--out", "{f}/sub"], "--out"),
    (["demo", "--budget", "100000", "--out", "{f}"], "--out"),
])
def test_unwritable_outputs_fail_before_any_computation(argv, option, a_file, tmp_path,
                                                        capsys):
    argv = [a.format(f=a_file, t=tmp_path) for a in argv]
    t0 = time.perf_counter()
    assert main(argv) == 1
    assert time.perf_counter() - t0 < 10.0   # not after a 100000-evaluation optimization
    captured = capsys.readouterr()
    _one_error_line(captured.err, f"{option} ", "cannot be")
    assert captured.out == ""                # nothing computed, nothing printed
    assert sorted(os.listdir(tmp_path)) == ["afile"]


def test_the_write_check_leaves_no_trace(tmp_path, capsys):
    out = tmp_path / "new" / "deep" / "folder"
    assert main(["export", str(out / "r.csv"), "--paper", "60"]) == 0
    assert os.listdir(out) == ["r.csv"]
    assert not [n for n in os.listdir(tmp_path) if n.startswith(".chainopt")]
    capsys.readouterr()


# --------------------------------------------------------------------------- usage errors: 2
@pytest.mark.parametrize("argv, needle", [
    (["simulate", "--from-result", "{t}/missing.json", "--no-plot"], "--from-result"),
    (["simulate", "--from-result", "{t}", "--no-plot"], "Is a directory"),
    (["export", "{t}/x.svg", "--from-result", "{t}/missing.json"], "--from-result"),
    (["compare", "--start", "{t}/missing.json", "--rings", "circular-42", "--budget", "2",
      "--out", "{t}/c"], "--start"),
    (["simulate", "--rider", "{t}/missing.osim", "--no-plot"], "gait2392 family"),
    (["optimize", "--rider", "{t}/missing.osim", "--budget", "100000", "--out", "{t}/o"],
     "--rider"),
])
def test_missing_or_unreadable_inputs_exit_2(argv, needle, tmp_path, capsys):
    argv = [a.format(t=tmp_path) for a in argv]
    assert main(argv) == 2
    _one_error_line(capsys.readouterr().err, needle, "cannot be read")


def test_a_bad_result_file_exits_2(tmp_path, capsys):
    bad = tmp_path / "result.json"
    bad.write_text("{not json")
    assert main(["simulate", "--from-result", str(bad), "--no-plot"]) == 2
    _one_error_line(capsys.readouterr().err)
    bad.write_text(json.dumps({"free": {}}))
    assert main(["simulate", "--from-result", str(bad), "--no-plot"]) == 2
    _one_error_line(capsys.readouterr().err, "no arm 'free' with a design vector")


@pytest.mark.parametrize("argv, message", [
    (["ring", "--ratio", "1.2"], "--ratio needs --orientation (deg)"),
    (["simulate", "--ratio", "1.2", "--no-plot"], "--ratio needs --orientation (deg)"),
    (["ring", "--export", "ring.png"], "--export needs a .svg, .dxf or .csv file name"),
    (["export", "ring.pdf", "--paper", "90"], "FILE needs a .svg, .dxf or .csv file name"),
    (["optimize", "--resume"], "--resume needs --checkpoint PATH"),
])
def test_option_combinations_are_usage_errors_with_status_2(argv, message, capsys):
    """They were ``raise SystemExit("chainopt: ...")``: status 1.  Now parser.error style:
    SystemExit with status 2, the one-line message on stderr."""
    with pytest.raises(SystemExit) as ei:
        main(argv)
    assert ei.value.code == 2 and isinstance(ei.value, UsageError)
    assert message in str(ei.value)
    _one_error_line(capsys.readouterr().err, message)


def test_bad_values_exit_2(tmp_path, capsys):
    assert main(["ring", "--ratio", "1.29", "--orientation", "1e20"]) == 2
    _one_error_line(capsys.readouterr().err, "orientation_deg = 1e+20", "too large")
    assert main(["simulate", "--cadence", "-5", "--no-plot"]) == 2
    _one_error_line(capsys.readouterr().err, "cadence_rpm")
    with pytest.raises(SystemExit) as ei:   # argparse's own
        main(["simulate", "--cadence", "fast"])
    assert ei.value.code == 2
    capsys.readouterr()


def test_drawing_tooth_limit_on_the_command_line(tmp_path, capsys):
    from chainopt.export import EXPORT_TEETH_MAX

    for argv in (["ring", "--teeth", "100000", "--export", str(tmp_path / "x.svg")],
                 ["export", str(tmp_path / "x.dxf"), "--teeth", "100000"]):
        t0 = time.perf_counter()
        assert main(argv) == 2
        assert time.perf_counter() - t0 < 5.0
        cap = capsys.readouterr()
        _one_error_line(cap.err, "100000 teeth", f"EXPORT_TEETH_MAX = {EXPORT_TEETH_MAX}")
        assert cap.out == ""
    assert not list(tmp_path.iterdir())
    assert main(["export", str(tmp_path / "x.csv"), "--teeth", "1000"]) == 0  # a curve only
    capsys.readouterr()


# --------------------------------------------------------------------------- as a command
def _run(*argv, cwd):
    return subprocess.run([sys.executable, "-m", "chainopt", *argv], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def test_python_m_chainopt_statuses_without_traceback(a_file, tmp_path):
    p = _run("simulate", "--cadence", "400", "--cycles", "1", "--no-plot", cwd=tmp_path)
    assert p.returncode == 1
    _one_error_line(p.stderr, "CVODE failed")
    p = _run("simulate", "--from-result", "missing.json", "--no-plot", cwd=tmp_path)
    assert p.returncode == 2
    _one_error_line(p.stderr, "--from-result 'missing.json': cannot be read")
    p = _run("optimize", "--budget", "100000", "--checkpoint", "afile/c.ckpt", cwd=tmp_path)
    assert p.returncode == 1
    _one_error_line(p.stderr, "--checkpoint 'afile/c.ckpt'", "'afile' is a file")
    p = _run("optimize", "--resume", cwd=tmp_path)
    assert p.returncode == 2
    assert p.stderr == "chainopt: error: --resume needs --checkpoint PATH\n"
    assert sorted(os.listdir(tmp_path)) == ["afile"]   # no chainopt_output/ created


# --------------------------------------------------------------------------- periodic angles
def test_pedal_angle_is_periodic():
    """Rider(pedal_angle0_deg=340) failed at t = 0 (CVODE error test); it is -20 deg, stored as
    its equivalent in (-180, 180] (exactly), so both simulate to the same power."""
    R = chainopt.Rider
    for given, stored in ((340.0, -20.0), (-20.0, -20.0), (-340.0, 20.0), (180.0, 180.0),
                          (-180.0, 180.0), (360.0, 0.0), (-360.0, 0.0), (200.5, -159.5)):
        assert R.default(pedal_angle0_deg=given).pedal_angle0_deg == stored
    a = R.default(pedal_angle0_deg=340)
    b = R.default(pedal_angle0_deg=-20)
    assert a == b and a.with_(pedal_angle0_deg=700 - 360).pedal_angle0_deg == -20.0
    pa = chainopt.simulate(a, chainopt.Chainring.circular(), cycles=1).mean_crank_power
    pb = chainopt.simulate(b, chainopt.Chainring.circular(), cycles=1).mean_crank_power
    assert pa == pytest.approx(pb, rel=1e-9) and pb > 100
    with pytest.raises(ValueError, match="pedal_angle0_deg must be <= 360"):
        R.default(pedal_angle0_deg=400.0)
