"""Section 3: the pipeline for one step, from two standing poses to a transition.

Five stages, each returning a small frozen record the next ones and the report read:

1. :func:`place_b` — which foot steps, and B placed on A's support foot (the
   point the foot pivots on, and its heading);
2. :func:`plan_goal` — the stepping foot's target, the database example if
   any, and B's end pose adjusted by IK to land on the target (the paper's
   preprocessing steps 1-4);
3. :func:`plan_timing` — the duration, lift-off and landing;
4. :func:`plan_paths` — the stepping foot's path and speed (section 4), the
   projected COM's (section 5), the support foot's pivot;
5. :func:`synthesise` — the starting blend rooted at the support foot and the
   per-frame solve (section 6).

``method="blend"`` gives the naive transition the paper argues against, for
comparison. Everything is in A's world frame and A's file units; times in
seconds from the transition's first frame. The pipeline reads only A's frames
up to I and B's from J (a transition never sees what lies between), and does
no file I/O: motions in, a motion and a :class:`Result` out.
"""

import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..body import com as com_model
from ..body import contacts, ik, kinematics, quat
from ..body.motion import Motion
from ..body.skeleton import find_body, foot_heading, joint_map_of
from ..errors import StepcliError, UsageError
from . import blend, com_path, database, foot, params, seam, solve
from . import example as example_step

DEFAULT_DURATION = 0.8  # seconds, when neither the user nor an example gives one
REACH_LEGS = 1.3  # longest single step, support ankle to target, in leg lengths
COM_TOLERANCE_M = 0.005  # the solver's promise on the projected COM, metres
REACH_MISS_M = 0.001  # a stepping foot landing farther than this from its target is an error
PATH_MISS_M = 0.01  # ... and a foot farther than this from its path on any frame (held-out steps: under 3 mm)
AMBIGUOUS_LEGS = 0.05  # foot choice: end-pose adjustments closer than this (leg lengths) do not decide
WEIGHT_LEAD_S = 0.2  # foot choice without a target: where A's COM will be this soon, at its velocity
WEIGHT_AMBIGUOUS_LEGS = 0.02  # ... and a weight shift smaller than this (leg lengths) does not decide
CONTACT_WINDOW_S = 1.0  # A's last and B's first second tell where each one's floor is
PIVOT_SEAM_S = 0.1  # a pivot candidate's speed at the seams counts as the distance it covers in this long
ROLL_LEGS = 0.003  # a support-foot point coming down this much (leg lengths) while the other rises: the foot rolls
ROLL_SAMPLES = 129  # orientations sampled to predict where the rolling foot's second point lands
SAME_WORLD_DEG = 45.0  # a placement's size: floor displacement in leg lengths plus its turn in these degrees ...
SAME_WORLD_SIZE = 0.5  # ... at most this, and at most half the other's, says A and B share a world
HINGE_WINDOW_S = 2.0  # seconds of A before I and of B after J searched for a bent knee
HANDOVER_S = 0.2  # seconds after A and before B over which the foot and COM plans take over from the blend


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


def _yaw_between(u, v) -> float:
    """Signed angle (radians) turning floor vector u onto v, about the up axis."""
    return float(np.arctan2(u[0] * v[1] - u[1] * v[0], u[0] * v[0] + u[1] * v[1]))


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


# ---- stage 1: which foot steps, and where B goes ---------------------------------------

@dataclass(frozen=True)
class Candidate:
    """One way to read the step: ``stepping`` foot, B placed on the other foot by
    ``yaw`` (radians) and the translation of ``pivot`` (3,) onto ``destination`` (3,).

    adjustment: floor distance (file units) B's placed stepping ankle must still
    move to reach the target (None without a target); weight_shift: how far
    (leg lengths) A's COM is, or is heading within WEIGHT_LEAD_S, from the
    middle of the feet toward this candidate's support foot.
    """

    stepping: str
    yaw: float
    pivot: np.ndarray
    destination: np.ndarray
    adjustment: float | None
    weight_shift: float

    def size(self, leg_length: float) -> float:
        """How far the placement moves B: its floor displacement in leg lengths plus its turn in SAME_WORLD_DEG."""
        return self.displacement / leg_length + abs(np.degrees(self.yaw)) / SAME_WORLD_DEG

    @property
    def displacement(self) -> float:
        """How far the placement moves B in the floor plane (file units; the destination
        keeps the pivot's height)."""
        return float(np.linalg.norm(np.asarray(self.destination, float) - np.asarray(self.pivot, float)))


@dataclass(frozen=True)
class Placement:
    """Stage 1: the stepping and support feet, why (``choice``; ``ambiguous`` when the
    figures hardly decide), both ``candidates``, the support foot's ``contact``
    point B is placed by ("ball" or "ankle", or a roll from one to the other, see
    :func:`support_contact`), B moved into A's world (``b``), and the ``seams``: A's
    velocity at its frame I and placed B's at its frame J (:func:`stepcli.step.seam.velocity`)."""

    stepping: str
    support: str
    choice: str
    ambiguous: bool
    candidates: tuple
    contact: str
    yaw: float
    pivot: np.ndarray
    destination: np.ndarray
    b: Motion
    seams: tuple


def _weight_shift(body, start: Pose, com_now, com_velocity, stepping: str) -> float:
    """Leg lengths A's COM is (or will be within WEIGHT_LEAD_S) past the middle of the feet toward the support foot."""
    s, o = body.legs[stepping].ankle, body.legs[other(stepping)].ankle
    toward = body.ground(start.world_pos[o] - start.world_pos[s])
    toward = toward / max(np.linalg.norm(toward), 1e-12)
    mid = body.ground(0.5 * (start.world_pos[o] + start.world_pos[s]))
    ahead = body.ground(com_now) - mid + WEIGHT_LEAD_S * body.ground(com_velocity)
    return float(ahead @ toward) / body.leg_length


