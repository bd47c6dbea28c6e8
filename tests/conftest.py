"""Shared test helpers: where the real captures are, and skipping without them.

Real-data tests read ``../shared/mocap`` (beside the project folder) or
``$STEPCLI_MOCAP``; in a user's clone without it they skip, saying so.
"""

import os
from pathlib import Path

import pytest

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
