"""The paper's Figures 1 and 2 on a step database (``stepcli db stats --plot``).

Figure 1: every example's stepping-ankle speed, normalised in time over the swing (lift-off t1 = 0,
landing t2 = 1) and in amplitude (peak 1 in the swing), against the paper's Gaussian and the
database's best-fit one. Figure 2: the speed of the projected COM along its path (the section-5 Vc)
against the three-phase model, for one example and for all of them on a phase-normalised time axis.
Mirrored examples repeat their originals' profiles and widths, so only originals are drawn.

matplotlib is an optional extra (``pip install 'stepcli[plot]'``).
"""

import io as _io
import math

import numpy as np

from ..body import kinematics
from ..body.skeleton import find_body
from ..db.listing import source_of
from ..errors import StepcliError
from ..io.atomic import Transaction
from ..step import com_path, database, foot
from ..step.params import GRAVITY_M_S2

def profiles(db) -> list:
    """Per captured example: {"example", "foot_x", "foot_y", "com_t", "com_speed",
    "model_speed"} from its clip (times in seconds, speeds in file units/s)."""
    out = []
    for e in db.examples:
        if e.mirrored:
            continue
        motion = db.read(e)
        body = find_body(motion, units=e.metres_per_unit)
        world_rot, world_pos = kinematics.motion_forward(motion)
        dt = motion.frame_time
        x, y = database.swing_profile(database.ankle_speed(world_pos, body, e.side, dt), dt, e.timings)
        com = body.ground(database.com_ground(motion, body, world_rot, world_pos))
        speed = np.linalg.norm(np.gradient(com, dt, axis=0), axis=-1)
        length = float(np.sum(np.linalg.norm(np.diff(com, axis=0), axis=-1)))
        gravity = GRAVITY_M_S2 / e.metres_per_unit
        m2 = gravity * math.sin(math.radians(e.lean_deg))
        knots = com_path.speed_knots(e.timings, length, float(speed[0]), float(speed[-1]), m2)
        t = np.arange(motion.num_frames) * dt
        out.append({"example": e, "foot_x": x, "foot_y": y, "com_t": t, "com_speed": speed,
                    "model_speed": com_path.speed_at(t, e.timings, knots["speeds"]), "com_length": length})
    return out


def phase_time(t, timings, marks) -> np.ndarray:
    """Map seconds ``t`` piecewise linearly so t0..t3 land on ``marks`` (4,)."""
    return np.interp(t, np.asarray(timings, float), np.asarray(marks, float))


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise StepcliError("plotting needs matplotlib: pip install 'stepcli[plot]'", 2) from None
    return plt


def _colours(plt, items) -> dict:
    sources = sorted({source_of(p["example"]) for p in items})
    cmap = plt.get_cmap("tab10")
    return {s: cmap(i % 10) for i, s in enumerate(sources)}


def draw_foot(ax, plt, items, widths):
    """Figure 1 on ``ax``: normalised foot speeds, the paper's and the fitted Gaussian."""
    colours = _colours(plt, items)
    seen = set()
    for p in items:
        src = source_of(p["example"])
        keep = (p["foot_x"] >= -0.6) & (p["foot_x"] <= 1.6)
        ax.plot(p["foot_x"][keep], p["foot_y"][keep], color=colours[src], alpha=0.35, lw=0.8,
                label=f"{src} examples" if src not in seen else None)
        seen.add(src)
    x = np.linspace(-0.6, 1.6, 400)
    w_fit = float(np.median(widths))
    ax.plot(x, foot.gaussian(x, 0.5, database.PAPER_FOOT_WIDTH), "k--", lw=2, label="paper, w = 0.08")
    ax.plot(x, foot.gaussian(x, 0.5, w_fit), color="crimson", lw=2.2, label=f"best fit (median), w = {w_fit:.3f}")
    ax.axvspan(0.0, 1.0, color="0.92", zorder=0)
    ax.set_xlim(-0.6, 1.6)
    ax.set_ylim(0.0, 1.25)
    ax.set_xlabel("time, normalised: lift-off = 0, landing = 1 (shaded: swing, where w is fitted)")
    ax.set_ylabel("stepping ankle speed / peak in swing")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.9)


def model_error(p) -> float:
    """RMS gap between captured and modelled COM speed, over the mean speed."""
    mean_speed = max(p["com_length"] / p["example"].timings[3], 1e-12)
    return float(np.sqrt(np.mean((p["com_speed"] - p["model_speed"]) ** 2)) / mean_speed)


