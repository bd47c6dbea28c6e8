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
    assert found.leg_length * conv.metres_per_unit == pytest.approx(conventions.THIGH_M + conventions.SHIN_M, rel=1e-3)
    assert set(found.arms) == {"left", "right"}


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
