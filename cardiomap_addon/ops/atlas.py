"""*Import Atlas* (File > Import > CardioMap Atlas, and the Analysis panel): a cohort atlas as
coloured meshes with their values, its bull's-eyes as images, a legend.

The atlas is the ``.npz`` that ``python -m core.cohort atlas RUN --out ATLAS.npz`` (or
``blender --command cardiomap cohort atlas ...``) writes; pick that file or the folder it is in
(every atlas of the folder is imported). Per atlas, in a collection "CardioMap Atlas <name>":

- the engine's meshes (``core.cohort.atlas_meshes``): *<name> flat* (one square per bin of the
  disk) and *<name> volume* (one box per bin and depth band, beside it), in reference units at
  the scene's Reference Size; every atlas value is a point attribute (``fraction_any``,
  ``depth_mean``, ``depth_sd``, ``n_material``, ``fraction_band<k>``; ``fraction``) and the
  engine's colour is the colour attribute ``cardiomap_atlas_color`` shown by the material
  *CardioMap Atlas*;
- the bull's-eye of each measure (mean across hearts) as the packed image *<name> bull's-eye
  <measure>*: the folder's ``*_bullseye_<measure>.png`` (from ``--png``), else drawn by the
  engine (``core.cohort.write_bullseyes``);
- the legend (the engine's words for the colours and values) as a text object *<name> legend*
  under the flat mesh, on each mesh (``cardiomap_atlas_legend``, listed in the Analysis panel
  when the mesh is active) and on each image (``cardiomap_caption``).
"""

import glob
import os
import tempfile

import bpy
import numpy as np
from bpy.props import StringProperty
from bpy_extras.io_utils import ImportHelper

from ...core import InputError, cohort
from ..blender import bridge, nodes, results
from ..blender.images import load_image
from ..blender.results import ATLAS_LEGEND
from ..blender.selection import activate

__all__ = ["CLASSES", "register_menus", "unregister_menus", "find_atlases", "import_atlas"]

WHERE = ("File > Import > CardioMap Atlas, or Import Atlas in the CardioMap panel's Analysis "
         "section")
WRITE_ONE = "python -m core.cohort atlas RUN --out ATLAS.npz"
LEGEND_SIZE = 0.06        # text height of the legend, x the flat mesh's width (layout only)
_COLOR_KEYS = ("red", "green", "blue")


def _not_an_atlas(path, why):
    return InputError(f"{path} {why}: pick the atlas .npz written by `{WRITE_ONE}` (or the folder "
                      f"it is in) in {WHERE}")


def find_atlases(path):
    """[(npz path, core.cohort.Atlas)] of ``path``: an atlas .npz, or every atlas .npz of a folder.
    InputError naming what to pick when there is none."""
    path = os.path.abspath(bpy.path.abspath(path)) if path else ""
    if not path or not os.path.exists(path):
        raise _not_an_atlas(path or "(nothing chosen)", "does not exist")
    if os.path.isfile(path):
        if not path.lower().endswith(".npz"):
            raise _not_an_atlas(path, "is not an atlas (.npz)")
        try:
            return [(path, cohort.load_atlas(path))]
        except InputError as exc:
            raise InputError(f"{exc}; pick the atlas .npz written by `{WRITE_ONE}` in {WHERE}") from None
    found = []
    for npz in sorted(glob.glob(os.path.join(glob.escape(path), "*.npz"))):
        try:
            found.append((npz, cohort.load_atlas(npz)))
        except InputError:                        # another .npz (a frame, a cache): not an atlas
            continue
    if found:
        return found
    if os.path.exists(os.path.join(path, "summary.csv")):
        raise InputError(f"{path} is a cohort run, not an atlas: build its atlas first with "
                         f"`python -m core.cohort atlas {path} --out ATLAS.npz`, then pick "
                         f"ATLAS.npz in {WHERE}")
    raise _not_an_atlas(path, "holds no CardioMap atlas")


def _mesh_object(context, coll, name, mesh, legend, source):
    """A new object of one engine atlas mesh: positions at Reference Size, values, colours."""
    me = bridge.mesh_from_arrays(name, bridge.reference_positions(mesh.V, context.scene), mesh.F)
    for key, values in mesh.point_data.items():
        if key not in _COLOR_KEYS:
            values = np.asarray(values)
            bridge.write_point_attribute(me, key, values.astype(
                np.float32 if values.dtype.kind == 'f' else np.int32))
    rgb = np.column_stack([np.asarray(mesh.point_data[k], np.float32) / 255.0 for k in _COLOR_KEYS])
    col = me.color_attributes.new(nodes.ATLAS_COLOR, 'FLOAT_COLOR', 'POINT')
    col.data.foreach_set("color_srgb", np.column_stack([rgb, np.ones(len(rgb), np.float32)]).ravel())
    me.color_attributes.active_color = col
    me.materials.append(nodes.atlas_material())
    ob = bpy.data.objects.new(name, me)
    coll.objects.link(ob)
    ob[ATLAS_LEGEND] = "\n".join(legend)
    ob["cardiomap_atlas"] = source
    return ob


