"""The JSON report of a transition: schema, building, writing, reading.

The schema is documented in docs/report.md. Numbers are rounded to 6
decimals and keys keep a fixed order, so the same inputs give byte-identical
reports; wall-clock times are included only when asked for, since they
differ from run to run. Positions are A's world coordinates in A's file units.
"""

import json
from dataclasses import dataclass

import numpy as np

from .body import quat
from .errors import StepcliError
from .io import inputs
from .io.atomic import atomic_write_text
from .step import com_path, sequence

SCHEMA_VERSION = 1
LOWERED_NOTE_M = 0.01  # a pelvis lowered more than this (metres) is said
SHORT_STEP_M = 0.01  # a stepping foot moving less than this (metres) takes no step


def _clean(value):
    """JSON-ready copy: arrays to lists, floats rounded to 6 decimals, -0.0 to 0.0."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        if value.dtype.kind == "f":  # the per-frame arrays: one loop, not a call per number
            return _nested([round(v, 6) + 0.0 for v in value.ravel().tolist()], value.shape)
        return _clean(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return round(float(value), 6) + 0.0
    return value


def _nested(flat: list, shape: tuple):
    """The list ``flat`` as nested lists of ``shape`` (what ``tolist`` gives)."""
    if len(shape) <= 1:
        return flat if shape else flat[0]
    step = len(flat) // shape[0] if shape[0] else 0
    return [_nested(flat[i * step:(i + 1) * step], shape[1:]) for i in range(shape[0])]


def _max_norm(a, b):
    if a is None or b is None:
        return None
    return float(np.max(np.linalg.norm(np.asarray(a) - np.asarray(b), axis=-1)))


def summary(result, body) -> dict:
    """Headline errors of a transition (:class:`stepcli.step.transition.Result`), file units unless named."""
    syn, paths = result.synthesis, result.paths
    solved = syn.solved
    support = body.legs[result.placement.support]
    stepping = body.legs[result.placement.stepping]
    # The support foot's slide is that of the point it pivots on (the ankle, or the ball
    # of the foot; a rolling foot's first, then its second from where it comes down): the
    # other points lift or turn about it.
    frames = len(syn.world_pos)
    offsets = np.zeros((frames, 3)) if paths is None else paths.support.offsets
    phases = (0,) if paths is None else paths.support.phases
    pivot = syn.world_pos[:, support.ankle] + quat.rotate(syn.world_rot[:, support.ankle], offsets)
    slide = np.zeros(frames)
    for begin, end in zip(phases, phases[1:] + (frames,)):
        slide[begin:end] = np.linalg.norm(body.ground(pivot[begin:end] - pivot[begin]), axis=-1)
    final = np.linalg.norm(body.ground(syn.world_pos[-1, stepping.ankle] - result.goal.target))
    com = None if paths is None else paths.com
    return {
        "max_stepping_foot_error": None if paths is None else _max_norm(syn.world_pos[:, stepping.ankle],
                                                                          paths.foot.position),
        "final_foot_error": float(final),
        "max_com_error": None if com is None else _max_norm(result.achieved_com, com.position),
        "support_foot_slide": float(slide.max()),
        # The end pose's own lowering (B's pose adjusted for the target) is the transition's too.
        "max_pelvis_lowering": max(result.goal.lowering, 0.0 if solved is None else float(solved["lowering"].max())),
        "max_leg_reach_error": None if solved is None else float(solved["reach_error"].max()),
        "com_clamped": getattr(com, "clamped", None),
        "solver_evaluations": None if solved is None else solved["evaluations"],
        "solver_iterations": None if solved is None else solved["iterations"],
        "com_converged": None if solved is None else solved["converged"],
        "com_unconverged_frames": None if solved is None else list(solved["unconverged"]),
    }


def solve_warnings(result, body) -> list:
    """A warning when the pelvis solve left a frame's COM farther off its path than its tolerance."""
    solved = result.synthesis.solved
    if solved is None or solved["converged"]:
        return []
    frames = list(solved["unconverged"])
    worst = float(solved["com_error"][frames].max()) * body.metres_per_unit * 1000.0
    shown = ", ".join(str(f) for f in frames[:10]) + (f" and {len(frames) - 10} more" if len(frames) > 10 else "")
    return [f"the COM misses its path by up to {worst:.2f} mm, beyond the solver's "
            f"{solved['tolerance'] * body.metres_per_unit * 1000.0:.2g} mm, on frame(s) {shown}: "
            "they keep the closest pose found"]


