"""Add-on Preferences: where frames are cached and how much disk they may take, default voxel
size of new bounding surfaces, worker processes for large point sets.

They are read with ``blender.settings.preferences`` (their defaults where the add-on's
preferences are not reachable, e.g. while it registers).
"""

import bpy
from bpy.props import FloatProperty, IntProperty, StringProperty

from ...core.constants import DEFAULT_VOXEL_SIZE
from ..blender.settings import CACHE_LIMIT_MB, EXTENSION, MAX_WORKERS

__all__ = ["CardioMapPreferences", "CLASSES"]


class CardioMapPreferences(bpy.types.AddonPreferences):
    bl_idname = EXTENSION

    cache_folder: StringProperty(
        name="Frame Cache Folder", subtype='DIR_PATH', default="",
        description="Where built frames are kept between sessions (empty: the extension's own "
                    "user folder)")
    cache_limit_mb: IntProperty(
        name="Cache Size Limit (MB)", default=CACHE_LIMIT_MB, min=50, soft_max=100000,
        description="When the cached frames take more disk than this, the least recently used "
                    "ones are deleted (they are rebuilt when needed)")
    default_voxel_size: FloatProperty(
        name="Default Voxel Size (mm)", default=DEFAULT_VOXEL_SIZE, min=0.05, soft_max=5.0,
        precision=2,
        description="Voxel size of a bounding surface whose own Voxel Size is 0 (not set), in "
                    "millimetres whatever the mesh's unit (as a surface's own Voxel Size)")
    workers: IntProperty(
        name="Worker Processes", default=1, min=1, max=MAX_WORKERS,
        description="Processes that map large point sets (tens of thousands of vertices) where "
                    "the engine can fork safely (Python outside Blender on Linux, e.g. the "
                    "engine's own scripts); inside Blender the mapping runs in one worker thread")

    def draw(self, _context):
        layout = self.layout
        col = layout.column()
        col.prop(self, "cache_folder")
        col.prop(self, "cache_limit_mb")
        col.prop(self, "default_voxel_size")
        col.prop(self, "workers")


CLASSES = [CardioMapPreferences]
