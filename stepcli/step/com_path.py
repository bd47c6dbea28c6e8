"""Section 5: the projected centre of mass, its path and its speed.

The paper's model (:func:`plan`, ``--model paper``): a quadratic Bezier on the
floor from the start COM to the end COM whose middle control point lies on the
line from the chord's midpoint to the support ankle (at the ankle in the
paper); the speed along it piecewise linear over three phases delimited by
t0..t3 (push-off, free fall, landing), the free-fall slope fixed by the
inverted pendulum, m2 = k g sin(theta), the other speeds solved so the area
under the speed equals the path length D.

The fitted model (:func:`pendulum`) takes the pendulum the paper uses to
motivate both literally: the COM moves as a linear inverted pendulum over a
centre of pressure that must lie under the support foot while the other is in
the air, from A's position and velocity to B's; the path and its speed come out
together, and the weight shifts only as far as that requires.
Ground points are (..., 2) in the floor's two axes, file units; times seconds.
"""

from dataclasses import dataclass

import numpy as np

SAMPLES = 1025  # Bezier samples for the arc-length table
WEIGHT_SHIFT_S = 0.15  # pendulum: how long the centre of pressure takes to move onto the support foot and back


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


@dataclass(frozen=True)
class BezierPlan:
    """The paper's COM plan: ``position`` (F, 2), ``speed`` (F,) along the path (units/s),
    ``length`` D, the Bezier ``control`` point (2,), the profile's ``speeds`` at t0..t3 and
    ``slopes`` (m1, m2, m3), what was ``clamped`` (or None), the lean ``theta`` (radians),
    ``m2_model`` before clamping, the end speeds ``v_start``/``v_end``, and ``source``
    ("model", or "example" when an example's progress replaced the three-phase speed)."""

    position: np.ndarray
    speed: np.ndarray
    length: float
    control: np.ndarray
    speeds: np.ndarray
    slopes: tuple
    clamped: str | None
    theta: float
    m2_model: float
    v_start: float
    v_end: float
    source: str = "model"


def plan(com_start, com_end, support, times, timings, model, v_start, v_end, m2, theta) -> BezierPlan:
    """The paper's desired projected COM on every frame.

    com_start, com_end, support: (2,) ground points (file units). times: (F,)
    seconds; v_start, v_end: speeds along the path at t0 and t3; m2 and theta
    the pendulum's free-fall slope and lean (:func:`lean_slope`).
    """
    p1 = control_point(com_start, com_end, support, model.com_bend)
    _, cum = arc_length(com_start, p1, com_end)
    length = float(cum[-1])
    knots = speed_knots(timings, length, v_start, v_end, m2)
    dist = np.minimum(distance_at(times, timings, knots["speeds"]), length)
    return BezierPlan(
        position=point_at_distance(com_start, p1, com_end, dist),
        speed=speed_at(times, timings, knots["speeds"]),
        length=length, control=p1, speeds=knots["speeds"], slopes=knots["slopes"], clamped=knots["clamped"],
        theta=theta, m2_model=m2, v_start=v_start, v_end=v_end,
    )


@dataclass(frozen=True)
class PendulumPlan:
    """The fitted COM plan: ``position`` (F, 2), ``speed`` (F,) (units/s), path ``length``,
    the CoP the trajectory implies ``cop`` (F, 2) and its schedule ``cop_plan`` (F, 2),
    ``omega`` (1/s) and the pendulum ``height`` (file units)."""

    position: np.ndarray
    speed: np.ndarray
    length: float
    cop: np.ndarray
    cop_plan: np.ndarray
    omega: float
    height: float
    source: str = "model"


def pendulum(com_start, com_end, v_start, v_end, cop_start, cop_end, support, times, timings,
             height: float, gravity: float) -> PendulumPlan:
    """The projected COM as a linear inverted pendulum over a moving centre of pressure.

    Beyond the paper's path-and-speed model (which section 5 motivates with
    the same pendulum): the COM x obeys x'' = omega^2 (x - z), z the centre of
    pressure (CoP) on the floor, omega = sqrt(g / COM height). While the foot
    is in the air the CoP can only be under the support foot (``support``);
    in the WEIGHT_SHIFT_S before lift-off it moves there from A's CoP
    ``cop_start``, in the WEIGHT_SHIFT_S after landing on to B's ``cop_end``
    (timings t0..t3; where the stances are shorter, within them). The
    COM starts at ``com_start`` moving at ``v_start`` and ends at ``com_end``
    moving at ``v_end`` (exactly: the seams continue A's and B's motion); in
    between, frame by frame, it is the trajectory whose CoP stays closest (least
    squares) to that schedule. So the weight shifts toward the support foot only
    as far and as early as the pendulum needs: not again when it is already over
    the foot, little in a small quick step, and it falls toward the landing
    point while the foot is in the air, with no acceleration spike anywhere.

    Ground points (2,) and velocities (2,) in file units and units/s; times (F,)
    seconds at one frame time; ``height`` of the COM above the floor (file units)
    and ``gravity`` (units/s^2) give omega.
    """
    omega = float(np.sqrt(gravity / max(height, 1e-12)))
    times = np.asarray(times, float)
    frames = len(times)
    t0, t1, t2, t3 = (float(t) for t in timings)
    # The weight goes over to the support foot in the WEIGHT_SHIFT_S before lift-off and
    # back onto both feet in the WEIGHT_SHIFT_S after landing (or what the stances leave).
    knots = [t0, max(t0, t1 - WEIGHT_SHIFT_S), t1, t2, min(t3, t2 + WEIGHT_SHIFT_S), t3]
    plan_z = np.stack([np.interp(times, knots, [c0, c0, s, s, c3, c3])
                       for c0, s, c3 in zip(cop_start, support, cop_end)], axis=-1)
    if frames < 5:
        u = (times - times[0]) / max(times[-1] - times[0], 1e-12)
        position = com_start + (u * u * (3.0 - 2.0 * u))[:, None] * (com_end - com_start)
        return _pendulum_out(position, plan_z, plan_z, times, omega, height)
    position = pendulum_through(plan_z, com_start, v_start, com_end, v_end, times, omega)
    k = 1.0 / (omega * float(times[1] - times[0])) ** 2
    cop = position.copy()
    cop[1:-1] = position[1:-1] - k * (position[2:] - 2.0 * position[1:-1] + position[:-2])
    cop[0], cop[-1] = plan_z[0], plan_z[-1]
    return _pendulum_out(position, cop, plan_z, times, omega, height)


