"""BVH reading and writing, exact to the written precision.

The reader is a vectorised numpy parse rather than bvhio: bvhio's flat reader
loops forever on a ``Frames:`` count larger than the motion lines, ignores
surplus lines and keeps no Euler angles (so no exact rewrite); its hierarchy
reader re-expresses rest poses and is over ten times slower (``make bench``).
The tests check this reader against bvhio on every shared capture. What the
reader accepts, the precision contract and the error list: docs/bvh.md.

The writer keeps the input's channel layout, rotation orders, End Sites and
joint names because the :class:`~stepcli.body.motion.Skeleton` carries them.
"""

import math
import re
from dataclasses import replace

import numpy as np

from .. import limits
from ..body import quat
from ..body.motion import POSITION_CHANNELS, ROTATION_CHANNELS, Motion, Skeleton
from ..errors import BVHError, StepcliError, quoted
from . import inputs
from .atomic import atomic_write_bytes

KNOWN_CHANNELS = POSITION_CHANNELS + ROTATION_CHANNELS
VALUE_FORMAT = "%.6f"
# Values at most this far from zero print as 0.000000; writing them as 0.0
# avoids "-0.000000" (5e-7 as a double lies just below the rounding midpoint).
ZERO_BELOW = 5e-7
# A plain decimal number as BVH writers produce it; Python's float() also takes
# "1_0", "inf" and non-ASCII digits, which no BVH file should contain.
NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
NOT_NUMBER_CHAR = re.compile(r"[^0-9eE+\-.\s]")
PLAIN_BYTES = b"0123456789eE+-. \t"  # what plain frame lines are made of
EULER_BATCH = 4096  # frames x joints converted to Euler angles together
# The two MOTION headers; any whitespace may separate "Frame" and "Time:".
FRAMES_HEADER = ("Frames:", re.compile(r"Frames:(.*)"))
FRAME_TIME_HEADER = ("Frame Time:", re.compile(r"Frame\s+Time:(.*)"))
# Longer counts than this are refused before int() (which has its own digit
# limit) and exceed any line count a file could have.
MAX_COUNT_DIGITS = 15
# Position channels of non-root joints are displacements from the OFFSETs when every
# joint with a bone longer than LONG_BONE of the longest OFFSET stays within
# RELATIVE_SHARE of its bone's length from its parent (:func:`_relative_positions`).
LONG_BONE = 0.01
RELATIVE_SHARE = 0.5
# Tabs of indentation at most: deeper joints are written at this depth (the
# reader ignores indentation), so a 5000-deep chain does not write 5000 tabs
# per line (63 MB for a 469 KB file).
MAX_INDENT = 32


def read(path) -> Motion:
    """Read a BVH file into a Motion (file units, seconds, local quaternions).

    Raises BVHError naming the file and line for anything malformed, and
    InputError for what is not a regular file or is over the size limit.
    """
    return parse_bytes(inputs.read_bytes(path), path)


def parse_bytes(data: bytes, path="<bytes>") -> Motion:
    """Parse the bytes of a BVH file (UTF-8, optional BOM); ``path`` names it in errors."""
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = len(split_lines(data[: e.start].decode("utf-8-sig", errors="replace")))
        raise BVHError(path, line, "not UTF-8 text") from None
    return parse(text, path)


def parse(text: str, path="<string>") -> Motion:
    """Parse BVH text; ``path`` only names the source in error messages."""
    lines = split_lines(text.removeprefix("\ufeff"))
    skeleton, motion_line = _parse_hierarchy(lines, path)
    return _parse_motion(lines, motion_line, skeleton, path)


def split_lines(text: str) -> list:
    """Lines as an editor numbers them: LF, CRLF or a lone CR end a line.

    Not ``str.splitlines``, which also breaks at form feeds, U+2028 and other
    separators and so would shift the line numbers in error messages.
    """
    if "\r" in text:
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    return text.split("\n")


