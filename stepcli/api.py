"""The library face of stepcli: what the command line calls, and what users and
tests can call directly on in-memory Motions or on files (docs/api.md)."""

import contextlib
import os
import re
from dataclasses import dataclass, fields, replace

import numpy as np

from . import concat, io, limits, report
from .body import com as com_model
from .body import contacts, kinematics, quat
from .body.motion import Motion
from .body.skeleton import Body, find_body, load_joint_map
from .db import store
from .errors import StepcliError, UsageError, quoted
from .io import atomic
from .step import database, params, plan, sequence, solve
from .step import stages, timing
from .step import transition as step_transition

__all__ = [
    "TransitionOptions", "transition", "transition_files", "steps", "steps_files", "view_files", "sheet_files",
    "body_of", "load_database", "default_database", "build_database", "fit", "evaluate", "stance_warnings",
    "one_line_summary", "check_writes", "check_outputs", "save_outputs", "target_of_step", "carried_b",
    "naive_beside",
]

BUNDLED = "bundled"  # how reports name the bundled step database


@dataclass(frozen=True)
class TransitionOptions:
    """What a transition takes besides the two clips (``stepcli transition --help``).

    from_frame / to_frame: A's frame I and B's frame J (None: A's last, B's
    first; negative counts from the end). target: (x, z) floor point for the
    stepping ankle in A's world and file units (the floor's two axes for other
    up axes), or None for where B puts it. step: instead of ``target``,
    (forward, left) metres: where the stepping ankle lands in the support
    foot's frame at A's frame I (:func:`target_of_step`). duration: seconds, or None (the
    example's, else 0.8 s). stepping_foot: "auto", "left" or "right".
    method: "step" (the paper's) or "blend" (the naive blend, for comparison).
    model: "fitted", "paper" or a params.Model; foot_width overrides its bell width w.
    timings: (t1, t2) lift-off and landing seconds from the first frame, or
    None (the example's, else estimated). db: a step database (a folder path
    or a loaded Database) to take the nearest example from, None for the
    example-free mode. facing: the body's final facing, degrees in A's world;
    with it, or with a target beyond one step's reach, several steps (at most
    ``max_steps``) are planned (docs/multistep.md). concat: return A's frames
    before I, the transition and B's frames after J (carried on from the
    transition, :func:`carried_b`) as one clip.
    include_timing: add wall-clock times to the report (not deterministic).
    """

    from_frame: int | None = None
    to_frame: int | None = None
    target: tuple | None = None
    step: tuple | None = None
    duration: float | None = None
    stepping_foot: str = "auto"
    method: str = "step"
    model: object = "fitted"
    foot_width: float | None = None
    timings: tuple | None = None
    db: object = None
    facing: float | None = None
    max_steps: int = plan.MAX_STEPS
    concat: bool = False
    include_timing: bool = False

    def __post_init__(self):
        """UsageError naming the field whose value is of the wrong type: the library's edge, so
        that no wrong value reaches the pipeline (the command line has checked its options
        already; what a value must be beyond its type the pipeline says, in these names)."""
        for name in ("from_frame", "to_frame"):
            _whole(name, getattr(self, name), optional=True)
        for name in ("target", "step", "timings"):
            _numbers(name, getattr(self, name), 2)
        for name in ("duration", "foot_width", "facing"):
            _number(name, getattr(self, name), optional=True)
        _whole("max_steps", self.max_steps, minimum=1)
        _choice("stepping_foot", self.stepping_foot, ("auto", "left", "right"))
        _choice("method", self.method, ("step", "blend"))
        _model(self.model)
        _database("db", self.db)
        for name in ("concat", "include_timing"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise UsageError(f"{name} must be True or False, not {_kind(getattr(self, name))}")


def _kind(value) -> str:
    """A value for an error message: short and escaped, with its type unless it is text."""
    return quoted(value, 60) if isinstance(value, str) else f"{quoted(repr(value), 60)} ({type(value).__name__})"


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _number(name: str, value, *, optional: bool = False) -> None:
    if value is None and optional:
        return
    if not _is_number(value) or not np.isfinite(value):
        raise UsageError(f"{name} must be a finite number, not {_kind(value)}")


def _whole(name: str, value, *, optional: bool = False, minimum: int | None = None) -> None:
    if value is None and optional:
        return
    if not isinstance(value, (int, np.integer)) or isinstance(value, (bool, np.bool_)):
        raise UsageError(f"{name} must be a whole number, not {_kind(value)}")
    if minimum is not None and value < minimum:
        raise UsageError(f"{name} must be at least {minimum}, not {value}")


def _numbers(name: str, value, count: int) -> None:
    """None, or ``count`` finite numbers (a tuple, list or array)."""
    if value is None:
        return
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != count \
            or not all(_is_number(v) and np.isfinite(v) for v in value):
        raise UsageError(f"{name} must be {count} finite numbers, not {_kind(value)}")


def _paths(name: str, value, optional: bool = False) -> None:
    """A list (or tuple) of file paths."""
    if value is None and optional:
        return
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, (str, os.PathLike)) for v in value):
        raise UsageError(f"{name} must be a list of file paths, not {_kind(value)}")


