"""Beyond section 4: how the stepping foot lifts, pitches and comes down.

The paper moves the stepping ankle on a straight floor segment with a bell-shaped
speed (:mod:`stepcli.step.foot`, kept here as the ankle's floor path) and lifts it by
a bump. A person's foot does more: the heel peels while the ball stays down (the
foot pitches toe-down), the toes leave and clear the floor, and the heel strikes
before the ball comes down (the foot pitches toe-up). This module plans the two
heights that carry all of that, the ankle's and the toe point's (the toe joint, or
the ankle's End Site), each along the up axis in A's world and file units:

    z(t) = H(t) + L * A * (p(t) - P(t))

- H is the cubic from the point's height and vertical speed at A's last frame to
  B's at its first (:func:`stepcli.step.foot.hermite`): the seams, as the clips show them;
- p is a pulse (:func:`pulse`): 0 until the point starts rising, ``lead`` seconds
  before lift-off t1, 1 from its peak, ``peak`` of the swing after t1, until it starts
  to fall, ``fall`` of the swing after t1, and 0 again ``settle`` seconds after landing
  t2, easing in and out (C2): the toes held up until the heel strikes, say. Its times depend on
  which way the foot steps (:func:`shape_at`): stepping forward, the heel peels well
  before the toes leave and peaks just after, and the heel strikes first; stepping
  back, the toes leave first and the heel stays up until the ball has landed;
- A >= 0 is its amplitude, leg lengths: non-negative coefficients on the step's
  FEATURES (its length, its swing time, how much it goes forward), so the structure
  cannot lower a foot;
- P is the cubic with p's own values and rates at the two seams, so z leaves A and
  reaches B exactly, at their speeds, whatever part of the swing the window cuts.

The shapes (lead, peak, settle) and the amplitude coefficients are fitted to captured
steps (:func:`stepcli.research.fit.fit_swing`): each step's own pulse times by least
squares, their medians for steps back, sideways and forward as the model's (a crisp
typical step, not an average that blurs the heel-off), then the amplitudes over windows
cut at every protocol. Both
heights are kept at or above the lower of their two ends, and during the swing at
least MIN_CLEARANCE_LEGS above the floor. The foot's pitch follows from the two
heights: the toe point is a fixed distance from the ankle, so the planned ankle
orientation is turned about the foot's own lateral axis until the toe is at its
height (:func:`pitch_to`), and the leg's IK follows the foot.
"""

from dataclasses import dataclass

import numpy as np

from ..body import contacts, kinematics, quat
from . import seam
from .foot import hermite
from .stages import foot_point, forward_cosine, toe_point

FEATURES = ("1", "step length, leg lengths", "swing, s", "forward: the step's cosine with the foot's heading, if > 0")
SHAPE = ("lead, s", "peak, fraction of the swing", "fall, fraction of the swing", "settle, s")  # a pulse's times
DIRECTIONS = (-1.0, 0.0, 1.0)  # the step's cosine with the stepping foot's heading: back, sideways, forward
SIDEWAYS_COS = 0.5  # captured steps with |cosine| under this count as sideways when the shapes are fitted
MIN_CLEARANCE_LEGS = 0.01  # the ankle and the toe clear the floor by this much mid-swing (a design bound)
MAX_PITCH_SIN = 0.98  # a toe asked to be farther above or below the ankle than the foot is long stops short of vertical
MIN_SPAN_S = 1e-3  # a pulse's rise and fall last at least this long


def ease(x) -> np.ndarray:
    """The quintic ease (smootherstep) from 0 at x <= 0 to 1 at x >= 1, zero slope and curvature at both."""
    x = np.clip(np.asarray(x, float), 0.0, 1.0)
    return x**3 * (10.0 - 15.0 * x + 6.0 * x**2)


def pulse(times, timings, shape) -> np.ndarray:
    """(F,) the unit pulse of ``shape`` = (lead, peak, fall, settle) at ``times`` (F,) seconds, for
    lift-off and landing at ``timings[1]`` and ``timings[2]``: rising from t1 - lead to 1 at
    t1 + peak * (t2 - t1), held there until t1 + fall * (t2 - t1), falling to 0 at t2 + settle
    (see the module notes)."""
    t = np.asarray(times, float)
    t1, t2 = float(timings[1]), float(timings[2])
    lead, peak, fall, settle = (float(v) for v in shape)
    start = t1 - lead
    top = max(t1 + peak * (t2 - t1), start + MIN_SPAN_S)
    drop = max(t1 + fall * (t2 - t1), top)
    end = max(t2 + settle, drop + MIN_SPAN_S)
    return np.where(t < top, ease((t - start) / (top - start)), 1.0 - ease((t - drop) / (end - drop)))