ROLLS = {"ball_to_ankle": ("ball", "ankle"), "ankle_to_ball": ("ankle", "ball")}


def contact_points(contact: str) -> tuple:
    """The support foot's points it turns about at A's end and at B's start: ("ball", "ankle")
    for a foot rolling from its ball onto its heel, (contact, contact) for one that does not roll."""
    return ROLLS.get(contact, (contact, contact))


def contact_offset(skeleton, leg, translations, point: str) -> np.ndarray:
    """(3,) a support-foot point in the ankle's frame, file units: zeros for the ankle, the toe point for the ball."""
    return np.zeros(3) if point == "ankle" else toe_point(skeleton, leg, translations)


def support_contact(a, frame_i, b, frame_j, body, support: str, model, floors, a_velocity) -> str:
    """The support foot's point it pivots on: "ankle" for the paper (and feet without
    a toe point). For the fitted model, a foot rolling between heel and ball (one
    coming down by ROLL_LEGS from A's frame I to B's frame J while the other rises as
    much, each above its clip's floor) turns about the point on the floor at I until
    the other comes down ("ball_to_ankle", "ankle_to_ball"). Otherwise, of the heel
    ("ankle") and the ball ("ball"), the one that stays put best: its height above
    its clip's floor changing least from I to J and moving least at the two seams
    (counted over PIVOT_SEAM_S); a tie goes to the heel. So a heel that rises or comes
    down, or a foot rolling onto its toes, turns about the ball, and a foot as flat in
    both stays on its heel as the paper's does. No margin favours the heel: a heel
    coming down a few millimetres while the ankle is pinned swings the toe, which sits
    well below and ahead of the ankle, along the floor.

    ``floors``: the heights (file units along up) of A's and B's floors, as B's placement
    sets them; ``a_velocity``: A's :func:`stepcli.step.seam.velocity` at I."""
    leg = body.legs[support]
    tip = toe_point(a.skeleton, leg, a.translations[frame_i])
    if model.pivot != "contact" or tip is None:
        return "ankle"
    points = {"ankle": foot_point(leg, np.zeros(3)), "ball": foot_point(leg, tip)}
    seams = (a_velocity, seam.velocity(b, frame_j, "after"))
    poses = (frame_pose(a, frame_i), frame_pose(b, frame_j))
    score, change = {}, {}
    for name, fn in points.items():
        heights = [fn(p.world_rot, p.world_pos)[body.up_axis] - floor for p, floor in zip(poses, floors)]
        moving = sum(float(np.linalg.norm(v.of(fn))) for v in seams)
        change[name] = (heights[1] - heights[0]) / body.leg_length
        score[name] = abs(heights[1] - heights[0]) + PIVOT_SEAM_S * moving
    for contact, (first, last) in ROLLS.items():
        if change[first] > ROLL_LEGS and change[last] < -ROLL_LEGS:
            return contact
    return "ball" if score["ball"] < score["ankle"] else "ankle"


def floor_of(motion, frame: int, body, side: str) -> float:
    """The floor's height under the feet (file units along up): the grounded height of the toes
    (:func:`stepcli.body.contacts.floor_heights`) over CONTACT_WINDOW_S of the clip before or after ``frame``."""
    span = int(round(CONTACT_WINDOW_S / motion.frame_time))
    window = slice(max(frame - span, 0), frame + 1) if side == "before" else slice(frame, frame + span + 1)
    return float(contacts.floor_heights(contacts.foot_points(motion.frames(window), body), body)[1])


def _candidate(a, b, body, request, frame_j, start: Pose, b_first: Pose, stepping, target, com_state):
    support = other(stepping)
    s_leg, f_leg = body.legs[support], body.legs[stepping]
    skeleton = a.skeleton
    yaw = 0.0 if request.pivot else _yaw_between(foot_heading(body, b_first.world_rot, b_first.world_pos, support,
                                                             skeleton),
                                                 foot_heading(body, start.world_rot, start.world_pos, support,
                                                              skeleton))
    pivot, dest = b_first.world_pos[s_leg.ankle], start.world_pos[s_leg.ankle].copy()
    dest[body.up_axis] = pivot[body.up_axis]
    adjustment = None
    if target is not None:
        moved = place(b.frames(slice(frame_j, frame_j + 1)), body, yaw, pivot, dest)
        landing = frame_pose(moved, 0).world_pos[f_leg.ankle]
        adjustment = float(np.linalg.norm(body.ground(landing) - np.asarray(target, float)))
    return Candidate(stepping, yaw, pivot, dest, adjustment, _weight_shift(body, start, *com_state, stepping))


def shares_world(candidates, stepping: str, leg_length: float) -> bool:
    """Whether placing B with ``stepping`` as the stepping foot leaves B almost where it is
    (SAME_WORLD_SIZE), and half as far as the other placement: A and B share a world, as
    two cuts of one take do, and so a floor."""
    by = {c.stepping: c for c in candidates}
    size = by[stepping].size(leg_length)
    return size <= SAME_WORLD_SIZE and size <= 0.5 * by[other(stepping)].size(leg_length)


