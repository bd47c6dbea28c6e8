"""A batch of 1,000 transitions on real captures: none lost, none partial.

    python bench/reliability_batch.py [--jobs 1000] [-j N] [--out DIR] [--interrupt SECONDS]

Generates jobs from the double-stance frames (stepcli.body.contacts) of every
clip in ../shared/mocap (or $STEPCLI_MOCAP): A and B from one source, frames
among the standing ones, targets around the support foot (0 to 1.6 leg
lengths, so some need several steps or are refused), durations 0.3-2 s, both
feet, both models, step and blend, half without the database; a fixed seed,
so the same jobs every run. Runs ``stepcli batch`` on them and counts: jobs
ok and failed (from the summary line), output files present, files that do
not read back (BVH through the reader, JSON through json), ``.tmp`` files.
With ``--interrupt S`` the batch gets SIGINT after S seconds and the counts
check that what is left is complete. Outputs go to DIR (default a temporary
folder, deleted after): derived from LAFAN1 among others, never commit them.
Prints one JSON line of counts and wall time, or with ``--markdown`` the
paragraph of docs/reliability.md's hash-checked block (python tools/docblocks.py
write batch-1000 batch-interrupted).
"""

import argparse
import csv
import json
import math
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from stepcli import api, io  # noqa: E402
from stepcli.body import contacts, kinematics  # noqa: E402
from tools.docblocks import provenance  # noqa: E402

MOCAP = Path(os.environ.get("STEPCLI_MOCAP", ROOT.parent / "shared" / "mocap"))
STEPCLI = Path(sys.executable).with_name("stepcli")


def standing_frames(path):
    motion = io.load(path)
    body = api.body_of(motion)
    frames = np.flatnonzero(contacts.double_stance(contacts.foot_contacts(motion, body)))
    return motion, body, [int(f) for f in frames]


def make_jobs(count: int, seed: int = 7) -> list:
    rng = random.Random(seed)
    clips = {}
    for source in sorted(p for p in MOCAP.iterdir() if p.is_dir()):
        for path in sorted(source.glob("*.bvh")):
            motion, body, frames = standing_frames(path)
            if frames:
                clips.setdefault(source.name, []).append((path, motion, body, frames))
    sources = sorted(clips)
    jobs = []
    for n in range(count):
        source = sources[n % len(sources)]
        a_path, a, body, a_frames = rng.choice(clips[source])
        b_path, _, _, b_frames = rng.choice(clips[source])
        i, j = rng.choice(a_frames), rng.choice(b_frames)
        side = rng.choice(["left", "right"])
        job = {"a": str(a_path), "b": str(b_path), "output": f"{n:04d}.bvh", "report": f"{n:04d}.json",
               "from_frame": i, "to_frame": j, "stepping_foot": side,
               "duration": f"{rng.uniform(0.3, 2.0):.3f}", "model": rng.choice(["fitted", "paper"]),
               "method": rng.choice(["step", "step", "step", "blend"]), "no_db": rng.choice(["true", "false"])}
        if rng.random() < 0.7:
            _, pos = kinematics.forward(a.skeleton.parents, a.rotations[i], a.translations[i])
            support = body.ground(pos[body.legs["left" if side == "right" else "right"].ankle])
            r, t = rng.uniform(0.0, 1.6) * body.leg_length, rng.uniform(-math.pi, math.pi)
            job["foot"] = f"{support[0] + r * math.cos(t):.4f},{support[1] + r * math.sin(t):.4f}"
        jobs.append(job)
    return jobs


def write_jobs(path: Path, jobs: list) -> None:
    header = list(dict.fromkeys(k for job in jobs for k in job))
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows([job.get(k, "") for k in header] for job in jobs)


def check_outputs(folder: Path) -> dict:
    counts = {"bvh": 0, "json": 0, "unreadable": 0, "tmp": 0}
    for path in sorted(folder.iterdir()):
        if path.name.endswith(".tmp"):
            counts["tmp"] += 1
            continue
        try:
            if path.suffix == ".bvh":
                io.load(path)
                counts["bvh"] += 1
            elif path.suffix == ".json":
                json.loads(path.read_text())
                counts["json"] += 1
        except Exception:  # noqa: BLE001 -- counted: a partial or broken file
            counts["unreadable"] += 1
    return counts


