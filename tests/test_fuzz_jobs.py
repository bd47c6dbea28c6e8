"""Fuzzing ``stepcli batch`` jobs files: CSV and JSON, hostile paths included.

Generated jobs files are read by :func:`stepcli.batch.read_jobs`; each must
either be refused with one UsageError line naming the jobs file, or give jobs
that can only write inside OUTDIR: every output and report resolves (after
``..``, absolute paths and symlinks) strictly inside it, no two are one file
or one inside the other, none is a file any job reads (clips, joint maps,
the jobs file; by path, symlink or hard link) nor inside a step database.
Reading writes nothing at all. A share of the cases also runs the whole
command (``stepcli batch``, one worker): its exit is 0, 1 or 2, every stderr
line is a ``stepcli:`` line (no internal error, no traceback), and nothing
outside OUTDIR changes.

The sandbox of each case holds real clips, a joint map, a step-database
folder, a hard link to a clip, symlinks inside OUTDIR that stay inside, that
lead out (a folder and a file) and that lead to another job's output, and a
victim file outside. Paths are drawn from ``..`` escapes, absolute paths in
and out, those symlinks, the inputs themselves, ``.``, ``-``, empty, NUL and
control characters, 300-character names, and other jobs' outputs; other
fields get hostile values (nan, inf, huge integers, lists, objects,
booleans, escapes); files get BOMs, duplicate or unknown columns,
truncation, invalid UTF-8, NUL bytes and deep JSON.

``make test`` runs a derandomised quick pass; ``make fuzz`` sets
``STEPCLI_FUZZ_JOBS`` (default 3000) for a long random one. Counts are printed
at the end (``pytest -s``) and appended to the file ``STEPCLI_FUZZ_STATS``
names.
"""

import contextlib
import csv
import hashlib
import io as text_io
import json
import os
import shutil
import tempfile
from collections import Counter
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stepcli import batch
from stepcli.cli import main
from stepcli.errors import UsageError

from .conftest import ROOT, cpu_time_bound, report_fuzz_counts

