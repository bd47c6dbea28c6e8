"""Compare two clips of the same skeleton, for regression checks in CI.

:func:`compare` looks at three things and returns a plain dict (the JSON
schema in ``docs/diff.md``):

- the hierarchy: joints present in only one clip, joint order, parents,
  offsets, End Sites and channel layouts, joint by joint, by name;
- the timing: frame count and frame time;
- the motion, on the joints both clips have and the frames both clips have:
  world joint positions from forward kinematics (file units) and local joint
  rotations (the angle of the rotation taking one quaternion to the other,
  degrees, so equivalent Euler triples in the files count as equal).

The clips match when the hierarchy and timing agree and both motion
maxima are within tolerance. Identical inputs give exactly zero.
"""

import json
import math

import numpy as np

from . import io
from .body import kinematics
from .errors import StepcliError, printable

# Defaults sit well above the noise of a BVH write-read cycle (values are
# written to 1e-6: about 1e-5 file units at the end of a 2 m chain in cm, and
# 1e-6 degrees per joint) and well below any change one could see.
DEFAULT_TOL_POS = 1e-4
DEFAULT_TOL_ROT = 1e-3
# Frame times are text in the file; "0.033333" and "0.0333333" are the same
# intent, so they are compared to one part in a million.
FRAME_TIME_RTOL = 1e-6
SCHEMA = "stepcli.diff/1"


def load(path):
    """Read a clip for diffing; any unreadable input is exit code 2, naming the file.

    ``diff`` follows ``cmp``/``diff``: 1 means "the clips differ", so a file
    that cannot be read must not look like a difference.
    """
    try:
        return io.load(path)
    except StepcliError as e:
        raise StepcliError(str(e), 2) from None


def compare_files(path_a, path_b, tol_pos=DEFAULT_TOL_POS, tol_rot=DEFAULT_TOL_ROT) -> dict:
    """:func:`compare` of two files, with the paths (as given) recorded in the result."""
    motion_a, motion_b = load(path_a), load(path_b)
    result = {"a": str(path_a), "b": str(path_b)}
    result.update(compare(motion_a, motion_b, tol_pos, tol_rot))
    return result


def compare(motion_a, motion_b, tol_pos=DEFAULT_TOL_POS, tol_rot=DEFAULT_TOL_ROT) -> dict:
    """Differences between two Motions; ``result["ok"]`` says whether they match.

    ``tol_pos`` is in file units (compared with the largest world-position
    distance and with offset distances), ``tol_rot`` in degrees (compared with
    the largest local-rotation angle). Keys come in a fixed order and values
    are plain Python types, so ``json.dumps`` of the result is deterministic.
    """
    if not (tol_pos >= 0.0 and tol_rot >= 0.0):
        raise StepcliError(f"tolerances must be non-negative (tol-pos {tol_pos}, tol-rot {tol_rot})", 2)
    for label, m in (("A", motion_a), ("B", motion_b)):
        if not (np.isfinite(m.rotations).all() and np.isfinite(m.translations).all()):
            raise StepcliError(f"clip {label} has NaN or infinite joint values", 2)
    skel_a, skel_b = motion_a.skeleton, motion_b.skeleton
    differences = hierarchy_differences(skel_a, skel_b, tol_pos)
    shared = [n for n in skel_a.names if n in skel_b.names]
    ja = np.array([skel_a.index(n) for n in shared], dtype=int)
    jb = np.array([skel_b.index(n) for n in shared], dtype=int)
    frames = min(motion_a.num_frames, motion_b.num_frames)
    same_time = math.isclose(motion_a.frame_time, motion_b.frame_time, rel_tol=FRAME_TIME_RTOL, abs_tol=0.0)

    joints, position, rotation = [], None, None
    if shared:
        _, pos_a = kinematics.motion_forward(motion_a.frames(slice(0, frames)))
        _, pos_b = kinematics.motion_forward(motion_b.frames(slice(0, frames)))
        pos = position_distance(pos_a[:, ja], pos_b[:, jb])
        rot = rotation_angle_deg(motion_a.rotations[:frames, ja], motion_b.rotations[:frames, jb])
        position = _summary(pos, shared, tol_pos)
        rotation = _summary(rot, shared, tol_rot)
        joints = _per_joint(pos, rot, shared)

    ok = (
        not differences
        and motion_a.num_frames == motion_b.num_frames
        and same_time
        and position is not None
        and position["within"]
        and rotation["within"]
    )
    return {
        "schema": SCHEMA,
        "ok": bool(ok),
        "tolerance": {"position": float(tol_pos), "rotation_deg": float(tol_rot)},
        "hierarchy": {"same": not differences, "differences": differences},
        "frames": {
            "a": motion_a.num_frames,
            "b": motion_b.num_frames,
            "same": motion_a.num_frames == motion_b.num_frames,
            "compared": frames if shared else 0,
        },
        "frame_time": {"a": float(motion_a.frame_time), "b": float(motion_b.frame_time), "same": same_time},
        "joints_compared": len(shared),
        "position": position,
        "rotation": rotation,
        "joints": joints,
    }


