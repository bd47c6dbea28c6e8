"""Foot contacts and steps against frames checked by hand on real captures.

The expected frames below were read off printed ankle/toe heights and
speeds around each event (not produced by this code): lift-off is the
first frame the foot is clearly moving off the floor, landing the first
frame it is on the floor again: on its heel (the ankle down at the floor
and slowing, the toe still coming down, as a walk lands) or on its whole
foot (``heel_strikes=True``, as inspect and the viewer count contacts). The
pipeline's contacts (the default) land where the foot is also nearly still,
two or three frames later at 30 fps; those frames were read before issue 21,
when walks showed no double stance at all.
"""

import numpy as np
import pytest
from scipy import ndimage
from scipy.spatial.transform import Rotation

from tests.conftest import MOCAP, mocap_file
from stepcli import io
from stepcli.body import contacts, kinematics, skeleton
from tests.test_skeleton import reoriented

# clip -> (frames of tolerance, [(side, lift_off, landing), ...] every step of the clip), with heel strikes
# (contacts.foot_contacts(heel_strikes=True), as inspect and the viewer count them)
HAND_CHECKED = {
    # Walking with short steps: double stances of a few frames, from a left heel strike at 33 on
    # (the first right step pushes off from it), none from rest.
    "lafan1/obstacles4_subject4_smallSteps.bvh": (2, [
        ("right", 35, 49), ("left", 56, 69), ("right", 75, 87), ("left", 93, 106), ("right", 111, 123),
    ]),
    # Stand, get pushed sideways, stumble, recover with a shuffle (its right step lands on the
    # heel at 146 as the left lifts), walk on.
    "lafan1/pushAndStumble1_subject5_side.bvh": (2, [
        ("left", 31, 41), ("right", 45, 57), ("left", 60, 77), ("right", 79, 92), ("left", 97, 106),
        ("right", 132, 146), ("left", 185, 192), ("right", 200, 215), ("left", 220, 237), ("right", 242, 257),
        ("left", 262, 276),
    ]),
    # Running side steps: the flight phases before frame 47 are no steps.
    "lafan1/fallAndGetUp1_subject5_sidesteps.bvh": (2, [("right", 51, 66), ("left", 68, 84)]),
    # Two small repositioning steps from and to quiet standing.
    "bandai/dataset-1_guide_active_001.bvh": (2, [("right", 23, 33), ("right", 111, 121)]),
    # 120 fps: start, one clean step; in the stylised walk after it, most steps slide the stance
    # foot, but two land on the heel and stay on it, the toe up, while the other foot swings.
    "cmu/131_01.bvh": (8, [("left", 92, 125), ("right", 563, 632), ("left", 634, 697)]),
}


# The same clips' steps as the pipeline's contacts (without heel strikes) find them, landings where
# the foot is also nearly still (read before issue 21): the shipped parameters, the step databases
# and the stepping foot's style were measured with these.
SETTLED = {
    "lafan1/obstacles4_subject4_smallSteps.bvh": (2, [
        ("left", 56, 72), ("right", 75, 90), ("left", 93, 109), ("right", 111, 123),
    ]),
    "lafan1/pushAndStumble1_subject5_side.bvh": (2, [
        ("left", 31, 41), ("right", 45, 57), ("left", 59, 78), ("right", 79, 93), ("left", 97, 106),
        ("left", 185, 192), ("right", 200, 217), ("left", 220, 239), ("right", 242, 260), ("left", 262, 276),
    ]),
    "lafan1/fallAndGetUp1_subject5_sidesteps.bvh": (2, [("right", 51, 66), ("left", 68, 84)]),
    "bandai/dataset-1_guide_active_001.bvh": (2, [("right", 23, 33), ("right", 111, 121)]),
    "cmu/131_01.bvh": (8, [("left", 92, 125)]),
}


