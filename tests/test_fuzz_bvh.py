"""Fuzzing the BVH reader: any bytes either parse or raise BVHError, quickly.

Generated files are valid BVH (random hierarchies, channel layouts, values),
then mutated: truncated, bytes flipped or inserted (also invalid UTF-8), lines
deleted, duplicated or swapped, tokens replaced by hostile ones (huge,
negative, NaN, non-ASCII digits, keywords), frame counts made enormous. A
file that parses must also write and read back with the same structure.

``make test`` runs a quick, derandomised pass; ``make fuzz`` sets
``STEPCLI_FUZZ_EXAMPLES`` for a long random one. Bugs found are kept below
as named regression tests.
"""

import collections
import dataclasses
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from stepcli.body import kinematics, quat
from stepcli.body.motion import Motion
from stepcli.errors import BVHError, StepcliError
from stepcli.io import bvh
from tests.conftest import cpu_time_bound, report_fuzz_counts

LONG_RUN = "STEPCLI_FUZZ_EXAMPLES" in os.environ
EXAMPLES = int(os.environ.get("STEPCLI_FUZZ_EXAMPLES", "400"))
# A case using more than this much CPU time counts as a hang. CPU time of this process, not
# wall-clock time: other work on a shared machine slows a case down but does not add to it.
CASE_SECONDS = 30.0
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,  # no wall-clock deadline (machine load varies): the CPU-time bound below instead
    derandomize=not LONG_RUN,  # make test: the same cases every run
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

LAYOUTS = [
    ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"),
    ("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation"),
    ("Zrotation", "Xrotation", "Yrotation"),
    ("Xrotation", "Yrotation", "Zrotation"),
    ("Yrotation", "Xrotation", "Zrotation"),
    ("Xposition", "Yposition", "Zposition"),
    (),
]
HOSTILE_NUMBERS = [
    "nan", "NaN", "inf", "-inf", "1e999", "-1e308", "1.7976931348623157e308", "-1.7976931348623157e308",
    "1e303", "4.9e-324", "99999999999999999999999", "-0", "+", "-", ".", "1e", "e5", "0x10", "1_0",
    "\u0661", "\u00b2", "\uff11", "1.5.2", "--1", "1e+", "",
]
HOSTILE_COUNTS = ["0", "-1", "2.5", "\u00b3", "\u0663", "9" * 5000, "99999999999999999999", "1e3", "+3", "0x3", ""]
HOSTILE_WORDS = HOSTILE_NUMBERS + [
    "{", "}", "{ }", "ROOT", "JOINT", "JOINT X", "End", "End Site", "Site", "MOTION", "HIERARCHY",
    "CHANNELS", "CHANNELS 3", "OFFSET", "Frames:", "Frame Time:", "Frames: 1000000000", "Xrotation",
    "Wrotation", "\x00", "\x0c", "\u2028", "\x85", "\r", "\t", "\ufeff",
]


OUTCOMES = collections.Counter()  # "<strategy>: parsed" / "<strategy>: BVHError" cases


@pytest.fixture(scope="module", autouse=True)
def outcome_counts():
    yield
    report_fuzz_counts("test_fuzz_bvh", EXAMPLES, OUTCOMES)


def check(data: bytes, strategy: str) -> str:
    """Parse ``data`` (drawn by ``strategy``, for the counts); 'ok' or 'error', or fail the test on anything else.

    A parsed clip must be finite and must write and read back with the same
    names, channels, frame count and frame time.
    """
    with cpu_time_bound(CASE_SECONDS):
        try:
            motion = bvh.parse_bytes(data, "fuzz.bvh")
        except BVHError as e:
            assert str(e).startswith("fuzz.bvh") and "\n" not in str(e)
            OUTCOMES[f"{strategy}: BVHError"] += 1
            return "error"
        assert np.isfinite(motion.rotations).all() and np.isfinite(motion.translations).all()
        again = bvh.parse(bvh.format_bvh(motion), "written")
        assert again.skeleton.names == motion.skeleton.names
        assert again.skeleton.channels == motion.skeleton.channels
        assert np.array_equal(again.skeleton.parents, motion.skeleton.parents)
        assert again.num_frames == motion.num_frames
        assert again.frame_time == motion.frame_time
        OUTCOMES[f"{strategy}: parsed"] += 1
        return "ok"


def render(depths, layouts, end_sites, offsets, values, frame_time, number) -> str:
    """BVH text for joints at nesting ``depths`` (depth-first; depth 0 opens
    another ROOT), with ``values`` (F, C) written by ``number``."""
    out = ["HIERARCHY"]
    stack = []  # open joints

    def close():
        j = stack.pop()
        tab = "\t" * depths[j]
        if end_sites[j]:
            out.extend([tab + "\tEnd Site", tab + "\t{", tab + "\t\tOFFSET 0 1 0", tab + "\t}"])
        out.append(tab + "}")

    for k, depth in enumerate(depths):
        while stack and depths[stack[-1]] >= depth:
            close()
        tab = "\t" * depth
        out.append(f"{tab}{'ROOT' if depth == 0 else 'JOINT'} J{k}")
        out.append(tab + "{")
        out.append(f"{tab}\tOFFSET {' '.join(number(v) for v in offsets[k])}")
        if layouts[k]:
            out.append(f"{tab}\tCHANNELS {len(layouts[k])} {' '.join(layouts[k])}")
        stack.append(k)
    while stack:
        close()
    out += ["MOTION", f"Frames: {len(values)}", f"Frame Time: {frame_time}"]
    out += [" ".join(number(v) for v in row) for row in values]
    return "\n".join(out) + "\n"


