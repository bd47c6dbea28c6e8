"""What one transition costs against its frames: time and memory at 1x, 4x and 16x the frames.

The bundled CMU pair (120 fps) resampled to BASE_FPS, 4x and 16x that (``stepcli convert --fps``),
then ``api.transition_files`` over DURATION_S: reading both clips, the synthesis, the report and
writing the clip and the report (to a temporary folder), so every stage a command runs scales with
the frames. Time: best of REPEATS runs; memory: the peak of what Python and numpy allocate during
one more run (tracemalloc, which also counts numpy's arrays), the interpreter's own excluded. The
ratios are against the 1x run's (issue 22 asks for at most 5x and 20x at 4x and 16x the frames; a
cost quadratic in the frames would give 16x and 256x). Run with ``python -m bench frames``.

``python bench/bench_frames.py --markdown [--largest]`` prints the same as a docs block
(docs/reliability.md), and with ``--largest`` the issue's case too: ``stepcli transition`` of
99,001 frames (both clips at 10 kHz, 9.9 s) as a process of its own, its wall time and peak
resident memory (the most any of the commands it ran used).
"""

import os
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

from stepcli import api, io, report
from stepcli.convert import resample

ROOT = Path(__file__).resolve().parent.parent
CMU = (ROOT / "sample_bvh" / "cmu_131_01_start.bvh", ROOT / "sample_bvh" / "cmu_131_01_end.bvh")
BASE_FPS = 600
DURATION_S = 2.5
MULTIPLES = (1, 4, 16)
REPEATS = 5
LARGEST = (10_000, 9.9)  # fps and seconds of the case: 99,001 frames, inside the limits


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


def _rows() -> list:
    """(multiple, frames, fps, seconds, peak bytes) of each run."""
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for multiple in MULTIPLES:
            seconds, peak, frames = _measure(Path(tmp), BASE_FPS * multiple)
            out.append((multiple, frames, BASE_FPS * multiple, seconds, peak))
    return out


def run() -> list:
    rows = []
    measured = _rows()
    base_name, base_peak = None, measured[0][4]
    for multiple, frames, fps, seconds, peak in measured:
        name = f"transition {multiple:>2}x frames ({frames:,} at {fps} fps)"
        base_name = base_name or name
        rows.append({"name": name, "seconds": seconds, "baseline": base_name,
                     "note": f"memory {peak / 1e6:.0f} MB, {peak / base_peak:.2f}x"})
    return rows


def largest() -> tuple:
    """(frames, wall seconds, peak resident bytes) of ``stepcli transition`` on the LARGEST case."""
    fps, duration = LARGEST
    stepcli = Path(sys.executable).with_name("stepcli")
    with tempfile.TemporaryDirectory() as tmp:
        clips = [Path(tmp) / f"{name}.bvh" for name in ("a", "b")]
        for source, path in zip(CMU, clips):
            io.save(resample(io.load(source), fps), path)
        out = Path(tmp) / "out.json"
        start = time.perf_counter()
        subprocess.run([str(stepcli), "transition", *map(str, clips), "--duration", str(duration), "-o",
                        str(Path(tmp) / "out.bvh"), "--report", str(out), "--quiet"], check=True)
        seconds = time.perf_counter() - start
        frames = report.read(out)["chosen"]["frames"]["count"]
    return frames, seconds, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024


def markdown(with_largest: bool) -> str:
    from tools.docblocks import provenance

    load = os.getloadavg()[0]
    measured = _rows()
    first = measured[0]
    lines = [f"Run: `python bench/bench_frames.py --markdown{' --largest' if with_largest else ''}`, "
             f"{provenance(load)}; the bundled CMU pair resampled, {DURATION_S:g} s transitions, best of "
             f"{REPEATS} runs; memory: the peak allocated during one run (tracemalloc):", "",
             "| frames | time | time ratio | memory | memory ratio |", "|---|---|---|---|---|"]
    for multiple, frames, fps, seconds, peak in measured:
        lines.append(f"| {multiple}x: {frames:,} ({fps} fps) | {seconds:.3g} s | {seconds / first[3]:.2f} | "
                     f"{peak / 1e6:.0f} MB | {peak / first[4]:.2f} |")
    if with_largest:
        frames, seconds, rss = largest()
        lines += ["", f"`stepcli transition` of {frames:,} frames ({LARGEST[0]:,} fps, {LARGEST[1]:g} s) as a "
                      f"command: {seconds:.1f} s, peak resident memory {rss / 2**30:.2f} GiB."]
    return "\n".join(lines)


if __name__ == "__main__":
    if "--markdown" in sys.argv:
        sys.path.insert(0, str(ROOT))
        print(markdown("--largest" in sys.argv))
    else:
        for row in run():
            print(f"{row['name']}: {row['seconds']:.3f} s, {row['note']}")