@pytest.mark.parametrize("heel_strikes", [True, False], ids=["heel strikes", "settled"])
@pytest.mark.parametrize("relative", sorted(HAND_CHECKED))
def test_steps_match_hand_checked_frames(relative, heel_strikes):
    motion = io.load(mocap_file(relative))
    body = skeleton.find_body(motion)
    steps = contacts.find_steps(motion, body, heel_strikes=heel_strikes)
    tolerance, expected = (HAND_CHECKED if heel_strikes else SETTLED)[relative]
    assert len(steps) == len(expected)
    for step, (side, lift, land) in zip(steps, expected):
        assert step.side == side
        assert abs(step.lift_off - lift) <= tolerance
        assert abs(step.landing - land) <= tolerance
        assert step.stance_before[1] == step.lift_off and step.stance_after[0] == step.landing


def test_from_rest_flags():
    bandai = io.load(mocap_file("bandai/dataset-1_guide_active_001.bvh"))
    body = skeleton.find_body(bandai)
    steps = contacts.find_steps(bandai, body)
    assert [s.from_rest for s in steps] == [True, True]
    # The distance is the planted ankle's move: compare the ankle's median
    # floor position over the whole stance before with that over the stance after.
    ankle = kinematics.motion_forward(bandai)[1][:, body.legs["right"].ankle]
    for s in steps:
        a = np.median(body.ground(ankle[slice(*s.stance_before)]), axis=0)
        b = np.median(body.ground(ankle[slice(*s.stance_after)]), axis=0)
        assert s.distance == pytest.approx(np.linalg.norm(b - a), abs=1.0)
        assert 20.0 < s.distance < 40.0
    walk = io.load(mocap_file("lafan1/obstacles4_subject4_smallSteps.bvh"))
    assert not any(s.from_rest for s in contacts.find_steps(walk, skeleton.find_body(walk)))


def test_contacts_do_not_depend_on_units_axes_or_placement():
    motion = io.load(mocap_file("lafan1/pushAndStumble1_subject5_side.bvh"))
    body = skeleton.find_body(motion)
    moved = reoriented(motion, Rotation.from_euler("x", 90, degrees=True), scale=0.01, shift=(3.0, -2.0, 0.5))
    moved_body = skeleton.find_body(moved)
    assert moved_body.up_axis == 2 and moved_body.unit == "m"
    a, b = contacts.foot_contacts(motion, body), contacts.foot_contacts(moved, moved_body)
    for side in contacts.SIDES:
        assert np.array_equal(a[side], b[side])
    sa, sb = contacts.find_steps(motion, body), contacts.find_steps(moved, moved_body)
    assert [(s.side, s.lift_off, s.landing, s.from_rest) for s in sa] == [
        (s.side, s.lift_off, s.landing, s.from_rest) for s in sb
    ]
    assert np.allclose([s.distance * 0.01 for s in sa], [s.distance for s in sb])


def test_one_noisy_frame_does_not_split_a_contact():
    motion = io.load(mocap_file("lafan1/pushAndStumble1_subject5_side.bvh"))
    body = skeleton.find_body(motion)
    before = contacts.foot_contacts(motion, body)
    assert before["left"][5:25].all() and before["right"][5:25].all()
    # A one-frame glitch: the whole body jumps up by a tenth of a leg length at frame 15.
    translations = motion.translations.copy()
    translations[15, body.pelvis, body.up_axis] += 0.1 * body.leg_length
    after = contacts.foot_contacts(motion.edited(translations=translations), body)
    for side in contacts.SIDES:
        assert np.array_equal(before[side], after[side])


def test_running_median_is_scipys_median_filter():
    rng = np.random.default_rng(4)
    for shape in [(1, 2), (2, 2), (5, 2), (300, 2), (40, 3, 2)]:
        values = rng.normal(size=shape)
        for width in (3, 5, 13):
            expected = ndimage.median_filter(values, size=(width,) + (1,) * (values.ndim - 1), mode="nearest")
            assert np.array_equal(contacts.running_median(values, width), expected)


