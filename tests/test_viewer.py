"""The viewer without a browser: scene geometry, which sample a time shows, the page's data
encoding, margins and violations, bad input, videos and pictures."""
import json
import re

import numpy as np
import pytest

from helpers import explicit_R  # the test-side rotation
from pp3rss import Robot
from pp3rss.cli import main
from pp3rss.errors import DataFileError, InputError, Pp3rssError
from pp3rss.io import write_actuators, write_motion
from pp3rss.motions import test_motion
from pp3rss.testing import random_params, smooth_motion
from pp3rss.trajectory import Motion
from pp3rss.viewer import animate, page_html, scene_data
from pp3rss.viewer.data import decode_array, scene_json
from pp3rss.viewer.scene import (BODY_ITEMS, ITEMS, VIOLATION_RGB, body_margins, frame_times,
                                 margin_rgb, sample_at, scene_layout, scene_points)


def _motion(params, duration=1.0, rate=100.0, seed=3):
    """A smooth 6-DOF motion about home in which the XY table moves too."""
    t = np.arange(int(round(duration * rate)) + 1) / rate
    pose, pd, pdd = smooth_motion(params, t, amplitude=(0.05, 0.04, 0.02, 0.05, 0.05, 0.4),
                                  seed=seed)
    return Motion(t, pose, pd, pdd, name="smooth")


@pytest.fixture(scope="module")
def robot():
    return Robot(random_params(11))


@pytest.fixture(scope="module")
def motion(robot):
    return _motion(robot.params, duration=2.0)


def test_scene_points_are_the_closed_loop(robot, motion):
    """Against explicit geometry: |A_i - B| = a in the base plane along theta_i, B_i - M =
    R b v'_i with R an explicit product of rotations, and the loop closes: |B_i - A_i| = l."""
    p = robot.params
    theta = robot.inverse_kinematics(motion.pose, continuous=True)[:, 3:]
    P = scene_points(p, motion.pose, theta)
    assert np.ptp(P["B"][:, 0]) > 0.01 and np.ptp(P["B"][:, 1]) > 0.01     # the table moves
    np.testing.assert_array_equal(P["B"][:, 2], 0.0)
    np.testing.assert_array_equal(P["M"], motion.pose[:, :3])
    for k in (0, 37, 100):
        R = explicit_R(motion.pose[k, 3:])
        for i in range(3):
            A, Bi = P[f"A{i + 1}"][k], P[f"B{i + 1}"][k]
            d = A - P["B"][k]
            assert A[2] == 0.0
            assert np.hypot(d[0], d[1]) == pytest.approx(p.a, abs=1e-14)
            assert np.arctan2(d[1], d[0]) == pytest.approx(
                (theta[k, i] + np.pi) % (2 * np.pi) - np.pi, abs=1e-12)
            v = np.array([np.cos(p.beta[i]), np.sin(p.beta[i]), 0.0])
            np.testing.assert_allclose(Bi - P["M"][k], R @ (p.b * v), atol=1e-14)
            assert np.linalg.norm(Bi - A) == pytest.approx(p.l, abs=1e-12)


def test_layout_covers_the_motion(robot, motion):
    L = scene_layout(robot.params, motion.pose)
    x, y = motion.pose[:, 0], motion.pose[:, 1]
    assert L["x_rail_range"][0] < x.min() - robot.params.a < x.max() + robot.params.a \
        < L["x_rail_range"][1]
    assert L["y_rail_range"][0] < y.min() and y.max() < L["y_rail_range"][1]
    # stacked under the base plane: X rails < X carriage < Y rails < Y carriage < hub < 0
    assert (L["z_ground"] < L["z_x_rail"] < L["x_carriage"]["z"][0] < L["x_carriage"]["z"][1]
            <= L["z_y_rail"] - L["rail_size"] / 2 + 1e-12 < L["y_carriage"]["z"][1]
            <= L["hub"]["z"][0] + 1e-12 < L["hub"]["z"][1] == 0.0)
    assert 0 < L["housing"]["z_top"] < motion.pose[:, 2].min()
    json.dumps(L)                                                   # JSON-ready


