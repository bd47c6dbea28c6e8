"""Hostile input files and options (issue 15): documented limits, clear one-line errors, no raw warnings.

* Only regular files are read (a symlink to /dev/zero or a FIFO is refused at
  once, never read or waited on); files, frames, joints and FBX arrays are
  bounded (docs/reliability.md, "Limits"); each limit can be raised by its
  environment variable.
* Values beyond physical sense (positions or angles above 1e9, frame rates
  above 10 kHz) are refused on reading with the file and line.
* Malformed FBX settings, deep FBX nesting, jobs files with NUL bytes,
  invalid UTF-8, deep JSON, BOMs and duplicate columns get one line each.
* Untrusted text in a message (names, values, paths) has its control
  characters escaped and is cut to about 200 characters.
* Non-finite numbers in options are bad usage (exit 2).
"""

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from stepcli import batch
from stepcli.cli import main
from stepcli.errors import BVHError, StepcliError, UsageError
from stepcli.io import bvh, fbx_tree, fbx_writer, load

from .conftest import ROOT

CLIPS = ROOT / "examples" / "clips"
A, B = str(CLIPS / "131_01_end.bvh"), str(CLIPS / "131_02_start.bvh")
STEPCLI = Path(sys.executable).with_name("stepcli")
ESC = "\x1b[2J\x1b]0;owned\x07"


def chain_bvh(depth=2, frames=1, frame_time="0.033333", root=(0.0, 0.0, 0.0), name=lambda i: f"J{i}") -> str:
    """A chain of ``depth`` joints (root with 6 channels, the others 3), ``frames`` frames."""
    lines = ["HIERARCHY"]
    for i in range(depth):
        lines += [("ROOT " if i == 0 else "JOINT ") + name(i), "{", "OFFSET 0 1 0",
                  "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation" if i == 0
                  else "CHANNELS 3 Zrotation Xrotation Yrotation"]
    lines += ["End Site", "{", "OFFSET 0 1 0", "}"] + ["}"] * depth
    row = " ".join(["%g %g %g" % root, "0 0 0"] + ["0 0 0"] * (depth - 1))
    lines += ["MOTION", f"Frames: {frames}", f"Frame Time: {frame_time}"] + [row] * frames
    return "\n".join(lines) + "\n"


def one_error_line(capsys, argv, code) -> str:
    got = main(argv)
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert got == code, err
    assert len(lines) == 1 and lines[0].startswith("stepcli: error: "), err
    assert "internal error" not in err and "Traceback" not in err, err
    return lines[0]


# ---------------------------------------------------------------- defect 4: only regular files, bounded sizes

def bounded_memory():
    """In the child: at most 4 GiB of address space, so a reader that does not refuse /dev/zero
    fails with MemoryError instead of taking the shared machine's memory."""
    import resource
    resource.setrlimit(resource.RLIMIT_AS, (4 * 2**30, 4 * 2**30))


@pytest.mark.skipif(not STEPCLI.exists(), reason="needs the installed stepcli script")
@pytest.mark.parametrize("suffix", [".bvh", ".fbx"])
def test_a_symlink_to_dev_zero_is_refused_as_not_a_regular_file(tmp_path, suffix):
    link = tmp_path / f"a{suffix}"
    link.symlink_to("/dev/zero")
    done = subprocess.run([str(STEPCLI), "inspect", str(link)], capture_output=True, text=True, timeout=300,
                          preexec_fn=bounded_memory)
    assert done.returncode == 1, done.stderr
    assert done.stderr.count("\n") == 1 and f"a{suffix}: not a regular file" in done.stderr, done.stderr


@pytest.mark.skipif(not STEPCLI.exists(), reason="needs the installed stepcli script")
@pytest.mark.parametrize("argv", [["inspect", "{fifo}"], ["batch", "{fifo}", "-o", "{out}"]],
                         ids=["clip", "jobs file"])
def test_a_fifo_is_refused_without_waiting_for_a_writer(tmp_path, argv):
    fifo = tmp_path / "f.bvh"
    os.mkfifo(fifo)
    argv = [a.format(fifo=fifo, out=tmp_path / "out") for a in argv]
    # The timeout only guards against a hang (a reader opening the FIFO waits for a writer forever).
    done = subprocess.run([str(STEPCLI), *argv], capture_output=True, text=True, timeout=300)
    assert done.returncode in (1, 2), done.stderr
    assert done.stderr.count("\n") == 1 and "not a regular file" in done.stderr, done.stderr


