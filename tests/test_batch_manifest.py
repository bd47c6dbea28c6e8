"""A batch's manifest (OUTDIR/manifest.jsonl) and --resume, on the local engine.

Inputs are the shipped CMU clips in examples/clips (copied where a test
changes one), so nothing here skips.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from stepcli.cli import main

from .conftest import ROOT, timeless
from .test_output_faults import wait_for

CLIPS = ROOT / "examples" / "clips"
STEPCLI = Path(sys.executable).with_name("stepcli")
FIELDS = ["job", "label", "inputs", "options", "hash", "outputs", "status", "error", "seconds"]
PAIRS = [("131_01_end", "131_02_start"), ("131_02_end", "131_03_start"), ("131_03_end", "131_01_start")]


def write_json_jobs(path: Path, rows: list) -> Path:
    path.write_text(json.dumps(rows))
    return path


def entries(outdir: Path) -> list:
    return [json.loads(line) for line in (outdir / "manifest.jsonl").read_text().splitlines()]


def statuses(outdir: Path) -> list:
    return [(Path(e["outputs"][0]).name, e["status"]) for e in entries(outdir)]


def batch(capsys, jobs_file, outdir, *extra) -> tuple:
    code = main(["batch", str(jobs_file), "-o", str(outdir), "-j", "2", *extra])
    return code, capsys.readouterr().err


@pytest.fixture
def clips(tmp_path) -> Path:
    """Copies of the shipped clips, for tests that change one."""
    folder = tmp_path / "clips"
    shutil.copytree(CLIPS, folder)
    return folder


def pair_rows(clips: Path, repeat: int = 1) -> list:
    return [{"a": str(clips / f"{a}.bvh"), "b": str(clips / f"{b}.bvh"), "output": f"{a}--{b}.{i}.bvh",
             "report": f"{a}--{b}.{i}.json"} for i in range(repeat) for a, b in PAIRS]


def test_a_line_per_job_in_the_jobs_order_the_same_but_for_times(tmp_path, clips, capsys):
    rows = pair_rows(clips) + [{"a": "missing.bvh", "b": str(clips / "131_01_start.bvh"), "output": "x.bvh",
                                "duration": 0.6}]
    jobs_file = write_json_jobs(tmp_path / "jobs.json", rows)
    assert batch(capsys, jobs_file, tmp_path / "out")[0] == 1
    first = entries(tmp_path / "out")
    assert [e["job"] for e in first] == [1, 2, 3, 4]
    assert all(list(e) == FIELDS for e in first)
    assert [e["status"] for e in first] == ["ok", "ok", "ok", "failed"]
    assert all(isinstance(e["seconds"], float) and e["seconds"] >= 0 for e in first)
    ok, failed = first[0], first[3]
    assert ok["inputs"] == {"a": rows[0]["a"], "b": rows[0]["b"], "joint_map": None, "db": None}
    assert ok["outputs"] == [str(tmp_path / "out" / rows[0]["output"]), str(tmp_path / "out" / rows[0]["report"])]
    assert ok["error"] is None and len(ok["hash"]) == 64 and len({e["hash"] for e in first[:3]}) == 3
    assert ok["options"]["model"] == "fitted" and failed["options"]["duration"] == 0.6
    assert failed["hash"] is None  # its input cannot be read
    assert failed["error"] == f"{tmp_path / 'missing.bvh'}: cannot read file: No such file or directory"
    assert batch(capsys, jobs_file, tmp_path / "out", "-j", "1")[0] == 1
    assert timeless(tmp_path / "out" / "manifest.jsonl") == [{k: v for k, v in e.items() if k != "seconds"}
                                                            for e in first]


def test_resume_skips_the_finished_jobs_whose_inputs_options_and_outputs_are_unchanged(tmp_path, clips, capsys):
    for a, b in PAIRS:  # a clip of its own for each job, to change one job's input alone
        shutil.copyfile(clips / f"{a}.bvh", clips / f"own-{a}.bvh")
    rows = [dict(row, a=row["a"].replace(f"{a}.bvh", f"own-{a}.bvh")) for row, (a, _) in zip(pair_rows(clips), PAIRS)]
    rows += [dict(pair_rows(clips)[0], output="later.bvh", report="later.json", b=str(clips / "arrives.bvh")),
             dict(pair_rows(clips)[1], output="options.bvh", report="options.json")]
    jobs_file = write_json_jobs(tmp_path / "jobs.json", rows)
    out = tmp_path / "out"
    assert batch(capsys, jobs_file, out)[0] == 1  # "later" fails: its clip B is not there yet
    kept = out / rows[0]["output"]
    before = kept.stat().st_mtime_ns

    with open(rows[1]["a"], "a") as f:  # job 2's clip changes (its bytes only: it still reads the same)
        f.write("\n")
    (out / rows[2]["report"]).unlink()  # job 3 lost an output
    shutil.copyfile(clips / "131_02_start.bvh", clips / "arrives.bvh")  # job 4 can run now
    rows[4]["duration"] = 0.7  # job 5's options change
    write_json_jobs(jobs_file, rows)
    code, err = batch(capsys, jobs_file, out, "--resume")
    assert code == 0, err
    assert "4 ok, 0 failed, 1 skipped of 5 jobs" in err
    assert [s for _, s in statuses(out)] == ["skipped", "ok", "ok", "ok", "ok"]
    assert kept.stat().st_mtime_ns == before  # a skipped job's files are not written again

    code, err = batch(capsys, jobs_file, out, "--resume")  # skipped lines keep what the next resume needs
    assert code == 0 and "0 ok, 0 failed, 5 skipped of 5 jobs" in err, err
    assert [s for _, s in statuses(out)] == ["skipped"] * 5
    code, err = batch(capsys, jobs_file, out)  # no --resume: everything runs
    assert code == 0 and "5 ok, 0 failed of 5 jobs" in err, err


def test_resume_without_a_manifest_runs_every_job(tmp_path, clips, capsys):
    jobs_file = write_json_jobs(tmp_path / "jobs.json", pair_rows(clips))
    assert batch(capsys, jobs_file, tmp_path / "out", "--resume")[0] == 0
    assert [s for _, s in statuses(tmp_path / "out")] == ["ok"] * 3


def test_a_torn_last_line_and_foreign_lines_are_ignored(tmp_path, clips, capsys):
    jobs_file = write_json_jobs(tmp_path / "jobs.json", pair_rows(clips))
    out = tmp_path / "out"
    assert batch(capsys, jobs_file, out)[0] == 0
    manifest = out / "manifest.jsonl"
    text = manifest.read_text()
    torn = text[: len(text) - len(text.splitlines()[-1]) // 2 - 1]  # the last line cut in its middle
    manifest.write_text("not json\n" + '{"hash": 7, "status": "ok"}\n' + "[1, 2]\n" + torn)
    code, err = batch(capsys, jobs_file, out, "--resume")
    assert code == 0, err
    assert [s for _, s in statuses(out)] == ["skipped", "skipped", "ok"]


@pytest.mark.skipif(not STEPCLI.exists(), reason="needs the installed stepcli script")
def test_a_batch_killed_outright_leaves_a_manifest_that_resume_reads(tmp_path, clips):
    jobs_file = write_json_jobs(tmp_path / "jobs.json", pair_rows(clips, repeat=20))
    out = tmp_path / "out"
    manifest = out / "manifest.jsonl"
    proc = subprocess.Popen([str(STEPCLI), "batch", str(jobs_file), "-o", str(out), "-j", "2"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        wait_for(lambda: manifest.exists() and manifest.read_text().count("\n") >= 2, "two manifest lines", proc)
        proc.kill()  # no clean-up at all: the manifest is as appended so far (its workers stop with it)
        proc.wait(60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    lines = manifest.read_text().splitlines()
    finished = {Path(json.loads(line)["outputs"][0]).name for line in lines}
    assert 2 <= len(finished) < 60
    done = subprocess.run([str(STEPCLI), "batch", str(jobs_file), "-o", str(out), "--resume"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert {name for name, s in statuses(out) if s == "skipped"} == finished
    assert len(statuses(out)) == 60 and not [p for p in out.iterdir() if p.name.endswith(".tmp")]


@pytest.mark.parametrize("row, words", [
    ({"output": "manifest.jsonl"}, "output OUT/manifest.jsonl is the batch's manifest"),
    ({"output": "x.bvh", "report": "sub/../manifest.jsonl"}, "is the batch's manifest"),
    ({"a": "OUT/manifest.jsonl", "output": "x.bvh"}, "OUT/manifest.jsonl is the batch's manifest, which the batch rewrites"),
])
def test_the_manifest_is_neither_a_job_output_nor_an_input(tmp_path, capsys, row, words):
    out = tmp_path / "out"
    out.mkdir()
    (out / "manifest.jsonl").write_text("")
    job = {"a": str(CLIPS / "131_01_end.bvh"), "b": str(CLIPS / "131_02_start.bvh"), **row}
    job = {k: v.replace("OUT", str(out)) for k, v in job.items()}
    jobs_file = write_json_jobs(tmp_path / "jobs.json", [job])
    code, err = batch(capsys, jobs_file, out)
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert words.replace("OUT", str(out)) in err and err.startswith(f"stepcli: error: {jobs_file} job 1: "), err
    assert (out / "manifest.jsonl").read_text() == ""
