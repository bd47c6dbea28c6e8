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
from ..body import ik, kinematics, quat
from ..body.motion import Motion
from ..body.skeleton import find_body, joint_map_of
from ..errors import StepcliError
from . import blend, com_path, database, foot, params, solve, swing
from . import example as example_step
from .placement import Placement, contact_offset, contact_points, floor_of, place_b
from .stages import (Goal, Pose, Request, check_frame, forward_cosine, frame_pose, mover_of, pose_of, root_heading,
                     toe_point)
from .timing import Timing, plan_timing

REACH_LEGS = 1.3  # longest single step, support ankle to target, in leg lengths
COM_TOLERANCE_M = 0.005  # the solver's promise on the projected COM, metres
REACH_MISS_M = 0.001  # a stepping foot landing farther than this from its target is an error
PATH_MISS_M = 0.01  # ... and a foot farther than this from its path on any frame (held-out steps: under 3 mm)
HINGE_WINDOW_S = 2.0  # seconds of A before I and of B after J searched for a bent knee
HANDOVER_S = 0.2  # seconds after A and before B over which the foot and COM plans take over from the blend
SWING_HANDOVER_S = 0.1  # ... and the swing model's heights (at most a quarter of the transition)


# ---- stage 2: the target, the example and B's end pose ----------------------------------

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


# ---- stage 4: paths ---------------------------------------------------------------------

@dataclass(frozen=True)
class Paths:
    """Stage 4: the stepping foot's plan (:class:`~stepcli.step.foot.FootPlan`), the
    projected COM's (``BezierPlan`` or ``PendulumPlan``), the support foot's
    (:class:`~stepcli.step.blend.SupportPlan`), the starting blend rooted at the support
    foot (local ``rotations`` (F, J, 4) and ``translations`` (F, J, 3); its reference is
    B's end pose held), and the stepping foot's heights (:class:`~stepcli.step.swing.SwingPlan`,
    None for the paper's bump)."""

    foot: foot.FootPlan
    com: object
    support: blend.SupportPlan
    rotations: np.ndarray
    translations: np.ndarray
    heights: swing.SwingPlan | None = None


def plan_paths(a, body, model, frame_i, frame_j, start: Pose, placement: Placement, goal: Goal,
               timing: Timing, peel_inside: bool = False) -> Paths:
    """Stage 4: the stepping foot's path and speed, the support foot's pivot, the starting
    blend rooted at the support foot, and the projected COM's path and speed."""
    skeleton = a.skeleton
    parents = skeleton.parents
    s_leg = body.legs[placement.support]
    end, times, duration, example = goal.end, timing.times, timing.duration, goal.example
    frames = len(times)
    vel_a, vel_b = placement.seams

    swing_plan = (plan_swing(a, body, model, frame_i, frame_j, start, placement, goal, timing, peel_inside)
                  if model.swing_ankle else None)
    foot_plan = foot.plan(goal.start, goal.target, times, model, duration, timing.timings, body.up_axis,
                          body.leg_length, end_speeds=timing.foot_speeds, end_drifts=timing.foot_drifts,
                          height=None if swing_plan is None else swing_plan.ankle)
    # The blend's reference: B's end pose held (an example's joint angles measured worse: example.py).
    ref_rot = np.broadcast_to(end.rot, (frames,) + end.rot.shape)
    ref_trans = np.broadcast_to(end.trans, (frames,) + end.trans.shape)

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
                                             body.up_axis, times)
        com_plan = example_step.follow_com(com_plan, example, timing.example_index, times)
    position, bend = foot.detour(foot_plan.position, foot_plan.progress, goal.start, goal.target,
                                 start.world_pos[ankle], body.up_axis, foot.DETOUR_LEGS * body.leg_length)
    foot_plan = replace(foot_plan, position=position, detour=bend)
    if model.seams:
        foot_plan, com_plan, swing_plan = hand_over(a.skeleton, body, placement, rot, trans, foot_plan, com_plan,
                                                    swing_plan, times, duration)
    return Paths(foot_plan, com_plan, support, rot, trans, swing_plan)