def markdown(result: dict, argv: list, load: float) -> str:
    """The run as a paragraph for docs/reliability.md."""
    files = result["files"]
    failed = result["job_failures"]
    kinds = "; ".join(f"{n} {kind}" for kind, n in result["failure_kinds"].items()) or "none"
    command = " ".join(["python bench/reliability_batch.py", *argv])
    if result["interrupt_after"] is None:
        ok = result["jobs"] - failed
        return (f"Run: `{command}`, {provenance(load)}: **{result['jobs']:,} jobs, {ok:,} ok, {failed:,} failed** "
                f"with a one-line error (by kind: {kinds}); **{files.get('bvh', 0) + files.get('json', 0):,} files** "
                f"({files.get('bvh', 0):,} BVH, {files.get('json', 0):,} JSON), all read back: "
                f"**{result['lost']:,} lost, {files.get('unreadable', 0):,} unreadable, {files.get('tmp', 0):,} "
                f"`.tmp`**; {result['batch_seconds']:g} s for the batch "
                f"({result['batch_seconds'] / result['jobs']:.2f} s per job), {result['generate_seconds']:g} s to "
                f"generate the jobs.")
    return (f"Run: `{command}` (SIGINT to the batch's process group after {result['interrupt_after']:g} s), "
            f"{provenance(load)}: exit {result['exit']}, \"{result['summary']}\"; {failed:,} jobs had failed "
            f"cleanly; {files.get('bvh', 0):,} BVH and {files.get('json', 0):,} JSON files, all complete: "
            f"**{files.get('unreadable', 0):,} unreadable, {files.get('tmp', 0):,} `.tmp`**.")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=1000)
    parser.add_argument("-j", "--workers", type=int, default=os.cpu_count())
    parser.add_argument("--out", help="output folder (default: a temporary one, deleted after)")
    parser.add_argument("--interrupt", type=float, help="send SIGINT after this many seconds")
    parser.add_argument("--markdown", action="store_true", help="print the docs' paragraph, not JSON")
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    load = os.getloadavg()[0]
    if args.interrupt is not None and signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        # Started in the background (nohup, &): SIGINT is ignored and would stay ignored in the
        # batch, so the interrupt would never land. Handled here, it is the default there.
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if not MOCAP.exists():
        print(f"shared captures not found at {MOCAP}", file=sys.stderr)
        return 2
    work = Path(tempfile.mkdtemp(prefix="stepcli-reliability-"))
    out = Path(args.out) if args.out else work / "out"
    try:
        start = time.monotonic()
        jobs = make_jobs(args.jobs)
        jobs_file = work / "jobs.csv"
        write_jobs(jobs_file, jobs)
        generated = time.monotonic() - start
        start = time.monotonic()
        proc = subprocess.Popen([str(STEPCLI), "batch", str(jobs_file), "-o", str(out), "-j", str(args.workers),
                                 "--quiet"], stderr=subprocess.PIPE, text=True, start_new_session=True)
        if args.interrupt is not None:
            try:
                proc.wait(timeout=args.interrupt)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate()
        seconds = time.monotonic() - start
        lines = err.strip().splitlines()
        summary = next((line for line in reversed(lines) if line.startswith("batch: ")), lines[-1] if lines else "")
        failures = [line for line in lines if line.startswith("stepcli: job failed")]
        kinds = {}
        for line in failures:
            reason = line.split("): ", 1)[-1]
            key = "internal error" if "internal error" in reason else reason.split(":")[-1].split(" (")[0].strip()[:70]
            kinds[key] = kinds.get(key, 0) + 1
        counts = check_outputs(out) if out.exists() else {}
        result = {"jobs": len(jobs), "workers": args.workers, "exit": proc.returncode, "summary": summary,
                  "job_failures": len(failures), "failure_kinds": dict(sorted(kinds.items(), key=lambda kv: -kv[1])),
                  "files": counts, "batch_seconds": round(seconds, 1), "generate_seconds": round(generated, 1),
                  "interrupt_after": args.interrupt}
        if args.interrupt is None:
            ok = len(jobs) - len(failures)
            result["lost"] = 2 * ok - counts.get("bvh", 0) - counts.get("json", 0)
        print(markdown(result, [a for a in argv if a != "--markdown"], load) if args.markdown else json.dumps(result))
        bad = counts.get("unreadable", 0) or counts.get("tmp", 0) or result.get("lost", 0)
        return 1 if bad else 0
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
