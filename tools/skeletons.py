"""Small clips in the skeleton conventions of other tools, made by the project.

Each convention (CONVENTIONS) is one humanoid with realistic proportions
(1.75 m tall, 0.87 m legs) that stands, takes one step and stands again
(2 s at 30 fps), written under that convention's joint names and hierarchy,
its unit and up axis, with its extra joints (twist and roll bones, zero-length
hip joints, several toes, fingers, a face rig, IK and control-rig nodes) and the
quirks real files have (a T-pose, a clip that starts with a thigh raised, a
child's size, positions written as displacements from the OFFSETs). The files are written
with stepcli's own BVH and FBX writers into tests/data/skeletons/; each
convention also says which joints are its pelvis, hips, knees, ankles and
toes, so tests (tests/test_conventions.py) and the table in docs/skeletons.md
can check what stepcli finds.

    .venv/bin/python tools/skeletons.py files          # rewrite tests/data/skeletons/
    .venv/bin/python tools/skeletons.py table          # print the table of docs/skeletons.md (make docs puts it there)

How a pose becomes joint rotations: every landmark (hip, knee, ankle ...) has
a world track; each joint sits at a landmark or between two (a twist bone),
its rest pose is the first frame with all rotations identity, and each frame's
world rotation is the shortest turn of the joint's rest bone (to its first
child off its own position) onto the bone now. The feet stay flat and the
pelvis does not turn, so every child moves rigidly with its parent and the
tracks are reproduced exactly (checked on writing). A clip that starts with a
thigh raised turns that hip on its first frames afterwards (RAISE_DEG, RAISE_S),
so its rest pose still stands.
"""

import importlib.util
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "tests" / "data" / "skeletons"
FPS = 30.0
FRAMES = 61
LIFT_S, LAND_S = 0.8, 1.25  # the stepping foot leaves and lands
SHIFT_S = (0.6, 1.45)  # the pelvis moves over this window
STAND_BEFORE, STAND_AFTER = 18, 44  # last standing frame before the step, first after
RAISE_DEG, RAISE_S = 85.0, 0.4  # a clip starting mid-kick: the thigh this far forward, down by then
THIGH_M, SHIN_M = 0.44, 0.43
ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition")
SIDE_SIGN = {"l": 1.0, "r": -1.0}  # canonical world: Y up, facing +Z, left = +X


# ---- the canonical body and its motion (metres, Y up) --------------------------------

def rest_landmarks(arms: str) -> dict:
    """Landmark positions standing still, metres; ``arms`` "down" or "t" (T-pose)."""
    c = {"floor": (0.0, 0.0, 0.0), "pelvis": (0.0, 0.97, 0.0), "spine1": (0.0, 1.06, -0.01),
         "spine2": (0.0, 1.17, -0.015), "chest": (0.0, 1.29, -0.01), "chest2": (0.0, 1.38, 0.0),
         "neck": (0.0, 1.49, 0.0), "head": (0.0, 1.59, 0.02), "top": (0.0, 1.75, 0.02)}
    for s, x in SIDE_SIGN.items():
        c |= {f"hip.{s}": (0.09 * x, 0.92, 0.0), f"ankle.{s}": (0.10 * x, 0.08, -0.01),
              f"heel.{s}": (0.10 * x, 0.015, -0.06), f"ball.{s}": (0.105 * x, 0.025, 0.13),
              f"toe.{s}": (0.11 * x, 0.012, 0.19), f"clav.{s}": (0.03 * x, 1.43, 0.01),
              f"shoulder.{s}": (0.18 * x, 1.43, -0.01)}
        if arms == "t":
            c |= {f"elbow.{s}": (0.47 * x, 1.43, -0.015), f"wrist.{s}": (0.73 * x, 1.43, -0.01),
                  f"hand.{s}": (0.92 * x, 1.43, -0.01)}
        else:
            c |= {f"elbow.{s}": (0.21 * x, 1.15, -0.04), f"wrist.{s}": (0.24 * x, 0.90, 0.0),
                  f"hand.{s}": (0.25 * x, 0.71, 0.02)}
        # MakeHuman's five toes: big toe (1) inside, reaching farthest.
        for n in range(1, 6):
            c[f"toe{n}base.{s}"] = ((0.08 + 0.013 * n) * x, 0.025, 0.125 - 0.006 * n)
            c[f"toe{n}mid.{s}"] = ((0.08 + 0.013 * n) * x, 0.018, 0.155 - 0.008 * n)
            c[f"toe{n}tip.{s}"] = ((0.08 + 0.013 * n) * x, 0.012, 0.195 - 0.01 * n)
            c[f"metatarsal{n}.{s}"] = ((0.09 + 0.007 * n) * x, 0.05, 0.06 - 0.003 * n)
        # The face: eyes, a jaw with a tongue, a cheek muscle chain (MakeHuman's levator02-05).
        c |= {f"eye.{s}": (0.032 * x, 1.62, 0.08), f"breast.{s}": (0.09 * x, 1.30, 0.10)}
        for k in range(2, 6):
            c[f"levator{k}.{s}"] = (0.03 * x, 1.61 - 0.015 * k, 0.085)
        c = _fingers(c, s)
    c |= {"hmd": (0.0, 1.66, 0.11), "jaw": (0.0, 1.55, 0.05)}
    for k in range(5):
        c[f"tongue{k}"] = (0.0, 1.535, 0.05 + 0.012 * k)
    return {k: np.array(v, float) for k, v in c.items()}


def _fingers(c: dict, s: str) -> dict:
    """``c`` with the landmarks of five straight fingers on side ``s``: for finger n (1 the thumb,
    5 the little finger), ``mc{n}`` its metacarpal's base, ``f{n}-1``..``f{n}-3`` its three
    joints and ``f{n}-tip``, laid along the hand (wrist to ``hand``, the middle fingertip) and
    spread across it; a T-pose's fingers point along the arm, straight."""
    wrist, tip = np.array(c[f"wrist.{s}"], float), np.array(c[f"hand.{s}"], float)
    along = tip - wrist
    for n, (spread, reach, knuckle) in enumerate(((0.035, 0.75, 0.3), (0.02, 0.95, 0.5), (0.0, 1.0, 0.5),
                                                  (-0.017, 0.95, 0.5), (-0.032, 0.82, 0.5)), 1):
        side = np.array([0.0, 0.0, spread])
        c[f"mc{n}.{s}"] = tuple(wrist + 0.1 * along + side)
        for k, share in enumerate((0.0, 0.45, 0.75, 1.0)):
            name = f"f{n}-tip.{s}" if k == 3 else f"f{n}-{k + 1}.{s}"
            c[name] = tuple(wrist + (knuckle + (reach - knuckle) * share) * along + side)
    return c


def _smooth(u):
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def _knee(hip, ankle, forward):
    """Knee positions (F, 3) bending towards ``forward`` (3,) with THIGH_M and SHIN_M bones."""
    d = ankle - hip
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    along = d / n
    a = (THIGH_M**2 - SHIN_M**2 + n**2) / (2.0 * n)
    h = np.sqrt(np.maximum(THIGH_M**2 - a**2, 0.0))
    bend = forward - np.sum(forward * along, axis=-1, keepdims=True) * along
    bend /= np.linalg.norm(bend, axis=-1, keepdims=True)
    return hip + a * along + h * bend


