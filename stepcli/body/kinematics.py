"""Batched forward kinematics: local joint transforms to world transforms.

World frame is the file's own (its up axis, its units); every function
broadcasts over leading (frame) axes.
"""

import numpy as np

from . import quat


def forward(parents: np.ndarray, rotations: np.ndarray, translations: np.ndarray):
    """World rotations (..., J, 4) and positions (..., J, 3) of every joint.

    ``rotations`` (..., J, 4) and ``translations`` (..., J, 3) are local, in
    each joint's parent frame; joints come parents first, so one pass over the
    joints suffices (each step vectorised over all frames).
    """
    world_rot = np.empty_like(rotations)
    world_pos = np.empty_like(translations)
    for j, p in enumerate(parents):
        if p < 0:
            world_rot[..., j, :] = rotations[..., j, :]
            world_pos[..., j, :] = translations[..., j, :]
        else:
            world_rot[..., j, :] = quat.mul(world_rot[..., p, :], rotations[..., j, :])
            world_pos[..., j, :] = world_pos[..., p, :] + quat.rotate(
                world_rot[..., p, :], translations[..., j, :]
            )
    return world_rot, world_pos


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


def motion_forward(motion):
    """World rotations (F, J, 4) and positions (F, J, 3) of a Motion, file units."""
    return forward(motion.skeleton.parents, motion.rotations, motion.translations)


def end_site_positions(motion, world_rot=None, world_pos=None) -> dict:
    """World positions (F, 3) of each End Site, keyed by its joint index."""
    if world_rot is None:
        world_rot, world_pos = motion_forward(motion)
    return {
        j: world_pos[:, j] + quat.rotate(world_rot[:, j], np.asarray(off, float))
        for j, off in enumerate(motion.skeleton.end_sites)
        if off is not None
    }
