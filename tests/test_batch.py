"""stepcli batch: jobs files, byte identity with one-by-one runs, failures, caching, clean stops.

Inputs are the shipped CMU clips in examples/clips, so nothing here skips.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from stepcli import batch, io
from stepcli.cli import main
from stepcli.errors import UsageError

from .conftest import ROOT

CLIPS = ROOT / "examples" / "clips"
STEPCLI = Path(sys.executable).with_name("stepcli")
PAIRS = [("131_01_end", "131_02_start"), ("131_02_end", "131_03_start"), ("131_03_end", "131_01_start")]
# Options on the command line and the same as jobs-file columns.
VARIED = (["--duration", "0.7", "--stepping-foot", "right", "--from-frame", "40", "--to-frame", "5",
           "--foot=0,30", "--model", "paper", "--max-steps", "3"],
          {"duration": "0.7", "stepping_foot": "right", "from_frame": "40", "to_frame": "5",
           "foot": "0,30", "model": "paper", "max_steps": "3"})


def clip(name) -> str:
    return str(CLIPS / f"{name}.bvh")


def write_csv(path, rows) -> Path:
    """A CSV jobs file with the union of the rows' keys as header."""
    header = list(dict.fromkeys(k for row in rows for k in row))
    lines = [",".join(header)] + [",".join(f'"{row.get(k, "")}"' for k in header) for row in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def pair_jobs(repeat=1) -> list:
    return [{"a": clip(a), "b": clip(b), "output": f"{a}--{b}.{i}.bvh", "report": f"{a}--{b}.{i}.json"}
            for i in range(repeat) for a, b in PAIRS]


def test_batch_is_byte_identical_to_one_by_one_transitions(tmp_path):
    jobs = pair_jobs() + [{"a": clip("131_03_end"), "b": clip("131_02_start"), "output": "sub/varied.bvh",
                           "report": "sub/varied.json", **VARIED[1]}]
    jobs_file = write_csv(tmp_path / "jobs.csv", jobs)
    single = tmp_path / "single"
    (single / "sub").mkdir(parents=True)
    for job in jobs:
        extra = VARIED[0] if "model" in job else []
        assert main(["transition", job["a"], job["b"], "-o", str(single / job["output"]),
                     "--report", str(single / job["report"]), *extra]) == 0
    assert main(["batch", str(jobs_file), "-o", str(tmp_path / "batch"), "-j", "2", "--quiet"]) == 0
    for job in jobs:
        for key in ("output", "report"):
            ours, theirs = tmp_path / "batch" / job[key], single / job[key]
            assert ours.read_bytes() == theirs.read_bytes(), f"{job[key]} differs from stepcli transition's"
    varied = json.loads((tmp_path / "batch" / "sub" / "varied.json").read_text())
    assert varied["chosen"]["stepping_foot"] == "right" and varied["inputs"]["model"] == "paper"


def test_json_and_csv_jobs_files_give_the_same_jobs(tmp_path):
    rows = pair_jobs()[:1] + [{"a": "x.bvh", "b": "y.bvh", "output": "z.bvh", **VARIED[1]}]
    from_csv = batch.read_jobs(write_csv(tmp_path / "jobs.csv", rows), tmp_path / "o")
    typed = dict(rows[1], duration=0.7, from_frame=40, to_frame=5, foot=[0, 30], max_steps=3)
    (tmp_path / "jobs.json").write_text(json.dumps([rows[0], typed]))
    from_json = batch.read_jobs(tmp_path / "jobs.json", tmp_path / "o")
    strip = lambda jobs: [(j.a, j.b, j.output, j.report, j.options) for j in jobs]
    assert strip(from_csv) == strip(from_json)
    assert from_csv[1].a == str(tmp_path / "x.bvh") and from_csv[1].output == str(tmp_path / "o" / "z.bvh")
    assert dict(from_csv[1].options)["target"] == (0.0, 30.0)


@pytest.mark.parametrize("text, message", [
    ("a,b\nx.bvh,y.bvh\n", r"line 1: missing column\(s\) output"),
    ("a,b,output,speed\nx.bvh,y.bvh,o.bvh,3\n", r"line 1: unknown column\(s\) 'speed'"),
    ("a,b,output,duration\nx.bvh,y.bvh,o.bvh,0.8\nx.bvh,y.bvh,p.bvh,fast\n", r"line 3: duration must be a number"),
    ("a,b,output,foot\nx.bvh,y.bvh,o.bvh,1;2\n", r"line 2: foot must be two numbers"),
    ("a,b,output,stepping_foot\nx.bvh,y.bvh,o.bvh,middle\n", r"line 2: stepping_foot must be one of"),
    ("a,b,output,to_frame\nx.bvh,y.bvh,o.bvh,1.5\n", r"line 2: to_frame must be a whole number"),
    ("a,b,output,max_steps\nx.bvh,y.bvh,o.bvh,0\n", r"line 2: max_steps must be at least 1"),
    ("a,b,output\nx.bvh,y.bvh,o.bvh\nx.bvh,y.bvh,\n", r"line 3: missing output"),
    ("a,b,output\nx.bvh,y.bvh,o.bvh\nz.bvh,y.bvh,o.bvh\n", r"line 3: .*o\.bvh is also written by .* line 2"),
    ("a,b,output,report\nx.bvh,y.bvh,o.bvh,o.bvh\n", r"line 2: .*o\.bvh is also written by .* line 2"),
    ("a,b,output\nx.bvh,y.bvh,-\n", r"line 2: output '-'"),
    ('[{"a": "x.bvh", "b": "y.bvh"}]', r"job 1: missing output"),
    ('[{"a": "x.bvh", "b": "y.bvh", "output": "o.bvh", "duration": true}]', r"job 1: duration must be a number"),
    ('{"a": "x.bvh"}', r"a JSON jobs file is a list"),
    ("a,b,output\n", r"no jobs"),
])
def test_unusable_jobs_files_are_usage_errors_naming_the_row(tmp_path, text, message):
    jobs_file = tmp_path / "jobs.txt"
    jobs_file.write_text(text)
    with pytest.raises(UsageError, match=message):
        batch.read_jobs(jobs_file, tmp_path)


def test_a_job_may_not_overwrite_its_input(tmp_path):
    jobs_file = write_csv(tmp_path / "jobs.csv", [{"a": "in.bvh", "b": "y.bvh", "output": "in.bvh"}])
    with pytest.raises(UsageError, match=r"line 2: .*would overwrite the input"):
        batch.read_jobs(jobs_file, tmp_path)


def test_unusable_jobs_file_exits_2_and_writes_nothing(tmp_path, capsys):
    jobs_file = write_csv(tmp_path / "jobs.csv", pair_jobs() + [{"a": "x", "b": "y", "output": "o.bvh",
                                                                  "duration": "soon"}])
    assert main(["batch", str(jobs_file), "-o", str(tmp_path / "out")]) == 2
    assert "line 5: duration must be a number" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_failed_jobs_are_reported_and_the_others_finish(tmp_path, capsys):
    jobs = pair_jobs()[:1] + [{"a": clip("missing"), "b": clip("131_02_start"), "output": "bad.bvh",
                               "report": "bad.json"}] + pair_jobs()[1:2]
    jobs_file = write_csv(tmp_path / "jobs.csv", jobs)
    assert main(["batch", str(jobs_file), "-o", str(tmp_path / "out"), "-j", "2"]) == 1
    err = capsys.readouterr().err
    failures = [line for line in err.splitlines() if "job failed" in line]
    assert len(failures) == 1 and "line 3" in failures[0] and "missing.bvh" in failures[0]
    assert "2 ok, 1 failed of 3 jobs" in err
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(
        [jobs[0]["output"], jobs[0]["report"], jobs[2]["output"], jobs[2]["report"], "manifest.jsonl"])


def test_summary_names_the_worst_job():
    jobs = [batch.Job(n, f"jobs.csv line {n + 1}", "a", "b", f"o{n}.bvh", None, None, None, None, ())
            for n in (1, 2, 3)]
    outcomes = {1: batch.Outcome(1, final_foot_error_m=0.001, max_com_error_m=0.004),
                2: batch.Outcome(2, final_foot_error_m=0.003, max_com_error_m=0.002),
                3: batch.Outcome(3, error="bad")}
    line = batch.format_summary(batch.Result(jobs, outcomes, 1.0))
    assert "2 ok, 1 failed of 3 jobs" in line
    assert "worst final foot error 3 mm (jobs.csv line 3, o2.bvh)" in line
    assert "worst COM error 4 mm (jobs.csv line 2, o1.bvh)" in line


def test_each_clip_is_read_once_per_worker(tmp_path, monkeypatch):
    reads = []
    real_load = io.load
    monkeypatch.setattr(io, "load", lambda path: reads.append(path) or real_load(path))
    rows = pair_jobs()[:2] + [dict(pair_jobs()[0], output="again.bvh", report="again.json")]
    jobs = batch.read_jobs(write_csv(tmp_path / "jobs.csv", rows), tmp_path)
    batch.clear_cache()
    try:
        outcomes = [batch.run_job(job) for job in jobs]
    finally:
        batch.clear_cache()
    assert all(o.error is None for o in outcomes)
    clip_reads = [p for p in reads if Path(p).parent == CLIPS]  # not the step database's examples
    assert len(clip_reads) == len(set(clip_reads)) == 4
    assert Path(jobs[0].output).read_bytes() == Path(jobs[2].output).read_bytes()


def _processes_mentioning(text) -> list:
    """PIDs whose command line contains ``text`` (the batch's workers share its command line)."""
    found = []
    for entry in os.listdir("/proc"):
        try:
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                if text.encode() in f.read():
                    found.append(int(entry))
        except (OSError, ValueError):
            continue
    return found


@pytest.mark.skipif(not Path("/proc").is_dir() or not STEPCLI.exists(), reason="needs /proc and the stepcli script")
@pytest.mark.parametrize("how", ["ctrl-c to the process group", "sigterm to the batch"])
def test_interrupt_stops_workers_and_leaves_only_complete_files(tmp_path, how):
    jobs = pair_jobs(repeat=10)
    jobs_file = write_csv(tmp_path / "jobs.csv", jobs)
    out = tmp_path / "out"
    proc = subprocess.Popen([str(STEPCLI), "batch", str(jobs_file), "-o", str(out), "-j", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not (out.exists() and any(p.suffix == ".bvh" for p in out.iterdir())):
            assert proc.poll() is None, f"batch ended before it was interrupted: {proc.stderr.read().decode()}"
            assert time.monotonic() < deadline, "no output after 120 s"
            time.sleep(0.02)
        if how.startswith("ctrl-c"):
            os.killpg(proc.pid, signal.SIGINT)
        else:
            proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err.decode()
    assert "interrupted" in err.decode()
    assert _processes_mentioning(str(jobs_file)) == []
    left = sorted(p.name for p in out.iterdir())
    assert not [name for name in left if name.endswith(".tmp")]
    written = [p for p in out.iterdir() if p.suffix == ".bvh"]
    assert 0 < len(written) < len(jobs)
    for path in written:
        assert io.load(path).num_frames > 0  # the reader refuses a cut-off file (frame count, last line)
