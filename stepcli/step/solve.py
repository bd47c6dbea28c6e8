"""Section 6: per-frame pose correction so the feet and projected COM follow their paths.

On each frame, the pelvis (the body's mover joint) is moved in the floor
plane by an offset; for a given offset both legs are re-solved by two-bone IK
(support ankle pinned, stepping ankle on its path point, each foot at its
blended orientation), the pelvis is first lowered if either leg would exceed
its maximum length, and the projected COM is measured. The optimiser finds
the offset that puts the projected COM on its desired point.

Frames do not depend on one another once the blend and the paths are fixed:
each is two equations (the projected COM error) in two unknowns (the offset),
and all frames are solved at once by damped Newton steps (Levenberg-Marquardt
on each frame's 2x2 system: plain Newton while a step lowers the error,
shorter steps towards the gradient where it does not), batched over the
frames still iterating. The 2x2 Jacobians are Broyden's secant updates from
the steps taken (from the identity, the start step's assumption), and forward
differences (two evaluations) after a step that failed, so most iterations
cost one evaluation. An evaluation recomputes only what an offset changes:
the legs by IK, the feet at fixed offsets from their ankles, while the rest
of the body moves rigidly with the pelvis. This is the paper's
per-frame objective (it uses BFGS per frame); a general least-squares solver
(scipy's, before) spent more on its own bookkeeping than on these small
evaluations, and importing it cost more than a whole transition. The start
point is the blend's pelvis moved by the COM error of the blend itself (a
Newton step with the identity Jacobian), which is close since the COM moves
almost one-for-one with the pelvis.

Where a leg is straight or at its length limit the error is not smooth
(two-bone IK near full extension goes as a square root, and is only good to
about 1e-6 file units there), so a frame also stops when its steps stall; a
frame that ends beyond the tolerance keeps the best offset found and is
listed in the solution (the report warns about it).
"""

from dataclasses import dataclass, fields, replace

import numpy as np

from ..body import ik, kinematics, quat

MAX_LEG_FRACTION = 0.995  # longest allowed hip-ankle distance, as a fraction of thigh + shin
# A frame is done when its next Newton step would move the pelvis less than XTOL
# leg lengths (scipy's xtol on offsets scaled by the leg length, as the solve used
# before), SECANT_XTOL with a secant's Jacobian (looser than a measured one); that
# step is taken, leaving an error of about its square (a secant's: a fraction of it).
XTOL = 1e-8
SECANT_XTOL = 1e-10
MAX_ITERATIONS = 50
FD_STEP = 1e-7  # smallest forward-difference step, leg lengths (about sqrt(machine epsilon) of an offset)
MAX_DAMPING = 1e3  # a frame whose damping passes this (six steps in a row that failed) has stalled
STALL_FRACTION = 1e-3  # of the tolerance: a frame this close that progresses slowly stops


@dataclass(frozen=True)
class Pose:
    """A pose with the pelvis offset applied and both legs re-solved (:func:`pose_with_offset`).

    rotations (F, J, 4), translations (F, J, 3): local, translations in file units.
    world_rot (F, J, 4), world_pos (F, J, 3): world, file units.
    lowering (F,): how far the pelvis was lowered so that no leg overstretches, file units.
    reach_error (F,): the larger of the two ankles' distances from their targets, file units.
    """

    rotations: np.ndarray
    translations: np.ndarray
    world_rot: np.ndarray
    world_pos: np.ndarray
    lowering: np.ndarray
    reach_error: np.ndarray


