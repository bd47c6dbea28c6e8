"""A jobs file may only write inside OUTDIR, and no job may write what any job reads (issue 15, defects 1-2).

Every output and report of a batch must resolve inside OUTDIR after ``..``,
absolute paths and symlinks in existing folders are resolved; every file
written is checked against every input of every job (clips, joint maps, step
databases) and the jobs file. A refusal is a usage error (exit 2) naming the
row, before any work: nothing is written, nothing is created.
"""

import hashlib
import json
import os
from pathlib import Path

import pytest

from stepcli import batch
from stepcli.cli import main
from stepcli.errors import UsageError

from .conftest import ROOT

CLIPS = ROOT / "examples" / "clips"
A, B = str(CLIPS / "131_01_end.bvh"), str(CLIPS / "131_02_start.bvh")


def digest(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def tree(folder: Path) -> dict:
    """Every file and folder under ``folder`` (links not followed): relative path -> sha256 or kind."""
    out = {}
    for path in sorted(folder.rglob("*")):
        key = str(path.relative_to(folder))
        out[key] = "link" if path.is_symlink() else "dir" if path.is_dir() else digest(path)
    return out


@pytest.fixture
def site(tmp_path):
    """A work folder: clips in ``in/``, a victim file and folder outside OUTDIR (``out``, not created)."""
    (tmp_path / "in").mkdir()
    for name, source in (("a.bvh", A), ("b.bvh", B)):
        (tmp_path / "in" / name).write_bytes(Path(source).read_bytes())
    (tmp_path / "victim").mkdir()
    (tmp_path / "victim" / "notes.txt").write_text("precious\n")
    return tmp_path


def run_batch(capsys, jobs_file, outdir) -> tuple:
    code = main(["batch", str(jobs_file), "-o", str(outdir), "--quiet", "-j", "1"])
    return code, capsys.readouterr().err


def jobs_json(path: Path, rows: list) -> Path:
    path.write_text(json.dumps([{"no_db": True, **row} for row in rows]))
    return path


def assert_refused(code, err, *words):
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("stepcli: error: ") and "internal error" not in err, err
    for w in words:
        assert w in lines[0], lines[0]


# ---------------------------------------------------------------- defect 1: nothing outside OUTDIR

OUTSIDE = [
    pytest.param({"output": "x.bvh", "report": "../victim/notes.txt"}, id="report ../victim/notes.txt"),
    pytest.param({"output": "../victim/notes.txt"}, id="output ../victim/notes.txt"),
    pytest.param({"output": "sub/../../victim/notes.txt"}, id="output sub/../../victim"),
    pytest.param({"output": "ABS/victim/notes.txt"}, id="absolute output"),
    pytest.param({"output": "x.bvh", "report": "ABS/victim/new.json"}, id="absolute report, new file"),
]


@pytest.mark.parametrize("row", OUTSIDE)
@pytest.mark.parametrize("outdir_exists", [True, False], ids=["outdir exists", "no outdir yet"])
def test_batch_refuses_outputs_outside_outdir(site, capsys, row, outdir_exists):
    row = {k: v.replace("ABS", str(site)) for k, v in row.items()}
    out = site / "out"
    if outdir_exists:
        out.mkdir()
    jobs = jobs_json(site / "in" / "jobs.json", [{"a": "a.bvh", "b": "b.bvh", "output": "fine.bvh"},
                                                 {"a": "a.bvh", "b": "b.bvh", **row}])
    before = tree(site)
    code, err = run_batch(capsys, jobs, out)
    assert_refused(code, err, "job 2", "outside the output folder")
    assert tree(site) == before  # victim untouched, no OUTDIR created, nothing written


def test_batch_refuses_an_output_through_a_symlinked_folder_inside_outdir(site, capsys):
    out = site / "out"
    out.mkdir()
    (out / "link").symlink_to(site / "victim")
    jobs = jobs_json(site / "in" / "jobs.json", [{"a": "a.bvh", "b": "b.bvh", "output": "link/notes.txt"}])
    before = tree(site)
    code, err = run_batch(capsys, jobs, out)
    assert_refused(code, err, "job 1", "outside the output folder")
    assert tree(site) == before


def test_batch_refuses_an_output_that_is_a_symlink_leading_outside(site, capsys):
    out = site / "out"
    out.mkdir()
    (out / "r.json").symlink_to(site / "victim" / "notes.txt")
    jobs = jobs_json(site / "in" / "jobs.json", [{"a": "a.bvh", "b": "b.bvh", "output": "x.bvh",
                                                  "report": "r.json"}])
    code, err = run_batch(capsys, jobs, out)
    assert_refused(code, err, "job 1", "outside the output folder")
    assert (site / "victim" / "notes.txt").read_text() == "precious\n"


@pytest.mark.parametrize("output", [".", "sub", "sub/"], ids=["dot", "a folder", "a folder/"])
def test_batch_refuses_an_output_that_is_a_folder(site, capsys, output):
    out = site / "out"
    (out / "sub").mkdir(parents=True)
    jobs = (site / "in" / "jobs.csv")
    jobs.write_text(f"a,b,output,report,no_db\na.bvh,b.bvh,x.bvh,{output},true\n")
    code, err = run_batch(capsys, jobs, out)
    assert_refused(code, err, "line 2")
    assert sorted(p.name for p in out.iterdir()) == ["sub"]


def test_batch_refuses_an_output_that_is_a_folder_of_another_output(site, capsys):
    jobs = jobs_json(site / "in" / "jobs.json", [{"a": "a.bvh", "b": "b.bvh", "output": "x"},
                                                 {"a": "a.bvh", "b": "b.bvh", "output": "x/y.bvh"}])
    code, err = run_batch(capsys, jobs, site / "out")
    assert_refused(code, err, "job 2", "job 1")
    assert not (site / "out").exists()


def test_batch_refuses_an_outdir_that_is_a_file(site, capsys):
    jobs = jobs_json(site / "in" / "jobs.json", [{"a": "a.bvh", "b": "b.bvh", "output": "x.bvh"}])
    code, err = run_batch(capsys, jobs, site / "victim" / "notes.txt")
    assert_refused(code, err, "notes.txt")
    with pytest.raises(UsageError, match="not a folder"):
        batch.read_jobs(jobs, site / "victim" / "notes.txt")
    assert (site / "victim" / "notes.txt").read_text() == "precious\n"


def test_paths_that_resolve_inside_outdir_are_accepted(site):
    out = site / "out"
    (out / "real").mkdir(parents=True)
    (out / "inner").symlink_to(out / "real")  # a symlink that stays inside
    linked_out = site / "linked-out"
    linked_out.symlink_to(out)  # OUTDIR itself given through a symlink
    jobs = jobs_json(site / "in" / "jobs.json", [
        {"a": "a.bvh", "b": "b.bvh", "output": "sub/../one.bvh"},
        {"a": "a.bvh", "b": "b.bvh", "output": str(out / "two.bvh")},
        {"a": "a.bvh", "b": "b.bvh", "output": "inner/three.bvh", "report": "deep/er/three.json"}])
    got = batch.read_jobs(jobs, linked_out)
    assert [Path(j.output).name for j in got] == ["one.bvh", "two.bvh", "three.bvh"]


# ---------------------------------------------------------------- defect 2: no job writes what another reads

def test_batch_refuses_a_job_writing_another_jobs_input(site, capsys):
    # Job 1 writes chainA.bvh into OUTDIR, which is also the jobs file's folder; job 2 reads it as A.
    out = site / "in"
    jobs = jobs_json(out / "jobs.json", [{"a": "a.bvh", "b": "b.bvh", "output": "chainA.bvh"},
                                         {"a": "chainA.bvh", "b": "b.bvh", "output": "chainB.bvh"}])
    before = tree(site)
    code, err = run_batch(capsys, jobs, out)
    assert_refused(code, err, "job 1", "chainA.bvh", "job 2")
    assert tree(site) == before


@pytest.mark.parametrize("second", [
    pytest.param({"a": "a.bvh", "b": "a.bvh", "output": "b.bvh"}, id="job 2 writes job 1's B"),
    pytest.param({"a": "link.bvh", "b": "b.bvh", "output": "y.bvh"}, id="job 2 reads job 1's output by a symlink"),
    pytest.param({"a": "b.bvh", "b": "b.bvh", "output": "hard.bvh"}, id="job 2 writes a hard link to job 1's A"),
    pytest.param({"a": "a.bvh", "b": "b.bvh", "output": "map.json"}, id="job 2 writes job 1's joint map"),
    pytest.param({"a": "a.bvh", "b": "b.bvh", "output": "db/new.bvh"}, id="job 2 writes into job 1's database"),
])
def test_batch_checks_every_output_against_every_jobs_inputs(site, capsys, second):
    folder = site / "in"
    (folder / "map.json").write_text("{}")
    (folder / "db").mkdir()
    (folder / "db" / "index.json").write_text("{}")
    os.link(folder / "a.bvh", folder / "hard.bvh")
    (folder / "link.bvh").symlink_to(folder / "first.bvh")  # job 1's output, not written yet
    first = {"a": "a.bvh", "b": "b.bvh", "output": "first.bvh", "joint_map": "map.json", "db": "db",
             "no_db": False}
    jobs = jobs_json(folder / "jobs.json", [first, second])
    before = tree(site)
    code, err = run_batch(capsys, jobs, folder)
    assert_refused(code, err, "job")
    assert tree(site) == before


def test_a_refusal_names_both_jobs(site):
    folder = site / "in"
    jobs = jobs_json(folder / "jobs.json", [{"a": "a.bvh", "b": "b.bvh", "output": "o1.bvh"},
                                            {"a": "a.bvh", "b": "b.bvh", "output": "o2.bvh"},
                                            {"a": "a.bvh", "b": "o1.bvh", "output": "o3.bvh"}])
    with pytest.raises(UsageError, match=r"job 1: .*o1\.bvh.* read by .*job 3"):
        batch.read_jobs(jobs, folder)


def test_the_jobs_file_and_outdir_may_share_a_folder_without_conflict(site):
    folder = site / "in"
    jobs = jobs_json(folder / "jobs.json", [{"a": "a.bvh", "b": "b.bvh", "output": "o1.bvh"},
                                            {"a": "b.bvh", "b": "a.bvh", "output": "o2.bvh"}])
    assert len(batch.read_jobs(jobs, folder)) == 2