def tracks(arms: str, step: tuple) -> dict:
    """{landmark: (F, 3)} world positions, metres, Y up: stand, step, stand.

    step: (side "l"/"r", forward m, left m) of the stepping ankle."""
    rest = rest_landmarks(arms)
    side, forward, left = step
    t = np.arange(FRAMES) / FPS
    move = np.array([left, 0.0, forward])
    swing = _smooth((t - LIFT_S) / (LAND_S - LIFT_S))
    lift = np.where((t > LIFT_S) & (t < LAND_S), 0.07 * np.sin(np.pi * (t - LIFT_S) / (LAND_S - LIFT_S)), 0.0)
    shift = _smooth((t - SHIFT_S[0]) / (SHIFT_S[1] - SHIFT_S[0]))
    sway = np.where((t > SHIFT_S[0]) & (t < SHIFT_S[1]),
                    np.sin(np.pi * (t - SHIFT_S[0]) / (SHIFT_S[1] - SHIFT_S[0])), 0.0)
    support = "r" if side == "l" else "l"
    body_shift = (0.5 * shift)[:, None] * move + (0.035 * SIDE_SIGN[support] * sway)[:, None] * [1.0, 0.0, 0.0]
    body_shift[:, 1] -= 0.01 * sway
    out = {}
    for key, p in rest.items():
        s = key.rsplit(".", 1)[-1]
        foot = key.split(".")[0] in ("ankle", "heel", "ball", "toe") or key.startswith(("toe", "metatarsal"))
        if key == "floor":
            out[key] = np.tile(p, (FRAMES, 1))
        elif foot and s == side:
            out[key] = p + swing[:, None] * move + lift[:, None] * [0.0, 1.0, 0.0]
        elif foot:
            out[key] = np.tile(p, (FRAMES, 1))
        else:
            out[key] = p + body_shift
    for s in SIDE_SIGN:
        out[f"knee.{s}"] = _knee(out[f"hip.{s}"], out[f"ankle.{s}"], np.array([0.0, 0.0, 1.0]))
    return out


# ---- conventions ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Joint:
    """One joint: its name, parent's name (None for a root), where it sits
    (a landmark, or (landmark, landmark, fraction) between two), its End
    Site's landmark, whether its translation animates (control nodes, a
    pelvis under a still root), and the body part it is ("hip.l" ...)."""

    name: str
    parent: str | None
    at: object
    end: str | None = None
    moves: bool = False
    part: str | None = None


@dataclass(frozen=True)
class Convention:
    """A skeleton convention: its joints and how its files measure space."""

    key: str
    title: str
    fmt: str
    unit: str  # what stepcli should name the unit ("unknown" when no named unit fits)
    metres_per_unit: float  # the truth
    up: str
    joints: tuple
    step: tuple = ("r", 0.30, 0.0)
    order: str = "ZXY"
    arms: str = "down"
    all_channels: bool = False
    relative: bool = False  # position channels as displacements from the OFFSETs (MakeHuman's exporter)
    raise_leg: str | None = None  # "l"/"r": the clip starts with that thigh raised forward (mid-kick)
    size: float = 1.0  # the humanoid's size, as a share of the standard 1.75 m one
    notes: str = ""
    expected: dict = field(default_factory=dict)

    @property
    def path(self) -> Path:
        return OUT / f"{self.key}.{self.fmt}"

    def part(self, part: str) -> str | None:
        """The joint name of a body part ("pelvis", "hip.l", "toe.r" ...)."""
        return next((j.name for j in self.joints if j.part == part), None)


def _sided(rows, sides=(("l", "Left", "L", "l", "left"), ("r", "Right", "R", "r", "right"))):
    """Expand rows whose strings use {s} (l/r landmark side), {Side} (Left/Right),
    {S} (L/R), {x} (l/r in names), {side} (left/right) for both sides."""
    out = []
    for s, side_word, big, small, word in sides:
        def fill(v):
            if isinstance(v, str):
                return v.format(s=s, Side=side_word, S=big, x=small, side=word)
            if isinstance(v, tuple):
                return tuple(fill(x) for x in v)
            return v
        out += [Joint(*[fill(x) for x in row]) for row in rows]
    return out


def _convention(key, title, fmt, unit, mpu, up, centre, sided, **kw) -> Convention:
    joints = tuple(Joint(*row) for row in centre) + tuple(_sided(sided))
    # Depth first, children in the order given, as a BVH file nests them.
    order = []

    def visit(parent):
        for j in joints:
            if j.parent == parent:
                order.append(j)
                visit(j.name)
    visit(None)
    assert len(order) == len(joints), f"{key}: a joint's parent is missing"
    return Convention(key, title, fmt, unit, mpu, up, tuple(order), **kw)


FINGERS = ("Thumb", "Index", "Middle", "Ring", "Pinky")


def _finger_rows(hand, name, fingers=(1, 2, 3, 4, 5), joints=3, tip_joint=False, metacarpal=None) -> list:
    """Rows (for :func:`_sided`) of straight fingers below the joint ``hand``: finger n's k-th
    joint is ``name(n, k)`` at landmark ``f{n}-{k}``; its tip is an End Site, or with ``tip_joint``
    a leaf joint ``name(n, joints + 1)``; ``metacarpal(n)``, when given, names a joint between the
    hand and finger n (None: none on that finger)."""
    rows = []
    for n in fingers:
        parent = metacarpal(n) if metacarpal else None
        if parent:
            rows.append((parent, hand, f"mc{n}.{{s}}"))
        parent = parent or hand
        for k in range(1, joints + 1):
            end = f"f{n}-tip.{{s}}" if k == joints and not tip_joint else None
            rows.append((name(n, k), parent, f"f{n}-{k}.{{s}}", end))
            parent = name(n, k)
        if tip_joint:
            rows.append((name(n, joints + 1), parent, f"f{n}-tip.{{s}}"))
    return rows


def _limb_rows(prefix, pelvis, chest, toe="ToeBase", hand_end=None) -> list:
    """Rows (for :func:`_sided`) of MotionBuilder-named legs and arms (``{prefix}LeftUpLeg`` >
    ``Leg`` > ``Foot`` > ``{toe}``, ``LeftShoulder`` > ``Arm`` > ``ForeArm`` > ``Hand``) below the
    joints ``pelvis`` and ``chest``; ``hand_end`` the hand's End Site landmark, if any."""
    side = prefix + "{Side}"
    return [(f"{side}UpLeg", pelvis, "hip.{s}", None, False, "hip.{s}"),
            (f"{side}Leg", f"{side}UpLeg", "knee.{s}", None, False, "knee.{s}"),
            (f"{side}Foot", f"{side}Leg", "ankle.{s}", None, False, "ankle.{s}"),
            (f"{side}{toe}", f"{side}Foot", "ball.{s}", "toe.{s}", False, "toe.{s}"),
            (f"{side}Shoulder", chest, "clav.{s}"), (f"{side}Arm", f"{side}Shoulder", "shoulder.{s}"),
            (f"{side}ForeArm", f"{side}Arm", "elbow.{s}"), (f"{side}Hand", f"{side}ForeArm", "wrist.{s}", hand_end)]