def test_the_file_size_limit_is_refused_and_can_be_raised(tmp_path, capsys, monkeypatch):
    size_mb = os.path.getsize(A) / 2**20
    monkeypatch.setenv("STEPCLI_MAX_FILE_MB", f"{size_mb / 2:.6f}")
    with pytest.raises(StepcliError, match="STEPCLI_MAX_FILE_MB"):
        load(A)
    line = one_error_line(capsys, ["inspect", A], 1)
    assert "131_01_end.bvh" in line and "MB" in line
    monkeypatch.setenv("STEPCLI_MAX_FILE_MB", f"{size_mb * 2:.6f}")
    assert load(A).num_frames > 0


def test_frame_and_joint_limits_are_refused_on_their_line_and_can_be_raised(monkeypatch):
    text = chain_bvh(depth=12, frames=30)
    monkeypatch.setenv("STEPCLI_MAX_FRAMES", "20")
    with pytest.raises(BVHError, match="STEPCLI_MAX_FRAMES") as e:
        bvh.parse(text)
    assert e.value.line == text.split("\n").index("Frames: 30") + 1
    monkeypatch.setenv("STEPCLI_MAX_FRAMES", "30")
    monkeypatch.setenv("STEPCLI_MAX_JOINTS", "10")
    with pytest.raises(BVHError, match="STEPCLI_MAX_JOINTS") as e:
        bvh.parse(text)
    assert e.value.line == text.split("\n").index("JOINT J10") + 1
    monkeypatch.setenv("STEPCLI_MAX_JOINTS", "12")
    assert bvh.parse(text).num_frames == 30


def small_fbx_nodes():
    return fbx_writer.build(bvh.parse(chain_bvh(depth=3, frames=4)))


def write_fbx(path, nodes) -> Path:
    path.write_bytes(fbx_tree.encode(nodes))
    return path


def test_an_fbx_array_declared_far_beyond_the_file_size_is_refused_before_decoding(tmp_path):
    # 64 MiB of zeros compresses to about 64 KB: a small file declaring a large array.
    nodes = small_fbx_nodes() + [fbx_tree.Node("Bomb", [np.zeros(2**23)])]
    path = write_fbx(tmp_path / "bomb.fbx", nodes)
    assert path.stat().st_size < 2**20
    with pytest.raises(fbx_tree.FBXFormatError, match="STEPCLI_MAX_FBX_INFLATE"):
        fbx_tree.parse(path.read_bytes())


def test_fbx_inflation_limit_can_be_raised(tmp_path, monkeypatch):
    nodes = small_fbx_nodes() + [fbx_tree.Node("Big", [np.zeros(2**16)])]
    data = fbx_tree.encode(nodes)
    monkeypatch.setenv("STEPCLI_MAX_FBX_INFLATE", "1")
    with pytest.raises(fbx_tree.FBXFormatError, match="STEPCLI_MAX_FBX_INFLATE"):
        fbx_tree.parse(data)
    monkeypatch.setenv("STEPCLI_MAX_FBX_INFLATE", "1000")
    assert fbx_tree.parse(data).find("Big").props[0].size == 2**16


# ---------------------------------------------------------------- defect 10: one line, not "internal error"

def global_settings(nodes, **values):
    block = next(n for n in nodes if n.name == "GlobalSettings").find("Properties70")
    for p in block.children:
        if p.props[0] in values:
            p.props[4:] = [values[p.props[0]]]
    return nodes


def deep_nodes(depth):
    top = node = fbx_tree.Node("Deep", [], [])
    for _ in range(depth):
        child = fbx_tree.Node("D", [], [])
        node.children.append(child)
        node = child
    return top


FBX_CASES = {
    "TimeMode as an array": lambda: global_settings(small_fbx_nodes(), TimeMode=np.arange(3, dtype=np.int32)),
    "TimeMode as text": lambda: global_settings(small_fbx_nodes(), TimeMode="fast"),
    "CustomFrameRate 1e12": lambda: global_settings(small_fbx_nodes(), TimeMode=fbx_tree.I32(14),
                                                    CustomFrameRate=1e12),
    "CustomFrameRate 1e300": lambda: global_settings(small_fbx_nodes(), TimeMode=fbx_tree.I32(14),
                                                     CustomFrameRate=1e300),
    "CustomFrameRate inf": lambda: global_settings(small_fbx_nodes(), TimeMode=fbx_tree.I32(14),
                                                   CustomFrameRate=float("inf")),
}


