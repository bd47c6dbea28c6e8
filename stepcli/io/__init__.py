"""File formats at the edge: pick a reader or writer by file extension."""

import os

from ..errors import StepcliError
from . import bvh

READERS = {".bvh": bvh.read}
WRITERS = {".bvh": bvh.write}


def _format(path, table, verb):
    ext = os.path.splitext(str(path))[1].lower()
    if ext == ".fbx":
        from . import fbx

        return getattr(fbx, verb)
    if ext not in table:
        raise StepcliError(f"{path}: unsupported file type '{ext or '(none)'}' (use .bvh or .fbx)", 2)
    return table[ext]


def load(path):
    """Read a clip (BVH or FBX, by extension) into a Motion."""
    return _format(path, READERS, "read")(path)


def save(motion, path, metres_per_unit: float | None = None) -> None:
    """Write a Motion (BVH or FBX, by extension; ``-`` is BVH on stdout), atomically.

    ``metres_per_unit`` labels an FBX file's unit (BVH has no unit field);
    None leaves FBX at its default of centimetres.
    """
    if str(path) == "-":
        return bvh.write(motion, path)
    writer = _format(path, WRITERS, "write")
    if writer is bvh.write or metres_per_unit is None:
        return writer(motion, path)
    return writer(motion, path, unit_scale=100.0 * metres_per_unit)