LEG = "{s}"
CONVENTIONS = (
    _convention(
        "cmu_asf", "CMU ASF (AMC to BVH)", "bvh", "unknown", 0.0254 / 0.45, "y",
        [("root", None, "pelvis", None, True, "pelvis"), ("lowerback", "root", "pelvis"),
         ("upperback", "lowerback", "spine2"), ("thorax", "upperback", "chest"),
         ("lowerneck", "thorax", "chest2"), ("upperneck", "lowerneck", "neck"),
         ("head", "upperneck", "head", "top")],
        [("{x}hipjoint", "root", "pelvis"), ("{x}femur", "{x}hipjoint", "hip.{s}", None, False, "hip.{s}"),
         ("{x}tibia", "{x}femur", "knee.{s}", None, False, "knee.{s}"),
         ("{x}foot", "{x}tibia", "ankle.{s}", None, False, "ankle.{s}"),
         ("{x}toes", "{x}foot", "ball.{s}", "toe.{s}", False, "toe.{s}"),
         ("{x}clavicle", "thorax", "chest"), ("{x}humerus", "{x}clavicle", "shoulder.{s}"),
         ("{x}radius", "{x}humerus", "elbow.{s}"), ("{x}wrist", "{x}radius", "wrist.{s}"),
         ("{x}hand", "{x}wrist", ("wrist.{s}", "hand.{s}", 0.4)),
         ("{x}fingers", "{x}hand", ("wrist.{s}", "hand.{s}", 0.8), "hand.{s}"),
         ("{x}thumb", "{x}hand", ("wrist.{s}", "hand.{s}", 0.5), ("wrist.{s}", "hand.{s}", 0.7))],
        order="ZYX", notes="names glued to the side letter; zero-length hip joints; the CMU unit (1/0.45 in)"),
    _convention(
        "poser", "Poser", "bvh", "in", 0.0254, "y",
        [("hip", None, "pelvis", None, True, "pelvis"), ("abdomen", "hip", "spine1"), ("chest", "abdomen", "chest"),
         ("neck", "chest", "neck"), ("head", "neck", "head", "top")],
        [("{x}Thigh", "hip", "hip.{s}", None, False, "hip.{s}"),
         ("{x}Shin", "{x}Thigh", "knee.{s}", None, False, "knee.{s}"),
         ("{x}Foot", "{x}Shin", "ankle.{s}", None, False, "ankle.{s}"),
         ("{x}Toe", "{x}Foot", "ball.{s}", "toe.{s}", False, "toe.{s}"),
         ("{x}Collar", "chest", "clav.{s}"), ("{x}Shldr", "{x}Collar", "shoulder.{s}"),
         ("{x}ForeArm", "{x}Shldr", "elbow.{s}"), ("{x}Hand", "{x}ForeArm", "wrist.{s}", "hand.{s}")],
        step=("l", 0.25, 0.05), notes="inches; the root is called hip"),
    _convention(
        "daz_genesis8", "DAZ Genesis 8", "bvh", "cm", 0.01, "y",
        [("hip", None, "pelvis", None, True), ("pelvis", "hip", "pelvis", None, False, "pelvis"),
         ("abdomenLower", "hip", "spine1"), ("abdomenUpper", "abdomenLower", "spine2"),
         ("chestLower", "abdomenUpper", "chest"), ("chestUpper", "chestLower", "chest2"),
         ("neckLower", "chestUpper", "neck"), ("neckUpper", "neckLower", ("neck", "head", 0.5)),
         ("head", "neckUpper", "head", "top")],
        [("{x}ThighBend", "pelvis", "hip.{s}", None, False, "hip.{s}"),
         ("{x}ThighTwist", "{x}ThighBend", ("hip.{s}", "knee.{s}", 0.45)),
         ("{x}Shin", "{x}ThighTwist", "knee.{s}", None, False, "knee.{s}"),
         ("{x}Foot", "{x}Shin", "ankle.{s}", None, False, "ankle.{s}"),
         ("{x}Metatarsals", "{x}Foot", ("ankle.{s}", "ball.{s}", 0.35), None, False, "toe.{s}"),
         ("{x}Toe", "{x}Metatarsals", "ball.{s}", "toe.{s}"),
         ("{x}Collar", "chestUpper", "clav.{s}"), ("{x}ShldrBend", "{x}Collar", "shoulder.{s}"),
         ("{x}ShldrTwist", "{x}ShldrBend", ("shoulder.{s}", "elbow.{s}", 0.5)),
         ("{x}ForearmBend", "{x}ShldrTwist", "elbow.{s}"),
         ("{x}ForearmTwist", "{x}ForearmBend", ("elbow.{s}", "wrist.{s}", 0.5)),
         ("{x}Hand", "{x}ForearmTwist", "wrist.{s}", "hand.{s}")],
        order="YZX", step=("r", 0.20, -0.10), notes="bend and twist bones on thighs and arms; a pelvis below the hip root"),
    _convention(
        "makehuman", "MakeHuman (default skeleton)", "bvh", "dm", 0.1, "y",
        [("root", None, "pelvis", None, True, "pelvis"), ("spine05", "root", "spine1"),
         ("spine04", "spine05", "spine2"), ("spine03", "spine04", "chest"), ("spine02", "spine03", "chest2"),
         ("spine01", "spine02", ("chest2", "neck", 0.5)), ("neck01", "spine01", "neck"),
         ("neck02", "neck01", ("neck", "head", 0.5)), ("head", "neck02", "head", "top")],
        [("pelvis.{S}", "root", "pelvis"), ("upperleg01.{S}", "pelvis.{S}", "hip.{s}", None, False, "hip.{s}"),
         ("upperleg02.{S}", "upperleg01.{S}", ("hip.{s}", "knee.{s}", 0.5)),
         ("lowerleg01.{S}", "upperleg02.{S}", "knee.{s}", None, False, "knee.{s}"),
         ("lowerleg02.{S}", "lowerleg01.{S}", ("knee.{s}", "ankle.{s}", 0.5)),
         ("foot.{S}", "lowerleg02.{S}", "ankle.{s}", None, False, "ankle.{s}"),
         ("toe1-1.{S}", "foot.{S}", "toe1base.{s}", None, False, "toe.{s}"),
         ("toe1-2.{S}", "toe1-1.{S}", "toe1mid.{s}", "toe1tip.{s}"),
         ("toe2-1.{S}", "foot.{S}", "toe2base.{s}"), ("toe2-2.{S}", "toe2-1.{S}", "toe2mid.{s}", "toe2tip.{s}"),
         ("toe3-1.{S}", "foot.{S}", "toe3base.{s}"), ("toe3-2.{S}", "toe3-1.{S}", "toe3mid.{s}", "toe3tip.{s}"),
         ("toe4-1.{S}", "foot.{S}", "toe4base.{s}"), ("toe4-2.{S}", "toe4-1.{S}", "toe4mid.{s}", "toe4tip.{s}"),
         ("toe5-1.{S}", "foot.{S}", "toe5base.{s}"), ("toe5-2.{S}", "toe5-1.{S}", "toe5mid.{s}", "toe5tip.{s}"),
         ("clavicle.{S}", "spine01", "clav.{s}"), ("shoulder01.{S}", "clavicle.{S}", ("clav.{s}", "shoulder.{s}", 0.7)),
         ("upperarm01.{S}", "shoulder01.{S}", "shoulder.{s}"),
         ("upperarm02.{S}", "upperarm01.{S}", ("shoulder.{s}", "elbow.{s}", 0.5)),
         ("lowerarm01.{S}", "upperarm02.{S}", "elbow.{s}"),
         ("lowerarm02.{S}", "lowerarm01.{S}", ("elbow.{s}", "wrist.{s}", 0.5)),
         ("wrist.{S}", "lowerarm02.{S}", "wrist.{s}"),
         ("finger3-1.{S}", "wrist.{S}", ("wrist.{s}", "hand.{s}", 0.45)),
         ("finger3-2.{S}", "finger3-1.{S}", ("wrist.{s}", "hand.{s}", 0.75), "hand.{s}")],
        arms="t", step=("l", 0.0, 0.22),
        notes="decimetres; T-pose; twist bones along thighs, shins and arms; five toes"),
    _convention(
        "unreal_mannequin", "Unreal Mannequin", "bvh", "cm", 0.01, "z",
        [("root", None, "floor"), ("pelvis", "root", "pelvis", None, True, "pelvis"),
         ("spine_01", "pelvis", "spine1"), ("spine_02", "spine_01", "spine2"), ("spine_03", "spine_02", "chest"),
         ("neck_01", "spine_03", "neck"), ("head", "neck_01", "head", "top"),
         ("ik_foot_root", "root", "floor"), ("ik_hand_root", "root", "floor"),
         ("ik_hand_gun", "ik_hand_root", "wrist.r", None, True)],
        [("thigh_{x}", "pelvis", "hip.{s}", None, False, "hip.{s}"),
         ("thigh_twist_01_{x}", "thigh_{x}", ("hip.{s}", "knee.{s}", 0.5), ("hip.{s}", "knee.{s}", 0.6)),
         ("calf_{x}", "thigh_{x}", "knee.{s}", None, False, "knee.{s}"),
         ("calf_twist_01_{x}", "calf_{x}", ("knee.{s}", "ankle.{s}", 0.5), ("knee.{s}", "ankle.{s}", 0.6)),
         ("foot_{x}", "calf_{x}", "ankle.{s}", None, False, "ankle.{s}"),
         ("ball_{x}", "foot_{x}", "ball.{s}", "toe.{s}", False, "toe.{s}"),
         ("clavicle_{x}", "spine_03", "clav.{s}"), ("upperarm_{x}", "clavicle_{x}", "shoulder.{s}"),
         ("upperarm_twist_01_{x}", "upperarm_{x}", ("shoulder.{s}", "elbow.{s}", 0.5),
          ("shoulder.{s}", "elbow.{s}", 0.6)),
         ("lowerarm_{x}", "upperarm_{x}", "elbow.{s}"), ("hand_{x}", "lowerarm_{x}", "wrist.{s}", "hand.{s}"),
         ("ik_foot_{x}", "ik_foot_root", "ankle.{s}", None, True), ("ik_hand_{x}", "ik_hand_gun", "wrist.{s}", None, True)],
        step=("r", 0.30, -0.05), notes="Z up; a still root on the floor; ik_ bones at the feet; twist bones as leaves"),
    _convention(
        "unity_mecanim", "Unity Mecanim (humanoid)", "fbx", "m", 1.0, "y",
        [("Hips", None, "pelvis", None, True, "pelvis"), ("Spine", "Hips", "spine1"), ("Chest", "Spine", "chest"),
         ("UpperChest", "Chest", "chest2"), ("Neck", "UpperChest", "neck"), ("Head", "Neck", "head", "top")],
        [("{Side}UpperLeg", "Hips", "hip.{s}", None, False, "hip.{s}"),
         ("{Side}LowerLeg", "{Side}UpperLeg", "knee.{s}", None, False, "knee.{s}"),
         ("{Side}Foot", "{Side}LowerLeg", "ankle.{s}", None, False, "ankle.{s}"),
         ("{Side}Toes", "{Side}Foot", "ball.{s}", "toe.{s}", False, "toe.{s}"),
         ("{Side}Shoulder", "UpperChest", "clav.{s}"), ("{Side}UpperArm", "{Side}Shoulder", "shoulder.{s}"),
         ("{Side}LowerArm", "{Side}UpperArm", "elbow.{s}"), ("{Side}Hand", "{Side}LowerArm", "wrist.{s}", "hand.{s}")],
        step=("l", 0.35, 0.0), notes="FBX in metres"),
    _convention(
        "smpl", "SMPL", "bvh", "m", 1.0, "z",
        [("Pelvis", None, "pelvis", None, True, "pelvis"), ("Spine1", "Pelvis", "spine1"), ("Spine2", "Spine1", "spine2"),
         ("Spine3", "Spine2", "chest"), ("Neck", "Spine3", "neck"), ("Head", "Neck", "head", "top")],
        [("{S}_Hip", "Pelvis", "hip.{s}", None, False, "hip.{s}"),
         ("{S}_Knee", "{S}_Hip", "knee.{s}", None, False, "knee.{s}"),
         ("{S}_Ankle", "{S}_Knee", "ankle.{s}", None, False, "ankle.{s}"),
         ("{S}_Foot", "{S}_Ankle", "ball.{s}", "toe.{s}", False, "toe.{s}"),
         ("{S}_Collar", "Spine3", "clav.{s}"), ("{S}_Shoulder", "{S}_Collar", "shoulder.{s}"),
         ("{S}_Elbow", "{S}_Shoulder", "elbow.{s}"), ("{S}_Wrist", "{S}_Elbow", "wrist.{s}"),
         ("{S}_Hand", "{S}_Wrist", ("wrist.{s}", "hand.{s}", 0.5), "hand.{s}")],
        order="XYZ", step=("r", 0.15, -0.15), notes="Z up as in AMASS; the foot joint is the ball"),
    _convention(
        "mixamo", "Mixamo", "fbx", "cm", 0.01, "y",
        [("mixamorig:Hips", None, "pelvis", None, True, "pelvis"), ("mixamorig:Spine", "mixamorig:Hips", "spine1"),
         ("mixamorig:Spine1", "mixamorig:Spine", "spine2"), ("mixamorig:Spine2", "mixamorig:Spine1", "chest"),
         ("mixamorig:Neck", "mixamorig:Spine2", "neck"), ("mixamorig:Head", "mixamorig:Neck", "head"),
         ("mixamorig:HeadTop_End", "mixamorig:Head", "top")],
        [("mixamorig:{Side}UpLeg", "mixamorig:Hips", "hip.{s}", None, False, "hip.{s}"),
         ("mixamorig:{Side}Leg", "mixamorig:{Side}UpLeg", "knee.{s}", None, False, "knee.{s}"),
         ("mixamorig:{Side}Foot", "mixamorig:{Side}Leg", "ankle.{s}", None, False, "ankle.{s}"),
         ("mixamorig:{Side}ToeBase", "mixamorig:{Side}Foot", "ball.{s}", None, False, "toe.{s}"),
         ("mixamorig:{Side}Toe_End", "mixamorig:{Side}ToeBase", "toe.{s}"),
         ("mixamorig:{Side}Shoulder", "mixamorig:Spine2", "clav.{s}"),
         ("mixamorig:{Side}Arm", "mixamorig:{Side}Shoulder", "shoulder.{s}"),
         ("mixamorig:{Side}ForeArm", "mixamorig:{Side}Arm", "elbow.{s}"),
         ("mixamorig:{Side}Hand", "mixamorig:{Side}ForeArm", "wrist.{s}"),
         ("mixamorig:{Side}HandMiddle1", "mixamorig:{Side}Hand", ("wrist.{s}", "hand.{s}", 0.5)),
         ("mixamorig:{Side}HandMiddle4", "mixamorig:{Side}HandMiddle1", "hand.{s}")],
        arms="t", step=("r", 0.28, 0.04), notes="FBX in cm; T-pose; namespace prefix; _End leaf joints"),
    _convention(
        "rokoko", "Rokoko", "bvh", "m", 1.0, "y",
        [("Hips", None, "pelvis", None, True, "pelvis"), ("Spine", "Hips", "spine1"), ("Spine1", "Spine", "spine2"),
         ("Spine2", "Spine1", "chest"), ("Spine3", "Spine2", ("chest", "chest2", 0.5)), ("Spine4", "Spine3", "chest2"),
         ("Neck", "Spine4", "neck"), ("Head", "Neck", "head", "top")],
        [("{Side}Thigh", "Hips", "hip.{s}", None, False, "hip.{s}"),
         ("{Side}Shin", "{Side}Thigh", "knee.{s}", None, False, "knee.{s}"),
         ("{Side}Foot", "{Side}Shin", "ankle.{s}", None, False, "ankle.{s}"),
         ("{Side}Toe", "{Side}Foot", "ball.{s}", None, False, "toe.{s}"), ("{Side}ToeEnd", "{Side}Toe", "toe.{s}"),
         ("{Side}Shoulder", "Spine4", "clav.{s}"), ("{Side}Arm", "{Side}Shoulder", "shoulder.{s}"),
         ("{Side}ForeArm", "{Side}Arm", "elbow.{s}"), ("{Side}Hand", "{Side}ForeArm", "wrist.{s}", "hand.{s}")],
        all_channels=True, step=("l", -0.20, 0.0), notes="six channels on every joint; a step back"),
    _convention(
        "maya_humanik", "Maya HumanIK", "fbx", "cm", 0.01, "y",
        [("Character1_Reference", None, "floor"), ("Character1_Hips", "Character1_Reference", "pelvis", None, True, "pelvis"),
         ("Character1_Spine", "Character1_Hips", "spine1"), ("Character1_Spine1", "Character1_Spine", "spine2"),
         ("Character1_Spine2", "Character1_Spine1", "chest"), ("Character1_Neck", "Character1_Spine2", "neck"),
         ("Character1_Head", "Character1_Neck", "head", "top"),
         ("Character1_Ctrl_Reference", None, "floor"),
         ("Character1_Ctrl_Hips", "Character1_Ctrl_Reference", "pelvis", None, True),
         ("Character1_Ctrl_HipsEffector", "Character1_Ctrl_Reference", "pelvis", None, True)],
        [("Character1_{Side}UpLeg", "Character1_Hips", "hip.{s}", None, False, "hip.{s}"),
         ("Character1_{Side}UpLegRoll", "Character1_{Side}UpLeg", ("hip.{s}", "knee.{s}", 0.5)),
         ("Character1_{Side}Leg", "Character1_{Side}UpLeg", "knee.{s}", None, False, "knee.{s}"),
         ("Character1_{Side}LegRoll", "Character1_{Side}Leg", ("knee.{s}", "ankle.{s}", 0.5)),
         ("Character1_{Side}Foot", "Character1_{Side}Leg", "ankle.{s}", None, False, "ankle.{s}"),
         ("Character1_{Side}ToeBase", "Character1_{Side}Foot", "ball.{s}", None, False, "toe.{s}"),
         ("Character1_{Side}Shoulder", "Character1_Spine2", "clav.{s}"),
         ("Character1_{Side}Arm", "Character1_{Side}Shoulder", "shoulder.{s}"),
         ("Character1_{Side}ArmRoll", "Character1_{Side}Arm", ("shoulder.{s}", "elbow.{s}", 0.5)),
         ("Character1_{Side}ForeArm", "Character1_{Side}Arm", "elbow.{s}"),
         ("Character1_{Side}ForeArmRoll", "Character1_{Side}ForeArm", ("elbow.{s}", "wrist.{s}", 0.5)),
         ("Character1_{Side}Hand", "Character1_{Side}ForeArm", "wrist.{s}"),
         ("Character1_Ctrl_{Side}UpLeg", "Character1_Ctrl_Hips", "hip.{s}"),
         ("Character1_Ctrl_{Side}Leg", "Character1_Ctrl_{Side}UpLeg", "knee.{s}"),
         ("Character1_Ctrl_{Side}Foot", "Character1_Ctrl_{Side}Leg", "ankle.{s}"),
         ("Character1_Ctrl_{Side}ToeBase", "Character1_Ctrl_{Side}Foot", "ball.{s}"),
         ("Character1_Ctrl_{Side}FootEffector", "Character1_Ctrl_Reference", "ankle.{s}", None, True)],
        step=("r", 0.32, 0.0), notes="FBX in cm; roll bones; a whole control rig (Ctrl_ legs and effectors) beside the skeleton"),
    _convention(
        "maya_ik_controls", "Maya rig with IK control roots", "fbx", "cm", 0.01, "y",
        [("pelvis_jnt", None, "pelvis", None, True, "pelvis"), ("spine_01_jnt", "pelvis_jnt", "spine1"),
         ("spine_02_jnt", "spine_01_jnt", "spine2"), ("chest_jnt", "spine_02_jnt", "chest"),
         ("neck_jnt", "chest_jnt", "neck"), ("head_jnt", "neck_jnt", "head"), ("head_end_jnt", "head_jnt", "top")],
        [("{S}_hip_jnt", "pelvis_jnt", "hip.{s}", None, False, "hip.{s}"),
         ("{S}_knee_jnt", "{S}_hip_jnt", "knee.{s}", None, False, "knee.{s}"),
         ("{S}_ankle_jnt", "{S}_knee_jnt", "ankle.{s}", None, False, "ankle.{s}"),
         ("{S}_ball_jnt", "{S}_ankle_jnt", "ball.{s}", None, False, "toe.{s}"), ("{S}_toe_jnt", "{S}_ball_jnt", "toe.{s}"),
         ("{S}_clavicle_jnt", "chest_jnt", "clav.{s}"), ("{S}_shoulder_jnt", "{S}_clavicle_jnt", "shoulder.{s}"),
         ("{S}_elbow_jnt", "{S}_shoulder_jnt", "elbow.{s}"), ("{S}_wrist_jnt", "{S}_elbow_jnt", "wrist.{s}"),
         ("{S}_hand_end_jnt", "{S}_wrist_jnt", "hand.{s}"),
         ("{Side}FootCtrl", None, "heel.{s}", None, True), ("{Side}KneeCtrl", None, "knee.{s}", None, True)],
        step=("l", 0.30, 0.10), notes="FBX in cm; LeftFootCtrl/RightFootCtrl and knee controls as separate roots on the floor"),
    _convention(
        "motionbuilder", "MotionBuilder", "bvh", "cm", 0.01, "y",
        [("reference", None, "floor"), ("Hips", "reference", "pelvis", None, True, "pelvis"), ("Spine", "Hips", "spine1"),
         ("Spine1", "Spine", "spine2"), ("Spine2", "Spine1", "chest"), ("Spine3", "Spine2", "chest2"),
         ("Neck", "Spine3", "neck"), ("Head", "Neck", "head", "top")],
        [("{Side}UpLeg", "Hips", "hip.{s}", None, False, "hip.{s}"),
         ("{Side}UpLegRoll", "{Side}UpLeg", ("hip.{s}", "knee.{s}", 0.5)),
         ("{Side}Leg", "{Side}UpLegRoll", "knee.{s}", None, False, "knee.{s}"),
         ("{Side}LegRoll", "{Side}Leg", ("knee.{s}", "ankle.{s}", 0.5)),
         ("{Side}Foot", "{Side}LegRoll", "ankle.{s}", None, False, "ankle.{s}"),
         ("{Side}ToeBase", "{Side}Foot", "ball.{s}", None, False, "toe.{s}"),
         ("{Side}FootIndex1", "{Side}ToeBase", ("ball.{s}", "toe.{s}", 0.5), "toe.{s}"),
         ("{Side}Shoulder", "Spine3", "clav.{s}"), ("{Side}Arm", "{Side}Shoulder", "shoulder.{s}"),
         ("{Side}ArmRoll", "{Side}Arm", ("shoulder.{s}", "elbow.{s}", 0.5)),
         ("{Side}ForeArm", "{Side}ArmRoll", "elbow.{s}"),
         ("{Side}ForeArmRoll", "{Side}ForeArm", ("elbow.{s}", "wrist.{s}", 0.5)),
         ("{Side}Hand", "{Side}ForeArmRoll", "wrist.{s}", "hand.{s}")],
        step=("r", 0.22, -0.12), notes="a reference root on the floor; roll bones inside the leg and arm chains"),
    _convention(
        "blender_rigify", "Blender Rigify (deform bones)", "bvh", "m", 1.0, "z",
        [("root", None, "floor"), ("DEF-spine", "root", "pelvis", None, True, "pelvis"),
         ("DEF-spine.001", "DEF-spine", "spine1"), ("DEF-spine.002", "DEF-spine.001", "spine2"),
         ("DEF-spine.003", "DEF-spine.002", "chest"), ("DEF-spine.004", "DEF-spine.003", "neck"),
         ("DEF-spine.005", "DEF-spine.004", ("neck", "head", 0.5)), ("DEF-spine.006", "DEF-spine.005", "head", "top")],
        [("DEF-pelvis.{S}", "DEF-spine", "pelvis", ("pelvis", "hip.{s}", 0.7)),
         ("DEF-thigh.{S}", "DEF-spine", "hip.{s}", None, False, "hip.{s}"),
         ("DEF-thigh.{S}.001", "DEF-thigh.{S}", ("hip.{s}", "knee.{s}", 0.5)),
         ("DEF-shin.{S}", "DEF-thigh.{S}.001", "knee.{s}", None, False, "knee.{s}"),
         ("DEF-shin.{S}.001", "DEF-shin.{S}", ("knee.{s}", "ankle.{s}", 0.5)),
         ("DEF-foot.{S}", "DEF-shin.{S}.001", "ankle.{s}", None, False, "ankle.{s}"),
         ("DEF-toe.{S}", "DEF-foot.{S}", "ball.{s}", "toe.{s}", False, "toe.{s}"),
         ("DEF-shoulder.{S}", "DEF-spine.003", "clav.{s}"), ("DEF-upper_arm.{S}", "DEF-shoulder.{S}", "shoulder.{s}"),
         ("DEF-upper_arm.{S}.001", "DEF-upper_arm.{S}", ("shoulder.{s}", "elbow.{s}", 0.5)),
         ("DEF-forearm.{S}", "DEF-upper_arm.{S}.001", "elbow.{s}"),
         ("DEF-forearm.{S}.001", "DEF-forearm.{S}", ("elbow.{s}", "wrist.{s}", 0.5)),
         ("DEF-hand.{S}", "DEF-forearm.{S}.001", "wrist.{s}", "hand.{s}")],
        order="XYZ", step=("l", 0.30, 0.0), notes="Z up; split thigh, shin and arm bones; the head is DEF-spine.006"),
    _convention(
        "kinect_v2", "Kinect v2", "bvh", "m", 1.0, "y",
        [("SpineBase", None, "pelvis", None, True, "pelvis"), ("SpineMid", "SpineBase", "spine2"),
         ("SpineShoulder", "SpineMid", "chest2"), ("Neck", "SpineShoulder", "neck"), ("Head", "Neck", "head", "top")],
        [("Hip{Side}", "SpineBase", "hip.{s}", None, False, "hip.{s}"),
         ("Knee{Side}", "Hip{Side}", "knee.{s}", None, False, "knee.{s}"),
         ("Ankle{Side}", "Knee{Side}", "ankle.{s}", None, False, "ankle.{s}"),
         ("Foot{Side}", "Ankle{Side}", "ball.{s}", "toe.{s}", False, "toe.{s}"),
         ("Shoulder{Side}", "SpineShoulder", "shoulder.{s}"), ("Elbow{Side}", "Shoulder{Side}", "elbow.{s}"),
         ("Wrist{Side}", "Elbow{Side}", "wrist.{s}"), ("Hand{Side}", "Wrist{Side}", ("wrist.{s}", "hand.{s}", 0.5)),
         ("HandTip{Side}", "Hand{Side}", "hand.{s}"), ("Thumb{Side}", "Hand{Side}", ("wrist.{s}", "hand.{s}", 0.6))],
        step=("r", 0.30, 0.0), notes="sides as suffixes; FootLeft is the toe, AnkleLeft the ankle"),
    _convention(
        "openni", "OpenNI / NiTE", "bvh", "mm", 0.001, "y",
        [("Torso", None, "spine2", None, True, "pelvis"), ("Neck", "Torso", "neck"), ("Head", "Neck", "head", "top")],
        [("{Side}Hip", "Torso", "hip.{s}", None, False, "hip.{s}"),
         ("{Side}Knee", "{Side}Hip", "knee.{s}", None, False, "knee.{s}"),
         ("{Side}Foot", "{Side}Knee", "ankle.{s}", "ball.{s}", False, "ankle.{s}"),
         ("{Side}Shoulder", "Neck", "shoulder.{s}"), ("{Side}Elbow", "{Side}Shoulder", "elbow.{s}"),
         ("{Side}Hand", "{Side}Elbow", "wrist.{s}", "hand.{s}")],
        step=("l", 0.0, 0.25), notes="millimetres; 15 joints, no toes; the legs hang from the torso"),
    _convention(
        "ipi_studio", "iPi Studio (T-pose, fingers)", "bvh", "cm", 0.01, "y",
        [("Hips", None, "pelvis", None, True, "pelvis"), ("Spine", "Hips", "spine1"), ("Spine1", "Spine", "spine2"),
         ("Spine2", "Spine1", "chest"), ("Neck", "Spine2", "neck"), ("Head", "Neck", "head", "top")],
        [*_limb_rows("", "Hips", "Spine2"),
         *_finger_rows("{Side}Hand", lambda n, k: f"{{Side}}Hand{FINGERS[n - 1]}{k}")],
        arms="t", step=("l", 0.25, 0.08),
        notes="a T-pose on every frame; five three-joint fingers a hand, straight along the arm"),
    _convention(
        "maya_humanik_tpose", "Maya HumanIK (T-pose, fingers)", "fbx", "cm", 0.01, "y",
        [("Character1_Reference", None, "floor"), ("Character1_Hips", "Character1_Reference", "pelvis", None, True, "pelvis"),
         ("Character1_Spine", "Character1_Hips", "spine1"), ("Character1_Spine1", "Character1_Spine", "spine2"),
         ("Character1_Spine2", "Character1_Spine1", "chest"), ("Character1_Neck", "Character1_Spine2", "neck"),
         ("Character1_Head", "Character1_Neck", "head", "top")],
        [*_limb_rows("Character1_", "Character1_Hips", "Character1_Spine2"),
         *_finger_rows("Character1_{Side}Hand", lambda n, k: f"Character1_{{Side}}Hand{FINGERS[n - 1]}{k}",
                       tip_joint=True)],
        arms="t", step=("r", 0.28, -0.06),
        notes="FBX in cm; a T-pose on every frame; five fingers a hand of three joints and a leaf joint"),
    _convention(
        "slimevr", "SlimeVR (rooted at the headset)", "bvh", "cm", 0.01, "y",
        [("HMD", None, "hmd", None, True), ("Head", "HMD", "head"), ("Neck", "Head", "neck"),
         ("Chest", "Neck", "chest"), ("Waist", "Chest", "spine1"), ("Hip", "Waist", "pelvis", None, False, "pelvis")],
        [("{Side}-Hip", "Hip", "hip.{s}", None, False, "hip.{s}"),
         ("{Side}-Knee", "{Side}-Hip", "knee.{s}", None, False, "knee.{s}"),
         ("{Side}-Ankle", "{Side}-Knee", "ankle.{s}", None, False, "ankle.{s}"),
         ("{Side}-Foot", "{Side}-Ankle", "ball.{s}", "toe.{s}", False, "toe.{s}")],
        raise_leg="l", step=("r", 0.30, 0.0),
        notes="the root is the headset, the pelvis six joints down; no arms; it starts with the left "
              "thigh raised"),
    _convention(
        "makehuman_export", "MakeHuman default rig (its BVH exporter)", "bvh", "dm", 0.1, "z",
        [("root", None, "pelvis", None, True, "pelvis"), ("spine05", "root", "spine1"), ("spine04", "spine05", "spine2"),
         ("spine03", "spine04", "chest"), ("spine02", "spine03", "chest2"), ("spine01", "spine02", ("chest2", "neck", 0.5)),
         ("neck01", "spine01", "neck"), ("neck02", "neck01", ("neck", "head", 0.33)),
         ("neck03", "neck02", ("neck", "head", 0.67)), ("head", "neck03", "head", "top"), ("jaw", "head", "jaw"),
         ("tongue00", "jaw", "tongue0"), ("tongue01", "tongue00", "tongue1"), ("tongue02", "tongue01", "tongue2"),
         ("tongue03", "tongue02", "tongue3"), ("tongue04", "tongue03", "tongue4")],
        [("pelvis.{S}", "root", "pelvis"), ("upperleg01.{S}", "pelvis.{S}", "hip.{s}", None, False, "hip.{s}"),
         ("upperleg02.{S}", "upperleg01.{S}", ("hip.{s}", "knee.{s}", 0.1)),
         ("lowerleg01.{S}", "upperleg02.{S}", "knee.{s}", None, False, "knee.{s}"),
         ("lowerleg02.{S}", "lowerleg01.{S}", ("knee.{s}", "ankle.{s}", 0.5)),
         ("foot.{S}", "lowerleg02.{S}", "ankle.{s}", None, False, "ankle.{s}"),
         *[row for n in range(1, 6) for row in (
             (f"metatarsal{n}.{{S}}", "foot.{S}", f"metatarsal{n}.{{s}}", None, False, "toe.{s}" if n == 1 else None),
             (f"toe{n}-1.{{S}}", f"metatarsal{n}.{{S}}", f"toe{n}base.{{s}}"),
             (f"toe{n}-2.{{S}}", f"toe{n}-1.{{S}}", f"toe{n}mid.{{s}}", f"toe{n}tip.{{s}}"))],
         ("clavicle.{S}", "spine01", "clav.{s}"), ("shoulder01.{S}", "clavicle.{S}", ("clav.{s}", "shoulder.{s}", 0.7)),
         ("upperarm01.{S}", "shoulder01.{S}", "shoulder.{s}"),
         ("upperarm02.{S}", "upperarm01.{S}", ("shoulder.{s}", "elbow.{s}", 0.5)),
         ("lowerarm01.{S}", "upperarm02.{S}", "elbow.{s}"),
         ("lowerarm02.{S}", "lowerarm01.{S}", ("elbow.{s}", "wrist.{s}", 0.5)),
         ("wrist.{S}", "lowerarm02.{S}", "wrist.{s}"),
         *_finger_rows("wrist.{S}", lambda n, k: f"finger{n}-{k}.{{S}}",
                       metacarpal=lambda n: f"metacarpal{n - 1}.{{S}}" if n > 1 else None),
         ("eye.{S}", "head", "eye.{s}"), ("breast.{S}", "spine02", "breast.{s}"),
         ("levator02.{S}", "head", "levator2.{s}"), ("levator03.{S}", "levator02.{S}", "levator3.{s}"),
         ("levator04.{S}", "levator03.{S}", "levator4.{s}"), ("levator05.{S}", "levator04.{S}", "levator5.{s}")],
        arms="t", all_channels=True, relative=True, order="XYZ", step=("r", 0.22, -0.05),
        notes="Z up, decimetres, T-pose; six channels on every joint, the positions written as displacements "
              "from the OFFSETs (zero at rest); hands with metacarpals, five toes with metatarsals, a face rig"),
    _convention(
        "maya_control_roots", "Maya rig under IK control roots (HipsCtrl)", "fbx", "cm", 0.01, "y",
        [("HipsCtrl", None, "spine1", None, True), ("Hips", "HipsCtrl", "pelvis", None, False, "pelvis"),
         ("Spine", "Hips", "spine2"), ("Chest", "Spine", "chest"), ("UpperChest", "Chest", "chest2"),
         ("Neck", "UpperChest", "neck"), ("Head", "Neck", "head", "top")],
        [*_limb_rows("", "Hips", "UpperChest", toe="Toes"),
         *_finger_rows("{Side}Hand", lambda n, k: f"{{Side}}Hand{FINGERS[n - 1]}{k}", fingers=(2,)),
         *_finger_rows("{Side}Hand", lambda n, k: f"{{Side}}Hand{FINGERS[n - 1]}{k}", fingers=(1,), joints=2),
         ("{Side}FootCtrl", None, "ankle.{s}", None, True), ("{Side}HeelRoll", "{Side}FootCtrl", "heel.{s}"),
         ("{Side}ToeRoll", "{Side}HeelRoll", "toe.{s}"), ("{Side}FootIK", "{Side}ToeRoll", "ankle.{s}", "ball.{s}"),
         ("{Side}FootRollCtrl", "{Side}FootCtrl", "ankle.{s}"),
         ("{Side}KneeCtrl", "{Side}FootCtrl", "knee.{s}", None, True)],
        raise_leg="l", step=("r", 0.30, 0.05),
        notes="FBX in cm; three roots: the body under HipsCtrl, each foot's HeelRoll > ToeRoll > FootIK under "
              "its FootCtrl; it starts with the left thigh raised"),
    _convention(
        "fbx_child_cm", "FBX unit scale: a child in cm", "fbx", "cm", 0.01, "y",
        [("Hips", None, "pelvis", None, True, "pelvis"), ("Spine", "Hips", "spine1"), ("Spine1", "Spine", "chest"),
         ("Neck", "Spine1", "neck"), ("Head", "Neck", "head", "top")],
        _limb_rows("", "Hips", "Spine1", hand_end="hand.{s}"),
        size=0.52, step=("l", 0.30, 0.0),
        notes="FBX in cm (UnitScaleFactor 1) of a 0.91 m child: legs of 45 units, which the legs alone "
              "would read as inches"),
)


