"""stepcli view (without a browser; tests/test_view_browser.py loads the pages in Chromium):
the page is self-contained and deterministic, its data is the clip in metres with Y up
whatever the file's axes and unit, skeletons without feet still show, reports must fit
their clips, transition/steps --view write the page with the naive blend, and the bundled
three.js is the pinned one."""

import base64
import json
import re
from dataclasses import replace

import numpy as np
import pytest

from stepcli import api, scene, view
from stepcli.body import kinematics, quat
from stepcli.cli import main
from stepcli.io import bvh

from .conftest import ROOT, SAMPLES, mocap_file
from .test_demo import demo_command

CMU_A, CMU_B = SAMPLES / "cmu_131_01_start.bvh", SAMPLES / "cmu_131_01_end.bvh"
REACT = SAMPLES / "reactidle_000_a.bvh"
# Four steps forward from the end of the CMU sample (its stance and facing, 0.3 leg lengths a step).
FOUR_STEPS = "L:4.21,-28.89;R:0.89,-25.90;L:2.12,-20.64;R:-0.15,-21.77"
MB = 1024 * 1024


def page_data(text: str) -> dict:
    """The JSON a page carries (the clips)."""
    return json.loads(re.search(r'<script id="stepcli-data" type="application/json">(.*?)</script>', text, re.S)[1])


def unpack(packed) -> np.ndarray:
    return np.frombuffer(base64.b64decode(packed["b64"]), dtype="<f4").reshape(packed["shape"])


@pytest.fixture(scope="module")
def transition_page(tmp_path_factory):
    """`stepcli transition --view` on the CMU sample, 0.8 s: (folder, page text)."""
    folder = tmp_path_factory.mktemp("view")
    code = main(["transition", str(CMU_A), str(CMU_B), "--duration", "0.8", "-o", str(folder / "t.bvh"),
                 "--report", str(folder / "t.json"), "--view", str(folder / "t.html")])
    assert code == 0
    return folder, (folder / "t.html").read_text(encoding="utf-8")


def test_transition_view_shows_the_step_beside_the_naive_blend(transition_page):
    folder, text = transition_page
    data = page_data(text)
    step, blend = data["clips"]
    assert step["name"] == "t.bvh" and blend["name"].startswith("naive blend")
    assert step["frames"] == blend["frames"] == 97  # 0.8 s at 120 fps, both
    rep = json.loads((folder / "t.json").read_text())
    # The page's stepping-foot target is the report's, in metres with the floor at 0.
    part = step["report"][0]
    frame = scene.ViewFrame(1, rep["units"]["metres_per_unit"], 0.0, "")
    target = frame.point(rep["chosen"]["target"])
    assert np.allclose(part["target"][0::2], target[0::2], atol=1e-6)
    assert blend["report"][0]["desiredCom"] is None  # the naive blend plans no COM path
    # The support foot's print at least (a long step's stepping foot may be moving at both ends).
    assert len(step["footprints"]) >= 1 and unpack(step["com"]).shape == (97, 3)
    assert len(text.encode()) < 2 * MB


def test_page_is_self_contained(transition_page):
    _, text = transition_page
    imports = json.loads(re.search(r'<script type="importmap">(.*?)</script>', text, re.S)[1])["imports"]
    assert set(imports) == {"three", "three/core", "three/addons/controls/OrbitControls.js"}
    assert all(url.startswith("data:text/javascript;base64,") for url in imports.values())
    module = base64.b64decode(imports["three"].split(",", 1)[1]).decode()
    assert '"three/core"' in module and "./three.core.min.js" not in module
    # Nothing is fetched: no external scripts, styles, images or frames.
    assert not re.search(r"<(script|link|img|iframe)[^>]*\s(src|href)=", text, re.I)
    assert "MIT License" in text  # three.js's licence travels with it