def regressor(times, duration: float, timings, shape) -> np.ndarray:
    """(F,) :func:`pulse` less the cubic with its values and rates at the transition's two
    ends (see the module notes): a point's lift per unit amplitude, leg lengths."""
    ends = np.array([0.0, float(duration)])
    step = 1e-4 * max(float(duration), 1e-3)
    value = pulse(ends, timings, shape)
    rate = (pulse(ends + step, timings, shape) - pulse(ends - step, timings, shape)) / (2.0 * step)
    return pulse(times, timings, shape) - hermite(value[0], value[1], rate[0], rate[1], times, duration)


def features(distance_legs: float, swing_s: float, forward: float) -> np.ndarray:
    """(4,) FEATURES of a step: 1, its floor length in leg lengths, its swing in seconds, and
    ``forward`` (the cosine of its floor chord with the stepping foot's heading) if positive."""
    return np.array([1.0, float(distance_legs), float(swing_s), max(float(forward), 0.0)])


def shape_at(shapes, forward: float) -> np.ndarray:
    """(4,) a pulse's SHAPE for a step whose chord has cosine ``forward`` with the stepping
    foot's heading: ``shapes`` (3, 4), the shapes back, sideways and forward (DIRECTIONS),
    interpolated linearly between them."""
    shapes = np.asarray(shapes, float)
    return np.array([np.interp(forward, DIRECTIONS, shapes[:, k]) for k in range(len(SHAPE))])


def swing_window(times, timings) -> np.ndarray:
    """(F,) sin^2 of pi times the swing phase at ``times``: 0 outside lift-off..landing, 1 midway."""
    t1, t2 = float(timings[1]), float(timings[2])
    u = np.clip((np.asarray(times, float) - t1) / max(t2 - t1, 1e-6), 0.0, 1.0)
    return np.sin(np.pi * u) ** 2


@dataclass(frozen=True)
class SwingPlan:
    """The stepping foot's two heights over the transition (F,), along up in A's world, file
    units: ``ankle`` and ``toe`` (None for a foot without a toe point); ``scales``: the
    amplitudes' scale (ankle, toe) from the actor's own ``steps_seen`` (:func:`style`);
    ``source``: "model" or "example"."""

    ankle: np.ndarray
    toe: np.ndarray | None
    scales: tuple = (1.0, 1.0)
    steps_seen: int = 0
    source: str = "model"


@dataclass(frozen=True)
class PointSeams:
    """One foot point at the seams: its heights at the transition's first and last frame
    (``ends``), its vertical speeds there (``rises``, units/s: A's at its last frame, B's at its
    first) and its height standing on A's floor (``floor``); file units along up."""

    ends: tuple
    rises: tuple
    floor: float


def heights(*, times, duration, timings, seams: PointSeams, lift, leg_length) -> np.ndarray:
    """(F,) the height of one foot point, file units along up: the seams' cubic plus ``lift``
    (F,) leg lengths (:func:`model_lift` or :func:`example_lift`, zero with zero slope at the seams)."""
    z0, z1 = (float(v) for v in seams.ends)
    height = hermite(z0, z1, float(seams.rises[0]), float(seams.rises[1]), times, duration)
    height = height + np.asarray(lift) * leg_length
    # Neither the cubic (a foot coming down fast) nor a cut pulse may take a point below the lower
    # of its ends, and mid-swing it clears the floor by MIN_CLEARANCE_LEGS.
    low = min(z0, z1)
    floor = low + (max(float(seams.floor) - low, 0.0) + MIN_CLEARANCE_LEGS * leg_length) * swing_window(times,
                                                                                                       timings)
    return raised(height, np.maximum(floor, low), times, duration)


RAISE_PASSES = 4  # smooth raises tried before the last, hard, clamp


def raised(height, floor, times, duration: float) -> np.ndarray:
    """``height`` (F,) at or above ``floor`` (F,), raised smoothly where it dips below: by a bump
    that is flat at both ends of the transition (so A's and B's heights and speeds are kept) and
    peaks where the dip is deepest, repeated while a dip is left, then clamped. A clamp alone
    would stop a foot coming down fast dead on the floor in one frame."""
    t = np.asarray(times, float)
    out = np.asarray(height, float).copy()
    for _ in range(RAISE_PASSES):
        dip = floor - out
        k = int(np.argmax(dip))
        if dip[k] <= 0.0 or not 0 < k < len(t) - 1:
            break
        out = out + dip[k] * _bump(t / duration, float(t[k] / duration))
    return np.maximum(out, floor)


