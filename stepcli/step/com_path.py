"""Section 5: the projected centre of mass, its path and its speed.

Path: a quadratic Bezier on the floor from the start COM to the end COM whose
middle control point lies on the line from the chord's midpoint to the
support ankle (at the ankle in the paper). Speed along it: piecewise linear
over three phases delimited by t0..t3 (push-off, free fall, landing), the
free-fall slope fixed by the inverted pendulum, m2 = k g sin(theta), the other
speeds solved so the area under the speed equals the path length D.
Ground points are (..., 2) in the floor's two axes, file units; times seconds.
"""

import numpy as np

SAMPLES = 1025  # Bezier samples for the arc-length table


def control_point(start, end, support, bend: float) -> np.ndarray:
    """The Bezier middle control point: ``bend`` of the way from the chord midpoint to the support ankle."""
    mid = 0.5 * (start + end)
    return mid + bend * (support - mid)


def bezier(p0, p1, p2, u) -> np.ndarray:
    """Points of the quadratic Bezier at parameters ``u`` (...,) -> (..., 2)."""
    u = np.asarray(u, dtype=float)[..., None]
    return (1 - u) ** 2 * p0 + 2 * (1 - u) * u * p1 + u**2 * p2


def arc_length(p0, p1, p2) -> tuple:
    """(u, cumulative length) tables over the curve, for inverting arc length."""
    u = np.linspace(0.0, 1.0, SAMPLES)
    pts = bezier(p0, p1, p2, u)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=-1)
    return u, np.concatenate([[0.0], np.cumsum(seg)])


def point_at_distance(p0, p1, p2, distance) -> np.ndarray:
    """Ground points at arc lengths ``distance`` (...,) along the curve."""
    u, cum = arc_length(p0, p1, p2)
    return bezier(p0, p1, p2, np.interp(distance, cum, u))


def speed_knots(timings, length: float, v_start: float, v_end: float, m2: float) -> dict:
    """Speeds at t0..t3 of the three-phase profile whose area is ``length``.

    timings: (t0, t1, t2, t3) seconds. v_start, v_end: speeds at t0 and t3
    (file units/s), m2: the free-fall slope (file units/s^2). The unknown
    speed at lift-off v1 follows from the area (the profile is linear in it);
    where it comes out negative, the free-fall slope is reduced until it is
    zero, and where that is not enough the end speeds are scaled down: the
    result says which ("clamped").
    Returns {"speeds": (4,), "slopes": (m1, m2, m3), "clamped": str or None}.
    """
    t0, t1, t2, t3 = (float(t) for t in timings)
    d01, d12, d23 = t1 - t0, t2 - t1, t3 - t2
    clamped = None

    def lift_speed(m, v0, v3):
        num = length - 0.5 * v0 * d01 - 0.5 * m * d12**2 - 0.5 * (m * d12 + v3) * d23
        den = 0.5 * d01 + d12 + 0.5 * d23
        return num / den

    v0, v3 = v_start, v_end
    v1 = lift_speed(m2, v0, v3)
    if v1 < 0.0:
        # Area fixed with v1 = 0: solve for the slope instead.
        ends = 0.5 * v0 * d01 + 0.5 * v3 * d23
        m2_fit = (length - ends) / (0.5 * d12**2 + 0.5 * d12 * d23) if d12 > 0 else 0.0
        if m2_fit >= 0.0:
            clamped = f"free-fall slope reduced from {m2:.4g} to {m2_fit:.4g} so the lift-off speed is not negative"
            m2 = m2_fit
        else:
            scale = length / ends if ends > 0 else 0.0
            clamped = f"free-fall slope set to 0 and end speeds scaled by {scale:.3g} to fit the COM displacement"
            m2, v0, v3 = 0.0, v0 * scale, v3 * scale
        v1 = max(lift_speed(m2, v0, v3), 0.0)
    v2 = v1 + m2 * d12
    speeds = np.array([v0, v1, v2, v3])
    slopes = (
        (v1 - v0) / d01 if d01 > 0 else 0.0,
        m2,
        (v3 - v2) / d23 if d23 > 0 else 0.0,
    )
    return {"speeds": speeds, "slopes": slopes, "clamped": clamped}


def speed_at(times, timings, speeds) -> np.ndarray:
    """The piecewise-linear speed at ``times`` (seconds)."""
    return np.interp(times, np.asarray(timings, float), speeds)


def distance_at(times, timings, speeds) -> np.ndarray:
    """Arc length covered by ``times``: the exact integral of the piecewise-linear speed."""
    knots = np.asarray(timings, float)
    times = np.clip(np.asarray(times, float), knots[0], knots[-1])
    seg_len = 0.5 * (speeds[1:] + speeds[:-1]) * np.diff(knots)
    before = np.concatenate([[0.0], np.cumsum(seg_len)])
    k = np.clip(np.searchsorted(knots, times, side="right") - 1, 0, len(knots) - 2)
    dt = times - knots[k]
    span = np.maximum(knots[k + 1] - knots[k], 1e-12)
    slope = (speeds[k + 1] - speeds[k]) / span
    return before[k] + speeds[k] * dt + 0.5 * slope * dt**2


def lean_slope(support_ankle, com, up_axis: int, gravity: float, gain: float) -> tuple:
    """Free-fall slope m2 = gain * g * sin(theta) and theta (radians).

    theta is the lean between the vertical and the support leg, taken as the
    line from the support ankle to the COM (the inverted pendulum's rod);
    ``gravity`` in file units/s^2.
    """
    rod = np.asarray(com, float) - np.asarray(support_ankle, float)
    cos = rod[up_axis] / max(np.linalg.norm(rod), 1e-12)
    theta = float(np.arccos(np.clip(cos, -1.0, 1.0)))
    return gain * gravity * np.sin(theta), theta


def plan(com_start, com_end, support, times, timings, model, v_start, v_end, m2) -> dict:
    """The desired projected COM on every frame.

    com_start, com_end, support: (2,) ground points (file units).
    times: (F,) seconds. Returns {"position": (F, 2), "speed": (F,),
    "length": D, "control": (2,), "knots": ..., "clamped": ...}.
    """
    p1 = control_point(com_start, com_end, support, model.com_bend)
    _, cum = arc_length(com_start, p1, com_end)
    length = float(cum[-1])
    knots = speed_knots(timings, length, v_start, v_end, m2)
    dist = np.minimum(distance_at(times, timings, knots["speeds"]), length)
    return {
        "position": point_at_distance(com_start, p1, com_end, dist),
        "speed": speed_at(times, timings, knots["speeds"]),
        "length": length,
        "control": p1,
        **knots,
    }
