"""Manufacturable export (chainopt.export): SVG and DXF files of the pitch curve with the roller
seats at the chain pitch along it."""

import json
import math
import xml.etree.ElementTree as ET

import ezdxf
import numpy as np
import pytest
from scipy.integrate import quad

from chainopt import Chainring, _core, export, paper_optimum, rings

SVG = "{http://www.w3.org/2000/svg}"


def arc(ring, t0, t1):
    """Independent arc length [mm] between curve parameters t0 < t1 (adaptive quadrature of
    |dp/dt|, split at the quarter points where a superellipse's speed may be singular)."""
    def speed(t):
        _, dp = _core.ring_points(ring.params, np.array([t]))
        return float(np.hypot(dp[0, 0], dp[0, 1]))

    cuts = [t0] + [k * math.pi / 2 for k in range(-4, 9) if t0 < k * math.pi / 2 < t1] + [t1]
    return 1e3 * sum(quad(speed, a, b, epsabs=1e-14, epsrel=1e-11, limit=200)[0]
                     for a, b in zip(cuts[:-1], cuts[1:]))


@pytest.mark.parametrize("ring", [Chainring.circular(), paper_optimum(90),
                                  Chainring.superellipse(1.3, 1.0, 0.8, 1.3, 70),
                                  rings.get("osymetric"), rings.get("martin2002-offset")],
                         ids=["circle", "ellipse", "superellipse", "osymetric", "eccentric"])
def test_roller_seats_are_one_pitch_apart_along_the_curve(ring):
    lay = export.tooth_layout(ring)
    assert lay["teeth"] == 42 and lay["scale"] == 1.0
    assert lay["perimeter_mm"] == pytest.approx(533.4, abs=1e-6)
    t = np.unwrap(lay["seat_t"])
    t = t if t[-1] > t[0] else -t  # increasing
    for k in list(range(0, 41, 4)) + [41]:  # a spread of seats, and the closing one
        t0, t1 = t[k], (t[k + 1] if k < 41 else t[0] + 2 * np.pi)
        assert arc(ring, t0, t1) == pytest.approx(12.7, abs=1e-6)
    # the seats are on the pitch curve: each is the ring's point at its parameter
    p, _ = _core.ring_points(ring.params, lay["seat_t"])
    np.testing.assert_allclose(lay["seats_mm"], 1e3 * p, atol=1e-9)
    # the first seat lies on the crank arm (polar angle 0), the curve starts there
    x, y = lay["seats_mm"][0]
    assert y == pytest.approx(0.0, abs=1e-7) and x > 0
    np.testing.assert_allclose(lay["curve_mm"][0], lay["seats_mm"][0], atol=1e-9)
    # straight distances are a little shorter than the arcs
    assert np.all(lay["chord_mm"] < 12.7) and np.all(lay["chord_mm"] > 12.5)


def test_first_seat_direction_and_tooth_centres():
    ring = paper_optimum(90)
    lay = export.tooth_layout(ring, first_seat_deg=90.0)
    x, y = lay["seats_mm"][0]
    assert x == pytest.approx(0.0, abs=1e-7) and y > 0
    # tooth centres halfway (in arc length) between neighbouring seats
    assert len(lay["tips_mm"]) == 42
    for k in (0, 17, 41):
        t0 = lay["seat_t"][k]
        t1 = t0 + np.mod(lay["tip_t"][k] - t0, 2 * np.pi)
        assert arc(ring, t0, t1) == pytest.approx(6.35, abs=1e-6)


def test_chord_pitch_line_gives_the_standard_pitch_circle():
    lay = export.tooth_layout(Chainring.circular(), pitch_line="chord")
    n = 42
    # p / sin(180 deg / N): the standard pitch-circle diameter, 169.945 mm for 42 teeth
    d = 12.7 / math.sin(math.pi / n)
    assert d == pytest.approx(169.945, abs=1e-3)
    assert lay["scale"] == pytest.approx((math.pi / n) / math.sin(math.pi / n), rel=1e-10)
    np.testing.assert_allclose(np.hypot(*lay["seats_mm"].T), d / 2, rtol=1e-9)
    np.testing.assert_allclose(lay["chord_mm"], 12.7, atol=1e-6)
    lay = export.tooth_layout(rings.get("osymetric"), pitch_line="chord")
    np.testing.assert_allclose(lay["chord_mm"], 12.7, atol=1e-6)
    assert 1.0 < lay["scale"] < 1.002


