"""What a picture of a clip shows: the shared model of the viewer page
(:mod:`stepcli.view`) and the contact sheet (:mod:`stepcli.sheet`).

A :class:`SceneClip` is a motion seen in the *view frame*: metres, Y up,
right-handed (three.js's convention), the clip's floor at height 0. Every
point keeps its place in the file's world otherwise (a Z-up file is turned
about X, an X-up file about Z), so clips in one world (a transition and its
naive blend, both in A's world) overlay exactly. Floor points of the view
frame are (x, z) pairs.

The up axis and the unit come from the project's :class:`~stepcli.body.skeleton.Body`
(legs, feet, up axis, metres per unit). A skeleton whose legs are not found
still displays, as bones only: its up axis is the one along which it is
tallest, its unit the one that makes it a plausible human height.

Overlays: foot contacts (:mod:`stepcli.body.contacts`) as footprints, the
projected centre of mass (:mod:`stepcli.body.com`) of every frame, and, from
a transition or steps report (docs/report.md), each step's target, start and
support ankles, and the desired and achieved stepping-foot and COM paths.
"""

import math
import os
from dataclasses import dataclass, replace

import numpy as np

from . import io, limits
from . import report as report_file
from .body import com as com_mod
from .body import contacts, kinematics
from .body.skeleton import UNITS, find_body, load_joint_map
from .errors import StepcliError

# Clip colours (one per clip, in order) and overlay colours, shared by the page and the sheet.
CLIP_COLOURS = ("#f28e2b", "#76b7b2", "#b07aa1", "#edc948", "#9c755f", "#ff9da7", "#bab0ac")
OVERLAY_COLOURS = {"foot": "#e15759", "com": "#4e79a7", "support": "#59a14f"}
# The page overlays clips in one world, so each clip's overlays get their own colours (in order):
# the sheet's first, then lighter and other hues (Tableau 20).
OVERLAY_PALETTES = (OVERLAY_COLOURS,
                    {"foot": "#ff9da7", "com": "#a0cbe8", "support": "#8cd17d"},
                    {"foot": "#b07aa1", "com": "#9c755f", "support": "#edc948"},
                    {"foot": "#d4a6c8", "com": "#d7b5a6", "support": "#f1ce63"})
VIEW_MARGIN_S = 1.0  # a --concat clip's picture shows its transition and this long either side
TYPICAL_HEIGHT_M = 1.7  # a bones-only skeleton whose unit fits no standing height is scaled to this
HEIGHT_RANGE_M = (1.0, 2.3)  # standing heights a named unit must give to be taken
FOOTPRINT_WIDTH_M = 0.09
HEEL_M, TOE_TIP_M = 0.06, 0.05  # a footprint reaches this far behind the ankle and beyond the toe point
ROUND_FOOTPRINT_M = 0.14  # diameter of a footprint where the foot has no toe point
RIGID_TOLERANCE = 0.01  # a segment whose length changes more than this fraction is no bone
MIN_BONE_M = 0.002  # shorter segments (coincident joints) are not drawn
MAX_CLIPS = 12


@dataclass(frozen=True)
class ViewFrame:
    """How a file's world maps to the view frame: up axis, scale and floor height.

    up_axis: 0, 1 or 2 (the file's axis that points up); metres_per_unit;
    floor: the floor's height along up, file units; unit: the unit's name.
    """

    up_axis: int
    metres_per_unit: float
    floor: float
    unit: str

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) rotation taking the file's axes to the view frame's (Y up)."""
        return {0: np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]),
                1: np.eye(3),
                2: np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])}[self.up_axis]

    def point(self, points) -> np.ndarray:
        """World points (..., 3), file units, to view-frame points (..., 3), metres."""
        shifted = np.array(points, dtype=float)
        shifted[..., self.up_axis] -= self.floor
        return shifted @ self.rotation.T * self.metres_per_unit

    def floor_point(self, xy) -> np.ndarray:
        """Floor points (..., 2) in the file's floor axes (increasing order) to view points (..., 3) at height 0."""
        xy = np.asarray(xy, dtype=float)
        world = np.empty(xy.shape[:-1] + (3,))
        world[..., [a for a in range(3) if a != self.up_axis]] = xy
        world[..., self.up_axis] = self.floor
        return self.point(world)

    def describe(self) -> str:
        """E.g. ``cm (0.01 m per unit), Z up``."""
        return f"{self.unit} ({self.metres_per_unit:.6g} m per unit), {'XYZ'[self.up_axis]} up"


