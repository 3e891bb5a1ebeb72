"""SimResult.animate and `chainopt animate`: the frames follow the simulation and the rider's
own kinematics; the files are written."""

import json
import math

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import chainopt  # noqa: E402
from chainopt.animate import ffmpeg_available  # noqa: E402
from chainopt.cli import main  # noqa: E402

ROWS = {n: i for i, n in enumerate(chainopt.Rider.LEG_POINTS)}


@pytest.fixture(scope="module")
def sim():
    rider = chainopt.Rider.default()
    res = chainopt.simulate(rider, chainopt.paper_optimum(90), cadence_rpm=90,
                            samples_per_cycle=36)
    return rider, res


@pytest.fixture(scope="module")
def anim(sim):
    return sim[1].animate(frames=12)


def test_frames_step_through_one_revolution_in_time(sim, anim):
    _, res = sim
    assert anim.n_frames == 12
    d = np.diff(anim.crank_angle)
    assert np.all(d > 0)
    # 12 of the 36 samples of the revolution, every third one: the last frame is 11/12 round
    assert anim.crank_angle[-1] - anim.crank_angle[0] == pytest.approx(
        res.crank_angle[anim.sample[-1]] - res.crank_angle[anim.sample[0]])
    assert np.ptp(anim.crank_angle) < 2 * math.pi
    assert np.allclose(np.diff(anim.time), res.period / 12, rtol=1e-12)
    # an oval ring: the crank turns through unequal angles in equal times
    assert d.max() / d.min() > 1.1


def test_the_foot_stays_on_the_pedal(sim, anim):
    rider, _ = sim
    L = rider.crank_length
    for k, shift in ((0, 0.0), (1, math.pi)):  # the left crank half a revolution on
        th = anim.crank_angle + shift
        pedal = np.column_stack([L * np.sin(th), L * np.cos(th)])
        # the loop closure solves the chain to rounding: measured 3.3e-16 m (this case)
        assert np.max(np.abs(anim.points[:, k, ROWS["spindle"]] - pedal)) < 1e-12


def test_segments_are_rigid_and_the_hip_fixed(sim, anim):
    rider, _ = sim
    P = anim.points
    assert np.allclose(P[:, :, ROWS["hip"]], rider.hip_world, atol=1e-15)
    spec = rider.spec()
    shank = np.linalg.norm(P[:, :, ROWS["ankle"]] - P[:, :, ROWS["knee"]], axis=-1)
    # rounding only: measured 2.2e-16 relative
    assert np.allclose(shank, np.hypot(*spec["ankle_in_tibia"]), rtol=1e-12)
    foot = np.linalg.norm(P[:, :, ROWS["spindle"]] - P[:, :, ROWS["ankle"]], axis=-1)
    sf = np.add(spec["calcn_in_talus"][:2], spec["spindle_in_calcn"])
    assert np.allclose(foot, np.hypot(*sf), rtol=1e-12)


@pytest.mark.parametrize("i", [0, 5, 11])
def test_drawn_frames_are_the_riders_kinematics(sim, anim, i):
    rider, res = sim
    anim.draw_frame(i)
    for k in (0, 1):
        q = res.joint_angles[anim.sample[i], k]
        pts = rider.leg_points(q)
        line = anim.artists["legs"][k]
        want = pts[[ROWS[n] for n in ("pelvis", "hip", "knee", "ankle", "heel", "spindle",
                                      "ankle")]]
        assert np.array_equal(np.column_stack([line.get_xdata(), line.get_ydata()]), want)
        crank = anim.artists["cranks"][k]
        assert np.array_equal(crank.get_xdata(), [0.0, pts[ROWS["spindle"], 0]])
        paths = rider.muscle_paths(q)
        a = res.actuator("VASLAT")
        vas = anim.artists["muscles"][k][a][0]
        assert np.array_equal(np.column_stack([vas.get_xdata(), vas.get_ydata()]), paths[a][0])
        act = res.activation[anim.sample[i], k, a]
        assert matplotlib.colors.to_rgba(vas.get_color()) == pytest.approx(anim.cmap(act))
    assert f"{math.degrees(anim.crank_angle[i]) % 360:5.1f} deg" in anim._title.get_text()