def _choice(name: str, value, allowed) -> None:
    if not isinstance(value, str) or value not in allowed:
        raise UsageError(f"{name} must be one of {', '.join(allowed)}, not {_kind(value)}")


def _model(value) -> None:
    if not isinstance(value, params.Model):
        _choice("model", value, ("fitted", "paper"))


def _database(name: str, value) -> None:
    if not (value is None or isinstance(value, (str, os.PathLike, database.Database))):
        raise UsageError(f"{name} must be a step database's folder (a path), 'bundled' or a loaded Database, "
                         f"not {_kind(value)}")


def _motion(name: str, value) -> None:
    if not isinstance(value, Motion):
        raise UsageError(f"{name} must be a Motion (stepcli.io.load reads one), not {_kind(value)}")


def _body(value) -> None:
    if value is not None and not isinstance(value, Body):
        raise UsageError(f"body must be a Body (api.body_of finds one) or None, not {_kind(value)}")


def body_of(motion, joint_map=None, up=None, units=None, source=None):
    """The :class:`~stepcli.body.skeleton.Body` of a motion (``joint_map`` a dict or a JSON path);
    errors name ``source`` (the clip's path) when given."""
    _motion("motion", motion)
    if not (joint_map is None or isinstance(joint_map, (dict, str, os.PathLike))):
        raise UsageError(f"joint_map must be a dict or a JSON file's path, not {_kind(joint_map)}")
    map_path = joint_map if isinstance(joint_map, (str, os.PathLike)) else None
    if map_path is not None:
        joint_map = load_joint_map(map_path)
    try:
        return find_body(motion, joint_map=joint_map, up=up, units=units)
    except StepcliError as e:
        raise e.naming(map_path if "joint map" in str(e) else None).naming(source) from None


def load_database(db):
    """A loaded step Database from a folder path (cached per path), a Database as is, or None."""
    if db is None or isinstance(db, database.Database):
        return db
    _database("db", db)
    key = os.path.abspath(str(db))
    if key not in _DATABASES:
        _DATABASES[key] = store.load(db)
    return _DATABASES[key]


_DATABASES = {}


def forget_databases() -> None:
    """Forget the databases :func:`load_database` has kept (a long-lived process between batches)."""
    _DATABASES.clear()


def default_database():
    """The bundled step database's folder, or None when the package has none."""
    return store.default_path()


def build_database(sources, out_dir, *, min_distance: float = database.DEFAULT_MIN_DISTANCE,
                   mirror: bool = False, exclude=None, progress: bool | None = None, joint_map=None, skip=None):
    """Build a step database from the BVH files or folders ``sources`` into the
    folder ``out_dir`` (replaced whole); returns it loaded (docs/database.md).
    joint_map: a dict or a JSON path, for every source (kept in the database);
    skip: callable(path, message) that is told of each source left out because
    it cannot be read or mapped (without it such a source stops the build)."""
    _paths("sources", sources)
    _number("min_distance", min_distance)
    if isinstance(joint_map, (str, os.PathLike)):
        joint_map = load_joint_map(joint_map)
    return store.build(sources, out_dir, min_distance=min_distance, mirror=mirror, exclude=exclude,
                       progress=progress, joint_map=joint_map, skip=skip)


def fit(sources) -> dict:
    """The model's parameters fitted to the from-rest steps in the clips ``sources`` (docs/results.md)."""
    from .research import fit as fitting

    return fitting.fit_files(sources)


def evaluate(sources, work_dir, say=None) -> dict:
    """The leave-one-group-out evaluation on the clips ``sources`` (docs/results.md); the step
    database built from them goes to ``work_dir`` (LAFAN1-derived: keep it out of the package)."""
    from .research import evaluate as evaluation

    return evaluation.run(sources, work_dir, say=say)


STANCE_WINDOW_S = 3.0  # seconds either side of a frame looked at to judge its stance