def _bump(u, peak: float) -> np.ndarray:
    """(F,) u^a (1 - u)^b scaled to 1 at ``peak`` (0 < peak < 1), a and b at least 2 (flat at u = 0 and 1)."""
    a, b = (2.0, 2.0 * (1.0 - peak) / peak) if peak <= 0.5 else (2.0 * peak / (1.0 - peak), 2.0)
    u = np.clip(u, 0.0, 1.0)
    return (u**a * (1.0 - u) ** b) / (peak**a * (1.0 - peak) ** b)


MAX_LIFT_LEGS = 0.25  # no pulse lifts a point more than this (a design bound a little above the shared captures' highest)


def amplitude_of(params, x) -> float:
    """A pulse's amplitude (leg lengths) for a step of :func:`features` ``x``: never negative, at most MAX_LIFT_LEGS."""
    return float(np.clip(np.dot(params[len(DIRECTIONS)], x), 0.0, MAX_LIFT_LEGS))


def model_lift(times, duration, timings, params, x, forward: float) -> np.ndarray:
    """(F,) the model's lift (leg lengths above the seams' cubic) at ``times`` for a step of
    :func:`features` ``x`` and ``forward`` cosine: its amplitude times its pulse's :func:`regressor`."""
    shape = shape_at(params[:len(DIRECTIONS)], forward)
    return amplitude_of(params, x) * regressor(times, duration, timings, shape)


def example_lift(times, duration, index, lift) -> np.ndarray:
    """(F,) a recorded step's ``lift`` (leg lengths above its own seams' cubic, at each of its
    frames) at its frames ``index`` (F,) (our frames' time warp onto it), less the cubic with
    its values and rates at our two ends, so it too leaves A and reaches B as they are."""
    warped = np.interp(index, np.arange(len(lift)), lift)
    if len(times) < 2:
        return np.zeros_like(warped)
    rate = np.gradient(warped, times)
    return warped - hermite(warped[0], warped[-1], rate[0], rate[-1], times, duration)


def plan(*, times, duration, timings, model, distance_legs, forward, leg_length, ankle: PointSeams,
         toe: PointSeams | None = None, scales=(1.0, 1.0), steps_seen=0, example=None,
         peel_inside: bool = False) -> SwingPlan:
    """The stepping foot's :class:`SwingPlan` at ``times`` (F,) seconds for a step of
    ``distance_legs`` whose chord has cosine ``forward`` with the stepping foot's heading,
    with the swing ``timings`` (t0..t3): the ankle's and the toe's heights from their seams
    (``ankle``, ``toe``), lifted by the model's pulses, their amplitudes times ``scales``
    (ankle, toe: :func:`style`, from ``steps_seen`` steps), or by a recorded step's lifts:
    ``example`` = (its :class:`Observed`, our frames' index into it), scaled to the requested
    step as the model scales them (section 7: the example's swing, not an idealised one); file
    units, seconds. ``peel_inside``: the foot stands flat at the first frame, so no pulse starts
    before it (a lead longer than the time to lift-off is shortened to it)."""
    # The amplitudes grow with the step's length (non-negative coefficients), so a step longer than
    # the fitted ones is read as it is, where a line that could fall below zero was clipped.
    x = features(distance_legs, model.within_swings(timings[2] - timings[1]), forward)
    out = []
    for seams, params, scale, name in ((ankle, model.swing_ankle, scales[0], "ankle"),
                                       (toe, model.swing_toe, scales[1], "toe")):
        if seams is None:
            out.append(None)
            continue
        seen, index = example if example is not None else (None, None)
        if seen is None or getattr(seen, name) is None:  # an example without toes lends the ankle's only
            if peel_inside:
                shapes = np.array(params[:len(DIRECTIONS)], float)
                shapes[:, 0] = np.minimum(shapes[:, 0], float(timings[1]))
                params = (*shapes, params[len(DIRECTIONS)])
            lift = scale * model_lift(times, duration, timings, params, x, forward)
        else:
            recorded = amplitude_of(params, seen.x)
            ratio = amplitude_of(params, x) / recorded if recorded > 0.0 else 1.0
            lift = ratio * example_lift(times, duration, index, getattr(seen, name))
        out.append(heights(times=times, duration=duration, timings=timings, seams=seams, lift=lift,
                           leg_length=leg_length))
    return SwingPlan(out[0], out[1], tuple(float(v) for v in scales), steps_seen,
                     "model" if example is None else "example")


