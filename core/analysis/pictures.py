"""Pictures of the analysis, headless and without matplotlib (paper Fig. 18, 21, 23).

- :func:`bullseye`: the AHA bull's-eye of any per-segment value (seen from the apex: anterior
  up, septum left, numbering 1..17 counter-clockwise from the anterior), or the 6 RV regions on
  the RV half disk in the same look; colour bar, title, units, a caption line (the sector rule);
  returns where it drew (for sampling pixels).
- :func:`flat_map`: S laid on its planar domain, coloured by any per-vertex value, with the
  boundaries of a partition drawn.
- :func:`cylinder_top`: M in the reference cylinder seen from above (points coloured by depth,
  by label or by any value), with the boundaries of a partition drawn.
- :func:`surface_view`: a shaded orthographic view of a triangle mesh in 3-D coloured by a
  per-vertex value or label (e.g. the segments on the heart), several meshes overlaid.

All write PNG files through :mod:`core.analysis.raster` (numpy + zlib), the same in Blender.
"""

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .. import constants as C
from ..errors import InputError
from .raster import Canvas, colormap
from .sampling import warp
from .segments import aha_partition, to_bullseye

__all__ = ["Layout", "bullseye", "cylinder_top", "flat_map", "surface_view"]


@dataclass
class Layout:
    """Where a picture drew its domain: ``centre`` (x, y) px (y down), ``scale`` px per disk unit,
    ``origin`` the domain point drawn at ``centre``, ``path`` of the PNG."""
    centre: tuple
    scale: float
    origin: tuple
    path: str

    def pixel(self, xy):
        """Pixel (column, row) of domain points (k, 2) in the picture's own orientation."""
        xy = np.asarray(xy, float)
        return np.column_stack([self.centre[0] + self.scale * (xy[:, 0] - self.origin[0]),
                                self.centre[1] - self.scale * (xy[:, 1] - self.origin[1])])


def _values_by_label(values, labels):
    """Per-label values from a dict {label: value} or a sequence (label k at index k - 1)."""
    if isinstance(values, dict):
        return {int(k): float(v) for k, v in values.items()}
    v = np.asarray(values, float).ravel()
    if len(v) != len(labels):
        raise InputError(f"one value per segment is needed ({len(labels)}), got {len(v)}; pass a "
                         "dict {segment: value} to leave some out")
    return {int(lab): float(x) for lab, x in zip(labels, v)}


def _range(vals, vmin, vmax):
    finite = np.asarray([v for v in vals if np.isfinite(v)], float)
    lo = float(finite.min()) if vmin is None and len(finite) else (0.0 if vmin is None else float(vmin))
    hi = float(finite.max()) if vmax is None and len(finite) else (1.0 if vmax is None else float(vmax))
    return (lo, hi) if hi > lo else (lo - 0.5, hi + 0.5)


def _header(cv, title, size):
    if title:
        cv.text(cv.width / 2, 14 + size, title, size, anchor="center")


def _label_numbers(cv, lab, names):
    X, Y = cv.grid()
    for k in sorted(names):
        m = lab == k
        if m.any():
            img = cv.img[m].mean(axis=0)
            dark = img @ [0.3, 0.59, 0.11] < 0.45
            cv.text(X[m].mean(), Y[m].mean(), str(k), 13, (1, 1, 1) if dark else (0, 0, 0),
                    anchor="center", valign="middle")