def plan_swing(a, body, model, frame_i, frame_j, start: Pose, placement: Placement, goal: Goal,
               timing: Timing, peel_inside: bool = False) -> swing.SwingPlan:
    """The stepping foot's ankle and toe heights (:mod:`stepcli.step.swing`) from A's pose to
    B's end pose, leaving and reaching their vertical speeds at the seams, clear of A's floor:
    the database example's own lifts where there is one, else the model's, lifted as much as
    the actor's own steps in A before I and B after J lift (:func:`swing.style`)."""
    leg, up = body.legs[placement.stepping], body.up_axis
    tip = toe_point(a.skeleton, leg, start.trans)
    floor = floor_of(a, frame_i, body, "before")
    ankle = swing.PointSeams((start.world_pos[leg.ankle, up], goal.end.world_pos[leg.ankle, up]), timing.foot_rises,
                             float(floor[0]))
    toe = None if tip is None else swing.PointSeams(
        tuple((p.world_pos[leg.ankle] + quat.rotate(p.world_rot[leg.ankle], tip))[up] for p in (start, goal.end)),
        timing.toe_rises, float(floor[1]))
    forward = forward_cosine(body, a.skeleton, placement.stepping, start.world_rot, start.world_pos, goal.target)
    common = dict(times=timing.times, duration=timing.duration, timings=timing.timings, model=model,
                  distance_legs=goal.distance / body.leg_length, forward=forward, leg_length=body.leg_length,
                  ankle=ankle, toe=toe)
    example = goal.example
    if example is not None:
        return swing.plan(example=(swing.observe_example(example), timing.example_index), **common)
    span_a, span_b = (int(round(swing.STYLE_SPAN_S / m.frame_time)) for m in (a, placement.b))
    scales, seen = swing.style(model, [(a, max(frame_i - span_a, 0), frame_i),
                                       (placement.b, frame_j, min(frame_j + span_b, placement.b.num_frames - 1))],
                               body)
    return swing.plan(scales=scales, steps_seen=seen, peel_inside=peel_inside, **common)


def hand_over(skeleton, body, placement, rot, trans, foot_plan, com_plan, heights, times, duration):
    """The stepping foot's and the COM's plans starting on the blend and handing over to the
    models within HANDOVER_S of each seam (smoothstep), so the legs' IK and the pelvis solve
    change nothing at the seams: the blend there continues A's and B's own motion, and a near
    straight leg would turn a few millimetres of difference into a knee jump. The swing
    model's ``heights`` (a :class:`~stepcli.step.swing.SwingPlan`, or None) already leave A and
    reach B at their own heights and vertical speeds, so the foot's and the toe's heights are
    handed over within SWING_HANDOVER_S only (a short window's swing lies wholly within
    HANDOVER_S of a seam), by a quintic ease: the blend's vertical accelerations at the seams,
    which a knee would turn into a jump of its angular velocity, are kept too.
    Returns (foot plan, COM plan, heights)."""
    world_rot, world_pos = kinematics.forward(skeleton.parents, rot, trans)
    cmodel = com_model.segment_model(skeleton, body)
    blend_com = body.ground(com_model.from_world(cmodel, world_pos, world_rot))
    h = blend.ease(times / HANDOVER_S) * blend.ease((duration - times) / HANDOVER_S)
    leg = body.legs[placement.stepping]
    blend_foot = world_pos[:, leg.ankle]
    position = blend_foot + h[:, None] * (foot_plan.position - blend_foot)
    up = body.up_axis
    # The blend's foot may pass below the floor (it is a blend): no lower than both ends.
    above_ends = lambda z: np.maximum(z, min(z[0], z[-1]))  # noqa: E731
    if heights is None:
        position[:, up] = above_ends(position[:, up])
    else:
        span = min(SWING_HANDOVER_S, 0.25 * duration)
        k = swing.ease(times / span) * swing.ease((duration - times) / span)
        position[:, up] = above_ends(blend_foot[:, up] + k * (heights.ankle - blend_foot[:, up]))
        toe = heights.toe
        if toe is not None:
            tip = np.broadcast_to(toe_point(skeleton, leg, trans[0]), blend_foot.shape)
            blend_toe = (blend_foot + quat.rotate(world_rot[:, leg.ankle], tip))[:, up]
            toe = above_ends(blend_toe + k * (toe - blend_toe))
        heights = replace(heights, ankle=position[:, up], toe=toe)
    com = blend_com + h[:, None] * (com_plan.position - blend_com)

    velocity = (lambda p: np.gradient(p, times, axis=0)) if len(times) > 1 else np.zeros_like
    chord = position[-1] - position[0]
    along = chord / max(float(np.linalg.norm(chord)), 1e-12)
    # The foot's speed is its rate along the start -> target chord (the lift rides on it).
    return (replace(foot_plan, position=position, speed=velocity(position) @ along),
            replace(com_plan, position=com, speed=np.linalg.norm(velocity(com), axis=-1)), heights)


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


