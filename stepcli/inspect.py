"""What `stepcli inspect` reports about a clip: skeleton, the body parts found
(or what could not be found), where the feet are, contacts, steps.

Any readable BVH or FBX gets a report, humanoid or not: the parts the search
(:func:`stepcli.body.skeleton.survey`) could not find are listed as problems,
and the sections that need them (contacts, steps) are null. :func:`inspect_motion`
returns a plain dict (JSON-ready, keys in a fixed order); :func:`format_text`
renders it for people.
"""

import json
import math

import numpy as np

from . import io
from .body import contacts as contacts_mod
from .body import kinematics, skeleton
from .body.skeleton import Body
from .errors import StepcliError, UsageError, one_line
from .step import database

TIMELINE_WIDTH = 100
# Timeline characters by contact state: neither, left only, right only, both.
STATE_CHARS = "-LRB"
MAX_INDENT = 24  # hierarchy levels indented in the text; deeper ones show their depth instead


def inspect_motion(motion, found, frames=None) -> dict:
    """Summary of ``motion`` with its parts as ``found`` (a
    :class:`~stepcli.body.skeleton.Survey`, or a Body), as a dict; ``frames``: the
    frames whose feet it gives (:func:`feet`; None: the first and the last).

    Lengths are in file units (``*_m`` keys in metres, null when the unit is
    not known), times in seconds, frames counted from 0.
    """
    if isinstance(found, Body):
        found = _as_survey(found)
    sk = motion.skeleton

    def name(j):
        return None if j is None else sk.names[j]

    scale = found.metres_per_unit
    metres = (lambda v: None if scale is None or v is None else round(v * scale, 6))  # noqa: E731
    body = _working_body(found)
    ft = motion.frame_time
    out = {
        "skeleton": {
            "joints": sk.num_joints,
            "channels": sum(len(c) for c in sk.channels),
            "end_sites": sum(e is not None for e in sk.end_sites),
            "roots": int(np.sum(sk.parents < 0)),
            "signature": sk.signature(),
        },
        "frames": motion.num_frames,
        "fps": round(motion.fps, 6),
        "duration_s": round(motion.duration, 6),
        "units": {"unit": found.unit, "metres_per_unit": None if scale is None else round(scale, 9)},
        "up_axis": None if found.up_axis is None else "xyz"[found.up_axis],
        "floor_axes": None if found.up_axis is None else ",".join(a for a in "xyz" if a != "xyz"[found.up_axis]),
        "leg_length": None if found.leg_length is None else round(found.leg_length, 6),
        "leg_length_m": metres(found.leg_length),
        "problems": list(found.problems),
        "doubt": found.doubt,
        "notes": list(found.notes),
        "body": {
            "pelvis": name(found.pelvis),
            "legs": {
                side: {"hip": name(leg.hip), "knee": name(leg.knee), "ankle": name(leg.ankle), "toe": name(leg.toe),
                       "twist": [name(j) for j in (*leg.thigh, *leg.shin)]}
                for side, leg in found.legs.items()
            },
            "sides_from": found.sides_from,
            "arms": {
                side: {
                    "shoulder": name(arm.shoulder), "elbow": name(arm.elbow),
                    "wrist": name(arm.wrist) if arm.wrist is not None else f"{name(arm.elbow)} End Site",
                }
                for side, arm in found.arms.items()
            },
            "spine": [name(j) for j in found.spine],
            "head": name(found.head),
            "control": [name(j) for j in found.control],
        },
        "feet": feet(motion, found, frames),
        "contacts": None,
        "steps": None,
        "hierarchy": hierarchy(sk, found),
    }
    if body is not None:
        contacts = contacts_mod.foot_contacts(motion, body, heel_strikes=True)
        steps = contacts_mod.find_steps(motion, body, contacts)
        per_char, text = timeline(contacts)
        out["contacts"] = {
            "contact_fraction": {side: round(float(np.mean(c)), 6) for side, c in contacts.items()},
            "double_stance_fraction": round(float(np.mean(contacts_mod.double_stance(contacts))), 6),
            "timeline_frames_per_char": per_char,
            "timeline": text,
        }
        out["steps"] = [
            {
                "side": s.side,
                "lift_off": s.lift_off,
                "landing": s.landing,
                "lift_off_s": round(s.lift_off * ft, 6),
                "landing_s": round(s.landing * ft, 6),
                "from_rest": s.from_rest,
                "stance_before": list(s.stance_before),
                "stance_after": list(s.stance_after),
                "distance": round(s.distance, 6),
                "distance_m": metres(s.distance),
            }
            for s in steps
        ]
    return out