def pendulum_through(plan_z, com_start, v_start, com_end, v_end, times, omega: float) -> np.ndarray:
    """(F, 2) the linear inverted pendulum's COM (x'' = omega^2 (x - z), omega in 1/s) from ``com_start``
    moving at ``v_start`` to ``com_end`` moving at ``v_end`` at ``times`` (F >= 5, one frame time apart,
    seconds), its centre of pressure z closest in least squares to ``plan_z`` (F, 2) frame by frame."""
    dt = float(times[1] - times[0])
    k = 1.0 / (omega * dt) ** 2
    # x_0, x_1 and x_{F-2}, x_{F-1} fix the end positions and velocities; the unknowns are x_2 .. x_{F-3}.
    ends = (com_start, com_start + v_start * dt, com_end - v_end * dt, com_end)
    return np.concatenate([np.stack(ends[:2]), _least_cop_error(plan_z, ends, k), np.stack(ends[2:])])


def _least_cop_error(plan_z, ends, k: float) -> np.ndarray:
    """The inner positions x_2 .. x_{F-3} (F-4, 2) whose CoP is closest to ``plan_z`` (F, 2), least squares.

    The CoP of frame f = 1 .. F-2 is z_f = x_f - k (x_{f+1} - 2 x_f + x_{f-1}); ``ends`` holds the fixed
    x_0, x_1, x_{F-2}, x_{F-1}. Frames 2 .. F-3 give a square tridiagonal system T x = c, frames 1 and
    F-2 two more rows touching only the first and the last unknown, U^T x = d. With y = T x and
    V = T^-1 U the least-squares solution is y = (I + V V^T)^-1 (c + V d) (Woodbury: a 2x2 solve) and
    x = T^-1 y: time and memory linear in frames (a dense least squares was cubic and quadratic), and
    as accurate, both limited by T's conditioning.
    """
    first, second, penultimate, last = ends
    inner = len(plan_z) - 4
    c = plan_z[2:-2].copy()
    c[0] += k * second
    c[-1] += k * penultimate
    d = np.stack([plan_z[1] + k * first - (1.0 + 2.0 * k) * second,
                  plan_z[-2] + k * last - (1.0 + 2.0 * k) * penultimate])
    u = np.zeros((inner, 2))
    u[0, 0] = u[-1, 1] = -k
    v = _tridiagonal_solve(k, u)
    g = c + v @ d
    y = g - v @ np.linalg.solve(np.eye(2) + v.T @ v, v.T @ g)
    return _tridiagonal_solve(k, y)


def _tridiagonal_solve(k: float, rhs: np.ndarray) -> np.ndarray:
    """x (n, m) with (1 + 2k) x_i - k (x_{i-1} + x_{i+1}) = rhs_i (n, m), x_{-1} = x_n = 0.

    Gaussian elimination down the band and substitution back up (the Thomas algorithm, what LAPACK's
    gtsv does here: the matrix is diagonally dominant, 1 + 2k against 2k, so it needs no pivoting and
    is stable). Each row depends on the one before, so it loops, on Python floats, a column at a time:
    numpy calls on single rows cost more, and scipy's banded solvers would add scipy's import to every
    transition.
    """
    diag = 1.0 + 2.0 * k
    pivots, carries, pivot = [], [], diag  # row i eliminated: x_i = reduced_i + carry_i x_{i+1}
    for _ in range(len(rhs)):
        pivots.append(pivot)
        carries.append(k / pivot)
        pivot = diag - k * carries[-1]
    out = np.empty_like(rhs, dtype=float)
    for column in range(rhs.shape[1]):
        reduced, previous = [], 0.0
        for value, pivot in zip(rhs[:, column].tolist(), pivots):
            previous = (value + k * previous) / pivot
            reduced.append(previous)
        after = 0.0
        for i in range(len(reduced) - 1, -1, -1):
            after = reduced[i] = reduced[i] + carries[i] * after
        out[:, column] = reduced
    return out


def _pendulum_out(position, cop, plan_z, times, omega, height) -> PendulumPlan:
    steps = np.linalg.norm(np.diff(position, axis=0), axis=-1)
    return PendulumPlan(position=position, speed=np.linalg.norm(np.gradient(position, times, axis=0), axis=-1),
                        length=float(steps.sum()), cop=cop, cop_plan=plan_z, omega=omega, height=height)
