"""serve --view: the live page in a real headless Chromium (the fixtures and skip logic of
test_viewer_browser.py): the page comes from serve's port and fetches nothing else, it shows
the robot moving with the stream (the pose readout and window.pp3rss.points() follow the
set-points' poses, the platform moves), and its buttons change serve's state (seen in the
page's state field, and in serve's transitions and statistics)."""
import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from pp3rss import Robot
from pp3rss.serve import config as scfg
from pp3rss.serve.loop import Server

from test_serve import EXAMPLE
from test_viewer_browser import _errors, _requests, _skip_reason, _wait, browser  # noqa: F401

pytestmark = pytest.mark.skipif(_skip_reason() is not None, reason=_skip_reason() or "")


@pytest.fixture()
def live(tmp_path):
    """``pp3rss serve --view 0`` (any free port) at 200 Hz on a replayed weave, as its own
    process (as a rig runs it: the browser is another process); yields (proc, url, stats path);
    SIGINT at the end (ramp to park, exit 0)."""
    from pp3rss.cueing.vehicle import VehicleMotion, write_vehicle
    v = tmp_path / "v.csv"
    t = np.arange(12001) / 100.0           # a weave for 120 s: a sway cue whenever it starts
    f = np.zeros((t.size, 3))
    f[:, 1], f[:, 2] = 0.8 * np.sin(2 * np.pi * 0.5 * t), 9.81
    write_vehicle(v, VehicleMotion(t, f, np.zeros((t.size, 3)), name="weave"))
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    stats = tmp_path / "s.json"
    cue = tmp_path / "c.toml"
    cue.write_text("[serve]\nramp_time = 0.3\n")
    env = dict(os.environ)
    src = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "src")
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.Popen(
        [sys.executable, "-m", "pp3rss", "serve", "--robot", EXAMPLE, "--replay", str(v),
         "--cue", str(cue), "--setpoints", f"udp:127.0.0.1:{rx.getsockname()[1]}", "--rate",
         "200", "--view", "0", "--duration", "120", "--stats", str(stats)], env=env,
        stderr=subprocess.PIPE, text=True)
    url, lines = None, []
    try:
        for line in proc.stderr:
            lines.append(line)
            m = re.search(r"live page on (http://\S+/)", line)
            if m:
                url = m.group(1)
                break
        assert url, "".join(lines)
        threading.Thread(target=lambda: lines.extend(proc.stderr), daemon=True).start()
        yield proc, url, stats, lines
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        try:
            proc.wait(60)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        rx.close()


def _pose_of_readout(text):
    """x, y, z [m] and roll, pitch, yaw [deg] of the page's readout."""
    w = text.split()
    return np.array([float(w[1]), float(w[6]), float(w[11]), float(w[4][:-1]),
                     float(w[9][:-1]), float(w[14][:-1])])


def test_live_page_follows_the_stream_and_its_buttons_drive_serve(browser, live):  # noqa: F811
    proc, url, stats, lines = live
    browser.get_log("browser")
    browser.get_log("performance")
    browser.get(url)
    _wait(browser, "window.pp3rss && window.pp3rss.ready && window.pp3rss.live.connected",
          "the live page did not connect", timeout=60)
    js = browser.execute_script
    _wait(browser, "window.pp3rss.live.state() === 'parked'", "no parked state shown", timeout=60)
    # start from the page: serve starts (its log says so), the page shows it running
    browser.find_element("id", "live-start").click()
    _wait(browser, "window.pp3rss.live.state() === 'running'", "start did not run", timeout=60)
    # it moves with the stream: frames keep coming, the platform's y (the lane change's sway
    # cue) changes, and each drawn frame is what the page shows (points, readout, state)
    poses, t0 = [], time.monotonic()
    while not (len({s for s, _ in poses}) >= 6 and time.monotonic() - t0 > 3.0
               and np.ptp([p[1] for _, p in poses]) > 5e-3):
        assert time.monotonic() - t0 < 60, poses
        got = js("var l = window.pp3rss.live; return [l.last.seq, l.last.pose, "
                 "window.pp3rss.points().M, document.getElementById('readout').textContent,"
                 "l.last.state_name, document.getElementById('live-state').textContent]")
        seq, pose, M, readout, name, shown = got
        assert np.allclose(M, pose[:3], atol=1e-12)
        r = _pose_of_readout(readout)
        assert np.allclose(r[:3], pose[:3], atol=6e-5)
        assert np.allclose(r[3:], np.degrees(pose[3:]), atol=6e-3)
        assert shown == name
        poses.append((seq, pose))
        time.sleep(0.1)
    seqs = [s for s, _ in poses]
    assert seqs == sorted(seqs)
    y = np.array([p[1] for _, p in poses])
    assert np.ptp(y) > 5e-3, np.ptp(y)
    # e-stop from the page: the page's state field, and serve's transition
    browser.find_element("id", "live-estop").click()
    _wait(browser, "window.pp3rss.live.state() === 'e-stop'", "e-stop did not stop", timeout=60)
    # start again, then stop: ramps to park
    browser.find_element("id", "live-start").click()
    _wait(browser, "window.pp3rss.live.state() === 'starting' || "
          "window.pp3rss.live.state() === 'running'", "start after the e-stop", timeout=60)
    browser.find_element("id", "live-stop").click()
    _wait(browser, "['stopping', 'parked'].indexOf(window.pp3rss.live.state()) >= 0",
          "stop did not ramp to park", timeout=60)
    assert js("return window.pp3rss.live.last.counts.page_commands") == 4
    # nothing fetched but the page and its WebSocket, from serve's own origin; no errors
    origin = url.rstrip("/")
    reqs = _requests(browser)
    assert reqs and all(u.startswith(origin) or u.startswith(origin.replace("http", "ws"))
                        for u in reqs), reqs
    assert _errors(browser) == []
    # serve's side: the transitions the buttons asked for, the page's commands counted
    proc.send_signal(signal.SIGINT)
    rc = proc.wait(60)
    time.sleep(0.5)                           # the reader thread takes the last lines
    text = "".join(lines)
    assert rc == 0, text
    for arrow in ("parked -> starting (start)", "-> e-stop (e-stop)",
                  "e-stop -> starting (start)", "-> stopping (stop)", "stopping -> parked"):
        assert arrow in text, text
    s = json.load(open(stats))
    assert s["control"]["page"] == 4 and s["safety"]["violations"] == 0
    assert s["view"]["commands"] == 4 and s["view"]["frames"] > 10


def test_view_needs_a_free_port_and_says_so(tmp_path):
    from pp3rss.errors import Pp3rssError
    from pp3rss.serve.telemetry import OutSimInput
    from pp3rss.viewer.live import LiveView
    robot = Robot.from_toml(EXAMPLE)
    cue_cfg, serve_cfg = scfg.load(None)
    srv = Server(robot, cue_cfg, serve_cfg, OutSimInput("127.0.0.1", 0, serve_cfg),
                 ("127.0.0.1", 9))
    busy = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    busy.bind(("127.0.0.1", 0))
    busy.listen()
    try:
        with pytest.raises(Pp3rssError, match="--view 127.0.0.1:.*cannot listen"):
            LiveView(srv, "127.0.0.1", busy.getsockname()[1])
    finally:
        busy.close()
        srv.close()
