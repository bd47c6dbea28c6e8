"""What `stepcli inspect` reports about a clip: skeleton, body mapping, contacts, steps.

:func:`inspect_motion` returns a plain dict (JSON-ready, keys in a fixed
order); :func:`format_text` renders it for people.
"""

import json
import math

import numpy as np

from . import io
from .body import contacts as contacts_mod
from .body import skeleton

TIMELINE_WIDTH = 100
# Timeline characters by contact state: neither, left only, right only, both.
STATE_CHARS = "-LRB"


def inspect_motion(motion, body) -> dict:
    """Summary of ``motion`` with its parts found in ``body``, as a dict.

    Lengths are in file units (``*_m`` keys in metres), times in seconds,
    frames counted from 0.
    """
    sk = motion.skeleton

    def name(j):
        return None if j is None else sk.names[j]

    contacts = contacts_mod.foot_contacts(motion, body)
    steps = contacts_mod.find_steps(motion, body, contacts)
    per_char, text = timeline(contacts)
    ft = motion.frame_time
    return {
        "skeleton": {
            "joints": sk.num_joints,
            "channels": sum(len(c) for c in sk.channels),
            "end_sites": sum(e is not None for e in sk.end_sites),
            "signature": sk.signature(),
        },
        "frames": motion.num_frames,
        "fps": round(motion.fps, 6),
        "duration_s": round(motion.duration, 6),
        "units": {"unit": body.unit, "metres_per_unit": round(body.metres_per_unit, 9)},
        "up_axis": "xyz"[body.up_axis],
        "leg_length": round(body.leg_length, 6),
        "leg_length_m": round(body.leg_length * body.metres_per_unit, 6),
        "body": {
            "pelvis": name(body.pelvis),
            "legs": {
                side: {"hip": name(leg.hip), "knee": name(leg.knee), "ankle": name(leg.ankle), "toe": name(leg.toe)}
                for side, leg in body.legs.items()
            },
            "arms": {
                side: {
                    "shoulder": name(arm.shoulder), "elbow": name(arm.elbow),
                    "wrist": name(arm.wrist) if arm.wrist is not None else f"{name(arm.elbow)} End Site",
                }
                for side, arm in body.arms.items()
            },
            "spine": [name(j) for j in body.spine],
            "head": name(body.head),
        },
        "contacts": {
            "contact_fraction": {side: round(float(np.mean(c)), 6) for side, c in contacts.items()},
            "double_stance_fraction": round(float(np.mean(contacts_mod.double_stance(contacts))), 6),
            "timeline_frames_per_char": per_char,
            "timeline": text,
        },
        "steps": [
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
                "distance_m": round(s.distance * body.metres_per_unit, 6),
            }
            for s in steps
        ],
    }


def inspect_file(path, joint_map=None, up=None, units=None) -> dict:
    """Load the clip at ``path``, map its body (``joint_map`` a JSON file path,
    ``up`` and ``units`` as in :func:`stepcli.body.skeleton.find_body`) and inspect it."""
    motion = io.load(path)
    mapping = skeleton.load_joint_map(joint_map) if joint_map else None
    body = skeleton.find_body(motion, mapping, up=up, units=units)
    return inspect_motion(motion, body)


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


def format_text(result: dict) -> str:
    """The report for people, a few lines, newline-terminated."""
    sk, b, c, u = result["skeleton"], result["body"], result["contacts"], result["units"]
    lines = [
        f"skeleton   {sk['joints']} joints, {sk['channels']} channels, {sk['end_sites']} end sites (signature {sk['signature']})",
        f"timing     {result['frames']} frames at {result['fps']:.3f} fps, {result['duration_s']:.3f} s",
        f"units      {u['unit']} ({u['metres_per_unit']:g} m per unit), up axis {result['up_axis']}, "
        f"leg length {result['leg_length']:.4g} ({result['leg_length_m']:.3f} m)",
        f"pelvis     {b['pelvis']}",
    ]
    for side, leg in b["legs"].items():
        lines.append(f"{side + ' leg':<10} {leg['hip']} > {leg['knee']} > {leg['ankle']} > {leg['toe'] or '(no toe)'}")
    for side, arm in b["arms"].items():
        lines.append(f"{side + ' arm':<10} {arm['shoulder']} > {arm['elbow']} > {arm['wrist']}")
    lines.append(f"spine      {' > '.join(b['spine'])}; head {b['head'] or '(none)'}")
    frac = c["contact_fraction"]
    lines.append(
        f"contacts   left {frac['left']:.0%}, right {frac['right']:.0%}, both {c['double_stance_fraction']:.0%} of frames"
    )
    lines.append(f"timeline   1 char = {c['timeline_frames_per_char']} frames (L left, R right, B both, - none)")
    lines.append(f"  {c['timeline']}")
    steps = result["steps"]
    lines.append(f"steps      {len(steps)} ({sum(s['from_rest'] for s in steps)} from rest)")
    for s in steps:
        lines.append(
            f"  {s['side']:<5} lift-off {s['lift_off']:>6} ({s['lift_off_s']:8.3f} s)  landing {s['landing']:>6} "
            f"({s['landing_s']:8.3f} s)  {s['distance_m']:.3f} m{'  from rest' if s['from_rest'] else ''}"
        )
    return "\n".join(lines) + "\n"
