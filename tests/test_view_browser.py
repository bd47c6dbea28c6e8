"""The viewer page in a real browser: headless Chromium (Debian's chromium and
chromium-driver, `make browser`), driven by selenium, loading pages written by
`stepcli view`, `transition --view` and `steps --view` from file://.

Checked on each page: it loads with no console errors; the skeleton is drawn (the
pixels where its root projects change when the skeletons are hidden); the frame
buttons, play/pause, keys, speed and loop move the timeline and the frame counter
says where it is, and the picture changes with it; overlays appear with a report;
#frame=N opens paused at N. One browser for the whole module.

The screenshots in docs/viewing.md come from here: with STEPCLI_UPDATE_SCREENSHOTS=1
this module rewrites them; otherwise it compares the fresh screenshot with the
committed one loosely (block means), since a browser's PNG bytes are not deterministic.
Without a browser these tests skip, saying why; under CI (CI set) they fail instead.
"""

import io as bytes_io
import json
import os
import shutil
import tempfile
import time

import numpy as np
import pytest

from stepcli.cli import main

from .conftest import ROOT, SAMPLES, mocap_file
from .test_view import CMU_A, CMU_B, FOUR_STEPS, page_data, rope, z_up_centimetres

VIEWPORT = (1200, 700)
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--disable-quic",
                  "--no-first-run", "--disable-background-networking", "--disable-component-update",
                  "--disable-sync", "--mute-audio", "--hide-scrollbars")
WAIT_S = 60.0  # a bound on waiting for the page under load, not a timing assertion
SHOTS = {"transition": ROOT / "docs" / "viewing_transition.png", "steps": ROOT / "docs" / "viewing_steps.png"}


def _missing_browser() -> str | None:
    """Why there is no browser to test with, or None."""
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install -e '.[dev]')"
    for program in ("chromium", "chromedriver"):
        if shutil.which(program) is None:
            return f"{program} not found (make browser: Debian's chromium and chromium-driver)"
    return None


@pytest.fixture(scope="module")
def browser():
    reason = _missing_browser()
    if reason is not None:
        if os.environ.get("CI"):
            pytest.fail(f"CI must run the browser tests, but {reason}")
        pytest.skip(reason)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = shutil.which("chromium")
    for flag in CHROMIUM_FLAGS:
        options.add_argument(flag)
    profile = tempfile.mkdtemp(prefix="stepcli-chromium-")
    options.add_argument(f"--user-data-dir={profile}")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=options)
    driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride", {
        "width": VIEWPORT[0], "height": VIEWPORT[1], "deviceScaleFactor": 1, "mobile": False})
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    """Pages to load: the sample transition, a 4-step plan, both with the naive blend beside them."""
    folder = tmp_path_factory.mktemp("pages")
    assert main(["transition", str(CMU_A), str(CMU_B), "--duration", "0.8", "-o", str(folder / "step.bvh"),
                 "--report", str(folder / "step.json"), "--view", str(folder / "transition.html")]) == 0
    assert main(["steps", str(CMU_A), "--footprints", FOUR_STEPS, "-o", str(folder / "steps.bvh"),
                 "--report", str(folder / "steps.json"), "--view", str(folder / "steps.html")]) == 0
    return folder


class Page:
    """A loaded viewer page and the checks every test makes on it."""

    def __init__(self, driver, path, fragment=""):
        self.driver = driver
        driver.get_log("browser")  # drop what earlier pages said
        started = time.perf_counter()
        driver.get(path.resolve().as_uri() + fragment)
        self.until("window.stepcliViewer && (window.stepcliViewer.ready || window.stepcliViewer.failed)")
        self.load_s = time.perf_counter() - started
        assert self.hook("failed") is None, self.hook("failed")
        self.frames = self.hook("frames")
        self.ready_ms = self.hook("readyMs")

    def js(self, script, *args):
        return self.driver.execute_script(script, *args)

    def hook(self, name):
        value = self.js(f"const v = window.stepcliViewer['{name}']; return typeof v === 'function' ? v() : v;")
        return value

    def until(self, condition: str):
        deadline = time.monotonic() + WAIT_S
        while not self.js(f"return Boolean({condition});"):
            assert time.monotonic() < deadline, f"page never reached: {condition}"
            time.sleep(0.05)

    def drawn(self):
        """Wait until the picture on screen is of the current frame, after any pending change."""
        renders = self.hook("renders")
        self.js("window.stepcliViewer.redraw();")
        self.until(f"window.stepcliViewer.renders() > {renders} && "
                   "window.stepcliViewer.renderedFrame === window.stepcliViewer.frame()")

    def shot(self) -> np.ndarray:
        from matplotlib import image

        png = self.driver.get_screenshot_as_png()
        return (image.imread(bytes_io.BytesIO(png), format="png")[..., :3] * 255).round()

    def click(self, element_id, times=1):
        from selenium.webdriver.common.by import By

        for _ in range(times):
            self.driver.find_element(By.ID, element_id).click()

    def text(self, element_id) -> str:
        from selenium.webdriver.common.by import By

        return self.driver.find_element(By.ID, element_id).text

    def console_errors(self) -> list:
        """What the page logged as errors or warnings (GPU driver chatter aside)."""
        return [e for e in self.driver.get_log("browser")
                if e["level"] == "SEVERE" or (e["level"] == "WARNING" and e.get("source") != "rendering")]

    def with_skeletons(self, visible: bool) -> np.ndarray:
        self.js(f"window.stepcliViewer.setSkeletonsVisible({str(visible).lower()});")
        self.drawn()
        return self.shot()