def stance_warnings(motion, body, frame: int, label: str) -> list:
    """Warnings when ``frame`` of ``motion`` is not a double stance (a foot off the floor)."""
    _whole("frame", frame)
    if not 0 <= frame < motion.num_frames:
        raise UsageError(f"frame must be one of the clip's frames, 0 to {motion.num_frames - 1}, not {frame}")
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
    Returns (Motion, report dict); see docs/report.md for the report. Errors name
    these parameters (``from_frame``, not the command line's ``--from-frame``).
    """
    if not isinstance(options, TransitionOptions):
        raise UsageError(f"options must be a TransitionOptions, not {_kind(options)}")
    unknown = sorted(set(changes) - {f.name for f in fields(TransitionOptions)})
    if unknown:
        raise UsageError(f"transition() has no option {', '.join(map(quoted, unknown))} (TransitionOptions' fields)")
    options = replace(options, **changes)
    _motion("a", a)
    _motion("b", b)
    _body(body)
    with in_parameters():
        return _transition(a, b, options, body, inputs)[:2]


def _transition(a, b, options: TransitionOptions, body, inputs) -> tuple:
    """:func:`transition`, returning also the pipeline's :class:`stepcli.step.transition.Result`
    (None for several steps)."""
    body = body_of(a) if body is None else body
    if options.step is not None and options.target is not None:
        raise UsageError("give the stepping foot's target as --foot or as --step, not both")
    check_request(a, body, options)
    if options.step is not None:
        target, foot = target_of_step(a, body, options.step, options.stepping_foot, options.from_frame)
        options = replace(options, target=target, stepping_foot=foot)
    db = load_database(options.db)
    chosen_model = (options.model if isinstance(options.model, params.Model)
                    else params.model(options.model)).with_foot_width(options.foot_width)
    request = stages.Request(
        from_frame=options.from_frame, to_frame=options.to_frame,
        target=None if options.target is None else tuple(float(v) for v in options.target),
        duration=options.duration, stepping_foot=options.stepping_foot, method=options.method,
        model=chosen_model, timings=None if options.timings is None else tuple(options.timings),
        database=db,
    )
    targeted = request.target is not None
    # Beyond one step (step/sequence.py): a far target or a facing plans a footprint sequence.
    if sequence.needs_plan(a, body, request, options.facing):
        motion, rep = _in_metres(body, targeted, lambda: _transition_far(a, b, body, request, options, inputs))
        for section in rep["steps"]:
            describe_example(section["chosen"], db)
        rep["warnings"] += [label + n.text for label, n in report.labelled_notes(rep, options.duration is not None)]
        return motion, rep, None
    motion, result = _in_metres(body, targeted, lambda: step_transition.transition(a, b, body, request))
    warnings = stance_warnings(a, body, result.frame_i, "A") + stance_warnings(b, body, result.frame_j, "B")
    if result.placement.ambiguous:
        warnings.append(f"the stepping foot is a guess: {result.placement.choice} (give --stepping-foot)")
    rep = report.build(result, body, inputs or {}, warnings=warnings,
                       model_parameters=chosen_model.as_dict() if options.method == "step" else None,
                       include_timing=options.include_timing)
    if options.method == "step":
        check_landing([rep], body)
    describe_example(rep["chosen"], db)
    if options.concat:
        motion = joined(a, b, motion, rep, body)
    rep["warnings"] += [label + n.text for label, n in report.labelled_notes(rep, options.duration is not None)]
    return motion, rep, result


# The library's names for what the command line calls its options (errors from the pipeline name
# the options; :func:`in_parameters` renames them for a caller of the library).
PARAMETERS = {"--foot": "target", "--step": "step", "--duration": "duration", "--stepping-foot": "stepping_foot",
              "--from-frame": "from_frame", "--to-frame": "to_frame", "--method": "method", "--model": "model",
              "--foot-width": "foot_width", "--timings": "timings", "--db": "db", "--facing": "facing",
              "--max-steps": "max_steps", "--footprints": "prints", "--durations": "durations",
              "--end-frame": "end_frame", "--joint-map": "joint_map", "--up": "up", "--units": "units"}
_OPTION = re.compile(r"(?<![\w-])--[a-z][a-z-]*(?![\w-])")


@contextlib.contextmanager
def in_parameters():
    """Re-raise a StepcliError whose message names command-line options (``--from-frame``) with
    the library's parameter names instead (``from_frame``)."""
    try:
        yield
    except StepcliError as e:
        text = _OPTION.sub(lambda m: PARAMETERS.get(m.group(0), m.group(0)), str(e))
        if text == str(e):
            raise
        raise e.reworded(text) from None


def check_request(a, body, options: TransitionOptions) -> None:
    """UsageError, before any work, for a request beyond :mod:`stepcli.limits`: more
    steps, a longer duration or more frames than allowed, a target (or a step) no floor holds."""
    limits.check_steps(options.max_steps, "--max-steps")
    if options.duration is not None:
        limits.check_duration(options.duration, a.frame_time)
    if options.timings is not None:
        t1, t2 = (float(v) for v in options.timings)
        if not 0.0 <= t1 < t2 or (options.duration is not None and t2 > options.duration):
            raise UsageError(f"--timings {t1:g}:{t2:g}: lift-off and landing must satisfy 0 <= T1 < T2 <= the "
                             f"duration{'' if options.duration is None else f' ({options.duration:g} s)'}")
    for option, point, scale, origin in (("--foot", options.target, body.metres_per_unit, "the origin"),
                                         ("--step", options.step, 1.0, "the support foot")):
        if point is None:
            continue
        metres = max(abs(float(v)) for v in point) * scale
        if not metres <= limits.MAX_TARGET_M:
            raise UsageError(f"{option} {','.join(f'{float(v):g}' for v in point)} is {metres:.3g} m from "
                             f"{origin}, beyond {limits.MAX_TARGET_M:g} m (no floor is that large)")


def _transition_far(a, b, body, request, options, inputs) -> tuple:
    """A transition beyond one step or with a turn: planned footprints made as :func:`steps`
    makes them (each step ``request.duration`` when given), the last into B's stance."""
    prints, source = sequence.plan_far(a, body, request, facing=options.facing, max_steps=options.max_steps)
    durations = None if request.duration is None else [request.duration] * len(prints)
    motion, rep, results = _steps(
        a, prints, durations=durations, from_frame=request.from_frame, end=b,
        end_frame=request.to_frame, model=request.model, body=body, inputs=inputs,
        include_timing=options.include_timing, database=request.database, source=source)
    if options.concat:
        motion = joined(a, b, motion, rep, body)
    return motion, rep


def carried_b(a, b, motion, rep: dict, *, body=None):
    """B's frames after J placed in A's world and carried on from the transition, as the
    ``--concat`` clip has them (:func:`stepcli.concat.carry`): A's frames before I, the
    transition and these are that clip, frame for frame.

    a, b: the clips the transition was made from (Motions); motion: the transition as
    :func:`transition` returned it (with or without ``concat``), rep: its report (the
    placement, the frames and the stepping foot are read from it, so a transition
    written to files can be carried later). body: A's Body (found when None). Returns a
    Motion (no frames when J is B's last).
    """
    return _carry(a, b, motion, rep, body_of(a) if body is None else body).motion


def _carry(a, b, motion, rep: dict, body):
    """The :class:`stepcli.concat.Carry` of a transition (arguments as :func:`carried_b`)."""
    sections = report.steps_of(rep)
    try:
        chosen, frame_i = sections[-1]["chosen"], int(sections[0]["chosen"]["frames"]["a"])
        frame_j, placement = int(chosen["frames"]["b"]), chosen["placement"]
        yaw, pivot, destination = (np.asarray(placement[k], float) for k in ("yaw_deg", "pivot", "destination"))
        stepping = chosen["stepping_foot"]
    except (KeyError, TypeError, ValueError, IndexError):
        raise StepcliError("the report names no transition to carry B on from (chosen.frames, chosen.placement)") \
            from None
    if b.skeleton.names != a.skeleton.names or not (0 <= frame_i < a.num_frames and 0 <= frame_j < b.num_frames):
        raise StepcliError(f"the report's frames (A {frame_i}, B {frame_j}) are not of these clips")
    info = rep.get("concat")
    last = motion.num_frames - 1 if info is None else info["transition_first_frame"] + info["transition_frames"] - 1
    start = stages.frame_pose(a, frame_i)
    forward = body.from_ground(stages.root_heading(body, a.skeleton, start.world_rot, start.world_pos), 0.0)
    hinges = step_transition.knee_hinges(a, b, frame_i, frame_j, body, forward)
    placed = stages.place(b, body, float(np.radians(yaw)), pivot, destination)
    end = stages.frame_pose(placed, frame_j)
    max_len = solve.max_leg_lengths(a.skeleton.parents, [(start.rot, start.trans), (end.rot, end.trans)], body)
    return concat.carry(placed, frame_j, motion.rotations[last], motion.translations[last], body,
                        stepping=stepping, hinges=hinges, max_len=max_len)


def joined(a, b, motion, rep: dict, body):
    """The ``--concat`` clip of a transition ``motion`` and its report ``rep``: A's frames
    before I, the transition, B's frames after J carried on (:func:`carried_b`); adds the
    report's ``concat`` (docs/report.md): where the parts are, how B was carried, and the
    seam checks where B starts and at its end."""
    carried = _carry(a, b, motion, rep, body)
    frame_i = int(report.steps_of(rep)[0]["chosen"]["frames"]["a"])
    clip = concat.concatenate(a, frame_i, motion, carried.motion)
    after = carried.motion.num_frames
    frame_j = int(report.steps_of(rep)[-1]["chosen"]["frames"]["b"])
    window = min(int(round(concat.SEAM_WINDOW_S / b.frame_time)), after)
    names = a.skeleton.names
    seams = {}
    if window:
        last = frame_i + motion.num_frames - 1
        ends = [(last, frame_j), (clip.num_frames - 1 - window, b.num_frames - 1 - window)]
        for key, (first, own_first) in zip(("b_start", "b_end"), ends):
            _, pos = kinematics.forward(a.skeleton.parents, clip.rotations[first:first + window + 1],
                                        clip.translations[first:first + window + 1])
            _, own = kinematics.forward(a.skeleton.parents, b.rotations[own_first:own_first + window + 1],
                                        b.translations[own_first:own_first + window + 1])
            seams[key] = concat.seam_check(pos, own, 0, 0, window, names, body.metres_per_unit)
    rep["concat"] = report.concat_section(frame_i, motion.num_frames, clip.num_frames, carried, seams)
    return clip


def steps(a, prints, **options) -> tuple:
    """A series of steps from Motion ``a`` onto footprints (``stepcli steps``, docs/multistep.md).

    prints: [:class:`stepcli.step.plan.Footprint`] or the ``--footprints`` text
    ("L:X,Z;R:X,Z@DEG;..."). Keywords: durations: seconds per step (default: the
    fitted model's gait windows, the steps flowing one into the next, step/gait.py;
    a model without a gait, as the paper's, 0.8 s each from rest to rest); timings: optional [(t1, t2)] per step; from_frame: A's frame I; end: a
    Motion whose frame ``end_frame`` the last step goes into; model: "fitted",
    "paper" or a params.Model; body: A's Body; inputs: what the report records;
    include_timing; source: how the footprints were chosen; database: a step
    database (path or Database) or None.
    Returns (Motion, report, [transition result per step]). Errors name these parameters.
    """
    _motion("a", a)
    if options.get("end") is not None:
        _motion("end", options["end"])
    _body(options.get("body"))
    if not isinstance(prints, str) and (not isinstance(prints, (list, tuple)) or not prints
                                        or not all(isinstance(p, plan.Footprint) for p in prints)):
        raise UsageError(f"prints must be the --footprints text or a non-empty list of Footprints, not {_kind(prints)}")
    for name in ("from_frame", "end_frame"):
        _whole(name, options.get(name), optional=True)
    _model(options.get("model", "fitted"))
    _database("database", options.get("database"))
    for d in options.get("durations") or ():
        _number("durations", d)
    for pair in options.get("timings") or ():
        _numbers("timings", pair, 2)
    with in_parameters():
        return _steps(a, prints, **options)


def _steps(a, prints, *, durations=None, timings=None, from_frame=None, end=None, end_frame=None,
           model="fitted", body=None, inputs=None, include_timing=False, source="given", database=None) -> tuple:
    """:func:`steps`, its errors naming the command line's options."""
    if isinstance(prints, str):
        prints = plan.parse_footprints(prints)
    if not prints:
        raise UsageError("--footprints is empty")
    body = find_body(a) if body is None else body
    if (durations is not None and len(durations) != len(prints)) or (timings is not None and len(timings) != len(prints)):
        raise UsageError(f"give one duration (and timing) per footprint ({len(prints)})")
    limits.check_steps(len(prints), "--footprints")
    for d in durations or ():
        limits.check_duration(d, a.frame_time, "--durations")
    chosen_model = model if isinstance(model, params.Model) else params.model(model)
    # Steps that flow (step/gait.py): the windows and timings a person's steps have, unless given;
    # without a gait (the paper's model) each step runs from rest to rest, 0.8 s unless given.
    flowing = bool(chosen_model.gait_swing)
    durations_from = "given" if durations is not None else "gait" if flowing else "default"
    if flowing:
        laid_out = sequence.gait_of(a, body, prints, chosen_model, from_frame, durations)
        durations, timings = list(laid_out.durations), list(laid_out.timings) if timings is None else timings
    elif durations is None:
        durations = [timing.DEFAULT_DURATION] * len(prints)
    limits.check_frames(sum(durations) / a.frame_time + 1, "the steps together", a.frame_time)
    motion, results, seams = sequence.chain(a, body, prints, durations, timings, from_frame=from_frame, end=end,
                                            end_frame=end_frame, model=chosen_model,
                                            database=load_database(database), flowing=flowing)
    rep = report.build_steps(a, motion, body, prints, durations, results, seams, inputs or {}, source,
                             include_timing, flowing=flowing, durations_from=durations_from)
    check_landing(rep["steps"], body)
    return motion, rep, results


def check_landing(sections: list, body) -> None:
    """StepcliError when a step's stepping foot ends farther than REACH_MISS_M from its target
    (its report's final foot error): the pipeline checks what its IK reached, this what the clip
    shows, so a body whose parts are wrong (given as ``body``, or by a joint map) cannot pass silently."""
    for k, section in enumerate(sections):
        miss = section["summary"]["final_foot_error"] * body.metres_per_unit
        if miss > step_transition.REACH_MISS_M:
            step = f"step {k + 1}: " if len(sections) > 1 else ""
            raise StepcliError(f"{step}the {section['chosen']['stepping_foot']} foot ends {miss * 1000:.0f} mm from "
                               f"its target, beyond {step_transition.REACH_MISS_M * 1000:g} mm: the legs found "
                               "cannot put it there (are the pelvis and leg joints right? stepcli inspect CLIP)")


def steps_files(a_path, output, report_path, footprints: str, *, durations=None, timings=None,
                end_path=None, end_frame=None, joint_map=None, up=None, units=None, plot_path=None, view=None,
                **options) -> dict:
    """Read A (and the --end clip), run :func:`steps`, write the clip and report (and,
    with ``plot_path``, its figure; with ``view``, the viewer page: the steps beside
    the naive blend); returns the report. The outputs are checked before any work
    and written together (:func:`save_outputs`): nothing is written unless every
    step succeeds and every output is written."""
    if not isinstance(footprints, str):
        raise UsageError(f"footprints must be the --footprints text (L:X,Z;R:X,Z...), not {_kind(footprints)}")
    prints = plan.parse_footprints(footprints)
    check_writes({"A": a_path, "--end": end_path, "--joint-map": joint_map},
                 {"-o": output, "--report": report_path, "--plot": plot_path, "--view": view})
    check_outputs(output, plot_path)
    a = io.load(a_path)
    body = body_of(a, joint_map, up, units, source=a_path)
    end = None if end_path is None else io.load(end_path)
    inputs = {"a": str(a_path), "end": None if end_path is None else str(end_path), "footprints": footprints,
              "durations": durations, "timings": timings, **options}
    try:
        motion, rep, _ = _steps(
            a, prints, durations=plan.parse_numbers(durations, len(prints), "--durations"),
            timings=plan.parse_timings(timings, len(prints)), end=end, end_frame=end_frame, body=body,
            inputs=inputs, **options)
    except StepcliError as e:
        raise e.reworded(body.in_metres(str(e))).naming(a_path) from None
    rep["warnings"] += [label + n.text for label, n in report.labelled_notes(rep, duration_given=True)]
    page = None if view is None else _view().comparison_page(
        motion, rep, body, "steps" if str(output) == "-" else os.path.basename(str(output)), _naive_of(motion, rep))
    save_outputs(motion, rep, body, output, report_path, plot_path=plot_path, view=view, page=page)
    return rep


def _naive_of(motion, rep: dict):
    """The naive blend between the seam frames of a steps report's clip (``--concat`` included)."""
    first = rep.get("concat", {}).get("transition_first_frame", 0)
    return sequence.naive_between(motion, np.asarray(rep["plan"]["seam_frames"]) + first)


def transition_files(a_path, b_path, output, report_path=None, *, plot_path=None, joint_map=None, up=None,
                     units=None, view=None, **options) -> dict:
    """Read A and B, synthesise, write the clip (and the report, the plot and the viewer page);
    returns the report.

    The outputs are checked (formats, folders writable, none an input)
    before any work and written together (:func:`save_outputs`): nothing
    is written unless the whole transition succeeds and every output is
    written. ``plot_path``: a PNG of the report (the plot extra); ``view``: a
    path for the viewer page (the transition beside the naive blend).
    ``options`` are those of :func:`transition`.
    """
    check_writes({"A": a_path, "B": b_path, "--joint-map": joint_map},
                 {"-o": output, "--report": report_path, "--plot": plot_path, "--view": view})
    check_outputs(output, plot_path)
    a = io.load(a_path)
    b = a if _same_file(a_path, b_path) else io.load(b_path)  # a step within one take: read it once
    body = body_of(a, joint_map, up, units, source=a_path)
    try:
        motion, rep, result = _transition(a, b, replace(TransitionOptions(), **options), body,
                                          recorded_inputs(a_path, b_path, options))
    except StepcliError as e:
        named = str(a_path) in str(e) or str(b_path) in str(e)
        raise e.naming(None if named else f"{a_path} -> {b_path}") from None
    page = None if view is None else transition_page(a, b, motion, rep, body, output, result)
    save_outputs(motion, rep, body, output, report_path, plot_path=plot_path, view=view, page=page)
    return rep


def check_outputs(output, plot_path=None) -> None:
    """Before any work: the clip's format is known, and a plot is a PNG that can be drawn
    (the folders are :func:`check_writes`'s)."""
    io.check_format(output)
    if plot_path is not None:
        _plot().check_output(plot_path)


def transition_page(a, b, motion, rep: dict, body, output, result) -> str:
    """The viewer page of a transition: it, with its report, beside the naive blend between the
    same frames (:func:`naive_beside`; for several steps, between the seam poses); ``result``: the
    transition's :class:`stepcli.step.transition.Result` (None for several steps)."""
    name = "transition" if str(output) == "-" else os.path.basename(str(output))
    if rep["chosen"]["method"] != "step":
        return _view().comparison_page(motion, rep, body, name)
    if rep.get("kind") == "steps":
        return _view().comparison_page(motion, rep, body, name, _naive_of(motion, rep))
    blend, blend_rep = naive_beside(a, b, rep, result, body)
    return _view().comparison_page(motion, rep, body, name, blend, blend_rep)


def naive_beside(a, b, rep: dict, result, body) -> tuple:
    """(Motion, report) of the naive blend a step is compared with: from the same frame of A
    into the same placed B with the same target, the step's end pose (its ``result``, a
    :class:`stepcli.step.transition.Result`; ``rep`` its report), over the same frames;
    with ``--concat`` joined as the step is, B carried on from the blend's last frame."""
    naive = step_transition.naive(a, body, result.start, result.goal, result.timing)
    cmodel = com_model.segment_model(a.skeleton, body)
    com = body.ground(com_model.from_world(cmodel, naive.world_pos, naive.world_rot))
    blend_result = replace(result, method="blend", paths=None, synthesis=naive, achieved_com=com)
    blend_rep = report.build(blend_result, body, rep["inputs"])
    motion = Motion(a.skeleton, quat.normalize(naive.rotations), naive.translations, a.frame_time)
    if "concat" in rep:
        motion = joined(a, b, motion, blend_rep, body)
    return motion, blend_rep


def view_files(clips, output, reports=(), *, joint_map=None, up=None, units=None, layout=None, title=None,
               autoplay: bool = True, frames=None) -> dict:
    """`stepcli view`: one self-contained HTML page that plays the clip files ``clips``
    on one timeline, the k-th of ``reports`` (transition or steps reports) drawn over
    the k-th clip (docs/viewing.md). layout: "overlay", "side" or None (by distance).
    frames: (start, stop) of every clip to show, Python slice style (None: all, but of a
    ``--concat`` report's clip its transition and a second either side).
    Returns {"clips", "frames", "bytes", "decimated"}."""
    _paths("clips", clips)
    _paths("reports", reports, optional=True)
    _check_picture_writes(clips, reports, joint_map, output)
    return _view().view_files(clips, output, reports, joint_map=joint_map, up=up, units=units, layout=layout,
                               title=title, autoplay=autoplay, frames=frames)


def sheet_files(clips, output, reports=(), *, frames: int | None = None, joint_map=None, up=None,
                units=None, title=None, view: str = "body") -> dict:
    """`stepcli sheet`: a contact sheet (PNG) of the clip files ``clips``, side and top
    views of ``frames`` evenly spaced frames, a row pair per clip, the k-th of
    ``reports`` over the k-th clip (the plot extra; docs/viewing.md); ``view`` "legs":
    the side view of the feet and shins only, magnified. Returns {"clips", "frames", "bytes"}."""
    _paths("clips", clips)
    _paths("reports", reports, optional=True)
    _whole("frames", frames, optional=True, minimum=1)
    _check_picture_writes(clips, reports, joint_map, output)
    from . import sheet

    return sheet.sheet_files(clips, output, reports, frames=sheet.DEFAULT_FRAMES if frames is None else frames,
                             joint_map=joint_map, up=up, units=units, title=title, view=view)


def _view():
    """The viewer page module, imported when a page is made (not on every transition)."""
    from . import view

    return view


def _plot():
    """The plot module, imported when a figure is drawn (matplotlib is an extra)."""
    from . import plot

    return plot


def _check_picture_writes(clips, reports, joint_map, output) -> None:
    inputs = ({f"CLIP {k + 1}": c for k, c in enumerate(clips)}
              | {f"--report {k + 1}": r for k, r in enumerate(reports or ())}
              | {"--joint-map": joint_map})
    check_writes(inputs, {"-o": output})


def recorded_inputs(a_path, b_path, options: dict) -> dict:
    """The report's ``inputs``: the clips' paths as given and the options (not --timings);
    the bundled step database is named ``"bundled"``, not by where the package lies."""
    out = {"a": str(a_path), "b": str(b_path),
           **{k: _jsonable(v) for k, v in options.items() if k != "include_timing"}}
    if out.get("db") is not None and default_database() is not None and _same_file(out["db"], default_database()):
        out["db"] = BUNDLED
    return out


def target_of_step(a, body, step, stepping_foot: str, from_frame=None) -> tuple:
    """(floor target (2,) in A's world and units, stepping foot) of ``--step FORWARD,LEFT``.

    step: (forward, left) metres, where the stepping ankle lands relative to the
    support ankle at A's frame I, along the support foot's facing frame
    (:func:`stepcli.step.database.support_frame`: forward = ankle to toe on the
    floor, left = up x forward). With ``stepping_foot`` "auto" the sign of
    ``left`` picks the foot: a target to the left of the support foot is the left foot's.
    """
    _numbers("step", step, 2)
    _choice("stepping_foot", stepping_foot, ("auto", "left", "right"))
    _whole("from_frame", from_frame, optional=True)
    forward_m, left_m = (float(v) for v in step)
    if stepping_foot == "auto":
        if left_m == 0.0:
            raise UsageError(f"--step {forward_m:g},0 lands straight ahead of the support foot, so either foot "
                             f"could take it: give --stepping-foot left or right")
        stepping_foot = "left" if left_m > 0 else "right"
    support = "right" if stepping_foot == "left" else "left"
    frame = stages.check_frame(a, from_frame, a.num_frames - 1, "--from-frame", "A")
    wrot, wpos = kinematics.forward(a.skeleton.parents, a.rotations[frame], a.translations[frame])
    origin, forward, left = database.support_frame(body, wrot, wpos, support, a.skeleton)
    point = origin + (forward_m * forward + left_m * left) / body.metres_per_unit
    return tuple(float(v) for v in body.ground(point)), stepping_foot


def _in_metres(body, targeted: bool, work):
    """Run ``work()``; a pipeline error giving lengths in file units gets them in metres too
    (the pipeline measures in file units), and, for a ``targeted`` request on a
    non-Y-up clip, names its floor axes."""
    try:
        return work()
    except StepcliError as e:
        text = body.in_metres(str(e))
        if body.up_axis != 1 and targeted:
            axes = body.floor_names
            text += f" (the floor axes of this {'XYZ'[body.up_axis]}-up clip are {axes}: --foot {axes})"
        if text == str(e):
            raise
        raise e.reworded(text) from None


def describe_example(chosen: dict, db) -> None:
    """Make a report's ``chosen.example`` say where the example is and under which
    licence, in paths a user can use: ``clip`` inside the ``database`` (as the
    user named it, or "bundled"), ``source`` the capture's folder and file name
    (not the path the database was built from), ``licence`` {name, restricted}."""
    info = chosen.get("example")
    if not info or db is None:
        return
    try:
        example = database.find(db, info["name"])
    except StepcliError:
        return
    bundled = default_database() is not None and _same_file(db.path, default_database())
    info["database"] = BUNDLED if bundled else db.path
    info["clip"] = example.file
    info["source"] = "/".join(example.source.replace("\\", "/").split("/")[-2:])
    info["licence"] = licence_of(db, example)


# "LICENSE: CC BY-NC 4.0 for both datasets (per README)." -> "CC BY-NC 4.0"
LICENCE_LINE = re.compile(r"LICEN[CS]E:\s*(.*?)\s*(?:\(|\. |\.$|,|;| for |$)", re.MULTILINE)
RESTRICTED = re.compile(r"\bNC\b|\bND\b|non-?commercial|no ?derivatives", re.IGNORECASE)


def licence_of(db, example) -> dict | None:
    """{"name", "restricted", "file"} of the licence file the database keeps for the
    example's source folder (``<FOLDER>_*LICENSE*``, see docs/database.md), or None.
    ``restricted``: non-commercial or no-derivatives terms (CC BY-NC, ND)."""
    folder = os.path.basename(os.path.dirname(example.source.replace("\\", "/"))).upper()
    for name in db.licences:
        if not name.startswith(folder + "_"):
            continue
        key = (os.path.abspath(db.path), name)
        if key not in _LICENCES:
            try:
                with open(os.path.join(db.path, name), encoding="utf-8", errors="replace") as f:
                    text = f.read(20_000)
            except OSError:
                continue
            match = LICENCE_LINE.search(text)
            terms = match.group(1).strip() if match else ""
            _LICENCES[key] = {"name": terms or f"see {name}", "restricted": bool(RESTRICTED.search(terms or text)),
                              "file": name}
        return _LICENCES[key]
    return None


_LICENCES = {}


def save_outputs(motion, rep: dict, body, output, report_path=None, *, plot_path=None, view=None,
                 page: str | None = None, lock: bool = True) -> None:
    """Write a transition's or steps' clip (labelled with the body's unit) and, if asked,
    its report, its plot (drawn from ``rep``) and the viewer page ``page`` at ``view``,
    together: all renamed into place once all are written, none left behind on
    failure (:class:`stepcli.io.atomic.Transaction`; ``lock`` False for a batch's jobs,
    whose batch holds the folder)."""
    with atomic.Transaction(lock=lock) as t:
        t.write_bytes(output, io.encode(motion, output, metres_per_unit=body.metres_per_unit))
        if report_path is not None:
            t.write_text(report_path, report.dumps(rep))
        if plot_path is not None:
            t.write_bytes(plot_path, _plot().png_bytes(rep))
        if view is not None:
            t.write_text(view, page)


def check_writes(inputs: dict, outputs: dict) -> None:
    """UsageError (before any work) when a file to be written is one of the
    inputs, or two outputs are one file; StepcliError (exit 1) when an output's
    folder is missing or not writable. inputs / outputs: {option: path or
    None}; an input that is no path (a joint map given as a dict) is skipped;
    ``-`` (standard output) is no file."""
    written = [(option, path) for option, path in outputs.items() if path is not None and str(path) != "-"]
    for option, path in written:
        check_folder(option, path)
    for option, path in written:
        for source in inputs.values():
            if isinstance(source, (str, os.PathLike)) and _same_file(path, source):
                raise UsageError(f"{option} {path} would overwrite the input {source}")
    seen = {}
    for option, path in written:
        key = os.path.realpath(path)
        if key in seen:
            raise UsageError(f"{option} {path} is the file {seen[key][0]} {seen[key][1]} writes too")
        seen[key] = (option, path)


def check_folder(option, path) -> None:
    """StepcliError (exit 1) naming ``path`` when it is a folder, or its folder is missing or not writable."""
    folder = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        raise StepcliError(f"{option} {path}: is a folder, not a file")
    if not os.path.isdir(folder):
        raise StepcliError(f"{option} {path}: cannot write: the folder {os.path.dirname(str(path)) or folder} "
                           f"does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise StepcliError(f"{option} {path}: cannot write in the folder {os.path.dirname(str(path)) or folder} "
                           f"(permission denied)")


def one_line_summary(rep: dict) -> str:
    """A human summary of a transition report: frames, the step, the headline errors in mm,
    then what they do not show (a lowered pelvis, no step, the example's origin: :func:`stepcli.report.notes`)."""
    try:
        return _summary_line(rep)
    except (KeyError, TypeError, ValueError, AttributeError, IndexError):
        raise UsageError("one_line_summary needs a report as transition() or steps() returns it "
                         "(docs/report.md)") from None


def _summary_line(rep: dict) -> str:
    chosen, mm = rep["chosen"], rep["summary_mm"]
    frames = rep["concat"]["total_frames"] if "concat" in rep else chosen["frames"]["count"]
    metres = np.linalg.norm(np.subtract(chosen["target"], chosen["start_foot"])) * rep["units"]["metres_per_unit"]
    text = (f"{frames} frames, {chosen['stepping_foot']} foot moves {metres:.2f} m in {chosen['duration']:.2f} s "
            f"({chosen['method']}{', ' + chosen['model'] + ' model' if chosen['model'] else ''}"
            f"{', example ' + chosen['example']['name'] if chosen.get('example') else ''}); "
            f"support slide {mm['support_foot_slide']:.2f} mm, final foot error {mm['final_foot_error']:.2f} mm")
    if mm["max_com_error"] is not None:
        text += f", max COM error {mm['max_com_error']:.2f} mm"
    given = rep["inputs"].get("duration") is not None
    return text + "".join(f"; {label}{n.short}" for label, n in report.labelled_notes(rep, given))


def _jsonable(v):
    if isinstance(v, (tuple, list, np.ndarray)):
        return [float(x) for x in v]
    return v


def _same_file(a, b) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False

