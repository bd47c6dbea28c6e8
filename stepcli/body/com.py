"""Whole-body centre of mass from segment masses (de Leva 1996), on any skeleton.

Each segment's mass sits at a point on the line between two landmarks
(joint centres, End Sites, or points interpolated between them), at the
fraction de Leva gives; see docs/com.md for the table, how the segments map
onto BVH skeletons, and what happens when a skeleton lacks hands, toes, arms
or a head. Every such point is a fixed linear combination of world joint and
End Site positions, so the model reduces to one weight per joint and per End
Site: :func:`from_world` is a matrix product, cheap enough for the per-frame
optimiser, and translating a pose translates its COM exactly.

All positions are world coordinates in file units.
"""

from dataclasses import dataclass

import numpy as np

from . import kinematics, quat

# de Leva (1996), Table 4, adjusted Zatsiorsky-Seluyanov parameters. Mass in %
# of body mass; com as the fraction of the segment length from its first
# landmark; length in mm (only ratios of lengths are used). Columns: male, female.
DE_LEVA = {
    "head":      {"landmarks": "C7 - vertex",  "mass": (6.94, 6.68),   "com_from_vertex": (0.5002, 0.4841), "length": (242.9, 243.7)},
    "trunk":     {"landmarks": "C7 - MIDH",    "mass": (43.46, 42.57), "length": (603.3, 614.8)},
    "trunk_sjc": {"landmarks": "mid SJC - MIDH", "length": (515.5, 497.9)},
    "upper_trunk":  {"landmarks": "C7 - XYPH",   "mass": (15.96, 15.45), "com": (0.5066, 0.5050), "length": (242.1, 228.0)},
    "middle_trunk": {"landmarks": "XYPH - OMPH", "mass": (16.33, 14.65), "com": (0.4502, 0.4512), "length": (215.5, 205.3)},
    "lower_trunk":  {"landmarks": "OMPH - MIDH", "mass": (11.17, 12.47), "com": (0.6115, 0.4920), "length": (145.7, 181.5)},
    "upper_arm": {"landmarks": "SJC - EJC",    "mass": (2.71, 2.55),   "com": (0.5772, 0.5754)},
    "forearm":   {"landmarks": "EJC - WJC",    "mass": (1.62, 1.38),   "com": (0.4574, 0.4559), "length": (268.9, 264.3)},
    "hand":      {"landmarks": "WJC - MET3",   "mass": (0.61, 0.56),   "com": (0.7900, 0.7474), "length": (86.2, 78.0)},
    "thigh":     {"landmarks": "HJC - KJC",    "mass": (14.16, 14.78), "com": (0.4095, 0.3612)},
    "shank":     {"landmarks": "KJC - AJC",    "mass": (4.33, 4.81),   "com": (0.4395, 0.4352)},
    "foot":      {"landmarks": "heel - toe tip", "mass": (1.37, 1.29), "com": (0.4415, 0.4014)},
}
SEXES = ("male", "female", "average")
TRUNK_PARTS = ("upper_trunk", "middle_trunk", "lower_trunk")


@dataclass(frozen=True)
class SegmentModel:
    """A skeleton's COM as fixed weights on its joints and End Sites.

    joint_weights: (J,) weight of each world joint position.
    site_joints:   (K,) joint index of each End Site the model uses.
    site_offsets:  (K, 3) those End Sites' offsets in their joint's frame, file units.
    site_weights:  (K,) weight of each End Site's world position.
    segments:      ((name, mass %), ...) as placed, after any missing parts
                   were folded into others (for reports and tests).
    Weights sum to 1.
    """

    joint_weights: np.ndarray
    site_joints: np.ndarray
    site_offsets: np.ndarray
    site_weights: np.ndarray
    segments: tuple

    @property
    def needs_rotations(self) -> bool:
        """Whether :func:`from_world` needs world rotations (the model uses End Sites)."""
        return len(self.site_joints) > 0


def table(sex: str = "male") -> dict:
    """de Leva's values for one sex, or the mean of both ("average"): {segment: {key: float}}."""
    if sex not in SEXES:
        raise ValueError(f"sex must be one of {SEXES}, not {sex!r}")
    weights = {"male": (1.0, 0.0), "female": (0.0, 1.0), "average": (0.5, 0.5)}[sex]
    return {
        seg: {k: weights[0] * v[0] + weights[1] * v[1] for k, v in row.items() if k != "landmarks"}
        for seg, row in DE_LEVA.items()
    }