@dataclass(frozen=True)
class Observed:
    """A captured step in a window of its clip, as the model describes it: ``times`` (F,) s from
    the window's first frame, its ``duration`` (s) and ``timings`` (t0..t3, lift-off and landing
    as contact detection finds them), its :func:`features` ``x`` and ``forward`` cosine, and the
    stepping ankle's and toe point's heights above their seams' cubic (``ankle``, ``toe`` (F,),
    leg lengths; ``toe`` None for a foot without a toe point)."""

    times: np.ndarray
    duration: float
    timings: tuple
    x: np.ndarray
    forward: float
    ankle: np.ndarray
    toe: np.ndarray | None


def observe(motion, body, side: str, first: int, last: int, lift_off: int, landing: int) -> Observed:
    """The :class:`Observed` of the ``side`` foot's step lifting off at frame ``lift_off`` and landing
    at ``landing``, in the window of frames ``first``..``last`` of ``motion``: the heights less the
    cubic from their heights and vertical speeds at the window's ends (:mod:`stepcli.step.seam`'s
    velocities, as the pipeline measures a transition's seams)."""
    leg, up, ft = body.legs[side], body.up_axis, motion.frame_time
    tip = toe_point(motion.skeleton, leg, motion.translations[first])
    times = np.arange(last - first + 1) * ft
    timings = (0.0, (lift_off - first) * ft, (landing - first) * ft, float(times[-1]))
    world_rot, world_pos = kinematics.forward(motion.skeleton.parents, motion.rotations[first:last + 1],
                                              motion.translations[first:last + 1])
    seams = (seam.velocity(motion, first, "before"), seam.velocity(motion, last, "after"))
    lifts = []
    for offset in (np.zeros(3), tip):
        if offset is None:
            lifts.append(None)
            continue
        fn = foot_point(leg, offset)
        z = fn(world_rot, world_pos)[:, up]
        rises = [float(v.of(fn)[up]) for v in seams]
        lifts.append((z - hermite(z[0], z[-1], rises[0], rises[1], times, times[-1])) / body.leg_length)
    forward = forward_cosine(body, motion.skeleton, side, world_rot[0], world_pos[0], world_pos[-1, leg.ankle])
    distance = float(np.linalg.norm(body.ground(world_pos[-1, leg.ankle] - world_pos[0, leg.ankle])))
    return Observed(times, float(times[-1]), timings,
                    features(distance / body.leg_length, timings[2] - timings[1], forward), forward, *lifts)


def observe_example(example) -> Observed:
    """A database example's step (an :class:`stepcli.step.example.ExampleUse`) as :func:`observe`
    sees it: its ankle's and toe's lifts over its whole clip, lift-off and landing from its timings."""
    motion, t = example.motion, example.timings
    frame = lambda seconds: int(round((seconds - t[0]) / motion.frame_time))  # noqa: E731
    return observe(motion, example.body, example.side, 0, motion.num_frames - 1, frame(t[1]), frame(t[2]))


def predicted(observed: Observed, params) -> np.ndarray:
    """(F,) the lift (leg lengths, above the seams' cubic) the model ``params`` gives the step ``observed``."""
    return model_lift(observed.times, observed.duration, observed.timings, params, observed.x, observed.forward)


def peak_ratio(observed: Observed, lift, params) -> float:
    """How much higher a captured ``lift`` (F,) peaks than the model's (``params``) for that step:
    peaks, not least-squares amplitudes, so a step whose timing differs from the typical one's
    is not read as a lower one. NaN where the model does not lift it."""
    peak = float(predicted(observed, params).max())
    return float(lift.max()) / peak if peak > 0.0 else float("nan")


STYLE_SPAN_S = 30.0  # seconds of A before I and of B after J searched for the actor's own steps
STYLE_PAD_S = 0.2  # ... each seen in a window this far into its stances
STYLE_LENGTHS = (0.1, 1.0)  # ... of these lengths (leg lengths), with a swing of STYLE_SWING_FRAMES to 1 s,
STYLE_SWING_FRAMES = 3
STYLE_STANCE_S = 0.25  # ... between double stances this long at least: steps between stances, as the model's are
STYLE_PRIOR = 2.0  # n steps move the scale n / (n + STYLE_PRIOR) of the way (in log) from the model's 1
STYLE_RANGE = (0.25, 4.0)  # the scale stays within this (a step with almost no lift says little)


