"""Section 6: the starting blend, rooted at the support foot.

A reference motion X (the placed step example, or B's end pose held still)
is corrected by the pose errors at the two ends of the transition: the
error to A's pose fades out and the error to B's pose fades in, with
ease-in/ease-out weights, by slerp of each joint's local rotation error. The
support foot is the fixed root of the chain: its world orientation is
blended the same way (so it may pivot), its ankle stays at A's position, and
the body's mover joint (pelvis) is placed from it through the leg chain.

Arrays: local rotations (F, J, 4), local translations (F, J, 3) file units;
world positions file units.
"""

import numpy as np

from ..body import kinematics, quat


def ease(u) -> np.ndarray:
    """Ease-in/ease-out weight (smoothstep) at normalised times ``u`` in [0, 1]."""
    u = np.clip(np.asarray(u, float), 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def chain(parents, start: int, end: int) -> list:
    """Joint indices from ``start`` down to ``end`` (``start`` an ancestor of ``end``)."""
    path = [end]
    while path[-1] != start:
        path.append(int(parents[path[-1]]))
    return path[::-1]


def _error_blend(ref, start_pose, end_pose, w):
    """``ref * err_start^(1-w) * err_end^w`` with errors taken at the two ends of ``ref``."""
    identity = np.broadcast_to(quat.IDENTITY, ref.shape[1:])
    e_start = quat.inv_mul(ref[0], start_pose)
    e_end = quat.inv_mul(ref[-1], end_pose)
    w = w.reshape(w.shape + (1,) * (ref.ndim - 2))  # broadcast over any joint axis
    fade_out = quat.slerp(identity, e_start, 1.0 - w)
    fade_in = quat.slerp(identity, e_end, w)
    return quat.mul(ref, quat.mul(fade_out, fade_in))


def rooted_blend(parents, ref_rot, ref_trans, start_rot, start_trans, end_rot, end_trans,
                 w, mover: int, support_ankle: int, support_pos) -> tuple:
    """The starting blend with the support ankle as the fixed root.

    ref_rot (F, J, 4), ref_trans (F, J, 3): reference motion, local, in A's world.
    start_*/end_* (J, 4)/(J, 3): the local poses at the first and last frame
    (A's frame I; B's frame J as placed), which the result matches exactly.
    w: (F,) ease weights from 0 to 1. mover: the joint whose world transform
    is derived (pelvis, or the root). support_pos: (3,) or (F, 3) world
    position of the support ankle on every frame.
    Returns (rotations, translations): local, (F, J, 4) and (F, J, 3).
    """
    rot = _error_blend(ref_rot, start_rot, end_rot, w)
    trans = ref_trans + (1.0 - w)[:, None, None] * (start_trans - ref_trans[0]) \
        + w[:, None, None] * (end_trans - ref_trans[-1])

    # The support ankle's world orientation, blended over its errors like a joint.
    ref_world_rot, _ = kinematics.forward(parents, ref_rot, ref_trans)
    start_world_rot, _ = kinematics.forward(parents, start_rot, start_trans)
    end_world_rot, _ = kinematics.forward(parents, end_rot, end_trans)
    ankle_rot = _error_blend(
        ref_world_rot[:, support_ankle], start_world_rot[support_ankle],
        end_world_rot[support_ankle], w,
    )

    # Walk the chain mover -> ankle with the mover at the identity to get the
    # ankle's transform relative to the mover, then invert it.
    path = chain(parents, mover, support_ankle)
    rel_rot = np.broadcast_to(quat.IDENTITY, rot.shape[:1] + (4,)).copy()
    rel_pos = np.zeros(rot.shape[:1] + (3,))
    for j in path[1:]:
        rel_pos = rel_pos + quat.rotate(rel_rot, trans[:, j])
        rel_rot = quat.mul(rel_rot, rot[:, j])
    mover_world_rot = quat.mul_inv(ankle_rot, rel_rot)
    mover_world_pos = support_pos - quat.rotate(mover_world_rot, rel_pos)

    parent = parents[mover]
    if parent >= 0:
        parent_rot, parent_pos = kinematics.forward(parents, rot, trans)
        p_rot, p_pos = parent_rot[:, parent], parent_pos[:, parent]
        rot[:, mover] = quat.inv_mul(p_rot, mover_world_rot)
        trans[:, mover] = quat.inv_rotate(p_rot, mover_world_pos - p_pos)
    else:
        rot[:, mover] = mover_world_rot
        trans[:, mover] = mover_world_pos
    return quat.normalize(rot), trans


def naive_blend(start_rot, start_trans, end_rot, end_trans, w) -> tuple:
    """The transition the paper argues against: every local rotation slerped and
    every local translation (root position included) interpolated, with ease weights."""
    rot = quat.slerp(np.broadcast_to(start_rot, (len(w),) + start_rot.shape),
                     np.broadcast_to(end_rot, (len(w),) + end_rot.shape), w[:, None])
    trans = start_trans + w[:, None, None] * (end_trans - start_trans)
    return rot, trans
