"""Section 4: the stepping foot's path, speed and clearance.

The foot moves as a point-to-point reach: along the straight segment from its
start to its target, with a bell-shaped speed ``a * exp(-(x - c)^2 / 2w^2)``
over normalised time x, ``a`` scaled so the area under the speed over the
transition equals the distance. The paper's bell spans the transition
(x = 0..1 from the first to the last frame) with one width. The fitted model
normalises time by the swing instead (x = 0 at lift-off, 1 at landing) and is
skewed (an early and a late width), because captured ankles start moving
before contact detection sees them leave the floor and stop sharply at
landing: its tails run on over the whole transition rather than being cut at
lift-off and landing, and are brought to the foot's own speeds at the two seams
(:func:`speed_shape`: A's foot may already be lifting, B's still settling; at
rest that eases them to zero). A floor (a fraction of the peak, inside
0 <= x <= 1) is kept for the shape the fit may ask for. The paper's model lifts the
ankle by a clearance bump; the fitted one plans its heights with :mod:`stepcli.step.swing`.
Positions are world coordinates in file units, times in seconds.
"""

from dataclasses import dataclass, field

import numpy as np

GRID = 2001  # samples of the transition used to integrate the bell


def gaussian(x, centre, width) -> np.ndarray:
    """The paper's bell (1) with peak 1: exp(-(x - centre)^2 / 2 width^2), broadcasting."""
    return np.exp(-((np.asarray(x, float) - centre) ** 2) / (2.0 * np.square(width)))


def bell(x: np.ndarray, model) -> np.ndarray:
    """Unscaled speed shape (peak 1 without a floor) at normalised times ``x``."""
    x = np.asarray(x, float)
    c = model.foot_centre
    g = gaussian(x, c, np.where(x < c, model.foot_width_early, model.foot_width_late))
    inside = (x >= 0.0) & (x <= 1.0)
    return np.where(inside, model.foot_floor + (1.0 - model.foot_floor) * g, g)


def _cumulative(model, lo: float, hi: float) -> tuple:
    """(grid over lo..hi, trapezoid integral of the bell from lo at each grid point)."""
    grid = np.linspace(lo, hi, GRID)
    speed = bell(grid, model)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(grid))])
    return grid, cum


def bell_area(model, lo: float = 0.0, hi: float = 1.0) -> float:
    """Integral of :func:`bell` from ``lo`` to ``hi`` (the transition in normalised time; ``a = D / area``)."""
    return float(_cumulative(model, lo, hi)[1][-1])


def density(x: np.ndarray, model, lo: float = 0.0, hi: float = 1.0) -> np.ndarray:
    """The bell scaled to unit area over lo..hi: speed over distance per unit of x (zero outside)."""
    x = np.asarray(x, float)
    return np.where((x >= lo) & (x <= hi), bell(x, model) / bell_area(model, lo, hi), 0.0)


def progress(x: np.ndarray, model, lo: float = 0.0, hi: float = 1.0) -> np.ndarray:
    """Fraction of the distance covered (0 at ``lo``, 1 at ``hi``, monotone) at normalised times ``x``."""
    grid, cum = _cumulative(model, lo, hi)
    return np.interp(x, grid, cum / cum[-1])


def window(model, duration: float, timings) -> tuple:
    """Start and end (seconds) of the interval that maps to x = 0..1: the transition, or lift-off..landing."""
    if model.foot_window == "swing":
        return float(timings[1]), float(timings[2])
    return 0.0, float(duration)


def normalise(times, model, duration: float, timings) -> tuple:
    """(x at ``times``, x at the transition's start, x at its end, window span in seconds)."""
    begin, end = window(model, duration, timings)
    span = max(end - begin, 1e-9)
    return (np.asarray(times, float) - begin) / span, -begin / span, (duration - begin) / span, span


def lift_height(distance: float, model, leg_length: float) -> float:
    """Peak ankle lift (file units) for a step of ground ``distance`` (file units): never
    negative (a fitted line may fall below zero beyond the steps it was fitted on)."""
    if distance <= 1e-3 * leg_length:
        return 0.0
    return max(model.clearance[0] + model.clearance[1] * model.within_fit(distance / leg_length), 0.0) * leg_length


