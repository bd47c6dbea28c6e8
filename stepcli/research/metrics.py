"""What the evaluation measures on a transition, against the capture where there is one.

Every measure takes a clip that runs A up to I, the transition, then B from J
(``concat``), with ``window`` = (first, last) transition frames in it, so the
seams are measured on the frames the user would play. Positions are world
coordinates in file units; results are in centimetres, metres per second,
radians per second or plain ratios, as named.
"""

from dataclasses import dataclass

import numpy as np

from ..body import com as com_model
from ..body import kinematics, quat

ACCELERATION_SPAN_S = 1.0 / 30.0  # accelerations are second differences over this long


@dataclass(frozen=True)
class Trajectories:
    """World joint positions (F, J, 3), local rotations (F, J, 4), projected COM
    (F, 2) and the ankles and toe points (F, 3) of a clip, file units; frame time s."""

    world_pos: np.ndarray
    rotations: np.ndarray
    com: np.ndarray
    points: dict
    frame_time: float


def trajectories(motion, body) -> Trajectories:
    """The :class:`Trajectories` of a whole clip."""
    world_rot, world_pos = kinematics.motion_forward(motion)
    cmodel = com_model.segment_model(motion.skeleton, body)
    com = body.ground(com_model.from_world(cmodel, world_pos, world_rot))
    sites = kinematics.end_site_positions(motion, world_rot, world_pos)
    points = {}
    for side, leg in body.legs.items():
        points[f"{side}_ankle"] = world_pos[:, leg.ankle]
        toe = world_pos[:, leg.toe] if leg.toe is not None else sites.get(leg.ankle)
        if toe is not None:
            points[f"{side}_toe"] = toe
    return Trajectories(world_pos, motion.rotations, com, points, motion.frame_time)


def cm(value, body) -> float:
    return float(value) * body.metres_per_unit * 100.0


def rmse(a, b) -> float:
    """Root mean square distance between point sequences (F, D)."""
    return float(np.sqrt(np.mean(np.sum((np.asarray(a) - np.asarray(b)) ** 2, axis=-1))))


def speed(points, frame_time: float) -> np.ndarray:
    """(F,) speed of points (F, D), central differences."""
    return np.linalg.norm(np.gradient(points, frame_time, axis=0), axis=-1)