def _parse_hierarchy(lines, path):
    """Parse HIERARCHY up to MOTION; returns (Skeleton, index of the MOTION line)."""
    names, parents, offsets, channels, end_sites = [], [], [], [], []
    seen = set()  # joint names so far (a list lookup would make this quadratic)
    stack = []  # open blocks: joint index, or "end" for an End Site
    pending = None  # joint (or "end") declared, waiting for its "{"
    max_joints = limits.JOINTS.value()
    i = _next_content(lines, 0)
    if i is None or lines[i].strip() != "HIERARCHY":
        raise BVHError(path, None if i is None else i + 1, "missing HIERARCHY")
    i += 1
    while True:
        i = _next_content(lines, i)
        if i is None:
            raise BVHError(path, _last_line(lines), "file ends inside HIERARCHY (missing MOTION)")
        lineno = i + 1
        words = lines[i].split()
        key = words[0]
        if pending is not None and key != "{":
            raise BVHError(path, lineno, f"expected '{{' to open {_block_name(pending, names)}")
        if key in ("ROOT", "JOINT"):
            if key == "ROOT" and stack:
                raise BVHError(path, lineno, "ROOT inside another joint")
            if key == "JOINT" and (not stack or stack[-1] == "end"):
                raise BVHError(path, lineno, "JOINT outside a joint block")
            name = lines[i].strip()[len(key):].strip()
            if not name:
                raise BVHError(path, lineno, f"{key} without a name")
            if name in seen:
                raise BVHError(path, lineno, f"duplicate joint name {quoted(name)}")
            if len(names) >= max_joints:
                raise BVHError(path, lineno, limits.JOINTS.exceeded(f"this is joint {len(names) + 1:,}"))
            seen.add(name)
            names.append(name)
            parents.append(stack[-1] if stack else -1)
            offsets.append(None)
            channels.append(None)
            end_sites.append(None)
            pending = len(names) - 1
            words = []
        elif key == "End" and len(words) >= 2 and words[1] == "Site":
            if not stack or stack[-1] == "end":
                raise BVHError(path, lineno, "End Site outside a joint block")
            if end_sites[stack[-1]] is not None:
                raise BVHError(path, lineno, f"joint {quoted(names[stack[-1]])} has a second End Site")
            pending = "end"
            words = words[2:]
        elif key == "{":
            if pending is None:
                raise BVHError(path, lineno, "unexpected '{'")
            stack.append(pending)
            pending = None
            words = words[1:]
        elif key == "}":
            if not stack:
                raise BVHError(path, lineno, "unmatched '}'")
            top = stack.pop()
            if top == "end":
                if end_sites[stack[-1]] is None:
                    raise BVHError(path, lineno, "End Site has no OFFSET")
            else:
                if offsets[top] is None:
                    raise BVHError(path, lineno, f"joint {quoted(names[top])} has no OFFSET")
                if channels[top] is None:
                    channels[top] = ()
            words = words[1:]
        elif key == "OFFSET":
            if not stack:
                raise BVHError(path, lineno, "OFFSET outside a joint block")
            owner = (end_sites, stack[-2]) if stack[-1] == "end" else (offsets, stack[-1])
            if owner[0][owner[1]] is not None:
                raise BVHError(path, lineno, "a second OFFSET in one block")
            owner[0][owner[1]] = _floats(words[1:], 3, path, lineno, "OFFSET")
            words = []
        elif key == "CHANNELS":
            if not stack or stack[-1] == "end":
                raise BVHError(path, lineno, "CHANNELS outside a joint block")
            if channels[stack[-1]] is not None:
                raise BVHError(path, lineno, f"joint {quoted(names[stack[-1]])} has a second CHANNELS line")
            channels[stack[-1]] = _channels(words[1:], path, lineno)
            words = []
        elif key == "MOTION":
            if stack:
                raise BVHError(path, lineno, "MOTION before the hierarchy is closed")
            if not names:
                raise BVHError(path, lineno, "HIERARCHY has no joints")
            if not any(channels):
                # Frame lines would be empty, indistinguishable from blank lines.
                raise BVHError(path, lineno, "HIERARCHY has no channels: nothing to animate")
            break
        else:
            raise BVHError(path, lineno, f"unexpected {quoted(key, 40)} in HIERARCHY")
        if words:
            raise BVHError(path, lineno, f"unexpected {quoted(words[0], 40)}")
        i += 1
    skeleton = Skeleton(
        names=tuple(names),
        parents=np.array(parents, dtype=int),
        offsets=np.array(offsets, dtype=float).reshape(-1, 3),
        channels=tuple(channels),
        end_sites=tuple(end_sites),
    )
    return skeleton, i


