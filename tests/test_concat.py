"""`--concat` with a moved target: B is carried on from the transition (stepcli/concat.py).

On held-out captured steps (LAFAN1 with the shipped parameters, fitted on ReActIdle only; ReActIdle with
parameters fitted on every other source's steps), A ending in the stance before a step and B starting in the
stance after it, the target moved 12 cm sideways (out and in) from where B puts the stepping foot:

- from the transition's last frame through B's first second, no joint moves more in a frame than 1.5 times
  its own largest move in B's first second plus 5 mm;
- while B keeps the stepping foot down, that foot stays within 1 cm of the target beyond B's own drift.

Before issue 21, B's frames were joined as placed: the foot went back to B's spot at the seam (12 cm in a
frame). Also: the report's seam checks, the summary's warning, and B placed and carried written by
api.carried_b being the --concat clip's own frames (convert --frames cuts it out too).
"""

import json

import numpy as np
import pytest

from stepcli import api, concat, io, report
from stepcli.body import contacts, kinematics
from stepcli.cli import main
from stepcli.errors import StepcliError
from stepcli.io import bvh
from stepcli.research import cases as case_set
from stepcli.research import fit
from stepcli.step import database
from stepcli.step import stages

from .conftest import MOCAP, ROOT, SAMPLES, mocap_files

SIDEWAYS_M = 0.12
FACTOR, MARGIN_M, FOOT_M = 1.5, 0.005, 0.01
# ReActIdle 013's actor stands on straight, hyperextended knees: with the stance 12 cm wider or narrower,
# its own sway asks a carried leg to be shorter than that knee bent backwards allows, and the leg IK
# (stepcli/body/ik.py) unlocks it through straight to a forward bend within three or four frames: the
# shin moves up to 2.3 cm in a frame where B's moves at most 1 cm. The report's seam check says so.
KNEES_UNLOCK = {"reactidle/013_acted.bvh"}


def sideways(a, body, target, case) -> np.ndarray:
    """``target`` (3,) moved SIDEWAYS_M along the support foot's left, outwards (+1) then inwards (-1)."""
    wrot, wpos = kinematics.forward(a.skeleton.parents, a.rotations[-1], a.translations[-1])
    _, _, left = database.support_frame(body, wrot, wpos, case.support, a.skeleton)
    out = 1.0 if case.side == "left" else -1.0
    return [body.ground(target + way * out * SIDEWAYS_M / body.metres_per_unit * left) for way in (1.0, -1.0)]


def measure(a, b, body, side: str, target, model) -> tuple:
    """(metres by which the worst joint's largest move in a frame exceeds what B's own first second
    allows, metres the stepping ankle strays from the target beyond B's own drift while B keeps it down)."""
    motion, rep = api.transition(a, b, body=body, stepping_foot=side, target=tuple(target), model=model,
                                 concat=True, db=None)
    last = rep["concat"]["b_first_frame"] - 1
    second = int(round(1.0 / b.frame_time))
    _, ours = kinematics.forward(a.skeleton.parents, motion.rotations[last:], motion.translations[last:])
    _, own = kinematics.motion_forward(b)
    moves = lambda pos: np.linalg.norm(np.diff(pos[:second + 1], axis=0), axis=-1).max(axis=0)  # noqa: E731
    allowed = FACTOR * moves(own) + MARGIN_M / body.metres_per_unit
    over = float((moves(ours) - allowed).max()) * body.metres_per_unit
    down = contacts.foot_contacts(b, body, heel_strikes=True)[side]
    held = int(np.argmin(down)) if not down.all() else len(down)
    ankle = body.legs[side].ankle
    drift = np.linalg.norm(own[:held, ankle] - own[0, ankle], axis=-1)
    away = np.linalg.norm(ours[:held, ankle] - ours[0, ankle], axis=-1)
    stray = float((away - drift).max(initial=0.0)) * body.metres_per_unit
    assert np.linalg.norm(body.ground(ours[0, ankle]) - target) * body.metres_per_unit < 0.001  # it got there
    return over, stray


