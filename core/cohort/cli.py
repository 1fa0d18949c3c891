"""Command line of the cohort tool: ``run`` (map a manifest) and ``atlas`` (aggregate a run).

::

    python -m core.cohort run MANIFEST.csv --out DIR [--workers N] [--scheduler ADDRESS]
                              [--voxel-size H] [--retry-failed] [--quiet]
    python -m core.cohort atlas DIR --out ATLAS.npz [--png ATLAS.png] [--blender PREFIX]
                              [--where COLUMN=VALUE] [--compare COLUMN=A:B] [--bins N]

Exit code 0 when every heart was mapped (run) or the atlas was written, 1 on an input error
(printed), 2 when the run finished but some hearts failed (listed in ``DIR/failures.csv``).
"""

import argparse
import os
import sys

from .. import constants as C
from ..errors import CardioMapError
from ..frame.settings import FrameSettings
from .atlas import DEPTH_BANDS, build_atlas, group_ratio, write_blender_meshes
from .runner import run_cohort

__all__ = ["main", "parser"]


def _pair(text):
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"{text!r}: write COLUMN=VALUE")
    return tuple(text.split("=", 1))


def parser(prog="python -m core.cohort"):
    """The argparse parser of the cohort tool."""
    p = argparse.ArgumentParser(prog=prog, description="Map a cohort of hearts and build atlases.")
    sub = p.add_subparsers(dest="verb", required=True)
    r = sub.add_parser("run", help="map every heart of a manifest (resumable)")
    r.add_argument("manifest", help="CSV: id,detailed,surface,ventricle,septal,apex[,partner,...]")
    r.add_argument("--out", required=True, help="output folder")
    r.add_argument("--workers", type=int, default=None,
                   help="processes on this machine (default: CPU count, limited by memory)")
    r.add_argument("--scheduler", default=None,
                   help="Dask: tcp://HOST:PORT of a running scheduler, or local:N for a LocalCluster")
    r.add_argument("--voxel-size", type=float, default=C.DEFAULT_VOXEL_SIZE, help="mm (default %(default)s)")
    r.add_argument("--hemisphere-radius", type=float, default=C.DEFAULT_HEMISPHERE_RADIUS,
                   help="mm (default %(default)s)")
    r.add_argument("--retry-failed", action="store_true", help="map failed hearts again")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    a = sub.add_parser("atlas", help="atlas of a finished run")
    a.add_argument("dir", help="folder of a finished `run`")
    a.add_argument("--out", required=True, help="atlas .npz")
    a.add_argument("--png", default=None, help="also a picture")
    a.add_argument("--blender", default=None, metavar="PREFIX",
                   help="also PREFIX_flat.ply and PREFIX_volume.ply (coloured meshes for Blender)")
    a.add_argument("--where", type=_pair, action="append", default=[], metavar="COLUMN=VALUE",
                   help="only hearts with this value in summary.csv (repeatable)")
    a.add_argument("--compare", default=None, metavar="COLUMN=A:B",
                   help="print mean(A)/mean(B) of the apical density with a 95%% bootstrap interval")
    a.add_argument("--bins", type=int, default=32)
    a.add_argument("--bands", type=float, nargs="+", default=list(DEPTH_BANDS))
    return p


def _run(args):
    settings = FrameSettings(voxel_size=args.voxel_size, hemisphere_radius=args.hemisphere_radius)
    run = run_cohort(args.manifest, args.out, workers=args.workers, scheduler=args.scheduler,
                     settings=settings, progress=not args.quiet, retry_failed=args.retry_failed)
    print(f"{len(run.summaries)} hearts: {len(run.mapped)} mapped, {len(run.skipped)} up to date, "
          f"{len(run.failed)} failed ({run.executor}, {run.wall_s:.1f} s); see {args.out}/summary.csv")
    if run.failed:
        print(f"failed: {', '.join(run.failed)} (reasons in {args.out}/failures.csv)")
        return 2
    return 0


def _compare(args):
    """The --compare line (computed before anything is written; raises on a bad group)."""
    col, _, groups = args.compare.partition("=")
    a, _, b = groups.partition(":")
    if not (col and a and b):
        raise CardioMapError(f"--compare {args.compare!r}: write COLUMN=A:B, e.g. group=dense:sparse")
    vals = [build_atlas(args.dir, args.bins, args.bands, where={**dict(args.where), col: g}).apical
            for g in (a, b)]
    ratio, lo, hi = group_ratio(*vals)
    return (f"apical density {col}={a} / {col}={b}: {ratio:.3f} (95% bootstrap interval {lo:.3f} .. "
            f"{hi:.3f}; {len(vals[0])} vs {len(vals[1])} hearts)")


def _check_outputs(*options):
    """Each (option, path) can be written: not a folder, no file where a folder must be."""
    for option, path in options:
        if path is None:
            continue
        full = os.path.abspath(path)
        if os.path.isdir(full):
            raise CardioMapError(f"{option} {path} is a folder: give a file name")
        parent = os.path.dirname(full)
        while not os.path.exists(parent):
            parent = os.path.dirname(parent)
        if not os.path.isdir(parent):
            raise CardioMapError(f"{option} {path}: {parent} is a file, not a folder; choose "
                                 "another place")


def _atlas(args):
    _check_outputs(("--out", args.out), ("--png", args.png),
                   ("--blender", None if args.blender is None else args.blender + "_flat.ply"))
    try:
        atlas = build_atlas(args.dir, args.bins, args.bands, where=dict(args.where))
        compare = _compare(args) if args.compare else None
    except MemoryError as exc:
        raise CardioMapError(f"not enough memory for this atlas ({exc}); use fewer --bins") from None
    atlas.save(args.out)
    print(f"atlas of {len(atlas.ids)} {atlas.ventricle} hearts -> {args.out}")
    if args.png:
        from .picture import plot_atlas, write_bullseyes
        plot_atlas(atlas, args.png)
        eyes = write_bullseyes(atlas, os.path.splitext(args.png)[0])
        print(f"picture -> {args.png}" + (f" (+ {len(eyes)} bull's-eyes)" if eyes else ""))
    if args.blender:
        flat, volume = write_blender_meshes(atlas, args.blender)
        print(f"Blender meshes -> {flat}" + (f", {volume}" if volume else " (no volume cell above 5 %)"))
    if compare:
        print(compare)
    return 0


def main(argv=None, prog="python -m core.cohort"):
    """Run the cohort tool with ``argv``; return the exit code (errors printed, not raised)."""
    args = parser(prog).parse_args(argv)
    try:
        return _run(args) if args.verb == "run" else _atlas(args)
    except (CardioMapError, OSError) as exc:       # OSError: an output that cannot be written
        text = str(exc)
        if isinstance(exc, OSError) and exc.filename:
            text = f"{exc.filename}: {exc.strerror}; check the path (the folder must exist or be " \
                   "creatable, and be writable)"
        print(f"error: {' '.join(text.split())}", file=sys.stderr)
        return 1