def position_distance(pos_a: np.ndarray, pos_b: np.ndarray) -> np.ndarray:
    """Euclidean distance (...) between world positions (..., 3), file units."""
    return np.linalg.norm(pos_a - pos_b, axis=-1)


def rotation_angle_deg(rot_a: np.ndarray, rot_b: np.ndarray) -> np.ndarray:
    """Angle (...) in degrees of the rotation taking unit quaternions ``rot_a`` to ``rot_b`` (..., 4).

    Uses ``4 atan2(|a - b|, |a + b|)`` (with ``b`` or ``-b``, whichever is
    nearer: ``q`` and ``-q`` are the same rotation) rather than the angle of
    ``inv(a) * b``: it is accurate for tiny angles and exactly 0 for equal
    inputs, where the product leaves rounding residue of about 1e-15 degrees.
    """
    minus = np.linalg.norm(rot_a - rot_b, axis=-1)
    plus = np.linalg.norm(rot_a + rot_b, axis=-1)
    return np.degrees(4.0 * np.arctan2(np.minimum(minus, plus), np.maximum(minus, plus)))


def hierarchy_differences(skel_a, skel_b, tol_pos: float) -> list:
    """Listed differences between two skeletons, in A's joint order then B's extras.

    Offsets and End Sites differ when they are more than ``tol_pos`` file
    units apart; names, order, parents and channel layouts must match exactly.
    """
    out = [{"kind": "only_in_a", "joint": n} for n in skel_a.names if n not in skel_b.names]
    out += [{"kind": "only_in_b", "joint": n} for n in skel_b.names if n not in skel_a.names]
    shared_a = [n for n in skel_a.names if n in skel_b.names]
    shared_b = [n for n in skel_b.names if n in skel_a.names]
    if shared_a != shared_b:
        # Channel data is stored in joint order, so a reordering changes the file.
        first = next(k for k, (x, y) in enumerate(zip(shared_a, shared_b)) if x != y)
        out.append({"kind": "order", "joint": shared_a[first], "a": first, "b": shared_b.index(shared_a[first])})
    for name in shared_a:
        a, b = skel_a.index(name), skel_b.index(name)
        parent_a, parent_b = _parent_name(skel_a, a), _parent_name(skel_b, b)
        if parent_a != parent_b:
            out.append({"kind": "parent", "joint": name, "a": parent_a, "b": parent_b})
        off_a, off_b = skel_a.offsets[a], skel_b.offsets[b]
        if not float(np.linalg.norm(off_a - off_b)) <= tol_pos:
            out.append({"kind": "offset", "joint": name, "a": _floats(off_a), "b": _floats(off_b),
                        "distance": float(np.linalg.norm(off_a - off_b))})
        if tuple(skel_a.channels[a]) != tuple(skel_b.channels[b]):
            out.append({"kind": "channels", "joint": name,
                        "a": list(skel_a.channels[a]), "b": list(skel_b.channels[b])})
        end_a, end_b = skel_a.end_sites[a], skel_b.end_sites[b]
        if (end_a is None) != (end_b is None) or (
            end_a is not None and not float(np.linalg.norm(np.subtract(end_a, end_b))) <= tol_pos
        ):
            out.append({"kind": "end_site", "joint": name, "a": _floats(end_a), "b": _floats(end_b)})
    return out


def _parent_name(skeleton, j: int):
    p = int(skeleton.parents[j])
    return None if p < 0 else skeleton.names[p]


def _floats(v):
    return None if v is None else [float(x) for x in np.asarray(v, float)]


def _summary(d: np.ndarray, names: list, tol: float) -> dict:
    """Max, RMS and where the max is of a (F, J) difference array.

    ``frame`` is 0-based; ties go to the earliest frame, then the first joint
    in file order. ``within`` is written so that a NaN fails.
    """
    f, j = np.unravel_index(int(np.argmax(d)), d.shape)
    peak = float(d[f, j])
    return {
        "max": peak,
        "rms": float(np.sqrt(np.mean(d**2))),
        "joint": names[j],
        "frame": int(f),
        "within": bool(peak <= tol),
    }


def _per_joint(pos: np.ndarray, rot: np.ndarray, names: list) -> list:
    """Per-joint max, RMS and frame of the max for positions and rotations, in file order."""
    pos_rms = np.sqrt(np.mean(pos**2, axis=0))
    rot_rms = np.sqrt(np.mean(rot**2, axis=0))
    pos_at = np.argmax(pos, axis=0)
    rot_at = np.argmax(rot, axis=0)
    return [
        {
            "joint": n,
            "position_max": float(pos[pos_at[k], k]),
            "position_rms": float(pos_rms[k]),
            "position_frame": int(pos_at[k]),
            "rotation_max": float(rot[rot_at[k], k]),
            "rotation_rms": float(rot_rms[k]),
            "rotation_frame": int(rot_at[k]),
        }
        for k, n in enumerate(names)
    ]