def _block_name(block, names) -> str:
    return "an End Site" if block == "end" else f"joint {quoted(names[block])}"


def _parse_motion(lines, i, skeleton, path) -> Motion:
    """Parse the MOTION section starting at line index ``i`` (the MOTION line).

    Nothing is allocated from the declared frame count: the frame lines are
    counted first, so a ``Frames: 1000000000`` header costs nothing.
    """
    if lines[i].split() != ["MOTION"]:
        raise BVHError(path, i + 1, "unexpected text after MOTION")
    i = _next_content(lines, i + 1)
    frames = _header_value(lines, i, FRAMES_HEADER, path)
    if not (frames.isascii() and frames.isdigit()):
        raise BVHError(path, i + 1, f"'Frames:' must be a whole number, not {quoted(frames, 20)}")
    num_frames = int(frames) if len(frames) <= MAX_COUNT_DIGITS else math.inf
    if num_frames < 1:
        raise BVHError(path, i + 1, "'Frames:' must be at least 1")
    frames_line = i + 1
    i = _next_content(lines, i + 1)
    frame_time = _header_value(lines, i, FRAME_TIME_HEADER, path)
    if not NUMBER.fullmatch(frame_time):
        raise BVHError(path, i + 1, f"'Frame Time:' is not a number: {quoted(frame_time, 20)}")
    frame_time = float(frame_time)
    problem = limits.check_frame_time(frame_time)
    if problem:
        raise BVHError(path, i + 1, f"'Frame Time:' {problem}")
    first = i + 1
    body = [(n, line) for n, line in enumerate(lines[first:], start=first + 1) if line.strip()]
    num_channels = sum(len(c) for c in skeleton.channels)
    if len(body) != num_frames:
        where = body[num_frames][0] if len(body) > num_frames else _last_line(lines)
        raise BVHError(
            path, where,
            f"'Frames: {frames[:20]}' but the file has {len(body)} frame lines",
        )
    if num_frames > limits.FRAMES.value():
        raise BVHError(path, frames_line, limits.FRAMES.exceeded(f"'Frames: {frames}'"))
    values = _plain_values(body, num_channels)
    if values is None:
        values = _checked_values(body, num_channels, path)
    finite = np.isfinite(values).all(axis=1)
    if not finite.all():
        n = int(np.argmin(finite))
        raise BVHError(path, body[n][0], "value too large (overflows to infinity)")
    sensible = (np.abs(values) <= limits.MAX_VALUE).all(axis=1)
    if not sensible.all():
        n = int(np.argmin(sensible))
        raise BVHError(path, body[n][0], _beyond_sense(values[n]))
    return _motion_from_channels(skeleton, values, frame_time)


def _plain_values(body, num_channels):
    """The (frames, channels) values of the numbered frame lines ``body`` when they are
    plain: ASCII digits, signs, points, exponents and spaces only, ``num_channels`` words
    a line; else None (and :func:`_checked_values` decides). numpy's C reader takes a
    third of the time of splitting the words in Python and checks every line's count."""
    if not num_channels or "".join(line for _, line in body).encode().translate(None, PLAIN_BYTES):
        return None
    try:
        values = np.loadtxt([line for _, line in body], dtype=float, comments=None, ndmin=2)
    except ValueError:
        return None
    return values if values.shape == (len(body), num_channels) else None


