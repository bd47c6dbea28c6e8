"""Section 7: the step database, examples of single steps from rest and the
nearest one to a desired step.

An example is a from-rest step with up to MARGIN_S of each double stance
around it, cut from a capture, or its left/right mirror image. Every position
describing it is in the support foot's facing frame at lift-off: origin the
support ankle on the floor, ``forward`` the support ankle->toe direction on
the floor, ``left`` = up x forward; given as (forward, left) both in file
units and in leg lengths (hip-to-ankle). Times are seconds from the example's
first frame: t0 = example start, t1 = lift-off (first frame the stepping foot
is off the floor), t2 = landing (first frame back in contact), t3 = example end.

The selection (:func:`select`) compares a query in leg lengths, built with
:func:`relative_target` in the same frame, with each example's target (the
stepping ankle on the example's last frame). How a database is stored in a
folder, built from captures and read back is :mod:`stepcli.db.store`; this
module does no file I/O (a loaded :class:`Database` reads its clips itself).
"""

from dataclasses import dataclass, field

import numpy as np

from ..body import com as com_model
from ..body import contacts, kinematics, quat
from ..body.skeleton import foot_heading, joint_map_of
from ..errors import StepcliError
from . import com_path, foot

MARGIN_S = 0.5  # seconds of double stance kept before lift-off and after landing
DEFAULT_MIN_DISTANCE = 0.1  # leg lengths
PAPER_FOOT_WIDTH = 0.08
ACTIVITY_WEIGHT = 1.0   # selection: leg lengths of score per leg length of an example's extra motion
DURATION_WEIGHT = 0.25  # selection: leg lengths of score per unit of |log(example duration / wanted)|


@dataclass(frozen=True)
class Example:
    """One step example as the index describes it (see the module notes for frames and units).

    name / file: stable name and its BVH file inside the database folder
        (a mirrored example names its original's file).
    source / source_frames: capture path as given to the build, and the
        example's (first, last) frames in it, inclusive.
    signature / names: :meth:`Skeleton.signature` and joint names of its skeleton.
    side: the stepping foot, "left" or "right" (mirrored examples count as theirs).
    relative_target / target: stepping ankle on the last frame, (forward, left),
        leg lengths / file units.
    relative_start / start: stepping ankle on the first frame, the same way.
    duration: seconds, t3 - t0. timings: (t0, t1, t2, t3) seconds.
    com_displacement / relative_com_displacement: ground COM, last frame minus
        first, (forward, left), file units / leg lengths.
    lean_deg: support ankle -> COM from vertical at lift-off, degrees.
    foot_width: w of the least-squares Gaussian (centre 0.5, peak 1) on the
        stepping ankle's peak-normalised speed over the swing window t1..t2.
    leg_length (file units), metres_per_unit, frame_time (seconds), mirrored.
    parts: ((part, joint name or None), ...): the joint map of the skeleton's parts as
        found on the whole source capture (a short cut may hide them from the search).
    activity: how far the example's joints move away from the naive blend of its own
        first and last frames, mean distance in leg lengths: what it would add to a
        transition beyond stepping (an arm swing, a push), which selection avoids.
    """

    name: str
    file: str
    source: str
    source_frames: tuple
    signature: str
    names: tuple
    side: str
    relative_target: tuple
    target: tuple
    relative_start: tuple
    start: tuple
    duration: float
    timings: tuple
    com_displacement: tuple
    relative_com_displacement: tuple
    lean_deg: float
    foot_width: float
    leg_length: float
    metres_per_unit: float
    frame_time: float
    mirrored: bool
    parts: tuple = ()
    activity: float = 0.0

    @property
    def support(self) -> str:
        return "right" if self.side == "left" else "left"

    @property
    def step_vector(self) -> np.ndarray:
        """(2,) stepping ankle displacement, first to last frame, leg lengths (forward, left)."""
        return np.subtract(self.relative_target, self.relative_start)

    @property
    def distance(self) -> float:
        """Step length in leg lengths (ground displacement of the stepping ankle)."""
        return float(np.linalg.norm(self.step_vector))


@dataclass(frozen=True)
class Database:
    """A loaded step database: its folder, the examples in index order, build
    settings (``joint_map``: the one it was built with, by which its examples'
    bodies are found; {} for none), and ``read(example) -> Motion``, the
    example's clip (mirrored for a mirrored example), which the storage layer supplies."""

    path: str
    examples: tuple
    min_distance: float
    mirror: bool
    licences: tuple
    read: object = field(default=None, compare=False, repr=False)
    joint_map: dict = field(default_factory=dict)


