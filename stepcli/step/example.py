"""Section 7: using a recorded step example in a transition.

The paper enriches each synthesised step with the nearest example from its
step database. The example gives:
- its timing t0..t3 (lift-off, landing), time-warped uniformly to the
  requested duration (or piecewise onto given lift-off and landing times);
- its joint motion, as the blend's reference (so the upper body moves as in
  the recording); the blend corrects it by its errors to A's and B's poses at
  the two ends, so the example's own placement and rest pose cancel out;
- with the fitted model, its stepping-foot progress and lift over time and
  its COM progress along the path, replacing the idealised bell and
  three-phase profiles (the paper model keeps its Gaussian and pendulum).
An example from another skeleton (or a mirrored one whose local axes are not
symmetric) lends its timing and profiles, and joint angles only for joints
whose local frames agree (:func:`matched_joints`).

Times are seconds; lengths in each clip's file units unless normalised by
its leg length.
"""

from dataclasses import dataclass, replace

import numpy as np

from ..body import com as com_model
from ..body import kinematics, quat
from ..body.sampling import sample

SAME_DIRECTION_COS = 0.996  # rest offsets within about 5 degrees count as the same bone


@dataclass(frozen=True)
class ExampleUse:
    """An example ready for the pipeline.

    motion: the example clip; body: its Body; timings: (t0, t1, t2, t3) seconds
    from its first frame; side: its stepping foot; info: what the report says
    about it (name, source, distance to the query ...).
    """

    motion: object
    body: object
    timings: tuple
    side: str
    info: dict


def warp(example: ExampleUse, duration: float, times: np.ndarray, timings=None) -> tuple:
    """(our timings t0..t3, example frame index (F,) for each of our ``times``).

    Without ``timings``, the example's t0..t3 scale uniformly onto [0, duration].
    With given (t0, t1, t2, t3), the warp is piecewise linear so the example's
    lift-off and landing fall on the given ones.
    """
    e0, e1, e2, e3 = example.timings
    scale = duration / (e3 - e0)
    ours = (0.0, (e1 - e0) * scale, (e2 - e0) * scale, duration) if timings is None else tuple(timings)
    index = np.interp(times, ours, (e0, e1, e2, e3)) / example.motion.frame_time
    return ours, index


def matched_joints(skeleton, example_skeleton, ours, theirs) -> dict:
    """{our joint: example joint} for joints whose local frames agree: the same
    name, and the joint's own and its children's local translations (ours (J, 3),
    the example's (J', 3): one pose each) pointing the same way, since a local
    rotation is only meaningful against the bones it turns. A left/right mirror
    of a skeleton whose sides are not symmetric in their local axes (Bandai's)
    keeps the names but not these directions.
    """
    def same_direction(a, b):
        na, nb = np.linalg.norm(a), np.linalg.norm(b)
        if na < 1e-9 or nb < 1e-9:
            return na < 1e-9 and nb < 1e-9
        return a @ b / (na * nb) > SAME_DIRECTION_COS

    out = {}
    for j, name in enumerate(skeleton.names):
        if name not in example_skeleton.names:
            continue
        k = example_skeleton.index(name)
        pairs = [(j, k)] + [(c, example_skeleton.index(skeleton.names[c]))
                            for c in skeleton.children(j) if skeleton.names[c] in example_skeleton.names]
        if len(pairs) == 1 + len(skeleton.children(j)) and all(
                same_direction(ours[p], theirs[q]) for p, q in pairs if skeleton.parents[p] >= 0):
            out[j] = k
    return out