# ---- writing ------------------------------------------------------------------------------

def _between(u, v):
    """Shortest-arc unit quaternions (x, y, z, w) turning directions u onto v, (..., 4)."""
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    q = np.concatenate([np.cross(u, v), 1.0 + np.sum(u * v, axis=-1, keepdims=True)], axis=-1)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _world_tracks(conv: Convention) -> dict:
    """{joint name: (F, 3)} in the convention's world and unit."""
    marks = tracks(conv.arms, conv.step)
    turn = np.eye(3) if conv.up == "y" else np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # Y up to Z up

    def at(anchor):
        if isinstance(anchor, tuple):
            a, b, f = anchor
            p = (1.0 - f) * marks[a] + f * marks[b]
        else:
            p = marks[anchor]
        return conv.size * p @ turn.T / conv.metres_per_unit

    joints = {j.name: at(j.at) for j in conv.joints}
    ends = {j.name: at(j.end) for j in conv.joints if j.end is not None}
    return joints, ends


def motion_of(conv: Convention):
    """The convention's clip as a Motion (rest pose = first frame, rotations identity there)."""
    from stepcli.body import kinematics, quat
    from stepcli.body.motion import Motion, Skeleton

    joints, ends = _world_tracks(conv)
    names = [j.name for j in conv.joints]
    parents = np.array([-1 if j.parent is None else names.index(j.parent) for j in conv.joints])
    first = {n: p[0] for n, p in joints.items()}
    offsets = np.array([first[j.name] - (first[j.parent] if j.parent else 0.0) for j in conv.joints])
    rotations = np.tile(quat.IDENTITY, (FRAMES, len(names), 1))
    world = np.tile(quat.IDENTITY, (FRAMES, len(names), 1))
    translations = np.tile(offsets, (FRAMES, 1, 1))
    for k, j in enumerate(conv.joints):
        parent_world = world[:, parents[k]] if parents[k] >= 0 else np.tile(quat.IDENTITY, (FRAMES, 1))
        aim = next((c for c, cj in enumerate(conv.joints) if cj.parent == j.name and not cj.moves
                    and np.linalg.norm(offsets[c]) > 1e-9), None)
        if aim is None:
            world[:, k] = parent_world
        else:
            world[:, k] = _between(np.broadcast_to(offsets[aim], (FRAMES, 3)), joints[names[aim]] - joints[j.name])
        rotations[:, k] = quat.mul(quat.inv(parent_world), world[:, k])
        if j.moves or parents[k] < 0:
            base = joints[j.parent] if j.parent else 0.0
            translations[:, k] = quat.rotate(quat.inv(parent_world), joints[j.name] - base)
    order = conv.order
    channels = tuple(
        (ROOT_CHANNELS if (j.moves or j.parent is None or conv.all_channels) else ())
        + tuple(f"{a}rotation" for a in order) for j in conv.joints)
    end_sites = tuple(None if j.end is None else ends[j.name][0] - first[j.name] for j in conv.joints)
    skeleton = Skeleton(tuple(names), parents, offsets, channels, end_sites, relative_positions=conv.relative)
    motion = Motion(skeleton, quat.normalize(rotations), translations, 1.0 / FPS)
    _, pos = kinematics.motion_forward(motion)
    error = max(float(np.abs(pos[:, k] - joints[n]).max()) for k, n in enumerate(names))
    assert error < 1e-9 / conv.metres_per_unit, f"{conv.key}: forward kinematics misses the tracks by {error}"
    return motion if conv.raise_leg is None else _raised_start(conv, motion)


