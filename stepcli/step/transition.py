"""Section 3: the pipeline for one step, from two standing poses to a transition.

Preprocessing (the paper's steps 1-4): place B on A's support foot, take the
stepping foot's target, adjust B's end pose by IK to land there, read the
COM end from that pose. Generation: foot path and speed (section 4), COM path
and speed (section 5), the starting blend rooted at the support foot and the
per-frame solve (section 6). ``method="blend"`` gives the naive transition
the paper argues against, for comparison.

Everything is in A's world frame and A's file units; times in seconds from
the transition's first frame. No file I/O here: motions in, a motion and
report data out.
"""

import time
from dataclasses import dataclass

import numpy as np

from ..body import com as com_model
from ..body import ik, kinematics, quat
from ..body.motion import Motion
from ..body.skeleton import find_body, foot_heading
from ..errors import StepcliError, UsageError
from . import blend, com_path, foot, params, solve
from . import database
from . import example as example_step

DEFAULT_DURATION = 0.8  # seconds, when neither the user nor an example gives one
REACH_LEGS = 1.3  # longest single step, support ankle to target, in leg lengths
COM_TOLERANCE_M = 0.005  # the solver's promise on the projected COM, metres
REACH_MISS_M = 0.001  # a stepping foot landing farther than this from its target is an error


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


def frame_pose(motion: Motion, frame: int):
    """Local rotations (J, 4) and translations (J, 3) of one frame."""
    return motion.rotations[frame], motion.translations[frame]


def pose_world(parents, rot, trans):
    """World rotations and positions of one pose (or a batch)."""
    return kinematics.forward(parents, rot, trans)


def toe_point(skeleton, leg, translations):
    """The toe point in the ankle's frame, (3,) file units: the toe joint's offset,
    else the ankle's End Site, else None."""
    if leg.toe is not None:
        return np.asarray(translations[leg.toe], float)
    site = skeleton.end_sites[leg.ankle]
    return None if site is None else np.asarray(site, float)


def _keep_toes_up(skeleton, body, targets, orientations, translations, end_poses) -> dict:
    """Pitch each planned ankle orientation (in ``orientations``, changed in place)
    so its toe stays at or above the floor under it, the lower of its heights in
    the ``end_poses`` [(world_rot, world_pos), ...]; returns {side: largest pitch, radians}."""
    pitch = {}
    for side, leg in body.legs.items():
        tip = toe_point(skeleton, leg, translations)
        if tip is None:
            continue
        floor = min(pos[leg.ankle, body.up_axis] + quat.rotate(rot[leg.ankle], tip)[body.up_axis]
                    for rot, pos in end_poses)
        orientations[side], pitch[side] = foot.toes_above(targets[side], orientations[side], tip, floor,
                                                          body.up_axis)
    return pitch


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


def _mover(skeleton, body) -> int:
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


def _com_speed(com_ground, frame, direction, frame_time, toward_end: bool) -> float:
    """COM speed (file units/s) along ``direction`` at ``frame``, one-sided difference."""
    n = len(com_ground)
    if n < 2:
        return 0.0
    i, j = (frame - 1, frame) if (toward_end and frame > 0) or frame == n - 1 else (frame, frame + 1)
    v = (com_ground[j] - com_ground[i]) / frame_time
    return max(float(np.dot(v, direction)), 0.0)


def _choose_stepping_foot(request, body, a_pos, b_pos) -> tuple:
    """(stepping side, how it was chosen)."""
    if request.stepping_foot in ("left", "right"):
        return request.stepping_foot, "given"
    moved = {
        side: float(np.linalg.norm(body.ground(b_pos[leg.ankle] - a_pos[leg.ankle])))
        for side, leg in body.legs.items()
    }
    side = max(moved, key=moved.get)
    return side, f"auto: the {side} ankle moves {moved[side]:.4g} between A and B, the other {min(moved.values()):.4g}"