def bullseye(values, path, title="", units="", partition=None, vmin=None, vmax=None, cmap="viridis",
             width=560, height=470, numbers=True, caption=""):
    """Write the bull's-eye plot of per-segment values as PNG -> :class:`Layout`.

    Parameters
    ----------
    values : dict {segment: value} or one value per region (region k at index k - 1); NaN = no
        data (grey)
    path : str, .png file
    title, units : str (units label the colour bar)
    partition : PolarPartition of the LV disk, an RVPartition (``ventricle == "RV"``) or None (the
        standard AHA bull's-eye: 60 degree sectors, ring radii ``constants.AHA_RING_RADII``).
        An RV partition is drawn on the RV half disk in the same look: septal edge on the left,
        outlet (P_R, anterior) up, inlet (P_L) down, the arc of the free wall on the right.
    vmin, vmax : colour range (default the values' range); cmap : "viridis" or "segments"
    caption : str, one line written under the plot (e.g. the sector rule the values used)
    """
    part = aha_partition(np.pi / 3) if partition is None else partition
    vals = _values_by_label(values, sorted(part.names))
    lo, hi = _range(vals.values(), vmin, vmax)
    bottom = 30 if caption else 0
    if getattr(part, "ventricle", "LV") == "RV":
        cv, layout, xy, inside, top = _domain_canvas("RV", width, height - bottom, title,
                                                     full_height=height)
        lab = np.zeros(inside.shape, np.int64)
        lab[inside] = part.labels(xy[inside.ravel()])
        span = (top + 20, height - bottom - 30)
    else:
        cv = Canvas(width, height)
        top = 40 if title else 12
        R = min(width - 130, height - bottom - top - 16) / 2
        cx, cy = 16 + R, top + R
        layout = Layout((cx, cy), R, (0.0, 0.0), "")
        X, Y = cv.grid()
        b = np.column_stack([((X - cx) / R).ravel(), ((cy - Y) / R).ravel()])
        inside = (np.hypot(b[:, 0], b[:, 1]) <= 1.0).reshape(X.shape)
        lab = np.zeros(X.shape, np.int64)
        lab[inside] = part.labels(to_bullseye(b[inside.ravel()]))
        span = (top + 0.1 * R, top + 1.9 * R)
    v = np.array([vals.get(int(k), np.nan) for k in lab[inside]])
    cv.paint(inside, colormap(v if cmap != "segments" else lab[inside], lo, hi, cmap))
    cv.boundaries(np.where(inside, lab, -1), (0.15, 0.15, 0.15), 1.2)
    if numbers:
        _label_numbers(cv, np.where(inside, lab, 0), part.names)
    _header(cv, title, 16)
    if caption:
        cv.text(width / 2, height - 10, caption, 12, (0.2, 0.2, 0.2), anchor="center")
    if cmap != "segments":
        cv.colourbar(width - 100, span[0], width - 80, span[1], lo, hi, units)
    layout.path = str(path)
    cv.save(path)
    return layout


def _domain_box(ventricle):
    if ventricle == "LV":
        return np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    c = C.RV_CENTER_UV
    return np.array([c[0], -1.0]), np.array([c[0] + 1.0, 1.0])


def _in_domain(xy, ventricle):
    if ventricle == "LV":
        return np.hypot(xy[:, 0], xy[:, 1]) <= 1.0
    d = xy - C.RV_CENTER_UV
    return (d[:, 0] >= 0) & (np.hypot(d[:, 0], d[:, 1]) <= 1.0)


def _domain_canvas(ventricle, width, height, title, full_height=None):
    cv = Canvas(width, height if full_height is None else full_height)
    top = 40 if title else 12
    lo, hi = _domain_box(ventricle)
    scale = min((width - 130) / (hi - lo)[0], (height - top - 16) / (hi - lo)[1])
    mid = (lo + hi) / 2
    centre = (16 + scale * (hi - lo)[0] / 2, top + scale * (hi - lo)[1] / 2)
    layout = Layout(centre, float(scale), tuple(mid), "")
    X, Y = cv.grid()
    xy = np.column_stack([mid[0] + (X.ravel() - centre[0]) / scale, mid[1] - (Y.ravel() - centre[1]) / scale])
    inside = _in_domain(xy, ventricle).reshape(X.shape)
    return cv, layout, xy, inside, top


