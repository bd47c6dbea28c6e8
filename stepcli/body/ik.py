"""Analytic two-bone inverse kinematics for legs (hip - knee - ankle), batched.

All positions are world coordinates in file units, rotations world or local
unit quaternions as named; every function broadcasts over leading axes.
The method is the usual law-of-cosines solve: bend the knee to get the
hip-ankle distance right, then swing the whole leg about the hip to point at
the target, keeping the current knee plane (so the knee keeps pointing where
the pose had it).
"""

import numpy as np

from . import quat

EPS = 1e-9


def _unit(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, EPS)


def _angle_between(u, v):
    cos = np.sum(_unit(u) * _unit(v), axis=-1)
    return np.arccos(np.clip(cos, -1.0, 1.0))


def _axis_angle(axis, angle):
    half = 0.5 * angle[..., None]
    return np.concatenate([np.sin(half) * _unit(axis), np.cos(half)], axis=-1)


def two_bone(hip_pos, knee_pos, ankle_pos, hip_rot, knee_rot, target, bend_hint, max_reach=None):
    """New world rotations of hip and knee that put the ankle at ``target``.

    hip_pos, knee_pos, ankle_pos: (..., 3) current world joint positions.
    hip_rot, knee_rot: (..., 4) current world rotations of hip and knee.
    target: (..., 3) desired ankle position.
    bend_hint: (..., 3) world direction the knee should point to when the leg
        is straight and the bend plane is undefined (e.g. the body's forward).
    max_reach: optional (...,) cap on the hip-target distance used (a target
        farther away is approached along the same line).
    Returns (hip_rot_new, knee_rot_new), world.
    """
    upper = np.linalg.norm(knee_pos - hip_pos, axis=-1)
    lower = np.linalg.norm(ankle_pos - knee_pos, axis=-1)
    reach = upper + lower - 1e-6 * (upper + lower)
    if max_reach is not None:
        reach = np.minimum(reach, max_reach)
    lat = np.clip(np.linalg.norm(target - hip_pos, axis=-1), np.abs(upper - lower) + EPS, reach)

    a_c = ankle_pos - hip_pos
    a_b = knee_pos - hip_pos
    b_a = hip_pos - knee_pos
    b_c = ankle_pos - knee_pos
    ac_ab_0 = _angle_between(a_c, a_b)
    ba_bc_0 = _angle_between(b_a, b_c)
    ac_ab_1 = np.arccos(np.clip((lower**2 - upper**2 - lat**2) / (-2.0 * upper * lat), -1.0, 1.0))
    ba_bc_1 = np.arccos(np.clip((lat**2 - upper**2 - lower**2) / (-2.0 * upper * lower), -1.0, 1.0))

    # The bend plane's normal; where the leg is straight, take it from the hint.
    plane = np.cross(a_c, a_b)
    straight = np.linalg.norm(plane, axis=-1) < 1e-6 * np.maximum(upper * (upper + lower), EPS)
    plane = np.where(straight[..., None], np.cross(a_c, bend_hint), plane)
    r0 = _axis_angle(plane, ac_ab_1 - ac_ab_0)
    r1 = _axis_angle(plane, ba_bc_1 - ba_bc_0)

    hip_new = quat.mul(r0, hip_rot)
    knee_new = quat.mul(r1, quat.mul(r0, knee_rot))
    # Swing the bent leg about the hip so the ankle lies on the hip-target line.
    ankle_now = hip_pos + quat.rotate(r0, a_b) + quat.rotate(quat.mul(r1, r0), b_c)
    swing_axis = np.cross(ankle_now - hip_pos, target - hip_pos)
    swing_angle = _angle_between(ankle_now - hip_pos, target - hip_pos)
    no_swing = np.linalg.norm(swing_axis, axis=-1) < EPS
    swing_angle = np.where(no_swing, 0.0, swing_angle)
    swing_axis = np.where(no_swing[..., None], np.array([1.0, 0.0, 0.0]), swing_axis)
    r2 = _axis_angle(swing_axis, swing_angle)
    return quat.mul(r2, hip_new), quat.mul(r2, knee_new)