def select_example(db, body, skeleton, a_wrot, a_wpos, support, stepping, target):
    """The database example nearest the requested step, ready for the pipeline
    (section 7: nearest by the target relative to the support foot, in leg lengths)."""
    query = database.relative_target(body, a_wrot, a_wpos, support, target, skeleton)
    chosen, distance = database.select(db, stepping, query, skeleton.signature())
    motion = database.example_motion(db, chosen)
    info = {"name": chosen.name, "source": chosen.source, "source_frames": chosen.source_frames,
            "mirrored": chosen.mirrored, "relative_target": chosen.relative_target,
            "query": query, "distance_leg_lengths": distance,
            "same_skeleton": chosen.signature == skeleton.signature()}
    example_body = find_body(motion, units=chosen.metres_per_unit)
    return example_step.ExampleUse(motion, example_body, tuple(chosen.timings), chosen.side, info)


def estimate_timings(model, duration: float, distance: float, leg_length: float) -> tuple:
    """(t0, t1, t2, t3) without an example: swing time from the step length, the
    rest of the transition split by the model's push-off share."""
    swing = model.swing_time[0] + model.swing_time[1] * distance / leg_length
    swing = float(np.clip(swing, 0.2 * duration, 0.7 * duration))
    t1 = model.push_share * (duration - swing)
    return (0.0, t1, t1 + swing, duration)


