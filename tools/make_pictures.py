"""Regenerate the README's pictures (docs/pictures/): the walk-through step by step, headless.

    python tools/make_pictures.py                       # every picture, 1 mm voxels
    python tools/make_pictures.py --out DIR --voxel-size 0.75 --resolution 400x360

Like tools/demo.py it runs itself in the ``blender-5.0`` environment of tools/run_tests.py and
installs the extension built from this checkout into a temporary Blender user folder. Then it
runs the README's walk-through on the embedded data (data/) with the add-on's operators, one
Workbench render per step (the objects as the add-on leaves them; the landmarks drawn as
coloured balls, Okabe-Ito colours; a bounding surface drawn see-through over what lies inside
it by rendering the two apart and blending them):

1. ``1-prepare.png``   the biv-me patient LV as exported (mitral and aortic openings) cut by the
                       plane *Add Cut Plane* proposes (the part below it ghosted), and the
                       surface *Cut at Plane* adds (T);
2. ``2-load.png``      the Cobiveco LV surface S (Blender's PLY importer) around the detailed
                       mesh M (``core.synthetic.trabeculated_ventricle``), roles set;
3. ``3-landmarks.png`` S with its septal landmarks (from its RV: ``core.propose_rv_insertions``,
                       ``core.lv_septal_from_rv``) and the automatic apex;
4. ``4-frame.png``     *Build Frame*, then *Flatten Surface*: S and its flat disk, landmarks on both;
5. ``5-reference.png`` *Map to Reference*: M in the normalized cylinder, coloured by depth;
6. ``6-transfer.png``  *Transfer to Target*: M inside T, coloured by depth;
7. ``7-segments.png``  *Label Segments* on S and on its flat disk (AHA 17);
8. ``8-bullseye.png``  *Segment Measures* and *Bull's-eye* on M: the add-on's own picture;
9. ``9-geometry-nodes.png`` the transferred M labelled, then *Add Depth Geometry Nodes* (Offset
                       Share GN_SHARE): Workbench, without and with the modifier;
10. ``10-material-eevee.png``, ``10-material-cycles.png`` the transferred M with the materials
                       *CardioMap Depth* and (labelled) *CardioMap Segments*, EEVEE and Cycles
                       (SHADED_SAMPLES samples, EEVEE on the CPU's software OpenGL headless);
11. ``headless_transfer.png`` the headless example (tools/example_data.py inputs, the CLI's
                       pipeline with ``--render``: Cycles, M inside the translucent target).

``timings.txt`` beside them lists what each step took on this machine.
"""

import argparse
import os
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

TOOLS = Path(__file__).resolve().parent
ROOT = TOOLS.parent
ENV = "blender-5.0"
DATA = ROOT / "data"
SOURCE_LV = DATA / "cobiveco_geo2" / "heart_endo_lv.ply"
SOURCE_RV = DATA / "cobiveco_geo2" / "heart_endo_rv.ply"
TARGET_LV = DATA / "bivme_patient1" / "patient1_LV_ENDOCARDIAL_000.obj"
TARGET_RV = DATA / "bivme_patient1" / "patient1_RV_ENDOCARDIAL_000.obj"
REFERENCE_SIZE = 40.0                      # mm given to the unit reference frame
SHELL_RGB = (0.62, 0.66, 0.78)             # bounding surfaces
SHELL_ALPHA = 0.35                         # ... drawn see-through over what is inside
PLANE_RGB = (0.90, 0.60, 0.00)             # the proposed cut plane (Okabe-Ito orange)
MARKERS = {"Septal Left": (0.84, 0.37, 0.00), "Septal Right": (0.34, 0.71, 0.91),
           "Apex": (0.00, 0.62, 0.45)}     # Okabe-Ito vermillion, sky blue, bluish green
MARKER_MM = 2.5                            # radius of a landmark ball
GN_SHARE = 0.06                            # Add Depth Geometry Nodes' Offset Share in 9-...png
SHADED_ENGINES = ('BLENDER_EEVEE', 'CYCLES')   # the material pictures 10-material-*.png
SHADED_SAMPLES = 8
EXAMPLE_SCALE = 0.75                       # 9- and 10-*.png: this x the size of a step's picture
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


