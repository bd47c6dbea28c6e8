"""Finding the body parts stepping needs (pelvis, legs, feet, and the spine,
arms and head the centre-of-mass model weighs) on any skeleton.

Joint names differ between capture sources (``LeftFoot``, ``LeftAnkle``,
``Foot_L``, ``foot.L``, ``mixamorig:LeftFoot``), so names are split into
lower-case word tokens and matched on side and part; the leg chain is then
read off the hierarchy (ankle -> its parent the knee -> its parent the hip).
A JSON joint map overrides any of it. The up axis and the file's unit are
inferred from the pose and the leg length, and may be overridden too.
"""

import json
import os
import re
from dataclasses import dataclass, field

import numpy as np

from ..errors import StepcliError
from . import kinematics, quat

SIDES = ("left", "right")
ANKLE_WORDS = {"foot", "ankle"}
TOE_WORDS = {"toe", "toes", "ball", "toebase"}
WRIST_WORDS = {"hand", "wrist"}
ELBOW_WORDS = {"forearm", "elbow", "lowerarm"}
HEAD_WORDS = {"head", "face", "skull"}
# Typical adult hip-to-ankle length, metres: used only to name the file's unit.
TYPICAL_LEG_M = 0.85
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}


@dataclass(frozen=True)
class Leg:
    """Joint indices of one leg; ``toe`` is None on skeletons without toes."""

    hip: int
    knee: int
    ankle: int
    toe: int | None


@dataclass(frozen=True)
class Arm:
    """Joint indices of one arm: the shoulder, elbow and wrist joint centres.

    ``wrist`` is None on skeletons without hands, where the wrist is the
    elbow joint's End Site (ReActIdle ``forearm.L``).
    """

    shoulder: int
    elbow: int
    wrist: int | None


@dataclass(frozen=True)
class Body:
    """Where the stepping-relevant parts are, and how the file measures space.

    pelvis:  index of the joint both legs hang from (the one the optimiser moves).
    legs:    {"left": Leg, "right": Leg}.
    up_axis: 0, 1 or 2, the world axis pointing up (Y for most BVH).
    metres_per_unit: file units to metres.
    unit:    "m", "cm", "mm", "in", or "unknown" when the leg length fits none
             and ``metres_per_unit`` was inferred from a typical leg length.
    leg_length: hip-to-ankle bone length (thigh + shin), file units, mean of both legs.
    arms:    {"left": Arm, "right": Arm}, or {} when the skeleton has no arms.
    spine:   joint indices from the pelvis up to the chest joint the arms (or,
             without arms, the head) branch from, pelvis first.
    head:    index of the head joint, or None.
    """

    pelvis: int
    legs: dict
    up_axis: int
    metres_per_unit: float
    unit: str
    leg_length: float
    arms: dict = field(default_factory=dict)
    spine: tuple = ()
    head: int | None = None

    @property
    def ground_axes(self) -> tuple:
        """The two world axes spanning the floor, in increasing order (x, z for Y-up)."""
        return tuple(a for a in range(3) if a != self.up_axis)

    @property
    def up(self) -> np.ndarray:
        """Unit up vector in world coordinates."""
        return np.eye(3)[self.up_axis]

    def ground(self, points: np.ndarray) -> np.ndarray:
        """Project (..., 3) world points onto the floor's two axes, (..., 2)."""
        return points[..., list(self.ground_axes)]

    def from_ground(self, xy: np.ndarray, height) -> np.ndarray:
        """World points (..., 3) from floor coordinates (..., 2) and a height along up."""
        out = np.empty(xy.shape[:-1] + (3,))
        out[..., list(self.ground_axes)] = xy
        out[..., self.up_axis] = height
        return out


def tokens(name: str) -> list:
    """Lower-case word tokens of a joint name: ``LHipJoint`` -> [l, hip, joint]."""
    name = name.split(":")[-1]
    words = re.findall(r"[A-Z]+(?=[A-Z][a-z]|[^A-Za-z]|$)|[A-Z]?[a-z]+|[A-Z]", name)
    return [w.lower() for w in words]


def side_of(name: str) -> str | None:
    """"left", "right" or None, from the tokens of a joint name."""
    t = set(tokens(name))
    left = bool(t & {"left", "l"})
    right = bool(t & {"right", "r"})
    if left == right:
        return None
    return "left" if left else "right"