def test_perimeter_not_a_multiple_of_the_pitch():
    ring = Chainring.from_support([0.086, 0.0, 0.005], normalize=False)  # 540.35 mm
    n_exact = ring.perimeter / 0.0127
    assert abs(n_exact - round(n_exact)) > 0.1
    with pytest.raises(ValueError, match=r"not a whole number: it cannot mesh"):
        export.tooth_layout(ring, fit="error")
    lay = export.tooth_layout(ring)
    assert lay["teeth"] == round(n_exact) == 43
    assert lay["scale"] == pytest.approx(43 * 12.7 / (ring.perimeter * 1e3), rel=1e-12)
    assert lay["perimeter_mm"] == pytest.approx(43 * 12.7, rel=1e-12)
    assert lay["ring"].ratio == pytest.approx(ring.ratio, rel=1e-12)


def test_svg_parses_and_carries_the_numbers(tmp_path):
    ring = rings.get("q-ring-ocp3")
    path = tmp_path / "q.svg"
    info = export.export_svg(ring, path, bcd_mm=110.0)
    root = ET.parse(path).getroot()
    assert root.tag == SVG + "svg"
    assert root.get("width").endswith("mm")
    curve = root.find(f".//{SVG}path[@id='pitch-curve']")
    d = curve.get("d")
    assert d.startswith("M ") and d.endswith(" Z")
    pts = np.array([[float(v) for v in seg.split()] for seg in d[2:-2].split(" L ")])
    per = np.hypot(*np.diff(np.r_[pts, pts[:1]], axis=0).T).sum()
    assert per == pytest.approx(533.4, abs=0.01)
    seats = root.findall(f".//{SVG}g[@id='roller-seats']/{SVG}circle[@id]")
    assert len(seats) == 42
    assert root.find(f".//{SVG}g[@id='crank-arm']") is not None
    assert root.find(f".//{SVG}g[@id='bolt-circle-centre']") is not None
    assert root.find(f".//{SVG}g[@id='orientation']") is not None
    text = " ".join(t.text for t in root.iter(SVG + "text"))
    for s in ("teeth 42", "533.4000 mm", "ratio Dmax/Dmin 1.1000", "orientation 109.00 deg",
              f"r_min {ring.r_min * 1e3:.3f} mm", f"r_max {ring.r_max * 1e3:.3f} mm"):
        assert s in text
    meta = json.loads(root.find(f"{SVG}metadata").text)
    assert meta["teeth"] == 42 and meta["ratio"] == pytest.approx(1.1, rel=1e-12)
    assert info["orientation_deg"] == pytest.approx(109.0, abs=1e-9)
    assert info["perimeter_mm"] == pytest.approx(533.4, abs=1e-6)
    assert info["r_min_mm"] == pytest.approx(ring.r_min * 1e3, rel=1e-12)
    assert info["r_max_mm"] == pytest.approx(ring.r_max * 1e3, rel=1e-12)
    assert len(info["seats_mm"]) == 42


def test_dxf_reopens_with_the_polyline_perimeter_and_numbers(tmp_path):
    ring = rings.get("osymetric")
    path = tmp_path / "o.dxf"
    info = export.export_dxf(ring, path, bcd_mm=110.0)
    doc = ezdxf.readfile(path)
    assert doc.units == ezdxf.units.MM
    msp = doc.modelspace()
    plines = msp.query('LWPOLYLINE[layer=="PITCH_CURVE"]')
    assert len(plines) == 1 and plines[0].closed
    pts = np.array([p[:2] for p in plines[0].get_points("xy")])
    per = np.hypot(*np.diff(np.r_[pts, pts[:1]], axis=0).T).sum()
    assert per == pytest.approx(533.4, abs=0.01)
    seats = np.array([(e.dxf.location.x, e.dxf.location.y)
                      for e in msp.query('POINT[layer=="ROLLER_SEATS"]')])
    assert len(seats) == 42
    np.testing.assert_allclose(np.hypot(*np.diff(np.r_[seats, seats[:1]], axis=0).T),
                               export.tooth_layout(ring)["chord_mm"], atol=1e-9)
    assert info["chord_min_mm"] < 12.7 and info["seat_spacing_mm"] == pytest.approx(12.7)
    assert len(msp.query('CIRCLE[layer=="ROLLER_SEATS"]')) == 42
    assert len(msp.query('LINE[layer=="CRANK_ARM"]')) == 1
    assert len(msp.query('LINE[layer=="CENTRE"]')) == 2
    cv = dict(doc.header.custom_vars.properties)
    assert cv["chainopt_teeth"] == "42"
    assert float(cv["chainopt_perimeter_mm"]) == pytest.approx(533.4, abs=1e-6)
    assert float(cv["chainopt_ratio"]) == pytest.approx(1.215, rel=1e-9)
    assert float(cv["chainopt_orientation_deg"]) == pytest.approx(78.0, abs=1e-6)
    assert float(cv["chainopt_r_min_mm"]) == pytest.approx(ring.r_min * 1e3, rel=1e-9)
    mt = " ".join(e.text for e in msp.query("MTEXT"))
    assert "ratio Dmax/Dmin 1.2150" in mt and "teeth 42" in mt


