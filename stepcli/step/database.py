"""Section 7: the step database, examples of single steps from rest and the
nearest one to a desired step.

A database is a folder: one BVH per example (a from-rest step with up to
MARGIN_S of each double stance around it, cut from a capture, or its left/right
mirror image) and ``index.json`` describing them. Every position in the index
is in the support foot's facing frame at lift-off: origin the support ankle
on the floor, ``forward`` the support ankle->toe direction on the floor,
``left`` = up x forward; given as (forward, left) both in file units and in
leg lengths (hip-to-ankle). Times are seconds from the example's first frame:
t0 = example start, t1 = lift-off (first frame the stepping foot is off the
floor), t2 = landing (first frame back in contact), t3 = example end.

The selection (:func:`select`) compares a query in leg lengths, built with
:func:`relative_target` in the same frame, with each example's target (the
stepping ankle on the example's last frame).
"""

import glob
import json
import os
import re
import shutil
import tempfile
from dataclasses import dataclass, field, fields
from importlib import resources

import numpy as np
from scipy.optimize import minimize_scalar
from tqdm import tqdm

from .. import io
from ..body import com as com_model
from ..body import contacts, kinematics
from ..body.mirror import mirror as mirror_motion
from ..body.skeleton import find_body, foot_heading
from ..errors import StepcliError
from ..io.atomic import atomic_write_text
from . import com_path

FORMAT = "stepcli-steps"
VERSION = 1
INDEX = "index.json"
MARGIN_S = 0.5  # seconds of double stance kept before lift-off and after landing
DEFAULT_MIN_DISTANCE = 0.1  # leg lengths
# An example must start and end standing (contacts.standing): this drops
# "steps" on the knees or while getting up (LAFAN1 fallAndGetUp).
SIG_DIGITS = 6  # floats in index.json
LICENCE_GLOB = ("*LICENSE*", "*LICENCE*")
PAPER_FOOT_WIDTH = 0.08


@dataclass(frozen=True)
class Example:
    """One step example as the index describes it (see the module notes for frames and units).

    name / file: stable name and its BVH file inside the database folder
        (a mirrored example names its original's file).
    source / source_frames: capture path as given to the build, and the
        example's (first, last) frames in it, inclusive.
    signature / names: :meth:`Skeleton.signature` and joint names of its skeleton.
    side: the stepping foot, "left" or "right" (mirrored examples count as theirs).
    relative_target / target: stepping ankle on the last frame, (forward, left),
        leg lengths / file units.
    relative_start / start: stepping ankle on the first frame, the same way.
    duration: seconds, t3 - t0. timings: (t0, t1, t2, t3) seconds.
    com_displacement / relative_com_displacement: ground COM, last frame minus
        first, (forward, left), file units / leg lengths.
    lean_deg: support ankle -> COM from vertical at lift-off, degrees.
    foot_width: w of the least-squares Gaussian (centre 0.5, peak 1) on the
        stepping ankle's peak-normalised speed over the swing window t1..t2.
    leg_length (file units), metres_per_unit, frame_time (seconds), mirrored.
    """

    name: str
    file: str
    source: str
    source_frames: tuple
    signature: str
    names: tuple
    side: str
    relative_target: tuple
    target: tuple
    relative_start: tuple
    start: tuple
    duration: float
    timings: tuple
    com_displacement: tuple
    relative_com_displacement: tuple
    lean_deg: float
    foot_width: float
    leg_length: float
    metres_per_unit: float
    frame_time: float
    mirrored: bool

    @property
    def support(self) -> str:
        return "right" if self.side == "left" else "left"

    @property
    def step_vector(self) -> np.ndarray:
        """(2,) stepping ankle displacement, first to last frame, leg lengths (forward, left)."""
        return np.subtract(self.relative_target, self.relative_start)

    @property
    def distance(self) -> float:
        """Step length in leg lengths (ground displacement of the stepping ankle)."""
        return float(np.linalg.norm(self.step_vector))


