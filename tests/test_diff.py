"""``stepcli diff``: edits on real clips are caught, named and located; identical clips give exactly 0.

Clips are read from the shared captures and every edited copy lives in
pytest's temporary folder only (LAFAN1 must never be copied into the project).
"""

import dataclasses
import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from stepcli import diff, io
from stepcli.body import quat
from stepcli.cli import main
from stepcli.errors import StepcliError
from tests.conftest import mocap_file

# (clip, a knee joint to edit): CMU (free licence) and LAFAN1 name their joints differently.
CLIPS = [
    pytest.param("cmu/131_01.bvh", "LeftKnee", id="cmu"),
    pytest.param("lafan1/push1_subject2.bvh", "LeftLeg", id="lafan1"),
]
FRAMES = 120  # enough motion to be real, short enough to keep the tests fast


def _clip(relative):
    return io.load(mocap_file(relative)).frames(slice(0, FRAMES))


def _run(capsys, *args):
    """Exit code, stdout and stderr of ``stepcli diff ARGS``."""
    code = main(["diff", *map(str, args)])
    out, err = capsys.readouterr()
    return code, out, err


def _rotate_joint(motion, joint, degrees):
    """The motion with ``joint``'s local rotation turned by ``degrees`` on every frame.

    The Euler hint of that joint alone is recomputed, so every other joint is
    written with exactly the angles it was read with.
    """
    j = motion.skeleton.index(joint)
    turn = Rotation.from_rotvec(np.radians(degrees) * np.array([0.6, 0.0, 0.8])).as_quat()
    rotations = motion.rotations.copy()
    rotations[:, j] = quat.mul(rotations[:, j], turn)
    hint = motion.euler_hint.copy()
    hint[:, j] = quat.to_euler(motion.skeleton.rotation_order(j), rotations[:, j], hint[:, j])
    return dataclasses.replace(motion, rotations=rotations, euler_hint=hint)


@pytest.mark.parametrize("relative, joint", CLIPS)
def test_half_degree_on_one_joint_is_caught_and_named(tmp_path, capsys, relative, joint):
    motion = _clip(relative)
    a, b = tmp_path / "a.bvh", tmp_path / "b.bvh"
    io.save(motion, a)
    io.save(_rotate_joint(motion, joint, 0.5), b)

    code, out, _ = _run(capsys, a, b, "--tol-rot", 0.1, "--tol-pos", 1e9, "--json")
    result = json.loads(out)
    assert code == 1 and result["ok"] is False
    assert result["hierarchy"]["same"] and result["frames"]["same"]
    assert result["rotation"]["joint"] == joint
    assert result["rotation"]["max"] == pytest.approx(0.5, abs=1e-4)  # angles are written to 1e-6 degrees
    others = [j["rotation_max"] for j in result["joints"] if j["joint"] != joint]
    assert max(others) == 0.0  # untouched joints were written with the angles they were read with

    code, out, _ = _run(capsys, a, b, "--tol-rot", 0.1)
    assert code == 1
    assert f"rotations (degrees): max 0.5 at {joint} frame" in out
    assert "result: DIFFERENT" in out

    code, _, _ = _run(capsys, a, b, "--tol-rot", 1.0, "--tol-pos", 1e9)
    assert code == 0


@pytest.mark.parametrize("relative, joint", CLIPS)
def test_identical_rerun_is_exactly_zero_and_output_is_deterministic(tmp_path, capsys, relative, joint):
    motion = _clip(relative)
    a, b = tmp_path / "run1.bvh", tmp_path / "run2.bvh"
    io.save(motion, a)
    io.save(motion, b)

    code, out, _ = _run(capsys, a, b, "--tol-pos", 0, "--tol-rot", 0, "--json")
    result = json.loads(out)
    assert code == 0 and result["ok"] is True
    for key in ("position", "rotation"):
        assert result[key]["max"] == 0.0 and result[key]["rms"] == 0.0
    assert result["joints_compared"] == motion.skeleton.num_joints
    assert all(
        j[k] == 0.0 for j in result["joints"] for k in ("position_max", "position_rms", "rotation_max", "rotation_rms")
    )
    assert _run(capsys, a, b, "--tol-pos", 0, "--tol-rot", 0, "--json")[1] == out
    assert list(result) == ["a", "b", "schema", "ok", "tolerance", "hierarchy", "frames", "frame_time",
                            "joints_compared", "position", "rotation", "joints"]


@pytest.mark.parametrize("relative, joint", CLIPS)
def test_translated_root_is_caught_in_positions(tmp_path, capsys, relative, joint):
    motion = _clip(relative)
    shift_frame, shift = 37, np.array([0.01, 0.0, 0.0])
    translations = motion.translations.copy()
    translations[shift_frame, 0] += shift
    a, b = tmp_path / "a.bvh", tmp_path / "b.bvh"
    io.save(motion, a)
    io.save(dataclasses.replace(motion, translations=translations), b)

    code, out, _ = _run(capsys, a, b, "--json")
    result = json.loads(out)
    assert code == 1 and result["position"]["within"] is False
    assert result["position"]["frame"] == shift_frame
    assert result["position"]["max"] == pytest.approx(0.01, abs=2e-6)  # positions are written to 1e-6
    # The whole body moves with the root, on that frame only; no rotation changed.
    assert all(j["position_max"] == pytest.approx(0.01, abs=2e-6) for j in result["joints"])
    assert all(j["position_frame"] == shift_frame for j in result["joints"])
    assert result["rotation"]["max"] == 0.0

    assert _run(capsys, a, b, "--tol-pos", 0.02)[0] == 0


