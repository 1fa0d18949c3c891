"""The CardioMap demo: the main job on the embedded data, end to end, as a user would run it.

    python tools/demo.py                   # voxel 0.5 mm, writes out/demo/
    python tools/demo.py --quick           # voxel 1.0 mm (about 3x faster)
    python tools/demo.py --out DIR --voxel-size 0.75 --samples 32 --resolution 800x600

It needs only Python 3.11 and the package registries: it creates (once) the ``blender-5.0``
environment of tools/run_tests.py (bpy 5.0.1, numpy 1.26, scipy) under ``.venv-test/`` and runs
itself there. Inside, it builds the extension zip (tools/build_extension.py), installs it into
a temporary Blender user folder (nothing in your home directory is touched) and then:

1. imports the real Cobiveco LV endocardium (data/cobiveco_geo2) as the bounding surface S with
   Blender's PLY importer; septal landmarks from the RV surface (``core.propose_rv_insertions``,
   ``core.lv_septal_from_rv``), apex automatic;
2. makes the detailed mesh M inside S: ``core.synthetic.trabeculated_ventricle`` (the paper's
   §4.1 tubes plus a random trabecular network, seed 0);
3. takes a second, different heart as the target T: the biv-me patient LV (data/bivme_patient1,
   frame 000) cut below its valves (``core.propose_base_plane``), landmarks from its RV the same way;
4. builds both frames, flattens S, maps M to the reference frame and transfers M onto T with
   the add-on's operators (cardiomap.build_frame / flatten_surface / map_to_reference /
   transfer); the results carry cardiomap_x / _y / _depth / _flag;
5. writes demo.blend, PLY meshes, PNG renders (Cycles, CPU) of the source, the reference frame
   and the transferred result, and demo.png (the three side by side) into the output folder,
   and prints what it did with timings.
"""

import argparse
import os
import sys
import time
from pathlib import Path

TOOLS = Path(__file__).resolve().parent
ROOT = TOOLS.parent
ENV = "blender-5.0"
SOURCE_LV = ROOT / "data" / "cobiveco_geo2" / "heart_endo_lv.ply"
SOURCE_RV = ROOT / "data" / "cobiveco_geo2" / "heart_endo_rv.ply"
TARGET_LV = ROOT / "data" / "bivme_patient1" / "patient1_LV_ENDOCARDIAL_000.obj"
TARGET_RV = ROOT / "data" / "bivme_patient1" / "patient1_RV_ENDOCARDIAL_000.obj"
DEFAULT_VOXEL, QUICK_VOXEL = 0.5, 1.0
if str(TOOLS) not in sys.path:       # run_tests, blender_install, _demo_render (also from a test)
    sys.path.insert(0, str(TOOLS))
from blender_install import (  # noqa: E402
    PKG,
    InstallError,
    build_zip,
    in_blender_env,
    install,
    run_in_blender_env,
    use_temporary_user_folder,
)

REFERENCE_SIZE = 40.0          # mm given to the unit reference frame (cylinder radius and height)
VIEWS = ("source", "reference", "target")
DEFAULT_SAMPLES, DEFAULT_RESOLUTION = 8, (640, 480)    # Cycles samples (denoised), pixels


class DemoError(Exception):
    """The demo cannot go on; the message says why and what to do."""


# --- the pipeline (inside Blender, the extension enabled) ----------------------------------
class _Log:
    """Rows of the summary table: (step, seconds, details)."""

    def __init__(self, echo=print):
        self.rows, self.echo, self.t0 = [], echo, time.perf_counter()

    def add(self, step, seconds, details=""):
        self.rows.append((step, seconds, details))
        self.echo(f"demo: {step}: {seconds:.1f} s  {details}".rstrip())

    def table(self):
        w = max(len(r[0]) for r in self.rows)
        lines = [f"{'step':<{w}}  {'time s':>7}  details", "-" * (w + 30)]
        lines += [f"{s:<{w}}  {t:7.1f}  {d}" for s, t, d in self.rows]
        lines.append(f"{'total':<{w}}  {time.perf_counter() - self.t0:7.1f}")
        return "\n".join(lines)


