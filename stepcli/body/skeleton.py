"""Finding the body parts stepping needs (pelvis, legs, feet, and the spine,
arms and head the centre-of-mass model weighs) on any humanoid skeleton.

Legs come from the skeleton's shape; joint names break ties and check it
(docs/skeletons.md shows the conventions this is tested on):

1. Control-rig nodes (names with ``ctrl``, ``control``, ``ik``, ``effector``,
   ``pole`` ...) and everything below them are set aside (if that leaves no
   legs, only the nodes themselves: a ``HipsCtrl`` may hold the whole body;
   then none).
2. In a pose, along each candidate up axis (Y, then Z, then X), the two lowest
   joint tips (a leaf joint, or its End Site) whose nearest common ancestor has
   at least three joints down to each and stands above each by half the
   chain's length are the feet, unless another tip is lower still by a
   quarter of the chain (arms hanging beside a raised leg): that ancestor is
   the pelvis, the two chains from it to the tips are the legs. Chains less
   than half as long as those along another axis are fingers (a T-pose's hang
   along the arms, straighter than legs); of the rest, the axis the file
   declares up (FBX) or else the one along which they hang straightest is up.
   Where the names say which joints are the feet (``Left...Foot``,
   ``ankle.R`` ...), the legs must run down to them. The poses are frame 0,
   POSE_FRAMES more spread over the clip (it may start mid-kick), and the rest
   pose (the OFFSETs: the skeleton as drawn, whatever the frames' rotations;
   up is then where the frames put the pelvis above the ankles). When the
   shape shows legs in some pose but never the named ones, the survey says so
   (``doubt``) and :meth:`Survey.body` refuses: a hand is never a foot.
3. On each chain, by lengths along it (so a clip that starts mid-step or
   kneeling maps as one standing): the ankle is the first joint below which the
   chain (the foot) is shorter than FOOT_SHARE of the leg above it (a joint
   named ``ankle``/``foot`` on the chain's lower half wins); the knee is the
   joint half way along the hip-to-ankle path (one named ``knee``/``shin``/
   ``calf`` ... near there wins); the hip is the top of the straight thigh, so
   twist bones along the thigh (MakeHuman ``upperleg02.L``, Rigify
   ``DEF-thigh.L.001``) and zero-length joints above it (CMU ``LHipJoint``)
   are passed over; the toe is the ankle's child reaching farthest (toes, not a
   heel; one named ``toe``/``ball`` wins).
4. Left and right come from the names (``Left``, ``_L``, ``.L``, ``l`` glued
   to a part as in ``lfemur``); without them, left is up x forward, forward
   being the feet's heel-to-toe direction.

Arms and head are found by name (wrist, elbow, shoulder words) with twist
bones passed over the same way. A JSON joint map overrides any part
(docs/joint-map.md). The file's unit is the one it declares (FBX
UnitScaleFactor) when the legs are human in it, else the one (m, dm, cm, mm,
in) that puts the leg (hip to ankle) within human bounds, HUMAN_LEG_M; when
none does, the unit is "unknown" and inferred from a typical leg if that
gives a unit between a millimetre and a metre (CMU's 5.644 cm), else it must
be given (--units).
"""

import re
from dataclasses import dataclass, field

import numpy as np

from .. import limits
from ..errors import StepcliError, quoted
from ..io import inputs
from . import kinematics, quat

SIDES = ("left", "right")
ANKLE_WORDS = {"ankle"}
FOOT_WORDS = {"foot", "feet"}
TOE_WORDS = {"toe", "toes", "ball", "toebase", "metatarsals", "phalanges"}
KNEE_WORDS = {"knee", "shin", "calf", "tibia", "crus", "lowerleg", "shank"}
WRIST_WORDS = {"hand", "wrist"}
ELBOW_WORDS = {"forearm", "elbow", "lowerarm", "radius"}
HEAD_WORDS = {"head", "face", "skull"}
# A joint named with one of these is a control-rig node, not a bone of the body.
CONTROL_WORDS = {"ctrl", "control", "controls", "controller", "ik", "effector", "pole", "locator"}
TWIST_WORDS = {"twist", "roll"}
# Tokens that say nothing about the body part (prefixes of rig exporters).
GENERIC_WORDS = {"def", "org", "mch", "character", "bip", "bone", "jnt", "joint", "j", "b", "drv", "mixamorig"}
# Body words a side letter may be glued to (CMU ASF ``lfemur``, ``rhand``): ``l`` + word splits.
GLUED_WORDS = ("hipjoint", "hip", "femur", "tibia", "foot", "toes", "toe", "thigh", "shin", "knee", "ankle",
               "leg", "upleg", "humerus", "radius", "ulna", "wrist", "hand", "fingers", "finger", "thumb",
               "clavicle", "collar", "shoulder", "shldr", "arm", "forearm", "elbow", "heel", "ball")
# Typical adult hip-to-ankle length, metres: names the unit when no named one fits.
TYPICAL_LEG_M = 0.85
HUMAN_LEG_M = (0.4, 1.3)  # hip-to-ankle lengths taken as human
INFERRED_UNIT_M = (0.001, 1.0)  # an inferred unit must lie between a millimetre and a metre
UNITS = {"m": 1.0, "dm": 0.1, "cm": 0.01, "mm": 0.001, "in": 0.0254}
UP_ORDER = (1, 2, 0)  # candidate up axes, most common first
LOWEST_TIPS = 64  # tips looked at as feet, lowest first (bounds the work on skeletons with many leaves)
HANGING = 0.5  # a leg hangs down: the pelvis stands above the foot's tip by this fraction of the leg's length
LEG_SHARE = 0.5  # legs are at least this share of the longest limbs hanging along another axis (not fingers)
BELOW_FEET = 0.25  # no tip is lower than the feet by more than this share of the leg (else a foot is elsewhere)
POSE_FRAMES = 8  # frames beyond the first, spread over the clip, that the legs are also looked for on
ON_LINE = 0.02  # a twist bone lies within this fraction of its bone's length from the bone's line
FOOT_SHARE = 0.45  # unnamed ankle: the chain below it is shorter than this share of the leg above it
JOINT_MAP_PARTS = ("hip", "knee", "ankle", "toe", "shoulder", "elbow", "wrist")
JOINT_MAP_KEYS = ("pelvis",) + tuple(f"{s}_{p}" for s in SIDES for p in JOINT_MAP_PARTS) + ("head",)
MAP_HINT = "give them with --joint-map FILE.json (stepcli inspect CLIP --joint-map-template writes one)"


