"""stepcli sheet: deterministic PNG bytes, a row pair per clip and a column per frame,
the clip drawn in its colour, the report's target only with a report, bounded sizes."""

import io as bytes_io
import os

import numpy as np
import pytest

from stepcli import scene, sheet
from stepcli.cli import main
from stepcli.io import bvh

from .conftest import ROOT, SAMPLES, mocap_file
from .test_view import CMU_A, CMU_B

matplotlib = pytest.importorskip("matplotlib")
from matplotlib import image  # noqa: E402


def pixels(png: bytes) -> np.ndarray:
    """(H, W, 3) 0..255 RGB of a PNG."""
    return (image.imread(bytes_io.BytesIO(png), format="png")[..., :3] * 255).round()


def near(rgb: np.ndarray, colour: str, tolerance: float = 40.0) -> int:
    """How many pixels are within ``tolerance`` (each channel) of a #rrggbb colour."""
    target = np.array([int(colour[k:k + 2], 16) for k in (1, 3, 5)], float)
    return int(np.all(np.abs(rgb - target) <= tolerance, axis=-1).sum())


@pytest.fixture(scope="module")
def step(tmp_path_factory):
    """A 0.8 s CMU transition and its report."""
    folder = tmp_path_factory.mktemp("sheet")
    for method in ("step", "blend"):
        name = "t" if method == "step" else "blend"
        assert main(["transition", str(CMU_A), str(CMU_B), "--duration", "0.8", "--method", method,
                     "-o", str(folder / f"{name}.bvh"), "--report", str(folder / f"{name}.json")]) == 0
    return folder


def test_sheet_bytes_are_deterministic(step, tmp_path):
    outs = [tmp_path / "a.png", tmp_path / "b.png"]
    for out in outs:
        assert main(["sheet", str(step / "t.bvh"), str(SAMPLES / "reactidle_000_a.bvh"), "--report",
                     str(step / "t.json"), "-o", str(out), "--frames", "5"]) == 0
    assert outs[0].read_bytes() == outs[1].read_bytes()


def test_sheet_draws_each_clip_in_its_colour_and_the_target_from_the_report(step):
    clips = scene.load_clips([step / "t.bvh"], [step / "t.json"])
    bare = scene.load_clips([step / "t.bvh"])
    with_report, without = pixels(sheet.png_bytes(clips, 4)), pixels(sheet.png_bytes(bare, 4))
    assert near(with_report, scene.CLIP_COLOURS[0]) > 2000  # the stick figures
    foot = scene.OVERLAY_COLOURS["foot"]
    assert near(with_report, foot, 25) > 4 * 20 and near(without, foot, 25) == 0  # the target, in every cell
    assert near(with_report, scene.OVERLAY_COLOURS["com"], 25) > 0


def test_sheet_size_follows_frames_and_clips(step):
    one = scene.load_clips([step / "t.bvh"])
    two = scene.load_clips([step / "t.bvh", step / "t.bvh"])
    small, wide, tall = (pixels(sheet.png_bytes(c, n)).shape for c, n in ((one, 3), (one, 6), (two, 3)))
    assert wide[1] > 1.7 * small[1] and tall[0] > 1.6 * small[0]


def test_sheet_follows_a_clip_that_travels():
    """CMU 131_01 walks several metres: each cell is centred on the body, which stays in view."""
    clip = bvh.read(mocap_file("cmu/131_01.bvh"))
    clips = [scene.scene_clip(clip, "131_01")]
    windows = sheet._windows(clips, sheet.frame_times(clips, 4))
    assert windows["half"][0] < 1.5  # metres either side of the root, not the whole walk
    assert pixels(sheet.png_bytes(clips, 4)).shape[1] < 1000


def test_sheet_usage_errors(step, tmp_path, capsys):
    assert main(["sheet", str(step / "t.bvh"), "-o", str(tmp_path / "s.jpg")]) == 2
    assert main(["sheet", str(step / "t.bvh"), "-o", str(tmp_path / "s.png"), "--frames", "0"]) == 2
    assert main(["sheet", str(step / "t.bvh"), "-o", str(tmp_path / "s.png"), "--frames", "33"]) == 2
    assert not (tmp_path / "s.png").exists()
    assert "contact sheets are written as .png" in capsys.readouterr().err


DOCS_SHEET = ROOT / "docs" / "viewing_sheet.png"


def test_docs_contact_sheet(step):
    """docs/viewing.md's contact sheet: the step against the naive blend. Rewritten with
    STEPCLI_UPDATE_SCREENSHOTS=1; otherwise compared loosely (another matplotlib may draw
    other bytes), by 16 x 16 block means."""
    png = sheet.png_bytes(scene.load_clips([step / "t.bvh", step / "blend.bvh"],
                                           [step / "t.json", step / "blend.json"]), 6)
    if os.environ.get("STEPCLI_UPDATE_SCREENSHOTS"):
        DOCS_SHEET.write_bytes(png)
    fresh, committed = pixels(png), pixels(DOCS_SHEET.read_bytes())
    assert fresh.shape == committed.shape, "docs/viewing_sheet.png is stale: STEPCLI_UPDATE_SCREENSHOTS=1"
    h, w = (n // 16 * 16 for n in fresh.shape[:2])
    blocks = lambda a: a[:h, :w].reshape(16, h // 16, 16, w // 16, 3).mean(axis=(1, 3))  # noqa: E731
    assert np.abs(blocks(fresh) - blocks(committed)).mean() < 6, "docs/viewing_sheet.png is stale"