@dataclass(frozen=True)
class Database:
    """A loaded step database: its folder, the examples in index order, build settings
    (``joint_map``: the one it was built with, for reading its examples' bodies; {} for none)."""

    path: str
    examples: tuple
    min_distance: float
    mirror: bool
    licences: tuple
    joint_map: dict = field(default_factory=dict)


# ---- the support foot's facing frame -------------------------------------------------

def support_frame(body, world_rot, world_pos, support_side, skeleton=None) -> tuple:
    """(origin, forward, left), each (3,) in world coordinates, of one pose's
    support-foot facing frame: the support ankle, and unit floor vectors
    (zero along up) ankle->toe and up x forward.

    world_rot (J, 4), world_pos (J, 3): world joint transforms, file units.
    ``skeleton`` is needed only when the foot has no toe joint (its End Site
    gives the direction).
    """
    if skeleton is None and body.legs[support_side].toe is None:
        raise StepcliError(f"the {support_side} foot has no toe joint: pass the skeleton to find its direction")
    heading = foot_heading(body, world_rot, world_pos, support_side, skeleton)
    forward = body.from_ground(heading, 0.0)
    # left = up x forward: its handedness follows the world's axes.
    left = np.cross(body.up, forward)
    return world_pos[body.legs[support_side].ankle], forward, left


def in_frame(frame: tuple, points: np.ndarray, vector: bool = False) -> np.ndarray:
    """World points (..., 3) as (..., 2) (forward, left) in ``frame``, file units;
    with ``vector`` they are displacements (the origin does not apply)."""
    origin, forward, left = frame
    d = points - (0.0 if vector else origin)
    return np.stack([d @ forward, d @ left], axis=-1)


def relative_target(body, world_rot, world_pos, support_side, point, skeleton=None) -> np.ndarray:
    """(2,) (forward, left) of world ``point`` (3,) in leg lengths, in the support
    foot's facing frame of the pose ``world_rot`` (J, 4), ``world_pos`` (J, 3).

    The frame the index uses, so a query built here compares with
    :attr:`Example.relative_target`. Pass ``skeleton`` for toe-less feet.
    """
    frame = support_frame(body, world_rot, world_pos, support_side, skeleton)
    return in_frame(frame, np.asarray(point, float)) / body.leg_length


# ---- what the index says about one example ----------------------------------------

def ankle_speed(world_pos: np.ndarray, body, side: str, frame_time: float) -> np.ndarray:
    """(F,) speed of a stepping ankle, file units/s (central differences, not smoothed)."""
    return np.linalg.norm(np.gradient(world_pos[:, body.legs[side].ankle], frame_time, axis=0), axis=-1)


def swing_profile(speed: np.ndarray, frame_time: float, timings) -> tuple:
    """(x, y): normalised time (t - t1) / (t2 - t1) on every frame and the speed
    divided by its peak over the swing window 0 <= x <= 1."""
    t = np.arange(len(speed)) * frame_time
    x = (t - timings[1]) / max(timings[2] - timings[1], 1e-9)
    inside = (x >= -1e-9) & (x <= 1 + 1e-9)
    peak = max(float(speed[inside].max()) if inside.any() else 0.0, 1e-12)
    return x, speed / peak


def gaussian(x, w) -> np.ndarray:
    """The paper's normalised bell, exp(-(x - 0.5)^2 / 2w^2) (peak 1 at x = 0.5)."""
    return np.exp(-((np.asarray(x) - 0.5) ** 2) / (2.0 * w * w))


def fit_width(x: np.ndarray, y: np.ndarray) -> float:
    """Least-squares w of :func:`gaussian` on samples with 0 <= x <= 1."""
    inside = (x >= -1e-9) & (x <= 1 + 1e-9)
    xs, ys = x[inside], y[inside]
    result = minimize_scalar(lambda w: float(np.sum((ys - gaussian(xs, w)) ** 2)),
                             bounds=(0.01, 1.0), method="bounded", options={"xatol": 1e-6})
    return float(result.x)


