"""The fit recovers known parameters from synthetic profiles."""

from dataclasses import replace

import numpy as np
import pytest

from stepcli.research import fit
from stepcli.step import com_path, foot, params

TRUE = replace(params.PAPER, foot_centre=0.56, foot_width_early=0.44, foot_width_late=0.23,
               foot_floor=0.05, foot_window="swing")


def _profile(model, lift_off, landing, duration=1.0, frames=481):
    times = np.linspace(0.0, duration, frames)
    timings = (0.0, lift_off, landing, duration)
    x, lo, hi, _ = foot.normalise(times, model, duration, timings)
    return {"times": times, "timings": timings, "progress": foot.progress(x, model, lo, hi)}


def test_fit_bell_recovers_a_skewed_swing_bell():
    profiles = [_profile(TRUE, t1, t2) for t1, t2 in ((0.35, 0.6), (0.4, 0.62), (0.3, 0.7), (0.42, 0.58))]
    got = fit.fit_bell(profiles, "swing")
    np.testing.assert_allclose(got["values"], (0.56, 0.44, 0.23, 0.05), atol=0.01)
    assert got["rms"] < 0.05
    # The transition window cannot express steps whose swing sits at different times.
    assert fit.fit_bell(profiles, "transition")["rms"] > 5 * got["rms"]


def test_fit_bell_recovers_the_papers_gaussian():
    profiles = [_profile(params.PAPER, 0.4, 0.6)]
    got = fit.fit_bell(profiles, "transition", symmetric=True)
    np.testing.assert_allclose(got["values"][:2], (0.5, 0.08), atol=2e-3)


def test_speed_correlation_is_one_for_the_generating_model():
    p = _profile(TRUE, 0.35, 0.6)
    assert fit.speed_correlation(p, TRUE) == pytest.approx(1.0, abs=1e-3)
    assert fit.speed_correlation(p, params.PAPER) < 0.99


def test_bezier_bend_recovered():
    p0, p2, support = np.array([0.0, 0.0]), np.array([25.0, 4.0]), np.array([10.0, -10.0])
    p1 = com_path.control_point(p0, p2, support, 0.3)
    path = com_path.bezier(p0, p1, p2, np.linspace(0.0, 1.0, 40) ** 1.5)
    errors = [fit.bezier_error(path, support, b) for b in fit.BENDS]
    assert fit.BENDS[int(np.argmin(errors))] == pytest.approx(0.3, abs=0.011)


def test_free_fall_slope_and_push_share_of_a_known_profile():
    times = np.linspace(0.0, 1.0, 101)
    timings = (0.0, 0.3, 0.6, 1.0)
    speed = np.interp(times, timings, [0.0, 20.0, 32.0, 0.0])
    assert fit.free_fall_slope(times, speed, timings) == pytest.approx(40.0, rel=1e-6)
    along = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(times))])
    before, after = 0.5 * 20 * 0.3, 0.5 * 32 * 0.4
    assert fit.push_share(along, timings, times) == pytest.approx(before / (before + after), rel=1e-3)


def test_clearance_and_straightness():
    class Body:
        up_axis, leg_length = 1, 80.0

        @staticmethod
        def ground(p):
            return p[..., [0, 2]]

    u = np.linspace(0.0, 1.0, 41)
    ankle = np.stack([30 * u, 8 + 2 * u + 4 * np.sin(np.pi * u) ** 2, 1.6 * np.sin(np.pi * u)], axis=-1)
    lift, at = fit.clearance(ankle, Body)
    assert lift == pytest.approx(4.0 / 80.0, rel=1e-6) and at == pytest.approx(0.5)
    assert fit.straightness(ankle, Body) == pytest.approx(1.6 / 80.0, rel=1e-6)
