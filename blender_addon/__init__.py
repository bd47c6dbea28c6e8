# SPDX-License-Identifier: GPL-3.0-or-later
"""stepcli for Blender: the step between two actions of an armature (docs/blender.md).

A Blender extension (blender_manifest.toml beside this file). stepcli itself (MIT) comes as the
wheel the manifest names; Blender provides numpy, the only other module it needs here.
"""

import bpy

from .operator import MENUS, ANIM_OT_stepcli_step, menu


def register():
    bpy.utils.register_class(ANIM_OT_stepcli_step)
    for name in MENUS:
        getattr(bpy.types, name).append(menu)


def unregister():
    for name in MENUS:
        getattr(bpy.types, name).remove(menu)
    bpy.utils.unregister_class(ANIM_OT_stepcli_step)