def _timed(fn, *args, **kw):
    t0 = time.perf_counter()
    out = fn(*args, **kw)
    return out, time.perf_counter() - t0


def _landmarks_from_rv(core, V_lv, F_lv, V_rv, F_rv):
    """LV septal landmarks (i_left, i_right) from the RV surface of the same heart."""
    i, j, _ = core.propose_rv_insertions(V_lv, F_lv, V_rv, F_rv)
    left, right, info = core.lv_septal_from_rv(V_lv, F_lv, V_rv[[i, j]])
    return (left, right), info


def _cut_below_valves(core, V, F, repair=False):
    """An endocardium cut at ``core.propose_base_plane`` (optionally repaired first)."""
    if repair:      # the biv-me RV is two sheets: merge the seam so the cut leaves one loop
        V, F, _ = core.repair_surface(V, F, steps=("merge_duplicate_vertices",
                                                  "make_winding_consistent"))
    V2, F2, info = core.cut_by_plane(V, F, *core.propose_base_plane(V, F))
    return V2, F2, info


def _surface_object(ob, septal, voxel_size):
    s = ob.cardiomap
    s.role, s.ventricle = 'SURFACE', 'LV'
    s.septal_left, s.septal_right = (int(i) for i in septal)
    s.apex_auto, s.apex = True, -1
    s.voxel_size = voxel_size


def _new_object(bpy, bridge, name, V_mm, F):
    me = bridge.mesh_from_arrays(name, bridge.positions_from_mm(V_mm, bpy.context.scene), F)
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def _operator(bpy, headless, idname, ob):
    """Run CardioMap operator ``idname`` on ``ob``; return (new objects, seconds)."""
    headless.activate(ob)
    before = set(bpy.data.objects)
    seconds = headless.run_op(idname)
    return [o for o in bpy.data.objects if o not in before], seconds


def _flag_text(core, bridge, ob):
    flags = bridge.read_point_attribute(ob.data, "cardiomap_flag")
    n = int((flags != 0).sum())
    what = f" ({core.constants.describe_flags(flags)})" if n else ""
    return n, f"{n} of {len(flags)} vertices flagged{what}"


