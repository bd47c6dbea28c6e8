"""Stage 1 of one step: which foot steps, and B placed on A's support foot.

For each foot as the stepping one, B is turned about the up axis so its support foot's
heading is A's and moved so the point that foot turns about (its ball or heel, or a roll
from one to the other) is where A has it, on A's floor unless the two clips share a
world; the foot is then chosen from the two placements (:func:`choose_foot`).
Positions are A's world, file units; angles radians.
"""

from dataclasses import dataclass

import numpy as np

from ..body import com as com_model
from ..body import contacts, quat
from ..body.motion import Motion
from ..body.skeleton import foot_heading
from ..errors import UsageError
from . import blend, seam
from .stages import Pose, foot_point, frame_pose, mover_of, other, place, root_heading, toe_point

AMBIGUOUS_LEGS = 0.05  # foot choice: end-pose adjustments closer than this (leg lengths) do not decide
WEIGHT_LEAD_S = 0.2  # foot choice without a target: where A's COM will be this soon, at its velocity
WEIGHT_AMBIGUOUS_LEGS = 0.02  # ... and a weight shift smaller than this (leg lengths) does not decide
CONTACT_WINDOW_S = 1.0  # A's last and B's first second tell where each one's floor is
PIVOT_SEAM_S = 0.1  # a pivot candidate's speed at the seams counts as the distance it covers in this long
ROLL_LEGS = 0.003  # a support-foot point coming down this much (leg lengths) while the other rises: the foot rolls
ROLL_SAMPLES = 129  # orientations sampled to predict where the rolling foot's second point lands
SAME_WORLD_DEG = 45.0  # a placement's size: floor displacement in leg lengths plus its turn in these degrees ...
SAME_WORLD_SIZE = 0.5  # ... at most this, and at most half the other's, says A and B share a world


def _yaw_between(u, v) -> float:
    """Signed angle (radians) turning floor vector u onto v, about the up axis."""
    return float(np.arctan2(u[0] * v[1] - u[1] * v[0], u[0] * v[0] + u[1] * v[1]))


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


def floor_of(motion, frame: int, body, side: str) -> np.ndarray:
    """The floor's height under the feet (file units along up): the grounded heights (2,) of the
    ankles and of the toes (:func:`stepcli.body.contacts.floor_heights`) over CONTACT_WINDOW_S of
    the clip before or after ``frame``."""
    span = int(round(CONTACT_WINDOW_S / motion.frame_time))
    window = slice(max(frame - span, 0), frame + 1) if side == "before" else slice(frame, frame + span + 1)
    return contacts.floor_heights(contacts.foot_points(motion.frames(window), body), body)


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
        floors = (float(floor_of(a, frame_i, body, "before")[1]), float(floor_of(b, frame_j, body, "after")[1]))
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


def relative_velocity(velocity, point_fn, support_fn) -> np.ndarray:
    """A point's velocity at a seam relative to the support foot's pivot (units/s): the
    transition pins that point, so a capture's own support-foot slide is left out."""
    return velocity.of(point_fn) - velocity.of(support_fn)