class _Steps:
    """Timed steps: ``with steps("name"):`` ...; ``table()`` for timings.txt."""

    def __init__(self):
        self.rows, self.t0 = [], time.perf_counter()

    def add(self, name, seconds, details=""):
        self.rows.append((name, seconds, details))
        print(f"make_pictures: {name}: {seconds:.1f} s {details}".rstrip())

    def table(self):
        w = max(len(r[0]) for r in self.rows)
        lines = [f"{'step':<{w}}  {'time s':>7}  details", "-" * (w + 30)]
        lines += [f"{n:<{w}}  {s:7.1f}  {d}" for n, s, d in self.rows]
        lines.append(f"{'total':<{w}}  {time.perf_counter() - self.t0:7.1f}")
        return "\n".join(lines)


class Pictures:
    """The Workbench renders: layers rendered apart (film transparent) and blended on white."""

    def __init__(self, bpy, out, resolution):
        import _demo_render  # tools/ (imports bpy: only inside the environment)
        self.bpy, self.out, self.resolution, self.dr = bpy, out, resolution, _demo_render
        scene = bpy.context.scene
        scene.render.engine = 'BLENDER_WORKBENCH'
        shading = scene.display.shading
        shading.light, shading.show_cavity, shading.show_shadows = 'STUDIO', False, False
        scene.render.film_transparent = True
        scene.render.image_settings.file_format = 'PNG'
        scene.render.image_settings.color_mode = 'RGBA'
        scene.view_settings.view_transform = 'Standard'
        scene.render.resolution_percentage = 100
        self.tmp = tempfile.mkdtemp(prefix="cardiomap-pictures-")
        self.addon = sys.modules[PKG].cardiomap_addon.blender
        self.seconds = {}                      # engine -> seconds of its shaded renders

    def camera(self, objects, direction, up, size=None):
        """An orthographic camera looking along -direction at ``objects`` (their world points)."""
        import numpy as np
        P = np.vstack([self._world(ob) for ob in objects])
        w, h = size or self.resolution
        cam = self.dr._camera("pictures camera", P, direction, up, w / h, margin=1.08)
        if w < h:                  # ortho_scale spans the longer side: here the height
            cam.data.ortho_scale /= w / h
        return cam

    def _world(self, ob):
        import numpy as np
        M = np.array(ob.matrix_world)
        co = np.empty(len(ob.data.vertices) * 3, np.float32)
        ob.data.vertices.foreach_get("co", co)
        return co.reshape(-1, 3) @ M[:3, :3].T + M[:3, 3]

    def _layer(self, objects, camera, color_type, size):
        """RGBA (h, w, 4) of ``objects`` alone, seen by ``camera``."""
        import numpy as np
        bpy = self.bpy
        scene = bpy.context.scene
        scene.display.shading.color_type = color_type
        path = self.addon.render.render_still(objects, camera, os.path.join(self.tmp, "layer.png"),
                                              resolution=size, engine='BLENDER_WORKBENCH')
        im = bpy.data.images.load(path)
        px = np.empty(size[0] * size[1] * 4, np.float32)
        im.pixels.foreach_get(px)
        bpy.data.images.remove(im)
        return px.reshape(size[1], size[0], 4)

    def view(self, camera, layers, size=None):
        """Blend ``layers`` ``[(objects, color_type, alpha)]`` (bottom first) on white -> (h, w, 3)."""
        import numpy as np
        size = size or self.resolution
        rgb = np.ones((size[1], size[0], 3), np.float32)
        for objects, color_type, alpha in layers:
            rgba = self._layer(objects, camera, color_type, size)
            a = rgba[..., 3:] * alpha
            rgb = rgb * (1 - a) + rgba[..., :3] * a
        return rgb            # the camera stays (removing objects here leaves the view layer stale)

    def shaded(self, engine, objects, camera, size):
        """RGB (h, w, 3) of ``objects`` (lights among them) with their materials, rendered by
        ``engine`` ('CYCLES' or EEVEE) in front of white; the scene is back to Workbench after."""
        scene = self.bpy.context.scene
        self.dr._world()
        scene.render.film_transparent = False
        path = os.path.join(self.tmp, "shaded.png")
        t0 = time.perf_counter()
        try:
            if engine == 'CYCLES':
                scene.cycles.use_denoising = True
            self.addon.render.render_still(objects, camera, path, SHADED_SAMPLES, size, engine=engine)
        finally:
            scene.render.engine, scene.render.film_transparent = 'BLENDER_WORKBENCH', True
        self.seconds[engine] = self.seconds.get(engine, 0.0) + time.perf_counter() - t0
        return self.dr._load_rgb(path)

    def save(self, name, *views):
        """The views side by side as ``out/name``; returns its path."""
        import numpy as np
        h = max(v.shape[0] for v in views)
        views = [np.pad(v, ((0, h - v.shape[0]), (0, 0), (0, 0)), constant_values=1.0) for v in views]
        rgb = np.clip(np.concatenate(views, axis=1), 0.0, 1.0)
        rgb = np.round(rgb * 255) / 255           # 8-bit steps: smaller files, same picture
        path = os.path.join(self.out, name)
        self.bpy.context.scene.render.image_settings.compression = 100
        return self.dr._save_rgb(rgb, path)


