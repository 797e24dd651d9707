"""The viewer's pages in a real headless Chromium (Debian's chromium and chromium-driver,
through selenium): no console errors, no network requests, points() equal to the kinematics,
a canvas that is drawn and changes with time, play/pause, margin colours and violation marks,
and the report's page with its tables and figures."""
import base64
import io
import json
import os
import shutil
import tempfile
import time

import numpy as np
import pytest

from pp3rss import Robot
from pp3rss.kinematics import platform_vectors
from pp3rss.testing import random_params, smooth_motion
from pp3rss.trajectory import Motion
from pp3rss.viewer import scene_data, write_page
from pp3rss.viewer.scene import VIOLATION_RGB, margin_rgb

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
FLAGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run",
         "--disable-extensions", "--disable-default-apps", "--window-size=1280,800"]


def _skip_reason():
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install 'pp3rss[test]')"
    missing = [n for n, p in (("chromium", CHROMIUM), ("chromium-driver", CHROMEDRIVER))
               if not os.access(p, os.X_OK)]
    if missing:
        return (f"no headless browser: install the Debian packages {' and '.join(missing)} "
                "(apt-get install -y chromium chromium-driver)")
    return None


pytestmark = pytest.mark.skipif(_skip_reason() is not None, reason=_skip_reason() or "")


