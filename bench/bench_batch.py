"""Throughput of ``stepcli batch`` against the same jobs run one by one with
``stepcli transition`` (the baseline), in the same session.

Jobs: the three CMU pairs of examples/ repeated to JOBS transitions (each
output its own file). Wall-clock seconds of whole commands, start-up
included, since that is what a pipeline pays; batch with 1 and 2 workers.
Then LAFAN1_JOBS jobs on the shared LAFAN1 captures (when present): the
stances around every from-rest step of every clip, A = B = the clip, with the
bundled database and without, at the example's duration and at 0.8 s; batch
-j 2 against -j 1, with transitions per second. Outputs go to a temporary
folder (LAFAN1-derived files never stay). Run with ``python -m bench batch``.
"""

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from stepcli import api, io
from stepcli.body import contacts

ROOT = Path(__file__).resolve().parent.parent
CLIPS = ROOT / "examples" / "clips"
STEPCLI = Path(sys.executable).with_name("stepcli")
PAIRS = (("131_01_end", "131_02_start"), ("131_02_end", "131_03_start"), ("131_03_end", "131_01_start"))
JOBS = 12
LAFAN1 = Path(os.environ.get("STEPCLI_MOCAP", ROOT.parent / "shared" / "mocap")) / "lafan1"
LAFAN1_JOBS = 200


def _jobs(folder: Path) -> list:
    jobs = [(CLIPS / f"{a}.bvh", CLIPS / f"{b}.bvh", f"{i:02d}-{a}--{b}.bvh")
            for i in range(JOBS // len(PAIRS)) for a, b in PAIRS]
    (folder / "jobs.csv").write_text("a,b,output\n" + "".join(f"{a},{b},{o}\n" for a, b, o in jobs))
    return jobs


def _timed(commands) -> float:
    start = time.perf_counter()
    for command in commands:
        subprocess.run([str(STEPCLI), *command], check=True, capture_output=True)
    return time.perf_counter() - start


def _lafan1_jobs(folder: Path) -> int:
    """Write LAFAN1_JOBS LAFAN1 jobs to folder/lafan1.csv; how many there are."""
    steps = []
    for path in sorted(LAFAN1.glob("*.bvh")):
        clip = io.load(path)
        for step in contacts.find_steps(clip, api.body_of(clip)):
            if step.from_rest:
                steps.append((path, step.stance_before[1] - 1, step.stance_after[0]))
    variants = [(no_db, duration) for no_db in ("false", "true") for duration in ("", "0.8")]
    rows = [(path, i, j, no_db, duration) for no_db, duration in variants for path, i, j in steps][:LAFAN1_JOBS]
    (folder / "lafan1.csv").write_text("a,b,from_frame,to_frame,no_db,duration,output\n" + "".join(
        f"{p},{p},{i},{j},{no_db},{duration},{n:03d}-{p.stem}-{i}.bvh\n"
        for n, (p, i, j, no_db, duration) in enumerate(rows)))
    return len(rows)


def run() -> list:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        jobs = _jobs(folder)
        (folder / "single").mkdir()
        one_by_one = _timed([["transition", str(a), str(b), "-o", str(folder / "single" / o)] for a, b, o in jobs])
        baseline = f"{len(jobs)} x stepcli transition, one by one"
        rows = [{"name": baseline, "seconds": one_by_one}]
        for workers in (1, 2):
            seconds = _timed([["batch", str(folder / "jobs.csv"), "-o", str(folder / f"j{workers}"),
                               "-j", str(workers), "--quiet"]])
            rows.append({"name": f"batch {len(jobs)} CMU transitions -j {workers}", "seconds": seconds,
                         "baseline": baseline})
        if LAFAN1.exists():
            count = _lafan1_jobs(folder)
            baseline = f"batch {count} LAFAN1 jobs -j 1"
            for workers in (1, 2):
                start = time.perf_counter()
                # Exit 1 is a batch with failed jobs (steps too long for one step): they count as done.
                done = subprocess.run([str(STEPCLI), "batch", str(folder / "lafan1.csv"), "-o",
                                       str(folder / f"lafan1-j{workers}"), "-j", str(workers), "--quiet"],
                                      capture_output=True, text=True)
                seconds = time.perf_counter() - start
                if done.returncode not in (0, 1):
                    raise RuntimeError(f"stepcli batch failed: {done.stderr}")
                summary = done.stderr.strip().splitlines()[-1]
                rows.append({"name": f"batch {count} LAFAN1 jobs -j {workers}", "seconds": seconds,
                             "baseline": baseline,
                             "note": f"{count / seconds:.1f} jobs/s ({summary.split(';')[0].removeprefix('batch: ')})"})
        else:
            rows.append({"name": "batch LAFAN1 transitions", "skipped": f"no LAFAN1 clips under {LAFAN1}"})
    return rows
