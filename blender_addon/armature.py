# SPDX-License-Identifier: GPL-3.0-or-later
"""Pose bones and stepcli's Motion, both ways and exactly (runs inside Blender).

A Motion joint is a bone's head, and its frame is the armature's axes carried by the bone's
pose: identity at rest, as in a BVH file. For a bone b with rest orientation R_b and rest head
h_b (armature space: ``bone.matrix_local``, the roll included) under a parent p:

    local rotation     q_b = R_b · basis_b · R_b⁻¹          (basis_b: the bone's rotation channels)
    local translation  t_b = h_b − h_p + R_b · loc_b         (loc_b: its location channels; h_p = 0 at a root)

so the parent's pose cancels, and the Motion's world poses are Blender's pose heads in armature
space, exactly (the same as Blender's BVH exporter computes, without its six decimals). A bone
connected to its parent ignores its location channels, as Blender does. Lengths are Blender
units in armature space: the armature object's own transform stays outside the Motion. What is
read is the action's F-curves, at whole frames: no constraints or drivers, and a channel the
action does not animate is at rest.

Quaternions are Blender's (w, x, y, z) in F-curves and stepcli's (x, y, z, w) in Motions.
"""

import re
from dataclasses import dataclass

import numpy as np

from stepcli.body import quat
from stepcli.body.motion import POSITION_CHANNELS, Motion, Skeleton
from stepcli.errors import StepcliError, quoted

SCALE_TOLERANCE = 1e-6  # a scale channel this far from 1 is a scale the Motion cannot hold
EULER_MODES = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
_BONE_PATH = re.compile(r'^pose\.bones\["((?:[^"\\]|\\.)*)"\]\.(location|rotation_quaternion|rotation_euler|'
                        r'rotation_axis_angle|scale)$')
_SIZES = {"location": 3, "rotation_quaternion": 4, "rotation_euler": 3, "rotation_axis_angle": 4, "scale": 3}
_REST = {"location": (0.0, 0.0, 0.0), "rotation_quaternion": (1.0, 0.0, 0.0, 0.0), "rotation_euler": (0.0, 0.0, 0.0),
         "rotation_axis_angle": (0.0, 0.0, 1.0, 0.0), "scale": (1.0, 1.0, 1.0)}


@dataclass(frozen=True)
class Rig:
    """What the conversion needs of an armature, joints in the Motion's (depth-first) order.

    bones: bone names. parents: (J,) parent indices, -1 at roots. rest: (J, 4) each bone's
    rest orientation in armature space, (x, y, z, w). offsets: (J, 3) h_b − h_p, armature
    units (h_b at a root). free: (J,) whether a bone's location channels move it (not
    connected). modes: each pose bone's rotation mode. end_sites: per joint its tail − head
    for a bone without children, else None.
    """

    bones: tuple
    parents: np.ndarray
    rest: np.ndarray
    offsets: np.ndarray
    free: np.ndarray
    modes: tuple
    end_sites: tuple

    def skeleton(self, moving) -> Skeleton:
        """The Motion skeleton; ``moving``: names of the bones whose location is animated (given
        position channels, as are the roots)."""
        channels = []
        for j, name in enumerate(self.bones):
            rotation = tuple(f"{axis}rotation" for axis in _bvh_order(self.modes[j]))
            positioned = self.parents[j] < 0 or (self.free[j] and name in moving)
            channels.append((POSITION_CHANNELS + rotation) if positioned else rotation)
        return Skeleton(names=self.bones, parents=self.parents.copy(), offsets=self.offsets.copy(),
                        channels=tuple(channels), end_sites=self.end_sites)