@dataclass(frozen=True)
class Leg:
    """Joint indices of one leg; ``toe`` is None on skeletons without toes.

    ``thigh`` and ``shin`` are the joints strictly between hip and knee and
    between knee and ankle, top down: twist bones (MakeHuman ``upperleg02.L``,
    DAZ ``lThighTwist``), empty when each joint is the next one's parent.
    """

    hip: int
    knee: int
    ankle: int
    toe: int | None
    thigh: tuple = ()
    shin: tuple = ()

    def length(self, translations: np.ndarray) -> np.ndarray:
        """Thigh + shin, file units, from local translations (..., J, 3): the
        offsets from the hip down to the ankle."""
        def norm(j):
            return np.linalg.norm(translations[..., j, :], axis=-1)
        return sum(norm(j) for j in (*self.thigh, self.knee)) + sum(norm(j) for j in (*self.shin, self.ankle))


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
    unit:    "m", "dm", "cm", "mm", "in", "custom" (given as a number), or
             "unknown" when the leg length fits none and ``metres_per_unit``
             was inferred from a typical leg length.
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
    def floor_names(self) -> str:
        """The floor axes as an option's metavar: ``X,Z`` for Y-up, ``X,Y`` for Z-up."""
        return ",".join("XYZ"[a] for a in self.ground_axes)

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

    def length_text(self, length: float) -> str:
        """A length in file units as ``0.312 m (31.2 cm)``, metres first then the file's unit."""
        metres = length * self.metres_per_unit
        unit = self.unit if self.unit in UNITS and self.unit != "m" else "units"
        return f"{metres:.3g} m" if self.unit == "m" else f"{metres:.3g} m ({length:.4g} {unit})"

    def in_metres(self, text: str) -> str:
        """A message whose lengths are in file units ("34.29 unknown units", "200 units",
        "at most 9.781 and ...") with each given as :meth:`length_text`."""
        return _FILE_UNITS.sub(lambda m: self.length_text(float(m.group(1) or m.group(2))), text)


# Lengths in the pipeline's messages, which measure in file units.
_FILE_UNITS = re.compile(r"(?<![\w.])(\d[\d.]*(?:e[+-]?\d+)?)(?: (?:m|dm|cm|mm|in|custom|unknown))? units\b"
                         r"|(?<=at most )(\d[\d.]*(?:e[+-]?\d+)?)(?= and | \()")


@dataclass(frozen=True)
class Survey:
    """Everything the search found on one skeleton, complete or not
    (what ``stepcli inspect`` shows; :meth:`body` is what the tool works with).

    pelvis, up_axis, head: joint or axis indices, or None when not found.
    legs, arms: {side: Leg / Arm} of the parts found.
    leg_length: file units or None; unit / metres_per_unit: as in :class:`Body`,
    None when the unit could not be told. control: joints set aside as
    control-rig nodes. sides_from: "names", "geometry" or "joint map".
    problems: one line each, what could not be found (empty when complete).
    doubt: one line when the legs found and the joints named as feet disagree
    (the parts are those the shape gives, but no command uses them), else None.
    notes: one line each, what ``inspect`` should say about how the parts, up
    axis or unit were found (a pose other than frame 0, a declaration of the
    file the legs contradict).
    """

    pelvis: int | None
    legs: dict
    up_axis: int | None
    leg_length: float | None
    unit: str | None
    metres_per_unit: float | None
    arms: dict
    spine: tuple
    head: int | None
    control: tuple
    sides_from: str | None
    problems: tuple
    doubt: str | None = None
    notes: tuple = ()

    def body(self) -> Body:
        """The :class:`Body`; StepcliError with the problems (or the doubt) when something is missing
        (or unsure)."""
        if self.problems:
            raise StepcliError("; ".join(self.problems))
        if self.doubt:
            raise StepcliError(self.doubt)
        return Body(self.pelvis, self.legs, self.up_axis, self.metres_per_unit, self.unit, self.leg_length,
                    self.arms, self.spine, self.head)


# ---- names ---------------------------------------------------------------------------

def tokens(name: str) -> list:
    """Lower-case word tokens of a joint name: ``LHipJoint`` -> [l, hip, joint],
    ``lfemur`` -> [l, femur] (a side letter glued to a body word splits off)."""
    name = name.split(":")[-1]
    words = re.findall(r"[A-Z]+(?=[A-Z][a-z]|[^A-Za-z]|$)|[A-Z]?[a-z]+|[A-Z]", name)
    out = []
    for w in (w.lower() for w in words):
        if len(w) > 2 and w[0] in "lr" and w[1:].startswith(GLUED_WORDS):
            out += [w[0], w[1:]]
        else:
            out.append(w)
    return out


def side_of(name: str) -> str | None:
    """"left", "right" or None, from the tokens of a joint name."""
    t = set(tokens(name))
    left = bool(t & {"left", "l"})
    right = bool(t & {"right", "r"})
    if left == right:
        return None
    return "left" if left else "right"


def _words(name: str) -> set:
    """The tokens of a name that say which body part it is (no side, no rig prefix)."""
    return set(tokens(name)) - {"left", "right", "l", "r"} - GENERIC_WORDS


def _has(name, words) -> bool:
    return bool(set(tokens(name)) & words)


def _is_knee_name(name) -> bool:
    t = set(tokens(name))
    return bool(t & KNEE_WORDS) or ("leg" in t and not t & {"up", "upper", "thigh", "upleg"})


