"""The step database's leave-one-subject-out evaluation (evaluate.run_loso), and
the example's heading not mattering to the transition (example.reference)."""

import numpy as np
import pytest

from stepcli import api
from stepcli.research import evaluate
from stepcli.body import kinematics
from stepcli.body.skeleton import find_body
from stepcli.step import database, example as example_step, params
from stepcli.step import transition as step_transition
from tests.conftest import SAMPLES, mocap_file


def test_subject_of_reads_lafan1_names_only():
    assert evaluate.subject_of("../shared/mocap/lafan1/push1_subject2_walk.bvh") == 2
    assert evaluate.subject_of("x/lafan1/pushAndFall1_subject4.bvh") == 4
    assert evaluate.subject_of("x/bandai/subject4.bvh") is None
    assert evaluate.subject_of("x/lafan1/noname.bvh") is None


def _turned(example, degrees):
    """The same example with its whole clip turned about the up axis through its
    root's first position, and moved 0.3 m along the floor."""
    m, body = example.motion, example.body
    root = m.translations[0, 0]
    shift = body.from_ground(np.array([0.3, -0.2]) / body.metres_per_unit, 0.0)
    moved = step_transition.place(m, body, np.radians(degrees), root, root + shift)
    return example_step.ExampleUse(moved, body, example.timings, example.side, example.info)


def test_an_examples_heading_does_not_change_the_transition():
    """Where the example was captured facing is not part of it: turning its clip
    90 degrees about the up axis must give the same transition (to 1 mm)."""
    path = api.default_database()
    if path is None:
        pytest.skip("no bundled step database")
    a = api.io.load(SAMPLES / "reactidle_000_a.bvh")
    b = api.io.load(SAMPLES / "reactidle_000_b.bvh")
    body = find_body(a)
    db = api.load_database(path)
    same = [e for e in db.examples if e.signature == a.skeleton.signature() and not e.mirrored]
    assert same, "the bundled database has ReActIdle examples"
    chosen = same[0]
    motion = db.read(chosen)
    ex = example_step.ExampleUse(motion, find_body(motion, units=chosen.metres_per_unit), tuple(chosen.timings),
                                 chosen.side, {"name": chosen.name})
    out = []
    for e in (ex, _turned(ex, 90.0), _turned(ex, -150.0)):
        request = step_transition.Request(stepping_foot=chosen.side, model=params.model("fitted"), example=e)
        motion_out, _ = step_transition.transition(a, b, body, request)
        out.append(kinematics.motion_forward(motion_out)[1])
    mm = body.metres_per_unit * 1000.0
    for other in out[1:]:
        assert np.abs(other - out[0]).max() * mm < 1.0


@pytest.fixture(scope="module")
def loso(tmp_path_factory):
    paths = [mocap_file("lafan1/push1_subject2.bvh"), mocap_file("lafan1/pushAndFall1_subject4_stand.bvh")]
    return evaluate.run_loso(paths, tmp_path_factory.mktemp("loso"))


def test_each_fold_leaves_its_subject_out(loso):
    assert [f["subject"] for f in loso["folds"]] == [2, 4]
    assert all(f["cuts"] > 0 for f in loso["folds"])
    db_rows = [r for r in loso["rows"] if r["method"].startswith("db ")]
    assert db_rows
    for r in db_rows:
        # The example comes from the other subject's file, never the held-out one.
        assert evaluate.subject_of("lafan1/" + r["example_source"].split("/")[-1]) not in (None, r["subject"])
        assert r["example_same_signature"] and r["example_distance_legs"] >= 0.0
    # The full database holds both files' steps, mirrored.
    assert loso["counts"]["examples"] == 2 * loso["counts"]["originals"] > 0


def test_timings_and_constraints_per_method(loso):
    by = evaluate._by_method(loso["rows"])
    for label in ("db fitted, captured timing", "no db fitted, captured timing"):
        assert all(abs(r["lift_off_error_s"]) < 1e-9 and abs(r["landing_error_s"]) < 1e-9 for r in by[label])
    # The example's timing is not the captured one on every cut.
    assert max(abs(r["lift_off_error_s"]) + abs(r["landing_error_s"]) for r in by["db fitted"]) > 0.01
    for label in ("db fitted", "db paper"):
        for r in by[label]:
            assert r["support_slide_mm"] < 1.0 and r["final_foot_mm"] < 1.0
    # The step with the database still keeps the foot closer to the capture than the naive blend.
    med = lambda lab, key: np.median([r[key] for r in by[lab]])  # noqa: E731
    assert med("db fitted", "foot_path_rmse_mm") < med("blend", "foot_path_rmse_mm")
    assert med("db fitted", "foot_speed_corr") > med("blend", "foot_speed_corr")


def test_markdown_region_is_replaced_in_place(loso, tmp_path):
    doc = tmp_path / "results.md"
    doc.write_text("# Results\n\nbefore\n\n" + evaluate.MARK_BEGIN + "\nkept\n" + evaluate.MARK_END + "\n\nafter\n")
    evaluate.write_loso(loso, doc)
    first = doc.read_text()
    evaluate.write_loso(loso, doc)
    assert doc.read_text() == first
    assert "before" in first and "after" in first and "\nkept\n" in first
    assert first.count(evaluate.LOSO_BEGIN) == 1 and evaluate.LOSO_HEADING in first
    assert "| stepping-foot path RMSE <= 0.5 x blend" in first
