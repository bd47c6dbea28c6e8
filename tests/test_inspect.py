"""`stepcli inspect`: report contents, JSON stability, errors as one line and exit codes."""

import json
import math
import subprocess
import sys

from tests.conftest import ROOT, mocap_file
from stepcli import io
from stepcli.body import contacts, skeleton
from stepcli.cli import main
from stepcli.inspect import timeline


def test_json_report_matches_the_library_and_is_stable(capsys):
    path = mocap_file("bandai/dataset-1_guide_active_001.bvh")
    assert main(["inspect", str(path), "--json"]) == 0
    first = capsys.readouterr().out
    assert main(["inspect", str(path), "--json"]) == 0
    assert capsys.readouterr().out == first
    report = json.loads(first)
    assert list(report) == ["skeleton", "frames", "fps", "duration_s", "units", "up_axis", "leg_length",
                            "leg_length_m", "body", "contacts", "steps"]
    motion = io.load(path)
    body = skeleton.find_body(motion)
    assert report["frames"] == motion.num_frames == 140
    assert report["skeleton"]["joints"] == 22 and report["skeleton"]["channels"] == 22 * 6
    assert report["units"]["unit"] == "cm" and report["up_axis"] == "y"
    assert report["body"]["legs"]["left"] == {"hip": "UpperLeg_L", "knee": "LowerLeg_L", "ankle": "Foot_L", "toe": "Toes_L"}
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
    assert "units      m (1 m per unit), up axis y" in out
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
    assert err.startswith("stepcli: error: --units") and err.count("\n") == 1
    joint_map = tmp_path / "map.json"
    joint_map.write_text(json.dumps({"left_ankle": "NoSuchJoint"}))
    assert main(["inspect", str(path), "--joint-map", str(joint_map)]) == 1
    assert "NoSuchJoint" in capsys.readouterr().err
    assert main(["inspect", str(tmp_path / "missing.bvh")]) in (1, 2)
    assert capsys.readouterr().err.startswith("stepcli: error:")


def test_runs_as_a_module():
    path = mocap_file("bandai/dataset-1_guide_active_001.bvh")
    done = subprocess.run([sys.executable, "-m", "stepcli", "inspect", str(path)], capture_output=True,
                          text=True, cwd=ROOT)
    assert done.returncode == 0 and done.stderr == ""
    assert "steps      2 (2 from rest)" in done.stdout