# ---- the search ------------------------------------------------------------------------

def find_body(motion, joint_map: dict | None = None, up: str | None = None, units=None) -> Body:
    """Map a motion's skeleton to a :class:`Body` (see the module notes).

    joint_map: optional {part: joint name} overriding the search; parts are
               JOINT_MAP_KEYS ("pelvis", "left_ankle", "right_knee", "head" ...),
               a null value means "find it".
    up:        "x", "y" or "z" to force the up axis; default: inferred from the legs.
    units:     "m", "dm", "cm", "mm", "in" or metres-per-unit as a number;
               default: inferred from the leg length.
    Raises StepcliError naming the parts (or the unit) it could not find.
    """
    return survey(motion, joint_map, up, units).body()


def survey(motion, joint_map: dict | None = None, up: str | None = None, units=None) -> Survey:
    """Search a skeleton for its body parts (arguments as :func:`find_body`);
    raises only for a bad request (an unknown joint-map key, a bad --units),
    never for a skeleton it cannot map: that is in ``problems`` (or ``doubt``)."""
    sk = motion.skeleton
    joint_map = check_joint_map(joint_map or {}, sk)
    forced = None if up is None else _axis(up)
    given_unit = parse_units(units)
    poses = _Poses(motion)
    # A forced up axis, else the one the file declares, is taken when the legs hang along it.
    prefer = tuple(a for a in (forced, motion.declared_up) if a is not None)
    # The names are checked against the shape unless a joint map says where the legs are.
    named = None if set(joint_map) & _LEG_KEYS else _named_feet(sk)
    search = _search(sk, poses, prefer, named)
    control, pose, notes = search.control, search.pose, list(search.notes)
    up_axis, pelvis, ends = search.feet if search.feet else (None, None, ())
    if "pelvis" in joint_map:
        pelvis = sk.index(joint_map["pelvis"])
    world_rot, pos = pose.world_rot, pose.pos
    tips = _tips(sk, world_rot, pos, control)
    given = [sk.index(joint_map[f"{side}_ankle"]) for side in SIDES if f"{side}_ankle" in joint_map]
    if len(given) == 2:
        pelvis = _common_ancestor(sk, *given) if pelvis is None else pelvis
        if up_axis is None and pelvis is not None:  # the search failed: up is where the pelvis is above the ankles
            down = np.mean(pos[given], axis=0) - pos[pelvis]
            up_axis = int(np.argmax(np.abs(down)))
    legs, sides_from, problems = _legs(sk, pos, world_rot, tips, up_axis, pelvis, ends, joint_map)
    if set(joint_map) & _LEG_KEYS:
        # The map was given to fix the legs: legs it cannot make are the map's error, not a finding.
        if problems:
            raise StepcliError(f"joint map: {problems[0].replace('; ' + MAP_HINT, '')}")
        _check_roles(sk, pelvis, legs)
    if not legs and not problems:
        problems.append(f"cannot find the legs: no two joint chains hang down from one joint to the lowest "
                        f"joints, up along X, Y or Z, on frame 0, {POSE_FRAMES} more frames or the rest pose; "
                        f"{MAP_HINT}")
    if search.feet and not pose.in_motion and len(legs) == 2:
        # The rest pose's axes need not be the clip's: up is where the clip's frames put the pelvis over the ankles.
        up_axis = _up_from_frames(poses, pelvis, legs, up_axis)
    if forced is not None:
        up_axis = forced
    elif motion.declared_up is not None and up_axis is not None and up_axis != motion.declared_up:
        notes.append(f"the file declares {'XYZ'[motion.declared_up]} up, but the legs hang along "
                     f"{'XYZ'[up_axis]}: up is {'XYZ'[up_axis]}")
    leg_length = unit = scale = None
    if len(legs) == 2 and not problems:
        leg_length = float(np.mean([leg.length(motion.translations[0]) for leg in legs.values()]))
        if not leg_length > 0:
            problems.append("the legs have zero length")
        elif given_unit is not None:
            unit, scale = given_unit
        else:
            try:
                unit, scale, note = _unit_of(leg_length, legs, sk, motion.declared_metres_per_unit)
                notes += [note] if note else []
            except StepcliError as e:
                problems.append(str(e))
    arms = {side: _find_arm(sk, side, joint_map, pos, control) for side in SIDES}
    arms = arms if all(arms.values()) else {}
    head = _find_head(sk, joint_map, control)
    spine = _spine(sk, pelvis, arms, head) if pelvis is not None else ()
    return Survey(pelvis, legs, up_axis, leg_length, unit, scale, arms, spine, head,
                  tuple(sorted(control)), sides_from, tuple(problems), search.doubt, tuple(notes))


_LEG_KEYS = {"pelvis"} | {f"{side}_{part}" for side in SIDES for part in ("hip", "knee", "ankle", "toe")}


@dataclass(frozen=True)
class _Pose:
    """One pose the search looks at: world rotations (J, 4) and positions (J, 3),
    file units; ``in_motion`` when it is a frame of the clip (its world axes are
    the clip's), not the rest pose."""

    label: str
    world_rot: np.ndarray
    pos: np.ndarray
    in_motion: bool


class _Poses:
    """The poses the legs are looked for in, in order: frame 0; POSE_FRAMES more
    frames spread over the clip (a clip may start mid-kick, or in a pose its
    exporter got wrong); the rest pose (every joint at its OFFSET, no rotation:
    the skeleton as the file draws it). Each is computed when first asked for."""

    def __init__(self, motion):
        self.motion = motion
        spread = np.linspace(0, motion.num_frames - 1, POSE_FRAMES + 1).round().astype(int).tolist()
        self._frames = {frame: None for frame in sorted(set(spread))}
        self.first = self._frame(0)
        self._rest = None

    def _frame(self, frame) -> _Pose:
        if self._frames[frame] is None:
            sk, m = self.motion.skeleton, self.motion
            world_rot, pos = kinematics.forward(sk.parents, m.rotations[frame], m.translations[frame])
            self._frames[frame] = _Pose(f"on frame {frame}", world_rot, pos, True)
        return self._frames[frame]

    def frames(self):
        """Frame 0, then the frames spread over the clip."""
        for frame in self._frames:
            yield self._frame(frame)

    def rest(self) -> _Pose:
        if self._rest is None:
            sk = self.motion.skeleton
            world_rot, pos = kinematics.forward(sk.parents, np.tile(quat.IDENTITY, (sk.num_joints, 1)), sk.offsets)
            self._rest = _Pose("in the rest pose", world_rot, pos, False)
        return self._rest

    def __iter__(self):
        yield from self.frames()
        yield self.rest()