def draw_com(axes, plt, items):
    """Figure 2 on two axes: the example whose model error is the median against
    its model (the paper's plus signs and line); all examples, phase-normalised,
    as median and interquartile band."""
    ex_ax, all_ax = axes
    ranked = sorted(items, key=lambda p: (model_error(p), p["example"].name))
    pick = ranked[len(ranked) // 2]
    e, t = pick["example"], pick["com_t"]
    scale = e.metres_per_unit * 100.0  # file units/s -> cm/s
    ex_ax.plot(t, pick["com_speed"] * scale, "+", color="tab:blue", ms=7, label="captured COM")
    ex_ax.plot(t, pick["model_speed"] * scale, "k-", lw=2, label="three-phase model, m2 = g sin(lean)")
    top = 1.15 * max(float(np.max(pick["com_speed"])), float(np.max(pick["model_speed"]))) * scale
    ex_ax.set_ylim(0.0, top)
    for k, label in enumerate(("t0", "t1 lift-off", "t2 landing", "t3")):
        ex_ax.axvline(e.timings[k], color="0.6", lw=0.8, ls=":")
        ex_ax.text(e.timings[k], 0.97 * top, label, ha="center", va="top", fontsize=8,
                   bbox={"fc": "white", "ec": "none", "pad": 1})
    ex_ax.set_xlabel("seconds from the example start")
    ex_ax.set_ylabel("COM ground speed along its path, cm/s")
    ex_ax.set_title(f"median-error example: {e.name}\n{e.side} foot, step {e.distance:.2f} leg lengths, "
                    f"lean {e.lean_deg:.1f} deg", fontsize=9)
    ex_ax.legend(loc="center left", fontsize=8)

    fractions = np.array([[p["example"].timings[k] / p["example"].timings[3] for k in (1, 2)] for p in items])
    marks = (0.0, *np.median(fractions, axis=0), 1.0)
    grid = np.linspace(0.0, 1.0, 201)
    curves = {"captured": [], "model": []}
    for p in items:
        e = p["example"]
        mean_speed = max(p["com_length"] / e.timings[3], 1e-12)
        u = phase_time(p["com_t"], e.timings, marks)
        curves["captured"].append(np.interp(grid, u, p["com_speed"] / mean_speed))
        curves["model"].append(np.interp(grid, u, p["model_speed"] / mean_speed))
    for key, colour, style, label in (("captured", "tab:blue", "-", "captured"),
                                      ("model", "black", "--", "three-phase model")):
        q1, med, q3 = np.percentile(curves[key], [25, 50, 75], axis=0)
        all_ax.fill_between(grid, q1, q3, color=colour, alpha=0.18, lw=0)
        all_ax.plot(grid, med, color=colour, ls=style, lw=2.5, label=f"{label}: median, band = IQR")
    for m in marks:
        all_ax.axvline(m, color="0.6", lw=0.8, ls=":")
    all_ax.set_xticks(marks, ["t0", "t1\nlift-off", "t2\nlanding", "t3"])
    all_ax.set_ylim(0.0, None)
    all_ax.set_xlabel("time, piecewise normalised by phase (median phase lengths)")
    all_ax.set_ylabel("COM speed / its mean over the example")
    all_ax.set_title(f"all {len(items)} captured examples", fontsize=9)
    all_ax.legend(loc="upper left", fontsize=8, framealpha=0.9)


def save_figures(db, combined=None, foot=None, com=None) -> list:
    """Write Figure 1 (``foot``), Figure 2 (``com``) and/or both in one image
    (``combined``) as PNG, together (:class:`stepcli.io.atomic.Transaction`); returns the paths written."""
    plt = _pyplot()
    items = profiles(db)
    if not items:
        raise StepcliError(f"{db.path}: no captured examples to plot")
    widths = np.array([p["example"].foot_width for p in items])
    title_foot = (f"Figure 1: stepping foot speed, {len(items)} captured examples "
                  f"(fitted w median {np.median(widths):.3f}, IQR {np.percentile(widths, 25):.3f}-"
                  f"{np.percentile(widths, 75):.3f})")
    title_com = "Figure 2: projected COM speed along its path vs the three-phase model"
    written = []
    jobs = []
    if foot:
        jobs.append((foot, (1, 1), (8, 5), title_foot, None))
    if com:
        jobs.append((com, (1, 2), (13, 5), title_com, None))
    if combined:
        jobs.append((combined, (1, 3), (20, 5.5), None, (title_foot, title_com)))
    with Transaction() as t:  # the figures asked for are renamed into place together, or none is
        for path, shape, size, title, titles in jobs:
            fig, axes = plt.subplots(*shape, figsize=size)
            axes = np.atleast_1d(axes)
            if len(axes) == 1:
                draw_foot(axes[0], plt, items, widths)
            elif len(axes) == 2:
                draw_com(axes, plt, items)
            else:
                draw_foot(axes[0], plt, items, widths)
                draw_com(axes[1:], plt, items)
                axes[0].set_title(titles[0], fontsize=9)
                fig.text(0.67, 0.97, titles[1], ha="center", fontsize=10)
            if title:
                fig.suptitle(title, fontsize=10)
            fig.tight_layout()
            buffer = _io.BytesIO()
            fig.savefig(buffer, format="png", dpi=110, metadata={"Software": None})
            plt.close(fig)
            t.write_bytes(path, buffer.getvalue())
            written.append(path)
    return written
