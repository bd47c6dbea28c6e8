"""Several steps in a row (stepcli.step.sequence): captured footprints replayed on
LAFAN1, a far target and a turn on the spot planned automatically; every
seam as clean as one step (support planted, landing foot on its footprint,
COM velocity continuous), measured on the output clip."""

import json
import subprocess
import sys

import numpy as np
import pytest

from stepcli import api
from stepcli.step import sequence
from stepcli.body import com as com_model
from stepcli.body import kinematics
from stepcli.errors import StepcliError
from stepcli.io import bvh
from stepcli.step import plan
from tests.conftest import SAMPLES, mocap_file

MM = 0.001  # metres


def _floor_paths(motion, body):
    wrot, wpos = kinematics.motion_forward(motion)
    com = body.ground(com_model.from_world(com_model.segment_model(motion.skeleton, body), wpos, wrot))
    return {s: body.ground(wpos[:, body.legs[s].ankle]) for s in plan.SIDES}, com, wpos


def _check_seams(motion, body, rep, prints):
    """The measured promises of a multi-step clip."""
    mm = MM / body.metres_per_unit
    seams = rep["plan"]["seam_frames"]
    ankles, com, _ = _floor_paths(motion, body)
    assert seams[-1] == motion.num_frames - 1
    for k, fp in enumerate(prints):
        lo, hi = seams[k], seams[k + 1]
        other = "right" if fp.side == "left" else "left"
        # The support ankle stays where it was at the step's start (the previous landing).
        assert np.linalg.norm(ankles[other][lo:hi + 1] - ankles[other][lo], axis=-1).max() < mm
        assert np.linalg.norm(ankles[fp.side][hi] - fp.position) < mm
    velocity = np.diff(com, axis=0) / motion.frame_time
    change = np.linalg.norm(np.diff(velocity, axis=0), axis=-1)
    at_seams = change[np.asarray(seams[1:-1]) - 1]
    # A seam's COM velocity change is no larger than the steps' own frame-to-frame changes.
    assert at_seams.max() <= np.delete(change, np.asarray(seams[1:-1]) - 1).max()
    assert rep["summary"]["max_support_foot_slide"] < mm


def test_captured_footprints_replayed_on_lafan1():
    clip = bvh.read(mocap_file("lafan1/obstacles4_subject2_turning.bvh"))
    body = api.body_of(clip)
    prints, durations, timings, bounds = plan.captured(clip, body, 30, 4)
    assert [fp.side for fp in prints] == ["left", "right", "left", "right"]
    motion, rep, _ = api.steps(clip, prints, durations=durations, timings=timings,
                                     from_frame=bounds[0], body=body)
    assert motion.num_frames == bounds[-1] - bounds[0] + 1
    assert rep["plan"]["seam_frames"] == [b - bounds[0] for b in bounds]
    _, wpos = kinematics.forward(clip.skeleton.parents, clip.rotations[bounds[0]], clip.translations[bounds[0]])
    assert np.abs(_floor_paths(motion, body)[2][0] - wpos).max() < 1e-6 * body.leg_length
    _check_seams(motion, body, rep, prints)
    # Closer to the capture than the naive blend between the same keyframes (Figure 5).
    capture = clip.frames(slice(bounds[0], bounds[-1] + 1))
    ours, naive = (_floor_paths(m, body) for m in (motion, sequence.naive_between(motion, rep["plan"]["seam_frames"])))
    truth = _floor_paths(capture, body)
    assert np.sqrt(np.mean(np.sum((ours[1] - truth[1]) ** 2, -1))) < np.sqrt(np.mean(np.sum((naive[1] - truth[1]) ** 2, -1)))
    for side in plan.SIDES:
        assert np.sqrt(np.mean(np.sum((ours[0][side] - truth[0][side]) ** 2, -1))) < \
            np.sqrt(np.mean(np.sum((naive[0][side] - truth[0][side]) ** 2, -1)))


