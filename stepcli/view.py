"""`stepcli view`: clips as one self-contained HTML page that plays them in 3-D.

The page needs no network and no server: it opens from a file in Chromium,
Firefox and Safari. three.js (pinned in tools/viewer/, copied into
stepcli/viewer/three/ with its MIT licence by ``make viewer-lib``) goes into
the page's import map as base64 ``data:`` URLs, since module files cannot be
loaded from ``file://``; the viewer's own script (stepcli/viewer/viewer.js,
no build step) is inlined as a module. The motion goes in as JSON with
base64 little-endian float32 arrays, in the view frame of :mod:`stepcli.scene`
(metres, Y up, floor at 0).

The same inputs give the same bytes, so a page can be compared or committed.
"""

import base64
import html
import json
import re
from importlib import resources

import numpy as np

from . import __version__, limits, scene
from .errors import StepcliError
from .io.atomic import atomic_write_text

LAYOUTS = ("overlay", "side")
STYLE = {"background": "#1d2126", "gridMinor": "#30363d", "gridMajor": "#4a525b"}
CORE, MODULE, CONTROLS = "three.core.min.js", "three.module.min.js", "OrbitControls.js"
# three.module.min.js imports "./three.core.min.js"; a relative import cannot be resolved from a
# data: URL, so the page maps this bare name to the core instead (the one edit made to three.js).
CORE_SPECIFIER = "three/core"


def _asset(*parts) -> str:
    return resources.files("stepcli").joinpath("viewer", *parts).read_text(encoding="utf-8")


def _data_url(source: str) -> str:
    return "data:text/javascript;base64," + base64.b64encode(source.encode("utf-8")).decode("ascii")


def import_map() -> dict:
    """The page's import map: ``three``, its core and OrbitControls as data: URLs."""
    module = _asset("three", MODULE)
    relative = f'"./{CORE}"'
    if relative not in module:
        raise StepcliError(f"stepcli/viewer/three/{MODULE} does not import {relative}: refresh it with make viewer-lib")
    return {"imports": {
        "three": _data_url(module.replace(relative, f'"{CORE_SPECIFIER}"')),
        CORE_SPECIFIER: _data_url(_asset("three", CORE)),
        "three/addons/controls/OrbitControls.js": _data_url(_asset("three", CONTROLS)),
    }}


def packed(array) -> dict | None:
    """A float array as {"shape", "b64"}: little-endian float32 bytes in base64 (None stays None)."""
    if array is None:
        return None
    values = np.ascontiguousarray(array, dtype="<f4")
    return {"shape": list(values.shape), "b64": base64.b64encode(values.tobytes()).decode("ascii")}


def _rounded(values) -> list:
    return [round(float(v), 6) + 0.0 for v in values]


def clip_data(clip: scene.SceneClip, colour: str, side_offset, overlays: dict) -> dict:
    """The JSON the page gets for one clip (``overlays``: its overlays' colours, scene.OVERLAY_PALETTES)."""
    return {
        "name": clip.name, "colour": colour, "overlays": overlays, "firstFrame": clip.first_frame,
        "frameStep": clip.frame_step, "frameTime": clip.frame_time, "frames": clip.num_frames,
        "units": clip.frame.describe(), "note": clip.note,
        "points": packed(clip.points),
        "bones": [list(b) for b in clip.bones], "root": clip.root, "head": clip.head,
        "facing": None if clip.facing is None else _rounded(clip.facing),
        "sideOffset": _rounded(side_offset),
        "footprints": [{"side": f.side, "first": f.first, "last": f.last, "centre": _rounded(f.centre),
                        "heading": None if f.heading is None else _rounded(f.heading),
                        "length": round(f.length, 6), "width": round(f.width, 6)} for f in clip.footprints],
        "com": packed(clip.com),
        "report": [{"first": p.first, "label": p.label, "steppingFoot": p.stepping_foot,
                    "target": _rounded(p.target), "startFoot": _rounded(p.start_foot), "support": _rounded(p.support),
                    "desiredFoot": packed(p.desired_foot), "achievedFoot": packed(p.achieved_foot),
                    "desiredCom": packed(p.desired_com), "achievedCom": packed(p.achieved_com)}
                   for p in clip.parts],
    }


def max_values() -> float:
    """The numbers one page may hold: the page bound (limits.PAGE_MB) in base64 float32 (4 bytes, 4/3)."""
    return limits.PAGE_MB.value() * 1e6 * 3 / 16


