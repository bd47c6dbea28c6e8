"""A one-shot ``stepcli transition`` as a whole process (start-up, imports, reading, the bundled
database, synthesis, writing the clip and report) against ``python -c "import numpy, click"``,
the floor any Python command line over numpy and click pays, measured in the same run.

The two commands run in turn (A B A B ...), RUNS times each, so drift in the machine's speed hits
both alike; rows give the median and the minimum wall time and the median CPU time (user +
system) of each. Cases: a 0.8 s step between the standing frames of a short LAFAN1 clip (212
frames), and the same on a long one (3,066 frames, 2 MB: reading dominates). Outputs go to a
temporary folder (LAFAN1-derived files never stay). Run with ``python -m bench oneshot``.
"""

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LAFAN1 = Path(os.environ.get("STEPCLI_MOCAP", ROOT.parent / "shared" / "mocap")) / "lafan1"
STEPCLI = Path(sys.executable).with_name("stepcli")
FLOOR = [sys.executable, "-c", "import numpy, click"]
RUNS = 9
# (name, clip, from frame, to frame): the stances around a from-rest step of each clip.
CASES = (("short LAFAN1 clip", "pushAndFall1_subject4_stand.bvh", 120, 127),
         ("long LAFAN1 clip", "push1_subject2.bvh", 1055, 1085))


def _timed(command) -> tuple:
    """(wall seconds, CPU seconds of the child) of one run of ``command``."""
    before = os.times()
    start = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True)
    wall = time.perf_counter() - start
    after = os.times()
    return wall, (after.children_user - before.children_user) + (after.children_system - before.children_system)


def _rows(name, command, floor_name) -> list:
    runs, floors = [], []
    subprocess.run(command, check=True, capture_output=True)  # warm the file cache
    for _ in range(RUNS):
        runs.append(_timed(command))
        floors.append(_timed(FLOOR))
    rows = []
    for label, pick in (("median wall", lambda r: statistics.median(w for w, _ in r)),
                        ("min wall", lambda r: min(w for w, _ in r)),
                        ("median CPU", lambda r: statistics.median(c for _, c in r))):
        base = f"{floor_name}, {label}"
        rows.append({"name": base, "seconds": pick(floors)})
        rows.append({"name": f"{name}, {label}", "seconds": pick(runs), "baseline": base})
    return rows


def run() -> list:
    if not LAFAN1.exists():
        return [{"name": "one-shot stepcli transition", "skipped": f"no LAFAN1 clips under {LAFAN1}"}]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, (case, clip, frame_i, frame_j) in enumerate(CASES, 1):
            path = str(LAFAN1 / clip)
            command = [str(STEPCLI), "transition", path, path, "--from-frame", str(frame_i), "--to-frame",
                       str(frame_j), "--duration", "0.8", "-o", str(Path(tmp) / "out.bvh"),
                       "--report", str(Path(tmp) / "out.json")]
            rows += _rows(f"stepcli transition, {case}, 0.8 s", command,
                          f"python -c 'import numpy, click' ({k})")
    return rows


if __name__ == "__main__":
    for row in run():
        print(row)
