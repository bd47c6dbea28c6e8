"""Synthesis time of one 0.8 s transition: the step method against the naive blend (baseline).

LAFAN1 (22 joints, 30 fps) from ../shared/mocap when present, and CMU at 120 fps
(31 joints) from the bundled sample clips: ``api.transition`` on clips in memory
(the whole synthesis and its report, no file I/O), no database. The two methods
run in turn, best of REPEATS runs each, same process.
"""

import time
from pathlib import Path

from stepcli import api, io

ROOT = Path(__file__).resolve().parent.parent
LAFAN1 = ROOT.parent / "shared" / "mocap" / "lafan1" / "push1_subject2.bvh"
CMU = (ROOT / "sample_bvh" / "cmu_131_01_start.bvh", ROOT / "sample_bvh" / "cmu_131_01_end.bvh")
REPEATS = 15
DURATION = 0.8


def _case(name, a, b, **frames) -> list:
    body = api.body_of(a)
    times = {"blend": [], "step": []}
    for method in times:  # warm up
        api.transition(a, b, duration=DURATION, method=method, body=body, **frames)
    for _ in range(REPEATS):
        for method, spent in times.items():
            start = time.perf_counter()
            api.transition(a, b, duration=DURATION, method=method, body=body, **frames)
            spent.append(time.perf_counter() - start)
    blend, step = min(times["blend"]), min(times["step"])
    return [{"name": f"transition {name} step (fitted)", "seconds": step, "baseline": blend},
            {"name": f"transition {name} naive blend", "seconds": blend, "baseline": blend}]


def run() -> list:
    rows = []
    if LAFAN1.exists():
        clip = io.load(LAFAN1)
        # The stances around the from-rest step at frames 1067-1073 of push1_subject2.
        rows += _case("lafan1 30fps 22 joints", clip, clip, from_frame=1055, to_frame=1085)
    a, b = (io.load(p) for p in CMU)
    rows += _case("cmu 120fps 31 joints", a, b)
    return rows


if __name__ == "__main__":
    for row in run():
        print(f"{row['name']}: {row['seconds'] * 1000:.1f} ms (baseline {row['baseline'] * 1000:.1f} ms)")