def page(clips: list, *, title: str | None = None, layout: str | None = None, autoplay: bool = True) -> str:
    """The HTML page of SceneClips (one shared timeline; ``layout`` overlay or side, default by distance);
    a clip beyond its share of the page bound shows every k-th frame (:func:`stepcli.scene.within`)."""
    if not clips:
        raise StepcliError("give at least one clip", 2)
    clips = [scene.within(c, max_values() / len(clips)) for c in clips]
    layout = layout or scene.default_layout(clips)
    if layout not in LAYOUTS:
        raise StepcliError(f"--layout must be one of {', '.join(LAYOUTS)}, not '{layout}'", 2)
    title = title or " vs ".join(c.name for c in clips)
    offsets = scene.layout_offsets(clips)
    data = {
        "version": 1, "title": title, "layout": layout, "autoplay": bool(autoplay), "style": STYLE,
        "clips": [clip_data(c, scene.CLIP_COLOURS[k % len(scene.CLIP_COLOURS)], offsets[k],
                            scene.OVERLAY_PALETTES[k % len(scene.OVERLAY_PALETTES)]) for k, c in enumerate(clips)],
    }
    viewer = _asset("viewer.js")
    if "</script" in viewer.lower():
        raise StepcliError("stepcli/viewer/viewer.js must not contain a closing script tag")
    fields = {
        "version": html.escape(__version__), "title": html.escape(title),
        "importmap": _script_json(import_map()), "data": _script_json(data), "viewer": viewer,
        "three_version": html.escape(_asset("three", "VERSION").strip()),
        "three_licence": html.escape(_asset("three", "LICENSE")),
    }
    # One pass, so text from a field (a clip's name) is never read as another placeholder.
    return re.sub(r"\{\{(\w+)\}\}", lambda m: fields[m.group(1)], _asset("page.html"))


def _script_json(value) -> str:
    """JSON safe inside a <script> element: no '<' at all (written as its JSON escape)."""
    return json.dumps(value, separators=(",", ":"), allow_nan=False).replace("<", "\\u003c")


def write_page(path, clips: list, **options) -> int:
    """Write the page atomically; returns its size in bytes."""
    text = page(clips, **options)
    atomic_write_text(path, text)
    return len(text.encode("utf-8"))


def view_files(paths, output, report_paths=(), *, joint_map=None, up=None, units=None, layout=None,
               title=None, autoplay=True, frames=None) -> dict:
    """`stepcli view`: read the clips (and their reports, the k-th with the k-th clip), write the page.
    frames: (start, stop) of every clip to show, Python slice style; None: the whole clips, or
    for a ``--concat`` report's the transition with a margin (:func:`stepcli.scene.frame_window`).

    Returns {"clips", "frames", "bytes", "decimated"} for the command's summary line ("decimated": a
    line for each clip shown every k-th frame to keep the page within its bound).
    """
    if str(output) != "-" and not str(output).lower().endswith((".html", ".htm")):
        raise StepcliError(f"{output}: the page is written as .html", 2)
    clips = scene.load_clips(paths, report_paths, joint_map=joint_map, up=up, units=units, frames=frames,
                             max_values=max_values())
    size = write_page(output, clips, title=title, layout=layout, autoplay=autoplay)
    return {"clips": len(clips), "frames": max(c.num_frames for c in clips), "bytes": size,
            "decimated": [f"{c.name}: {c.note}" for c in clips if c.frame_step > 1]}


def comparison_page(motion, rep: dict, body, name: str, blend=None, blend_report=None) -> str:
    """The page `transition --view` and `steps --view` write: the result with its report's
    overlays and, when given, the naive blend between the same frames (``blend``, a Motion
    in the same world, with its own report if it has one) overlaid in other colours; of a
    ``--concat`` clip, its transition with a margin (:func:`stepcli.scene.frame_window`)."""
    frames = scene.frame_window(rep, motion.frame_time, motion.num_frames)
    clips = [scene.scene_clip(motion, name, body=body, report=rep, frames=frames)]
    if blend is not None:
        clips.append(scene.scene_clip(blend, "naive blend (not written; for comparison)", body=body,
                                      report=blend_report, floor=clips[0].frame.floor, frames=frames))
    return page(clips, layout="overlay")