def _finish(cv, layout, xy, inside, partition, title, units, lo, hi, cmap, top, path, caption=""):
    if partition is not None:
        lab = np.zeros(inside.shape, np.int64)
        lab[inside] = partition.labels(xy[inside.ravel()])
        cv.boundaries(np.where(inside, lab, -1), (0.1, 0.1, 0.1), 1.0)
    else:
        cv.boundaries(inside.astype(np.int64), (0.1, 0.1, 0.1), 1.0)
    _header(cv, title, 16)
    bottom = 30 if caption else 0
    if caption:
        cv.text(cv.width / 2, cv.height - 10, caption, 12, (0.2, 0.2, 0.2), anchor="center")
    if cmap != "segments":
        cv.colourbar(cv.width - 100, top + 20, cv.width - 80, cv.height - 30 - bottom, lo, hi, units)
    layout.path = str(path)
    cv.save(path)
    return layout


def flat_map(frame, values, path, title="", units="", partition=None, vmin=None, vmax=None,
             cmap="viridis", width=560, height=470, caption=""):
    """Write S on its planar domain coloured by a per-vertex value (PNG) -> :class:`Layout`.

    ``values`` : (len(frame.vertices),) float (or labels with ``cmap="segments"``), interpolated
    linearly inside the flat triangles; the boundaries of ``partition`` are drawn on top;
    ``caption`` one line under the map (e.g. the sector rule).
    """
    vals = np.asarray(values, float).ravel()
    n = len(frame.vertices)
    if len(vals) != n:
        raise InputError(f"one value per vertex of S is needed ({n}), got {len(vals)}")
    extra = len(frame.flat_vertices) - n
    if extra > 0:                    # vertices added by the RV flattening: take the nearest of S
        _, j = cKDTree(frame.vertices).query(frame.flat_vertices[n:])
        vals = np.concatenate([vals, vals[j]])
    lo, hi = _range(vals, vmin, vmax)
    cv, layout, xy, inside, top = _domain_canvas(frame.ventricle, width, height - (30 if caption else 0),
                                                 title, full_height=height)
    mask, tri, bary = cv.triangles(layout.pixel(warp(frame, frame.flat_uv)), frame.flat_faces)
    inside &= mask
    tv, b = vals[frame.flat_faces[tri[inside]]], bary[inside]
    if cmap == "segments":           # labels: the nearest corner's, no blending
        v = tv[np.arange(len(tv)), np.argmax(b, axis=1)]
    else:
        v = np.einsum("ij,ij->i", b, tv)
    cv.paint(inside, colormap(v, lo, hi, cmap))
    return _finish(cv, layout, xy, inside, partition, title, units, lo, hi, cmap, top, path, caption)


def cylinder_top(coords, path, ventricle="LV", values=None, title="", units="", partition=None,
                 vmin=None, vmax=None, cmap="viridis", width=560, height=470, point_size=1.5):
    """Write M in the reference cylinder seen from above (PNG) -> :class:`Layout`.

    Parameters
    ----------
    coords : (n, 3) float, M's reference coordinates (x, y, d)
    values : (n,) float or None (colour by depth d); labels with ``cmap="segments"``
    point_size : float, px, the size of each drawn point
    Points nearer the top (larger d) are drawn over deeper ones.
    """
    Cc = np.asarray(coords, float)
    if Cc.ndim != 2 or Cc.shape[1] != 3:
        raise InputError(f"coords must be an (n, 3) array of (x, y, d), got shape {Cc.shape}")
    vals = Cc[:, 2] if values is None else np.asarray(values, float).ravel()
    if len(vals) != len(Cc):
        raise InputError(f"one value per point is needed ({len(Cc)}), got {len(vals)}")
    lo, hi = _range(vals, vmin, vmax)
    cv, layout, xy, inside, top = _domain_canvas(ventricle, width, height, title)
    cv.paint(inside, (0.96, 0.96, 0.96))
    ok = np.all(np.isfinite(Cc), axis=1)
    order = np.flatnonzero(ok)[np.argsort(Cc[ok, 2], kind="stable")]
    px = layout.pixel(Cc[order, :2]) * cv.ss
    col = colormap(vals[order], lo, hi, cmap)
    H, W = cv.img.shape[:2]
    r = max(round(point_size * cv.ss / 2), 0)
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            ix = np.clip(np.floor(px[:, 0]).astype(np.int64) + dx, 0, W - 1)
            iy = np.clip(np.floor(px[:, 1]).astype(np.int64) + dy, 0, H - 1)
            cv.img[iy, ix] = col              # later (higher) points overwrite deeper ones
    return _finish(cv, layout, xy, inside, partition, title, units, lo, hi, cmap, top, path)


