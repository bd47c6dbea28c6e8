"""The stepping transition on real captures of four skeletons: the paper's
guarantees (support foot planted, stepping foot on target, COM on its path)
measured on the output, plus the command line's handling of bad requests."""

import subprocess
import sys

import numpy as np
import pytest

from stepcli import api, io
from stepcli.cli import main
from stepcli.errors import StepcliError
from stepcli.body import contacts, ik, kinematics, quat
from stepcli.io import bvh
from tests.conftest import SAMPLES, mocap_file

MM = 0.001  # metres


def _world(motion):
    return kinematics.motion_forward(motion)


def _support_slide(rep, body, wrot, wpos) -> float:
    """Largest floor slide (file units) of the point the support foot pivots on (its ankle or ball)."""
    ankle = body.legs[rep["chosen"]["support_foot"]].ankle
    offset = np.asarray(rep["chosen"].get("support_model", {}).get("pivot_offset", np.zeros(3)), float)
    pivot = wpos[:, ankle] + quat.rotate(wrot[:, ankle], np.broadcast_to(offset, (len(wpos), 3)))
    return float(np.linalg.norm(body.ground(pivot - pivot[0]), axis=-1).max())


def _same_take(path, step_index=0):
    """A = the clip up to a from-rest step's stance, B = the clip from the stance after."""
    clip = bvh.read(path)
    body = api.body_of(clip)
    steps = [s for s in contacts.find_steps(clip, body) if s.from_rest]
    step = steps[step_index]
    fps = 1.0 / clip.frame_time
    frame_i = max(step.stance_before[0], step.lift_off - int(round(0.4 * fps)))
    frame_j = min(step.stance_after[1] - 1, step.landing + int(round(0.4 * fps)))
    return clip, body, step, frame_i, frame_j


CASES = [
    ("lafan1/pushAndFall1_subject4_stand.bvh", 0),
    ("lafan1/obstacles4_subject2_turning.bvh", 3),
    ("bandai/dataset-1_guide_active_001.bvh", 0),
]


@pytest.mark.parametrize("model", ["fitted", "paper"])
@pytest.mark.parametrize("relative,index", CASES, ids=[c[0] for c in CASES])
def test_same_take_step_keeps_its_promises(relative, index, model):
    clip, body, step, frame_i, frame_j = _same_take(mocap_file(relative), index)
    ft = clip.frame_time
    _, b_pos = kinematics.forward(clip.skeleton.parents, clip.rotations[frame_j], clip.translations[frame_j])
    stepping = body.legs[step.side].ankle
    motion, rep = api.transition(
        clip, clip, from_frame=frame_i, to_frame=frame_j, duration=(frame_j - frame_i) * ft,
        model=model, body=body, stepping_foot=step.side, target=body.ground(b_pos[stepping]),
        timings=((step.lift_off - frame_i) * ft, (step.landing - frame_i) * ft),
    )
    mm = MM / body.metres_per_unit
    assert motion.num_frames == frame_j - frame_i + 1
    wrot, wpos = _world(motion)
    _, a_pos = kinematics.forward(clip.skeleton.parents, clip.rotations[frame_i], clip.translations[frame_i])
    # Frame 0 is A's frame I.
    assert np.abs(wpos[0] - a_pos).max() < 1e-6 * body.leg_length
    assert _support_slide(rep, body, wrot, wpos) < mm
    assert np.linalg.norm(wpos[-1, stepping] - np.asarray(rep["chosen"]["target"])) < mm
    achieved = np.asarray(rep["per_frame"]["achieved_com"])
    desired = np.asarray(rep["per_frame"]["desired_com"])
    assert np.linalg.norm(achieved - desired, axis=-1).max() < 5 * mm
    # The report's own numbers agree with what was measured here.
    assert rep["summary"]["support_foot_slide"] < mm
    # The true target is the captured landing.
    assert np.linalg.norm(body.ground(wpos[-1, stepping] - b_pos[stepping])) < mm


@pytest.mark.parametrize("pair", [("cmu_131_01_start", "cmu_131_01_end"), ("reactidle_000_a", "reactidle_000_b")])
def test_across_takes_on_shipped_samples(pair):
    a = bvh.read(SAMPLES / f"{pair[0]}.bvh")
    b = bvh.read(SAMPLES / f"{pair[1]}.bvh")
    body = api.body_of(a)
    motion, rep = api.transition(a, b, body=body)
    mm = MM / body.metres_per_unit
    wrot, wpos = _world(motion)
    assert _support_slide(rep, body, wrot, wpos) < mm
    assert rep["summary"]["final_foot_error"] < mm
    assert rep["summary"]["max_com_error"] < 5 * mm
    # No leg is stretched beyond its bones.
    for leg in body.legs.values():
        bone = np.linalg.norm(a.translations[0, leg.knee]) + np.linalg.norm(a.translations[0, leg.ankle])
        reach = np.linalg.norm(wpos[:, leg.ankle] - wpos[:, leg.hip], axis=-1)
        assert reach.max() <= bone + mm
    # The stepping ankle never goes below the lower of its two stances.
    stepping = body.legs[rep["chosen"]["stepping_foot"]].ankle
    floor = min(wpos[0, stepping, body.up_axis], wpos[-1, stepping, body.up_axis])
    assert wpos[:, stepping, body.up_axis].min() >= floor - mm


