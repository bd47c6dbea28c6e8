"""The Blender extension (blender_addon/, docs/blender.md), installed from its zip into headless Blender.

On two cuts of a capture imported with Blender's BVH importer (a LAFAN1 slow walk from
../shared, and the bundled CMU sample's two clips), actions A and B, the operator is run with
the 3D cursor 12 cm beside where B puts the stepping foot (tools/blender_addon.py,
tools/blender/addon_session.py):

- the step action's bone heads equal `stepcli transition --concat`'s transition on the same cuts
  exported as BVH by Blender, within 1e-4 m at every frame;
- the NLA track of A, the step and B carried plays that `--concat` clip, within 1e-4 m at every
  frame, and where B starts no bone moves more in a frame than the seam check allows;
- the conversion itself (pose bones to Motion and back) is exact to Blender's float32 keys on a rig
  with bone rolls, every rotation mode and location channels;
- a failure is one line and changes nothing, one undo restores the scene, a second run gives the
  first's action.

Without Blender (``make blender``: bpy in .venv-blender) these skip, saying so; CI installs it.
"""

import subprocess
import tomllib
import zipfile

import numpy as np
import pytest

import stepcli
from tools import blender_addon, blender_extension

from .conftest import ROOT

TOLERANCE_M = 1e-4
FLOAT32_M = 2e-6  # a 2 m pose from float32 keys (Blender stores key values in float32)


def _needs_blender():
    if not blender_addon.BLENDER_PYTHON.exists():
        pytest.skip(f"Blender not set up ({blender_addon.BLENDER_PYTHON} missing; run make blender)")


@pytest.fixture(scope="module")
def extension(tmp_path_factory):
    return blender_extension.build(tmp_path_factory.mktemp("extension"))


@pytest.fixture(scope="module", params=["lafan1", "sample"])
def case(request, extension, tmp_path_factory):
    _needs_blender()
    chosen = {"lafan1": blender_addon.LAFAN1, "sample": blender_addon.SAMPLE}[request.param]
    if not chosen.a.exists():
        pytest.skip(f"shared captures not found ({chosen.a}); set STEPCLI_MOCAP or add ../shared/mocap")
    result = blender_addon.session(chosen, tmp_path_factory.mktemp(request.param), extension)
    return result, blender_addon.measure(result)


def test_extension_zip_holds_the_addon_and_the_stepcli_wheel_and_builds_the_same_twice(extension, tmp_path):
    again = blender_extension.build(tmp_path)
    assert again.read_bytes() == extension.read_bytes()
    with zipfile.ZipFile(extension) as z:
        names = set(z.namelist())
        manifest = tomllib.loads(z.read("blender_manifest.toml").decode())
        wheel_name = f"wheels/stepcli-{stepcli.__version__}-py3-none-any.whl"
        with z.open(wheel_name) as f, zipfile.ZipFile(f) as wheel:
            packaged = wheel.namelist()
    assert {"blender_manifest.toml", "LICENSE", "__init__.py", "armature.py", "plan.py", "nla.py", "operator.py",
            wheel_name} <= names
    assert manifest["type"] == "add-on" and manifest["blender_version_min"] >= "4.2.0"
    assert manifest["license"] == ["SPDX:GPL-3.0-or-later"] and manifest["wheels"] == [f"./{wheel_name}"]
    assert "stepcli/api.py" in packaged and not [n for n in packaged if n.startswith("blender_addon")]


def test_conversion_between_pose_bones_and_motion_is_exact(extension, tmp_path):
    _needs_blender()
    got = blender_addon.conversion(extension, tmp_path)
    # Rolls up to 170 degrees, quaternion, Euler and axis-angle bones, location keys on a bone that
    # is not connected: a conversion that dropped any of them would be off by centimetres to metres.
    assert got["read_m"] < FLOAT32_M and got["write_m"] < FLOAT32_M
    assert got["rotations"] < 1e-5 and got["translations"] < 1e-6
    channels = dict(zip(got["bones"], got["channels"]))
    assert channels["arm"][:3] == ["Xposition", "Yposition", "Zposition"]  # a loose bone with location keys
    assert channels["spine"] == ["Zrotation", "Xrotation", "Yrotation"]  # Blender's YXZ, BVH's intrinsic ZXY


