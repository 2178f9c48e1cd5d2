"""The live view in a real browser: Debian's headless Chromium opens the page a running
session serves and the scene is drawn (a screenshot that is not blank, the page naming the
objects and the activity); the same view replays a --log file with its play control and slider.

Chromium is installed by the project's set-up (``.ci/run``); where it is absent the tests say so.
"""

from __future__ import annotations

import io
import shutil
import socket
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from care_kb.control.run import run
from care_kb.control.session import Session
from care_kb.control.tasks import task
from care_kb.devices.scripted import ScriptedOperator
from care_kb.kb import KnowledgeBase
from care_kb.view import LiveView, ReplayView, load_frames

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
pytestmark = pytest.mark.skipif(
    CHROMIUM is None or CHROMEDRIVER is None,
    reason="Debian's chromium and chromium-driver are not installed (.ci/run installs them: "
           "apt-get install -y chromium chromium-driver)")
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--use-gl=angle", "--use-angle=swiftshader",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--no-first-run", "--window-size=1280,800")
WAIT = 90.0
"""Seconds the page may take to connect and draw on a busy 2-core machine (not a timing test)."""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def browser() -> Iterator[object]:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for flag in FLAGS:
        options.add_argument(flag)
    profile = tempfile.mkdtemp(prefix="care-kb-chromium-")
    options.add_argument(f"--user-data-dir={profile}")
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=options)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def page_text_with(driver: object, words: list[str]) -> str:
    """The page's text once it holds every word (or whatever it holds after WAIT seconds)."""
    deadline = time.monotonic() + WAIT
    text = ""
    while time.monotonic() < deadline:
        text = driver.find_element("tag name", "body").text  # type: ignore[attr-defined]
        if all(w in text for w in words):
            break
        time.sleep(0.5)
    return text


def canvas_pixels(driver: object) -> np.ndarray:
    """The screenshot's 3-D area (left of the panel) as an RGB array."""
    from PIL import Image

    png = driver.get_screenshot_as_png()  # type: ignore[attr-defined]
    image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)
    return image[200:, : int(image.shape[1] * 0.65)]


def blank(pixels: np.ndarray) -> str:
    """Why the 3-D view looks blank, or "" when it is drawn: many colours, and the scene's
    darker shapes on the light background."""
    colours = len(np.unique(pixels.reshape(-1, 3).astype(int), axis=0))
    if colours <= 200:
        return f"the 3-D view looks blank ({colours} colours)"
    dark = (pixels.mean(axis=2) < 180).mean()
    if dark <= 0.01:
        return f"almost nothing drawn: {dark:.3%} of the view is darker than the background"
    return ""


def assert_drawn(driver: object) -> None:
    """The canvas is drawn (software WebGL on a busy machine may take a while to get there)."""
    deadline = time.monotonic() + WAIT
    while (why := blank(canvas_pixels(driver))) and time.monotonic() < deadline:
        time.sleep(1.0)
    assert not why, why


def test_the_live_view_draws_the_scene_and_names_the_objects(browser: object) -> None:
    port = free_port()
    with Session.from_scene("pouring") as session:
        view = LiveView(session, port=port, note="a simulated person drives; time is simulated")
        try:
            the_task = task("pour")
            operator = ScriptedOperator(the_task.subgoals(session.world), seed=0)
            run(session, the_task, operator, seconds=4.0, on_step=view.publish)
            assert view.sent > 0
            assert view.first_drawn(timeout=WAIT) is not None  # the view's process drew a frame
            browser.get(view.url)  # type: ignore[attr-defined]
            text = page_text_with(browser, ["bottle", "bowl", "desk", "intention posterior"])
            for word in ("bottle", "bowl", "desk", "intention posterior", "(pick bottle desk robot_arm)",
                         "simulated person"):
                assert word in text, text
            assert_drawn(browser)
        finally:
            view.close()
        assert view.frames_drawn is not None and 0 < view.frames_drawn <= view.sent


def test_a_log_replays_with_play_and_a_time_slider(browser: object, tmp_path: Path) -> None:
    log = tmp_path / "run.jsonl"
    with Session.from_scene("pouring") as session, log.open("w", encoding="utf-8") as stream:
        the_task = task("pour")
        run(session, the_task, ScriptedOperator(the_task.subgoals(session.world), seed=0), seconds=3.0,
            log=stream)
    frames, world = load_frames(log)
    assert world == "pouring" and frames[-1].t == pytest.approx(3.0, abs=0.011)
    view = ReplayView(frames, KnowledgeBase.from_scene("pouring"), port=free_port())
    try:
        view.seek(2.0)
        assert view.shown == view.index_at(2.0) and frames[view.shown].t <= 2.0 < frames[view.shown + 1].t
        browser.get(view.url)  # type: ignore[attr-defined]
        text = page_text_with(browser, ["bottle", "Play / pause", "time (s)"])
        for word in ("bottle", "bowl", "desk", "Play / pause", "time (s)", "replay of a recorded run"):
            assert word in text, text
        view.toggle()
        assert view.playing
        assert_drawn(browser)
    finally:
        view.close()