def _legend_object(coll, name, lines, flat):
    """A text object with ``lines`` under mesh object ``flat``."""
    lo, hi = results.world_bounds(bridge.vertex_positions(flat.data))
    curve = bpy.data.curves.new(name, 'FONT')
    curve.body = "\n".join(lines)
    curve.size = LEGEND_SIZE * float(hi[0] - lo[0])
    text = bpy.data.objects.new(name, curve)
    text.location = (float(lo[0]), float(lo[1]) - 2 * curve.size, 0.0)
    coll.objects.link(text)
    return text


def _bullseye_files(npz, atlas, alone):
    """{measure: PNG} of the folder: ``<stem>_bullseye_<m>.png``, or (the folder's only atlas)
    the one ``*_bullseye_<m>.png`` there is."""
    folder, stem = os.path.dirname(npz), os.path.splitext(os.path.basename(npz))[0]
    out = {}
    for m in (str(m) for m in atlas.measures):
        own = os.path.join(folder, f"{stem}_bullseye_{m}.png")
        any_ = glob.glob(os.path.join(glob.escape(folder), f"*_bullseye_{glob.escape(m)}.png"))
        if os.path.isfile(own):
            out[m] = own
        elif alone and len(any_) == 1:
            out[m] = any_[0]
    return out


def _bullseyes(context, npz, atlas, stem, title, alone):
    """The bull's-eye images of one atlas (the folder's, the missing ones drawn by the engine)."""
    files = _bullseye_files(npz, atlas, alone)
    images = []
    with tempfile.TemporaryDirectory(prefix="cardiomap-atlas-") as tmp:
        if len(files) < len(atlas.measures):
            drawn = cohort.write_bullseyes(atlas, os.path.join(tmp, stem))
            for m, png in zip((str(m) for m in atlas.measures), drawn):
                files.setdefault(m, png)
        for m in (str(m) for m in atlas.measures):
            caption = f"{title}; bull's-eye: mean {m} per segment across the hearts"
            img, _ = load_image(context, files[m], f"{stem} bull's-eye {m}",
                                {"cardiomap_caption": caption, "cardiomap_atlas": npz},
                                show=m == str(atlas.measures[0]))
            images.append(img)
    return images


def import_atlas(context, npz, atlas, alone=True):
    """Import one atlas (see the module docstring) -> (mesh objects, images, legend object)."""
    stem = os.path.splitext(os.path.basename(npz))[0]
    coll = bpy.data.collections.new(f"CardioMap Atlas {stem}")
    context.scene.collection.children.link(coll)
    title = cohort.atlas_title(atlas)
    obs = []
    for mesh in cohort.atlas_meshes(atlas):
        ob = _mesh_object(context, coll, f"{stem} {mesh.name}", mesh, (title, *mesh.legend), npz)
        if obs:                                   # the volume beside the flat mesh
            results.place_beside(ob, results.world_bounds(bridge.vertex_positions(obs[0].data)))
        obs.append(ob)
    images = _bullseyes(context, npz, atlas, stem, title, alone)
    lines = [title] + [line for ob in obs for line in ob[ATLAS_LEGEND].split("\n")[1:]]
    lines.append(f"images: {', '.join(img.name for img in images)} (Image Editor)")
    text = _legend_object(coll, f"{stem} legend", lines, obs[0])
    return obs, images, text


class CARDIOMAP_OT_import_atlas(bpy.types.Operator, ImportHelper):
    """Import a cohort atlas (the .npz of python -m core.cohort atlas, or its folder): coloured
    meshes with the atlas values as attributes, its bull's-eyes as images, a legend"""

    bl_idname = "cardiomap.import_atlas"
    bl_label = "Import Atlas"
    bl_options = {'REGISTER', 'UNDO'}

    filename_ext = ".npz"
    filter_glob: StringProperty(default="*.npz", options={'HIDDEN'})

    def execute(self, context):
        try:
            atlases = find_atlases(self.filepath)
            done = [import_atlas(context, npz, atlas, alone=len(atlases) == 1)
                    for npz, atlas in atlases]
        except InputError as exc:
            self.report({'ERROR'}, str(exc))
            return {'CANCELLED'}
        activate(context, done[0][0][0])              # the first flat mesh: its legend shows
        for (npz, atlas), (obs, images, _text) in zip(atlases, done):
            self.report({'INFO'}, f"{cohort.atlas_title(atlas)} from {npz}: meshes "
                                  f"{', '.join(ob.name for ob in obs)}; images "
                                  f"{', '.join(img.name for img in images)}")
        return {'FINISHED'}


def _menu_import(self, _context):
    self.layout.operator(CARDIOMAP_OT_import_atlas.bl_idname, text="CardioMap Atlas (.npz)")


def register_menus():
    bpy.types.TOPBAR_MT_file_import.append(_menu_import)


def unregister_menus():
    bpy.types.TOPBAR_MT_file_import.remove(_menu_import)


CLASSES = [CARDIOMAP_OT_import_atlas]