def correlation(a, b) -> float:
    """Pearson correlation; 0 where either side is constant."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.std() < 1e-12 or b.std() < 1e-12:
        return 0.0
    return float(np.corrcoef(a, b)[0, 1])


def peak_acceleration(points, window, frame_time: float) -> float:
    """Largest second difference (units/s^2) of points (F, D) on the frames of
    ``window`` (first, last), each using its neighbours (seams included), over
    ACCELERATION_SPAN_S (at least one frame: capture noise at high frame rates)."""
    k = max(1, int(round(ACCELERATION_SPAN_S / frame_time)))
    first, last = window
    lo, hi = max(first, k), min(last, len(points) - 1 - k)
    if hi < lo:
        return 0.0
    f = np.arange(lo, hi + 1)
    acc = (points[f + k] - 2.0 * points[f] + points[f - k]) / (k * frame_time) ** 2
    return float(np.linalg.norm(acc, axis=-1).max())


def angular_speed(rotations, frame_time: float) -> np.ndarray:
    """(F-1, J) angular speed of local rotations between successive frames, radians/s."""
    return quat.angle(quat.inv_mul(rotations[:-1], rotations[1:])) / frame_time


def seam_jumps(tr: Trajectories, window, body) -> dict:
    """Velocity jumps at the two seams: |velocity after - velocity before| at frames
    ``window`` = (first, last), for the projected COM, the pelvis, each foot (ankle) in
    m/s, and the largest joint angular velocity jump in radians/s. Keys "start", "end"."""
    out = {}
    m = body.metres_per_unit
    for name, frame in (("start", window[0]), ("end", window[1])):
        if frame < 1 or frame > len(tr.com) - 2:
            out[name] = None
            continue

        def jump(x):
            return float(np.linalg.norm((x[frame + 1] - 2.0 * x[frame] + x[frame - 1]) / tr.frame_time))

        root = tr.world_pos[:, body.pelvis]
        feet = [jump(tr.points[f"{side}_ankle"]) for side in body.legs]
        w_before = quat.to_scaled_angle_axis(quat.inv_mul(tr.rotations[frame - 1], tr.rotations[frame]))
        w_after = quat.to_scaled_angle_axis(quat.inv_mul(tr.rotations[frame], tr.rotations[frame + 1]))
        out[name] = {"com": jump(tr.com) * m, "root": jump(root) * m, "foot": max(feet) * m,
                     "joint": float(np.linalg.norm(w_after - w_before, axis=-1).max() / tr.frame_time)}
    return out


CLEARANCE_LEGS = 0.003  # a foot point this close to its lowest height in the window (leg lengths) is on the floor


def _down(tr: Trajectories, window, body, side: str, clearance_legs: float) -> dict:
    """Each of a foot's points (ankle, toe) over the window (F, 3) and whether it is on the
    floor (F,): within ``clearance_legs`` leg lengths of its lowest height in the window."""
    first, last = window
    points = {}
    for key in (f"{side}_ankle", f"{side}_toe"):
        if key in tr.points:
            p = tr.points[key][first:last + 1]
            height = p[:, body.up_axis]
            points[key] = (p, height <= height.min() + clearance_legs * body.leg_length)
    return points


def contact_slide(tr: Trajectories, window, body, side: str, clearance_legs: float = CLEARANCE_LEGS) -> float:
    """Largest floor-plane slide (file units) of a foot point while it is on the floor.

    Each of the foot's points (ankle, toe) counts while it is within
    ``clearance_legs`` leg lengths of its lowest height in the window; its slide
    is its largest floor distance from where it first was down. The foot's slide
    is the largest over its points, so a foot that pivots on its ball while the
    heel lifts does not count the heel, but a heel turning on the floor does."""
    worst = 0.0
    for p, down in _down(tr, window, body, side, clearance_legs).values():
        g = body.ground(p[down])
        worst = max(worst, float(np.linalg.norm(g - g[0], axis=-1).max()))
    return worst


def contact_rolls(tr: Trajectories, window, body, side: str, clearance_legs: float = CLEARANCE_LEGS) -> bool:
    """Whether the foot rolls between heel and ball over the window: a point on the floor
    (as :func:`contact_slide` counts it) at the first frame is off it at the last, or the
    other way. Such a foot must turn while a point is still within the contact height, so
    that point moves along the floor however the foot is pivoted."""
    return any(bool(down[0] != down[-1]) for _, down in _down(tr, window, body, side, clearance_legs).values())


SWING_PROGRESS = (0.25, 0.75)  # "during the swing": the middle half of the stepping ankle's travel along its chord


def pitch_deg(ankle, toe, body) -> np.ndarray:
    """(F,) the foot's pitch: the elevation of its ankle-to-toe line above the floor plane,
    degrees, positive toe up (ankle and toe (F, 3) world points)."""
    line = np.asarray(toe, float) - np.asarray(ankle, float)
    return np.degrees(np.arcsin(np.clip(line[:, body.up_axis] / np.maximum(np.linalg.norm(line, axis=-1), 1e-12),
                                        -1.0, 1.0)))


def knee_flexion_deg(world_pos, leg) -> np.ndarray:
    """(F,) the knee's flexion, degrees: the angle between the thigh (hip to knee) and the shin
    (knee to ankle), 0 for a straight leg (world positions (F, J, 3))."""
    thigh = world_pos[:, leg.knee] - world_pos[:, leg.hip]
    shin = world_pos[:, leg.ankle] - world_pos[:, leg.knee]
    cos = np.sum(thigh * shin, axis=-1) / np.maximum(np.linalg.norm(thigh, axis=-1) * np.linalg.norm(shin, axis=-1),
                                                      1e-12)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def swing(tr: Trajectories, window, body, side: str, toe_floor: float) -> dict:
    """What the stepping leg does over the frames ``window`` (first, last), the measures of a
    step rather than a shuffle:

    - ankle_lift_cm / toe_lift_cm: the point's peak height above the higher of its two ends;
    - pitch_change_deg: the range (largest less smallest) of the foot's pitch (:func:`pitch_deg`):
      heel-off and toe-off pitch it down, heel-strike up;
    - knee_flex_deg: the knee's peak flexion (:func:`knee_flexion_deg`) less the larger of its two
      ends', ``knee_ends_deg``;
    - toe_clearance_cm: the toe's lowest height during the swing, the frames where the ankle has
      covered SWING_PROGRESS of its floor chord (the heel-off before and the landing after keep
      it on the floor), above ``toe_floor`` (its grounded height, file units along up) or where
      the window's last frame puts it if that is lower (B's own pose); None without a toe point.
    """
    first, last = window
    frames = slice(first, last + 1)
    up = body.up_axis
    ankle = tr.points[f"{side}_ankle"][frames]
    toe = tr.points.get(f"{side}_toe")
    toe = None if toe is None else toe[frames]

    def lift(z):
        return cm(z.max() - max(z[0], z[-1]), body)

    flex = knee_flexion_deg(tr.world_pos[frames], body.legs[side])
    out = {"ankle_lift_cm": lift(ankle[:, up]), "knee_flex_deg": float(flex.max() - max(flex[0], flex[-1])),
           "knee_ends_deg": float(max(flex[0], flex[-1])),
           "toe_lift_cm": None, "pitch_change_deg": None, "toe_clearance_cm": None}
    if toe is None:
        return out
    pitch = pitch_deg(ankle, toe, body)
    ground = body.ground(ankle)
    chord = ground[-1] - ground[0]
    progress = (ground - ground[0]) @ chord / max(float(chord @ chord), 1e-12)
    during = (progress >= SWING_PROGRESS[0]) & (progress <= SWING_PROGRESS[1])
    out.update(toe_lift_cm=lift(toe[:, up]), pitch_change_deg=float(pitch.max() - pitch.min()),
               toe_clearance_cm=cm(toe[during, up].min() - min(toe_floor, toe[-1, up]), body) if during.any() else None)
    return out
