"""Fitting the stepping model's parameters to captured from-rest steps.

Each from-rest step that :func:`stepcli.body.contacts.find_steps` finds is cut
out of its clip with some stance on either side (frames I..J, see
:func:`cuts`); from the cut we measure the stepping ankle's progress along its
chord, its lift above the chord, the projected COM's path and its speed, and
fit, over all cuts of all clips together:

- the foot-speed bell (section 4): centre, early and late widths and floor,
  for each window choice ("transition": I..J, "swing": lift-off..landing),
  keeping the window whose fitted bell best matches the captured speeds;
- clearance (h0, h1): peak ankle lift over the chord against step length;
- com_bend: the Bezier middle control point (section 5) that best matches the
  captured COM ground paths;
- free_fall_gain: the captured COM speed slope between lift-off and landing
  over g sin(theta) of the pipeline's lean;
- swing_time (s0, s1): lift-off to landing against step length;
- push_share: COM motion before lift-off as a share of COM motion outside the swing.

Lengths are in leg lengths, times in seconds, unless named; arrays run over the
frames of one cut. Output is deterministic: sources and counts, no dates.
"""

import json
import os
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import least_squares

from .. import io
from ..body import com as com_model
from ..body import contacts, kinematics
from ..body.skeleton import find_body
from ..errors import StepcliError
from ..io.atomic import atomic_write_text
from ..step import com_path, foot, params

PAD_S = 0.4            # stance kept before lift-off and after landing in a cut, seconds
MIN_STEP_LEGS = 0.1    # shorter "steps" are shuffles: their speed is mostly noise
MAX_STEP_LEGS = 1.0    # longer ones are strides, not steps between standing poses
MAX_SWING_S = 1.0      # longer swings are not a single step from rest
MIN_SWING_FRAMES = 3
SUPPORT_STILL_LEGS = 0.03  # the support ankle may wander this far over the cut (the model pins it)
BENDS = np.linspace(-0.5, 2.0, 251)  # Bezier bends searched (0: chord midpoint, 1: support ankle)
BELL_GRID = 101        # normalised-time samples per cut for the bell fit
WINDOWS = ("transition", "swing")


@dataclass(frozen=True)
class Cut:
    """One from-rest step cut out of a clip.

    source: the clip's file name. side: the stepping foot. frame_i, frame_j:
    first and last frame of the cut (inclusive), inside the stances before
    and after. lift_off, landing: the step's frames. distance: ground
    distance of the stepping ankle, leg lengths. support_wander: farthest
    ground distance of the support ankle from its place at I, leg lengths.
    """

    source: str
    side: str
    frame_i: int
    frame_j: int
    lift_off: int
    landing: int
    distance: float
    support_wander: float = 0.0


def cuts(motion, body, source: str) -> list:
    """The usable from-rest steps of a clip, each with PAD_S of stance either side.

    I is PAD_S before lift-off, but no earlier than the start of the stance
    before; J is PAD_S after landing, but no later than the end of the stance after.
    """
    return [c for c in candidate_cuts(motion, body, source) if c.support_wander <= SUPPORT_STILL_LEGS]


def candidate_cuts(motion, body, source: str) -> list:
    """Every from-rest step within the length and swing limits, before the support-foot check."""
    pad = int(round(PAD_S / motion.frame_time))
    points = contacts.foot_points(motion, body)
    out = []
    for step in contacts.find_steps(motion, body):
        distance = step.distance / body.leg_length
        swing = (step.landing - step.lift_off) * motion.frame_time
        if not (step.from_rest and MIN_STEP_LEGS <= distance <= MAX_STEP_LEGS
                and swing <= MAX_SWING_S and step.landing - step.lift_off >= MIN_SWING_FRAMES):
            continue
        frame_i = max(step.stance_before[0], step.lift_off - pad)
        frame_j = min(step.stance_after[1] - 1, step.landing + pad)
        support = body.ground(points["left" if step.side == "right" else "right"][frame_i:frame_j + 1, 0])
        wander = float(np.linalg.norm(support - support[0], axis=-1).max()) / body.leg_length
        out.append(Cut(source, step.side, frame_i, frame_j, step.lift_off, step.landing, distance, wander))
    return out


