"""One heart of a cohort: read, surface, landmarks, frame, forward map, segments, outputs.

:func:`map_heart` runs in a worker process (process pool or Dask) and never raises for a bad
heart: it returns (and writes) a summary with ``status`` ``"ok"`` or ``"failed"`` and the reason.
Outputs are written into a temporary folder that is renamed to ``hearts/<id>`` only when
complete, so a killed run leaves no folder that looks finished.

Automatic landmarks (empty ``septal``):

- a ``partner`` row (the other ventricle of the same heart): RV insertions from
  :func:`core.frame.autolandmarks.propose_rv_insertions`; an LV takes
  :func:`~core.frame.autolandmarks.lv_septal_from_rv` of them (paper §3.1);
- an LV alone: the septum is taken to face world +x (scanner convention of the manifest's
  meshes): P_L, P_R are the base-rim vertices at azimuth -60 / +60 degrees about the rim's
  centroid, measured in the best-fitting base plane from the projection of +x,
  counter-clockwise seen from the base (the rule of :func:`core.synthetic.lv_ellipsoid_landmarks`);
- an RV alone: refused (no rule finds the septum of an RV without its LV).
"""

import hashlib
import json
import os
import shutil
import time
import traceback
import uuid

import numpy as np

from .. import constants as C
from ..common.parallel import thread_limit
from ..errors import InputError
from ..frame.align import boundary_centroid
from ..frame.autolandmarks import apex_auto, lv_septal_from_rv, propose_rv_insertions
from ..frame.base import base_frame
from ..frame.build import build_frame
from ..frame.field import grid_bytes
from ..frame.settings import FrameSettings
from ..io import read_mesh, write_mesh
from ..mesh.extract import bounding_surface, long_axis
from ..mesh.surface import boundary_loops
from ._regions import MEASURES, apical_density, heart_measures

__all__ = ["heart_settings", "map_heart", "record_failure", "heart_key", "estimate_bytes",
           "OUTPUT_VERSION"]

OUTPUT_VERSION = 1     # layout of a heart's outputs; a change invalidates every stored heart


def heart_settings(settings, spec):
    """The run's :class:`FrameSettings` with the heart's ventricle."""
    return (settings or FrameSettings()).replace(ventricle=spec.ventricle)


def _file_digest(path, h):
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)


def heart_key(spec, settings):
    """Content hash (hex) of everything a heart's outputs depend on: files, row, settings, versions."""
    h = hashlib.sha256()
    for s in (spec, spec.partner):
        if s is None:
            continue
        desc = dict(ventricle=s.ventricle, septal=s.septal, apex=s.apex,
                    surface=s.surface is not None, closing=s.closing)
        h.update(json.dumps(desc, sort_keys=True).encode())
        for p in (s.detailed, s.surface):
            if p is not None:
                _file_digest(p, h)
    fs = heart_settings(settings, spec)
    h.update(json.dumps(dict(settings=dict(fs.to_dict(), radial_exponent=fs.exponent),
                             frame=C.FRAME_FORMAT_VERSION, outputs=OUTPUT_VERSION),
                        sort_keys=True).encode())
    return h.hexdigest()


def _surface(spec, settings, notes):
    """(S_V, S_F) of a heart: read, or extracted from M (:func:`core.bounding_surface` with its
    default dilation, at the run's voxel size or the dilation if smaller)."""
    if spec.surface is not None:
        return read_mesh(spec.surface)
    MV, MF = read_mesh(spec.detailed)
    h = min(settings.voxel_size, C.EXTRACT_DILATION)        # the extraction needs dilation >= voxel
    SV, SF, rep = bounding_surface(MV, MF, voxel_size=h, closing=spec.closing)
    notes.append(f"S extracted from M at {h:g} mm: {len(SV)} vertices, "
                 f"{rep.n_outside} vertices of M outside S")
    return SV, SF