def rig_of(obj) -> Rig:
    """The :class:`Rig` of an armature object; StepcliError naming a bone whose pose the Motion
    cannot hold (one that does not inherit its parent's rotation, or whose location is not in its
    own frame). How a bone inherits scale does not matter: every scale is 1 (:func:`motion_of`)."""
    bones = obj.data.bones
    if not len(bones):
        raise StepcliError(f"armature {quoted(obj.name)} has no bones")
    order, stack = [], [b for b in reversed(bones) if b.parent is None]
    while stack:  # depth first, children in Blender's order, without recursion (chains can be long)
        bone = stack.pop()
        order.append(bone)
        stack.extend(reversed(bone.children))
    index = {bone.name: k for k, bone in enumerate(order)}
    for bone in order:
        if bone.parent is not None and not bone.use_inherit_rotation:
            raise StepcliError(f"bone {quoted(bone.name)} does not inherit its parent's rotation: a BVH-style "
                               f"skeleton cannot hold it")
        if not bone.use_local_location and not bone.use_connect:
            raise StepcliError(f"bone {quoted(bone.name)} has its location in the parent's frame "
                               f"(Local Location off)")
    heads = np.array([tuple(bone.head_local) for bone in order])
    parents = np.array([-1 if b.parent is None else index[b.parent.name] for b in order])
    offsets = heads - np.where(parents[:, None] < 0, 0.0, heads[np.maximum(parents, 0)])
    rest = np.array([_xyzw(bone.matrix_local.to_quaternion()) for bone in order])
    has_children = set(int(p) for p in parents if p >= 0)
    ends = tuple(None if k in has_children else np.array(tuple(bone.tail_local)) - heads[k]
                 for k, bone in enumerate(order))
    free = np.array([bone.parent is None or not bone.use_connect for bone in order])
    modes = tuple(obj.pose.bones[bone.name].rotation_mode for bone in order)
    return Rig(tuple(b.name for b in order), parents, quat.normalize(rest), offsets, free, modes, ends)


def frame_time(scene) -> float:
    """Seconds per scene frame."""
    return scene.render.fps_base / scene.render.fps


def frames_of(action) -> tuple:
    """(first, last) whole frames of an action's range."""
    start, end = action.frame_range
    return int(round(start)), int(round(end))


def channels_of(action, obj) -> dict:
    """{(bone, property): [F-curve or None per index]} of the pose-bone channels ``action``
    animates on ``obj`` (:func:`fcurves_of`)."""
    out = {}
    for fc in fcurves_of(action, obj):
        match = _BONE_PATH.match(fc.data_path)
        if match is None:
            continue
        name, prop = re.sub(r"\\(.)", r"\1", match.group(1)), match.group(2)
        if 0 <= fc.array_index < _SIZES[prop]:
            out.setdefault((name, prop), [None] * _SIZES[prop])[fc.array_index] = fc
    return out


def motion_of(obj, action, rig: Rig, skeleton: Skeleton, seconds: float) -> tuple:
    """(Motion, first frame) of ``action`` played on ``obj``: every whole frame of its range,
    joints as ``rig`` orders them; StepcliError when it animates none of the bones, or naming the
    bone and frame of a scale the Motion cannot hold."""
    channels = channels_of(action, obj)
    if not any(name in rig.bones for name, _ in channels):
        raise StepcliError(f"action {quoted(action.name)} animates no bone of armature {quoted(obj.name)}")
    first, last = frames_of(action)
    frames = np.arange(first, last + 1, dtype=float)
    count = len(rig.bones)
    rotations = np.empty((len(frames), count, 4))
    translations = np.empty((len(frames), count, 3))
    for j, name in enumerate(rig.bones):
        scale = _sampled(channels, name, "scale", frames)
        bad = np.abs(scale - 1.0) > SCALE_TOLERANCE
        if bad.any():
            f, axis = np.argwhere(bad)[0]
            raise StepcliError(f"action {quoted(action.name)}: bone {quoted(name)} is scaled "
                               f"({scale[f, axis]:.6g} along {'XYZ'[axis]}) at frame {int(frames[f])}: a Motion "
                               f"holds no scale")
        basis = _basis_rotation(channels, name, rig.modes[j], frames)
        rotations[:, j] = quat.mul(rig.rest[j], quat.mul_inv(basis, rig.rest[j]))
        translations[:, j] = rig.offsets[j]
        if rig.free[j]:
            translations[:, j] += quat.rotate(rig.rest[j], _sampled(channels, name, "location", frames))
    return Motion(skeleton, quat.normalize(rotations), translations, seconds), first


