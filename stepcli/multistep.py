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
:mod:`stepcli.step.plan`; times seconds.
"""

import numpy as np

from . import io, limits, report
from .body import com as com_model
from .body import kinematics, quat
from .body.skeleton import find_body
from .concat import concatenate
from .errors import StepcliError, UsageError
from .io import atomic
from .step import blend, params, plan
from .step import transition as step_transition


def one_frame(motion, frame: int):
    """Frame ``frame`` of ``motion`` as a one-frame Motion (a pose held still)."""
    return motion.frames(slice(frame, frame + 1 if frame != -1 else None))


def turned_end(pose, body, stepping: str, turn: float, foot_turn: float):
    """B_k from a one-frame ``pose``: the body, support foot included, turned by
    ``turn`` radians about the support ankle (the support foot pivots), and the
    stepping foot turned by ``foot_turn`` from its own orientation (so it lands
    facing the turned body)."""
    support = "left" if stepping == "right" else "right"
    parents = pose.skeleton.parents
    _, world_pos = kinematics.motion_forward(pose)
    pivot = world_pos[0, body.legs[support].ankle]
    turned = step_transition.place(pose, body, turn, pivot, pivot)
    turned_rot, _ = kinematics.motion_forward(turned)
    foot_rot, _ = kinematics.motion_forward(step_transition.place(pose, body, foot_turn, pivot, pivot))
    rot = turned.rotations.copy()
    ankle = body.legs[stepping].ankle
    rot[0, ankle] = quat.mul(quat.inv(turned_rot[0, parents[ankle]]), foot_rot[0, ankle])
    return turned.edited(rotations=rot)


def chain(a, body, prints: list, durations: list, timings: list | None = None, *, from_frame=None,
          end=None, end_frame=None, model=params.PAPER, database=None) -> tuple:
    """Synthesise one step per footprint from A's frame ``from_frame`` (default last).

    prints: [plan.Footprint]; durations: seconds per step; timings: optional
    [(t1, t2)] lift-off and landing seconds from each step's start. end: a
    Motion whose frame ``end_frame`` (default first) the last step goes into.
    database: a step Database each step takes its nearest example from, or None.
    Returns (Motion, [transition result per step], seam frame indices (N+1,)
    of each step's first frame and the last frame, in the output).
    """
    frame_i = step_transition.check_frame(a, from_frame, a.num_frames - 1, "--from-frame", "A")
    wrot, wpos = kinematics.forward(a.skeleton.parents, a.rotations[frame_i], a.translations[frame_i])
    _, facing = plan.stance_of(body, a.skeleton, wrot, wpos)
    foot_facing = {side: facing for side in plan.SIDES}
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
        request = step_transition.Request(
            from_frame=start_frame, to_frame=b_frame, target=tuple(float(v) for v in fp.position),
            duration=durations[k], stepping_foot=fp.side, method="step", model=model,
            timings=None if timings is None else tuple(timings[k]), database=database,
            pivot=not (last and end is not None),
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
        support = body.legs["left" if side == "right" else "right"].ankle
        ankle = body.ground(world_pos[seams[k]:seams[k + 1] + 1, support])
        slides.append(float(np.linalg.norm(ankle - ankle[0], axis=-1).max()))
    inside = np.setdiff1d(np.arange(1, len(com) - 1), inner) - 1
    return {
        "support_slide": slides,
        "com_velocity_jump": [float(change[s - 1]) for s in inner],
        "max_com_velocity_change_inside": float(change[inside].max()) if inside.size else 0.0,
        "com": com,
    }


def build_report(a, motion, body, prints, durations, results, seams, inputs: dict, source: str,
                 include_timing: bool = False) -> dict:
    """The report: the plan, one transition report per step, seam checks and a summary."""
    sections = [report.build(r, body, {}, include_timing=include_timing) for r in results]
    checks = measure(motion, body, seams, [fp.side for fp in prints])
    mm = 1000.0 * body.metres_per_unit
    summary = {
        "steps": len(prints),
        "frames": motion.num_frames,
        "max_support_foot_slide": max(checks["support_slide"]),
        "max_final_foot_error": max(s["summary"]["final_foot_error"] for s in sections),
        "max_com_error": max(s["summary"]["max_com_error"] for s in sections),
        "max_seam_com_velocity_jump": max(checks["com_velocity_jump"], default=0.0),
        "max_com_velocity_change_inside": checks["max_com_velocity_change_inside"],
        "com_converged": all(s["summary"]["com_converged"] for s in sections),
    }
    last = sections[-1]["summary"]
    out = {
        "schema_version": report.SCHEMA_VERSION,
        "tool": "stepcli",
        "kind": "steps",
        "inputs": inputs,
        "units": sections[0]["units"],
        "plan": {"source": source, "footprints": [fp.as_dict() for fp in prints], "durations": durations,
                 "seam_frames": seams},
        # "chosen" and the one-step summary keys keep one-step readers (the CLI's line) working:
        # they describe the sequence as one move of the last stepping foot.
        "chosen": {"method": "step", "model": sections[0]["chosen"]["model"], "stepping_foot": prints[-1].side,
                   "target": prints[-1].position, "start_foot": _start_foot(a, body, results[0], prints[-1].side),
                   "duration": (motion.num_frames - 1) * motion.frame_time, "example": None,
                   "frames": {"count": motion.num_frames}},
        "summary": {**summary, **{k: last[k] for k in ("final_foot_error", "max_com_error")},
                    "support_foot_slide": summary["max_support_foot_slide"]},
        "summary_mm": {k: summary[k] * mm for k in ("max_support_foot_slide", "max_final_foot_error",
                                                     "max_com_error")}
        | {"support_foot_slide": summary["max_support_foot_slide"] * mm,
           "final_foot_error": last["final_foot_error"] * mm, "max_com_error": summary["max_com_error"] * mm},
        "summary_m_per_s": {k: summary[k] * body.metres_per_unit for k in (
            "max_seam_com_velocity_jump", "max_com_velocity_change_inside")},
        "seams": [{"frame": int(f), "com_velocity_jump": v} for f, v in zip(seams[1:-1], checks["com_velocity_jump"])],
        "warnings": [w for s in sections for w in s["warnings"]],
        "steps": sections,
    }
    return report._clean(out)


def steps(a, prints: list, *, durations=None, timings=None, from_frame=None, end=None, end_frame=None,
          model="fitted", body=None, inputs=None, include_timing=False, source="given", database=None) -> tuple:
    """The `stepcli steps` library call for a footprint list: (Motion, report,
    [transition result per step]); model: "fitted", "paper" or a params.Model."""
    body = find_body(a) if body is None else body
    durations = [step_transition.DEFAULT_DURATION] * len(prints) if durations is None else list(durations)
    if len(durations) != len(prints) or (timings is not None and len(timings) != len(prints)):
        raise UsageError(f"give one duration (and timing) per footprint ({len(prints)})")
    limits.check_steps(len(prints), "--footprints")
    for d in durations:
        limits.check_duration(d, a.frame_time, "--durations")
    limits.check_frames(sum(durations) / a.frame_time + 1, "the steps together", a.frame_time)
    motion, results, seams = chain(a, body, prints, durations, timings, from_frame=from_frame, end=end,
                                   end_frame=end_frame, model=_model(model), database=database)
    rep = build_report(a, motion, body, prints, durations, results, seams, inputs or {}, source, include_timing)
    return motion, rep, results


def needs_plan(a, body, request, facing) -> bool:
    """Whether a transition request needs several steps: a facing to reach, or a
    target beyond one step's reach from the support ankle at A's frame I."""
    if request.method != "step" or (request.target is None and facing is None):
        return False
    if facing is not None:
        return True
    feet, _ = _stance(a, body, request.from_frame)
    return plan.beyond_reach(feet, request.target, request.stepping_foot, body.leg_length)


def transition_far(a, b, body, request, *, facing=None, max_steps=plan.MAX_STEPS, inputs=None,
                   include_timing=False, concat=False) -> tuple:
    """A transition whose target is beyond one step, or with a turn: a planned
    footprint sequence, the last step into B's stance at ``request.to_frame``.

    facing: the final body facing in degrees (A's world) or None (A's).
    Each step lasts ``request.duration`` (default 0.8 s) and moves a foot at
    most the database's longest example step (without one, ``plan.TRAVEL_LEGS``
    leg lengths). Returns (Motion, report).
    """
    feet, facing_now = _stance(a, body, request.from_frame)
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
    prints = min(options, key=lambda o: o[:3])[3]
    duration = step_transition.DEFAULT_DURATION if request.duration is None else request.duration
    motion, rep, results = steps(
        a, prints, durations=[duration] * len(prints), from_frame=request.from_frame, end=b,
        end_frame=request.to_frame, model=request.model, body=body, inputs=inputs,
        include_timing=include_timing, database=db, source=f"planned: at most {limits.travel:.4g} units and "
        f"{np.degrees(limits.turn):.4g} degrees per step, --max-steps {max_steps}",
    )
    if concat:
        frame_i = results[0]["frames"]["a"]
        motion = concatenate(a, frame_i, motion, results[-1]["placed_b"], results[-1]["frames"]["b"])
        rep["concat"] = {"transition_first_frame": frame_i, "total_frames": motion.num_frames}
    return motion, rep


def steps_files(a_path, output, report_path, footprints: str, *, durations=None, timings=None,
                end_path=None, end_frame=None, joint_map=None, up=None, units=None, **options) -> dict:
    """Read A (and B), run :func:`steps`, write the clip and report; returns the report.
    Nothing is written unless every step succeeds."""
    from .api import body_of, check_outputs, check_writes  # api imports this module

    prints = plan.parse_footprints(footprints)
    check_writes({"A": a_path, "--end": end_path, "--joint-map": joint_map},
                 {"-o": output, "--report": report_path})
    check_outputs(output, report_path)
    a = io.load(a_path)
    body = body_of(a, joint_map, up, units)
    end = None if end_path is None else io.load(end_path)
    inputs = {"a": str(a_path), "end": None if end_path is None else str(end_path), "footprints": footprints,
              "durations": durations, "timings": timings, **options}
    motion, rep, _ = steps(
        a, prints, durations=plan.parse_numbers(durations, len(prints), "--durations",
                                                step_transition.DEFAULT_DURATION),
        timings=plan.parse_timings(timings, len(prints)), end=end, end_frame=end_frame, body=body,
        inputs=inputs, **options)
    with atomic.Transaction() as t:  # both written, or neither
        t.write_bytes(output, io.encode(motion, output))
        if report_path is not None:
            t.write_text(report_path, report.dumps(rep))
    return rep


def _stance(a, body, from_frame):
    frame = step_transition.check_frame(a, from_frame, a.num_frames - 1, "--from-frame", "A")
    wrot, wpos = kinematics.forward(a.skeleton.parents, a.rotations[frame], a.translations[frame])
    return plan.stance_of(body, a.skeleton, wrot, wpos)


def _start_foot(a, body, first, side):
    """The ``side`` ankle's floor point at A's frame I."""
    frame = first["frames"]["a"]
    _, pos = kinematics.forward(a.skeleton.parents, a.rotations[frame], a.translations[frame])
    return body.ground(pos[body.legs[side].ankle])


def _model(model):
    return model if isinstance(model, params.Model) else params.model(model)


def _point(p) -> str:
    return ",".join(f"{v:.4g}" for v in p)