LENGTH_KEYS = ("max_stepping_foot_error", "final_foot_error", "max_com_error", "support_foot_slide",
               "max_pelvis_lowering", "max_leg_reach_error")


def _in_mm(numbers: dict, metres_per_unit: float) -> dict:
    """The length entries of a summary converted from file units to millimetres."""
    return {k: None if numbers[k] is None else numbers[k] * metres_per_unit * 1000.0 for k in LENGTH_KEYS}


def _com_model(com) -> dict:
    """What the report says of a COM plan (docs/report.md)."""
    if isinstance(com, com_path.PendulumPlan):
        return {"model": "pendulum", "length": com.length, "omega": com.omega, "height": com.height,
                "cop": com.cop, "cop_plan": com.cop_plan, "source": com.source}
    return {"model": "bezier", "D": com.length, "theta_deg": float(np.degrees(com.theta)),
            "m2": com.slopes[1], "m2_model": com.m2_model, "slopes": com.slopes,
            "speeds": com.speeds, "v_start": com.v_start, "v_end": com.v_end,
            "control_point": com.control, "clamped": com.clamped, "source": com.source}


def _placement(result, body) -> dict:
    p = result.placement
    return {"yaw_deg": float(np.degrees(p.yaw)), "pivot": p.pivot, "destination": p.destination,
            "contact": p.contact,
            "candidates": [{"stepping_foot": c.stepping, "yaw_deg": float(np.degrees(c.yaw)),
                            "adjustment": c.adjustment, "weight_shift_leg_lengths": c.weight_shift}
                           for c in p.candidates]}


def build(result, body, inputs: dict, *, warnings=(), model_parameters=None, example=None,
          include_timing: bool = False) -> dict:
    """The report dict of one transition (:class:`stepcli.step.transition.Result`; docs/report.md).

    warnings: lines for the report; model_parameters: the calibration's fields;
    example: what to say of the example used (default the pipeline's record).
    """
    timing, goal, paths, syn = result.timing, result.goal, result.paths, result.synthesis
    stepping = body.legs[result.placement.stepping]
    support = body.legs[result.placement.support]
    t = timing.timings
    chosen = {
        "method": result.method,
        "model": result.model.name if result.method == "step" else None,
        "stepping_foot": result.placement.stepping,
        "support_foot": result.placement.support,
        "stepping_foot_choice": result.placement.choice,
        "stepping_foot_ambiguous": result.placement.ambiguous,
        "target": goal.target,
        "start_foot": goal.start,
        "support_position": result.start.world_pos[support.ankle],
        "duration": timing.duration,
        "frames": {"a": result.frame_i, "b": result.frame_j, "count": result.frames},
        "timings": {"t0": t[0], "t1": t[1], "t2": t[2], "t3": t[3],
                    "source": timing.source},
        "placement": _placement(result, body),
        "end_pose_adjustment": {"pelvis_shift": goal.shift, "lowering": goal.lowering},
        "example": example if example is not None else (None if goal.example is None else {
            **goal.example.info, "profiles_from_example": result.model.name != "paper"}),
    }
    if paths is not None:
        f = paths.foot
        chosen["foot_model"] = {"amplitude": f.amplitude, "window": f.window, "clearance": f.clearance,
                                "distance": f.distance, "end_speeds": f.end_speeds, "detour": f.detour,
                                "toe_pitch_deg": f.toe_pitch_deg, "source": f.source,
                                "swing": None if paths.heights is None else {
                                    "scales": {"ankle": paths.heights.scales[0], "toe": paths.heights.scales[1]},
                                    "steps_seen": paths.heights.steps_seen, "source": paths.heights.source}}
        chosen["com_model"] = _com_model(paths.com)
        support_plan = paths.support
        rolls = len(support_plan.phases) > 1
        chosen["support_model"] = {
            "contact": support_plan.contact, "pivot_offset": support_plan.offsets[0],
            "roll": {"offset": support_plan.offsets[-1], "frame": support_plan.phases[1],
                     "time": float(timing.times[support_plan.phases[1]])} if rolls else None}
    solved = syn.solved
    per_frame = {
        "time": timing.times,
        "desired_foot": None if paths is None else paths.foot.position,
        "achieved_foot": syn.world_pos[:, stepping.ankle],
        "desired_com": None if paths is None else paths.com.position,
        "achieved_com": result.achieved_com,
        "support_foot": syn.world_pos[:, support.ankle],
        "pelvis_offset": None if solved is None else solved["offset"],
        "pelvis_lowering": None if solved is None else solved["lowering"],
        "foot_speed": None if paths is None else paths.foot.speed,
        "com_speed": None if paths is None else paths.com.speed,
    }
    numbers = summary(result, body)
    out = {
        "schema_version": SCHEMA_VERSION,
        "tool": "stepcli",
        "inputs": inputs,
        "units": {"name": body.unit, "metres_per_unit": body.metres_per_unit, "up_axis": "xyz"[body.up_axis],
                  "leg_length": body.leg_length},
        "model_parameters": model_parameters,
        "chosen": chosen,
        "summary": numbers,
        "summary_mm": _in_mm(numbers, body.metres_per_unit),
        "warnings": list(warnings) + solve_warnings(result, body),
        "per_frame": per_frame,
    }
    if include_timing:
        out["timing"] = {"synthesis_seconds": result.seconds}
    return _clean(out)


