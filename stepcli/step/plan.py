"""Beyond the paper's one step: footprint sequences and their planning.

The paper ends where a target lies beyond one step's reach ("this requires
motion planning which is beyond the scope of this paper"). Here a plan is a
list of footprints, each a stepping foot, a floor point for its ankle and the
body's facing once it has landed; :mod:`stepcli.step.sequence` synthesises one
paper step per footprint. :func:`route` plans such a list automatically: the
feet alternate, the final stance keeps the start stance's shape (each foot's
offset from the stance midpoint, in the body's frame) turned to the final
facing, and every step stays within a travel, a reach and a turn limit.

Floor points are (2,) in the floor's two axes (x, z for Y-up), world frame,
file units. Facings are radians, the angle of the body's forward floor
vector from the first floor axis towards the second (``atan2(v, u)``: for
Y-up, 0 faces +x and 90 degrees faces +z), the same sense in which
:func:`stepcli.step.stages.place` turns a positive yaw.
"""

from dataclasses import dataclass

import numpy as np

from .. import limits
from ..errors import StepcliError, UsageError
from ..body import contacts, kinematics
from ..body.skeleton import foot_heading
from .transition import REACH_LEGS

SIDES = ("left", "right")
TRAVEL_LEGS = 0.8  # longest ankle travel per planned step, in leg lengths, without a step database
TURN_DEG = 45.0  # most a planned step turns the body, or twists it over the planted foot
MAX_STEPS = 8
NARROWEST = 0.5  # the feet never come closer sideways than this share of the start stance width
CLOSED_LEGS = 0.01  # a foot this close (leg lengths) to its final place need not step


@dataclass(frozen=True)
class Footprint:
    """One step of a plan: ``side`` ("left"/"right") lands its ankle on
    ``position`` (2,), and the body then faces ``facing`` (radians, or None:
    unchanged)."""

    side: str
    position: np.ndarray
    facing: float | None = None

    def as_dict(self) -> dict:
        return {"side": self.side, "position": self.position,
                "facing_deg": None if self.facing is None else float(np.degrees(self.facing))}


@dataclass(frozen=True)
class Limits:
    """What one planned step may do: ankle ``travel`` and support-to-target
    ``reach`` (file units), body ``turn`` per step (radians); ``closed``: how
    near (file units) a foot must end to its place in the final stance."""

    travel: float
    reach: float
    turn: float
    closed: float

    @classmethod
    def for_body(cls, leg_length: float, travel_legs: float = TRAVEL_LEGS, turn_deg: float = TURN_DEG):
        return cls(travel_legs * leg_length, REACH_LEGS * leg_length, float(np.radians(turn_deg)),
                   CLOSED_LEGS * leg_length)


def parse_footprints(text: str) -> list:
    """``"L:x,z;R:x,z@deg;..."`` -> [Footprint]; the facing after ``@`` is in degrees."""
    prints = []
    for k, item in enumerate(s.strip() for s in text.split(";")):
        if not item:
            continue
        try:
            foot, rest = item.split(":")
            point, _, facing = rest.partition("@")
            x, z = (limits.plain_float(v) for v in point.split(","))
            angle = limits.plain_float(facing) if facing else None
        except ValueError:
            raise UsageError(f"--footprints item {k + 1} '{item}': expected L:X,Z or R:X,Z, optionally @DEGREES") from None
        side = {"l": "left", "left": "left", "r": "right", "right": "right"}.get(foot.strip().lower())
        values = [x, z] + ([angle] if angle is not None else [])
        if side is None or not np.all(np.isfinite(values)):
            raise UsageError(f"--footprints item {k + 1} '{item}': the foot is L or R and the numbers finite")
        prints.append(Footprint(side, np.array([x, z]), None if angle is None else float(np.radians(angle))))
    if not prints:
        raise UsageError("--footprints is empty")
    return prints


def parse_numbers(text: str | None, count: int, name: str) -> list | None:
    """A comma list of ``count`` positive seconds (one value repeats) or None (none given)."""
    if text is None:
        return None
    try:
        values = [limits.plain_float(v) for v in text.split(",")]
    except ValueError:
        raise UsageError(f"{name} '{text}': expected comma-separated seconds") from None
    if len(values) == 1:
        values = values * count
    if len(values) != count or not all(np.isfinite(v) and v > 0 for v in values):
        raise UsageError(f"{name} needs {count} positive values (one per footprint), got '{text}'")
    return values