def _view_basis(direction, up):
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    u = np.asarray(up, float) - (np.asarray(up, float) @ d) * d
    if np.linalg.norm(u) < 1e-9:
        raise InputError("the up vector of the view must not be parallel to its direction")
    u /= np.linalg.norm(u)
    return np.cross(d, u), u, d                   # right, up, forward


def surface_view(meshes, path, direction=(0.0, 1.0, 0.0), up=(0.0, 0.0, 1.0), title="", units="",
                 vmin=None, vmax=None, cmap="viridis", width=560, height=470):
    """Write a shaded orthographic view of meshes (PNG) -> :class:`Layout` (of the first mesh).

    Parameters
    ----------
    meshes : list of (V (n, 3) mm, F (m, 3) int, values (n,) or None, colour or None): a mesh
        is coloured by its values through ``cmap`` (labels with "segments"), else by ``colour``
        (RGB in [0, 1], default light grey); nearer triangles hide farther ones
    direction, up : the viewing direction (from the eye into the scene) and the screen's up
    """
    right, upv, fwd = _view_basis(direction, up)
    allV = np.concatenate([np.asarray(m[0], float) for m in meshes])
    vals = [np.asarray(m[2], float) for m in meshes if m[2] is not None]
    lo, hi = _range(np.concatenate(vals) if vals else [0.0, 1.0], vmin, vmax)
    cv = Canvas(width, height)
    top = 40 if title else 12
    P2 = np.column_stack([allV @ right, allV @ upv])
    pmin, pmax = P2.min(axis=0), P2.max(axis=0)
    avail = np.array([width - (130 if vals and cmap != "segments" else 32), height - top - 16])
    scale = float(np.min(avail / np.maximum(pmax - pmin, 1e-9)))
    mid = (pmin + pmax) / 2
    layout = Layout((16 + avail[0] / 2, top + avail[1] / 2), scale, tuple(mid), str(path))
    tris, cols, depth = [], [], []
    for V, F, values, colour in meshes:
        V, F = np.asarray(V, float), np.asarray(F, np.int64)
        T = V[F]
        n = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
        n /= np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
        shade = 0.35 + 0.65 * np.abs(n @ fwd)     # two-sided Lambert light from the eye
        if values is not None:
            v = np.asarray(values, float)[F]
            if cmap == "segments":
                v = np.where((v[:, 0] == v[:, 1]) | (v[:, 0] == v[:, 2]), v[:, 0], v[:, 1])
            else:
                v = v.mean(axis=1)
            base = colormap(v, lo, hi, cmap)
        else:
            base = np.broadcast_to(np.asarray(colour if colour is not None else (0.8, 0.8, 0.8), float),
                                   (len(F), 3))
        tris.append(T)
        cols.append(base * shade[:, None])
        depth.append(T.mean(axis=1) @ fwd)
    T = np.concatenate(tris)
    order = np.argsort(-np.concatenate(depth), kind="stable")        # far to near
    T, col = T[order], np.concatenate(cols)[order]
    pix = layout.pixel(np.column_stack([T.reshape(-1, 3) @ right, T.reshape(-1, 3) @ upv]))
    mask, tri, _ = cv.triangles(pix, np.arange(len(pix)).reshape(-1, 3))
    cv.paint(mask, col[tri[mask]])
    _header(cv, title, 16)
    if vals and cmap != "segments":
        cv.colourbar(width - 100, top + 20, width - 80, height - 30, lo, hi, units)
    cv.save(path)
    return layout
