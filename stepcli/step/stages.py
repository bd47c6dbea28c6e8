"""What the stages of one step share (section 3): the request, one frame's pose, stage 2's
goal, and the helpers on poses every stage uses.

Everything is in A's world frame and A's file units; times in seconds from the
transition's first frame; rotations unit quaternions (x, y, z, w).
"""

from dataclasses import dataclass

import numpy as np

from ..body import kinematics, quat
from ..body.motion import Motion
from ..body.skeleton import foot_heading
from ..errors import UsageError
from . import params
from . import example as example_step

@dataclass(frozen=True)
class Request:
    """What the user asked for (see ``stepcli transition --help``).

    from_frame / to_frame: A's frame I and B's frame J (None: A's last, B's first).
    target: (2,) floor point for the stepping ankle in A's world, file units, or None.
    duration: seconds or None. stepping_foot: "left", "right" or "auto".
    method: "step" or "blend". model: a params.Model.
    timings: optional (t1, t2) lift-off and landing seconds (else from the
    example, else estimated).
    example: an :class:`~stepcli.step.example.ExampleUse` to use, or None.
    database: a :class:`~stepcli.step.database.Database` to choose the example
    from (nearest relative target), when ``example`` is None.
    pivot: B is already turned as wanted in A's world: place it by translation
    only, so the support foot pivots from A's heading to B's during the step
    (the paper's Figure 4) instead of B being turned onto A's support foot.
    peel_inside: the stepping foot stands flat at A's frame I, its heel not yet peeling (an
    inner step of a flowing sequence, whose stepping foot was the last step's pinned support
    foot): its heel-off starts within the transition, however soon the foot lifts off.
    """

    from_frame: int | None = None
    to_frame: int | None = None
    target: tuple | None = None
    duration: float | None = None
    stepping_foot: str = "auto"
    method: str = "step"
    model: params.Model = params.PAPER
    timings: tuple | None = None
    example: example_step.ExampleUse | None = None
    database: object = None
    pivot: bool = False
    peel_inside: bool = False


@dataclass(frozen=True)
class Pose:
    """One frame: local rotations (J, 4) and translations (J, 3), world rotations and positions."""

    rot: np.ndarray
    trans: np.ndarray
    world_rot: np.ndarray
    world_pos: np.ndarray

def pose_of(parents, rot, trans) -> Pose:
    """The :class:`Pose` of local rotations (J, 4) and translations (J, 3)."""
    return Pose(rot, trans, *kinematics.forward(parents, rot, trans))


def frame_pose(motion: Motion, frame: int) -> Pose:
    """The :class:`Pose` of one frame of a motion."""
    return pose_of(motion.skeleton.parents, motion.rotations[frame], motion.translations[frame])


def toe_point(skeleton, leg, translations):
    """The toe point in the ankle's frame, (3,) file units: the toe joint's offset,
    else the ankle's End Site, else None."""
    if leg.toe is not None:
        return np.asarray(translations[leg.toe], float)
    site = skeleton.end_sites[leg.ankle]
    return None if site is None else np.asarray(site, float)

def place(motion: Motion, body, yaw: float, pivot, destination) -> Motion:
    """Rigidly move a whole motion: rotate by ``yaw`` (radians) about the up axis
    through world point ``pivot`` (3,), then translate ``pivot`` onto ``destination`` (3,)."""
    # Floor axes (a, b) with up = a x b or b x a: pick the sign so the yaw turns a towards b.
    a, b = body.ground_axes
    sign = 1.0 if (b - a) % 3 == 1 and (body.up_axis - b) % 3 == 1 else -1.0
    q = quat.yaw_rotation(sign * yaw, body.up)
    root = np.flatnonzero(motion.skeleton.parents < 0)
    rot = motion.rotations.copy()
    trans = motion.translations.copy()
    rot[:, root] = quat.mul(q, rot[:, root])
    trans[:, root] = quat.rotate(q, trans[:, root] - pivot) + destination
    return motion.edited(rotations=rot, translations=trans)


def mover_of(skeleton, body) -> int:
    """The joint whose world transform the solve and blend set: the pelvis when it
    animates its own translation and rotation (Bandai's Hips under joint_Root), else the root."""
    p = body.pelvis
    if skeleton.has_position(p) and skeleton.rotation_order(p):
        return p
    return int(np.flatnonzero(skeleton.parents < 0)[0])


def check_frame(motion, frame, default, name, label) -> int:
    """``frame`` (None: ``default``; negative counts from the end) as an index into
    ``motion``; UsageError naming the option ``name`` of clip ``label`` when out of range."""
    frame = default if frame is None else frame
    if not -motion.num_frames <= frame < motion.num_frames:
        raise UsageError(f"{label}: {name} {frame} is out of range (the clip has {motion.num_frames} frames)")
    return frame % motion.num_frames

def other(side: str) -> str:
    return "left" if side == "right" else "right"


def foot_point(leg, offset):
    """``fn(world_rot, world_pos) -> (..., 3)``: the point ``offset`` (3,) in ``leg``'s ankle frame, in the
    world, for poses (..., J, 4) and (..., J, 3)."""
    return lambda wr, wp: wp[..., leg.ankle, :] + quat.rotate(wr[..., leg.ankle, :], offset)


def root_heading(body, skeleton, world_rot, world_pos) -> np.ndarray:
    """Floor-plane facing of the body: perpendicular to the right-to-left hip line,
    on the side the feet point to."""
    left, right = body.legs["left"], body.legs["right"]
    across = body.ground(world_pos[left.hip] - world_pos[right.hip])
    face = np.array([-across[1], across[0]])
    face /= max(np.linalg.norm(face), 1e-12)
    toes = sum(foot_heading(body, world_rot, world_pos, side, skeleton) for side in body.legs)
    return -face if np.dot(face, toes) < 0 else face


def forward_cosine(body, skeleton, side: str, world_rot, world_pos, target) -> float:
    """How much a step goes forward: the cosine of the floor chord from the ``side`` ankle of
    the pose (world_rot (J, 4), world_pos (J, 3)) to ``target`` (3,) with that foot's heading
    (the body's facing for a foot with neither a toe joint nor an End Site); 1 straight ahead."""
    leg = body.legs[side]
    has_tip = leg.toe is not None or skeleton.end_sites[leg.ankle] is not None
    heading = (foot_heading(body, world_rot, world_pos, side, skeleton) if has_tip
               else root_heading(body, skeleton, world_rot, world_pos))
    chord = body.ground(np.asarray(target, float) - world_pos[leg.ankle])
    return float(chord @ heading) / max(float(np.linalg.norm(chord)), 1e-12)


@dataclass(frozen=True)
class Goal:
    """Stage 2: the stepping ankle's ``target`` (3,) and ``start`` (3,), the step's floor
    ``distance`` (file units), the ``example`` used (or None), B's ``end`` pose adjusted
    by IK to land on the target (pelvis ``shift`` (2,) in the floor and ``lowering``),
    the knee ``hinges`` and each leg's longest allowed reach ``max_len``."""

    target: np.ndarray
    start: np.ndarray
    distance: float
    example: object
    end: Pose
    shift: np.ndarray
    lowering: float
    hinges: dict
    max_len: dict