def _checked_values(body, num_channels, path):
    """The (frames, channels) values of the numbered frame lines ``body``, or BVHError
    naming the first line with another count of values or a word that is not a number."""
    counts = np.fromiter((len(line.split()) for _, line in body), dtype=int, count=len(body))
    bad = np.flatnonzero(counts != num_channels)
    if bad.size:
        n = bad[0]
        raise BVHError(
            path, body[n][0],
            f"{counts[n]} values on a frame line, the hierarchy has {num_channels} channels",
        )
    joined = " ".join(line for _, line in body)
    values = None
    if not NOT_NUMBER_CHAR.search(joined):
        try:
            values = np.array(joined.split(), dtype=float)
        except ValueError:
            pass  # a malformed word such as "1-2"; located below
    if values is None:
        n, problem = _first_bad_number(body)
        raise BVHError(path, n, problem)
    return values.reshape(len(body), num_channels)


def _beyond_sense(values) -> str:
    """The problem with a row of values one of which is beyond :data:`limits.MAX_VALUE`."""
    worst = float(values[np.argmax(np.abs(values))])
    return f"value {worst:g} is beyond +-1e9 (no capture has positions or angles that large: 1e9 mm is 1e6 m)"


def _first_bad_number(body) -> tuple:
    """(line number, problem) of the first word on the numbered lines that is
    not a plain decimal number; the caller knows there is one."""
    for n, line in body:
        for word in line.split():
            if not NUMBER.fullmatch(word):
                return n, _number_problem(word)
    raise AssertionError("no malformed number on the frame lines")


def _number_problem(word: str) -> str:
    try:
        value = float(word)
    except ValueError:
        return f"not a number: {quoted(word, 20)}"
    if not math.isfinite(value):
        return f"NaN or infinite value {quoted(word, 20)}"
    return f"not a plain decimal number: {quoted(word, 20)}"


def _motion_from_channels(skeleton: Skeleton, values: np.ndarray, frame_time: float) -> Motion:
    """Build a Motion from the (F, C) channel matrix in file order."""
    num_frames = values.shape[0]
    num_joints = skeleton.num_joints
    rotations = np.tile(quat.IDENTITY, (num_frames, num_joints, 1))
    translations = np.tile(skeleton.offsets, (num_frames, 1, 1))
    hint = np.zeros((num_frames, num_joints, 3))
    column = 0
    for j, chans in enumerate(skeleton.channels):
        cols = {name: column + k for k, name in enumerate(chans)}
        column += len(chans)
        if skeleton.has_position(j):
            translations[:, j] = values[:, [cols[c] for c in POSITION_CHANNELS]]
        order = skeleton.rotation_order(j)
        if order:
            angles = values[:, [cols[a + "rotation"] for a in order]]
            rotations[:, j] = quat.from_euler(order, angles)
            hint[:, j] = angles
    moved = _moved_joints(skeleton)
    if _relative_positions(skeleton, translations, moved):
        skeleton = replace(skeleton, relative_positions=True)
        translations[:, moved] += skeleton.offsets[moved]
    return Motion(skeleton, rotations, translations, frame_time, euler_hint=hint)


def _moved_joints(skeleton: Skeleton) -> list:
    """The non-root joints with position channels."""
    return [j for j in range(skeleton.num_joints) if skeleton.parents[j] >= 0 and skeleton.has_position(j)]


def _relative_positions(skeleton: Skeleton, translations: np.ndarray, moved: list) -> bool:
    """Whether the file's non-root position channels are displacements from the OFFSETs.

    Read as translations (the usual reading), position channels put a joint
    about its bone's length from its parent, as the OFFSET does. MakeHuman's
    exporter writes each joint's displacement from its OFFSET instead, zero at
    rest, and the usual reading folds every such bone onto its parent. So the
    channels are displacements when, on every frame, every such joint with a
    bone of any length (above LONG_BONE of the skeleton's longest OFFSET) sits
    within RELATIVE_SHARE of its OFFSET's length from its parent.
    """
    if not moved:
        return False
    lengths = np.linalg.norm(skeleton.offsets[moved], axis=-1)
    long = lengths > LONG_BONE * np.linalg.norm(skeleton.offsets, axis=-1).max()
    reach = np.linalg.norm(translations[:, moved], axis=-1).max(axis=0)
    return bool(long.any() and np.all(reach[long] < RELATIVE_SHARE * lengths[long]))