def com_ground(motion, body, world_rot, world_pos) -> np.ndarray:
    """(F, 3) world COM (de Leva segment model), file units."""
    model = com_model.segment_model(motion.skeleton, body)
    return com_model.from_world(model, world_pos, world_rot)


def describe(motion, body, side: str, lift: int, landing: int) -> dict:
    """The index fields of an example clip whose stepping foot ``side`` lifts off
    at frame ``lift`` and lands at frame ``landing`` (frames of ``motion``)."""
    world_rot, world_pos = kinematics.motion_forward(motion)
    support = "right" if side == "left" else "left"
    dt = motion.frame_time
    L = body.leg_length
    frame = support_frame(body, world_rot[lift], world_pos[lift], support, motion.skeleton)
    ankle = world_pos[:, body.legs[side].ankle]
    target, start = in_frame(frame, ankle[-1]), in_frame(frame, ankle[0])
    com = com_ground(motion, body, world_rot, world_pos)
    com_shift = in_frame(frame, com[-1] - com[0], vector=True)
    _, lean = com_path.lean_slope(world_pos[lift, body.legs[support].ankle], com[lift], body.up_axis, 1.0, 1.0)
    timings = (0.0, lift * dt, landing * dt, (motion.num_frames - 1) * dt)
    x, y = swing_profile(ankle_speed(world_pos, body, side, dt), dt, timings)
    return {
        "signature": motion.skeleton.signature(),
        "names": tuple(motion.skeleton.names),
        "side": side,
        "relative_target": tuple(target / L),
        "target": tuple(target),
        "relative_start": tuple(start / L),
        "start": tuple(start),
        "duration": timings[3],
        "timings": timings,
        "com_displacement": tuple(com_shift),
        "relative_com_displacement": tuple(com_shift / L),
        "lean_deg": float(np.degrees(lean)),
        "foot_width": fit_width(x, y),
        "leg_length": L,
        "metres_per_unit": body.metres_per_unit,
        "frame_time": dt,
    }


# ---- building ---------------------------------------------------------------------

def source_files(sources) -> list:
    """The BVH files named by ``sources`` (files, or folders searched recursively),
    as given (folder + relative path), sorted, without repeats."""
    found = []
    for src in sources:
        src = os.fspath(src)
        if os.path.isdir(src):
            for root, dirs, files in os.walk(src):
                dirs.sort()
                found += [os.path.join(root, f) for f in sorted(files) if f.lower().endswith(".bvh")]
        elif os.path.isfile(src):
            found.append(src)
        else:
            raise StepcliError(f"{src}: no such file or folder", 2)
    unique = {}
    for path in found:
        unique.setdefault(os.path.realpath(path), path)
    return sorted(unique.values())


def cut_window(step, num_frames: int, frame_time: float) -> tuple:
    """(first, last) frames, inclusive, of the example around a step: up to
    MARGIN_S of each double stance, and at least one stance frame on each side."""
    margin = max(1, int(round(MARGIN_S / frame_time)))
    first = max(step.stance_before[0], step.lift_off - margin)
    last = min(step.stance_after[1] - 1, step.landing + margin, num_frames - 1)
    return first, last


def upright(motion, body) -> bool:
    """Whether the body stands (:func:`stepcli.body.contacts.standing`) on the first and last frames."""
    _, pos = kinematics.motion_forward(motion.frames([0, motion.num_frames - 1]))
    return bool(np.all(contacts.standing(pos, body)))


def example_name(source: str, lift: int, side: str, mirrored: bool) -> str:
    """``<folder>-<file stem>-<lift-off frame>-<side>[-mirrored]``, filesystem-safe."""
    folder = os.path.basename(os.path.dirname(os.path.abspath(source)))
    stem = os.path.splitext(os.path.basename(source))[0]
    safe = lambda text: re.sub(r"[^A-Za-z0-9_.-]+", "_", text)  # noqa: E731
    return f"{safe(folder)}-{safe(stem)}-{lift:05d}-{side}" + ("-mirrored" if mirrored else "")