def test_sample_at_is_the_nearest_sample():
    rng = np.random.default_rng(0)
    t = 3.0 + np.cumsum(rng.uniform(0.001, 0.02, 200))             # non-uniform, not from 0
    rel = t - t[0]
    q = rng.uniform(-0.1, rel[-1] + 0.1, 500)
    got = sample_at(t, q)
    qc = np.clip(q, 0, rel[-1])
    brute = np.argmin(np.abs(rel[None, :] - qc[:, None]), axis=1)
    np.testing.assert_array_equal(got, brute)
    mid = (rel[10] + rel[11]) / 2                                   # a tie: the earlier
    assert sample_at(t, mid) == 10 and sample_at(t, rel[11]) == 11
    assert sample_at(t, -5.0) == 0 and sample_at(t, 1e9) == 199
    assert sample_at(np.array([2.0]), 1.0) == 0


def test_frame_times():
    assert frame_times(1.0, 10).size == 11
    assert frame_times(2.886, 30).size == 87
    np.testing.assert_allclose(np.diff(frame_times(2.0, 25)), 0.04)


def test_margin_colours_and_bodies():
    assert margin_rgb(1.0) == pytest.approx(margin_rgb(0.6))
    np.testing.assert_allclose(margin_rgb(-0.01), VIOLATION_RGB)
    np.testing.assert_allclose(margin_rgb(0.0), (0.85, 0.10, 0.10))
    np.testing.assert_allclose(margin_rgb(0.125), (0.90, 0.425, 0.10))   # half way 0 -> 0.25
    n = 4
    m = {"leg 2": np.array([1.0, 0.5, 0.2, 0.9]), "legs 1-2": np.array([0.8, 0.1, 0.9, 0.9]),
         "theta1": np.full(n, 0.3)}
    bm = body_margins(m, n)
    np.testing.assert_allclose(bm["middle_link_2"], [0.8, 0.1, 0.2, 0.9])
    np.testing.assert_allclose(bm["middle_link_1"], [0.8, 0.1, 0.9, 0.9])
    np.testing.assert_allclose(bm["rotary_link_1"], 0.3)
    assert "middle_link_3" not in bm and "platform" not in bm
    assert set(i for items in BODY_ITEMS.values() for i in items) == set(ITEMS)


def test_page_data_decodes_to_the_exact_numbers(robot, motion):
    margins = {"leg 1": np.linspace(1, -0.2, motion.t.size)}
    viol = [{"limit": "cone_A", "item": "leg 1", "first_sample": 90, "worst_sample": 100}]
    sc = scene_data(robot, motion, margins=margins, violations=viol,
                    title="a </script><b> title & more")
    html = page_html(sc)
    m = re.search(r'<script type="application/json" id="pp3rss-data">(.*?)</script>', html,
                  re.S)
    d = json.loads(m.group(1))
    assert d["format"] == 1
    for key in ("t", "pose", "theta", "Q", "bv"):
        np.testing.assert_array_equal(decode_array(d[key]), sc[key])      # bit for bit
    np.testing.assert_array_equal(decode_array(d["margins"]["leg 1"]), margins["leg 1"])
    assert d["violations"][0]["samples"] == [90, 100]
    assert "<b>" not in scene_json(sc) and "&lt;/script&gt;&lt;b&gt;" in html
    # theta are the continuous inverse kinematics and Q the inverse dynamics of the motion
    q = robot.inverse_kinematics(motion.pose, continuous=True)
    np.testing.assert_array_equal(sc["theta"], q[:, 3:])
    Q = robot.inverse_dynamics(motion.pose, motion.pose_dot, motion.pose_ddot)
    np.testing.assert_allclose(sc["Q"], Q, rtol=1e-12, atol=1e-9)
    # nothing outside the page: no external script, style, image or link
    assert not re.search(r'<(script|link|img|iframe)[^>]+(src|href)=', html)
    assert "default-src 'none'" in html