def choose_foot(candidates, request, body) -> tuple:
    """(stepping side, how it was chosen, ambiguous?) from the two :class:`Candidate` s.

    With a target, the foot whose placement of B needs the smaller end-pose
    adjustment to land on it; else, when one placement leaves B almost where it
    is (A and B share a world, as two cuts of one take do), that one; else the
    foot A's weight is leaving (its COM toward, or heading to, the other foot).
    """
    if request.stepping_foot in ("left", "right"):
        return request.stepping_foot, "given", False
    by = {c.stepping: c for c in candidates}
    L, unit = body.leg_length, body.unit
    notes = []
    if request.target is not None:
        side = min(by, key=lambda s: (by[s].adjustment, s))
        notes.append(f"with the left foot stepping, B placed on the right foot puts the left ankle "
                     f"{by['left'].adjustment:.4g} {unit} units from the target; with the right foot, "
                     f"{by['right'].adjustment:.4g}")
        if abs(by["left"].adjustment - by["right"].adjustment) >= AMBIGUOUS_LEGS * L:
            return side, "auto: " + notes[0], False
    size = {s: c.size(L) for s, c in by.items()}
    small = min(size, key=lambda s: (size[s], s))
    if shares_world(candidates, small, L):
        c = by[small]
        notes.append(f"B placed on the {other(small)} foot moves only {c.displacement:.4g} {unit} units and "
                     f"turns {abs(np.degrees(c.yaw)):.3g} degrees (A and B share a world), on the "
                     f"{small} foot {by[other(small)].displacement:.4g} and {abs(np.degrees(by[other(small)].yaw)):.3g}")
        return small, "auto: " + "; ".join(notes), False
    shifts = {s: by[s].weight_shift for s in by}
    side = max(shifts, key=lambda s: (shifts[s], s))
    ambiguous = shifts[side] < WEIGHT_AMBIGUOUS_LEGS
    notes.append(f"A's weight is {shifts[side]:.3g} leg lengths toward the {other(side)} foot"
                 + (", too little to decide: the choice is ambiguous" if ambiguous else ""))
    return side, "auto: " + "; ".join(notes), ambiguous


def place_b(a, b, body, request, frame_i, frame_j, start: Pose, model) -> Placement:
    """Stage 1: choose the stepping foot from both ways of placing B, and place B.

    The step method puts B's support foot onto A's (the point it pivots on, and its
    heading unless ``request.pivot``); the blend aligns B's root with A's, as a
    naive global transition would.
    """
    b_first = frame_pose(b, frame_j)
    cmodel = com_model.segment_model(a.skeleton, body)
    com_fn = lambda wr, wp: com_model.from_world(cmodel, wp, wr)  # noqa: E731
    a_vel = seam.velocity(a, frame_i, "before")
    com_state = (com_fn(start.world_rot, start.world_pos), a_vel.of(com_fn))
    target = None if request.target is None else np.asarray(request.target, float)
    candidates = tuple(_candidate(a, b, body, request, frame_j, start, b_first, side, target, com_state)
                       for side in ("left", "right"))
    stepping, choice, ambiguous = choose_foot(candidates, request, body)
    support = other(stepping)
    chosen = next(c for c in candidates if c.stepping == stepping)
    if request.method == "blend":
        mover = mover_of(a.skeleton, body)
        yaw = _yaw_between(root_heading(body, a.skeleton, b_first.world_rot, b_first.world_pos),
                           root_heading(body, a.skeleton, start.world_rot, start.world_pos))
        pivot, dest = b_first.world_pos[mover].copy(), start.world_pos[mover].copy()
        dest[body.up_axis] = pivot[body.up_axis]
        placed = place(b, body, yaw, pivot, dest)
        return Placement(stepping, support, choice, ambiguous, candidates, "ankle", yaw, pivot, dest, placed,
                         (a_vel, seam.velocity(placed, frame_j, "after")))
    if request.method != "step":
        raise UsageError(f"--method must be 'step' or 'blend', not '{request.method}'")
    # Clips that share a world stand on one floor (the two estimates of it differ only by
    # which frames each saw); others may stand on floors at other heights.
    floors = (0.0, 0.0)
    if model.pivot == "contact" and not shares_world(candidates, stepping, body.leg_length):
        floors = (floor_of(a, frame_i, body, "before"), floor_of(b, frame_j, body, "after"))
    # A B already turned about the support ankle (a planned sequence's) turns about it here too.
    contact = "ankle" if request.pivot else support_contact(a, frame_i, b, frame_j, body, support, model, floors,
                                                            a_vel)
    yaw, pivot, dest = chosen.yaw, chosen.pivot, chosen.destination
    if model.pivot == "contact":
        # The same turn, then the floor-plane translation that puts B's pivot point on A's
        # (a rolling foot's second point where it comes down), and the vertical one that puts
        # B's floor on A's.
        leg = body.legs[support]
        turned = frame_pose(place(b.frames(slice(frame_j, frame_j + 1)), body, yaw, pivot, pivot), 0)
        first, last = (contact_offset(a.skeleton, leg, b_first.trans, point) for point in contact_points(contact))
        point_b = turned.world_pos[leg.ankle] + quat.rotate(turned.world_rot[leg.ankle], last)
        lift = floors[0] - floors[1]
        point_a = start.world_pos[leg.ankle] + quat.rotate(start.world_rot[leg.ankle], first)
        if contact in ROLLS:
            point_a = roll_landing(start.world_rot[leg.ankle], turned.world_rot[leg.ankle], point_a,
                                   last - first, point_b[body.up_axis] + lift, body.up_axis)
        dest = pivot + body.from_ground(body.ground(point_a - point_b), 0.0)
        dest[body.up_axis] += lift
    # The paper's placement: floor-plane translation only, the support foot keeps each
    # clip's own height and rises or sinks between them (a heel lift is not a slide).
    placed = place(b, body, yaw, pivot, dest)
    return Placement(stepping, support, choice, ambiguous, candidates, contact, yaw, pivot, dest, placed,
                     (a_vel, seam.velocity(placed, frame_j, "after")))