NUMBER_FORMATS = [lambda v: f"{v:.6f}", lambda v: f"{v:g}", lambda v: f"{v:.3e}", repr, lambda v: str(int(v))]


@st.composite
def valid_bvh(draw, max_joints=8) -> str:
    """A well-formed BVH file of a random small skeleton and a few frames."""
    count = draw(st.integers(1, max_joints))
    depths = [0]
    for _ in range(count - 1):
        depths.append(draw(st.integers(0, depths[-1] + 1)))
    layouts = [draw(st.sampled_from(LAYOUTS)) for _ in depths]
    assume(any(layouts))  # a file without channels is refused (regression test below)
    end_sites = [draw(st.booleans()) for _ in depths]
    number = draw(st.sampled_from(NUMBER_FORMATS))
    finite = st.floats(-1e4, 1e4, allow_nan=False)
    offsets = [draw(st.tuples(finite, finite, finite)) for _ in depths]
    num_channels = sum(len(c) for c in layouts)
    frames = draw(st.integers(1, 4))
    values = [draw(st.lists(finite, min_size=num_channels, max_size=num_channels)) for _ in range(frames)]
    frame_time = draw(st.sampled_from(["0.033333", "0.0083333", ".04", "1", "1e-3"]))
    return render(depths, layouts, end_sites, offsets, values, frame_time, number)


def _is_number_line(line: bytes) -> bool:
    """An OFFSET or frame line."""
    words = line.split()
    return bool(words) and (words[0] == b"OFFSET" or words[0][:1] in b"0123456789+-.")


@st.composite
def mutation(draw, data: bytes) -> bytes:
    """One random change to ``data``."""
    kind = draw(st.sampled_from(["truncate", "flip", "insert", "line", "word", "count", "number", "frames"]))
    at = draw(st.integers(0, len(data)))
    if kind == "truncate":
        return data[:at]
    if kind == "flip":
        return data[:at] + bytes([draw(st.integers(0, 255))]) + data[at + 1:]
    if kind == "insert":
        return data[:at] + draw(st.binary(min_size=1, max_size=4)) + data[at:]
    lines = data.split(b"\n")
    if kind == "line":
        n = draw(st.integers(0, len(lines) - 1))
        op = draw(st.sampled_from(["delete", "duplicate", "swap"]))
        if op == "delete":
            del lines[n]
        elif op == "duplicate":
            lines.insert(n, lines[n])
        else:
            m = draw(st.integers(0, len(lines) - 1))
            lines[n], lines[m] = lines[m], lines[n]
        return b"\n".join(lines)
    if kind == "frames":
        count = draw(st.sampled_from([0, 10**9, 10**18, 10**30, 2**63, draw(st.integers(0, 50))]))
        return b"\n".join(b"Frames: %d" % count if line.startswith(b"Frames:") else line for line in lines)
    # Replace one word: anywhere, a count (after CHANNELS or Frames:), or a number.
    if kind == "word":
        where, pool, first = range(len(lines)), HOSTILE_WORDS, 0
    elif kind == "count":
        where = [n for n, line in enumerate(lines) if line.split()[:1] in ([b"CHANNELS"], [b"Frames:"])]
        pool, first = HOSTILE_COUNTS, 1
    else:
        where, pool, first = [n for n, line in enumerate(lines) if _is_number_line(line)], HOSTILE_NUMBERS, 0
    if not where:
        return data
    n = draw(st.sampled_from(list(where)))
    words = lines[n].split() or [b""]
    w = draw(st.integers(min(first, len(words) - 1), len(words) - 1))
    words[w] = draw(st.sampled_from(pool)).encode("utf-8")
    lines[n] = b" ".join(words)
    return b"\n".join(lines)


@st.composite
def mutated_bvh(draw) -> bytes:
    data = draw(valid_bvh()).encode("utf-8")
    for _ in range(draw(st.integers(1, 3))):
        data = draw(mutation(data))
    return data


@FUZZ
@given(valid_bvh())
def test_fuzz_valid_files_parse_and_round_trip(text):
    """Valid files parse, and their values survive a write within %.6f rounding."""
    assert check(text.encode("utf-8"), "valid") == "ok"
    motion = bvh.parse(text)
    again = bvh.parse(bvh.format_bvh(motion))
    assert np.abs(again.translations - motion.translations).max() <= 5e-7 + 1e-9
    gap = quat.angle(quat.mul(quat.inv(motion.rotations), again.rotations))
    assert gap.max() <= np.radians(3 * 5e-7) + 1e-12