def transition(a: Motion, b: Motion, body, request: Request) -> tuple:
    """Synthesise the transition from A's frame I to B's frame J.

    ``body`` is A's :class:`~stepcli.body.skeleton.Body` (B must share A's skeleton).
    Returns (Motion of round(duration / frame_time) + 1 frames in A's world and
    channel layout, report dict).
    """
    clock = time.perf_counter()
    skeleton = a.skeleton
    if b.skeleton.names != skeleton.names or not np.array_equal(b.skeleton.parents, skeleton.parents):
        raise StepcliError("A and B have different skeletons (joint names or hierarchy differ)")
    parents = skeleton.parents
    frame_i = check_frame(a, request.from_frame, a.num_frames - 1, "--from-frame", "A")
    frame_j = check_frame(b, request.to_frame, 0, "--to-frame", "B")
    model = request.model
    example = request.example if request.method == "step" else None

    a_rot, a_trans = frame_pose(a, frame_i)
    a_wrot, a_wpos = pose_world(parents, a_rot, a_trans)
    b_wrot0, b_wpos0 = pose_world(parents, *frame_pose(b, frame_j))
    stepping, chosen = _choose_stepping_foot(request, body, a_wpos, b_wpos0)
    support = "left" if stepping == "right" else "right"
    s_leg, f_leg = body.legs[support], body.legs[stepping]

    # Place B: its support foot onto A's, in position and heading (request.method
    # "blend" instead aligns B's root, as a naive global transition would).
    if request.method == "blend":
        yaw = _yaw_between(_root_heading(body, skeleton, b_wrot0, b_wpos0), _root_heading(body, skeleton, a_wrot, a_wpos))
        pivot = b_wpos0[_mover(skeleton, body)].copy()
        dest = a_wpos[_mover(skeleton, body)].copy()
        dest[body.up_axis] = pivot[body.up_axis]
    elif request.method == "step":
        yaw = 0.0 if request.pivot else _yaw_between(foot_heading(body, b_wrot0, b_wpos0, support, skeleton),
                                                     foot_heading(body, a_wrot, a_wpos, support, skeleton))
        # Floor-plane translation only: the support ankle keeps each clip's own
        # height and rises or sinks between them (a heel lift is not a slide).
        pivot, dest = b_wpos0[s_leg.ankle], a_wpos[s_leg.ankle].copy()
        dest[body.up_axis] = pivot[body.up_axis]
    else:
        raise UsageError(f"--method must be 'step' or 'blend', not '{request.method}'")
    placed = place(b, body, yaw, pivot, dest)
    b_rot, b_trans = frame_pose(placed, frame_j)
    b_wrot, b_wpos = pose_world(parents, b_rot, b_trans)

    # The stepping foot's target; B's end pose adjusted by IK to land on it.
    start_foot = a_wpos[f_leg.ankle]
    if request.target is None:
        target = b_wpos[f_leg.ankle].copy()
    else:
        target = body.from_ground(np.asarray(request.target, float), b_wpos[f_leg.ankle, body.up_axis])
    reach = float(np.linalg.norm(body.ground(target - a_wpos[s_leg.ankle])))
    if request.method == "step" and reach > REACH_LEGS * body.leg_length:
        raise StepcliError(
            f"the target is {reach:.4g} {body.unit} units from the {support} (support) ankle; "
            f"one step reaches at most {REACH_LEGS * body.leg_length:.4g} ({REACH_LEGS} leg lengths)"
        )
    if example is None and request.database is not None and request.method == "step":
        example = select_example(request.database, body, skeleton, a_wrot, a_wpos, support, stepping, target)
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
    mover = _mover(skeleton, body)
    forward = body.from_ground(_root_heading(body, skeleton, a_wrot, a_wpos), 0.0)
    hinges = knee_hinges(a, b, frame_i, frame_j, body, forward)
    max_len = solve.max_leg_lengths(parents, [(a_rot, a_trans), (b_rot, b_trans)], body)
    end = _adjust_end_pose(parents, b_rot, b_trans, b_wrot, b_wpos, body, mover, support, stepping,
                           target, hinges, max_len)
    b_rot, b_trans = end["rotations"], end["translations"]
    b_wrot, b_wpos = pose_world(parents, b_rot, b_trans)

    step_distance = float(np.linalg.norm(body.ground(target - start_foot)))
    if request.timings:
        timings, timing_source = (0.0, *request.timings, duration), "given"
    elif example is not None:
        timings = example_step.warp(example, duration, times)[0]
        timing_source = f"example {example.info.get('name')}, time-warped to {duration:.4g} s"
    else:
        timings = estimate_timings(model, duration, step_distance, body.leg_length)
        timing_source = "estimated"
    example_index = None if example is None else example_step.warp(example, duration, times, timings)[1]
    timings = tuple(float(t) for t in np.clip(timings, 0.0, duration))
    weights = blend.ease(times / duration)
    example_info = None

    cmodel = com_model.segment_model(skeleton, body)
    com_fn = lambda wp, wr: com_model.from_world(cmodel, wp, wr)  # noqa: E731
    com_a = com_fn(a_wpos, a_wrot)
    com_b = com_fn(b_wpos, b_wrot)
    support_pos = a_wpos[s_leg.ankle]
    support_path = support_pos + np.outer(weights, (b_wpos[s_leg.ankle] - support_pos) * body.up)

    if request.method == "blend":
        rot, trans = blend.naive_blend(a_rot, a_trans, b_rot, b_trans, weights)
        desired_foot = desired_com = None
        solved = None
        wrot, wpos = pose_world(parents, rot, trans)
        plan = {"timings": timings}
    else:
        foot_plan = foot.plan(start_foot, target, times, model, duration, timings, body.up_axis,
                              body.leg_length)
        com_plan = _plan_com(a, placed, frame_i, frame_j, body, com_a, com_b, support_pos, times,
                             timings, model, cmodel)
        if example is None:
            ref_rot = np.broadcast_to(b_rot, (frames,) + b_rot.shape)
            ref_trans = np.broadcast_to(b_trans, (frames,) + b_trans.shape)
        else:
            ref_rot, ref_trans, matched = example_step.reference(example, skeleton, b_rot, b_trans, example_index,
                                                                 start_rot=a_rot)
            example_info = {**example.info, "joints_from_example": len(matched),
                            "profiles_from_example": model.name != "paper"}
            if model.name != "paper":  # the paper keeps its idealised models with examples too
                foot_plan = example_step.follow_foot(foot_plan, example, example_index, start_foot, target,
                                                     body.up_axis, body.leg_length, times)
                com_plan = example_step.follow_com(com_plan, example, example_index, body.ground(com_a),
                                                   body.ground(com_b), times)
        foot_plan["position"], foot_plan["detour"] = foot.detour(
            foot_plan["position"], foot_plan["progress"], start_foot, target, support_pos, body.up_axis,
            foot.DETOUR_LEGS * body.leg_length)
        rot, trans = blend.rooted_blend(parents, ref_rot, ref_trans, a_rot, a_trans, b_rot, b_trans,
                                        weights, mover, s_leg.ankle, support_path)
        blend_world = pose_world(parents, rot, trans)
        blend_wrot = blend_world[0]
        targets = {support: support_path, stepping: foot_plan["position"]}
        orientations = {support: blend_wrot[:, s_leg.ankle], stepping: blend_wrot[:, f_leg.ankle]}
        toe_pitch = _keep_toes_up(skeleton, body, targets, orientations, a_trans,
                                  [(a_wrot, a_wpos), (b_wrot, b_wpos)])
        tolerance = COM_TOLERANCE_M / body.metres_per_unit
        solved = solve.solve(parents=parents, rotations=rot, translations=trans, body=body, mover=mover,
                             targets=targets, orientations=orientations, com_targets=com_plan["position"],
                             com_fn=com_fn, hinges=hinges, tolerance=tolerance, max_len=max_len,
                             com_rotations=cmodel.site_joints, base=blend_world)
        miss = float(solved.reach_error[-1]) * body.metres_per_unit
        if miss > REACH_MISS_M:
            raise StepcliError(
                f"the {stepping} foot cannot reach the target from B's end pose: it lands "
                f"{miss * 1000:.0f} mm short (is B's frame {frame_j} a standing pose? bring the target closer)")
        rot, trans = solved.rotations, solved.translations
        wrot, wpos = solved.world_rot, solved.world_pos
        desired_foot, desired_com = foot_plan["position"], com_plan["position"]
        foot_plan["toe_pitch_deg"] = {side: float(np.degrees(angle)) for side, angle in toe_pitch.items()}
        plan = {"foot": foot_plan, "com": com_plan, "timings": timings}

    motion = Motion(skeleton, quat.normalize(rot), trans, a.frame_time)
    achieved_com = body.ground(com_fn(wpos, wrot))
    report = {
        "method": request.method,
        "model": model.name if request.method == "step" else None,
        "frames": {"a": frame_i, "b": frame_j, "count": frames},
        "frame_time": a.frame_time,
        "duration": duration,
        "stepping_foot": stepping,
        "support_foot": support,
        "stepping_foot_choice": chosen,
        "target": target,
        "start_foot": start_foot,
        "support_position": support_pos,
        "placement": {"yaw_deg": float(np.degrees(yaw)), "pivot": pivot, "destination": dest},
        "end_pose_adjustment": {"pelvis_shift": end["shift"], "lowering": end["lowering"]},
        "plan": plan,
        "desired_foot": desired_foot,
        "desired_com": desired_com,
        "achieved_foot": wpos[:, f_leg.ankle],
        "achieved_support": wpos[:, s_leg.ankle],
        "achieved_com": achieved_com,
        "solve": None if solved is None else solved.as_dict(),
        "example": example_info,
        "timing_source": timing_source,
        "placed_b": placed,
        "seconds": time.perf_counter() - clock,
    }
    return motion, report


