"""Beyond the paper: the timing of several steps in a row, and the COM's speed between them.

A person walking to a spot does not stop after every step: the next foot leaves while the
weight is still arriving on the last one. The sequence is laid out on one timeline: the
first foot lifts off ``start`` seconds after A's frame I (the weight shifting over the
support foot), each swing lasts s0 + s1 x its length (leg lengths; one line for a first
step, one for the steps in the middle, one for a last), each double stance between two
steps lasts ``double`` seconds, and the last foot's landing is followed by ``settle``
seconds to come to rest. Each step's transition runs from the middle of the double stance
before it (A's frame I for the first) to the middle of the one after it (the sequence's end
for the last), so the seams between steps fall where both feet are down, and there the
COM keeps moving (:func:`stepcli.step.sequence.seam_com_velocities`: fitted shares of the
COM moving on with the feet and of the weight passing onto the foot just landed).
All times are seconds; lengths leg lengths unless named.
"""

from dataclasses import dataclass

import numpy as np

ROLES = ("first", "middle", "last")


@dataclass(frozen=True)
class GaitPlan:
    """Each step's window (``durations``, s), its lift-off and landing within it (``timings``,
    [(t1, t2)] s from the window's start), and where on the sequence's timeline the windows
    start (``seams``, (N + 1,) s: each step's first frame, then the end)."""

    durations: tuple
    timings: tuple
    seams: tuple


def role(k: int, count: int) -> str:
    """``"first"``, ``"middle"`` or ``"last"``: where step ``k`` of ``count`` stands (a single step is a last)."""
    return "last" if k == count - 1 else "first" if k == 0 else "middle"


def swing_time(model, length_legs: float, which: str) -> float:
    """Seconds from lift-off to landing of a step of ``length_legs`` in position ``which`` (ROLES)."""
    s0, s1 = model.gait_swing[ROLES.index(which)]
    return float(max(s0 + s1 * length_legs, 0.0))


def plan(model, lengths_legs, frame_time: float, durations=None) -> GaitPlan:
    """The :class:`GaitPlan` of steps of ``lengths_legs`` (each ankle's travel), on a frame grid of
    ``frame_time`` seconds (every seam on a frame). ``durations``: the windows given (``--durations``),
    the swings and double stances then shared out within them as the model shares them."""
    start, double, settle = model.gait_stances
    count = len(lengths_legs)
    swings = [swing_time(model, d, role(k, count)) for k, d in enumerate(lengths_legs)]
    # Before and after each swing, within its window: the stance A's weight shift or half a
    # double stance before, half a double stance or the settle after.
    before = [start if k == 0 else 0.5 * double for k in range(count)]
    after = [settle if k == count - 1 else 0.5 * double for k in range(count)]
    natural = [b + s + a for b, s, a in zip(before, swings, after)]
    windows = natural if durations is None else [float(v) for v in durations]
    snapped = [max(round(w / frame_time), 2) * frame_time for w in windows]
    timings = []
    for b, s, w, n in zip(before, swings, natural, snapped):
        scale = n / w
        timings.append((b * scale, (b + s) * scale))
    seams = np.concatenate([[0.0], np.cumsum(snapped)])
    return GaitPlan(tuple(snapped), tuple(timings), tuple(float(t) for t in seams))
