"""Sampling a motion between its frames (time warps, resampling).

Rotations are slerped and local translations (file units) linearly
interpolated between the two frames around each fractional frame index.
"""

import numpy as np

from . import quat


def sample(motion, index: np.ndarray) -> tuple:
    """Local rotations (N, J, 4) and translations (N, J, 3) at fractional frame indices ``index`` (N,).

    Indices are clamped to the clip.
    """
    n = motion.num_frames
    index = np.clip(np.asarray(index, float), 0.0, n - 1)
    lower = np.minimum(np.floor(index).astype(int), max(n - 2, 0))
    upper = np.minimum(lower + 1, n - 1)
    w = np.clip(index - lower, 0.0, 1.0)
    rotations = quat.slerp(motion.rotations[lower], motion.rotations[upper], w[:, None])
    translations = (1.0 - w)[:, None, None] * motion.translations[lower] \
        + w[:, None, None] * motion.translations[upper]
    return rotations, translations
