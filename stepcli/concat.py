"""Joining clips: A up to the transition, the transition, then B carried on from it.

The transition's last frame is B's frame J as placed in A's world, adjusted: the
stepping foot on its target, the pelvis shifted by half that move (and lowered
where a leg needs it), the legs re-solved. B's later frames are B's own, so
joined as they are they jump back at the seam. :func:`carry` moves them with the
adjustment and lets it go the way inertialization pipelines lock feet:

- each foot's offset (the transition's last frame against B's frame J: its ankle's
  position and orientation) is held while B keeps that foot down, so a foot on a
  new target stays there, drifting only as B's own foot drifts; while B has the
  foot in the air the offset decays (smoothstep over the swing, as far as a speed
  bound allows: what is left is held again where the foot lands, never slid along
  the floor);
- the pelvis carries half of each foot's offset (the end pose's shift keeps the
  body between the feet), decaying with it;
- the rest (the pelvis beyond that, every joint's local rotation and translation)
  decays by smoothstep over RESIDUAL_S, longer where the speed bound needs it;
- both legs are re-solved by IK (:func:`stepcli.step.solve.pose_with_offset`) onto
  the carried feet, lowering the pelvis only where a leg would stretch further than
  B's own legs do, after that foot has lifted its heel a little (:func:`soft_reach`).

Frames where everything has decayed are B's own, exactly. Positions are A's world,
file units; weights are 1 at B's frame J (the transition's last frame) and 0 for
B's own pose; frames of the carried B count from J (0) unless named.
"""

from dataclasses import dataclass

import numpy as np

from .body import contacts, kinematics, quat
from .body.motion import Motion
from .step import blend, solve
from .step import stages

CARRY_SPEED_LEGS = 0.15  # leg lengths/s: an offset let go adds no more speed than this where B holds still ...
SWING_SHARE = 0.5  # ... and, in B's swing, no more than this share of the foot's own peak speed there
RESIDUAL_S = 0.5  # the offset beyond the feet's decays over at least this long, seconds
PELVIS_SHARE = 0.5  # of each foot's offset the pelvis carries, as the end pose shifts it
SEAM_WINDOW_S = 1.0  # a seam check looks this long after the seam (and before B's end)
SEAM_FACTOR = 1.5  # a joint moving more than this times its own largest move in B ...
SEAM_MARGIN_M = 0.005  # ... plus this, per frame, fails the check
GONE = 1e-9  # a weight below this has decayed
SMALL_M, SMALL_RAD = 0.001, np.radians(1.0)  # a foot offset smaller than both decays with the rest, down or not
SOFT_HEEL_M = 0.005  # a carried foot out of its leg's reach lifts its heel by less than this first


@dataclass(frozen=True)
class Carry:
    """B's frames after J carried on from the transition's last frame.

    motion: those frames (A's world, file units). feet: {side: (F,) weight of
    that foot's offset} and rest: (F,) weight of the rest of the offset, on B's
    frames from J (frame 0, weight 1) to its end. offsets: {side: (3,) the
    foot's ankle offset at J}, file units. held: frames after J the stepping foot
    keeps its whole offset (B keeps it down). own: the frames after J left
    exactly as B has them (from the first one on which every offset has decayed).
    """

    motion: Motion
    feet: dict
    rest: np.ndarray
    offsets: dict
    held: int
    own: int


def lock_weights(down, speed, offset: float, frame_time: float, leg_length: float) -> np.ndarray:
    """(F,) weight of a foot's offset on B's frames from J: 1 at frame 0, held while
    the foot is ``down`` (F,) bool, let go while it is in the air.

    Over each run of frames in the air the weight falls by smoothstep from the last
    frame down (or frame 0) to the landing, by as much as keeps the speed it adds
    (``offset`` file units times the weight's rate) within CARRY_SPEED_LEGS leg
    lengths/s or SWING_SHARE of the foot's own peak ``speed`` (F,) in that run,
    whichever is more; it is held from the landing on.
    """
    weights = np.ones(len(down))
    level = 1.0
    for start, end in contacts.runs(~np.asarray(down, bool)):
        if level <= GONE:
            continue
        begin = max(start - 1, 0)
        span = (end - begin) * frame_time
        allowed = max(CARRY_SPEED_LEGS * leg_length, SWING_SHARE * float(speed[start:end].max()))
        # smoothstep's steepest rate is 1.5 times its mean
        drop = min(level, allowed * span / (1.5 * max(offset, 1e-12)))
        k = np.arange(begin, min(end + 1, len(down)))
        weights[k] = level - drop * blend.ease((k - begin) / (end - begin))
        level = level - drop if level - drop > GONE else 0.0
        weights[end:] = level
    return weights


def rest_weights(frames: int, offset: float, frame_time: float, leg_length: float) -> np.ndarray:
    """(F,) weight of the rest of the offset: smoothstep from 1 at frame 0 to 0 over RESIDUAL_S,
    or over as long as keeps the speed a joint moved ``offset`` (file units) gains within
    CARRY_SPEED_LEGS leg lengths/s."""
    span = max(RESIDUAL_S, 1.5 * offset / (CARRY_SPEED_LEGS * leg_length))
    return 1.0 - blend.ease(np.arange(frames) * frame_time / span)


