"""Import an FBX with Blender and dump every bone's world position per frame as JSON (run inside Blender's python).

Usage: python dump_fbx.py IN.fbx OUT.json   (with bpy importable, e.g. .venv-blender/bin/python)

Output: {"fps": float, "frame_start": int, "frame_end": int, "unit_scale": float,
"names": [bone names], "positions": [[[x, y, z] per bone] per frame]}. Positions
are bone heads in Blender's world frame (Z-up, metres): Blender's importer has
already applied the file's UnitScaleFactor and axes, so for a Y-up centimetre FBX
a file point (x, y, z) appears here as (x, -z, y) / 100 metres. Frames are every
whole frame of the imported action, first to last key.
"""

import json
import sys

import bpy


def main(src, dst):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.fbx(filepath=src)
    scene = bpy.context.scene
    armatures = [ob for ob in scene.objects if ob.type == "ARMATURE"]
    if len(armatures) != 1:
        raise SystemExit(f"{src}: expected one armature, Blender made {len(armatures)}")
    armature = armatures[0]
    start, end = (int(round(f)) for f in armature.animation_data.action.frame_range)
    bones = armature.pose.bones
    frames = []
    for frame in range(start, end + 1):
        scene.frame_set(frame)
        frames.append([list(armature.matrix_world @ b.head) for b in bones])
    out = {
        "fps": scene.render.fps / scene.render.fps_base,
        "frame_start": start,
        "frame_end": end,
        "unit_scale": scene.unit_settings.scale_length,
        "names": [b.name for b in bones],
        "positions": frames,
    }
    with open(dst, "w") as f:
        json.dump(out, f)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
