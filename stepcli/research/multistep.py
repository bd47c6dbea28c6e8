"""Evaluating several steps in a row on captured sequences (docs/multistep.md).

A captured sequence (:func:`stepcli.research.cases.all_sequences`: 2 to 4 steps between two
standing stances, each next foot leaving within a quarter second of the last landing) is cut
as protocol (b) cuts a step: A is the clip up to PAD_S before the first lift-off, B the clip
from PAD_S after the last landing. The tool gets A, B and the footprints (each stepping ankle
where it lands, the body's facing at the next double stance), no durations: as a user who
knows where the feet go. Every group is scored by the model fitted without it (the
evaluation's folds), in three ways: stepcli's flowing steps, today's stop-and-go chain (the
same model without its gait, each step from rest to rest in the default 0.8 s), and the naive
blend between the flowing steps' keyframes.

The capture and a method's clip run over different times, so paths and speed profiles are
compared over normalised time (each resampled from its own first to its last frame) and over
the capture's clock (from A's frame I, the one that ends first held at its last frame); the
times themselves are compared as the span from the first lift-off to the last landing, and the
COM's place at the inner double stances as its distance from the capture's.
Lengths in cm, speeds in m/s, times in s.
"""

from dataclasses import dataclass, replace

import numpy as np

from .. import api
from ..errors import StepcliError
from ..body import kinematics
from ..step import plan, sequence
from . import cases as case_set
from . import metrics

METHODS = ("stepcli", "stop-and-go", "naive blend")
SAMPLES = 101  # normalised-time samples a path or speed is compared on


@dataclass(frozen=True)
class Cut:
    """What the tool is given of a captured sequence: ``a`` (the clip up to its frame I), ``b``
    (from its frame J), ``prints`` (the footprints as :func:`stepcli.step.plan.captured` makes
    them), and where the capture's seams are (``bounds``, (N + 1,) frames of the clip: I, each
    mid double stance, J)."""

    a: object
    b: object
    prints: list
    bounds: np.ndarray


