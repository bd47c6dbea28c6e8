"""`stepcli sheet`: a contact sheet of clips as one PNG (the ``plot`` extra: matplotlib).

For terminals and CI artefacts, where the viewer page cannot be opened. Each
clip gets two rows of N frames at the same N evenly spaced times of one
shared timeline (clips shorter than it hold their last frame): a side view
(forward against height, seen from the body's right) and a top view (forward
against left, seen from above), forward being the clip's facing at frame 0. Every cell has the same scale and, while the clips stay within
MAX_FIXED_M, the same window, so motion across the floor shows; clips that
travel farther are followed, each cell centred on the root.

Drawn as in the viewer (stepcli/scene.py, metres): the bones in the clip's
colour, foot contacts as footprints (solid while the foot is down), the
projected COM (its whole path faint, this frame's as a dot) and, with a
report, the stepping foot's target, the support ankle, and the desired
(dashed) and achieved (solid) COM paths. The PNG has fixed metadata, so the
same inputs give the same bytes on one matplotlib version.
"""

import numpy as np

from . import plot, scene
from .errors import StepcliError
from .io.atomic import atomic_write_bytes

DEFAULT_FRAMES = 8
MAX_FRAMES = 32
MAX_FIXED_M = 3.0     # clips spread farther than this over the floor are followed cell by cell
MARGIN_M = 0.15       # space around the drawing in each cell
CELL_INCHES = 1.7     # width of one cell
GRID_M = 0.5
LEGS_M = 0.6          # the legs view: the floor up to this height (metres), at a larger scale
LEGS_GRID_M = 0.1
VIEWS = ("body", "legs")


def frame_times(clips: list, count: int) -> np.ndarray:
    """``count`` evenly spaced times (s) from 0 to the end of the longest clip."""
    end = max((c.num_frames - 1) * c.frame_time for c in clips)
    return np.linspace(0.0, end, count)


def _facings(clips) -> list:
    """Each clip's forward: its own facing at frame 0, else the first one found (else view x)."""
    first = next((c.facing for c in clips if c.facing is not None), None)
    return [first if c.facing is None else c.facing for c in clips]


def _windows(clips, times, view: str = "body") -> dict:
    """Cell windows in (forward, left, height) metres: fixed, or centred on the root per clip and time.
    The legs view frames what lies below LEGS_M (the feet, shins and knees)."""
    flat = [scene.side_and_top(c.points, f) for c, f in zip(clips, _facings(clips))]
    if view == "legs":
        low = [c.points[..., 1] <= LEGS_M for c in clips]
        every = np.concatenate([f[m] for f, m in zip(flat, low)])
        centre = (every.min(axis=0) + every.max(axis=0)) / 2
        half = np.ptp(every, axis=0) / 2 + MARGIN_M / 2
        return {"half": half, "height": LEGS_M, "centre": lambda k, frame: centre}
    every = np.concatenate([f.reshape(-1, 2) for f in flat])
    height = max(float(c.points[..., 1].max()) for c in clips) + MARGIN_M
    span = np.ptp(every, axis=0)
    if span.max() <= MAX_FIXED_M:
        centre = (every.min(axis=0) + every.max(axis=0)) / 2
        half = span / 2 + MARGIN_M
        return {"half": half, "height": height, "centre": lambda k, frame: centre}
    reach = max(float(np.abs(f - f[:, c.root:c.root + 1]).max()) for f, c in zip(flat, clips))
    half = np.array([reach, reach]) + MARGIN_M
    return {"half": half, "height": height, "centre": lambda k, frame: flat[k][frame, clips[k].root]}