def _smooth(ob):
    import numpy as np
    ob.data.polygons.foreach_set("use_smooth", np.ones(len(ob.data.polygons), dtype=bool))
    ob.data.update()


def _coloured(ob, rgb):
    ob.color = (*rgb, 1.0)
    return ob


def _markers(bpy, points, names, radius):
    """Coloured balls (object colour) at world ``points``, one per landmark name."""
    balls = []
    for p, name in zip(points, names):
        bpy.ops.mesh.primitive_uv_sphere_add(radius=radius, location=tuple(float(c) for c in p),
                                             segments=24, ring_count=12)
        ball = bpy.context.active_object
        ball.name = f"picture {name}"
        _smooth(ball)
        balls.append(_coloured(ball, MARKERS[name]))
    return balls


def _landmark_points(frame, ob, bridge, scene):
    """World positions (Blender units) of the septal landmarks and apex of ``frame`` on ``ob``."""
    idx = [frame.landmarks.left, frame.landmarks.right, frame.landmarks.apex]
    V = bridge.mesh_to_arrays(ob, scene, faces=False) / bridge.mm_per_unit(scene, ob)
    return V[idx]


def _landmarks_from_rv(core, V_lv, F_lv, V_rv, F_rv):
    i, j, _ = core.propose_rv_insertions(V_lv, F_lv, V_rv, F_rv)
    left, right, _ = core.lv_septal_from_rv(V_lv, F_lv, V_rv[[i, j]])
    return int(left), int(right)


def _set_surface(ob, septal, voxel_size):
    s = ob.cardiomap
    s.role, s.ventricle = 'SURFACE', 'LV'
    s.septal_left, s.septal_right = septal
    s.apex_auto, s.apex = True, -1
    s.voxel_size = voxel_size


def _from_above(core, V, F, septal):
    """(view direction, up) looking over the lateral rim down onto the septal wall: both septal
    landmarks on the rim in front, the apex at the bottom of the cavity."""
    import numpy as np
    origin, up = core.propose_base_plane(V, F)
    septum = (V[septal[0]] + V[septal[1]]) / 2 - origin
    septum = septum - (septum @ up) * up
    septum /= np.linalg.norm(septum)
    direction = up - 0.7 * septum
    return tuple(direction / np.linalg.norm(direction)), tuple(up)


def _active_colour(ob, name):
    """Show colour attribute ``name`` of ``ob`` (the active and the render colour)."""
    col = ob.data.color_attributes
    col.active_color = col[name]
    col.render_color_index = col.active_color_index


