"""The support foot's pivot: a foot rolling from its ball onto its heel (or back) turns
about the point on the floor, then about the other from where it comes down."""

import numpy as np

from stepcli import api, io
from stepcli.body import kinematics, quat
from stepcli.step import blend
from tests.conftest import mocap_file

UP = 1
TIP = np.array([0.15, -0.08, 0.0])  # the ball in the ankle's frame: ahead and below, metres


def _about_z(degrees: float) -> np.ndarray:
    return quat.from_scaled_angle_axis(np.array([0.0, 0.0, np.radians(degrees)]))


def test_a_foot_rolling_from_ball_onto_heel_keeps_each_point_while_it_is_the_pivot():
    # A: the ball on the floor at (0.15, 0, 0), the heel raised (the foot pitched 6 degrees
    # toes down). B: the heel down where the flat foot puts it, the toes raised 4 degrees.
    ball = np.array([0.15, 0.0, 0.0])
    start_rot, end_rot = _about_z(-6.0), _about_z(4.0)
    start_pos = ball - quat.rotate(start_rot, TIP)
    end_pos = ball - TIP  # the ankle of the flat foot
    w = blend.ease(np.linspace(0.0, 1.0, 25))
    orientation = quat.slerp(start_rot, end_rot, w)
    plan = blend.support_path(start_rot, start_pos, end_rot, end_pos, orientation, (TIP, np.zeros(3)),
                              "ball_to_ankle", w, UP)
    assert len(plan.phases) == 2
    k = plan.phases[1]
    assert 0 < k < len(w) - 1
    assert np.allclose(plan.position[0], start_pos) and np.allclose(plan.position[-1], end_pos)
    balls = plan.position + quat.rotate(orientation, np.broadcast_to(TIP, (len(w), 3)))
    assert np.abs(balls[:k] - ball).max() < 1e-12  # on the ball until the heel comes down ...
    # ... then on the heel, to 0.01 mm: where it comes down is interpolated between two frames.
    assert np.abs(plan.position[k:] - end_pos).max() < 1e-5
    # The heel comes down there: the ball-pinned foot's heel was still above it the frame before.
    assert plan.position[k - 1, UP] > end_pos[UP]


def test_a_foot_that_does_not_roll_pivots_on_one_point():
    start_rot = end_rot = _about_z(0.0)
    pos = np.array([0.0, 0.08, 0.0])
    w = blend.ease(np.linspace(0.0, 1.0, 9))
    orientation = np.broadcast_to(start_rot, (9, 4))
    plan = blend.support_path(start_rot, pos, end_rot, pos, orientation, (TIP, TIP), "ball", w, UP)
    assert plan.phases == (0,) and np.allclose(plan.position, pos)


def test_a_captured_support_foot_rolling_onto_its_heel_turns_about_ball_then_heel():
    """LAFAN1 subject 4, pushAndFall1: the stance before the left foot's step at frame 2165
    ends on the right foot's ball (heel raised) and the stance after it starts on its heel
    (toes raised). Each point stays put (to 0.01 mm) while the foot turns about it, and the
    heel lands where B stands."""
    clip = io.load(mocap_file("lafan1/pushAndFall1_subject4.bvh"))
    a, b = clip.frames(slice(0, 2154)), clip.frames(slice(2179, None))
    body = api.body_of(a)
    motion, rep = api.transition(a, b, duration=26 * clip.frame_time, body=body)
    support = rep["chosen"]["support_model"]
    assert rep["chosen"]["support_foot"] == "right" and support["contact"] == "ball_to_ankle"
    k = support["roll"]["frame"]
    wrot, wpos = kinematics.motion_forward(motion)
    leg = body.legs["right"]
    ball = wpos[:, leg.ankle] + quat.rotate(wrot[:, leg.ankle],
                                            np.broadcast_to(np.asarray(support["pivot_offset"]), (len(wpos), 3)))
    mm = 1000.0 * body.metres_per_unit
    assert np.abs(ball[:k] - ball[0]).max() * mm < 0.01
    assert np.abs(wpos[k:, leg.ankle] - wpos[-1, leg.ankle]).max() * mm < 0.01
    assert rep["summary_mm"]["support_foot_slide"] < 0.01
