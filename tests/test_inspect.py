"""`stepcli inspect`: report contents, JSON stability, errors as one line and exit codes."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from tests.conftest import NO_LEGS_BVH, ROOT, mocap_file
from stepcli import io
from stepcli.body import contacts, kinematics, skeleton
from stepcli.io import bvh
from stepcli.cli import main
from stepcli.inspect import timeline


def test_json_report_matches_the_library_and_is_stable(capsys):
    path = mocap_file("bandai/dataset-1_guide_active_001.bvh")
    assert main(["inspect", str(path), "--json"]) == 0
    first = capsys.readouterr().out
    assert main(["inspect", str(path), "--json"]) == 0
    assert capsys.readouterr().out == first
    report = json.loads(first)
    assert list(report) == ["skeleton", "frames", "fps", "duration_s", "units", "up_axis", "floor_axes",
                            "leg_length", "leg_length_m", "problems", "doubt", "notes", "body", "feet", "contacts",
                            "steps", "hierarchy"]
    motion = io.load(path)
    body = skeleton.find_body(motion)
    assert report["frames"] == motion.num_frames == 140
    assert report["skeleton"]["joints"] == 22 and report["skeleton"]["channels"] == 22 * 6
    assert report["units"]["unit"] == "cm" and report["up_axis"] == "y"
    assert report["body"]["legs"]["left"] == {"hip": "UpperLeg_L", "knee": "LowerLeg_L", "ankle": "Foot_L",
                                              "toe": "Toes_L", "twist": []}
    assert report["problems"] == [] and report["floor_axes"] == "x,z"
    assert [row["name"] for row in report["hierarchy"]] == list(motion.skeleton.names)
    steps = contacts.find_steps(motion, body)
    assert [(s["side"], s["lift_off"], s["landing"], s["from_rest"]) for s in report["steps"]] == [
        (s.side, s.lift_off, s.landing, s.from_rest) for s in steps
    ]
    assert abs(report["steps"][0]["lift_off_s"] - steps[0].lift_off / 30.0) < 1e-4
    c = report["contacts"]
    assert len(c["timeline"]) == math.ceil(motion.num_frames / c["timeline_frames_per_char"])
    assert set(c["timeline"]) <= set("LRB-")


def test_timeline_shows_the_stepping_foot_up():
    # The Bandai clip's right foot is up for frames 23-32 and 111-120 only: the
    # timeline, two frames a character, reads left-only (L) there and both (B)
    # elsewhere; a character half up, half down (22-23, 32-33, 110-111,
    # 120-121) shows the foot up, so that short lifts stay visible.
    motion = io.load(mocap_file("bandai/dataset-1_guide_active_001.bvh"))
    body = skeleton.find_body(motion)
    per_char, text = timeline(contacts.foot_contacts(motion, body))
    assert per_char == 2
    assert text == "B" * 11 + "L" * 6 + "B" * 38 + "L" * 6 + "B" * 9


def test_text_report_names_parts_and_steps(capsys):
    path = mocap_file("reactidle/000_genuine.bvh")
    assert main(["inspect", str(path)]) == 0
    out = capsys.readouterr().out
    assert "units      m (1 m per unit), leg length 0.6169 units (0.617 m)" in out
    assert "up axis    y (floor axes X,Z: give --foot as X,Z)" in out
    assert "left leg   thigh.L > shin.L > foot.L > (no toe)" in out
    assert "left arm   upper_arm.L > forearm.L > forearm.L End Site" in out
    assert "from rest" in out


def test_overrides_reach_the_report(capsys):
    path = mocap_file("cmu/131_01.bvh")
    assert main(["inspect", str(path), "--json", "--units", "0.05644", "--up", "y"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["units"] == {"unit": "custom", "metres_per_unit": 0.05644}
    assert abs(report["leg_length_m"] - report["leg_length"] * 0.05644) < 1e-6


def test_errors_are_one_line_with_exit_codes(tmp_path, capsys):
    path = mocap_file("cmu/131_01.bvh")
    assert main(["inspect", str(path), "--units", "furlong"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"stepcli: error: {path}: --units") and err.count("\n") == 1
    joint_map = tmp_path / "map.json"
    joint_map.write_text(json.dumps({"left_ankle": "NoSuchJoint"}))
    assert main(["inspect", str(path), "--joint-map", str(joint_map)]) == 1
    assert "NoSuchJoint" in capsys.readouterr().err
    assert main(["inspect", str(tmp_path / "missing.bvh")]) == 2
    assert capsys.readouterr().err.startswith("stepcli: error:")


def test_runs_as_a_module():
    path = mocap_file("bandai/dataset-1_guide_active_001.bvh")
    done = subprocess.run([sys.executable, "-m", "stepcli", "inspect", str(path)], capture_output=True,
                          text=True, cwd=ROOT)
    assert done.returncode == 0 and done.stderr == ""
    assert "steps      2 (2 from rest)" in done.stdout


DATA = sorted((ROOT / "tests" / "data").rglob("*.bvh")) + sorted((ROOT / "tests" / "data").rglob("*.fbx"))


@pytest.mark.parametrize("path", DATA, ids=[p.name for p in DATA])
def test_inspect_describes_every_test_file(path, capsys):
    if path.suffix == ".fbx":
        pytest.importorskip("pufbx", reason="pufbx not installed (make fbx): FBX files cannot be read")
    assert main(["inspect", str(path)]) == 0
    out = capsys.readouterr().out
    assert "left leg" in out and "hierarchy" in out and "not found  " not in out and "unsure" not in out
    assert main(["inspect", str(path), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    motion = io.load(path)
    assert [row["name"] for row in report["hierarchy"]] == list(motion.skeleton.names)
    # Where the feet are, first and last frame, as forward kinematics puts them.
    first, last = report["feet"]
    assert (first["frame"], last["frame"]) == (0, motion.num_frames - 1)
    body = skeleton.find_body(motion)
    _, pos = kinematics.forward(motion.skeleton.parents, motion.rotations[-1], motion.translations[-1])
    for side in ("left", "right"):
        assert np.allclose(last[f"{side}_ankle"], pos[body.legs[side].ankle], atol=1e-6)


def test_inspect_describes_a_skeleton_without_legs(tmp_path, capsys):
    path = tmp_path / "tail.bvh"
    path.write_text(NO_LEGS_BVH)
    assert main(["inspect", str(path)]) == 0
    out = capsys.readouterr().out
    assert "left leg   not found" in out and "not found  cannot find the legs" in out
    assert "contacts   (need the legs)" in out and "  Base\n    Tip\n" in out
    assert main(["inspect", str(path), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["contacts"] is None and report["steps"] is None and report["feet"] == []
    assert report["units"] == {"unit": None, "metres_per_unit": None} and report["problems"]


def test_inspect_says_when_only_the_unit_is_missing(tmp_path, capsys):
    from scipy.spatial.transform import Rotation
    from tests.test_skeleton import reoriented
    from tools import skeletons as conventions
    tiny = reoriented(conventions.motion_of(conventions.CONVENTIONS[1]), Rotation.identity(), scale=1e-4)
    path = tmp_path / "tiny.bvh"
    bvh.write(tiny, path)
    assert main(["inspect", str(path)]) == 0
    out = capsys.readouterr().out
    assert "units      not known (give --units)" in out and "cannot tell the unit" in out
    assert "steps      1 (1 from rest)" in out  # contacts and steps are in leg lengths: found all the same


def test_joint_map_template_round_trip(tmp_path, capsys):
    path = ROOT / "tests" / "data" / "skeletons" / "daz_genesis8.bvh"
    assert main(["inspect", str(path), "--joint-map-template"]) == 0
    template = json.loads(capsys.readouterr().out)
    assert list(template) == list(skeleton.JOINT_MAP_KEYS)
    assert template["left_hip"] == "lThighBend" and template["left_toe"] == "lMetatarsals"
    assert template["left_elbow"] == "lForearmBend" and template["pelvis"] == "pelvis"
    motion = io.load(path)
    assert skeleton.find_body(motion, template) == skeleton.find_body(motion)
    # Edited: the knee moved onto the twist bone, the rest left to the search (null).
    edited = dict.fromkeys(template) | {"left_knee": "lThighTwist"}
    map_path = tmp_path / "map.json"
    map_path.write_text(json.dumps(edited))
    assert main(["inspect", str(path), "--joint-map", str(map_path), "--json"]) == 0
    legs = json.loads(capsys.readouterr().out)["body"]["legs"]
    assert legs["left"]["knee"] == "lThighTwist" and legs["right"]["knee"] == "rShin"


@pytest.mark.parametrize("mapping, words", [
    ({"left_foot": "lFoot", "pelvis": "pelvis"}, "unknown joint-map key(s) 'left_foot'"),
    ({"left_ankle": "lPaw"}, "joint map names joints the skeleton lacks: 'lPaw'"),
    ({"left_ankle": 3}, "a joint map is a JSON object of part -> joint name (or null)"),
])
def test_joint_map_errors_name_the_problem_and_the_file(mapping, words, tmp_path, capsys):
    path = ROOT / "tests" / "data" / "skeletons" / "daz_genesis8.bvh"
    map_path = tmp_path / "map.json"
    map_path.write_text(json.dumps(mapping))
    assert main(["inspect", str(path), "--joint-map", str(map_path)]) == 1
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1 and str(map_path) in err


def test_feet_at_the_frames_asked_for(capsys):
    """`--frame` gives the feet at a frame, a list or a range (not only the first and last),
    as forward kinematics puts them, so a target can be picked in the middle of a clip."""
    path = mocap_file("bandai/dataset-1_guide_active_001.bvh")
    motion = io.load(path)
    body = skeleton.find_body(motion)
    _, pos = kinematics.motion_forward(motion)
    for asked, frames in (("70", [70]), ("70,10,-1", [10, 70, 139]), ("20:24", [20, 21, 22, 23]), ("-2:", [138, 139])):
        assert main(["inspect", str(path), "--json", "--frame", asked]) == 0
        rows = json.loads(capsys.readouterr().out)["feet"]
        assert [r["frame"] for r in rows] == frames
        for row in rows:
            assert np.allclose(row["left_ankle"], pos[row["frame"], body.legs["left"].ankle], atol=1e-5)
    assert main(["inspect", str(path), "--frame", "70"]) == 0
    assert "frame 70     left ankle" in capsys.readouterr().out
    for bad, words in (("140", "outside the clip's 140 frames"), ("x", "--frame must be"), ("5:5", "names no frame"),
                       ("0:2000", "outside the clip's 140 frames")):
        assert main(["inspect", str(path), "--frame", bad]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and words in err and str(path) in err, err