def _as_survey(body: Body):
    return skeleton.Survey(body.pelvis, body.legs, body.up_axis, body.leg_length, body.unit, body.metres_per_unit,
                           body.arms, body.spine, body.head, (), None, ())


def _working_body(found) -> Body | None:
    """A Body for contacts (which measure in leg lengths) once the legs are found, even if the unit is not."""
    if found.pelvis is None or len(found.legs) < 2 or found.up_axis is None or not found.leg_length:
        return None
    return Body(found.pelvis, found.legs, found.up_axis, found.metres_per_unit or float("nan"),
                found.unit or "not known", found.leg_length, found.arms, found.spine, found.head)


MAX_FEET_FRAMES = 1000  # frames `inspect --frame` gives the feet of at most


def feet(motion, found, frames=None) -> list:
    """World positions (file units) of both ankles and toes at the ``frames`` (indices
    from 0; None: the first and the last frame): [{"frame", "left_ankle", "left_toe",
    "right_ankle", "right_toe", "left_from_right", "right_from_left"}, ...]; a toe
    is the toe joint, else the ankle's End Site, else null. ``left_from_right`` is
    the left ankle in the right foot's frame, (forward, left) metres, as ``--step``
    takes it (null without the unit or a foot direction)."""
    if not found.legs:
        return []
    body = _working_body(found)
    out = []
    for frame in sorted({0, motion.num_frames - 1}) if frames is None else frames:
        rot, pos = kinematics.forward(motion.skeleton.parents, motion.rotations[frame], motion.translations[frame])
        row = {"frame": frame}
        for side in skeleton.SIDES:
            leg = found.legs.get(side)
            if leg is None:
                continue
            row[f"{side}_ankle"] = [round(float(v), 6) for v in pos[leg.ankle]]
            toe = skeleton.toe_point(motion.skeleton, leg, rot, pos)
            row[f"{side}_toe"] = None if toe is None else [round(float(v), 6) for v in toe]
        for side, other in (("left", "right"), ("right", "left")):
            usable = body is not None and found.metres_per_unit and row.get(f"{other}_toe") is not None
            row[f"{side}_from_{other}"] = None if not usable else [round(float(v) * found.metres_per_unit, 6) for v in (
                database.in_frame(database.support_frame(body, rot, pos, other, motion.skeleton),
                                  pos[body.legs[side].ankle]))]
        out.append(row)
    return out


def hierarchy(sk, found) -> list:
    """[{"name", "parent", "depth", "part"}] in file order; ``part`` names what the
    joint was found to be ("left ankle", "pelvis", "control" ...) or is null."""
    parts = {}
    if found.pelvis is not None:
        parts[found.pelvis] = "pelvis"
    for j in found.spine[1:]:
        parts[j] = "spine"
    if found.head is not None:
        parts[found.head] = "head"
    for side, leg in found.legs.items():
        for part in ("hip", "knee", "ankle", "toe"):
            j = getattr(leg, part)
            if j is not None:
                parts[j] = f"{side} {part}"
        for j in (*leg.thigh, *leg.shin):
            parts[j] = f"{side} leg twist"
    for side, arm in found.arms.items():
        for part in ("shoulder", "elbow", "wrist"):
            j = getattr(arm, part)
            if j is not None:
                parts[j] = f"{side} {part}"
    for j in found.control:
        parts[j] = "control (set aside)"
    depth = np.zeros(sk.num_joints, dtype=int)
    for j, p in enumerate(sk.parents):
        depth[j] = 0 if p < 0 else depth[p] + 1
    return [{"name": n, "parent": None if p < 0 else sk.names[p], "depth": int(d), "part": parts.get(j)}
            for j, (n, p, d) in enumerate(zip(sk.names, sk.parents, depth))]


def inspect_file(path, joint_map=None, up=None, units=None, frames=None) -> dict:
    """Load the clip at ``path``, search its body parts (``joint_map`` a JSON file
    path, ``up`` and ``units`` as in :func:`stepcli.body.skeleton.find_body`) and inspect it;
    ``frames``: the ``--frame`` text whose feet to give (:func:`parse_frames`), or None."""
    motion = io.load(path)
    chosen = None if frames is None else parse_frames(frames, motion.num_frames, path)
    return inspect_motion(motion, survey_file(motion, path, joint_map, up, units), chosen)


