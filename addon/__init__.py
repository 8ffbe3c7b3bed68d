"""Blender bridge: property groups, depsgraph -> engine scene translation, measuring observers.

Only imported from inside Blender (it needs bpy); the root package's ``register`` calls it first, then
the operators and panels that stand on it.
"""

import bpy

from ..engine import jit
from . import preferences, properties, render


def jit_cache_directory():
    """Blender's user directory for the extension (``<user>/extensions/.user/<repo>/etendue/numba``,
    writable and kept across upgrades), where the kernels' machine code is cached; ``None`` when Étendue
    is not installed as an extension (bpy as a module in the tests)."""
    try:
        return bpy.utils.extension_path_user(preferences.PACKAGE, path="numba", create=True)
    except ValueError:  # "The package does not name an extension"
        return None


def register():
    jit.use_cache_directory(jit_cache_directory())
    preferences.register()
    properties.register()
    render.register()


def unregister():
    render.unregister()
    properties.unregister()
    preferences.unregister()