def to_json(result: dict) -> str:
    """The result as JSON text: keys in the order :func:`compare` builds them, one trailing newline."""
    return json.dumps(result, indent=2, allow_nan=False) + "\n"


def worst_joints(result: dict, count: int = 5) -> list:
    """The ``count`` joints furthest over (or nearest to) tolerance, worst first.

    A joint's score is the larger of its position max over ``tol_pos`` and its
    rotation max over ``tol_rot``; joints with no difference are left out.
    """
    tol = result["tolerance"]

    def ratio(value, limit):
        if value == 0.0:
            return 0.0
        return value / limit if limit > 0.0 else math.inf

    scored = [
        (max(ratio(j["position_max"], tol["position"]), ratio(j["rotation_max"], tol["rotation_deg"])), k, j)
        for k, j in enumerate(result["joints"])
    ]
    scored = [s for s in scored if s[0] > 0.0]
    scored.sort(key=lambda s: (-s[0], s[1]))
    return [j for _, _, j in scored[:count]]


def format_text(result: dict, top: int = 5) -> str:
    """A short readable summary: verdict, hierarchy and timing, maxima, the worst joints."""
    tol = result["tolerance"]
    lines = []
    if "a" in result:
        lines += [f"A: {result['a']}", f"B: {result['b']}"]
    diffs = result["hierarchy"]["differences"]
    if diffs:
        lines.append(f"hierarchy: {len(diffs)} difference(s)")
        lines += [f"  {_describe(d)}" for d in diffs[:20]]
        if len(diffs) > 20:
            lines.append(f"  ... and {len(diffs) - 20} more (see --json)")
    else:
        lines.append("hierarchy: same")
    fr, ft = result["frames"], result["frame_time"]
    lines.append(f"frames: {fr['a']} vs {fr['b']}" + ("" if fr["same"] else f" (compared the first {fr['compared']})"))
    lines.append(f"frame time: {ft['a']:.9g} s vs {ft['b']:.9g} s" + ("" if ft["same"] else " (differs)"))
    if result["position"] is None:
        lines.append("positions, rotations: no joint in common, nothing compared")
    else:
        lines.append(_stat_line("positions (file units)", result["position"], tol["position"]))
        lines.append(_stat_line("rotations (degrees)", result["rotation"], tol["rotation_deg"]))
        worst = worst_joints(result, top)
        if not worst:
            lines.append("  every compared joint is identical")
        else:
            width = max(len("joint"), *(len(j["joint"]) for j in worst))
            lines.append(f"  {'joint':<{width}}  {'pos max':>11} {'pos rms':>11}  {'rot max':>11} {'rot rms':>11}")
            lines += [
                f"  {j['joint']:<{width}}  {j['position_max']:11.4g} {j['position_rms']:11.4g}"
                f"  {j['rotation_max']:11.4g} {j['rotation_rms']:11.4g}"
                for j in worst
            ]
    lines.append("result: " + ("same within tolerance" if result["ok"] else "DIFFERENT"))
    # Joint names and paths come from the files: their control characters (terminal escapes) as escapes.
    return "\n".join(printable(line) for line in lines) + "\n"


def _stat_line(label: str, s: dict, tol: float) -> str:
    verdict = "ok" if s["within"] else "OVER"
    return (f"{label}: max {s['max']:.4g} at {s['joint']} frame {s['frame']}, "
            f"rms {s['rms']:.4g}  [tol {tol:g}: {verdict}]")


def _describe(d: dict) -> str:
    kind, joint = d["kind"], d["joint"]
    if kind in ("only_in_a", "only_in_b"):
        return f"joint '{joint}' only in {kind[-1].upper()}"
    if kind == "order":
        return f"joint order differs from '{joint}' (position {d['a']} in A, {d['b']} in B)"
    if kind == "offset":
        return f"'{joint}' offset {_vec(d['a'])} vs {_vec(d['b'])} ({d['distance']:.4g} apart)"
    if kind == "channels":
        return f"'{joint}' channels {' '.join(d['a']) or '(none)'} vs {' '.join(d['b']) or '(none)'}"
    if kind == "end_site":
        return f"'{joint}' End Site {_vec(d['a'])} vs {_vec(d['b'])}"
    return f"'{joint}' parent {d['a'] or '(root)'} vs {d['b'] or '(root)'}"


def _vec(v) -> str:
    return "(none)" if v is None else "(" + ", ".join(f"{x:g}" for x in v) + ")"
