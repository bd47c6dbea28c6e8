"""Section 6: per-frame pose correction so the feet and projected COM follow their paths.

On each frame, the pelvis (the body's mover joint) is moved in the floor
plane by an offset; for a given offset both legs are re-solved by two-bone IK
(support ankle pinned, stepping ankle on its path point, each foot at its
blended orientation), the pelvis is first lowered if either leg would exceed
its maximum length, and the projected COM is measured. The optimiser finds
the offset that puts the projected COM on its desired point.

Frames do not depend on one another once the blend and the paths are fixed,
so all frames are solved as one least-squares problem with a block-diagonal
Jacobian (scipy's trust-region solver, with the 2x2 blocks declared so each
Jacobian costs two batched evaluations): the same objective as a per-frame
BFGS, at the cost of a handful of vectorised forward-kinematics passes. The
start point is the blend's pelvis moved by the COM error of the blend itself
(a Newton step with the identity Jacobian), which is close since the COM
moves almost one-for-one with the pelvis.
"""

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import block_diag

from ..body import ik, kinematics, quat

MAX_LEG_FRACTION = 0.995  # longest allowed hip-ankle distance, as a fraction of thigh + shin


def leg_lengths(translations, leg) -> float:
    """Thigh + shin length (file units) of a leg, from local translations (J, 3)."""
    return float(leg.length(translations))


def pose_with_offset(parents, rot, trans, offset, body, mover, targets, orientations, max_len,
                     hinges, base=None):
    """Apply a floor-plane pelvis offset and re-solve both legs.

    rot (F, J, 4), trans (F, J, 3): the blend, local. offset: (F, 2) floor-plane
    shift of the mover, file units. targets: {side: (F, 3)} ankle positions;
    orientations: {side: (F, 4)} ankle world rotations; max_len: {side: float};
    hinges: {side: (3,)} knee hinge axes in the hip frames (:func:`stepcli.body.ik.hinge_axis`).
    base: the blend's (world_rot, world_pos), when the caller has them already.
    Returns (rot, trans, world_rot, world_pos, lowering (F,), reach_error (F,)).
    """
    up = body.up_axis
    trans = trans.copy()
    rot = rot.copy()
    world_rot, world_pos = kinematics.forward(parents, rot, trans) if base is None else base
    parent = parents[mover]
    to_local = quat.inv(world_rot[:, parent]) if parent >= 0 else None
    shift = body.from_ground(offset, 0.0)

    # Lower the pelvis where a leg would overstretch at this offset.
    # The limit is also each frame's own thigh + shin: the blend interpolates
    # translations, so between A and B of different proportions (ReActIdle's
    # actors share one joint layout) a leg may be shorter than max_len.
    lowering = np.zeros(len(offset))
    for side, leg in body.legs.items():
        hip = world_pos[:, leg.hip] + shift
        reach = targets[side] - hip
        flat = np.linalg.norm(reach[:, list(body.ground_axes)], axis=-1)
        height = -reach[:, up]
        limit = np.minimum(max_len[side], leg.length(trans))
        allowed = np.sqrt(np.maximum(limit**2 - flat**2, 0.0))
        lowering = np.maximum(lowering, height - allowed)
    lowering = np.maximum(lowering, 0.0)
    shift[:, up] -= lowering
    trans[:, mover] += shift if to_local is None else quat.rotate(to_local, shift)
    # Shifting the mover shifts its whole subtree rigidly: no need for another FK pass.
    world_pos = world_pos + kinematics.subtree(parents, mover)[:, None] * shift[:, None, :]

    reach_error = np.zeros(len(offset))
    for side, leg in body.legs.items():
        hip_new, knee_new = ik.two_bone(
            world_pos[:, leg.hip], world_pos[:, leg.knee], world_pos[:, leg.ankle],
            world_rot[:, leg.hip], world_rot[:, leg.knee], targets[side], hinges[side],
            max_reach=max_len[side],
        )
        hip_parent = world_rot[:, parents[leg.hip]]
        rot[:, leg.hip] = quat.inv_mul(hip_parent, hip_new)
        rot[:, leg.knee] = quat.inv_mul(ik.below(hip_new, rot, leg.thigh), knee_new)
        rot[:, leg.ankle] = quat.inv_mul(ik.below(knee_new, rot, leg.shin), orientations[side])
    world_rot, world_pos = kinematics.forward(parents, rot, trans)
    for side, leg in body.legs.items():
        reach_error = np.maximum(reach_error, np.linalg.norm(world_pos[:, leg.ankle] - targets[side], axis=-1))
    return rot, trans, world_rot, world_pos, lowering, reach_error


def max_leg_lengths(parents, poses, body) -> dict:
    """Longest allowed hip-ankle distance per leg: MAX_LEG_FRACTION of thigh + shin,
    or more where one of the given end ``poses`` [(rot, trans), ...] already
    extends the leg further (so the ends are never altered)."""
    out = {}
    for side, leg in body.legs.items():
        reach = [MAX_LEG_FRACTION * leg_lengths(poses[0][1], leg)]
        for rot, trans in poses:
            _, pos = kinematics.forward(parents, rot, trans)
            reach.append(float(np.linalg.norm(pos[leg.ankle] - pos[leg.hip])))
        out[side] = max(reach)
    return out


def solve(parents, rot, trans, body, mover, targets, orientations, com_targets, com_fn,
          hinges, tolerance: float, max_len: dict) -> dict:
    """Move the pelvis on every frame so the projected COM meets ``com_targets``.

    com_targets: (F, 2) floor points, file units. com_fn(world_pos, world_rot)
    -> (F, 3) world COM. tolerance: stop when every frame's COM error is below
    it (file units). max_len: {side: longest hip-ankle distance} (see
    :func:`max_leg_lengths`). Returns the final local pose and diagnostics.
    """
    frames = len(com_targets)
    evaluations = 0

    base = kinematics.forward(parents, rot, trans)

    def evaluate(offset):
        nonlocal evaluations
        evaluations += 1
        out = pose_with_offset(parents, rot, trans, offset, body, mover, targets, orientations,
                               max_len, hinges, base)
        com = body.ground(com_fn(out[3], out[2]))
        return out, com - com_targets

    def residual(flat):
        return evaluate(flat.reshape(frames, 2))[1].ravel()

    _, r0 = evaluate(np.zeros((frames, 2)))
    start = -r0
    sparsity = block_diag([np.ones((2, 2))] * frames)
    fit = least_squares(residual, start.ravel(), jac_sparsity=sparsity, method="trf",
                        xtol=1e-8, ftol=1e-8, gtol=1e-8,
                        x_scale=body.leg_length, max_nfev=50)
    offset = fit.x.reshape(frames, 2)
    (rot_out, trans_out, world_rot, world_pos, lowering, reach_error), res = evaluate(offset)
    com_error = np.linalg.norm(res, axis=-1)
    return {
        "rotations": rot_out,
        "translations": trans_out,
        "world_rot": world_rot,
        "world_pos": world_pos,
        "offset": offset,
        "lowering": lowering,
        "reach_error": reach_error,
        "com_error": com_error,
        "evaluations": evaluations,
        "iterations": int(fit.nfev),
        "converged": bool(com_error.max() <= tolerance),
        "max_leg_length": max_len,
    }