@pytest.fixture(scope="module")
def held_out():
    """{source: (clips, model)}: each source's clips with the model fitted without it."""
    clips = case_set.load(p for p in mocap_files() if p.parent.name in ("lafan1", "reactidle", "cmu"))
    if not clips:
        pytest.skip(f"shared captures not found at {MOCAP}")
    steps = case_set.all_cases(clips)
    # The shipped parameters never saw LAFAN1 (`make fit`: CMU and ReActIdle only).
    fitted_on = json.loads((ROOT / "stepcli/data/fitted_params.json").read_text())["measured"]["sources"]
    assert not [s for s in fitted_on if s.startswith("lafan1")]
    without = fit.held_out("reactidle", steps)
    return {"lafan1": ([c for c in clips if c.source.startswith("lafan1")], "fitted"),
            "reactidle": ([c for c in clips if c.source.startswith("reactidle")], without)}


@pytest.mark.parametrize("source", ["lafan1", "reactidle"])
def test_b_carried_on_from_a_moved_target_holds_together(held_out, source):
    clips, model = held_out[source]
    rows = []
    for clip in clips:
        for case in case_set.cases_of(clip):
            i, j = case_set.window(case, "b")
            a, b = clip.motion.frames(slice(0, i + 1)), clip.motion.frames(slice(j, None))
            _, rep = api.transition(a, b, body=clip.body, stepping_foot=case.side, model=model, db=None)
            for target in sideways(a, clip.body, np.asarray(rep["chosen"]["target"], float), case):
                try:
                    over, stray = measure(a, b, clip.body, case.side, target, model)
                except StepcliError as e:
                    assert "max_steps" in str(e)  # beyond one step and too far to plan: not this test's
                    continue
                rows.append((case.name, over, stray))
    assert len(rows) > 20
    print(f"\n{source}: {len(rows)} transitions; worst move over the limit {max(r[1] for r in rows) * 100:.2f} cm, "
          f"worst stray {max(r[2] for r in rows) * 100:.2f} cm")
    assert max(r[2] for r in rows) < FOOT_M, [r for r in rows if r[2] >= FOOT_M]
    seams = [r for r in rows if r[1] > 0.0 and r[0].split("@")[0] not in KNEES_UNLOCK]
    assert not seams, seams


def test_the_sample_with_a_moved_target(tmp_path):
    """CMU (the shipped sample, 120 fps): the same two properties, and the report's seam checks agree."""
    a, b = io.load(SAMPLES / "cmu_131_01_start.bvh"), io.load(SAMPLES / "cmu_131_01_end.bvh")
    body = api.body_of(a)
    _, rep = api.transition(a, b, body=body, db=None)
    wrot, wpos = kinematics.forward(a.skeleton.parents, a.rotations[-1], a.translations[-1])
    support = rep["chosen"]["support_foot"]
    _, _, left = database.support_frame(body, wrot, wpos, support, a.skeleton)
    side = rep["chosen"]["stepping_foot"]
    target = body.ground(np.asarray(rep["chosen"]["target"]) + (1 if side == "left" else -1) * SIDEWAYS_M
                         / body.metres_per_unit * left)
    over, stray = measure(a, b, body, side, target, "fitted")
    assert over <= 0.0 and stray < FOOT_M
    _, joined = api.transition(a, b, body=body, stepping_foot=side, target=tuple(target), concat=True, db=None)
    assert all(check["within"] for check in joined["concat"]["seams"].values())
    assert joined["concat"]["carry"]["stepping_foot_held_frames"] > 0