def _lv_septal_plus_x(V, F):
    """LV alone: base-rim vertices at azimuth -60 / +60 degrees from world +x (module docstring)."""
    loop = boundary_loops(F)
    if len(loop) != 1:
        raise InputError(f"S has {len(loop)} boundary loops; it must have one (the base)")
    loop = loop[0]
    c = boundary_centroid(V, loop)
    n = base_frame(V, loop, apex_auto(V, F)).axes[2]        # base-plane normal, out of the cavity
    u = np.array([1.0, 0.0, 0.0]) - n[0] * n
    if np.linalg.norm(u) < 0.3:
        raise InputError("the LV's long axis is nearly along world x, so the +x septum rule is "
                         "undefined; give septal landmarks in the manifest or a partner RV row")
    u /= np.linalg.norm(u)
    w = np.cross(n, u)
    P = V[loop] - c
    az = np.arctan2(P @ w, P @ u)
    target = np.radians([-60.0, 60.0])
    d = np.abs(np.angle(np.exp(1j * (az[None, :] - target[:, None]))))
    i, j = loop[np.argmin(d, axis=1)]
    return int(i), int(j)


def _landmarks(spec, SV, SF, settings, notes):
    """(septal, rule) of a heart (module docstring)."""
    if spec.septal is not None:
        return spec.septal, "manifest"
    if spec.partner is not None:
        PV, PF = _surface(spec.partner, settings, [])
        lv, rv = ((SV, SF), (PV, PF)) if spec.ventricle == "LV" else ((PV, PF), (SV, SF))
        i, j, info = propose_rv_insertions(*lv, *rv)
        notes += info.notes
        if spec.ventricle == "RV":
            return (i, j), f"RV insertions next to partner {spec.partner.id}"
        i, j, info = lv_septal_from_rv(SV, SF, rv[0][[i, j]])
        notes += info.notes
        return (i, j), f"LV septal from partner RV {spec.partner.id}"
    if spec.ventricle == "RV":
        raise InputError("an RV without septal landmarks needs a partner LV row (column 'partner') "
                         "or septal indices 'i;j' in the manifest")
    return _lv_septal_plus_x(SV, SF), "LV alone: septum towards world +x"


def estimate_bytes(spec, settings):
    """Estimated peak bytes of a heart's frame build (the field grid's guard, :func:`grid_bytes`).

    With a surface: its base frame.  Without (S extracted from M): M's long axis and extent,
    grown by the extraction's dilation.
    """
    if spec.surface is not None:
        V, F = read_mesh(spec.surface)
        loop = boundary_loops(F)[0]
        X = base_frame(V, loop, apex_auto(V, F)).to_local(V)
    else:
        V, F = read_mesh(spec.detailed)
        a = long_axis(V, F)
        e1 = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        X = (V - V.mean(0)) @ np.stack([e1, np.cross(a, e1), a]).T
        X[:, :2] -= X[:, :2].mean(0)
        X[:, 2] -= X[:, 2].max()
        lo, hi = X.min(0) - C.EXTRACT_DILATION - settings.voxel_size, X.max(0)
        X = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return grid_bytes(X, settings.voxel_size, settings.hemisphere_radius)[1]


def _flag_report(flags):
    bad = np.flatnonzero(flags)
    return dict(count=int(len(bad)),
                by_reason={name: int(np.count_nonzero(flags & bit))
                           for bit, name in C.FLAG_NAMES.items() if np.any(flags & bit)},
                points=[[int(i), int(flags[i]),
                         ", ".join(n for b, n in C.FLAG_NAMES.items() if flags[i] & b)] for i in bad])


def _compute(spec, settings, tmp):
    """Map one heart into ``tmp`` -> the summary's result fields (raises on failure)."""
    t, notes, timings = time.perf_counter(), [], {}

    def lap(name):
        nonlocal t
        now = time.perf_counter()
        timings[name] = now - t
        t = now

    MV, MF = read_mesh(spec.detailed)
    lap("read")
    SV, SF = _surface(spec, settings, notes)
    lap("surface")
    septal, rule = _landmarks(spec, SV, SF, settings, notes)
    lap("landmarks")
    frame = build_frame(SV, SF, septal=septal, apex=spec.apex, settings=heart_settings(settings, spec))
    lap("frame")
    coords, flags = frame.forward(MV, return_flags=True)
    lap("forward")
    measures, labels, table, shares = heart_measures(frame, MV, MF, coords)
    lap("measures")
    frame.save(os.path.join(tmp, "frame.npz"))
    write_mesh(os.path.join(tmp, "reference.ply"), coords, MF,
               point_data=dict(cardiomap_x=coords[:, 0], cardiomap_y=coords[:, 1],
                               cardiomap_depth=coords[:, 2], cardiomap_flag=flags.astype(np.int32),
                               cardiomap_segment=labels.astype(np.int32)))
    table.to_csv(os.path.join(tmp, "measures.csv"))
    lap("write")
    lm = frame.landmarks
    return dict(counts=dict(surface_vertices=len(SV), surface_faces=len(SF), detailed_vertices=len(MV),
                            detailed_faces=len(MF), flagged=int(np.count_nonzero(flags))),
                landmarks=dict(septal=[int(lm.left), int(lm.right)], apex=int(lm.apex),
                               apex_automatic=bool(lm.apex_automatic), rule=rule),
                notes=notes + list(frame.report.notes),
                field={k: v for k, v in frame.report.field.items() if not k.endswith("_seconds")},
                frame_timings=dict(frame.report.timings, **{k: v for k, v in frame.report.field.items()
                                                            if k.endswith("_seconds")}),
                timings=timings,
                flagged=_flag_report(flags), measures=list(MEASURES),
                segments={str(k): v for k, v in measures.items()},
                surface_area_shares={str(k): v for k, v in shares.items()},
                apical_density=apical_density(spec.ventricle, measures, shares))