@dataclass(frozen=True)
class Solution:
    """The solved transition pose and what the solve did (:func:`solve`).

    rotations, translations, world_rot, world_pos, lowering, reach_error: the
    :class:`Pose` at the solution. offset (F, 2): the floor-plane pelvis offset
    found, file units. com_error (F,): projected COM distance from its target,
    file units. evaluations: batched pose evaluations (each over all frames
    still iterating). iterations: Newton iterations of the frame that needed
    most. converged: every frame's COM error is within the tolerance.
    unconverged: the frames where it is not (each keeps the best offset found).
    tolerance: that tolerance, file units. max_leg_length: {side: longest
    hip-ankle distance allowed}, file units.
    """

    rotations: np.ndarray
    translations: np.ndarray
    world_rot: np.ndarray
    world_pos: np.ndarray
    offset: np.ndarray
    lowering: np.ndarray
    reach_error: np.ndarray
    com_error: np.ndarray
    evaluations: int
    iterations: int
    converged: bool
    unconverged: tuple
    tolerance: float
    max_leg_length: dict

    def as_dict(self) -> dict:
        """The fields as a dict (what the report reads), arrays not copied."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def leg_lengths(translations, leg) -> float:
    """Thigh + shin length (file units) of a leg, from local translations (J, 3), twist bones included."""
    return float(leg.length(translations))


@dataclass(frozen=True)
class _Frames:
    """A pose to be solved on every frame, with what no offset changes worked out once:
    the blend (local ``rotations``, ``translations``; world ``base_rot``, ``base_pos``),
    ``moved`` (J, 1) 1.0 on the mover's subtree (shifted rigidly by an offset), and the
    legs stacked in ``body.legs`` order on axis 1: joint indices ``hips``, ``knees``,
    ``ankles`` (2,); ``chains`` (ik.Chain, (F, 2)); ``targets`` (F, 2, 3) ankle positions
    and ``orientations`` (F, 2, 4) ankle world rotations; ``limit`` (F, 2) longest
    hip-ankle distance; ``below`` (K,) the joints under the ankles, ``below_leg`` (K,)
    their leg, ``below_rel`` (F, K, 3) their offsets from their ankle and ``posed_rot``
    (F, J, 4) the blend's world rotations with ankles and feet as posed; ``others``
    the joints under the hips not on a hip-knee-ankle chain or under an ankle (none
    on most skeletons), which only forward kinematics places; ``ground`` the floor's axes."""

    parents: np.ndarray
    body: object
    mover: int
    rotations: np.ndarray
    translations: np.ndarray
    base_rot: np.ndarray
    base_pos: np.ndarray
    moved: np.ndarray
    hips: np.ndarray
    knees: np.ndarray
    ankles: np.ndarray
    chains: ik.Chain
    targets: np.ndarray
    orientations: np.ndarray
    limit: np.ndarray
    below: np.ndarray
    below_leg: np.ndarray
    below_rel: np.ndarray
    posed_rot: np.ndarray
    others: tuple
    ground: np.ndarray


def _frames(parents, rotations, translations, body, mover, targets, orientations, max_len, hinges,
            base=None) -> _Frames:
    """The :class:`_Frames` of a blend (arguments as :func:`pose_with_offset`)."""
    base_rot, base_pos = kinematics.forward(parents, rotations, translations) if base is None else base
    legs = list(body.legs.values())
    hips, knees, ankles = (np.array([getattr(leg, part) for leg in legs]) for part in ("hip", "knee", "ankle"))
    sides = list(body.legs)
    targets = np.stack([targets[side] for side in sides], axis=1)
    orientations = np.stack([orientations[side] for side in sides], axis=1)
    max_reach = np.stack([np.broadcast_to(np.asarray(max_len[side], float), targets.shape[:1]) for side in sides], axis=-1)
    # The limit is also each frame's own thigh + shin: the blend interpolates
    # translations, so between A and B of different proportions (ReActIdle's
    # actors share one joint layout) a leg may be shorter than max_len.
    limit = np.minimum(max_reach, np.stack([leg.length(translations) for leg in legs], axis=1))
    chains = ik.chain(base_pos[:, hips], base_pos[:, knees], base_pos[:, ankles], base_rot[:, hips],
                      base_rot[:, knees], np.stack([hinges[side] for side in sides]), max_reach)
    # Under each ankle the foot keeps its local pose, so once the ankle has its planned
    # world rotation the foot's joints sit at fixed offsets from it.
    below, below_leg = [], []
    for k, leg in enumerate(legs):
        under = np.flatnonzero(kinematics.subtree(parents, leg.ankle))
        below += [j for j in under if j != leg.ankle]
        below_leg += [k] * (len(under) - 1)
    below, below_leg = np.array(below, dtype=int), np.array(below_leg, dtype=int)
    posed = rotations.copy()
    posed[:, ankles] = quat.inv_mul(base_rot[:, parents[ankles]], orientations)  # under any shin twist bone
    posed_rot, posed_pos = base_rot.copy(), base_pos.copy()
    kinematics.forward_joints(parents, posed, translations, posed_rot, posed_pos, sorted(ankles.tolist() + below.tolist()))
    others = np.zeros(len(parents), dtype=bool)
    for leg in legs:
        others |= kinematics.subtree(parents, leg.hip)
    others[np.concatenate([hips, knees, ankles, below])] = False
    return _Frames(parents, body, mover, rotations, translations, base_rot, base_pos,
                   kinematics.subtree(parents, mover)[:, None].astype(float), hips, knees, ankles, chains,
                   targets, orientations, limit, below, below_leg,
                   posed_pos[:, below] - posed_pos[:, ankles[below_leg]], posed_rot,
                   tuple(np.flatnonzero(others).tolist()), np.array(body.ground_axes))