def _fade(t, span: float) -> np.ndarray:
    """1 at t = 0 easing (smoothstep) to 0 at ``span`` seconds."""
    u = np.clip(np.asarray(t, float) / max(span, 1e-9), 0.0, 1.0)
    return 1.0 - u * u * (3.0 - 2.0 * u)


@dataclass(frozen=True)
class FootPlan:
    """The stepping ankle's desired trajectory (world, file units, seconds).

    position (F, 3), speed (F,) along the path (units/s), progress (F,) 0..1 along
    the chord; amplitude: the bell's scale a (units/s); window: (begin, end) s of
    x = 0..1; clearance: peak lift; distance: floor length of the step; end_speeds:
    the along-chord speeds at the first and last frame it matches (A's and B's);
    detour: sideways bend around the support ankle (0 when none); toe_pitch_deg:
    {side: largest pitch-up that kept a toe above the floor}; source: "model" or "example".
    """

    position: np.ndarray
    speed: np.ndarray
    progress: np.ndarray
    amplitude: float
    window: tuple
    clearance: float
    distance: float
    end_speeds: tuple = (0.0, 0.0)
    detour: float = 0.0
    toe_pitch_deg: dict = field(default_factory=dict)
    source: str = "model"


def speed_shape(times, model, duration: float, timings, end_speeds=(0.0, 0.0)) -> tuple:
    """(shape, a): the foot speed (units/s per unit of distance) on ``times`` as the sum
    a * bell + seam terms, integrating to 1 over the transition.

    The paper's bell spans the transition and starts and ends at rest. The fitted
    bell spans the swing (lift-off t1 to landing t2) and its tails are brought to
    the speeds at the two seams, ``end_speeds`` (v0, v1) per unit distance (1/s):
    a term (v0 - a bell(0)) fading out (smoothstep) by the bell's peak, and its mirror
    at the end, so the speed leaves A's and reaches B's exactly. Where A and B stand
    still (v = 0) this eases the tails to rest, as a taper would.
    """
    t = np.asarray(times, float)
    x, _, _, span = normalise(t, model, duration, timings)
    bell_t = bell(x, model)
    grid = _grid(duration)
    g_bell = bell(normalise(grid, model, duration, timings)[0], model)
    if model.foot_window != "swing":
        area = _area(g_bell, grid)
        return bell_t / area, 1.0 / area
    v0, v1 = (max(float(v), 0.0) for v in end_speeds)
    peak = float(timings[1]) + model.foot_centre * span
    k0, k1 = _fade(grid, peak), _fade(duration - grid, duration - peak)
    b0, b1 = float(g_bell[0]), float(g_bell[-1])
    # Area 1: a * B + (v0 - a b0) K0 + (v1 - a b1) K1 = 1, linear in a.
    big_b, big_k0, big_k1 = (_area(f, grid) for f in (g_bell, k0, k1))
    a = (1.0 - v0 * big_k0 - v1 * big_k1) / max(big_b - b0 * big_k0 - b1 * big_k1, 1e-12)
    if a <= 0.0:  # the seam speeds alone would carry the foot past its target: scale them down
        scale = 1.0 / max(v0 * big_k0 + v1 * big_k1, 1e-12)
        v0, v1, a = v0 * scale * 0.5, v1 * scale * 0.5, 0.5 / max(big_b - b0 * big_k0 - b1 * big_k1, 1e-12)
    shape = a * bell_t + (v0 - a * b0) * _fade(t, peak) + (v1 - a * b1) * _fade(duration - t, duration - peak)
    return np.maximum(shape, 0.0), a


def _grid(duration: float) -> np.ndarray:
    """GRID samples of the transition, seconds: where the speed is integrated."""
    return np.linspace(0.0, float(duration), GRID)


def _area(values, grid) -> float:
    """Trapezoid integral of ``values`` over ``grid``."""
    return float(np.sum(0.5 * (values[1:] + values[:-1]) * np.diff(grid)))


def hermite(z0, z1, v0, v1, times, duration: float) -> np.ndarray:
    """Cubic from ``z0`` moving at ``v0`` to ``z1`` arriving at ``v1`` over ``duration`` seconds."""
    u = np.clip(np.asarray(times, float) / max(duration, 1e-12), 0.0, 1.0)
    return ((2 * u**3 - 3 * u**2 + 1) * z0 + (u**3 - 2 * u**2 + u) * duration * v0
            + (-2 * u**3 + 3 * u**2) * z1 + (u**3 - u**2) * duration * v1)


