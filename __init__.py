"""CardioMap Blender extension (root package): forwards registration to :mod:`cardiomap_addon`.

The repository root is the extension root. Blender imports it as ``bl_ext.<repo>.cardiomap``;
the engine is the sibling package ``core`` (numpy + scipy, no Blender imports). The add-on is
imported inside register() so that importing this package (as pytest does for the folder that
holds the tests) needs no Blender.
"""


def register():
    from . import cardiomap_addon
    cardiomap_addon.register()


def unregister():
    from . import cardiomap_addon
    cardiomap_addon.unregister()