def support_frame(body, world_rot, world_pos, support_side, skeleton=None) -> tuple:
    """(origin, forward, left), each (3,) in world coordinates, of one pose's
    support-foot facing frame: the support ankle, and unit floor vectors
    (zero along up) ankle->toe and up x forward.

    world_rot (J, 4), world_pos (J, 3): world joint transforms, file units.
    ``skeleton`` is needed only when the foot has no toe joint (its End Site
    gives the direction).
    """
    if skeleton is None and body.legs[support_side].toe is None:
        raise StepcliError(f"the {support_side} foot has no toe joint: pass the skeleton to find its direction")
    heading = foot_heading(body, world_rot, world_pos, support_side, skeleton)
    forward = body.from_ground(heading, 0.0)
    # left = up x forward: its handedness follows the world's axes.
    left = np.cross(body.up, forward)
    return world_pos[body.legs[support_side].ankle], forward, left


def in_frame(frame: tuple, points: np.ndarray, vector: bool = False) -> np.ndarray:
    """World points (..., 3) as (..., 2) (forward, left) in ``frame``, file units;
    with ``vector`` they are displacements (the origin does not apply)."""
    origin, forward, left = frame
    d = points - (0.0 if vector else origin)
    return np.stack([d @ forward, d @ left], axis=-1)


def relative_target(body, world_rot, world_pos, support_side, point, skeleton=None) -> np.ndarray:
    """(2,) (forward, left) of world ``point`` (3,) in leg lengths, in the support
    foot's facing frame of the pose ``world_rot`` (J, 4), ``world_pos`` (J, 3).

    The frame the index uses, so a query built here compares with
    :attr:`Example.relative_target`. Pass ``skeleton`` for toe-less feet.
    """
    frame = support_frame(body, world_rot, world_pos, support_side, skeleton)
    return in_frame(frame, np.asarray(point, float)) / body.leg_length


# ---- what the index says about one example ----------------------------------------

def ankle_speed(world_pos: np.ndarray, body, side: str, frame_time: float) -> np.ndarray:
    """(F,) speed of a stepping ankle, file units/s (central differences, not smoothed)."""
    return np.linalg.norm(np.gradient(world_pos[:, body.legs[side].ankle], frame_time, axis=0), axis=-1)


def swing_profile(speed: np.ndarray, frame_time: float, timings) -> tuple:
    """(x, y): normalised time (t - t1) / (t2 - t1) on every frame and the speed
    divided by its peak over the swing window 0 <= x <= 1."""
    t = np.arange(len(speed)) * frame_time
    x = (t - timings[1]) / max(timings[2] - timings[1], 1e-9)
    inside = (x >= -1e-9) & (x <= 1 + 1e-9)
    peak = max(float(speed[inside].max()) if inside.any() else 0.0, 1e-12)
    return x, speed / peak


def fit_width(x: np.ndarray, y: np.ndarray) -> float:
    """Least-squares w of the paper's bell (:func:`stepcli.step.foot.gaussian`, centre 0.5) on samples with 0 <= x <= 1."""
    inside = (x >= -1e-9) & (x <= 1 + 1e-9)
    xs, ys = x[inside], y[inside]
    from scipy.optimize import minimize_scalar  # building a database only, not on the transition path

    result = minimize_scalar(lambda w: float(np.sum((ys - foot.gaussian(xs, 0.5, w)) ** 2)),
                             bounds=(0.01, 1.0), method="bounded", options={"xatol": 1e-6})
    return float(result.x)


def com_ground(motion, body, world_rot, world_pos) -> np.ndarray:
    """(F, 3) world COM (de Leva segment model), file units."""
    model = com_model.segment_model(motion.skeleton, body)
    return com_model.from_world(model, world_pos, world_rot)


def describe(motion, body, side: str, lift: int, landing: int) -> dict:
    """The index fields of an example clip whose stepping foot ``side`` lifts off
    at frame ``lift`` and lands at frame ``landing`` (frames of ``motion``)."""
    world_rot, world_pos = kinematics.motion_forward(motion)
    support = "right" if side == "left" else "left"
    dt = motion.frame_time
    L = body.leg_length
    frame = support_frame(body, world_rot[lift], world_pos[lift], support, motion.skeleton)
    ankle = world_pos[:, body.legs[side].ankle]
    target, start = in_frame(frame, ankle[-1]), in_frame(frame, ankle[0])
    com = com_ground(motion, body, world_rot, world_pos)
    com_shift = in_frame(frame, com[-1] - com[0], vector=True)
    _, lean = com_path.lean_slope(world_pos[lift, body.legs[support].ankle], com[lift], body.up_axis, 1.0, 1.0)
    timings = (0.0, lift * dt, landing * dt, (motion.num_frames - 1) * dt)
    x, y = swing_profile(ankle_speed(world_pos, body, side, dt), dt, timings)
    return {
        "signature": motion.skeleton.signature(),
        "names": tuple(motion.skeleton.names),
        "side": side,
        "relative_target": tuple(target / L),
        "target": tuple(target),
        "relative_start": tuple(start / L),
        "start": tuple(start),
        "duration": timings[3],
        "timings": timings,
        "com_displacement": tuple(com_shift),
        "relative_com_displacement": tuple(com_shift / L),
        "lean_deg": float(np.degrees(lean)),
        "foot_width": fit_width(x, y),
        "leg_length": L,
        "metres_per_unit": body.metres_per_unit,
        "frame_time": dt,
        "parts": tuple(joint_map_of(motion.skeleton, body).items()),
        "activity": activity(motion, world_pos) / L,
    }