@dataclass(frozen=True)
class _Search:
    """What :func:`_search` found: the joints set aside, the pose the legs were
    found in (frame 0 when none), (up axis, pelvis, (tip, tip)) or None, the
    doubt (names and shape disagree) or None, and notes for ``inspect``."""

    control: frozenset
    pose: _Pose
    feet: tuple | None
    doubt: str | None
    notes: tuple


def _search(sk, poses, prefer, named) -> _Search:
    """Where the legs are (see :class:`_Search`).

    Control-rig nodes are set aside with everything below them, else only the
    nodes themselves (a ``HipsCtrl`` above the whole body), else none; at
    each, the poses are searched in order. Where the names say which joints
    the feet are (``named``), the legs found must run down to them: the first
    pose whose legs do is taken; if none does but some pose shows legs, those
    are reported with a doubt naming both, and the commands refuse them."""
    other, first_disagrees = None, False
    levels = _control_levels(sk)
    for control in levels:
        for pose in poses:
            feet = _feet(sk, pose.pos, _tips(sk, pose.world_rot, pose.pos, control), prefer)
            if not feet:
                continue
            if named is None or _agrees(sk, feet, named):
                notes = () if pose is poses.first else (
                    f"the legs were found {pose.label}: frame 0 shows "
                    + ("other limbs hanging than the names say" if first_disagrees else "no two legs hanging"),)
                return _Search(control, pose, feet, None, notes)
            first_disagrees |= pose is poses.first
            other = other or _Search(control, pose, feet, _doubt(sk, feet, named), ())
    return other or _Search(levels[-1], poses.first, None, None, ())


def _control_levels(sk) -> list:
    """The sets of joints to set aside, most first (see :func:`_search`)."""
    nodes = frozenset(j for j, n in enumerate(sk.names) if set(tokens(n)) & CONTROL_WORDS)
    levels = []
    for level in (_control_joints(sk), nodes, frozenset()):
        if level not in levels:
            levels.append(level)
    return levels


def _named_feet(sk) -> dict | None:
    """{side: the joints named as that side's ankle or foot}, outside control-rig
    nodes and toes; None unless both sides have some (then the names say nothing)."""
    out = {side: frozenset(j for j, n in enumerate(sk.names)
                           if side_of(n) == side and _has(n, ANKLE_WORDS | FOOT_WORDS)
                           and not _has(n, TOE_WORDS | CONTROL_WORDS)) for side in SIDES}
    return out if all(out.values()) else None


def _agrees(sk, found, named) -> bool:
    """Whether the two chains of ``found`` run down through a left and a right named foot joint."""
    _, pelvis, ends = found
    chains = [set(_path(sk, pelvis, tip)[1:]) for tip in ends]
    on = [[bool(chain & named[side]) for chain in chains] for side in SIDES]
    return (on[0][0] and on[1][1]) or (on[0][1] and on[1][0])


def _doubt(sk, found, named) -> str:
    """The one line saying where the shape and the names put the feet."""
    axis, pelvis, ends = found
    said = [min(named[side], key=lambda j: (_depth(sk, j), j)) for side in SIDES]
    return (f"names and shape disagree on the legs: the shape puts the feet at {quoted(sk.names[ends[0]])} and "
            f"{quoted(sk.names[ends[1]])}, hanging along {'XYZ'[axis]} from {quoted(sk.names[pelvis])}, but "
            f"the names put them at {quoted(sk.names[said[0]])} and {quoted(sk.names[said[1]])}; {MAP_HINT}")


def _up_from_frames(poses, pelvis, legs, fallback) -> int:
    """The axis along which the clip's frames put the pelvis highest above the ankles
    (on average over frame 0 and the frames spread over the clip), ``fallback``
    when along none it is above them by HANGING / 2 of a leg."""
    ankles = [leg.ankle for leg in legs.values()]
    down = np.mean([p.pos[pelvis] - np.mean(p.pos[ankles], axis=0) for p in poses.frames()], axis=0)
    axis = int(np.argmax(down))
    leg = np.mean([leg.length(poses.motion.skeleton.offsets) for leg in legs.values()])
    return axis if down[axis] > 0.5 * HANGING * leg else fallback


def _axis(up) -> int:
    if str(up).lower() not in ("x", "y", "z"):
        raise StepcliError(f"--up must be x, y or z, not '{up}'", 2)
    return "xyz".index(str(up).lower())


def _control_joints(sk) -> frozenset:
    """Control-rig nodes (named with a CONTROL_WORDS token) and every joint below them."""
    out = set()
    for j, (name, p) in enumerate(zip(sk.names, sk.parents)):
        if p in out or set(tokens(name)) & CONTROL_WORDS:
            out.add(j)
    return frozenset(out)


def _tips(sk, world_rot, pos, control) -> dict:
    """{leaf joint: (its world position, its End Site's or None)} for the joints
    outside ``control`` with no children outside it (see :func:`_tip_point`)."""
    kids = np.zeros(sk.num_joints, dtype=bool)
    for j, p in enumerate(sk.parents):
        if p >= 0 and j not in control:
            kids[p] = True
    out = {}
    for j in range(sk.num_joints):
        if j in control or kids[j]:
            continue
        site = sk.end_sites[j]
        end = None if site is None else pos[j] + quat.rotate(world_rot[j], np.asarray(site, float))
        out[j] = (pos[j], end)
    return out