def _raised_start(conv: Convention, motion):
    """``motion`` starting mid-kick: the ``raise_leg`` thigh turned forward by RAISE_DEG on
    frame 0, back down (to the tracks) by RAISE_S; the rest pose stays standing."""
    from stepcli.body import kinematics, quat

    sk = motion.skeleton
    hip = sk.index(conv.part(f"hip.{conv.raise_leg}"))
    t = np.arange(FRAMES) / FPS
    # About the body's left-right axis (X in every convention), the knee coming forward.
    lift = quat.from_scaled_angle_axis(-np.radians(RAISE_DEG) * (1.0 - _smooth(t / RAISE_S))[:, None] * [1.0, 0, 0])
    world_rot, _ = kinematics.motion_forward(motion)
    parent = world_rot[:, sk.parents[hip]]
    rotations = motion.rotations.copy()
    rotations[:, hip] = quat.normalize(quat.mul(quat.inv(parent), quat.mul(lift, world_rot[:, hip])))
    return motion.edited(rotations=rotations)


def write_files(folder=OUT) -> list:
    """Write every convention's file into ``folder``; returns the paths."""
    from stepcli.io import bvh, fbx

    os.makedirs(folder, exist_ok=True)
    written = []
    for conv in CONVENTIONS:
        path = Path(folder) / conv.path.name
        motion = motion_of(conv)
        if conv.fmt == "fbx":
            fbx.write(motion, path, unit_scale=100.0 * conv.metres_per_unit)
        else:
            bvh.write(motion, path)
        written.append(path)
    return written


