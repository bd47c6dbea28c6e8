"""Fitting the stepping model's parameters to captured steps.

The steps are :func:`stepcli.research.cases.all_cases`; the evaluation fits on
every group but the one it scores (:mod:`stepcli.research.evaluate`), and
``stepcli fit`` (``make fit``) on all of them for the shipped parameters.
From each step, cut with PAD_S of stance either side (protocol "b"), we
measure the stepping ankle's progress along its chord, its lift above the
chord, its swing time, where the swing sits in the cut, and how the joints
move into and out of the cut; over all steps together we fit:

- the foot-speed bell (section 4) over the swing window (lift-off = 0,
  landing = 1): centre, early and late widths, no floor (so the speed has no
  jump at lift-off or landing);
- swing_ankle and swing_toe: the stepping ankle's and toe point's heights, less the
  cubic from A's height and vertical speed to B's (:func:`stepcli.step.foot.hermite`),
  in windows cut TIMING_PADS_S into the stances, fitted by the swing templates
  (:mod:`stepcli.step.swing`) with non-negative least squares;
- swing_time (s0, s1): lift-off to landing against step length;
- push_share: the share of the stance in a cut that comes before lift-off;
- timing_before / timing_after: least squares of the stance before lift-off
  (after landing) in windows cut TIMING_PADS_S into the stances, on the
  stepping foot's log speed at A's last frame (B's first), the window's
  duration and the step length: what a user's clips show of where the swing
  sits (:func:`stepcli.step.timing.estimate_timings`);
- seam_decay_s: how quickly the joints' velocities at the two seams die away
  into the transition (:mod:`stepcli.step.seam`), the value whose
  interpolation of the captured joint rotations between the seams (both
  protocols) is closest to the capture.

The COM needs no fitted number: the pendulum's frequency comes from the COM
height and gravity (:func:`stepcli.step.com_path.pendulum`). What the captures
say of the COM path (its length against its chord, how close it comes to the
support ankle) is measured and recorded beside the parameters.
Lengths are in leg lengths, times in seconds, unless named. Output is
deterministic: sources and counts, no dates.
"""

import json
from dataclasses import replace

import numpy as np
from scipy.optimize import least_squares, nnls

from ..body import com as com_model
from ..body import kinematics, quat
from ..errors import StepcliError
from ..io.atomic import atomic_write_text
from ..step import foot, gait, params, plan, seam, sequence, swing, timing
from . import cases as case_set

BELL_GRID = 101        # normalised-time samples per cut for the bell fit
DECAYS = (0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.5, 1.0)  # seam decays tried, seconds
TIMING_PADS_S = (0.0, 0.1, 0.2, 0.3, 0.4)  # stance kept before lift-off and after landing: the windows fitted
FITTED_BASE = replace(params.PAPER, name="fitted", foot_window="swing", com_model="pendulum", seams=True,
                      pivot="contact", provenance="")


