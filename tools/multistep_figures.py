"""The numbers and plots of docs/multistep.md's Results. Reads the shared captures from
../shared/mocap (or $STEPCLI_MOCAP); writes nothing but the PNGs (no clip derived from LAFAN1
is kept; the contact sheet draws ReActIdle, MIT, only).

    .venv/bin/python tools/multistep_figures.py fig5    # print the Figure 5 block (docs/multistep.md)
    .venv/bin/python tools/multistep_figures.py far     # print the far-target and turn block
    .venv/bin/python tools/multistep_figures.py flow    # print the walking-to-a-spot block
    .venv/bin/python tools/multistep_figures.py png     # write docs/multistep_fig5.png, _far.png and _sheet.png

``make docs`` runs them all: the blocks are checked against a fresh run by tests/test_docs.py.
"""

import os
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from stepcli import api  # noqa: E402
from stepcli.step import sequence  # noqa: E402
from stepcli.body import com as com_model  # noqa: E402
from stepcli.body import contacts  # noqa: E402
from stepcli.body import kinematics  # noqa: E402
from stepcli.io import bvh  # noqa: E402
from stepcli.step import plan  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
MOCAP = Path(os.environ.get("STEPCLI_MOCAP", ROOT.parent / "shared" / "mocap"))
CAPTURE = ("lafan1/obstacles4_subject2_turning.bvh", 30, 4)  # clip, first step, step count
STANDING = ("lafan1/pushAndFall1_subject4_stand.bvh", 10)
STRIDE_CM = 35.0  # the walking-to-a-spot plan: each foot's places STRIDE_CM apart ahead of the stance
SHEET_GROUP = "reactidle"  # the contact sheet's held-out group (its licence lets the picture sit in docs/)


def paths(motion, body):
    """Floor paths: {"left"/"right": ankle (F, 2), "com": (F, 2)}, file units."""
    world_rot, world_pos = kinematics.motion_forward(motion)
    com = com_model.from_world(com_model.segment_model(motion.skeleton, body), world_pos, world_rot)
    out = {side: body.ground(world_pos[:, body.legs[side].ankle]) for side in plan.SIDES}
    out["com"] = body.ground(com)
    return out


def rmse(a, b) -> float:
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=-1))))


def stepping_rmse(p, q, prints, seams) -> float:
    """RMSE over every step's frames of that step's stepping ankle."""
    diffs = [p[fp.side][lo:hi + 1] - q[fp.side][lo:hi + 1] for fp, lo, hi in zip(prints, seams[:-1], seams[1:])]
    return rmse(np.concatenate(diffs), 0.0)


def panel(ax, p, prints, title, start=None):
    for side, style in (("left", "-"), ("right", "--")):
        ax.plot(p[side][:, 0], p[side][:, 1], "r" + style, lw=1.2, label=f"{side} ankle")
    ax.plot(p["com"][:, 0], p["com"][:, 1], "g-", lw=1.5, label="COM")
    for k, fp in enumerate(prints):
        ax.plot(*fp.position, "kx", ms=8, mew=2)
        ax.annotate(f"{k + 1}{fp.side[0].upper()}", fp.position, textcoords="offset points", xytext=(4, 4), fontsize=8)
    if start is not None:
        ax.plot(*start, "bo", ms=4)
    ax.set_title(title, fontsize=9)
    ax.set_aspect("equal")
    ax.set_xlabel("x (cm)")
    ax.grid(alpha=0.3)