@pytest.mark.parametrize("case", list(FBX_CASES))
def test_malformed_fbx_settings_are_one_line_errors(tmp_path, capsys, case):
    path = write_fbx(tmp_path / "bad.fbx", FBX_CASES[case]())
    line = one_error_line(capsys, ["inspect", str(path)], 1)
    assert "bad.fbx" in line


def test_fbx_nested_5000_deep_is_a_one_line_error(tmp_path, capsys):
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(30000)
    try:
        data = fbx_tree.encode(small_fbx_nodes() + [deep_nodes(5000)])
    finally:
        sys.setrecursionlimit(limit)
    path = tmp_path / "deep.fbx"
    path.write_bytes(data)
    line = one_error_line(capsys, ["inspect", str(path)], 1)
    assert "deep.fbx" in line and "nested" in line


def test_ascii_fbx_nested_5000_deep_is_refused():
    text = "Deep: {\n" * 5000 + "}\n" * 5000
    with pytest.raises(fbx_tree.FBXFormatError, match="nested"):
        fbx_tree.parse(text.encode())


@pytest.mark.parametrize("frame_time", ["1e-300", "1e-320", "0.00001"])
def test_frame_rates_above_10_khz_are_refused_on_their_line(frame_time, capsys, tmp_path):
    text = chain_bvh(frame_time=frame_time)
    with pytest.raises(BVHError, match="10 kHz") as e:
        bvh.parse(text)
    assert e.value.line == text.split("\n").index(f"Frame Time: {frame_time}") + 1
    path = tmp_path / "fast.bvh"
    path.write_text(text)
    one_error_line(capsys, ["inspect", str(path)], 1)


def test_a_frame_time_of_1e300_is_refused():
    with pytest.raises(BVHError, match="Frame Time"):
        bvh.parse(chain_bvh(frame_time="1e300"))


JOBS_FILES = {
    "NUL byte": b"a,b,output\nx.bvh,y\0.bvh,o.bvh\n",
    "invalid UTF-8": b"a,b,output\nx.bvh,y\xff\xfe.bvh,o.bvh\n",
    "100,000-deep JSON": b"[" * 100_000 + b"]" * 100_000,
    "NUL in JSON": b'[{"a": "x.bvh", "b": "y.bvh", "output": "o\\u0000.bvh"}]',
}


@pytest.mark.parametrize("case", list(JOBS_FILES))
def test_unreadable_jobs_files_are_one_line_usage_errors(tmp_path, capsys, case):
    jobs = tmp_path / "jobs.txt"
    jobs.write_bytes(JOBS_FILES[case])
    line = one_error_line(capsys, ["batch", str(jobs), "-o", str(tmp_path / "out")], 2)
    assert "jobs.txt" in line
    assert not (tmp_path / "out").exists()


def test_a_missing_input_is_a_one_line_error(tmp_path, capsys):
    one_error_line(capsys, ["transition", str(tmp_path / "missing.bvh"), B, "-o", str(tmp_path / "o.bvh")], 2)
    one_error_line(capsys, ["batch", str(tmp_path / "missing.csv"), "-o", str(tmp_path / "out")], 2)


# ---------------------------------------------------------------- defect 11: beyond physical sense

@pytest.mark.parametrize("root", [(1e300, 0, 0), (0, -2e9, 0)], ids=["1e300", "-2e9"])
def test_positions_beyond_physical_sense_are_refused_on_their_line(root):
    text = chain_bvh(frames=3, root=root)
    with pytest.raises(BVHError, match="1e9") as e:
        bvh.parse(text)
    assert e.value.line == len(text.split("\n")) - 3  # the first frame line


def test_an_offset_beyond_physical_sense_is_refused_on_its_line():
    text = chain_bvh().replace("OFFSET 0 1 0", "OFFSET 0 1e12 0", 1)
    with pytest.raises(BVHError, match="OFFSET") as e:
        bvh.parse(text)
    assert e.value.line == 4


def test_huge_root_positions_give_one_line_and_no_numpy_warnings(tmp_path, capsys):
    path = tmp_path / "far.bvh"
    lines = Path(A).read_text().split("\n")
    start = lines.index("MOTION") + 3
    lines[start] = " ".join(["1e300"] + lines[start].split()[1:])
    path.write_text("\n".join(lines))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        line = one_error_line(capsys, ["transition", str(path), B, "--no-db", "-o", str(tmp_path / "o.bvh")], 1)
    assert f"far.bvh:{start + 1}" in line
    assert not [w for w in caught if issubclass(w.category, RuntimeWarning)], [str(w.message) for w in caught]


