"""Joining clips: A up to the transition, the transition, then the rest of B."""

import numpy as np

from .body.motion import Motion


def concatenate(a: Motion, frame_i: int, step: Motion, placed_b: Motion, frame_j: int) -> Motion:
    """One continuous clip in A's world: A's frames before I, the transition
    (whose first frame is A's frame I and last B's frame J as placed), then
    B's frames after J, carried by the same rigid placement.

    The transition's last frame is B's frame J with the stepping foot adjusted
    to the target; B's later frames are B's own, so when the target differs
    from where B put the foot, the foot moves back at the seam.
    """
    rot = np.concatenate([a.rotations[:frame_i], step.rotations, placed_b.rotations[frame_j + 1:]])
    trans = np.concatenate([a.translations[:frame_i], step.translations, placed_b.translations[frame_j + 1:]])
    return Motion(a.skeleton, rot, trans, a.frame_time)