def figure5(png: bool = False) -> str:
    """The Figure 5 block: four captured steps replayed by ``stepcli steps``, against the capture and the naive blend."""
    clip = bvh.read(capture(CAPTURE[0]))
    body = api.body_of(clip)
    first, count = CAPTURE[1], CAPTURE[2]
    steps = contacts.find_steps(clip, body)[first:first + count]
    prints, durations, timings, bounds = plan.captured(clip, body, first, count)
    motion, rep, _ = api.steps(clip, prints, durations=durations, timings=timings,
                               from_frame=int(bounds[0]), body=body)
    seams = np.asarray(rep["plan"]["seam_frames"])
    naive = sequence.naive_between(motion, seams)
    capture_paths = paths(clip.frames(slice(bounds[0], bounds[-1] + 1)), body)
    synth, blended = paths(motion, body), paths(naive, body)
    mm = 1000.0 * body.metres_per_unit
    world_rot, world_pos = kinematics.motion_forward(clip)
    _, start_facing = plan.stance_of(body, clip.skeleton, world_rot[bounds[0]], world_pos[bounds[0]])
    facings = np.degrees(np.unwrap([start_facing] + [fp.facing for fp in prints]))
    turns = np.diff(facings)
    name = Path(CAPTURE[0]).stem
    footprints = ";".join(f"{fp.side[0].upper()}:{fp.position[0]:.1f},{fp.position[1]:.1f}@{np.degrees(fp.facing):.1f}"
                          for fp in prints)
    same = len({round(d, 4) for d in durations}) == 1
    durations_text = f"{durations[0]:.6g}" if same else ",".join(f"{d:.6g}" for d in durations)
    timings_text = ",".join(f"{t1:.6g}:{t2:.6g}" for t1, t2 in timings)
    summary, speeds = rep["summary"], rep["summary_m_per_s"]
    lines = [
        f"`contacts.find_steps` finds {count} alternating steps at frames {steps[0].lift_off}-{steps[-1].landing} of "
        f"LAFAN1 `{name}` (lift-offs {', '.join(f'{s.lift_off} {s.side[0].upper()}' for s in steps)}) with double "
        f"stances of {', '.join(str(b.lift_off - a.landing) for a, b in zip(steps, steps[1:]))} frames between them. "
        f"Each step runs from mid-stance to mid-stance (the first from frame {bounds[0]}, the last to {bounds[-1]}); "
        "the footprint is the captured stepping ankle at the step's end, the facing the captured stance facing "
        "there, the duration and lift-off/landing times the captured ones. The body turns "
        f"{' -> '.join(f'{f:.0f}' for f in facings)} degrees ({turns.min():.0f} to {turns.max():.0f} degrees a step, "
        f"{'beyond' if np.abs(turns).max() > plan.TURN_DEG else 'within'} the planner's {plan.TURN_DEG:g} but given "
        "here). The equivalent command, in a temp dir:", "",
        "```",
        f"stepcli steps ../shared/mocap/{CAPTURE[0]} --from-frame {bounds[0]} \\",
        f'  --footprints "{footprints}" \\',
        f"  --durations {durations_text} --timings {timings_text} -o /tmp/steps.bvh --report /tmp/steps.json",
        "```", "",
        f"| {summary['frames']} frames, {summary['steps']} steps | synthesis (`steps`) | naive blend, same keyframes |",
        "|---|---|---|",
        f"| stepping-ankle floor RMSE vs capture | {stepping_rmse(synth, capture_paths, prints, seams) * mm:.1f} mm | "
        f"{stepping_rmse(blended, capture_paths, prints, seams) * mm:.1f} mm |",
        f"| COM floor RMSE vs capture | {rmse(synth['com'], capture_paths['com']) * mm:.1f} mm | "
        f"{rmse(blended['com'], capture_paths['com']) * mm:.1f} mm |",
        f"| max support-ankle slide (all steps, from the output) | {tiny_mm(summary['max_support_foot_slide'] * mm)} | "
        "(slides by design) |",
        f"| final foot error per step | {tiny_mm(summary['max_final_foot_error'] * mm)} | |",
        f"| max COM error vs plan | {tiny_mm(summary['max_com_error'] * mm)} | |",
        f"| max COM velocity jump at a seam | {speeds['max_seam_com_velocity_jump']:.3f} m/s | |",
        f"| max frame-to-frame COM velocity change inside steps | {speeds['max_com_velocity_change_inside']:.3f} m/s | |",
    ]
    if png:
        fig, axes = plt.subplots(1, 3, figsize=(13, 4.6), sharex=True, sharey=True)
        panel(axes[0], capture_paths, prints, f"motion capture (LAFAN1 {name})")
        panel(axes[1], synth, prints, "stepcli steps (captured footprints and timings)")
        panel(axes[2], blended, prints, "naive blend between the same keyframes")
        axes[0].set_ylabel("z (cm)")
        axes[0].legend(fontsize=7, loc="best")
        fig.suptitle("Figure 5 reproduction: stepping-foot (red) and COM (green) paths over four steps, top view",
                     fontsize=10)
        fig.tight_layout()
        fig.savefig(ROOT / "docs" / "multistep_fig5.png", dpi=110)
    return "\n".join(lines)


