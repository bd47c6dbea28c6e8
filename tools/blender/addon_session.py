"""Drive the stepcli extension in headless Blender, as an animator would (run inside Blender's python).

Usage (with bpy importable, e.g. .venv-blender/bin/python; tools/blender_addon.py runs both):

    python addon_session.py prepare SETUP.json OUT_DIR
    python addon_session.py run OUT_DIR/scene.blend EXTENSION.zip REQUEST.json OUT.json

``prepare`` imports BVH captures with Blender's BVH importer (SETUP: {"a": path, "a_frames": [first,
last] or null, "b": ..., "b_frames": ..., "scale": global scale}), makes actions A and B of the cuts
(keys outside them deleted; a second file is imported onto its own armature and its action kept
for the first's, the bone names being the same), exports each as BVH with Blender's BVH exporter
(OUT_DIR/a.bvh, b.bvh: what the command line is run on) and saves the scene (OUT_DIR/scene.blend,
A the armature's active action). It prints {"a": [first, last], "b": [first, last], "frame_time"}.

``run`` installs the extension from its zip (into the user folder BLENDER_USER_RESOURCES names: give
a fresh one), opens the scene and runs the operator (REQUEST: {"frame_i", "frame_j", "cursor":
[x, y, z] or null, "duration", "stepping_foot"}): first the requests that must fail (each must
leave the scene as it was), then once with undo (one undo must restore the scene), once with the
target where B puts the foot, the scene's units and A's defaults (the active action, its last
frame), then twice (the second run must give the first's
action), then with the target on a selected empty at the cursor.
OUT.json: the step action's and the NLA track's bone heads per frame (Blender's world; the
armature object stands at the origin unscaled), B's own, the track's strips, the report, and
the Motions the extension reads from A and B.
"""

import hashlib
import json
import sys

import bpy
from bpy_extras import anim_utils

OPERATOR = "stepcli_step"


def prepare(setup_path, out_dir):
    with open(setup_path) as f:
        setup = json.load(f)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    obj, take = _import(setup["a"], setup["scale"])
    if setup["b"] == setup["a"]:
        second = take
    else:
        other, second = _import(setup["b"], setup["scale"])
        bpy.data.objects.remove(other)
    cuts = {}
    for label, source in (("A", take), ("B", second)):
        action = source.copy()
        action.name = label
        action.use_fake_user = True  # kept in the saved file while no strip or object uses it
        cuts[label] = _cut(action, obj, setup[f"{label.lower()}_frames"])
        _play(obj, action)
        first, last = cuts[label]
        bpy.context.view_layer.objects.active = obj
        bpy.ops.export_anim.bvh(filepath=f"{out_dir}/{label.lower()}.bvh", frame_start=first, frame_end=last,
                                rotate_mode="NATIVE", root_transform_only=False)
    for action in {take.name: take, second.name: second}.values():
        bpy.data.actions.remove(action)
    _play(obj, bpy.data.actions["A"])
    bpy.ops.wm.save_as_mainfile(filepath=f"{out_dir}/scene.blend")
    scene = bpy.context.scene
    print(json.dumps({"a": cuts["A"], "b": cuts["B"], "frame_time": scene.render.fps_base / scene.render.fps}))


def _import(path, scale):
    bpy.ops.import_anim.bvh(filepath=path, global_scale=scale, update_scene_fps=True, update_scene_duration=True)
    obj = bpy.context.object
    return obj, obj.animation_data.action


def _cut(action, obj, frames):
    """Delete ``action``'s keys outside ``frames`` (first, last; None: keep all); its range then."""
    if frames is not None:
        first, last = frames
        for fc in _fcurves(action, obj):
            for point in reversed(fc.keyframe_points):
                if not first <= point.co[0] <= last:
                    fc.keyframe_points.remove(point, fast=True)
            fc.update()
    start, end = action.frame_range
    return [int(round(start)), int(round(end))]


def _fcurves(action, obj):
    """The action's F-curves for the armature: its first slot's (Blender 4.4+), or its own list."""
    if not hasattr(action, "slots"):
        return action.fcurves
    return anim_utils.action_get_channelbag_for_slot(action, action.slots[0]).fcurves


def _new_fcurve(action, obj, path, index, group):
    curves = _fcurves(action, obj)
    return curves.new(path, index=index, **{"group_name" if hasattr(action, "slots") else "action_group": group})