def _root_heading(body, skeleton, world_rot, world_pos) -> np.ndarray:
    """Floor-plane facing of the body: perpendicular to the right-to-left hip line,
    on the side the feet point to."""
    left, right = body.legs["left"], body.legs["right"]
    across = body.ground(world_pos[left.hip] - world_pos[right.hip])
    face = np.array([-across[1], across[0]])
    face /= max(np.linalg.norm(face), 1e-12)
    toes = sum(foot_heading(body, world_rot, world_pos, side, skeleton) for side in body.legs)
    return -face if np.dot(face, toes) < 0 else face


HINGE_WINDOW_S = 2.0  # seconds of A before I and of B after J searched for a bent knee


def knee_hinges(a, b, frame_i, frame_j, body, forward) -> dict:
    """Each knee's hinge axis in its hip's frame, from the poses of A before I and
    B after J (the most bent knee there); see :func:`stepcli.body.ik.hinge_axis`."""
    span_a = max(0, frame_i - int(round(HINGE_WINDOW_S / a.frame_time)))
    span_b = min(b.num_frames, frame_j + int(round(HINGE_WINDOW_S / b.frame_time)) + 1)
    rot = np.concatenate([a.rotations[span_a:frame_i + 1], b.rotations[frame_j:span_b]])
    trans = np.concatenate([a.translations[span_a:frame_i + 1], b.translations[frame_j:span_b]])
    fallback = np.cross(forward, -body.up)
    return {side: ik.hinge_axis(a.skeleton.parents, rot, trans, leg, fallback) for side, leg in body.legs.items()}


