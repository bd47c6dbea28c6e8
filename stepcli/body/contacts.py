"""Foot contacts and steps, from foot heights above the floor and foot speeds.

A foot is in contact on a frame when its ankle or its toe (the toe joint, or
the ankle's End Site on skeletons without toes) is both near its own grounded
height and nearly still. Every threshold is a fraction of the leg length per
second or of the leg length, so units do not matter; contacts enter and leave
through separate thresholds (hysteresis), and too-short contacts or gaps are
dropped, so one noisy frame does not split a contact. See docs/contacts.md.

Heights are along the body's up axis and speeds in the world frame, file
units; frame indices count from 0.
"""

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from . import kinematics, quat
from .skeleton import SIDES

# Thresholds, as fractions of the leg length (hip-to-ankle), and times in seconds.
HEIGHT_ON = 0.05     # a point this far above its grounded height may be in contact ...
HEIGHT_OFF = 0.08    # ... and stays in contact until it rises this far
SPEED_ON = 0.30      # leg lengths per second, to enter a contact ...
SPEED_OFF = 0.50     # ... and to leave it
SPEED_STILL = 0.12   # both feet this still count as "at rest"
FLOOR_PERCENTILE = 5.0
SMOOTH_S = 0.10      # speeds are median-filtered over this window against capture noise
MEDIAN_SAMPLES = 15  # ... of at most this many frames, evenly spaced (every frame up to 150 fps)
MIN_CONTACT_S = 0.10
MIN_GAP_S = 0.10
REST_S = 0.20        # double stance this long around a step makes it "from rest"
# A heel strike: the ankle within HEEL_FLOOR of its grounded height, the toe higher than the ankle
# (each above its own grounded height) by HEEL_PITCH, the ankle slower than HEEL_SPEED L/s: the foot
# is down on its heel, rolling forward onto its sole. (The ankle then still moves, about the heel.)
HEEL_FLOOR = 0.03
HEEL_PITCH = 0.015
HEEL_SPEED = 1.5
STANDING_PELVIS = 0.5  # pelvis at least this far above the lower ankle: standing, not kneeling or lying


@dataclass(frozen=True)
class Step:
    """One step: a foot leaves the floor while the other stays down, and lands.

    side:         "left" or "right", the stepping foot.
    lift_off:     first frame the stepping foot is off the floor.
    landing:      first frame it is back in contact.
    from_rest:    the double stances before lift-off and after landing each
                  hold both feet still for at least REST_S on end, and the
                  body is standing (:func:`standing`) before and after.
    stance_before: (start, end) frames, end exclusive, of the double stance
                  that ends at lift-off.
    stance_after: (start, end) frames, end exclusive, of the double stance
                  that starts at landing.
    distance:     ground-plane displacement of the stepping ankle from the
                  last frame before lift-off to landing, file units.
    """

    side: str
    lift_off: int
    landing: int
    from_rest: bool
    stance_before: tuple
    stance_after: tuple
    distance: float


def foot_points(motion, body, world=None) -> dict:
    """World positions of each foot's ankle and toe: side -> (F, 2, 3), file units.

    The toe is the toe joint, else the ankle's End Site, else the ankle again.
    world: the motion's (world_rot, world_pos) of the feet at least, when the
    caller has them (:func:`feet_forward`).
    """
    world_rot, world_pos = feet_forward(motion, body) if world is None else world
    out = {}
    for side, leg in body.legs.items():
        ankle = world_pos[:, leg.ankle]
        site = motion.skeleton.end_sites[leg.ankle]
        if leg.toe is not None:
            toe = world_pos[:, leg.toe]
        elif site is not None:
            toe = ankle + quat.rotate(world_rot[:, leg.ankle], np.asarray(site, float))
        else:
            toe = ankle
        out[side] = np.stack([ankle, toe], axis=1)
    return out


def feet_forward(motion, body):
    """World rotations and positions (F, J, ...) of the feet, the pelvis and the joints
    above them (NaN elsewhere): what contacts need, without the arms and head."""
    feet = [body.pelvis] + [j for leg in body.legs.values() for j in (leg.ankle, leg.toe) if j is not None]
    return kinematics.motion_forward(motion, feet)