_PER_FRAME = ("rotations", "translations", "base_rot", "base_pos", "targets", "orientations", "limit",
              "below_rel", "posed_rot")


def _take(frames: _Frames, rows) -> _Frames:
    """``frames`` on the frames ``rows`` only."""
    chains = replace(frames.chains, **{f.name: getattr(frames.chains, f.name)[rows] for f in fields(ik.Chain)})
    return replace(frames, chains=chains, **{name: getattr(frames, name)[rows] for name in _PER_FRAME})


def _legs_at(frames: _Frames, offset, rotations: bool = True):
    """Both legs re-solved with the mover shifted by the floor ``offset`` (F, 2): (shift (F, 3),
    the mover's shift lowering included; lowering (F,); new world rotations of hips and knees
    (F, 2, 4), or None without ``rotations``; hip, knee and ankle world positions (F, 2, 3))."""
    up, ground = frames.body.up_axis, frames.ground
    shift = np.zeros((len(offset), 3))
    shift[:, ground] = offset
    hip = frames.base_pos[:, frames.hips] + shift[:, None]
    to_target = frames.targets - hip
    # Lower the pelvis where a leg would overstretch at this offset.
    flat = to_target[..., ground]
    allowed = np.sqrt(np.maximum(frames.limit**2 - np.einsum("fki,fki->fk", flat, flat), 0.0))
    lowering = np.maximum(np.max(-to_target[..., up] - allowed, axis=1), 0.0)
    shift[:, up] -= lowering
    hip[..., up] -= lowering[:, None]
    to_target[..., up] += lowering[:, None]
    hip_new, knee_new, knee, ankle = ik.reach(frames.chains, to_target, rotations)
    return shift, lowering, hip_new, knee_new, hip, hip + knee, hip + ankle


def _world_at(frames: _Frames, offset, rotations: bool = True):
    """World rotations (F, J, 4) and positions (F, J, 3) at ``offset``: the legs from IK,
    the feet at their offsets from the ankles, the rest shifted rigidly (what forward
    kinematics of :func:`_pose`'s local pose gives, to rounding). Without ``rotations``
    the hips and thighs keep the blend's world rotations (for a COM that does not read them)."""
    return _world(frames, _legs_at(frames, offset, rotations), rotations)


def _world(frames: _Frames, legs, rotations: bool):
    """:func:`_world_at` from the legs :func:`_legs_at` gives."""
    shift, _, hip_new, knee_new, _, knee, ankle = legs
    world_pos = frames.base_pos + frames.moved * shift[:, None, :]
    world_pos[:, frames.knees] = knee
    world_pos[:, frames.ankles] = ankle
    world_pos[:, frames.below] = ankle[:, frames.below_leg] + frames.below_rel
    if not rotations:
        return frames.posed_rot, world_pos
    world_rot = frames.posed_rot.copy()
    world_rot[:, frames.hips] = hip_new
    world_rot[:, frames.knees] = knee_new
    return world_rot, world_pos