def build_steps(a, motion, body, prints, durations, results, seams, inputs: dict, source: str,
                include_timing: bool = False, *, flowing: bool = False, durations_from: str = "given") -> dict:
    """The report of a footprint sequence (``stepcli steps``): the plan, one
    transition report per step, seam checks and a summary (docs/report.md).
    flowing: the COM moves on through the inner double stances (step/gait.py) rather than
    stopping; durations_from: "given", "gait" (the fitted gait's windows) or "default"."""
    sections = [build(r, body, {}, include_timing=include_timing) for r in results]
    checks = sequence.measure(motion, body, seams, [fp.side for fp in prints])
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
        "schema_version": SCHEMA_VERSION,
        "tool": "stepcli",
        "kind": "steps",
        "inputs": inputs,
        "units": sections[0]["units"],
        "plan": {"source": source, "footprints": [fp.as_dict() for fp in prints], "durations": durations,
                 "durations_from": durations_from, "flowing": flowing, "seam_frames": seams},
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
    return _clean(out)


def concat_section(frame_i: int, transition_frames: int, total_frames: int, carry, seams: dict) -> dict:
    """A report's ``concat`` (docs/report.md): where A, the transition and B lie in the joined
    clip, how B was carried (:class:`stepcli.concat.Carry`) and the seam checks ``seams``
    ({"b_start", "b_end"}: :func:`stepcli.concat.seam_check`)."""
    return _clean({
        "transition_first_frame": frame_i, "transition_frames": transition_frames, "total_frames": total_frames,
        "b_first_frame": frame_i + transition_frames, "b_frames": carry.motion.num_frames,
        "carry": {"foot_offsets": {side: float(np.linalg.norm(v)) for side, v in carry.offsets.items()},
                  "stepping_foot_held_frames": carry.held, "b_own_frames": carry.own},
        "seams": seams,
    })


def _start_foot(a, body, first, side):
    """The ``side`` ankle's floor point at A's frame I."""
    return body.ground(first.start.world_pos[body.legs[side].ankle])


@dataclass(frozen=True)
class Note:
    """Something a report's headline errors do not show: ``short`` for the
    one-line summary, ``text`` (one line) for the report's ``warnings``."""

    short: str
    text: str