def floor_heights(points: dict, body) -> np.ndarray:
    """Grounded heights (2,) of the ankle and of the toe, file units along up.

    A low percentile over both feet and all frames: robust to a few frames of
    marker noise below the floor, and to the feet being off the floor most
    of the time as long as each is down in some frames.
    """
    heights = np.concatenate([p[..., body.up_axis] for p in points.values()], axis=0)
    return percentile(heights, FLOOR_PERCENTILE)


def percentile(values: np.ndarray, p: float) -> np.ndarray:
    """``np.percentile(values, p, axis=0)`` for 0 <= p <= 100 (its default linear
    method), step for step: numpy's own imports numpy.ma on first use, which costs
    a sixth of a one-shot transition."""
    virtual = (len(values) - 1) * (p / 100.0)
    below = min(int(np.floor(virtual)), len(values) - 1)
    above = min(below + 1, len(values) - 1)
    ordered = np.partition(values, sorted({below, above}), axis=0)
    a, b = ordered[below], ordered[above]
    gamma = virtual - below
    return b - (b - a) * (1.0 - gamma) if gamma >= 0.5 else a + (b - a) * gamma


def speeds(points: np.ndarray, frame_time: float) -> np.ndarray:
    """Speed (F, ...) of points (F, ..., 3), file units per second.

    Central differences, then a running median over SMOOTH_S (at least 3
    frames): a single-frame jump in a position spikes the two neighbouring
    velocities only, which a median of three discards.
    """
    velocity = np.gradient(points, frame_time, axis=0) if len(points) > 1 else np.zeros_like(points)
    speed = np.linalg.norm(velocity, axis=-1)
    width = max(3, int(round(SMOOTH_S / frame_time)) | 1)
    return running_median(speed, width)