def walkthrough(out, voxel_size, resolution):
    """The README's walk-through with the add-on's operators, one picture per step."""
    import bpy
    import numpy as np
    addon = sys.modules[PKG].cardiomap_addon
    core = sys.modules[PKG + ".core"]
    bridge, headless, cache = addon.blender.bridge, addon.headless.pipeline, addon.jobs.cache
    steps = _Steps()
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = bpy.context.scene
    scene.cardiomap.units = 'MILLIMETRE'
    scene.cardiomap.reference_size = REFERENCE_SIZE
    pics = Pictures(bpy, out, resolution)
    half = (resolution[0] // 2, resolution[1])

    def op(idname, ob, **kw):
        headless.activate(ob)
        before = set(bpy.data.objects)
        seconds = headless.run_op(idname, **kw)
        new = [o for o in bpy.data.objects if o not in before]
        steps.add(f"{idname.split('.')[1]} ({ob.name})", seconds,
                  ", ".join(o.name for o in new))
        return new

    # 1. Prepare: the biv-me LV as exported, its proposed cut plane, the cut surface T
    raw = headless.import_mesh(str(TARGET_LV))
    raw.name = "biv-me LV"
    op("cardiomap.validate_surface", raw, select=False)
    (plane,) = op("cardiomap.add_cut_plane", raw)
    (T,) = op("cardiomap.cut_at_plane", raw)
    T.name = "T biv-me LV"
    VT, FT = bridge.mesh_to_arrays(T, scene)
    VR, FR, _ = core.repair_surface(*core.read_mesh(str(TARGET_RV)),
                                    steps=("merge_duplicate_vertices", "make_winding_consistent"))
    VR, FR, _ = core.cut_by_plane(VR, FR, *core.propose_base_plane(VR, FR))
    septal_T = _landmarks_from_rv(core, VT, FT, VR, FR)
    _set_surface(T, septal_T, voxel_size)
    scene.cardiomap.target = T
    for ob in (raw, T):
        _smooth(_coloured(ob, SHELL_RGB))
    _coloured(plane, PLANE_RGB)
    view_T = pics.dr._heart_view(core, VT, FT, septal_T)
    raised = (tuple(np.add(view_T[0], np.multiply(0.8, view_T[1]))), view_T[1])   # the openings
    plane.scale = tuple(0.6 * c for c in plane.scale)         # drawn: just around the heart
    left = pics.view(pics.camera([raw], *raised, half), [([raw, plane], 'OBJECT', 1.0),
                                                         ([raw], 'OBJECT', 0.3)], half)   # below: ghosted
    right = pics.view(pics.camera([raw], *raised, half), [([T], 'OBJECT', 1.0)], half)
    pics.save("1-prepare.png", left, right)
    raw.hide_render = plane.hide_render = True

    # 2. Load: S (Blender's PLY importer) and the detailed mesh M inside it, roles set
    t0 = time.perf_counter()
    S = headless.import_mesh(str(SOURCE_LV))
    S.name = "S Cobiveco LV"
    VS, FS = bridge.mesh_to_arrays(S, scene)
    septal_S = _landmarks_from_rv(core, VS, FS, *core.read_mesh(str(SOURCE_RV)))
    _set_surface(S, septal_S, voxel_size)
    VM, FM = core.synthetic.trabeculated_ventricle(VS, FS, seed=0)
    M = bpy.data.objects.new("M trabeculae", bridge.mesh_from_arrays("M trabeculae", VM, FM))
    scene.collection.objects.link(M)
    M.cardiomap.role, M.cardiomap.surface = 'DETAILED', S
    steps.add("load S, landmarks from its RV, make M", time.perf_counter() - t0,
              f"S {len(VS)} vertices, M {len(VM)} vertices")
    for ob in (S, M):
        _smooth(_coloured(ob, SHELL_RGB if ob is S else (0.85, 0.45, 0.35)))
    view_S = pics.dr._heart_view(core, VS, FS, septal_S)
    pics.save("2-load.png", pics.view(pics.camera([S], *view_S),
                                      [([M], 'OBJECT', 1.0), ([S], 'OBJECT', SHELL_ALPHA)]))

    # 3./4. Landmarks and frame: Build Frame (S, T), Flatten Surface (S)
    for ob in (S, T):
        op("cardiomap.build_frame", ob)
    frame_S = cache.MEMORY[S.cardiomap.frame_key]
    names = list(MARKERS)
    balls = _markers(bpy, _landmark_points(frame_S, S, bridge, scene), names, MARKER_MM)
    above = _from_above(core, VS, FS, septal_S)
    pics.save("3-landmarks.png", pics.view(pics.camera([S], *above),
                                           [([S, *balls], 'OBJECT', 1.0)]))
    (flat,) = op("cardiomap.flatten_surface", S)
    _coloured(flat, SHELL_RGB)
    disk_balls = _markers(bpy, pics._world(flat)[[frame_S.landmarks.left, frame_S.landmarks.right,
                                                 frame_S.landmarks.apex]], names, MARKER_MM)
    top = ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0))
    pics.save("4-frame.png", pics.view(pics.camera([S], *above, half), [([S, *balls], 'OBJECT', 1.0)],
                                       half),
              pics.view(pics.camera([flat], *top, half), [([flat, *disk_balls], 'OBJECT', 1.0)], half))
    for ob in (*balls, *disk_balls):
        ob.hide_render = True

    # 5. Map to Reference: M in the cylinder (coloured by depth) above S's flat disk
    (ref,) = op("cardiomap.map_to_reference", M)
    flat.location = ref.location = (0.0, 0.0, 0.0)
    size = REFERENCE_SIZE / bridge.mm_per_unit(scene)
    bpy.ops.mesh.primitive_cylinder_add(vertices=48, radius=size, depth=size, end_fill_type='NOTHING',
                                        location=(0, 0, size / 2))
    cylinder = _coloured(bpy.context.active_object, (0.35, 0.38, 0.45))
    cylinder.modifiers.new("cage", 'WIREFRAME').thickness = 0.25 / bridge.mm_per_unit(scene)
    _smooth(ref)
    _active_colour(ref, "cardiomap_depth_color")
    oblique = ((0.55, -1.0, 0.75), (0.0, 0.0, 1.0))
    pics.save("5-reference.png", pics.view(pics.camera([ref, flat, cylinder], *oblique), [
        ([flat, cylinder], 'OBJECT', 1.0), ([ref], 'VERTEX', 1.0)]))
    cylinder.hide_render = True

    # 6. Transfer to Target: M inside T, coloured by depth
    (moved,) = op("cardiomap.transfer", M)
    _smooth(moved)
    _active_colour(moved, "cardiomap_depth_color")
    flags = bridge.read_point_attribute(moved.data, "cardiomap_flag")
    steps.add("transferred: flagged vertices", 0.0, f"{int((flags != 0).sum())} of {len(flags)}")
    pics.save("6-transfer.png", pics.view(pics.camera([T], *view_T), [
        ([moved], 'VERTEX', 1.0), ([T], 'OBJECT', SHELL_ALPHA)]))

    # 7. Label Segments on S and on its flat disk
    for ob in (S, flat):
        op("cardiomap.label_segments", ob)
        _active_colour(ob, "cardiomap_segment_color")
    pics.save("7-segments.png",
              pics.view(pics.camera([S], *view_S, half), [([S], 'VERTEX', 1.0)], half),
              pics.view(pics.camera([flat], *top, half), [([flat], 'VERTEX', 1.0)], half))

    # 8. Segment Measures and Bull's-eye on M: the add-on's own picture
    analysis = tempfile.mkdtemp(prefix="cardiomap-analysis-")
    scene.cardiomap_analysis.directory = analysis
    op("cardiomap.segment_measures", M)
    op("cardiomap.bullseye", M)
    shutil.copyfile(M["cardiomap_bullseye"], os.path.join(out, "8-bullseye.png"))
    shutil.rmtree(analysis, ignore_errors=True)

    # 9./10. The examples of "Using the attributes" on the transferred mesh
    small = tuple(int(EXAMPLE_SCALE * c) for c in half)              # (docs/pictures < 2 MB)
    view = pics.camera([moved], *view_T, small)
    key = pics.dr._key_light(*view_T)
    shaded = [pics.shaded(engine, [moved, key], view, small)         # CardioMap Depth
              for engine in SHADED_ENGINES]
    op("cardiomap.label_segments", moved)                             # -> CardioMap Segments
    _active_colour(moved, "cardiomap_segment_color")
    for k, engine in enumerate(SHADED_ENGINES):
        pics.save(f"10-material-{engine.split('_')[-1].lower()}.png",
                  shaded[k], pics.shaded(engine, [moved, key], view, small))
    plain = pics.view(view, [([moved], 'VERTEX', 1.0)], small)
    op("cardiomap.add_depth_geometry_nodes", moved, share=GN_SHARE)
    pics.save("9-geometry-nodes.png", plain, pics.view(view, [([moved], 'VERTEX', 1.0)], small))
    for engine, seconds in pics.seconds.items():
        steps.add(f"renders: {engine} (2 materials)", seconds,
                  "%dx%d each" % tuple(int(EXAMPLE_SCALE * c) for c in half))
    shutil.rmtree(pics.tmp, ignore_errors=True)
    return steps


