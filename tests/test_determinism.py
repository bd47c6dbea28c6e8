"""Determinism: the same inputs give byte-identical BVH and JSON, run after run
(separate processes with different hash seeds) and in ``batch -j 1`` and ``-j 2``.

Jobs cover the shipped CMU clips (never skipped) and, when ../shared/mocap is
there, LAFAN1, Bandai and ReActIdle standing frames, with and without the
bundled database, both methods and models, --concat and a multi-step target.
"""

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

from .conftest import MOCAP, ROOT, timeless

CLIPS = ROOT / "examples" / "clips"
STEPCLI = Path(sys.executable).with_name("stepcli")
needs_script = pytest.mark.skipif(not STEPCLI.exists(), reason="needs the installed stepcli script")

JOBS = [
    {"a": CLIPS / "131_01_end.bvh", "b": CLIPS / "131_02_start.bvh"},
    {"a": CLIPS / "131_02_end.bvh", "b": CLIPS / "131_03_start.bvh", "method": "blend", "concat": "true"},
    {"a": MOCAP / "lafan1/pushAndFall1_subject4_stand.bvh", "b": MOCAP / "lafan1/pushAndFall1_subject4_stand.bvh",
     "from_frame": "40", "to_frame": "200"},
    {"a": MOCAP / "bandai/dataset-1_guide_active_001.bvh", "b": MOCAP / "bandai/dataset-1_guide_active_001.bvh",
     "from_frame": "0", "to_frame": "-1", "stepping_foot": "right", "model": "paper"},
    {"a": MOCAP / "reactidle/000_genuine.bvh", "b": MOCAP / "reactidle/000_genuine.bvh",
     "from_frame": "100", "to_frame": "400", "no_db": "true", "concat": "true"},
    # A far target: a multi-step plan.
    {"a": MOCAP / "lafan1/pushAndFall1_subject4_stand.bvh", "b": MOCAP / "lafan1/pushAndFall1_subject4_stand.bvh",
     "from_frame": "40", "to_frame": "200", "foot": "250,0", "no_db": "true"},
]


def usable_jobs() -> list:
    return [dict(job, output=f"job{i}.bvh", report=f"job{i}.json")
            for i, job in enumerate(JOBS) if Path(job["a"]).exists() and Path(job["b"]).exists()]


def write_jobs(path: Path, jobs: list) -> Path:
    header = list(dict.fromkeys(k for job in jobs for k in job))
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows([str(job.get(k, "")) for k in header] for job in jobs)
    return path


def run(argv, seed: str):
    env = dict(os.environ, PYTHONHASHSEED=seed)
    done = subprocess.run([str(STEPCLI), *argv], capture_output=True, timeout=600, env=env)
    assert done.returncode == 0, done.stderr.decode()
    return done


def contents(folder: Path) -> dict:
    """Every file's bytes; the batch manifest's lines without their times, and without
    their outputs' paths (in this folder) and the hash of those."""
    return {p.name: [{k: v for k, v in e.items() if k not in ("outputs", "hash")} for e in timeless(p)]
            if p.name == "manifest.jsonl" else p.read_bytes() for p in sorted(folder.iterdir())}


@needs_script
def test_batch_j1_and_j2_and_reruns_are_byte_identical(tmp_path):
    jobs = usable_jobs()
    jobs_file = write_jobs(tmp_path / "jobs.csv", jobs)
    run(["batch", str(jobs_file), "-o", str(tmp_path / "j1"), "-j", "1", "--quiet"], seed="1")
    run(["batch", str(jobs_file), "-o", str(tmp_path / "j2"), "-j", "2", "--quiet"], seed="2")
    one, two = contents(tmp_path / "j1"), contents(tmp_path / "j2")
    assert len(one) == 2 * len(jobs) + 1  # and the manifest
    assert sorted(one) == sorted(two)
    different = [name for name in one if one[name] != two[name]]
    assert not different, f"-j 1 and -j 2 differ in {different}"


@needs_script
def test_transition_reruns_are_byte_identical(tmp_path):
    job = usable_jobs()[min(3, len(usable_jobs()) - 1)]  # LAFAN1 with the bundled database, else a shipped pair
    outputs = []
    for seed in ("0", "12345"):
        out = tmp_path / f"seed{seed}"
        out.mkdir()
        argv = ["transition", str(job["a"]), str(job["b"]), "-o", str(out / "t.bvh"), "--report", str(out / "t.json")]
        for key in ("from_frame", "to_frame", "foot", "duration", "stepping_foot", "model", "method"):
            if key in job:
                argv.append(f"--{key.replace('_', '-')}={job[key]}")
        argv += ["--concat"] * (job.get("concat") == "true") + ["--no-db"] * (job.get("no_db") == "true")
        run(argv, seed)
        outputs.append(contents(out))
    assert sorted(outputs[0]) == ["t.bvh", "t.json"]
    assert outputs[0] == outputs[1]
