"""Shared test helpers: where the real captures are, and skipping without them.

Real-data tests read ``../shared/mocap`` (beside the project folder) or
``$STEPCLI_MOCAP``; in a user's clone without it they skip, saying so.
"""

import contextlib
import json
import os
import signal
from pathlib import Path

import pytest

# Tests send Ctrl-C (SIGINT) to stepcli processes they start. A shell that starts the tests in
# the background (`make test &`, nohup, a CI runner) leaves SIGINT ignored, and an ignored
# signal stays ignored across exec, so those processes would never see it. Handled here (as
# an interactive run has it), it is back to the default in every process the tests start.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

ROOT = Path(__file__).resolve().parent.parent
MOCAP = Path(os.environ.get("STEPCLI_MOCAP", ROOT.parent / "shared" / "mocap"))
SAMPLES = ROOT / "sample_bvh"


# A BVH with no legs: one chain of two joints (a tail, a prop), still, two frames.
NO_LEGS_BVH = ("HIERARCHY\nROOT Base\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation "
               "Xrotation Yrotation\n JOINT Tip\n {\n  OFFSET 0 10 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n"
               "  End Site\n  {\n   OFFSET 0 10 0\n  }\n }\n}\nMOTION\nFrames: 2\nFrame Time: 0.0333333\n"
               + "0 0 0 0 0 0 0 0 0\n" * 2)


def mocap_file(relative: str) -> Path:
    """Path of a shared capture, e.g. ``mocap_file("lafan1/push1_subject2.bvh")``; skips if absent."""
    path = MOCAP / relative
    if not path.exists():
        pytest.skip(f"shared captures not found ({path}); set STEPCLI_MOCAP or add ../shared/mocap")
    return path


def mocap_files(pattern: str = "*/*.bvh") -> list:
    """All shared captures matching ``pattern`` (empty when ../shared/mocap is absent)."""
    return sorted(MOCAP.glob(pattern)) if MOCAP.exists() else []


def mocap_params(pattern: str = "*/*.bvh") -> list:
    """pytest parameters over shared captures, or one skipped parameter when there are none."""
    files = mocap_files(pattern)
    if files:
        return [pytest.param(f, id=f"{f.parent.name}/{f.name}") for f in files]
    return [pytest.param(None, marks=pytest.mark.skip(reason=f"shared captures not found at {MOCAP}"))]


def timeless(manifest) -> list:
    """A batch manifest's lines (its path) without their ``seconds``, the one field that varies."""
    return [{k: v for k, v in json.loads(line).items() if k != "seconds"}
            for line in Path(manifest).read_text().splitlines()]


def report_fuzz_counts(module: str, examples: int, counts) -> None:
    """Print a fuzzer's outcome counts as one JSON line, and append it to the file
    ``$STEPCLI_FUZZ_STATS`` names (the long runs' counts in docs/reliability.md)."""
    if not counts:
        return
    line = json.dumps({"module": module, "examples_setting": examples, **dict(sorted(counts.items()))})
    print("\n" + line)
    if os.environ.get("STEPCLI_FUZZ_STATS"):
        with open(os.environ["STEPCLI_FUZZ_STATS"], "a") as f:
            f.write(line + "\n")


class Hang(Exception):
    """A fuzz case used more CPU time than its bound."""


@contextlib.contextmanager
def cpu_time_bound(seconds: float):
    """Raise Hang in the block once this process has used ``seconds`` of CPU time.

    CPU time, not wall-clock time (ITIMER_PROF): other work on a shared
    machine slows a case down but does not add to it, so the bound only
    catches a real hang and never a busy machine.
    """
    def hang(signum, frame):
        raise Hang(f"case took over {seconds:g} s of CPU time")
    old = signal.signal(signal.SIGPROF, hang)
    signal.setitimer(signal.ITIMER_PROF, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.signal(signal.SIGPROF, old)


def two_joint_bvh(rows: str, frame_time: float, end_site: str = "0 5 0") -> str:
    """A BVH text of a root A (six channels) and its child B 10 units up (three), with an
    End Site at ``end_site`` from B, and the frame lines ``rows`` (nine values each)."""
    frames = len(rows.strip().splitlines())
    return f"""HIERARCHY
ROOT A
{{
	OFFSET 0 0 0
	CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
	JOINT B
	{{
		OFFSET 0 10 0
		CHANNELS 3 Zrotation Xrotation Yrotation
		End Site
		{{
			OFFSET {end_site}
		}}
	}}
}}
MOTION
Frames: {frames}
Frame Time: {frame_time}
{rows.strip()}
"""
