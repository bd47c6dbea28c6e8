"""Malformed BVH files: each gives a BVHError naming the file and the right line,
and through the command line one stderr line, exit code 1, no output file."""

import tracemalloc

import numpy as np
import pytest

from stepcli.cli import main
from stepcli.errors import BVHError
from stepcli.io import bvh

# Line numbers below refer to this text (line 1 is HIERARCHY).
GOOD = """HIERARCHY
ROOT Hips
{
	OFFSET 0 0 0
	CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
	JOINT Leg
	{
		OFFSET 0 -10 0
		CHANNELS 3 Zrotation Xrotation Yrotation
		End Site
		{
			OFFSET 0 -5 0
		}
	}
}
MOTION
Frames: 3
Frame Time: 0.033333
0 90 0 0 0 0 0 0 0
1 90 0 5 0 0 10 0 0
2 90 0 10 0 0 20 0 0
"""
GOOD_LINES = GOOD.split("\n")


def replace_line(number: int, text: str) -> str:
    lines = list(GOOD_LINES)
    lines[number - 1] = text
    return "\n".join(lines)


def drop_lines(*numbers: int) -> str:
    return "\n".join(line for n, line in enumerate(GOOD_LINES, 1) if n not in numbers)


def first_lines(count: int) -> str:
    return "\n".join(GOOD_LINES[:count]) + "\n"


# (case id, file text or bytes, expected line, words the message must contain)
CASES = [
    ("empty file", "", None, "missing HIERARCHY"),
    ("missing HIERARCHY", drop_lines(1), 1, "missing HIERARCHY"),
    ("HIERARCHY misspelt", replace_line(1, "HIERACHY"), 1, "missing HIERARCHY"),
    ("missing MOTION (file ends)", first_lines(15), 15, "missing MOTION"),
    ("missing MOTION line", drop_lines(16), 16, "unexpected 'Frames:'"),
    ("text after MOTION", replace_line(16, "MOTION 3"), 16, "after MOTION"),
    ("no Frames line", drop_lines(17), 17, "expected 'Frames:'"),
    ("no Frame Time line", drop_lines(18), 18, "expected 'Frame Time:'"),
    ("ends before Frames", first_lines(16), 16, "ends before 'Frames:'"),
    ("more frames declared than lines", replace_line(17, "Frames: 4"), 21, "'Frames: 4' but the file has 3"),
    ("fewer frames declared than lines", replace_line(17, "Frames: 2"), 21, "'Frames: 2' but the file has 3"),
    ("zero frames", replace_line(17, "Frames: 0"), 17, "at least 1"),
    ("negative frames", replace_line(17, "Frames: -3"), 17, "whole number"),
    ("fractional frames", replace_line(17, "Frames: 2.5"), 17, "whole number"),
    ("superscript digit frames", replace_line(17, "Frames: \u00b3"), 17, "whole number"),
    ("5000-digit frame count", replace_line(17, "Frames: " + "9" * 5000), 21, "but the file has 3"),
    ("value missing on a line", replace_line(20, "1 90 0 5 0 0 10 0"), 20, "8 values"),
    ("value extra on a line", replace_line(20, "1 90 0 5 0 0 10 0 0 0"), 20, "10 values"),
    ("non-numeric value", replace_line(20, "1 90 0 5 abc 0 10 0 0"), 20, "not a number: 'abc'"),
    ("malformed number", replace_line(20, "1 90 0 5 1-2 0 10 0 0"), 20, "not a number: '1-2'"),
    ("underscore number", replace_line(20, "1 90 0 5 1_0 0 10 0 0"), 20, "not a plain decimal"),
    ("non-ASCII digits", replace_line(20, "1 90 0 5 \u0661 0 10 0 0"), 20, "not a plain decimal"),
    ("NaN value", replace_line(21, "2 90 0 10 nan 0 20 0 0"), 21, "NaN or infinite"),
    ("inf value", replace_line(19, "0 90 0 0 0 -inf 0 0 0"), 19, "NaN or infinite"),
    ("overflowing value", replace_line(20, "1 90 0 5 0 0 1e999 0 0"), 20, "overflows"),
    ("NaN OFFSET", replace_line(8, "\t\tOFFSET 0 nan 0"), 8, "OFFSET: NaN"),
    ("overflowing OFFSET", replace_line(8, "\t\tOFFSET 0 -1e400 0"), 8, "OFFSET: value too large"),
    ("short OFFSET", replace_line(8, "\t\tOFFSET 0 -10"), 8, "OFFSET needs 3 numbers, found 2"),
    ("zero frame time", replace_line(18, "Frame Time: 0"), 18, "must be positive"),
    ("negative frame time", replace_line(18, "Frame Time: -0.033"), 18, "must be positive"),
    ("NaN frame time", replace_line(18, "Frame Time: nan"), 18, "not a number"),
    ("text frame time", replace_line(18, "Frame Time: fast"), 18, "not a number: 'fast'"),
    ("unknown channel", replace_line(9, "\t\tCHANNELS 3 Zrotation Wrotation Yrotation"), 9, "unknown channel 'Wrotation'"),
    ("channel count mismatch", replace_line(9, "\t\tCHANNELS 4 Zrotation Xrotation Yrotation"), 9, "CHANNELS 4 lists 3"),
    ("channel listed twice", replace_line(9, "\t\tCHANNELS 3 Zrotation Zrotation Yrotation"), 9, "listed twice"),
    ("two rotation channels", replace_line(9, "\t\tCHANNELS 2 Zrotation Xrotation"), 9, "3 positions and/or 3 rotations"),
    ("huge channel count", replace_line(9, "\t\tCHANNELS " + "9" * 5000 + " Zrotation"), 9, "lists 1 channels"),
    ("duplicate joint name", replace_line(6, "\tJOINT Hips"), 6, "duplicate joint name 'Hips'"),
    ("joint without name", replace_line(6, "\tJOINT"), 6, "without a name"),
    ("missing OFFSET", drop_lines(8), 13, "'Leg' has no OFFSET"),
    ("second OFFSET", replace_line(5, "\tOFFSET 1 1 1"), 5, "second OFFSET"),
    ("second CHANNELS", replace_line(8, "\t\tCHANNELS 3 Zrotation Xrotation Yrotation"), 9, "second CHANNELS"),
    ("End Site without OFFSET", drop_lines(12), 12, "End Site has no OFFSET"),
    ("unmatched brace", replace_line(16, "}"), 16, "unmatched '}'"),
    ("missing brace", drop_lines(7), 7, "expected '{' to open joint 'Leg'"),
    ("missing End Site brace", drop_lines(11), 11, "expected '{' to open an End Site"),
    ("OFFSET at top level", replace_line(3, "OFFSET 0 0 0"), 3, "expected '{' to open joint 'Hips'"),
    ("JOINT at top level", replace_line(2, "JOINT Hips"), 2, "JOINT outside a joint block"),
    ("truncated mid-hierarchy", first_lines(9), 9, "file ends inside HIERARCHY"),
    ("truncated mid-line in hierarchy", GOOD[: GOOD.index("Yrotation\n\t\tEnd") + 4], 9, "unknown channel 'Yrot'"),
    ("truncated mid-motion", GOOD[: GOOD.index("5 0 0 10 0 0\n")], 20, "'Frames: 3' but the file has 2"),
    ("truncated mid-motion, one line left", first_lines(19) + "1 90 0", 20, "'Frames: 3' but the file has 2"),
    ("non-UTF-8 bytes", replace_line(8, "\t\tOFFSET 0 -10 0 \udcff").encode("utf-8", "surrogateescape"), 8, "not UTF-8"),
    ("non-UTF-8 after CR line ends", GOOD.replace("\n", "\r").replace("Leg", "L\udce9g").encode("utf-8", "surrogateescape"), 6, "not UTF-8"),
    ("CRLF with an error", replace_line(20, "1 90 0 5 x 0 10 0 0").replace("\n", "\r\n"), 20, "not a number: 'x'"),
    ("form feed stays inside its line", replace_line(20, "1 90 0 5 \f 0 10 0 0"), 20, "8 values"),
]