def _tip_point(tip, axis) -> np.ndarray:
    """The lower of a tip's joint position and End Site along ``axis``."""
    joint, end = tip
    return joint if end is None or joint[axis] <= end[axis] else end


def _feet(sk, pos, tips, prefer=()):
    """(up axis, pelvis, (tip joint, tip joint)) of the best way up, or None.

    Along each axis: the pair of tips whose higher one is lowest, among pairs
    whose common ancestor has at least three joints (hip, knee, ankle) on each
    chain down to them and stands above each by HANGING of that chain's length
    (legs hang down; arms in a T-pose or a skeleton lying down do not). Pairs
    shorter than LEG_SHARE of the longest pair found along another axis are
    fingers or toes, not legs (a T-pose's fingers hang along the arms,
    straighter than any leg), and a pair with another tip lower than its own
    by more than BELOW_FEET of its chain is not the legs either (the arms
    hanging while a leg is raised: the other foot is lower). Of the rest, the
    first axis of ``prefer`` that has one wins, else the axis along which the
    chains hang straightest."""
    # Distance from the root along the hierarchy, so a path's length is a difference.
    along = np.zeros(sk.num_joints)
    for j, p in enumerate(sk.parents):
        if p >= 0:
            along[j] = along[p] + np.linalg.norm(pos[j] - pos[p])
    ancestors = {j: _ancestors(sk, j) for j in tips}
    above = {j: set(a) for j, a in ancestors.items()}
    found = []
    for axis in UP_ORDER:
        point = {j: _tip_point(t, axis) for j, t in tips.items()}
        height = {j: float(point[j][axis]) for j in tips}
        lowest = min(height.values(), default=0.0)
        reach = {j: along[j] + float(np.linalg.norm(point[j] - pos[j])) for j in tips}
        order = sorted(tips, key=lambda j: (height[j], j))[:LOWEST_TIPS]

        def hang(top, tip):
            length = reach[tip] - along[top]
            return (pos[top, axis] - height[tip]) / length if length > 0 else 0.0

        pair = None
        for k, high in enumerate(order):
            for low in order[:k]:
                top = next((a for a in ancestors[high] if a in above[low]), None)
                if top is None or min(ancestors[low].index(top), ancestors[high].index(top)) < 3:
                    continue
                if min(hang(top, low), hang(top, high)) >= HANGING:
                    pair = (top, low, high)
                    break
            if pair is not None:
                break
        if pair is None:
            continue
        top, low, high = pair
        if height[low] - lowest > BELOW_FEET * (reach[low] - along[top]):
            continue  # something else stands lower: arms hanging beside a raised leg, not the legs
        found.append((0.5 * (hang(top, low) + hang(top, high)), 0.5 * (reach[low] + reach[high]) - along[top],
                      axis, top, (low, high)))
    longest = max((f[1] for f in found), default=0.0)
    found = [f for f in found if f[1] >= LEG_SHARE * longest]
    best = next((f for a in prefer for f in found if f[2] == a), None)
    for f in found if best is None else ():
        if best is None or f[0] > best[0] + 1e-9:
            best = f
    return None if best is None else best[2:]


def _legs(sk, pos, world_rot, tips, up_axis, pelvis, ends, joint_map) -> tuple:
    """({side: Leg}, where the sides came from, [problems]): the legs on the
    chains from ``pelvis`` down to the two found tip joints ``ends`` (or down
    to the joint map's ankles), their parts where the map does not give them."""
    if up_axis is None or pelvis is None:
        return {}, None, []
    chains, found, problems = {}, {}, []
    for tip in ends:
        chain = _chain_to(sk, pos, tips, up_axis, pelvis, tip)
        if chain is None:
            return {}, None, [f"the joint map's pelvis '{sk.names[pelvis]}' is not above '{sk.names[tip]}'"]
        chains[tip] = chain
        try:
            found[tip] = _leg(sk, pos, tips, *chain, {})
        except LookupError as e:
            problems.append(f"{e}; {MAP_HINT}")
    sides, sides_from = _assign_sides(sk, pos, world_rot, found, up_axis) if len(found) == 2 else ({}, None)
    legs = {}
    for side in SIDES:
        leg_map = {part: joint_map.get(f"{side}_{part}") for part in ("hip", "knee", "ankle", "toe")}
        if leg_map["ankle"] is not None:
            chain = _chain_to(sk, pos, tips, up_axis, pelvis, sk.index(leg_map["ankle"]))
            if chain is None:
                problems.append(f"the pelvis '{sk.names[pelvis]}' is not above the {side} ankle "
                                f"'{leg_map['ankle']}' of the joint map")
                continue
            sides_from = "joint map"
        elif side in sides:
            chain = chains[sides[side]]
            if not any(leg_map.values()):
                legs[side] = found[sides[side]]
                continue
        else:
            continue
        try:
            legs[side] = _leg(sk, pos, tips, *chain, leg_map)
        except LookupError as e:
            problems.append(f"the {side} leg: {e}; {MAP_HINT}")
    if len(legs) == 1 and not problems:
        problems.append(f"cannot find the {[s for s in SIDES if s not in legs][0]} leg; {MAP_HINT}")
    return legs, sides_from, problems


def _check_roles(sk, pelvis, legs) -> None:
    """StepcliError when a joint has two roles among the pelvis and the legs' parts, the map's
    and those found around them (a hip mapped to the pelvis: each leg's IK would turn the body)."""
    roles = {pelvis: "the pelvis"}
    for side, leg in legs.items():
        for part in ("hip", "knee", "ankle", "toe"):
            joint = getattr(leg, part)
            if joint is None:
                continue
            if joint in roles:
                raise StepcliError(f"joint map: {quoted(sk.names[joint])} would be both {roles[joint]} and the "
                                   f"{side} {part}")
            roles[joint] = f"the {side} {part}"