def headless_picture(out, steps, samples, resolution):
    """The headless example of the README: its inputs, the CLI's pipeline with --render."""
    import contextlib
    import io

    import bpy
    import example_data  # tools/: the inputs from the embedded data (engine only)
    addon = sys.modules[PKG].cardiomap_addon
    addon.jobs.cache.clear_memory()              # the frames of the walk-through are not reused:
    bpy.ops.cardiomap.clear_frame_cache()   # the timings are those of a first run
    work = tempfile.mkdtemp(prefix="cardiomap-headless-")
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        args = example_data.main(work)
    steps.add("headless: example inputs (tools/example_data.py)", time.perf_counter() - t0)
    i = args.index("--render")
    args[i + 1] = os.path.join(out, "headless_transfer.png")
    args += ["--samples", str(samples), "--resolution", "%dx%d" % resolution]
    buf = io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(buf):
        code = addon.headless.pipeline.main(args, prog="make_pictures headless")
    print(buf.getvalue(), end="")
    if code != 0:
        raise SystemExit(f"make_pictures: the headless run failed (exit {code})")
    for line in buf.getvalue().splitlines():
        said = re.match(r"cardiomap: (.+?) in ([0-9.]+) s$", line)
        if said:
            steps.add("headless: " + said[1].split(" /")[0], float(said[2]))
    steps.add("headless: whole run (frames, transfer, export, render)", time.perf_counter() - t0)
    shutil.rmtree(work, ignore_errors=True)



