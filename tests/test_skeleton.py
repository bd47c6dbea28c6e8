"""Body mapping: legs, arms, spine and head by name and hierarchy; up axis; units.

Also holds the synthetic skeletons the other body-model tests import
(``mixamo_tpose``, ``reoriented``), which need no captures.
"""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.conftest import mocap_file, mocap_params
from stepcli import io
from stepcli.body import skeleton
from stepcli.body.motion import Motion, Skeleton
from stepcli.errors import StepcliError

ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
JOINT_CHANNELS = ("Zrotation", "Xrotation", "Yrotation")


def mixamo_tpose(frames: int = 3, prefix: str = "mixamorig:", legs_only: bool = False) -> Motion:
    """A left-right symmetric Mixamo-named T-pose, Y up, cm, facing +Z, left = +X.

    Returned as a Motion whose every frame is the rest pose, pelvis 100 cm up.
    """
    rows = []  # (name, parent name, offset, end site)

    def add(name, parent, offset, end=None):
        rows.append((prefix + name, None if parent is None else prefix + parent, offset, end))

    add("Hips", None, (0.0, 100.0, 0.0))
    for side, sx in (("Left", 1.0), ("Right", -1.0)):
        add(f"{side}UpLeg", "Hips", (9.0 * sx, -6.0, 0.0))
        add(f"{side}Leg", f"{side}UpLeg", (0.0, -44.0, 0.0))
        add(f"{side}Foot", f"{side}Leg", (0.0, -42.0, 0.0))
        add(f"{side}ToeBase", f"{side}Foot", (0.0, -6.0, 14.0), end=(0.0, 0.0, 6.0))
    if not legs_only:
        add("Spine", "Hips", (0.0, 10.0, 0.0))
        add("Spine1", "Spine", (0.0, 12.0, 0.0))
        add("Spine2", "Spine1", (0.0, 12.0, 0.0))
        add("Neck", "Spine2", (0.0, 18.0, 0.0))
        add("Head", "Neck", (0.0, 10.0, 0.0), end=(0.0, 18.0, 0.0))
        for side, sx in (("Left", 1.0), ("Right", -1.0)):
            add(f"{side}Shoulder", "Spine2", (5.0 * sx, 14.0, 0.0))
            add(f"{side}Arm", f"{side}Shoulder", (12.0 * sx, 0.0, 0.0))
            add(f"{side}ForeArm", f"{side}Arm", (28.0 * sx, 0.0, 0.0))
            add(f"{side}Hand", f"{side}ForeArm", (25.0 * sx, 0.0, 0.0), end=(18.0 * sx, 0.0, 0.0))
    names = tuple(r[0] for r in rows)
    parents = np.array([-1 if r[1] is None else names.index(r[1]) for r in rows])
    offsets = np.array([r[2] for r in rows], dtype=float)
    skeleton = Skeleton(
        names=names,
        parents=parents,
        offsets=offsets,
        channels=tuple(ROOT_CHANNELS if p < 0 else JOINT_CHANNELS for p in parents),
        end_sites=tuple(None if r[3] is None else np.array(r[3], dtype=float) for r in rows),
    )
    rotations = np.tile([0.0, 0.0, 0.0, 1.0], (frames, len(names), 1))
    translations = np.tile(offsets, (frames, 1, 1))
    return Motion(skeleton, rotations, translations, 1.0 / 30.0)


def reoriented(motion: Motion, rotation: Rotation, scale: float = 1.0, shift=(0.0, 0.0, 0.0)) -> Motion:
    """The same performance turned by ``rotation`` about the world origin, scaled
    by ``scale`` and shifted by ``shift`` (world, new units): root rotation and
    translation change, all offsets scale."""
    rot = motion.rotations.copy()
    trans = motion.translations * scale
    roots = np.flatnonzero(motion.skeleton.parents < 0)
    for r in roots:
        rot[:, r] = (rotation * Rotation.from_quat(rot[:, r])).as_quat()
        trans[:, r] = rotation.apply(trans[:, r]) + np.asarray(shift)
    skeleton = Skeleton(
        names=motion.skeleton.names,
        parents=motion.skeleton.parents,
        offsets=motion.skeleton.offsets * scale,
        channels=motion.skeleton.channels,
        end_sites=tuple(None if e is None else e * scale for e in motion.skeleton.end_sites),
    )
    return Motion(skeleton, rot, trans, motion.frame_time)


# Source file -> (pelvis, left ankle, left toe, right ankle, unit, head, left wrist or None).
SHARED = {
    "lafan1/push1_subject2.bvh": ("Hips", "LeftFoot", "LeftToe", "RightFoot", "cm", "Head", "LeftHand"),
    "bandai/dataset-1_bow_active_001.bvh": ("Hips", "Foot_L", "Toes_L", "Foot_R", "cm", "Head", "Hand_L"),
    "cmu/131_01.bvh": ("Hips", "LeftAnkle", "LeftToe", "RightAnkle", "unknown", "Head", "LeftWrist"),
    "reactidle/000_genuine.bvh": ("pelvis", "foot.L", None, "foot.R", "m", "face", None),
}