def running_median(values: np.ndarray, width: int) -> np.ndarray:
    """Median over ``width`` (odd) consecutive frames centred on each frame of
    ``values`` (F, ...), the ends repeated beyond the clip; of every frame of the
    window up to MEDIAN_SAMPLES frames wide (scipy's ``ndimage.median_filter(values,
    (width, 1, ...), mode="nearest")``, exactly: a median of an odd count is one of
    the values, the middle one, which a partition finds), and of MEDIAN_SAMPLES or so
    evenly spaced ones across a wider window (a high frame rate), so the cost per
    frame stays bounded and a spike of a few frames still falls out.
    """
    half = width // 2
    stride = -(-width // MEDIAN_SAMPLES)
    reach = half // stride * stride
    padded = np.concatenate([np.repeat(values[:1], half, axis=0), values, np.repeat(values[-1:], half, axis=0)])
    window = sliding_window_view(padded, width, axis=0)[..., half - reach:half + reach + 1:stride]
    middle = window.shape[-1] // 2
    return np.partition(window, middle, axis=-1)[..., middle]


def hysteresis(on: np.ndarray, stay: np.ndarray) -> np.ndarray:
    """(F,) bool: true from a frame where ``on`` holds for as long as ``stay`` holds.

    ``on`` implies ``stay``; runs of ``stay`` containing no ``on`` frame are dropped.
    """
    out = np.zeros_like(stay)
    for start, end in runs(stay):
        hits = np.flatnonzero(on[start:end])
        if hits.size:
            out[start + hits[0]:end] = True
    return out


def runs(mask: np.ndarray) -> list:
    """(start, end) index pairs, end exclusive, of the runs of True in a (F,) bool array."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def clean(mask: np.ndarray, min_run: int, min_gap: int) -> np.ndarray:
    """Fill False gaps shorter than ``min_gap`` inside, then drop True runs shorter than ``min_run``."""
    out = mask.copy()
    for start, end in runs(~out):
        if 0 < start and end < len(out) and end - start < min_gap:
            out[start:end] = True
    for start, end in runs(out):
        if end - start < min_run:
            out[start:end] = False
    return out


def foot_contacts(motion, body, points: dict | None = None, heel_strikes: bool = False) -> dict:
    """Per-frame contact of each foot: side -> (F,) bool.

    A foot is down where its ankle or toe is low and slow (entering and leaving through
    separate thresholds). With ``heel_strikes``, also where it has struck the floor heel first
    (HEEL_FLOOR, HEEL_PITCH, HEEL_SPEED): in a walk the landing foot's ankle still rolls
    forward over the heel while the trailing foot's toe pushes off, and without that the
    two feet are never down together (what ``inspect`` and the viewer show, and what a
    ``--concat`` B holds its feet by). Without it, a landing is where the foot is also
    nearly still: what the shipped parameters, the step databases and the stepping foot's
    style were measured with (docs/contacts.md)."""
    points = foot_points(motion, body) if points is None else points
    floor = floor_heights(points, body)
    L = body.leg_length
    min_run = max(1, int(round(MIN_CONTACT_S / motion.frame_time)))
    min_gap = max(1, int(round(MIN_GAP_S / motion.frame_time)))
    out = {}
    for side, p in points.items():
        height = p[..., body.up_axis] - floor
        speed = speeds(p, motion.frame_time)
        on = np.any((height < HEIGHT_ON * L) & (speed < SPEED_ON * L), axis=1)
        stay = np.any((height < HEIGHT_OFF * L) & (speed < SPEED_OFF * L), axis=1)
        if heel_strikes:
            heel = (height[:, 0] < HEEL_FLOOR * L) & (height[:, 1] - height[:, 0] > HEEL_PITCH * L) \
                & (speed[:, 0] < HEEL_SPEED * L)
            on, stay = on | heel, stay | heel
        out[side] = clean(hysteresis(on, stay), min_run, min_gap)
    return out


def standing(world_pos: np.ndarray, body) -> np.ndarray:
    """(...,) bool: the pelvis is STANDING_PELVIS leg lengths or more above the
    lower ankle (world positions (..., J, 3)), so the feet carry the body."""
    up = body.up_axis
    ankles = np.minimum(world_pos[..., body.legs["left"].ankle, up], world_pos[..., body.legs["right"].ankle, up])
    return world_pos[..., body.pelvis, up] - ankles >= STANDING_PELVIS * body.leg_length


def double_stance(contacts: dict) -> np.ndarray:
    """(F,) bool: both feet in contact."""
    return contacts["left"] & contacts["right"]


def find_steps(motion, body, contacts: dict | None = None, heel_strikes: bool = False) -> list:
    """The steps of a clip, in time order: gaps in one foot's contact during
    which the other foot stays down, from double stance to double stance."""
    world = feet_forward(motion, body)
    points = foot_points(motion, body, world)
    contacts = foot_contacts(motion, body, points, heel_strikes) if contacts is None else contacts
    both = double_stance(contacts)
    stance = runs(both)
    rest = max(1, int(round(REST_S / motion.frame_time)))
    still = _still(points, body, motion.frame_time)
    upright = standing(world[1], body)
    steps = []
    for side in SIDES:
        other = contacts[SIDES[1 - SIDES.index(side)]]
        for lift, land in runs(~contacts[side]):
            if lift == 0 or land == len(both) or not other[lift - 1:land + 1].all():
                continue
            before = next(r for r in stance if r[1] == lift)
            after = next(r for r in stance if r[0] == land)
            quiet = _has_run(still[before[0]:before[1]], rest) and _has_run(still[after[0]:after[1]], rest) \
                and upright[lift - 1] and upright[land]
            ankle = points[side][:, 0]
            distance = float(np.linalg.norm(body.ground(ankle[land] - ankle[lift - 1])))
            steps.append(Step(side, lift, land, bool(quiet), before, after, distance))
    return sorted(steps, key=lambda s: s.lift_off)


def _has_run(mask: np.ndarray, length: int) -> bool:
    """Whether ``mask`` holds on at least ``length`` consecutive frames."""
    return any(end - start >= length for start, end in runs(mask))


def _still(points: dict, body, frame_time: float) -> np.ndarray:
    """(F,) bool: every foot point of both feet slower than SPEED_STILL leg lengths per second."""
    limit = SPEED_STILL * body.leg_length
    return np.all([np.all(speeds(p, frame_time) < limit, axis=1) for p in points.values()], axis=0)