def find_body(motion, joint_map: dict | None = None, up: str | None = None, units=None) -> Body:
    """Map a motion's skeleton to a :class:`Body`.

    joint_map: optional {"pelvis": name, "left_ankle": name, "right_ankle": name,
               "left_knee"/"left_hip"/"left_toe" ...: name, "left_wrist"/
               "left_elbow"/"left_shoulder" ...: name, "head": name}
               overriding the search.
    up:        "x", "y" or "z" to force the up axis; default: inferred from frame 0.
    units:     "m", "cm", "mm", "in" or metres-per-unit as a number; default:
               inferred from the leg length.
    Raises StepcliError naming the parts it could not find.
    """
    skeleton = motion.skeleton
    joint_map = dict(joint_map or {})
    _check_map_names(skeleton, joint_map)
    legs, missing = {}, []
    for side in SIDES:
        try:
            legs[side] = _find_leg(skeleton, side, joint_map)
        except LookupError as e:
            missing.append(str(e))
    if missing:
        raise StepcliError(
            "cannot find " + "; ".join(missing) + " (give them with --joint-map FILE.json)"
        )
    pelvis = _index(skeleton, joint_map["pelvis"]) if "pelvis" in joint_map else _common_ancestor(
        skeleton, legs["left"].hip, legs["right"].hip
    )
    rest = motion.translations[0]
    leg_length = float(np.mean([
        np.linalg.norm(rest[leg.knee]) + np.linalg.norm(rest[leg.ankle]) for leg in legs.values()
    ]))
    if leg_length <= 0:
        raise StepcliError("the legs have zero length")
    up_axis = _up_axis(motion, pelvis, legs, up)
    unit, scale = _units(leg_length, units)
    arms = {side: _find_arm(skeleton, side, joint_map) for side in SIDES}
    arms = arms if all(arms.values()) else {}
    head = _find_head(skeleton, joint_map)
    spine = _spine(skeleton, pelvis, arms, head)
    return Body(pelvis, legs, up_axis, scale, unit, leg_length, arms, spine, head)


def load_joint_map(path) -> dict:
    """Read a joint-map JSON file: an object of part name to joint name."""
    if os.path.exists(path) and not os.path.isfile(path):  # a FIFO would block, /dev/zero never end
        raise StepcliError(f"{path}: cannot read joint map: not a regular file")
    try:
        with open(path) as f:
            data = json.load(f)
    except (OSError, ValueError) as e:
        raise StepcliError(f"{path}: cannot read joint map: {e}") from None
    except RecursionError:
        raise StepcliError(f"{path}: cannot read joint map: JSON nested too deeply") from None
    if not isinstance(data, dict) or not all(isinstance(v, str) for v in data.values()):
        raise StepcliError(f"{path}: a joint map is a JSON object of part -> joint name")
    return data


def _check_map_names(skeleton, joint_map):
    unknown = sorted(v for v in joint_map.values() if v not in skeleton.names)
    if unknown:
        raise StepcliError("joint map names joints the skeleton lacks: " + ", ".join(unknown))


def _index(skeleton, name):
    return skeleton.index(name)


def _find_leg(skeleton, side, joint_map) -> Leg:
    key = f"{side}_ankle"
    if key in joint_map:
        ankle = _index(skeleton, joint_map[key])
    else:
        found = [
            j for j, n in enumerate(skeleton.names)
            if side_of(n) == side and set(tokens(n)) & ANKLE_WORDS and not set(tokens(n)) & TOE_WORDS
        ]
        found = [j for j in found if _depth(skeleton, j) >= 2]
        if not found:
            raise LookupError(f"the {side} ankle (a joint named like {side.title()}Foot or foot.{side[0].upper()})")
        ankle = min(found, key=lambda j: _depth(skeleton, j))
    knee = _index(skeleton, joint_map[f"{side}_knee"]) if f"{side}_knee" in joint_map else int(skeleton.parents[ankle])
    hip = _index(skeleton, joint_map[f"{side}_hip"]) if f"{side}_hip" in joint_map else int(skeleton.parents[knee])
    if knee < 0 or hip < 0:
        raise LookupError(f"the {side} knee and hip above '{skeleton.names[ankle]}'")
    if f"{side}_toe" in joint_map:
        toe = _index(skeleton, joint_map[f"{side}_toe"])
    else:
        kids = skeleton.children(ankle)
        toe = kids[0] if kids else None
    return Leg(hip, knee, ankle, toe)


def _named(skeleton, words, side=None) -> list:
    """Joints whose name has one of ``words`` as a token, on ``side`` if given."""
    return [
        j for j, n in enumerate(skeleton.names)
        if set(tokens(n)) & words and (side is None or side_of(n) == side)
    ]


