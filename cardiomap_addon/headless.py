"""Headless pipeline shared by ``blender --command cardiomap`` and examples/transfer_headless.py.

Verbs (``transfer`` is the default when the first argument is an option)::

    transfer   --detailed M --surface S --septal I,J [--apex K] --target T --target-septal I,J
               [--target-apex K] --ventricle LV|RV [--voxel-size MM] --out OUT.(ply|obj)
               [--blend OUT.blend] [--render OUT.png]
    reference  --detailed M --surface S --septal I,J [--apex K] --ventricle LV|RV --out OUT ...
    hemisphere --detailed M --surface S --septal I,J [--apex K] --ventricle LV|RV --out OUT ...
    flatten    --surface S --septal I,J [--apex K] --ventricle LV|RV --out OUT ...

Meshes are read with Blender's own importers (PLY, OBJ, STL; coordinates in mm, axes kept as
in the file) into an empty scene, every input (files, landmark indices, the cut state of source
and target) is checked before any frame is built, the CardioMap operators do the work, the
result is exported with Blender's exporter (PLY keeps the ``cardiomap_*`` attributes; results
in reference units are written in those units, without their placement beside the source).
Landmark indices are vertex indices in the order Blender imports the file (the file's order for
PLY and OBJ). Every error is one line on stderr and exit code 1.
"""

import argparse
import os
import sys
import time
from contextlib import contextmanager

import bpy

from ..core import CardioMapError
from ..core.constants import DEFAULT_VOXEL_SIZE
from . import bridge, render, selection
from .frame_requests import frame_request

__all__ = ["main", "build_parser", "VERBS", "run_op", "activate", "import_mesh", "export_object",
           "HeadlessError"]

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
_IN_REFERENCE_UNITS = ('FLAT', 'REFERENCE', 'HEMISPHERE')


class HeadlessError(Exception):
    """A headless run cannot go on; the message says why."""


class _Parser(argparse.ArgumentParser):
    """argparse whose errors are a HeadlessError (one line), not usage text and exit 2."""

    def error(self, message):
        raise HeadlessError(f"{message} (see {self.prog} --help)")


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
    parser = _Parser(prog=prog, description="CardioMap headless mapping")
    sub = parser.add_subparsers(dest="verb", required=True, parser_class=_Parser)
    for verb in VERBS:
        p = sub.add_parser(verb, prog=f"{prog} {verb}")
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
        p.add_argument("--voxel-size", type=float, default=None,
                       help=f"mm (default: the Preferences' Default Voxel Size, out of the box "
                            f"{DEFAULT_VOXEL_SIZE:g})")
        p.add_argument("--reference-size", type=float, default=None,
                       help="mm given to the unit reference frame (reference/hemisphere/flatten)")
        p.add_argument("--out", required=True, help="result mesh, .ply (with attributes) or .obj")
        p.add_argument("--blend", help="also save the scene as this .blend")
        p.add_argument("--render", help="also render the result to this .png (Cycles, CPU; "
                                        "a transfer inside the translucent target)")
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

    Raises HeadlessError with the operator's error unless it FINISHED.
    """
    group, name = idname.split(".")
    t0 = time.perf_counter()
    try:
        result = getattr(getattr(bpy.ops, group), name)(**kw)
    except RuntimeError as exc:              # the operator's ERROR report, or a failed poll
        text = str(exc).strip()
        for prefix in ("Error: ", "Operator bpy.ops."):
            text = text[len(prefix):] if text.startswith(prefix) else text
        raise HeadlessError(f"{idname}: {text.splitlines()[0] if text else 'failed'}") from None
    if result != {'FINISHED'}:
        raise HeadlessError(f"{idname} did not finish ({', '.join(sorted(result))})")
    return time.perf_counter() - t0


def activate(ob):
    """Make ``ob`` the active and only selected object (what operators run on)."""
    selection.activate(bpy.context, ob)


def import_mesh(path):
    """Import one mesh file with Blender's importer; return the new object."""
    if not os.path.isfile(path):
        raise HeadlessError(f"{path}: no such file")
    op, kw = _IMPORTERS[os.path.splitext(path)[1].lower()]
    before = set(bpy.data.objects)
    run_op(f"wm.{op}", filepath=os.path.abspath(path), **kw)
    new = [ob for ob in bpy.data.objects if ob not in before and selection.is_mesh(ob)]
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
        bridge.set_length_mm(s, "voxel_size", args.voxel_size, bpy.context.scene, ob)
    return ob