# ---- the table in docs/skeletons.md ---------------------------------------------------------------

def check(conv: Convention, path=None) -> dict:
    """What stepcli finds on one convention's file against what it should find.

    Keys: found (bool), problems (str), legs_right, sides_right, units_right (bool),
    unit, metres_per_unit, transition (None, or the one-step report), error (str)."""
    from stepcli import api, io
    from stepcli.body import skeleton

    motion = io.load(conv.path if path is None else path)
    found = skeleton.survey(motion)
    names = motion.skeleton.names
    out = {"joints": motion.skeleton.num_joints, "found": not found.problems, "problems": "; ".join(found.problems),
           "unit": found.unit, "metres_per_unit": found.metres_per_unit, "transition": None, "error": ""}
    got = {"pelvis": None if found.pelvis is None else names[found.pelvis]}
    for side, s in (("left", "l"), ("right", "r")):
        leg = found.legs.get(side)
        for part in ("hip", "knee", "ankle", "toe"):
            j = None if leg is None else getattr(leg, part)
            got[f"{part}.{s}"] = None if j is None else names[j]
    want = {k: conv.part(k) for k in got}
    out["legs_right"] = got == want
    out["wrong"] = {k: (got[k], want[k]) for k in got if got[k] != want[k]}
    out["up_right"] = found.up_axis == "xyz".index(conv.up)
    out["units_right"] = found.unit == conv.unit and found.metres_per_unit is not None and \
        abs(found.metres_per_unit / conv.metres_per_unit - 1.0) < 0.1
    if out["found"]:
        body = found.body()
        try:
            _, rep = api.transition(motion.frames(slice(0, STAND_BEFORE + 1)), motion.frames(slice(STAND_AFTER, None)),
                                    body=body, db=api.default_database())
            out["transition"] = rep
        except Exception as e:  # noqa: BLE001 -- the table reports it
            out["error"] = f"{type(e).__name__}: {e}"
    return out