@pytest.mark.parametrize("relative", sorted(SHARED))
def test_shared_skeletons_are_mapped(relative):
    motion = io.load(mocap_file(relative))
    body = skeleton.find_body(motion)
    names = motion.skeleton.names
    pelvis, l_ankle, l_toe, r_ankle, unit, head, l_wrist = SHARED[relative]
    assert names[body.pelvis] == pelvis
    assert names[body.legs["left"].ankle] == l_ankle
    assert names[body.legs["right"].ankle] == r_ankle
    assert (None if body.legs["left"].toe is None else names[body.legs["left"].toe]) == l_toe
    leg = body.legs["left"]
    assert motion.skeleton.parents[leg.ankle] == leg.knee and motion.skeleton.parents[leg.knee] == leg.hip
    assert body.up_axis == 1
    assert body.unit == unit
    assert 0.55 < body.leg_length * body.metres_per_unit < 1.0  # ReActIdle's avatar is small: 0.62 m
    assert names[body.head] == head
    arm = body.arms["left"]
    assert (None if arm.wrist is None else names[arm.wrist]) == l_wrist
    assert body.spine[0] == body.pelvis
    assert body.spine[-1] == int(np.intersect1d(
        skeleton._ancestors(motion.skeleton, body.arms["left"].shoulder),
        skeleton._ancestors(motion.skeleton, body.arms["right"].shoulder),
    ).max())


# Per source: (hip, knee, ankle, toe) of the left leg, and the unit, as found before the shape-based search.
BY_SOURCE = {
    "lafan1": (("LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToe"), "cm"),
    "bandai": (("UpperLeg_L", "LowerLeg_L", "Foot_L", "Toes_L"), "cm"),
    "cmu": (("LeftHip", "LeftKnee", "LeftAnkle", "LeftToe"), "unknown"),
    "reactidle": (("thigh.L", "shin.L", "foot.L", None), "m"),
}


@pytest.mark.parametrize("path", mocap_params())
def test_every_shared_capture_keeps_its_joints_and_unit(path):
    motion = io.load(path)
    body = skeleton.find_body(motion)
    names = motion.skeleton.names
    want, unit = BY_SOURCE[path.parent.name]
    leg = body.legs["left"]
    assert tuple(None if j is None else names[j] for j in (leg.hip, leg.knee, leg.ankle, leg.toe)) == want
    right = body.legs["right"]
    assert names[right.ankle] == want[2].replace("Left", "Right").replace("_L", "_R").replace(".L", ".R")
    assert (body.unit, body.up_axis, leg.thigh, leg.shin) == (unit, 1, (), ())
    if unit == "unknown":  # CMU: a typical 0.85 m leg, as before
        assert body.metres_per_unit == pytest.approx(skeleton.TYPICAL_LEG_M / body.leg_length)


def test_cmu_unit_is_inferred_near_the_cgspeed_scale():
    motion = io.load(mocap_file("cmu/131_01.bvh"))
    body = skeleton.find_body(motion)
    # The cgspeed conversion uses 1 unit = 5.644 cm; a typical leg length puts it within 10 %.
    assert body.unit == "unknown"
    assert 0.05 < body.metres_per_unit < 0.065


def test_units_override():
    motion = mixamo_tpose()
    assert skeleton.find_body(motion).unit == "cm"
    body = skeleton.find_body(motion, units="m")
    assert (body.unit, body.metres_per_unit) == ("m", 1.0)
    body = skeleton.find_body(motion, units="0.05644")
    assert (body.unit, body.metres_per_unit) == ("custom", 0.05644)
    with pytest.raises(StepcliError) as e:
        skeleton.find_body(motion, units="furlong")
    assert e.value.exit_code == 2


def test_mixamo_names_and_symmetric_sides():
    motion = mixamo_tpose()
    body = skeleton.find_body(motion)
    names = motion.skeleton.names
    for side, word in (("left", "Left"), ("right", "Right")):
        leg, arm = body.legs[side], body.arms[side]
        assert [names[j] for j in (leg.hip, leg.knee, leg.ankle, leg.toe)] == [
            f"mixamorig:{word}{p}" for p in ("UpLeg", "Leg", "Foot", "ToeBase")
        ]
        assert [names[j] for j in (arm.shoulder, arm.elbow, arm.wrist)] == [
            f"mixamorig:{word}{p}" for p in ("Arm", "ForeArm", "Hand")
        ]
    assert names[body.head] == "mixamorig:Head"
    assert [names[j] for j in body.spine] == [f"mixamorig:{n}" for n in ("Hips", "Spine", "Spine1", "Spine2")]
    # Thigh 44 + shin 42 cm.
    assert body.leg_length == pytest.approx(86.0)