def test_a_wide_running_median_takes_evenly_spaced_frames_and_drops_short_spikes():
    """At 10 kHz the 0.1 s window is 1,001 frames: a median of all of them on every frame made contact
    detection quadratic in the frame rate (issue 22: seconds and gigabytes on a long clip)."""
    width = 1001
    values = np.zeros((5000, 2))
    values[2000:2040] = 1e6  # a 4 ms spike
    values[3000:] = 1.0
    out = contacts.running_median(values, width)
    assert np.all(out[:2900] == 0.0) and np.all(out[3600:] == 1.0)
    # Each frame's value is the median of at most MEDIAN_SAMPLES evenly spaced frames centred on it.
    noise = np.random.default_rng(6).normal(size=(4000, 1))
    got = contacts.running_median(noise, width)
    stride = -(-width // contacts.MEDIAN_SAMPLES)
    reach = width // 2 // stride * stride
    offsets = np.arange(-reach, reach + 1, stride)
    for frame in (600, 1234, 3399):
        taken = noise[frame + offsets, 0]
        assert len(taken) <= contacts.MEDIAN_SAMPLES and got[frame, 0] == np.median(taken)


def test_percentile_is_numpys_to_the_bit():
    rng = np.random.default_rng(5)
    for n in [1, 2, 3, 7, 40, 181, 721]:
        values = rng.normal(size=(n, 2)) * 10.0 ** rng.uniform(-3, 3)
        for p in (0.0, 5.0, 37.3, 50.0, 99.9, 100.0):
            assert np.array_equal(contacts.percentile(values, p), np.percentile(values, p, axis=0))


def test_clean_fills_short_gaps_and_drops_short_contacts():
    mask = np.array([1, 1, 1, 0, 1, 1, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 1, 1, 1], dtype=bool)
    out = contacts.clean(mask, min_run=3, min_gap=3)
    expected = np.array([1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1], dtype=bool)
    assert np.array_equal(out, expected)


def test_hysteresis_needs_the_strict_test_to_enter_and_the_loose_one_to_stay():
    on = np.array([0, 0, 1, 0, 0, 0, 0, 0, 0], dtype=bool)
    stay = np.array([1, 1, 1, 1, 1, 0, 1, 1, 0], dtype=bool)
    assert np.array_equal(contacts.hysteresis(on, stay), np.array([0, 0, 1, 1, 1, 0, 0, 0, 0], dtype=bool))


def test_double_stance_and_runs():
    c = {"left": np.array([1, 1, 0, 1], dtype=bool), "right": np.array([0, 1, 1, 1], dtype=bool)}
    assert contacts.double_stance(c).tolist() == [False, True, False, True]
    assert contacts.runs(np.array([1, 1, 0, 1], dtype=bool)) == [(0, 2), (3, 4)]


CORPUS = MOCAP.parent / "corpus" / "bvh"  # real files from other tools (test data only, never copied)
WALKS = [("mocap", "bandai/dataset-2_walk_normal_001.bvh", 10), ("corpus", "pymo_AV_8Walk_Meredith_xyz.bvh", 7)]


@pytest.mark.parametrize("where,relative,steps", WALKS, ids=[w[1] for w in WALKS])
def test_a_walk_lands_each_step_before_the_other_foot_leaves(where, relative, steps):
    """Issue 21: walks read L, R, L with flights between (0 % double stance, no steps): the landing
    foot comes down on its heel, still rolling forward, while the other foot pushes off its toe.
    From the first step to the last a walk always has a foot down, and every step is found."""
    path = mocap_file(relative) if where == "mocap" else CORPUS / relative
    if not path.exists():
        pytest.skip(f"{path} not found (the shared corpus)")
    motion = io.load(path)
    body = skeleton.find_body(motion)
    feet = contacts.foot_contacts(motion, body, heel_strikes=True)
    found = contacts.find_steps(motion, body, feet)
    assert len(found) >= steps
    walking = slice(found[0].stance_before[0], found[-1].stance_after[1])
    assert (feet["left"] | feet["right"])[walking].all()  # no flight in a walk
    assert contacts.double_stance(feet)[walking].mean() > 0.02


def test_a_run_still_has_its_flights():
    path = CORPUS / "beeveeh_0005_Jogging001_crlf.bvh"
    if not path.exists():
        pytest.skip(f"{path} not found (the shared corpus)")
    motion = io.load(path)
    body = skeleton.find_body(motion)
    feet = contacts.foot_contacts(motion, body, heel_strikes=True)
    neither = ~(feet["left"] | feet["right"])
    assert len(contacts.runs(neither)) > 20 and not contacts.double_stance(feet).any()
    assert contacts.find_steps(motion, body, feet) == []  # a stride from flight to flight is no step
