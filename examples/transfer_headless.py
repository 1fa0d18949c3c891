"""Transfer a detailed ventricle mesh onto another heart, headless.

    python examples/transfer_headless.py -- ARGS                 # the bpy wheel (pip install bpy)
    blender -b --python examples/transfer_headless.py -- ARGS    # a real Blender with CardioMap

ARGS: --detailed M.(ply|obj|stl) --surface S.(ply|obj|stl) --septal I,J [--apex K]
      --target T.(ply|obj|stl) --target-septal I,J [--target-apex K] --ventricle LV|RV
      [--voxel-size 0.5] [--landmark NAME=I ... --target-landmark NAME=J ...] [--refine]
      --out OUT.(ply|obj) [--blend OUT.blend] [--render OUT.png]

Meshes are imported with Blender's own importers, the CardioMap operators build both frames
(cached) and transfer M, and the result is exported (PLY keeps the cardiomap_x / _y / _depth /
_flag attributes). With the bpy wheel the extension is taken from this repository (or from
BLENDER_USER_RESOURCES, if it is installed there); a real Blender needs it installed:
``blender --command extension install-file -r user_default -e cardiomap-<ver>-<platform>.zip``.
The same pipeline is ``blender --command cardiomap transfer ARGS``.
"""

import atexit
import os
import shutil
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PKG = "bl_ext.user_default.cardiomap"


def script_args():
    return sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]


def enable_extension(bpy):
    """The enabled CardioMap extension module (enabling it from this repository if needed)."""
    if PKG not in bpy.context.preferences.addons:
        path = os.path.join(bpy.utils.user_resource("EXTENSIONS", path="user_default",
                                                    create=True), "cardiomap")
        if not os.path.exists(path):
            if bpy.app.binary_path:      # a real Blender, not the bpy module
                sys.exit("CardioMap is not installed in this Blender: install the zip first "
                         "(blender --command extension install-file -r user_default -e ZIP)")
            os.symlink(ROOT, path)       # the bpy wheel: this checkout, in a temp user dir
        bpy.ops.preferences.addon_enable(module=PKG)
    if PKG not in bpy.context.preferences.addons:
        sys.exit(f"could not enable {PKG}")
    return sys.modules[PKG]


def main():
    if "bpy" not in sys.modules and "BLENDER_USER_RESOURCES" not in os.environ:
        # python + the bpy wheel: keep Blender's user files out of the home directory (set
        # BLENDER_USER_RESOURCES yourself to keep the frame cache between runs)
        tmp = tempfile.mkdtemp(prefix="cardiomap-headless-")
        atexit.register(shutil.rmtree, tmp, ignore_errors=True)
        os.environ["BLENDER_USER_RESOURCES"] = tmp
    import bpy
    addon = enable_extension(bpy)
    return addon.cardiomap_addon.headless.pipeline.main(script_args(), prog="transfer_headless.py")


if __name__ == "__main__":
    sys.exit(main())
