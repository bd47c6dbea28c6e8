"""FBX files: read through ufbx (the optional ``fbx`` extra), write with stepcli's own encoder.

Writing needs only the core install: :mod:`stepcli.io.fbx_writer` lays out the
scene and :mod:`stepcli.io.fbx_tree` encodes FBX 7.4 binary. Reading needs
pufbx (MIT bindings of the ufbx loader; ``pip install 'stepcli[fbx]'``)
because FBX transforms and curves from other tools (pivots, pre/post
rotations, sparse cubic keys) take a full evaluator. See docs/fbx.md.
"""

import os

from ..body.motion import Motion
from .atomic import atomic_write_bytes
from .fbx_reader import EXTRA_HINT, read
from .fbx_tree import encode
from .fbx_writer import build


def encode_motion(motion: Motion, path, unit_scale: float = 1.0) -> bytes:
    """The binary FBX file of ``motion`` to be written as ``path`` (the take is named after the file).

    ``unit_scale`` is how many centimetres one of the motion's file units is
    (1.0 for LAFAN1 and Bandai, 100.0 for metre files, 5.644 for CMU); it
    only fills GlobalSettings' UnitScaleFactor, the numbers are written as
    they are.
    """
    take = os.path.splitext(os.path.basename(os.fspath(path)))[0] or "Take 001"
    return encode(build(motion, unit_scale=unit_scale, take=take))


def write(motion: Motion, path, unit_scale: float = 1.0) -> None:
    """Write ``motion`` as binary FBX to ``path`` (atomically)."""
    atomic_write_bytes(path, encode_motion(motion, path, unit_scale))


__all__ = ["read", "write", "encode_motion", "EXTRA_HINT"]