def _pose(frames: _Frames, offset) -> Pose:
    """The posed blend at ``offset``: local and world joint transforms."""
    legs = _legs_at(frames, offset)
    shift, lowering, hip_new, knee_new, _, _, _ = legs
    parents, mover = frames.parents, frames.mover
    rot, trans = frames.rotations.copy(), frames.translations.copy()
    parent = parents[mover]
    trans[:, mover] += shift if parent < 0 else quat.inv_rotate(frames.base_rot[:, parent], shift)
    rot[:, frames.hips] = quat.inv_mul(frames.base_rot[:, parents[frames.hips]], hip_new)
    # Local under any twist bones between hip, knee and ankle (they keep their own rotations).
    for k, leg in enumerate(frames.body.legs.values()):
        rot[:, leg.knee] = quat.inv_mul(ik.below(hip_new[:, k], rot, leg.thigh), knee_new[:, k])
        rot[:, leg.ankle] = quat.inv_mul(ik.below(knee_new[:, k], rot, leg.shin), frames.orientations[:, k])
    world_rot, world_pos = _world(frames, legs, True)
    if frames.others:
        kinematics.forward_joints(parents, rot, trans, world_rot, world_pos, frames.others)
    reach_error = np.linalg.norm(world_pos[:, frames.ankles] - frames.targets, axis=-1).max(axis=1)
    return Pose(rot, trans, world_rot, world_pos, lowering, reach_error)


def pose_with_offset(*, parents, rotations, translations, offset, body, mover, targets, orientations, max_len,
                     hinges, base=None) -> Pose:
    """Apply a floor-plane pelvis offset and re-solve both legs.

    rotations (F, J, 4), translations (F, J, 3): the blend, local. offset: (F, 2)
    floor-plane shift of the mover, file units. targets: {side: (F, 3)} ankle
    positions; orientations: {side: (F, 4)} ankle world rotations; max_len:
    {side: float or (F,) per frame}; hinges: {side: (3,)} knee hinge axes in the hip frames
    (:func:`stepcli.body.ik.hinge_axis`). base: the blend's (world_rot,
    world_pos), when the caller has them already. The pelvis is first lowered
    where a leg would be longer than its max_len (or the frame's own thigh + shin).
    """
    return _pose(_frames(parents, rotations, translations, body, mover, targets, orientations, max_len, hinges,
                         base), offset)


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