def _play(obj, action):
    """Make ``action`` the armature's active action (or none, so its NLA plays)."""
    adt = obj.animation_data_create()
    adt.action = action
    if action is not None and hasattr(action, "slots"):
        adt.action_slot = action.slots[0]


def run(blend, extension, request_path, out_path):
    with open(request_path) as f:
        request = json.load(f)
    _install(extension)
    bpy.ops.wm.open_mainfile(filepath=blend, load_ui=False)
    name = [o.name for o in bpy.data.objects if o.type == "ARMATURE"][0]
    obj = bpy.data.objects[name]
    bpy.context.view_layer.objects.active = obj
    scene = bpy.context.scene
    scene.cursor.location = request["cursor"] if request["cursor"] is not None else (0.0, 0.0, 0.0)
    asked = {"action_a": "A", "action_b": "B", "frame_i": request["frame_i"], "frame_j": request["frame_j"],
             "target": "B" if request["cursor"] is None else "CURSOR", "duration": request["duration"],
             "stepping_foot": request["stepping_foot"]}
    out = {"failures": [], "names": [b.name for b in obj.pose.bones], "blender": bpy.app.version_string,
           "menus": {name: [f"{f.__module__}.{f.__name__}" for f in getattr(bpy.types, name).draw._draw_funcs]
                     for name in ("DOPESHEET_MT_key", "NLA_MT_add")}}

    from bl_ext.user_default.stepcli_step import armature

    rig = armature.rig_of(obj)
    skeleton = rig.skeleton(armature.moving_bones(obj, [bpy.data.actions["A"], bpy.data.actions["B"]]))
    for label in ("A", "B"):
        motion, _ = armature.motion_of(obj, bpy.data.actions[label], rig, skeleton, armature.frame_time(scene))
        out[f"motion_{label.lower()}"] = {"names": list(skeleton.names), "parents": skeleton.parents.tolist(),
                                          "offsets": skeleton.offsets.tolist(),
                                          "channels": [list(c) for c in skeleton.channels],
                                          "rotations": motion.rotations.tolist(),
                                          "translations": motion.translations.tolist(),
                                          "frame_time": motion.frame_time}
    bpy.data.actions.new("no bones").use_fake_user = True  # requests that must fail: an action of no bone ...
    scaled = bpy.data.actions["B"].copy()  # ... and one with a scaled bone
    scaled.name = "scaled"
    bone = obj.pose.bones[1]
    curve = _new_fcurve(scaled, obj, f'pose.bones["{bone.name}"].scale', 0, bone.name)
    curve.keyframe_points.insert(int(scaled.frame_range[0]) + 1, 1.1)
    before = digest(obj)
    for change in ({"frame_i": 100000}, {"target": "EMPTY"}, {"joint_map": "/nonexistent/map.json"},
                   {"action_b": "no such action"}, {"action_b": "no bones"}, {"action_b": "scaled"}):
        message = _fails(dict(asked, **change))
        out["failures"].append({"change": change, "message": message, "unchanged": digest(obj) == before})

    bpy.ops.ed.undo_push(message="before the step")  # background Blender starts its undo stack only when asked
    getattr(bpy.ops.anim, OPERATOR)("EXEC_DEFAULT", True, **asked)
    changed = digest(obj) != before
    bpy.ops.ed.undo()
    obj, scene = bpy.data.objects[name], bpy.context.scene  # undo reloads the data: old references are gone
    out["undo"] = {"changed": changed, "restored": digest(obj) == before}

    defaults = {k: v for k, v in asked.items() if k not in ("action_a", "frame_i")}  # A: the active action, its last
    getattr(bpy.ops.anim, OPERATOR)("EXEC_DEFAULT", **dict(defaults, target="B", units="SCENE"))
    out["where_b_puts_it"] = json.loads([a for a in bpy.data.actions if a.get("stepcli_role") == "step"][0]
                                        ["stepcli_report"])
    runs = []
    for ask in (asked, asked, dict(asked, target="EMPTY")):
        if ask["target"] == "EMPTY":
            empty = bpy.data.objects.new("target", None)
            scene.collection.objects.link(empty)
            empty.location = scene.cursor.location
            empty.select_set(True)
            bpy.context.view_layer.objects.active = obj
        getattr(bpy.ops.anim, OPERATOR)("EXEC_DEFAULT", **ask)
        step = [a for a in bpy.data.actions if a.get("stepcli_role") == "step"]
        runs.append({"actions": len(step), "keys": _keys(step[0], obj) if len(step) == 1 else None,
                     "tracks": len(obj.animation_data.nla_tracks)})
    out["runs"] = [{"actions": r["actions"], "tracks": r["tracks"], "same_as_first": r["keys"] == runs[0]["keys"]}
                   for r in runs]

    step = [a for a in bpy.data.actions if a.get("stepcli_role") == "step"][0]
    out["step_action"] = step.name
    out["report"] = json.loads(step["stepcli_report"])
    out["summary"] = step["stepcli_summary"]
    out["active_action"] = None if obj.animation_data.action is None else obj.animation_data.action.name
    out["tracks"] = [{"name": t.name, "strips": [
        {"name": s.name, "action": s.action.name, "frame_start": s.frame_start, "frame_end": s.frame_end,
         "action_frame_start": s.action_frame_start, "action_frame_end": s.action_frame_end,
         "extrapolation": s.extrapolation} for s in t.strips]} for t in obj.animation_data.nla_tracks]
    nla_first, nla_last = int(out["tracks"][0]["strips"][0]["frame_start"]), \
        int(out["tracks"][0]["strips"][-1]["frame_end"])
    out["nla"] = {"first": nla_first, "heads": _heads(obj, range(nla_first, nla_last + 1))}
    for key, action in (("step", step), ("b", bpy.data.actions["B"])):
        first, last = (int(round(f)) for f in action.frame_range)
        _play(obj, action)
        out[key] = {"first": first, "heads": _heads(obj, range(first, last + 1))}
    _play(obj, None)
    with open(out_path, "w") as f:
        json.dump(out, f)