def test_page_bytes_are_deterministic(tmp_path):
    out = [tmp_path / "a.html", tmp_path / "b.html"]
    for path in out:
        assert main(["view", str(CMU_A), str(REACT), "-o", str(path)]) == 0
    assert out[0].read_bytes() == out[1].read_bytes()


def test_page_data_is_the_clip_in_metres_y_up_on_the_floor():
    motion = bvh.read(REACT)
    clip = scene.scene_clip(motion, "r")
    data = page_data(view.page([clip]))["clips"][0]
    points = unpack(data["points"])
    _, world = kinematics.motion_forward(motion)
    assert points.shape[:2] == (motion.num_frames, motion.skeleton.num_joints + 7)  # joints, then 7 End Sites
    assert np.allclose(points[:, : motion.skeleton.num_joints], world - [0.0, clip.frame.floor, 0.0], atol=1e-6)
    assert abs(float(points[..., 1].min())) < 0.03  # the floor is at 0 (ReActIdle is in metres)


def z_up_centimetres(motion):
    """The same motion with Z up and centimetres: the root turned +90 degrees about X, lengths x100."""
    turn = quat.from_euler("X", np.array([90.0]))
    sk = motion.skeleton
    skeleton = replace(sk, offsets=sk.offsets * 100,
                       end_sites=tuple(None if e is None else np.asarray(e) * 100 for e in sk.end_sites))
    rot, trans = motion.rotations.copy(), motion.translations * 100
    rot[:, 0] = quat.mul(turn, rot[:, 0])
    trans[:, 0] = quat.rotate(turn, trans[:, 0])
    return replace(motion.edited(rotations=rot, translations=trans), skeleton=skeleton)


def test_any_up_axis_and_unit_give_the_same_picture(tmp_path):
    motion = bvh.read(REACT)
    turned = z_up_centimetres(motion)
    original, other = scene.scene_clip(motion, "y-up m"), scene.scene_clip(turned, "z-up cm")
    assert (other.frame.up_axis, other.frame.unit) == (2, "cm")
    assert np.allclose(other.points, original.points, atol=1e-5)
    assert np.allclose(other.com, original.com, atol=1e-5)
    assert [f.first for f in other.footprints] == [f.first for f in original.footprints]
    # From a file too, with the unit named on the page.
    path = tmp_path / "zup.bvh"
    bvh.write(turned, path)
    assert main(["view", str(path), "-o", str(tmp_path / "z.html")]) == 0
    assert page_data((tmp_path / "z.html").read_text())["clips"][0]["units"] == "cm (0.01 m per unit), Z up"


def rope(joints: int = 9, length_m: float = 1.6):
    """A hanging chain of ``joints`` joints, ``length_m`` metres long, swaying: no legs to find."""
    def joint(k):
        inner = joint(k + 1) if k + 1 < joints else "End Site\n{\nOFFSET 0 -0.1 0\n}\n"
        channels = "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation" if k == 0 \
            else "CHANNELS 3 Zrotation Xrotation Yrotation"
        offset = f"0 {length_m} 0" if k == 0 else f"0 {-length_m / joints:.6f} 0"
        return f"{'ROOT' if k == 0 else 'JOINT'} link{k}\n{{\nOFFSET {offset}\n{channels}\n{inner}}}\n"
    frames = [" ".join(["0", f"{length_m}", "0"] + [f"{5 * np.sin(f / 4 + k):.4f} 0 0" for k in range(joints)])
              for f in range(24)]
    return bvh.parse("HIERARCHY\n" + joint(0) + f"MOTION\nFrames: 24\nFrame Time: 0.041667\n" + "\n".join(frames) + "\n")