@dataclass(frozen=True)
class Footprint:
    """One foot contact: frames ``first`` .. ``last`` (inclusive) of ``side``, on the
    floor at view-frame floor point ``centre`` (x, z), metres, pointing along the
    unit floor vector ``heading`` (None: a round print, the foot has no toe point)."""

    side: str
    first: int
    last: int
    centre: np.ndarray
    heading: np.ndarray | None
    length: float
    width: float


@dataclass(frozen=True)
class ReportPart:
    """One transition of a report, placed in its clip's frames (view frame, metres).

    first: the clip frame of the transition's frame 0 (before frame 0 when the picture
    shows only part of the clip from inside the transition); label: ``""`` or ``step k``;
    target, start_foot, support: ankle points (3,); desired_foot / achieved_foot
    (n, 3); desired_com / achieved_com (n, 3) on the floor. desired_* are None
    for the naive blend (it plans nothing).
    """

    first: int
    label: str
    stepping_foot: str
    target: np.ndarray
    start_foot: np.ndarray
    support: np.ndarray
    desired_foot: np.ndarray | None
    achieved_foot: np.ndarray
    desired_com: np.ndarray | None
    achieved_com: np.ndarray

    @property
    def frames(self) -> int:
        return len(self.achieved_foot)


@dataclass(frozen=True)
class SceneClip:
    """A clip ready to draw (view frame, metres).

    points: (F, P, 3), the joints then their End Sites; parents: (P,) point
    index of each point's parent, -1 for a root; bones: (parent, child) pairs
    drawn (rigid segments only); root: the pelvis (or first root) point;
    head: the head joint's point or None. com: (F, 3) projected COM on the
    floor, or None without a body; footprints: foot contacts; parts: the
    report's transitions (empty without a report); facing: (2,) floor unit
    vector the body faces at frame 0, or None; note: what could not be shown
    and why (empty when all could). first_frame: the file's frame this clip's frame 0 is
    (a picture of part of the file, :func:`frame_window`).
    """

    name: str
    frame_time: float
    frame: ViewFrame
    points: np.ndarray
    parents: np.ndarray
    bones: tuple
    root: int
    head: int | None
    com: np.ndarray | None
    footprints: tuple
    parts: tuple
    facing: np.ndarray | None
    note: str
    first_frame: int = 0
    frame_step: int = 1  # a clip shown every k-th frame (:func:`within`) has k here

    @property
    def num_frames(self) -> int:
        return len(self.points)

    def frame_at(self, time: float) -> int:
        """The frame shown at ``time`` seconds on a shared timeline (held at the ends)."""
        return int(min(max(math.floor(time / self.frame_time + 1e-3), 0), self.num_frames - 1))