def roll_landing(start_rot, end_rot, first_point, lever, height: float, up: int) -> np.ndarray:
    """(3,) where a rolling support foot's second point comes down: the foot turning from
    ``start_rot`` to ``end_rot`` (its ankle's world rotations, (4,)) about its first point,
    held at ``first_point`` (3,), until the second, ``lever`` (3,) from the first in the
    ankle's frame, reaches ``height`` (file units along axis ``up``), its height in B. The
    turn is the support foot's blend with B's pose held (:func:`stepcli.step.blend.error_rotations`),
    sampled at ROLL_SAMPLES weights; a foot that never comes down lands at the end."""
    w = np.linspace(0.0, 1.0, ROLL_SAMPLES)
    turn = blend.error_rotations(np.broadcast_to(end_rot, (ROLL_SAMPLES, 4)), start_rot, end_rot, w)
    second = first_point + quat.rotate(turn, np.broadcast_to(lever, (ROLL_SAMPLES, 3)))
    return blend.first_crossing(second, height, up)


def support_points(a, body, placement: Placement) -> tuple:
    """``fn(world_rot, world_pos) -> (3,)`` for the support foot's point it turns about at
    A's end and at B's start (the same point unless the foot rolls)."""
    leg = body.legs[placement.support]
    return tuple(foot_point(leg, contact_offset(a.skeleton, leg, a.translations[-1], point))
                 for point in contact_points(placement.contact))


def foot_point(leg, offset):
    """``fn(world_rot, world_pos) -> (3,)``: the point ``offset`` (3,) in ``leg``'s ankle frame, in the world."""
    return lambda wr, wp: wp[leg.ankle] + quat.rotate(wr[leg.ankle], offset)


def relative_velocity(velocity, point_fn, support_fn) -> np.ndarray:
    """A point's velocity at a seam relative to the support foot's pivot (units/s): the
    transition pins that point, so a capture's own support-foot slide is left out."""
    return velocity.of(point_fn) - velocity.of(support_fn)


# ---- stage 2: the target, the example and B's end pose ----------------------------------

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


def select_example(db, body, skeleton, start: Pose, support, stepping, target, duration=None):
    """The database example that best fits the requested step, ready for the pipeline
    (section 7: by the target relative to the support foot, in leg lengths, and here also
    by the stance A is in, the example's own extra motion and the duration asked for)."""
    query = database.relative_target(body, start.world_rot, start.world_pos, support, target, skeleton)
    begin = database.relative_target(body, start.world_rot, start.world_pos, support,
                                     start.world_pos[body.legs[stepping].ankle], skeleton)
    chosen, distance, score = database.select(db, stepping, query, relative_start=begin, duration=duration,
                                              signature=skeleton.signature())
    motion = database.example_motion(db, chosen)
    info = {"name": chosen.name, "source": chosen.source, "source_frames": chosen.source_frames,
            "mirrored": chosen.mirrored, "relative_target": chosen.relative_target,
            "query": query, "distance_leg_lengths": distance, "score": score, "activity_leg_lengths": chosen.activity,
            "same_skeleton": chosen.signature == skeleton.signature()}
    # An example of A's own skeleton has A's parts (a short cut, a foot high in the air,
    # may hide them from the search); another skeleton's are found with the database's map.
    joint_map = (joint_map_of(skeleton, body) if motion.skeleton.names == skeleton.names
                 else dict(chosen.parts) if chosen.parts else db.joint_map)
    example_body = find_body(motion, joint_map, units=chosen.metres_per_unit)
    return example_step.ExampleUse(motion, example_body, tuple(chosen.timings), chosen.side, info)


def plan_goal(a, b, body, request, frame_i, frame_j, start: Pose, placement: Placement) -> Goal:
    """Stage 2: the target (the ``--foot`` point at B's ankle height, or where B puts the
    foot), a reach check, the example, and B's end pose adjusted for the target."""
    parents = a.skeleton.parents
    s_leg, f_leg = body.legs[placement.support], body.legs[placement.stepping]
    b_pose = frame_pose(placement.b, frame_j)
    if request.target is None:
        target = b_pose.world_pos[f_leg.ankle].copy()
    else:
        target = body.from_ground(np.asarray(request.target, float), b_pose.world_pos[f_leg.ankle, body.up_axis])
    reach = float(np.linalg.norm(body.ground(target - start.world_pos[s_leg.ankle])))
    if request.method == "step" and reach > REACH_LEGS * body.leg_length:
        raise StepcliError(
            f"the target is {reach:.4g} {body.unit} units from the {placement.support} (support) ankle; "
            f"one step reaches at most {REACH_LEGS * body.leg_length:.4g} ({REACH_LEGS} leg lengths)"
        )
    example = request.example if request.method == "step" else None
    if example is None and request.database is not None and request.method == "step":
        example = select_example(request.database, body, a.skeleton, start, placement.support,
                                 placement.stepping, target, request.duration)
    mover = mover_of(a.skeleton, body)
    forward = body.from_ground(root_heading(body, a.skeleton, start.world_rot, start.world_pos), 0.0)
    hinges = knee_hinges(a, b, frame_i, frame_j, body, forward)
    max_len = solve.max_leg_lengths(parents, [(start.rot, start.trans), (b_pose.rot, b_pose.trans)], body)
    # The pelvis shifts half the foot's floor displacement (keeping the body between
    # the feet), then both legs are re-solved by IK and the pelvis lowered if a leg overstretches.
    shift = 0.5 * body.ground(target - b_pose.world_pos[f_leg.ankle])
    out = solve.pose_with_offset(
        parents=parents, rotations=b_pose.rot[None], translations=b_pose.trans[None], offset=shift[None],
        body=body, mover=mover,
        targets={placement.support: b_pose.world_pos[s_leg.ankle][None], placement.stepping: target[None]},
        orientations={placement.support: b_pose.world_rot[s_leg.ankle][None],
                      placement.stepping: b_pose.world_rot[f_leg.ankle][None]},
        max_len=max_len, hinges=hinges,
    )
    end = pose_of(parents, out.rotations[0], out.translations[0])
    start_foot = start.world_pos[f_leg.ankle]
    return Goal(target, start_foot, float(np.linalg.norm(body.ground(target - start_foot))), example, end,
                shift, float(out.lowering[0]), hinges, max_len)