@contextmanager
def _at_origin(ob):
    """``ob`` at the identity transform meanwhile (results in reference units are exported so)."""
    saved = ob.matrix_world.copy()
    if ob.cardiomap.result in _IN_REFERENCE_UNITS:
        ob.matrix_world.identity()
    try:
        yield ob
    finally:
        ob.matrix_world = saved


def export_object(ob, path):
    op, kw = _EXPORTERS[os.path.splitext(path)[1].lower()]
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    activate(ob)
    with _at_origin(ob):
        run_op(f"wm.{op}", filepath=os.path.abspath(path), **kw)


def _check_inputs(args):
    """Every input file exists and has a mesh extension we read, before anything is imported."""
    paths = [("--surface", args.surface)]
    if args.verb != "flatten":
        paths.append(("--detailed", args.detailed))
    if args.verb == "transfer":
        paths.append(("--target", args.target))
    for option, path in paths:
        if not os.path.isfile(path):
            raise HeadlessError(f"{option} {path}: no such file")
    for option, path in (("--blend", args.blend), ("--render", args.render)):
        if path and os.path.splitext(path)[1].lower() != {"--blend": ".blend",
                                                            "--render": ".png"}[option]:
            raise HeadlessError(f"{option} {path}: use a {option[2:]} file name ending in "
                                f"{'.blend' if option == '--blend' else '.png'}")


def _import_scene(args):
    """Import S (and M, T) into the empty scene; return (surface, detailed, target)."""
    surface = _surface(args.surface, args.septal, args.apex, args)
    detailed = target = None
    if args.verb != "flatten":
        detailed = import_mesh(args.detailed)
        if len(detailed.data.vertices) == 0:
            raise HeadlessError(f"--detailed {args.detailed}: the mesh has no vertices")
        detailed.cardiomap.role = 'DETAILED'
        detailed.cardiomap.surface = surface
    if args.verb == "transfer":
        target = _surface(args.target, args.target_septal, args.target_apex, args)
        bpy.context.scene.cardiomap.target = target
    for option, ob in (("--surface", surface), ("--target", target)):
        if ob is not None:              # cut state, landmarks: before any frame is built
            try:
                frame_request(bpy.context, ob)
            except CardioMapError as exc:
                raise HeadlessError(f"{option}: {exc}") from None
    return surface, detailed, target


def run(args):
    """Run one verb; return the result object. Prints what it did with timings."""
    _check_inputs(args)
    bpy.ops.wm.read_homefile(use_empty=True)        # no factory cube, camera or light
    scene = bpy.context.scene
    scene.cardiomap.units = 'MILLIMETRE'
    t0 = time.perf_counter()
    surface, detailed, target = _import_scene(args)
    if args.reference_size is not None:               # mm, in the unit of the mesh mapped
        bridge.set_length_mm(scene.cardiomap, "reference_size", args.reference_size, scene,
                             detailed if detailed is not None else surface)
    print(f"cardiomap: imported and checked in {time.perf_counter() - t0:.1f} s")
    activate(surface)
    print(f"cardiomap: frame of {surface.name} in {run_op('cardiomap.build_frame'):.1f} s")
    if target is not None:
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
    if args.render:
        t1 = time.perf_counter()
        render.render_png([result], args.render, samples=args.samples,
                          resolution=args.resolution,
                          translucent=[target] if target is not None else [])
        print(f"cardiomap: rendered {args.render} in {time.perf_counter() - t1:.1f} s")
    if args.blend:
        os.makedirs(os.path.dirname(os.path.abspath(args.blend)), exist_ok=True)
        bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(args.blend), check_existing=False)
        print(f"cardiomap: wrote {args.blend}")
    print(f"cardiomap: done in {time.perf_counter() - t0:.1f} s")
    return result


def main(argv, prog="cardiomap"):
    """Parse ``argv`` and run; return an exit code. Errors: one line on stderr, code 1."""
    try:
        run(parse_args(argv, prog))
    except (HeadlessError, CardioMapError, OSError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 1
    return 0


CLASSES = []