def figure_far(png: bool = False) -> str:
    """The far-target and turn block: ``stepcli transition`` beyond one step and with ``--facing``."""
    from stepcli.errors import StepcliError

    clip = bvh.read(capture(STANDING[0]))
    body = api.body_of(clip)
    frame = STANDING[1]
    world_rot, world_pos = kinematics.forward(clip.skeleton.parents, clip.rotations[frame], clip.translations[frame])
    feet, facing = plan.stance_of(body, clip.skeleton, world_rot, world_pos)
    forward = plan.rotate(np.array([1.0, 0.0]), facing)
    target = feet["left"] + 2.5 * body.leg_length * forward
    final_facing = float(np.degrees(facing)) + 120.0
    cm = 100.0 * body.metres_per_unit
    mm = 10.0 * cm
    cases = (("target 2.5 leg lengths ahead", "target 2.5 leg lengths ahead (left foot)",
              dict(target=target, stepping_foot="left")),
             ("120-degree turn on the spot", "120-degree turn on the spot", dict(facing=final_facing)))
    rows, results = [], []
    for label, title, options in cases:
        motion, rep = api.transition(clip, clip, from_frame=frame, to_frame=frame, body=body, db=None, **options)
        prints = [plan.Footprint(f["side"], np.asarray(f["position"]), np.radians(f["facing_deg"]))
                  for f in rep["plan"]["footprints"]]
        results.append((title, motion, prints))
        place, travel = dict(feet), []
        for fp in prints:
            travel.append(float(np.linalg.norm(fp.position - place[fp.side])))
            place[fp.side] = fp.position
        turns = np.degrees(np.diff(np.unwrap([facing] + [fp.facing for fp in prints])))
        order = " ".join(fp.side[0].upper() for fp in prints)
        s, speeds = rep["summary"], rep["summary_m_per_s"]
        steps = (f"{len(prints)} ({order})" if "target" in options else
                 f"{len(prints)} ({order}), body {'/'.join(f'{abs(t):.0f}' for t in turns)} degrees")
        rows.append(f"| {label} | {steps} | {s['frames']} | "
                    + (f"{max(travel) * cm:.1f} cm ({max(travel) / body.leg_length:.2f} L) | " if "target" in options
                       else "| ")
                    + f"{tiny_mm(s['max_support_foot_slide'] * mm)} | {tiny_mm(s['max_final_foot_error'] * mm)} | "
                    f"{speeds['max_seam_com_velocity_jump']:.3f} m/s | {speeds['max_com_velocity_change_inside']:.3f} m/s |")
    try:
        api.transition(clip, clip, from_frame=frame, to_frame=frame, body=body, db=None, target=target,
                       stepping_foot="left", max_steps=len(results[0][2]) - 1)
        fewer = f"`max_steps={len(results[0][2]) - 1}` (`--max-steps {len(results[0][2]) - 1}`) succeeds too"
    except StepcliError as e:
        fewer = (f"`max_steps={len(results[0][2]) - 1}` (`--max-steps {len(results[0][2]) - 1}`) fails with the "
                 f"one-line error `{e}`")
    turned = results[1][2]
    mid_before = 0.5 * (feet["left"] + feet["right"])
    last = {fp.side: fp.position for fp in turned}
    mid_after = 0.5 * (last.get("left", feet["left"]) + last.get("right", feet["right"]))
    lines = [
        f"From LAFAN1 `{Path(STANDING[0]).stem}` frame {frame} (a staggered stance facing "
        f"{np.degrees(facing):.0f} degrees, leg length {body.leg_length * cm:.1f} cm):", "",
        "```",
        f"stepcli transition STAND.bvh STAND.bvh --from-frame {frame} --to-frame {frame} --no-db --stepping-foot left \\",
        f"  --foot={target[0]:.2f},{target[1]:.2f} -o /tmp/far.bvh --report /tmp/far.json      "
        "# 2.5 leg lengths ahead of the left ankle",
        f"stepcli transition STAND.bvh STAND.bvh --from-frame {frame} --to-frame {frame} --no-db "
        f"--facing {final_facing:.1f} -o /tmp/turn.bvh",
        "```", "",
        "| | steps | frames | per-foot travel | max support slide | final foot error | seam COM velocity jump (max) "
        "| inside-step change (max) |",
        "|---|---|---|---|---|---|---|---|", *rows, "",
        f"The far target takes {len(results[0][2])} steps; {fewer}. The turn ends facing "
        f"{np.degrees(turned[-1].facing):.1f} degrees (= {np.degrees(facing):.1f} + 120) with the stance midpoint "
        f"moved {np.linalg.norm(mid_after - mid_before) * mm:.1f} mm.",
    ]
    if png:
        fig, axes = plt.subplots(1, 2, figsize=(11, 5))
        for ax, (title, motion, prints) in zip(axes, results):
            panel(ax, paths(motion, body), prints, f"{title}: {len(prints)} steps", start=feet["left"])
        axes[0].set_ylabel("z (cm)")
        axes[0].legend(fontsize=7)
        fig.suptitle("stepcli transition beyond one step: planned footprints (x), ankle (red) and COM (green) paths",
                     fontsize=10)
        fig.tight_layout()
        fig.savefig(ROOT / "docs" / "multistep_far.png", dpi=110)
    return "\n".join(lines)


