"""Skeletons of other tools (tests/data/skeletons, written by tools/skeletons.py): the finder maps each
from its shape, names only as hints; the files and the table in docs/skeletons.md are current."""

import re
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.conftest import ROOT, mocap_file
from tests.test_skeleton import reoriented
from stepcli import api, io
from stepcli.body import kinematics, skeleton
from stepcli.body.motion import Motion
from stepcli.cli import main
from stepcli.errors import StepcliError
from tools import docblocks, skeletons as conventions

CONVENTIONS = {c.key: c for c in conventions.CONVENTIONS}
FBX = [c.key for c in conventions.CONVENTIONS if c.fmt == "fbx"]


def _needs_reader(conv):
    if conv.fmt == "fbx":
        pytest.importorskip("pufbx", reason="pufbx not installed (make fbx): FBX files cannot be read")


def names_of(motion, found) -> dict:
    """{"pelvis": name, "hip.l": name, ...} of a survey, as the conventions list their parts."""
    out = {"pelvis": None if found.pelvis is None else motion.skeleton.names[found.pelvis]}
    for side, s in (("left", "l"), ("right", "r")):
        leg = found.legs.get(side)
        for part in ("hip", "knee", "ankle", "toe"):
            j = None if leg is None else getattr(leg, part)
            out[f"{part}.{s}"] = None if j is None else motion.skeleton.names[j]
    return out


def anonymous(motion) -> Motion:
    """The same clip with every joint called J000, J001 ...: no names to go by."""
    sk = motion.skeleton
    return Motion(replace(sk, names=tuple(f"J{k:03d}" for k in range(sk.num_joints))), motion.rotations,
                  motion.translations, motion.frame_time)


@pytest.mark.parametrize("key", sorted(CONVENTIONS))
def test_each_convention_is_mapped_from_its_file(key):
    conv = CONVENTIONS[key]
    _needs_reader(conv)
    motion = io.load(conv.path)
    found = skeleton.survey(motion)
    assert found.problems == ()
    assert names_of(motion, found) == {k: conv.part(k) for k in names_of(motion, found)}
    assert found.up_axis == "xyz".index(conv.up)
    assert found.unit == conv.unit
    assert found.metres_per_unit == pytest.approx(conv.metres_per_unit, rel=0.05)
    assert found.leg_length * conv.metres_per_unit == pytest.approx(
        conv.size * (conventions.THIGH_M + conventions.SHIN_M), rel=1e-3)
    assert set(found.arms) == {"left", "right"} or conv.key == "slimevr"  # SlimeVR's skeleton has no arms
    assert found.doubt is None


@pytest.mark.parametrize("key", sorted(CONVENTIONS))
def test_names_are_only_hints(key):
    # Without names the same joints are found from the shape, left and right from geometry.
    motion = conventions.motion_of(CONVENTIONS[key])
    named, bare = skeleton.survey(motion), skeleton.survey(anonymous(motion))
    assert bare.problems == () and bare.sides_from == "geometry"
    assert (bare.pelvis, bare.legs, bare.up_axis, bare.unit) == (named.pelvis, named.legs, named.up_axis, named.unit)


@pytest.mark.parametrize("relative", ["lafan1/obstacles4_subject4_smallSteps.bvh", "bandai/dataset-1_bow_tired_001.bvh",
                                      "cmu/131_03.bvh", "reactidle/013_acted.bvh"])
def test_names_are_only_hints_on_real_captures(relative):
    # Clips that start mid-step or in a wide stance: lengths along the chain, not the first pose, place the parts.
    motion = io.load(mocap_file(relative))
    named, bare = skeleton.survey(motion), skeleton.survey(anonymous(motion))
    assert (bare.pelvis, bare.legs, bare.up_axis, bare.unit) == (named.pelvis, named.legs, named.up_axis, named.unit)


