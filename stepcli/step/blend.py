"""Section 6: the starting blend, rooted at the support foot.

A reference motion X (the placed step example, or B's end pose held still)
is corrected by the pose errors at the two ends of the transition: the
error to A's pose fades out and the error to B's pose fades in. In the
paper (:func:`error_blend`) each joint's local rotation error is slerped with
ease-in/ease-out weights, so the transition starts and ends at rest; the
fitted model (:func:`seam_blend`) hands the errors over with the two clips'
own velocities at the seams (:mod:`stepcli.step.seam`), so it leaves A and
reaches B moving as they do.

The support foot is the fixed root of the chain (:func:`support_path`): its
world orientation is blended the same way (so it may pivot), the point it
pivots on stays where it is on the floor (the paper: the ankle; the fitted
model: the ball of the foot, or the heel when the ball is off the floor), and
the body's mover joint (pelvis) is placed from it through the leg chain
(:func:`root_at_support`).

Arrays: local rotations (F, J, 4), local translations (F, J, 3) file units;
world positions file units; times seconds.
"""

from dataclasses import dataclass

import numpy as np

from ..body import kinematics, quat
from . import seam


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


def error_rotations(ref, start_pose, end_pose, w):
    """``ref * err_start^(1-w) * err_end^w`` with errors taken at the two ends of ``ref``
    (F, ..., 4), to the start and end rotations (..., 4), weights ``w`` (F,)."""
    identity = np.broadcast_to(quat.IDENTITY, ref.shape[1:])
    e_start = quat.inv_mul(ref[0], start_pose)
    e_end = quat.inv_mul(ref[-1], end_pose)
    w = w.reshape(w.shape + (1,) * (ref.ndim - 2))  # broadcast over any joint axis
    fade_out = quat.slerp(identity, e_start, 1.0 - w)
    fade_in = quat.slerp(identity, e_end, w)
    return quat.mul(ref, quat.mul(fade_out, fade_in))


def error_blend(ref_rot, ref_trans, start_rot, start_trans, end_rot, end_trans, w) -> tuple:
    """The paper's blend: (rotations (F, ..., 4), translations (F, ..., 3)) of the
    reference corrected by its errors to the start and end poses with weights ``w`` (F,)."""
    rot = error_rotations(ref_rot, start_rot, end_rot, w)
    shape = w.shape + (1,) * (ref_trans.ndim - 1)
    trans = ref_trans + (1.0 - w).reshape(shape) * (start_trans - ref_trans[0]) \
        + w.reshape(shape) * (end_trans - ref_trans[-1])
    return rot, trans


def _ref_velocity(ref, times, at_end: bool):
    """Angular velocity (..., 3) of a reference rotation sequence (F, ..., 4) at its first or last frame."""
    if len(ref) < 2:
        return np.zeros(ref.shape[1:-1] + (3,))
    lo, hi = (-2, -1) if at_end else (0, 1)
    return quat.to_scaled_angle_axis(quat.inv_mul(ref[lo], ref[hi])) / (times[hi] - times[lo])


def seam_rotations(ref, start_pose, end_pose, start_w, end_w, times, duration: float, decay: float):
    """The reference (F, ..., 4) with its errors to the start and end rotations (..., 4)
    handed over with angular velocities ``start_w`` / ``end_w`` (..., 3) (radians/s in
    each rotation's own frame) at the seams (see :mod:`stepcli.step.seam`)."""
    times = np.asarray(times, float)
    err_a = quat.inv_mul(ref[0], start_pose)
    err_b = quat.inv_mul(ref[-1], end_pose)
    w_a = start_w - _ref_velocity(ref, times, False)
    w_b = end_w - _ref_velocity(ref, times, True)
    return quat.normalize(quat.mul(ref, seam.rotations(err_a, w_a, err_b, w_b, times, duration, decay)))


def seam_blend(ref_rot, ref_trans, start_rot, start_trans, end_rot, end_trans, start_vel, end_vel,
               times, duration: float, decay: float) -> tuple:
    """The fitted blend: the reference's errors to the start and end poses handed over
    with the clips' velocities at the seams.

    start_vel / end_vel: (angular (..., 3) radians/s, linear (..., 3) units/s) of A
    at its last frame and B at its first, local. Returns (rotations, translations).
    """
    times = np.asarray(times, float)
    rot = seam_rotations(ref_rot, start_rot, end_rot, start_vel[0], end_vel[0], times, duration, decay)
    dt_first = max(times[1] - times[0], 1e-12) if len(times) > 1 else 1.0
    dt_last = max(times[-1] - times[-2], 1e-12) if len(times) > 1 else 1.0
    v_ref_a = (ref_trans[min(1, len(ref_trans) - 1)] - ref_trans[0]) / dt_first
    v_ref_b = (ref_trans[-1] - ref_trans[max(len(ref_trans) - 2, 0)]) / dt_last
    offset = seam.translations(start_trans - ref_trans[0], start_vel[1] - v_ref_a,
                               end_trans - ref_trans[-1], end_vel[1] - v_ref_b, times, duration, decay)
    return rot, ref_trans + offset


@dataclass(frozen=True)
class SupportPlan:
    """The support foot over the transition (world): ankle ``position`` (F, 3) and
    ``orientation`` (F, 4), the ``pivot`` point it turns on (F, 3), which of its
    points that is (``contact``: "ball" or "ankle") and the point's offset in the
    ankle's frame (3,)."""

    position: np.ndarray
    orientation: np.ndarray
    pivot: np.ndarray
    contact: str
    offset: np.ndarray


def support_path(start_rot, start_pos, end_rot, end_pos, orientation, offset, contact: str, w) -> SupportPlan:
    """The support ankle's path when its foot turns (``orientation`` (F, 4), already
    blended from A's to B's) about a point fixed on the floor.

    start_* / end_*: the support ankle's world rotation (4,) and position (3,) at the
    first and last frame; offset: the pivot point in the ankle's frame (zeros for
    the ankle itself). The pivot's floor position is A's (B is placed so its pivot
    is there too); only its height moves, from A's to B's, with weights ``w`` (F,).
    """
    pivot_a = start_pos + quat.rotate(start_rot, offset)
    pivot_b = end_pos + quat.rotate(end_rot, offset)
    pivot = pivot_a + w[:, None] * (pivot_b - pivot_a)
    position = pivot - quat.rotate(orientation, np.broadcast_to(offset, orientation.shape[:-1] + (3,)))
    return SupportPlan(position, orientation, pivot, contact, np.asarray(offset, float))


def root_at_support(parents, rot, trans, mover: int, support_ankle: int, ankle_rot, ankle_pos) -> tuple:
    """The pose (rotations, translations; local, (F, J, ...)) with the mover joint
    placed so the support ankle has world rotation ``ankle_rot`` (F, 4) and position
    ``ankle_pos`` (F, 3): the chain mover -> ankle is walked with the mover at the
    identity, then inverted."""
    rot, trans = rot.copy(), trans.copy()
    path = chain(parents, mover, support_ankle)
    rel_rot = np.broadcast_to(quat.IDENTITY, rot.shape[:1] + (4,)).copy()
    rel_pos = np.zeros(rot.shape[:1] + (3,))
    for j in path[1:]:
        rel_pos = rel_pos + quat.rotate(rel_rot, trans[:, j])
        rel_rot = quat.mul(rel_rot, rot[:, j])
    mover_world_rot = quat.mul_inv(ankle_rot, rel_rot)
    mover_world_pos = ankle_pos - quat.rotate(mover_world_rot, rel_pos)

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