def moving_bones(obj, actions) -> set:
    """Names of the bones whose location any of ``actions`` animates."""
    return {name for action in actions for (name, prop) in channels_of(action, obj) if prop == "location"}


def basis_keys(motion: Motion, rig: Rig) -> dict:
    """{(bone, property): (F, n) values} of the channels that pose ``motion`` on the rig: each
    bone's rotation in its rotation mode (Euler angles continuous from frame to frame, quaternions
    in one hemisphere), and the location of the joints with position channels."""
    out = {}
    for j, name in enumerate(rig.bones):
        basis = quat.normalize(quat.inv_mul(rig.rest[j], quat.mul(motion.rotations[:, j], rig.rest[j])))
        mode = rig.modes[j]
        if mode in EULER_MODES:
            out[(name, "rotation_euler")] = _continuous_euler(basis, mode)
        elif mode == "AXIS_ANGLE":
            out[(name, "rotation_axis_angle")] = _axis_angle(_one_hemisphere(basis))
        else:
            out[(name, "rotation_quaternion")] = _wxyz(_one_hemisphere(basis))
        if motion.skeleton.has_position(j) and rig.free[j]:
            out[(name, "location")] = quat.inv_rotate(rig.rest[j], motion.translations[:, j] - rig.offsets[j])
    return out


def fcurves_of(action, obj):
    """The F-curves of ``action`` that animate ``obj``: since Blender 4.4 those of the action's
    slot for it (the one ``obj`` last used, else the action's first object slot), before it the
    action's own list."""
    if not hasattr(action, "slots"):
        return list(action.fcurves)
    slot = slot_for(action, obj)
    if slot is None:
        return []
    from bpy_extras import anim_utils

    bag = anim_utils.action_get_channelbag_for_slot(action, slot)
    return [] if bag is None else list(bag.fcurves)


def slot_for(action, obj):
    """The slot of ``action`` (Blender 4.4+) for ``obj``, or None when it has none for objects."""
    used = getattr(obj.animation_data, "last_slot_identifier", "") if obj.animation_data else ""
    slots = [s for s in action.slots if s.target_id_type == "OBJECT"]
    for slot in slots:
        if slot.identifier == used:
            return slot
    return slots[0] if slots else None


def write_action(action, obj, keys: dict, first: int) -> None:
    """Fill the new, empty ``action`` with ``keys`` (:func:`basis_keys`), a linear key on every
    frame from ``first``, grouped by bone as Blender's own tools group them (since Blender 4.4 in
    a slot for ``obj``)."""
    if hasattr(action, "slots"):
        from bpy_extras import anim_utils

        slot = action.slots.new(id_type="OBJECT", name=obj.name)
        curves, group = anim_utils.action_ensure_channelbag_for_slot(action, slot).fcurves, "group_name"
    else:
        curves, group = action.fcurves, "action_group"
    for (name, prop), values in keys.items():
        path = f'pose.bones["{_escaped(name)}"].{prop}'
        frames = np.arange(first, first + len(values), dtype=float)
        for index in range(values.shape[1]):
            fc = curves.new(data_path=path, index=index, **{group: name})
            fc.keyframe_points.add(len(values))
            fc.keyframe_points.foreach_set("co", np.column_stack([frames, values[:, index]]).ravel())
            for point in fc.keyframe_points:
                point.interpolation = "LINEAR"
            fc.update()


