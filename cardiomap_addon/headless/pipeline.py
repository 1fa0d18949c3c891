"""Headless pipeline shared by ``blender --command cardiomap`` and examples/transfer_headless.py.

Verbs (``transfer`` is the default when the first argument is an option)::

    transfer   --detailed M --surface S --septal I,J [--apex K] --target T --target-septal I,J
               [--target-apex K] --ventricle LV|RV [--voxel-size MM] --out OUT.(ply|obj)
               [--landmark NAME=I ... --target-landmark NAME=J ...] [--refine]
               [--cut valves|fraction|annulus [--cut-fraction F] [--cut-depth MM] [--cut-margin MM]]
               [--blend OUT.blend] [--render OUT.png]
    reference  --detailed M --surface S --septal I,J [--apex K] --ventricle LV|RV --out OUT ...
    hemisphere --detailed M --surface S --septal I,J [--apex K] --ventricle LV|RV --out OUT ...
    flatten    --surface S --septal I,J [--apex K] --ventricle LV|RV --out OUT ...

Before any work the arguments are checked (:func:`parse_args`: unknown options named, lengths
and counts the engine and Blender accept), the output files are checked writable
(:func:`check_outputs`) and every mesh file is read and checked with the engine's own reader
(``core.read_mesh``: header counts, face indices), so a corrupt file never reaches Blender's
importer. Meshes are then read with Blender's own importers (PLY, OBJ, STL; coordinates in mm,
axes kept as in the file) into an empty scene; a mesh Blender imports differently from the
engine's reading (a face dropped, vertices merged) is refused. The cut state of source and
target and the landmarks are checked before any frame is built, the CardioMap operators do the
work, the result is exported (PLY through the engine's writer: the ``cardiomap_*`` attributes
with their types, ``cardiomap_flag`` an int; OBJ with Blender's exporter;
results in reference units are written in those units, without their placement beside the
source). Outputs are written under temporary names and renamed only when every one of them is
done, so a failed run leaves no file half written. Landmark indices are vertex indices in the
file's order (the order of ``core.read_mesh`` and of Blender's PLY and OBJ importers). Every
error is one line on stderr and exit code 1.
"""

import argparse
import difflib
import math
import os
import sys
import tempfile
import time
from contextlib import contextmanager

import bpy

from ...core import CardioMapError, FrameSettings, InputError, read_mesh
from ...core.constants import DEFAULT_VOXEL_SIZE
from ..blender import bridge, ply_export, render, selection
from ..blender.landmarks import record_position
from ..jobs.frame_requests import frame_request
from . import cut_rules

__all__ = ["main", "check", "build_parser", "parse_args", "check_outputs", "check_inputs", "VERBS",
           "run_op", "activate", "import_mesh", "export_object", "HeadlessError"]

VERBS = ("transfer", "reference", "hemisphere", "flatten")
_IMPORTERS = {".ply": ("ply_import", {}), ".stl": ("stl_import", {}),
              ".obj": ("obj_import", {"forward_axis": 'Y', "up_axis": 'Z',
                                      "use_split_objects": False, "use_split_groups": False})}
_EXPORTERS = {".ply": (None, {}),           # ply_export.write_ply: integer attributes stay int
              ".obj": ("obj_export", {"export_selected_objects": True, "apply_modifiers": False,
                                      "forward_axis": 'Y', "up_axis": 'Z',
                                      "export_materials": False, "export_uv": False,
                                      "export_normals": False})}
_IN_REFERENCE_UNITS = ('FLAT', 'REFERENCE', 'HEMISPHERE')


class HeadlessError(Exception):
    """A headless run cannot go on; the message says why."""


class _Parser(argparse.ArgumentParser):
    """argparse whose errors are a HeadlessError (one line), not usage text and exit 2."""

    def __init__(self, *args, **kw):
        kw.setdefault("allow_abbrev", False)     # --vox is not silently --voxel-size
        super().__init__(*args, **kw)

    def error(self, message):
        raise HeadlessError(f"{message} (see {self.prog} --help)")


_MAX_INDEX = 2**31 - 1          # a Blender int property (landmarks are held in one)


