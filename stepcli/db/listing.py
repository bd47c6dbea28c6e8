"""What a step database holds, as text: counts per source and direction, distributions, one line
per example (``stepcli db list``, ``db show``, ``db stats``).

Directions are sectors of the step in the support foot's facing frame (forward, left); lengths in
leg lengths, times in seconds, leans in degrees.
"""

import math
from collections import Counter

import numpy as np

from ..errors import printable
from ..step import database

SECTORS = ("forward", "back", "left", "right", "diagonal")
SECTOR_HALF_DEG = 22.5  # forward/back/left/right are +-22.5 degrees around their axis


def direction(step_vector) -> str:
    """Sector of a (forward, left) step displacement: forward, back, left, right or diagonal."""
    f, l = float(step_vector[0]), float(step_vector[1])
    angle = math.degrees(math.atan2(l, f))
    for name, centre in (("forward", 0.0), ("left", 90.0), ("right", -90.0), ("back", 180.0)):
        if abs((angle - centre + 180.0) % 360.0 - 180.0) <= SECTOR_HALF_DEG:
            return name
    return "diagonal"


def source_of(example) -> str:
    """The capture folder of an example's source (lafan1, bandai, ...)."""
    parts = example.source.split("/")
    return parts[-2] if len(parts) > 1 else "."


def statistics(db) -> dict:
    """Counts and distributions over a loaded database (plain numbers, JSON-ready)."""
    originals = [e for e in db.examples if not e.mirrored]
    per_source = Counter(source_of(e) for e in originals)
    per_direction = {side: Counter(direction(e.step_vector) for e in db.examples if e.side == side)
                     for side in ("left", "right")}
    distances = np.array([e.distance for e in db.examples])
    widths = np.array([e.foot_width for e in originals])
    summary = lambda v: None if not len(v) else {  # noqa: E731
        "min": float(v.min()), "q1": float(np.percentile(v, 25)), "median": float(np.median(v)),
        "q3": float(np.percentile(v, 75)), "max": float(v.max())}
    return {
        "examples": len(db.examples),
        "originals": len(originals),
        "mirrored": len(db.examples) - len(originals),
        "per_source": dict(sorted(per_source.items())),
        "per_direction": {side: {s: c[s] for s in SECTORS} for side, c in per_direction.items()},
        "step_length_legs": summary(distances),
        "foot_width": summary(widths),
        "lean_deg": summary(np.array([e.lean_deg for e in originals])),
        "swing_s": summary(np.array([e.timings[2] - e.timings[1] for e in originals])),
        "duration_s": summary(np.array([e.duration for e in originals])),
    }


def format_statistics(db, stats: dict) -> str:
    """The statistics as readable text."""
    lines = [f"{db.path}: {stats['examples']} examples ({stats['originals']} captured, {stats['mirrored']} mirrored)"]
    lines.append("per source (captured): " + (", ".join(f"{k} {v}" for k, v in stats["per_source"].items()) or "none"))
    lines.append(f"{'direction':<10}" + "".join(f"{s:>10}" for s in SECTORS))
    for side, counts in stats["per_direction"].items():
        lines.append(f"{side + ' foot':<10}" + "".join(f"{counts[s]:>10}" for s in SECTORS))
    for key, label, unit in (("step_length_legs", "step length", "leg lengths"),
                             ("foot_width", "foot-speed w (paper 0.08)", ""),
                             ("lean_deg", "lean at lift-off", "deg"),
                             ("swing_s", "swing t2 - t1", "s"),
                             ("duration_s", "example t3 - t0", "s")):
        v = stats[key]
        if v is None:
            continue
        lines.append(f"{label}: median {v['median']:.3g} (IQR {v['q1']:.3g}-{v['q3']:.3g}, "
                     f"range {v['min']:.3g}-{v['max']:.3g}) {unit}".rstrip())
    return "\n".join(map(printable, lines)) + "\n"  # names and paths from the index: escapes shown as such


def format_list(db) -> str:
    """One line per example: name, foot, target and step in leg lengths, timings."""
    width = max([len("name")] + [len(e.name) for e in db.examples])
    head = (f"{'name':<{width}} {'foot':<5} {'target f,l':>13} {'step':>5} {'dir':<8} {'swing':>5} "
            f"{'dur':>5} {'w':>5} {'lean':>5}")
    lines = [head, "-" * len(head)]
    for e in db.examples:
        f, l = e.relative_target
        lines.append(f"{e.name:<{width}} {e.side:<5} {f:>6.2f},{l:>6.2f} {e.distance:>5.2f} "
                     f"{direction(e.step_vector):<8} {e.timings[2] - e.timings[1]:>5.2f} {e.duration:>5.2f} "
                     f"{e.foot_width:>5.3f} {e.lean_deg:>5.1f}")
    lines.append(f"{len(db.examples)} examples in {db.path} (lengths in leg lengths, times in seconds, lean in degrees)")
    return "\n".join(map(printable, lines)) + "\n"  # names and paths from the index: escapes shown as such


def format_example(e) -> str:
    """Every index field of one example, with units."""
    pair = lambda v, unit: f"forward {v[0]:.4g}, left {v[1]:.4g} {unit}"  # noqa: E731
    rows = [
        ("name", e.name), ("clip", e.file + (" (mirrored on reading)" if e.mirrored else "")),
        ("source", f"{e.source} frames {e.source_frames[0]}-{e.source_frames[1]}"),
        ("skeleton", f"signature {e.signature}, {len(e.names)} joints"),
        ("stepping foot", f"{e.side} (support {e.support})" + (", mirrored" if e.mirrored else "")),
        ("target", pair(e.relative_target, "leg lengths") + f"; {pair(e.target, 'file units')}"),
        ("start", pair(e.relative_start, "leg lengths") + f"; {pair(e.start, 'file units')}"),
        ("step", f"{e.distance:.4g} leg lengths, {direction(e.step_vector)}"),
        ("timings", "t0..t3 = " + ", ".join(f"{t:.4g}" for t in e.timings) + f" s (duration {e.duration:.4g} s)"),
        ("COM displacement", pair(e.relative_com_displacement, "leg lengths") + f"; {pair(e.com_displacement, 'file units')}"),
        ("lean at lift-off", f"{e.lean_deg:.4g} deg"),
        ("foot-speed w", f"{e.foot_width:.4g} (paper {database.PAPER_FOOT_WIDTH})"),
        ("leg length", f"{e.leg_length:.6g} file units, {e.metres_per_unit:.6g} m per unit"),
        ("frame time", f"{e.frame_time:.6g} s"),
    ]
    return "".join(printable(f"{k:<17} {v}") + "\n" for k, v in rows)