def parse_frames(text: str, count: int, where) -> list:
    """The frames ``--frame`` names in a clip of ``count`` frames: ``N``, a list ``N,M,...``
    or a range ``I:J`` (Python slice, J excluded; negative counts from the end), sorted and
    each once; UsageError naming ``where`` for anything else, a frame outside the clip or more
    than MAX_FEET_FRAMES."""
    text = str(text).strip()
    try:
        if ":" in text:
            start, stop = (int(v) if v.strip() else None for v in text.split(":"))
            if not all(v is None or -count <= v <= count for v in (start, stop)):
                raise IndexError
            frames = list(range(*slice(start, stop).indices(count)))
        else:
            frames = [int(v) for v in text.split(",")]
            if not all(-count <= f < count for f in frames):
                raise IndexError
            frames = [f % count for f in frames]
    except ValueError:
        raise UsageError(f"{where}: --frame must be a frame, a list N,M,... or a range I:J, not '{one_line(text)}'") \
            from None
    except IndexError:
        raise UsageError(f"{where}: --frame {one_line(text)} is outside the clip's {count} frames "
                         f"(0..{count - 1}, or negative from the end)") from None
    frames = sorted(set(frames))
    if not frames:
        raise UsageError(f"{where}: --frame {one_line(text)} names no frame of {count}")
    if len(frames) > MAX_FEET_FRAMES:
        raise UsageError(f"{where}: --frame {one_line(text)} names {len(frames)} frames; at most {MAX_FEET_FRAMES}")
    return frames


def survey_file(motion, path, joint_map=None, up=None, units=None):
    """The survey of a loaded clip; errors (a joint map naming joints it lacks) name ``path``."""
    mapping = skeleton.load_joint_map(joint_map) if joint_map else None
    try:
        return skeleton.survey(motion, mapping, up=up, units=units)
    except StepcliError as e:
        raise e.naming(joint_map if "joint map" in str(e) else None).naming(path) from None


def joint_map_template(path, joint_map=None, up=None, units=None) -> str:
    """A joint-map JSON (docs/joint-map.md) with every part found in the clip at
    ``path``, null where none was found."""
    motion = io.load(path)
    found = survey_file(motion, path, joint_map, up, units)
    return json.dumps(skeleton.joint_map_of(motion.skeleton, found), indent=2) + "\n"


def timeline(contacts: dict, width: int = TIMELINE_WIDTH) -> tuple:
    """(frames per character, text): each character is the most frequent
    contact state of its frames, one of ``STATE_CHARS``; ties go to the state
    with fewer feet down, so that short lifts stay visible."""
    state = contacts["left"].astype(int) + 2 * contacts["right"].astype(int)
    per_char = max(1, math.ceil(len(state) / width))
    chars = []
    for start in range(0, len(state), per_char):
        counts = np.bincount(state[start:start + per_char], minlength=4)
        chars.append(STATE_CHARS[int(np.argmax(counts))])
    return per_char, "".join(chars)


def to_json(result: dict) -> str:
    """The report as indented JSON, keys in the order built, newline-terminated."""
    return json.dumps(result, indent=2) + "\n"


def _shown(name) -> str:
    """A joint name safe to print: control characters escaped."""
    return "".join(c if c.isprintable() else f"\\x{ord(c):02x}" for c in str(name))