def _sample():
    a = bvh.read(SAMPLES / "cmu_131_01_start.bvh")
    body = api.body_of(a)
    wrot, wpos = kinematics.forward(a.skeleton.parents, a.rotations[-1], a.translations[-1])
    feet, facing = plan.stance_of(body, a.skeleton, wrot, wpos)
    return a, body, feet, facing


def test_far_target_becomes_a_planned_sequence():
    a, body, feet, facing = _sample()
    target = feet["left"] + 2.5 * body.leg_length * plan.rotate(np.array([1.0, 0.0]), facing)
    motion, rep = api.transition(a, a, to_frame=-1, target=target, stepping_foot="left", body=body, db=None)
    prints = [plan.Footprint(f["side"], np.asarray(f["position"])) for f in rep["plan"]["footprints"]]
    assert 2 < len(prints) <= plan.MAX_STEPS and prints[-1].side == "left"
    assert np.allclose(prints[-1].position, target)
    _check_seams(motion, body, rep, prints)
    travel = [np.linalg.norm(b.position - a_.position) for a_, b in zip(prints, prints[2:])]
    assert max(travel) <= plan.TRAVEL_LEGS * body.leg_length + 1e-6
    with pytest.raises(StepcliError, match="max_steps 3"):
        api.transition(a, a, to_frame=-1, target=target, stepping_foot="left", body=body, db=None, max_steps=3)


def test_turn_on_the_spot_ends_facing_the_requested_way():
    a, body, feet, facing = _sample()
    wanted = np.degrees(facing) + 120.0
    motion, rep = api.transition(a, a, to_frame=-1, facing=wanted, body=body, db=None)
    prints = [plan.Footprint(f["side"], np.asarray(f["position"])) for f in rep["plan"]["footprints"]]
    assert len(prints) >= 3
    _check_seams(motion, body, rep, prints)
    wrot, wpos = kinematics.forward(a.skeleton.parents, motion.rotations[-1], motion.translations[-1])
    end_feet, end_facing = plan.stance_of(body, a.skeleton, wrot, wpos)
    assert abs(np.degrees(plan.wrap(end_facing - np.radians(wanted)))) < 1.0
    # Turned about the stance midpoint: it ends within 1 mm of where it was.
    mid = lambda f: 0.5 * (f["left"] + f["right"])  # noqa: E731
    assert np.linalg.norm(mid(end_feet) - mid(feet)) < MM / body.metres_per_unit


def test_cli_steps_writes_clip_and_report(tmp_path):
    a, body, feet, facing = _sample()
    ahead = plan.rotate(np.array([1.0, 0.0]), facing) * 0.4 * body.leg_length
    left, right = feet["left"] + ahead, feet["right"] + 2 * ahead
    text = f"L:{left[0]},{left[1]};R:{right[0]},{right[1]}@{np.degrees(facing) + 20}"
    out, rep_path = tmp_path / "out.bvh", tmp_path / "out.json"
    cmd = [sys.executable, "-m", "stepcli", "steps", str(SAMPLES / "cmu_131_01_start.bvh"),
           "--footprints", text, "--durations", "0.7,0.8", "-o", str(out), "--report", str(rep_path)]
    run = subprocess.run(cmd, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    rep = json.loads(rep_path.read_text())
    assert rep["kind"] == "steps" and len(rep["steps"]) == 2
    clip = bvh.read(out)
    assert clip.num_frames == rep["summary"]["frames"] == round(0.7 * 120) + round(0.8 * 120) + 1
    assert rep["summary_mm"]["max_support_foot_slide"] < 1.0
    # A footprint out of one step's reach: one line, exit 1, nothing written.
    bad = tmp_path / "bad.bvh"
    far = feet["right"] + 3 * ahead / 0.4
    run = subprocess.run(cmd[:5] + ["--footprints", f"L:{far[0]},{far[1]}", "-o", str(bad)],
                         capture_output=True, text=True)
    assert run.returncode == 1 and not bad.exists()
    assert run.stderr.count("\n") == 1 and "step 1" in run.stderr and "reaches at most" in run.stderr
