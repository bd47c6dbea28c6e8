"""Forward kinematics: hand-worked chains, and world positions against bvhio."""

import bvhio
import numpy as np
import pytest

from tests.conftest import mocap_file, two_joint_bvh
from stepcli.body import kinematics, quat
from stepcli.io import bvh

# The smallest clip of each source (bvhio's hierarchy reader takes about a
# second per megabyte).
ONE_PER_SOURCE = [
    "lafan1/fallAndGetUp1_subject5_sidesteps.bvh",
    "bandai/dataset-2_raise-up-both-hands_normal_001.bvh",
    "cmu/131_01.bvh",
    "reactidle/003_genuine.bvh",
]
FRAMES_CHECKED = 12
# bvhio computes in float32 (PyGLM vec3/quat), so its own error grows with the
# clip's extent: on these clips it reaches 8.4e-5 cm (LAFAN1, ~500 cm extent),
# and on larger Bandai clips 1.1e-4 cm. Our FK is float64 throughout.
TOLERANCE = 1e-4


def test_chain_hand_worked():
    """Root at (1, 2, 3) turned 90 deg about Z; child offset (1, 0, 0) lands at
    (1, 3, 3); grandchild offset (0, 2, 0) under a child turned 90 deg about X
    lands at (1, 3, 5)."""
    parents = np.array([-1, 0, 1])
    z90 = quat.from_euler("ZXY", np.array([90.0, 0.0, 0.0]))
    x90 = quat.from_euler("ZXY", np.array([0.0, 90.0, 0.0]))
    rotations = np.stack([z90, x90, quat.IDENTITY])
    translations = np.array([[1.0, 2.0, 3.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    world_rot, world_pos = kinematics.forward(parents, rotations, translations)
    assert np.allclose(world_pos, [[1, 2, 3], [1, 3, 3], [1, 3, 5]], atol=1e-12)
    # The grandchild's world frame maps its local y axis to world z (x90), turned by z90: still z.
    assert np.allclose(quat.rotate(world_rot[2], np.array([0.0, 1.0, 0.0])), [0, 0, 1], atol=1e-12)


def test_forward_broadcasts_over_leading_axes():
    rng = np.random.default_rng(0)
    parents = np.array([-1, 0, 1, 1])
    rotations = quat.normalize(rng.normal(size=(2, 5, 4, 4)))
    translations = rng.normal(size=(2, 5, 4, 3))
    _, batched = kinematics.forward(parents, rotations, translations)
    _, single = kinematics.forward(parents, rotations[1, 3], translations[1, 3])
    assert np.allclose(batched[1, 3], single, atol=1e-14)


@pytest.mark.parametrize("relative", ONE_PER_SOURCE)
def test_world_positions_match_bvhio(relative):
    path = mocap_file(relative)
    motion = bvh.read(path)
    _, ours = kinematics.motion_forward(motion)
    root = bvhio.readAsHierarchy(str(path))
    joints = [j for j, _, _ in root.layout()]
    assert [j.Name for j in joints] == list(motion.skeleton.names)
    worst = 0.0
    for f in np.linspace(0, motion.num_frames - 1, FRAMES_CHECKED).round().astype(int):
        root.loadPose(int(f))
        theirs = np.array([tuple(j.PositionWorld) for j in joints])
        worst = max(worst, np.abs(theirs - ours[f]).max())
    assert worst < TOLERANCE


def test_end_sites_follow_their_joint():
    """An End Site sits at its joint's world position plus the joint's world
    rotation applied to the End Site offset; with identity rotations, plainly
    at the sum of offsets along the chain."""
    text = two_joint_bvh("1 2 3 0 0 0 0 0 0\n0 0 0 0 0 0 -90 0 0", 0.5)
    motion = bvh.parse(text)
    ends = kinematics.end_site_positions(motion)
    assert list(ends) == [1]
    assert np.allclose(ends[1][0], [1, 17, 3], atol=1e-12)
    # Frame 1: B turned -90 deg about Z sends its local +y to world +x.
    assert np.allclose(ends[1][1], [5, 10, 0], atol=1e-12)


@pytest.mark.parametrize("relative", ONE_PER_SOURCE)
def test_to_local_inverts_forward_on_real_captures(relative):
    motion = bvh.read(mocap_file(relative)).frames(slice(0, 50))
    parents = motion.skeleton.parents
    world_rot, world_pos = kinematics.motion_forward(motion)
    rot, trans = kinematics.to_local(parents, world_rot, world_pos)
    again_rot, again_pos = kinematics.forward(parents, rot, trans)
    assert np.allclose(trans, motion.translations, atol=1e-9 * np.abs(motion.translations).max())
    assert np.allclose(np.abs(np.sum(rot * motion.rotations, axis=-1)), 1.0, atol=1e-12)
    assert np.allclose(again_pos, world_pos, atol=1e-9 * np.abs(world_pos).max())


def test_forward_joints_recomputes_a_subtree_as_full_forward_kinematics_does():
    motion = bvh.read(mocap_file(ONE_PER_SOURCE[2]))
    parents = motion.skeleton.parents
    rot, trans = motion.rotations[:40].copy(), motion.translations[:40]
    world_rot, world_pos = kinematics.forward(parents, rot, trans)
    leg = np.flatnonzero(kinematics.subtree(parents, motion.skeleton.index("LHipJoint")))
    rng = np.random.default_rng(0)
    rot[:, leg] = quat.normalize(rng.normal(size=rot[:, leg].shape))
    expected = kinematics.forward(parents, rot, trans)
    kinematics.forward_joints(parents, rot, trans, world_rot, world_pos, leg)
    assert np.array_equal(world_rot, expected[0]) and np.array_equal(world_pos, expected[1])


def test_one_pose_equals_the_batched_forward_kinematics_to_the_bit():
    motion = bvh.read(mocap_file(ONE_PER_SOURCE[2]))
    parents = motion.skeleton.parents
    batched = kinematics.forward(parents, motion.rotations[:50], motion.translations[:50])
    for frame in (0, 17, 49):
        one = kinematics.forward(parents, motion.rotations[frame], motion.translations[frame])
        assert np.array_equal(one[0], batched[0][frame]) and np.array_equal(one[1], batched[1][frame])
    ankle = motion.skeleton.index("LeftAnkle")
    part = kinematics.forward(parents, motion.rotations[0], motion.translations[0], (ankle,))
    assert np.array_equal(part[1][ankle], batched[1][0, ankle])
    assert np.isnan(part[1][motion.skeleton.index("RightAnkle")]).all()