# ---- stage 3: timing --------------------------------------------------------------------

@dataclass(frozen=True)
class Timing:
    """Stage 3: the ``duration`` (s, a whole number of frames), frame ``times`` (F,),
    ``timings`` t0..t3 (push-off start, lift-off, landing, settle end; seconds), how they
    were obtained (``source``), the example frame each of our frames shows
    (``example_index`` (F,) or None), and the stepping ankle's speeds along the step,
    upwards and across it at the two seams (``foot_speeds``, ``foot_rises``, ``foot_drifts``,
    units/s: A's at its last frame, B's at its first)."""

    duration: float
    times: np.ndarray
    timings: tuple
    source: str
    example_index: np.ndarray | None
    foot_speeds: tuple
    foot_rises: tuple
    foot_drifts: tuple


def estimate_timings(model, duration: float, distance: float, leg_length: float, foot_speeds=(0.0, 0.0)) -> tuple:
    """(t0, t1, t2, t3) without an example.

    With fitted timing coefficients, the stance before lift-off and after landing
    come from how fast the stepping foot already moves at A's last frame and B's
    first (``foot_speeds``, leg lengths/s: a foot already unloading lifts off soon,
    one still settling has just landed), the duration and the step length; the
    swing takes the rest, at least a fifth of the transition. Without them (the
    paper), the swing lasts s0 + s1 * step length and the rest is split by the
    push-off share.
    """
    if model.timing_before and model.timing_after:
        stance = []
        for coef, speed in zip((model.timing_before, model.timing_after), foot_speeds):
            x = np.array([1.0, np.log(max(speed, 0.0) + params.TIMING_SPEED_FLOOR), duration,
                          model.within_fit(distance / leg_length)])
            stance.append(max(float(np.dot(coef, x)), 0.0))
        most = 0.8 * duration
        if sum(stance) > most:
            stance = [v * most / sum(stance) for v in stance]
        return (0.0, stance[0], duration - stance[1], duration)
    swing = model.swing_time[0] + model.swing_time[1] * distance / leg_length
    swing = float(np.clip(swing, 0.2 * duration, 0.7 * duration))
    t1 = model.push_share * (duration - swing)
    return (0.0, t1, t1 + swing, duration)


def plan_timing(a, body, request, model, placement: Placement, goal: Goal) -> Timing:
    """Stage 3: the duration (given, the example's, else DEFAULT_DURATION) and the timings
    (given, the example's time-warped, else :func:`estimate_timings` from the step length
    and how much the stepping foot already moves at the two seams)."""
    example = goal.example
    if request.duration is not None:
        duration = float(request.duration)
    elif example is not None:
        duration = float(example.timings[3] - example.timings[0])
    else:
        duration = DEFAULT_DURATION
    if not duration > 0.0:
        raise UsageError(f"--duration must be positive, not {request.duration}")
    frames = int(round(duration / a.frame_time)) + 1
    if frames < 2:
        raise UsageError(f"--duration {duration} s is shorter than one frame ({a.frame_time:.4g} s)")
    duration = (frames - 1) * a.frame_time
    times = np.arange(frames) * a.frame_time

    ankle = body.legs[placement.stepping].ankle
    chord = body.ground(goal.target - goal.start)
    along = chord / max(np.linalg.norm(chord), 1e-12)
    velocities = [relative_velocity(v, lambda wr, wp: wp[ankle], point)
                  for v, point in zip(placement.seams, support_points(a, body, placement))]
    foot_speeds = tuple(float(max(body.ground(v) @ along, 0.0)) if model.seams else 0.0 for v in velocities)
    foot_rises = tuple(float(v[body.up_axis]) if model.seams else 0.0 for v in velocities)
    left = body.ground(np.cross(body.up, body.from_ground(along, 0.0)))
    foot_drifts = tuple(float(body.ground(v) @ left) if model.seams else 0.0 for v in velocities)
    if request.timings:
        timings, source = (0.0, *request.timings, duration), "given"
    elif example is not None:
        timings = example_step.warp(example, duration, times)[0]
        source = f"example {example.info.get('name')}, time-warped to {duration:.4g} s"
    else:
        speeds = tuple(float(np.linalg.norm(v)) / body.leg_length for v in velocities)
        timings = estimate_timings(model, duration, goal.distance, body.leg_length, speeds)
        source = "estimated"
    example_index = None if example is None else example_step.warp(example, duration, times, timings)[1]
    timings = tuple(float(t) for t in np.clip(timings, 0.0, duration))
    return Timing(duration, times, timings, source, example_index, foot_speeds, foot_rises, foot_drifts)


# ---- stage 4: paths ---------------------------------------------------------------------

@dataclass(frozen=True)
class Paths:
    """Stage 4: the stepping foot's plan (:class:`~stepcli.step.foot.FootPlan`), the
    projected COM's (``BezierPlan`` or ``PendulumPlan``), the support foot's
    (:class:`~stepcli.step.blend.SupportPlan`), the starting blend rooted at the support
    foot (local ``rotations`` (F, J, 4) and ``translations`` (F, J, 3); its reference is
    B's end pose held, or the example), and how many joints the example lends."""

    foot: foot.FootPlan
    com: object
    support: blend.SupportPlan
    rotations: np.ndarray
    translations: np.ndarray
    joints_from_example: int = 0