def test_gif_is_written_with_its_frames(sim, tmp_path):
    from PIL import Image

    _, res = sim
    path = tmp_path / "rider.gif"
    a = res.animate(path, frames=6, dpi=40)
    im = Image.open(path)
    assert im.n_frames == 6
    assert im.size == a.figure.canvas.get_width_height()
    im.seek(0)
    f0 = np.asarray(im.convert("RGB"))
    im.seek(3)
    assert not np.array_equal(f0, np.asarray(im.convert("RGB")))
    assert a._repr_html_().startswith('<img src="data:image/gif;base64,')


def test_mp4_needs_ffmpeg(sim, tmp_path):
    _, res = sim
    a = res.animate(frames=4, dpi=40)
    if ffmpeg_available():
        a.save(tmp_path / "r.mp4")
        assert (tmp_path / "r.mp4").stat().st_size > 0
    else:
        with pytest.raises(RuntimeError, match="ffmpeg"):
            a.save(tmp_path / "r.mp4")
    with pytest.raises(ValueError, match=r"\.gif or \.mp4"):
        a.save(tmp_path / "r.png")


def test_bad_arguments(sim):
    rider, res = sim
    with pytest.raises(ValueError, match="frames"):
        res.animate(frames=37)
    with pytest.raises(ValueError, match="legs"):
        res.animate(legs="left")
    with pytest.raises(TypeError, match="rider"):
        chainopt.animate.animate(res, rider="gait2392")
    bare = chainopt.simulate(rider, chainopt.Chainring.circular(), record=False)
    with pytest.raises(ValueError, match="record"):
        bare.animate()


def test_cli_animate(tmp_path, capsys):
    path = tmp_path / "out" / "a.gif"
    assert main(["animate", str(path), "--library", "q-ring-ocp3", "--frames", "4",
                 "--samples", "24", "--dpi", "30", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["frames"] == 4 and out["bytes"] == path.stat().st_size > 0
    with pytest.raises(SystemExit) as e:
        main(["animate", str(tmp_path / "a.png")])
    assert e.value.code == 2
    assert ".gif or .mp4" in capsys.readouterr().err


def test_muscle_lines_move_with_their_segments(sim, anim):
    rider, res = sim
    idx = rider.path_index()
    L = lambda a, b: np.linalg.norm(a - b, axis=-1)  # noqa: E731
    q = res.joint_angles[anim.sample, 0]
    P = anim.points[:, 0]
    sol = np.array([rider.core.path_points(idx["soleus_r"], qi) for qi in q])  # tibia, calcn
    # the origin rides on the shank, the insertion on the foot: fixed distances (rounding only)
    for pt, a, b in ((sol[:, 0], "knee", "ankle"), (sol[:, -1], "ankle", "spindle")):
        for seg in (a, b):
            d = L(pt, P[:, ROWS[seg]])
            assert np.ptp(d) < 1e-12 * d.max()
    # psoas over its wrap cylinder: the two tangent points lie on the circle, in the world frame
    # x_w = hip_world + R(tilt) (c - hip) (the pelvis frame of Rider's docstring and the model)
    w = rider.wraps["psoas_r"]
    hip = np.array(rider.model["joints"]["hip"]["location_in_parent"][:2])
    t = math.radians(rider.pelvis_tilt_deg)
    rot = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
    c = np.array(rider.hip_world) + rot @ (np.array(w["center"]) - hip)
    wrapped = 0
    for qi in q:
        pts = rider.core.path_points(idx["psoas_r"], qi)
        n_plain = 3  # P1, P4, P5: the wrap removes P2 and P3
        if len(pts) == n_plain + 2:
            wrapped += 1
            assert np.allclose(L(pts[1:3], c), w["radius"], rtol=1e-12)
        else:
            assert len(pts) == n_plain
    assert wrapped > 0
