# SPDX-License-Identifier: GPL-3.0-or-later
"""A plan written into the scene: the step's action, B carried, and an NLA track of A, the step and B.

The strips meet on shared poses, so the track plays the ``--concat`` clip frame for frame: A up
to its frame I, the step from frame I (its first pose is A's at I), B carried from the step's
last frame (its first pose is that one). The armature's active action is cleared so the track
plays. The two actions carry a mark (custom properties) naming the step they belong to; running
the step again replaces them and their track, so a second run leaves what the first did.
"""

from . import armature
from .plan import Plan, report_text

MARK = "stepcli_step"  # custom property: the step an action was made for (its full name)
ROLE = "stepcli_role"  # "step" or "carried"
REPORT = "stepcli_report"  # the report, as --report writes it
SUMMARY = "stepcli_summary"  # its one-line summary


def lay_out(blend_data, obj, plan: Plan) -> tuple:
    """Write ``plan`` for the armature ``obj``; returns (step action, B carried action, NLA track).

    The new actions are written first and removed again if that fails, so a failure there leaves
    the scene as it was; then the previous run's actions (their users moved to the new ones) and
    track give way."""
    previous = {role: marked(blend_data, plan.step_name, role) for role in ("step", "carried")}
    made = []
    try:
        for role, keys, first in (("step", plan.step, plan.step_first), ("carried", plan.carried, plan.carried_first)):
            action = blend_data.actions.new(f"{plan.step_name} {role} (writing)")
            made.append(action)
            armature.write_action(action, obj, keys, first)
            action[MARK], action[ROLE] = plan.step_name, role
            action[SUMMARY], action[REPORT] = plan.summary, report_text(plan.report)
    except BaseException:
        for action in made:
            blend_data.actions.remove(action)
        raise
    step, carried = made
    adt = obj.animation_data_create()
    for new, name in ((step, plan.step_name), (carried, plan.carried_name)):
        for old in previous[new[ROLE]]:
            _remove_tracks(adt, old)
            old.user_remap(new)
            blend_data.actions.remove(old)
        new.name = name
    track = adt.nla_tracks.new()
    track.name = plan.step_name
    if plan.a_strip is not None:
        _strip(track, plan.action_a, obj, *plan.a_strip)
    _strip(track, step, obj, *armature.frames_of(step))
    first_b, last_b = armature.frames_of(carried)
    if last_b > first_b:  # B has frames after J
        _strip(track, carried, obj, first_b, last_b)
    adt.action = None
    return step, carried, track


def marked(blend_data, step_name: str, role: str) -> list:
    """The actions a run of the step ``step_name`` made in ``role``."""
    return [a for a in blend_data.actions if a.get(MARK) == step_name and a.get(ROLE) == role]


def _remove_tracks(adt, action) -> None:
    """Remove the NLA tracks that play ``action`` (a previous run's)."""
    for track in list(adt.nla_tracks):
        if any(strip.action == action for strip in track.strips):
            adt.nla_tracks.remove(track)


def _strip(track, action, obj, first: int, last: int):
    """A strip of ``action``'s frames first..last, played where they are keyed."""
    strip = track.strips.new(action.name, first, action)
    if hasattr(strip, "action_slot"):
        strip.action_slot = armature.slot_for(action, obj)
    strip.action_frame_start, strip.action_frame_end = first, last
    strip.frame_start, strip.frame_end = first, last
    strip.extrapolation = "HOLD_FORWARD" if len(track.strips) > 1 else "HOLD"
    return strip