def carry(placed_b: Motion, frame_j: int, last_rot, last_trans, body, *, stepping: str, hinges: dict,
          max_len: dict) -> Carry:
    """B's frames after ``frame_j`` (``placed_b``: B in A's world) carried on from the
    transition's last frame (local ``last_rot`` (J, 4), ``last_trans`` (J, 3)), whose
    stepping foot is ``stepping``. ``hinges`` and ``max_len``: the knee hinge axes and the
    longest hip-ankle distances the transition's IK used (:func:`stepcli.step.transition.knee_hinges`,
    :func:`stepcli.step.solve.max_leg_lengths`; a leg B itself stretches further may go as
    far on that frame). See the module notes."""
    skeleton = placed_b.skeleton
    parents = skeleton.parents
    b = placed_b.frames(slice(frame_j, None))
    frames, dt, legs = b.num_frames, b.frame_time, body.leg_length
    world_rot, world_pos = kinematics.motion_forward(b)
    last_wrot, last_wpos = kinematics.forward(parents, last_rot, last_trans)
    down = contacts.foot_contacts(b, body, heel_strikes=True)

    feet, offsets, turns = {}, {}, {}
    for side, leg in body.legs.items():
        offsets[side] = last_wpos[leg.ankle] - world_pos[0, leg.ankle]
        turns[side] = quat.to_scaled_angle_axis(quat.mul_inv(last_wrot[leg.ankle], world_rot[0, leg.ankle]))
        speed = contacts.speeds(world_pos[:, leg.ankle], dt)
        feet[side] = lock_weights(down[side], speed, float(np.linalg.norm(offsets[side])), dt, legs)

    # The pelvis (the mover) carries its share of the feet's offsets, and the rest of its own
    # offset (the solve's, the lowering) as long as either foot is held; the rest: every joint's local offset.
    mover = stages.mover_of(skeleton, body)
    parent = parents[mover]
    pelvis_rest = last_wpos[mover] - world_pos[0, mover] - body.from_ground(
        PELVIS_SHARE * sum(body.ground(v) for v in offsets.values()), 0.0)
    turn = quat.to_scaled_angle_axis(quat.mul_inv(last_rot, b.rotations[0]))
    shift = last_trans - b.translations[0]
    shift[mover] = pelvis_rest if parent < 0 else quat.inv_rotate(world_rot[0, parent], pelvis_rest)
    rest = rest_weights(frames, _rest_size(parents, b, turn, shift, body, world_pos[0]), dt, legs)
    shift[mover] = 0.0
    for side in feet:  # a foot B's frame J has where the transition left it (to a millimetre) is not held there
        if np.linalg.norm(offsets[side]) * body.metres_per_unit < SMALL_M and np.linalg.norm(turns[side]) < SMALL_RAD:
            feet[side] = np.minimum(feet[side], rest)
    held_pelvis = np.maximum(rest, np.max(list(feet.values()), axis=0))

    carried = int(np.flatnonzero(held_pelvis > GONE)[-1]) + 1  # frames 0 .. carried-1 need the carry
    rot, trans = b.rotations.copy(), b.translations.copy()
    if carried > 1:
        k = slice(1, carried)
        # The legs keep their offsets with the feet (their IK then starts from the transition's
        # knees: a hyperextended knee of B's own would unlock through straight in a frame or two).
        legs_of = np.any([kinematics.subtree(parents, leg.hip) for leg in body.legs.values()], axis=0)
        r = np.where(legs_of[:, None], held_pelvis[k, None, None], rest[k, None, None])
        rot[k] = quat.mul(quat.from_scaled_angle_axis(r * turn), b.rotations[k])
        trans[k] = b.translations[k] + r * shift
        pelvis = held_pelvis[k, None] * pelvis_rest + sum(
            feet[s][k, None] * PELVIS_SHARE * body.from_ground(body.ground(offsets[s]), 0.0) for s in body.legs)
        trans[k, mover] += pelvis if parent < 0 else quat.inv_rotate(world_rot[k, parent], pelvis)
        targets = {s: world_pos[k, leg.ankle] + feet[s][k, None] * offsets[s] for s, leg in body.legs.items()}
        orientations = {s: quat.mul(quat.from_scaled_angle_axis(feet[s][k, None] * turns[s]),
                                    world_rot[k, leg.ankle]) for s, leg in body.legs.items()}
        # B's own legs are never shortened: only a carried foot farther than they reach lowers the pelvis,
        # and first it lifts its heel, a little and smoothly (:func:`soft_reach`).
        reach = {s: np.maximum(max_len[s], np.linalg.norm(world_pos[k, leg.hip] - world_pos[k, leg.ankle], axis=-1))
                 for s, leg in body.legs.items()}
        _, hips = kinematics.forward(parents, rot[k], trans[k], [leg.hip for leg in body.legs.values()])
        for s, leg in body.legs.items():
            targets[s], orientations[s] = soft_reach(
                targets[s], orientations[s], hips[:, leg.hip], np.minimum(reach[s], leg.length(trans[k])),
                stages.toe_point(skeleton, leg, b.translations[0]), body)
        posed = solve.pose_with_offset(parents=parents, rotations=rot[k], translations=trans[k],
                                       offset=np.zeros((carried - 1, 2)), body=body, mover=mover, targets=targets,
                                       orientations=orientations, max_len=reach, hinges=hinges)
        rot[k], trans[k] = quat.normalize(posed.rotations), posed.translations
    held = feet[stepping] >= 1.0
    held_frames = int(np.argmin(held)) - 1 if not held.all() else frames - 1
    motion = Motion(skeleton, rot[1:], trans[1:], dt)
    return Carry(motion, feet, rest, offsets, max(held_frames, 0), frames - max(carried, 1))