@pytest.mark.parametrize("key, axis, rotation, scale, unit", [
    ("daz_genesis8", 2, Rotation.from_euler("x", 90, degrees=True), 10.0, "mm"),  # Y up -> Z up, cm -> mm
    ("kinect_v2", 0, Rotation.from_euler("z", -90, degrees=True), 100.0, "cm"),  # Y up -> X up, m -> cm
    ("smpl", 1, Rotation.from_euler("x", -90, degrees=True), 1 / 0.0254, "in"),  # Z up -> Y up, m -> in
])
def test_turned_and_rescaled_clips_map_the_same(key, axis, rotation, scale, unit):
    motion = conventions.motion_of(CONVENTIONS[key])
    moved = reoriented(motion, rotation, scale=scale, shift=(3.0, -2.0, 5.0))
    before, after = skeleton.survey(motion), skeleton.survey(moved)
    assert (after.pelvis, after.legs) == (before.pelvis, before.legs)
    assert after.up_axis == axis and after.unit == unit
    assert after.leg_length == pytest.approx(before.leg_length * scale)


def test_control_rig_nodes_are_set_aside():
    for key in ("maya_humanik", "unreal_mannequin"):
        motion = conventions.motion_of(CONVENTIONS[key])
        found = skeleton.survey(motion)
        control = {motion.skeleton.names[j] for j in found.control}
        assert control == {j.name for j in CONVENTIONS[key].joints if re.search(r"Ctrl|^ik_", j.name)}
    # LeftFootCtrl and RightFootCtrl are roots on the floor, below every foot joint.
    motion = conventions.motion_of(CONVENTIONS["maya_ik_controls"])
    _, pos = kinematics.forward(motion.skeleton.parents, motion.rotations[0], motion.translations[0])
    ctrl = motion.skeleton.index("LeftFootCtrl")
    assert motion.skeleton.parents[ctrl] == -1 and pos[ctrl, 1] < pos[motion.skeleton.index("L_ankle_jnt"), 1]
    assert skeleton.find_body(motion).legs["left"].ankle == motion.skeleton.index("L_ankle_jnt")


def test_twist_bones_stay_in_the_leg_and_keep_their_rotations():
    conv = CONVENTIONS["makehuman"]
    motion = conventions.motion_of(conv)
    body = skeleton.find_body(motion)
    names = motion.skeleton.names
    leg = body.legs["left"]
    assert [names[j] for j in leg.thigh] == ["upperleg02.L"] and [names[j] for j in leg.shin] == ["lowerleg02.L"]
    a = motion.frames(slice(0, conventions.STAND_BEFORE + 1))
    b = motion.frames(slice(conventions.STAND_AFTER, None))
    out, rep = api.transition(a, b, body=body, db=None)
    assert rep["summary_mm"]["final_foot_error"] < 0.1 and rep["summary_mm"]["support_foot_slide"] < 0.1
    twist = [*leg.thigh, *leg.shin, *body.legs["right"].thigh, *body.legs["right"].shin]
    # The IK turned hips and knees only: the twist bones' local rotations are the blend's (constant here).
    assert np.allclose(np.abs(np.sum(out.rotations[:, twist] * a.rotations[-1, twist], axis=-1)), 1.0, atol=1e-9)
    # Thigh + shin keep their lengths through the twist bones.
    _, pos = kinematics.motion_forward(out)
    thigh = np.linalg.norm(pos[:, leg.knee] - pos[:, leg.hip], axis=-1)
    assert np.allclose(thigh * conv.metres_per_unit, conventions.THIGH_M, atol=1e-9)


def test_a_leg_length_no_unit_explains_asks_for_units():
    motion = conventions.motion_of(CONVENTIONS["poser"])
    tiny = reoriented(motion, Rotation.identity(), scale=1e-4)  # legs of 3.4e-3 "units"
    with pytest.raises(StepcliError) as e:
        skeleton.find_body(tiny)
    message = str(e.value)
    assert "cannot tell the unit" in message and "--units" in message and "0.003425" in message
    assert "lThigh" in message and "\n" not in message
    assert skeleton.find_body(tiny, units="0.0254e4").unit == "custom"
    # In the CLI: one line naming the file, exit 1.
    assert skeleton.survey(tiny).legs  # the legs are found; only the unit is not


