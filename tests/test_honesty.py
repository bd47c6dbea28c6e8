"""Honest summaries: the one-line summary and the report's warnings say when the headline errors hide
something (a lowered pelvis, no step, an example from another skeleton or under a restricted licence,
timing from an example, a guessed unit), and reports name files the way the user can use them."""

import json

import pytest

from tests.conftest import SAMPLES, mocap_file
from stepcli import api, io, report
from stepcli.cli import cli, main

CMU_A, CMU_B = SAMPLES / "cmu_131_01_start.bvh", SAMPLES / "cmu_131_01_end.bvh"


@pytest.fixture(scope="module")
def cmu(tmp_path_factory):
    """The CMU demo with the bundled database asked for: a ReActIdle example (another skeleton) is chosen."""
    folder = tmp_path_factory.mktemp("cmu")
    out, rep = folder / "t.bvh", folder / "t.json"
    assert main(["transition", str(CMU_A), str(CMU_B), "-o", str(out), "--report", str(rep), "--db", "bundled"]) == 0
    return json.loads(rep.read_text()), rep.read_text()


def test_a_borrowed_example_and_an_inferred_unit_are_said(cmu):
    rep, _ = cmu
    warnings = rep["warnings"]
    example = rep["chosen"]["example"]
    assert example["same_skeleton"] is False and not example.get("joints_from_example")
    assert any("is from another skeleton" in w and "in leg lengths" in w for w in warnings)
    assert example["licence"]["restricted"] is False  # the bundled database is ReActIdle's, MIT
    assert not any("under " in w and "--no-db" in w for w in warnings)
    assert rep["inputs"]["duration"] is None
    assert any(w.startswith(f"the duration ({rep['chosen']['duration']:.3g} s)") and "--duration" in w
               for w in warnings)
    assert any("unit is none of m, dm, cm, mm or in" in w and "--units" in w for w in warnings)
    line = api.one_line_summary(rep)
    for short in ("example from another skeleton", f"duration {rep['chosen']['duration']:.2f} s from the example",
                  "unit inferred"):
        assert short in line, line


def test_a_lowered_pelvis_is_said(tmp_path):
    out, rep_path = tmp_path / "low.bvh", tmp_path / "low.json"
    assert main(["transition", str(SAMPLES / "reactidle_000_a.bvh"), str(SAMPLES / "reactidle_000_b.bvh"),
                 "--foot", "0.1,0.45", "-o", str(out), "--report", str(rep_path)]) == 0
    rep = json.loads(rep_path.read_text())
    lowered = rep["summary_mm"]["max_pelvis_lowering"]
    assert lowered > 10  # a far foot: the pelvis comes down for the leg to reach it
    # The report agrees with itself: the summary, the warning and the one-line summary say one figure
    # (issue 21: the summary said 0 while the warning said the end pose's 27 mm).
    assert lowered >= rep["chosen"]["end_pose_adjustment"]["lowering"] * 1000 - 1e-3  # 6-decimal report
    assert any(w.startswith(f"the pelvis was lowered by up to {lowered:.0f} mm") for w in rep["warnings"]), rep["warnings"]
    assert f"pelvis lowered {lowered:.0f} mm" in api.one_line_summary(rep)


def test_an_example_under_a_restricted_licence_is_said(tmp_path):
    source = tmp_path / "bandai"
    source.mkdir()
    for name in ("dataset-1_guide_giant_001.bvh", "SOURCE_AND_LICENSE.txt"):
        (source / name).write_bytes(mocap_file(f"bandai/{name}").read_bytes())
    db = api.build_database([source], tmp_path / "db", mirror=True, progress=False)
    clip = io.load(source / "dataset-1_guide_giant_001.bvh")
    _, rep = api.transition(clip.frames(slice(0, 60)), clip.frames(slice(60, None)), db=db.path, inputs={})
    example = rep["chosen"]["example"]
    assert example["licence"]["restricted"] is True and example["licence"]["name"] == "CC BY-NC 4.0"
    assert any("under CC BY-NC 4.0" in w and "--no-db" in w for w in rep["warnings"])


