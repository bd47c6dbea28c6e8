"""What an input may make stepcli do: the documented bounds on files and work.

Files from others are untrusted, so everything that sizes memory or time is
bounded: file size, frames, joints, the bytes an FBX file's compressed arrays
may decode to, a transition's duration and frames, the steps of a plan. A
request beyond a bound is refused up front with one line naming the bound and,
where a real user might need more, the environment variable that raises it
(docs/reliability.md, "Limits"). Values no capture has (positions or angles
beyond 1e9, frame rates above 10 kHz) are refused outright.
"""

import math
import os
import re
from dataclasses import dataclass

from .errors import MESSAGE_LIMIT, QUOTE_LIMIT, UsageError


@dataclass(frozen=True)
class Limit:
    """A bound with a default that the environment variable ``env`` may change."""

    env: str
    default: float
    unit: str  # as printed after the number: " MB", " frames", " s" ...
    what: str  # what is bounded, for docs/reliability.md

    def value(self) -> float:
        """The bound in force: ``$env`` if set (a positive number), else the default."""
        text = os.environ.get(self.env)
        if text is None or not text.strip():
            return self.default
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and value > 0):
            raise UsageError(f"{self.env} must be a positive number, not '{text[:40]}'")
        return value

    def exceeded(self, what: str) -> str:
        """The end of a message saying ``what`` (e.g. "the file is 2,100 MB") is over the bound."""
        return f"{what}, above the limit of {number(self.value())}{self.unit} (set {self.env} to allow more)"


def number(x) -> str:
    """``x`` for a message: whole numbers with thousands separators, others to 4 significant digits."""
    x = float(x)
    return f"{x:,.0f}" if x.is_integer() and abs(x) < 1e15 else f"{x:.4g}"


# Reading (stepcli/io): any file read; a BVH or FBX clip's frames and joints;
# the bytes an FBX file's arrays may decode to, as a multiple of the file's size
# (zlib can inflate 1000-fold: a 2 MB file declaring a 2 GB array).
FILE_MB = Limit("STEPCLI_MAX_FILE_MB", 1024.0, " MB",
                "size of any file read (clip, jobs file, joint map, report)")
FRAMES = Limit("STEPCLI_MAX_FRAMES", 1_000_000, " frames", "frames of a BVH or FBX clip read (2.3 h at 120 fps)")
JOINTS = Limit("STEPCLI_MAX_JOINTS", 10_000, " joints", "joints of a BVH or FBX skeleton read")
FBX_INFLATE = Limit("STEPCLI_MAX_FBX_INFLATE", 64.0, " times the file's size",
                    "bytes an FBX file's arrays may decode to, by their declared lengths (checked before inflating)")
FBX_NESTING = 64  # FBX node blocks inside each other (files have at most 5 or 6)

# Values no capture has: positions (file units: 1e9 mm is 1e6 m) and angles
# (degrees), and frame times (seconds).
MAX_VALUE = 1e9
MAX_FRAME_RATE_HZ = 10_000.0
MIN_FRAME_TIME_S = 1.0 / MAX_FRAME_RATE_HZ
MAX_FRAME_TIME_S = 60.0
MAX_TARGET_M = 1e6  # a --foot target further than this from the origin
UNIT_M = (1e-6, 1e3)  # metres per file unit (--units, a report's, a step database's): a micrometre to a kilometre

# Work (stepcli/api.py): steps planned or given, one
# step's duration, frames synthesised by one command.
STEPS = Limit("STEPCLI_MAX_STEPS", 100, " steps", "steps one command plans or takes (--max-steps, --footprints)")
DURATION_S = Limit("STEPCLI_MAX_DURATION_S", 60.0, " s", "one transition's or step's --duration / --durations")
SYNTH_FRAMES = Limit("STEPCLI_MAX_SYNTH_FRAMES", 100_000, " frames",
                     "frames one transition or steps command synthesises (duration / frame time + 1)")
# Pictures (stepcli/view.py): the motion a viewer page holds (browsers cannot parse a page of 750 MB).
PAGE_MB = Limit("STEPCLI_MAX_PAGE_MB", 100.0, " MB",
                "motion in one viewer page (view, --view), shared by its clips; beyond it a clip keeps every "
                "k-th frame, and says so")