def test_a_skeleton_without_feet_found_shows_as_bones(tmp_path):
    motion = rope()
    clip = scene.scene_clip(motion, "anonymous")
    assert clip.note.startswith("bones only: ")
    assert clip.com is None and clip.footprints == () and clip.facing is None
    assert len(clip.bones) == motion.skeleton.num_joints  # every link, and the End Site
    assert clip.frame.up_axis == 1 and clip.frame.unit == "m"  # the tallest axis; 1.7 m tall in metres
    assert abs(float(clip.points[..., 1].min())) < 0.03
    path = tmp_path / "anonymous.bvh"
    bvh.write(motion, path)
    assert main(["view", str(path), "-o", str(tmp_path / "a.html")]) == 0
    assert main(["sheet", str(path), "-o", str(tmp_path / "a.png")]) == 0


def test_a_carrier_joint_is_no_bone():
    """Bandai's joint_Root sits on the floor below Hips: the segment between them is no bone."""
    motion = bvh.read(mocap_file("bandai/dataset-1_bow_active_001.bvh"))
    clip = scene.scene_clip(motion, "bandai")
    names = motion.skeleton.names
    drawn = {(names[a], names[b]) for a, b in clip.bones if b < len(names)}
    assert ("joint_Root", "Hips") not in drawn and ("Hips", "Spine") in drawn
    assert clip.frame.unit == "cm" and len(clip.footprints) >= 2


def test_a_names_cannot_break_out_of_the_page():
    clip = scene.scene_clip(bvh.read(REACT), "</script><script>alert(1)</script>")
    text = view.page([clip])
    assert "<script>alert(1)" not in text
    assert page_data(text)["clips"][0]["name"] == "</script><script>alert(1)</script>"


@pytest.fixture(scope="module")
def steps_page(tmp_path_factory):
    """`stepcli steps --view` with four steps from the CMU sample: (folder, page text)."""
    folder = tmp_path_factory.mktemp("steps")
    code = main(["steps", str(CMU_A), "--footprints", FOUR_STEPS, "-o", str(folder / "s.bvh"),
                 "--report", str(folder / "s.json"), "--view", str(folder / "s.html")])
    assert code == 0
    return folder, (folder / "s.html").read_text(encoding="utf-8")


def test_steps_view_shows_each_step(steps_page):
    folder, text = steps_page
    rep = json.loads((folder / "s.json").read_text())
    steps, blend = page_data(text)["clips"]
    assert [p["first"] for p in steps["report"]] == rep["plan"]["seam_frames"][:-1]
    assert [p["label"] for p in steps["report"]] == ["step 1", "step 2", "step 3", "step 4"]
    assert blend["name"].startswith("naive blend") and blend["frames"] == steps["frames"]
    # The naive blend joins the same seam poses: equal there, apart between them.
    a, b = unpack(steps["points"]), unpack(blend["points"])
    seams = rep["plan"]["seam_frames"]
    assert np.allclose(a[seams], b[seams], atol=1e-5)
    assert np.abs(a - b).max() > 0.05


def test_reports_go_with_their_clips_and_must_fit(tmp_path, transition_page, capsys):
    folder, _ = transition_page
    out = tmp_path / "p.html"
    # Two reports for one clip: usage.
    assert main(["view", str(REACT), "--report", str(folder / "t.json"), "--report", str(folder / "t.json"),
                 "-o", str(out)]) == 2
    # A 97-frame transition report on a 76-frame clip: bad data, named.
    assert main(["view", str(REACT), "--report", str(folder / "t.json"), "-o", str(out)]) == 1
    bad = tmp_path / "bad.json"
    bad.write_text('{"tool": "stepcli", "per_frame": {}, "units": {"up_axis": "y", "metres_per_unit": 1}}')
    assert main(["view", str(REACT), "--report", str(bad), "-o", str(out)]) == 1
    bad.write_text("[1, 2")
    assert main(["view", str(REACT), "--report", str(bad), "-o", str(out)]) == 1
    assert main(["view", str(REACT), "-o", str(tmp_path / "p.txt")]) == 2
    assert main(["view", str(REACT), "-o", str(REACT)]) == 2
    errors = capsys.readouterr().err.splitlines()
    assert len(errors) == 6 and all(e.startswith("stepcli: error: ") for e in errors)
    assert "t.json: its 97 frames from frame 0 do not fit a clip of 76 frames" in errors[1]
    assert "bad.json: a transition report needs 'chosen' and 'per_frame'" in errors[2] and "bad.json: not a JSON report" in errors[3]
    assert not out.exists()