def test_step_action_is_the_command_lines_transition(case):
    result, measured = case
    frames, cli_frames = measured["step_frames"]
    assert frames == cli_frames
    assert measured["step_m"] < TOLERANCE_M, measured
    # On the Motions the extension read, stepcli.api gives the step action to float32: the rest is the BVH's rounding.
    assert measured["memory_m"] < FLOAT32_M, measured


def test_nla_track_lays_out_a_the_step_and_b_and_plays_the_concat_clip_without_a_jump(case):
    result, measured = case
    got, cuts, rep = result["blender"], result["cuts"], result["cli"]["report"]
    first_i = result["request"]["frame_i"]
    count = rep["concat"]["transition_frames"]
    assert got["active_action"] is None  # the track plays
    assert len(got["tracks"]) == 1
    track = got["tracks"][0]
    assert track["name"] == got["step_action"] == "A → B step"
    strips = [(s["action"], s["frame_start"], s["frame_end"]) for s in track["strips"]]
    end = cuts["a"][0] + rep["concat"]["total_frames"] - 1
    assert strips == [("A", cuts["a"][0], first_i), ("A → B step", first_i, first_i + count - 1),
                      ("A → B step: B carried", first_i + count - 1, end)]
    frames, cli_frames = measured["nla_frames"]
    assert frames == cli_frames
    assert measured["nla_m"] < TOLERANCE_M, measured
    assert measured["seam"]["within"], measured["seam"]
    assert rep["concat"]["seams"]["b_start"]["within"]
    assert got["report"]["concat"]["seams"]["b_start"]["within"]


def test_summary_and_warnings_go_to_blenders_report_area(case):
    result, _ = case
    got = result["blender"]
    for name, drawn in got["menus"].items():  # Dope Sheet > Key and NLA editor > Add offer the operator
        assert "bl_ext.user_default.stepcli_step.operator.menu" in drawn, name
    assert got["summary"] == stepcli.api.one_line_summary(got["report"])
    assert f"Info: {got['summary']}" in result["stdout"].splitlines()
    for warning in got["report"]["warnings"]:
        assert f"Warning: {warning}" in result["stdout"].splitlines()
    # The report's figures are the command line's (same cuts, same request).
    ours, theirs = got["report"]["summary_mm"], result["cli"]["report"]["summary_mm"]
    assert ours.keys() == theirs.keys()
    assert all(abs(ours[k] - theirs[k]) < 0.1 for k in ours if ours[k] is not None), (ours, theirs)


def test_target_where_b_puts_the_foot_in_the_scenes_units_is_the_command_lines(case):
    result, _ = case
    rep = result["blender"]["where_b_puts_it"]
    # Not given: A is the armature's active action, I its last frame.
    assert (rep["inputs"]["a"], rep["inputs"]["frame_i"]) == ("A", result["cuts"]["a"][1])
    assert rep["units"]["metres_per_unit"] == 1.0  # the captures were imported in metres
    assert np.allclose(rep["chosen"]["target"], result["b_target"], atol=1e-5)


def test_failure_is_one_line_and_undo_and_a_second_run_leave_what_they_should(case):
    result, _ = case
    got = result["blender"]
    assert len(got["failures"]) == 6
    for failure in got["failures"]:
        message = failure["message"]
        assert message is not None, failure
        assert message.startswith("Error: ") and message.strip().count("\n") == 0, failure
        assert "Traceback" not in message and failure["unchanged"], failure
    assert got["undo"] == {"changed": True, "restored": True}
    # Twice with the cursor, then with a selected empty at the cursor: one step action, one track,
    # the same keys each time.
    assert got["runs"] == [{"actions": 1, "tracks": 1, "same_as_first": True}] * 3


def test_addon_code_stays_out_of_stepcli():
    """stepcli's package imports no bpy (the add-on is GPL and lives in blender_addon/)."""
    for path in (ROOT / "stepcli").rglob("*.py"):
        text = path.read_text()
        assert "import bpy" not in text and "from bpy" not in text, path


def test_blender_python_has_no_stepcli_of_its_own():
    """The extension's wheel is what the tests run: Blender's python has no other stepcli."""
    _needs_blender()
    done = subprocess.run([str(blender_addon.BLENDER_PYTHON), "-c", "import stepcli"], capture_output=True,
                          text=True, cwd="/")
    assert done.returncode != 0 and "No module named 'stepcli'" in done.stderr
