"""What one transition costs against its frames: time and memory at 1x, 4x and 16x the frames.

The bundled CMU pair (120 fps) resampled to BASE_FPS, 4x and 16x that (``stepcli convert --fps``),
then ``api.transition_files`` over DURATION_S: reading both clips, the synthesis, the report and
writing the clip and the report (to a temporary folder), so every stage a command runs scales with
the frames. Time: best of REPEATS runs; memory: the peak of what Python and numpy allocate during
one more run (tracemalloc, which also counts numpy's arrays), the interpreter's own excluded. The
ratios are against the 1x run's (issue 22 asks for at most 5x and 20x at 4x and 16x the frames; a
cost quadratic in the frames would give 16x and 256x). Run with ``python -m bench frames``.
"""

import tempfile
import time
import tracemalloc
from pathlib import Path

from stepcli import api, io
from stepcli.convert import resample

ROOT = Path(__file__).resolve().parent.parent
CMU = (ROOT / "sample_bvh" / "cmu_131_01_start.bvh", ROOT / "sample_bvh" / "cmu_131_01_end.bvh")
BASE_FPS = 600
DURATION_S = 2.5
MULTIPLES = (1, 4, 16)
REPEATS = 3


def _measure(folder: Path, fps: int) -> tuple:
    """(best seconds, peak bytes allocated, frames) of the transition with both clips at ``fps``."""
    a, b = (folder / f"a{fps}.bvh", folder / f"b{fps}.bvh")
    for source, path in zip(CMU, (a, b)):
        io.save(resample(io.load(source), fps), path)

    def once():
        return api.transition_files(a, b, folder / "out.bvh", folder / "out.json", duration=DURATION_S)

    seconds = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        rep = once()
        seconds.append(time.perf_counter() - start)
    tracemalloc.start()
    try:
        once()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return min(seconds), peak, rep["chosen"]["frames"]["count"]


def run() -> list:
    rows, base_name, base_peak = [], None, None
    with tempfile.TemporaryDirectory() as tmp:
        for multiple in MULTIPLES:
            seconds, peak, frames = _measure(Path(tmp), BASE_FPS * multiple)
            name = f"transition {multiple:>2}x frames ({frames:,} at {BASE_FPS * multiple} fps)"
            base_name, base_peak = base_name or name, base_peak or peak
            rows.append({"name": name, "seconds": seconds, "baseline": base_name,
                         "note": f"memory {peak / 1e6:.0f} MB, {peak / base_peak:.2f}x"})
    return rows


if __name__ == "__main__":
    for row in run():
        print(f"{row['name']}: {row['seconds']:.3f} s, {row['note']}")