def test_cm_and_inches_overlap_goes_to_the_nearer_human_leg():
    # 45 units: a 0.45 m leg in cm or a 1.14 m one in inches; the typical 0.85 m is nearer 1.14 m.
    motion = conventions.motion_of(CONVENTIONS["poser"])  # inches, 34.25 units
    assert skeleton.find_body(motion).unit == "in"
    child = reoriented(motion, Rotation.identity(), scale=45.0 / 34.25)
    assert skeleton.find_body(child).unit == "in"
    assert skeleton.find_body(child, units="cm").unit == "cm"


def test_committed_files_are_what_the_generator_writes(tmp_path):
    for path in conventions.write_files(tmp_path):
        assert path.read_bytes() == (conventions.OUT / path.name).read_bytes(), (
            f"{path.name} differs: run python tools/skeletons.py files")
    assert sorted(p.name for p in conventions.OUT.iterdir()) == sorted(c.path.name for c in conventions.CONVENTIONS)


def test_docs_table_shows_every_convention_mapped_and_stepping():
    """docs/skeletons.md's table (kept current by tests/test_docs.py) has every convention found and mapped."""
    [block] = [b.body for b in docblocks.blocks(ROOT / "docs" / "skeletons.md") if b.name == "skeletons"]
    rows = [line for line in block.splitlines() if line.startswith("| ") and "`" in line]
    assert len(rows) == len(conventions.CONVENTIONS)
    # Every convention found, mapped right, in the right unit, with a transition that lands.
    assert all(row.count("| yes") >= 4 and "final foot error 0.00 mm" in row for row in rows), block


def _renamed(motion, swap: dict) -> Motion:
    """The clip with the joints named as ``swap`` says (both ways)."""
    swap = swap | {v: k for k, v in swap.items()}
    sk = motion.skeleton
    return replace(motion, skeleton=replace(sk, names=tuple(swap.get(n, n) for n in sk.names)))


def test_legs_named_as_arms_are_a_doubt_and_every_command_refuses(tmp_path, capsys):
    # The shape's legs end in joints named as hands, and the joints named as feet are on the arms:
    # the survey says so in one line, find_body refuses with it, a joint map settles it.
    motion = _renamed(conventions.motion_of(CONVENTIONS["unity_mecanim"]),
                      {"LeftFoot": "LeftHand", "RightFoot": "RightHand"})
    found = skeleton.survey(motion)
    assert found.problems == () and found.doubt is not None and "\n" not in found.doubt
    for words in ("'LeftFoot'", "'RightFoot'", "'Hips'", "--joint-map"):
        assert words in found.doubt
    with pytest.raises(StepcliError) as e:
        skeleton.find_body(motion)
    assert str(e.value) == found.doubt
    given = {"left_ankle": "LeftHand", "right_ankle": "RightHand"}
    assert skeleton.survey(motion, given).doubt is None
    assert skeleton.find_body(motion, given).legs == found.legs
    # On the command line: inspect shows it in one line; transition refuses, exit 1, nothing written.
    path = tmp_path / "mislabelled.bvh"
    io.save(motion, path)
    assert main(["inspect", str(path)]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("unsure ")]
    assert len(lines) == 1 and "--joint-map" in lines[0]
    assert main(["transition", str(path), str(path), "-o", str(tmp_path / "out.bvh")]) == 1
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "names and shape disagree on the legs" in err and "--joint-map" in err
    assert not (tmp_path / "out.bvh").exists()