def solve(*, parents, rotations, translations, body, mover, targets, orientations, com_targets, com_fn,
          hinges, tolerance: float, max_len: dict, com_rotations=None, base=None,
          max_iterations: int = MAX_ITERATIONS) -> Solution:
    """Move the pelvis on every frame so the projected COM meets ``com_targets``.

    rotations (F, J, 4), translations (F, J, 3): the blend, local. targets,
    orientations, hinges: as :func:`pose_with_offset`. com_targets: (F, 2)
    floor points, file units. com_fn(world_pos, world_rot) -> (F, 3) world COM;
    com_rotations: the joints whose world rotations com_fn reads, when known
    (:attr:`stepcli.body.com.SegmentModel.site_joints`; None: any). tolerance:
    the COM error (file units) every frame must end within to count as
    converged. max_len: {side: longest hip-ankle distance} (see
    :func:`max_leg_lengths`). base: the blend's (world_rot, world_pos), when the
    caller has them already. Each frame iterates until its step is below XTOL
    leg lengths (SECANT_XTOL with a secant's Jacobian), at most ``max_iterations`` times.
    """
    frames = _frames(parents, rotations, translations, body, mover, targets, orientations, max_len, hinges, base)
    # The evaluations skip the new hip and knee rotations when the COM does not read them.
    turned = com_rotations is None or bool(set(np.asarray(com_rotations).tolist())
                                           & set(frames.hips.tolist() + frames.knees.tolist()))
    count = len(com_targets)
    evaluations, subset = 0, (None, None)

    def residual(offset, rows=None):
        """Projected COM error (n, 2), file units, at ``offset`` (n, 2) of the frames ``rows``
        (None: all). A few frames left are evaluated alone (on arrays this small numpy's cost
        is per call, not per frame, so for many it would save nothing)."""
        nonlocal evaluations, subset
        evaluations += 1
        if rows is None:
            world_rot, world_pos = _world_at(frames, offset, turned)
            return body.ground(com_fn(world_pos, world_rot)) - com_targets
        if len(rows) > count // 4:
            whole = x.copy()
            whole[rows] = offset
            world_rot, world_pos = _world_at(frames, whole, turned)
            return (body.ground(com_fn(world_pos, world_rot)) - com_targets)[rows]
        if subset[0] is None or not np.array_equal(subset[0], rows):
            subset = (rows, _take(frames, rows))
        world_rot, world_pos = _world_at(subset[1], offset, turned)
        return body.ground(com_fn(world_pos, world_rot)) - com_targets[rows]

    scale = body.leg_length
    x = np.zeros((count, 2))
    r0 = residual(x)
    x = -r0
    r = residual(x)
    cost, cost0 = _squares(r), _squares(r0)
    # A frame whose blend is on target already (to XTOL) keeps it where the start step made
    # things no better (a straight leg's IK is rough at the 1e-7 level).
    keep = (cost >= cost0) & (cost0 <= (XTOL * scale) ** 2)
    x[keep], r[keep], cost[keep] = 0.0, r0[keep], cost0[keep]
    # The start step was Newton's with J = I; Broyden's update of I by that step is the first J.
    started = ~keep
    jac = np.broadcast_to(np.eye(2), (count, 2, 2)).copy()
    dx, dr = -r0[started], r[started] - r0[started]
    jac[started] += (dr - dx)[:, :, None] * dx[:, None, :] / np.maximum(_squares(dx), 1e-300)[:, None, None]
    stale = ~started  # the Jacobian is to be taken by differences at x
    measured = np.zeros(count, dtype=bool)  # it was, and no step has been taken since
    damping = np.zeros(count)
    last = np.zeros((count, 2))  # a final step too small to be worth an evaluation of its own
    active = np.ones(count, dtype=bool)
    iterations = np.zeros(count, dtype=int)
    for _ in range(max_iterations):
        rows = np.flatnonzero(active)
        if rows.size == 0:
            break
        iterations[rows] += 1
        fresh = rows[stale[rows]]
        if fresh.size:
            # Differences over about the step to come (|r|, as the COM moves about one-for-one
            # with the pelvis), down to FD_STEP: a secant across a kink near x (a leg reaching
            # its limit) still points at the solution, and near it the error shrinks with |r|.
            h = np.minimum(np.maximum(np.sqrt(cost[fresh]), FD_STEP * scale), 0.1 * scale)
            for k in range(2):
                probe = x[fresh].copy()
                probe[:, k] += h
                jac[fresh, :, k] = (residual(probe, fresh) - r[fresh]) / h[:, None]
            stale[fresh], measured[fresh] = False, True
        newton, step = _steps(jac[rows], r[rows], damping[rows])
        # Done: a Newton step below XTOL, or damping so heavy that steps no longer move (stalled).
        # (A secant's Jacobian is looser than a measured one: its last step must be smaller.)
        bound = np.where(measured[rows], XTOL * scale, SECANT_XTOL * scale)
        small = (_squares(newton) <= bound**2) | (damping[rows] > MAX_DAMPING)
        last[rows[small]] = newton[small]
        active[rows[small]] = False
        rows, step = rows[~small], step[~small]
        if rows.size == 0:
            continue
        damped = damping[rows] > 0.0
        trial = x[rows] + step
        r_trial = residual(trial, rows)
        c_trial = _squares(r_trial)
        better = c_trial < cost[rows]
        # A damped step (Newton's own having failed: a rough spot, a leg at its limit) that gains
        # less than half the error on a frame already well inside the tolerance: not worth more,
        # once the Jacobian is a measured one (a secant's is measured anew first).
        slow = better & damped & (c_trial > 0.25 * cost[rows]) & (c_trial <= (STALL_FRACTION * tolerance) ** 2)
        active[rows[slow & measured[rows]]] = False
        stale[rows[slow & ~measured[rows]]] = True
        won, lost = rows[better], rows[~better]
        # Broyden's update makes the Jacobian fit the step just taken (a secant), for free;
        # after a failed step it is taken anew by differences.
        dx, dr = step[better], r_trial[better] - r[won]
        miss = dr - np.einsum("fij,fj->fi", jac[won], dx)
        jac[won] += miss[:, :, None] * dx[:, None, :] / _squares(dx)[:, None, None]
        x[won], r[won], cost[won] = trial[better], r_trial[better], c_trial[better]
        measured[won] = False
        stale[lost] = True
        damping[won] = np.where(damping[won] > 1e-6, 0.25 * damping[won], 0.0)
        damping[lost] = np.maximum(4.0 * damping[lost], 1.0)
    # The last small steps are checked on the final pose: one that made a frame worse
    # by more than its own size (at a kink, say) is undone.
    final = x + last
    pose, res = _posed(frames, final, com_fn, com_targets)
    worse = np.sqrt(_squares(res)) > np.sqrt(cost) + XTOL * scale
    if worse.any():
        final[worse] = x[worse]
        pose, res = _posed(frames, final, com_fn, com_targets)
    evaluations += 1 + bool(worse.any())
    com_error = np.linalg.norm(res, axis=-1)
    missed = np.flatnonzero(com_error > tolerance)
    return Solution(
        rotations=pose.rotations, translations=pose.translations, world_rot=pose.world_rot,
        world_pos=pose.world_pos, offset=final, lowering=pose.lowering, reach_error=pose.reach_error,
        com_error=com_error, evaluations=evaluations, iterations=int(iterations.max(initial=0)),
        converged=missed.size == 0, unconverged=tuple(missed.tolist()), tolerance=tolerance,
        max_leg_length=max_len,
    )