def reference(example: ExampleUse, skeleton, end_rot, end_trans, index, start_rot=None) -> tuple:
    """The blend's reference motion on our skeleton: the example's local joint
    rotations where joints match, B's end pose elsewhere.

    The example is first turned about the up axis onto our heading: its root's
    twist about up on its last sample onto ``end_rot``'s root, and, given A's
    local rotations ``start_rot`` (J, 4), from its first sample onto A's root,
    easing from one turn to the other over the frames.

    Returns (rotations (F, J, 4), translations (F, J, 3), matched joint names).
    """
    rot_e, trans_e = sample(example.motion, index)
    frames = len(index)
    matched = matched_joints(skeleton, example.motion.skeleton, end_trans, example.motion.translations[0])
    # The example's world is not ours: turn it about the up axis so its root faces
    # as our end pose's root does. The blend's end corrections multiply on the
    # right, so the reference's own world-frame changes (the root's, and the
    # support ankle's world rotation rooted_blend follows) keep the example's
    # heading; unturned, an example facing 90 degrees away turns its pitch into roll.
    for j in np.flatnonzero(skeleton.parents < 0):
        k = matched.get(int(j))
        if k is None or example.motion.skeleton.parents[k] >= 0:
            continue
        yaw = _twist(quat.mul_inv(end_rot[j], rot_e[-1, k]), example.body.up)
        if start_rot is not None:
            first = _twist(quat.mul_inv(start_rot[j], rot_e[0, k]), example.body.up)
            u = np.linspace(0.0, 1.0, frames) if frames > 1 else np.ones(1)
            w = u * u * (3.0 - 2.0 * u)
            yaw = quat.slerp(np.broadcast_to(first, (frames, 4)), np.broadcast_to(yaw, (frames, 4)), w)
        rot_e[:, k] = quat.mul(yaw, rot_e[:, k])
        trans_e[:, k] = quat.rotate(yaw, trans_e[:, k])
    rot = np.array(np.broadcast_to(end_rot, (frames,) + end_rot.shape))
    trans = np.array(np.broadcast_to(end_trans, (frames,) + end_trans.shape))
    if matched:
        ours, theirs = list(matched), list(matched.values())
        rot[:, ours] = rot_e[:, theirs]
        trans[:, ours] = trans_e[:, theirs]
    return rot, trans, [skeleton.names[j] for j in matched]


def _twist(q, axis) -> np.ndarray:
    """The rotation about unit ``axis`` (3,) in unit quaternion ``q`` (4,) (x, y, z, w):
    its swing-twist decomposition's twist."""
    twist = np.concatenate([(q[:3] @ axis) * axis, q[3:]])
    norm = np.linalg.norm(twist)
    return quat.IDENTITY.copy() if norm < 1e-12 else twist / norm


def foot_profile(example: ExampleUse, index) -> tuple:
    """The example's stepping-ankle progress along its chord (0..1, monotone) and
    its lift above the chord in leg lengths, at example frame ``index`` (F,)."""
    body = example.body
    _, pos = kinematics.motion_forward(example.motion)
    ankle = pos[:, body.legs[example.side].ankle]
    chord = ankle[-1] - ankle[0]
    length = max(np.linalg.norm(chord), 1e-9)
    along = np.clip((ankle - ankle[0]) @ chord / length**2, 0.0, 1.0)
    along = np.maximum.accumulate(along)
    along = (along - along[0]) / max(along[-1] - along[0], 1e-12)
    off_line = ankle - (ankle[0] + along[:, None] * chord)
    lift = np.maximum(off_line[:, body.up_axis], 0.0) / body.leg_length
    frames = np.arange(len(ankle))
    return np.interp(index, frames, along), np.interp(index, frames, lift)


def com_progress(example: ExampleUse, index) -> np.ndarray:
    """Fraction (0..1, monotone) of the example's projected-COM path length covered at frame ``index``."""
    body = example.body
    ground = body.ground(com_model.positions(example.motion, body))
    steps = np.linalg.norm(np.diff(ground, axis=0), axis=-1)
    cum = np.concatenate([[0.0], np.cumsum(steps)])
    cum = cum / max(cum[-1], 1e-12)
    return np.interp(index, np.arange(len(cum)), cum)


def follow_foot(plan, example: ExampleUse, index, start, target, up_axis, leg_length, times):
    """The foot plan (a :class:`~stepcli.step.foot.FootPlan`) with the example's
    progress and lift in place of the bell and bump."""
    progress, lift = foot_profile(example, index)
    position = start + progress[:, None] * (target - start)
    position[:, up_axis] += lift * leg_length
    speed = np.gradient(progress * np.linalg.norm(target - start), times)
    return replace(plan, position=position, speed=speed, progress=progress, source="example")


def follow_com(plan, example: ExampleUse, index, times):
    """The COM plan with the example's progress along the model's own path (the
    Bezier's, or the pendulum's) in place of the model's speed along it."""
    fraction = com_progress(example, index)
    steps = np.linalg.norm(np.diff(plan.position, axis=0), axis=-1)
    along = np.concatenate([[0.0], np.cumsum(steps)])
    distance = fraction * along[-1]
    position = np.stack([np.interp(distance, along, plan.position[:, k]) for k in range(2)], axis=-1)
    return replace(plan, position=position, speed=np.gradient(distance, times), source="example")
