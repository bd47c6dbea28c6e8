"""The JSON report of a transition: schema, building, writing, reading.

The schema is documented in docs/report.md. Numbers are rounded to 6
decimals and keys keep a fixed order, so the same inputs give byte-identical
reports; wall-clock times are included only when asked for, since they
differ from run to run. Positions are A's world coordinates in A's file units.
"""

import json
from dataclasses import dataclass

import numpy as np

from .io.atomic import atomic_write_text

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
        return _clean(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return round(float(value), 6) + 0.0
    return value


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
        "solver_function_calls": None if solved is None else solved["iterations"],
        "com_converged": None if solved is None else solved["converged"],
    }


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
        "warnings": result.get("warnings", []),
        "per_frame": per_frame,
    }
    if include_timing:
        out["timing"] = {"synthesis_seconds": result["seconds"]}
    return _clean(out)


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
        used = (f"{example['joints_from_example']} joints' angles" if example.get("joints_from_example")
                else "none of its joint angles")
        source = f" ({example['source']})" if example.get("source") else ""
        out.append(Note("example from another skeleton",
                        f"the step example {name}{source} is from another skeleton: its timing and foot and COM "
                        f"profiles are used, {used}"))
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


def labelled_notes(rep: dict, duration_given: bool) -> list:
    """[(label, Note)] of a transition report, or of each step of a ``steps``
    report (label "step k: "; each step's duration is always given)."""
    if rep.get("kind") == "steps":
        return [(f"step {k}: ", n) for k, section in enumerate(rep["steps"], 1)
                for n in notes(section, duration_given=True)]
    return [("", n) for n in notes(rep, duration_given)]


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
