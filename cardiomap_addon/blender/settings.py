"""What the stored settings mean: the add-on's Preferences (or their defaults) and a surface's
frame lengths in mm.

:func:`preferences` returns the CardioMap preferences (the class is :mod:`..ui.preferences`), or
their defaults where the add-on's preferences are not reachable, e.g. while it registers.
:func:`voxel_size` and :func:`hemisphere_radius` read a surface's lengths in mm, a length left
0 meaning its default.
"""

import os
from types import SimpleNamespace

import bpy

from ...core.constants import DEFAULT_HEMISPHERE_RADIUS, DEFAULT_VOXEL_SIZE
from . import bridge

__all__ = ["EXTENSION", "CACHE_LIMIT_MB", "MAX_WORKERS", "preferences", "voxel_size", "hemisphere_radius"]

EXTENSION = __name__.rpartition(".cardiomap_addon.")[0]   # bl_ext.<repo>.cardiomap: the extension's module
CACHE_LIMIT_MB = 2000                        # default disk budget of the frame cache
MAX_WORKERS = max(1, os.cpu_count() or 1)

_DEFAULTS = SimpleNamespace(cache_folder="", cache_limit_mb=CACHE_LIMIT_MB,
                            default_voxel_size=DEFAULT_VOXEL_SIZE, workers=1)


def preferences(context=None):
    """The CardioMap preferences (defaults if the add-on's entry is not there)."""
    prefs = (context or bpy.context).preferences
    addon = prefs.addons.get(EXTENSION) if prefs is not None else None
    return addon.preferences if addon is not None and addon.preferences is not None else _DEFAULTS


def voxel_size(ob, context=None):
    """The voxel size (mm) of surface ``ob``: its own once set (not 0), else the Preferences'
    Default Voxel Size (mm)."""
    scene = (context or bpy.context).scene
    return bridge.length_mm(ob.cardiomap, "voxel_size",
                            float(preferences(context).default_voxel_size), scene, ob,
                            zero_is_default=True)


def hemisphere_radius(ob, context=None):
    """The hemisphere radius (mm) of surface ``ob``: its own once set (not 0), else the default."""
    return bridge.length_mm(ob.cardiomap, "hemisphere_radius", DEFAULT_HEMISPHERE_RADIUS,
                            (context or bpy.context).scene, ob, zero_is_default=True)
