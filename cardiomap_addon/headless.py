"""Headless pipeline shared by ``blender --command cardiomap`` and examples/transfer_headless.py.

Verbs (``transfer`` is the default when the first argument is an option)::

    transfer   --detailed M --surface S --septal I,J [--apex K] --target T --target-septal I,J
               [--target-apex K] --ventricle LV|RV [--voxel-size 0.5] --out OUT.(ply|obj)
               [--blend OUT.blend] [--render OUT.png]
    reference  --detailed M --surface S --septal I,J [--apex K] --ventricle LV|RV --out OUT ...
    hemisphere --detailed M --surface S --septal I,J [--apex K] --ventricle LV|RV --out OUT ...
    flatten    --surface S --septal I,J [--apex K] --ventricle LV|RV --out OUT ...

Meshes are read with Blender's own importers (PLY, OBJ, STL; coordinates in mm, axes kept as
in the file), the CardioMap operators do the work, the result is exported with Blender's
exporter (PLY keeps the ``cardiomap_*`` attributes). Landmark indices are vertex indices in the
order Blender imports the file (the file's order for PLY and OBJ).
"""

import argparse
import math
import os
import time

import bpy
import numpy as np

from . import bridge

__all__ = ["main", "build_parser", "VERBS", "run_op", "activate", "import_mesh", "export_object",
           "render_still", "render_png"]

VERBS = ("transfer", "reference", "hemisphere", "flatten")
_IMPORTERS = {".ply": ("ply_import", {}), ".stl": ("stl_import", {}),
              ".obj": ("obj_import", {"forward_axis": 'Y', "up_axis": 'Z',
                                      "use_split_objects": False, "use_split_groups": False})}
_EXPORTERS = {".ply": ("ply_export", {"export_selected_objects": True, "apply_modifiers": False,
                                      "export_normals": False, "export_uv": False,
                                      "export_attributes": True, "ascii_format": False}),
              ".obj": ("obj_export", {"export_selected_objects": True, "apply_modifiers": False,
                                      "forward_axis": 'Y', "up_axis": 'Z',
                                      "export_materials": False, "export_uv": False,
                                      "export_normals": False})}


class HeadlessError(Exception):
    """A headless run cannot go on; the message says why."""