def test_given_forces_must_be_of_the_same_motion(robot, motion, tmp_path):
    act = robot.inverse_dynamics(motion.pose, motion.pose_dot, motion.pose_ddot)
    q = robot.inverse_kinematics(motion.pose, continuous=True)
    good = {"t": motion.t, "q": q + np.array([0, 0, 0, 2 * np.pi, 0, 0]), "Q": 2 * act,
            "source": "f.csv"}
    np.testing.assert_array_equal(scene_data(robot, motion, forces=good)["Q"], 2 * act)
    with pytest.raises(DataFileError, match=r"f.csv: 200 rows of forces, but the motion has 201"):
        scene_data(robot, motion, forces={**good, "t": motion.t[:-1], "Q": act[:-1], "q": None})
    t2 = motion.t.copy()
    t2[7] += 1e-6
    with pytest.raises(DataFileError, match=r"f.csv: line 9: time t = 0.070001 s, but sample 7"):
        scene_data(robot, motion, forces={**good, "t": t2})
    q2 = good["q"].copy()
    q2[5, 4] += 1e-3
    with pytest.raises(DataFileError, match=r"line 7 \(t = 0.05 s\): column theta2"):
        scene_data(robot, motion, forces={**good, "q": q2})
    with pytest.raises(InputError, match="forces must be"):
        scene_data(robot, motion, forces=act[:, :5])


def test_bad_margins_and_violations(robot, motion):
    n = motion.t.size
    with pytest.raises(InputError, match="unknown item 'leg 4'"):
        scene_data(robot, motion, forces=np.zeros((n, 6)), margins={"leg 4": np.ones(n)})
    with pytest.raises(InputError, match=r"item 'q_x' has shape \(3,\)"):
        scene_data(robot, motion, forces=np.zeros((n, 6)), margins={"q_x": np.ones(3)})
    with pytest.raises(InputError, match="sample out of range"):
        scene_data(robot, motion, forces=np.zeros((n, 6)),
                   violations=[{"limit": "stroke", "item": "q_x", "samples": [n]}])
    sc = scene_data(robot, motion, forces=np.zeros((n, 6)), violations=[
        {"limit": "force_rms", "item": "q_z", "first_sample": None}])
    assert sc["violations"][0]["samples"] == [] and "whole motion" in sc["violations"][0]["label"]


# --- the command ------------------------------------------------------------------------------

@pytest.fixture()
def files(tmp_path, robot):
    p = robot.params
    r = tmp_path / "r.toml"
    r.write_text(p.to_toml())
    m = _motion(p, duration=0.6, rate=50)
    f = tmp_path / "m.csv"
    write_motion(f, m)
    return r, f, m


def test_animate_html_cli(files, tmp_path, capsys):
    r, f, m = files
    out = tmp_path / "v.html"
    assert main(["animate", str(f), "--robot", str(r), "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().err
    assert out.read_text().startswith("<!DOCTYPE html>")


@pytest.mark.parametrize("case", ["extension", "unreachable", "forces length", "forces times",
                                  "size"])
def test_animate_bad_input_leaves_no_file(case, files, tmp_path, capsys, robot):
    r, f, m = files
    out = tmp_path / "v.html"
    argv = ["animate", str(f), "--robot", str(r), "--out", str(out)]
    if case == "extension":
        out = tmp_path / "v.avi"
        argv[-1] = str(out)
        match = r"v.avi: unknown output format '.avi' \(expected .html, .mp4, .gif\)"
    elif case == "unreachable":
        m.pose[12, 2] = 5.0
        write_motion(f, m)
        match = r"m.csv: unreachable pose: sample 12 \(t = 0.24 s\)"
    elif case in ("forces length", "forces times"):
        q = robot.inverse_kinematics(m.pose, continuous=True)
        t = m.t.copy()
        k = slice(None) if case == "forces times" else slice(0, -2)
        if case == "forces times":
            t = t + 0.5
        a = tmp_path / "a.csv"
        z = np.zeros_like(q)
        write_actuators(a, t[k], q[k], z[k], z[k], z[k])
        argv += ["--forces", str(a)]
        match = (r"a.csv: 29 rows of forces, but the motion has 31 samples"
                 if case == "forces length" else r"a.csv: line 2: time t = 0.5 s")
    else:
        out = tmp_path / "v.mp4"
        argv[-1] = str(out)
        argv += ["--size", "321x240"]
        match = r"--size 321x240: width and height must be even for MP4"
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert re.search(match, err), err
    assert err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["r.toml", "m.csv"] + (["a.csv"] if "forces" in case else []))


# --- videos and pictures ----------------------------------------------------------------------

@pytest.mark.parametrize("ext, fps", [(".mp4", 12.0), (".gif", 10.0)])
def test_video_frames_and_duration(ext, fps, robot, tmp_path):
    iio = pytest.importorskip("imageio.v2")
    pytest.importorskip("imageio_ffmpeg")
    m = _motion(robot.params, duration=1.5, rate=40)
    out = tmp_path / f"v{ext}"
    margins = {"leg 2": np.linspace(1.0, -0.5, m.t.size)}
    info = animate(robot, m, out, margins=margins, fps=fps, size=(320, 240), progress=False)
    n = int(np.floor(1.5 * fps + 1e-9)) + 1
    assert info["frames"] == n
    reader = iio.get_reader(out)
    frames = [f for f in reader]
    meta = reader.get_meta_data()
    reader.close()
    assert len(frames) == n
    assert frames[0].shape[:2] == (240, 320)
    if ext == ".mp4":
        assert meta["fps"] == pytest.approx(fps)
        assert meta["duration"] == pytest.approx(n / fps, abs=0.5 / fps)
    else:
        assert meta["duration"] == pytest.approx(1000 / fps)      # ms per frame
    # the frames differ (the robot moves, the cursor and the caption advance)
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).max() > 50
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]   # no temporary left