def test_export_rejects_bad_arguments(tmp_path):
    with pytest.raises(TypeError, match="ring must be a chainopt.Chainring"):
        export.export_svg("ring", tmp_path / "x.svg")
    with pytest.raises(ValueError, match="pitch_line must be one of"):
        export.tooth_layout(Chainring.circular(), pitch_line="roller")
    with pytest.raises(ValueError, match="bcd_mm must be > 0"):
        export.export_dxf(Chainring.circular(), tmp_path / "x.dxf", bcd_mm=-1.0)


def test_command_line_library_ring_and_export(tmp_path, capsys):
    import matplotlib

    matplotlib.use("Agg")
    from chainopt.cli import main

    path = tmp_path / "o.svg"
    assert main(["ring", "--library", "osymetric", "--export", str(path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["kind"] == "fourier" and d["ratio"] == pytest.approx(1.215, rel=1e-9)
    ET.parse(path)
    assert main(["ring", "--library", "martin2002-offset", "--plot", "--out", str(tmp_path),
                 "--export", str(tmp_path / "m.dxf")]) == 0
    out = capsys.readouterr().out
    assert "not centrally symmetric" in out and "drawing:" in out
    assert (tmp_path / "ring.png").exists() and (tmp_path / "m.dxf").exists()
    assert main(["ring", "--library", "nope"]) == 2
    assert "no ring 'nope'" in capsys.readouterr().err
    assert main(["ring", "--library", "biopace", "--mode", "paper"]) == 2
    assert "defined only for superellipse rings" in capsys.readouterr().err


def test_tooth_limit_is_checked_before_any_drawing_work(tmp_path):
    """The probe's export_svg(Chainring.circular(10**5)) ran for minutes: drawings have at most
    EXPORT_TEETH_MAX teeth (the largest chainrings made have about 130), refused at once with the
    number and the limit, for both formats and however the teeth arise."""
    import time

    assert 130 < export.EXPORT_TEETH_MAX <= 300
    big = Chainring.circular(10**5)
    for fn, name in ((export.export_svg, "x.svg"), (export.export_dxf, "x.dxf")):
        t0 = time.perf_counter()
        with pytest.raises(ValueError, match=rf"100000 teeth.*EXPORT_TEETH_MAX = "
                                             rf"{export.EXPORT_TEETH_MAX}"):
            fn(big, tmp_path / name)
        assert time.perf_counter() - t0 < 2.0
        assert not (tmp_path / name).exists()
    with pytest.raises(ValueError, match="EXPORT_TEETH_MAX"):
        export.tooth_layout(Chainring.circular(export.EXPORT_TEETH_MAX + 1))
    # a ring kept at its size (normalize=False) whose perimeter is 1000 pitches
    huge = Chainring.from_support([1000 * 0.0127 / (2 * math.pi)], normalize=False)
    with pytest.raises(ValueError, match="1000 teeth"):
        export.tooth_layout(huge)
    assert export.check_teeth(export.EXPORT_TEETH_MAX) == export.EXPORT_TEETH_MAX
    info = export.export_svg(Chainring.circular(130), tmp_path / "big.svg")  # a real big ring
    assert info["teeth"] == 130


def test_csv_pitch_curve_reads_back(tmp_path):
    ring = paper_optimum(90)
    path = tmp_path / "rn90.csv"
    info = export.export_csv(ring, path)
    assert info["format"] == "csv" and info["points"] == 720
    lines = path.read_text().splitlines()
    assert lines[0].startswith("# ") and "# x_mm,y_mm" in lines
    data = [ln for ln in lines if not ln.startswith("#")]
    assert len(data) == 720 and all(ln.count(",") == 1 for ln in data)
    back = Chainring.from_file(path)            # comma detected
    assert back.ratio == pytest.approx(ring.ratio, rel=1e-8)
    assert back.orientation_deg == pytest.approx(ring.orientation_deg, abs=1e-5)
    assert back.perimeter == pytest.approx(ring.perimeter, rel=1e-12)
    with pytest.raises(TypeError, match="ring must be a chainopt.Chainring"):
        export.export_csv("ring", path)
