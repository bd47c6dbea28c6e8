# SPDX-License-Identifier: GPL-3.0-or-later
"""The operator: Animation > Step Between Actions, in the Dope Sheet's and the NLA editor's menus.

It takes the active armature, action A with its frame I, action B with its frame J, the target,
the duration and the stepping foot (:class:`.plan.Request`), writes the action "A → B step" and B
carried, and lays out an NLA track of A, the step and B (:mod:`.nla`). The one-line summary and
the warnings go to Blender's report area; a failure is one line there, and the scene is as it was.
One undo step takes it all back.
"""

import bpy
from bpy.props import EnumProperty, FloatProperty, IntProperty, StringProperty

from stepcli.errors import StepcliError, one_line

from . import armature, nla
from .plan import Request, plan


def _actions(self, context, edit_text):
    return [a.name for a in context.blend_data.actions if edit_text.lower() in a.name.lower()]


def _empties(self, context, edit_text):
    return [o.name for o in context.blend_data.objects if o.type == "EMPTY" and edit_text.lower() in o.name.lower()]


class ANIM_OT_stepcli_step(bpy.types.Operator):
    """Make the character step from action A into action B (stepcli), and lay A, the step and B out on an NLA track"""

    bl_idname = "anim.stepcli_step"
    bl_label = "Step Between Actions"
    bl_options = {"REGISTER", "UNDO"}

    action_a: StringProperty(name="Action A", description="The action the character is in", search=_actions)
    frame_i: IntProperty(name="Frame I", description="A's frame the step starts from (default: A's last)")
    action_b: StringProperty(name="Action B", description="The action the character steps into", search=_actions)
    frame_j: IntProperty(name="Frame J", description="B's frame the step ends in (default: B's first)")
    target: EnumProperty(name="Target", description="Where the stepping foot lands", items=(
        ("B", "Where B Puts It", "The stepping foot lands where B has it"),
        ("CURSOR", "3D Cursor", "The stepping foot lands on the floor under the 3D cursor"),
        ("EMPTY", "Empty", "The stepping foot lands on the floor under an empty (the one named, else the selected "
                           "one)"),
    ))
    target_object: StringProperty(name="Empty", description="The target empty (blank: the selected one)",
                                  search=_empties)
    duration: FloatProperty(name="Duration", description="Seconds from A's frame I to B's frame J", default=0.8,
                            min=0.05, soft_max=3.0, unit="TIME_ABSOLUTE", subtype="TIME_ABSOLUTE")
    stepping_foot: EnumProperty(name="Stepping Foot", items=(
        ("auto", "Auto", "Chosen from how each foot would have to move"),
        ("left", "Left", ""), ("right", "Right", ""),
    ))
    joint_map: StringProperty(name="Joint Map", subtype="FILE_PATH",
                              description="A joint map JSON (stepcli inspect --joint-map-template), where the "
                                          "legs are not found from the skeleton")
    units: EnumProperty(name="Units", items=(
        ("INFER", "From the Legs", "The unit inferred from the leg length, as the command line does"),
        ("SCENE", "Scene", "The scene's unit scale times the armature object's scale"),
    ))

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == "ARMATURE" and obj.mode != "EDIT"

    def invoke(self, context, event):
        self.action_a = self.action_a or _active_action(context.active_object)
        return context.window_manager.invoke_props_dialog(self, width=360)

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        for action, frame in (("action_a", "frame_i"), ("action_b", "frame_j")):
            layout.prop_search(self, action, context.blend_data, "actions")
            row = layout.row()
            row.prop(self, frame)
            chosen = context.blend_data.actions.get(getattr(self, action))
            if chosen is not None and not self.properties.is_property_set(frame):
                first, last = armature.frames_of(chosen)
                row.label(text=f"default {last if frame == 'frame_i' else first}")
        layout.prop(self, "target")
        if self.target == "EMPTY":
            layout.prop(self, "target_object")
        for name in ("duration", "stepping_foot", "joint_map", "units"):
            layout.prop(self, name)

    def request(self, context) -> Request:
        given = self.properties.is_property_set
        return Request(action_a=self.action_a or _active_action(context.active_object), action_b=self.action_b,
                       frame_i=self.frame_i if given("frame_i") else None,
                       frame_j=self.frame_j if given("frame_j") else None,
                       target=self.target, target_object=self.target_object, duration=self.duration,
                       stepping_foot=self.stepping_foot,
                       joint_map=bpy.path.abspath(self.joint_map) if self.joint_map else "",
                       units=self.units)

    def execute(self, context):
        obj = context.active_object
        try:
            made = plan(context, obj, self.request(context))
            nla.lay_out(context.blend_data, obj, made)
        except StepcliError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        except Exception as e:  # a one-line report, never a traceback in the user's face
            self.report({"ERROR"}, one_line(f"stepcli: unexpected {type(e).__name__}: {e}"))
            return {"CANCELLED"}
        self.report({"INFO"}, made.summary)
        for warning in made.warnings:
            self.report({"WARNING"}, warning)
        return {"FINISHED"}


def _active_action(obj) -> str:
    """The name of the armature's active action, or ""."""
    adt = obj.animation_data if obj is not None else None
    return adt.action.name if adt is not None and adt.action is not None else ""


def menu(self, context):
    self.layout.separator()
    self.layout.operator_context = "INVOKE_DEFAULT"
    self.layout.operator(ANIM_OT_stepcli_step.bl_idname, text="Step Between Actions (stepcli)")


MENUS = ("DOPESHEET_MT_key", "NLA_MT_add")  # Dope Sheet > Key, NLA editor > Add
