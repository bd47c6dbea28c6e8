"""Throughput of ``stepcli batch`` against the same jobs run one by one with
``stepcli transition`` (the baseline), in the same session.

Jobs: the three CMU pairs of examples/ repeated to JOBS transitions (each
output its own file). Wall-clock seconds of whole commands, start-up
included, since that is what a pipeline pays; batch with 1 and 2 workers.
Run with ``python -m bench batch``.
"""

import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CLIPS = ROOT / "examples" / "clips"
STEPCLI = Path(sys.executable).with_name("stepcli")
PAIRS = (("131_01_end", "131_02_start"), ("131_02_end", "131_03_start"), ("131_03_end", "131_01_start"))
JOBS = 12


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
    return rows
