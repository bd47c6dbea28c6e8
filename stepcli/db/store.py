"""The step database on disk: building one from captures, the folder format, reading it back.

A database is a folder: one BVH per captured example (a from-rest step with
up to ``database.MARGIN_S`` of each double stance around it, cut from a
capture; a mirrored example shares its original's file) and ``index.json``
describing them (the fields of :class:`stepcli.step.database.Example`, in the
frames :mod:`stepcli.step.database` defines), with the licence files of the
sources beside them. A build writes the whole folder in a temporary sibling
and swaps it in, so a failed build leaves the old one.
"""

import functools
import glob
import json
import os
import re
import shutil
import tempfile
from dataclasses import MISSING, fields
from importlib import resources

import numpy as np

from .. import io, limits
from ..body import contacts
from ..body.mirror import mirror as mirror_motion
from ..body.skeleton import check_joint_map, find_body
from ..errors import StepcliError, quoted
from ..io import inputs
from ..io.atomic import atomic_write_text
from ..step.database import DEFAULT_MIN_DISTANCE, MARGIN_S, Database, Example, cut_window, describe, upright

FORMAT = "stepcli-steps"
VERSION = 1
INDEX = "index.json"
SIG_DIGITS = 6  # floats in index.json
LICENCE_GLOB = ("*LICENSE*", "*LICENCE*")