LIMITS = (FILE_MB, FRAMES, JOINTS, FBX_INFLATE, STEPS, DURATION_S, SYNTH_FRAMES, PAGE_MB)
FIXED = (
    ("FBX node blocks nested inside each other", f"{FBX_NESTING}"),
    ("positions and angles read or written (file units, degrees)", f"+-{MAX_VALUE:g} (1e6 m in mm)"),
    ("frame rate read or written", f"{MAX_FRAME_RATE_HZ / 1000:g} kHz (a frame time of at least "
                                   f"{MIN_FRAME_TIME_S:g} s), and at most {MAX_FRAME_TIME_S:g} s per frame"),
    ("a --foot target's distance from the origin", f"{MAX_TARGET_M:g} m"),
    ("metres per file unit (--units, a report's, a step database's)", f"{UNIT_M[0]:g} to {UNIT_M[1]:g}"),
    ("untrusted text quoted in a message (escaped), and a whole message", f"{QUOTE_LIMIT} and {MESSAGE_LIMIT} "
                                                                            "characters"),
)


def markdown() -> str:
    """The limits as the Markdown table in docs/reliability.md (``python -m stepcli.limits`` prints it)."""
    rows = ["| bound | default | raise it with |", "|---|---|---|"]
    rows += [f"| {lim.what} | {number(lim.default)}{lim.unit} | `{lim.env}` |" for lim in LIMITS]
    rows += [f"| {what} | {value} | (fixed) |" for what, value in FIXED]
    return "\n".join(rows) + "\n"


def check_frame_time(frame_time: float) -> str | None:
    """None if ``frame_time`` (seconds) is a frame time a capture can have, else the problem."""
    if not (math.isfinite(frame_time) and frame_time > 0.0):
        return f"must be positive, not {frame_time}"
    if frame_time < MIN_FRAME_TIME_S:
        return f"{frame_time:g} s is a frame rate above {MAX_FRAME_RATE_HZ / 1000:g} kHz"
    if frame_time > MAX_FRAME_TIME_S:
        return f"{frame_time:g} s is longer than {MAX_FRAME_TIME_S:g} s per frame"
    return None


# A number as people and files write one: ASCII digits with an optional sign, point and exponent.
# (float() also takes Arabic-Indic and full-width digits, "1_0", "infinity" and "nan".)
PLAIN_NUMBER = re.compile(r"\s*[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\s*", re.ASCII)


def plain_float(text: str) -> float:
    """``float(text)`` of a plain decimal number (:data:`PLAIN_NUMBER`); ValueError for anything else."""
    if not isinstance(text, str) or not PLAIN_NUMBER.fullmatch(text):
        raise ValueError(f"not a plain decimal number: {text!r}")
    return float(text)


def check_units(metres_per_unit) -> str | None:
    """None if ``metres_per_unit`` is a unit a capture can have (:data:`UNIT_M`), else the problem."""
    if isinstance(metres_per_unit, bool) or not isinstance(metres_per_unit, (int, float)):
        return f"must be a number of metres, not {type(metres_per_unit).__name__}"
    if not UNIT_M[0] <= metres_per_unit <= UNIT_M[1]:
        return (f"{metres_per_unit:g} m per unit is outside the units captures have ({UNIT_M[0]:g} m, a "
                f"micrometre, to {UNIT_M[1]:g} m, a kilometre)")
    return None


def check_steps(count: int, what: str) -> None:
    """UsageError when ``count`` steps (``what``: "--max-steps", "--footprints") are more than :data:`STEPS`."""
    if count > STEPS.value():
        raise UsageError(STEPS.exceeded(f"{what} is {number(count)} steps"))


def check_duration(duration: float, frame_time: float, what: str = "--duration") -> None:
    """UsageError when a transition of ``duration`` seconds is longer than
    :data:`DURATION_S` or would synthesise more than :data:`SYNTH_FRAMES`
    frames of ``frame_time`` seconds."""
    if not math.isfinite(duration):
        raise UsageError(f"{what} must be a finite number of seconds, not {duration}")
    if duration > DURATION_S.value():
        raise UsageError(DURATION_S.exceeded(f"{what} {duration:g} s"))
    check_frames(duration / frame_time + 1, f"{what} {duration:g} s", frame_time)


def check_frames(frames: float, what: str, frame_time: float) -> None:
    """UsageError when ``what`` would synthesise more than :data:`SYNTH_FRAMES` frames of ``frame_time`` seconds."""
    if frames > SYNTH_FRAMES.value():
        raise UsageError(SYNTH_FRAMES.exceeded(f"{what} is {number(round(frames))} frames of {frame_time:g} s"))


if __name__ == "__main__":
    print(markdown(), end="")
