"""Small mesh helpers shared by the synthetic generators (private).

Boundary loop, base plane, orientation, merging (normals and angles: core.common.geometry).  Lengths in mm.
"""

import numpy as np

from ..errors import InputError
from ..frame.align import boundary_centroid
from ..mesh.surface import boundary_loops

__all__ = []


def _boundary_loop(F, name="S"):
    """The single boundary loop of ``F`` (winding order), (k,) int64; InputError otherwise."""
    loops = boundary_loops(F)
    if len(loops) != 1:
        raise InputError(f"{name} has {len(loops)} boundary loops; a bounding surface needs "
                         "exactly one (the base): fill the holes or cut off the other openings "
                         "(core.repair_surface, core.cut_by_plane).")
    return loops[0]


def _cycle_order(succ, nodes, start):
    """Nodes of the cycle through ``start`` under the successor map ``succ``, in order.

    ``succ`` is a full successor array (``succ[i] == i`` for nodes not on any cycle).
    Vectorised list ranking (pointer jumping): ``O(log k)`` numpy passes, no Python loop
    over the nodes.
    """
    succ = succ.copy()
    pred = np.arange(len(succ))
    pred[succ[nodes]] = nodes
    last = pred[start]
    succ[last] = last                       # cut the cycle into a list ending at `last`
    dist = np.zeros(len(succ), dtype=np.int64)
    dist[nodes] = 1
    dist[last] = 0
    for _ in range(int(np.ceil(np.log2(max(len(nodes), 2)))) + 1):
        dist = dist + dist[succ]
        succ = succ[succ]
    sel = np.asarray(nodes)[succ[nodes] == last]
    return sel[np.argsort(-dist[sel], kind="stable")]


def _base_plane(V, loop, apex=None):
    """Centroid (arc-length weighted) and unit normal (PCA) of the boundary loop's plane.

    The normal points away from the cavity (the apex lies at negative signed distance).
    ``apex`` is a vertex index; if ``None``, the vertex farthest from the plane is used.

    Returns
    -------
    centroid : (3,) float, mm
    normal : (3,) float, unit
    apex : int
    """
    c = boundary_centroid(V, loop)
    _, _, vt = np.linalg.svd(V[loop] - c, full_matrices=False)
    n = vt[2]
    sd = (V - c) @ n
    if apex is None:
        apex = int(np.argmax(np.abs(sd)))
    if sd[apex] > 0:
        n = -n
    return c, n, int(apex)


def _closed_volume(V, F, loop):
    """Signed volume (mm^3) of S closed by a fan over its boundary loop (positive: outward)."""
    c = V[loop].mean(0)
    a, b, d = V[F[:, 0]] - c, V[F[:, 1]] - c, V[F[:, 2]] - c
    return np.einsum("ij,ij->i", a, np.cross(b, d)).sum() / 6.0


def _orient_outward(V, F):
    """Return ``F`` wound so that its normals point out of the cavity."""
    loop = _boundary_loop(F)
    if _closed_volume(V, F, loop) < 0:
        return F[:, ::-1].copy()
    return F


def _merge(meshes):
    """Concatenate a list of (V, F) into one (V, F) (components stay separate)."""
    if not meshes:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    Vs, Fs, off = [], [], 0
    for V, F in meshes:
        Vs.append(V)
        Fs.append(np.asarray(F, dtype=np.int64) + off)
        off += len(V)
    return np.concatenate(Vs), np.concatenate(Fs)
