"""The methods the transition is compared with in the same run (docs/results.md).

- the naive blend the paper argues against: every local rotation slerped and
  every local translation interpolated with ease-in/ease-out weights, B where
  it stands when it shares A's world (same take), B's root aligned with A's
  otherwise (the pipeline's ``method="blend"``);
- the industry method: inertialization (Bollo, GDC 2016: the offset from B's
  pose to A's, and A's velocity, decay to zero by a quintic over the
  transition), then foot locking (the support ankle pinned where A has it)
  and two-bone leg IK, with B placed on A's support foot as the step method
  places it.

Each returns the clip as the user would play it: A up to I, the transition,
then B from J, with the transition's first and last frame in it. Positions are
A's world, file units; times seconds.
"""

import numpy as np

from .. import api
from ..body import kinematics, quat
from ..body.motion import Motion
from ..concat import concatenate
from ..step import blend, params, seam, solve
from ..step import stages
from ..step.placement import place_b
from ..step import transition as step


def _clip(a, step_motion, placed_b) -> tuple:
    """(A up to I + transition + B after J, (first, last) transition frames in it)."""
    frame_i = a.num_frames - 1
    motion = concatenate(a, frame_i, step_motion, placed_b.frames(slice(1, None)))
    return motion, (frame_i, frame_i + step_motion.num_frames - 1)


def naive_in_place(a, b, frames: int) -> tuple:
    """The naive blend from A's last frame to B's first, ``frames`` frames, B left where it is."""
    w = blend.ease(np.linspace(0.0, 1.0, frames))
    rot, trans = blend.naive_blend(a.rotations[-1], a.translations[-1], b.rotations[0], b.translations[0], w)
    return _clip(a, a.edited(rotations=quat.normalize(rot), translations=trans), b)


def naive_aligned(a, b, body, *, stepping: str, target, duration) -> tuple:
    """The naive blend with B's root aligned with A's (``stepcli transition --method blend``),
    its ``stepping`` foot's end pose moved to ``target``."""
    motion, rep = api.transition(a, b, target=target, duration=duration, method="blend", body=body,
                                 stepping_foot=stepping, concat=True, db=None)
    first = rep["concat"]["transition_first_frame"]
    return motion, (first, first + rep["concat"]["transition_frames"] - 1)


def quintic_decay(x0, v0, times, duration: float) -> np.ndarray:
    """Offsets (F, ...) that start at ``x0`` moving at ``v0`` (per second) and reach zero
    with zero velocity and acceleration at ``duration``: the inertialization polynomial."""
    u = np.clip(np.asarray(times, float) / duration, 0.0, 1.0)
    h0 = 1.0 - 10.0 * u**3 + 15.0 * u**4 - 6.0 * u**5
    h1 = u - 6.0 * u**3 + 8.0 * u**4 - 3.0 * u**5
    shape = (-1,) + (1,) * np.ndim(x0)
    return h0.reshape(shape) * x0 + duration * h1.reshape(shape) * v0


def industry(a, b, body, *, stepping: str, target, duration: float) -> tuple:
    """Inertialization from A's last frame into B's first (placed on A's support foot,
    its stepping foot moved to ``target`` by IK), then the support foot locked where
    A has it and both legs re-solved by two-bone IK."""
    request = stages.Request(target=target, duration=duration, stepping_foot=stepping, model=params.PAPER)
    frame_i, frame_j = a.num_frames - 1, 0
    start = stages.frame_pose(a, frame_i)
    placement = place_b(a, b, body, request, frame_i, frame_j, start, params.PAPER)
    goal = step.plan_goal(a, b, body, request, frame_i, frame_j, start, placement)
    frames = int(round(duration / a.frame_time)) + 1
    times = np.arange(frames) * a.frame_time
    span = times[-1]
    vel = seam.velocity(a, frame_i, "before")
    end = goal.end
    offset = quat.to_scaled_angle_axis(quat.inv_mul(end.rot, start.rot))
    rot = quat.mul(end.rot, quat.from_scaled_angle_axis(quintic_decay(offset, vel.angular, times, span)))
    trans = end.trans + quintic_decay(start.trans - end.trans, vel.linear, times, span)

    parents = a.skeleton.parents
    world_rot, world_pos = kinematics.forward(parents, rot, trans)
    s_leg, f_leg = body.legs[placement.support], body.legs[placement.stepping]
    w = blend.ease(times / span)
    locked = start.world_pos[s_leg.ankle] + w[:, None] * (end.world_pos[s_leg.ankle] - start.world_pos[s_leg.ankle])
    out = solve.pose_with_offset(
        parents=parents, rotations=rot, translations=trans, offset=np.zeros((frames, 2)), body=body,
        mover=stages.mover_of(a.skeleton, body),
        targets={placement.support: locked, placement.stepping: world_pos[:, f_leg.ankle]},
        orientations={placement.support: world_rot[:, s_leg.ankle], placement.stepping: world_rot[:, f_leg.ankle]},
        max_len=goal.max_len, hinges=goal.hinges)
    motion = Motion(a.skeleton, quat.normalize(out.rotations), out.translations, a.frame_time)
    return _clip(a, motion, placement.b)
