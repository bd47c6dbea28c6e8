"""The library face of stepcli: what the command line calls, and what users and
tests can call directly on in-memory Motions or on files (docs/api.md)."""

import os
from dataclasses import dataclass, replace

import numpy as np

from . import io, report
from .body import contacts, kinematics
from .body.skeleton import find_body, load_joint_map
from .concat import concatenate
from .db import store
from .errors import UsageError
from .step import database, params, plan, sequence
from .step import transition as step_transition

__all__ = [
    "TransitionOptions", "transition", "transition_files", "steps", "steps_files", "body_of",
    "load_database", "default_database", "build_database", "fit", "evaluate", "stance_warnings",
    "one_line_summary", "check_writes",
]


@dataclass(frozen=True)
class TransitionOptions:
    """What a transition takes besides the two clips (``stepcli transition --help``).

    from_frame / to_frame: A's frame I and B's frame J (None: A's last, B's
    first; negative counts from the end). target: (x, z) floor point for the
    stepping ankle in A's world and file units (the floor's two axes for other
    up axes), or None for where B puts it. duration: seconds, or None (the
    example's, else 0.8 s). stepping_foot: "auto", "left" or "right".
    method: "step" (the paper's) or "blend" (the naive blend, for comparison).
    model: "fitted" or "paper"; foot_width overrides its bell width w.
    timings: (t1, t2) lift-off and landing seconds from the first frame, or
    None (the example's, else estimated). db: a step database (a folder path
    or a loaded Database) to take the nearest example from, None for the
    example-free mode. facing: the body's final facing, degrees in A's world;
    with it, or with a target beyond one step's reach, several steps (at most
    ``max_steps``) are planned (docs/multistep.md). concat: return A's frames
    before I, the transition and B's frames after J as one clip.
    include_timing: add wall-clock times to the report (not deterministic).
    """

    from_frame: int | None = None
    to_frame: int | None = None
    target: tuple | None = None
    duration: float | None = None
    stepping_foot: str = "auto"
    method: str = "step"
    model: str = "fitted"
    foot_width: float | None = None
    timings: tuple | None = None
    db: object = None
    facing: float | None = None
    max_steps: int = plan.MAX_STEPS
    concat: bool = False
    include_timing: bool = False


def body_of(motion, joint_map=None, up=None, units=None):
    """The :class:`~stepcli.body.skeleton.Body` of a motion (``joint_map`` a dict or a JSON path)."""
    if isinstance(joint_map, str):
        joint_map = load_joint_map(joint_map)
    return find_body(motion, joint_map=joint_map, up=up, units=units)


def load_database(db):
    """A loaded step Database from a folder path (cached per path), a Database as is, or None."""
    if db is None or isinstance(db, database.Database):
        return db
    key = os.path.abspath(str(db))
    if key not in _DATABASES:
        _DATABASES[key] = store.load(db)
    return _DATABASES[key]


_DATABASES = {}


def default_database():
    """The bundled step database's folder, or None when the package has none."""
    return store.default_path()


def build_database(sources, out_dir, *, min_distance: float = database.DEFAULT_MIN_DISTANCE,
                   mirror: bool = False, exclude=None, progress: bool | None = None):
    """Build a step database from the BVH files or folders ``sources`` into the
    folder ``out_dir`` (replaced whole); returns it loaded (docs/database.md)."""
    return store.build(sources, out_dir, min_distance=min_distance, mirror=mirror, exclude=exclude,
                       progress=progress)


def fit(sources) -> dict:
    """The model's parameters fitted to the from-rest steps in the clips ``sources`` (docs/results.md)."""
    from .research import fit as fitting

    return fitting.fit(sources)


def evaluate(sources) -> dict:
    """The same-take and across-takes evaluations on the clips ``sources`` (docs/results.md)."""
    from .research import evaluate as evaluation

    return evaluation.run(sources)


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


def transition(a, b, options: TransitionOptions = TransitionOptions(), *, body=None, inputs=None,
               **changes) -> tuple:
    """Synthesise a stepping transition from Motion ``a`` (at ``from_frame``) to Motion ``b`` (at ``to_frame``).

    options: a :class:`TransitionOptions`; keyword arguments replace its
    fields (``transition(a, b, duration=0.6)``). body: A's Body (found when
    None). inputs: what the report records as its inputs.
    Returns (Motion, report dict); see docs/report.md for the report.
    """
    options = replace(options, **changes)
    if options.stepping_foot not in ("auto", "left", "right"):
        raise UsageError(f"--stepping-foot must be left, right or auto, not '{options.stepping_foot}'")
    body = body_of(a) if body is None else body
    chosen_model = params.model(options.model).with_foot_width(options.foot_width)
    request = step_transition.Request(
        from_frame=options.from_frame, to_frame=options.to_frame,
        target=None if options.target is None else tuple(float(v) for v in options.target),
        duration=options.duration, stepping_foot=options.stepping_foot, method=options.method,
        model=chosen_model, timings=None if options.timings is None else tuple(options.timings),
        database=load_database(options.db),
    )
    # Beyond one step (step/sequence.py): a far target or a facing plans a footprint sequence.
    if sequence.needs_plan(a, body, request, options.facing):
        return _transition_far(a, b, body, request, options, inputs)
    motion, result = step_transition.transition(a, b, body, request)
    warnings = stance_warnings(a, body, result["frames"]["a"], "A") + \
        stance_warnings(b, body, result["frames"]["b"], "B")
    result["warnings"] = warnings
    if result["timing_source"] == "estimated":
        result["timing_source"] = (
            f"estimated from step length and duration: swing = {chosen_model.swing_time[0]} s + "
            f"{chosen_model.swing_time[1]} s per leg length of step, push-off share {chosen_model.push_share}"
        )
    result["model_parameters"] = chosen_model.as_dict() if options.method == "step" else None
    rep = report.build(result, body, inputs or {}, include_timing=options.include_timing)
    if options.concat:
        frame_i, frame_j = result["frames"]["a"], result["frames"]["b"]
        motion = concatenate(a, frame_i, motion, result["placed_b"], frame_j)
        rep["concat"] = {"transition_first_frame": frame_i, "transition_frames": result["frames"]["count"],
                         "total_frames": motion.num_frames}
    return motion, rep


