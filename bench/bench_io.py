"""BVH reading and writing: stepcli's numpy reader/writer against bvhio.

The largest LAFAN1 clip from ../shared/mocap (or $STEPCLI_MOCAP), best of 3
runs each in this process. Baselines: our reader for the reads, our writer
for the writes. Written files go to a temporary folder and are deleted
(LAFAN1 data must not end up in the project).
"""

import os
import tempfile
import time
from pathlib import Path

import bvhio

from stepcli.io import bvh

ROOT = Path(__file__).resolve().parent.parent
MOCAP = Path(os.environ.get("STEPCLI_MOCAP", ROOT.parent / "shared" / "mocap"))
REPEATS = 3


def best_of(fn, repeats=REPEATS) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def largest_lafan1():
    clips = sorted(MOCAP.glob("lafan1/*.bvh"), key=lambda p: (-p.stat().st_size, p.name))
    return clips[0] if clips else None


def run() -> list:
    clip = largest_lafan1()
    if clip is None:
        return [{"name": "BVH read/write", "skipped": f"no LAFAN1 clips under {MOCAP}"}]
    motion = bvh.read(clip)
    container = bvhio.readAsBvh(str(clip))
    tag = f"{clip.name} ({motion.num_frames} frames, {clip.stat().st_size / 1e6:.1f} MB)"
    ours_read = f"read  stepcli numpy   {tag}"
    ours_write = f"write stepcli numpy   {tag}"
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out.bvh"
        return [
            {"name": ours_read, "seconds": best_of(lambda: bvh.read(clip)), "baseline": ours_read},
            {"name": "read  bvhio.readAsBvh", "seconds": best_of(lambda: bvhio.readAsBvh(str(clip))),
             "baseline": ours_read},
            {"name": "read  bvhio.readAsHierarchy", "seconds": best_of(lambda: bvhio.readAsHierarchy(str(clip))),
             "baseline": ours_read},
            {"name": ours_write, "seconds": best_of(lambda: bvh.write(motion, out)), "baseline": ours_write},
            {"name": "write bvhio.writeBvh", "seconds": best_of(lambda: bvhio.writeBvh(str(out), container)),
             "baseline": ours_write},
        ]


if __name__ == "__main__":
    for row in run():
        print(row)
