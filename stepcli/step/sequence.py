"""Several steps in a row: one paper step per footprint, chained.

Step k is a stepping transition (:func:`stepcli.step.transition.transition`)
from A_k, the previous step's last pose (A's frame I for the first), into
B_k, that same pose held still and, for a turn, rotated about the support
ankle, so the end-pose IK only has to move the stepping foot onto its
footprint. The last step may go into a clip B's stance instead. Each step
starts where the previous one ended, so the clip is continuous: step k's
first frame is step k-1's last, written once.

Turning: B_k is the pose turned about the support ankle, support foot
included, and the transition keeps that turn (``Request.pivot``), so the
support foot pivots on its ankle during the step while the body turns over
it (up to ``plan.TURN_DEG``) and the stepping foot lands turned with the
body, as in the paper's Figure 4.

Positions are A's world frame and file units; facings radians as in
:mod:`stepcli.step.plan`; times seconds. No file I/O: the report of a
sequence is built by :func:`stepcli.report.build_steps`.
"""

import numpy as np

from ..body import com as com_model
from ..body import kinematics, quat
from ..errors import StepcliError
from . import blend, gait, params, plan, seam, stages
from . import transition as step_transition


def one_frame(motion, frame: int):
    """Frame ``frame`` of ``motion`` as a one-frame Motion (a pose held still)."""
    return motion.frames(slice(frame, frame + 1 if frame != -1 else None))


def turned_end(pose, body, stepping: str, turn: float, foot_turn: float):
    """B_k from a one-frame ``pose``: the body, support foot included, turned by
    ``turn`` radians about the support ankle (the support foot pivots), and the
    stepping foot turned by ``foot_turn`` from its own orientation (so it lands
    facing the turned body)."""
    support = stages.other(stepping)
    parents = pose.skeleton.parents
    _, world_pos = kinematics.motion_forward(pose)
    pivot = world_pos[0, body.legs[support].ankle]
    turned = stages.place(pose, body, turn, pivot, pivot)
    turned_rot, _ = kinematics.motion_forward(turned)
    foot_rot, _ = kinematics.motion_forward(stages.place(pose, body, foot_turn, pivot, pivot))
    rot = turned.rotations.copy()
    ankle = body.legs[stepping].ankle
    rot[0, ankle] = quat.inv_mul(turned_rot[0, parents[ankle]], foot_rot[0, ankle])
    return turned.edited(rotations=rot)


def gait_of(a, body, prints: list, model, from_frame=None, durations=None) -> gait.GaitPlan:
    """The :class:`~stepcli.step.gait.GaitPlan` of the footprints ``prints`` from A's stance at
    ``from_frame``: each step's window and its lift-off and landing (``durations``: the windows given)."""
    feet, _ = stance_at(a, body, from_frame)
    lengths = []
    for fp in prints:
        lengths.append(float(np.linalg.norm(fp.position - feet[fp.side])) / body.leg_length)
        feet[fp.side] = fp.position
    return gait.plan(model, lengths, a.frame_time, durations)


def chain(a, body, prints: list, durations: list, timings: list | None = None, *, from_frame=None,
          end=None, end_frame=None, model=params.PAPER, database=None, flowing: bool = False) -> tuple:
    """Synthesise one step per footprint from A's frame ``from_frame`` (default last).

    prints: [plan.Footprint]; durations: seconds per step; timings: optional
    [(t1, t2)] lift-off and landing seconds from each step's start. end: a
    Motion whose frame ``end_frame`` (default first) the last step goes into.
    database: a step Database each step takes its nearest example from, or None.
    flowing: each inner step ends with the COM moving on (:func:`seam_com_velocities`)
    instead of at rest, the next step leaving from that motion.
    Returns (Motion, [transition result per step], seam frame indices (N+1,)
    of each step's first frame and the last frame, in the output).
    """
    frame_i = stages.check_frame(a, from_frame, a.num_frames - 1, "--from-frame", "A")
    wrot, wpos = kinematics.forward(a.skeleton.parents, a.rotations[frame_i], a.translations[frame_i])
    _, facing = plan.stance_of(body, a.skeleton, wrot, wpos)
    foot_facing = {side: facing for side in plan.SIDES}
    velocities = seam_com_velocities(a, body, frame_i, prints, durations, model.gait_seam_gains) if flowing else None
    start, start_frame = a, frame_i
    pieces, results, seams = [], [], [0]
    for k, fp in enumerate(prints):
        last = k == len(prints) - 1
        new = facing if fp.facing is None else fp.facing
        current = one_frame(start, start_frame)
        if last and end is not None:
            b, b_frame = end, end_frame
        else:
            b, b_frame = turned_end(current, body, fp.side, plan.wrap(new - facing),
                                    plan.wrap(new - foot_facing[fp.side])), 0
            if velocities is not None:
                b = moving(b, body, velocities[k + 1])
        request = stages.Request(
            from_frame=start_frame, to_frame=b_frame, target=tuple(float(v) for v in fp.position),
            duration=durations[k], stepping_foot=fp.side, method="step", model=model,
            timings=None if timings is None else tuple(timings[k]), database=database,
            pivot=not (last and end is not None), peel_inside=flowing and k > 0,
        )
        try:
            motion, result = step_transition.transition(start, b, body, request)
        except StepcliError as e:
            raise type(e)(f"step {k + 1} ({fp.side} foot to {_point(fp.position)}): {e}") from None
        facing = foot_facing[fp.side] = new
        if request.pivot:  # the support foot pivoted with the body
            foot_facing = {side: new for side in plan.SIDES}
        pieces.append(motion if k == 0 else motion.frames(slice(1, None)))
        results.append(result)
        seams.append(seams[-1] + motion.num_frames - 1)
        start, start_frame = motion, motion.num_frames - 1
    rot = np.concatenate([p.rotations for p in pieces])
    trans = np.concatenate([p.translations for p in pieces])
    return a.edited(rotations=rot, translations=trans), results, np.array(seams)


