"""Footprint planning (stepcli.step.plan): parsing, and routes that keep every
step within its limits and end in the start stance's shape at the target."""

import numpy as np
import pytest

from stepcli.errors import StepcliError, UsageError
from stepcli.step import plan

L = 86.0  # leg length, file units
FEET = {"left": np.array([10.0, 0.0]), "right": np.array([-10.0, 0.0])}
FACING = np.pi / 2  # +z; the left foot is at +x


def _walk(prints, feet=FEET):
    """Per step: (travel, reach from the support ankle), replaying the plan."""
    feet, out = dict(feet), []
    for fp in prints:
        other = "right" if fp.side == "left" else "left"
        out.append((np.linalg.norm(fp.position - feet[fp.side]), np.linalg.norm(fp.position - feet[other])))
        feet[fp.side] = fp.position
    return out, feet


def test_parse_footprints_sides_points_and_facings():
    prints = plan.parse_footprints("L:1,2; R:-3.5,4@90;left:0,0@-45")
    assert [p.side for p in prints] == ["left", "right", "left"]
    assert np.allclose(prints[1].position, [-3.5, 4.0])
    assert prints[0].facing is None and prints[1].facing == pytest.approx(np.pi / 2)
    assert prints[2].facing == pytest.approx(-np.pi / 4)


@pytest.mark.parametrize("text", ["", "X:1,2", "L:1", "L:1,2,3", "L:1,nan", "L:a,b", "R:1,2@x"])
def test_parse_footprints_rejects_bad_items(text):
    with pytest.raises(UsageError):
        plan.parse_footprints(text)


def test_parse_durations_and_timings():
    assert plan.parse_numbers("0.5", 3, "--durations") == [0.5] * 3
    assert plan.parse_numbers(None, 2, "--durations") is None
    with pytest.raises(UsageError):
        plan.parse_numbers("0.5,0", 2, "--durations")
    assert plan.parse_timings("0.1:0.4,0.2:0.5", 2) == [(0.1, 0.4), (0.2, 0.5)]
    with pytest.raises(UsageError):
        plan.parse_timings("0.4:0.1", 1)


def test_far_target_alternates_within_limits_and_ends_in_the_start_stance():
    limits = plan.Limits.for_body(L)
    target = FEET["left"] + np.array([0.0, 2.5 * L])
    prints = plan.route(FEET, FACING, "left", target, FACING, limits)
    assert len(prints) > 2 and prints[-1].side == "left"
    assert np.allclose(prints[-1].position, target)
    assert all(a.side != b.side for a, b in zip(prints, prints[1:]))
    walked, feet = _walk(prints)
    assert max(t for t, _ in walked) <= 0.8 * L + 1e-9
    assert max(r for _, r in walked) <= plan.REACH_LEGS * L
    # The stance shape (the right ankle 20 units to -x of the left) is kept.
    assert np.allclose(feet["left"] - feet["right"], FEET["left"] - FEET["right"])
    # Fewest steps: one fewer breaks the travel limit (2.5 L in strides of at most 0.8 L per foot).
    with pytest.raises(StepcliError, match="--max-steps"):
        plan.route(FEET, FACING, "left", target, FACING, limits, max_steps=len(prints) - 1)


def test_turn_on_the_spot_splits_into_steps_of_at_most_45_degrees():
    limits = plan.Limits.for_body(L)
    final = FACING + np.radians(120.0)
    prints = plan.route(FEET, FACING, "right", None, final, limits)
    facings = [FACING] + [fp.facing for fp in prints]
    assert np.degrees(np.abs(np.diff(facings))).max() <= 45.0 + 1e-9
    assert prints[-1].facing == pytest.approx(final)
    _, feet = _walk(prints)
    # Both feet end rotated by 120 degrees about the unchanged stance midpoint.
    for side in plan.SIDES:
        assert np.allclose(feet[side], plan.rotate(FEET[side], np.radians(120.0)), atol=1e-9)


def test_sideways_route_never_crosses_the_feet():
    limits = plan.Limits.for_body(L)
    # A sidestep to the right (-x) closed by the left foot: the right foot leads.
    target = FEET["left"] + np.array([-2.0 * L, 0.0])
    prints = plan.route(FEET, FACING, "left", target, FACING, limits)
    assert prints[0].side == "right" and len(prints) <= 8
    feet = dict(FEET)
    for fp in prints:
        feet[fp.side] = fp.position
        assert feet["left"][0] - feet["right"][0] >= 0.5 * 20.0 - 1e-9


def test_beyond_reach_uses_the_support_ankle():
    near = FEET["right"] + np.array([0.0, 1.2 * L])
    assert not plan.beyond_reach(FEET, near, "left", L)
    assert plan.beyond_reach(FEET, FEET["right"] + np.array([0.0, 1.4 * L]), "left", L)
    # auto: within reach if either foot could step there.
    assert not plan.beyond_reach(FEET, FEET["left"] + np.array([0.0, 1.25 * L]), "auto", L)