def conversion(extension, out_path):
    """Pose bones to Motion and back on a rig made here: bone rolls, a quaternion, an Euler and an
    axis-angle bone, location keys on the root and on a bone that is not connected. OUT.json:
    {"read_m": largest distance of the Motion's joints (forward kinematics) from Blender's bone
    heads, "write_m": of Blender's heads, playing the action written from a changed Motion, from
    that Motion's joints, "rotations": the largest angle between the Motion read back and it}."""
    import numpy as np

    _install(extension)
    from bl_ext.user_default.stepcli_step import armature
    from stepcli.body import kinematics, quat

    data = bpy.data.armatures.new("rig")
    obj = bpy.data.objects.new("rig", data)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    bones = {}
    for name, head, tail, roll, parent, connected in (
            ("hips", (0.1, -0.2, 1.0), (0.1, -0.1, 1.15), 30, None, False),
            ("spine", (0.1, -0.1, 1.15), (0.15, 0.0, 1.5), -45, "hips", True),
            ("arm", (0.35, 0.0, 1.45), (0.6, 0.1, 1.3), 80, "spine", False),
            ("hand", (0.6, 0.1, 1.3), (0.7, 0.1, 1.2), 90, "arm", True),
            ("leg", (0.0, -0.2, 0.95), (0.05, -0.25, 0.5), 170, "hips", False)):
        bone = data.edit_bones.new(name)
        bone.head, bone.tail, bone.roll = head, tail, np.radians(roll)
        if parent:
            bone.parent, bone.use_connect = bones[parent], connected
        bones[name] = bone
    bpy.ops.object.mode_set(mode="OBJECT")
    modes = {"hips": "QUATERNION", "spine": "YXZ", "arm": "AXIS_ANGLE", "hand": "ZXY", "leg": "XYZ"}
    for name, mode in modes.items():
        obj.pose.bones[name].rotation_mode = mode
    rng = np.random.default_rng(25)
    action = bpy.data.actions.new("moves")
    adt = obj.animation_data_create()
    adt.action = action
    for frame in range(1, 21):
        for name, mode in modes.items():
            pb = obj.pose.bones[name]
            if mode == "QUATERNION":
                pb.rotation_quaternion = tuple(rng.normal(size=4))
            elif mode == "AXIS_ANGLE":
                pb.rotation_axis_angle = (rng.uniform(-3, 3), *rng.normal(size=3))
            else:
                pb.rotation_euler = tuple(rng.uniform(-2, 2, 3))
            prop = {"QUATERNION": "rotation_quaternion",
                    "AXIS_ANGLE": "rotation_axis_angle"}.get(mode, "rotation_euler")
            pb.keyframe_insert(prop, frame=frame)
            if name in ("hips", "arm"):
                pb.location = tuple(rng.uniform(-0.3, 0.3, 3))
                pb.keyframe_insert("location", frame=frame)
    rig = armature.rig_of(obj)
    skeleton = rig.skeleton(armature.moving_bones(obj, [action]))
    motion, first = armature.motion_of(obj, action, rig, skeleton, 1 / 24)
    _, ours = kinematics.motion_forward(motion)
    read = np.abs(np.asarray(_heads(obj, range(first, first + motion.num_frames)))[:, _order(obj, rig)] - ours).max()
    turn = quat.from_scaled_angle_axis(rng.uniform(-0.5, 0.5, motion.rotations.shape[:2] + (3,)))
    changed = motion.edited(rotations=quat.mul(motion.rotations, turn),
                            translations=motion.translations + np.where(
                                np.array([skeleton.has_position(j) for j in range(len(rig.bones))])[:, None],
                                rng.uniform(-0.1, 0.1, motion.translations.shape), 0.0))
    written = bpy.data.actions.new("written")
    armature.write_action(written, obj, armature.basis_keys(changed, rig), first)
    _play(obj, written)
    _, theirs = kinematics.motion_forward(changed)
    write = np.abs(np.asarray(_heads(obj, range(first, first + motion.num_frames)))[:, _order(obj, rig)] - theirs).max()
    back, _ = armature.motion_of(obj, written, rig, skeleton, 1 / 24)
    with open(out_path, "w") as f:
        json.dump({"read_m": float(read), "write_m": float(write), "bones": list(rig.bones),
                   "channels": [list(c) for c in skeleton.channels],
                   "rotations": float(quat.angle(quat.inv_mul(back.rotations, changed.rotations)).max()),
                   "translations": float(np.abs(back.translations - changed.translations).max())}, f)