def _index(text):
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a vertex index (an integer from 0), got {text!r}")
    if value > _MAX_INDEX:
        raise argparse.ArgumentTypeError(f"vertex index {value} is beyond any mesh Blender holds "
                                         f"(at most {_MAX_INDEX}); give an index of the file's "
                                         "vertices")
    return value


def _pair(text):
    parts = text.split(",")
    try:
        pair = tuple(int(t) for t in parts)
    except ValueError:
        pair = ()
    if len(pair) != 2 or min(pair) < 0:
        raise argparse.ArgumentTypeError(f"expected two vertex indices I,J (integers from 0), "
                                         f"got {text!r}")
    return tuple(_index(str(i)) for i in pair)


def _named(text):
    name, sep, index = text.partition("=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(f"expected NAME=INDEX (a landmark name and a vertex index), "
                                         f"got {text!r}")
    try:
        return name.strip(), _index(index.strip())
    except argparse.ArgumentTypeError as exc:
        raise argparse.ArgumentTypeError(f"{text!r}: {exc} (NAME=INDEX)") from None


def _size(text):
    try:
        w, h = (int(t) for t in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, got {text!r}") from None
    return w, h


def _mm(text):
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a length in mm, got {text!r}") from None


def _mesh_path(text):
    if os.path.splitext(text)[1].lower() not in _IMPORTERS:
        raise argparse.ArgumentTypeError(f"{text}: use a .ply, .obj or .stl file")
    return text


def build_parser(prog="cardiomap"):
    parser = _Parser(prog=prog, description="CardioMap headless mapping")
    sub = parser.add_subparsers(dest="verb", required=True, parser_class=_Parser)
    parser.verbs = {}
    for verb in VERBS:
        p = sub.add_parser(verb, prog=f"{prog} {verb}")
        parser.verbs[verb] = p
        if verb != "flatten":
            p.add_argument("--detailed", type=_mesh_path, required=True,
                           help="detailed mesh M (.ply/.obj/.stl, mm)")
        p.add_argument("--surface", type=_mesh_path, required=True,
                       help="bounding surface S of M (.ply/.obj/.stl, mm)")
        p.add_argument("--septal", type=_pair, required=True, metavar="I,J",
                       help="vertex indices of the septal landmarks P_L,P_R on S's base edge")
        p.add_argument("--apex", type=_index, help="vertex index of S's apex (default: automatic)")
        if verb == "transfer":
            p.add_argument("--target", type=_mesh_path, required=True,
                           help="bounding surface of the target heart")
            p.add_argument("--target-septal", type=_pair, required=True, metavar="I,J")
            p.add_argument("--target-apex", type=_index)
            p.add_argument("--landmark", type=_named, action="append", default=[],
                           metavar="NAME=I", help="a named landmark of S (repeat for more); "
                           "each needs a --target-landmark of the same name")
            p.add_argument("--target-landmark", type=_named, action="append", default=[],
                           metavar="NAME=J", help="the target's landmark of that name")
            p.add_argument("--refine", action="store_true",
                           help="refine the correspondence (core.transfer(..., refine=True); both "
                                "surfaces cut at the base); default off: the plain transfer")
        p.add_argument("--ventricle", choices=("LV", "RV"), required=True)
        cut_rules.add_arguments(p, _mm)
        p.add_argument("--voxel-size", type=_mm, default=None,
                       help=f"mm (default: the Preferences' Default Voxel Size, out of the box "
                            f"{DEFAULT_VOXEL_SIZE:g})")
        p.add_argument("--reference-size", type=_mm, default=None,
                       help="mm given to the unit reference frame (reference/hemisphere/flatten)")
        p.add_argument("--out", required=True, help="result mesh, .ply (with attributes) or .obj")
        p.add_argument("--blend", help="also save the scene as this .blend")
        p.add_argument("--render", help="also render the result to this .png (Cycles, CPU; "
                                        "a transfer inside the translucent target)")
        p.add_argument("--samples", type=int, default=16, help="Cycles samples for --render")
        p.add_argument("--resolution", type=_size, default=(640, 480), metavar="WxH",
                       help="pixels of the --render image (default 640x480)")
    return parser


def _is_number(token):
    try:
        float(token)
    except ValueError:
        return False
    return True


def _unknown_options(parser, verb, argv):
    """HeadlessError naming the first option ``verb`` does not have (before argparse's checks
    of required options, which would hide it)."""
    known = [o for action in parser.verbs[verb]._actions for o in action.option_strings]
    flags = [o for action in parser.verbs[verb]._actions if action.nargs == 0
             for o in action.option_strings]   # --help, --refine: no value
    value_next = False
    for token in argv:
        if token == "--":
            break
        if value_next:
            value_next = False
            continue
        if token.startswith("-") and len(token) > 1 and not _is_number(token):
            name = token.split("=", 1)[0]
            value_next = "=" not in token and name not in flags
            if name not in known:
                near = difflib.get_close_matches(name, known, n=1)
                hint = f"did you mean {near[0]}?" if near else f"see {parser.verbs[verb].prog} --help"
                raise HeadlessError(f"unknown option {name} for '{verb}'; {hint}")


_FLOAT_MAX = 3.4028234663852886e38     # the largest float32: a Blender float property's limit


def _property_range(owner, name, default):
    """``(hard_min, hard_max)`` of Blender property ``name`` of ``owner`` (``default`` without it)."""
    prop = owner.bl_rna.properties.get(name) if owner is not None else None
    return (int(prop.hard_min), int(prop.hard_max)) if prop is not None else default


def _resolution_range():
    return _property_range(bpy.types.RenderSettings, "resolution_x", (4, 65536))


def check_args(args):
    """Check the parsed arguments (no file is read or written). Raises HeadlessError."""
    if os.path.splitext(args.out)[1].lower() not in _EXPORTERS:
        raise HeadlessError(f"--out {args.out}: use .ply (keeps the cardiomap_* attributes) or .obj")
    for option, path, ext in (("--blend", args.blend, ".blend"), ("--render", args.render, ".png")):
        if path is not None and os.path.splitext(path)[1].lower() != ext:
            raise HeadlessError(f"{option} {path}: use a file name ending in {ext}")
    if args.voxel_size is not None:
        try:                                  # the engine's own check of a voxel size
            FrameSettings(ventricle=args.ventricle, voxel_size=args.voxel_size)
        except InputError as exc:
            raise HeadlessError(f"--voxel-size {args.voxel_size:g}: {exc}; e.g. --voxel-size "
                                f"{DEFAULT_VOXEL_SIZE:g}") from None
    if args.reference_size is not None and not (math.isfinite(args.reference_size)
                                                and args.reference_size > 0):
        raise HeadlessError(f"--reference-size {args.reference_size:g}: give a positive length "
                            "in mm, e.g. --reference-size 40")
    for option, mm in (("--voxel-size", args.voxel_size), ("--reference-size", args.reference_size)):
        if mm is not None and mm > _FLOAT_MAX:            # a Blender float property would clamp it
            raise HeadlessError(f"{option} {mm:g}: larger than Blender holds (at most "
                                f"{_FLOAT_MAX:.3g} mm); give a length in mm")
    lo, hi = _property_range(getattr(bpy.context.scene, "cycles", None), "samples", (1, 2**24))
    if not lo <= args.samples <= hi:
        raise HeadlessError(f"--samples {args.samples}: give {max(lo, 1)} to {hi} Cycles samples")
    lo, hi = _resolution_range()
    if not all(lo <= n <= hi for n in args.resolution):
        w, h = args.resolution
        raise HeadlessError(f"--resolution {w}x{h}: each side must be {lo} to {hi} pixels")
    if args.verb == "transfer":
        _check_named(args)
    cut_rules.check_args(args, HeadlessError)
    inputs = {os.path.realpath(p): o for o, p in _input_paths(args)}
    for option, path in _output_paths(args):
        if os.path.realpath(path) in inputs:
            raise HeadlessError(f"{option} {path} is also the input {inputs[os.path.realpath(path)]}"
                                ": write the result to another file (inputs are never overwritten)")
    return args


def _check_named(args):
    """Named landmarks: unique names, each given on both surfaces (no name ignored silently)."""
    for option, given in (("--landmark", args.landmark), ("--target-landmark", args.target_landmark)):
        names = [n for n, _ in given]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise HeadlessError(f"{option} {twice[0]} is given twice; give each name once")
    a, b = dict(args.landmark), dict(args.target_landmark)
    for option, mine, other, theirs in (("--landmark", a, b, "--target-landmark"),
                                        ("--target-landmark", b, a, "--landmark")):
        lone = [n for n in mine if n not in other]
        if lone:
            raise HeadlessError(f"{option} {lone[0]}={mine[lone[0]]} has no {theirs} of that name: "
                                f"give {theirs} {lone[0]}=INDEX too, or leave it out")


def _check_named_indices(args, counts):
    """Named landmark indices within their file's vertices (counts from :func:`check_inputs`)."""
    for option, path, given in (("--landmark", args.surface, args.landmark),
                                ("--target-landmark", args.target, args.target_landmark)):
        n = counts[path][0]
        for name, index in given:
            if index >= n:
                raise HeadlessError(f"{option} {name}={index}: {path} has {n} vertices (0 to "
                                    f"{n - 1}); give a vertex index of that file")


def parse_args(argv, prog="cardiomap"):
    """Parse and check ``argv`` (no file read or written); raises HeadlessError (one line)."""
    argv = list(argv)
    if not argv or argv[0] not in VERBS and argv[0] not in ("-h", "--help"):
        argv = ["transfer", *argv]
    parser = build_parser(prog)
    if argv[0] in VERBS:
        _unknown_options(parser, argv[0], argv[1:])
    return check_args(parser.parse_args(argv))


def _input_paths(args):
    paths = [("--surface", args.surface)]
    if args.verb != "flatten":
        paths.append(("--detailed", args.detailed))
    if args.verb == "transfer":
        paths.append(("--target", args.target))
    return paths


def _output_paths(args):
    return [(o, p) for o, p in (("--out", args.out), ("--render", args.render),
                                ("--blend", args.blend)) if p is not None]


def _existing_parent(folder):
    """The nearest folder or file that exists on the way up from ``folder``."""
    folder = os.path.abspath(folder)
    while not os.path.exists(folder):
        folder = os.path.dirname(folder)
    return folder


def check_outputs(args):
    """Every output can be written (its folder exists or can be made, is writable, the file is
    not a folder), before any work. Writes nothing. Raises HeadlessError."""
    for option, path in _output_paths(args):
        full = os.path.abspath(path)
        if os.path.isdir(full):
            raise HeadlessError(f"{option} {path} is a folder: give a file name")
        parent = _existing_parent(os.path.dirname(full))
        if not os.path.isdir(parent):
            raise HeadlessError(f"{option} {path}: {parent} is a file, not a folder; choose "
                                "another place for the output")
        try:
            fd, probe = tempfile.mkstemp(prefix=".cardiomap-probe-", dir=parent)
            os.close(fd)
            os.remove(probe)
            if os.path.exists(full):
                with open(full, "ab"):           # opened for writing, nothing written
                    pass
        except OSError as exc:
            where = full if os.path.exists(full) else parent
            raise HeadlessError(f"{option} {path}: cannot write {where} ({exc.strerror}); choose "
                                "a file in a folder you can write to") from None


def check_inputs(args):
    """Every input mesh file exists and reads cleanly with the engine's reader, before anything
    is imported; returns ``{path: (vertices, triangles)}`` (counts). Raises HeadlessError."""
    counts = {}
    for option, path in _input_paths(args):
        if not os.path.isfile(path):
            raise HeadlessError(f"{option} {path}: no such file")
        counts[path] = read_checked(path, option)
    return counts


def read_checked(path, option=None):
    """(vertices, triangles) of mesh file ``path`` read with the engine's reader ``core.read_mesh``
    (which checks header counts against the file's size and every face index). Raises
    HeadlessError naming the file and what to do."""
    try:
        V, F = read_mesh(path)
    except CardioMapError as exc:
        raise HeadlessError(f"{option} {exc}" if option else str(exc)) from None
    return len(V), len(F)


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


def import_mesh(path, option=None, counts=None):
    """Import one mesh file with Blender's importer; return the new object.

    The file is first read and checked with the engine's reader (``counts``: its vertex and
    triangle counts when already read); a mesh Blender imports with other counts (a face
    dropped, vertices merged: landmark indices would not match the file) is refused.
    """
    label = f"{option} {path}" if option else path
    if not os.path.isfile(path):
        raise HeadlessError(f"{label}: no such file")
    n_v, n_f = counts if counts is not None else read_checked(path, option)
    op, kw = _IMPORTERS[os.path.splitext(path)[1].lower()]
    before = set(bpy.data.objects)
    run_op(f"wm.{op}", filepath=os.path.abspath(path), **kw)
    new = [ob for ob in bpy.data.objects if ob not in before]
    meshes = [ob for ob in new if selection.is_mesh(ob)]
    if len(meshes) != 1:
        for ob in new:
            bpy.data.objects.remove(ob)
        raise HeadlessError(f"{label}: expected one mesh, the importer made {len(meshes)}")
    ob = meshes[0]
    got = (len(ob.data.vertices), len(bridge.triangles(ob.data)))
    if got != (n_v, n_f):
        for other in new:
            bpy.data.objects.remove(other)
        raise HeadlessError(f"{label}: Blender's importer made {got[0]} vertices and {got[1]} "
                            f"triangles of the file's {n_v} and {n_f} (it drops degenerate and "
                            "duplicate faces and faces with bad indices; nothing is dropped "
                            "silently here): remove them (core.repair_surface, or Repair Surface "
                            "in Blender) and write the mesh again")
    return ob


def _surface(path, septal, apex, args, option, counts, named=()):
    ob = import_mesh(path, option, counts.get(path))
    named = dict(named)
    if args.cut is not None:           # landmarks of the uncut file -> the cut surface
        ob, septal, apex, named = cut_rules.cut_surface(ob, septal, apex, named, args,
                                                           f"{option} {path}", HeadlessError)
    s = ob.cardiomap
    s.role, s.ventricle = 'SURFACE', args.ventricle
    s.septal_left, s.septal_right = septal
    s.apex_auto = apex is None
    s.apex = -1 if apex is None else apex
    if args.voxel_size is not None:
        bridge.set_length_mm(s, "voxel_size", args.voxel_size, bpy.context.scene, ob)
    _add_named(ob, named.items())
    return ob


def _add_named(ob, given):
    """The named landmarks ``[(name, vertex)]`` on surface ``ob``, as Add Named Landmark sets them."""
    for name, index in given:
        item = ob.cardiomap.named_landmarks.add()
        item.label, item.vertex = name, index
        record_position(item, "vertex")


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
    """Write ``ob`` to ``path``: .ply through :func:`.ply_export.write_ply` (every point attribute
    with its own type: ``cardiomap_flag`` an int property), .obj with Blender's exporter."""
    op, kw = _EXPORTERS[os.path.splitext(path)[1].lower()]
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    activate(ob)
    with _at_origin(ob):
        if op is None:
            ply_export.write_ply(ob, os.path.abspath(path))
        else:
            run_op(f"wm.{op}", filepath=os.path.abspath(path), **kw)


class _Outputs:
    """Output files written under temporary names beside their final ones, renamed together by
    :meth:`commit` once all are done; :meth:`discard` removes the temporary files (and the
    folders made for them)."""

    def __init__(self):
        self.pairs, self.made = [], []

    def staged(self, path):
        final = os.path.abspath(path)
        folder = os.path.dirname(final)
        missing = []
        while not os.path.exists(folder):
            missing.append(folder)
            folder = os.path.dirname(folder)
        os.makedirs(os.path.dirname(final), exist_ok=True)
        self.made += reversed(missing)
        stem, ext = os.path.splitext(os.path.basename(final))
        tmp = os.path.join(os.path.dirname(final), f".{stem}.cardiomap-partial-{os.getpid()}{ext}")
        self.pairs.append((tmp, final))
        return tmp

    def commit(self):
        for tmp, final in self.pairs:
            os.replace(tmp, final)
        self.pairs = []

    def discard(self):
        for tmp, _ in self.pairs:
            if os.path.exists(tmp):
                os.remove(tmp)
        for folder in reversed(self.made):
            try:
                os.rmdir(folder)            # only if still empty
            except OSError:
                pass
        self.pairs = self.made = []


@contextmanager
def _blender_errors(option, path):
    """A Blender operator's RuntimeError (render, save) as a HeadlessError naming the output."""
    try:
        yield
    except RuntimeError as exc:
        text = " ".join(str(exc).split()).removeprefix("Error: ")
        raise HeadlessError(f"{option} {path}: {text or 'Blender could not write it'}") from None


def _import_scene(args, counts):
    """Import S (and M, T) into the empty scene; return (surface, detailed, target)."""
    surface = _surface(args.surface, args.septal, args.apex, args, "--surface", counts,
                       getattr(args, "landmark", ()))
    detailed = target = None
    if args.verb != "flatten":
        detailed = import_mesh(args.detailed, "--detailed", counts.get(args.detailed))
        detailed.cardiomap.role = 'DETAILED'
        detailed.cardiomap.surface = surface
    if args.verb == "transfer":
        target = _surface(args.target, args.target_septal, args.target_apex, args, "--target",
                          counts, args.target_landmark)
        bpy.context.scene.cardiomap.target = target
        bpy.context.scene.cardiomap.refine_correspondence = args.refine
    for option, ob in (("--surface", surface), ("--target", target)):
        if ob is not None:              # cut state, landmarks: before any frame is built
            try:
                frame_request(bpy.context, ob)
            except CardioMapError as exc:
                raise HeadlessError(f"{option}: {exc}") from None
    return surface, detailed, target


def check(argv, prog="cardiomap"):
    """Every check made before any work: arguments, outputs writable, input files read and
    checked with the engine's reader. Returns ``(args, counts)``; raises HeadlessError (or the
    engine's CardioMapError). Imports nothing into Blender, writes nothing."""
    args = parse_args(argv, prog)
    check_outputs(args)
    counts = check_inputs(args)
    if args.verb == "transfer":
        _check_named_indices(args, counts)
    cut_rules.check_files(args, HeadlessError)
    return args, counts


def run(args, counts=None):
    """Run one verb; return the result object. Prints what it did with timings.

    ``counts``: what :func:`check_inputs` returned, when :func:`check` already ran.
    """
    if counts is None:
        check_outputs(args)
        counts = check_inputs(args)
    bpy.ops.wm.read_homefile(use_empty=True)        # no factory cube, camera or light
    scene = bpy.context.scene
    scene.cardiomap.units = 'MILLIMETRE'
    t0 = time.perf_counter()
    surface, detailed, target = _import_scene(args, counts)
    if args.reference_size is not None:               # mm, in the unit of the mesh mapped
        bridge.set_length_mm(scene.cardiomap, "reference_size", args.reference_size, scene,
                             detailed if detailed is not None else surface)
    print(f"cardiomap: imported and checked in {time.perf_counter() - t0:.1f} s")
    print(f"cardiomap: note: every surface is mapped as an {args.ventricle} ("
          f"{'unit disk' if args.ventricle == 'LV' else 'half disk'}, --ventricle); the engine "
          "does not tell an LV surface from an RV one, so check that option")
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
    outputs = _Outputs()
    try:
        export_object(result, outputs.staged(args.out))
        if args.render:
            t1 = time.perf_counter()
            with _blender_errors("--render", args.render):
                render.render_png([result], outputs.staged(args.render), samples=args.samples,
                                  resolution=args.resolution,
                                  translucent=[target] if target is not None else [])
            print(f"cardiomap: rendered {args.render} in {time.perf_counter() - t1:.1f} s")
        if args.blend:
            with _blender_errors("--blend", args.blend):
                bpy.ops.wm.save_as_mainfile(filepath=outputs.staged(args.blend),
                                            check_existing=False, copy=True)
        outputs.commit()
    finally:
        outputs.discard()
    print(f"cardiomap: wrote {args.out} ({len(result.data.vertices)} vertices)"
          + "".join(f", {p}" for p in (args.render, args.blend) if p))
    print(f"cardiomap: done in {time.perf_counter() - t0:.1f} s")
    return result


def main(argv, prog="cardiomap"):
    """Parse ``argv`` and run; return an exit code. Errors: one line on stderr, code 1."""
    try:
        run(*check(argv, prog))
    except (HeadlessError, CardioMapError, OSError) as exc:
        text = " ".join(str(exc).split()) or type(exc).__name__
        print(f"{prog}: error: {text}", file=sys.stderr)
        return 1
    return 0