def _chain_to(sk, pos, tips, up_axis, pelvis, joint):
    """(joints from ``pelvis`` down through ``joint`` to the lowest tip at or
    below it, that tip's point), or None when ``pelvis`` is not above ``joint``."""
    path = _path(sk, pelvis, joint)
    if path is None:
        return None
    below = [j for j in tips if _is_below(sk, j, joint)]
    if not below:
        return path, pos[joint]
    tip = min(below, key=lambda j: (_tip_point(tips[j], up_axis)[up_axis], j))
    return path + _path(sk, joint, tip)[1:], _tip_point(tips[tip], up_axis)


def _assign_sides(sk, pos, world_rot, legs, up_axis) -> tuple:
    """({"left": key, "right": key}, "names" or "geometry") for two legs {key: Leg}."""
    votes = {}
    for key, leg in legs.items():
        named = [side_of(sk.names[j]) for j in (leg.hip, *leg.thigh, leg.knee, *leg.shin, leg.ankle)]
        left, right = named.count("left"), named.count("right")
        votes[key] = None if left == right else ("left" if left > right else "right")
    if sorted(filter(None, votes.values())) == ["left", "right"]:
        return {side: key for key, side in votes.items()}, "names"
    # Left is up x forward; forward is the feet's mean heel-to-toe direction on the floor.
    up = np.eye(3)[up_axis]
    front = {k: toe_point(sk, leg, world_rot, pos) for k, leg in legs.items()}
    forward = sum(_unit(_flat(front[k] - pos[leg.ankle], up_axis)) for k, leg in legs.items() if front[k] is not None)
    left = np.cross(up, _unit(forward))
    a, b = legs
    across = (pos[legs[a].hip] + pos[legs[a].knee] - pos[legs[b].hip] - pos[legs[b].knee]) @ left
    return ({"left": a, "right": b} if across >= 0 else {"left": b, "right": a}), "geometry"


def toe_point(sk, leg, world_rot, world_pos) -> np.ndarray | None:
    """World point (3,) of a foot's front: the toe joint, else the ankle's End Site, else None.
    world_rot (J, 4), world_pos (J, 3): one pose."""
    if leg.toe is not None:
        return world_pos[leg.toe]
    site = sk.end_sites[leg.ankle]
    return None if site is None else world_pos[leg.ankle] + quat.rotate(world_rot[leg.ankle], np.asarray(site, float))


def _leg(sk, pos, tips, chain, tip, leg_map) -> Leg:
    """The Leg on ``chain`` (joints from the pelvis down to the foot's tip joint,
    pelvis first) ending at world point ``tip``; parts in ``leg_map`` are given.

    Lengths along the chain, not the first frame's pose, place the ankle and
    the knee, so a clip that starts mid-step or kneeling maps as one standing."""
    get = {part: None if leg_map.get(part) is None else sk.index(leg_map[part])
           for part in ("hip", "knee", "ankle", "toe")}
    # Path length from the pelvis to each chain joint, and on to the tip.
    along = np.cumsum([0.0] + [np.linalg.norm(pos[b] - pos[a]) for a, b in zip(chain[:-1], chain[1:])])
    total = along[-1] + np.linalg.norm(tip - pos[chain[-1]])
    # Joints still at the pelvis (zero offsets, CMU's LHipJoint) are not the hip.
    moved = [k for k in range(1, len(chain)) if along[k] > 1e-4 * total]
    if not moved:
        raise LookupError(f"the chain down to '{sk.names[chain[-1]]}' has no length")
    first = moved[0]

    def lower(k, share):  # joint k is more than ``share`` of the way from the hip to the tip
        return along[k] - along[first] > share * (total - along[first])

    ankle = get["ankle"]
    if ankle is None:
        names = [sk.names[j] for j in chain]
        named = [k for k in moved if _has(names[k], ANKLE_WORDS)] or \
            [k for k in moved if _has(names[k], FOOT_WORDS) and not _has(names[k], TOE_WORDS)]
        named = [k for k in named if lower(k, 0.5)]
        # Unnamed: the first joint from which the rest of the chain (the foot) is
        # short beside the leg above it: a foot is about a third of a leg.
        foot = [k for k in moved if total - along[k] < FOOT_SHARE * (along[k] - along[first])]
        ankle = chain[named[0] if named else foot[0] if foot else len(chain) - 1]
    above = chain[:chain.index(ankle)]
    if get["hip"] is not None:
        hip = get["hip"]
    else:
        knee0 = get["knee"] if get["knee"] is not None else _middle(sk, pos, above, chain[first], ankle)
        if knee0 is None:
            raise LookupError(f"the leg above '{sk.names[ankle]}' has no knee: a leg needs hip, knee and ankle joints")
        hip = _climb(sk, pos, knee0, stop=chain[first])
    knee = get["knee"] if get["knee"] is not None else _middle(sk, pos, above, hip, ankle)
    if knee is None or hip == knee:
        raise LookupError(f"the leg above '{sk.names[ankle]}' has no knee between hip '{sk.names[hip]}' and ankle")
    toe = get["toe"] if get["toe"] is not None else _toe(sk, pos, ankle, tips)
    thigh, shin = _path(sk, hip, knee), _path(sk, knee, ankle)
    if thigh is None or shin is None:
        raise LookupError(f"hip '{sk.names[hip]}', knee '{sk.names[knee]}' and ankle '{sk.names[ankle]}' "
                          f"are not one chain down the leg")
    if toe is not None and sk.parents[toe] != ankle:
        raise LookupError(f"the toe '{sk.names[toe]}' is not a child of the ankle '{sk.names[ankle]}'")
    return Leg(int(hip), int(knee), int(ankle), None if toe is None else int(toe),
               tuple(thigh[1:-1]), tuple(shin[1:-1]))