def source_files(sources, skip_dir=None) -> list:
    """The BVH files named by ``sources`` (files, or folders searched recursively),
    as given (folder + relative path), sorted, without repeats. A folder search
    does not enter ``skip_dir`` (the database being built: its examples are not sources)."""
    skip = os.path.realpath(skip_dir) if skip_dir is not None else None
    found = []
    for src in sources:
        src = os.fspath(src)
        if os.path.isdir(src):
            for root, dirs, files in os.walk(src):
                dirs[:] = sorted(d for d in dirs if os.path.realpath(os.path.join(root, d)) != skip)
                found += [os.path.join(root, f) for f in sorted(files) if f.lower().endswith(".bvh")]
        elif os.path.isfile(src):
            found.append(src)
        else:
            raise StepcliError(f"{src}: no such file or folder", 2)
    unique = {}
    for path in found:
        unique.setdefault(os.path.realpath(path), path)
    return sorted(unique.values())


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
    source's skeleton, kept in the index. skip: optional callable(path,
    message); given, a source that cannot be read or mapped is passed to it
    and left out instead of stopping the build. The folder is
    written whole in a temporary sibling and then swapped in, so a failed
    build leaves the old one; an existing ``out_dir`` must be a step database
    or empty. Returns the database as :func:`load` reads it.
    """
    from tqdm import tqdm  # building only: kept off the transition path, which loads databases

    if not min_distance >= 0:
        raise StepcliError(f"--min-distance must be >= 0, not {min_distance}", 2)
    out_dir = os.fspath(out_dir)
    files = [f for f in source_files(sources, skip_dir=out_dir) if exclude is None or not exclude(f)]
    _check_replaceable(out_dir, files)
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


def _check_replaceable(out_dir: str, sources: list):
    """Refuse an ``out_dir`` that is not ours to replace: a file, a folder holding a
    source, or a non-empty folder that is not a whole stepcli database (an index
    with its format marker, and nothing beside it that the index does not name).
    A build replaces the folder whole, so anything else in it would be deleted."""
    if os.path.isfile(out_dir):
        raise StepcliError(f"{out_dir}: exists and is a file, not a database folder", 2)
    if not os.path.isdir(out_dir):
        return
    real = os.path.realpath(out_dir)
    inside = [s for s in sources if os.path.realpath(s).startswith(real + os.sep)]
    if inside:
        raise StepcliError(f"{out_dir}: holds the source {inside[0]}; refusing to replace it "
                           "(write the database to another folder)", 2)
    entries = sorted(os.listdir(out_dir))
    if not entries:
        return
    index_path = os.path.join(out_dir, INDEX)
    if not os.path.isfile(index_path):
        raise StepcliError(f"{out_dir}: exists, is not empty and holds no {INDEX}; refusing to replace it", 2)
    try:
        data = inputs.read_json(index_path, "the step database index")
    except (StepcliError, ValueError):
        data = None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise StepcliError(f"{index_path}: not a stepcli step database index; refusing to replace {out_dir}", 2)
    licences, examples = data.get("licences"), data.get("examples")
    named = {INDEX}
    named |= {n for n in licences if isinstance(n, str)} if isinstance(licences, list) else set()
    named |= {e.get("file") for e in examples if isinstance(e, dict)} if isinstance(examples, list) else set()
    foreign = [e for e in entries if e not in named]
    if foreign:
        raise StepcliError(f"{out_dir}: holds {foreign[0]}, which is not part of its step database; "
                           "refusing to replace it", 2)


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


def load(path) -> Database:
    """Read and check a database folder (or its index.json).

    Raises StepcliError naming the file when the index is missing, not JSON,
    not a step database, or an entry lacks a field or its BVH file.
    """
    path = os.fspath(path)
    folder = os.path.dirname(path) if os.path.basename(path) == INDEX and os.path.isfile(path) else path
    index_path = os.path.join(folder, INDEX)
    if not os.path.lexists(index_path):
        raise StepcliError(f"{index_path}: no step database index here (build one with 'stepcli db build')")
    try:
        data = inputs.read_json(index_path, "the step database index")  # a regular file within the size limit
    except ValueError as e:
        raise StepcliError(f"{index_path}: cannot read the step database index: {e}") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise StepcliError(f"{index_path}: not a stepcli step database index (format is not '{FORMAT}')")
    if data.get("version") != VERSION:
        raise StepcliError(f"{index_path}: index version {data.get('version')!r}, this stepcli reads {VERSION}")
    raw = data.get("examples")
    if not isinstance(raw, list):
        raise StepcliError(f"{index_path}: 'examples' must be a list")
    examples = tuple(_example(e, i, index_path, folder) for i, e in enumerate(raw))
    joint_map = data.get("joint_map") or {}
    if not isinstance(joint_map, dict) or not all(isinstance(v, str) or v is None for v in joint_map.values()):
        raise StepcliError(f"{index_path}: 'joint_map' must be an object of part -> joint name (or null)")
    try:
        joint_map = check_joint_map(joint_map)
    except StepcliError as e:
        raise StepcliError(f"{index_path}: 'joint_map': {e}") from None
    licences = data.get("licences", [])
    if not isinstance(licences, list) or not all(isinstance(n, str) for n in licences):
        raise StepcliError(f"{index_path}: 'licences' must be a list of file names")
    for name in licences:
        _check_inside(folder, name, f"{index_path}: licence file")
    min_distance = data.get("min_distance", 0.0)
    if isinstance(min_distance, bool) or not isinstance(min_distance, (int, float)) or not min_distance >= 0:
        raise StepcliError(f"{index_path}: 'min_distance' must be a number >= 0, not {quoted(min_distance)}")
    return Database(folder, examples, float(min_distance), bool(data.get("mirror", False)),
                    tuple(licences), read=functools.partial(read_example, folder, joint_map=joint_map),
                    joint_map=joint_map)


def _example(entry, i, index_path, folder) -> Example:
    where = f"{index_path}: example {i}"
    if not isinstance(entry, dict):
        raise StepcliError(f"{where} is not an object")
    missing = [f.name for f in fields(Example) if f.name not in entry and f.default is MISSING]
    if missing:
        raise StepcliError(f"{where} lacks {', '.join(missing)}")
    try:
        values = {}
        for f in fields(Example):
            if f.name not in entry:
                continue
            v = entry[f.name]
            if f.name == "parts":
                values[f.name] = tuple((str(k), None if j is None else str(j)) for k, j in v)
            elif f.type is tuple:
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
    _check_example_numbers(ex, f"{where} ({ex.name})")
    clip = os.path.join(folder, ex.file)
    if not os.path.lexists(clip):
        raise StepcliError(f"{where} ({ex.name}): its clip {clip} is missing")
    if not os.path.isfile(clip):
        raise StepcliError(f"{where} ({ex.name}): its clip {clip} is not a regular file "
                           "(a folder, device, FIFO or socket is never read)")
    _check_inside(folder, ex.file, f"{where} ({ex.name}): its clip")
    return ex


def _check_example_numbers(ex: Example, where: str) -> None:
    """StepcliError unless the example's times and scales are ones a captured step has: timings
    t0 <= t1 <= t2 <= t3 spanning its duration, both within the duration limit a --duration has
    (an example's duration becomes the transition's), a frame time and a unit stepcli reads."""
    t0, t1, t2, t3 = ex.timings
    if not (t0 <= t1 <= t2 <= t3 and t3 > t0):
        raise StepcliError(f"{where}: timings {list(ex.timings)} are not increasing seconds t0 <= t1 <= t2 <= t3")
    for what, seconds in (("timings span", t3 - t0), ("duration is", ex.duration)):
        if not seconds > 0:
            raise StepcliError(f"{where}: its {what} {seconds:g} s, not a positive time")
        if seconds > limits.DURATION_S.value():
            raise StepcliError(f"{where}: " + limits.DURATION_S.exceeded(f"its {what} {seconds:g} s"))
    problem = limits.check_frame_time(ex.frame_time)
    if problem:
        raise StepcliError(f"{where}: frame_time {problem}")
    problem = limits.check_units(ex.metres_per_unit)
    if problem:
        raise StepcliError(f"{where}: metres_per_unit {problem}")
    if not 0 < ex.leg_length < limits.MAX_VALUE:
        raise StepcliError(f"{where}: leg_length {ex.leg_length:g} is not a length")


def _check_inside(folder: str, name: str, what: str) -> str:
    """The path of the file ``name`` in the database ``folder``; StepcliError unless it is a plain
    file name there (not absolute, no folders, no ``..``) that no symlink leads out of the folder."""
    path = os.path.join(folder, name)
    plain = name and name not in (".", "..") and not os.path.isabs(name) and "\0" not in name \
        and os.path.basename(name) == name and "/" not in name and "\\" not in name
    real = os.path.realpath(folder)
    if not plain or not os.path.realpath(path).startswith(real + os.sep):
        raise StepcliError(f"{what} {quoted(name)} is not a file inside the database folder {folder} (refused)")
    return path


def _numbers(v, name):
    """A list of finite numbers from the index; frame numbers stay integers."""
    values = [int(x) if name == "source_frames" else float(x) for x in v]
    if not all(np.isfinite(values)):
        raise ValueError(f"{name} is not finite")
    return values


def read_example(folder: str, example: Example, joint_map: dict | None = None):
    """The example's clip as a Motion: its BVH in the database ``folder``, mirrored
    left/right for a mirrored example (whose file is its original's; its body found
    with the database's ``joint_map``). Read once per process (a batch worker
    reuses it for every job)."""
    key = (os.path.abspath(folder), example.name)
    if key not in _MOTIONS:
        motion = io.load(os.path.join(folder, example.file))
        if example.mirrored:
            parts = dict(example.parts) if example.parts else joint_map
            motion = mirror_motion(motion, find_body(motion, parts, units=example.metres_per_unit))
        _MOTIONS[key] = motion
    return _MOTIONS[key]


_MOTIONS = {}


def default_path() -> str | None:
    """The bundled database folder (stepcli/data/steps) when it has an index, else None."""
    folder = resources.files("stepcli") / "data" / "steps"
    return str(folder) if (folder / INDEX).is_file() else None