def load_clips(paths, report_paths=(), *, joint_map=None, up=None, units=None, frames=None, max_values=None) -> list:
    """SceneClips of the clip files ``paths``, the k-th report (if any) going with the k-th clip;
    ``frames``: (start, stop) of every clip, Python slice style, or None for :func:`frame_window`'s;
    with ``max_values``, each clip keeps every k-th frame, as it is made, where its share of them
    (:func:`within`) would be exceeded."""
    paths, report_paths = list(paths), list(report_paths or ())
    if not paths:
        raise StepcliError("give at least one clip", 2)
    if len(paths) > MAX_CLIPS:
        raise StepcliError(f"at most {MAX_CLIPS} clips in one picture, not {len(paths)}", 2)
    if len(report_paths) > len(paths):
        raise StepcliError(f"{len(report_paths)} reports for {len(paths)} clips: the k-th --report goes "
                           "with the k-th clip", 2)
    mapping = load_joint_map(joint_map) if isinstance(joint_map, str) else joint_map
    names = clip_names(paths)
    out, floors = [], {}
    for k, path in enumerate(paths):
        rep = report_file.read(report_paths[k]) if k < len(report_paths) else None
        motion = io.load(path)
        if k == 0 and frames is None:
            frames = frame_window(rep, motion.frame_time, motion.num_frames)
        options = {"report": rep, "report_name": report_paths[k] if rep else None, "joint_map": mapping,
                   "up": up, "units": units, "source": path, "frames": frames}
        try:
            clip = scene_clip(motion, names[k], **options)
        except StepcliError as e:
            raise e.naming(joint_map if isinstance(joint_map, str) and "joint map" in str(e) else None) from None
        # Clips of one up axis and unit are taken to share a world, and so a floor: the first one's.
        key = (clip.frame.up_axis, clip.frame.metres_per_unit)
        if key in floors and floors[key] != clip.frame.floor:
            clip = scene_clip(motion, names[k], floor=floors[key], **options)
        floors.setdefault(key, clip.frame.floor)
        out.append(clip if max_values is None else within(clip, max_values / len(paths)))
    return out


def frame_window(report, frame_time: float, frames: int):
    """(start, stop) of a ``--concat`` report's clip to show: its transition and VIEW_MARGIN_S
    either side (a joined clip may run for minutes, where the step would be lost); None for
    the whole clip (no report, or not ``--concat``)."""
    concat = (report or {}).get("concat")
    if not isinstance(concat, dict):
        return None
    first = _integer(concat.get("transition_first_frame", 0), "report", "concat")
    count = _integer(concat.get("transition_frames", 1), "report", "concat")
    margin = int(round(VIEW_MARGIN_S / frame_time))
    return max(first - margin, 0), min(first + count + margin, frames)


def cut_range(frames, count: int, where) -> tuple:
    """(start, stop) of ``frames`` ((start, stop), Python slice style, negative counting from
    the end) in a clip of ``count`` frames; StepcliError naming ``where`` when it holds none."""
    start, stop, _ = slice(*frames).indices(count)
    if stop <= start:
        raise StepcliError(f"{where}: --frames {frames[0] if frames[0] is not None else ''}:"
                           f"{frames[1] if frames[1] is not None else ''} holds none of its {count} frames", 2)
    return start, stop


def values_of(clip: SceneClip) -> int:
    """How many numbers of ``clip`` go into a page per frame shown: points, COM and report paths."""
    arrays = [clip.points, clip.com] + [a for p in clip.parts
                                        for a in (p.desired_foot, p.achieved_foot, p.desired_com, p.achieved_com)]
    return sum(a.size for a in arrays if a is not None)