def run_demo(out_dir, voxel_size=DEFAULT_VOXEL, samples=DEFAULT_SAMPLES,
             resolution=DEFAULT_RESOLUTION, detail=None, echo=print):
    """Run the demo in this Blender session (the CardioMap extension enabled).

    Replaces the current scene. ``detail``: keyword arguments of
    ``core.synthetic.trabeculated_ventricle`` (default: its own, the paper's sizes; the test
    passes fewer tubes and strands). Returns a dict: ``objects`` (name -> bpy object: S, M, T,
    flat, reference, transferred), ``files`` (kind -> path), ``flagged`` (result -> count),
    ``unknowns`` (surface -> unknowns of its Laplace solve), ``table`` (the printed summary).
    Raises DemoError (or the engine's InputError) with the reason.
    """
    import bpy
    if PKG not in sys.modules or PKG not in bpy.context.preferences.addons:
        raise DemoError(f"the CardioMap extension is not enabled ({PKG}); run "
                        "`python tools/demo.py`, which installs it first")
    addon = sys.modules[PKG].cardiomap_addon
    core, bridge, headless, cache = (sys.modules[PKG + ".core"], addon.blender.bridge,
                                     addon.headless.pipeline, addon.jobs.cache)
    out = Path(out_dir).resolve()
    out.mkdir(parents=True, exist_ok=True)
    log = _Log(echo)
    for path in (SOURCE_LV, SOURCE_RV, TARGET_LV, TARGET_RV):
        if not path.is_file():
            raise DemoError(f"{path} is missing: the demo runs on the data embedded in the "
                            "repository (data/); restore it with git")
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = bpy.context.scene
    scene.cardiomap.units = 'MILLIMETRE'
    scene.cardiomap.reference_size = REFERENCE_SIZE

    # 1. S: the real Cobiveco LV, landmarks from its RV
    t0 = time.perf_counter()
    S = headless.import_mesh(str(SOURCE_LV))
    S.name = "S Cobiveco LV"
    VS, FS = bridge.mesh_to_arrays(S, scene)
    VR, FR = core.read_mesh(str(SOURCE_RV))[:2]
    septal_S, info = _landmarks_from_rv(core, VS, FS, VR, FR)
    _surface_object(S, septal_S, voxel_size)
    log.add("S: import Cobiveco LV + landmarks", time.perf_counter() - t0,
            f"{len(VS)} vertices, {len(FS)} triangles; septal {septal_S[0]},{septal_S[1]} "
            f"(snapped <= {info.distances.max():.1f} mm onto the base edge), apex automatic")

    # 2. M: the synthetic trabeculated LV inside S
    (VM, FM), seconds = _timed(core.synthetic.trabeculated_ventricle, VS, FS, seed=0,
                               **(detail or {}))
    M = _new_object(bpy, bridge, "M trabeculae", VM, FM)
    M.cardiomap.role, M.cardiomap.surface = 'DETAILED', S
    log.add("M: trabeculated_ventricle(S, seed=0)", seconds,
            f"{len(VM)} vertices, {len(FM)} triangles (tubes + trabecular network)")

    # 3. T: the biv-me patient LV, cut below the valves, landmarks from its RV
    t0 = time.perf_counter()
    VT, FT, cut_info = _cut_below_valves(core, *core.read_mesh(str(TARGET_LV))[:2])
    VTR, FTR, _ = _cut_below_valves(core, *core.read_mesh(str(TARGET_RV))[:2], repair=True)
    septal_T, _ = _landmarks_from_rv(core, VT, FT, VTR, FTR)
    T = _new_object(bpy, bridge, "T biv-me LV", VT, FT)
    _surface_object(T, septal_T, voxel_size)
    scene.cardiomap.target = T
    log.add("T: biv-me LV cut at the base + landmarks", time.perf_counter() - t0,
            f"{len(VT)} vertices, {len(FT)} triangles; septal {septal_T[0]},{septal_T[1]}")

    # 4. the operators
    unknowns = {}
    for ob in (S, T):
        _, seconds = _operator(bpy, headless, "cardiomap.build_frame", ob)
        frame = cache.MEMORY[ob.cardiomap.frame_key]
        unknowns[ob.name] = int(frame.report.field.get("unknowns", 0))
        log.add(f"frame of {ob.name}", seconds,
                f"{unknowns[ob.name]} unknowns at {voxel_size:g} mm, "
                f"{frame.report.field.get('iterations', 0)} CG iterations")
    results, flagged = {}, {}
    for key, idname, ob in (("flat", "cardiomap.flatten_surface", S),
                            ("reference", "cardiomap.map_to_reference", M),
                            ("transferred", "cardiomap.transfer", M)):
        new, seconds = _operator(bpy, headless, idname, ob)
        if len(new) != 1:
            raise DemoError(f"{idname} made {len(new)} objects, expected one")
        results[key] = new[0]
        flagged[key], text = _flag_text(core, bridge, new[0])
        if key == "flat":
            text = f"{len(new[0].data.vertices)} vertices of S on the unit disk"
        log.add(f"{idname.split('.')[1]} -> {new[0].name}", seconds, text)

    # 5. files: meshes, renders, the .blend
    t0 = time.perf_counter()
    objects = dict(S=S, M=M, T=T, **results)
    files = {}
    for key, ob in objects.items():
        files[key] = str(out / f"{key}.ply")
        headless.export_object(ob, files[key])
    log.add("PLY export", time.perf_counter() - t0, f"{len(objects)} meshes")
    t0 = time.perf_counter()
    from _demo_render import render_views  # tools/ (imports bpy: only here)
    files.update(render_views(core, addon, objects, septal_S, septal_T, out, samples,
                              resolution))
    log.add("renders (Cycles CPU)", time.perf_counter() - t0,
            f"{len(VIEWS)} views at {resolution[0]}x{resolution[1]}, {samples} samples")
    files["blend"] = str(out / "demo.blend")
    bpy.ops.wm.save_as_mainfile(filepath=files["blend"], check_existing=False)
    table = log.table()
    (out / "timings.txt").write_text(table + "\n")
    files["timings"] = str(out / "timings.txt")
    return dict(objects=objects, files=files, flagged=flagged, unknowns=unknowns, table=table)