def measure(motion, body, cut: Cut) -> dict:
    """Captured trajectories of one cut, in the clip's world frame.

    Returns {"times": (F,) s from I, "timings": (t0, t1, t2, t3) s,
    "ankle": (F, 3) stepping ankle, "support": (3,) support ankle at I,
    "com": (F, 3) world COM, all file units; "world_pos": (F, J, 3)}.
    """
    window = motion.frames(slice(cut.frame_i, cut.frame_j + 1))
    world_rot, world_pos = kinematics.motion_forward(window)
    cmodel = com_model.segment_model(motion.skeleton, body)
    support = "left" if cut.side == "right" else "right"
    ft = motion.frame_time
    times = np.arange(window.num_frames) * ft
    return {
        "times": times,
        "timings": (0.0, (cut.lift_off - cut.frame_i) * ft, (cut.landing - cut.frame_i) * ft, times[-1]),
        "ankle": world_pos[:, body.legs[cut.side].ankle],
        "support": world_pos[0, body.legs[support].ankle],
        "com": com_model.from_world(cmodel, world_pos, world_rot),
        "world_pos": world_pos,
    }


def progress(ankle, body) -> tuple:
    """(fraction of the ground chord covered (F,), ground chord length) of a stepping ankle path (F, 3)."""
    ground = body.ground(ankle)
    chord = ground[-1] - ground[0]
    length = float(np.linalg.norm(chord))
    return (ground - ground[0]) @ chord / max(length**2, 1e-12), length


def captured_density(profile, model) -> tuple:
    """The captured ankle speed as the bell sees it, over the cut:
    (x (F,), d progress / dx (F,), x at the cut's start, x at its end)."""
    times, timings = profile["times"], profile["timings"]
    x, lo, hi, _ = foot.normalise(times, model, timings[3], timings)
    return x, np.gradient(profile["progress"], x), lo, hi


def _with_bell(model, values, window):
    c, w_early, w_late, floor = values
    return replace(model, foot_centre=c, foot_width_early=w_early, foot_width_late=w_late,
                   foot_floor=floor, foot_window=window)


def fit_bell(profiles: list, window: str, symmetric: bool = False, base=params.PAPER) -> dict:
    """Least-squares bell over captured normalised speeds (each profile's frames inside the cut).

    profiles: [{"times", "timings", "progress"}]. The residual is the
    normalised speed over the whole cut (zero outside a swing window), so the
    two windows are compared on the same samples. symmetric: one width and no
    floor (the paper's shape). Returns {"values": (c, w_early, w_late, floor),
    "rms": residual RMS, "model": the base model with the fitted bell}.
    """
    shaped = replace(base, foot_window=window)
    samples = []
    for p in profiles:
        x, v, lo, hi = captured_density(p, shaped)
        # Resample on a fixed grid of the cut so every step weighs the same.
        u = np.linspace(lo, hi, BELL_GRID)
        samples.append((u, np.interp(u, x, v), lo, hi))

    def unpack(z):
        return (z[0], z[1], z[1], 0.0) if symmetric else tuple(z)

    def residual(z):
        model = _with_bell(base, unpack(z), window)
        return np.concatenate([foot.density(u, model, lo, hi) - v for u, v, lo, hi in samples])

    start = [0.5, 0.2] if symmetric else [0.5, 0.2, 0.2, 0.05]
    lower = [0.2, 0.02] if symmetric else [0.2, 0.02, 0.02, 0.0]
    upper = [0.8, 1.0] if symmetric else [0.8, 1.5, 1.5, 0.9]
    result = least_squares(residual, start, bounds=(lower, upper), x_scale=0.1)
    values = tuple(float(v) for v in unpack(result.x))
    return {"values": values, "rms": float(np.sqrt(np.mean(result.fun**2))),
            "model": _with_bell(base, values, window)}


def speed_correlation(profile, model) -> float:
    """Correlation over the cut of the captured ankle speed with the model's bell."""
    x, v, lo, hi = captured_density(profile, model)
    return float(np.corrcoef(v, foot.density(x, model, lo, hi))[0, 1])


def clearance(ankle, body) -> tuple:
    """(peak ankle lift above its start-to-end chord, leg lengths; normalised time of the peak in the cut)."""
    up = ankle[:, body.up_axis]
    u = np.linspace(0.0, 1.0, len(up))
    lift = up - (up[0] + u * (up[-1] - up[0]))
    k = int(np.argmax(lift))
    return float(lift[k] / body.leg_length), float(u[k])


def straightness(ankle, body) -> float:
    """Largest ground-plane distance of the ankle from its start-to-end chord, leg lengths."""
    ground = body.ground(ankle) - body.ground(ankle[0])
    chord = ground[-1]
    normal = np.array([-chord[1], chord[0]]) / max(np.linalg.norm(chord), 1e-12)
    return float(np.max(np.abs(ground @ normal)) / body.leg_length)