def within(clip: SceneClip, values: float) -> SceneClip:
    """``clip`` with every k-th frame (k the least that brings its numbers, :func:`values_of`, to
    ``values`` or fewer), its frame time k times as long, footprints and report paths on the
    frames kept, and a note saying so; ``clip`` itself when it fits."""
    stride = max(1, math.ceil(values_of(clip) / max(values, 1.0)))
    if stride == 1:
        return clip

    def kept(part: ReportPart) -> ReportPart:  # the report's frames that fall on kept clip frames
        skip = min((-part.first) % stride, part.frames - 1)
        every = {k: None if getattr(part, k) is None else getattr(part, k)[skip::stride]
                 for k in ("desired_foot", "achieved_foot", "desired_com", "achieved_com")}
        return replace(part, first=(part.first + skip) // stride, **every)

    nth = f"{stride}{'th' if stride % 100 in (11, 12, 13) else {1: 'st', 2: 'nd', 3: 'rd'}.get(stride % 10, 'th')}"
    note = (f"every {nth} frame shown ({clip.frame_time * stride:.4g} s apart): the clip's "
            f"{clip.num_frames:,} frames would take the page past its bound (STEPCLI_MAX_PAGE_MB)")
    return replace(clip, frame_step=clip.frame_step * stride, frame_time=clip.frame_time * stride,
                   points=clip.points[::stride],
                   com=None if clip.com is None else clip.com[::stride],
                   footprints=tuple(replace(f, first=f.first // stride, last=max(f.last, f.first) // stride)
                                    for f in clip.footprints),
                   parts=tuple(kept(p) for p in clip.parts), note="; ".join(n for n in (clip.note, note) if n))


def clip_names(paths) -> list:
    """Short names for clip files: the file name, or the path as given where two share a name."""
    base = [os.path.basename(str(p)) for p in paths]
    return [b if base.count(b) == 1 else str(p) for b, p in zip(base, paths)]


def scene_clip(motion, name: str, *, body=None, report=None, report_name=None, joint_map=None, up=None,
               units=None, source=None, floor=None, frames=None) -> SceneClip:
    """The SceneClip of a Motion.

    body: its Body if known; otherwise found here (explicit ``up``/``units``
    first, then the report's, then detection). A skeleton without legs found
    is shown as bones only, saying so in ``note`` (unless ``joint_map`` was
    given: then that failure is the user's to fix, and raised).
    report: a report dict whose positions are in this clip's world and frames
    (``report_name`` names it in errors). floor: the floor height (file units
    along up) to use instead of the one estimated from this clip's feet. frames: (start, stop),
    Python slice style, to show only those frames (the report's are placed among them).
    """
    where = report_name or "report"
    hint_up, hint_units, unit_name = up, units, None
    if report is not None:
        rep_up, rep_scale, rep_name = _report_units(report, where)
        hint_up = hint_up or rep_up
        if hint_units is None:
            hint_units, unit_name = rep_scale, rep_name
    note = ""
    if body is None:
        try:
            body = find_body(motion, joint_map=joint_map, up=hint_up, units=hint_units)
        except StepcliError as e:
            if joint_map:
                raise StepcliError(f"{source or name}: {e}", getattr(e, "exit_code", 1)) from None
            note = f"bones only: {e}".replace(" (give them with --joint-map FILE.json)", "")
    whole = motion
    start = 0
    if frames is not None:
        start, stop = cut_range(frames, motion.num_frames, source or name)
        motion = motion.frames(slice(start, stop))
    world_rot, world_pos = kinematics.motion_forward(motion)
    sites = kinematics.end_site_positions(motion, world_rot, world_pos)
    site_joints = sorted(sites)
    points = np.concatenate([world_pos] + [sites[j][:, None] for j in site_joints], axis=1)
    parents = np.concatenate([motion.skeleton.parents, site_joints]).astype(int)
    if body is not None:
        feet = contacts.foot_points(motion, body)
        # The floor of the whole file: a picture of part of it stands on the same floor.
        estimate = (float(contacts.floor_heights(contacts.foot_points(whole, body) if frames else feet, body).min())
                    if floor is None else floor)
        frame = ViewFrame(body.up_axis, body.metres_per_unit, estimate, unit_name or body.unit)
    else:
        frame = _guess_frame(points, hint_up, hint_units, unit_name)
        frame = frame if floor is None else replace(frame, floor=float(floor))
    view_points = frame.point(points)
    clip = SceneClip(
        name=name, frame_time=float(motion.frame_time), frame=frame, points=view_points, parents=parents,
        bones=rigid_bones(view_points, parents), root=body.pelvis if body is not None else _first_root(parents),
        head=None if body is None else body.head,
        com=None if body is None else _floor_com(motion, body, frame, world_pos, world_rot),
        footprints=() if body is None else footprints(motion, body, frame, feet),
        parts=(), facing=None if body is None else _facing(view_points[0], body), note=note, first_frame=start,
    )
    if report is None:
        return clip
    parts = report_parts(report, frame, whole.num_frames, where)
    return replace(clip, parts=tuple(replace(p, first=p.first - start) for p in parts))


def rigid_bones(points: np.ndarray, parents: np.ndarray) -> tuple:
    """(parent, child) pairs of the segments to draw: those of constant length.

    A segment whose length changes over the clip is a translation channel (a
    carrier joint such as Bandai's ``joint_Root`` on the floor below ``Hips``),
    not a bone; coincident joints draw nothing.
    """
    out = []
    for child, parent in enumerate(parents):
        if parent < 0:
            continue
        length = np.linalg.norm(points[:, child] - points[:, parent], axis=-1)
        mean = float(length.mean())
        if mean >= MIN_BONE_M and float(length.max() - length.min()) <= RIGID_TOLERANCE * mean:
            out.append((int(parent), int(child)))
    return tuple(out)


def _first_root(parents) -> int:
    return int(np.flatnonzero(parents < 0)[0])


def _guess_frame(points: np.ndarray, up, units, unit_name=None) -> ViewFrame:
    """The view frame of a skeleton without a Body: tallest axis up, unit from a human height."""
    extent = np.ptp(points[0], axis=0)
    axis = "xyz".index(up.lower()) if up else int(np.argmax(extent))
    height = float(extent[axis]) or 1.0
    if units is not None:
        name, scale = (units, UNITS[units]) if units in UNITS else (unit_name or "custom", _positive(units))
    else:
        fits = [(n, s) for n, s in UNITS.items() if HEIGHT_RANGE_M[0] <= height * s <= HEIGHT_RANGE_M[1]]
        name, scale = fits[0] if fits else ("unknown", TYPICAL_HEIGHT_M / height)
    lowest = points[..., axis].min(axis=1)
    return ViewFrame(axis, scale, float(np.percentile(lowest, contacts.FLOOR_PERCENTILE)), name)


def _positive(units) -> float:
    try:
        scale = float(units)
    except (TypeError, ValueError):
        scale = float("nan")
    if not (math.isfinite(scale) and scale > 0):
        raise StepcliError(f"--units must be one of {', '.join(UNITS)} or metres per unit, not '{units}'", 2)
    problem = limits.check_units(scale)
    if problem:
        raise StepcliError(f"--units {problem}", 2)
    return scale


def _floor_com(motion, body, frame, world_pos, world_rot) -> np.ndarray:
    """(F, 3) the COM of every frame projected on the floor, view frame."""
    model = com_mod.segment_model(motion.skeleton, body)
    com = com_mod.from_world(model, world_pos, world_rot)
    return frame.floor_point(body.ground(com))


def _facing(pose: np.ndarray, body) -> np.ndarray:
    """(2,) floor unit vector the body faces (view frame x, z): up x (right hip - left hip) is forward."""
    across = pose[body.legs["left"].hip] - pose[body.legs["right"].hip]
    forward = np.cross(across, [0.0, 1.0, 0.0])[[0, 2]]
    norm = np.linalg.norm(forward)
    return forward / norm if norm > 1e-9 else None


def footprints(motion, body, frame: ViewFrame, feet: dict | None = None) -> tuple:
    """Footprints of every foot contact, in time order, view frame.

    Each is drawn where the foot rested (the median ankle and toe floor
    points over the contact), from a heel behind the ankle to past the toe.
    """
    feet = contacts.foot_points(motion, body) if feet is None else feet
    on = contacts.foot_contacts(motion, body, feet, heel_strikes=True)
    out = []
    for side in contacts.SIDES:
        has_toe = body.legs[side].toe is not None or motion.skeleton.end_sites[body.legs[side].ankle] is not None
        for first, end in contacts.runs(on[side]):
            ankle, toe = (frame.point(np.median(feet[side][first:end, k], axis=0))[[0, 2]] for k in (0, 1))
            along = toe - ankle
            length = float(np.linalg.norm(along))
            if has_toe and length > 1e-6:
                heading = along / length
                heel, tip = ankle - HEEL_M * heading, toe + TOE_TIP_M * heading
                out.append(Footprint(side, first, end - 1, (heel + tip) / 2, heading,
                                     float(np.linalg.norm(tip - heel)), FOOTPRINT_WIDTH_M))
            else:
                out.append(Footprint(side, first, end - 1, ankle, None, ROUND_FOOTPRINT_M, ROUND_FOOTPRINT_M))
    return tuple(sorted(out, key=lambda f: (f.first, f.side)))


def _report_units(report: dict, where) -> tuple:
    """(up axis letter, metres per unit, unit name) a report was made with."""
    units = report.get("units")
    try:
        up, scale, name = units["up_axis"], float(units["metres_per_unit"]), str(units.get("name", "custom"))
    except (TypeError, KeyError, ValueError, AttributeError, OverflowError):
        raise StepcliError(f"{where}: the report's units are missing or malformed") from None
    if up not in ("x", "y", "z") or not (math.isfinite(scale) and scale > 0):
        raise StepcliError(f"{where}: the report's units are missing or malformed")
    problem = limits.check_units(scale)
    if problem:
        raise StepcliError(f"{where}: the report's metres_per_unit {problem}")
    return up, scale, name


def report_parts(report: dict, frame: ViewFrame, clip_frames: int, where="report") -> tuple:
    """The report's transitions in the clip's frames: one for a transition, one per step for steps.

    With ``--concat`` the transition starts at ``concat.transition_first_frame``;
    step k of a steps report at its seam frame. A report whose frames do not
    fit the clip is an error (it belongs to another clip).
    """
    first = _integer(_object(report, "concat", where).get("transition_first_frame", 0), where, "concat")
    if report.get("kind") == "steps":
        sections, seams = report.get("steps"), _object(report, "plan", where).get("seam_frames")
        if not isinstance(sections, list) or not isinstance(seams, list) or len(seams) != len(sections) + 1:
            raise StepcliError(f"{where}: a steps report needs 'steps' and plan.seam_frames (one more than steps)")
        starts = [first + _integer(s, where, "plan.seam_frames") for s in seams[:-1]]
        labels = [f"step {k + 1}" for k in range(len(sections))]
    else:
        sections, starts, labels = [report], [first], [""]
    parts = tuple(_part(s, frame, start, label, where) for s, start, label in zip(sections, starts, labels))
    for part in parts:
        if part.first + part.frames > clip_frames:
            raise StepcliError(f"{where}: its {part.frames} frames from frame {part.first} do not fit a clip of "
                               f"{clip_frames} frames (each --report goes with its own clip, in order)")
    return parts


def _object(report: dict, key, where) -> dict:
    """The report's ``key`` (an object: {} when absent); StepcliError when it is something else."""
    value = report.get(key, {})
    if not isinstance(value, dict):
        raise StepcliError(f"{where}: {key} must be an object, not {type(value).__name__}")
    return value


def _integer(value, where, key) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise StepcliError(f"{where}: {key} must hold frame numbers (integers from 0)")
    return value


def _part(section, frame: ViewFrame, start: int, label: str, where) -> ReportPart:
    if not isinstance(section, dict) or not isinstance(section.get("per_frame"), dict) \
            or not isinstance(section.get("chosen"), dict):
        raise StepcliError(f"{where}: a transition report needs 'chosen' and 'per_frame'")
    per_frame, chosen = section["per_frame"], section["chosen"]
    n = len(_array(per_frame, "time", None, where))
    if n == 0:
        raise StepcliError(f"{where}: per_frame has no frames")
    vectors = lambda key, width: _array(per_frame, key, (n, width), where)
    point = lambda key: frame.point(_array(chosen, key, (3,), where, "chosen"))
    optional = lambda key, width, to_view: None if per_frame.get(key) is None else to_view(vectors(key, width))
    side = chosen.get("stepping_foot")
    if side not in contacts.SIDES:
        raise StepcliError(f"{where}: chosen.stepping_foot must be left or right")
    return ReportPart(
        first=start, label=label, stepping_foot=side,
        target=point("target"), start_foot=point("start_foot"), support=point("support_position"),
        desired_foot=optional("desired_foot", 3, frame.point), achieved_foot=frame.point(vectors("achieved_foot", 3)),
        desired_com=optional("desired_com", 2, frame.floor_point),
        achieved_com=frame.floor_point(vectors("achieved_com", 2)),
    )


def _array(table: dict, key, shape, where, prefix="per_frame") -> np.ndarray:
    """A report entry as a finite float array of ``shape`` (None: any 1-D length)."""
    try:
        value = np.asarray(table[key], dtype=float)
    except KeyError:
        raise StepcliError(f"{where}: {prefix}.{key} is missing") from None
    except (TypeError, ValueError, OverflowError):  # OverflowError: an integer beyond any float
        raise StepcliError(f"{where}: {prefix}.{key} is not numbers") from None
    if (value.ndim != 1 if shape is None else value.shape != shape) or not np.all(np.isfinite(value)):
        wanted = "a list of numbers" if shape is None else f"{'x'.join(map(str, shape))} finite numbers"
        raise StepcliError(f"{where}: {prefix}.{key} is not {wanted}")
    if np.any(np.abs(value) > limits.MAX_VALUE):  # as a clip's positions: no capture has them
        raise StepcliError(f"{where}: {prefix}.{key} holds a number beyond +-{limits.MAX_VALUE:g}")
    return value


def layout_offsets(clips: list) -> np.ndarray:
    """(C, 2) floor offsets (view x, z) that set the clips side by side.

    Clip 0 stays; clip k's frame-0 root moves to k spacings from clip 0's,
    across the first clip's facing (across x when it has none), the spacing
    being the widest clip's extent across plus a gap.
    """
    facing = next((c.facing for c in clips if c.facing is not None), np.array([0.0, 1.0]))
    across = np.array([facing[1], -facing[0]])
    widths = [np.ptp(c.points[..., [0, 2]].reshape(-1, 2) @ across) for c in clips]
    spacing = max(max(widths) + 0.6, 1.0)
    origin = clips[0].points[0, clips[0].root, [0, 2]]
    return np.array([origin + k * spacing * across - c.points[0, c.root, [0, 2]] for k, c in enumerate(clips)])


def default_layout(clips: list) -> str:
    """``overlay`` when the clips look like one world (one unit and up axis, each starting
    within 2 m of the first), else ``side``."""
    first = clips[0]
    start = first.points[0, first.root, [0, 2]]
    same = all((c.frame.up_axis, c.frame.metres_per_unit) == (first.frame.up_axis, first.frame.metres_per_unit)
               and np.linalg.norm(c.points[0, c.root, [0, 2]] - start) <= 2.0 for c in clips)
    return "overlay" if same else "side"


def side_and_top(points: np.ndarray, facing: np.ndarray | None) -> np.ndarray:
    """View points (..., 3) as (forward, left) floor coordinates (..., 2) of ``facing``
    (view x without one): the horizontal axes of a side view and of a top view."""
    forward = np.array([1.0, 0.0]) if facing is None else np.asarray(facing, float)
    left = np.array([forward[1], -forward[0]])  # up x forward, in view (x, z)
    floor = points[..., [0, 2]]
    return np.stack([floor @ forward, floor @ left], axis=-1)
