"""The data model: a skeleton and a motion on it, independent of file format.

Units are the file's own ("file units": cm for LAFAN1 and Bandai, metres for
ReActIdle, the cgspeed unit for CMU); times are seconds; angles inside the
model are unit quaternions ``(x, y, z, w)`` (see :mod:`stepcli.body.quat`).
"""

import hashlib
from dataclasses import dataclass, field, replace

import numpy as np

POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")


@dataclass(frozen=True)
class Skeleton:
    """A joint hierarchy in depth-first file order (parents before children).

    names:    joint names, unique.
    parents:  (J,) int, index of each joint's parent, -1 for the root(s).
    offsets:  (J, 3) float, rest translation of each joint in its parent's
              frame, file units (the BVH ``OFFSET``).
    channels: per joint, the channel names in file order, e.g.
              ``("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")``.
    end_sites: per joint, the ``End Site`` offset (3,) in that joint's frame,
              file units, or None where the joint has no End Site.
    relative_positions: whether the position channels of non-root joints
              hold each joint's displacement from its OFFSET (MakeHuman's BVH
              exporter) rather than its translation: the BVH reader adds the
              OFFSET, the writer takes it off again (docs/bvh.md).
    """

    names: tuple
    parents: np.ndarray
    offsets: np.ndarray
    channels: tuple
    end_sites: tuple = field(default=())
    relative_positions: bool = False

    def __post_init__(self):
        if not self.end_sites:
            object.__setattr__(self, "end_sites", (None,) * len(self.names))

    @property
    def num_joints(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Index of the joint called ``name``; KeyError if there is none."""
        return self.names.index(name)

    def rotation_order(self, j: int) -> str:
        """Intrinsic Euler order of joint ``j``'s rotation channels, e.g. ``"ZXY"``, or ``""``."""
        return "".join(c[0] for c in self.channels[j] if c in ROTATION_CHANNELS)

    def has_position(self, j: int) -> bool:
        """Whether joint ``j`` carries position channels (its translation animates)."""
        return any(c in POSITION_CHANNELS for c in self.channels[j])

    def children(self, j: int) -> list:
        """Indices of the joints whose parent is ``j``."""
        return [int(c) for c in np.flatnonzero(self.parents == j)]

    def signature(self) -> str:
        """A short string identifying the joint names and hierarchy."""
        text = ";".join(f"{n}<{p}" for n, p in zip(self.names, self.parents.tolist()))
        return hashlib.sha1(text.encode()).hexdigest()[:12]

    def with_channels(self, channels: tuple) -> "Skeleton":
        """The same skeleton with another channel layout."""
        return replace(self, channels=tuple(tuple(c) for c in channels))


@dataclass
class Motion:
    """Animation of a :class:`Skeleton`, frame by frame.

    rotations:    (F, J, 4) local joint rotations, unit quaternions, each in
                  its parent's frame.
    translations: (F, J, 3) local joint translations in the parent's frame,
                  file units. For joints without position channels this is the
                  skeleton offset on every frame; the root's row is the root
                  position in world coordinates.
    frame_time:   seconds between frames.
    euler_hint:   optional (F, J, 3) Euler angles in degrees as read, in each
                  joint's channel order; the writer uses them only to choose,
                  among the equivalent Euler triples of a rotation, the one
                  the file had, so that read-write-read is exact. Any edit of
                  the rotations must drop or slice it (see :meth:`frames`). A
                  NaN entry means no hint for that joint and frame: the writer
                  then keeps the curve continuous from the previous frame.
    declared_metres_per_unit: metres per file unit as the file itself says
                  (FBX GlobalSettings' UnitScaleFactor), None when the format
                  says nothing (BVH); the skeleton search checks it against
                  the legs (docs/skeletons.md).
    declared_up:  the world axis (0, 1, 2) the file says points up (FBX
                  UpAxis, which the reader turns to Y), None when it says nothing.
    """

    skeleton: Skeleton
    rotations: np.ndarray
    translations: np.ndarray
    frame_time: float
    euler_hint: np.ndarray | None = None
    declared_metres_per_unit: float | None = None
    declared_up: int | None = None

    @property
    def num_frames(self) -> int:
        return self.rotations.shape[0]

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return (self.num_frames - 1) * self.frame_time

    def frames(self, index) -> "Motion":
        """A motion made of the frames selected by a slice or index array."""
        hint = None if self.euler_hint is None else self.euler_hint[index]
        return replace(
            self,
            rotations=self.rotations[index],
            translations=self.translations[index],
            euler_hint=hint,
        )

    def edited(self, rotations=None, translations=None, frame_time=None) -> "Motion":
        """A copy with new rotations and/or translations (the Euler hint is dropped,
        what the file declares is kept)."""
        return replace(
            self,
            rotations=self.rotations if rotations is None else rotations,
            translations=self.translations if translations is None else translations,
            frame_time=self.frame_time if frame_time is None else frame_time,
            euler_hint=None,
        )
