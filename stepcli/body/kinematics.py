"""Batched forward kinematics: local joint transforms to world transforms.

World frame is the file's own (its up axis, its units); every function
broadcasts over leading (frame) axes.
"""

import functools

import numpy as np

from . import quat


def forward(parents: np.ndarray, rotations: np.ndarray, translations: np.ndarray, joints=None):
    """World rotations (..., J, 4) and positions (..., J, 3) of every joint.

    ``rotations`` (..., J, 4) and ``translations`` (..., J, 3) are local, in
    each joint's parent frame; joints come parents first. With ``joints`` (joint
    indices), only those and their ancestors are computed; the rest are NaN.
    """
    key = tuple(np.asarray(parents).tolist())
    if joints is not None:
        joints = _with_ancestors(key, tuple(sorted({int(j) for j in joints})))
    rotations, translations = np.asarray(rotations), np.asarray(translations)
    if rotations.ndim == 3 and rotations.strides[0] == 0 and translations.strides[0] == 0 and len(rotations) > 1:
        # One pose held still (broadcast over frames): its forward kinematics, on every frame.
        world_rot, world_pos = np.empty_like(rotations), np.empty_like(translations)
        world_rot[...], world_pos[...] = forward(key, rotations[0], translations[0], joints)
        return world_rot, world_pos
    poses = int(np.prod(np.shape(rotations)[:-2]))
    if poses <= FEW_POSES:  # a pose or a few: plain floats, a pose at a time
        rot = np.reshape(rotations, (poses,) + np.shape(rotations)[-2:])
        trans = np.reshape(translations, (poses,) + np.shape(translations)[-2:])
        worlds = [_forward_pose(key, r, t, joints) for r, t in zip(rot, trans)]
        shape_rot, shape_pos = np.shape(rotations), np.shape(translations)
        if not worlds:
            return np.empty(shape_rot), np.empty(shape_pos)
        return (np.reshape([w[0] for w in worlds], shape_rot), np.reshape([w[1] for w in worlds], shape_pos))
    world_rot = np.empty_like(rotations)
    world_pos = np.empty_like(translations)
    if joints is not None:
        world_rot.fill(np.nan)
        world_pos.fill(np.nan)
    roots, levels = _levels(key, joints)
    world_rot[..., roots, :] = rotations[..., roots, :]
    world_pos[..., roots, :] = translations[..., roots, :]
    _descend(levels, rotations, translations, world_rot, world_pos)
    return world_rot, world_pos


FEW_POSES = 6  # up to this many poses, forward kinematics in plain floats is the faster


def _forward_pose(parents: tuple, rotations, translations, joints):
    """:func:`forward` of one pose, (J, 4) and (J, 3), in plain floats: for a pose or
    a few numpy's per-call cost is several times the arithmetic. The same formulas
    as quat.mul and quat.rotate, term for term, so the same bits."""
    rot, trans = np.asarray(rotations).tolist(), np.asarray(translations).tolist()
    count = len(parents)
    world_rot, world_pos = [[np.nan] * 4] * count, [[np.nan] * 3] * count
    for j in range(count) if joints is None else joints:
        p = parents[j]
        if p < 0:
            world_rot[j], world_pos[j] = rot[j], trans[j]
            continue
        ax, ay, az, aw = world_rot[p]
        bx, by, bz, bw = rot[j]
        world_rot[j] = [aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                        aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz]
        vx, vy, vz = trans[j]
        tx, ty, tz = 2.0 * (ay * vz - az * vy), 2.0 * (az * vx - ax * vz), 2.0 * (ax * vy - ay * vx)
        px, py, pz = world_pos[p]
        world_pos[j] = [px + (vx + aw * tx + (ay * tz - az * ty)), py + (vy + aw * ty + (az * tx - ax * tz)),
                        pz + (vz + aw * tz + (ax * ty - ay * tx))]
    return np.array(world_rot, dtype=float), np.array(world_pos, dtype=float)


