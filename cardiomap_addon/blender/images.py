"""Pictures the engine drew (PNG files) as packed image datablocks, shown in the Image Editors."""

import bpy

__all__ = ["load_image"]


def load_image(context, path, name, properties=None, show=True):
    """Load the PNG at ``path`` as the packed image datablock ``name`` (replacing an older one of
    that name everywhere it is used), with the ID properties ``properties`` (e.g. its caption),
    and show it in every Image Editor of the screen when ``show``. -> (image, editors showing it)."""
    old = bpy.data.images.get(name)
    img = bpy.data.images.load(path, check_existing=False)
    img.pack()                                   # kept inside the .blend: survives save and reopen
    if old is not None:
        old.user_remap(img)
        bpy.data.images.remove(old)
    img.name = name
    img.use_fake_user = True                     # saved even when no Image Editor shows it
    for key, value in (properties or {}).items():
        img[key] = value
    shown = 0
    for area in (context.screen.areas if show and context.screen else ()):
        if area.type == 'IMAGE_EDITOR':
            area.spaces.active.image = img
            shown += 1
    return img, shown