def _reason(exc):
    if isinstance(exc, MemoryError):
        return "out of memory: " + (str(exc) or "the frame does not fit; use a larger --voxel-size")
    return f"{type(exc).__name__}: {exc}"


def _publish(tmp, final):
    """Rename the finished ``tmp`` folder to ``final`` (replacing an older one)."""
    old = f"{tmp}.old"
    for _ in range(5):                   # another writer of the same heart may publish meanwhile
        if os.path.exists(final):
            os.rename(final, old)
        try:
            os.rename(tmp, final)
            break
        except OSError:
            continue
    shutil.rmtree(old, ignore_errors=True)


def _dump(obj, path):
    with open(path, "w") as fh:
        json.dump(obj, fh, indent=1, sort_keys=True, allow_nan=True)
        fh.flush()
        os.fsync(fh.fileno())


def _start(spec, settings, hearts_dir):
    tmp = os.path.join(hearts_dir, f".tmp-{spec.id}-{uuid.uuid4().hex[:12]}")
    os.makedirs(tmp)
    summary = dict(id=spec.id, ventricle=spec.ventricle, extra=dict(spec.extra),
                   inputs=dict(detailed=spec.detailed, surface=spec.surface),
                   settings=heart_settings(settings, spec).to_dict(), status="ok", reason="")
    return tmp, summary


def _finish(tmp, summary, hearts_dir):
    _dump(summary, os.path.join(tmp, "summary.json"))
    _publish(tmp, os.path.join(hearts_dir, summary["id"]))
    return summary


def record_failure(spec, settings, hearts_dir, key, reason):
    """Write the summary of a heart that could not be mapped at all (e.g. its worker died)."""
    tmp, summary = _start(spec, settings, hearts_dir)
    summary.update(status="failed", reason=reason, key=key or "", timings={})
    return _finish(tmp, summary, hearts_dir)


def map_heart(spec, settings, hearts_dir, key=None, threads=None):
    """Map one heart and write ``hearts_dir/<id>/`` -> its summary dict (never raises for the heart).

    Parameters
    ----------
    spec : HeartSpec
    settings : FrameSettings or None
        The run's settings (default ``FrameSettings()``); the ventricle is each heart's own.
    hearts_dir : str, the run's ``DIR/hearts``
    key : str, optional, :func:`heart_key` (computed if not given)
    threads : int, optional
        Most threads the heart's traces may use (None: all cores); a batch running one heart per
        core passes 1.  The outputs do not depend on it.

    Returns
    -------
    dict
        The content of ``summary.json``: ``id``, ``status`` (``"ok"`` / ``"failed"``),
        ``reason``, ``key``, ``extra`` and, when ok, counts, landmarks, flagged points with
        reasons, timings (s) and per-segment measures.
    """
    t0 = time.perf_counter()
    settings = settings or FrameSettings()
    tmp, summary = _start(spec, settings, hearts_dir)
    try:
        summary["key"] = key or heart_key(spec, settings)
        with thread_limit(threads):
            summary.update(_compute(spec, settings, tmp))
    except Exception as exc:                         # a bad heart must not stop the batch
        for name in os.listdir(tmp):
            os.remove(os.path.join(tmp, name))
        summary.update(status="failed", reason=_reason(exc), traceback=traceback.format_exc())
        summary.setdefault("key", key or "")
    summary.setdefault("timings", {})["total"] = time.perf_counter() - t0
    return _finish(tmp, summary, hearts_dir)