def _pair(text):
    try:
        i, j = (int(t) for t in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected two vertex indices I,J, got {text!r}") from None
    return i, j


def _size(text):
    try:
        w, h = (int(t) for t in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, got {text!r}") from None
    return w, h


def _mesh_path(text):
    if os.path.splitext(text)[1].lower() not in _IMPORTERS:
        raise argparse.ArgumentTypeError(f"{text}: use a .ply, .obj or .stl file")
    return text


def build_parser(prog="cardiomap"):
    parser = argparse.ArgumentParser(prog=prog, description="CardioMap headless mapping")
    sub = parser.add_subparsers(dest="verb", required=True)
    for verb in VERBS:
        p = sub.add_parser(verb)
        if verb != "flatten":
            p.add_argument("--detailed", type=_mesh_path, required=True,
                           help="detailed mesh M (.ply/.obj/.stl, mm)")
        p.add_argument("--surface", type=_mesh_path, required=True,
                       help="bounding surface S of M (.ply/.obj/.stl, mm)")
        p.add_argument("--septal", type=_pair, required=True, metavar="I,J",
                       help="vertex indices of the septal landmarks P_L,P_R on S's base edge")
        p.add_argument("--apex", type=int, help="vertex index of S's apex (default: automatic)")
        if verb == "transfer":
            p.add_argument("--target", type=_mesh_path, required=True,
                           help="bounding surface of the target heart")
            p.add_argument("--target-septal", type=_pair, required=True, metavar="I,J")
            p.add_argument("--target-apex", type=int)
        p.add_argument("--ventricle", choices=("LV", "RV"), required=True)
        p.add_argument("--voxel-size", type=float, default=None, help="mm (default 0.5)")
        p.add_argument("--reference-size", type=float, default=None,
                       help="mm given to the unit reference frame (reference/hemisphere/flatten)")
        p.add_argument("--out", required=True, help="result mesh, .ply (with attributes) or .obj")
        p.add_argument("--blend", help="also save the scene as this .blend")
        p.add_argument("--render", help="also render the result to this .png (Cycles, CPU)")
        p.add_argument("--samples", type=int, default=16, help="Cycles samples for --render")
        p.add_argument("--resolution", type=_size, default=(640, 480), metavar="WxH",
                       help="pixels of the --render image (default 640x480)")
    return parser


def parse_args(argv, prog="cardiomap"):
    argv = list(argv)
    if not argv or argv[0] not in VERBS and argv[0] not in ("-h", "--help"):
        argv = ["transfer", *argv]
    args = build_parser(prog).parse_args(argv)
    if os.path.splitext(args.out)[1].lower() not in _EXPORTERS:
        raise HeadlessError(f"--out {args.out}: use .ply (keeps the cardiomap_* attributes) or .obj")
    return args


def run_op(idname, **kw):
    """Run operator ``idname`` (e.g. "cardiomap.build_frame"); return its seconds.

    Raises HeadlessError unless it FINISHED (its ERROR report is printed by Blender).
    """
    group, name = idname.split(".")
    t0 = time.perf_counter()
    result = getattr(getattr(bpy.ops, group), name)(**kw)
    if result != {'FINISHED'}:
        raise HeadlessError(f"{idname} did not finish ({', '.join(sorted(result))}); "
                            "its error is printed above")
    return time.perf_counter() - t0


def activate(ob):
    """Make ``ob`` the active and only selected object (what operators run on)."""
    for other in bpy.context.view_layer.objects:
        other.select_set(False)
    ob.select_set(True)
    bpy.context.view_layer.objects.active = ob


def import_mesh(path):
    """Import one mesh file with Blender's importer; return the new object."""
    if not os.path.isfile(path):
        raise HeadlessError(f"{path}: no such file")
    op, kw = _IMPORTERS[os.path.splitext(path)[1].lower()]
    before = set(bpy.data.objects)
    run_op(f"wm.{op}", filepath=os.path.abspath(path), **kw)
    new = [ob for ob in bpy.data.objects if ob not in before and ob.type == 'MESH']
    if len(new) != 1:
        raise HeadlessError(f"{path}: expected one mesh, the importer made {len(new)}")
    return new[0]


def _surface(path, septal, apex, args):
    ob = import_mesh(path)
    s = ob.cardiomap
    s.role, s.ventricle = 'SURFACE', args.ventricle
    s.septal_left, s.septal_right = septal
    s.apex_auto = apex is None
    s.apex = -1 if apex is None else apex
    if args.voxel_size is not None:
        s.voxel_size = args.voxel_size
    return ob


def export_object(ob, path):
    op, kw = _EXPORTERS[os.path.splitext(path)[1].lower()]
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    activate(ob)
    run_op(f"wm.{op}", filepath=os.path.abspath(path), **kw)


def render_still(objects, camera, path, samples=16, resolution=(640, 480)):
    """Render ``objects`` seen by ``camera`` with Cycles on the CPU into the PNG ``path``.

    Every other object of the scene is hidden from the render meanwhile (pass the lights to
    keep among ``objects``). Other render settings (denoising, bounces, colour management)
    are the caller's. Returns ``path``.
    """
    scene = bpy.context.scene
    shown = set(objects) | {camera}
    hidden = [ob for ob in scene.objects if ob not in shown and not ob.hide_render]
    for ob in hidden:
        ob.hide_render = True
    scene.camera = camera
    scene.render.engine = 'CYCLES'
    scene.cycles.device = 'CPU'
    scene.cycles.samples = samples
    scene.render.resolution_x, scene.render.resolution_y = resolution
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = 'PNG'
    scene.render.filepath = os.path.abspath(path)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    try:
        bpy.ops.render.render(write_still=True)
    finally:
        for ob in hidden:
            ob.hide_render = False
    return path


def render_png(objects, path, samples=16, resolution=(640, 480)):
    """Render ``objects`` (the others hidden) into ``path``: a camera and a sun framing them."""
    from mathutils import Vector
    scene = bpy.context.scene
    P = np.vstack([bridge.vertex_positions(ob.data) @ np.array(ob.matrix_world)[:3, :3].T
                   + np.array(ob.matrix_world)[:3, 3] for ob in objects])
    P = P[np.all(np.isfinite(P), axis=1)]        # (bound_box is stale before an evaluation)
    lo, hi = Vector(P.min(axis=0)), Vector(P.max(axis=0))
    center, radius = (lo + hi) / 2, max((hi - lo).length / 2, 1e-6)
    cam_data = bpy.data.cameras.new("CardioMap camera")
    cam_data.lens = 50.0
    cam_data.clip_end = radius * 100
    cam = bpy.data.objects.new("CardioMap camera", cam_data)
    direction = Vector((1.0, -1.2, 0.8)).normalized()
    cam.location = center + direction * radius * 3.2
    cam.rotation_euler = (-direction).to_track_quat('-Z', 'Y').to_euler()
    light_data = bpy.data.lights.new("CardioMap light", 'SUN')
    light_data.energy = 3.0
    light = bpy.data.objects.new("CardioMap light", light_data)
    light.rotation_euler = (math.radians(40), math.radians(10), math.radians(30))
    for ob in (cam, light):
        scene.collection.objects.link(ob)
    if scene.world is None:
        scene.world = bpy.data.worlds.new("CardioMap world")
    scene.world.color = (0.8, 0.8, 0.8)
    background = scene.world.node_tree.nodes.get("Background") if scene.world.node_tree else None
    if background is not None:
        background.inputs["Color"].default_value = (0.8, 0.8, 0.8, 1.0)
    return render_still([*objects, light], cam, path, samples, resolution)


def run(args):
    """Run one verb; return the result object. Prints what it did with timings."""
    scene = bpy.context.scene
    scene.cardiomap.units = 'MILLIMETRE'
    if args.reference_size is not None:
        scene.cardiomap.reference_size = args.reference_size
    t0 = time.perf_counter()
    surface = _surface(args.surface, args.septal, args.apex, args)
    detailed = None
    if args.verb != "flatten":
        detailed = import_mesh(args.detailed)
        detailed.cardiomap.role = 'DETAILED'
        detailed.cardiomap.surface = surface
    if args.verb == "transfer":
        target = _surface(args.target, args.target_septal, args.target_apex, args)
        scene.cardiomap.target = target
    print(f"cardiomap: imported in {time.perf_counter() - t0:.1f} s")
    activate(surface)
    print(f"cardiomap: frame of {surface.name} in {run_op('cardiomap.build_frame'):.1f} s")
    if args.verb == "transfer":
        activate(target)
        print(f"cardiomap: frame of {target.name} in {run_op('cardiomap.build_frame'):.1f} s")
    before = set(bpy.data.objects)
    op = {"transfer": "cardiomap.transfer", "reference": "cardiomap.map_to_reference",
          "hemisphere": "cardiomap.map_to_hemisphere", "flatten": "cardiomap.flatten_surface"}
    activate(detailed if detailed is not None else surface)
    print(f"cardiomap: {args.verb} in {run_op(op[args.verb]):.1f} s")
    result = next(ob for ob in bpy.data.objects if ob not in before)
    export_object(result, args.out)
    print(f"cardiomap: wrote {args.out} ({len(result.data.vertices)} vertices)")
    if args.blend:
        os.makedirs(os.path.dirname(os.path.abspath(args.blend)), exist_ok=True)
        bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(args.blend), check_existing=False)
        print(f"cardiomap: wrote {args.blend}")
    if args.render:
        t1 = time.perf_counter()
        render_png([result], args.render, samples=args.samples, resolution=args.resolution)
        print(f"cardiomap: rendered {args.render} in {time.perf_counter() - t1:.1f} s")
    print(f"cardiomap: done in {time.perf_counter() - t0:.1f} s")
    return result


def main(argv, prog="cardiomap"):
    """Parse ``argv`` and run; return an exit code (errors are printed, not raised)."""
    try:
        run(parse_args(argv, prog))
    except HeadlessError as exc:
        print(f"cardiomap: error: {exc}")
        return 1
    return 0


CLASSES = []
