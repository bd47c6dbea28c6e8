"""Editing a clip's frames and channel layout: cut, resample, rotation order.

Every function takes and returns a :class:`~stepcli.body.motion.Motion`;
positions stay in file units, times in seconds, rotations as local
quaternions. None of them moves a joint in world space except by choosing
which instants are sampled.
"""

import math
import re

import numpy as np

from .body import quat
from .body.motion import ROTATION_CHANNELS, Motion
from .errors import UsageError

# Files print frame times rounded (0.0083333 for 120 fps, 0.033333 for 30
# fps); a rate within this relative distance of a whole number of frames per
# second is taken to be that whole number, so 120 -> 30 fps is exactly every
# 4th frame rather than drifting by 1.6e-5 of a frame per frame.
WHOLE_FPS_TOLERANCE = 1e-4
ROTATION_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
FRAME_RANGE = re.compile(r"\s*([+-]?\d+)?\s*:\s*([+-]?\d+)?\s*")


def parse_frame_range(text: str) -> tuple:
    """``"I:J"`` as (start, stop), each an int or None, Python slice style."""
    m = FRAME_RANGE.fullmatch(text)
    if not m:
        raise UsageError(f"--frames must look like I:J (e.g. 10:200, :-30), not '{text}'")
    return tuple(None if g is None else int(g) for g in m.groups())


def cut(motion: Motion, start=None, stop=None) -> Motion:
    """Frames ``start:stop`` with Python slice semantics (negative counts from
    the end), but an index beyond the clip or an empty result is an error
    rather than silently clamped."""
    n = motion.num_frames
    for name, value in (("start", start), ("stop", stop)):
        if value is not None and not -n <= value <= n:
            raise UsageError(f"--frames {name} {value} is outside the clip's {n} frames (-{n}..{n})")
    first, last, _ = slice(start, stop).indices(n)
    if last <= first:
        raise UsageError(f"--frames {_show(start)}:{_show(stop)} selects no frames of {n}")
    return motion.frames(slice(first, last))


def _show(value) -> str:
    return "" if value is None else str(value)


def whole_fps(frame_time: float) -> float:
    """Frames per second of ``frame_time``, snapped to a whole number when the
    file's rounding of the frame time explains the difference."""
    fps = 1.0 / frame_time
    nearest = round(fps)
    return float(nearest) if nearest >= 1 and abs(fps - nearest) <= WHOLE_FPS_TOLERANCE * fps else fps


def resample(motion: Motion, fps: float) -> Motion:
    """The motion sampled at ``fps`` frames per second over the same duration.

    Sample k lies at time k / fps (seconds from the first frame); rotations
    are slerped and translations (file units) linearly interpolated between
    the two source frames around it. Samples run to the last one not after
    the last source frame. The Euler hint comes from the nearest source frame,
    so samples that coincide with a source frame write its angles exactly.
    """
    if not (math.isfinite(fps) and fps > 0.0):
        raise UsageError(f"--fps must be a positive number, not {fps}")
    n = motion.num_frames
    step = whole_fps(motion.frame_time) / fps  # source frames per output frame
    count = int(math.floor((n - 1) / step + 1e-9)) + 1
    u = np.arange(count) * step  # source frame index of each sample, fractional
    lower = np.minimum(np.floor(u).astype(int), max(n - 2, 0))
    upper = np.minimum(lower + 1, n - 1)
    w = np.clip(u - lower, 0.0, 1.0)
    rotations = quat.slerp(motion.rotations[lower], motion.rotations[upper], w[:, None])
    translations = (1.0 - w)[:, None, None] * motion.translations[lower] + w[:, None, None] * motion.translations[upper]
    out = motion.edited(rotations=rotations, translations=translations, frame_time=1.0 / fps)
    if motion.euler_hint is not None:
        out.euler_hint = motion.euler_hint[np.minimum(np.round(u).astype(int), n - 1)]
    return out


def set_rotation_order(motion: Motion, order: str) -> Motion:
    """The motion with every rotating joint's channels in ``order`` (e.g. "ZXY").

    Rotations themselves are unchanged, so world poses are identical; only
    the Euler angles the writer derives from them differ. Position channels
    keep their places; the three rotation channels are rewritten in order.
    Joints already in ``order`` keep their Euler hint (their angles write back
    exactly); the others get NaN hints, which tell the writer to choose
    continuous angles itself.
    """
    order = order.upper()
    if order not in ROTATION_ORDERS:
        raise UsageError(f"--rotation-order must be one of {', '.join(ROTATION_ORDERS)}, not '{order}'")
    skeleton = motion.skeleton
    channels = []
    for chans in skeleton.channels:
        new = iter(axis + "rotation" for axis in order)
        channels.append(tuple(next(new) if c in ROTATION_CHANNELS else c for c in chans))
    hint = None
    if motion.euler_hint is not None:
        changed = [skeleton.rotation_order(j) not in ("", order) for j in range(skeleton.num_joints)]
        hint = np.where(np.array(changed)[:, None], np.nan, motion.euler_hint)
    return Motion(skeleton.with_channels(tuple(channels)), motion.rotations, motion.translations,
                  motion.frame_time, euler_hint=hint)


def convert(motion: Motion, frames=None, fps=None, rotation_order=None) -> Motion:
    """Cut to ``frames`` (start, stop), then resample to ``fps``, then change
    the rotation order; each step only if asked for."""
    if frames is not None:
        motion = cut(motion, *frames)
    if fps is not None:
        motion = resample(motion, fps)
    if rotation_order is not None:
        motion = set_rotation_order(motion, rotation_order)
    return motion
