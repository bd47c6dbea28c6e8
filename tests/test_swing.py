"""The stepping foot's swing (step/swing.py): the pulse's shape, heights that leave A and reach B
exactly and never dip below them, the floor clearance, the pitch that puts the toe at its height,
and on real captures a foot that peels, lifts and clears the floor."""

import numpy as np
import pytest

from stepcli import api
from stepcli.body import quat
from stepcli.research import cases as case_set
from stepcli.research import fit, metrics
from stepcli.step import params, swing
from tests.conftest import mocap_file

TIMINGS = (0.0, 0.3, 0.6, 1.0)
SHAPE = (0.2, 0.35, 0.7, 0.05)  # lead s, peak and fall (fractions of the swing), settle s


def test_pulse_rises_peaks_and_settles_smoothly():
    t = np.linspace(-0.5, 1.5, 4001)
    p = swing.pulse(t, TIMINGS, SHAPE)
    start, top, drop, end = 0.3 - 0.2, 0.3 + 0.35 * 0.3, 0.3 + 0.7 * 0.3, 0.6 + 0.05
    assert np.all((p >= 0.0) & (p <= 1.0))
    assert np.all(p[t <= start] == 0.0) and np.all(p[t >= end] == 0.0)
    assert np.all(p[(t >= top) & (t <= drop)] == pytest.approx(1.0))  # held up: the toes until the heel strikes
    # No kink where its pieces meet: the slope just before each join is the slope just after.
    h = 1e-6
    for join in (start, top, drop, end):
        before = (swing.pulse([join - h], TIMINGS, SHAPE) - swing.pulse([join - 2 * h], TIMINGS, SHAPE)) / h
        after = (swing.pulse([join + 2 * h], TIMINGS, SHAPE) - swing.pulse([join + h], TIMINGS, SHAPE)) / h
        assert abs(float(before[0] - after[0])) < 1e-3


@pytest.mark.parametrize("window", [(0.0, 1.0), (0.25, 0.6), (0.35, 0.5)])
def test_regressor_is_zero_and_flat_at_the_seams_whatever_the_window_cuts(window):
    # A window that starts mid heel-off and ends mid landing (protocol (a)) as well as a wide one.
    begin, end = window
    duration = end - begin
    h = 1e-6
    t = np.array([0.0, h, duration - h, duration])
    timings = tuple(v - begin for v in TIMINGS)
    r = swing.regressor(t, duration, timings, SHAPE)
    assert abs(r[0]) < 1e-12 and abs(r[-1]) < 1e-12
    assert abs(r[1] / h) < 1e-3 and abs(r[2] / h) < 1e-3  # flat: no jump in a point's vertical speed


def _fitted():
    return params.fitted()


def _heights(ends, rises, floor, forward=1.0, duration=1.0, timings=TIMINGS):
    model = _fitted()
    t = np.linspace(0.0, duration, 1001)
    x = swing.features(0.3, timings[2] - timings[1], forward)
    lift = swing.model_lift(t, duration, timings, model.swing_ankle, x, forward)
    z = swing.heights(times=t, duration=duration, timings=timings, seams=swing.PointSeams(ends, rises, floor),
                      lift=lift, leg_length=90.0)
    return t, z


def test_heights_leave_a_and_reach_b_at_their_speeds():
    t, z = _heights(ends=(8.0, 7.5), rises=(3.0, -2.0), floor=7.0)
    v = np.gradient(z, t)
    assert z[0] == pytest.approx(8.0) and z[-1] == pytest.approx(7.5)
    assert v[0] == pytest.approx(3.0, abs=0.05) and v[-1] == pytest.approx(-2.0, abs=0.05)


def test_heights_never_dip_below_their_ends_and_clear_the_floor_mid_swing():
    # A foot arriving fast from above (a cubic that would undershoot) and a floor above B's own toe.
    t, z = _heights(ends=(8.0, 6.0), rises=(0.0, -60.0), floor=6.5)
    assert z.min() >= 6.0 - 1e-9
    mid = np.argmin(abs(t - 0.45))
    assert z[mid] >= 6.5 + swing.MIN_CLEARANCE_LEGS * 90.0 - 1e-9