def _size(text):
    w, h = (int(t) for t in text.lower().split("x"))
    return w, h


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "pictures"))
    ap.add_argument("--voxel-size", type=float, default=1.0, help="mm (default 1.0)")
    ap.add_argument("--resolution", type=_size, default=(640, 400), metavar="WxH",
                   help="pixels of each step's picture (default 640x400)")
    ap.add_argument("--headless-samples", type=int, default=8, help="Cycles samples of the headless picture")
    ap.add_argument("--headless-resolution", type=_size, default=(640, 480), metavar="WxH")
    argv = sys.argv[1:] if argv is None else argv
    args = ap.parse_args(argv)
    if not in_blender_env(ENV):
        return run_in_blender_env(__file__, argv, ENV)
    user = use_temporary_user_folder("cardiomap-pictures-")
    install(build_zip(os.path.join(user, "dist")))
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    steps = walkthrough(out, args.voxel_size, args.resolution)
    headless_picture(out, steps, args.headless_samples, args.headless_resolution)
    table = steps.table()
    Path(out, "timings.txt").write_text(f"tools/make_pictures.py, voxel {args.voxel_size:g} mm\n"
                                        + table + "\n")
    print("\n" + table)
    total = sum(os.path.getsize(os.path.join(out, f)) for f in os.listdir(out))
    print(f"make_pictures: wrote {len(os.listdir(out))} files to {out} ({total / 1e6:.2f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
