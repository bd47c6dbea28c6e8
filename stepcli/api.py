"""The library face of stepcli: what the command line calls, and what users and
tests can call directly on in-memory Motions or on files."""

import math
import os

import numpy as np

from . import io, limits, multistep, plot, report
from .body import contacts, kinematics
from .concat import concatenate
from .body.skeleton import UNITS, find_body, load_joint_map
from .errors import UsageError, quoted
from .io import atomic, inputs
from .step import database, params
from .step import transition as step_transition


UNIT_NAMES = tuple(UNITS)


def body_of(motion, joint_map=None, up=None, units=None):
    """The :class:`~stepcli.body.skeleton.Body` of a motion (``joint_map`` a dict or a JSON path)."""
    check_units(units)
    if isinstance(joint_map, str):
        joint_map = read_joint_map(joint_map)
    return find_body(motion, joint_map=joint_map, up=up, units=units)


def read_joint_map(path) -> dict:
    """A joint-map file (a regular file within the size limit) as a dict."""
    inputs.check_file(path, "joint map")
    return load_joint_map(path)


def check_units(units) -> None:
    """UsageError unless ``units`` (``--units``) is None, a unit name or a positive finite number."""
    if units is None or units in UNITS:
        return
    try:
        scale = float(units)
    except (TypeError, ValueError):
        scale = math.nan
    if not (math.isfinite(scale) and scale > 0):
        raise UsageError(f"--units must be one of {', '.join(UNITS)} or metres per unit (a positive number), "
                         f"not {quoted(units)}")


def load_database(db):
    """A loaded step Database from a folder path (cached per path), a Database as is, or None."""
    if db is None or isinstance(db, database.Database):
        return db
    key = os.path.abspath(str(db))
    if key not in _DATABASES:
        _DATABASES[key] = database.load(db)
    return _DATABASES[key]


_DATABASES = {}


def default_database():
    """The bundled step database's folder, or None when the package has none."""
    return database.default_path()


STANCE_WINDOW_S = 3.0  # seconds either side of a frame looked at to judge its stance


def stance_warnings(motion, body, frame: int, label: str) -> list:
    """Warnings when ``frame`` of ``motion`` is not a double stance (a foot off the floor)."""
    # Contacts need only the frames around this one (and a floor estimate from them).
    span = int(round(STANCE_WINDOW_S / motion.frame_time))
    first = max(0, frame - span)
    feet = contacts.foot_contacts(motion.frames(slice(first, frame + span + 1)), body)
    off = [side for side in ("left", "right") if not feet[side][frame - first]]
    out = [f"{label} frame {frame}: the {side} foot is off the floor (not a double stance)" for side in off]
    _, pos = kinematics.forward(motion.skeleton.parents, motion.rotations[frame], motion.translations[frame])
    if not contacts.standing(pos, body):
        out.append(f"{label} frame {frame}: the body is not standing (pelvis below half a leg length above the feet)")
    return out


def transition(a, b, *, from_frame=None, to_frame=None, target=None, duration=None,
               stepping_foot="auto", method="step", model="fitted", foot_width=None,
               timings=None, body=None, include_timing=False, inputs=None, concat=False, db=None,
               facing=None, max_steps=multistep.plan.MAX_STEPS) -> tuple:
    """Synthesise a stepping transition from Motion ``a`` (at ``from_frame``) to Motion ``b`` (at ``to_frame``).

    target: (x, z) floor point for the stepping ankle in A's world and units (the
    floor's two axes for other up axes), or None for where B puts it.
    db: a step database (a folder path or a loaded Database) to take the
    nearest example from; None for the example-free mode.
    concat: return A's frames before I, the transition and B's frames after J
    as one clip instead of the transition alone.
    facing: the body's final facing, degrees in A's world; with it, or with a
    target beyond one step's reach, several steps (at most ``max_steps``) are
    planned (docs/multistep.md).
    Returns (Motion, report dict); see docs/report.md for the report.
    """
    if stepping_foot not in ("auto", "left", "right"):
        raise UsageError(f"--stepping-foot must be left, right or auto, not '{stepping_foot}'")
    body = body_of(a) if body is None else body
    check_request(a, body, target=target, duration=duration, max_steps=max_steps)
    chosen_model = params.model(model).with_foot_width(foot_width)
    request = step_transition.Request(
        from_frame=from_frame, to_frame=to_frame,
        target=None if target is None else tuple(float(v) for v in target),
        duration=duration, stepping_foot=stepping_foot, method=method, model=chosen_model,
        timings=None if timings is None else tuple(timings),
        database=load_database(db),
    )
    # Beyond one step (stepcli/multistep.py): a far target or a facing plans a footprint sequence.
    if multistep.needs_plan(a, body, request, facing):
        return multistep.transition_far(a, b, body, request, facing=facing, max_steps=max_steps,
                                        inputs=inputs, include_timing=include_timing, concat=concat)
    motion, result = step_transition.transition(a, b, body, request)
    warnings = stance_warnings(a, body, result["frames"]["a"], "A") + \
        stance_warnings(b, body, result["frames"]["b"], "B")
    result["warnings"] = warnings
    if result["timing_source"] == "estimated":
        result["timing_source"] = (
            f"estimated from step length and duration: swing = {chosen_model.swing_time[0]} s + "
            f"{chosen_model.swing_time[1]} s per leg length of step, push-off share {chosen_model.push_share}"
        )
    result["model_parameters"] = chosen_model.as_dict() if method == "step" else None
    rep = report.build(result, body, inputs or {}, include_timing=include_timing)
    if concat:
        frame_i, frame_j = result["frames"]["a"], result["frames"]["b"]
        motion = concatenate(a, frame_i, motion, result["placed_b"], frame_j)
        rep["concat"] = {"transition_first_frame": frame_i, "transition_frames": result["frames"]["count"],
                         "total_frames": motion.num_frames}
    return motion, rep


