"""The JSON report of a transition: schema, building, writing, reading.

The schema is documented in docs/report.md. Numbers are rounded to 6
decimals and keys keep a fixed order, so the same inputs give byte-identical
reports; wall-clock times are included only when asked for, since they
differ from run to run. Positions are A's world coordinates in A's file units.
"""

import json

import numpy as np

from .body import kinematics
from .io.atomic import atomic_write_text
from .step import sequence

SCHEMA_VERSION = 1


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


def summary(result: dict, body) -> dict:
    """Headline errors of a transition (file units unless named)."""
    support = result["achieved_support"]
    solved = result["solve"]
    slide = np.linalg.norm(body.ground(support - result["support_position"]), axis=-1)
    final = np.linalg.norm(body.ground(result["achieved_foot"][-1] - result["target"]))
    plan = result["plan"]
    return {
        "max_stepping_foot_error": _max_norm(result["achieved_foot"], result["desired_foot"]),
        "final_foot_error": float(final),
        "max_com_error": _max_norm(result["achieved_com"], result["desired_com"]),
        "support_foot_slide": float(slide.max()),
        "max_pelvis_lowering": None if solved is None else float(solved["lowering"].max()),
        "max_leg_reach_error": None if solved is None else float(solved["reach_error"].max()),
        "com_clamped": plan.get("com", {}).get("clamped"),
        "solver_evaluations": None if solved is None else solved["evaluations"],
        "solver_iterations": None if solved is None else solved["iterations"],
        "com_converged": None if solved is None else solved["converged"],
        "com_unconverged_frames": None if solved is None else list(solved["unconverged"]),
    }


def solve_warnings(result: dict, body) -> list:
    """A warning when the pelvis solve left a frame's COM farther off its path than its tolerance."""
    solved = result["solve"]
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


def build(result: dict, body, inputs: dict, include_timing: bool = False) -> dict:
    """The report dict of one transition (see docs/report.md)."""
    plan = result["plan"]
    chosen = {
        "method": result["method"],
        "model": result["model"],
        "stepping_foot": result["stepping_foot"],
        "support_foot": result["support_foot"],
        "stepping_foot_choice": result["stepping_foot_choice"],
        "target": result["target"],
        "start_foot": result["start_foot"],
        "support_position": result["support_position"],
        "duration": result["duration"],
        "frames": result["frames"],
        "timings": {"t0": plan["timings"][0], "t1": plan["timings"][1],
                    "t2": plan["timings"][2], "t3": plan["timings"][3],
                    "source": result.get("timing_source", "estimated")},
        "placement": result["placement"],
        "end_pose_adjustment": result["end_pose_adjustment"],
        "example": result.get("example"),
    }
    if "foot" in plan:
        f, c = plan["foot"], plan["com"]
        chosen["foot_model"] = {"amplitude": f["amplitude"], "window": f["window"], "clearance": f["clearance"],
                                "distance": f["distance"], "detour": f["detour"],
                                "toe_pitch_deg": f.get("toe_pitch_deg", {}),
                                "source": f.get("source", "model")}
        chosen["com_model"] = {"D": c["length"], "theta_deg": float(np.degrees(c["theta"])),
                               "m2": c["slopes"][1], "m2_model": c["m2_model"], "slopes": c["slopes"],
                               "speeds": c["speeds"], "v_start": c["v_start"], "v_end": c["v_end"],
                               "control_point": c["control"], "clamped": c["clamped"]}
    times = np.arange(result["frames"]["count"]) * result["frame_time"]
    per_frame = {
        "time": times,
        "desired_foot": result["desired_foot"],
        "achieved_foot": result["achieved_foot"],
        "desired_com": result["desired_com"],
        "achieved_com": result["achieved_com"],
        "support_foot": result["achieved_support"],
        "pelvis_offset": None if result["solve"] is None else result["solve"]["offset"],
        "pelvis_lowering": None if result["solve"] is None else result["solve"]["lowering"],
        "foot_speed": plan.get("foot", {}).get("speed"),
        "com_speed": plan.get("com", {}).get("speed"),
    }
    out = {
        "schema_version": SCHEMA_VERSION,
        "tool": "stepcli",
        "inputs": inputs,
        "units": {"name": body.unit, "metres_per_unit": body.metres_per_unit, "up_axis": "xyz"[body.up_axis],
                  "leg_length": body.leg_length},
        "model_parameters": result.get("model_parameters"),
        "chosen": chosen,
        "summary": summary(result, body),
        "summary_mm": _in_mm(summary(result, body), body.metres_per_unit),
        "warnings": result.get("warnings", []) + solve_warnings(result, body),
        "per_frame": per_frame,
    }
    if include_timing:
        out["timing"] = {"synthesis_seconds": result["seconds"]}
    return _clean(out)


def build_steps(a, motion, body, prints, durations, results, seams, inputs: dict, source: str,
                include_timing: bool = False) -> dict:
    """The report of a footprint sequence (``stepcli steps``): the plan, one
    transition report per step, seam checks and a summary (docs/report.md)."""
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
    return _clean(out)


def _start_foot(a, body, first, side):
    """The ``side`` ankle's floor point at A's frame I."""
    frame = first["frames"]["a"]
    _, pos = kinematics.forward(a.skeleton.parents, a.rotations[frame], a.translations[frame])
    return body.ground(pos[body.legs[side].ankle])


def dumps(report: dict) -> str:
    """The report as JSON text (indent 1, fixed key order, trailing newline)."""
    return json.dumps(report, indent=1, allow_nan=False) + "\n"


def write(report: dict, path) -> None:
    """Write a report atomically (``-`` for stdout)."""
    atomic_write_text(path, dumps(report))


def read(path) -> dict:
    """Read a report written by :func:`write`."""
    with open(path) as f:
        return json.load(f)