def _sampled(channels: dict, name: str, prop: str, frames: np.ndarray) -> np.ndarray:
    """(F, n) values of a bone's channel at ``frames``; an index the action does not animate is at rest."""
    curves = channels.get((name, prop), [None] * _SIZES[prop])
    return np.column_stack([np.full(len(frames), rest) if fc is None else [fc.evaluate(f) for f in frames]
                            for fc, rest in zip(curves, _REST[prop])])


def _basis_rotation(channels: dict, name: str, mode: str, frames: np.ndarray) -> np.ndarray:
    """(F, 4) rotation channels of a bone as Blender evaluates them in its rotation mode, (x, y, z, w)."""
    if mode in EULER_MODES:
        # Blender's Euler "XYZ" turns about X first (R = Rz Ry Rx): BVH's intrinsic "ZYX".
        angles = np.degrees(_sampled(channels, name, "rotation_euler", frames))
        order = mode[::-1]
        return quat.from_euler(order, angles[:, ["XYZ".index(a) for a in order]])
    if mode == "AXIS_ANGLE":
        values = _sampled(channels, name, "rotation_axis_angle", frames)
        axis = values[:, 1:]
        length = np.linalg.norm(axis, axis=-1, keepdims=True)
        axis = np.where(length > 0, axis / np.where(length > 0, length, 1.0), [0.0, 1.0, 0.0])
        half = 0.5 * values[:, :1]
        return np.column_stack([axis * np.sin(half), np.cos(half)])
    values = _sampled(channels, name, "rotation_quaternion", frames)
    if (np.linalg.norm(values, axis=-1) == 0).any():  # Blender poses a zero quaternion as the identity
        values = np.where(np.linalg.norm(values, axis=-1, keepdims=True) == 0, _REST["rotation_quaternion"], values)
    return quat.normalize(values[:, [1, 2, 3, 0]])


def _continuous_euler(q: np.ndarray, mode: str) -> np.ndarray:
    """(F, 3) Euler angles (radians, Blender's X, Y, Z) of rotations ``q`` (F, 4) in ``mode``, each
    frame's the triple nearest the one before (Blender's ``to_euler(mode, compat)``)."""
    from mathutils import Quaternion

    out, previous = [], None
    for x, y, z, w in q:
        rotation = Quaternion((w, x, y, z))
        euler = rotation.to_euler(mode) if previous is None else rotation.to_euler(mode, previous)
        out.append(tuple(euler))
        previous = euler
    return np.array(out)


def _one_hemisphere(q: np.ndarray) -> np.ndarray:
    """Quaternions ``q`` (F, 4) with each frame's sign the one nearer the frame before."""
    signs = np.ones(len(q))
    if len(q) > 1:
        flips = np.einsum("fi,fi->f", q[1:], q[:-1]) < 0
        signs[1:] = np.where(np.cumsum(flips) % 2, -1.0, 1.0)
    return q * signs[:, None]


def _axis_angle(q: np.ndarray) -> np.ndarray:
    """(F, 4) Blender axis-angle (angle, x, y, z) of rotations ``q``."""
    angle = 2.0 * np.arctan2(np.linalg.norm(q[:, :3], axis=-1), q[:, 3])
    length = np.linalg.norm(q[:, :3], axis=-1, keepdims=True)
    axis = np.where(length > 0, q[:, :3] / np.where(length > 0, length, 1.0), [0.0, 1.0, 0.0])
    return np.column_stack([angle, axis])


def _bvh_order(mode: str) -> str:
    """The BVH channel order of a rotation mode (quaternions and axis-angle: ZXY, as most BVH files)."""
    return mode[::-1] if mode in EULER_MODES else "ZXY"


def _xyzw(q) -> tuple:
    return (q.x, q.y, q.z, q.w)


def _wxyz(q: np.ndarray) -> np.ndarray:
    return q[:, [3, 0, 1, 2]]


def _escaped(name: str) -> str:
    return name.replace("\\", "\\\\").replace('"', '\\"')