def soft_reach(ankle, orientation, hip, limit, toe, body) -> tuple:
    """A carried foot's ankle target (F, 3) and world orientation (F, 4), its heel lifted (the foot
    turned about its toe point ``toe`` (3,), in the ankle's frame; lifted whole without one) by
    SOFT_HEEL_M (1 - exp(-e / SOFT_HEEL_M)), e being how far the pelvis would otherwise come down
    for the leg to reach it from ``hip`` (F, 3) at most ``limit`` (F,) long.

    The pelvis then comes down by e less that, which starts from nothing and no faster than e
    grows. Lowered as soon as a leg is out of reach, the pelvis would bend the other leg's knee,
    near straight when B's own leg is, from one frame to the next (a knee's angle goes as the
    square root of a near-straight leg's shortening): a person whose foot is far lifts the heel."""
    up = body.up_axis
    to_ankle = ankle - hip
    flat = np.delete(to_ankle, up, axis=-1)
    allowed = np.sqrt(np.maximum(limit**2 - np.einsum("fi,fi->f", flat, flat), 0.0))
    soft = SOFT_HEEL_M / body.metres_per_unit
    rise = soft * -np.expm1(-np.maximum(-to_ankle[:, up] - allowed, 0.0) / soft)
    if toe is None:
        return ankle + rise[:, None] * body.up, orientation
    toes = ankle + quat.rotate(orientation, toe)
    heel = ankle - toes
    lever = np.maximum(np.linalg.norm(np.delete(heel, up, axis=-1), axis=-1), 1e-12)
    along = body.from_ground(-body.ground(heel), 0.0) / lever[:, None]
    turn = quat.from_scaled_angle_axis(np.cross(body.up, along) * np.arcsin(np.minimum(rise / lever, 1.0))[:, None])
    return toes + quat.rotate(turn, heel), quat.mul(turn, orientation)


def _rest_size(parents, b: Motion, turn, shift, body, world_pos) -> float:
    """How far (file units) the offset ``turn`` (J, 3) of the local rotations and ``shift`` (J, 3) of the
    translations moves a joint above the legs at B's frame J."""
    _, moved = kinematics.forward(parents, quat.mul(quat.from_scaled_angle_axis(turn), b.rotations[0]),
                                  b.translations[0] + shift)
    legs = np.any([kinematics.subtree(parents, leg.hip) for leg in body.legs.values()], axis=0)
    return float(np.linalg.norm(moved[~legs] - world_pos[~legs], axis=-1).max(initial=0.0))


def concatenate(a: Motion, frame_i: int, step: Motion, after: Motion) -> Motion:
    """One clip in A's world: A's frames before I, the transition (whose first frame
    is A's frame I and last B's frame J as placed), then ``after``: B's frames after J
    (carried, :func:`carry`, or as placed)."""
    rot = np.concatenate([a.rotations[:frame_i], step.rotations, after.rotations])
    trans = np.concatenate([a.translations[:frame_i], step.translations, after.translations])
    return Motion(a.skeleton, rot, trans, a.frame_time)


def seam_check(clip_pos, own_pos, first: int, own_first: int, frames: int, names, metres_per_unit: float) -> dict:
    """The largest frame-to-frame move of any joint over ``frames`` moves of the joined
    clip from its frame ``first`` (world positions ``clip_pos`` (F, J, 3), file units),
    against B's own over the same moves (``own_pos`` from ``own_first``): the joint whose
    move most exceeds SEAM_FACTOR times its own plus SEAM_MARGIN_M, its move and B's own,
    in file units, and whether every joint stays within that."""
    moves = np.linalg.norm(np.diff(clip_pos[first:first + frames + 1], axis=0), axis=-1).max(axis=0, initial=0.0)
    own = np.linalg.norm(np.diff(own_pos[own_first:own_first + frames + 1], axis=0), axis=-1).max(axis=0, initial=0.0)
    allowed = SEAM_FACTOR * own + SEAM_MARGIN_M / metres_per_unit
    worst = int(np.argmax(moves - allowed))
    return {"joint": names[worst], "largest_move": float(moves[worst]), "own_largest_move": float(own[worst]),
            "allowed": float(allowed[worst]), "within": bool(np.all(moves <= allowed))}