def notes(rep: dict, duration_given: bool) -> list:
    """What one transition's report (as :func:`build` makes it, with
    ``chosen.example.licence`` when the database has one) must say beside its
    near-zero errors: the pelvis lowered by more than LOWERED_NOTE_M; a step
    shorter than SHORT_STEP_M; an example from another skeleton or under a
    restricted licence; timing or duration (when not ``duration_given``) taken
    from the example; a unit inferred from the leg length. Lengths in metres
    and file units."""
    chosen, units = rep["chosen"], rep["units"]
    scale = units["metres_per_unit"]
    out = []

    def length(metres):
        return f"{metres * 1000:.0f} mm" + ("" if units["name"] == "mm" else f" ({metres / scale:.4g} units)")

    lowered = max(rep["summary"]["max_pelvis_lowering"] or 0.0,
                  chosen["end_pose_adjustment"]["lowering"] or 0.0) * scale
    if lowered > LOWERED_NOTE_M:
        out.append(Note(f"pelvis lowered {lowered * 1000:.0f} mm",
                        f"the pelvis was lowered by up to {length(lowered)} where a leg could not reach otherwise: "
                        f"the feet are farther apart than the legs allow"))
    up = "xyz".index(units["up_axis"])
    move = np.delete(np.subtract(chosen["target"], chosen["start_foot"]), up)
    step = float(np.linalg.norm(move)) * scale
    if step < SHORT_STEP_M and chosen["method"] == "step":
        out.append(Note(f"no step ({step * 1000:.1f} mm): try --method blend",
                        f"the {chosen['stepping_foot']} foot moves only {step * 1000:.1f} mm: A's and B's stances "
                        f"are the same, so there is no step to take (--method blend joins the poses without one)"))
    example = chosen.get("example") or {}
    name = example.get("name")
    if name and example.get("same_skeleton") is False:
        source = f" ({example['source']})" if example.get("source") else ""
        out.append(Note("example from another skeleton",
                        f"the step example {name}{source} is from another skeleton: its timing and its foot, swing "
                        f"and COM profiles are used, in leg lengths"))
    licence = example.get("licence") or {}
    if licence.get("restricted"):
        out.append(Note(f"example under {licence['name']}",
                        f"the step example {name} comes from a capture under {licence['name']} "
                        f"({licence['file']}); where that does not allow your use, build a database from your own "
                        f"captures (stepcli db build) or use --no-db"))
    source = chosen["timings"]["source"]
    if name and str(source).startswith("example"):
        if duration_given:
            out.append(Note("timing from the example",
                            f"the lift-off and landing times come from the step example {name}, time-warped to "
                            f"the {chosen['duration']:.3g} s asked for"))
        else:
            out.append(Note(f"duration {chosen['duration']:.2f} s from the example",
                            f"the duration ({chosen['duration']:.3g} s) and the lift-off and landing times come "
                            f"from the step example {name}: give --duration to choose the length"))
    if units["name"] == "unknown":
        out.append(Note("unit inferred",
                        f"the file's unit is none of m, dm, cm, mm or in: a typical 0.85 m leg makes it "
                        f"{scale:.4g} m per unit (the legs measure {units['leg_length']:.4g} units); "
                        f"give --units if that is wrong"))
    return out


SEAMS = {"b_start": "where B starts", "b_end": "at B's end"}


def concat_notes(rep: dict) -> list:
    """What a ``--concat`` report's seam checks (``concat.seams``, :func:`stepcli.concat.seam_check`)
    must say: a seam where a joint moves more per frame than B's own motion allows."""
    scale = rep["units"]["metres_per_unit"] * 1000.0
    out = []
    for key, where in SEAMS.items():
        check = (rep.get("concat") or {}).get("seams", {}).get(key)
        if check and not check["within"]:
            out.append(Note(f"--concat jumps {where}",
                            f"the joined clip jumps {where}: {check['joint']} moves {check['largest_move'] * scale:.0f} "
                            f"mm in a frame, where B's own motion moves it at most "
                            f"{check['own_largest_move'] * scale:.0f} mm (the check allows {check['allowed'] * scale:.0f})"))
    return out


def labelled_notes(rep: dict, duration_given: bool) -> list:
    """[(label, Note)] of a transition report, or of each step of a ``steps``
    report (label "step k: "; each step's duration is always given), then those of
    its ``--concat`` seams (:func:`concat_notes`)."""
    if rep.get("kind") == "steps":
        return [(f"step {k}: ", n) for k, section in enumerate(rep["steps"], 1)
                for n in notes(section, duration_given=True)] + [("", n) for n in concat_notes(rep)]
    return [("", n) for n in notes(rep, duration_given)] + [("", n) for n in concat_notes(rep)]


def dumps(report: dict) -> str:
    """The report as JSON text (indent 1, fixed key order, trailing newline)."""
    return json.dumps(report, indent=1, allow_nan=False) + "\n"


def write(report: dict, path) -> None:
    """Write a report atomically (``-`` for stdout)."""
    atomic_write_text(path, dumps(report))


def read(path) -> dict:
    """A transition or steps report file (docs/report.md, docs/multistep.md), such as
    :func:`write` makes. Reports come from others too, so only a regular file
    within the size limit is read (:func:`stepcli.io.inputs.read_json`);
    StepcliError naming the file when it is not JSON or not a stepcli report
    with every step's ``per_frame``."""
    try:
        rep = inputs.read_json(path, "report")
    except ValueError as e:
        raise StepcliError(f"{path}: not a JSON report: {e}") from None
    if not isinstance(rep, dict) or rep.get("tool") != "stepcli" or not all(
            isinstance(s, dict) and "per_frame" in s for s in steps_of(rep)):
        raise StepcliError(f"{path}: not a stepcli transition or steps report")
    return rep


def steps_of(rep: dict) -> list:
    """The one-step reports a report is made of: a steps report's steps, or the report itself."""
    if rep.get("kind") == "steps":
        steps = rep.get("steps")
        return steps if isinstance(steps, list) and steps else [{}]
    return [rep]
