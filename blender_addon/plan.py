# SPDX-License-Identifier: GPL-3.0-or-later
"""The step between two actions, computed: nothing in the scene changes here (runs inside Blender).

The armature's actions A and B are read into Motions (:mod:`.armature`), mapped with the command
line's finder and joint map (``stepcli.api.body_of``), and ``stepcli.api.transition`` makes the
``--concat`` clip: A's frames before I, the step, B carried on from it. The step and B carried
become the channel values of two actions, keyed where they play: the step from A's frame I, B
carried from the step's last frame (its first frame is that frame, so the strips meet on one pose).
"""

from dataclasses import dataclass

import numpy as np

from stepcli import api, report
from stepcli.errors import UsageError, quoted

from . import armature

TARGETS = ("B", "CURSOR", "EMPTY")
UNITS = ("INFER", "SCENE")


@dataclass(frozen=True)
class Request:
    """What the operator was asked. frame_i / frame_j: scene frames of A and B (None: A's last,
    B's first). target: "B" (where B puts the stepping foot), "CURSOR" (the 3D cursor) or
    "EMPTY" (``target_object``, or the one selected empty). duration: seconds. stepping_foot:
    "auto", "left" or "right". joint_map: a JSON file path or "". units: "INFER" (from the leg
    length, as the command line does) or "SCENE" (the scene's unit scale times the armature
    object's scale)."""

    action_a: str
    action_b: str
    frame_i: int | None = None
    frame_j: int | None = None
    target: str = "B"
    target_object: str = ""
    duration: float = 0.8
    stepping_foot: str = "auto"
    joint_map: str = ""
    units: str = "INFER"


@dataclass(frozen=True)
class Plan:
    """What the operator writes. step / carried: {(bone, property): (F, n) values}
    (:func:`armature.basis_keys`) keyed from the scene frames step_first / carried_first;
    a_strip: (first, last) scene frames of A played before the step, or None;
    report: the transition's report (docs/report.md), summary its one line."""

    action_a: object
    action_b: object
    step: dict
    step_first: int
    carried: dict
    carried_first: int
    a_strip: tuple | None
    report: dict
    summary: str
    warnings: tuple

    @property
    def step_name(self) -> str:
        return f"{self.action_a.name} → {self.action_b.name} step"

    @property
    def carried_name(self) -> str:
        return f"{self.step_name}: {self.action_b.name} carried"


def plan(context, obj, request: Request) -> Plan:
    """The :class:`Plan` of ``request`` on the armature ``obj``; a StepcliError (one line) when it
    cannot be made."""
    if obj is None or obj.type != "ARMATURE":
        raise UsageError("select an armature (the active object is not one)")
    if obj.animation_data is not None and obj.animation_data.use_tweak_mode:
        raise UsageError(f"armature {quoted(obj.name)} is in NLA tweak mode: leave it first (Tab in the NLA editor)")
    if request.target not in TARGETS or request.units not in UNITS:
        raise UsageError(f"target must be one of {', '.join(TARGETS)} and units one of {', '.join(UNITS)}")
    action_a, action_b = (_action(context, name, label) for name, label in
                          ((request.action_a, "A"), (request.action_b, "B")))
    rig = armature.rig_of(obj)
    skeleton = rig.skeleton(armature.moving_bones(obj, (action_a, action_b)))
    seconds = armature.frame_time(context.scene)
    a, a_first = armature.motion_of(obj, action_a, rig, skeleton, seconds)
    b, b_first = armature.motion_of(obj, action_b, rig, skeleton, seconds)
    i = _frame(request.frame_i, a_first, a.num_frames, a_first + a.num_frames - 1, action_a, "I")
    j = _frame(request.frame_j, b_first, b.num_frames, b_first, action_b, "J")
    units = _units(context, obj) if request.units == "SCENE" else None
    body = api.body_of(a, request.joint_map or None, None, units, source=f"action {quoted(action_a.name)}")
    target = _target(context, obj, request, body)
    clip, rep = api.transition(a, b, body=body, from_frame=i, to_frame=j, target=target, duration=request.duration,
                               stepping_foot=request.stepping_foot, concat=True, db=None)
    rep["inputs"] = {"armature": obj.name, "a": action_a.name, "b": action_b.name, "frame_i": a_first + i,
                     "frame_j": b_first + j, "target": request.target, "duration": request.duration,
                     "stepping_foot": request.stepping_foot, "joint_map": request.joint_map or None,
                     "units": units}
    rep["warnings"] += list(_constrained(obj))
    joined = rep["concat"]
    first, count = joined["transition_first_frame"], joined["transition_frames"]
    step_first = a_first + i
    return Plan(
        action_a=action_a, action_b=action_b,
        step=armature.basis_keys(clip.frames(slice(first, first + count)), rig), step_first=step_first,
        carried=armature.basis_keys(clip.frames(slice(first + count - 1, None)), rig),
        carried_first=step_first + count - 1,
        a_strip=(a_first, step_first) if i > 0 else None,
        report=rep, summary=api.one_line_summary(rep), warnings=tuple(rep["warnings"]),
    )