def bezier_error(com_ground, support_ground, bend: float) -> float:
    """RMS distance (file units) of a captured COM ground path (F, 2) from the
    Bezier with middle control point ``bend`` of the way to the support ankle."""
    p0, p2 = com_ground[0], com_ground[-1]
    p1 = com_path.control_point(p0, p2, support_ground, bend)
    curve = com_path.bezier(p0, p1, p2, np.linspace(0.0, 1.0, com_path.SAMPLES))
    gaps = np.linalg.norm(com_ground[:, None, :] - curve[None, :, :], axis=-1).min(axis=1)
    return float(np.sqrt(np.mean(gaps**2)))


def com_chord_speed(times, com_ground) -> tuple:
    """(progress (F,) and speed (F,) of the projected COM along its start-to-end
    chord, file units and units/s): what the model's arc-length speed describes."""
    chord = com_ground[-1] - com_ground[0]
    along = (com_ground - com_ground[0]) @ chord / max(float(np.linalg.norm(chord)), 1e-12)
    return along, np.gradient(along, times)


def lean_theta(com_ground, com_height, support, body, timings) -> float:
    """The pendulum lean the pipeline uses: support ankle to the COM where
    uniform progress along the chord would put it at lift-off (radians)."""
    at_lift = com_ground[0] + (com_ground[-1] - com_ground[0]) * timings[1] / timings[3]
    com = body.from_ground(at_lift, com_height)
    return com_path.lean_slope(support, com, body.up_axis, 1.0, 1.0)[1]


def free_fall_slope(times, speed, timings) -> float:
    """Least-squares slope (units/s^2) of the COM speed between lift-off and landing."""
    inside = (times >= timings[1]) & (times <= timings[2])
    if inside.sum() < 3:
        return float("nan")
    return float(np.polyfit(times[inside], speed[inside], 1)[0])


def push_share(along, timings, times) -> float:
    """Share of the COM's chord progress outside the swing that happens before lift-off."""
    total = along[-1]
    before = float(np.interp(timings[1], times, along))
    after = total - float(np.interp(timings[2], times, along))
    return before / max(before + after, 1e-12)


def step_record(motion, body, cut: Cut) -> dict:
    """Everything the fit needs from one cut, in leg lengths and seconds."""
    m = measure(motion, body, cut)
    frac, length = progress(m["ankle"], body)
    com_ground = body.ground(m["com"])
    support_ground = body.ground(m["support"])
    along, speed = com_chord_speed(m["times"], com_ground)
    gravity = params.GRAVITY_M_S2 / body.metres_per_unit
    theta = lean_theta(com_ground, float(m["com"][0, body.up_axis]), m["support"], body, m["timings"])
    lift, lift_at = clearance(m["ankle"], body)
    bends = BENDS
    errors = [bezier_error(com_ground, support_ground, b) for b in bends]
    return {
        "cut": cut,
        "times": m["times"],
        "timings": m["timings"],
        "progress": frac,
        "distance": cut.distance,
        "swing": m["timings"][2] - m["timings"][1],
        "lift": lift,
        "lift_at": lift_at,
        "straightness": straightness(m["ankle"], body),
        "com_bend": float(bends[int(np.argmin(errors))]),
        "com_errors": np.asarray(errors) / body.leg_length,
        "free_fall_gain": free_fall_slope(m["times"], speed, m["timings"]) / (gravity * np.sin(theta)),
        "com_speed_at_lift": float(np.interp(m["timings"][1], m["times"], speed)) * body.metres_per_unit,
        "push_share": push_share(along, m["timings"], m["times"]),
        "com_speed_ends": (float(speed[0]) * body.metres_per_unit, float(speed[-1]) * body.metres_per_unit),
        "metres_per_leg": body.leg_length * body.metres_per_unit,
    }


def clips_with_cuts(paths):
    """(source "folder/file", Motion, Body, :func:`cuts`) of each clip at ``paths``, in path order."""
    for path in sorted(str(p) for p in paths):
        motion = io.load(path)
        body = find_body(motion)
        source = f"{os.path.basename(os.path.dirname(path))}/{os.path.basename(path)}"
        yield source, motion, body, cuts(motion, body, source)


def records(paths) -> list:
    """:func:`step_record` of every usable step in the clips at ``paths``, in path order."""
    return [step_record(motion, body, cut) for _, motion, body, found in clips_with_cuts(paths) for cut in found]


def _quartiles(values) -> list:
    return [round(float(q), 4) for q in np.percentile(values, [25, 50, 75])]


