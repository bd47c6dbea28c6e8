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

from dataclasses import dataclass

import numpy as np

from . import kinematics, quat

EPS = 1e-9
MIN_BEND = np.radians(10.0)  # knees bent at least this much define the hinge


def _unit(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, EPS)


def _between(u, v):
    """The shortest-arc rotation taking unit vector ``u`` onto unit vector ``v``: the
    quaternion (u x v, 1 + u . v), normalised (exact for small arcs, where an
    arccos of the dot product loses half the digits)."""
    q = np.concatenate([quat.cross(u, v), 1.0 + _dot(u, v)[..., None]], axis=-1)
    opposite = q[..., 3:] < 1e-12
    if not np.any(opposite):
        return quat.normalize(q)
    # Antiparallel: a half turn about any axis perpendicular to u.
    other = np.where(np.abs(u[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    turn = np.concatenate([_unit(quat.cross(u, other)), np.zeros(u.shape[:-1] + (1,))], axis=-1)
    return np.where(opposite, turn, quat.normalize(np.where(opposite, 1.0, q)))


def hinge_axis(parents, rotations, translations, leg, fallback) -> np.ndarray:
    """The knee's hinge axis in the hip joint's local frame, (3,) unit.

    Read off the frame (of the poses given, (F, J, 4) and (F, J, 3)) whose knee
    is bent most, as the normal of the thigh-shank plane oriented so that a
    natural bend is a positive rotation; where no frame bends the knee by
    MIN_BEND, ``fallback`` (3,) world direction (e.g. the body's left, for a Y-up
    clip) in the first frame is used.
    """
    world_rot, world_pos = kinematics.forward(parents, rotations, translations, (leg.hip, leg.knee, leg.ankle))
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
    hip_new, knee_new, _, _ = reach(chain(hip_pos, knee_pos, ankle_pos, hip_rot, knee_rot, hinge, max_reach),
                                    target - hip_pos)
    return hip_new, knee_new


@dataclass(frozen=True)
class Chain:
    """What :func:`two_bone` needs of a leg's current pose and not of its target, for
    solving one pose towards many targets (the hip may move, the leg rigidly with it).

    All (..., 3) vectors are world. thigh: hip to knee. The shank (knee to ankle)
    turned by d about the hinge is ``shank_along + shank_across cos d +
    shank_turned sin d``; ``foot_base`` is thigh + shank_along, where that puts the
    ankle's turn-free part. hip_rot, knee_rot: (..., 4) world rotations. hinge:
    the knee's unit hinge axis. shortest, reach: the hip-target distances used
    are clipped to these; lengths_sq and scale give the knee turn's cosine from
    that distance; phi: the turn whose cosine law term is largest; bend_now: the
    knee's bend about the hinge, radians.
    """

    thigh: np.ndarray
    foot_base: np.ndarray
    shank_across: np.ndarray
    shank_turned: np.ndarray
    hip_rot: np.ndarray
    knee_rot: np.ndarray
    hinge: np.ndarray
    shortest: np.ndarray
    reach: np.ndarray
    lengths_sq: np.ndarray
    scale: np.ndarray
    phi: np.ndarray
    bend_now: np.ndarray


def chain(hip_pos, knee_pos, ankle_pos, hip_rot, knee_rot, hinge, max_reach=None) -> Chain:
    """The target-free part of :func:`two_bone` (same arguments)."""
    thigh = knee_pos - hip_pos
    shank = ankle_pos - knee_pos
    upper = np.linalg.norm(thigh, axis=-1)
    lower = np.linalg.norm(shank, axis=-1)
    reach = (upper + lower) * (1.0 - 1e-9)
    if max_reach is not None:
        reach = np.minimum(reach, max_reach)
    # Knee: rotate the shank about the hinge n by d so that thigh . shank takes
    # the value the wanted hip-ankle distance needs: A cos d + B sin d = C, that
    # is r cos(d - phi) = C.
    n = _unit(quat.rotate(hip_rot, np.broadcast_to(hinge, hip_rot.shape[:-1] + (3,))))
    u, v = _unit(thigh), _unit(shank)
    a = np.sum(u * v, axis=-1)
    b = np.sum(u * quat.cross(n, v), axis=-1)
    bend_now = np.arctan2(np.sum(quat.cross(u, v) * n, axis=-1), a)
    along = n * np.sum(n * shank, axis=-1, keepdims=True)
    r = np.maximum(np.hypot(a, b), EPS)
    return Chain(thigh, thigh + along, shank - along, quat.cross(n, shank), hip_rot, knee_rot, n,
                 np.abs(upper - lower) + EPS, reach, upper**2 + lower**2, 1.0 / (2.0 * upper * lower * r),
                 np.arctan2(b, a), bend_now)


_TURN_SIGNS = np.array([-1.0, 1.0])


def reach(leg: Chain, to_target, rotations: bool = True):
    """:func:`two_bone` for a prepared leg: ``to_target`` (..., 3) the target seen
    from the hip. Returns (hip_rot_new, knee_rot_new, knee, ankle): the new world
    rotations (None, None without ``rotations``) and the knee's and ankle's new
    positions relative to the hip."""
    distance = np.maximum(np.sqrt(_dot(to_target, to_target)), EPS)
    lat = np.minimum(np.maximum(distance, leg.shortest), leg.reach)
    spread = np.arccos(np.minimum(np.maximum((lat * lat - leg.lengths_sq) * leg.scale, -1.0), 1.0))
    # Of the two turns phi -+ spread, the smaller one that does not bend the knee further
    # backwards than it came: forward about the hinge, or as hyperextended as the input
    # (capture often has a few degrees); phi - spread on a tie.
    turns = leg.phi[..., None] + spread[..., None] * _TURN_SIGNS
    turns = (turns + np.pi) % (2.0 * np.pi) - np.pi
    backwards = leg.bend_now[..., None] + turns < np.minimum(leg.bend_now, 0.0)[..., None] - 1e-9
    score = np.abs(turns) + 10.0 * backwards
    turn = np.take_along_axis(turns, np.argmin(score, axis=-1)[..., None], axis=-1)
    sin, cos = np.sin(0.5 * turn), np.cos(0.5 * turn)
    ankle_now = leg.foot_base + leg.shank_across * (1.0 - 2.0 * sin * sin) + leg.shank_turned * (2.0 * sin * cos)
    length = np.sqrt(_dot(ankle_now, ankle_now))[..., None]
    # Swing the whole leg about the hip so the ankle lies on the hip-target line.
    toward = to_target / distance[..., None]
    swing = _between(ankle_now / length, toward)
    knee = quat.rotate(swing, leg.thigh)
    if not rotations:
        return None, None, knee, toward * length
    bend = np.concatenate([sin * leg.hinge, cos], axis=-1)
    return quat.mul(swing, leg.hip_rot), quat.mul(quat.mul(swing, bend), leg.knee_rot), knee, toward * length


def _dot(a, b):
    return np.einsum("...i,...i->...", a, b)