def parse_timings(text: str | None, count: int) -> list | None:
    """``"t1:t2,t1:t2,..."`` (lift-off and landing seconds from each step's start) -> [(t1, t2)] or None."""
    if text is None:
        return None
    try:
        pairs = [tuple(limits.plain_float(v) for v in item.split(":")) for item in text.split(",")]
    except ValueError:
        raise UsageError(f"--timings '{text}': expected T1:T2 per footprint, comma-separated") from None
    if len(pairs) != count or not all(len(p) == 2 and 0 <= p[0] < p[1] for p in pairs):
        raise UsageError(f"--timings needs {count} pairs T1:T2 with 0 <= T1 < T2, got '{text}'")
    return pairs


def angle_of(v) -> float:
    """Facing (radians) of a floor vector (2,)."""
    return float(np.arctan2(v[1], v[0]))


def wrap(angle: float) -> float:
    """An angle brought into [-pi, pi)."""
    return float((angle + np.pi) % (2.0 * np.pi) - np.pi)


def rotate(v: np.ndarray, angle: float) -> np.ndarray:
    """Floor vectors (..., 2) turned by ``angle`` radians (the facing's sense)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


def stance_of(body, skeleton, world_rot, world_pos) -> tuple:
    """({side: ankle floor point (2,)}, facing) of one pose: the facing is the
    direction both feet point to on average (their ankle-to-toe headings)."""
    feet = {side: body.ground(world_pos[body.legs[side].ankle]) for side in SIDES}
    toes = sum(foot_heading(body, world_rot, world_pos, side, skeleton) for side in SIDES)
    return feet, angle_of(toes)


def beyond_reach(feet: dict, target, stepping: str, leg_length: float) -> bool:
    """Whether ``target`` (2,) is farther than one step reaches from the support
    ankle ("auto": from both, since either foot could step)."""
    sides = SIDES if stepping == "auto" else (stepping,)
    other = {"left": "right", "right": "left"}
    return all(np.linalg.norm(np.asarray(target) - feet[other[s]]) > REACH_LEGS * leg_length for s in sides)


def route(feet: dict, facing: float, side: str, target, final_facing: float, limits: Limits,
          max_steps: int = MAX_STEPS) -> list:
    """The fewest alternating footprints from the stance ``feet`` (facing
    ``facing``) that end with ``side``'s ankle on ``target`` (None: turning on
    the spot, the stance midpoint kept) and the body facing ``final_facing``.

    Each foot's places are the start stance moved and turned by a share u of
    the whole way (the midpoint along a straight line, the facing evenly).
    Two schedules of u are tried for each step count: every foot covers its
    way in equal strides, or the stance advances evenly and a last step
    closes it. A plan is kept when every step moves its ankle at most
    ``limits.travel``, lands within ``limits.reach`` of the support ankle,
    turns the body and twists it over the support foot at most
    ``limits.turn``, and keeps the feet apart sideways; StepcliError if
    ``max_steps`` are not enough.
    """
    mid = 0.5 * (feet["left"] + feet["right"])
    turn = wrap(final_facing - facing)
    offsets = {s: feet[s] - mid for s in SIDES}
    end_mid = mid if target is None else np.asarray(target, float) - rotate(offsets[side], turn)

    def place_at(s, u):
        return Footprint(s, mid + u * (end_mid - mid) + rotate(offsets[s], u * turn), facing + u * turn)

    finals = {s: place_at(s, 1.0).position for s in SIDES}
    width = _sideways(feet, facing)
    for count in range(1, max_steps + 1):
        for schedule in (_equal_strides, _closing):
            prints = [place_at(s, u) for s, u in schedule(count, side)]
            if _feasible(prints, feet, facing, finals, width, limits):
                return prints
    way = max(np.linalg.norm(finals[s] - feet[s]) for s in SIDES)
    raise StepcliError(
        f"reaching the stance needs more than --max-steps {max_steps} steps (a foot travels "
        f"{way:.4g} units and turns {abs(np.degrees(turn)):.4g} degrees; a step moves a foot at most "
        f"{limits.travel:.4g} and turns at most {np.degrees(limits.turn):.4g})"
    )


def travel(feet: dict, prints: list) -> float:
    """Total ankle travel (file units) of a plan from the stance ``feet``."""
    feet, total = dict(feet), 0.0
    for fp in prints:
        total += float(np.linalg.norm(fp.position - feet[fp.side]))
        feet[fp.side] = fp.position
    return total


def _order(count: int, last: str) -> list:
    """Alternating stepping feet, ``count`` of them, ending with ``last``."""
    other = "right" if last == "left" else "left"
    return [last if (count - k) % 2 == 1 else other for k in range(count)]


def _equal_strides(count: int, last: str) -> list:
    """[(side, u)]: each foot's j-th of its n steps reaches u = j / n."""
    order = _order(count, last)
    seen = {s: 0 for s in SIDES}
    out = []
    for s in order:
        seen[s] += 1
        out.append((s, seen[s] / order.count(s)))
    return out