def test_different_skeletons_list_hierarchy_differences(tmp_path, capsys):
    cmu, lafan = tmp_path / "cmu.bvh", tmp_path / "lafan.bvh"
    io.save(_clip("cmu/131_01.bvh"), cmu)
    io.save(_clip("lafan1/push1_subject2.bvh"), lafan)

    code, out, _ = _run(capsys, cmu, lafan, "--json")
    result = json.loads(out)
    assert code == 1 and not result["hierarchy"]["same"]
    kinds = {(d["kind"], d["joint"]) for d in result["hierarchy"]["differences"]}
    assert ("only_in_a", "LHipJoint") in kinds  # CMU's pelvis-to-hip bone
    assert ("only_in_b", "LeftLeg") in kinds  # LAFAN1's knee
    assert ("parent", "LeftToe") in kinds  # under LeftAnkle in CMU, LeftFoot in LAFAN1
    assert ("channels", "LeftShoulder") in kinds  # ZXY in CMU, ZYX in LAFAN1
    assert result["frame_time"]["same"] is False  # 120 fps against 30 fps

    code, out, _ = _run(capsys, cmu, lafan)
    assert code == 1 and "joint 'LHipJoint' only in A" in out


def test_each_hierarchy_field_is_reported_by_joint():
    motion = _clip("cmu/131_01.bvh")
    skel = motion.skeleton
    knee, hips = skel.index("LeftKnee"), skel.index("Hips")
    offsets = skel.offsets.copy()
    offsets[knee] += [0.0, 0.5, 0.0]
    channels = list(skel.channels)
    channels[hips] = channels[hips][:3] + tuple(reversed(channels[hips][3:]))
    other = dataclasses.replace(skel, offsets=offsets, channels=tuple(channels))

    result = diff.compare(motion, dataclasses.replace(motion, skeleton=other))
    assert [(d["kind"], d["joint"]) for d in result["hierarchy"]["differences"]] == [
        ("channels", "Hips"),
        ("offset", "LeftKnee"),
    ]
    assert result["hierarchy"]["differences"][1]["distance"] == pytest.approx(0.5)
    assert result["ok"] is False
    # Below the offset tolerance the offset no longer counts.
    assert len(diff.compare(motion, dataclasses.replace(motion, skeleton=other), tol_pos=1.0)["hierarchy"]["differences"]) == 1


def test_frame_count_difference_fails_but_common_frames_are_compared():
    motion = _clip("cmu/131_01.bvh")
    result = diff.compare(motion, motion.frames(slice(0, FRAMES - 20)))
    assert result["ok"] is False and result["frames"] == {"a": FRAMES, "b": FRAMES - 20, "same": False, "compared": FRAMES - 20}
    assert result["position"]["max"] == 0.0 and result["rotation"]["max"] == 0.0


def test_non_finite_motion_is_refused_not_passed():
    motion = _clip("cmu/131_01.bvh")
    rotations = motion.rotations.copy()
    rotations[5, 3] = np.nan  # a NaN compares false with any tolerance, so it must not slip through
    with pytest.raises(StepcliError, match="clip B has NaN") as caught:
        diff.compare(motion, motion.edited(rotations=rotations))
    assert caught.value.exit_code == 2


def test_unreadable_input_is_exit_2_naming_the_file(tmp_path, capsys):
    good = tmp_path / "good.bvh"
    io.save(_clip("cmu/131_01.bvh"), good)
    missing = tmp_path / "missing.bvh"
    code, out, err = _run(capsys, good, missing)
    assert code == 2 and out == "" and str(missing) in err and err.count("\n") == 1

    garbage = tmp_path / "garbage.bvh"
    garbage.write_text("HIERARCHY\nROOT Hips\n{\n")
    code, _, err = _run(capsys, garbage, good)
    assert code == 2 and str(garbage) in err and err.startswith("stepcli: error:")

    assert _run(capsys, good, good, "--tol-rot", -1)[0] == 2


def test_rotation_angle_matches_scipy_and_ignores_quaternion_sign():
    a = Rotation.random(500, random_state=1)
    turn = Rotation.random(500, random_state=2)
    expected = np.degrees(turn.magnitude())
    qa, qb = a.as_quat(), (turn * a).as_quat()
    np.testing.assert_allclose(diff.rotation_angle_deg(qa, qb), expected, atol=1e-9)
    np.testing.assert_allclose(diff.rotation_angle_deg(qa, -qb), expected, atol=1e-9)
    assert np.all(diff.rotation_angle_deg(qa, qa) == 0.0) and np.all(diff.rotation_angle_deg(qa, -qa) == 0.0)
    tiny = Rotation.from_rotvec([[np.radians(1e-7), 0.0, 0.0]])
    assert diff.rotation_angle_deg(qa[:1], (tiny * a[:1]).as_quat())[0] == pytest.approx(1e-7, rel=1e-6)