def trunk_fractions(t: dict) -> dict:
    """Where the three trunk parts' COMs and the head COM lie, as fractions of
    the mid-hip to mid-shoulder length measured from mid-hip.

    de Leva measures the trunk from C7; BVH skeletons have no C7 but always
    have shoulder joints, so C7 is placed on the trunk line the difference of
    de Leva's C7-MIDH and SJC-MIDH lengths above mid-shoulder.
    """
    full, to_sjc = t["trunk"]["length"], t["trunk_sjc"]["length"]
    out, from_c7 = {}, 0.0
    for part in TRUNK_PARTS:
        com_from_c7 = from_c7 + t[part]["com"] * t[part]["length"]
        out[part] = (full - com_from_c7) / to_sjc
        from_c7 += t[part]["length"]
    head_above_c7 = (1.0 - t["head"]["com_from_vertex"]) * t["head"]["length"]
    out["head"] = (full + head_above_c7) / to_sjc
    return out


def segment_model(skeleton, body, sex: str = "male") -> SegmentModel:
    """Build the COM weights for ``skeleton`` with its parts found in ``body``
    (a :class:`stepcli.body.skeleton.Body`); computed once per skeleton and body
    in a process (a batch's transitions share it)."""
    key = (skeleton.names, skeleton.parents.tobytes(), np.asarray(skeleton.offsets, float).tobytes(),
           tuple(None if e is None else tuple(e) for e in skeleton.end_sites), body.pelvis,
           tuple(body.legs.items()), tuple(body.arms.items()), tuple(body.spine), body.head, sex)
    if key not in _MODELS:
        if len(_MODELS) >= 64:
            _MODELS.clear()
        _MODELS[key] = _segment_model(skeleton, body, sex)
    return _MODELS[key]


_MODELS = {}


def _segment_model(skeleton, body, sex):
    t = table(sex)
    J = skeleton.num_joints
    rest = _rest_points(skeleton)
    # A landmark is a vector of weights over J joint positions then J End Site positions.
    basis = np.eye(2 * J)

    def joint(j):
        return basis[j]

    def site(j):
        return basis[J + j]

    def lerp(a, b, f):
        return (1.0 - f) * a + f * b

    placed = []  # (name, mass %, landmark)

    for side, leg in body.legs.items():
        hip, knee, ankle = joint(leg.hip), joint(leg.knee), joint(leg.ankle)
        placed.append((f"{side}_thigh", t["thigh"]["mass"], lerp(hip, knee, t["thigh"]["com"])))
        placed.append((f"{side}_shank", t["shank"]["mass"], lerp(knee, ankle, t["shank"]["com"])))
        tip = _foot_tip(skeleton, leg, joint, site)
        foot = ankle if tip is None else lerp(ankle, tip, t["foot"]["com"])
        placed.append((f"{side}_foot", t["foot"]["mass"], foot))

    mid_hip = 0.5 * (joint(body.legs["left"].hip) + joint(body.legs["right"].hip))
    if body.arms:
        top = 0.5 * (joint(body.arms["left"].shoulder) + joint(body.arms["right"].shoulder))
    else:
        top = joint(body.spine[-1])
    chain = [mid_hip] + [joint(j) for j in body.spine] + [top]
    at = _Polyline(chain, [c @ rest for c in chain])
    frac = trunk_fractions(t)
    for part in TRUNK_PARTS:
        placed.append((part, t[part]["mass"], at(frac[part])))
    upper = placed[-3][2]

    arm_mass = t["upper_arm"]["mass"] + t["forearm"]["mass"] + t["hand"]["mass"]
    if body.arms:
        beyond_wrist = t["hand"]["com"] * t["hand"]["length"] / t["forearm"]["length"]
        for side, arm in body.arms.items():
            shoulder, elbow = joint(arm.shoulder), joint(arm.elbow)
            wrist = site(arm.elbow) if arm.wrist is None else joint(arm.wrist)
            placed.append((f"{side}_upper_arm", t["upper_arm"]["mass"], lerp(shoulder, elbow, t["upper_arm"]["com"])))
            placed.append((f"{side}_forearm", t["forearm"]["mass"], lerp(elbow, wrist, t["forearm"]["com"])))
            # Hands are placed on the forearm line beyond the wrist: rigs give
            # them no length or a rig-specific one, and the wrist's bend moves
            # the whole-body COM by well under a millimetre.
            placed.append((f"{side}_hand", t["hand"]["mass"], lerp(elbow, wrist, 1.0 + beyond_wrist)))
    else:
        placed.append(("arms (on upper trunk)", 2 * arm_mass, upper))

    if body.head is not None:
        # The head COM lies a fixed fraction of the trunk length above
        # mid-shoulder, in the direction of the head joint.
        trunk_len = at.length
        h = joint(body.head)
        reach = np.linalg.norm((h - top) @ rest)
        scale = frac["head"] * trunk_len - trunk_len
        placed.append(("head", t["head"]["mass"], top + (scale / reach if reach > 0 else 0.0) * (h - top)))
    else:
        placed.append(("head (on upper trunk)", t["head"]["mass"], upper))

    total = sum(m for _, m, _ in placed)
    weights = sum(m * w for _, m, w in placed) / total
    sites = np.flatnonzero(np.abs(weights[J:]) > 0)
    return SegmentModel(
        joint_weights=weights[:J],
        site_joints=sites,
        site_offsets=np.array([skeleton.end_sites[j] for j in sites], dtype=float).reshape(-1, 3),
        site_weights=weights[J:][sites],
        segments=tuple((name, float(m)) for name, m, _ in placed),
    )