def channel_values(motion: Motion) -> np.ndarray:
    """The (F, C) channel matrix in file order: positions in file units, angles in degrees.

    Euler angles follow the motion's hint where it has one (a joint whose
    hint holds NaN has none); otherwise each frame takes the triple nearest
    the previous frame's, so curves stay continuous (no 360-degree jumps).
    """
    skeleton = motion.skeleton
    num_frames = motion.num_frames
    eulers = _euler_angles(motion)
    translations = motion.translations
    if skeleton.relative_positions:  # written as the file had them: displacements from the OFFSETs
        moved = _moved_joints(skeleton)
        translations = translations.copy()
        translations[:, moved] -= skeleton.offsets[moved]
    columns = []
    for j, chans in enumerate(skeleton.channels):
        order = skeleton.rotation_order(j)
        for name in chans:
            if name in POSITION_CHANNELS:
                columns.append(translations[:, j, POSITION_CHANNELS.index(name)])
            else:
                columns.append(eulers[j][:, order.index(name[0])])
    if not columns:
        return np.zeros((num_frames, 0))
    return np.stack(columns, axis=1)


def _euler_angles(motion: Motion) -> dict:
    """{joint: Euler angles (F, 3), degrees, in its channel order} of every rotating joint.

    The joints of one rotation order (with a hint, or without) are converted
    together, up to EULER_BATCH frames x joints at a time: a short transition's
    joints in one go (numpy's cost there is per call), a long clip's one by one
    (its arrays are large enough already)."""
    skeleton, hint = motion.skeleton, motion.euler_hint
    groups = {}
    for j in range(skeleton.num_joints):
        order = skeleton.rotation_order(j)
        if order:
            hinted = hint is not None and not np.isnan(hint[:, j]).any()
            groups.setdefault((order, hinted), []).append(j)
    size = max(1, EULER_BATCH // max(motion.num_frames, 1))
    out = {}
    for (order, hinted), group in groups.items():
        for joints in (group[i:i + size] for i in range(0, len(group), size)):
            cands = quat.euler_candidates(order, motion.rotations[:, joints])
            angles = quat.nearest_euler(cands, hint[:, joints]) if hinted else continuous_euler(cands)
            out.update({j: angles[:, k] for k, j in enumerate(joints)})
    return out


def continuous_euler(cands: np.ndarray) -> np.ndarray:
    """From the two Euler triples of each frame, ``cands`` (2, F, ..., 3) degrees,
    a continuous curve (F, ..., 3): frame 0 takes the first triple, every later
    frame the triple (either one, shifted by whole turns) nearest the frame
    before, as :func:`quat.nearest_euler` frame by frame would choose.

    Whole-turn shifts do not change which triple is nearer, so the choice of
    triple only depends on the previous choice: a two-state walk, after which
    ``np.unwrap`` applies the shifts. Each step of the walk either takes one
    triple whatever came before (a reset) or keeps or swaps the previous choice,
    so a frame's choice is the last reset's, swapped once per swap since: prefix
    sums, with no loop over frames.
    """
    step = cands[None, :, 1:] - cands[:, None, :-1]  # [i, j, f]: triple j at f+1 minus triple i at f
    dist = np.sum((step - 360.0 * np.round(step / 360.0)) ** 2, axis=-1)
    after = np.where(dist[:, 0] <= dist[:, 1], 0, 1)  # [i, f]: the triple at f+1 after triple i at f
    reset = after[0] == after[1]
    swaps = np.cumsum(~reset & (after[0] == 1), axis=0)
    frames = np.arange(len(reset)).reshape((-1,) + (1,) * (reset.ndim - 1))
    last = np.maximum.accumulate(np.where(reset, frames, -1), axis=0)  # the last reset at or before f
    at_last = np.maximum(last, 0)
    base = np.where(last >= 0, np.take_along_axis(after[0], at_last, axis=0), 0)
    since = swaps - np.where(last >= 0, np.take_along_axis(swaps, at_last, axis=0), 0)
    chosen = np.concatenate([np.zeros((1,) + base.shape[1:], dtype=base.dtype), base ^ (since & 1)])  # frame 0: 0
    curve = np.take_along_axis(cands, chosen[None, ..., None], axis=0)[0]
    return np.unwrap(curve, period=360.0, axis=0)


def format_bvh(motion: Motion) -> str:
    """The BVH text of a motion (tab-indented to depth :data:`MAX_INDENT`, ``%.6f`` values, LF line ends).

    Raises StepcliError for joint names a reader would not get back (empty,
    with a line break, or with spaces at either end).
    """
    for name in motion.skeleton.names:
        if not name or name != name.strip() or "\n" in name or "\r" in name:
            raise StepcliError(f"cannot write BVH: the joint name {quoted(name)} would not read back "
                               "(empty, a line break, or spaces at either end)")
    values = channel_values(motion)
    check_writable(motion, values, "BVH")
    out = ["HIERARCHY"]
    _write_hierarchy(motion.skeleton, out)
    values = _zero_tiny(values)
    out.append("MOTION")
    out.append(f"Frames: {motion.num_frames}")
    out.append(f"Frame Time: {np.format_float_positional(motion.frame_time, trim='-')}")
    row = " ".join([VALUE_FORMAT] * values.shape[1])
    out.extend(row % tuple(v) for v in values.tolist())
    return "\n".join(out) + "\n"


def check_writable(motion: Motion, values: np.ndarray, kind: str) -> None:
    """StepcliError unless stepcli's readers would read back what a writer of
    ``kind`` makes of ``motion`` (``values``: its :func:`channel_values`): every
    channel value, offset and End Site finite and within +-1e9
    (:data:`stepcli.limits.MAX_VALUE`), and a frame time the readers accept."""
    problem = limits.check_frame_time(motion.frame_time)
    if problem:
        raise StepcliError(f"cannot write {kind}: the frame time {problem}")
    sk = motion.skeleton
    ends = np.array([e for e in sk.end_sites if e is not None]).reshape(-1, 3)
    for what, array in (("channel value", values), ("OFFSET", sk.offsets), ("End Site OFFSET", ends)):
        bad = np.argwhere(~(np.abs(array) <= limits.MAX_VALUE))
        if bad.size:
            value = float(array[tuple(bad[0])])
            where = f" on frame {bad[0][0]}" if what == "channel value" else ""
            raise StepcliError(f"cannot write {kind}: a {what} of {value:g}{where} is beyond +-1e9, which "
                               "stepcli's readers refuse (no capture has positions or angles that large)")


def _write_hierarchy(skeleton: Skeleton, out: list):
    """Append the joint blocks, depth first; a loop, not recursion, so that
    hierarchies deeper than Python's recursion limit still write."""
    children = [[] for _ in skeleton.names]
    for j, p in enumerate(skeleton.parents.tolist()):
        if p >= 0:
            children[p].append(j)
    roots = [j for j, p in enumerate(skeleton.parents.tolist()) if p < 0]
    # Entries: ("open", joint, depth) writes a joint's head and schedules its
    # children then its tail; ("close", joint, depth) writes End Site and "}".
    todo = [("open", j, 0) for j in reversed(roots)]
    while todo:
        what, j, depth = todo.pop()
        tab = "\t" * min(depth, MAX_INDENT)
        if what == "open":
            out.append(f"{tab}{'ROOT' if skeleton.parents[j] < 0 else 'JOINT'} {skeleton.names[j]}")
            out.append(f"{tab}{{")
            out.append(f"{tab}\tOFFSET {_vec(skeleton.offsets[j])}")
            if skeleton.channels[j]:
                out.append(f"{tab}\tCHANNELS {len(skeleton.channels[j])} {' '.join(skeleton.channels[j])}")
            todo.append(("close", j, depth))
            todo.extend(("open", c, depth + 1) for c in reversed(children[j]))
            continue
        if skeleton.end_sites[j] is not None:
            out.append(f"{tab}\tEnd Site")
            out.append(f"{tab}\t{{")
            out.append(f"{tab}\t\tOFFSET {_vec(skeleton.end_sites[j])}")
            out.append(f"{tab}\t}}")
        out.append(f"{tab}}}")


def _zero_tiny(values) -> np.ndarray:
    """``values`` with those that print as +-0.000000 set to 0.0 (no "-0.000000").

    Not ``np.round(values, 6)``: that scales by 1e6 first and so turns
    finite values above 1.8e302 into infinity.
    """
    values = np.asarray(values, dtype=float)
    return np.where(np.abs(values) <= ZERO_BELOW, 0.0, values)


def _vec(v) -> str:
    return " ".join(VALUE_FORMAT % x for x in _zero_tiny(v).tolist())


def encode(motion: Motion) -> bytes:
    """The BVH file of a motion, as UTF-8 bytes."""
    return format_bvh(motion).encode("utf-8")


def write(motion: Motion, path) -> None:
    """Write a motion as BVH to ``path`` (atomically: temp file, then rename)."""
    atomic_write_bytes(path, encode(motion))


def _next_content(lines, i):
    """Index of the first non-blank line at or after ``i``, or None."""
    while i < len(lines):
        if lines[i].strip():
            return i
        i += 1
    return None


def _header_value(lines, i, header, path) -> str:
    """The text after a MOTION header on line index ``i``; ``header`` is a
    (label, compiled pattern) pair such as :data:`FRAMES_HEADER`."""
    label, pattern = header
    if i is None:
        raise BVHError(path, _last_line(lines), f"file ends before '{label}'")
    m = pattern.match(lines[i].strip())
    if not m:
        raise BVHError(path, i + 1, f"expected '{label}'")
    return m.group(1).strip()


def _last_line(lines) -> int:
    """Number of the file's last line (a final line end opens no new line)."""
    return max(1, len(lines) - (lines[-1] == ""))


def _floats(words, count, path, lineno, what):
    if len(words) != count:
        raise BVHError(path, lineno, f"{what} needs {count} numbers, found {len(words)}")
    for w in words:
        if not NUMBER.fullmatch(w):
            raise BVHError(path, lineno, f"{what}: {_number_problem(w)}")
    vals = np.array([float(w) for w in words])
    if not np.isfinite(vals).all():
        raise BVHError(path, lineno, f"{what}: value too large (overflows to infinity)")
    if (np.abs(vals) > limits.MAX_VALUE).any():
        raise BVHError(path, lineno, f"{what}: {_beyond_sense(vals)}")
    return vals


def _channels(words, path, lineno) -> tuple:
    if not words or not (words[0].isascii() and words[0].isdigit()):
        raise BVHError(path, lineno, "CHANNELS needs a count")
    names = tuple(words[1:])
    if len(words[0]) > MAX_COUNT_DIGITS or int(words[0]) != len(names):
        raise BVHError(path, lineno, f"CHANNELS {words[0][:20]} lists {len(names)} channels")
    for name in names:
        if name not in KNOWN_CHANNELS:
            raise BVHError(path, lineno, f"unknown channel {quoted(name, 40)}")
    if len(set(names)) != len(names):
        raise BVHError(path, lineno, "a channel is listed twice")
    npos = sum(n in POSITION_CHANNELS for n in names)
    nrot = sum(n in ROTATION_CHANNELS for n in names)
    if npos not in (0, 3) or nrot not in (0, 3):
        raise BVHError(path, lineno, "channels must be 3 positions and/or 3 rotations")
    return names


__all__ = ["read", "parse", "parse_bytes", "write", "encode", "format_bvh", "channel_values", "split_lines",
           "continuous_euler", "check_writable"]
