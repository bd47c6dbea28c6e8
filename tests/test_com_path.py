"""Section 5 COM model: Bezier endpoints and control point, speed knots' area."""

import numpy as np
import pytest

from stepcli.step import com_path

P0, P2, SUPPORT = np.array([0.0, 0.0]), np.array([20.0, 5.0]), np.array([12.0, -9.0])


def test_bezier_endpoints_and_paper_control_point():
    p1 = com_path.control_point(P0, P2, SUPPORT, 1.0)
    np.testing.assert_allclose(p1, SUPPORT)
    np.testing.assert_allclose(com_path.control_point(P0, P2, SUPPORT, 0.0), 0.5 * (P0 + P2))
    ends = com_path.bezier(P0, p1, P2, np.array([0.0, 1.0]))
    np.testing.assert_allclose(ends, [P0, P2])


def test_point_at_distance_walks_the_arc():
    p1 = com_path.control_point(P0, P2, SUPPORT, 0.4)
    _, cum = com_path.arc_length(P0, p1, P2)
    pts = com_path.point_at_distance(P0, p1, P2, np.linspace(0.0, cum[-1], 200))
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=-1)
    np.testing.assert_allclose(steps, cum[-1] / 199, rtol=1e-3)


@pytest.mark.parametrize("length, v0, v3, m2", [
    (30.0, 0.0, 0.0, 100.0),   # the paper: rest to rest
    (30.0, 15.0, 10.0, 50.0),  # moving ends
    (5.0, 0.0, 0.0, 400.0),    # clamped: the slope is reduced
    (2.0, 30.0, 30.0, 100.0),  # clamped: end speeds scaled down
])
def test_speed_knots_area_is_the_displacement(length, v0, v3, m2):
    timings = (0.0, 0.25, 0.55, 0.8)
    knots = com_path.speed_knots(timings, length, v0, v3, m2)
    assert com_path.distance_at(0.8, timings, knots["speeds"]) == pytest.approx(length, rel=1e-12)
    assert np.all(knots["speeds"] >= 0.0)
    if length < 10.0:
        assert knots["clamped"] is not None
    else:
        assert knots["clamped"] is None and knots["slopes"][1] == m2
    t = np.linspace(0.0, 0.8, 4001)
    assert np.trapezoid(com_path.speed_at(t, timings, knots["speeds"]), t) == pytest.approx(length, rel=1e-6)
    assert np.all(np.diff(com_path.distance_at(t, timings, knots["speeds"])) >= -1e-12)