def activity(motion, world_pos) -> float:
    """Mean distance (file units) of a clip's joints (world ``world_pos`` (F, J, 3)) from the
    naive blend of its first and last frames: its motion beyond going from one to the other."""
    w = np.linspace(0.0, 1.0, motion.num_frames)
    w = w * w * (3.0 - 2.0 * w)
    rot = quat.slerp(motion.rotations[:1], motion.rotations[-1:], w[:, None])
    trans = motion.translations[0] + w[:, None, None] * (motion.translations[-1] - motion.translations[0])
    _, blended = kinematics.forward(motion.skeleton.parents, rot, trans)
    return float(np.mean(np.linalg.norm(blended - world_pos, axis=-1)))


def cut_window(step, num_frames: int, frame_time: float) -> tuple:
    """(first, last) frames, inclusive, of the example around a step: up to
    MARGIN_S of each double stance, and at least one stance frame on each side."""
    margin = max(1, int(round(MARGIN_S / frame_time)))
    first = max(step.stance_before[0], step.lift_off - margin)
    last = min(step.stance_after[1] - 1, step.landing + margin, num_frames - 1)
    return first, last


def upright(motion, body) -> bool:
    """Whether the body stands (:func:`stepcli.body.contacts.standing`) on the first and last frames."""
    _, pos = kinematics.motion_forward(motion.frames([0, motion.num_frames - 1]))
    return bool(np.all(contacts.standing(pos, body)))


def select(db: Database, side: str, relative_target: np.ndarray, *, relative_start=None, duration=None,
           signature: str | None = None) -> tuple:
    """(Example, distance of its target, score): the example that best fits the step.

    The paper selects by the relative target alone; here the score adds how far the
    stepping foot's start is from the query's (the stance A is in), the example's
    activity (ACTIVITY_WEIGHT per leg length of motion beyond stepping), and, with a
    ``duration`` (seconds), DURATION_WEIGHT per unit of log duration ratio.
    side: the stepping foot wanted; only examples stepping with it count
    (mirrored ones included). relative_target / relative_start: (2,) (forward,
    left) leg lengths in the support foot's facing frame (:func:`relative_target`).
    signature: when some candidates have this skeleton signature, only those are
    considered. Ties go to the first by name.
    """
    if side not in ("left", "right"):
        raise StepcliError(f"stepping foot must be left or right, not '{side}'", 2)
    query = np.asarray(relative_target, float).reshape(2)
    candidates = [e for e in db.examples if e.side == side]
    if not candidates:
        raise StepcliError(f"{db.path}: the step database has no {side}-foot examples"
                           + ("" if db.mirror else " (build it with --mirror to add mirrored ones)"))
    same = [e for e in candidates if signature is not None and e.signature == signature]
    pool = same or candidates
    dist = [float(np.linalg.norm(np.subtract(e.relative_target, query))) for e in pool]
    score = []
    for e, d in zip(pool, dist):
        total = d + ACTIVITY_WEIGHT * e.activity
        if relative_start is not None:
            total += float(np.linalg.norm(np.subtract(e.relative_start, relative_start)))
        if duration is not None and duration > 0 and e.duration > 0:
            total += DURATION_WEIGHT * abs(float(np.log(e.duration / duration)))
        score.append(total)
    best = min(range(len(pool)), key=lambda k: (score[k], pool[k].name))
    return pool[best], dist[best], score[best]


def example_motion(db: Database, example: Example):
    """The example's clip as a Motion (see :attr:`Database.read`)."""
    return db.read(example)


def find(db: Database, name: str) -> Example:
    """The example called ``name``; StepcliError listing near names if none."""
    for e in db.examples:
        if e.name == name:
            return e
    near = [e.name for e in db.examples if name.lower() in e.name.lower()][:5]
    hint = f" (did you mean {', '.join(near)}?)" if near else ""
    raise StepcliError(f"{db.path}: no example named '{name}'{hint}", 2)
