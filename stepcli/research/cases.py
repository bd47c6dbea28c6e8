"""The captured steps the model is fitted to and scored on, grouped for leave-one-subject-out.

A case is a step between two standing stances of one clip: the body stands,
the other foot stays down, and the double stance before lift-off and after
landing each last at least MIN_STANCE_S (the clip really stands there, as
A and B do in a transition). It is cut two ways (:func:`window`):

- protocol "a": A ends at the last double-stance frame before lift-off, B
  starts at the first frame after landing (the swing, with the foot and the
  COM already moving at both seams);
- protocol "b": A ends and B starts up to PAD_S inside the stances.

Every case belongs to a group: its LAFAN1 subject, or its whole source for
the others (Bandai, ReActIdle, CMU), so fitting and databases can leave one
group out and score only its cases. Frames are indices into the clip; lengths
in leg lengths unless named.
"""

import os
import re
from dataclasses import dataclass

import numpy as np

from .. import io
from ..body import contacts, kinematics
from ..body.skeleton import find_body

# Protocol (b): stance kept before lift-off and after landing, seconds; less than the
# database.MARGIN_S an example keeps, so an example always spans the window a cut asks of it.
PAD_S = 0.4
MIN_STANCE_S = 0.25    # double stance before and after a step, seconds: the clip stands there
MIN_STEP_LEGS = 0.1    # shorter "steps" are shuffles
MAX_STEP_LEGS = 1.0    # longer ones are strides, not steps between stances
MAX_SWING_S = 1.0
MIN_SWING_FRAMES = 3
SUPPORT_STILL_LEGS = 0.03  # the support ankle may wander this far over the protocol (b) window
# ... in the steps the shipped parameters are fitted on: CMU 131's steps between stances slide their
# support foot (its stylised walk) by more than SUPPORT_STILL_LEGS, and a pinned support foot matters
# to scoring a transition against a step, not to what its stepping foot shows.
SHIPPED_SUPPORT_STILL_LEGS = 0.1
PROTOCOLS = ("a", "b")
_SUBJECT = re.compile(r"subject(\d+)")


@dataclass(frozen=True)
class Clip:
    """A loaded capture: ``source`` "folder/file", its group, Motion and Body."""

    source: str
    group: str
    motion: object
    body: object


@dataclass(frozen=True)
class Case:
    """One captured step (frames of its clip): the stepping ``side``, lift-off
    (first frame off the floor), landing (first frame back), the double stances
    around it as (start, end) with end exclusive, and its length in leg lengths."""

    clip: Clip
    side: str
    lift_off: int
    landing: int
    stance_before: tuple
    stance_after: tuple
    distance: float

    @property
    def support(self) -> str:
        return "left" if self.side == "right" else "right"

    @property
    def name(self) -> str:
        return f"{self.clip.source}@{self.lift_off}"


def group_of(path) -> str:
    """``lafan1/subjectN`` for LAFAN1 files (from the file name), else the source folder."""
    path = os.fspath(path).replace(os.sep, "/")
    folder = os.path.basename(os.path.dirname(path)).lower()
    m = _SUBJECT.search(os.path.basename(path))
    return f"{folder}/subject{m.group(1)}" if folder == "lafan1" and m else folder


def load(paths) -> list:
    """Every capture at ``paths`` (sorted) as a :class:`Clip`."""
    out = []
    for path in sorted(str(p) for p in paths):
        motion = io.load(path)
        source = f"{os.path.basename(os.path.dirname(path))}/{os.path.basename(path)}"
        out.append(Clip(source, group_of(path), motion, find_body(motion)))
    return out


def window(case: Case, protocol: str) -> tuple:
    """(I, J): A's last frame and B's first frame for ``protocol`` "a" or "b"."""
    if protocol == "a":
        return case.lift_off - 1, case.landing
    pad = int(round(PAD_S / case.clip.motion.frame_time))
    return (max(case.stance_before[0], case.lift_off - pad),
            min(case.stance_after[1] - 1, case.landing + pad))


def cases_of(clip: Clip, support_still_legs: float = SUPPORT_STILL_LEGS) -> list:
    """The usable steps of one clip (see the module notes), in time order; the support ankle within
    ``support_still_legs`` leg lengths of where it starts over the protocol (b) window."""
    motion, body = clip.motion, clip.body
    ft = motion.frame_time
    points = contacts.foot_points(motion, body)
    _, world_pos = kinematics.motion_forward(motion)
    upright = contacts.standing(world_pos, body)
    out = []
    for step in contacts.find_steps(motion, body):
        distance = step.distance / body.leg_length
        swing = step.landing - step.lift_off
        stances = [(s[1] - s[0]) * ft for s in (step.stance_before, step.stance_after)]
        if not (MIN_STEP_LEGS <= distance <= MAX_STEP_LEGS and MIN_SWING_FRAMES <= swing
                and swing * ft <= MAX_SWING_S and min(stances) >= MIN_STANCE_S):
            continue
        case = Case(clip, step.side, step.lift_off, step.landing, step.stance_before, step.stance_after, distance)
        i, j = window(case, "b")
        if not (upright[i] and upright[j]):
            continue
        support = body.ground(points[case.support][i:j + 1, 0])
        if np.linalg.norm(support - support[0], axis=-1).max() > support_still_legs * body.leg_length:
            continue
        out.append(case)
    return out


