"""The evaluation on a small real set (a LAFAN1 take and a ReActIdle take, each group held out
in turn): what it measures, that nothing learned sees its held-out group, and the floors the
full evaluation reports holding here too."""

import numpy as np
import pytest

from stepcli.research import cases as case_set
from stepcli.research import evaluate, metrics
from tests.conftest import mocap_file

METHODS = tuple(m for m in evaluate.METHODS if m.label in ("naive blend", "industry", "stepcli"))


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    paths = [mocap_file("lafan1/push1_subject2.bvh"), mocap_file("reactidle/013_acted.bvh")]
    return evaluate.run(paths, tmp_path_factory.mktemp("evaluate"), methods=METHODS, protocols=("a", "b"))


def test_cases_and_groups():
    clip = case_set.load([mocap_file("lafan1/push1_subject2_walk.bvh")])[0]
    assert clip.group == "lafan1/subject2"
    assert case_set.group_of("x/reactidle/013_acted.bvh") == "reactidle"
    for case in case_set.cases_of(clip):
        i, j = case_set.window(case, "a")
        assert (i, j) == (case.lift_off - 1, case.landing)
        bi, bj = case_set.window(case, "b")
        assert bi <= i and bj >= j and (j - i) > 0


def test_each_group_is_scored_by_a_model_fitted_without_it(result):
    groups = [f["group"] for f in result["folds"]]
    assert groups == ["lafan1/subject2", "reactidle"]
    models = [f["model"] for f in result["folds"]]
    # Fitted on the other group only: the two folds' fits differ.
    assert models[0]["timing_before"] != models[1]["timing_before"]
    assert all(f["examples"]["all"] > 0 for f in result["folds"])
    assert {r["group"] for r in result["same_take"]} == set(groups)


def test_the_tool_is_given_no_captured_timing(result):
    rows = evaluate.select(result["same_take"], method="stepcli", protocol="b")
    errors = [abs(r["t1"] - r["captured_t1"]) + abs(r["t2"] - r["captured_t2"]) for r in rows]
    assert max(errors) > 1e-3  # inferred, not copied from the capture


def test_stepcli_keeps_its_constraints(result):
    for protocol in ("a", "b"):
        rows = evaluate.select(result["same_take"], method="stepcli", protocol=protocol)
        assert all(r["side_ok"] for r in rows)
        assert max(r["final_foot_mm"] for r in rows) < 1.0
        # The pivot point is pinned; the heel or toe lifting about it moves a few millimetres.
        assert max(r["support_slide_mm"] for r in rows) < 5.0
        naive = evaluate.select(result["same_take"], method="naive blend", protocol=protocol)
        assert evaluate.worst(naive, "support_slide_mm") > 10.0


def test_stepcli_follows_the_capture_closer_than_the_naive_blend(result):
    for protocol in ("a", "b"):
        ours = evaluate.select(result["same_take"], method="stepcli", protocol=protocol)
        naive = evaluate.select(result["same_take"], method="naive blend", protocol=protocol)
        for key in ("foot_path_cm", "com_path_cm"):
            assert evaluate.mean(ours, key) < evaluate.mean(naive, key), (protocol, key)
        # Fitted on one other take each, the whole body is not yet better everywhere (it is
        # over all captures, docs/results.md); here it stays near the blend's.
        assert evaluate.mean(ours, "joint_cm") < 1.25 * evaluate.mean(naive, "joint_cm")
        assert evaluate.mean(ours, "com_accel_ratio") < evaluate.mean(naive, "com_accel_ratio")
        assert evaluate.mean(ours, "jump_start_com") < evaluate.mean(naive, "jump_start_com")
        assert evaluate.mean(ours, "foot_speed_corr") > 0.6


def test_markdown_region_is_replaced_in_place(result, tmp_path):
    doc = tmp_path / "results.md"
    doc.write_text("# Results\n\nbefore\n\n" + evaluate.MARK_BEGIN + "\nkept\n" + evaluate.MARK_END + "\n\nafter\n")
    evaluate.write(result, doc)
    first = doc.read_text()
    evaluate.write(result, doc)
    assert doc.read_text() == first
    assert "before" in first and "after" in first and "\nkept\n" not in first
    assert first.count(evaluate.MARK_BEGIN) == 1 and "| stepping-foot path RMSE, cm |" in first


def test_contact_slide_counts_points_on_the_floor_only():
    class Body:
        up_axis, leg_length, legs = 1, 100.0, {"left": None}

        @staticmethod
        def ground(p):
            return p[..., [0, 2]]

    frames = 11
    toe = np.zeros((frames, 3))
    ankle = np.zeros((frames, 3))
    ankle[:, 0] = np.linspace(0.0, 2.0, frames)    # the heel moves 2 units ...
    ankle[:, 1] = np.linspace(0.0, 5.0, frames)    # ... while lifting 5: down only for its first frame
    tr = metrics.Trajectories(None, None, None, {"left_ankle": ankle, "left_toe": toe}, 1 / 30)
    assert metrics.contact_slide(tr, (0, frames - 1), Body, "left") == pytest.approx(0.0)
    assert metrics.contact_rolls(tr, (0, frames - 1), Body, "left")  # the heel leaves the floor: a roll
    ankle[:, 1] = 0.0                              # a heel turning on the floor slides
    assert metrics.contact_slide(tr, (0, frames - 1), Body, "left") == pytest.approx(2.0)
    assert not metrics.contact_rolls(tr, (0, frames - 1), Body, "left")  # both on the floor throughout


def test_the_results_check_catches_a_number_edited_by_hand(result, tmp_path):
    doc = tmp_path / "results.md"
    evaluate.write(result, doc)
    text = doc.read_text()
    assert evaluate.stale_lines(text, result) == []
    row = next(line for line in text.splitlines() if line.startswith("| stepping-foot path RMSE, cm |"))
    edited = row.replace(row.split("|")[2], " 0.123 (0.456) ", 1)
    stale = evaluate.stale_lines(text.replace(row, edited, 1), result)
    assert stale == ["-" + edited, "+" + row]
    assert evaluate.stale_lines(text.replace(evaluate.MARK_END, ""), result)  # no region at all