def test_a_failed_transition_writes_no_page(tmp_path):
    outputs = [tmp_path / n for n in ("t.bvh", "t.json", "t.html")]
    code = main(["transition", str(CMU_A), str(CMU_B), "--foot", "400,400", "--max-steps", "1",
                 "-o", str(outputs[0]), "--report", str(outputs[1]), "--view", str(outputs[2])])
    assert code == 1 and not any(p.exists() for p in outputs)
    assert main(["transition", str(CMU_A), str(CMU_B), "-o", str(outputs[0]), "--view", str(outputs[0])]) == 2
    assert not outputs[0].exists()


def test_bundled_three_is_the_pinned_version():
    tools = ROOT / "tools" / "viewer"
    pinned = json.loads((tools / "package.json").read_text())["dependencies"]["three"]
    lock = json.loads((tools / "package-lock.json").read_text())["packages"]["node_modules/three"]
    bundled = (ROOT / "stepcli" / "viewer" / "three" / "VERSION").read_text().split()
    assert bundled == ["three", pinned] and lock["version"] == pinned and "integrity" in lock
    assert "resolved" not in lock  # no download address in the lock file
    assert (ROOT / "stepcli" / "viewer" / "three" / "LICENSE").read_text().startswith("The MIT License")


def test_demo_pages_naive_blend_ends_where_the_step_ends(tmp_path):
    """`make demo`'s page compares the step with the naive blend between the same frame of A and
    the same placed B, to the same target: both end with the stepping ankle in one place."""
    assert main(demo_command("--view", tmp_path)) == 0
    page = next(tmp_path.glob("*.html"))
    step, blend = page_data(page.read_text(encoding="utf-8"))["clips"]
    rep = json.loads(next(tmp_path.glob("*.json")).read_text())
    body = api.body_of(bvh.read(next(tmp_path.glob("*.bvh"))))
    ankle = body.legs[rep["chosen"]["stepping_foot"]].ankle
    ends = [unpack(clip["points"])[-1, ankle] for clip in (step, blend)]
    assert np.linalg.norm(ends[0] - ends[1]) < 0.01  # metres, the page's unit
    assert step["report"][0]["target"] == blend["report"][0]["target"]


def test_a_concat_clip_is_shown_around_its_transition_unless_asked_for_more(tmp_path, capsys):
    clip, rep_path = tmp_path / "cc.bvh", tmp_path / "cc.json"
    assert main(["transition", str(CMU_A), str(CMU_B), "--concat", "-o", str(clip), "--report", str(rep_path)]) == 0
    concat = json.loads(rep_path.read_text())["concat"]
    first, count, total = concat["transition_first_frame"], concat["transition_frames"], concat["total_frames"]

    def shown(*extra):
        assert main(["view", str(clip), "--report", str(rep_path), "-o", str(tmp_path / "p.html"), *extra]) == 0
        data = page_data((tmp_path / "p.html").read_text(encoding="utf-8"))["clips"][0]
        return data["firstFrame"], data["frames"], data["report"][0]["first"]

    # 1 s at 120 fps either side of the transition (the sample's A is shorter than that).
    assert shown() == (0, min(first + count + 120, total), first)
    assert shown("--frames", ":") == (0, total, first)
    assert shown("--frames", f"{first + 10}:{first + 40}") == (first + 10, 30, -10)
    capsys.readouterr()
    assert main(["view", str(clip), "-o", str(tmp_path / "q.html"), "--frames", f"{total}:"]) == 2
    assert "holds none of its" in capsys.readouterr().err
    assert main(["view", str(clip), "-o", str(tmp_path / "q.html"), "--frames", "x"]) == 2