def test_report_paths_are_the_users_or_the_databases(cmu):
    rep, text = cmu
    example = rep["chosen"]["example"]
    assert example["database"] == "bundled" and rep["inputs"]["db"] == "bundled"
    assert example["source"].startswith("reactidle/")
    assert example["clip"] == example["name"].removesuffix("-mirrored") + ".bvh"
    assert rep["inputs"]["a"] == str(CMU_A)
    assert "../" not in text and "shared/mocap" not in text and api.default_database() not in text


def test_a_step_of_nothing_is_said_with_the_blend_suggested(tmp_path):
    clip = io.load(SAMPLES / "reactidle_000_a.bvh")  # a still stance: both feet down throughout
    _, rep = api.transition(clip.frames(slice(0, 40)), clip.frames(slice(40, None)), db=None, inputs={})
    moved = [w for w in rep["warnings"] if "moves only" in w]
    assert len(moved) == 1 and "there is no step to take" in moved[0] and "--method blend" in moved[0]
    assert "try --method blend" in api.one_line_summary(dict(rep, inputs={"duration": None}))
    _, blend = api.transition(clip.frames(slice(0, 40)), clip.frames(slice(40, None)), db=None, inputs={},
                              method="blend")
    assert not [w for w in blend["warnings"] if "moves only" in w]


def test_a_given_duration_is_not_said_to_come_from_the_example():
    a, b = io.load(CMU_A), io.load(CMU_B)
    _, rep = api.transition(a, b, duration=1.0, db=api.default_database(), inputs={"duration": 1.0})
    assert not [w for w in rep["warnings"] if w.startswith("the duration")]
    assert [w for w in rep["warnings"] if w.startswith("the lift-off and landing times come from the step example")]
    _, alone = api.transition(a, b, db=None, inputs={})
    assert not [w for w in alone["warnings"] if "example" in w]


def test_note_thresholds():
    rep = {"chosen": {"method": "step", "target": [0.0, 0.0, 0.3], "start_foot": [0.0, 0.0, 0.0], "stepping_foot": "left",
                      "end_pose_adjustment": {"lowering": 0.0}, "timings": {"source": "estimated"},
                      "example": None, "duration": 0.8},
           "units": {"name": "m", "metres_per_unit": 1.0, "up_axis": "y", "leg_length": 0.9},
           "summary": {"max_pelvis_lowering": 0.009}}
    assert report.notes(rep, duration_given=False) == []
    rep["summary"]["max_pelvis_lowering"] = 0.011
    assert [n.short for n in report.notes(rep, duration_given=False)] == ["pelvis lowered 11 mm"]
    rep["chosen"]["end_pose_adjustment"]["lowering"] = 0.02  # the end pose's lowering counts too
    rep["chosen"]["target"] = [0.0, 0.004, 0.0095]  # 9.5 mm on the floor (the 4 mm up does not count)
    assert [n.short for n in report.notes(rep, duration_given=False)] == [
        "pelvis lowered 20 mm", "no step (9.5 mm): try --method blend"]


def test_duration_help_says_where_the_default_comes_from():
    help_text = next(p.help for p in cli.commands["transition"].params if p.name == "duration")
    assert "example" in help_text and "0.8" in help_text and "--db" in help_text


def test_steps_reports_say_it_per_step(tmp_path, capsys):
    out, rep_path = tmp_path / "s.bvh", tmp_path / "s.json"
    assert main(["steps", str(SAMPLES / "reactidle_000_a.bvh"), "--footprints", "L:0.1,0.2;R:0.0,0.4",
                 "-o", str(out), "--report", str(rep_path)]) == 0
    err = capsys.readouterr().err
    rep = json.loads(rep_path.read_text())
    assert rep["warnings"] and rep["warnings"][0].startswith("step 1: the pelvis was lowered by up to")
    assert "step 1: pelvis lowered" in err.splitlines()[-1]