def plan_paths(a, body, model, start: Pose, placement: Placement, goal: Goal,
               timing: Timing) -> Paths:
    """Stage 4: the stepping foot's path and speed, the support foot's pivot, the starting
    blend rooted at the support foot, and the projected COM's path and speed."""
    skeleton = a.skeleton
    parents = skeleton.parents
    s_leg = body.legs[placement.support]
    end, times, duration, example = goal.end, timing.times, timing.duration, goal.example
    frames = len(times)
    vel_a, vel_b = placement.seams

    foot_plan = foot.plan(goal.start, goal.target, times, model, duration, timing.timings, body.up_axis,
                          body.leg_length, end_speeds=timing.foot_speeds, end_rises=timing.foot_rises,
                          end_drifts=timing.foot_drifts)
    if example is None:
        ref_rot = np.broadcast_to(end.rot, (frames,) + end.rot.shape)
        ref_trans = np.broadcast_to(end.trans, (frames,) + end.trans.shape)
        matched = []
    else:
        ref_rot, ref_trans, matched = example_step.reference(example, skeleton, end.rot, end.trans,
                                                             timing.example_index, start_rot=start.rot)

    # The support ankle's world orientation, blended over its errors like a joint.
    ref_world_rot, _ = kinematics.forward(parents, ref_rot, ref_trans)
    w = blend.ease(times / duration)
    ankle = s_leg.ankle
    # Held still at the seams (an eased blend): continuing A's and B's own turning or rising
    # of this foot into the transition, measured, made its other end slide and sink.
    orientation = blend.error_rotations(ref_world_rot[:, ankle], start.world_rot[ankle], end.world_rot[ankle], w)
    offsets = tuple(contact_offset(skeleton, s_leg, start.trans, point) for point in contact_points(placement.contact))
    support = blend.support_path(start.world_rot[ankle], start.world_pos[ankle], end.world_rot[ankle],
                                 end.world_pos[ankle], orientation, offsets, placement.contact, w, body.up_axis)
    if model.seams:
        # Every joint, the pelvis included, leaves A and reaches B with their own velocities;
        # the legs' IK then pins the support foot. Rooting this blend at the support foot (the
        # paper's) would carry the support leg's joint velocities into the pelvis as if that
        # foot could not roll or turn, where A's and B's own did.
        rot, trans = blend.seam_blend(ref_rot, ref_trans, start.rot, start.trans, end.rot, end.trans,
                                      (vel_a.angular, vel_a.linear), (vel_b.angular, vel_b.linear), times,
                                      duration, model.seam_decay_s)
        # Its height, though, from the support leg: pinned at a height the blend's own ankle
        # does not keep, a near-straight leg would need a few degrees more bend, and when it
        # came hyperextended the only nearby solutions flip its knee.
        trans = blend.stand_on_support(parents, rot, trans, mover_of(skeleton, body), ankle, support.position,
                                       body.up_axis)
    else:
        rot, trans = blend.error_blend(ref_rot, ref_trans, start.rot, start.trans, end.rot, end.trans, w)
        rot, trans = blend.root_at_support(parents, rot, trans, mover_of(skeleton, body), ankle,
                                           support.orientation, support.position)

    com_plan = plan_com(a, placement, body, model, start, goal, timing, vel_a, vel_b, (rot, trans))
    if example is not None and model.name != "paper":  # the paper keeps its idealised models with examples too
        foot_plan = example_step.follow_foot(foot_plan, example, timing.example_index, goal.start, goal.target,
                                             body.up_axis, body.leg_length, times)
        com_plan = example_step.follow_com(com_plan, example, timing.example_index, times)
    position, bend = foot.detour(foot_plan.position, foot_plan.progress, goal.start, goal.target,
                                 start.world_pos[ankle], body.up_axis, foot.DETOUR_LEGS * body.leg_length)
    foot_plan = replace(foot_plan, position=position, detour=bend)
    if model.seams:
        foot_plan, com_plan = hand_over(a.skeleton, body, placement, rot, trans, foot_plan, com_plan, times, duration)
    return Paths(foot_plan, com_plan, support, rot, trans, len(matched))


def hand_over(skeleton, body, placement, rot, trans, foot_plan, com_plan, times, duration):
    """The stepping foot's and the COM's plans starting on the blend and handing over to the
    models within HANDOVER_S of each seam (smoothstep), so the legs' IK and the pelvis solve
    change nothing at the seams: the blend there continues A's and B's own motion, and a near
    straight leg would turn a few millimetres of difference into a knee jump."""
    world_rot, world_pos = kinematics.forward(skeleton.parents, rot, trans)
    cmodel = com_model.segment_model(skeleton, body)
    blend_com = body.ground(com_model.from_world(cmodel, world_pos, world_rot))
    h = blend.ease(times / HANDOVER_S) * blend.ease((duration - times) / HANDOVER_S)
    blend_foot = world_pos[:, body.legs[placement.stepping].ankle]
    position = blend_foot + h[:, None] * (foot_plan.position - blend_foot)
    # The blend's foot may pass below the floor (it is a blend): no lower than both ends.
    up = body.up_axis
    position[:, up] = np.maximum(position[:, up], min(position[0, up], position[-1, up]))
    com = blend_com + h[:, None] * (com_plan.position - blend_com)

    velocity = (lambda p: np.gradient(p, times, axis=0)) if len(times) > 1 else np.zeros_like
    chord = position[-1] - position[0]
    along = chord / max(float(np.linalg.norm(chord)), 1e-12)
    # The foot's speed is its rate along the start -> target chord (the lift rides on it).
    return (replace(foot_plan, position=position, speed=velocity(position) @ along),
            replace(com_plan, position=com, speed=np.linalg.norm(velocity(com), axis=-1)))