CLIPS = ROOT / "examples" / "clips"
LONG_RUN = "STEPCLI_FUZZ_JOBS" in os.environ
EXAMPLES = int(os.environ.get("STEPCLI_FUZZ_JOBS", "150"))
CLI_EXAMPLES = max(6, EXAMPLES // 25)
CASE_SECONDS = 120.0  # CPU time of this process a case may use before it counts as a hang
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,  # no wall-clock deadline (machine load varies): the CPU-time bound below instead
    derandomize=not LONG_RUN,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
COUNTS = Counter()

ESCAPE = "\x1b[2J\x1b]0;x\x07"
# Outputs that stay inside OUTDIR (some only once symlinks are resolved), {n} the job's number and
# {kind} o or r (output, report) so that usual paths differ between jobs; and hostile ones.
PATHS = ["{kind}{n}.bvh", "sub/{kind}{n}.bvh", "sub/deeper/{kind}{n}.json", "inner/{kind}{n}.bvh",
         "sub/../{kind}{n}.bvh", "{root}/out/{kind}{n}.bvh", "ö/ü{kind}{n}.bvh", "{kind}{n}.fbx", " {kind}{n}.bvh ",
         "sub//{kind}{n}.bvh", "./{kind}{n}.bvh", "../out/{kind}{n}.bvh", "../in/../out/{kind}{n}.bvh",
         "n" * 300 + "{kind}{n}.bvh"]
HOSTILE_PATHS = [
    "../victim/v.txt", "../victim/new.bvh", "../in/a.bvh", "{root}/victim/v.txt", "{root}/in/a.bvh", "{root}", "/",
    "escape/x.bvh", "escape/../x.bvh", "file.bvh", "tolink.bvh", ".", "./", "..", "", "-", "sub/../../x.bvh",
    "a.bvh", "b.bvh", "jobs.csv", "jobs.json", "map.json", "db", "db/new.bvh", "hard.bvh", "link.bvh", "inner",
    "x\x00.bvh", f"x{ESCAPE}.bvh", "n" * 300 + "/x.bvh", "~/x.bvh", "//x.bvh", "x.bvh/", "x.BVH", "x.txt",
    "real/../../victim/v.txt", "inner/../../victim/v.txt",
]
INPUTS = ["a.bvh", "b.bvh"]
HOSTILE_INPUTS = ["link.bvh", "hard.bvh", "missing.bvh", "../out/x.bvh", "{root}/in/b.bvh", "{root}/out/x.bvh",
                  "db", "jobs.csv", "jobs.json", "", "x\x00.bvh", "../victim/v.txt", "../out/inner/x.bvh"]
VALUES = {"duration": ["0.5", "0.8"], "stepping_foot": ["left", "right", "auto"], "model": ["paper", "fitted"],
          "method": ["step", "blend"], "max_steps": ["3", "2"], "from_frame": ["0", "-1", "5"], "to_frame": ["0", "3"],
          "concat": ["true", "false"], "up": ["y"], "units": ["cm", "0.05"], "foot_width": ["0.2"],
          "facing": ["10"], "foot": ["9,12"]}
HOSTILE_VALUES = [
    "nan", "inf", "-inf", "1e999", "0", "-1", "1.5", "1e9", "99999999999999999999999", "", " ", "yes", "x",
    "1,2", "1;2", "1e308,1e308", "nan,0", ESCAPE, "\x00", "\ufeff", "a" * 300,
    0, -1, 1e308, float("inf"), 10**30, True, False, None, [], [1, 2], [1, "x"], {}, {"a": 1},
]
FIELD_NAMES = list(batch.FIELDS) + ["speed", "A", " a", "a ", "", ESCAPE, "\ufeffa", "output\x00"]


def chance(draw, odds) -> bool:
    """True one time in ``odds`` (sampled_from rather than integers, which hypothesis skews to the bounds)."""
    return draw(st.sampled_from([False] * (odds - 1) + [True]))


def pick(draw, usual, hostile, odds):
    """From ``usual`` mostly, from ``hostile`` one time in ``odds``."""
    return draw(st.sampled_from(hostile if chance(draw, odds) else usual))


@st.composite
def rows(draw, count, odds):
    """``count`` jobs as dicts, a hostile choice one time in ``odds``; later jobs may read earlier jobs' outputs."""
    out = []
    written = []
    for n in range(count):
        row = {}
        for name in ("a", "b"):
            if written and chance(draw, 2 * odds):
                row[name] = draw(st.sampled_from(written))  # another job's output (relative to OUTDIR)
            elif not chance(draw, 10 * odds):
                row[name] = pick(draw, INPUTS, HOSTILE_INPUTS, odds)
        if not chance(draw, 10 * odds):
            row["output"] = pick(draw, PATHS, HOSTILE_PATHS, odds).replace("{kind}", "o").replace("{n}", str(n))
        if draw(st.booleans()):
            row["report"] = pick(draw, PATHS, HOSTILE_PATHS, odds).replace("{kind}", "r").replace("{n}", str(n))
            if chance(draw, 2 * odds):  # a file another output is, or a folder of another output
                row["report"] = draw(st.sampled_from(written + [row.get("output", "x")]))
                row["report"] += draw(st.sampled_from(["", "", "/inside.json"]))
        if chance(draw, 6):
            row["joint_map"] = draw(st.sampled_from(["map.json", "missing.json", "a.bvh", "db"]))
        if chance(draw, 6):
            row["db"] = draw(st.sampled_from(["db", "missing", "a.bvh", ".", "../out", "../out/inner"]))
        row["no_db"] = (draw(st.sampled_from([False, "false", True])) if "db" in row else
                        pick(draw, [True, "true", "1"], [False, "maybe", None], 2 * odds))
        for _ in range(draw(st.sampled_from([0, 1, 2]))):
            name = pick(draw, list(VALUES), FIELD_NAMES, 2 * odds)
            row[name] = pick(draw, VALUES.get(name, HOSTILE_VALUES), HOSTILE_VALUES, odds)
        written += [row[k] for k in ("output", "report") if isinstance(row.get(k), str)]
        out.append(row)
    return out


def render_csv(rows_, draw) -> bytes:
    header = list(dict.fromkeys(k for row in rows_ for k in row))
    if header and chance(draw, 12):
        header.append(draw(st.sampled_from(header)))  # a duplicate column
    buffer = text_io.StringIO()
    writer = csv.writer(buffer, quoting=draw(st.sampled_from([csv.QUOTE_MINIMAL, csv.QUOTE_ALL])))
    writer.writerow(header)
    for row in rows_:
        writer.writerow(["" if row.get(k) is None else str(row.get(k, "")) for k in header])
    return buffer.getvalue().encode("utf-8")


def render_json(rows_, draw) -> bytes:
    data = rows_ if not chance(draw, 12) else draw(st.sampled_from([rows_[0] if rows_ else {}, "x", 3, None]))
    return json.dumps(data, ensure_ascii=draw(st.booleans())).encode("utf-8")


@st.composite
def jobs_files(draw):
    """(file name, bytes, where the jobs file goes: "in" or "out") of one jobs file."""
    kind = draw(st.sampled_from(["csv", "json"]))
    # A file is mostly hostile (a hostile choice 1 time in 3) or mostly usual (1 in 25).
    rows_ = draw(rows(draw(st.sampled_from([1, 2, 3, 4])), draw(st.sampled_from([25, 25, 3]))))
    data = (render_csv if kind == "csv" else render_json)(rows_, draw)
    if chance(draw, 8):
        data = "\ufeff".encode() + data
    mutation = draw(st.sampled_from([None] * 27 + [0, 1, 2]))
    if mutation == 0 and data:
        data = data[:draw(st.integers(0, len(data) - 1))]  # truncated
    elif mutation == 1:
        at = draw(st.integers(0, len(data)))
        data = data[:at] + draw(st.sampled_from([b"\x00", b"\xff\xfe", b"\xc3", b"\r", b'"', b"\n\n"])) + data[at:]
    elif mutation == 2:
        depth = draw(st.sampled_from([10, 1000, 100_000]))
        data = b"[" * depth + b"]" * depth
    return f"jobs.{kind}", data, draw(st.sampled_from(["in", "in", "out"]))


def sandbox(root: Path) -> None:
    """The files around a jobs file: clips, map, database, links in and out of OUTDIR, a victim."""
    (root / "in" / "db").mkdir(parents=True)
    (root / "out" / "real").mkdir(parents=True)
    (root / "victim").mkdir()
    for name, source in (("a.bvh", "131_01_end"), ("b.bvh", "131_02_start")):
        shutil.copyfile(CLIPS / f"{source}.bvh", root / "in" / name)
    (root / "in" / "map.json").write_text("{}")
    (root / "in" / "db" / "index.json").write_text("{}")
    os.link(root / "in" / "a.bvh", root / "in" / "hard.bvh")
    (root / "in" / "link.bvh").symlink_to(root / "out" / "x.bvh")  # another job's output, not there yet
    (root / "victim" / "v.txt").write_text("precious\n")
    (root / "out" / "inner").symlink_to(root / "out" / "real")  # stays inside OUTDIR
    (root / "out" / "escape").symlink_to(root / "victim")  # leads out
    (root / "out" / "file.bvh").symlink_to(root / "victim" / "v.txt")  # a file link leading out
    (root / "out" / "tolink.bvh").symlink_to(root / "in" / "a.bvh")  # a file link to an input


def snapshot(folder: Path, skip: Path | None = None) -> dict:
    """Every path under ``folder`` (links not followed, ``skip`` left out) -> content hash or kind."""
    out = {}
    for path in sorted(folder.rglob("*")):
        if skip is not None and (path == skip or skip in path.parents):
            continue
        out[str(path.relative_to(folder))] = ("link:" + os.readlink(path) if path.is_symlink() else
                                              "dir" if path.is_dir() else hashlib.sha256(path.read_bytes()).hexdigest())
    return out


def inside(path: str, folder: str) -> bool:
    return path != folder and os.path.commonpath([path, folder]) == folder


def check_accepted(jobs, jobs_file: Path, outdir: Path) -> None:
    """The property of an accepted jobs file: it can only write inside OUTDIR, and never what it reads."""
    root = os.path.realpath(outdir)
    written = [os.path.realpath(p) for job in jobs for p in (job.output, job.report) if p is not None]
    assert all(inside(p, root) for p in written), written
    assert len(set(written)) == len(written), written
    assert not [p for p in written for q in written if inside(p, q)], written
    read = {os.path.realpath(p) for job in jobs for p in (job.a, job.b, job.joint_map) if p is not None}
    read.add(os.path.realpath(jobs_file))
    assert not read & set(written), read & set(written)
    inodes = {(s.st_dev, s.st_ino) for s in map(lambda p: os.stat(p) if os.path.exists(p) else None, read) if s}
    assert not [p for p in written if os.path.exists(p) and (os.stat(p).st_dev, os.stat(p).st_ino) in inodes]
    databases = {os.path.realpath(v) for job in jobs for k, v in job.options if k == "db" and v is not None}
    assert not [p for p in written for d in databases if inside(p, d)], databases


@pytest.fixture(scope="module", autouse=True)
def counts():
    yield COUNTS
    report_fuzz_counts("test_fuzz_jobs", EXAMPLES, COUNTS)


def _kind(message: str) -> str:
    """A short class of a refusal, for the counts."""
    for words in ("outside the output folder", "would overwrite", "is also written by", "step database",
                  "is inside", "is a folder", "unknown column", "unknown field", "duplicate column",
                  "missing", "NUL", "not UTF-8", "not valid JSON", "nested too deeply", "a JSON jobs file is a list",
                  "a job is an object", "must be", "no jobs", "cells but", "makes no sense", "not readable CSV",
                  "contains"):
        if words in message:
            return words
    return message[:50]


def place(root: Path, case) -> tuple:
    """Write the drawn jobs file into the sandbox (``{root}`` made the sandbox's path); (jobs file, OUTDIR)."""
    name, data, where = case
    jobs_file = root / where / name
    jobs_file.write_bytes(data.replace(b"{root}", str(root).encode()))
    return jobs_file, root / "out"


@contextlib.contextmanager
def sandboxed(case):
    """A sandbox holding the drawn jobs file, for one case bounded in CPU time: (root, jobs file, OUTDIR)."""
    with tempfile.TemporaryDirectory() as tmp, cpu_time_bound(CASE_SECONDS):
        root = Path(tmp)
        sandbox(root)
        yield (root, *place(root, case))


@FUZZ
@given(case=jobs_files())
def test_jobs_files_are_refused_in_one_line_or_write_only_inside_outdir(case):
    with sandboxed(case) as (root, jobs_file, outdir):
        before = snapshot(root)
        try:
            jobs = batch.read_jobs(jobs_file, outdir)
        except UsageError as e:
            message = str(e)
            assert message and "\n" not in message and len(message) < 2500, message
            assert message.startswith(str(jobs_file)) or message.startswith(str(outdir)), message
            COUNTS["refused"] += 1
            COUNTS["refused: " + _kind(message)] += 1
        else:
            COUNTS["accepted"] += 1
            COUNTS["accepted jobs"] += len(jobs)
            check_accepted(jobs, jobs_file, outdir)
        assert snapshot(root) == before, "reading a jobs file changed files"


@settings(FUZZ, max_examples=CLI_EXAMPLES)
@given(case=jobs_files())
def test_batch_on_fuzzed_jobs_files_changes_nothing_outside_outdir(case):
    with sandboxed(case) as (root, jobs_file, outdir):
        before, jobs_bytes = snapshot(root, skip=outdir), jobs_file.read_bytes()
        err = text_io.StringIO()
        with contextlib.redirect_stderr(err):
            code = main(["batch", str(jobs_file), "-o", str(outdir), "-j", "1", "--quiet"])
        lines = err.getvalue().splitlines()
        assert code in (0, 1, 2), err.getvalue()
        assert code == 0 or lines, "a failure says why"  # --quiet: a batch that succeeds says nothing
        assert all(line.startswith("stepcli: ") or line.startswith("batch: ") for line in lines), lines
        assert not any("internal error" in line or "Traceback" in line for line in lines), err.getvalue()
        assert code != 2 or len(lines) == 1, lines
        assert snapshot(root, skip=outdir) == before, "a batch changed files outside OUTDIR"
        assert jobs_file.read_bytes() == jobs_bytes
        assert (root / "victim" / "v.txt").read_text() == "precious\n"
        assert not [p for p in outdir.rglob("*") if p.name.endswith(".tmp")]
        COUNTS[f"cli exit {code}"] += 1
        COUNTS["cli files written"] += sum(1 for p in outdir.rglob("*") if p.is_file() and not p.is_symlink())