def test_naive_blend_slides_where_the_step_does_not():
    clip, body, step, frame_i, frame_j = _same_take(mocap_file("lafan1/pushAndFall1_subject4_stand.bvh"))
    common = dict(from_frame=frame_i, to_frame=frame_j, body=body, stepping_foot=step.side)
    _, naive = api.transition(clip, clip, method="blend", **common)
    _, stepped = api.transition(clip, clip, **common)
    assert naive["summary"]["support_foot_slide"] > 1.0  # cm: the blend drags the planted foot
    assert stepped["summary"]["support_foot_slide"] < 0.1


@pytest.mark.parametrize("hyperextended", [False, True])
def test_two_bone_ik_reaches_bends_forward_and_keeps_bone_lengths(hyperextended):
    rng = np.random.default_rng(0)
    n = 200
    hip = rng.normal(size=(n, 3))
    lean = -0.02 if hyperextended else 0.1  # the input knee bent backwards, or forwards
    knee = hip + np.array([0.0, -1.0, 0.0])
    ankle = knee + np.array([0.0, -1.0, -lean])
    hinge = np.array([1.0, 0.0, 0.0])  # natural bend: shank swings back about +x
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    target = hip + direction * rng.uniform(0.3, 1.9, size=(n, 1))
    ident = np.tile(quat.IDENTITY, (n, 1))
    hip_rot, knee_rot = ik.two_bone(hip, knee, ankle, ident, ident, target, hinge)
    new_knee = hip + quat.rotate(hip_rot, knee - hip)
    new_ankle = new_knee + quat.rotate(knee_rot, ankle - knee)
    assert np.abs(new_ankle - target).max() < 1e-9
    assert np.allclose(np.linalg.norm(new_knee - hip, axis=-1), 1.0)
    thigh, shank = new_knee - hip, new_ankle - new_knee
    bend = np.sum(np.cross(thigh, shank) * quat.rotate(hip_rot, hinge), axis=-1)
    assert bend.min() >= -1e-9  # never bent backwards, whatever the input knee did


def test_a_hyperextended_knee_unlocks_through_straight_without_a_jump():
    # A knee standing 6 degrees hyperextended whose hip comes steadily closer to the ankle:
    # it bends further back first (as far as it came), then passes straight to the forward
    # bend, never turning more in a step than the wanted distance changes it.
    n = 4000
    hyper = np.radians(6.0)
    knee = np.tile([0.0, -1.0, 0.0], (n, 1))
    ankle = knee + np.array([0.0, -np.cos(hyper), np.sin(hyper)])  # hinge +x bends the shank back (-z)
    reach_now = float(np.linalg.norm(ankle[0]))
    distance = np.linspace(reach_now, 1.9, n)  # down to about 36 degrees of bend
    target = distance[:, None] * (ankle / reach_now)
    ident = np.tile(quat.IDENTITY, (n, 1))
    hinge = np.array([1.0, 0.0, 0.0])
    hip_rot, knee_rot = ik.two_bone(np.zeros((n, 3)), knee, ankle, ident, ident, target, hinge)
    new_knee = quat.rotate(hip_rot, knee)
    new_ankle = new_knee + quat.rotate(knee_rot, ankle - knee)
    thigh, shank = new_knee, new_ankle - new_knee
    bend = np.arctan2(np.sum(np.cross(thigh, shank) * quat.rotate(hip_rot, hinge), axis=-1),
                      np.sum(thigh * shank, axis=-1))
    exact = np.degrees(2.0 * np.arccos(np.minimum(distance / 2.0, 1.0)))  # the bend the distance needs
    assert bend.min() >= -hyper - 1e-9  # never further back than it came
    assert np.degrees(bend[-1]) == pytest.approx(exact[-1], abs=1e-6)  # forward at the end
    assert np.degrees(np.abs(np.diff(bend))).max() < 4.0 * np.abs(np.diff(exact)).max()  # no flip
    miss = np.linalg.norm(new_ankle - target, axis=-1)
    unlocking = (exact > np.degrees(hyper) + 1e-6) & (exact < np.degrees(hyper + ik.UNLOCK) - 1e-6)
    assert miss[~unlocking].max() < 1e-9  # exact but while it unlocks
    assert miss.max() < 0.01  # and then within a hundredth of a thigh