def _middle(sk, pos, chain, top, bottom):
    """The joint of ``chain`` strictly between ``top`` and ``bottom`` half way
    along the path (a knee-named one within its middle half first), or None."""
    if top is None or top not in chain:
        path = _path(sk, top, bottom) if top is not None else None
        if path is None:
            return None
    else:
        path = chain[chain.index(top):] + [bottom]
    inner = path[1:-1]
    if not inner:
        return None
    steps = [np.linalg.norm(pos[b] - pos[a]) for a, b in zip(path[:-1], path[1:])]
    along = np.cumsum([0.0] + steps)
    fraction = along / max(along[-1], 1e-12)
    named = [j for k, j in enumerate(inner, 1) if 0.25 <= fraction[k] <= 0.75 and _is_knee_name(sk.names[j])]
    if named:
        return named[0]
    return inner[int(np.argmin([abs(fraction[k] - 0.5) for k in range(1, len(path) - 1)]))]


def _climb(sk, pos, joint, stop, named: bool = False) -> int:
    """The top of the straight bone ending at ``joint``: from its parent up over
    joints on that bone's line (twist bones), never above ``stop``. With
    ``named`` a joint is passed over only if its name says it is a twist bone
    or the same part as the joint above it (arms: a T-posed collarbone is on
    the arm's line too)."""
    c = int(sk.parents[joint])
    while c != stop and sk.parents[c] >= 0:
        p = int(sk.parents[c])
        if not _on_line(pos[c], pos[p], pos[joint]):
            break
        if named and not (_words(sk.names[c]) & TWIST_WORDS or _words(sk.names[c]) == _words(sk.names[p])):
            break
        c = p
    return c


def _on_line(x, a, b) -> bool:
    """Whether point ``x`` lies on the segment a-b (within ON_LINE of its length)."""
    d = b - a
    length2 = float(d @ d)
    if length2 <= 0:
        return False
    t = float((x - a) @ d) / length2
    return -ON_LINE <= t <= 1 + ON_LINE and np.linalg.norm(x - (a + t * d)) <= ON_LINE * np.sqrt(length2)


def _toe(sk, pos, ankle, tips):
    """The ankle's child reaching farthest along the skeleton below it (toes, not
    a heel; a toe-named child first), or None."""
    def reach(c):
        return max(_length_below(sk, pos, ankle, j) + (0.0 if t[1] is None else np.linalg.norm(t[1] - t[0]))
                   for j, t in tips.items() if _is_below(sk, j, c))
    kids = [c for c in sk.children(ankle) if any(_is_below(sk, j, c) for j in tips)]
    named = [c for c in kids if _has(sk.names[c], TOE_WORDS)]
    pool = named or kids
    return max(pool, key=lambda c: (reach(c), -c)) if pool else None


def _length_below(sk, pos, top, joint) -> float:
    """Path length (file units, the first frame's positions) from ``top`` down to ``joint``."""
    path = _path(sk, top, joint)
    return float(sum(np.linalg.norm(pos[b] - pos[a]) for a, b in zip(path[:-1], path[1:])))


def _flat(v, up_axis) -> np.ndarray:
    out = np.array(v, dtype=float)
    out[..., up_axis] = 0.0
    return out


def _unit(v) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 1e-12 else v


# ---- units -----------------------------------------------------------------------------

def parse_units(units) -> tuple | None:
    """(name, metres per unit) of a --units value ("m", "dm", "cm", "mm", "in" or
    metres per unit as a number), None for None; StepcliError (exit 2) otherwise."""
    if units is None:
        return None
    if isinstance(units, str) and units in UNITS:
        return units, UNITS[units]
    try:
        scale = float(units)
    except (TypeError, ValueError):
        raise StepcliError(f"--units must be one of {', '.join(UNITS)} or metres per unit, not {quoted(units)}",
                           2) from None
    if not 0 < scale < float("inf"):
        raise StepcliError("--units must be a positive number of metres per unit", 2)
    problem = limits.check_units(scale)
    if problem:
        raise StepcliError(f"--units {problem}", 2)
    return "custom", scale


def _unit_of(leg_length, legs, sk, declared) -> tuple:
    """(unit name, metres per unit, note or None): the unit the file declares
    (``declared`` metres per unit, or None) when the legs are human in it, else
    the one the legs give (:func:`_infer_units`), with a note saying so."""
    if declared is None:
        return *_infer_units(leg_length, legs, sk), None
    metres = leg_length * declared
    if HUMAN_LEG_M[0] <= metres <= HUMAN_LEG_M[1]:
        name = next((n for n, s in UNITS.items() if abs(declared / s - 1.0) < 1e-6), "custom")
        return name, declared, None
    name, scale = _infer_units(leg_length, legs, sk)
    return name, scale, (f"the file declares {declared:g} m per unit, which makes the legs {metres:.3g} m long: "
                         f"the unit is {name} ({scale:g} m per unit), from the legs")


def _infer_units(leg_length, legs, sk) -> tuple:
    """(unit name, metres per unit) from the leg length (file units); see the module notes."""
    fits = [(abs(np.log(leg_length * s / TYPICAL_LEG_M)), name, s) for name, s in UNITS.items()
            if HUMAN_LEG_M[0] <= leg_length * s <= HUMAN_LEG_M[1]]
    if fits:
        _, name, scale = min(fits)
        return name, scale
    scale = TYPICAL_LEG_M / leg_length
    if INFERRED_UNIT_M[0] <= scale <= INFERRED_UNIT_M[1]:
        return "unknown", scale
    leg = legs["left"]
    raise StepcliError(
        f"cannot tell the unit: the legs ('{sk.names[leg.hip]}' to '{sk.names[leg.ankle]}') measure "
        f"{leg_length:.4g} units, a human leg ({HUMAN_LEG_M[0]}-{HUMAN_LEG_M[1]} m) in no unit from mm to m; "
        f"give --units ({', '.join(UNITS)} or metres per unit)")


# ---- joint maps --------------------------------------------------------------------------