def test_picture(robot, tmp_path):
    import matplotlib.image as mpimg
    m = _motion(robot.params, duration=0.2, rate=50)
    from pp3rss.viewer import write_picture
    out = tmp_path / "p.png"
    write_picture(scene_data(robot, m), out, sample=3, size=(400, 300))
    img = mpimg.imread(out)
    assert img.shape[:2] == (300, 400)
    assert len(np.unique(img.reshape(-1, img.shape[-1]), axis=0)) > 50     # not blank


def test_video_of_a_failing_run_leaves_no_file(robot, tmp_path, monkeypatch):
    pytest.importorskip("imageio_ffmpeg")
    from pp3rss.viewer import video
    m = _motion(robot.params, duration=0.5, rate=20)
    calls = []

    def boom(self, k):
        calls.append(k)
        if len(calls) > 3:
            raise Pp3rssError("drawing failed")
    monkeypatch.setattr(video.SceneArtist, "update", boom)
    with pytest.raises(Pp3rssError, match="drawing failed"):
        animate(robot, m, tmp_path / "v.mp4", fps=10, size=(128, 96), progress=False)
    assert list(tmp_path.iterdir()) == []


def test_table1_motion_page_for_the_paper_robot(tmp_path):
    robot = Robot.paper()
    m = test_motion("surge", robot.home, rate=50)
    info = animate(robot, m, tmp_path / "s.html")
    assert info["bytes"] > 600_000                 # three.js is inlined