def examples_of_file(path: str, min_distance: float, mirror: bool, joint_map: dict | None = None) -> list:
    """(Example fields dict, Motion) for every upright from-rest step of one capture.

    A mirrored example shares its original's BVH file (``mirrored`` says to
    mirror it on reading, see :func:`example_motion`): the database stays
    half the size and the mirror is recomputed exactly. ``joint_map``: as
    :func:`stepcli.body.skeleton.find_body` takes it.
    """
    motion = io.load(path)
    try:
        body = find_body(motion, joint_map)
    except StepcliError as e:
        raise StepcliError(f"{path}: {e}") from None
    out = []
    for step in contacts.find_steps(motion, body):
        if not step.from_rest or step.distance < min_distance * body.leg_length:
            continue
        first, last = cut_window(step, motion.num_frames, motion.frame_time)
        clip = motion.frames(slice(first, last + 1))
        if not upright(clip, body):
            continue
        lift, landing = step.lift_off - first, step.landing - first
        variants = [(clip, step.side, False)]
        if mirror:
            variants.append((mirror_motion(clip, body), "right" if step.side == "left" else "left", True))
        file = example_name(path, step.lift_off, step.side, False) + ".bvh"
        for m, side, mirrored in variants:
            info = describe(m, body, side, lift, landing)
            info.update(name=example_name(path, step.lift_off, step.side, mirrored), file=file,
                        source=path.replace(os.sep, "/"), source_frames=(first, last), mirrored=mirrored)
            out.append((info, m))
    return out