def test_the_old_join_jumps_and_the_check_says_so():
    """B joined as placed (before issue 21) moves the stepping foot back in one frame: the seam check
    fails it, and the summary line and the report's warnings say where."""
    a, b = io.load(SAMPLES / "cmu_131_01_start.bvh"), io.load(SAMPLES / "cmu_131_01_end.bvh")
    body = api.body_of(a)
    motion, rep = api.transition(a, b, body=body, target=(-2.0, -26.0), db=None)
    placed = stages.place(b, body, np.radians(rep["chosen"]["placement"]["yaw_deg"]),
                                       np.asarray(rep["chosen"]["placement"]["pivot"]),
                                       np.asarray(rep["chosen"]["placement"]["destination"]))
    old = concat.concatenate(a, a.num_frames - 1, motion, placed.frames(slice(1, None)))
    _, pos = kinematics.motion_forward(old)
    _, own = kinematics.motion_forward(b)
    check = concat.seam_check(pos, own, a.num_frames - 1 + motion.num_frames - 1, 0, 120, a.skeleton.names,
                              body.metres_per_unit)
    assert not check["within"] and check["largest_move"] * body.metres_per_unit > 0.05
    _, joined = api.transition(a, b, body=body, target=(-2.0, -26.0), concat=True, db=None)
    assert joined["concat"]["seams"]["b_start"]["within"]
    joined["concat"]["seams"]["b_start"] = check
    assert "--concat jumps where B starts" in api.one_line_summary(joined)
    assert [n.text for _, n in report.labelled_notes(joined, False)][-1].startswith(
        f"the joined clip jumps where B starts: {check['joint']} moves")


def test_b_placed_and_carried_is_the_concat_clips_own(tmp_path):
    """api.carried_b (for a caller laying A, the step and B out as strips) gives the --concat clip's B
    frames exactly, from the transition and its report as written; convert --frames cuts the same."""
    a_path, b_path = SAMPLES / "cmu_131_01_start.bvh", SAMPLES / "cmu_131_01_end.bvh"
    assert main(["transition", str(a_path), str(b_path), "--foot=-2,-26", "--no-db", "-o", str(tmp_path / "t.bvh"),
                 "--report", str(tmp_path / "t.json")]) == 0
    assert main(["transition", str(a_path), str(b_path), "--foot=-2,-26", "--no-db", "--concat",
                 "-o", str(tmp_path / "cc.bvh"), "--report", str(tmp_path / "cc.json")]) == 0
    a, b = io.load(a_path), io.load(b_path)
    step, rep = io.load(tmp_path / "t.bvh"), report.read(tmp_path / "t.json")
    carried = api.carried_b(a, b, step, rep)
    joined_rep = report.read(tmp_path / "cc.json")
    first = joined_rep["concat"]["b_first_frame"]
    assert carried.num_frames == joined_rep["concat"]["b_frames"] == b.num_frames - 1
    joined = io.load(tmp_path / "cc.bvh")
    assert np.abs(kinematics.motion_forward(joined.frames(slice(first, None)))[1]
                  - kinematics.motion_forward(carried)[1]).max() < 1e-4  # the BVH's 6 decimals
    # From the --concat clip and its report too (its transition's last frame as written), and cut out
    # by convert --frames.
    again = api.carried_b(a, b, joined, joined_rep)
    assert np.abs(kinematics.motion_forward(again)[1] - kinematics.motion_forward(carried)[1]).max() < 1e-4
    assert main(["convert", str(tmp_path / "cc.bvh"), str(tmp_path / "b.bvh"), "--frames", f"{first}:"]) == 0
    assert (tmp_path / "b.bvh").read_text() == bvh.format_bvh(joined.frames(slice(first, None)))
    # The first carried frame goes on from the transition's last: the stepping foot stays on the target,
    # moving only as B's own foot does.
    ankle = api.body_of(a).legs[rep["chosen"]["stepping_foot"]].ankle
    end = kinematics.motion_forward(step)[1][-1, ankle]
    own = kinematics.motion_forward(b)[1][:2, ankle]
    assert np.linalg.norm(kinematics.motion_forward(carried)[1][0, ankle] - end) <= \
        np.linalg.norm(own[1] - own[0]) + 1e-3
