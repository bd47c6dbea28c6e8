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
model: the ball of the foot, or the heel when the ball is off the floor, or
for a foot rolling from one onto the other, the first until the second comes
down), and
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
    points that is (``contact``: "ball", "ankle", or a roll "ball_to_ankle" /
    "ankle_to_ball"), the point's offset in the ankle's frame (``offsets`` (F, 3)),
    and the frames each point starts being the pivot (``phases``: (0,), or (0, k) for
    a roll whose second point comes down at frame k)."""

    position: np.ndarray
    orientation: np.ndarray
    pivot: np.ndarray
    contact: str
    offsets: np.ndarray
    phases: tuple


def first_crossing(points, height: float, up: int) -> np.ndarray:
    """(3,) where the path ``points`` (n, 3) first comes down to ``height`` along axis ``up``,
    interpolated between the two samples around it (its first point if it starts there, its
    last if it never does)."""
    below = np.flatnonzero(points[:, up] <= height)
    if below.size == 0:
        return points[-1].copy()
    k = int(below[0])
    if k == 0:
        return points[0].copy()
    h0, h1 = points[k - 1, up], points[k, up]
    out = points[k - 1] + (h0 - height) / (h0 - h1) * (points[k] - points[k - 1])
    out[up] = height
    return out


def support_path(start_rot, start_pos, end_rot, end_pos, orientation, offsets, contact: str, w, up: int) -> SupportPlan:
    """The support ankle's path when its foot turns (``orientation`` (F, 4), already
    blended from A's to B's) about a point fixed on the floor.

    start_* / end_*: the support ankle's world rotation (4,) and position (3,) at the
    first and last frame; offsets: the pivot point at A's end and at B's start in
    the ankle's frame ((3,) each; zeros for the ankle itself), the same point unless
    the foot rolls. The pivot's floor position is A's (B is placed so its pivot is
    there too); only its height moves, from A's to B's, with weights ``w`` (F,).
    A rolling foot turns about its first point, held where it is at A's end, until
    the second comes down to its height in B; from that frame it turns about the
    second, which moves from where it came down to where B has it (nowhere, when B
    was placed by :func:`stepcli.step.placement.roll_landing` and the foot turns as
    it predicts), with the weights that are left.
    """
    first, last = (np.asarray(o, float) for o in offsets)
    frames = len(w)
    pivot_a = start_pos + quat.rotate(start_rot, first)
    pivot_b = end_pos + quat.rotate(end_rot, last)
    if contact not in ("ball_to_ankle", "ankle_to_ball"):
        pivot = pivot_a + w[:, None] * (pivot_b - pivot_a)
        offset = np.broadcast_to(first, (frames, 3))
        phases = (0,)
    else:
        # The second point's path while the foot turns about the first, and where it comes down.
        second = pivot_a + quat.rotate(orientation, np.broadcast_to(last - first, (frames, 3)))
        height = pivot_b[up]
        below = np.flatnonzero(second[:, up] <= height)
        k = int(below[0]) if below.size else frames - 1
        k = max(k, 1)
        landing = first_crossing(second[:k + 1], height, up)
        # The weight at the landing, between the frames around it.
        h0, h1 = second[k - 1, up], second[k, up]
        at = w[k - 1] + (np.clip((h0 - height) / (h0 - h1), 0.0, 1.0) if h0 != h1 else 1.0) * (w[k] - w[k - 1])
        after = np.clip((w - at) / max(1.0 - at, 1e-12), 0.0, 1.0)
        pivot = np.where((np.arange(frames) < k)[:, None], pivot_a, landing + after[:, None] * (pivot_b - landing))
        offset = np.where((np.arange(frames) < k)[:, None], first, last)
        phases = (0, k)
    position = pivot - quat.rotate(orientation, offset)
    return SupportPlan(position, orientation, pivot, contact, np.array(offset, float), phases)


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


def stand_on_support(parents, rot, trans, mover: int, support_ankle: int, ankle_pos, up: int) -> np.ndarray:
    """Local translations (F, J, 3) of the pose (``rot``, ``trans``) with the mover joint
    raised or lowered so the support ankle is at the height of ``ankle_pos`` (F, 3, world;
    ``up`` the up axis): the support leg keeps its own bend, the floor-plane position is
    left to the solve."""
    world_rot, world_pos = kinematics.forward(parents, rot, trans, (support_ankle,))
    lift = np.zeros(trans.shape[:1] + (3,))
    lift[:, up] = ankle_pos[:, up] - world_pos[:, support_ankle, up]
    parent = parents[mover]
    if parent >= 0:
        lift = quat.inv_rotate(world_rot[:, parent], lift)
    trans = trans.copy()
    trans[:, mover] += lift
    return trans


def naive_blend(start_rot, start_trans, end_rot, end_trans, w) -> tuple:
    """The transition the paper argues against: every local rotation slerped and
    every local translation (root position included) interpolated, with ease weights."""
    rot = quat.slerp(np.broadcast_to(start_rot, (len(w),) + start_rot.shape),
                     np.broadcast_to(end_rot, (len(w),) + end_rot.shape), w[:, None])
    trans = start_trans + w[:, None, None] * (end_trans - start_trans)
    return rot, trans
