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


def save(motion, path) -> None:
    """Write a Motion (BVH or FBX, by extension; ``-`` is BVH on stdout), atomically."""
    if str(path) == "-":
        return bvh.write(motion, path)
    return _format(path, WRITERS, "write")(motion, path)
