"""Section 4: the stepping foot's path, speed and clearance.

The foot moves as a point-to-point reach: along the straight segment from its
start to its target, with a bell-shaped speed ``a * exp(-(x - c)^2 / 2w^2)``
over normalised time x in the foot window, ``a`` scaled so the area under the
speed equals the distance. The fitted model lets the bell be skewed (two
widths) and sit on a floor, as captured speeds are; both models lift the
ankle by a clearance bump so the foot never scrapes the floor.
Positions are world coordinates in file units, times in seconds.
"""

import numpy as np

GRID = 2001  # samples of the normalised window used to integrate the bell


def bell(x: np.ndarray, model) -> np.ndarray:
    """Unscaled speed shape (peak 1) at normalised times ``x`` (0..1 is the window)."""
    c = model.foot_centre
    w = np.where(x < c, model.foot_width_early, model.foot_width_late)
    g = np.exp(-((x - c) ** 2) / (2.0 * w**2))
    inside = (x >= 0.0) & (x <= 1.0)
    return np.where(inside, model.foot_floor + (1.0 - model.foot_floor) * g, 0.0)


def bell_area(model) -> float:
    """Integral of :func:`bell` over the unit window (done once; ``a = D / area``)."""
    x = np.linspace(0.0, 1.0, GRID)
    return float(np.trapezoid(bell(x, model), x))


def progress(x: np.ndarray, model) -> np.ndarray:
    """Fraction of the distance covered (0..1, monotone) at normalised times ``x``."""
    grid = np.linspace(0.0, 1.0, GRID)
    speed = bell(grid, model)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(grid))])
    return np.interp(x, grid, cum / cum[-1])


def window(model, duration: float, timings) -> tuple:
    """Start and end (seconds) of the foot's bell: whole transition or lift-off..landing."""
    if model.foot_window == "swing":
        return float(timings[1]), float(timings[2])
    return 0.0, float(duration)


def plan(start: np.ndarray, target: np.ndarray, times: np.ndarray, model, duration, timings,
         up_axis: int, leg_length: float) -> dict:
    """The stepping ankle's desired trajectory.

    start, target: (3,) world ankle positions at the first and last frame.
    times: (F,) seconds from the transition start.
    Returns {"position": (F, 3), "speed": (F,) file units/s along the path,
    "progress": (F,), "amplitude": a (file units/s), "window": (begin, end) s,
    "clearance": peak lift in file units}.
    """
    begin, end = window(model, duration, timings)
    span = max(end - begin, 1e-9)
    x = (times - begin) / span
    s = progress(x, model)
    chord = target - start
    ground = chord.copy()
    ground[up_axis] = 0.0
    distance = float(np.linalg.norm(ground))
    lift = (model.clearance[0] + model.clearance[1] * distance / leg_length) * leg_length
    lift = lift if distance > 1e-3 * leg_length else 0.0
    position = start + s[:, None] * chord
    position[:, up_axis] += lift * 4.0 * s * (1.0 - s)
    amplitude = float(np.linalg.norm(chord)) / (bell_area(model) * span)
    return {
        "position": position,
        "speed": amplitude * bell(x, model),
        "progress": s,
        "amplitude": amplitude,
        "window": (begin, end),
        "clearance": lift,
        "distance": distance,
    }