def _transition_far(a, b, body, request, options, inputs) -> tuple:
    """A transition beyond one step or with a turn: planned footprints, each step
    ``request.duration`` (default 0.8 s), the last into B's stance."""
    prints, source = sequence.plan_far(a, body, request, facing=options.facing, max_steps=options.max_steps)
    duration = step_transition.DEFAULT_DURATION if request.duration is None else request.duration
    motion, rep, results = steps(
        a, prints, durations=[duration] * len(prints), from_frame=request.from_frame, end=b,
        end_frame=request.to_frame, model=request.model, body=body, inputs=inputs,
        include_timing=options.include_timing, database=request.database, source=source)
    if options.concat:
        frame_i = results[0]["frames"]["a"]
        motion = concatenate(a, frame_i, motion, results[-1]["placed_b"], results[-1]["frames"]["b"])
        rep["concat"] = {"transition_first_frame": frame_i, "total_frames": motion.num_frames}
    return motion, rep


def steps(a, prints, *, durations=None, timings=None, from_frame=None, end=None, end_frame=None,
          model="fitted", body=None, inputs=None, include_timing=False, source="given", database=None) -> tuple:
    """A series of steps from Motion ``a`` onto footprints (``stepcli steps``, docs/multistep.md).

    prints: [:class:`stepcli.step.plan.Footprint`] or the ``--footprints`` text
    ("L:X,Z;R:X,Z@DEG;..."). durations: seconds per step (default 0.8 each);
    timings: optional [(t1, t2)] per step. end: a Motion whose frame
    ``end_frame`` the last step goes into. model: "fitted", "paper" or a
    params.Model. database: a step database (path or Database) or None.
    Returns (Motion, report, [transition result per step]).
    """
    if isinstance(prints, str):
        prints = plan.parse_footprints(prints)
    body = find_body(a) if body is None else body
    durations = [step_transition.DEFAULT_DURATION] * len(prints) if durations is None else list(durations)
    if len(durations) != len(prints) or (timings is not None and len(timings) != len(prints)):
        raise UsageError(f"give one duration (and timing) per footprint ({len(prints)})")
    chosen_model = model if isinstance(model, params.Model) else params.model(model)
    motion, results, seams = sequence.chain(a, body, prints, durations, timings, from_frame=from_frame, end=end,
                                            end_frame=end_frame, model=chosen_model,
                                            database=load_database(database))
    rep = report.build_steps(a, motion, body, prints, durations, results, seams, inputs or {}, source,
                             include_timing)
    return motion, rep, results


def steps_files(a_path, output, report_path, footprints: str, *, durations=None, timings=None,
                end_path=None, end_frame=None, joint_map=None, up=None, units=None, **options) -> dict:
    """Read A (and the --end clip), run :func:`steps`, write the clip and report;
    returns the report. Nothing is written unless every step succeeds."""
    prints = plan.parse_footprints(footprints)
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
    io.save(motion, output)
    if report_path is not None:
        report.write(rep, report_path)
    return rep


def transition_files(a_path, b_path, output, report_path=None, *, joint_map=None, up=None,
                     units=None, **options) -> dict:
    """Read A and B, synthesise, write the clip (and the report); returns the report.

    Nothing is written unless the whole transition succeeds; each file is
    written atomically. ``options`` are those of :func:`transition`.
    """
    check_writes({"A": a_path, "B": b_path, "--joint-map": joint_map}, {"-o": output, "--report": report_path})
    a = io.load(a_path)
    b = a if _same_file(a_path, b_path) else io.load(b_path)  # a step within one take: read it once
    body = body_of(a, joint_map, up, units)
    motion, rep = transition(a, b, body=body, inputs=recorded_inputs(a_path, b_path, options), **options)
    save_transition(motion, rep, output, report_path, body)
    return rep


def recorded_inputs(a_path, b_path, options: dict) -> dict:
    """The report's ``inputs``: the clips' paths as given and the options (not --timings)."""
    return {"a": str(a_path), "b": str(b_path),
            **{k: _jsonable(v) for k, v in options.items() if k != "include_timing"}}


def save_transition(motion, rep: dict, output, report_path, body) -> None:
    """Write a transition's clip (labelled with the body's unit) and, if asked, its report; atomically."""
    io.save(motion, output, metres_per_unit=body.metres_per_unit)
    if report_path is not None:
        report.write(rep, report_path)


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

