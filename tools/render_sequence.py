"""Render three phases of *Transfer to Sequence* for the README (docs/images/sequence_phases.png).

    python tools/render_sequence.py                       # 1 mm voxels, 8 samples, 320 x 360 per phase
    python tools/render_sequence.py --out DIR --samples 16 --resolution 480x520

Like tools/demo.py it runs itself in the ``blender-5.0`` environment of tools/run_tests.py and
installs the extension built from this checkout into a temporary Blender user folder. Then, with
the add-on's operators only: the biv-me patient's LV at frames 000 / 005 / 010 (data/bivme_patient1;
every frame cut by the same template faces below frame 000's consistent base plane, so that the
three surfaces share one template, as in bench/bench_sequence.py) are put in a "Frames"
collection; a detailed mesh M (``core.synthetic.trabeculated_ventricle`` on frame 000) is
transferred with *Transfer to Sequence*, and the one shape-keyed result is rendered with Cycles at
each of its three keyed frames inside the translucent surface of that phase, side by side.
"""

import argparse
import os
import sys
import time
from pathlib import Path

TOOLS = Path(__file__).resolve().parent
ROOT = TOOLS.parent
ENV = "blender-5.0"
DATA = ROOT / "data" / "bivme_patient1"
FRAMES = ("000", "005", "010")
FRACTION = 0.75                          # LV base cut: fraction of the apex-to-annulus distance
BACKGROUND = (0.9, 0.9, 0.9, 1.0)        # light grey world: backdrop and fill light
if str(TOOLS) not in sys.path:
    sys.path.insert(0, str(TOOLS))
from blender_install import (  # noqa: E402
    PKG,
    build_zip,
    in_blender_env,
    install,
    run_in_blender_env,
    use_temporary_user_folder,
)


def _template_cut(core, Vs, F):
    """The template faces wholly below frame 0's consistent base plane, on every frame."""
    import numpy as np
    o, n = core.propose_base_plane(Vs[0], F, rule="fraction", fraction=FRACTION)
    keep = (((Vs[0] - o) @ n) < 0)[F].all(axis=1)
    used = np.unique(F[keep])
    new = np.full(len(Vs[0]), -1, np.int64)
    new[used] = np.arange(len(used))
    return [V[used] for V in Vs], new[F[keep]]


def _surfaces(core, ventricle):
    Vs, F0 = [], None
    for fr in FRAMES:
        V, F = core.read_mesh(str(DATA / f"patient1_{ventricle}_ENDOCARDIAL_{fr}.obj"))
        V, F, _ = core.repair_surface(V, F, steps=("merge_duplicate_vertices", "make_winding_consistent"))
        F0 = F if F0 is None else F0
        Vs.append(V)
    return _template_cut(core, Vs, F0)


def _pixels(bpy, path):
    import numpy as np
    im = bpy.data.images.load(path)
    w, h = im.size
    px = np.empty(w * h * 4, dtype=np.float32)
    im.pixels.foreach_get(px)
    bpy.data.images.remove(im)
    return px.reshape(h, w, 4)


def _save(bpy, rgba, path):
    h, w, _ = rgba.shape
    im = bpy.data.images.new("sequence phases", w, h, alpha=False)
    im.pixels.foreach_set(rgba.astype("float32").ravel())
    im.filepath_raw, im.file_format = path, 'PNG'
    im.save()
    bpy.data.images.remove(im)