def _constrained(obj) -> tuple:
    """A warning when bones have constraints: what they add to the pose is not in the actions read."""
    bones = [b.name for b in obj.pose.bones if any(c.enabled and c.influence > 0 for c in b.constraints)]
    if not bones:
        return ()
    return (f"{len(bones)} bone(s) have constraints ({', '.join(bones[:3])}{', ...' if len(bones) > 3 else ''}): "
            f"the step is made from the actions' keys, without what the constraints add",)


def report_text(rep: dict) -> str:
    """The report as the command line's ``--report`` writes it."""
    return report.dumps(rep)


def _action(context, name: str, label: str):
    if not name:
        raise UsageError(f"choose action {label}")
    action = context.blend_data.actions.get(name)
    if action is None:
        raise UsageError(f"action {label}: there is no action {quoted(name)}")
    return action


def _frame(frame, first: int, count: int, default: int, action, label: str) -> int:
    """A scene frame of an action as an index into its Motion; UsageError naming the action's frames."""
    frame = default if frame is None else int(frame)
    if not first <= frame < first + count:
        raise UsageError(f"action {quoted(action.name)}: frame {label} = {frame} is outside its frames "
                         f"{first}-{first + count - 1}")
    return frame - first


def _units(context, obj) -> float:
    """Metres per armature unit: the scene's unit scale times the armature object's (uniform) scale."""
    scale = np.asarray(obj.matrix_world.to_scale())
    if np.ptp(scale) > 1e-6 * np.abs(scale).max():
        raise UsageError(f"armature {quoted(obj.name)} is scaled unevenly {tuple(round(float(s), 6) for s in scale)}: "
                         f"give units INFER, or apply its scale")
    return float(context.scene.unit_settings.scale_length * scale[0])


def _target(context, obj, request: Request, body):
    """The stepping foot's floor point in armature space (the body's floor axes), or None for B's own."""
    if request.target == "B":
        return None
    if request.target == "CURSOR":
        point = context.scene.cursor.location
    else:
        point = _empty(context, request.target_object).matrix_world.translation
    local = np.asarray(obj.matrix_world.inverted() @ point)
    return tuple(float(v) for v in body.ground(local))


def _empty(context, name: str):
    """The target empty: the one named, else the one selected."""
    if name:
        found = context.blend_data.objects.get(name)
        if found is None or found.type != "EMPTY":
            raise UsageError(f"target: there is no empty {quoted(name)}")
        return found
    chosen = [o for o in context.selected_objects if o.type == "EMPTY"]
    if len(chosen) != 1:
        raise UsageError(f"target EMPTY: select one empty ({len(chosen)} selected)")
    return chosen[0]