@pytest.mark.parametrize("foot", ["1e308,1e308", "-1e300,0", "2e9,0"])
def test_a_target_beyond_physical_sense_is_refused_without_numpy_warnings(tmp_path, capsys, foot):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        line = one_error_line(capsys, ["transition", A, B, "--no-db", f"--foot={foot}",
                                       "-o", str(tmp_path / "o.bvh")], 2)
    assert "--foot" in line
    assert not [w for w in caught if issubclass(w.category, RuntimeWarning)], [str(w.message) for w in caught]
    assert not (tmp_path / "o.bvh").exists()


# ---------------------------------------------------------------- defect 13: BOMs, duplicate columns

def test_a_csv_jobs_file_with_a_bom_is_read(tmp_path):
    jobs = tmp_path / "jobs.csv"
    jobs.write_bytes("\ufeffa,b,output\nx.bvh,y.bvh,o.bvh\n".encode())
    assert [j.output for j in batch.read_jobs(jobs, tmp_path / "out")] == [str(tmp_path / "out" / "o.bvh")]


def test_a_json_jobs_file_with_a_bom_is_read_as_json(tmp_path):
    jobs = tmp_path / "jobs.json"
    jobs.write_bytes("\ufeff".encode() + json.dumps([{"a": "x.bvh", "b": "y.bvh", "output": "o.bvh",
                                                       "duration": 0.5}]).encode())
    (job,) = batch.read_jobs(jobs, tmp_path / "out")
    assert dict(job.options)["duration"] == 0.5


def test_a_duplicate_csv_column_is_refused(tmp_path):
    jobs = tmp_path / "jobs.csv"
    jobs.write_text("a,b,output,a\nx.bvh,y.bvh,o.bvh,z.bvh\n")
    with pytest.raises(UsageError, match=r"line 1: duplicate column\(s\) a"):
        batch.read_jobs(jobs, tmp_path / "out")


# ---------------------------------------------------------------- defect 14: untrusted text in messages

def assert_safe(text, limit=600):
    assert not any(ord(c) < 32 and c != "\n" or 0x7f <= ord(c) < 0xa0 for c in text), repr(text[:300])
    assert len(text) < limit, len(text)


def test_joint_names_with_terminal_escapes_are_escaped_in_errors(tmp_path, capsys):
    text = chain_bvh(depth=2, name=lambda i: f"X{ESC}")  # two joints of one name
    with pytest.raises(BVHError) as e:
        bvh.parse(text)
    assert_safe(str(e.value))
    assert "\\x1b[2J" in str(e.value)
    path = tmp_path / "esc.bvh"
    path.write_text(text)
    line = one_error_line(capsys, ["inspect", str(path)], 1)
    assert_safe(line)


def test_a_1_mb_joint_name_gives_a_short_error(tmp_path, capsys):
    name = "N" * 1_000_000
    text = chain_bvh(depth=2, name=lambda i: name)
    with pytest.raises(BVHError) as e:
        bvh.parse(text)
    assert_safe(str(e.value))
    assert "NNNN" in str(e.value) and "more characters" in str(e.value)


@pytest.mark.parametrize("row", [{"duration": "1" + ESC}, {"stepping_foot": ESC * 100000},
                                 {ESC: "x"}], ids=["value", "huge value", "column"])
def test_jobs_file_text_is_escaped_and_capped_in_errors(tmp_path, capsys, row):
    jobs = tmp_path / "jobs.json"
    jobs.write_text(json.dumps([{"a": "x.bvh", "b": "y.bvh", "output": "o.bvh", **row}]))
    line = one_error_line(capsys, ["batch", str(jobs), "-o", str(tmp_path / "out")], 2)
    assert_safe(line)


def test_usage_errors_from_the_option_parser_are_escaped(capsys):
    line = one_error_line(capsys, ["transition", A, B, "-o", "x.bvh", "--up", ESC * 1000], 2)
    assert_safe(line, limit=2500)


def test_a_path_with_control_characters_is_escaped(tmp_path, capsys):
    line = one_error_line(capsys, ["inspect", str(tmp_path / f"missing{ESC}.bvh")], 2)  # a missing input: usage
    assert_safe(line)