def test_the_fitted_model_lifts_every_step_and_the_heel_peels_first():
    model = _fitted()
    forward = swing.DIRECTIONS.index(1.0)
    ankle_lead, ankle_peak = model.swing_ankle[forward][:2]
    toe_lead, toe_peak = model.swing_toe[forward][:2]
    assert ankle_lead > toe_lead and ankle_peak < toe_peak  # heel-off before toe-off, heel up first
    # Stepping back the toes come down first and the heel after them (as 25 of the shared
    # captures' 26 steps back do; their steps forward land nearly flat).
    back = swing.DIRECTIONS.index(-1.0)
    assert model.swing_toe[back][3] < model.swing_ankle[back][3]
    for params_ in (model.swing_ankle, model.swing_toe):
        assert min(params_[len(swing.DIRECTIONS)]) >= 0.0
        for distance in (0.05, 0.3, 1.0):
            x = swing.features(model.within_fit(distance), 0.3, 1.0)
            assert float(np.dot(params_[len(swing.DIRECTIONS)], x)) > 0.0


def test_pitch_to_puts_the_toe_at_its_height_and_keeps_the_heading():
    toe = np.array([0.0, -6.0, 14.0])  # in the ankle's frame (Y up, Z forward): ahead and below
    angles = np.radians([0.0, 20.0, -35.0, 90.0])
    turn = np.stack([np.zeros(4), np.sin(angles / 2), np.zeros(4), np.cos(angles / 2)], axis=-1)  # headings
    rise = np.array([-6.0, 2.0, -12.0, 0.0])
    out = swing.pitch_to(turn, toe, rise, up_axis=1)
    world = quat.rotate(out, np.broadcast_to(toe, (4, 3)))
    assert np.allclose(world[:, 1], rise, atol=1e-9)
    before = quat.rotate(turn, np.broadcast_to(toe, (4, 3)))
    heading = lambda v: v[:, [0, 2]] / np.linalg.norm(v[:, [0, 2]], axis=1, keepdims=True)  # noqa: E731
    assert np.allclose(heading(world), heading(before), atol=1e-9)


def test_a_captured_forward_step_peels_lifts_and_clears_the_floor():
    path = mocap_file("lafan1/push1_subject2.bvh")
    clip = case_set.load([path])[0]
    body = clip.body
    steps = [c for c in case_set.cases_of(clip)]
    forward = []
    for case in steps:
        i, j = case_set.window(case, "b")
        world = metrics.trajectories(clip.motion.frames(slice(i, j + 1)), body)
        a, t = world.points[f"{case.side}_ankle"], world.points[f"{case.side}_toe"]
        if (body.ground(a[-1] - a[0]) @ body.ground(t[0] - a[0])) > 0:
            forward.append(case)
    assert forward, "push1_subject2 has forward steps between stances"
    case = forward[0]
    # The model fitted on another subject, the step scored on this one's.
    others = case_set.all_cases(case_set.load([mocap_file("lafan1/pushAndFall1_subject4_stand.bvh"),
                                               mocap_file("lafan1/multipleActions1_subject4.bvh")]))
    model = fit.model_of(fit.fit(others))
    i, j = case_set.window(case, "b")
    a, b = clip.motion.frames(slice(0, i + 1)), clip.motion.frames(slice(j, None))
    motion, rep = api.transition(a, b, duration=(j - i) * clip.motion.frame_time, body=body, model=model)
    tr = metrics.trajectories(motion, body)
    side, up = case.side, body.up_axis
    toe = tr.points[f"{side}_toe"][:, up]
    measures = metrics.swing(tr, (0, motion.num_frames - 1), body, side, min(toe[0], toe[-1]))
    assert measures["ankle_lift_cm"] > 2.0 and measures["toe_lift_cm"] > 1.0 and measures["knee_flex_deg"] > 5.0
    assert measures["toe_clearance_cm"] > 0.0
    pitch = metrics.pitch_deg(tr.points[f"{side}_ankle"], tr.points[f"{side}_toe"], body)
    rest = pitch[0]
    # Heel-off: the foot pitches toe-down before the toe leaves (it has not risen 5 mm yet) ...
    toe_off = int(np.argmax(toe > toe[0] + 0.5))
    assert pitch[:toe_off].min() < rest - 5.0