def held_out_model(group: str, every: bool = False):
    """(the model the evaluation scores ``group`` with: fitted on every other group's steps and
    sequences of the shared captures (docs/results.md's folds), the group's captured sequences
    (``every``: all the captures')."""
    from stepcli.research import cases as case_set
    from stepcli.research import fit

    capture(STANDING[0])
    clips = case_set.load(sorted(MOCAP.glob("*/*.bvh")))
    sequences = case_set.all_sequences(clips)
    model = fit.held_out(group, case_set.all_cases(clips), sequences)
    return model, [q for q in sequences if every or q.clip.group == group]


def figure_flow() -> str:
    """The walking-to-a-spot block: four footprints ahead of a standing take, no durations given,
    made by the model fitted without the take's subject, the shipped model and the stop-and-go chain."""
    from dataclasses import replace

    from stepcli.research import metrics, multistep
    from stepcli.step import params

    clip = bvh.read(capture(STANDING[0]))
    body = api.body_of(clip)
    frame = STANDING[1]
    world_rot, world_pos = kinematics.forward(clip.skeleton.parents, clip.rotations[frame], clip.translations[frame])
    feet, facing = plan.stance_of(body, clip.skeleton, world_rot, world_pos)
    ahead = plan.rotate(np.array([1.0, 0.0]), facing) * STRIDE_CM / (100.0 * body.metres_per_unit)
    prints = [plan.Footprint("right", feet["right"] + ahead), plan.Footprint("left", feet["left"] + 2 * ahead),
              plan.Footprint("right", feet["right"] + 3 * ahead), plan.Footprint("left", feet["left"] + 3 * ahead)]
    group = "lafan1/" + Path(STANDING[0]).stem.split("_")[1]
    held_out, sequences = held_out_model(group, every=True)
    shipped = params.fitted()
    models = ((f"fitted without {group} (held out)", held_out), ("shipped (CMU 131 and ReActIdle)", shipped),
              ("stop-and-go (shipped, no gait)", replace(shipped, gait_swing=(), gait_stances=())))
    a = clip.frames(slice(0, frame + 1))
    rows = []
    for label, model in models:
        motion, rep, _ = api.steps(a, prints, body=body, model=model)
        seams = rep["plan"]["seam_frames"]
        tracks = metrics.trajectories(motion, body)
        speed = metrics.speed(tracks.com, motion.frame_time) * body.metres_per_unit
        shares = [speed[f] / speed.max() for f in seams[1:-1]]
        lifts = [metrics.swing(tracks, (lo, hi), body, fp.side, 0.0)["ankle_lift_cm"]
                 for fp, lo, hi in zip(prints, seams[:-1], seams[1:])]
        span = (motion.num_frames - 1) * motion.frame_time
        met = min(shares) >= 0.5 and 1.6 <= span <= 2.8 and min(lifts) >= 2.0
        rows.append(f"| {label} | {span:.2f} | {' / '.join(f'{v:.2f}' for v in rep['plan']['durations'])} | "
                    f"{speed.max():.2f} | {' / '.join(f'{v:.2f}' for v in shares)} | "
                    f"{' / '.join(f'{v:.1f}' for v in lifts)} | {'yes' if met else 'no'} |")
    footprints = ";".join(f"{fp.side[0].upper()}:{fp.position[0]:.2f},{fp.position[1]:.2f}" for fp in prints)
    # What people do: the slowest inner seam over the peak in the captured sequences of 3 or more steps.
    captured = []
    for seq in sequences:
        if len(seq.steps) >= 3:
            bounds = multistep.inputs(seq).bounds
            speed = metrics.speed(metrics.trajectories(seq.clip.motion.frames(slice(bounds[0], bounds[-1] + 1)),
                                                       seq.clip.body).com, seq.clip.motion.frame_time)
            captured.append(min(speed[bounds[1:-1] - bounds[0]]) / speed.max())
    quartiles = np.percentile(captured, [25, 50, 75])
    return "\n".join([
        f"From LAFAN1 `{Path(STANDING[0]).stem}` frame {frame}, four footprints ahead: each foot's places "
        f"{STRIDE_CM:g} cm apart (the right foot {STRIDE_CM:g} and {3 * STRIDE_CM:g} cm ahead, the left "
        f"{2 * STRIDE_CM:g} cm, then closing beside it), no durations given:", "",
        "```",
        f'stepcli steps STAND.bvh --from-frame {frame} --footprints "{footprints}" -o /tmp/walk.bvh',
        "```", "",
        "| model | seconds | windows, s | peak COM speed, m/s | COM speed at the inner seams / peak | "
        "ankle lift per step, cm | issue 24's floors met |",
        "|---|---|---|---|---|---|---|", *rows, "",
        "The floors: the COM's floor speed at every inner seam at least 0.5 x the sequence's peak, 1.6-2.8 s "
        "in all, every step lifting its ankle at least 2 cm. In the shared captures' "
        f"{len(captured)} sequences of 3 or more steps, the slowest inner seam is {quartiles[1]:.2f} x the peak "
        f"(median; quartiles {quartiles[0]:.2f}-{quartiles[2]:.2f}).",
    ])