def _adjust_end_pose(parents, rot, trans, wrot, wpos, body, mover, support, stepping, target, hinges,
                     max_len):
    """B's end pose with the stepping ankle moved onto ``target``: the pelvis shifts
    half the foot's floor displacement (keeping the body between the feet), then
    both legs are re-solved by IK and the pelvis lowered if a leg would overstretch."""
    s_leg, f_leg = body.legs[support], body.legs[stepping]
    shift = 0.5 * body.ground(target - wpos[f_leg.ankle])
    out = solve.pose_with_offset(
        parents=parents, rotations=rot[None], translations=trans[None], offset=shift[None], body=body,
        mover=mover, targets={support: wpos[s_leg.ankle][None], stepping: target[None]},
        orientations={support: wrot[s_leg.ankle][None], stepping: wrot[f_leg.ankle][None]},
        max_len=max_len, hinges=hinges,
    )
    return {"rotations": out.rotations[0], "translations": out.translations[0], "shift": shift,
            "lowering": float(out.lowering[0])}


def _plan_com(a, placed_b, frame_i, frame_j, body, com_a, com_b, support_pos, times, timings, model, cmodel):
    """The desired projected COM: Bezier path, three-phase speed, end speeds per the model."""
    start, end = body.ground(com_a), body.ground(com_b)
    support = body.ground(support_pos)
    control = com_path.control_point(start, end, support, model.com_bend)
    tangent_start = control - start
    tangent_end = end - control
    v_start = v_end = 0.0
    if model.end_velocities:
        for motion, frame, tangent, at_end in ((a, frame_i, tangent_start, True), (placed_b, frame_j, tangent_end, False)):
            norm = np.linalg.norm(tangent)
            if norm < 1e-9:
                continue
            lo, hi = max(frame - 1, 0), min(frame + 2, motion.num_frames)
            window = motion.frames(slice(lo, hi))
            wr, wp = kinematics.motion_forward(window)
            ground = body.ground(com_model.from_world(cmodel, wp, wr))
            speed = _com_speed(ground, frame - lo, tangent / norm, motion.frame_time, at_end)
            if at_end:
                v_start = speed
            else:
                v_end = speed
    # The lean at lift-off: the COM where uniform progress would put it by t1.
    _, cum = com_path.arc_length(start, control, end)
    at_lift = com_path.point_at_distance(start, control, end, cum[-1] * timings[1] / timings[3])
    com_lift = body.from_ground(at_lift, com_a[body.up_axis])
    gravity = params.GRAVITY_M_S2 / body.metres_per_unit
    m2, theta = com_path.lean_slope(support_pos, com_lift, body.up_axis, gravity, model.free_fall_gain)
    out = com_path.plan(start, end, support, times, timings, model, v_start, v_end, m2)
    out.update({"theta": theta, "m2_model": m2, "v_start": v_start, "v_end": v_end})
    return out