def figure(clips: list, frames: int = DEFAULT_FRAMES, title: str | None = None, view: str = "body"):
    """The contact sheet Figure of SceneClips (no pyplot, no window); ``view`` "legs": the side
    view only, of the floor up to LEGS_M, magnified (does the foot lift, the heel peel, the knee bend?)."""
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Circle, Polygon

    if not 1 <= frames <= MAX_FRAMES:
        raise StepcliError(f"--frames must be 1 to {MAX_FRAMES}, not {frames}", 2)
    if view not in VIEWS:
        raise StepcliError(f"--view must be one of {', '.join(VIEWS)}, not {view!r}", 2)
    legs = view == "legs"
    grid_m = LEGS_GRID_M if legs else GRID_M
    Figure, FigureCanvasAgg = plot.figure_class()
    times = frame_times(clips, frames)
    window = _windows(clips, times, view)
    half, height = window["half"], window["height"]
    margin = MARGIN_M / 4 if legs else MARGIN_M
    side_ratio, top_ratio = (height + margin) / (2 * half[0]), 0.0 if legs else half[1] / half[0]
    fig = Figure(figsize=(CELL_INCHES * frames + 0.6, CELL_INCHES * len(clips) * (side_ratio + top_ratio) + 0.9),
                 dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    rows = 1 if legs else 2
    grid = fig.add_gridspec(rows * len(clips), frames, height_ratios=[side_ratio, top_ratio][:rows] * len(clips))
    colours = scene.OVERLAY_COLOURS
    for k, (clip, facing) in enumerate(zip(clips, _facings(clips))):
        colour = scene.CLIP_COLOURS[k % len(scene.CLIP_COLOURS)]
        flat = scene.side_and_top(clip.points, facing)
        com = None if clip.com is None else scene.side_and_top(clip.com, facing)
        prints = [(fp, _footprint_outline(fp, facing)) for fp in clip.footprints]
        parts = [_part_lines(p, facing) for p in clip.parts]
        for column, time in enumerate(times):
            frame = clip.frame_at(time)
            centre = window["centre"](k, frame)
            side = fig.add_subplot(grid[rows * k, column])
            top = None if legs else fig.add_subplot(grid[rows * k + 1, column])
            axes = [(side, (-margin, height))] + ([] if legs else [(top, (centre[1] - half[1], centre[1] + half[1]))])
            for ax, (lo, hi) in axes:
                ax.set_xlim(centre[0] - half[0], centre[0] + half[0])
                ax.set_ylim(lo, hi)
                ax.set_aspect("equal")
                ticks = lambda a, b: np.arange(np.ceil(a / grid_m), np.floor(b / grid_m) + 1) * grid_m
                ax.set_xticks(ticks(centre[0] - half[0], centre[0] + half[0]))
                ax.set_yticks(ticks(lo, hi))
                ax.tick_params(length=0, labelbottom=False, labelleft=False)
                ax.grid(True, linewidth=0.3, color="0.85")
                for spine in ax.spines.values():
                    spine.set_linewidth(0.4)
            side.axhline(0.0, color="0.5", linewidth=0.8)
            pose = clip.points[frame]
            segments = [[(flat[frame, a, 0], pose[a, 1]), (flat[frame, b, 0], pose[b, 1])] for a, b in clip.bones]
            side.add_collection(LineCollection(segments, colors=colour, linewidths=1.6, capstyle="round"))
            for fp, outline in prints:
                if fp.first <= frame <= fp.last:
                    side.plot([outline[:, 0].min(), outline[:, 0].max()], [0, 0], color=colour, linewidth=3.5,
                              solid_capstyle="butt")
            if com is not None:
                side.plot(com[frame, 0], 0.0, marker="^", markersize=4, color=colours["com"])
            for lines in parts:
                side.plot(lines["target"][0], 0.0, marker="x", markersize=5, color=colours["foot"])
            side.text(0.03, 0.97, f"frame {frame}", transform=side.transAxes, fontsize=6.5, va="top", color="0.3")
            if k == 0:
                side.set_title(f"{time:.2f} s", fontsize=8)
            if column == 0:
                side.set_ylabel(f"{_short(clip.name)}\n{'legs, side' if legs else 'side'}", fontsize=7)
            if top is None:
                continue
            top.add_collection(LineCollection([[flat[frame, a], flat[frame, b]] for a, b in clip.bones],
                                              colors=colour, linewidths=1.2, capstyle="round"))
            for fp, outline in prints:
                top.add_patch(Polygon(outline, closed=True, facecolor=colour, edgecolor=colour,
                                      alpha=0.75 if fp.first <= frame <= fp.last else 0.18, linewidth=0.5))
            if com is not None:
                top.plot(*com.T, color=colours["com"], linewidth=0.6, alpha=0.5)
                top.plot(*com[frame], marker="o", markersize=3.5, color=colours["com"])
            for lines in parts:
                if lines["desired_com"] is not None:
                    top.plot(*lines["desired_com"].T, color=colours["com"], linestyle="--", linewidth=0.8)
                top.plot(*lines["achieved_com"].T, color=colours["com"], linewidth=2.2, alpha=0.35)
                top.plot(*lines["target"], marker="x", markersize=5, color=colours["foot"])
                top.add_patch(Circle(lines["target"], 0.06, fill=False, edgecolor=colours["foot"], linewidth=0.8))
                top.add_patch(Circle(lines["support"], 0.06, fill=False, edgecolor=colours["support"], linewidth=0.8))
            if column == 0:
                top.set_ylabel("top", fontsize=7)
    views = (f"side view of the floor up to {LEGS_M:g} m, from the body's right" if legs else
             "side view from the body's right, top view from above")
    fig.suptitle((title or " vs ".join(c.name for c in clips)) + f"\ngrid {grid_m:g} m; {views}; forward (the "
                 "facing at frame 0) to the right", fontsize=9)
    return fig


def _short(name: str, width: int = 28) -> str:
    return name if len(name) <= width else "..." + name[-(width - 3):]


def _footprint_outline(fp, facing) -> np.ndarray:
    """(n, 2) outline of a footprint in (forward, left) coordinates."""
    if fp.heading is None:
        angle = np.linspace(0, 2 * np.pi, 17)[:-1]
        ring = np.stack([np.cos(angle), np.sin(angle)], axis=1) * fp.length / 2
        floor = fp.centre + ring
    else:
        along = np.asarray(fp.heading) * fp.length / 2
        across = np.array([along[1], -along[0]]) * (fp.width / fp.length)
        floor = fp.centre + np.array([along + across, along - across, -along - across, -along + across])
    points = np.zeros((len(floor), 3))
    points[:, [0, 2]] = floor
    return scene.side_and_top(points, facing)


def _part_lines(part, facing) -> dict:
    """A report part's paths and points in (forward, left) coordinates."""
    flat = lambda p: None if p is None else scene.side_and_top(p, facing)
    return {"desired_com": flat(part.desired_com), "achieved_com": flat(part.achieved_com),
            "target": flat(part.target), "support": flat(part.support)}


def png_bytes(clips: list, frames: int = DEFAULT_FRAMES, title: str | None = None, view: str = "body") -> bytes:
    """The contact sheet as PNG bytes (deterministic)."""
    return plot.figure_png(figure(clips, frames, title, view))


def sheet_files(paths, output, report_paths=(), *, frames=DEFAULT_FRAMES, joint_map=None, up=None, units=None,
                title=None, view="body") -> dict:
    """`stepcli sheet`: read the clips (and reports, the k-th with the k-th clip), write the PNG."""
    if str(output) != "-" and not str(output).lower().endswith(".png"):
        raise StepcliError(f"{output}: contact sheets are written as .png", 2)
    if not 1 <= frames <= MAX_FRAMES:
        raise StepcliError(f"--frames must be 1 to {MAX_FRAMES}, not {frames}", 2)
    plot.require()
    clips = scene.load_clips(paths, report_paths, joint_map=joint_map, up=up, units=units)
    data = png_bytes(clips, frames, title, view)
    atomic_write_bytes(output, data)
    return {"clips": len(clips), "frames": frames, "bytes": len(data)}
