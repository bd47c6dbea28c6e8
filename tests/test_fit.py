"""The fit: it recovers known parameters from synthetic profiles, and on real captures its
timing, lift and seam fits explain the steps better than the fallbacks they replace."""

from dataclasses import replace

import numpy as np
import pytest

from stepcli.research import cases as case_set
from stepcli.research import fit
from stepcli.step import foot, params, swing
from tests.conftest import mocap_file

TRUE = replace(params.PAPER, foot_centre=0.56, foot_width_early=0.44, foot_width_late=0.23,
               foot_floor=0.0, foot_window="swing")


def _profile(model, lift_off, landing, duration=1.0, frames=481):
    times = np.linspace(0.0, duration, frames)
    timings = (0.0, lift_off, landing, duration)
    x, lo, hi, _ = foot.normalise(times, model, duration, timings)
    return {"times": times, "timings": timings, "progress": foot.progress(x, model, lo, hi)}


def test_fit_bell_recovers_a_skewed_swing_bell():
    profiles = [_profile(TRUE, t1, t2) for t1, t2 in ((0.35, 0.6), (0.4, 0.62), (0.3, 0.7), (0.42, 0.58))]
    got = fit.fit_bell(profiles, "swing")
    np.testing.assert_allclose(got["values"], (0.56, 0.44, 0.23, 0.0), atol=0.01)
    assert got["rms"] < 0.05
    # The transition window cannot express steps whose swing sits at different times.
    assert fit.fit_bell(profiles, "transition")["rms"] > 5 * got["rms"]


def test_fit_bell_recovers_the_papers_gaussian():
    got = fit.fit_bell([_profile(params.PAPER, 0.4, 0.6)], "transition", symmetric=True)
    np.testing.assert_allclose(got["values"][:2], (0.5, 0.08), atol=2e-3)


def test_speed_correlation_is_one_for_the_generating_model():
    p = _profile(TRUE, 0.35, 0.6)
    assert fit.speed_correlation(p, TRUE) == pytest.approx(1.0, abs=1e-3)
    assert fit.speed_correlation(p, params.PAPER) < 0.99


def test_clearance_is_the_peak_lift_over_the_chord():
    class Body:
        up_axis, leg_length = 1, 80.0

    u = np.linspace(0.0, 1.0, 41)
    ankle = np.stack([30 * u, 8 + 2 * u + 4 * np.sin(np.pi * u) ** 2, 0 * u], axis=-1)
    assert fit.clearance(ankle, Body) == pytest.approx(4.0 / 80.0, rel=1e-6)


@pytest.fixture(scope="module")
def real_cases():
    paths = [mocap_file("lafan1/push1_subject2.bvh"), mocap_file("reactidle/013_acted.bvh")]
    found = case_set.all_cases(case_set.load(paths))
    assert len(found) >= 15
    return found


def test_fit_on_real_steps_writes_a_model_the_pipeline_reads(real_cases, tmp_path):
    result = fit.fit(real_cases)
    model = fit.model_of(result)
    assert model.com_model == "pendulum" and model.seams and model.pivot == "contact"
    assert model.seam_decay_s in fit.DECAYS
    for point in (model.swing_ankle, model.swing_toe):
        assert np.shape(point[:3]) == (3, len(swing.SHAPE)) and min(point[3]) >= 0.0  # amplitudes: never negative
    assert len(model.timing_before) == len(model.timing_after) == 5
    assert result["measured"]["steps"] == len(real_cases)
    path = tmp_path / "params.json"
    fit.write(result, path)
    again = tmp_path / "again.json"
    fit.write(fit.fit(real_cases), again)
    assert path.read_bytes() == again.read_bytes()  # deterministic


def test_timing_fit_beats_the_even_split_it_replaces(real_cases):
    before, after, rms = fit.fit_timing(real_cases)
    rows = [r for c in real_cases for r in fit.timing_rows(c)]
    # The even split: the swing at the fitted swing-time line, the stance shared half and half.
    swing = np.polyfit([c.distance for c in real_cases],
                       [(c.landing - c.lift_off) * c.clip.motion.frame_time for c in real_cases], 1)
    even = []
    for r in rows:
        duration, distance = r[0][2], r[0][3]
        stance = max(duration - np.polyval(swing, distance), 0.0)
        even.append(0.5 * stance - r[1])
    assert rms[0] < float(np.sqrt(np.mean(np.square(even))))
    assert max(rms) < 0.1  # seconds


def test_seam_velocities_explain_the_joints_better_than_none(real_cases):
    errors = np.mean([fit.seam_errors(c, "a") + fit.seam_errors(c, "b") for c in real_cases], axis=0)
    best = int(np.argmin(errors))
    assert fit.DECAYS[best] > 0.0 and errors[best] < 0.95 * errors[0]


def test_swing_fit_explains_the_heights_and_peels_the_heel_first(real_cases):
    ankle, toe, rms = fit.fit_swing(real_cases)
    windows = [w for c in real_cases for w in fit.swing_samples(c)]
    for point, params_, residual in zip(("ankle", "toe"), (ankle, toe), rms):
        seen = [w for w in windows if getattr(w, point) is not None]
        flat = float(np.sqrt(sum(float(np.mean(getattr(w, point) ** 2)) for w in seen) / len(seen)))
        assert residual < flat  # a typical step, not each one: much of the rest is the actor's style
        # ... whose peaks are the captured steps' peaks, on average (each step in its widest window).
        widest = [fit.swing_samples(c)[-1] for c in real_cases]
        peaks = np.array([[getattr(w, point).max(), swing.predicted(w, params_).max()]
                          for w in widest if getattr(w, point) is not None])
        assert 0.8 < peaks[:, 1].mean() / peaks[:, 0].mean() < 1.25
    # Stepping forward, the heel rises before the toes and peaks before them (heel-off, then toe-off).
    forward = swing.DIRECTIONS.index(1.0)
    assert ankle[forward][0] > toe[forward][0] and ankle[forward][1] < toe[forward][1]