def build(sources, out_dir, min_distance: float = DEFAULT_MIN_DISTANCE, mirror: bool = False,
          exclude=None, progress: bool | None = None, joint_map: dict | None = None, skip=None) -> Database:
    """Scan ``sources`` (BVH files or folders) and write a database to ``out_dir``.

    exclude: optional predicate on a source path (as given); files it accepts
    are skipped (for leave-one-subject-out databases). progress: show a tqdm
    bar on stderr (None: only when stderr is a terminal). joint_map: for every
    source's skeleton. skip: optional callable(path, message); given, a source
    that cannot be read or mapped is passed to it and left out instead of
    stopping the build. The folder is
    written whole in a temporary sibling and then swapped in, so a failed
    build leaves the old one; an existing ``out_dir`` must be a step database
    or empty. Returns the database as :func:`load` reads it.
    """
    if not min_distance >= 0:
        raise StepcliError(f"--min-distance must be >= 0, not {min_distance}", 2)
    out_dir = os.fspath(out_dir)
    _check_replaceable(out_dir)
    files = [f for f in source_files(sources) if exclude is None or not exclude(f)]
    entries, licences = [], {}
    bar = tqdm(files, desc="scanning", unit="file", disable=None if progress is None else not progress)
    parent = os.path.dirname(os.path.abspath(out_dir))
    os.makedirs(parent, exist_ok=True)
    tmp = tempfile.mkdtemp(dir=parent, prefix="." + os.path.basename(out_dir) + ".")
    try:
        for path in bar:
            try:
                found = examples_of_file(path, min_distance, mirror, joint_map)
            except StepcliError as e:
                if skip is None:
                    raise
                skip(path, str(e))
                continue
            for info, motion in found:
                if not info["mirrored"]:
                    io.save(motion, os.path.join(tmp, info["file"]))
                entries.append(info)
            if found:
                licences.update(_licences_beside(path))
        names = [e["name"] for e in entries]
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})[0]
            raise StepcliError(f"two sources give the example name '{dup}' (same folder and file names)")
        for name, src in sorted(licences.items()):
            shutil.copyfile(src, os.path.join(tmp, name))
        index = {
            "format": FORMAT,
            "version": VERSION,
            "min_distance": min_distance,
            "mirror": bool(mirror),
            "margin_s": MARGIN_S,
            "licences": sorted(licences),
            "frames": "(forward, left) in the support foot's facing frame at lift-off; see docs/database.md",
            "examples": [_jsonable(e) for e in entries],
        }
        if joint_map:
            index["joint_map"] = dict(joint_map)
        atomic_write_text(os.path.join(tmp, INDEX), json.dumps(index, indent=1) + "\n")
        os.chmod(tmp, 0o755)
        _swap_in(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return load(out_dir)


def _licences_beside(path: str) -> dict:
    """{name in the database: source path} of licence files next to a capture,
    named ``<FOLDER>_<file>`` as in sample_bvh/."""
    folder = os.path.dirname(os.path.abspath(path))
    found = sorted({p for pattern in LICENCE_GLOB for p in glob.glob(os.path.join(folder, pattern))})
    return {f"{os.path.basename(folder).upper()}_{os.path.basename(p)}": p for p in found if os.path.isfile(p)}


def _check_replaceable(out_dir: str):
    if os.path.isfile(out_dir):
        raise StepcliError(f"{out_dir}: exists and is a file, not a database folder", 2)
    if os.path.isdir(out_dir) and os.listdir(out_dir) and not os.path.isfile(os.path.join(out_dir, INDEX)):
        raise StepcliError(f"{out_dir}: exists, is not empty and holds no {INDEX}; refusing to replace it", 2)


def _swap_in(tmp: str, out_dir: str):
    """Put the finished folder ``tmp`` at ``out_dir``, removing the old database after."""
    if not os.path.exists(out_dir):
        os.replace(tmp, out_dir)
        return
    old = tempfile.mkdtemp(dir=os.path.dirname(tmp), prefix="." + os.path.basename(out_dir) + ".old.")
    os.rmdir(old)
    os.replace(out_dir, old)
    os.replace(tmp, out_dir)
    shutil.rmtree(old)


def _jsonable(entry: dict) -> dict:
    """Index entry in field order with floats at SIG_DIGITS significant digits (byte-stable)."""
    def conv(v):
        if isinstance(v, (bool, str, int)) or v is None:
            return v
        if isinstance(v, (float, np.floating)):
            return float(f"{float(v):.{SIG_DIGITS}g}")
        if isinstance(v, (tuple, list, np.ndarray)):
            return [conv(x) for x in v]
        if isinstance(v, np.integer):
            return int(v)
        raise TypeError(f"cannot store {type(v).__name__} in the index")
    return {f.name: conv(entry[f.name]) for f in fields(Example)}


# ---- reading and selecting ---------------------------------------------------------

def load(path) -> Database:
    """Read and check a database folder (or its index.json).

    Raises StepcliError naming the file when the index is missing, not JSON,
    not a step database, or an entry lacks a field or its BVH file.
    """
    path = os.fspath(path)
    folder = os.path.dirname(path) if os.path.basename(path) == INDEX and os.path.isfile(path) else path
    index_path = os.path.join(folder, INDEX)
    try:
        with open(index_path, encoding="utf-8") as f:
            data = json.load(f)
    except FileNotFoundError:
        raise StepcliError(f"{index_path}: no step database index here (build one with 'stepcli db build')") from None
    except (OSError, ValueError) as e:
        raise StepcliError(f"{index_path}: cannot read the step database index: {e}") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise StepcliError(f"{index_path}: not a stepcli step database index (format is not '{FORMAT}')")
    if data.get("version") != VERSION:
        raise StepcliError(f"{index_path}: index version {data.get('version')!r}, this stepcli reads {VERSION}")
    raw = data.get("examples")
    if not isinstance(raw, list):
        raise StepcliError(f"{index_path}: 'examples' must be a list")
    examples = tuple(_example(e, i, index_path, folder) for i, e in enumerate(raw))
    return Database(folder, examples, float(data.get("min_distance", 0.0)), bool(data.get("mirror", False)),
                    tuple(data.get("licences", ())), dict(data.get("joint_map") or {}))


def _example(entry, i, index_path, folder) -> Example:
    where = f"{index_path}: example {i}"
    if not isinstance(entry, dict):
        raise StepcliError(f"{where} is not an object")
    missing = [f.name for f in fields(Example) if f.name not in entry]
    if missing:
        raise StepcliError(f"{where} lacks {', '.join(missing)}")
    try:
        values = {}
        for f in fields(Example):
            v = entry[f.name]
            if f.type is tuple:
                values[f.name] = tuple(v if f.name == "names" else _numbers(v, f.name))
            elif f.type is float:
                values[f.name] = float(v)
            elif f.type is bool:
                values[f.name] = bool(v)
            else:
                values[f.name] = str(v)
    except (TypeError, ValueError) as e:
        raise StepcliError(f"{where} ({entry.get('name', '?')}): bad field: {e}") from None
    ex = Example(**values)
    if ex.side not in ("left", "right"):
        raise StepcliError(f"{where} ({ex.name}): side must be left or right, not '{ex.side}'")
    for name, n in (("relative_target", 2), ("timings", 4)):
        if len(getattr(ex, name)) != n:
            raise StepcliError(f"{where} ({ex.name}): {name} must have {n} numbers")
    if not os.path.isfile(os.path.join(folder, ex.file)):
        raise StepcliError(f"{where} ({ex.name}): its clip {os.path.join(folder, ex.file)} is missing")
    return ex


def _numbers(v, name):
    """A list of finite numbers from the index; frame numbers stay integers."""
    values = [int(x) if name == "source_frames" else float(x) for x in v]
    if not all(np.isfinite(values)):
        raise ValueError(f"{name} is not finite")
    return values


def select(db: Database, side: str, relative_target: np.ndarray, signature: str | None = None) -> tuple:
    """(Example, distance in leg lengths): the example nearest ``relative_target``.

    side: the stepping foot wanted; only examples stepping with it count
    (mirrored ones included). relative_target: (2,) (forward, left) leg lengths
    in the support foot's facing frame (:func:`relative_target`). signature:
    when some candidates have this skeleton signature, only those are
    considered. Ties go to the first by name.
    """
    if side not in ("left", "right"):
        raise StepcliError(f"stepping foot must be left or right, not '{side}'", 2)
    query = np.asarray(relative_target, float).reshape(2)
    candidates = [e for e in db.examples if e.side == side]
    if not candidates:
        raise StepcliError(f"{db.path}: the step database has no {side}-foot examples"
                           + ("" if db.mirror else " (build it with --mirror to add mirrored ones)"))
    same = [e for e in candidates if signature is not None and e.signature == signature]
    pool = same or candidates
    dist = [float(np.linalg.norm(np.subtract(e.relative_target, query))) for e in pool]
    best = min(range(len(pool)), key=lambda k: (dist[k], pool[k].name))
    return pool[best], dist[best]


def example_motion(db: Database, example: Example):
    """The example's clip as a Motion: its BVH in the database folder, mirrored
    left/right for a mirrored example (whose file is its original's). Read once
    per process (a batch worker reuses it for every job)."""
    key = (os.path.abspath(db.path), example.name)
    if key not in _MOTIONS:
        motion = io.load(os.path.join(db.path, example.file))
        if example.mirrored:
            motion = mirror_motion(motion, find_body(motion, db.joint_map, units=example.metres_per_unit))
        _MOTIONS[key] = motion
    return _MOTIONS[key]


_MOTIONS = {}


def find(db: Database, name: str) -> Example:
    """The example called ``name``; StepcliError listing near names if none."""
    for e in db.examples:
        if e.name == name:
            return e
    near = [e.name for e in db.examples if name.lower() in e.name.lower()][:5]
    hint = f" (did you mean {', '.join(near)}?)" if near else ""
    raise StepcliError(f"{db.path}: no example named '{name}'{hint}", 2)


def default_path() -> str | None:
    """The bundled database folder (stepcli/data/steps) when it has an index, else None."""
    folder = resources.files("stepcli") / "data" / "steps"
    return str(folder) if (folder / INDEX).is_file() else None