def plan(start: np.ndarray, target: np.ndarray, times: np.ndarray, model, duration, timings,
         up_axis: int, leg_length: float, end_speeds=(0.0, 0.0), end_drifts=(0.0, 0.0), height=None) -> FootPlan:
    """The stepping ankle's desired trajectory from ``start`` to ``target`` ((3,) world
    ankle positions at the first and last frame) at ``times`` (F,) seconds from the
    transition's start.

    The paper's model (``height`` None): along the straight segment, lifted by 4s(1 - s)
    times the clearance at progress s. The fitted model: along the floor chord with the
    bell's progress, leaving and reaching the seams' speeds ``end_speeds`` (units/s along
    the floor chord), at the heights ``height`` (F,) along up that the swing model plans
    (:mod:`stepcli.step.swing`: the lift, the heel-off and the heel-strike); sideways, the
    path leaves the chord and comes back to it with the seams' floor speeds across it,
    ``end_drifts`` (units/s, positive to the left of the chord: up x chord).
    """
    chord = target - start
    ground = chord.copy()
    ground[up_axis] = 0.0
    distance = float(np.linalg.norm(ground))
    along = distance if height is not None else float(np.linalg.norm(chord))
    per_unit = tuple(v / along for v in end_speeds) if along > 1e-12 else (0.0, 0.0)
    grid = _grid(duration)
    shape, a = speed_shape(grid, model, duration, timings, per_unit)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (shape[1:] + shape[:-1]) * np.diff(grid))])
    s = np.interp(times, grid, cum / cum[-1])
    if height is None:
        lift = lift_height(distance, model, leg_length)
        position = start + s[:, None] * chord
        position[:, up_axis] += lift * 4.0 * s * (1.0 - s)
    else:
        position = start + s[:, None] * ground
        position[:, up_axis] = height
        lift = float(np.max(height - (start[up_axis] + s * chord[up_axis]), initial=0.0))
        if distance > 1e-12:
            across = np.cross(np.eye(3)[up_axis], ground / distance)
            position += hermite(0.0, 0.0, end_drifts[0], end_drifts[1], times, duration)[:, None] * across
    return FootPlan(
        position=position,
        speed=along * speed_shape(times, model, duration, timings, per_unit)[0] / cum[-1],
        progress=s,
        amplitude=along * a / cum[-1],
        window=window(model, duration, timings),
        clearance=lift,
        distance=distance,
        end_speeds=tuple(float(v) for v in end_speeds),
    )


DETOUR_LEGS = 0.12  # the stepping ankle passes no closer than this to the support ankle, leg lengths


def detour(position, progress, start, target, support, up_axis: int, radius: float) -> tuple:
    """The path bent sideways around the support ankle where the straight segment
    passes closer than ``radius`` to it (a crossover step, beyond the paper).

    position: (F, 3) planned ankle path; progress: (F,) 0..1 along it; start,
    target, support: (3,) world points; radius in file units. The offset is
    perpendicular to the chord on the floor, away from the support ankle, as
    large as needed at the closest approach and fading like the clearance bump.
    Returns (new position (F, 3), largest offset in file units).
    """
    ground = [a for a in range(3) if a != up_axis]
    chord = (target - start)[ground]
    length = np.linalg.norm(chord)
    if length < 1e-9:
        return position, 0.0
    along = chord / length
    rel = (support - start)[ground]
    s_near = float(np.clip(rel @ along / length, 0.0, 1.0))
    side = along[0] * rel[1] - along[1] * rel[0]  # > 0: support on the left of the chord
    gap = abs(side) if 0.0 < s_near < 1.0 else np.linalg.norm(rel - s_near * chord)
    if gap >= radius:
        return position, 0.0
    away = np.array([along[1], -along[0]]) * (1.0 if side >= 0 else -1.0)
    peak = max(4.0 * s_near * (1.0 - s_near), 0.36)  # normalise the bump at the closest approach
    amount = (radius - gap) * np.clip(4.0 * progress * (1.0 - progress) / peak, 0.0, 1.0)
    out = position.copy()
    out[:, ground] += amount[:, None] * away
    return out, float(radius - gap)