def _closing(count: int, last: str) -> list:
    """[(side, u)]: step k reaches u = k / (count - 1), the last step closing the stance at u = 1."""
    order = _order(count, last)
    if count == 1:
        return [(last, 1.0)]
    return [(s, min(1.0, (k + 1) / (count - 1))) for k, s in enumerate(order)]


def _sideways(feet: dict, facing: float) -> float:
    """Left ankle minus right ankle across the facing direction (signed, file units)."""
    forward = rotate(np.array([1.0, 0.0]), facing)
    d = feet["left"] - feet["right"]
    return float(forward[0] * d[1] - forward[1] * d[0])


def _feasible(prints, feet, facing, finals, width, limits) -> bool:
    feet = dict(feet)
    yaw = {s: facing for s in SIDES}  # each foot's facing, since it last landed
    body = facing
    for fp in prints:
        other = "right" if fp.side == "left" else "left"
        turned = (abs(wrap(fp.facing - body)) > limits.turn + 1e-9
                  or abs(wrap(fp.facing - yaw[other])) > limits.turn + 1e-9)
        if (np.linalg.norm(fp.position - feet[fp.side]) > limits.travel
                or np.linalg.norm(fp.position - feet[other]) > limits.reach or turned):
            return False
        feet[fp.side], yaw[fp.side], body = fp.position, fp.facing, fp.facing
        if _sideways(feet, body) * np.sign(width) < NARROWEST * abs(width):
            return False
    return all(np.linalg.norm(feet[s] - finals[s]) <= limits.closed for s in SIDES) and \
        all(abs(wrap(yaw[s] - body)) <= limits.turn for s in SIDES)


def captured(clip, body, first: int, count: int) -> tuple:
    """Footprints, durations, (lift-off, landing) timings and seam frames of
    ``count`` captured steps of ``clip`` from its ``first`` (contacts.find_steps),
    to replay a capture with :func:`stepcli.step.sequence.chain`:
    each step runs from the middle of the stance before it to the middle of the
    stance after (the first from 0.4 s before lift-off, the last to 0.4 s after landing)."""
    steps = contacts.find_steps(clip, body)[first:first + count]
    fps = round(1.0 / clip.frame_time)
    bounds = [max(steps[0].stance_before[0], steps[0].lift_off - int(0.4 * fps))]
    bounds += [(s.stance_after[0] + s.stance_after[1] - 1) // 2 for s in steps[:-1]]
    bounds.append(min(steps[-1].stance_after[1] - 1, steps[-1].landing + int(0.4 * fps)))
    world_rot, world_pos = kinematics.motion_forward(clip)
    prints, durations, timings = [], [], []
    for k, s in enumerate(steps):
        feet, facing = stance_of(body, clip.skeleton, world_rot[bounds[k + 1]], world_pos[bounds[k + 1]])
        prints.append(Footprint(s.side, feet[s.side], facing))
        durations.append((bounds[k + 1] - bounds[k]) * clip.frame_time)
        timings.append(((s.lift_off - bounds[k]) * clip.frame_time, (s.landing - bounds[k]) * clip.frame_time))
    return prints, durations, timings, np.array(bounds)
