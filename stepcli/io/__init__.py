"""File formats at the edge: pick a reader or writer by file extension."""

import os

from ..errors import StepcliError
from . import bvh
from .atomic import atomic_write_bytes

READERS = {".bvh": bvh.read}
ENCODERS = {".bvh": bvh.encode}


def _format(path, table, verb):
    ext = os.path.splitext(str(path))[1].lower()
    if ext == ".fbx":
        from . import fbx

        return getattr(fbx, verb)
    if ext not in table:
        raise StepcliError(f"{path}: unsupported file type '{ext or '(none)'}' (use .bvh or .fbx)", 2)
    return table[ext]


def check_format(path) -> None:
    """StepcliError (exit 2) unless ``path`` names a clip format (``.bvh``, ``.fbx`` or ``-``)."""
    if str(path) != "-":
        _format(path, ENCODERS, "encode_motion")


def load(path):
    """Read a clip (BVH or FBX, by extension) into a Motion."""
    return _format(path, READERS, "read")(path)


def encode(motion, path, metres_per_unit: float | None = None) -> bytes:
    """The bytes of a Motion as the file ``path`` (BVH or FBX, by extension; ``-`` is BVH).

    ``metres_per_unit`` labels an FBX file's unit (BVH has no unit field);
    None leaves FBX at its default of centimetres.
    """
    if str(path) == "-":
        return bvh.encode(motion)
    encoder = _format(path, ENCODERS, "encode_motion")
    if encoder is bvh.encode:
        return encoder(motion)
    return encoder(motion, path, unit_scale=1.0 if metres_per_unit is None else 100.0 * metres_per_unit)


def save(motion, path, metres_per_unit: float | None = None) -> None:
    """Write a Motion (BVH or FBX, by extension; ``-`` is BVH on stdout), atomically."""
    atomic_write_bytes(path, encode(motion, path, metres_per_unit))