def from_world(model: SegmentModel, world_pos: np.ndarray, world_rot: np.ndarray | None = None) -> np.ndarray:
    """World COM (..., 3), file units, from world joint positions (..., J, 3).

    ``world_rot`` (..., J, 4), world joint rotations, is needed only when
    ``model.needs_rotations`` (skeletons whose wrists or toes are End Sites).
    """
    com = model.joint_weights @ world_pos
    if model.needs_rotations:
        if world_rot is None:
            raise ValueError("this skeleton's COM uses End Sites: pass world_rot too")
        sites = quat.rotate(world_rot[..., model.site_joints, :], model.site_offsets)
        com = com + model.site_weights @ (world_pos[..., model.site_joints, :] + sites)
    return com


def positions(motion, body, sex: str = "male") -> np.ndarray:
    """World COM of every frame of ``motion``, (F, 3), file units."""
    model = segment_model(motion.skeleton, body, sex)
    world_rot, world_pos = kinematics.motion_forward(motion)
    return from_world(model, world_pos, world_rot)


def _rest_points(skeleton) -> np.ndarray:
    """(2J, 3) rest-pose positions of the joints then their End Sites (a joint's own position where it has none)."""
    J = skeleton.num_joints
    pos = kinematics.forward(skeleton.parents, np.tile(quat.IDENTITY, (J, 1)), skeleton.offsets)[1]
    ends = np.array([np.zeros(3) if e is None else e for e in skeleton.end_sites], dtype=float)
    return np.concatenate([pos, pos + ends])


def _foot_tip(skeleton, leg, joint, site):
    """Landmark of the foot's front end: the toe joint, else the ankle's End Site, else None."""
    if leg.toe is not None:
        return joint(leg.toe)
    if skeleton.end_sites[leg.ankle] is not None and np.any(skeleton.end_sites[leg.ankle]):
        return site(leg.ankle)
    return None


class _Polyline:
    """Points at arc-length fractions along a chain of landmarks, as landmarks.

    ``chain`` are landmark vectors, ``rest`` their rest-pose positions; the
    fractions are fixed from the rest pose, so each point is a fixed linear
    combination of the chain's landmarks and follows the spine as it bends.
    Fractions outside [0, 1] extend the first or last piece.
    """

    def __init__(self, chain, rest):
        self.chain = chain
        pieces = [np.linalg.norm(b - a) for a, b in zip(rest[:-1], rest[1:])]
        self.cum = np.concatenate([[0.0], np.cumsum(pieces)])
        self.length = float(self.cum[-1])

    def __call__(self, fraction: float):
        s = fraction * self.length
        # The last piece of non-zero length that starts at or before s.
        usable = [i for i in range(len(self.chain) - 1) if self.cum[i + 1] > self.cum[i]]
        if not usable:
            return self.chain[0]
        i = max([i for i in usable if self.cum[i] <= s] or [usable[0]])
        f = (s - self.cum[i]) / (self.cum[i + 1] - self.cum[i])
        return (1.0 - f) * self.chain[i] + f * self.chain[i + 1]
