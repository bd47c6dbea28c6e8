"""Section 4 foot model: area, monotone progress, endpoints, the paper's shape."""

from dataclasses import replace

import numpy as np
import pytest

from stepcli.step import foot, params
from stepcli.step import swing as swing_model

SKEWED = replace(params.PAPER, foot_centre=0.55, foot_width_early=0.45, foot_width_late=0.25,
                 foot_floor=0.05, foot_window="swing")


def _plan(model, duration=0.8, timings=(0.0, 0.25, 0.5, 0.8), frames=2001, end_speeds=(0.0, 0.0)):
    times = np.linspace(0.0, duration, frames)
    start, target = np.array([0.0, 8.0, 0.0]), np.array([30.0, 9.0, -12.0])
    plan = foot.plan(start, target, times, model, duration, timings, 1, 85.0, end_speeds=end_speeds)
    return times, plan, start, target


@pytest.mark.parametrize("model", [params.PAPER, SKEWED], ids=["paper", "skewed-swing"])
def test_area_under_speed_is_the_distance(model):
    times, plan, start, target = _plan(model)
    area = np.trapezoid(plan.speed, times)
    assert area == pytest.approx(np.linalg.norm(target - start), rel=1e-6)


@pytest.mark.parametrize("model", [params.PAPER, SKEWED], ids=["paper", "skewed-swing"])
def test_progress_is_monotone_from_start_to_target(model):
    _, plan, start, target = _plan(model)
    assert np.all(np.diff(plan.progress) >= 0.0)
    assert plan.progress[0] == 0.0 and plan.progress[-1] == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(plan.position[0], start, atol=1e-9)
    np.testing.assert_allclose(plan.position[-1], target, atol=1e-9)


@pytest.mark.parametrize("end_speeds", [(0.0, 0.0), (40.0, 0.0), (25.0, 15.0), (0.0, 60.0)])
def test_swing_bell_leaves_and_reaches_the_seam_speeds(end_speeds):
    times, plan, start, target = _plan(SKEWED, timings=(0.0, 0.05, 0.55, 0.8), end_speeds=end_speeds)
    distance = np.linalg.norm(target - start)
    assert np.trapezoid(plan.speed, times) == pytest.approx(distance, rel=1e-4)
    assert plan.speed[0] == pytest.approx(end_speeds[0], abs=1e-6)
    assert plan.speed[-1] == pytest.approx(end_speeds[1], abs=1e-6)
    assert np.all(np.diff(plan.progress) >= 0.0) and np.all(plan.speed >= 0.0)
    # The progress is the integral of the planned speed (the two are one profile).
    covered = np.concatenate([[0.0], np.cumsum(0.5 * (plan.speed[1:] + plan.speed[:-1]) * np.diff(times))])
    assert np.abs(covered - plan.progress * distance).max() < 1e-4 * distance


def test_paper_bell_is_the_papers_gaussian():
    x = np.linspace(0.0, 1.0, 11)
    np.testing.assert_allclose(foot.bell(x, params.PAPER), np.exp(-((x - 0.5) ** 2) / (2 * 0.08**2)))
    assert params.PAPER.foot_window == "transition"


def test_swing_window_tails_run_before_lift_off():
    times, plan, _, _ = _plan(SKEWED)
    before = times < 0.25
    assert plan.progress[before].max() > 0.05  # the ankle is already moving at lift-off
    assert plan.window == (0.25, 0.5)


def test_skewed_bell_is_skewed():
    x = np.array([0.55 - 0.3, 0.55 + 0.3])
    early, late = foot.bell(x, SKEWED)
    assert early > late


def test_clearance_peaks_mid_path_and_grows_with_distance():
    _, plan, start, target = _plan(params.PAPER)
    lift = plan.position[:, 1] - (start[1] + plan.progress * (target[1] - start[1]))
    k = int(np.argmax(lift))
    assert plan.progress[k] == pytest.approx(0.5, abs=0.01)
    assert lift[k] == pytest.approx(plan.clearance, rel=1e-6)
    assert foot.lift_height(40.0, params.PAPER, 85.0) > foot.lift_height(20.0, params.PAPER, 85.0)


def test_toes_above_lifts_only_dipping_toes_to_the_floor():
    from stepcli.body import quat

    ankle = np.array([[0.0, 10.0, 0.0]] * 3)
    toe = np.array([0.0, 0.0, 15.0])  # toe 15 ahead of the ankle
    # Level, pitched 60 degrees down (toe 13 below the ankle: 3 below the floor), and pitched up.
    angles = np.radians([0.0, 60.0, -30.0])
    rot = np.stack([np.sin(angles / 2), np.zeros(3), np.zeros(3), np.cos(angles / 2)], axis=-1)
    out, largest = swing_model.toes_above(ankle, rot, toe, floor=0.0, up_axis=1)
    heights = ankle[:, 1] + quat.rotate(out, toe)[:, 1]
    before = ankle[:, 1] + quat.rotate(rot, toe)[:, 1]
    assert before[1] < 0.0 and abs(heights[1]) < 1e-9  # raised exactly to the floor
    assert np.allclose(out[[0, 2]], rot[[0, 2]])  # feet already above the floor untouched
    assert largest > 0.0
