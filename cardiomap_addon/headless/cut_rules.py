"""The headless base cut: ``--cut valves|fraction|annulus`` with ``--cut-fraction``, ``--cut-depth``
and ``--cut-margin`` (issue 23).

Every bounding surface of the run (``--surface``, and ``--target`` for ``transfer``) is cut with
the same rule, as the consistent rules are meant to be used (one rule and value for every heart
compared): ``core.propose_base_plane(V, F, rule=, fraction=, depth=, margin=)`` and
``core.cut_by_plane``, keeping the apex side, exactly as *Add Cut Plane* (its Rule) and *Cut at
Plane* do in Blender. The landmarks are given on the uncut file (its vertex order) and placed on
the cut surface by ``core.landmarks_after_cut``: a septal landmark keeps its angle around the
long axis and moves down to the new base edge, the apex and named landmarks follow their vertex
(one the cut removes is refused, naming it).

Checked before any work (:func:`check_args`: an option of another rule, a value that is no
number; :func:`check_files`: the engine's cut of each file as Blender will hold it, so a rule
that crosses a valve ring or a landmark that the cut removes is refused before anything is
imported or built). Unset values are the engine's defaults (``core.constants.BASE_CUT_*``).
"""

import argparse
import math

import bpy
import numpy as np

from ...core import CardioMapError, cut_by_plane, landmarks_after_cut, propose_base_plane, read_mesh
from ..blender import bridge

__all__ = ["RULES", "add_arguments", "check_args", "check_files", "cut_arrays", "cut_surface",
           "surfaces"]

RULES = ("valves", "fraction", "annulus")
_OWN = {"cut_fraction": ("--cut-fraction", "fraction"), "cut_depth": ("--cut-depth", "annulus")}


def _number(text):
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def add_arguments(p, mm):
    """The cut options of one verb's parser (``mm``: the parser's type of a length in mm)."""
    p.add_argument("--cut", choices=RULES, default=None,
                   help="cut every bounding surface at the base with this rule first (as Add Cut "
                        "Plane's Rule, then Cut at Plane); landmarks are then vertices of the uncut "
                        "file and follow the cut (core.landmarks_after_cut)")
    p.add_argument("--cut-fraction", type=_number, default=None, metavar="F",
                   help="--cut fraction: height of the plane as a fraction of the apex-to-annulus "
                        "distance (default core.constants.BASE_CUT_FRACTION)")
    p.add_argument("--cut-depth", type=mm, default=None, metavar="MM",
                   help="--cut annulus: mm below the annulus (default core.constants.BASE_CUT_DEPTH)")
    p.add_argument("--cut-margin", type=mm, default=None, metavar="MM",
                   help="least distance of the plane below the valve rings (default "
                        "core.constants.BASE_PLANE_MARGIN)")


def _options(args):
    """The cut options given, as they would be typed (for messages)."""
    words = [f"--cut {args.cut}"]
    for name, option in (("cut_fraction", "--cut-fraction"), ("cut_depth", "--cut-depth"),
                         ("cut_margin", "--cut-margin")):
        if getattr(args, name) is not None:
            words.append(f"{option} {getattr(args, name):g}")
    return " ".join(words)


def check_args(args, error):
    """Options of another rule and non-finite values, before anything is read. Raises ``error``."""
    for name, (option, rule) in _OWN.items():
        value = getattr(args, name)
        if value is not None and args.cut != rule:
            raise error(f"{option} {value:g} is the value of --cut {rule}"
                        f"{'' if args.cut is None else f', not of --cut {args.cut}'}: give --cut {rule} "
                        f"with it, or leave {option} out")
    if args.cut_margin is not None and args.cut is None:
        raise error(f"--cut-margin {args.cut_margin:g} needs a --cut rule (valves, fraction or annulus): "
                    "give one, or leave --cut-margin out")
    for name, option in (("cut_fraction", "--cut-fraction"), ("cut_depth", "--cut-depth"),
                         ("cut_margin", "--cut-margin")):
        value = getattr(args, name)
        if value is not None and not math.isfinite(value):
            raise error(f"{option} {value}: give a finite number")


def surfaces(args):
    """``[(option, path, septal, apex, named)]`` of the bounding surfaces the cut applies to."""
    out = [("--surface", args.surface, args.septal, args.apex, dict(getattr(args, "landmark", [])))]
    if args.verb == "transfer":
        out.append(("--target", args.target, args.target_septal, args.target_apex,
                    dict(args.target_landmark)))
    return out


def cut_arrays(V, F, septal, apex, named, args, label, error):
    """The engine's cut of (V mm, F) by the rule of ``args`` and the landmarks on it.

    Returns ``(V2, F2, info, septal2, apex2, named2)``; an engine refusal is raised as ``error``
    naming the file (``label``) and the cut options.
    """
    kw = {} if args.cut_margin is None else {"margin": args.cut_margin}
    try:
        origin, normal = propose_base_plane(V, F, rule=args.cut, fraction=args.cut_fraction,
                                            depth=args.cut_depth, **kw)
        V2, F2, info = cut_by_plane(V, F, origin, normal, keep="negative")
        septal2, apex2, named2 = landmarks_after_cut(V, info, V2, septal, apex, named)
    except CardioMapError as exc:
        raise error(f"{label}: {_options(args)}: {' '.join(str(exc).split())}") from None
    return V2, F2, info, septal2, apex2, named2


def check_files(args, error):
    """The cut of every surface file as Blender will hold it (float32), before any import."""
    if args.cut is None:
        return
    for option, path, septal, apex, named in surfaces(args):
        V, F = read_mesh(path)
        cut_arrays(np.asarray(V, np.float32).astype(np.float64), F, septal, apex, named, args,
                   f"{option} {path}", error)


def cut_surface(ob, septal, apex, named, args, label, error):
    """Replace the imported surface ``ob`` by its cut (same name); return
    ``(cut object, septal, apex, named)`` on it. Prints what the cut did."""
    scene = bpy.context.scene
    V, F = bridge.mesh_to_arrays(ob, scene)
    V2, F2, info, septal2, apex2, named2 = cut_arrays(V, F, septal, apex, named, args, label, error)
    name, collections = ob.name, list(ob.users_collection)
    me = bridge.mesh_from_arrays(f"{name} cut", bridge.positions_from_mm(V2, scene, ob), F2)
    old_mesh = ob.data
    bpy.data.objects.remove(ob)
    if old_mesh.users == 0:
        bpy.data.meshes.remove(old_mesh)
    new = bpy.data.objects.new(name, me)
    for coll in collections or [scene.collection]:
        coll.objects.link(new)
    moved = "".join(f", {k} {v} -> {named2[k]}" for k, v in named.items())
    print(f"cardiomap: {label}: cut ({_options(args)}): {info.summary()}; septal "
          f"{septal[0]},{septal[1]} -> {septal2[0]},{septal2[1]} on the new base edge"
          + ("" if apex is None else f", apex {apex} -> {apex2}") + moved)
    return new, septal2, apex2, named2


