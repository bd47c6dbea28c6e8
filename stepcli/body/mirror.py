"""Left/right mirroring of a motion across the body's sagittal plane.

Joints swap with their partner on the other side by name (``LeftFoot`` <->
``RightFoot``, ``Foot_L`` <-> ``Foot_R``, ``thigh.L`` <-> ``thigh.R``,
``LHipJoint`` <-> ``RHipJoint``, CMU's ``lhand`` <-> ``rhand``): the partner is the joint whose name tokens
(:func:`stepcli.body.skeleton.tokens`) are the same with the side token
swapped. Joints without a side map to themselves.

Two reflections are involved, because a BVH rest pose need not face the way
the capture does (LAFAN1's rest hips lie along z, Bandai's along y):

* ``M``, across the plane normal to the rest pose's hip line, acts in every
  joint's local frame (all rest frames share the root's axes);
* ``A``, across the vertical world plane normal to the floor axis nearest the
  frame-0 hip line, through the root's frame-0 position, acts on the world.

Each joint's new local rotation is ``M R M`` of its partner's, the root's
``A R M``; local translations (and skeleton offsets, End Sites) become ``M t``
of the partner's, the root's ``A (t - c) + c``. World positions of the result
are then exactly ``A`` applied to the partner joints' world positions, and
mirroring twice gives back the original (both reflections are involutions and
both planes come out the same from the mirrored clip). Quaternions: the
reflection across a unit normal ``n`` is ``v -> n v n`` with ``n`` a pure
quaternion, so ``M R M`` is ``n q n`` and ``A R M`` is ``a q n``.
Units stay the file's own.
"""

from dataclasses import replace

import numpy as np

from ..errors import StepcliError
from . import kinematics, quat
from .skeleton import side_of, tokens

SIDE_SWAP = {"left": "right", "right": "left", "l": "r", "r": "l"}
SIDE_LETTER = {"l": "r", "r": "l", "L": "R", "R": "L"}
SNAP = 0.99  # a rest hip line within ~8 degrees of an axis is taken as that axis


def partners(names) -> np.ndarray:
    """(J,) index of each joint's mirror partner (itself for joints without a side).

    Raises StepcliError naming a sided joint with no partner or several.
    """
    keys = {}
    for j, name in enumerate(names):
        keys.setdefault(tuple(tokens(name)), []).append(j)
    out = np.arange(len(names))
    index = {name: j for j, name in enumerate(names)}
    for j, name in enumerate(names):
        if side_of(name) is None:
            # One-word names with a side letter glued on (CMU's lhand/rhand):
            # partners only when the name with the letter swapped exists too.
            other = SIDE_LETTER.get(name[:1], "") + name[1:]
            if other != name and other in index and side_of(other) is None:
                out[j] = index[other]
            continue
        swapped = tuple(SIDE_SWAP.get(t, t) for t in tokens(name))
        found = keys.get(swapped, [])
        if len(found) != 1:
            problem = "no joint" if not found else "several joints"
            raise StepcliError(f"cannot mirror: {problem} on the other side of '{name}'")
        out[j] = found[0]
    return out


def reflect_vectors(v: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Reflect vectors (..., 3) across the plane through 0 with unit ``normal`` (3,)."""
    return v - 2.0 * np.sum(v * normal, axis=-1, keepdims=True) * normal


def rest_normal(skeleton, body) -> np.ndarray:
    """Unit normal (3,) of the rest pose's sagittal plane, in the root's local axes:
    along the rest hip line, snapped to an axis when nearly one."""
    J = skeleton.num_joints
    _, rest = kinematics.forward(skeleton.parents, np.tile(quat.IDENTITY, (J, 1)), skeleton.offsets)
    return _unit_or_axis(rest[body.legs["left"].hip] - rest[body.legs["right"].hip], "rest pose")


def world_normal(motion, body) -> np.ndarray:
    """Unit normal (3,) of the world mirror plane: the floor axis nearest the hip line at frame 0."""
    _, pos = kinematics.forward(motion.skeleton.parents, motion.rotations[0], motion.translations[0])
    across = body.ground(pos[body.legs["left"].hip] - pos[body.legs["right"].hip])
    axis = body.ground_axes[int(np.argmax(np.abs(across)))]
    return np.eye(3)[axis]


def mirror(motion, body):
    """The motion with left and right swapped and reflected (see the module notes).

    ``body`` is the motion's :class:`~stepcli.body.skeleton.Body`. The result
    has the same joint names, hierarchy and channel layout (so the same
    :meth:`~stepcli.body.motion.Skeleton.signature`), mirrored offsets, and
    no Euler hint.
    """
    skeleton = motion.skeleton
    swap = partners(skeleton.names)
    n = rest_normal(skeleton, body)
    a = world_normal(motion, body)
    roots = skeleton.parents < 0
    centre = motion.translations[0, np.flatnonzero(roots)[0]].copy()

    pure_n = np.append(n, 0.0)
    left_factor = np.where(roots[:, None], np.append(a, 0.0), pure_n)  # (J, 4)
    rotations = quat.mul(quat.mul(left_factor, motion.rotations[:, swap]), pure_n)

    def place(values, root_rows):
        out = reflect_vectors(values, n)
        out[..., root_rows, :] = reflect_vectors(values[..., root_rows, :] - centre, a) + centre
        return out

    translations = place(motion.translations[:, swap], roots)
    offsets = place(skeleton.offsets[swap], roots)
    sites = tuple(
        None if skeleton.end_sites[k] is None else reflect_vectors(np.asarray(skeleton.end_sites[k], float), n)
        for k in swap
    )
    mirrored = replace(skeleton, offsets=offsets, end_sites=sites)
    return replace(motion.edited(rotations=rotations, translations=translations), skeleton=mirrored)


def _unit_or_axis(v: np.ndarray, what: str) -> np.ndarray:
    length = np.linalg.norm(v)
    if length <= 0:
        raise StepcliError(f"cannot mirror: the hips coincide in the {what}")
    v = v / length
    k = int(np.argmax(np.abs(v)))
    return np.eye(3)[k] if abs(v[k]) >= SNAP else v