def plan_com(a, placement, body, model, start: Pose, goal: Goal, timing: Timing, vel_a, vel_b, blended):
    """The desired projected COM: the paper's Bezier with three-phase speed, or the
    fitted model's pendulum from A's COM state to B's (see :mod:`stepcli.step.com_path`).

    The pendulum leaves and reaches the COM velocities the starting blend ``blended``
    ((rotations, translations)) has at its two ends: A's and B's own, but for what a
    support foot that is pinned here moved in the capture (a slide, a roll)."""
    cmodel = com_model.segment_model(a.skeleton, body)
    com_fn = lambda wr, wp: com_model.from_world(cmodel, wp, wr)  # noqa: E731
    com_a, com_b = com_fn(start.world_rot, start.world_pos), com_fn(goal.end.world_rot, goal.end.world_pos)
    s_leg = body.legs[placement.support]
    support_pos = start.world_pos[s_leg.ankle]
    start_g, end_g, support_g = body.ground(com_a), body.ground(com_b), body.ground(support_pos)
    gravity = params.GRAVITY_M_S2 / body.metres_per_unit
    if model.com_model == "pendulum":
        tip = toe_point(a.skeleton, s_leg, start.trans)
        centre = support_pos if tip is None else support_pos + 0.5 * quat.rotate(start.world_rot[s_leg.ankle], tip)
        floor = min(start.world_pos[s_leg.ankle, body.up_axis], centre[body.up_axis])
        height = 0.5 * (com_a[body.up_axis] + com_b[body.up_axis]) - floor
        ends = kinematics.forward(a.skeleton.parents, blended[0][[0, 1, -2, -1]], blended[1][[0, 1, -2, -1]])
        com_ends = body.ground(com_fn(*ends))
        dt = timing.times[1] - timing.times[0]
        return com_path.pendulum(start_g, end_g, (com_ends[1] - com_ends[0]) / dt, (com_ends[3] - com_ends[2]) / dt,
                                 start_g, end_g, body.ground(centre), timing.times, timing.timings, height, gravity)
    control = com_path.control_point(start_g, end_g, support_g, model.com_bend)
    v_start = v_end = 0.0
    if model.end_velocities:
        tangents = (control - start_g, end_g - control)
        speeds = []
        for v, tangent in zip((vel_a, vel_b), tangents):
            norm = np.linalg.norm(tangent)
            speeds.append(0.0 if norm < 1e-9 else max(float(body.ground(v.of(com_fn)) @ (tangent / norm)), 0.0))
        v_start, v_end = speeds
    # The lean at lift-off: the COM where uniform progress would put it by t1.
    timings = timing.timings
    _, cum = com_path.arc_length(start_g, control, end_g)
    at_lift = com_path.point_at_distance(start_g, control, end_g, cum[-1] * timings[1] / timings[3])
    com_lift = body.from_ground(at_lift, com_a[body.up_axis])
    m2, theta = com_path.lean_slope(support_pos, com_lift, body.up_axis, gravity, model.free_fall_gain)
    return com_path.plan(start_g, end_g, support_g, timing.times, timings, model, v_start, v_end, m2, theta)


# ---- stage 5: synthesis -----------------------------------------------------------------

@dataclass(frozen=True)
class Synthesis:
    """Stage 5: the local pose (``rotations`` (F, J, 4), ``translations`` (F, J, 3)), its
    world transforms, the solve's diagnostics (None for the naive blend) and the largest
    toe pitch-up per foot (radians)."""

    rotations: np.ndarray
    translations: np.ndarray
    world_rot: np.ndarray
    world_pos: np.ndarray
    solved: dict | None
    toe_pitch: dict = field(default_factory=dict)


def keep_toes_up(skeleton, body, targets, orientations, translations, end_poses) -> dict:
    """Pitch each planned ankle orientation (in ``orientations``, changed in place)
    so its toe stays at or above the floor under it, the lower of its heights in
    the ``end_poses`` [Pose, ...]; returns {side: largest pitch, radians}."""
    pitch = {}
    for side, leg in body.legs.items():
        tip = toe_point(skeleton, leg, translations)
        if tip is None:
            continue
        floor = min(p.world_pos[leg.ankle, body.up_axis] + quat.rotate(p.world_rot[leg.ankle], tip)[body.up_axis]
                    for p in end_poses)
        orientations[side], pitch[side] = foot.toes_above(targets[side], orientations[side], tip, floor,
                                                          body.up_axis)
    return pitch


def synthesise(a, body, model, frame_i, frame_j, start: Pose, placement: Placement, goal: Goal,
               timing: Timing, paths: Paths) -> Synthesis:
    """Stage 5: the starting blend rooted at the support foot, then the per-frame solve
    (pelvis in the floor plane, both legs by IK) that puts the COM on its path."""
    skeleton, parents = a.skeleton, a.skeleton.parents
    end = goal.end
    mover = mover_of(skeleton, body)
    f_leg = body.legs[placement.stepping]
    rot, trans = paths.rotations, paths.translations
    base = kinematics.forward(parents, rot, trans)
    blend_wrot = base[0]
    targets = {placement.support: paths.support.position, placement.stepping: paths.foot.position}
    orientations = {placement.support: paths.support.orientation, placement.stepping: blend_wrot[:, f_leg.ankle]}
    toe_pitch = keep_toes_up(skeleton, body, targets, orientations, start.trans, [start, end])
    cmodel = com_model.segment_model(skeleton, body)
    solved = solve.solve(parents=parents, rotations=rot, translations=trans, body=body, mover=mover,
                         targets=targets, orientations=orientations, com_targets=paths.com.position,
                         com_fn=lambda wp, wr: com_model.from_world(cmodel, wp, wr),
                         com_rotations=cmodel.site_joints, hinges=goal.hinges, base=base,
                         tolerance=COM_TOLERANCE_M / body.metres_per_unit, max_len=goal.max_len)
    miss = float(solved.reach_error[-1]) * body.metres_per_unit
    if miss > REACH_MISS_M:
        raise StepcliError(
            f"the {placement.stepping} foot cannot reach the target from B's end pose: it lands "
            f"{miss * 1000:.0f} mm short (is B's frame {frame_j} a standing pose? bring the target closer)")
    # A leg that cannot reach its foot's path on the way there leaves the pose to the pelvis's
    # lowering, which then jumps where the legs can reach again.
    worst = int(np.argmax(solved.reach_error))
    miss = float(solved.reach_error[worst]) * body.metres_per_unit
    if miss > PATH_MISS_M:
        raise StepcliError(
            f"the legs cannot reach the feet's paths (the feet are farther apart than the legs allow): a foot "
            f"is {miss * 1000:.0f} mm off its path at frame {worst} of the transition; is B's frame {frame_j} "
            f"a standing pose?")
    return Synthesis(solved.rotations, solved.translations, solved.world_rot, solved.world_pos, solved.as_dict(),
                     toe_pitch)