def _order(obj, rig) -> list:
    return [obj.pose.bones.find(name) for name in rig.bones]


def _install(extension) -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if bpy.ops.extensions.package_install_files(filepath=extension, repo="user_default",
                                                enable_on_install=True) != {"FINISHED"}:
        raise SystemExit(f"{extension}: Blender did not install it")


def _fails(ask) -> str | None:
    """The one-line report of an operator run that must fail, or None if it did not."""
    try:
        getattr(bpy.ops.anim, OPERATOR)("EXEC_DEFAULT", True, **ask)
    except RuntimeError as e:
        return str(e)
    return None


def _keys(action, obj) -> list:
    """Every key of the action (of each of its slots, since Blender 4.4)."""
    bags = [action] if not hasattr(action, "slots") else \
        [b for b in (anim_utils.action_get_channelbag_for_slot(action, s) for s in action.slots) if b]
    return [(fc.data_path, fc.array_index, [tuple(p.co) for p in fc.keyframe_points])
            for bag in bags for fc in bag.fcurves]


def _heads(obj, frames) -> list:
    """Bone heads in Blender's world, per frame, as the scene plays them."""
    scene = bpy.context.scene
    out = []
    for frame in frames:
        scene.frame_set(frame)
        out.append([list(obj.matrix_world @ b.head) for b in obj.pose.bones])
    return out


def digest(obj) -> str:
    """A hash of what the operator may change: every action's keys, the armature's NLA tracks
    and strips, its active action, the objects."""
    parts = []
    for action in bpy.data.actions:
        parts.append((action.name, sorted(action.keys()), _keys(action, obj)))
    adt = obj.animation_data
    parts.append(None if adt is None or adt.action is None else adt.action.name)
    if adt is not None:
        parts.append([(t.name, [(s.name, s.action.name, s.frame_start, s.frame_end) for s in t.strips])
                      for t in adt.nla_tracks])
    parts.append(sorted(o.name for o in bpy.data.objects))
    return hashlib.sha256(repr(parts).encode()).hexdigest()


if __name__ == "__main__":
    command, args = sys.argv[1], sys.argv[2:]
    {"prepare": prepare, "run": run, "conversion": conversion}[command](*args)