def format_text(result: dict) -> str:
    """The report for people, newline-terminated."""
    sk, b, u = result["skeleton"], result["body"], result["units"]
    scale = u["metres_per_unit"]
    lines = [
        f"skeleton   {sk['joints']} joints, {sk['channels']} channels, {sk['end_sites']} end sites, "
        f"{sk['roots']} root{'s' if sk['roots'] != 1 else ''} (signature {sk['signature']})",
        f"timing     {result['frames']} frames at {result['fps']:.3f} fps, {result['duration_s']:.3f} s",
    ]
    if u["unit"] is None:
        lines.append("units      not known (give --units)")
    else:
        how = {"unknown": ", inferred from a typical 0.85 m leg: give --units if wrong",
               "custom": ", as given or as the file declares"}
        lines.append(f"units      {u['unit']} ({scale:g} m per unit{how.get(u['unit'], '')}), "
                     f"leg length {result['leg_length']:.4g} units ({result['leg_length_m']:.3f} m)")
    if result["up_axis"] is not None:
        lines.append(f"up axis    {result['up_axis']} (floor axes {result['floor_axes'].upper()}: "
                     f"give --foot as {result['floor_axes'].upper()})")
    lines.append(f"pelvis     {_shown(b['pelvis']) if b['pelvis'] else 'not found'}")
    for side in ("left", "right"):
        leg = b["legs"].get(side)
        if leg is None:
            lines.append(f"{side + ' leg':<10} not found")
            continue
        twist = f" (twist bones: {', '.join(map(_shown, leg['twist']))})" if leg["twist"] else ""
        lines.append(f"{side + ' leg':<10} {_shown(leg['hip'])} > {_shown(leg['knee'])} > {_shown(leg['ankle'])} > "
                     f"{_shown(leg['toe']) if leg['toe'] else '(no toe)'}{twist}")
    if b["sides_from"]:
        lines.append(f"sides      from {b['sides_from']}")
    for side, arm in b["arms"].items():
        lines.append(f"{side + ' arm':<10} {_shown(arm['shoulder'])} > {_shown(arm['elbow'])} > {_shown(arm['wrist'])}")
    if not b["arms"]:
        lines.append("arms       not found (their mass counts with the chest)")
    head = _shown(b["head"]) if b["head"] else "(none)"
    lines.append(f"spine      {' > '.join(map(_shown, b['spine'])) or 'not found'}; head {head}")
    if b["control"]:
        shown = ", ".join(map(_shown, b["control"][:6])) + (" ..." if len(b["control"]) > 6 else "")
        lines.append(f"control    {len(b['control'])} control-rig joints set aside: {shown}")
    for problem in result["problems"]:
        lines.append(f"not found  {problem}")
    if result["doubt"]:
        lines.append(f"unsure     {result['doubt']}")
    for note in result["notes"]:
        lines.append(f"note       {note}")
    lines += _feet_lines(result)
    c = result["contacts"]
    if c is None:
        lines.append("contacts   (need the legs)")
    else:
        frac = c["contact_fraction"]
        lines.append(f"contacts   left {frac['left']:.0%}, right {frac['right']:.0%}, both "
                     f"{c['double_stance_fraction']:.0%} of frames")
        lines.append(f"timeline   1 char = {c['timeline_frames_per_char']} frames (L left, R right, B both, - none)")
        lines.append(f"  {c['timeline']}")
        steps = result["steps"]
        lines.append(f"steps      {len(steps)} ({sum(s['from_rest'] for s in steps)} from rest)")
        for s in steps:
            length = f"{s['distance_m']:.3f} m" if s["distance_m"] is not None else f"{s['distance']:.4g} units"
            lines.append(
                f"  {s['side']:<5} lift-off {s['lift_off']:>6} ({s['lift_off_s']:8.3f} s)  landing {s['landing']:>6} "
                f"({s['landing_s']:8.3f} s)  {length}{'  from rest' if s['from_rest'] else ''}"
            )
    lines.append("hierarchy")
    for row in result["hierarchy"]:
        d = row["depth"]
        indent = "  " * min(d, MAX_INDENT) + (f"[depth {d}] " if d > MAX_INDENT else "")
        lines.append(f"  {indent}{_shown(row['name'])}" + (f"  [{row['part']}]" if row["part"] else ""))
    return "\n".join(lines) + "\n"


def _feet_lines(result) -> list:
    """Ankles and toes at the frames reported (the first and last, or --frame's): floor point (the
    --foot form), height, metres."""
    if not result["feet"]:
        return []
    up = "xyz".index(result["up_axis"])
    floor = [a for a in range(3) if a != up]
    scale = result["units"]["metres_per_unit"]
    lines = [f"feet       floor {result['floor_axes'].upper()} and height, file units"
             + (" (metres)" if scale and scale != 1.0 else "")]
    for row in result["feet"]:
        for key in ("left_ankle", "left_toe", "right_ankle", "right_toe"):
            p = row.get(key)
            if p is None:
                continue
            point = ",".join(f"{p[a]:.4g}" for a in floor)
            text = f"  frame {row['frame']:<6} {key.replace('_', ' '):<12} {point:>20}  height {p[up]:.4g}"
            if scale and scale != 1.0:
                text += f"  ({','.join(f'{p[a] * scale:.3f}' for a in floor)} m, height {p[up] * scale:.3f} m)"
            lines.append(text)
        for side, other in (("left", "right"), ("right", "left")):
            where = row.get(f"{side}_from_{other}")
            if where is not None:
                lines.append(f"  frame {row['frame']:<6} {side} ankle from the {other} foot: "
                             f"{where[0]:.3f},{where[1]:.3f} m (FORWARD,LEFT, as --step)")
    return lines
