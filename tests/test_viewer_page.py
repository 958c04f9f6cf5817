"""The standalone page, opened in headless Chromium: the robot is drawn (not a blank canvas)."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

import redres
from redres import viewer
from redres.viewer.screenshot import screenshot

CONTROLS_BAR = 40  # [px] meshcat's "Open Controls" bar at the top, left out of the counts


def _drawn_fraction(picture) -> float:
    """The fraction of pixels (below the controls bar) that are not the page's white."""
    pixels = np.asarray(Image.open(picture).convert("RGB"), dtype=float)[CONTROLS_BAR:]
    return float(np.mean(np.abs(pixels - 255.0).max(axis=2) > 30))


def _page(tmp_path, name, robots=(), motions=None):
    with viewer.ViewerServer() as server:
        if robots:
            viewer.show(server, list(robots), motions, live=False)
        else:  # the same page settings, nothing drawn: the blank canvas to compare with
            for node in ("/Grid", "/Axes", "/Background"):
                server.visualizer[node].set_property("visible", False)
        return viewer.write_html(server.visualizer, tmp_path / f"{name}.html")


@pytest.fixture(scope="module")
def blank(tmp_path_factory):
    folder = tmp_path_factory.mktemp("blank")
    return _drawn_fraction(screenshot(_page(folder, "blank"), folder / "blank.png"))


def test_blank_page_is_blank(blank):
    assert blank < 0.001


@pytest.mark.slow  # plans the 3PRRR, two browser runs
def test_3prrr_plan_page_draws_the_robot(tmp_path, blank):
    robot = redres.load("3prrr", variant="3PRRR")
    page = _page(tmp_path, "3prrr", [robot], [redres.plan(robot)])
    text = page.read_text()
    assert "http://" not in text.split("<script>", 1)[1].split("MeshCat.Viewer", 1)[1]  # no server, no network
    drawn = _drawn_fraction(screenshot(page, tmp_path / "3prrr.png"))
    assert drawn > 0.02 and drawn > 20 * max(blank, 1e-4)


@pytest.mark.slow  # two browser runs
def test_five_bar_page_draws_the_robot(tmp_path, blank):
    page = _page(tmp_path, "five_bar", [redres.load("five_bar")])
    drawn = _drawn_fraction(screenshot(page, tmp_path / "five_bar.png"))
    assert drawn > 0.02 and drawn > 20 * max(blank, 1e-4)


@pytest.mark.slow  # a browser on the live scene
def test_a_slider_in_chromium_reaches_python():
    """meshcat's JavaScript slider callback, run by a real browser, sends the value back through the bridge."""
    import subprocess
    import tempfile
    import time

    from redres.viewer.screenshot import find_chromium
    from redres.viewer.sliders import Sliders

    robot = redres.load("five_bar")
    with viewer.ViewerServer() as server, tempfile.TemporaryDirectory() as profile:
        sliders = Sliders(server, viewer.show(server, robot)[0])
        browser = subprocess.Popen([find_chromium(), "--headless", "--no-sandbox", "--disable-gpu",
                                    "--enable-unsafe-swiftshader", "--no-first-run", "--disable-background-networking",
                                    "--disable-component-update", "--disable-sync", f"--user-data-dir={profile}",
                                    "--remote-debugging-port=0", server.web_url],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            target = sliders.pose[0] + 0.01
            events = {}
            deadline = time.monotonic() + 30
            while "task x" not in events and time.monotonic() < deadline:  # until the page has loaded
                # move the slider as a user would: set its value in the page, which runs its callback
                server.send("set_control_value", "task x", value=target, invoke_callback=True)
                time.sleep(0.5)
                events = server.control_events()
        finally:
            browser.kill()
            browser.wait()
        assert events["task x"] == pytest.approx(target, abs=1e-4)  # the slider's step
        assert sliders.apply(events)
        assert robot.pose(sliders.q)[0] == pytest.approx(events["task x"], abs=1e-9)