def flow_sheet() -> None:
    """docs/multistep_sheet.png: the first captured sequence of SHEET_GROUP (in time order), the
    capture above stepcli's flowing steps and the stop-and-go chain, by the model fitted without
    the group, legs view."""
    import tempfile

    from stepcli import io
    from stepcli.research import multistep

    model, held = held_out_model(SHEET_GROUP)
    seq = held[0]
    cut = multistep.inputs(seq)
    with tempfile.TemporaryDirectory() as work:
        files = [str(Path(work) / "capture.bvh")]
        io.save(seq.clip.motion.frames(slice(cut.bounds[0], cut.bounds[-1] + 1)), files[0])
        for method in ("stepcli", "stop-and-go"):
            motion, _, _ = multistep.make(seq, cut, method, model)
            files.append(str(Path(work) / f"{method}.bvh"))
            io.save(motion, files[-1])
        api.sheet_files(files, ROOT / "docs" / "multistep_sheet.png", frames=12, view="legs",
                        title=f"held-out {seq.name} ({len(seq.steps)} steps; model fitted without {SHEET_GROUP}): "
                              "the capture, stepcli's flowing steps, the stop-and-go chain")


def tiny_mm(x: float) -> str:
    """A length in mm for the tables: "< 0.001 mm" below that, else 3 significant digits."""
    return "< 0.001 mm" if abs(x) < 0.001 else f"{x:.3g} mm"


def capture(relative: str) -> Path:
    path = MOCAP / relative
    if not path.exists():
        from tools.docblocks import unavailable

        unavailable(f"shared captures not found ({path}); set STEPCLI_MOCAP or add ../shared/mocap")
    return path


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    what = sys.argv[1:]
    if what == ["fig5"]:
        print(figure5())
    elif what == ["far"]:
        print(figure_far())
    elif what == ["flow"]:
        print(figure_flow())
    elif what == ["png"]:
        figure5(png=True)
        figure_far(png=True)
        flow_sheet()
    else:
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        sys.exit(2)