def test_two_bone_ik_is_exact_for_the_smallest_swings():
    # Targets a hair from the current ankle, as on a transition's first and last frames: the
    # swing's rotation must not lose digits (an arccos of a dot product near 1 misses by ~1e-8 legs).
    rng = np.random.default_rng(1)
    n = 5000
    hip = np.zeros((n, 3))
    knee = np.tile([0.0, -1.0, 0.05], (n, 1))
    ankle = np.tile([0.0, -1.98, 0.0], (n, 1))
    target = ankle + rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(-9, -2, size=(n, 1))
    target *= np.minimum(1.0, 1.98 / np.linalg.norm(target, axis=-1, keepdims=True))  # within reach
    ident = np.tile(quat.IDENTITY, (n, 1))
    hip_rot, knee_rot = ik.two_bone(hip, knee, ankle, ident, ident, target, np.array([1.0, 0.0, 0.0]))
    new_ankle = quat.rotate(hip_rot, knee) + quat.rotate(knee_rot, ankle - knee)
    assert np.abs(new_ankle - target).max() < 1e-13


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "stepcli", *args], capture_output=True, text=True)


def test_cli_output_is_byte_identical_on_rerun(tmp_path):
    a, b = SAMPLES / "cmu_131_01_start.bvh", SAMPLES / "cmu_131_01_end.bvh"
    outs = []
    for k in range(2):
        out, rep = tmp_path / f"o{k}.bvh", tmp_path / f"o{k}.json"
        r = _cli("transition", str(a), str(b), "-o", str(out), "--report", str(rep))
        assert r.returncode == 0, r.stderr
        outs.append((out.read_bytes(), rep.read_bytes().replace(str(out).encode(), b"")))
    assert outs[0] == outs[1]


@pytest.mark.parametrize("form", [["--foot=-2.5,-30"], ["--foot", "-2.5,-30"]])
def test_negative_target_forms(tmp_path, form):
    a = SAMPLES / "cmu_131_01_start.bvh"
    out = tmp_path / "o.bvh"
    rep = tmp_path / "o.json"
    r = _cli("transition", str(a), str(a), "-o", str(out), "--report", str(rep), *form)
    assert r.returncode == 0, r.stderr
    report = __import__("json").loads(rep.read_text())
    assert report["chosen"]["target"][0] == -2.5 and report["chosen"]["target"][2] == -30.0
    assert report["summary"]["final_foot_error"] < 1e-3 / 0.0566


@pytest.mark.parametrize("args,code,words", [
    (["--duration", "0"], 2, "duration"),
    (["--from-frame", "999"], 2, "out of range"),
    (["--foot", "100,5"], 1, "--max-steps"),
    (["--foot", "abc"], 2, "X,Z"),
])
def test_cli_rejects_bad_requests_cleanly(tmp_path, args, code, words):
    a = SAMPLES / "cmu_131_01_start.bvh"
    out = tmp_path / "o.bvh"
    r = _cli("transition", str(a), str(a), "-o", str(out), *args)
    assert r.returncode == code
    assert words in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not out.exists() and not list(tmp_path.iterdir())


def test_cli_rejects_mixed_skeletons_and_overwriting_inputs(tmp_path):
    a, other = SAMPLES / "cmu_131_01_start.bvh", SAMPLES / "reactidle_000_a.bvh"
    r = _cli("transition", str(a), str(other), "-o", str(tmp_path / "o.bvh"))
    assert r.returncode == 1 and "different skeletons" in r.stderr
    copy = tmp_path / "a.bvh"
    copy.write_bytes(a.read_bytes())
    r = _cli("transition", str(copy), str(copy), "-o", str(copy))
    assert r.returncode == 2 and "overwrite" in r.stderr
    assert copy.read_bytes() == a.read_bytes()


def test_api_errors_name_the_apis_parameters_and_the_cli_its_options(capsys):
    """Issue 21: the library said `--stepping-foot` and `--from-frame`, which a Python caller never typed."""
    a, b = io.load(SAMPLES / "cmu_131_01_start.bvh"), io.load(SAMPLES / "cmu_131_01_end.bvh")
    for options, name in (({"from_frame": 999}, "from_frame 999"), ({"to_frame": -999}, "to_frame -999"),
                          ({"stepping_foot": "both"}, "stepping_foot"), ({"duration": 0.0}, "duration"),
                          ({"step": (0.3, 0.0)}, "stepping_foot"), ({"method": "x"}, "method"),
                          ({"step": (0.3, 0.1), "target": (1.0, 2.0)}, "as target or as step")):
        with pytest.raises(StepcliError) as caught:
            api.transition(a, b, db=None, **options)
        assert name in str(caught.value) and "--" not in str(caught.value), str(caught.value)
    with pytest.raises(StepcliError) as caught:
        api.steps(a, "L:0,0", durations=[0.8, 0.8])
    assert "--" not in str(caught.value)
    with pytest.raises(StepcliError, match="prints"):
        api.steps(a, [], durations=[])
    # The command line still names its options.
    assert main(["transition", str(SAMPLES / "cmu_131_01_start.bvh"), str(SAMPLES / "cmu_131_01_end.bvh"),
                 "--no-db", "--from-frame", "999", "-o", "-"]) == 2
    assert "--from-frame 999" in capsys.readouterr().err