@FUZZ
@given(mutated_bvh())
def test_fuzz_mutated_files_parse_or_raise_bvherror(data):
    check(data, "mutated")


@FUZZ
@given(st.binary(max_size=200))
def test_fuzz_random_bytes(data):
    check(b"HIERARCHY\nROOT A\n{\n" + data, "random bytes")


@settings(FUZZ, max_examples=max(3, EXAMPLES // 100))
@given(st.integers(1000, 3000), st.sampled_from(LAYOUTS[:5]), st.booleans())
def test_fuzz_deep_hierarchies(depth, layout, end_site):
    depths = list(range(depth))
    text = render(depths, [layout] * depth, [end_site] * depth, [(0.0, 1.0, 0.0)] * depth,
                  [[1.5] * len(layout) * depth], "0.04", lambda v: f"{v:g}")
    assert check(text.encode("utf-8"), "deep") == "ok"


def test_deep_5000_nested_joints_read_write_and_fk():
    """5000 joints each inside the last: past Python's recursion limit."""
    depth = 5000
    text = render(list(range(depth)), [LAYOUTS[2]] * depth, [False] * (depth - 1) + [True],
                  [(0.0, 1.0, 0.0)] * depth, [[0.0] * 3 * depth], "0.04", lambda v: f"{v:g}")
    motion = bvh.parse(text)
    assert motion.skeleton.num_joints == depth
    assert motion.skeleton.parents[-1] == depth - 2
    again = bvh.parse(bvh.format_bvh(motion))
    assert again.skeleton.names == motion.skeleton.names
    _, world = kinematics.motion_forward(again)
    # Every offset, the root's included, is one unit up; so is the End Site.
    assert np.allclose(world[0, -1], [0.0, depth, 0.0])
    assert np.allclose(kinematics.end_site_positions(again)[depth - 1][0], [0.0, depth + 1.0, 0.0])


# Regression tests: each reproduces a bug the fuzzing found (see docs/reliability.md).


def test_regression_no_channels_is_a_clear_error():
    """A hierarchy without channels has empty frame lines, which read as
    blank lines: 'Frames: 1' then failed as a frame-count mismatch."""
    text = "HIERARCHY\nROOT J0\n{\n\tOFFSET 0 0 0\n}\nMOTION\nFrames: 1\nFrame Time: 0.033333\n\n"
    with pytest.raises(BVHError, match=":6: HIERARCHY has no channels"):
        bvh.parse(text)


# Found by the fuzzing when run against the reader as first committed (e14a8c3);
# fixed before this file's first commit.


@pytest.mark.parametrize("line", [
    "Frames: \u00b3",  # str.isdigit() accepts superscripts, int() does not: ValueError
    "Frames: " + "9" * 5000,  # int() refuses over 4300 digits: ValueError
])
def test_regression_frame_count_crashes(line):
    text = FOUR_JOINTS.replace("Frames: 1", line)
    with pytest.raises(BVHError, match="Frames"):
        bvh.parse(text)


@pytest.mark.parametrize("count", ["\u00b3", "9" * 5000])
def test_regression_channel_count_crashes(count):
    text = FOUR_JOINTS.replace("CHANNELS 3 Zrotation", f"CHANNELS {count} Zrotation", 1)
    with pytest.raises(BVHError, match="CHANNELS"):
        bvh.parse(text)


@pytest.mark.parametrize("value", ["-1e308", "1.7976931348623157e308", "1e303"])
def test_regression_huge_values_write_back(value):
    """The writer rounded with np.round(v, 6), which scales by 1e6 first: finite
    values above 1.8e302 were written as 'inf' and could not be read back. The
    reader now refuses values beyond 1e9 (stepcli.limits.MAX_VALUE), so such a
    motion can only come from memory, and the writer refuses it the same way
    (one line) instead of writing a file stepcli cannot read."""
    motion = bvh.parse(FOUR_JOINTS)
    translations = motion.translations.copy()
    translations[:, 0, 0] = float(value)
    with pytest.raises(StepcliError, match="beyond"):
        bvh.format_bvh(Motion(motion.skeleton, motion.rotations, translations, motion.frame_time))
    offsets = np.vstack([[float(value), 0, 0], motion.skeleton.offsets[1:]])
    skeleton = dataclasses.replace(motion.skeleton, offsets=offsets)
    with pytest.raises(StepcliError, match="OFFSET"):
        bvh.format_bvh(Motion(skeleton, motion.rotations, motion.translations, motion.frame_time))


FOUR_JOINTS = """HIERARCHY
ROOT A
{
	OFFSET 0 0 0
	CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
	JOINT B
	{
		OFFSET 0 1 0
		CHANNELS 3 Zrotation Xrotation Yrotation
		JOINT C
		{
			OFFSET 0 1 0
			CHANNELS 3 Zrotation Xrotation Yrotation
		}
	}
	JOINT D
	{
		OFFSET 1 0 0
		CHANNELS 3 Zrotation Xrotation Yrotation
	}
}
MOTION
Frames: 1
Frame Time: 0.033333
1 2 3 10 20 30 0 0 0 0 0 0 5 5 5
"""