@pytest.fixture(scope="module")
def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    profile = tempfile.mkdtemp(prefix="pp3rss-chromium-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for f in FLAGS + [f"--user-data-dir={profile}"]:
        opts.add_argument(f)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    driver.set_script_timeout(20)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def _open(driver, path, hook=True):
    driver.get_log("browser")                       # drop what earlier pages logged
    driver.get_log("performance")
    driver.get(path.as_uri())
    if hook:
        t0 = time.monotonic()
        while not driver.execute_script("return !!(window.pp3rss && window.pp3rss.ready)"):
            assert time.monotonic() - t0 < 15, "the page did not set up window.pp3rss"
            time.sleep(0.05)


def _errors(driver):
    return [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]


LOCAL = ("file", "data", "blob", "about", "chrome", "chrome-untrusted", "devtools")


def _requests(driver):
    """URLs the browser asked the network for (any scheme but the local ones: file:, data:,
    blob:, about:, and the browser's own chrome:// and devtools:// pages)."""
    out = []
    for e in driver.get_log("performance"):
        msg = json.loads(e["message"])["message"]
        if msg["method"] in ("Network.requestWillBeSent", "Network.webSocketCreated"):
            url = msg["params"].get("request", {}).get("url") or msg["params"].get("url", "")
            if url.split(":", 1)[0].lower() not in LOCAL:
                out.append(url)
    return out


def _canvas(driver, selector="gl"):
    """The RGB pixels (H, W, 3) of a canvas, read through toDataURL."""
    import matplotlib.image as mpimg
    url = driver.execute_script(f"return document.getElementById('{selector}').toDataURL()")
    img = mpimg.imread(io.BytesIO(base64.b64decode(url.split(",", 1)[1])), format="png")
    return (img[..., :3] * 255).round().astype(int)


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    """A random robot on a smooth 6-DOF motion (the XY table moves), with constructed margins
    and violations: leg 2 is violated on samples 120..140."""
    robot = Robot(random_params(5))
    t = np.arange(301) / 100.0
    pose, pd, pdd = smooth_motion(robot.params, t, amplitude=(0.08, 0.06, 0.02, 0.06, 0.05, 0.6),
                                  seed=4)
    motion = Motion(t, pose, pd, pdd, name="smooth")
    n = t.size
    leg2 = np.full(n, 0.8)
    leg2[120:141] = -0.1
    margins = {"leg 2": leg2, "theta1": np.linspace(1.0, 0.0, n), "q_x": np.full(n, 0.9)}
    violations = [{"limit": "cone_A", "item": "leg 2", "samples": list(range(120, 141))}]
    scene = scene_data(robot, motion, margins=margins, violations=violations)
    path = tmp_path_factory.mktemp("page") / "smooth.html"
    write_page(scene, path)
    return {"robot": robot, "motion": motion, "path": path, "margins": margins}


def test_points_equal_the_kinematics(browser, page):
    robot, m = page["robot"], page["motion"]
    _open(browser, page["path"])
    p = robot.params
    q = robot.inverse_kinematics(m.pose, continuous=True)
    _, P = platform_vectors(p, m.pose)
    worst = 0.0
    assert np.ptp(m.pose[:, 0]) > 0.05 and np.ptp(m.pose[:, 1]) > 0.05    # the table moves
    for k in (0, 1, 57, 150, 233, 300):
        got = browser.execute_script(f"window.pp3rss.setTime({float(m.t[k] - m.t[0])!r});"
                                     "return [window.pp3rss.sample(), window.pp3rss.points()];")
        assert got[0] == k
        pts = got[1]
        B = np.array([m.pose[k, 0], m.pose[k, 1], 0.0])
        M = m.pose[k, :3]
        want = {"B": B, "M": M}
        for i in range(3):
            want[f"A{i + 1}"] = B + p.a * np.array([np.cos(q[k, 3 + i]), np.sin(q[k, 3 + i]), 0])
            want[f"B{i + 1}"] = M + P[k, i]
        assert set(pts) == set(want)
        for name, w in want.items():
            worst = max(worst, float(np.abs(np.array(pts[name]) - w).max()))
    assert worst < 1e-6, worst
    # between samples: the nearest one is shown
    k = browser.execute_script("window.pp3rss.setTime(0.0149); return window.pp3rss.sample()")
    assert k == 1
    assert browser.execute_script("return window.pp3rss.duration") == pytest.approx(3.0)
    assert _errors(browser) == []
    assert _requests(browser) == []


def test_the_request_and_error_detectors_can_fail(browser, tmp_path):
    """A page that fetches something is caught by both detectors (they are not blind)."""
    bad = tmp_path / "bad.html"
    bad.write_text('<!DOCTYPE html><img src="http://127.0.0.1:9/x.png">'
                   '<script>console.error("boom")</script>')
    _open(browser, bad, hook=False)
    requests, errors, t0 = [], [], time.monotonic()
    while not ("http://127.0.0.1:9/x.png" in requests
               and any("boom" in e["message"] for e in errors)):
        assert time.monotonic() - t0 < 15, (requests, errors)   # seen within 15 s, or it fails
        time.sleep(0.02)
        requests += _requests(browser)       # the logs are drained by each read: keep them
        errors += _errors(browser)


def test_canvas_is_drawn_and_changes_with_time(browser, page):
    _open(browser, page["path"])
    browser.execute_script("window.pp3rss.setTime(0)")
    a = _canvas(browser)
    browser.execute_script("window.pp3rss.setTime(1.7)")
    b = _canvas(browser)
    assert a.shape[0] > 200 and a.shape[1] > 300
    assert len(np.unique(a.reshape(-1, 3), axis=0)) > 100         # shaded, not blank
    background = np.array([0xe9, 0xec, 0xf1])
    assert (np.abs(a - background).sum(axis=-1) > 30).mean() > 0.05   # the robot covers >5 %
    changed = (np.abs(a - b).sum(axis=-1) > 30).mean()
    assert changed > 0.002, changed
    browser.execute_script("window.pp3rss.setTime(0)")
    np.testing.assert_array_equal(_canvas(browser), a)             # same time, same picture
    assert _errors(browser) == []


def _wait(driver, condition, what, timeout=20):
    """Wait until the page's script `condition` (a JS expression) is true: conditions, not
    fixed sleeps, so that a loaded machine only makes the test slower."""
    from selenium.webdriver.support.ui import WebDriverWait
    WebDriverWait(driver, timeout, poll_frequency=0.02).until(
        lambda d: d.execute_script(f"return !!({condition})"), message=what)


def _after_frames(driver, n, expr):
    """The value of the JS expression `expr` after n more animation frames of the page (frames
    in which a playing viewer would have moved on)."""
    return driver.execute_async_script(
        "var done = arguments[arguments.length - 1], n = arguments[0];"
        "function f() { if (--n <= 0) done(" + expr + "); else requestAnimationFrame(f); }"
        "requestAnimationFrame(f);", n)


def test_play_and_pause(browser, page):
    _open(browser, page["path"])
    js = browser.execute_script
    t0 = time.monotonic()
    js("window.pp3rss.setTime(0.2); window.pp3rss.setSpeed(1); window.pp3rss.play()")
    # it runs: the time passes 0.45 (0.25 s of play), and at speed 1 no faster than the clock
    _wait(browser, "window.pp3rss.time() > 0.45", "play did not advance the time past 0.45 s")
    t1 = js("return window.pp3rss.time()")
    assert js("return window.pp3rss.playing") is True
    assert t1 - 0.2 <= time.monotonic() - t0 + 0.02, t1     # speed 1: real time, not faster
    js("window.pp3rss.pause()")
    t2 = js("return window.pp3rss.time()")
    assert js("return window.pp3rss.playing") is False
    # ten animation frames later (each would have moved a playing viewer on) it stands still
    assert _after_frames(browser, 10, "window.pp3rss.time()") == t2
    assert js("return window.pp3rss.playing") is False
    # the play button toggles too, and the displayed sample follows the time
    t0 = time.monotonic()
    js("document.getElementById('play').click()")
    assert js("return window.pp3rss.playing") is True
    _wait(browser, f"window.pp3rss.time() != {t2!r}", "the play button did not play")
    js("document.getElementById('play').click()")
    assert js("return window.pp3rss.playing") is False
    t3, k3 = js("return [window.pp3rss.time(), window.pp3rss.sample()]")
    # forward: the viewer loops over the 3 s, so a slow machine may have wrapped past the end
    ahead = (t3 - t2) % js("return window.pp3rss.duration")
    assert 0 < ahead <= time.monotonic() - t0 + 0.02, (t2, t3)
    assert k3 == round(t3 * 100)
    assert _errors(browser) == []


def test_margins_colour_bodies_and_violations_are_marked(browser, page):
    _open(browser, page["path"])
    js = browser.execute_script
    js("window.pp3rss.setTime(1.3)")                       # sample 130: leg 2 violated
    c = js("return window.pp3rss.bodyColors()")
    np.testing.assert_allclose(c["middle_link_2"], VIOLATION_RGB)
    np.testing.assert_allclose(c["rotary_link_1"], margin_rgb(1.0 - 130 / 300), atol=1e-12)
    np.testing.assert_allclose(c["x_carriage"], margin_rgb(0.9))
    np.testing.assert_allclose(c["middle_link_1"], (0.25, 0.45, 0.85))     # no margin given
    assert js("return window.pp3rss.margins()['leg 2']") == -0.1
    js("window.pp3rss.setTime(0.5)")
    np.testing.assert_allclose(js("return window.pp3rss.bodyColors()")["middle_link_2"],
                               margin_rgb(0.8))
    # the time line: magenta marks between 1.2 s and 1.4 s of the 3 s, nowhere else
    marks = _canvas(browser, "marks")
    magenta = np.all(np.abs(marks - np.array(VIOLATION_RGB) * 255) < 3, axis=-1).any(axis=0)
    cols = np.flatnonzero(magenta)
    assert cols.size > 0
    css_w = browser.execute_script(
        "return document.getElementById('marks').getBoundingClientRect().width")
    x = cols * css_w / marks.shape[1]                     # CSS pixels
    frac = (x - 8) / (css_w - 16)                         # the slider's thumb inset: 8 px
    assert 0.39 < frac.min() and frac.max() < 0.48, (frac.min(), frac.max())   # 1.2..1.4 s
    assert "cone_A (leg 2)" in browser.find_element("id", "violations").text
    assert _errors(browser) == []


def test_report_page_renders_tables_and_figures(browser, tmp_path):
    from pp3rss.report import build_report
    robot = Robot(random_params(8))
    out = tmp_path / "rep"
    build_report(robot, out=out, engines=(), rate=40, motions=["heave", "yaw"],
                 log=lambda *a: None)
    _open(browser, out / "index.html", hook=False)
    js = browser.execute_script
    t0 = time.monotonic()
    while not js("return Array.from(document.images).every(i => i.complete)"):
        assert time.monotonic() - t0 < 15
        time.sleep(0.05)
    imgs = js("return Array.from(document.images).map(i => [i.getAttribute('src'), "
              "i.naturalWidth, i.naturalHeight])")
    assert {s for s, _, _ in imgs} >= {"robot.png", "forces_heave.png", "forces_yaw.png",
                                       "positions_heave.png"}
    assert all(w > 300 and h > 200 for _, w, h in imgs), imgs
    tables = js("return Array.from(document.querySelectorAll('table')).map("
                "t => [t.rows.length, t.rows[0].cells.length, t.getBoundingClientRect().height])")
    assert len(tables) >= 2 and all(r > 2 and c >= 3 and h > 40 for r, c, h in tables), tables
    text = browser.find_element("tag name", "body").text
    assert "peak |Q| [N, N m]" in text                   # a cell with '|' stays one cell
    assert "Verdict:" in text
    links = js("return Array.from(document.querySelectorAll('a')).map(a => a.getAttribute('href'))")
    assert {"animate_heave.html", "animate_yaw.html", "robot_home.html"} <= set(links)
    assert _errors(browser) == [] and _requests(browser) == []
    # the embedded 3D view at home, and an animation page, work from the report folder
    browser.switch_to.frame(browser.find_element("css selector", "iframe.viewer"))
    t0 = time.monotonic()
    while not js("return !!(window.pp3rss && window.pp3rss.ready)"):
        assert time.monotonic() - t0 < 15
        time.sleep(0.05)
    home = js("return window.pp3rss.points()")
    browser.switch_to.default_content()
    assert home["M"] == pytest.approx(list(robot.home[:3]), abs=1e-12)
    _open(browser, out / "animate_yaw.html")
    assert browser.execute_script("return window.pp3rss.duration") > 2.0
    assert _errors(browser) == [] and _requests(browser) == []