def _posed(frames, offset, com_fn, com_targets):
    """(Pose at ``offset``, its projected COM error (F, 2))."""
    pose = _pose(frames, offset)
    return pose, frames.body.ground(com_fn(pose.world_pos, pose.world_rot)) - com_targets


def _squares(r):
    """Squared norms (n,) of residuals (n, 2)."""
    return np.einsum("fi,fi->f", r, r)


def _steps(jac, r, damping):
    """(Newton steps ``-J^-1 r``, the steps to try) (n, 2) for 2x2 Jacobians ``jac``
    (n, 2, 2), residuals ``r`` (n, 2) and ``damping`` (n,): where it is positive (or J is
    singular, a flat spot) the step to try is Levenberg-Marquardt's ``-(J'J + mu I)^-1 J' r``,
    mu the damping times the mean eigenvalue of J'J: shorter, and turned down the gradient."""
    newton, det = _solve2(jac, -r)
    size = np.einsum("fij,fij->f", jac, jac)
    singular = np.abs(det) <= 1e-12 * size
    damped = (damping > 0.0) | singular
    if not damped.any():
        return newton, newton
    j, g = jac[damped], -np.einsum("fki,fk->fi", jac[damped], r[damped])
    mu = np.maximum(damping[damped], 1e-6) * 0.5 * size[damped] + 1e-300
    step = newton.copy()
    step[damped] = _solve2(np.einsum("fki,fkj->fij", j, j) + mu[:, None, None] * np.eye(2), g)[0]
    newton[singular] = step[singular]
    return newton, step


# The adjugate of [[a, b], [c, d]] is [[d, -b], [-c, a]].
_ADJ_ROWS, _ADJ_COLS = np.array([[1, 0], [1, 0]]), np.array([[1, 1], [0, 0]])
_ADJ_SIGNS = np.array([[1.0, -1.0], [-1.0, 1.0]])


def _solve2(m, v):
    """(m^-1 v (n, 2), det m (n,)) for 2x2 matrices ``m`` (n, 2, 2) and vectors ``v`` (n, 2)."""
    det = m[:, 0, 0] * m[:, 1, 1] - m[:, 0, 1] * m[:, 1, 0]
    adjugate = m[:, _ADJ_ROWS, _ADJ_COLS] * _ADJ_SIGNS
    return np.einsum("fij,fj->fi", adjugate, v) / np.where(det == 0.0, 1e-300, det)[:, None], det