def seam_com_velocities(a, body, frame_i: int, prints: list, durations: list, gains: tuple) -> list:
    """(N + 1,) the COM's floor velocity (file units/s) at each seam of a flowing sequence: A's own
    at its frame I, at rest at the end, and at each inner seam ``gains`` (g_along, g_onto) on
    :func:`seam_terms` (:data:`stepcli.step.params.Model.gait_seam_gains`, fitted on the captures'
    COM at mid double stance)."""
    cmodel = com_model.segment_model(a.skeleton, body)
    com_fn = lambda wr, wp: body.ground(com_model.from_world(cmodel, wp, wr))  # noqa: E731
    wrot, wpos = kinematics.forward(a.skeleton.parents, a.rotations[frame_i], a.translations[frame_i])
    feet, _ = plan.stance_of(body, a.skeleton, wrot, wpos)
    along, onto = seam_terms(com_fn(wrot, wpos), feet, [(fp.side, fp.position) for fp in prints],
                             np.concatenate([[0.0], np.cumsum(durations)]))
    inner = list(gains[0] * along + gains[1] * onto)
    return [seam.velocity(a, frame_i, "before").of(com_fn)] + inner + [np.zeros(2)]


def seam_terms(com, feet: dict, landings: list, times) -> tuple:
    """The two things the COM's velocity at each inner seam is made of, ((N - 1, 2), (N - 1, 2)),
    floor units/s, from where it stands at the first seam (``com``, floor), the feet there
    (``feet``: side -> floor point), each step's (side, landing point) and the seams' times
    (``times``, (N + 1,) s). Along: the central difference of where the COM stands at the seams
    before and after over the time between them, where it stands at a seam being the middle of
    the feet then, offset from it as at the first seam (the COM moving on with the feet). Onto:
    from the foot about to lift to the foot just landed, over the same time (the weight passing
    onto the new support foot, which a step in place has too), zero where the same foot steps
    again (the weight stays on the other)."""
    feet = dict(feet)
    offset = np.asarray(com, float) - 0.5 * (feet["left"] + feet["right"])
    coms, spans = [np.asarray(com, float)], []
    for (side, point), (after, _) in zip(landings, [*landings[1:], (None, None)]):
        feet[side] = np.asarray(point, float)
        coms.append(0.5 * (feet["left"] + feet["right"]) + offset)
        spans.append(feet[side] - feet[stages.other(side)] if after != side else np.zeros(2))
    dt = np.maximum(np.asarray(times[2:], float) - np.asarray(times[:-2], float), 1e-9)[:, None]
    coms = np.array(coms)
    return (coms[2:] - coms[:-2]) / dt, np.array(spans[:-1]).reshape(-1, 2) / dt


def moving(pose, body, velocity) -> object:
    """A one-frame ``pose`` as a two-frame clip whose second frame is the whole body moved on by
    ``velocity`` (floor, file units/s) for a frame: a B that a step reaches with the COM moving."""
    root = np.flatnonzero(pose.skeleton.parents < 0)
    trans = np.concatenate([pose.translations, pose.translations])
    trans[1, root] += body.from_ground(np.asarray(velocity, float) * pose.frame_time, 0.0)
    return pose.edited(rotations=np.concatenate([pose.rotations, pose.rotations]), translations=trans)