# --- setting up: the environment, the extension ---------------------------------------------
def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", default=str(ROOT / "out" / "demo"), metavar="DIR",
                   help="output folder (default out/demo/)")
    p.add_argument("--voxel-size", type=float, default=None, metavar="MM",
                   help=f"voxel size of both frames in mm (default {DEFAULT_VOXEL})")
    p.add_argument("--quick", action="store_true",
                   help=f"voxel size {QUICK_VOXEL} mm (unless --voxel-size is given)")
    p.add_argument("--samples", type=int, default=DEFAULT_SAMPLES,
                   help=f"Cycles samples per render, denoised (default {DEFAULT_SAMPLES})")
    p.add_argument("--resolution", default="%dx%d" % DEFAULT_RESOLUTION, metavar="WxH",
                   help="pixels of each render (default %dx%d)" % DEFAULT_RESOLUTION)
    args = p.parse_args(argv)
    if args.voxel_size is None:
        args.voxel_size = QUICK_VOXEL if args.quick else DEFAULT_VOXEL
    if not args.voxel_size > 0:
        p.error(f"--voxel-size must be a positive number of mm, got {args.voxel_size}")
    try:
        args.resolution = tuple(int(t) for t in args.resolution.lower().split("x"))
        assert len(args.resolution) == 2 and min(args.resolution) >= 16
    except (ValueError, AssertionError):
        p.error(f"--resolution: expected WIDTHxHEIGHT (at least 16x16), got {args.resolution!r}")
    if args.samples < 1:
        p.error("--samples must be at least 1")
    return args




def _inner(args):
    user = use_temporary_user_folder("cardiomap-demo-")     # before import bpy: a fresh user folder
    t0 = time.perf_counter()
    import bpy
    try:
        install(build_zip(os.path.join(user, "dist")))
    except InstallError as exc:
        raise DemoError(str(exc)) from None
    print(f"demo: extension built and installed in {time.perf_counter() - t0:.1f} s "
          f"(Blender {bpy.app.version_string}, temporary user folder)")
    core = sys.modules[PKG + ".core"]
    try:
        result = run_demo(args.out, voxel_size=args.voxel_size, samples=args.samples,
                          resolution=args.resolution)
    except (DemoError, core.CardioMapError, sys.modules[PKG].cardiomap_addon.headless.pipeline
            .HeadlessError) as exc:
        print(f"demo: error: {exc}")
        return 1
    print("\n" + result["table"])
    print(f"\ndemo: wrote {len(result['files'])} files to {args.out}:")
    for key, path in result["files"].items():
        print(f"  {key:<14} {_shown(path)}")
    return 0


def _shown(path):
    rel = os.path.relpath(path)
    return path if rel.startswith("..") else rel


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parse_args(argv)
    if not in_blender_env(ENV):
        return run_in_blender_env(__file__, argv, ENV)
    try:
        return _inner(args)
    except DemoError as exc:
        print(f"demo: error: {exc}")
        return 1


if __name__ == "__main__":
    sys.exit(main())