def load_joint_map(path) -> dict:
    """Read a joint-map JSON file (docs/joint-map.md): an object of part to
    joint name (or null); unknown parts are an error naming them and the file.
    Only a regular file within the size limit is read (a FIFO would block,
    /dev/zero never end: :func:`stepcli.io.inputs.read_json`)."""
    try:
        data = inputs.read_json(path, "joint map")
    except ValueError as e:
        raise StepcliError(f"{path}: cannot read joint map: {e}") from None
    if not isinstance(data, dict) or not all(v is None or isinstance(v, str) for v in data.values()):
        raise StepcliError(f"{path}: a joint map is a JSON object of part -> joint name (or null)")
    try:
        return check_joint_map(data)
    except StepcliError as e:
        raise StepcliError(f"{path}: {e}") from None


def check_joint_map(joint_map: dict, skeleton=None) -> dict:
    """The map without null entries; StepcliError naming unknown parts, or joints
    ``skeleton`` (if given) lacks."""
    unknown = sorted(k for k in joint_map if k not in JOINT_MAP_KEYS)
    if unknown:
        raise StepcliError(f"unknown joint-map key(s) {', '.join(repr(k) for k in unknown)} "
                           f"(keys: {', '.join(JOINT_MAP_KEYS)})")
    out = {k: v for k, v in joint_map.items() if v is not None}
    roles = {}
    for key, joint in out.items():
        if joint in roles:
            raise StepcliError(f"joint map gives one joint two roles: {quoted(joint)} is both {roles[joint]} and {key}")
        roles[joint] = key
    if skeleton is not None:
        missing = sorted(v for v in out.values() if v not in skeleton.names)
        if missing:
            raise StepcliError("joint map names joints the skeleton lacks: " + ", ".join(repr(v) for v in missing))
    return out


def joint_map_of(sk, found: Survey) -> dict:
    """The joint map (all JOINT_MAP_KEYS, null where not found) of a survey."""
    name = lambda j: None if j is None else sk.names[j]  # noqa: E731
    out = {"pelvis": name(found.pelvis)}
    for side in SIDES:
        leg, arm = found.legs.get(side), found.arms.get(side)
        for part in ("hip", "knee", "ankle", "toe"):
            out[f"{side}_{part}"] = name(getattr(leg, part)) if leg else None
        for part in ("shoulder", "elbow", "wrist"):
            out[f"{side}_{part}"] = name(getattr(arm, part)) if arm else None
    out["head"] = name(found.head)
    return {k: out[k] for k in JOINT_MAP_KEYS}


# ---- arms, head, spine ---------------------------------------------------------------------

def _named(skeleton, words, side=None, control=frozenset()) -> list:
    """Joints whose name has one of ``words`` as a token, on ``side`` if given."""
    return [
        j for j, n in enumerate(skeleton.names)
        if j not in control and set(tokens(n)) & words and (side is None or side_of(n) == side)
    ]


def _find_arm(skeleton, side, joint_map, pos, control) -> Arm | None:
    """The arm on ``side``, found from the wrist (or, without hands, the elbow) upward;
    twist bones between the joints are passed over."""
    def get(part):
        key = f"{side}_{part}"
        return skeleton.index(joint_map[key]) if key in joint_map else None

    wrist, elbow = get("wrist"), get("elbow")
    if wrist is None and elbow is None:
        wrists = [j for j in _named(skeleton, WRIST_WORDS, side, control) if _depth(skeleton, j) >= 3]
        if wrists:
            wrist = min(wrists, key=lambda j: _depth(skeleton, j))
        else:
            elbows = [j for j in _named(skeleton, ELBOW_WORDS, side, control) if skeleton.end_sites[j] is not None]
            elbows += [
                j for j, n in enumerate(skeleton.names)
                if j not in control and {"lower", "arm"} <= set(tokens(n)) and side_of(n) == side
                and skeleton.end_sites[j] is not None
            ]
            if not elbows:
                return None
            elbow = min(elbows, key=lambda j: _depth(skeleton, j))
    if elbow is None:
        if skeleton.parents[wrist] < 0:
            return None
        elbow = _climb(skeleton, pos, wrist, stop=-1, named=True)
    shoulder = get("shoulder")
    if shoulder is None:
        shoulder = _climb(skeleton, pos, elbow, stop=-1, named=True) if skeleton.parents[elbow] >= 0 else -1
    if elbow < 0 or shoulder < 0:
        return None
    return Arm(shoulder, elbow, wrist)


def _find_head(skeleton, joint_map, control) -> int | None:
    if "head" in joint_map:
        return skeleton.index(joint_map["head"])
    heads = [j for j in _named(skeleton, HEAD_WORDS, control=control) if side_of(skeleton.names[j]) is None]
    return min(heads, key=lambda j: _depth(skeleton, j)) if heads else None


def _spine(skeleton, pelvis, arms, head) -> tuple:
    """Pelvis-to-chest joint path; the chest is where both shoulders (else the head) branch off."""
    if arms:
        top = _common_ancestor(skeleton, arms["left"].shoulder, arms["right"].shoulder)
    elif head is not None:
        top = int(skeleton.parents[head])
    else:
        return (pelvis,)
    if top is None:
        return (pelvis,)
    path = _ancestors(skeleton, top)
    if pelvis not in path:
        return (pelvis,)
    return tuple(reversed(path[: path.index(pelvis) + 1]))


# ---- hierarchy helpers -----------------------------------------------------------------------

def _depth(skeleton, j) -> int:
    d = 0
    while skeleton.parents[j] >= 0:
        j = skeleton.parents[j]
        d += 1
    return d


def _ancestors(skeleton, j) -> list:
    """``j`` and its ancestors, ``j`` first."""
    out = []
    while j >= 0:
        out.append(int(j))
        j = int(skeleton.parents[j])
    return out


def _path(skeleton, top, bottom) -> list | None:
    """Joints from ``top`` down to ``bottom`` (both included), or None if ``top`` is not above it."""
    up = _ancestors(skeleton, bottom)
    return None if top not in up else up[: up.index(top) + 1][::-1]


def _is_below(skeleton, j, top) -> bool:
    return top in _ancestors(skeleton, j)


def _common_ancestor(skeleton, a, b) -> int | None:
    up_a = _ancestors(skeleton, a)
    return next((j for j in _ancestors(skeleton, b) if j in up_a), None)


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