def style(model, clips, body) -> tuple:
    """((ankle scale, toe scale), steps seen): how much the actor in ``clips`` [(motion, first
    frame, last frame), ...] lifts their feet against the model, from the complete steps found
    there (:func:`stepcli.body.contacts.find_steps`): each step's captured peak over the model's
    for that step (:func:`peak_ratio`), their geometric mean shrunk towards 1 by STYLE_PRIOR. People lift
    their feet very differently (a subject of LAFAN1 several times as high as the idle actors
    of ReActIdle): the clips a user steps between usually show how this one does."""
    ratios = ([], [])
    for motion, first, last in clips:
        part = motion.frames(slice(first, last + 1))
        pad = int(round(STYLE_PAD_S / part.frame_time))
        for step in contacts.find_steps(part, body):
            swing_frames = step.landing - step.lift_off
            stances = [(end - start) * part.frame_time for start, end in (step.stance_before, step.stance_after)]
            # A walking step lifts higher than a step between stances of its length: not this actor's style.
            if not (STYLE_LENGTHS[0] <= step.distance / body.leg_length <= STYLE_LENGTHS[1]
                    and STYLE_SWING_FRAMES <= swing_frames and swing_frames * part.frame_time <= 1.0
                    and min(stances) >= STYLE_STANCE_S):
                continue
            i = max(step.stance_before[0], step.lift_off - 1 - pad)
            j = min(step.stance_after[1] - 1, step.landing + pad)
            seen = observe(part, body, step.side, i, j, step.lift_off, step.landing)
            for k, (params, lift) in enumerate(((model.swing_ankle, seen.ankle), (model.swing_toe, seen.toe))):
                ratio = np.nan if lift is None else peak_ratio(seen, lift, params)
                if np.isfinite(ratio):
                    ratios[k].append(np.clip(ratio, *STYLE_RANGE))
    scales = tuple(float(np.exp(len(r) / (len(r) + STYLE_PRIOR) * np.mean(np.log(r)))) if r else 1.0 for r in ratios)
    return scales, len(ratios[0])


def pitch_to(ankle_rot, toe_offset, rise, up_axis: int) -> np.ndarray:
    """Ankle world rotations (F, 4) turned about the foot's lateral axis (the floor-plane
    axis across the ankle-to-toe line) until the toe point, ``toe_offset`` (3,) in the
    ankle's frame, is ``rise`` (F,) above the ankle along up (file units; below when
    negative), the rest of the orientation (heading, roll) kept."""
    toe = quat.rotate(ankle_rot, np.broadcast_to(toe_offset, ankle_rot.shape[:-1] + (3,)))
    length = np.maximum(np.linalg.norm(toe, axis=-1), 1e-12)
    have = np.arcsin(np.clip(toe[:, up_axis] / length, -1.0, 1.0))
    want = np.arcsin(np.clip(np.asarray(rise, float) / length, -MAX_PITCH_SIN, MAX_PITCH_SIN))
    return quat.mul(pitch(toe, want - have, up_axis), ankle_rot)


def pitch(toe, angle, up_axis: int) -> np.ndarray:
    """(F, 4) rotations raising the world vectors ``toe`` (F, 3) by ``angle`` (F,) radians
    towards up, about the floor-plane axis across them (identity where ``toe`` is vertical)."""
    axis = np.cross(toe, np.eye(3)[up_axis])
    norm = np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = np.where(norm[:, 0] > 1e-9, angle, 0.0)
    half = 0.5 * np.asarray(angle, float)[:, None]
    return np.concatenate([np.sin(half) * axis / np.maximum(norm, 1e-12), np.cos(half)], axis=-1)


def toes_above(ankle_pos, ankle_rot, toe_offset, floor: float, up_axis: int) -> tuple:
    """Ankle world rotations (F, 4) pitched up just enough that the toe point stays at
    or above ``floor`` (a height along the up axis, file units), beyond the paper: for the
    support foot, whose blended orientation can dip the toes a few millimetres into the floor.

    ankle_pos (F, 3) and ankle_rot (F, 4): the planned ankle; toe_offset (3,): the
    toe point in the ankle's frame. Returns (rotations, largest correction in radians).
    """
    toe = quat.rotate(ankle_rot, np.broadcast_to(toe_offset, ankle_rot.shape[:-1] + (3,)))
    length = np.maximum(np.linalg.norm(toe, axis=-1), 1e-12)
    have = np.arcsin(np.clip(toe[:, up_axis] / length, -1.0, 1.0))
    need = np.arcsin(np.clip((floor - ankle_pos[:, up_axis]) / length, -1.0, 1.0))
    angle = np.maximum(need - have, 0.0)
    angle = np.where(np.linalg.norm(np.cross(toe, np.eye(3)[up_axis]), axis=-1) > 1e-9, angle, 0.0)
    return quat.mul(pitch(toe, angle, up_axis), ankle_rot), float(angle.max(initial=0.0))