def forward_joints(parents, rotations, translations, world_rot, world_pos, joints) -> None:
    """Recompute, in place, the world transforms (``world_rot`` (..., J, 4),
    ``world_pos`` (..., J, 3)) of ``joints`` (none a root) from the local
    ``rotations`` and ``translations`` and their parents' world transforms: the
    joints a local change moves (say a leg below its hip), when every other
    joint's world transform is known already."""
    _, levels = _levels(tuple(np.asarray(parents).tolist()), tuple(int(j) for j in joints))
    _descend(levels, rotations, translations, world_rot, world_pos)


def _descend(levels, rotations, translations, world_rot, world_pos) -> None:
    # One step per depth of the hierarchy, each over all its joints and frames
    # at once: numpy's per-call cost, not the arithmetic, is what FK pays for on
    # these small arrays, and a skeleton is 3-4 times shallower than it has joints.
    for joints, parents in levels:
        parent_rot = world_rot[..., parents, :]
        world_rot[..., joints, :] = quat.mul(parent_rot, rotations[..., joints, :])
        world_pos[..., joints, :] = world_pos[..., parents, :] + quat.rotate(parent_rot, translations[..., joints, :])


@functools.lru_cache(maxsize=256)
def _levels(parents: tuple, joints: tuple | None) -> tuple:
    """(roots, [(joints, their parents), ...] by increasing depth): the roots and the
    non-root joints of the hierarchy (or of those in ``joints``), grouped by depth."""
    depth = []
    for p in parents:
        depth.append(0 if p < 0 else depth[p] + 1)
    wanted = range(len(parents)) if joints is None else joints
    groups = {}
    for j in wanted:
        groups.setdefault(depth[j], []).append(j)
    roots = np.array(groups.pop(0, []), dtype=int)
    return roots, [(np.array(js), np.array([parents[j] for j in js])) for _, js in sorted(groups.items())]


@functools.lru_cache(maxsize=256)
def _with_ancestors(parents: tuple, joints: tuple) -> tuple:
    """``joints`` and all their ancestors, in order."""
    found = set()
    for j in joints:
        while j >= 0 and j not in found:
            found.add(j)
            j = parents[j]
    return tuple(sorted(found))


def to_local(parents: np.ndarray, world_rot: np.ndarray, world_pos: np.ndarray):
    """Local rotations (..., J, 4) and translations (..., J, 3) from world ones: the inverse of :func:`forward`."""
    rot = np.array(world_rot, copy=True)
    trans = np.array(world_pos, copy=True)
    for j, p in enumerate(parents):
        if p >= 0:
            rot[..., j, :] = quat.inv_mul(world_rot[..., p, :], world_rot[..., j, :])
            trans[..., j, :] = quat.inv_rotate(world_rot[..., p, :], world_pos[..., j, :] - world_pos[..., p, :])
    return rot, trans


def subtree(parents: np.ndarray, joint: int) -> np.ndarray:
    """(J,) bool: ``joint`` and every joint below it (joints come parents first)."""
    inside = np.zeros(len(parents), dtype=bool)
    inside[joint] = True
    for j, p in enumerate(parents):
        if p >= 0 and inside[p]:
            inside[j] = True
    return inside


def motion_forward(motion, joints=None):
    """World rotations (F, J, 4) and positions (F, J, 3) of a Motion, file units
    (of ``joints`` and their ancestors only, the rest NaN, when given)."""
    return forward(motion.skeleton.parents, motion.rotations, motion.translations, joints)


def end_site_positions(motion, world_rot=None, world_pos=None) -> dict:
    """World positions (F, 3) of each End Site, keyed by its joint index."""
    if world_rot is None:
        world_rot, world_pos = motion_forward(motion)
    return {
        j: world_pos[:, j] + quat.rotate(world_rot[:, j], np.asarray(off, float))
        for j, off in enumerate(motion.skeleton.end_sites)
        if off is not None
    }
