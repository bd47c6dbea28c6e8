"""Centre of mass: weights, symmetry, exact translation and rotation, standing poses on real captures."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.conftest import mocap_file
from stepcli import io
from stepcli.body import com, kinematics, quat, skeleton
from tests.test_skeleton import mixamo_tpose
from tools import docfigures

SHARED = ["lafan1/push1_subject2.bvh", "bandai/dataset-1_bow_active_001.bvh", "cmu/131_01.bvh",
          "reactidle/000_genuine.bvh"]


def test_de_leva_masses_sum_to_the_whole_body():
    for sex, total in (("male", 100.0), ("female", 99.99), ("average", 99.995)):
        t = com.table(sex)
        parts = ["head", "trunk"] + [s for s in ("upper_arm", "forearm", "hand", "thigh", "shank", "foot")
                                     for _ in range(2)]
        assert sum(t[p]["mass"] for p in parts) == pytest.approx(total, abs=0.011)
        assert sum(t[p]["mass"] for p in com.TRUNK_PARTS) == pytest.approx(t["trunk"]["mass"], abs=0.011)


def test_trunk_fractions_reproduce_de_levas_whole_trunk_com():
    # The three parts, placed on the hip-to-shoulder line, must put the trunk's
    # COM where de Leva's one-piece trunk (mid-shoulder to mid-hip, 43.10 %
    # from mid-shoulder, male) has it, within a centimetre of a 51.6 cm trunk.
    t = com.table("male")
    f = com.trunk_fractions(t)
    whole = sum(t[p]["mass"] * f[p] for p in com.TRUNK_PARTS) / t["trunk"]["mass"]
    assert abs(whole - (1.0 - 0.4310)) * 515.5 < 10.0
    assert 1.0 < f["head"] < 1.6


@pytest.mark.parametrize("relative", SHARED)
def test_weights_are_positive_and_sum_to_one(relative):
    motion = io.load(mocap_file(relative))
    model = com.segment_model(motion.skeleton, skeleton.find_body(motion))
    total = model.joint_weights.sum() + model.site_weights.sum()
    assert total == pytest.approx(1.0, abs=1e-12)
    assert sum(m for _, m in model.segments) == pytest.approx(100.0)
    # ReActIdle's wrists and toes are End Sites; the others need none.
    assert model.needs_rotations == relative.startswith("reactidle")


def test_symmetric_t_pose_has_com_on_the_mid_sagittal_plane():
    motion = mixamo_tpose()
    body = skeleton.find_body(motion)
    c = com.positions(motion, body)
    assert np.allclose(c[:, 0], 0.0, atol=1e-9)
    # The height worked by hand from de Leva's male table on this geometry:
    # hips 94, knees 50, ankles 8, toes 2 cm up; the trunk runs straight up
    # from mid-hip (94) to mid-shoulder (148), 54 cm; the arms are level at 148.
    # Trunk parts and head at C7-based fractions of the 515.5 mm SJC-MIDH trunk:
    upt = (603.3 - 0.5066 * 242.1) / 515.5
    mpt = (603.3 - 242.1 - 0.4502 * 215.5) / 515.5
    lpt = (603.3 - 242.1 - 215.5 - 0.6115 * 145.7) / 515.5
    head = (603.3 + (1 - 0.5002) * 242.9) / 515.5
    heights = [
        (2 * 14.16, 94 - 0.4095 * 44), (2 * 4.33, 50 - 0.4395 * 42), (2 * 1.37, 8 - 0.4415 * 6),
        (15.96, 94 + 54 * upt), (16.33, 94 + 54 * mpt), (11.17, 94 + 54 * lpt),
        (2 * (2.71 + 1.62 + 0.61), 148.0), (6.94, 94 + 54 * head),
    ]
    expected = sum(m * h for m, h in heights) / sum(m for m, _ in heights)
    assert np.allclose(c[:, 1], expected, atol=1e-9)
    # Forward (z): only the feet reach forward, 0.4415 of the 14 cm to the toes.
    assert np.allclose(c[:, 2], 2 * 1.37 * 0.4415 * 14 / 100.0, atol=1e-9)


def test_legs_only_skeleton_keeps_all_the_mass():
    motion = mixamo_tpose(legs_only=True)
    model = com.segment_model(motion.skeleton, skeleton.find_body(motion))
    assert model.joint_weights.sum() == pytest.approx(1.0)
    names = [n for n, _ in model.segments]
    assert "arms (on upper trunk)" in names and "head (on upper trunk)" in names


@pytest.mark.parametrize("relative", ["lafan1/pushAndStumble1_subject5_side.bvh", "reactidle/000_genuine.bvh"])
def test_moving_the_pose_moves_the_com_exactly(relative):
    motion = io.load(mocap_file(relative)).frames(slice(0, 200))
    body = skeleton.find_body(motion)
    model = com.segment_model(motion.skeleton, body)
    rot, pos = kinematics.motion_forward(motion)
    base = com.from_world(model, pos, rot)
    shift = np.array([123.0, -45.0, 6.5])
    assert np.allclose(com.from_world(model, pos + shift, rot), base + shift, atol=1e-9)
    # Turning every joint about the origin turns the COM the same way.
    turn = Rotation.from_euler("y", 37, degrees=True)
    q = np.broadcast_to(turn.as_quat(), rot.shape)
    turned = com.from_world(model, turn.apply(pos.reshape(-1, 3)).reshape(pos.shape), quat.mul(q, rot))
    assert np.allclose(turned, turn.apply(base), atol=1e-9)
    # Frames are independent: one frame alone gives that frame's COM.
    assert np.allclose(com.from_world(model, pos[17], rot[17]), base[17])


def test_end_site_models_need_rotations():
    motion = io.load(mocap_file("reactidle/000_genuine.bvh")).frames(slice(0, 2))
    model = com.segment_model(motion.skeleton, skeleton.find_body(motion))
    with pytest.raises(ValueError, match="world_rot"):
        com.from_world(model, kinematics.motion_forward(motion)[1])


@pytest.mark.parametrize("relative", docfigures.STANDING)
def test_standing_com_lies_over_the_feet_at_half_height(relative):
    """Quiet standing (docs/com.md's table is the same measure, tools/docfigures.py com-standing)."""
    motion = io.load(mocap_file(relative))
    frames, inside, ratio = docfigures.standing_com(motion, skeleton.find_body(motion))
    assert len(frames) >= 20
    assert inside > 0.95
    if relative.startswith("reactidle"):
        return  # a small avatar whose proportions the stature estimate does not fit
    assert np.all((ratio > 0.50) & (ratio < 0.60))
