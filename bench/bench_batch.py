"""Throughput of ``stepcli batch`` against the same jobs run one by one with
``stepcli transition`` (the baseline), in the same session.

Jobs: the three CMU pairs of examples/ repeated to JOBS transitions (each
output its own file). Wall-clock seconds of whole commands, start-up
included, since that is what a pipeline pays; batch with 1 and 2 workers.
Then LAFAN1_JOBS jobs on the shared LAFAN1 captures (when present): the
stances around every from-rest step of every clip, A = B = the clip, with the
bundled database and without, at the example's duration and at 0.8 s; batch
-j 2 against -j 1, with transitions per second. Then the same jobs (without
LAFAN1: CLUSTER_JOBS CMU ones) on a Dask cluster this module starts (a
scheduler and 2 one-thread workers on 127.0.0.1, tools/dask_cluster.py)
against the local ``-j 2``: twice, the first run paying the workers' imports;
the per-job overhead is the extra worker time per job, (Dask seconds - local
seconds) x 2 / jobs. Outputs go to a temporary folder (LAFAN1-derived files
never stay). Run with ``python -m bench batch``.
"""

import importlib.util
import json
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
CLUSTER_JOBS = 120  # CMU jobs for the Dask comparison when there are no LAFAN1 clips


def _jobs(folder: Path, count: int = JOBS, name: str = "jobs.csv") -> list:
    jobs = [(CLIPS / f"{a}.bvh", CLIPS / f"{b}.bvh", f"{i:03d}-{a}--{b}.bvh")
            for i in range(count // len(PAIRS)) for a, b in PAIRS]
    (folder / name).write_text("a,b,output\n" + "".join(f"{a},{b},{o}\n" for a, b, o in jobs))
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


def _batch(jobs_csv: Path, out: Path, *options) -> dict:
    """One ``stepcli batch`` of ``jobs_csv`` into ``out``: its wall seconds, its jobs' own mean
    seconds and its ok / failed counts (from its manifest). Failed jobs (steps too long for one
    step) count as done."""
    start = time.perf_counter()
    done = subprocess.run([str(STEPCLI), "batch", str(jobs_csv), "-o", str(out), "--quiet", *options],
                          capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if done.returncode not in (0, 1):
        raise RuntimeError(f"stepcli batch failed: {done.stderr}")
    entries = [json.loads(line) for line in (out / "manifest.jsonl").read_text().splitlines()]
    ok = sum(e["status"] == "ok" for e in entries)
    return {"seconds": seconds, "job_seconds": sum(e["seconds"] for e in entries) / len(entries),
            "counts": f"{ok} ok, {len(entries) - ok} failed"}


def _cluster_rows(folder: Path, jobs_csv: Path, count: int, what: str, local: dict) -> list:
    """The jobs on a Dask cluster of 2 workers on 127.0.0.1, twice, against ``local`` (their ``-j 2``)."""
    name = f"batch {count} {what} jobs on Dask, 2 workers"
    if importlib.util.find_spec("distributed") is None:
        return [{"name": name, "skipped": "the cluster extra is not installed (make cluster)"}]
    from tools.dask_cluster import LoopbackCluster

    rows = []
    (folder / "cluster").mkdir()
    with LoopbackCluster(folder / "cluster", workers=2) as cluster:
        for run in ("first", "second"):
            done = _batch(jobs_csv, folder / f"{what}-dask-{run}", "--scheduler", cluster.address)
            overhead_ms = (done["seconds"] - local["seconds"]) * 2 / count * 1000
            rows.append({"name": f"{name}, {run} run", "seconds": done["seconds"],
                         "baseline": f"batch {count} {what} jobs -j 2",
                         "note": f"{count / done['seconds']:.1f} jobs/s; {overhead_ms:+.1f} ms of worker time per job; "
                                 f"jobs {done['job_seconds'] * 1000:.0f} ms each (-j 2: "
                                 f"{local['job_seconds'] * 1000:.0f} ms); {done['counts']}"})
    return rows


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
            count, what, jobs_csv = _lafan1_jobs(folder), "LAFAN1", folder / "lafan1.csv"
            for workers in (1, 2):
                local = _batch(jobs_csv, folder / f"lafan1-j{workers}", "-j", str(workers))
                rows.append({"name": f"batch {count} LAFAN1 jobs -j {workers}", "seconds": local["seconds"],
                             "baseline": f"batch {count} LAFAN1 jobs -j 1",
                             "note": f"{count / local['seconds']:.1f} jobs/s ({local['counts']})"})
        else:
            rows.append({"name": "batch LAFAN1 transitions", "skipped": f"no LAFAN1 clips under {LAFAN1}"})
            what, jobs_csv = "CMU", folder / "cluster-jobs.csv"
            count = len(_jobs(folder, CLUSTER_JOBS, jobs_csv.name))
            local = _batch(jobs_csv, folder / "cmu-j2", "-j", "2")
            rows.append({"name": f"batch {count} CMU jobs -j 2", "seconds": local["seconds"],
                         "note": f"{count / local['seconds']:.1f} jobs/s ({local['counts']})"})
        rows += _cluster_rows(folder, jobs_csv, count, what, local)  # local: the last, -j 2
    return rows