def test_legs_no_frame_shows_are_found_in_the_rest_pose():
    # As an exporter that got the rotations wrong (a SlimeVR recording): on every frame the left thigh
    # points forward, so no two legs hang; the OFFSETs draw the body standing, and the names agree.
    conv = CONVENTIONS["slimevr"]
    motion = conventions.motion_of(conv)
    sk = motion.skeleton
    hip = sk.index(conv.part("hip.l"))
    rotations = motion.rotations.copy()
    rotations[:, hip] = Rotation.from_euler("x", -90, degrees=True).as_quat()
    bent = motion.edited(rotations=rotations)
    found = skeleton.survey(bent)
    assert found.problems == () and found.doubt is None
    assert names_of(bent, found) == names_of(motion, skeleton.survey(motion))
    # Up comes from the frames (the pelvis above the ankles), not from the rest pose.
    assert found.up_axis == 1 and found.unit == "cm"
    assert found.notes == ("the legs were found in the rest pose: frame 0 shows no two legs hanging",)
    turned = reoriented(bent, Rotation.from_euler("x", 90, degrees=True))  # every frame Z up, the rest pose Y up
    assert skeleton.survey(turned).up_axis == 2


def test_fingers_hanging_straighter_than_the_legs_are_not_legs():
    # A T-pose's fingers hang along the arm, straighter than the legs: they are too short to be legs.
    motion = conventions.motion_of(CONVENTIONS["ipi_studio"])
    for clip in (motion, anonymous(motion), reoriented(motion, Rotation.from_euler("z", -90, degrees=True))):
        found = skeleton.survey(clip)
        assert found.problems == () and clip.skeleton.names[found.pelvis] in ("Hips", "J000")
    assert skeleton.survey(reoriented(motion, Rotation.from_euler("z", -90, degrees=True))).up_axis == 0


def test_the_unit_a_file_declares_is_checked_against_the_legs():
    motion = conventions.motion_of(CONVENTIONS["fbx_child_cm"])  # legs of 45.24 units
    assert skeleton.survey(motion).unit == "in"  # the legs alone: an adult in inches
    for declared, unit in ((0.01, "cm"), (0.0254, "in"), (0.3048 / 30.0, "custom")):
        found = skeleton.survey(replace(motion, declared_metres_per_unit=declared))
        assert (found.unit, found.metres_per_unit, found.notes) == (unit, declared, ())
    # A declaration that makes the legs 45 m long is not taken, and inspect says so.
    found = skeleton.survey(replace(motion, declared_metres_per_unit=1.0))
    assert found.unit == "in" and found.notes == (
        "the file declares 1 m per unit, which makes the legs 45.2 m long: the unit is in (0.0254 m per unit), "
        "from the legs",)
    assert skeleton.survey(replace(motion, declared_metres_per_unit=1.0), units="cm").unit == "cm"


def test_the_up_axis_a_file_declares_is_preferred_and_checked():
    motion = conventions.motion_of(CONVENTIONS["ipi_studio"])
    assert skeleton.survey(replace(motion, declared_up=1)).notes == ()
    found = skeleton.survey(replace(motion, declared_up=2))  # the legs hang along Y, not Z
    assert found.up_axis == 1 and found.notes == ("the file declares Z up, but the legs hang along Y: up is Y",)


def test_makehuman_positions_are_read_and_written_as_displacements():
    conv = CONVENTIONS["makehuman_export"]
    motion = io.load(conv.path)
    sk = motion.skeleton
    assert sk.relative_positions and all(len(c) == 6 for c in sk.channels)
    # Read as displacements, every bone keeps its length (read as translations each would fold onto its parent).
    _, pos = kinematics.motion_forward(motion)
    moved = [j for j in range(1, sk.num_joints)]
    lengths = np.linalg.norm(pos[:, moved] - pos[:, sk.parents[moved]], axis=-1)
    assert np.allclose(lengths, np.linalg.norm(sk.offsets[moved], axis=-1), atol=1e-5)
    text = conv.path.read_text()
    assert io.encode(motion, "x.bvh").decode() == text  # written back as the file has them
    # Files whose position channels are translations stay as they are (Rokoko: six channels on every joint).
    assert not io.load(CONVENTIONS["rokoko"].path).skeleton.relative_positions