def fit(paths) -> dict:
    """Fitted parameters (the fields of :class:`stepcli.step.params.Model`) and
    their provenance and measurements, from the from-rest steps in ``paths``."""
    recs = records(paths)
    if not recs:
        raise StepcliError(f"no usable from-rest steps in {len(list(paths))} clip(s): nothing to fit")
    bells = {w: fit_bell(recs, w) for w in WINDOWS}
    window = min(WINDOWS, key=lambda w: bells[w]["rms"])
    bell = bells[window]
    paper_like = {w: fit_bell(recs, w, symmetric=True) for w in WINDOWS}
    per_step_width = [fit_bell([r], "transition", symmetric=True)["values"] for r in recs]

    dist = np.array([r["distance"] for r in recs])
    lift = np.array([r["lift"] for r in recs])
    swing = np.array([r["swing"] for r in recs])
    h1, h0 = np.polyfit(dist, lift, 1)
    s1, s0 = np.polyfit(dist, swing, 1)
    com_errors = np.mean([r["com_errors"] for r in recs], axis=0)
    bend = float(BENDS[int(np.argmin(com_errors))])
    gains = np.array([r["free_fall_gain"] for r in recs])
    gains = gains[np.isfinite(gains)]
    share = float(np.median([r["push_share"] for r in recs]))

    fitted = replace(
        bell["model"], name="fitted",
        clearance=(round(float(h0), 4), round(float(h1), 4)),
        com_bend=bend, free_fall_gain=round(float(np.median(gains)), 4), end_velocities=True,
        swing_time=(round(float(s0), 4), round(float(s1), 4)), push_share=round(share, 4),
        foot_centre=round(bell["values"][0], 4), foot_width_early=round(bell["values"][1], 4),
        foot_width_late=round(bell["values"][2], 4), foot_floor=round(bell["values"][3], 4),
    )
    sources = sorted({r["cut"].source for r in recs})
    corr_fitted = [speed_correlation(r, fitted) for r in recs]
    corr_paper = [speed_correlation(r, params.PAPER) for r in recs]
    corr_one = [speed_correlation(r, paper_like[window]["model"]) for r in recs]
    out = fitted.as_dict()
    out["provenance"] = (
        f"stepcli fit: {len(recs)} from-rest steps ({MIN_STEP_LEGS}-{MAX_STEP_LEGS} leg lengths, "
        f"swing <= {MAX_SWING_S} s) in {len(sources)} clips, cut {PAD_S} s either side"
    )
    out["measured"] = {
        "sources": {s: sum(r["cut"].source == s for r in recs) for s in sources},
        "steps": len(recs),
        "step_length_m_quartiles": _quartiles(dist * np.array([r["metres_per_leg"] for r in recs])),
        "swing_s_quartiles": _quartiles(swing),
        "bell_rms": {w: round(bells[w]["rms"], 4) for w in WINDOWS},
        "bell_window": window,
        "one_gaussian": {w: [round(v, 4) for v in paper_like[w]["values"][:2]] for w in WINDOWS},
        "per_step_gaussian_over_cut": {
            "centre_quartiles": _quartiles([v[0] for v in per_step_width]),
            "width_quartiles": _quartiles([v[1] for v in per_step_width]),
        },
        "speed_correlation_quartiles": {
            "fitted": _quartiles(corr_fitted),
            "one_gaussian": _quartiles(corr_one),
            "paper": _quartiles(corr_paper),
        },
        "lift_legs_quartiles": _quartiles(lift),
        "lift_peak_time_quartiles": _quartiles([r["lift_at"] for r in recs]),
        "path_off_chord_legs_quartiles": _quartiles([r["straightness"] for r in recs]),
        "com_speed_at_lift_off_m_s_quartiles": _quartiles([r["com_speed_at_lift"] for r in recs]),
        "com_bend_per_step_quartiles": _quartiles([r["com_bend"] for r in recs]),
        "com_path_rms_legs": {"paper_bend_1": round(float(np.interp(1.0, BENDS, com_errors)), 5),
                              "fitted": round(float(com_errors.min()), 5)},
        "free_fall_gain_quartiles": _quartiles(gains),
        "push_share_quartiles": _quartiles([r["push_share"] for r in recs]),
        "com_speed_at_cut_ends_m_s_quartiles": [_quartiles([r["com_speed_ends"][k] for r in recs]) for k in (0, 1)],
    }
    return out


def write(result: dict, path) -> None:
    """Write fitted parameters as sorted, indented JSON (byte-identical on reruns)."""
    atomic_write_text(path, json.dumps(result, indent=2, sort_keys=True) + "\n")