def check_request(a, body, *, target=None, duration=None, max_steps=None) -> None:
    """UsageError, before any work, for a request beyond :mod:`stepcli.limits`: more
    steps, a longer duration or more frames than allowed, a target no floor holds."""
    if max_steps is not None:
        limits.check_steps(max_steps, "--max-steps")
    if duration is not None:
        limits.check_duration(duration, a.frame_time)
    if target is not None:
        metres = max(abs(float(v)) for v in target) * body.metres_per_unit
        if not metres <= limits.MAX_TARGET_M:
            raise UsageError(f"--foot {','.join(f'{float(v):g}' for v in target)} is {metres:.3g} m from the "
                             f"origin, beyond {limits.MAX_TARGET_M:g} m (no floor is that large)")


def transition_files(a_path, b_path, output, report_path=None, *, plot_path=None, joint_map=None, up=None,
                     units=None, **options) -> dict:
    """Read A and B, synthesise, write the clip (and the report, and the plot); returns the report.

    The outputs are checked (formats, folders writable, none an input)
    before any work and written together (:func:`save_transition`): nothing
    is written unless every one of them is. ``options`` are those of
    :func:`transition`.
    """
    check_writes({"A": a_path, "B": b_path, "--joint-map": joint_map},
                 {"-o": output, "--report": report_path, "--plot": plot_path})
    check_outputs(output, report_path, plot_path)
    a = io.load(a_path)
    b = io.load(b_path)
    body = body_of(a, joint_map, up, units)
    motion, rep = transition(a, b, body=body, inputs=recorded_inputs(a_path, b_path, options), **options)
    save_transition(motion, rep, output, report_path, body, plot_path=plot_path)
    return rep


def check_outputs(output, report_path=None, plot_path=None) -> None:
    """Before any work: the clip's format is known, a plot is a PNG and can be
    drawn, and every output's folder exists and is writable."""
    io.check_format(output)
    if plot_path is not None:
        plot.check_output(plot_path)
    atomic.check_writable([output, report_path, plot_path])


def recorded_inputs(a_path, b_path, options: dict) -> dict:
    """The report's ``inputs``: the clips' paths as given and the options (not --timings)."""
    return {"a": str(a_path), "b": str(b_path),
            **{k: _jsonable(v) for k, v in options.items() if k != "include_timing"}}


def save_transition(motion, rep: dict, output, report_path, body, plot_path=None) -> None:
    """Write a transition's clip (labelled with the body's unit) and, if asked,
    its report and plot, together: all renamed into place once all are
    written, none left behind on failure (:class:`stepcli.io.atomic.Transaction`)."""
    with atomic.Transaction() as t:
        t.write_bytes(output, io.encode(motion, output, metres_per_unit=body.metres_per_unit))
        if report_path is not None:
            t.write_text(report_path, report.dumps(rep))
        if plot_path is not None:
            t.write_bytes(plot_path, plot.png_bytes(rep))


def check_writes(inputs: dict, outputs: dict) -> None:
    """UsageError (before any work) when a file to be written is one of the
    inputs, or two outputs are one file. inputs / outputs: {option: path or
    None}; ``-`` (standard output) is no file."""
    written = [(option, path) for option, path in outputs.items() if path is not None and str(path) != "-"]
    for option, path in written:
        for source in inputs.values():
            if source is not None and _same_file(path, source):
                raise UsageError(f"{option} {path} would overwrite the input {source}")
    seen = {}
    for option, path in written:
        key = os.path.realpath(path)
        if key in seen:
            raise UsageError(f"{option} {path} is the file {seen[key][0]} {seen[key][1]} writes too")
        seen[key] = (option, path)


def one_line_summary(rep: dict) -> str:
    """A human summary of a transition report: frames, the step, the headline errors in mm."""
    chosen, mm = rep["chosen"], rep["summary_mm"]
    frames = rep["concat"]["total_frames"] if "concat" in rep else chosen["frames"]["count"]
    metres = np.linalg.norm(np.subtract(chosen["target"], chosen["start_foot"])) * rep["units"]["metres_per_unit"]
    text = (f"{frames} frames, {chosen['stepping_foot']} foot moves {metres:.2f} m in {chosen['duration']:.2f} s "
            f"({chosen['method']}{', ' + chosen['model'] + ' model' if chosen['model'] else ''}"
            f"{', example ' + chosen['example']['name'] if chosen.get('example') else ''}); "
            f"support slide {mm['support_foot_slide']:.2f} mm, final foot error {mm['final_foot_error']:.2f} mm")
    if mm["max_com_error"] is not None:
        text += f", max COM error {mm['max_com_error']:.2f} mm"
    return text


def _jsonable(v):
    if isinstance(v, (tuple, list, np.ndarray)):
        return [float(x) for x in v]
    return v


def _same_file(a, b) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False

