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


def _pendulum_case(fps: float, frames: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    times = np.arange(frames) / fps
    timings = (0.0, 0.3 * times[-1], 0.7 * times[-1], times[-1])
    com_start, com_end, cop_start, cop_end, support = (rng.normal(0.0, 30.0, 2) for _ in range(5))
    v_start, v_end = rng.normal(0.0, 20.0, 2), rng.normal(0.0, 20.0, 2)
    return dict(com_start=com_start, com_end=com_end, v_start=v_start, v_end=v_end, cop_start=cop_start,
                cop_end=cop_end, support=support, times=times, timings=timings, height=90.0, gravity=981.0)


def _dense_pendulum(case) -> np.ndarray:
    """The pendulum's least squares as a dense matrix (what it was before issue 22), for checking."""
    plan = com_path.pendulum(**case)
    times, dt = case["times"], case["times"][1] - case["times"][0]
    k = 1.0 / (plan.omega * dt) ** 2
    frames = len(times)
    fixed = {0: case["com_start"], 1: case["com_start"] + case["v_start"] * dt,
             frames - 2: case["com_end"] - case["v_end"] * dt, frames - 1: case["com_end"]}
    rows, rhs = np.zeros((frames - 2, frames - 4)), plan.cop_plan[1:-1].copy()
    for r, f in enumerate(range(1, frames - 1)):
        for g, coef in ((f - 1, -k), (f, 1.0 + 2.0 * k), (f + 1, -k)):
            if g in fixed:
                rhs[r] -= coef * fixed[g]
            else:
                rows[r, g - 2] = coef
    inner = np.linalg.lstsq(rows, rhs, rcond=None)[0]
    return np.concatenate([[fixed[0], fixed[1]], inner, [fixed[frames - 2], fixed[frames - 1]]])


@pytest.mark.parametrize("fps, frames", [(30, 5), (30, 6), (30, 25), (24, 97), (120, 97), (120, 361), (1000, 400)])
def test_pendulum_is_the_dense_least_squares(fps, frames):
    """The banded solve gives the dense least squares' trajectory (to float noise, 1e-9 of a unit) and meets
    the ends exactly: A's and B's positions and velocities."""
    case = _pendulum_case(fps, frames)
    plan = com_path.pendulum(**case)
    np.testing.assert_allclose(plan.position, _dense_pendulum(case), rtol=0, atol=1e-9)
    dt = 1.0 / fps
    np.testing.assert_allclose(plan.position[[0, -1]], [case["com_start"], case["com_end"]], atol=1e-12)
    np.testing.assert_allclose((plan.position[1] - plan.position[0]) / dt, case["v_start"], atol=1e-8)
    np.testing.assert_allclose((plan.position[-1] - plan.position[-2]) / dt, case["v_end"], atol=1e-8)


def test_pendulum_memory_is_linear_in_frames():
    """Issue 22: 99,001 frames (9.9 s at 10 kHz, inside the limits) asked a dense (F-2) x (F-4) matrix,
    73 GiB (MemoryError); 1 kHz over 12 s took 150 s and SIGTERM waited for it. Now the plan of 99,001
    frames is made, and the memory it allocates (tracemalloc counts numpy's arrays) grows with the
    frames, not with their square."""
    import tracemalloc

    plan = com_path.pendulum(**_pendulum_case(10_000.0, 99_001))
    assert plan.position.shape == (99_001, 2) and np.isfinite(plan.position).all()
    peaks = {}
    for frames in (6_001, 24_001):
        tracemalloc.start()
        try:
            com_path.pendulum(**_pendulum_case(10_000.0, frames))
            peaks[frames] = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
    assert peaks[24_001] < 30e6, peaks  # the dense matrix alone was 4.6e9 bytes
    assert peaks[24_001] / peaks[6_001] < 5.0, peaks  # the square would be 16
