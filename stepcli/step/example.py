"""Section 7: using a recorded step example in a transition.

The paper enriches each synthesised step with the nearest example from its
step database. The example gives:
- its timing t0..t3 (lift-off, landing), time-warped uniformly to the
  requested duration (or piecewise onto given lift-off and landing times);
- with the fitted model, its stepping-foot progress along the floor and its
  ankle's and toe's lifts over time (:mod:`stepcli.step.swing`: the heel-off,
  the clearance and the landing of a real step) and its COM progress along the
  path, replacing the idealised bell, pulses and three-phase profiles (the
  paper model keeps its Gaussian and pendulum).
Not its joint angles: lent to the blend as its reference, an example's upper
body made every held-out measure worse, the seams' joint velocity jumps four
times the model's (docs/database.md), so the blend's reference is B's end pose.

Times are seconds; lengths in each clip's file units unless normalised by
its leg length.
"""

from dataclasses import dataclass, replace

import numpy as np

from ..body import com as com_model
from ..body import kinematics

@dataclass(frozen=True)
class ExampleUse:
    """An example ready for the pipeline.

    motion: the example clip; body: its Body; timings: (t0, t1, t2, t3) seconds
    from its first frame; side: its stepping foot; info: what the report says
    about it (name, source, distance to the query ...).
    """

    motion: object
    body: object
    timings: tuple
    side: str
    info: dict


def warp(example: ExampleUse, duration: float, times: np.ndarray, timings=None) -> tuple:
    """(our timings t0..t3, example frame index (F,) for each of our ``times``).

    Without ``timings``, the example's t0..t3 scale uniformly onto [0, duration].
    With given (t0, t1, t2, t3), the warp is piecewise linear so the example's
    lift-off and landing fall on the given ones.
    """
    e0, e1, e2, e3 = example.timings
    scale = duration / (e3 - e0)
    ours = (0.0, (e1 - e0) * scale, (e2 - e0) * scale, duration) if timings is None else tuple(timings)
    index = np.interp(times, ours, (e0, e1, e2, e3)) / example.motion.frame_time
    return ours, index


def foot_progress(example: ExampleUse, index) -> np.ndarray:
    """The example's stepping-ankle progress along its floor chord (0..1, monotone) at example
    frame ``index`` (F,)."""
    body = example.body
    _, pos = kinematics.motion_forward(example.motion)
    ankle = body.ground(pos[:, body.legs[example.side].ankle])
    chord = ankle[-1] - ankle[0]
    along = np.clip((ankle - ankle[0]) @ chord / max(float(chord @ chord), 1e-18), 0.0, 1.0)
    along = np.maximum.accumulate(along)
    along = (along - along[0]) / max(along[-1] - along[0], 1e-12)
    return np.interp(index, np.arange(len(ankle)), along)


def com_progress(example: ExampleUse, index) -> np.ndarray:
    """Fraction (0..1, monotone) of the example's projected-COM path length covered at frame ``index``."""
    body = example.body
    ground = body.ground(com_model.positions(example.motion, body))
    steps = np.linalg.norm(np.diff(ground, axis=0), axis=-1)
    cum = np.concatenate([[0.0], np.cumsum(steps)])
    cum = cum / max(cum[-1], 1e-12)
    return np.interp(index, np.arange(len(cum)), cum)


def follow_foot(plan, example: ExampleUse, index, start, target, up_axis, times):
    """The foot plan (a :class:`~stepcli.step.foot.FootPlan`) with the example's progress along
    the floor chord in place of the bell; its heights stay the plan's (the swing model's, which
    takes the example's own lifts)."""
    progress = foot_progress(example, index)
    position = start + progress[:, None] * (target - start)
    position[:, up_axis] = plan.position[:, up_axis]
    ground = np.delete(target - start, up_axis)
    speed = np.gradient(progress * np.linalg.norm(ground), times)
    return replace(plan, position=position, speed=speed, progress=progress, source="example")


def follow_com(plan, example: ExampleUse, index, times):
    """The COM plan with the example's progress along the model's own path (the
    Bezier's, or the pendulum's) in place of the model's speed along it."""
    fraction = com_progress(example, index)
    steps = np.linalg.norm(np.diff(plan.position, axis=0), axis=-1)
    along = np.concatenate([[0.0], np.cumsum(steps)])
    distance = fraction * along[-1]
    position = np.stack([np.interp(distance, along, plan.position[:, k]) for k in range(2)], axis=-1)
    return replace(plan, position=position, speed=np.gradient(distance, times), source="example")
