"""replay.html in a real browser: headless Chromium driven by selenium.

Loads the page from disk, finds no console errors, scrubs to times and reads the drawn
positions back through the page's ``window.swarmReplay`` hook, checks the canvas and a
screenshot, and measures the frame rate of a 1,000-robot replay.
"""

from __future__ import annotations

import io
import shutil
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from analysis.frames import RunFrames
from analysis.replay import replay_from_run, write_replay
from protocols.base import Protocol
from swarm_des.config import RadioConfig, SwarmConfig
from swarm_des.rundata import write_run_data
from swarm_des.simulation import Simulation

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")
HOW = (
    "needs headless Chromium: apt-get install chromium chromium-driver, and "
    "pip install selenium (the test extra); .ci/run installs them"
)
try:
    import selenium  # noqa: F401

    HAVE_SELENIUM = True
except ImportError:
    HAVE_SELENIUM = False

pytestmark = pytest.mark.skipif(
    not (CHROMIUM and DRIVER and HAVE_SELENIUM), reason=f"no browser: {HOW}"
)


@dataclass(frozen=True, slots=True)
class Hi:
    pass


class Drifter(Protocol):
    """Drifts, greets whoever it hears and links to the first two it heard."""

    def on_start(self, ctx):
        self.heard: list[int] = []
        ctx.set_state("awake")
        ctx.set_velocity(0.2 * np.cos(ctx.id), 0.2 * np.sin(ctx.id))
        ctx.broadcast(Hi())

    def on_message(self, ctx, sender, msg):
        if sender not in self.heard:
            self.heard.append(sender)
            if len(self.heard) <= 2:
                ctx.link(sender)
                ctx.set_state("linked")

    def on_tick(self, ctx):
        ctx.broadcast(Hi())


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    profile = tmp_path_factory.mktemp("chromium-profile")
    for flag in (
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={profile}",
        "--window-size=1200,800",
    ):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(executable_path=DRIVER), options=opts)
    driver.set_script_timeout(30)
    yield driver
    driver.quit()


def open_page(driver, path):
    driver.get(path.resolve().as_uri())
    driver.execute_script("return window.swarmReplay.robots")  # raises if the hook is missing
    return [e for e in driver.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("run")
    cfg = SwarmConfig(
        robots=20,
        arena=(4.0, 4.0),
        dormant=(0.0, 1.0),
        snapshot_interval=0.5,
        radio=RadioConfig(latency="exp:0.2", loss=0.1),
    )
    sim = Simulation(cfg, lambda i: Drifter(), seed=3, message_log=True)
    result = sim.run(until=5.0)
    write_run_data(folder, result, messages=True)
    page = replay_from_run(folder)
    return folder, result, page


def test_the_page_loads_from_disk_without_console_errors(browser, run_folder):
    _, _, page = run_folder
    errors = open_page(browser, page)
    assert errors == []
    assert "http" not in page.read_text(encoding="utf-8").split("<script")[0].lower()


def test_scrubbed_positions_equal_the_trace(browser, run_folder):
    _, result, page = run_folder
    open_page(browser, page)
    for k in (0, 3, len(result.snapshots) - 1):
        snap = result.snapshots[k]
        drawn = browser.execute_script(
            "window.swarmReplay.seek(arguments[0]); return window.swarmReplay.drawn()", snap.time
        )
        assert [tuple(p) for p in drawn] == list(snap.positions), k
    a, b = result.snapshots[4], result.snapshots[5]
    mid = (a.time + b.time) / 2
    drawn = browser.execute_script(
        "window.swarmReplay.seek(arguments[0]); return window.swarmReplay.drawn()", mid
    )
    expected = (np.asarray(a.positions) + np.asarray(b.positions)) / 2
    assert np.allclose(drawn, expected, atol=1e-12)


def test_robots_are_painted_where_the_hook_says(browser, run_folder):
    _, result, page = run_folder
    open_page(browser, page)
    colours = browser.execute_script(
        """
        const r = window.swarmReplay;
        r.seek(arguments[0]);
        const c = document.getElementById('view');
        const ctx = c.getContext('2d');
        const dpr = c.width / c.getBoundingClientRect().width;
        return r.pixels().map(([x, y]) =>
            Array.from(ctx.getImageData(Math.round(x * dpr), Math.round(y * dpr), 1, 1).data));
        """,
        result.snapshots[-1].time,
    )
    assert len(colours) == 20
    assert all(c[:3] != [255, 255, 255] for c in colours)


def test_screenshot_is_not_blank(browser, run_folder):
    _, result, page = run_folder
    open_page(browser, page)
    browser.execute_script("window.swarmReplay.seek(arguments[0])", result.snapshots[-1].time)
    shot = Image.open(io.BytesIO(browser.get_screenshot_as_png())).convert("RGB")
    colours = shot.getcolors(maxcolors=1 << 20)
    assert colours is not None and len(colours) > 20
    white = max(n for n, c in colours if c == (255, 255, 255))
    assert white < 0.97 * shot.width * shot.height


def test_clicking_a_robot_shows_its_details(browser, run_folder):
    _, result, page = run_folder
    open_page(browser, page)
    t = result.snapshots[-1].time
    x, y = browser.execute_script(
        "const r = window.swarmReplay; r.seek(arguments[0]); return r.pixels()[7]", t
    )
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    canvas = browser.find_element(By.ID, "view")
    box = canvas.rect
    ActionChains(browser).move_to_element_with_offset(
        canvas, x - box["width"] / 2, y - box["height"] / 2
    ).click().perform()
    text = browser.execute_script("return window.swarmReplay.details()")
    assert text.startswith("robot 7\n")
    assert f"state {result.snapshots[-1].states[7]}" in text
    assert "last messages:" in text


def test_a_thousand_robots_play(browser, tmp_path):
    # The 30 fps goal is a figure, not an assertion (a loaded machine halves any frame rate):
    # run with -s to see it. What must hold: the page plays, frame after frame, and time moves.
    rng = np.random.default_rng(1)
    n, s = 1000, 120
    start = rng.uniform(0, 60, size=(n, 2))
    steps = rng.normal(0, 0.05, size=(s, n, 2)).cumsum(axis=0)
    pos = np.clip(start + steps, 0, 60)
    rows = pd.DataFrame(
        {
            "t": np.repeat(np.arange(s, dtype=float), n),
            "robot": np.tile(np.arange(n), s),
            "x": pos[..., 0].ravel(),
            "y": pos[..., 1].ravel(),
            "state": np.where(rng.random(s * n) < 0.5, "active", "in-group"),
            "stage": "aggregate",
        }
    )
    links = [(float(t), i, i + 1, 1) for t, i in zip(range(s), range(0, 2 * s, 2), strict=False)]
    frames = RunFrames.from_tables(rows, links, arena=(60.0, 60.0))
    page = write_replay(frames, tmp_path / "big.html")
    assert open_page(browser, page) == []
    fps = browser.execute_async_script(
        "const done = arguments[arguments.length - 1]; window.swarmReplay.fps(3000).then(done);"
    )
    print(f"1,000-robot replay: {fps:.1f} frames per second")
    assert fps > 0
    assert browser.execute_script("return window.swarmReplay.now();") > 0