def _find_arm(skeleton, side, joint_map) -> Arm | None:
    """The arm on ``side``, found from the wrist (or, without hands, the elbow) upward."""
    def get(part):
        key = f"{side}_{part}"
        return _index(skeleton, joint_map[key]) if key in joint_map else None

    wrist, elbow = get("wrist"), get("elbow")
    if wrist is None and elbow is None:
        wrists = [j for j in _named(skeleton, WRIST_WORDS, side) if _depth(skeleton, j) >= 3]
        if wrists:
            wrist = min(wrists, key=lambda j: _depth(skeleton, j))
        else:
            elbows = [j for j in _named(skeleton, ELBOW_WORDS, side) if skeleton.end_sites[j] is not None]
            elbows += [
                j for j, n in enumerate(skeleton.names)
                if {"lower", "arm"} <= set(tokens(n)) and side_of(n) == side and skeleton.end_sites[j] is not None
            ]
            if not elbows:
                return None
            elbow = min(elbows, key=lambda j: _depth(skeleton, j))
    if elbow is None:
        elbow = int(skeleton.parents[wrist])
    shoulder = get("shoulder")
    if shoulder is None:
        shoulder = int(skeleton.parents[elbow]) if elbow >= 0 else -1
    if elbow < 0 or shoulder < 0:
        return None
    return Arm(shoulder, elbow, wrist)


def _find_head(skeleton, joint_map) -> int | None:
    if "head" in joint_map:
        return _index(skeleton, joint_map["head"])
    heads = [j for j in _named(skeleton, HEAD_WORDS) if side_of(skeleton.names[j]) is None]
    return min(heads, key=lambda j: _depth(skeleton, j)) if heads else None


def _spine(skeleton, pelvis, arms, head) -> tuple:
    """Pelvis-to-chest joint path; the chest is where both shoulders (else the head) branch off."""
    if arms:
        top = _common_ancestor(skeleton, arms["left"].shoulder, arms["right"].shoulder)
    elif head is not None:
        top = int(skeleton.parents[head])
    else:
        return (pelvis,)
    path = _ancestors(skeleton, top)
    if pelvis not in path:
        return (pelvis,)
    return tuple(reversed(path[: path.index(pelvis) + 1]))


def _depth(skeleton, j) -> int:
    d = 0
    while skeleton.parents[j] >= 0:
        j = skeleton.parents[j]
        d += 1
    return d


def _ancestors(skeleton, j) -> list:
    out = []
    while j >= 0:
        out.append(j)
        j = int(skeleton.parents[j])
    return out


def _common_ancestor(skeleton, a, b) -> int:
    up_a = _ancestors(skeleton, a)
    for j in _ancestors(skeleton, b):
        if j in up_a:
            return j
    raise StepcliError("the two legs do not hang from one joint")


def _up_axis(motion, pelvis, legs, up) -> int:
    if up is not None:
        if up.lower() not in ("x", "y", "z"):
            raise StepcliError(f"--up must be x, y or z, not '{up}'", 2)
        return "xyz".index(up.lower())
    _, pos = kinematics.forward(motion.skeleton.parents, motion.rotations[0], motion.translations[0])
    down = np.mean([pos[leg.ankle] for leg in legs.values()], axis=0) - pos[pelvis]
    axis = int(np.argmax(np.abs(down)))
    return axis


def _units(leg_length, units) -> tuple:
    if units is not None:
        if isinstance(units, str) and units in UNITS:
            return units, UNITS[units]
        try:
            scale = float(units)
        except (TypeError, ValueError):
            raise StepcliError(f"--units must be one of {', '.join(UNITS)} or metres per unit, not '{units}'", 2) from None
        if not scale > 0:
            raise StepcliError("--units must be positive", 2)
        return "custom", scale
    for name, scale in UNITS.items():
        if 0.45 <= leg_length * scale <= 1.2:
            return name, scale
    return "unknown", TYPICAL_LEG_M / leg_length


def foot_heading(body, world_rot, world_pos, side, skeleton) -> np.ndarray:
    """Floor-plane unit vector from the ankle towards the toe (toe joint, else the ankle's End Site)."""
    leg = body.legs[side]
    if leg.toe is not None:
        tip = world_pos[..., leg.toe, :]
    else:
        site = skeleton.end_sites[leg.ankle]
        if site is None:
            raise StepcliError(f"the {side} foot has no toe joint or End Site to give its direction")
        tip = world_pos[..., leg.ankle, :] + quat.rotate(world_rot[..., leg.ankle, :], np.asarray(site, float))
    v = body.ground(tip - world_pos[..., leg.ankle, :])
    return v / max(np.linalg.norm(v), 1e-12)
