"""Left/right mirroring: partners by name, an exact involution, and world
positions that are the reflection of the partner joints'."""

import numpy as np
import pytest

from tests.conftest import SAMPLES, mocap_file
from stepcli import io
from stepcli.body import kinematics
from stepcli.body.mirror import mirror, partners, world_normal
from stepcli.body.skeleton import find_body
from stepcli.errors import StepcliError


def test_partners_swap_every_naming_style():
    names = ["Hips", "LeftFoot", "RightFoot", "Foot_L", "Foot_R", "thigh.L", "thigh.R",
             "LHipJoint", "RHipJoint", "mixamorig:LeftArm", "mixamorig:RightArm", "Spine",
             "lhand", "rhand", "root"]
    swap = partners(names)
    got = {names[j]: names[k] for j, k in enumerate(swap)}
    assert got["LeftFoot"] == "RightFoot" and got["RightFoot"] == "LeftFoot"
    assert got["Foot_L"] == "Foot_R" and got["thigh.R"] == "thigh.L"
    assert got["LHipJoint"] == "RHipJoint" and got["mixamorig:RightArm"] == "mixamorig:LeftArm"
    assert got["lhand"] == "rhand" and got["rhand"] == "lhand"
    assert got["Hips"] == "Hips" and got["Spine"] == "Spine" and got["root"] == "root"
    assert np.array_equal(swap[swap], np.arange(len(names)))


def test_partner_missing_is_an_error():
    with pytest.raises(StepcliError, match="LeftHand"):
        partners(["Hips", "LeftHand"])


def _check_mirror(motion):
    body = find_body(motion)
    once = mirror(motion, body)
    twice = mirror(once, find_body(once))
    # Rotations are equal up to the quaternion sign.
    dots = np.abs(np.sum(twice.rotations * motion.rotations, axis=-1))
    assert np.max(np.abs(dots - 1.0)) < 1e-9
    assert np.max(np.abs(twice.translations - motion.translations)) < 1e-9
    assert np.max(np.abs(twice.skeleton.offsets - motion.skeleton.offsets)) < 1e-9
    assert once.skeleton.signature() == motion.skeleton.signature()

    _, pos = kinematics.motion_forward(motion)
    _, mpos = kinematics.motion_forward(once)
    normal = world_normal(motion, body)
    centre = motion.translations[0, 0]
    for side, other in (("left", "right"), ("right", "left")):
        original = pos[:, body.legs[other].ankle]
        reflected = original - 2.0 * ((original - centre) @ normal)[:, None] * normal
        # FK sums many products: 1e-7 file units is far below a micrometre.
        assert np.max(np.abs(mpos[:, body.legs[side].ankle] - reflected)) < 1e-7
    # The mirror is a reflection, not a rotation: the left foot ends up where
    # the right one was, on the other side of the plane, and heights keep.
    up = body.up_axis
    assert np.allclose(mpos[..., up], pos[:, partners(motion.skeleton.names)][..., up], atol=1e-7)


@pytest.mark.parametrize("name", ["reactidle_000_a.bvh", "cmu_131_01_start.bvh"])
def test_mirror_on_samples(name):
    _check_mirror(io.load(SAMPLES / name))


@pytest.mark.parametrize("relative", ["lafan1/push1_subject2.bvh", "bandai/dataset-1_call_normal_002.bvh"])
def test_mirror_on_rest_poses_facing_elsewhere(relative):
    # LAFAN1's rest hips lie along z and Bandai's along y: the local mirror
    # plane is not the world's, which a single reflection would get wrong.
    _check_mirror(io.load(mocap_file(relative)).frames(slice(0, 120)))