def all_cases(clips, support_still_legs: float = SUPPORT_STILL_LEGS) -> list:
    """The cases of every clip (:func:`cases_of`), without repeats: a LAFAN1 excerpt file (``..._walk``,
    ``..._stand``) holds frames of its subject's longer take, and a step seen twice
    (the same stepping-ankle path to 1e-6 leg lengths) is kept once, from the first clip."""
    seen, out = set(), []
    for clip in clips:
        for case in cases_of(clip, support_still_legs):
            i, j = window(case, "a")
            _, pos = kinematics.forward(clip.motion.skeleton.parents, clip.motion.rotations[i:j + 1],
                                        clip.motion.translations[i:j + 1])
            ankle = pos[:, clip.body.legs[case.side].ankle] / clip.body.leg_length
            key = (clip.group, case.side, tuple(np.round(ankle - ankle[0], 6).ravel()))
            if key not in seen:
                seen.add(key)
                out.append(case)
    return out


def groups(cases) -> list:
    """The groups the cases belong to, sorted."""
    return sorted({c.clip.group for c in cases})


@dataclass(frozen=True)
class Pair:
    """An across-takes pair: A is ``a``'s clip up to the stance before its step,
    B is ``b``'s clip from the stance after its step; both step with one foot."""

    a: Case
    b: Case


def across_pairs(cases) -> list:
    """Each case's stance before, with the stance after a step of the same foot in
    the next clip (cyclically, in source order) of the same group and skeleton."""
    clips = sorted({c.clip.source: c.clip for c in cases}.values(), key=lambda c: c.source)
    by_clip = {c.source: [k for k in cases if k.clip.source == c.source] for c in clips}
    pairs = []
    for i, clip in enumerate(clips):
        for case in by_clip[clip.source]:
            for k in range(1, len(clips)):
                other = clips[(i + k) % len(clips)]
                if other.group != clip.group or not same_skeleton(clip.motion.skeleton, other.motion.skeleton):
                    continue
                match = [c for c in by_clip[other.source] if c.side == case.side]
                if match:
                    pairs.append(Pair(case, match[len(pairs) % len(match)]))
                    break
    return pairs


def same_skeleton(a, b) -> bool:
    """Same joints, hierarchy and bone lengths (within 1%; the root's offset is a position, not a bone)."""
    if a.names != b.names or not np.array_equal(a.parents, b.parents):
        return False
    bones_a, bones_b = (np.linalg.norm(s.offsets[s.parents >= 0], axis=-1) for s in (a, b))
    return bool(np.allclose(bones_a, bones_b, rtol=0.01, atol=1e-6))


SEQUENCE_STEPS = (2, 4)  # steps in a captured sequence between two stances (issue 24: 2-4-step sequences)
SEQUENCE_GAP_S = 0.25  # ... each landing followed by the next lift-off within this (a double stance, not a stance)
SEQUENCE_LEGS = (0.05, 1.2)  # ... each step this long (leg lengths)


@dataclass(frozen=True)
class Sequence:
    """Several steps in a row (:func:`sequences_of`): ``steps`` (body.contacts.Step, in order), standing
    at least MIN_STANCE_S before the first lift-off and after the last landing, each next foot lifting
    off within SEQUENCE_GAP_S of the last landing."""

    clip: Clip
    steps: tuple

    @property
    def name(self) -> str:
        return f"{self.clip.source}@{self.steps[0].lift_off}+{len(self.steps)}"


def sequences_of(clip: Clip) -> list:
    """The captured step sequences of one clip (see :class:`Sequence`), in time order."""
    motion, body = clip.motion, clip.body
    ft, L = motion.frame_time, body.leg_length
    steps = contacts.find_steps(motion, body)
    out, k = [], 0
    while k < len(steps):
        run = [steps[k]]
        while (k + len(run) < len(steps) and steps[k + len(run)].lift_off - run[-1].landing <= SEQUENCE_GAP_S / ft
               and steps[k + len(run)].stance_before[0] == run[-1].stance_after[0]):
            run.append(steps[k + len(run)])
        stances = [(s[1] - s[0]) * ft for s in (run[0].stance_before, run[-1].stance_after)]
        if (SEQUENCE_STEPS[0] <= len(run) <= SEQUENCE_STEPS[1] and min(stances) >= MIN_STANCE_S
                and all(SEQUENCE_LEGS[0] <= s.distance / L <= SEQUENCE_LEGS[1] for s in run)):
            out.append(Sequence(clip, tuple(run)))
        k += len(run)
    return out


def all_sequences(clips) -> list:
    """The sequences of every clip, without repeats (a LAFAN1 excerpt's, already seen in its longer take)."""
    seen, out = set(), []
    for clip in clips:
        for seq in sequences_of(clip):
            key = (clip.group, tuple((s.side, round(s.distance / clip.body.leg_length, 6)) for s in seq.steps))
            if key not in seen:
                seen.add(key)
                out.append(seq)
    return out
