"""Make docs/multistep_fig5.png and docs/multistep_far.png and print the numbers
of docs/multistep.md. Reads LAFAN1 from ../shared/mocap (or $STEPCLI_MOCAP);
writes only the two PNG plots (no clip derived from LAFAN1 is kept).

    .venv/bin/python tools/multistep_figures.py
"""

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from stepcli import api  # noqa: E402
from stepcli.step import sequence  # noqa: E402
from stepcli.body import com as com_model  # noqa: E402
from stepcli.body import kinematics  # noqa: E402
from stepcli.io import bvh  # noqa: E402
from stepcli.step import plan  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
MOCAP = Path(os.environ.get("STEPCLI_MOCAP", ROOT.parent / "shared" / "mocap"))
CAPTURE = ("lafan1/obstacles4_subject2_turning.bvh", 30, 4)  # clip, first step, step count
STANDING = ("lafan1/pushAndFall1_subject4_stand.bvh", 10)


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


def figure5():
    clip = bvh.read(MOCAP / CAPTURE[0])
    body = api.body_of(clip)
    prints, durations, timings, bounds = plan.captured(clip, body, CAPTURE[1], CAPTURE[2])
    motion, rep, _ = api.steps(clip, prints, durations=durations, timings=timings,
                                     from_frame=int(bounds[0]), body=body)
    seams = np.asarray(rep["plan"]["seam_frames"])
    naive = sequence.naive_between(motion, seams)
    capture = paths(clip.frames(slice(bounds[0], bounds[-1] + 1)), body)
    synth, blended = paths(motion, body), paths(naive, body)
    mm = 10.0  # cm -> mm
    print(f"capture {CAPTURE[0]} frames {bounds[0]}..{bounds[-1]}, seams {bounds.tolist()}")
    print("footprints", [(fp.side, np.round(fp.position, 1).tolist(), round(float(np.degrees(fp.facing)), 1))
                         for fp in prints], "durations", np.round(durations, 3).tolist(),
          "timings", np.round(timings, 3).tolist())
    for name, p in (("synthesis", synth), ("naive blend", blended)):
        print(f"{name}: stepping ankle RMSE {stepping_rmse(p, capture, prints, seams) * mm:.1f} mm, "
              f"COM RMSE {rmse(p['com'], capture['com']) * mm:.1f} mm")
    print("summary", rep["summary"], rep["summary_m_per_s"])
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.6), sharex=True, sharey=True)
    panel(axes[0], capture, prints, "motion capture (LAFAN1 obstacles4_subject2_turning)")
    panel(axes[1], synth, prints, "stepcli steps (captured footprints and timings)")
    panel(axes[2], blended, prints, "naive blend between the same keyframes")
    axes[0].set_ylabel("z (cm)")
    axes[0].legend(fontsize=7, loc="best")
    fig.suptitle("Figure 5 reproduction: stepping-foot (red) and COM (green) paths over four steps, top view", fontsize=10)
    fig.tight_layout()
    fig.savefig(ROOT / "docs" / "multistep_fig5.png", dpi=110)


def figure_far():
    clip = bvh.read(MOCAP / STANDING[0])
    body = api.body_of(clip)
    frame = STANDING[1]
    world_rot, world_pos = kinematics.forward(clip.skeleton.parents, clip.rotations[frame], clip.translations[frame])
    feet, facing = plan.stance_of(body, clip.skeleton, world_rot, world_pos)
    forward = plan.rotate(np.array([1.0, 0.0]), facing)
    target = feet["left"] + 2.5 * body.leg_length * forward
    cases = (("target 2.5 leg lengths ahead (left foot)", dict(target=target, stepping_foot="left")),
             ("120-degree turn on the spot", dict(facing=float(np.degrees(facing)) + 120.0)))
    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    for ax, (title, options) in zip(axes, cases):
        motion, rep = api.transition(clip, clip, from_frame=frame, to_frame=frame, body=body, db=None, **options)
        prints = [plan.Footprint(f["side"], np.asarray(f["position"]), None) for f in rep["plan"]["footprints"]]
        print(title, "steps", rep["summary"]["steps"], "frames", rep["summary"]["frames"],
              "footprints", [(f["side"], f["position"], f["facing_deg"]) for f in rep["plan"]["footprints"]])
        print("  summary_mm", rep["summary_mm"], "m/s", rep["summary_m_per_s"],
              "per-step slide mm", [round(s["summary_mm"]["support_foot_slide"], 4) for s in rep["steps"]])
        panel(ax, paths(motion, body), prints, f"{title}: {len(prints)} steps", start=feet["left"])
    axes[0].set_ylabel("z (cm)")
    axes[0].legend(fontsize=7)
    fig.suptitle("stepcli transition beyond one step: planned footprints (x), ankle (red) and COM (green) paths", fontsize=10)
    fig.tight_layout()
    fig.savefig(ROOT / "docs" / "multistep_far.png", dpi=110)


if __name__ == "__main__":
    figure5()
    figure_far()
