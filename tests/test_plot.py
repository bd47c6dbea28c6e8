"""stepcli plot: series in metres and seconds, achieved speeds by differencing,
deterministic PNGs, transition --plot, and a clear message without matplotlib."""

import json
import sys

import numpy as np
import pytest

from stepcli import api, plot, report
from stepcli.cli import main
from stepcli.errors import StepcliError

from .conftest import ROOT

CLIPS = ROOT / "examples" / "clips"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def real_report(tmp_path_factory):
    """The report of a CMU transition from the shipped example clips."""
    folder = tmp_path_factory.mktemp("plot")
    api.transition_files(CLIPS / "131_03_end.bvh", CLIPS / "131_01_start.bvh", folder / "t.bvh",
                         folder / "t.json", db=api.default_database())
    return folder / "t.json"


def synthetic_report(up_axis="y", scale=0.01) -> dict:
    """A report whose foot moves 3 units/s along +x and 4 units/s up (Y-up), COM 2 units/s along the floor."""
    t = np.arange(11) * 0.1
    foot = np.stack([3.0 * t, 4.0 * t, np.zeros_like(t)], axis=1)
    com = np.stack([2.0 * t, np.zeros_like(t)], axis=1)
    return {
        "tool": "stepcli", "inputs": {"a": "a.bvh", "b": "b.bvh"},
        "units": {"name": "cm", "metres_per_unit": scale, "up_axis": up_axis},
        "chosen": {"method": "step", "model": "fitted", "stepping_foot": "left", "duration": 1.0,
                   "start_foot": [0.0, 0.0, 0.0], "target": [3.0, 0.0, 0.0], "support_position": [0.0, 0.0, 10.0],
                   "timings": {"t0": 0.0, "t1": 0.2, "t2": 0.8, "t3": 1.0}},
        "per_frame": {"time": t.tolist(), "desired_foot": foot.tolist(), "achieved_foot": foot.tolist(),
                      "desired_com": com.tolist(), "achieved_com": com.tolist(),
                      "support_foot": [[0.0, 0.0, 10.0]] * len(t),
                      "foot_speed": [3.0] * len(t), "com_speed": [2.0] * len(t)},
    }


def test_series_are_metres_and_seconds_on_the_floor_axes():
    data = plot.series(synthetic_report())
    assert data["ground_axes"] == "xz"
    assert np.allclose(data["achieved_foot"][-1], [0.03, 0.0])  # x and z of (3, 4, 0) cm, in metres
    assert np.allclose(data["support"], [0.0, 0.1])
    assert np.allclose(data["foot_speed"], 0.03) and np.allclose(data["com_speed"], 0.02)


def test_achieved_speeds_are_differenced_positions():
    data = plot.series(synthetic_report())
    # Along the start -> target chord (+x): the 4 cm/s lift does not count, as in the planned bell.
    assert np.allclose(data["achieved_foot_speed"], 0.03)
    assert np.allclose(data["achieved_com_speed"], 0.02)


def test_achieved_speeds_follow_the_plan_on_a_real_transition(real_report):
    rep = report.read(real_report)
    data = plot.series(rep)
    peak = data["foot_speed"].max()
    assert peak > 0.5  # a real step: the bell peaks well above walking-noise speeds (m/s)
    assert np.max(np.abs(data["achieved_foot_speed"] - data["foot_speed"])) < 0.1 * peak
    com_peak = data["com_speed"].max()
    assert np.max(np.abs(data["achieved_com_speed"] - data["com_speed"])) < 0.15 * com_peak


def test_plot_is_a_deterministic_png_without_software_metadata(real_report, tmp_path):
    assert main(["plot", str(real_report), "-o", str(tmp_path / "one.png")]) == 0
    assert main(["plot", str(real_report), "-o", str(tmp_path / "two.png")]) == 0
    png = (tmp_path / "one.png").read_bytes()
    assert png.startswith(PNG_SIGNATURE) and len(png) > 20_000
    assert png == (tmp_path / "two.png").read_bytes()
    assert b"matplotlib" not in png.lower()


def test_transition_plot_shortcut_draws_the_same_figure(real_report, tmp_path):
    out = tmp_path / "t.bvh"
    assert main(["transition", str(CLIPS / "131_03_end.bvh"), str(CLIPS / "131_01_start.bvh"), "-o", str(out),
                 "--report", str(tmp_path / "t.json"), "--plot", str(tmp_path / "t.png")]) == 0
    assert main(["plot", str(tmp_path / "t.json"), "-o", str(tmp_path / "again.png")]) == 0
    assert (tmp_path / "t.png").read_bytes() == (tmp_path / "again.png").read_bytes()


def test_without_matplotlib_the_message_names_the_extra_and_nothing_is_written(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "matplotlib.figure", None)  # makes the import fail
    out = tmp_path / "t.bvh"
    code = main(["transition", str(CLIPS / "131_03_end.bvh"), str(CLIPS / "131_01_start.bvh"), "-o", str(out),
                 "--plot", str(tmp_path / "t.png")])
    err = capsys.readouterr().err
    assert code == 1 and "pip install 'stepcli[plot]'" in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("content, message, code", [
    (None, "does not exist", 2),
    ("{not json", "not a JSON report", 1),
    (json.dumps({"tool": "other"}), "not a stepcli transition or steps report", 1),
])
def test_unreadable_reports_are_one_line_errors(tmp_path, capsys, content, message, code):
    path = tmp_path / "r.json"
    if content is not None:
        path.write_text(content)
    assert main(["plot", str(path), "-o", str(tmp_path / "r.png")]) == code
    err = capsys.readouterr().err.strip()
    assert message in err and str(path) in err and "\n" not in err
    assert not (tmp_path / "r.png").exists()


def test_output_must_be_png(tmp_path):
    with pytest.raises(StepcliError, match="written as .png"):
        plot.plot_report(synthetic_report(), tmp_path / "figure.jpg")


def test_a_blend_report_without_planned_speeds_still_plots(tmp_path):
    rep = synthetic_report(up_axis="z")
    rep["chosen"]["method"] = "blend"
    rep["per_frame"].update(foot_speed=None, com_speed=None, desired_com=None)
    data = plot.series(rep)
    assert data["ground_axes"] == "xy" and data["foot_speed"] is None
    plot.plot_report(rep, tmp_path / "blend.png")
    assert (tmp_path / "blend.png").read_bytes().startswith(PNG_SIGNATURE)


def test_every_title_sits_by_its_own_panel(real_report):
    """Issue 21: the COM panel's title sat between the two speed panels, where it read as the
    foot-speed panel's axis label. Each axes title must be nearer its own panel than any other,
    and each speed panel says its time axis."""
    fig = plot.figure(report.read(real_report))
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    panels = [ax for ax in fig.axes if ax.get_subplotspec() is not None]
    frames = [ax.get_window_extent(renderer) for ax in panels]

    def gap(box, frame):  # vertical distance between a text box and an axes frame, pixels
        return max(frame.y0 - box.y1, box.y0 - frame.y1, 0.0)

    titled = [(k, ax.title.get_window_extent(renderer)) for k, ax in enumerate(panels) if ax.title.get_text()]
    assert len(titled) >= 2
    for k, box in titled:
        others = [gap(box, f) for j, f in enumerate(frames)
                  if j != k and f.x0 < box.x1 and box.x0 < f.x1]  # panels in the same column
        assert all(gap(box, frames[k]) < g for g in others), panels[k].title.get_text()
    assert [ax.get_xlabel() for ax in panels[1:]] == ["time (s)", "time (s)"]