def naive_between(motion, seams):
    """The naive blend between the same keyframes: every step's first and last
    frames of ``motion`` joined by :func:`stepcli.step.blend.naive_blend`."""
    rot, trans = motion.rotations.copy(), motion.translations.copy()
    for lo, hi in zip(seams[:-1], seams[1:]):
        w = blend.ease(np.linspace(0.0, 1.0, hi - lo + 1))
        rot[lo:hi + 1], trans[lo:hi + 1] = blend.naive_blend(rot[lo], trans[lo], rot[hi], trans[hi], w)
    return motion.edited(rotations=quat.normalize(rot), translations=trans)


def measure(motion, body, seams, sides: list) -> dict:
    """Seam and support checks measured on the output clip.

    sides: each step's stepping foot. Per step: the support ankle's largest
    floor-plane drift from its position at the step's first frame (file
    units). Per inner seam: the COM velocity jump, |v after - v before| of the
    projected COM by one-sided differences (file units/s), next to the
    largest such change at any frame inside the steps (what smooth motion
    itself does from one frame to the next).
    """
    world_rot, world_pos = kinematics.motion_forward(motion)
    com = body.ground(com_model.from_world(com_model.segment_model(motion.skeleton, body), world_pos, world_rot))
    velocity = np.diff(com, axis=0) / motion.frame_time
    change = np.linalg.norm(np.diff(velocity, axis=0), axis=-1)  # at frames 1 .. F-2
    inner = seams[1:-1]
    slides = []
    for k, side in enumerate(sides):
        support = body.legs[stages.other(side)].ankle
        ankle = body.ground(world_pos[seams[k]:seams[k + 1] + 1, support])
        slides.append(float(np.linalg.norm(ankle - ankle[0], axis=-1).max()))
    inside = np.setdiff1d(np.arange(1, len(com) - 1), inner) - 1
    return {
        "support_slide": slides,
        "com_velocity_jump": [float(change[s - 1]) for s in inner],
        "max_com_velocity_change_inside": float(change[inside].max()) if inside.size else 0.0,
        "com": com,
    }


def needs_plan(a, body, request, facing) -> bool:
    """Whether a transition request needs several steps: a facing to reach, or a
    target beyond one step's reach from the support ankle at A's frame I."""
    if request.method != "step" or (request.target is None and facing is None):
        return False
    if facing is not None:
        return True
    feet, _ = stance_at(a, body, request.from_frame)
    return plan.beyond_reach(feet, request.target, request.stepping_foot, body.leg_length)


def plan_far(a, body, request, *, facing=None, max_steps=plan.MAX_STEPS) -> tuple:
    """The footprints of a transition whose target is beyond one step, or with a
    turn: a planned sequence, the last step into B's stance.

    facing: the final body facing in degrees (A's world) or None (A's).
    Each step moves a foot at most the database's longest example step
    (without one, ``plan.TRAVEL_LEGS`` leg lengths). Returns ([Footprint],
    a sentence saying how they were planned).
    """
    feet, facing_now = stance_at(a, body, request.from_frame)
    final = facing_now if facing is None else float(np.radians(facing))
    db = request.database
    travel_legs = plan.TRAVEL_LEGS if db is None or not db.examples else min(
        max(e.distance for e in db.examples), step_transition.REACH_LEGS)
    limits = plan.Limits.for_body(body.leg_length, travel_legs)
    target = None if request.target is None else np.asarray(request.target, float)
    sides = plan.SIDES if request.stepping_foot == "auto" else (request.stepping_foot,)
    options, failure = [], None
    for side in sides:
        try:
            prints = plan.route(feet, facing_now, side, target, final, limits, max_steps)
        except StepcliError as e:
            failure = e
            continue
        options.append((len(prints), plan.travel(feet, prints), side, prints))
    if not options:
        raise failure
    return min(options, key=lambda o: o[:3])[3], (
        f"planned: at most {limits.travel:.4g} units and {np.degrees(limits.turn):.4g} degrees per step, "
        f"--max-steps {max_steps}")


def stance_at(a, body, from_frame):
    """(feet, facing) of A's frame ``from_frame`` (default its last): :func:`stepcli.step.plan.stance_of`."""
    frame = stages.check_frame(a, from_frame, a.num_frames - 1, "--from-frame", "A")
    wrot, wpos = kinematics.forward(a.skeleton.parents, a.rotations[frame], a.translations[frame])
    return plan.stance_of(body, a.skeleton, wrot, wpos)


def _point(p) -> str:
    return ",".join(f"{v:.4g}" for v in p)
