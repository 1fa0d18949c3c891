"""Where the landmarks of a surface go when it is cut at the base (:func:`cut_by_plane`).

A base cut removes the valve rings and makes a new base edge, the cut's rim, so landmarks picked
on the uncut surface (in the file's vertex order) need a rule to land on the cut one:

- a **septal** landmark (an RV insertion, on the base edge by definition) keeps its place
  around the long axis and moves down the wall to the new base edge: it goes to the vertex of
  the cut's rim at the nearest angle around the plane's normal (the long axis of a base cut)
  through the rim's centroid. A septal landmark on the rim stays where it is;
- the **apex** and **named** landmarks follow their vertex (``CutInfo.vertex_map``); one whose
  vertex the cut removed is refused, naming it.
"""

import numpy as np

from ..errors import InputError

__all__ = ["landmarks_after_cut"]


def _rim(info, n2):
    """Vertices of the cut's rim: the boundary loop of the cut mesh with most vertices on the plane."""
    on_plane = np.zeros(n2, bool)
    on_plane[np.asarray(info.new_vertices, np.int64)] = True
    snapped = np.asarray(info.vertex_map, np.int64)[np.asarray(info.snapped_vertices, np.int64)]
    on_plane[snapped[snapped >= 0]] = True                # snapped: input indices, kept ones
    loops = [np.asarray(lp, np.int64) for lp in info.boundary_loops]
    counts = [int(on_plane[lp].sum()) for lp in loops]
    if not loops or max(counts) == 0:
        raise InputError("the cut made no new base edge (no boundary loop of the cut mesh lies on "
                         "the plane): the plane misses the surface; check the cut", fix="cut_by_plane")
    return loops[int(np.argmax(counts))]


def _index(value, n, what):
    try:
        i = int(value)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"the {what} landmark must be a vertex index (an integer), got {value!r}") from None
    if i != value or not 0 <= i < n:
        raise InputError(f"the {what} landmark {value!r} is not a vertex of the uncut surface (it has {n} "
                         f"vertices, indices 0..{n - 1})")
    return i


def landmarks_after_cut(V, info, V2, septal, apex=None, named=None):
    """The landmarks of the uncut surface ``V`` on its cut ``V2`` (the rule: the module docstring).

    Parameters
    ----------
    V : (n, 3) float, mm
        The surface before the cut (the ``V`` given to :func:`core.cut_by_plane`).
    info : CutInfo
        What :func:`core.cut_by_plane` returned with ``V2``.
    V2 : (n2, 3) float, mm
        The cut surface.
    septal : (i_left, i_right)
        Septal landmarks, vertex indices of ``V``.
    apex : int, optional
        Apex vertex of ``V`` (None: automatic, also after the cut).
    named : dict[str, int], optional
        Named landmarks, vertices of ``V``.

    Returns
    -------
    septal : (int, int)
        Vertices of the cut's rim in ``V2``.
    apex : int or None
    named : dict[str, int]
        Vertices of ``V2``, in the order given.

    Raises
    ------
    InputError
        An index that is not a vertex of ``V``, both septal landmarks landing on one rim vertex,
        or an apex / named landmark whose vertex the cut removed (the message names it).

    Examples
    --------
    >>> from core import cut_by_plane
    >>> from core.synthetic import hemisphere
    >>> V, F = hemisphere(30.0, 3.0)                       # rim at z = 0, apex at z = -30 mm
    >>> rim = [int(i) for i in np.flatnonzero(np.isclose(V[:, 2], 0.0))[:2]]
    >>> V2, F2, info = cut_by_plane(V, F, (0.0, 0.0, -10.0), (0.0, 0.0, 1.0))
    >>> (i, j), _, _ = landmarks_after_cut(V, info, V2, rim)
    >>> bool(np.isclose(V2[i, 2], -10.0) and np.isclose(V2[j, 2], -10.0))   # on the new rim
    True
    """
    V = np.asarray(V, np.float64)
    V2 = np.asarray(V2, np.float64)
    n = len(V)
    vmap = np.asarray(info.vertex_map, np.int64)
    if len(vmap) != n:
        raise InputError(f"info is the CutInfo of a surface with {len(vmap)} vertices, V has {n}: pass the "
                         "V given to cut_by_plane")
    rim = _rim(info, len(V2))
    normal = np.asarray(info.normal, np.float64)
    e1 = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    centre = V2[rim].mean(axis=0)
    rim_angle = np.arctan2((V2[rim] - centre) @ e2, (V2[rim] - centre) @ e1)
    scale = float(np.linalg.norm(V2[rim] - centre, axis=1).mean())
    out = []
    for name, value in zip(("left septal", "right septal"), septal):
        i = _index(value, n, name)
        u = (V[i] - centre) - ((V[i] - centre) @ normal) * normal    # in the plane
        if np.linalg.norm(u) < 1e-6 * scale:
            raise InputError(f"the {name} landmark (vertex {i}) lies on the long axis of the cut: it has no "
                             "place around the axis; pick the RV insertion on the base edge", fix="septal")
        gap = np.angle(np.exp(1j * (rim_angle - np.arctan2(u @ e2, u @ e1))))
        out.append(int(rim[np.argmin(np.abs(gap))]))
    if out[0] == out[1]:
        raise InputError(f"both septal landmarks (vertices {septal[0]} and {septal[1]}) land on the same "
                         f"vertex {out[0]} of the cut's base edge: pick two RV insertions further apart",
                         fix="septal")

    def follow(value, what, fix=""):
        i = _index(value, n, what)
        if vmap[i] < 0:
            raise InputError(f"the {what} landmark (vertex {i}) lies beyond the cut and was removed: "
                             f"pick a vertex on the apex side of the plane, or cut lower", fix=fix)
        return int(vmap[i])

    apex2 = None if apex is None else follow(apex, "apex", "apex")
    named2 = {str(k): follow(v, f"named {k!r}") for k, v in (named or {}).items()}
    return (out[0], out[1]), apex2, named2
