"""Stage 3 of one step: the duration and the timing (push-off start, lift-off, landing, settle end).

Times in seconds from the transition's first frame; speeds in file units per second
unless named (leg lengths per second for the regression's features).
"""

from dataclasses import dataclass

import numpy as np

from .. import limits
from ..errors import UsageError
from . import params
from . import example as example_step
from .placement import Placement, relative_velocity, support_points
from .stages import Goal, foot_point, toe_point

DEFAULT_DURATION = 0.8  # seconds, when neither the user nor an example gives one


@dataclass(frozen=True)
class Timing:
    """Stage 3: the ``duration`` (s, a whole number of frames), frame ``times`` (F,),
    ``timings`` t0..t3 (push-off start, lift-off, landing, settle end; seconds), how they
    were obtained (``source``), the example frame each of our frames shows
    (``example_index`` (F,) or None), and the stepping ankle's speeds along the step,
    upwards and across it at the two seams (``foot_speeds``, ``foot_rises``, ``foot_drifts``,
    units/s: A's at its last frame, B's at its first), and its toe point's upwards
    (``toe_rises``; zeros for a foot without one); the floor-plane ones relative to the support
    foot's pivot (the transition pins it), the upward ones the world's."""

    duration: float
    times: np.ndarray
    timings: tuple
    source: str
    example_index: np.ndarray | None
    foot_speeds: tuple
    foot_rises: tuple
    foot_drifts: tuple
    toe_rises: tuple


def seam_speeds(seams, ankle: int, leg_length: float) -> tuple:
    """The stepping ankle's speed (leg lengths/s) at A's last frame and B's first, from the
    two seams' :func:`stepcli.step.seam.velocity` (a rigid placement of B leaves it as it is)."""
    return tuple(float(np.linalg.norm(v.of(lambda wr, wp: wp[ankle]))) / leg_length for v in seams)


def features(own: float, other: float, duration: float, length: float) -> np.ndarray:
    """(5,) what the stance regression reads for one side of the swing: 1, the log of the
    stepping ankle's speed at this seam and at the other one (leg lengths/s, plus
    TIMING_SPEED_FLOOR: a foot at rest), the duration (s) and the step length (leg lengths)."""
    floor = params.TIMING_SPEED_FLOOR
    return np.array([1.0, np.log(max(own, 0.0) + floor), np.log(max(other, 0.0) + floor), duration, length])


def estimate_timings(model, duration: float, distance: float, leg_length: float, speeds=(0.0, 0.0)) -> tuple:
    """(t0, t1, t2, t3) without an example.

    With fitted timing coefficients, the stance before lift-off and after landing
    come from how fast the stepping foot already moves at A's last frame and B's
    first (``speeds``, leg lengths/s, :func:`seam_speeds`: a foot already unloading
    lifts off soon, one still settling has just landed), the duration and the step
    length (:func:`features`); the swing takes the rest, at least a fifth of the
    transition. Without them (the paper), the swing lasts s0 + s1 * step length and
    the rest is split by the push-off share.
    """
    if model.timing_before and model.timing_after:
        length = model.within_fit(distance / leg_length)
        stance = [max(float(np.dot(model.timing_before, features(speeds[0], speeds[1], duration, length))), 0.0),
                  max(float(np.dot(model.timing_after, features(speeds[1], speeds[0], duration, length))), 0.0)]
        most = 0.8 * duration
        if sum(stance) > most:
            stance = [v * most / sum(stance) for v in stance]
        return (0.0, stance[0], duration - stance[1], duration)
    swing = model.swing_time[0] + model.swing_time[1] * distance / leg_length
    swing = float(np.clip(swing, 0.2 * duration, 0.7 * duration))
    t1 = model.push_share * (duration - swing)
    return (0.0, t1, t1 + swing, duration)


def plan_timing(a, body, request, model, placement: Placement, goal: Goal) -> Timing:
    """Stage 3: the duration (given, the example's, else DEFAULT_DURATION) and the timings
    (given, the example's time-warped, else :func:`estimate_timings` from the step length
    and how much the stepping foot already moves at the two seams)."""
    example = goal.example
    if request.duration is not None:
        duration = float(request.duration)
    elif example is not None:
        duration = float(example.timings[3] - example.timings[0])
        limits.check_duration(duration, a.frame_time, f"the step example {example.info.get('name')}'s duration")
    else:
        duration = DEFAULT_DURATION
    if not duration > 0.0:
        raise UsageError(f"--duration must be positive, not {request.duration}")
    frames = int(round(duration / a.frame_time)) + 1
    if frames < 2:
        raise UsageError(f"--duration {duration} s is shorter than one frame ({a.frame_time:.4g} s)")
    duration = (frames - 1) * a.frame_time
    times = np.arange(frames) * a.frame_time

    leg = body.legs[placement.stepping]
    chord = body.ground(goal.target - goal.start)
    along = chord / max(np.linalg.norm(chord), 1e-12)
    velocities = [relative_velocity(v, foot_point(leg, np.zeros(3)), point)
                  for v, point in zip(placement.seams, support_points(a, body, placement))]
    foot_speeds = tuple(float(max(body.ground(v) @ along, 0.0)) if model.seams else 0.0 for v in velocities)
    # Heights are the world's (above A's floor), so their speeds are too: a support foot rocking at a
    # seam in the capture says nothing of how fast the stepping foot rises.
    tip = toe_point(a.skeleton, leg, a.translations[-1])
    rises = lambda offset: tuple(float(v.of(foot_point(leg, offset))[body.up_axis]) if model.seams else 0.0  # noqa: E731
                                 for v in placement.seams)
    foot_rises = rises(np.zeros(3))
    toe_rises = (0.0, 0.0) if tip is None else rises(tip)
    left = body.ground(np.cross(body.up, body.from_ground(along, 0.0)))
    foot_drifts = tuple(float(body.ground(v) @ left) if model.seams else 0.0 for v in velocities)
    if request.timings:
        if not 0.0 <= request.timings[0] < request.timings[1] <= duration + 1e-9:
            raise UsageError(f"--timings {request.timings[0]:g}:{request.timings[1]:g}: lift-off and landing must "
                             f"satisfy 0 <= T1 < T2 <= the duration ({duration:.4g} s)")
        timings, source = (0.0, *request.timings, duration), "given"
    elif example is not None:
        timings = example_step.warp(example, duration, times)[0]
        source = f"example {example.info.get('name')}, time-warped to {duration:.4g} s"
    else:
        speeds = seam_speeds(placement.seams, leg.ankle, body.leg_length)
        timings = estimate_timings(model, duration, goal.distance, body.leg_length, speeds)
        source = (f"read from the clips: the stances before lift-off and after landing regressed on the stepping "
                  f"foot's speed at A's end ({speeds[0]:.3g} leg lengths/s) and B's start ({speeds[1]:.3g}), the "
                  f"duration and the step length" if model.timing_before else
                  f"estimated from step length and duration: swing = {model.swing_time[0]} s + "
                  f"{model.swing_time[1]} s per leg length of step, push-off share {model.push_share}")
    example_index = None if example is None else example_step.warp(example, duration, times, timings)[1]
    timings = tuple(float(t) for t in np.clip(timings, 0.0, duration))
    return Timing(duration, times, timings, source, example_index, foot_speeds, foot_rises, foot_drifts, toe_rises)
