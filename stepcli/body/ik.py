"""Analytic two-bone inverse kinematics for legs (hip - knee - ankle), batched.

All positions are world coordinates in file units, rotations world or local
unit quaternions as named; every function broadcasts over leading axes.

The knee bends about its hinge axis, fixed in the thigh's frame and taken
once from a pose where the knee is clearly bent (:func:`hinge_axis`), so a
nearly straight or slightly hyperextended knee in the input can never make
the solve bend it further backwards (the usual law-of-cosines solve takes the bend
plane from the current knee, whose normal flips sign as the knee passes
straight). The knee angle that gives the wanted hip-ankle distance is solved
exactly for rotation about that axis, then the whole leg swings about the hip
onto the target.
"""

import numpy as np

from . import kinematics, quat

EPS = 1e-9
MIN_BEND = np.radians(10.0)  # knees bent at least this much define the hinge


def _unit(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, EPS)


def _axis_angle(axis, angle):
    half = 0.5 * np.asarray(angle)[..., None]
    return np.concatenate([np.sin(half) * _unit(axis), np.cos(half)], axis=-1)


def _between(u, v):
    """The shortest-arc rotation taking direction ``u`` onto direction ``v``."""
    u, v = _unit(u), _unit(v)
    axis = np.cross(u, v)
    cos = np.clip(np.sum(u * v, axis=-1), -1.0, 1.0)
    # Antiparallel: any axis perpendicular to u will do.
    other = np.where(np.abs(u[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    axis = np.where(np.linalg.norm(axis, axis=-1, keepdims=True) < 1e-12, np.cross(u, other), axis)
    return _axis_angle(axis, np.arccos(cos))


def hinge_axis(parents, rotations, translations, leg, fallback) -> np.ndarray:
    """The knee's hinge axis in the hip joint's local frame, (3,) unit.

    Read off the frame (of the poses given, (F, J, 4) and (F, J, 3)) whose knee
    is bent most, as the normal of the thigh-shank plane oriented so that a
    natural bend is a positive rotation; where no frame bends the knee by
    MIN_BEND, ``fallback`` (3,) world direction (e.g. the body's left, for a Y-up
    clip) in the first frame is used.
    """
    world_rot, world_pos = kinematics.forward(parents, rotations, translations)
    thigh = world_pos[:, leg.knee] - world_pos[:, leg.hip]
    shank = world_pos[:, leg.ankle] - world_pos[:, leg.knee]
    normal = np.cross(thigh, shank)
    bend = np.arctan2(np.linalg.norm(normal, axis=-1), np.sum(thigh * shank, axis=-1))
    k = int(np.argmax(bend))
    axis = normal[k] if bend[k] >= MIN_BEND else np.asarray(fallback, float)
    local = quat.inv_rotate(world_rot[k, leg.hip], _unit(axis))
    along = _unit(chain_vector(rotations[k], translations[k], leg.thigh, leg.knee))
    return _unit(local - np.dot(local, along) * along)


def chain_vector(rotations, translations, between, joint) -> np.ndarray:
    """(..., 3) position of ``joint`` in the frame of the joint above ``between``
    (the joints between them, top down, e.g. a Leg's ``thigh``), file units:
    ``joint``'s local translation carried up through them."""
    v = translations[..., joint, :]
    for j in reversed(between):
        v = translations[..., j, :] + quat.rotate(rotations[..., j, :], v)
    return v


def below(world, rotations, between) -> np.ndarray:
    """World rotation (..., 4) of the last of ``between`` (joints top down) when the
    joint above them has world rotation ``world``; ``world`` itself when there are none.
    With it a knee's local rotation is found under a thigh twist bone."""
    for j in between:
        world = quat.mul(world, rotations[..., j, :])
    return world


def two_bone(hip_pos, knee_pos, ankle_pos, hip_rot, knee_rot, target, hinge, max_reach=None):
    """New world rotations of hip and knee that put the ankle at ``target``.

    hip_pos, knee_pos, ankle_pos: (..., 3) current world joint positions.
    hip_rot, knee_rot: (..., 4) current world rotations of hip and knee.
    target: (..., 3) desired ankle position.
    hinge: (3,) the knee's hinge axis in the hip joint's frame (:func:`hinge_axis`).
    max_reach: optional (...,) cap on the hip-target distance used (a target
        farther away is approached along the same line).
    Returns (hip_rot_new, knee_rot_new), world.
    """
    thigh = knee_pos - hip_pos
    shank = ankle_pos - knee_pos
    upper = np.linalg.norm(thigh, axis=-1)
    lower = np.linalg.norm(shank, axis=-1)
    reach = (upper + lower) * (1.0 - 1e-9)
    if max_reach is not None:
        reach = np.minimum(reach, max_reach)
    lat = np.clip(np.linalg.norm(target - hip_pos, axis=-1), np.abs(upper - lower) + EPS, reach)

    # Knee: rotate the shank about the hinge n by d so that thigh . shank takes
    # the value the wanted hip-ankle distance needs: A cos d + B sin d = C.
    n = _unit(quat.rotate(hip_rot, np.broadcast_to(hinge, hip_rot.shape[:-1] + (3,))))
    u, v = _unit(thigh), _unit(shank)
    a = np.sum(u * v, axis=-1)
    b = np.sum(u * np.cross(n, v), axis=-1)
    c = (lat**2 - upper**2 - lower**2) / (2.0 * upper * lower)
    r = np.maximum(np.hypot(a, b), EPS)
    phi = np.arctan2(b, a)
    spread = np.arccos(np.clip(c / r, -1.0, 1.0))
    bend_now = np.arctan2(np.sum(np.cross(u, v) * n, axis=-1), a)
    best = None
    for d in (phi - spread, phi + spread):
        d = (d + np.pi) % (2.0 * np.pi) - np.pi
        # The knee must not bend further backwards than the input already is: forward
        # about n, or as hyperextended as it came (capture often has a few degrees).
        natural = bend_now + d >= np.minimum(bend_now, 0.0) - 1e-9
        score = np.where(natural, np.abs(d), np.abs(d) + 10.0)
        best = (d, score) if best is None else (np.where(score < best[1], d, best[0]),
                                                np.minimum(score, best[1]))
    r1 = _axis_angle(n, best[0])
    knee_new = quat.mul(r1, knee_rot)
    ankle_now = knee_pos + quat.rotate(r1, shank)

    # Swing the whole leg about the hip so the ankle lies on the hip-target line.
    r2 = _between(ankle_now - hip_pos, target - hip_pos)
    return quat.mul(r2, hip_rot), quat.mul(r2, knee_new)
