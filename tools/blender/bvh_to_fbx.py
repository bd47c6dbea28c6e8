"""Convert a BVH to FBX with Blender's own importer and exporter (run inside Blender's python).

Usage: python bvh_to_fbx.py IN.bvh OUT.fbx   (with bpy importable, e.g. .venv-blender/bin/python)

This is the "FBX made by another tool" that stepcli's reader is tested on. Blender
treats one BVH unit as one metre and its scene is Z-up; the FBX it writes is Y-up with
every transform in centimetres (FBX_SCALE_ALL, so no scaled parent node). Blender
turns a BVH frame time such as 0.0083333 s into a fractional frame rate, so the scene
rate is rounded to whole frames per second, and the end frame is taken from the action
so no extra frame is exported. Keys are baked on every frame without simplification.
"""

import sys

import bpy


def main(src, dst):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_anim.bvh(filepath=src, update_scene_fps=True, update_scene_duration=True)
    scene = bpy.context.scene
    fps = scene.render.fps / scene.render.fps_base
    scene.render.fps = round(fps)
    scene.render.fps_base = 1.0
    armature = bpy.context.object
    start, end = armature.animation_data.action.frame_range
    scene.frame_start, scene.frame_end = int(start), int(end)
    bpy.ops.export_scene.fbx(
        filepath=dst,
        object_types={"ARMATURE"},
        apply_scale_options="FBX_SCALE_ALL",
        add_leaf_bones=False,
        bake_anim=True,
        bake_anim_use_all_actions=False,
        bake_anim_use_nla_strips=False,
        bake_anim_force_startend_keying=True,
        bake_anim_simplify_factor=0.0,
    )


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