def inputs(seq) -> Cut:
    """The :class:`Cut` of a captured sequence."""
    motion, body, steps = seq.clip.motion, seq.clip.body, seq.steps
    pad = int(round(case_set.PAD_S / motion.frame_time))
    bounds = [max(steps[0].stance_before[0], steps[0].lift_off - 1 - pad)]
    bounds += [(a.landing + b.lift_off) // 2 for a, b in zip(steps[:-1], steps[1:])]
    bounds.append(min(steps[-1].stance_after[1] - 1, steps[-1].landing + pad))
    after = bounds[1:]  # each step's footprint: where its ankle and the body's facing are at the seam after it
    world_rot, world_pos = kinematics.forward(motion.skeleton.parents, motion.rotations[after],
                                              motion.translations[after])
    prints = []
    for s, wrot, wpos in zip(steps, world_rot, world_pos):
        feet, facing = plan.stance_of(body, motion.skeleton, wrot, wpos)
        prints.append(plan.Footprint(s.side, feet[s.side], facing))
    return Cut(motion.frames(slice(0, bounds[0] + 1)), motion.frames(slice(bounds[-1], None)), prints,
               np.array(bounds))


def make(seq, cut: Cut, method: str, model) -> tuple:
    """(the method's clip from A's frame I to B's frame J, its seam frames (N + 1,), its
    (first lift-off, last landing) seconds from its first frame)."""
    chosen = model if method != "stop-and-go" else replace(model, gait_swing=(), gait_stances=())
    motion, rep, results = api.steps(cut.a, cut.prints, end=cut.b, model=chosen, body=seq.clip.body)
    seams = np.asarray(rep["plan"]["seam_frames"])
    times = seams * motion.frame_time
    span = (times[0] + results[0].timing.timings[1], times[-2] + results[-1].timing.timings[2])
    if method == "naive blend":
        motion = sequence.naive_between(motion, seams)
    return motion, seams, span


def _resampled(values) -> np.ndarray:
    """(SAMPLES, D) ``values`` (F, D) over normalised time."""
    u = np.linspace(0.0, 1.0, len(values))
    grid = np.linspace(0.0, 1.0, SAMPLES)
    return np.stack([np.interp(grid, u, values[:, d]) for d in range(values.shape[1])], axis=-1)


def _held(values, frames: int) -> np.ndarray:
    """``values`` (F, D) held at its last frame to ``frames`` frames."""
    return np.concatenate([values, np.repeat(values[-1:], max(frames - len(values), 0), axis=0)])


def row(seq, cut: Cut, method: str, model) -> dict:
    """One captured sequence (its :class:`Cut`) made by ``method`` with ``model``, scored against the capture."""
    body, motion = seq.clip.body, seq.clip.motion
    prints, bounds = cut.prints, cut.bounds
    ours, seams, span = make(seq, cut, method, model)
    truth = motion.frames(slice(bounds[0], bounds[-1] + 1))
    tr, tc = metrics.trajectories(ours, body), metrics.trajectories(truth, body)
    ft = motion.frame_time
    out = {"case": seq.name, "group": seq.clip.group, "method": method, "steps": len(prints)}
    out["time_s"] = span[1] - span[0]
    out["capture_time_s"] = (seq.steps[-1].landing - seq.steps[0].lift_off) * ft
    out["com_path_cm"] = metrics.cm(metrics.rmse(_resampled(tr.com), _resampled(tc.com)), body)
    frames = max(len(tr.com), len(tc.com))
    out["com_path_clock_cm"] = metrics.cm(metrics.rmse(_held(tr.com, frames), _held(tc.com, frames)), body)
    speed = [metrics.speed(t.com, ft)[:, None] * body.metres_per_unit for t in (tr, tc)]
    out["com_speed_rmse"] = metrics.rmse(_resampled(speed[0]), _resampled(speed[1]))
    out["foot_path_cm"] = float(np.mean([metrics.cm(metrics.rmse(_resampled(tr.points[k]), _resampled(tc.points[k])),
                                                    body) for k in (f"{s}_ankle" for s in body.legs)]))
    inner = [(f, g) for f, g in zip(seams[1:-1], bounds[1:-1] - bounds[0])]
    out["seam_com_cm"] = float(np.mean([metrics.cm(float(np.linalg.norm(tr.com[f] - tc.com[g])), body)
                                        for f, g in inner])) if inner else None
    out["seam_com_speed"] = float(np.mean([speed[0][f, 0] for f, _ in inner])) if inner else None
    out["capture_seam_com_speed"] = float(np.mean([speed[1][g, 0] for _, g in inner])) if inner else None
    out["peak_com_speed"] = float(speed[0].max())
    for prefix, t, edges in (("swing_", tr, seams), ("capture_swing_", tc, bounds - bounds[0])):
        measures = [metrics.swing(t, (lo, hi), body, fp.side, 0.0) for fp, lo, hi in zip(prints, edges[:-1], edges[1:])]
        for key in ("ankle_lift_cm", "toe_lift_cm", "pitch_change_deg", "knee_flex_deg"):
            values = [m[key] for m in measures if m[key] is not None]
            out[prefix + key] = float(np.mean(values)) if values else None
    return out


def rows(seq, model) -> list:
    """:func:`row` for every method, or one row saying the sequence was refused (``refused``: the
    message) where a method cannot make it: the methods are compared on the same sequences."""
    try:
        cut = inputs(seq)
        return [row(seq, cut, method, model) for method in METHODS]
    except StepcliError as e:
        return [{"case": seq.name, "group": seq.clip.group, "method": None, "refused": str(e)}]


BEGIN = "<!-- multistep-results:begin (generated by make results; edit outside the markers) -->"
END = "<!-- multistep-results:end -->"
SWING = (("ankle_lift_cm", "stepping ankle's peak lift, cm"), ("toe_lift_cm", "stepping toe's peak lift, cm"),
         ("pitch_change_deg", "stepping foot's pitch range, deg"), ("knee_flex_deg", "swing knee's extra flexion, deg"))
FLOORS = {"com_path": 0.6, "seam_speed": (0.7, 1.3), "time": (0.8, 1.2)}  # issue 24's


def _mean(rows, key) -> float:
    values = [r[key] for r in rows if r.get(key) is not None]
    return float(np.mean(values)) if values else float("nan")


def markdown(rows: list) -> str:
    """The generated part of docs/multistep.md: every method on the held-out captured sequences."""
    by = {m: [r for r in rows if r["method"] == m] for m in METHODS}
    ours = by["stepcli"]
    refused = [r for r in rows if r["method"] is None]
    lines = [BEGIN, "", f"{len(ours)} captured sequences of {min(r['steps'] for r in ours)} to "
             f"{max(r['steps'] for r in ours)} steps between two stances, each group scored by the model fitted "
             f"without it (means; a ratio to the capture's mean in brackets); {len(refused)} more refused by a "
             "method (their legs cannot reach the footprints as cut), left out for all:", "",
             "| measure | capture | " + " | ".join(METHODS) + " |", "|---|---|" + "---|" * len(METHODS)]

    def ratio_row(title, key, capture_key):
        reference = _mean(ours, capture_key)
        cells = [f"{_mean(by[m], key):.3g} [{_mean(by[m], key) / reference:.2f}]" for m in METHODS]
        lines.append(f"| {title} | {reference:.3g} | " + " | ".join(cells) + " |")

    ratio_row("first lift-off to last landing, s", "time_s", "capture_time_s")
    ratio_row("COM floor speed at the inner double stances, m/s", "seam_com_speed", "capture_seam_com_speed")
    for key, title in (("com_path_cm", "COM floor path RMSE, normalised time, cm"),
                       ("com_path_clock_cm", "COM floor path RMSE, the capture's clock (each held at its end), cm"),
                       ("seam_com_cm", "COM's floor distance from the capture's at the inner double stances, cm"),
                       ("com_speed_rmse", "COM floor speed RMSE, normalised time, m/s"),
                       ("foot_path_cm", "ankle path RMSE, normalised time, cm")):
        lines.append(f"| {title} | | " + " | ".join(f"{_mean(by[m], key):.3g}" for m in METHODS) + " |")
    for key, title in SWING:
        ratio_row(title, "swing_" + key, "capture_swing_" + key)
    stop = by["stop-and-go"]
    com = _mean(ours, "com_path_cm") / _mean(stop, "com_path_cm")
    seam = _mean(ours, "seam_com_speed") / _mean(ours, "capture_seam_com_speed")
    time = _mean(ours, "time_s") / _mean(ours, "capture_time_s")
    floors = [(f"COM path RMSE <= {FLOORS['com_path']:g} x the stop-and-go chain's", com, com <= FLOORS["com_path"]),
              (f"COM speed at the inner double stances {FLOORS['seam_speed'][0]:g}-{FLOORS['seam_speed'][1]:g} x the "
               "capture's (ratio of means)", seam, FLOORS["seam_speed"][0] <= seam <= FLOORS["seam_speed"][1]),
              (f"total time within {FLOORS['time'][1] - 1:.0%} of the capture's (ratio of means)", time,
               FLOORS["time"][0] <= time <= FLOORS["time"][1])]
    lines += ["", "| floor | figure | met |", "|---|---|---|"]
    lines += [f"| {name} | {figure:.3g} | {'yes' if met else 'no'} |" for name, figure, met in floors]
    return "\n".join(lines + ["", END]) + "\n"