@pytest.mark.parametrize("axis, rotation", [
    (2, Rotation.from_euler("x", 90, degrees=True)),   # Y up becomes Z up
    (0, Rotation.from_euler("z", -90, degrees=True)),  # Y up becomes X up
])
def test_up_axis_detected_on_rotated_clip(axis, rotation):
    motion = reoriented(io.load(mocap_file("lafan1/pushAndStumble1_subject5_side.bvh")), rotation)
    body = skeleton.find_body(motion)
    assert body.up_axis == axis
    assert body.ground_axes == tuple(a for a in range(3) if a != axis)
    assert skeleton.find_body(motion, up="y").up_axis == 1


def test_joint_map_overrides_and_is_checked(tmp_path):
    motion = mixamo_tpose()
    path = tmp_path / "map.json"
    # Swap the sides on purpose: the map wins over the names.
    path.write_text(json.dumps({"left_ankle": "mixamorig:RightFoot", "right_ankle": "mixamorig:LeftFoot"}))
    body = skeleton.find_body(motion, skeleton.load_joint_map(path))
    assert motion.skeleton.names[body.legs["left"].ankle] == "mixamorig:RightFoot"
    with pytest.raises(StepcliError, match="NoSuchJoint"):
        skeleton.find_body(motion, {"left_ankle": "NoSuchJoint"})
    bad = tmp_path / "bad.json"
    bad.write_text("[1, 2")
    with pytest.raises(StepcliError, match="bad.json"):
        skeleton.load_joint_map(bad)


def test_feet_without_foot_names_are_found_by_shape():
    motion = mixamo_tpose()
    renamed = tuple(n.replace("Foot", "Paw") for n in motion.skeleton.names)
    sk = Skeleton(renamed, motion.skeleton.parents, motion.skeleton.offsets, motion.skeleton.channels,
                  motion.skeleton.end_sites)
    body = skeleton.find_body(Motion(sk, motion.rotations, motion.translations, motion.frame_time))
    assert [renamed[j] for j in (body.legs["left"].ankle, body.legs["right"].ankle)] == [
        "mixamorig:LeftPaw", "mixamorig:RightPaw"]


def test_a_skeleton_without_legs_is_an_error_naming_what_is_missing():
    # A single chain (a tail, a prop): no two chains hang from one joint.
    names = ("Base", "Seg1", "Seg2", "Seg3", "Tip")
    sk = Skeleton(names, np.array([-1, 0, 1, 2, 3]), np.array([[0.0, 1.0, 0.0]] + [[0.0, 0.0, 10.0]] * 4),
                  tuple(ROOT_CHANNELS if k == 0 else JOINT_CHANNELS for k in range(5)))
    motion = Motion(sk, np.tile([0.0, 0.0, 0.0, 1.0], (2, 5, 1)), np.tile(sk.offsets, (2, 1, 1)), 1 / 30)
    with pytest.raises(StepcliError) as e:
        skeleton.find_body(motion)
    message = str(e.value)
    assert "cannot find the legs" in message and "--joint-map" in message and "\n" not in message
    assert skeleton.survey(motion).legs == {}


def test_legs_only_skeleton_has_no_arms_or_head():
    body = skeleton.find_body(mixamo_tpose(legs_only=True))
    assert body.arms == {} and body.head is None and body.spine == (body.pelvis,)


def _fan_or_chain(parents, offsets) -> Motion:
    parents, offsets = np.array(parents), np.array(offsets, float)
    sk = Skeleton(tuple(f"j{k}" for k in range(len(parents))), parents, offsets,
                  tuple(ROOT_CHANNELS if p < 0 else JOINT_CHANNELS for p in parents))
    return Motion(sk, np.tile([0.0, 0.0, 0.0, 1.0], (2, len(parents), 1)), np.tile(offsets, (2, 1, 1)), 1 / 30)


def test_hostile_skeletons_are_searched_in_bounded_work():
    # A 5,000-deep chain and a root with 3,000 leaves: no legs, said in a line; only the lowest
    # LOWEST_TIPS leaves are paired, so the search does not grow with the square of the leaves.
    from stepcli import inspect
    deep = _fan_or_chain([-1] + list(range(4999)), [[0.0, 0.0, 0.0]] + [[0.0, -0.01, 0.001]] * 4999)
    angles = np.arange(3000)
    wide = _fan_or_chain([-1] + [0] * 3000, [[0.0, 1.0, 0.0]] + list(np.stack(
        [np.cos(angles), -0.5 + 1e-4 * angles, np.sin(angles)], axis=1)))
    for motion in (deep, wide):
        found = skeleton.survey(motion)
        assert found.legs == {} and found.problems[0].startswith("cannot find the legs")
    text = inspect.format_text(inspect.inspect_motion(deep, skeleton.survey(deep)))
    tree = text.split("\nhierarchy\n", 1)[1].splitlines()
    assert len(tree) == 5000 and max(len(line) for line in tree) < 80  # the indentation is capped
