"""A small real-data evaluation (three LAFAN1 steps) holding the floors the full one meets."""

import numpy as np
import pytest

from stepcli.research import evaluate
from tests.conftest import mocap_file


@pytest.fixture(scope="module")
def clip():
    clips = evaluate.load_clips([mocap_file("lafan1/push1_subject2.bvh")])
    assert len(clips[0].cuts) >= 3
    clips[0].cuts = clips[0].cuts[:3]
    return clips[0]


@pytest.fixture(scope="module")
def same(clip):
    return {evaluate._label(m, k): [evaluate.same_take_case(clip, c, m, k) for c in clip.cuts]
            for m, k in evaluate.METHODS}


def test_support_foot_and_final_foot_within_a_millimetre(same):
    for row in same["fitted"] + same["paper"]:
        assert row["support_slide_mm"] < 1.0
        assert row["final_foot_mm"] < 1.0
        assert row["com_vs_desired_mm"] < 5.0
    # The naive blend slides the support foot: what the paper's method removes.
    assert max(r["support_slide_mm"] for r in same["blend"]) > 10.0


def test_fitted_follows_the_capture_closer_than_the_blend(same):
    def med(label, key):
        return float(np.median([r[key] for r in same[label]]))

    assert med("fitted", "foot_path_rmse_mm") <= 0.75 * med("blend", "foot_path_rmse_mm")
    assert med("fitted", "foot_speed_corr") >= 0.8
    assert med("fitted", "foot_speed_corr") > med("blend", "foot_speed_corr")


def test_across_takes_keeps_the_support_foot_and_the_legs(clip):
    other = evaluate.load_clips([mocap_file("lafan1/pushAndFall1_subject4.bvh")])[0]
    b_cut = next(c for c in other.cuts if c.side == clip.cuts[0].side)
    row = evaluate.across_case(clip, clip.cuts[0], other, b_cut, "step", "fitted")
    assert row["support_slide_mm"] < 1.0 and row["final_foot_mm"] < 1.0
    assert row["overstretch_mm"] <= 5.0 and row["com_vs_desired_mm"] < 5.0
    blend = evaluate.across_case(clip, clip.cuts[0], other, b_cut, "blend", None)
    assert blend["support_slide_mm"] > 10.0