def measure(case, protocol: str = "b") -> dict:
    """Captured trajectories of one case's window, in the clip's world frame.

    Returns {"times": (F,) s from I, "timings": (t0, t1, t2, t3) s,
    "ankle": (F, 3) stepping ankle, "support": (3,) support ankle at I,
    "com": (F, 3) world COM, file units; "world_pos": (F, J, 3); "window": (I, J)}.
    """
    motion, body = case.clip.motion, case.clip.body
    i, j = case_set.window(case, protocol)
    window = motion.frames(slice(i, j + 1))
    world_rot, world_pos = kinematics.motion_forward(window)
    cmodel = com_model.segment_model(motion.skeleton, body)
    ft = motion.frame_time
    times = np.arange(window.num_frames) * ft
    return {
        "times": times,
        "timings": (0.0, (case.lift_off - i) * ft, (case.landing - i) * ft, times[-1]),
        "ankle": world_pos[:, body.legs[case.side].ankle],
        "support": world_pos[0, body.legs[case.support].ankle],
        "com": com_model.from_world(cmodel, world_pos, world_rot),
        "world_pos": world_pos,
        "window": (i, j),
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

    profiles: [{"times", "timings", "progress"}]. The residual is the normalised
    speed over the whole cut, so the two windows compare on the same samples.
    symmetric: one width (the paper's shape). The floor stays 0. Returns
    {"values": (c, w_early, w_late, floor), "rms": residual RMS, "model": base with the bell}.
    """
    shaped = replace(base, foot_window=window)
    samples = []
    for p in profiles:
        x, v, lo, hi = captured_density(p, shaped)
        # Resample on a fixed grid of the cut so every step weighs the same.
        u = np.linspace(lo, hi, BELL_GRID)
        samples.append((u, np.interp(u, x, v), lo, hi))

    def unpack(z):
        return (z[0], z[1], z[1], 0.0) if symmetric else (z[0], z[1], z[2], 0.0)

    def residual(z):
        model = _with_bell(base, unpack(z), window)
        return np.concatenate([foot.density(u, model, lo, hi) - v for u, v, lo, hi in samples])

    start = [0.5, 0.2] if symmetric else [0.5, 0.2, 0.2]
    lower = [0.2, 0.02] if symmetric else [0.2, 0.02, 0.02]
    upper = [0.8, 1.0] if symmetric else [0.8, 1.5, 1.5]
    result = least_squares(residual, start, bounds=(lower, upper), x_scale=0.1)
    values = tuple(float(v) for v in unpack(result.x))
    return {"values": values, "rms": float(np.sqrt(np.mean(result.fun**2))),
            "model": _with_bell(base, values, window)}


def speed_correlation(profile, model) -> float:
    """Correlation over the cut of the captured ankle speed with the model's bell."""
    x, v, lo, hi = captured_density(profile, model)
    return float(np.corrcoef(v, foot.density(x, model, lo, hi))[0, 1])


def clearance(ankle, body) -> float:
    """Peak ankle lift above its start-to-end chord, leg lengths."""
    up = ankle[:, body.up_axis]
    u = np.linspace(0.0, 1.0, len(up))
    return float(np.max(up - (up[0] + u * (up[-1] - up[0]))) / body.leg_length)


def com_shape(com_ground, support_ground, body) -> dict:
    """The captured COM ground path: its length and chord, and its closest
    approach to the support ankle, leg lengths."""
    steps = np.linalg.norm(np.diff(com_ground, axis=0), axis=-1)
    return {"length": float(steps.sum()) / body.leg_length,
            "chord": float(np.linalg.norm(com_ground[-1] - com_ground[0])) / body.leg_length,
            "closest_to_support": float(np.linalg.norm(com_ground - support_ground, axis=-1).min()) / body.leg_length}


def seam_errors(case, protocol: str) -> np.ndarray:
    """Mean angle (radians) between the captured local joint rotations inside the window
    and their seam interpolation from A's last frame to B's first, for each of DECAYS."""
    motion = case.clip.motion
    i, j = case_set.window(case, protocol)
    a, b = motion.frames(slice(0, i + 1)), motion.frames(slice(j, None))
    vel_a, vel_b = seam.velocity(a, i, "before"), seam.velocity(b, 0, "after")
    times = np.arange(j - i + 1) * motion.frame_time
    truth = motion.rotations[i:j + 1]
    out = []
    for decay in DECAYS:
        rot = seam.rotations(motion.rotations[i], vel_a.angular, motion.rotations[j], vel_b.angular, times,
                             times[-1], decay)
        out.append(float(np.mean(quat.angle(quat.inv_mul(rot, truth)))))
    return np.array(out)


def swing_windows(case) -> list:
    """The case's windows with TIMING_PADS_S of stance kept either side (at least the last
    double-stance frame before lift-off and the landing frame): (A's last frame I, B's first J)."""
    ft = case.clip.motion.frame_time
    out = []
    for pad in TIMING_PADS_S:
        k = int(round(pad / ft))
        out.append((max(case.stance_before[0], case.lift_off - 1 - k), min(case.stance_after[1] - 1, case.landing + k)))
    return out


def swing_samples(case) -> list:
    """The case's step seen in each of its :func:`swing_windows` (:func:`stepcli.step.swing.observe`):
    what :func:`fit_swing` fits, as the pipeline plans it."""
    motion, body = case.clip.motion, case.clip.body
    return [swing.observe(motion, body, case.side, i, j, case.lift_off, case.landing) for i, j in swing_windows(case)]


SWING_BOUNDS = ((0.0, -0.3, -0.3, -0.2, 0.0), (0.6, 1.0, 1.3, 0.4, 0.5))  # stepcli.step.swing.SHAPE, amplitude


def step_pulse(seen, lift) -> np.ndarray:
    """(lead, peak, fall, settle, amplitude): one captured ``lift`` (F,) of the step ``seen`` above
    its seams' cubic, leg lengths, fitted by a pulse (:func:`stepcli.step.swing.regressor`) by least squares."""
    n = len(swing.SHAPE)

    def residual(p):
        return p[n] * swing.regressor(seen.times, seen.duration, seen.timings, p[:n]) - lift

    start = (0.15, 0.3, 0.5, 0.05, max(float(lift.max()), 0.0))
    return least_squares(residual, start, bounds=SWING_BOUNDS, x_scale=(0.1, 0.1, 0.1, 0.1, 0.01)).x


def fit_swing(cases) -> tuple:
    """(ankle params, toe params, RMS residuals in leg lengths (ankle, toe)), each params
    (a :data:`stepcli.step.swing.SHAPE` for steps back, sideways and forward, then a coefficient per
    FEATURE) as :func:`stepcli.step.swing.heights` reads them: every step's own pulse
    (:func:`step_pulse`, in its widest window), the medians of their times over the steps of
    each direction (a cosine with the foot's heading under -SIDEWAYS_COS, within it, above it;
    a direction no step took borrows the median of all) and their amplitudes by non-negative
    least squares on the steps' FEATURES. (A least-squares amplitude over the windows with one
    typical shape would come out lower than the steps' peaks wherever a step's timing differs
    from it.) The residuals: of the model's heights over every window of every step."""
    samples = [swing_samples(c) for c in cases]
    out, rms = [], []
    for point in ("ankle", "toe"):
        widest = [seen[-1] for seen in samples if getattr(seen[-1], point) is not None]
        fitted = np.array([step_pulse(seen, getattr(seen, point)) for seen in widest])
        cosine = np.array([seen.forward for seen in widest])
        bins = (cosine < -swing.SIDEWAYS_COS, np.abs(cosine) <= swing.SIDEWAYS_COS, cosine > swing.SIDEWAYS_COS)
        n = len(swing.SHAPE)
        shapes = np.array([np.median(fitted[k, :n] if k.any() else fitted[:, :n], axis=0) for k in bins])
        coef, _ = nnls(np.array([seen.x for seen in widest]), fitted[:, n])
        params = tuple(tuple(round(float(v), 5) for v in row) for row in (*shapes, coef))
        squares, count = 0.0, 0
        for seen in (w for windows in samples for w in windows if getattr(w, point) is not None):
            squares += float(np.mean((swing.predicted(seen, params) - getattr(seen, point)) ** 2))
            count += 1
        out.append(params)
        rms.append(float(np.sqrt(squares / count)))
    return out[0], out[1], tuple(rms)


GAIT_STILL_LEGS_S = 0.1  # a COM slower than this (leg lengths/s) is at rest: where a weight shift starts, a settling ends


def gait_samples(seq) -> dict:
    """What one captured sequence (:class:`stepcli.research.cases.Sequence`) says of its gait:
    {"swings": [(role, length legs, seconds)], "start": s of the weight shift before the first
    lift-off (the COM moving faster than GAIT_STILL_LEGS_S), "doubles": [s of each double stance],
    "settle": s from the last landing until the COM is at rest, what the tool would be given (the
    floor COM at the weight shift's start, the feet there and each step's landing point, leg lengths;
    the feet where they stand at the seams: the weight shift's start, the mid double stances, the
    settling's end) and "velocities": the COM's floor velocity at each mid double stance, leg lengths/s}."""
    motion, body = seq.clip.motion, seq.clip.body
    ft, L, steps = motion.frame_time, body.leg_length, seq.steps
    world_rot, world_pos = kinematics.motion_forward(motion)
    com = body.ground(com_model.from_world(com_model.segment_model(motion.skeleton, body), world_pos, world_rot))
    moving = np.linalg.norm(np.gradient(com, ft, axis=0), axis=-1) > GAIT_STILL_LEGS_S * L
    first, last = steps[0].lift_off, steps[-1].landing
    before = first
    while before > steps[0].stance_before[0] and moving[before - 1]:
        before -= 1
    after = last
    while after < steps[-1].stance_after[1] - 1 and moving[after]:
        after += 1
    seams = [before] + [(a.landing + b.lift_off) // 2 for a, b in zip(steps[:-1], steps[1:])] + [after]
    feet = [plan.stance_of(body, motion.skeleton, world_rot[f], world_pos[f])[0] for f in seams]
    return {"swings": [(gait.role(k, len(steps)), s.distance / L, (s.landing - s.lift_off) * ft)
                       for k, s in enumerate(steps)],
            "start": (first - before) * ft, "settle": (after - last) * ft,
            "doubles": [(b.lift_off - a.landing) * ft for a, b in zip(steps[:-1], steps[1:])],
            "com": com[before] / L, "feet": {side: p / L for side, p in feet[0].items()},
            "landings": [(s.side, feet[k + 1][s.side] / L) for k, s in enumerate(steps)],
            "velocities": [(com[f + 1] - com[f - 1]) / (2.0 * ft) / L for f in seams[1:-1]], "frame_time": ft}


def fit_gait(sequences) -> tuple:
    """(gait_swing, gait_stances, gait_seam_gains) of :class:`stepcli.step.params.Model` from captured
    sequences: per role, the least-squares swing line on the step's length (its slope at least 0);
    the medians of the weight shifts, double stances and settlings; the seam gains in the proportions
    least squares finds over both floor components of every inner seam's velocity, scaled to the
    seams' mean speed, on :func:`stepcli.step.sequence.seam_terms`
    at the seams' times the gait just fitted lays out for the sequence's steps (the times the tool
    will use, not the capture's: the gains map what the tool plans to what the capture does).
    Empty (and gains (1, 0)) without a sequence."""
    samples = [gait_samples(q) for q in sequences]
    if not samples:
        return (), (), (1.0, 0.0)
    swings = [row for s in samples for row in s["swings"]]
    lines = []
    for which in gait.ROLES:
        rows = [(d, t) for r, d, t in swings if r == which] or [(d, t) for _, d, t in swings]
        x, y = np.array(rows).T
        slope = max(float(np.polyfit(x, y, 1)[0]), 0.0) if len(rows) > 1 and np.ptp(x) > 0 else 0.0
        lines.append((round(float(np.mean(y - slope * x)), 4), round(slope, 4)))
    doubles = [d for s in samples for d in s["doubles"]]
    stances = tuple(round(float(v), 4) for v in (np.median([s["start"] for s in samples]), np.median(doubles),
                                                np.median([s["settle"] for s in samples])))
    laid_out = replace(params.PAPER, gait_swing=tuple(lines), gait_stances=stances)
    terms, velocities = [], []
    for s in samples:
        lengths = [length for _, length, _ in s["swings"]]
        seams = gait.plan(laid_out, lengths, s["frame_time"]).seams
        along, onto = sequence.seam_terms(s["com"], s["feet"], s["landings"], np.array(seams))
        terms += [np.stack([c, d], axis=-1) for c, d in zip(along, onto)]
        velocities += s["velocities"]
    gains = (1.0, 0.0)
    if terms:
        terms, velocities = np.concatenate(terms), np.concatenate(velocities)
        coef, *_ = np.linalg.lstsq(terms, velocities, rcond=None)
        # Least squares on terms this noisy (where a person's weight is at a double stance varies
        # by ~10 cm at the same footprints) shrinks the gains towards zero, and a COM slowed at
        # every seam surges between them; so the gains keep least squares' proportions, scaled
        # so the seams' mean speed is the captures'.
        planned = np.linalg.norm((terms @ coef).reshape(-1, 2), axis=-1).mean()
        scale = np.linalg.norm(velocities.reshape(-1, 2), axis=-1).mean() / planned if planned > 0 else 1.0
        gains = tuple(round(float(g * scale), 4) for g in coef)
    return tuple(lines), stances, gains


def timing_rows(case) -> list:
    """(features before, stance before, features after, stance after) of the case's :func:`swing_windows`."""
    motion, body = case.clip.motion, case.clip.body
    ft = motion.frame_time
    out = []
    for i, j in swing_windows(case):
        duration = (j - i) * ft
        # What A shows up to frame I and B from frame J, as the pipeline measures it.
        v = timing.seam_speeds((seam.velocity(motion, i, "before"), seam.velocity(motion, j, "after")),
                               body.legs[case.side].ankle, body.leg_length)
        out.append((timing.features(v[0], v[1], duration, case.distance), (case.lift_off - i) * ft,
                    timing.features(v[1], v[0], duration, case.distance), (j - case.landing) * ft))
    return out


def fit_timing(cases) -> tuple:
    """(timing_before, timing_after, RMS residuals (s)): least-squares coefficients (see the module notes)."""
    rows = [r for c in cases for r in timing_rows(c)]
    out = []
    for f, y in ((0, 1), (2, 3)):
        x = np.array([r[f] for r in rows])
        target = np.array([r[y] for r in rows])
        coef, *_ = np.linalg.lstsq(x, target, rcond=None)
        out.append((tuple(round(float(c), 5) for c in coef), float(np.sqrt(np.mean((x @ coef - target) ** 2)))))
    return out[0][0], out[1][0], (out[0][1], out[1][1])


def step_record(case) -> dict:
    """Everything the fit needs from one case, in leg lengths and seconds."""
    body = case.clip.body
    m = measure(case, "b")
    frac, _ = progress(m["ankle"], body)
    t = m["timings"]
    stance = (t[1] - t[0]) + (t[3] - t[2])
    return {
        "case": case,
        "times": m["times"],
        "timings": t,
        "progress": frac,
        "distance": case.distance,
        "swing": t[2] - t[1],
        "push_share": (t[1] - t[0]) / stance if stance > 0 else 0.5,
        "lift": clearance(m["ankle"], body),
        "com": com_shape(body.ground(m["com"]), body.ground(m["support"]), body),
        "seam_errors": seam_errors(case, "a") + seam_errors(case, "b"),
        "metres_per_leg": body.leg_length * body.metres_per_unit,
    }


def _quartiles(values) -> list:
    return [round(float(q), 4) for q in np.percentile(values, [25, 50, 75])]


def fit(cases, sequences=()) -> dict:
    """Fitted parameters (the fields of :class:`stepcli.step.params.Model`) and their
    provenance and measurements, from the captured steps ``cases`` and the captured step
    sequences ``sequences`` (:func:`stepcli.research.cases.all_sequences`; none: steps in a row
    stop between steps)."""
    recs = [step_record(c) for c in cases]
    if not recs:
        raise StepcliError("no usable captured steps (standing stances either side): nothing to fit")
    bell = fit_bell(recs, "swing", base=FITTED_BASE)
    one = fit_bell(recs, "swing", symmetric=True, base=FITTED_BASE)
    dist = np.array([r["distance"] for r in recs])
    lift = np.array([r["lift"] for r in recs])
    swings = np.array([r["swing"] for r in recs])
    swing_ankle, swing_toe, swing_rms = fit_swing(cases)
    s1, s0 = np.polyfit(dist, swings, 1)
    errors = np.mean([r["seam_errors"] for r in recs], axis=0)
    decay = float(DECAYS[int(np.argmin(errors))])
    before, after, timing_rms = fit_timing(cases)
    gait_swing, gait_stances, gait_seam_gains = fit_gait(sequences)
    fitted = replace(
        bell["model"], swing_ankle=swing_ankle, swing_toe=swing_toe,
        fitted_swings=(round(float(swings.min()), 4), round(float(swings.max()), 4)),
        swing_time=(round(float(s0), 4), round(float(s1), 4)),
        push_share=round(float(np.median([r["push_share"] for r in recs])), 4), seam_decay_s=decay,
        timing_before=before, timing_after=after, gait_swing=gait_swing, gait_stances=gait_stances,
        gait_seam_gains=gait_seam_gains,
        fitted_lengths=(round(float(dist.min()), 4), round(float(dist.max()), 4)),
        foot_centre=round(bell["values"][0], 4), foot_width_early=round(bell["values"][1], 4),
        foot_width_late=round(bell["values"][2], 4), foot_floor=0.0,
    )
    sources = sorted({r["case"].clip.source for r in recs})
    groups = sorted({r["case"].clip.group for r in recs})
    out = fitted.as_dict()
    out["provenance"] = (
        f"stepcli fit: {len(recs)} captured steps ({case_set.MIN_STEP_LEGS}-{case_set.MAX_STEP_LEGS} leg lengths, "
        f"swing <= {case_set.MAX_SWING_S} s, stances >= {case_set.MIN_STANCE_S} s) in {len(sources)} clips "
        f"of {', '.join(groups)}, cut {case_set.PAD_S} s into the stances; {len(sequences)} captured sequences "
        f"of steps"
    )
    com = [r["com"] for r in recs]
    out["measured"] = {
        "sources": {s: sum(r["case"].clip.source == s for r in recs) for s in sources},
        "steps": len(recs),
        "sequences": len(sequences),
        "step_length_m_quartiles": _quartiles(dist * np.array([r["metres_per_leg"] for r in recs])),
        "swing_s_quartiles": _quartiles(swings),
        "push_share_quartiles": _quartiles([r["push_share"] for r in recs]),
        "bell_rms": {"skewed": round(bell["rms"], 4), "one_gaussian": round(one["rms"], 4)},
        "one_gaussian": [round(v, 4) for v in one["values"][:2]],
        "speed_correlation_quartiles": {
            "fitted": _quartiles([speed_correlation(r, fitted) for r in recs]),
            "one_gaussian": _quartiles([speed_correlation(r, one["model"]) for r in recs]),
            "paper": _quartiles([speed_correlation(r, params.PAPER) for r in recs]),
        },
        "lift_legs_quartiles": _quartiles(lift),
        "swing_rms_legs": {"ankle": round(swing_rms[0], 5), "toe": round(swing_rms[1], 5)},
        "timing_rms_s": {"before": round(timing_rms[0], 4), "after": round(timing_rms[1], 4)},
        "seam_decay_errors_deg": {f"{d:g}": round(float(np.degrees(e)), 4) for d, e in zip(DECAYS, errors)},
        "com_path_length_over_chord_quartiles": _quartiles([c["length"] / max(c["chord"], 1e-9) for c in com]),
        "com_chord_legs_quartiles": _quartiles([c["chord"] for c in com]),
        "com_closest_to_support_legs_quartiles": _quartiles([c["closest_to_support"] for c in com]),
    }
    return out


def fit_files(paths) -> dict:
    """:func:`fit` on the captured steps of the clips at ``paths`` (``stepcli fit``, ``make fit``:
    the shipped parameters), their support foot still within SHIPPED_SUPPORT_STILL_LEGS."""
    clips = case_set.load(paths)
    return fit(shipped_cases(clips), case_set.all_sequences(clips))


def shipped_cases(clips) -> list:
    """The steps of ``clips`` the shipped parameters are fitted on (their support foot still within
    :data:`stepcli.research.cases.SHIPPED_SUPPORT_STILL_LEGS`)."""
    return case_set.all_cases(clips, support_still_legs=case_set.SHIPPED_SUPPORT_STILL_LEGS)


def model_of(result: dict) -> params.Model:
    """The :class:`~stepcli.step.params.Model` of a :func:`fit` result."""
    return params.from_dict(result)


def held_out(group: str, cases, sequences=()) -> params.Model:
    """The model fitted on the captured steps ``cases`` and sequences ``sequences`` of every group
    but ``group`` (a leave-one-group-out fold's model)."""
    return model_of(fit([c for c in cases if c.clip.group != group], [q for q in sequences if q.clip.group != group]))


def write(result: dict, path) -> None:
    """Write fitted parameters as sorted, indented JSON (byte-identical on reruns)."""
    atomic_write_text(path, json.dumps(result, indent=2, sort_keys=True) + "\n")