def write_case(tmp_path, content):
    path = tmp_path / "bad.bvh"
    if isinstance(content, str):
        path.write_bytes(content.encode("utf-8", "surrogateescape"))
    else:
        path.write_bytes(content)
    return path


@pytest.mark.parametrize("content, line, words", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_reader_names_file_and_line(content, line, words, tmp_path):
    path = write_case(tmp_path, content)
    with pytest.raises(BVHError) as caught:
        bvh.read(path)
    err = caught.value
    assert err.path == path
    assert err.line == line, str(err)
    assert words in err.problem
    where = f"{path}:{line}:" if line is not None else f"{path}:"
    assert str(err).startswith(where)
    assert "\n" not in str(err)


@pytest.mark.parametrize("content, line, words", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_cli_one_line_exit_1_no_output(content, line, words, tmp_path, capsys):
    path = write_case(tmp_path, content)
    out = tmp_path / "out.bvh"
    assert main(["convert", str(path), str(out)]) == 1
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1
    assert captured.err.startswith(f"stepcli: error: {path}")
    assert words in captured.err
    assert "Traceback" not in captured.err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.bvh"]


def test_missing_file(tmp_path, capsys):
    # A missing input is bad usage (exit 2) in every command (tests/test_cli.py checks them all).
    assert main(["convert", str(tmp_path / "nope.bvh"), str(tmp_path / "out.bvh")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nope.bvh' does not exist" in err
    assert list(tmp_path.iterdir()) == []


def test_good_text_parses():
    motion = bvh.parse(GOOD)
    assert motion.skeleton.names == ("Hips", "Leg")
    assert motion.num_frames == 3
    assert np.array_equal(bvh.channel_values(motion)[:, :3], [[0, 90, 0], [1, 90, 0], [2, 90, 0]])


@pytest.mark.parametrize("variant", [
    GOOD.replace("\n", "\r\n"),
    GOOD.replace("\n", "\r"),
    "\ufeff" + GOOD,
    GOOD.replace("\t", "    "),
    GOOD.replace(" ", "\t"),
    GOOD.replace("\n", "\n\n"),
    GOOD.replace("\n", " \t\n"),
    GOOD.replace("Frames: 3", "Frames:\t3").replace("Frame Time: ", "Frame Time:\t"),
    GOOD.rstrip("\n"),
    "\n\n" + GOOD + "\n\n\n",
])
def test_layout_variants_read_the_same(variant):
    expected = bvh.parse(GOOD)
    motion = bvh.parse(variant)
    assert motion.skeleton.names == expected.skeleton.names
    assert motion.skeleton.channels == expected.skeleton.channels
    assert np.array_equal(motion.skeleton.offsets, expected.skeleton.offsets)
    assert np.array_equal(bvh.channel_values(motion), bvh.channel_values(expected))
    assert motion.frame_time == expected.frame_time


def test_huge_declared_frame_count_allocates_nothing():
    """``Frames: 1000000000`` with three frame lines fails on the count before
    anything sized by the declaration exists (it would take 72 GB of float64)."""
    text = replace_line(17, "Frames: 1000000000")
    tracemalloc.start()
    try:
        with pytest.raises(BVHError, match="'Frames: 1000000000' but the file has 3 frame lines"):
            bvh.parse(text, "huge.bvh")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 1_000_000