def naive(a, body, start: Pose, goal: Goal, timing: Timing) -> Synthesis:
    """The naive blend from A's pose to B's end pose (B's root aligned with A's)."""
    rot, trans = blend.naive_blend(start.rot, start.trans, goal.end.rot, goal.end.trans,
                                   blend.ease(timing.times / timing.duration))
    return Synthesis(rot, trans, *kinematics.forward(a.skeleton.parents, rot, trans), None)


# ---- the pipeline -----------------------------------------------------------------------

@dataclass(frozen=True)
class Result:
    """A transition's stages and outcome, for the report (docs/report.md): the ``method``,
    the ``model``, A's frame ``frame_i`` and B's ``frame_j``, the ``frame_time``, each stage's
    record (``paths`` None for the naive blend), the achieved projected COM (F, 2) and the
    seconds it took."""

    method: str
    model: params.Model
    frame_i: int
    frame_j: int
    frame_time: float
    start: Pose
    placement: Placement
    goal: Goal
    timing: Timing
    paths: Paths | None
    synthesis: Synthesis
    achieved_com: np.ndarray
    seconds: float

    @property
    def frames(self) -> int:
        return len(self.timing.times)


def transition(a: Motion, b: Motion, body, request: Request) -> tuple:
    """Synthesise the transition from A's frame I to B's frame J.

    ``body`` is A's :class:`~stepcli.body.skeleton.Body` (B must share A's skeleton).
    Returns (Motion of round(duration / frame_time) + 1 frames in A's world and
    channel layout, :class:`Result`).
    """
    clock = time.perf_counter()
    skeleton = a.skeleton
    if b.skeleton.names != skeleton.names or not np.array_equal(b.skeleton.parents, skeleton.parents):
        raise StepcliError("A and B have different skeletons (joint names or hierarchy differ)")
    frame_i = check_frame(a, request.from_frame, a.num_frames - 1, "--from-frame", "A")
    frame_j = check_frame(b, request.to_frame, 0, "--to-frame", "B")
    model = request.model
    start = frame_pose(a, frame_i)

    placement = place_b(a, b, body, request, frame_i, frame_j, start, model)
    goal = plan_goal(a, b, body, request, frame_i, frame_j, start, placement)
    timing = plan_timing(a, body, request, model, placement, goal)
    if request.method == "blend":
        paths, synthesis = None, naive(a, body, start, goal, timing)
    else:
        paths = plan_paths(a, body, model, start, placement, goal, timing)
        synthesis = synthesise(a, body, model, frame_i, frame_j, start, placement, goal, timing, paths)
        paths = replace(paths, foot=replace(paths.foot, toe_pitch_deg={
            side: float(np.degrees(angle)) for side, angle in synthesis.toe_pitch.items()}))

    cmodel = com_model.segment_model(skeleton, body)
    achieved_com = body.ground(com_model.from_world(cmodel, synthesis.world_pos, synthesis.world_rot))
    motion = Motion(skeleton, quat.normalize(synthesis.rotations), synthesis.translations, a.frame_time)
    return motion, Result(request.method, model, frame_i, frame_j, a.frame_time, start, placement, goal, timing,
                          paths, synthesis, achieved_com, time.perf_counter() - clock)


def root_heading(body, skeleton, world_rot, world_pos) -> np.ndarray:
    """Floor-plane facing of the body: perpendicular to the right-to-left hip line,
    on the side the feet point to."""
    left, right = body.legs["left"], body.legs["right"]
    across = body.ground(world_pos[left.hip] - world_pos[right.hip])
    face = np.array([-across[1], across[0]])
    face /= max(np.linalg.norm(face), 1e-12)
    toes = sum(foot_heading(body, world_rot, world_pos, side, skeleton) for side in body.legs)
    return -face if np.dot(face, toes) < 0 else face


def knee_hinges(a, b, frame_i, frame_j, body, forward) -> dict:
    """Each knee's hinge axis in its hip's frame, from the poses of A before I and
    B after J (the most bent knee there); see :func:`stepcli.body.ik.hinge_axis`."""
    span_a = max(0, frame_i - int(round(HINGE_WINDOW_S / a.frame_time)))
    span_b = min(b.num_frames, frame_j + int(round(HINGE_WINDOW_S / b.frame_time)) + 1)
    rot = np.concatenate([a.rotations[span_a:frame_i + 1], b.rotations[frame_j:span_b]])
    trans = np.concatenate([a.translations[span_a:frame_i + 1], b.translations[frame_j:span_b]])
    fallback = np.cross(forward, -body.up)
    return {side: ik.hinge_axis(a.skeleton.parents, rot, trans, leg, fallback) for side, leg in body.legs.items()}