def table_lines() -> list:
    """The generated block of docs/skeletons.md (its body, between the markers)."""
    from stepcli import report

    lines = ["Legs found: the search found pelvis, both legs and the unit. Legs right: pelvis, hips, knees, ankles "
             "and toes are the convention's, on the right sides. Unit right: the named unit, or for an `unknown` "
             "one within 10 % of the truth. Transition: `api.transition` from A = frames 0-18 (standing) into B = "
             "frames 44-60 (standing after the step), with the bundled step database; the notes are what its "
             "one-line summary adds (docs/report.md).", "",
             "| convention | file | joints | unit, up (truth) | legs found | legs right | unit found | up found "
             "| transition | summary notes |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for conv in CONVENTIONS:
        r = check(conv)
        rep = r["transition"]
        if rep is not None:
            c, mm = rep["chosen"], rep["summary_mm"]
            metres = np.linalg.norm(np.subtract(c["target"], c["start_foot"])) * rep["units"]["metres_per_unit"]
            runs = (f"{c['stepping_foot']} foot {metres:.2f} m; final foot error {mm['final_foot_error']:.2f} mm, "
                    f"support slide {mm['support_foot_slide']:.2f} mm")
            notes = "; ".join(n.short for _, n in report.labelled_notes(rep, duration_given=False)) or "none"
        else:
            runs, notes = f"no: {r['error'] or 'legs not found'}", ""
        truth = f"{conv.metres_per_unit:.4g} m" if conv.unit == "unknown" else conv.unit
        unit = f"{r['unit']} ({r['metres_per_unit']:.4g} m)" if r["unit"] else "not found"
        legs = "yes" if r["legs_right"] else "no: " + ", ".join(f"{k} {g} (not {w})" for k, (g, w) in r["wrong"].items())
        lines.append(f"| {conv.title} | `{conv.path.name}` | {r['joints']} | {truth}, {conv.up.upper()} | "
                     f"{'yes' if r['found'] else 'no'} | {legs} | {'yes' if r['units_right'] else 'no'}: {unit} | "
                     f"{'yes' if r['up_right'] else 'no'} | {runs} | {notes} |")
    return lines


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    what = sys.argv[1:] or ["files"]
    if "files" in what:
        for p in write_files():
            print(p.relative_to(ROOT))
    if "table" in what:
        if any(c.fmt == "fbx" for c in CONVENTIONS) and importlib.util.find_spec("pufbx") is None:
            from tools.docblocks import unavailable

            unavailable("pufbx not installed (make fbx): the table has FBX rows")
        print("\n".join(table_lines()))