def patch(image: np.ndarray, point: dict, half: int = 3) -> np.ndarray:
    x, y = int(round(point["x"])), int(round(point["y"]))
    return image[y - half:y + half + 1, x - half:x + half + 1]


def changed_pixels(a: np.ndarray, b: np.ndarray) -> int:
    return int((np.abs(a - b).max(axis=-1) > 30).sum())


def assert_skeletons_drawn(page, clips: int):
    """Each clip's root is drawn: its pixels differ from what is behind it once the skeletons are hidden."""
    shown = page.with_skeletons(True)
    roots = [page.js(f"return window.stepcliViewer.pointPixel({c});") for c in range(clips)]
    hidden = page.with_skeletons(False)
    page.with_skeletons(True)
    for c, root in enumerate(roots):
        assert root["visible"], f"clip {c}'s root is off screen: {root}"
        difference = np.abs(patch(shown, root) - patch(hidden, root)).mean()
        assert difference > 40, f"clip {c}: nothing drawn at its root {root} (difference {difference:.1f})"


def loose_match(fresh: np.ndarray, committed_path) -> float:
    """Mean absolute difference (0..255) of 24 x 14 block means: a moved figure or a blank canvas shows,
    anti-aliasing and a few pixels of pose do not."""
    from matplotlib import image

    committed = (image.imread(committed_path)[..., :3] * 255).round()
    assert committed.shape == fresh.shape, f"{committed_path} is {committed.shape}, the page {fresh.shape}"
    blocks = lambda a: a[: 700 // 14 * 14, : 1200 // 24 * 24].reshape(14, 50, 24, 50, 3).mean(axis=(1, 3))  # noqa: E731
    return float(np.abs(blocks(fresh) - blocks(committed)).mean())


def keep_screenshot(page, name: str):
    """Rewrite the docs screenshot on request, else compare loosely with the committed one."""
    fresh = page.shot()
    path = SHOTS[name]
    if os.environ.get("STEPCLI_UPDATE_SCREENSHOTS"):
        path.write_bytes(page.driver.get_screenshot_as_png())
    elif path.exists():
        assert loose_match(fresh, path) < 12, f"{path} no longer looks like the page: STEPCLI_UPDATE_SCREENSHOTS=1"
    else:
        pytest.fail(f"{path} is missing: run with STEPCLI_UPDATE_SCREENSHOTS=1 to make it")


def test_transition_page_plays_steps_and_shows_the_report(browser, pages):
    page = Page(browser, pages / "transition.html")
    print(f"\ntransition page: {(pages / 'transition.html').stat().st_size / 1024:.0f} KB, ready "
          f"{page.ready_ms:.0f} ms after navigation, {page.load_s:.2f} s with the driver")
    assert page.hook("three") == json.loads((ROOT / "tools/viewer/package.json").read_text())[
        "dependencies"]["three"].split(".")[1]
    assert page.frames == 97 and page.hook("playing")
    page.click("play")  # pause
    page.click("first")
    page.drawn()
    assert_skeletons_drawn(page, 2)
    first = page.shot()
    # Three frames on with the button, and the counters say so.
    page.click("step-forward", 3)
    page.drawn()
    assert page.hook("frame") == 3 and not page.hook("playing")
    assert page.text("frame-counter") == "frame 3 / 96" and page.text("time") == "0.025 s"
    assert page.js("return window.stepcliViewer.clipFrames();") == [3, 3]
    page.js("window.stepcliViewer.setFrame(60);")
    page.drawn()
    sixty = page.shot()
    assert changed_pixels(first, sixty) > 500, "the picture did not change from frame 0 to 60"
    # The arrow keys step too.
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.keys import Keys

    ActionChains(browser).send_keys(Keys.ARROW_LEFT).perform()
    page.until("window.stepcliViewer.frame() === 59")
    assert page.text("frame-counter") == "frame 59 / 96"
    # Overlays from both reports; hiding them changes the picture where the target is drawn.
    assert all(n > 5 for n in page.js("return window.stepcliViewer.reportObjects();"))
    target = page.js("return window.stepcliViewer.targetPixel(0);")
    shown = page.with_skeletons(False)
    page.click("show-report")
    hidden = page.with_skeletons(False)
    page.click("show-report")
    page.with_skeletons(True)
    assert target["visible"] and np.abs(patch(shown, target, 6) - patch(hidden, target, 6)).mean() > 10
    assert page.js("return window.stepcliViewer.footprints();")[0] >= 1  # the support foot's, at least
    # Play, then pause: the counter reads the frame the timeline stopped on.
    page.click("play")
    page.until("window.stepcliViewer.frame() !== 59")
    page.click("play")
    page.drawn()
    stopped = page.hook("frame")
    assert page.text("frame-counter") == f"frame {stopped} / 96"
    assert browser.current_url.endswith(f"#frame={stopped}")  # a paused page's address names its frame
    page.js("window.stepcliViewer.setFrame(40);")
    page.drawn()
    keep_screenshot(page, "transition")
    assert page.console_errors() == []


def test_frame_fragment_opens_paused_at_that_frame(browser, pages):
    page = Page(browser, pages / "transition.html", "#frame=42")
    assert page.hook("frame") == 42 and not page.hook("playing")
    assert page.text("frame-counter") == "frame 42 / 96"
    assert page.text("time") == "0.350 s"
    page.js("location.hash = '#frame=12';")
    page.until("window.stepcliViewer.frame() === 12")
    page = Page(browser, pages / "transition.html", "#frame=9999")  # held at the last frame
    assert page.hook("frame") == 96
    assert page.console_errors() == []


@pytest.mark.parametrize("fragment", ["#frame=1e5", "#frame=5.7", "#frame=-3", "#frame=0x10", "#frame=٣"])
def test_a_fragment_that_is_not_a_whole_frame_number_is_ignored(browser, pages, fragment):
    """Issue 22 item 16: `#frame=1e5` opened frame 1 and `#frame=5.7` frame 5 (the digits before the
    first other character). Only a whole frame number opens the page paused; anything else is no frame."""
    browser.get("about:blank")  # a new load, not a fragment change on the page before
    page = Page(browser, pages / "transition.html", fragment)
    assert page.hook("playing") and page.console_errors() == []


def test_speed_and_loop(browser, pages):
    from selenium.webdriver.support.ui import Select
    from selenium.webdriver.common.by import By

    page = Page(browser, pages / "transition.html", "#frame=80")
    Select(browser.find_element(By.ID, "speed")).select_by_visible_text("0.25x")
    assert page.hook("speed") == 0.25
    Select(browser.find_element(By.ID, "speed")).select_by_visible_text("2x")
    page.click("loop")  # off: playing stops on the last frame
    page.click("play")
    page.until("!window.stepcliViewer.playing()")
    assert page.hook("frame") == 96 and page.text("frame-counter") == "frame 96 / 96"
    page.click("loop")  # on: playing wraps to the start
    page.click("play")
    page.until("window.stepcliViewer.frame() < 50")
    page.click("play")
    assert page.console_errors() == []


def test_steps_page_shows_four_steps_beside_the_blend(browser, pages):
    page = Page(browser, pages / "steps.html", "#frame=150&layout=side")
    print(f"\nsteps page: {(pages / 'steps.html').stat().st_size / 1024:.0f} KB, ready {page.ready_ms:.0f} ms")
    assert page.hook("layout") == "side" and page.hook("frame") == 150
    data = page_data((pages / "steps.html").read_text())
    assert page.frames == data["clips"][0]["frames"]
    steps, blend = page.js("return window.stepcliViewer.reportObjects();")
    assert steps >= 4 * 8 and blend == 0  # four targets with their paths; the blend has no report
    assert_skeletons_drawn(page, 2)
    left, right = (page.js(f"return window.stepcliViewer.pointPixel({c});") for c in (0, 1))
    assert abs(left["x"] - right["x"]) > 100  # side by side
    keep_screenshot(page, "steps")
    assert page.console_errors() == []


def test_shared_captures_side_by_side(browser, tmp_path):
    """A cut of CMU 131_01 (120 fps, its odd unit), a Bandai clip (cm, a carrier root) and a
    LAFAN1 cut (cm, 30 fps) on one timeline."""
    cuts = []
    for name, source, frames in (("cmu.bvh", "cmu/131_01.bvh", "0:360"), ("bandai.bvh",
                                 "bandai/dataset-1_bow_active_001.bvh", "0:90"),
                                 ("lafan1.bvh", "lafan1/push1_subject2.bvh", "0:90")):
        cuts.append(tmp_path / name)
        assert main(["convert", str(mocap_file(source)), str(cuts[-1]), "--frames", frames]) == 0
    page_path = tmp_path / "shared.html"
    assert main(["view", *map(str, cuts), "-o", str(page_path), "--paused"]) == 0
    page = Page(browser, page_path)
    assert not page.hook("playing") and page.hook("layout") == "side"  # three worlds: side by side
    assert page.frames == 360  # 3 s at 120 fps on the first clip's frames
    assert_skeletons_drawn(page, 3)
    before = page.shot()
    page.js("window.stepcliViewer.setFrame(240);")
    page.drawn()
    assert page.js("return window.stepcliViewer.clipFrames();") == [240, 60, 60]
    assert changed_pixels(before, page.shot()) > 500
    assert page.console_errors() == []


def test_any_up_axis_and_a_skeleton_without_feet(browser, tmp_path):
    from stepcli.io import bvh

    motion = bvh.read(SAMPLES / "reactidle_000_a.bvh")
    paths = [tmp_path / "zup_cm.bvh", tmp_path / "no_feet.bvh"]
    bvh.write(z_up_centimetres(motion), paths[0])
    bvh.write(rope(), paths[1])
    page_path = tmp_path / "odd.html"
    assert main(["view", *map(str, paths), "-o", str(page_path), "--layout", "side"]) == 0
    page = Page(browser, page_path, "#frame=20")
    assert_skeletons_drawn(page, 2)
    assert "bones only" in page.text("clips")
    assert page.console_errors() == []


def test_each_clips_overlays_have_their_own_colours_and_the_legend_says_which(browser, pages):
    """The step and the naive blend share a target (the blend runs into the same placed B):
    their overlays are drawn in different colours, rings of one place both show, and the
    legend has a row per clip with the colours its overlays are drawn in."""
    from selenium.webdriver.common.by import By

    page = Page(browser, pages / "transition.html", "#frame=96")
    step, blend = page.hook("overlayColours")
    assert all(step[kind] != blend[kind] for kind in ("foot", "com", "support")), (step, blend)
    rows = browser.find_elements(By.CSS_SELECTOR, "#legend-clips .legend-clip")
    assert [r.text.split(":")[0] for r in rows] == ["step.bvh", "naive blend (not written; for comparison)"]

    def swatch(row, kind):
        rgb = row.find_element(By.CSS_SELECTOR, f".key[data-kind='{kind}']").value_of_css_property("background-color")
        return "#" + "".join(f"{int(v):02x}" for v in rgb[rgb.index("(") + 1:rgb.index(")")].split(",")[:3])

    for row, drawn in zip(rows, (step, blend)):
        assert {kind: swatch(row, kind) for kind in ("foot", "com", "support")} == drawn
    # On screen: each clip's target ring is drawn nearer its own colour than the other's.
    shown = page.with_skeletons(False)
    colours = [np.array([int(c[i:i + 2], 16) for i in (1, 3, 5)], float) for c in (step["foot"], blend["foot"])]
    for c in (0, 1):
        ring = page.js(f"return window.stepcliViewer.targetPixel({c}, 0, true);")
        assert ring["visible"]
        seen = patch(shown, ring, 1).reshape(-1, 3).mean(axis=0)
        own, other = (np.linalg.norm(seen - colours[k]) for k in (c, 1 - c))
        assert own < other, f"clip {c}'s target ring at {ring} looks {seen}, not {colours[c]}"
    page.with_skeletons(True)
    assert page.console_errors() == []


def test_a_concat_page_shows_the_transition_with_a_margin(browser, tmp_path):
    """A --concat clip runs A, the step and B whole; its page shows the transition and a second
    either side, counting the file's frames, and `view --frames :` shows all of it."""
    out = tmp_path / "cc.bvh"
    assert main(["transition", str(CMU_A), str(CMU_B), "--concat", "-o", str(out), "--report",
                 str(tmp_path / "cc.json"), "--view", str(tmp_path / "cc.html")]) == 0
    rep = json.loads((tmp_path / "cc.json").read_text())["concat"]
    first, count, total = rep["transition_first_frame"], rep["transition_frames"], rep["total_frames"]
    shown = max(first - 120, 0), min(first + count + 120, total)  # 1 s at 120 fps either side
    assert shown[1] < total  # the sample's B runs on for more than a second
    page = Page(browser, tmp_path / "cc.html", f"#frame={first}")
    assert page.hook("firstFrame") == shown[0] and page.frames == shown[1] - shown[0]
    assert page.hook("frame") == first - shown[0]
    assert page.text("frame-counter") == f"frame {first} / {shown[1] - 1}"
    assert_skeletons_drawn(page, 2)
    assert page.console_errors() == []
    assert main(["view", str(out), "--report", str(tmp_path / "cc.json"), "-o", str(tmp_path / "all.html"),
                 "--frames", ":"]) == 0
    whole = Page(browser, tmp_path / "all.html")
    assert whole.hook("firstFrame") == 0 and whole.frames == rep["total_frames"]
    assert whole.console_errors() == []
