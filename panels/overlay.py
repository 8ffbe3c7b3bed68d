"""Viewport overlay: every observer's aperture and acceptance cone, to scale (interactive UI only).

Drawn with Blender's ``gpu`` module, which is unavailable in background mode: the handler is added
only when Blender has a display. The geometry comes from :mod:`etendue.addon.outline`.
"""

import bpy

from ..addon.outline import world_outline

_handle = None


def _draw():
    import gpu
    from gpu_extras.batch import batch_for_shader

    shader = gpu.shader.from_builtin("UNIFORM_COLOR")
    coords = []
    for obj in bpy.context.scene.objects:
        settings = obj.etendue.observer
        if settings.kind == "NONE" or not obj.visible_get():
            continue
        try:
            coords.extend(world_outline(settings, obj.matrix_world).reshape(-1, 3).tolist())
        except ValueError:  # a collapsed or mirrored frame: nothing to draw (Measure says why)
            continue
    if coords:
        batch = batch_for_shader(shader, "LINES", {"pos": coords})
        shader.uniform_float("color", (1.0, 0.8, 0.2, 0.9))
        batch.draw(shader)


def register():
    global _handle
    if not bpy.app.background:
        _handle = bpy.types.SpaceView3D.draw_handler_add(_draw, (), "WINDOW", "POST_VIEW")


def unregister():
    global _handle
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, "WINDOW")
        _handle = None