def run(out, voxel_size, samples, resolution):
    import bpy
    import numpy as np
    from mathutils import Vector
    core = sys.modules[PKG + ".core"]
    addon = sys.modules[PKG].cardiomap_addon
    bridge, headless, render = addon.blender.bridge, addon.headless.pipeline, addon.blender.render
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = bpy.context.scene
    scene.cardiomap.units = 'MILLIMETRE'
    t0 = time.perf_counter()
    lv, F = _surfaces(core, "LV")
    rv, Fr = _surfaces(core, "RV")
    i, j, _ = core.propose_rv_insertions(lv[0], F, rv[0], Fr)
    left, right, _ = core.lv_septal_from_rv(lv[0], F, rv[0][[i, j]])
    coll = bpy.data.collections.new("Frames")
    scene.collection.children.link(coll)
    surfaces = []
    for fr, V in zip(FRAMES, lv):
        ob = bpy.data.objects.new(f"LV {fr}", bridge.mesh_from_arrays(f"LV {fr}", V, F))
        coll.objects.link(ob)
        s = ob.cardiomap
        s.role, s.ventricle = 'SURFACE', 'LV'
        s.septal_left, s.septal_right = int(left), int(right)
        s.voxel_size = voxel_size
        surfaces.append(ob)
    MV, MF = core.synthetic.trabeculated_ventricle(lv[0], F, seed=0)
    M = bpy.data.objects.new("M", bridge.mesh_from_arrays("M", MV, MF))
    scene.collection.objects.link(M)
    M.cardiomap.role, M.cardiomap.surface = 'DETAILED', surfaces[0]
    scene.cardiomap_sequence = coll
    headless.activate(M)
    t1 = time.perf_counter()
    assert bpy.ops.cardiomap.transfer_sequence() == {'FINISHED'}
    seconds = time.perf_counter() - t1
    result = bpy.context.active_object
    print(f"render_sequence: M ({len(MV)} vertices) onto {len(surfaces)} frames in {seconds:.1f} s "
          f"(inputs {t1 - t0:.1f} s); result {result.name} with "
          f"{len(result.data.shape_keys.key_blocks) - 1} shape keys")
    result.data.polygons.foreach_set("use_smooth", np.ones(len(result.data.polygons), dtype=bool))
    for ob in surfaces:
        ob.hide_render = True
    P = np.vstack([bridge.vertex_positions(ob.data) for ob in surfaces])
    lo, hi = P.min(axis=0), P.max(axis=0)
    centre, radius = Vector((lo + hi) / 2), float(np.linalg.norm(hi - lo)) / 2
    cam_data = bpy.data.cameras.new("phases")
    cam_data.type, cam_data.ortho_scale = 'ORTHO', 1.55 * radius * max(1.0, resolution[0] / resolution[1])
    cam_data.clip_end = 20 * radius
    cam = bpy.data.objects.new("phases", cam_data)
    o, up = core.propose_base_plane(lv[0], F)
    septum = (lv[0][left] + lv[0][right]) / 2 - o
    septum = Vector(septum - septum.dot(up) * up).normalized()
    look = (Vector(up).cross(septum) + 0.35 * Vector(up)).normalized()
    cam.location = centre + look * 4 * radius
    cam.rotation_euler = (-look).to_track_quat('-Z', 'Y').to_euler()
    sun_data = bpy.data.lights.new("phases sun", 'SUN')
    sun_data.energy = 3.0
    sun = bpy.data.objects.new("phases sun", sun_data)
    sun.rotation_euler = (look + 0.6 * Vector(up)).normalized().to_track_quat('Z', 'Y').to_euler()
    for ob in (cam, sun):
        scene.collection.objects.link(ob)
    scene.world = bpy.data.worlds.new("phases world")
    scene.world.color = BACKGROUND[:3]
    if bpy.app.version < (5, 0, 0):
        scene.world.use_nodes = True
    background = scene.world.node_tree.nodes.get("Background")
    if background is not None:
        background.inputs["Color"].default_value = BACKGROUND
    scene.cycles.use_denoising = True
    scene.view_settings.view_transform = 'Standard'
    for ob in surfaces:                  # see-through on the object, the mesh left alone
        ob.data.materials.append(None)
        ob.material_slots[0].link = 'OBJECT'
        ob.material_slots[0].material = render.translucent_material()
    tiles = []
    os.makedirs(out, exist_ok=True)
    for k, ob in enumerate(surfaces):
        scene.frame_set(scene.frame_start + k)
        path = os.path.join(out, f"sequence_phase_{k}.png")
        ob.hide_render = False
        render.render_still([result, ob, sun], cam, path, samples, resolution)
        ob.hide_render = True
        tiles.append(_pixels(bpy, path))
        os.remove(path)
    picture = os.path.join(out, "sequence_phases.png")
    rgba = np.concatenate(tiles, axis=1)
    rgba[np.all(np.abs(rgba[..., :3] - BACKGROUND[:3]) < 0.02, axis=2)] = BACKGROUND   # denoiser speckle
    scene.render.image_settings.compression = 100
    _save(bpy, rgba, picture)
    print(f"render_sequence: wrote {os.path.relpath(picture)} in {time.perf_counter() - t0:.0f} s")



def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "images"))
    ap.add_argument("--voxel-size", type=float, default=1.0, help="mm (default 1.0)")
    ap.add_argument("--samples", type=int, default=8)
    ap.add_argument("--resolution", default="320x360", help="pixels per phase, WxH")
    argv = sys.argv[1:] if argv is None else argv
    args = ap.parse_args(argv)
    if not in_blender_env(ENV):
        return run_in_blender_env(__file__, argv, ENV)
    user = use_temporary_user_folder("cardiomap-sequence-")
    install(build_zip(os.path.join(user, "dist")))
    w, h = (int(x) for x in args.resolution.lower().split("x"))
    run(os.path.abspath(args.out), args.voxel_size, args.samples, (w, h))
    return 0


if __name__ == "__main__":
    sys.exit(main())