def keep_toes_up(skeleton, body, targets, orientations, translations, end_poses, sides) -> dict:
    """Pitch each planned ankle orientation of the feet ``sides`` (in ``orientations``, changed
    in place) so its toe stays at or above the floor under it, the lower of its heights in
    the ``end_poses`` [Pose, ...]; returns {side: largest pitch, radians}."""
    pitch = {}
    for side in sides:
        leg = body.legs[side]
        tip = toe_point(skeleton, leg, translations)
        if tip is None:
            continue
        floor = min(p.world_pos[leg.ankle, body.up_axis] + quat.rotate(p.world_rot[leg.ankle], tip)[body.up_axis]
                    for p in end_poses)
        orientations[side], pitch[side] = swing.toes_above(targets[side], orientations[side], tip, floor,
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
    tip = toe_point(skeleton, f_leg, start.trans)
    planned = paths.heights is not None and tip is not None
    if planned:  # the stepping foot pitched so its toe is at the swing's height: heel-off, toe-off, heel-strike
        orientations[placement.stepping] = swing.pitch_to(orientations[placement.stepping], tip,
                                                          paths.heights.toe - paths.foot.position[:, body.up_axis],
                                                          body.up_axis)
    toe_pitch = keep_toes_up(skeleton, body, targets, orientations, start.trans, [start, end],
                             [placement.support] if planned else list(body.legs))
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
        paths = plan_paths(a, body, model, frame_i, frame_j, start, placement, goal, timing,
                           peel_inside=request.peel_inside)
        synthesis = synthesise(a, body, model, frame_i, frame_j, start, placement, goal, timing, paths)
        paths = replace(paths, foot=replace(paths.foot, toe_pitch_deg={
            side: float(np.degrees(angle)) for side, angle in synthesis.toe_pitch.items()}))

    cmodel = com_model.segment_model(skeleton, body)
    achieved_com = body.ground(com_model.from_world(cmodel, synthesis.world_pos, synthesis.world_rot))
    motion = Motion(skeleton, quat.normalize(synthesis.rotations), synthesis.translations, a.frame_time)
    return motion, Result(request.method, model, frame_i, frame_j, a.frame_time, start, placement, goal, timing,
                          paths, synthesis, achieved_com, time.perf_counter() - clock)
def knee_hinges(a, b, frame_i, frame_j, body, forward) -> dict:
    """Each knee's hinge axis in its hip's frame, from the poses of A before I and
    B after J (the most bent knee there); see :func:`stepcli.body.ik.hinge_axis`."""
    span_a = max(0, frame_i - int(round(HINGE_WINDOW_S / a.frame_time)))
    span_b = min(b.num_frames, frame_j + int(round(HINGE_WINDOW_S / b.frame_time)) + 1)
    rot = np.concatenate([a.rotations[span_a:frame_i + 1], b.rotations[frame_j:span_b]])
    trans = np.concatenate([a.translations[span_a:frame_i + 1], b.translations[frame_j:span_b]])
    fallback = np.cross(forward, -body.up)
    return {side: ik.hinge_axis(a.skeleton.parents, rot, trans, leg, fallback) for side, leg in body.legs.items()}
