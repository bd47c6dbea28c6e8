"""Seams that continue the motion: the transition leaves A with A's velocities and reaches B with B's.

Beyond the paper, whose ease-in/ease-out blend starts and ends at rest: a
standing clip is rarely still at the frame a transition leaves it (the
weight is already shifting, a heel already lifting), and a blend that stops
there jerks. Each seam's velocities come from the clip's own frames on its
side of the seam only: A's last frames up to I, B's first frames from J.

Between them a pose is interpolated from two extrapolations: A's pose moving
on with its velocity, which decays with time constant ``decay`` (so a long
transition does not carry it far), and B's pose extrapolated backwards the
same way; a smoothstep weight hands one over to the other. At the first
frame the result is A's pose with A's velocity and at the last B's with
B's, exactly, and with both velocities zero it is the paper's slerp with
ease-in/ease-out weights.

Rotations are local unit quaternions (..., J, 4); angular velocities are
rotation vectors per second in each joint's own frame (q' = q * w), radians/s;
translations and their velocities in file units and units/s; times seconds.
"""

from dataclasses import dataclass

import numpy as np

from ..body import kinematics, quat

FLIP_RAD = 0.5 * np.pi  # a quarter turn between two frames: past it, a turn's direction is a guess


@dataclass(frozen=True)
class Velocity:
    """A clip's velocities at a seam, from two of its frames ``dt`` seconds apart.

    angular (J, 3): local angular velocities, radians/s in each joint's frame;
    linear (J, 3): velocities of the local translations, file units/s;
    world_rot / world_pos: the world poses ((2, J, 4), (2, J, 3)) of the earlier
    and the later frame, for world velocities (:meth:`world_angular`, :meth:`of`).
    """

    angular: np.ndarray
    linear: np.ndarray
    world_rot: np.ndarray
    world_pos: np.ndarray
    dt: float

    def world_angular(self, joint: int) -> np.ndarray:
        """(3,) angular velocity of ``joint``'s world rotation, radians/s in its own frame."""
        if self.dt <= 0.0:
            return np.zeros(3)
        return quat.to_scaled_angle_axis(quat.inv_mul(self.world_rot[0, joint], self.world_rot[1, joint])) / self.dt

    def of(self, point_fn) -> np.ndarray:
        """Velocity of a point ``point_fn(world_rot, world_pos)`` of the pose (units/s)."""
        if self.dt <= 0.0:
            return np.zeros_like(np.asarray(point_fn(self.world_rot[0], self.world_pos[0]), float))
        return (point_fn(self.world_rot[1], self.world_pos[1]) - point_fn(self.world_rot[0], self.world_pos[0])) / self.dt


def velocity(motion, frame: int, side: str) -> Velocity:
    """The local velocities of ``motion`` at ``frame``, from it and its neighbour on one side
    only: ``side`` "before" the frame before (A's end), "after" the frame after (B's start),
    so the transition's first and last steps continue the clip's own exactly. Zero where the
    clip has no frame on that side."""
    if side == "before":
        lo, hi = max(frame - 1, 0), frame
    elif side == "after":
        lo, hi = frame, min(frame + 1, motion.num_frames - 1)
    else:
        raise ValueError(f"side must be 'before' or 'after', not {side!r}")
    world_rot, world_pos = kinematics.forward(motion.skeleton.parents, motion.rotations[[lo, hi]],
                                              motion.translations[[lo, hi]])
    if hi == lo:
        zero = np.zeros((motion.skeleton.num_joints, 3))
        return Velocity(zero, zero, world_rot, world_pos, 0.0)
    dt = (hi - lo) * motion.frame_time
    turn = quat.to_scaled_angle_axis(quat.inv_mul(motion.rotations[lo], motion.rotations[hi]))
    # A joint turning more than FLIP_RAD between two frames is a capture's flip (CMU's
    # thumbs turn half a turn in one frame), not motion to carry on.
    turn[np.linalg.norm(turn, axis=-1) > FLIP_RAD] = 0.0
    return Velocity(turn / dt,
                    (motion.translations[hi] - motion.translations[lo]) / dt, world_rot, world_pos, dt)


def decayed(t, decay: float) -> np.ndarray:
    """How far (in seconds of the initial velocity) a velocity decaying with time
    constant ``decay`` seconds carries in time ``t``: decay * (1 - exp(-t / decay))."""
    t = np.asarray(t, float)
    if decay <= 0.0:
        return np.zeros_like(t)
    return decay * -np.expm1(-t / decay)


def handover(times, duration: float) -> np.ndarray:
    """(F,) weight from A's extrapolation (0) to B's (1): smoothstep over the transition."""
    u = np.clip(np.asarray(times, float) / max(duration, 1e-12), 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def rotations(rot_a, vel_a, rot_b, vel_b, times, duration: float, decay: float) -> np.ndarray:
    """Rotations (F, ..., 4) from A's ``rot_a`` (..., 4) moving at ``vel_a`` (..., 3) to
    B's ``rot_b`` arriving at ``vel_b``, at ``times`` (F,) seconds."""
    times = np.asarray(times, float)
    shape = (-1,) + (1,) * (np.ndim(vel_a) - 1)
    ahead = decayed(times, decay).reshape(shape + (1,))
    behind = decayed(duration - times, decay).reshape(shape + (1,))
    from_a = quat.mul(rot_a, quat.from_scaled_angle_axis(vel_a * ahead))
    from_b = quat.mul(rot_b, quat.from_scaled_angle_axis(-vel_b * behind))
    return quat.slerp(from_a, from_b, handover(times, duration).reshape(shape))


def translations(pos_a, vel_a, pos_b, vel_b, times, duration: float, decay: float) -> np.ndarray:
    """Positions (F, ..., 3) from ``pos_a`` moving at ``vel_a`` to ``pos_b`` arriving at
    ``vel_b`` (each (..., 3), file units and units/s), at ``times`` (F,) seconds."""
    times = np.asarray(times, float)
    shape = (-1,) + (1,) * np.ndim(pos_a)
    ahead = decayed(times, decay).reshape(shape)
    behind = decayed(duration - times, decay).reshape(shape)
    w = handover(times, duration).reshape(shape)
    return (1.0 - w) * (pos_a + vel_a * ahead) + w * (pos_b - vel_b * behind)