# ---------------------------------------------------------------- defect 16: non-finite option numbers

NON_FINITE = [
    ["transition", A, B, "-o", "{out}", "--no-db", "--facing", "nan"],
    ["transition", A, B, "-o", "{out}", "--no-db", "--facing", "inf"],
    ["transition", A, B, "-o", "{out}", "--no-db", "--duration", "nan"],
    ["transition", A, B, "-o", "{out}", "--no-db", "--duration", "inf"],
    ["transition", A, B, "-o", "{out}", "--no-db", "--foot-width", "-inf"],
    ["transition", A, B, "-o", "{out}", "--no-db", "--units", "inf"],
    ["transition", A, B, "-o", "{out}", "--no-db", "--units", "nan"],
    ["convert", A, "{out}", "--fps", "nan"],
    ["diff", A, B, "--tol-pos", "inf"],
    ["diff", A, B, "--tol-rot", "nan"],
    ["steps", A, "--footprints", "L:0,0", "-o", "{out}", "--durations", "nan"],
]


@pytest.mark.parametrize("argv", NON_FINITE, ids=[" ".join(a[:1] + a[-2:]) for a in NON_FINITE])
def test_non_finite_option_numbers_are_bad_usage(tmp_path, capsys, argv):
    out = tmp_path / "o.bvh"
    one_error_line(capsys, [a.format(out=out) for a in argv], 2)
    assert not out.exists()


def test_a_non_finite_units_field_in_a_jobs_file_is_refused(tmp_path):
    jobs = tmp_path / "jobs.csv"
    jobs.write_text("a,b,output,units\nx.bvh,y.bvh,o.bvh,inf\n")
    with pytest.raises(UsageError, match="line 2: units"):
        batch.read_jobs(jobs, tmp_path / "out")


HOSTILE_JSON = ["100,000-deep JSON", "FIFO"]


def hostile_json(path: Path, kind: str) -> None:
    """A JSON input no reader should hang or crash on."""
    if kind == "FIFO":
        os.mkfifo(path)  # a reader that opened it would wait for a writer forever
    else:
        path.write_text("[" * 100_000 + "]" * 100_000)


@pytest.mark.parametrize("command", ["inspect", "transition", "view"])
@pytest.mark.parametrize("kind", HOSTILE_JSON)
def test_a_hostile_joint_map_is_a_one_line_error(tmp_path, capsys, command, kind):
    joint_map = tmp_path / "map.json"
    hostile_json(joint_map, kind)
    argv = {"inspect": ["inspect", A], "transition": ["transition", A, B, "--no-db", "-o", str(tmp_path / "o.bvh")],
            "view": ["view", A, "-o", str(tmp_path / "v.html")]}[command]
    line = one_error_line(capsys, argv + ["--joint-map", str(joint_map)], 1)
    assert "map.json" in line and ("joint map" in line or "regular file" in line)
    assert sorted(os.listdir(tmp_path)) == ["map.json"]


@pytest.mark.parametrize("command", ["plot", "view", "sheet"])
@pytest.mark.parametrize("kind", HOSTILE_JSON)
def test_a_hostile_report_is_a_one_line_error(tmp_path, capsys, command, kind):
    if command != "view":
        pytest.importorskip("matplotlib")
    rep = tmp_path / "r.json"
    hostile_json(rep, kind)
    argv = {"plot": ["plot", str(rep), "-o", str(tmp_path / "p.png")],
            "view": ["view", A, "--report", str(rep), "-o", str(tmp_path / "v.html")],
            "sheet": ["sheet", A, "--report", str(rep), "-o", str(tmp_path / "s.png")]}[command]
    line = one_error_line(capsys, argv, 1)
    assert "r.json" in line and ("report" in line or "regular file" in line)
    assert sorted(os.listdir(tmp_path)) == ["r.json"]


@pytest.mark.parametrize("kind", HOSTILE_JSON)
def test_a_hostile_step_database_index_is_a_one_line_error(tmp_path, capsys, kind):
    db = tmp_path / "db"
    db.mkdir()
    hostile_json(db / "index.json", kind)
    for argv in (["db", "list", str(db)], ["transition", A, B, "--db", str(db), "-o", str(tmp_path / "o.bvh")]):
        line = one_error_line(capsys, argv, 1)
        assert "index.json" in line and ("index" in line or "regular file" in line)
    assert sorted(os.listdir(tmp_path)) == ["db"]