def test_rig_limits_colour_the_scene_and_mark_violations():
    """A robot with limits: the scene's margins and violations come from pp3rss.rig, checked
    here sample by sample against the limits themselves (stroke of q_x, speed of q_x, the
    piston's RMS force)."""
    import dataclasses

    from pp3rss.params import Group, Record
    from pp3rss.rig import example_robot
    rig = example_robot()
    p = rig.params
    # a tighter x stroke and x speed than the surge motion needs
    lim = {name: rec for name, rec in p.limits.items()}
    qx = dict(lim["q_x"].items())
    qx.update(stroke=np.array([-0.05, 0.3]), speed=0.1)
    lim["q_x"] = Record("limits.q_x", qx)
    robot = Robot(dataclasses.replace(p, limits=Group("limits", lim)))
    m = test_motion("surge", robot.home, rate=100)
    scene = scene_data(robot, m)
    x, xd = m.pose[:, 0], m.pose_dot[:, 0]
    stroke_margin = np.minimum(x + 0.05, 0.3 - x) / (0.35 / 2)       # distance to the nearer end
    speed_margin = 1.0 - np.abs(xd) / 0.1
    F = robot.inverse_dynamics(m.pose, m.pose_dot, m.pose_ddot, backend="numpy")[:, 0]
    rec = robot.params.limits.q_x
    expected = np.min([stroke_margin, speed_margin, 1.0 - np.abs(m.pose_ddot[:, 0]) / rec.accel,
                       1.0 - np.abs(F) / rec.force, 1.0 - np.abs(F * xd) / rec.power], axis=0)
    np.testing.assert_allclose(scene["margins"]["q_x"], expected, rtol=0, atol=1e-12)
    marks = {(v["limit"], v["item"]): v["samples"] for v in scene["violations"]}
    assert marks[("stroke", "q_x")] == np.flatnonzero(x < -0.05).tolist()
    assert marks[("speed", "q_x")] == np.flatnonzero(np.abs(xd) > 0.1).tolist()
    # the example rig's yaw motion breaks only the piston's RMS rating: listed, not marked
    y = test_motion("yaw", rig.home, rate=100)
    v = scene_data(rig, y)["violations"]
    assert [(d["limit"], d["item"], d["samples"]) for d in v] == [("force_rms", "q_z", [])]
    # a robot without limits gets no margins
    assert scene_data(Robot.paper(), y)["margins"] == {}


def _label_boxes(fig):
    """(name, window extent) of every text a reader reads on a video frame: the caption, the 3D
    view's title and axis labels and its whole tight box (its tick labels' own extents are not
    reliable in mplot3d), each panel's title, legend, axis labels and drawn tick labels."""
    r = fig.canvas.get_renderer()
    ax3, panels = fig.axes[0], fig.axes[1:]
    out = [("caption", fig._suptitle), ("3d title", ax3.title)]
    out += [(f"3d {a.axis_name}label", a.label) for a in (ax3.xaxis, ax3.yaxis, ax3.zaxis)]
    for i, ax in enumerate(panels):
        out += [(f"panel {i} title", ax.title), (f"panel {i} legend", ax.get_legend())]
        for a in (ax.xaxis, ax.yaxis):
            out.append((f"panel {i} {a.axis_name}label", a.label))
            lo, hi = sorted(a.get_view_interval())
            for loc, t in zip(a.get_majorticklocs(), a.get_majorticklabels()):
                if t.get_visible() and lo - 1e-9 * (hi - lo) <= loc <= hi + 1e-9 * (hi - lo):
                    out.append((f"panel {i} {a.axis_name}tick {t.get_text()}", t))
    boxes = [(n, a.get_window_extent(r)) for n, a in out if a is not None and a.get_visible()
             and (not hasattr(a, "get_text") or a.get_text())]
    return boxes + [("3d view", ax3.get_tightbbox(r))]


@pytest.mark.parametrize("size", [(640, 360), (1280, 720)])
def test_video_frame_labels_do_not_overlap(size):
    """Issue 21, item 11: at 640x360 the GIF's panel titles sat on the tick labels above
    them, the 3D view's z label on the rotary panel's tick labels and a time label on the
    torque legend.  On a frame of the video layout no two label boxes overlap (the 3D view's
    own labels among themselves excepted) and every one is inside the frame."""
    from pp3rss.viewer.video import _caption, _figure
    robot = Robot.paper()
    sc = scene_data(robot, test_motion("yaw", robot.home, rate=100))
    fig, sa, pa, title = _figure(sc, size, plots=True)
    sa.update(150)
    pa.update(150)
    title.set_text(_caption(sc, 150))
    fig.canvas.draw()
    b = _label_boxes(fig)
    assert len(b) > 25
    bad = [(n1, n2) for i, (n1, b1) in enumerate(b) for n2, b2 in b[i + 1:]
           if b1.overlaps(b2) and not (n1.startswith("3d") and n2.startswith("3d"))]
    assert bad == []
    w, h = size
    assert [n for n, x in b if x.x0 < -0.5 or x.y0 < -0.5 or x.x1 > w + 0.5 or x.y1 > h + 0.5] \
        == []
