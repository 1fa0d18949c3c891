"""Topology and validation of triangle meshes (the bounding surface S).

A bounding surface S (paper §3) is one connected, manifold, consistently wound triangle mesh
with exactly one boundary loop (the base).  :func:`validate_surface` reports everything that
stops a mesh from being such a surface without ever raising for bad geometry;
:func:`require_bounding_surface` turns that report into one :class:`~core.errors.InputError`
whose message names each problem and the repair to call (see :mod:`core.mesh.repair`,
:mod:`core.mesh.cut`).

Everything is vectorized: edges are found with ``np.unique`` on integer edge keys, components
with :func:`scipy.sparse.csgraph.connected_components`; only the walk along boundary loops is
a Python loop (over boundary vertices).

Conventions: ``V`` is ``(n, 3)`` float, mm; ``F`` is ``(m, 3)`` int, vertex indices.  The three
edges of face ``f`` are ``(F[f,0], F[f,1])``, ``(F[f,1], F[f,2])``, ``(F[f,2], F[f,0])``.
"""

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order, connected_components as _cc

from ..common.checks import MAX_LISTED, as_mesh, check_arrays, listed as _list, require_indices_in_range
from ..common.geometry import face_areas, face_normals
from ..constants import ZERO_AREA_REL
from ..errors import InputError, Note

__all__ = ["edge_topology", "boundary_loops", "connected_components", "face_areas",
           "face_normals", "Problem", "SurfaceReport", "validate_surface", "surface_loop",
           "require_bounding_surface", "check_arrays", "require_indices_in_range",
           "degenerate_and_zero_area", "nonmanifold_elements"]


# ------------------------------------------------------------------------------------------
# input checks
# ------------------------------------------------------------------------------------------




def _repeated_index(F):
    return (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])


def degenerate_and_zero_area(V, F):
    """Faces that repeat a vertex index, and the other faces of zero area.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int, indices in range

    Returns
    -------
    degenerate : (m,) bool
        A vertex index appears twice.
    zero_area : (m,) bool
        Not degenerate, finite area at most ``ZERO_AREA_REL * (mean edge length)^2``
        (mean over the finite edges of ``F``).
    """
    degen = _repeated_index(F)
    if len(F) == 0:
        return degen, degen.copy()
    with np.errstate(invalid="ignore", over="ignore"):     # NaN/inf are reported elsewhere
        area = face_areas(V, F)
        he = _half_edges(F)
        el = np.linalg.norm(V[he[:, 0]] - V[he[:, 1]], axis=1)
    el = el[np.isfinite(el)]
    thr = ZERO_AREA_REL * (el.mean() ** 2 if len(el) else 0.0)
    return degen, ~degen & np.isfinite(area) & (area <= thr)


# ------------------------------------------------------------------------------------------
# topology
# ------------------------------------------------------------------------------------------
def _group_rows(A):
    """Group equal rows of a 2-D array (ints or finite floats) without ``np.unique(axis=0)``.

    Returns ``(group, first)``: ``group[i]`` is the group of row ``i``, ``first[g]`` the
    smallest row index of group ``g``.
    """
    A = np.asarray(A)
    if len(A) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    order = np.lexsort(A.T[::-1])
    s = A[order]
    new = np.ones(len(A), bool)
    new[1:] = np.any(s[1:] != s[:-1], axis=1)
    gid = np.cumsum(new) - 1
    group = np.empty(len(A), np.int64)
    group[order] = gid
    first = np.full(gid[-1] + 1, len(A), np.int64)
    np.minimum.at(first, group, np.arange(len(A)))
    return group, first


def _half_edges(F):
    """(3m, 2) directed edges, half-edge ``3 f + k`` goes ``F[f, k] -> F[f, (k+1) % 3]``."""
    return np.stack([F, np.roll(F, -1, axis=1)], axis=-1).reshape(-1, 2)


def edge_topology(F):
    """Unique undirected edges of a triangle mesh and how faces use them.

    Parameters
    ----------
    F : (m, 3) int
        Triangles (indices must be >= 0).

    Returns
    -------
    edges : (k, 2) int64
        Unique edges as sorted pairs ``(a, b)`` with ``a <= b``, in lexicographic order.
    edge_faces_count : (k,) int64
        Number of faces using each edge (1: boundary, 2: interior, > 2: non-manifold).
    face_edges : (m, 3) int64
        ``face_edges[f, k]`` indexes ``edges`` for the edge ``F[f, k] -> F[f, (k+1) % 3]``.

    Examples
    --------
    >>> edges, count, fe = edge_topology(np.array([[0, 1, 2], [2, 1, 3]]))
    >>> edges.tolist(), count.tolist()
    ([[0, 1], [0, 2], [1, 2], [1, 3], [2, 3]], [1, 1, 2, 1, 1])
    """
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    if len(F) == 0:
        return (np.zeros((0, 2), np.int64), np.zeros(0, np.int64), np.zeros((0, 3), np.int64))
    he = np.sort(_half_edges(F), axis=1)
    n = int(he.max()) + 1
    keys = he[:, 0] * n + he[:, 1]
    ukeys, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    edges = np.stack([ukeys // n, ukeys % n], axis=1)
    return edges, counts.astype(np.int64), inverse.reshape(-1, 3).astype(np.int64)


def _walk_boundary(F, n_vertices=None, topology=None):
    """Boundary loops of ``F`` and the boundary vertices that are not on a simple loop.

    ``topology``: ``edge_topology(F)`` if already computed.  Returns ``(loops,
    bad_vertices)``; loops through a bad vertex are left out.
    """
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    if len(F) == 0:
        return [], np.zeros(0, np.int64)
    n = int(F.max()) + 1 if n_vertices is None else int(n_vertices)
    he = _half_edges(F)
    edges, count, face_edges = edge_topology(F) if topology is None else topology
    is_bnd_he = (count[face_edges.reshape(-1)] == 1)
    bhe = he[is_bnd_he]                       # directed boundary half-edges
    bhe = bhe[bhe[:, 0] != bhe[:, 1]]
    if len(bhe) == 0:
        return [], np.zeros(0, np.int64)
    deg = np.bincount(bhe.reshape(-1), minlength=n)
    bad = np.flatnonzero((deg > 0) & (deg != 2))
    # the two neighbours of every degree-2 boundary vertex in the boundary graph
    ends = np.concatenate([bhe, bhe[:, ::-1]])          # (a, b) and (b, a)
    ends = ends[np.argsort(ends[:, 0], kind="stable")]
    group_start = np.searchsorted(ends[:, 0], ends[:, 0], side="left")
    slot = np.arange(len(ends)) - group_start
    two = deg[ends[:, 0]] == 2
    nb = np.full((n, 2), -1, np.int64)
    nb[ends[two, 0], slot[two]] = ends[two, 1]
    # component labels of the boundary graph; drop components touching a bad vertex
    g = sp.coo_matrix((np.ones(len(bhe)), (bhe[:, 0], bhe[:, 1])), shape=(n, n))
    _, lab = _cc(g, directed=False)
    bad_comp = np.zeros(lab.max() + 1, bool)
    bad_comp[lab[bad]] = True
    starts = np.flatnonzero((deg == 2) & ~bad_comp[lab])
    # one start per component: the smallest vertex index
    _, first = np.unique(lab[starts], return_index=True)
    starts = starts[first]
    nb0, nb1 = nb[:, 0].tolist(), nb[:, 1].tolist()
    dkeys = np.sort(bhe[:, 0] * n + bhe[:, 1])
    walks = []
    for s in starts.tolist():
        loop = [s]
        prev, cur = s, nb0[s]
        while cur != s:
            loop.append(cur)
            nxt = nb0[cur] if nb0[cur] != prev else nb1[cur]
            prev, cur = cur, nxt
        walks.append(loop)
    if not walks:
        return [], bad
    # orient along the faces' winding: most consecutive pairs must be boundary half-edges
    sizes = np.array([len(w) for w in walks])
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    flat = np.concatenate(walks).astype(np.int64)
    nxt = np.arange(len(flat)) + 1
    nxt[offsets + sizes - 1] = offsets                  # each loop closes on itself
    fwd = np.add.reduceat(np.isin(flat * n + flat[nxt], dkeys).astype(np.int64), offsets)
    bwd = np.add.reduceat(np.isin(flat[nxt] * n + flat, dkeys).astype(np.int64), offsets)
    loops = []
    for w, flip in zip(walks, (bwd > fwd).tolist()):
        loop = np.asarray(w, np.int64)
        loops.append(np.roll(loop[::-1], 1) if flip else loop)   # start vertex stays first
    loops.sort(key=lambda a: (-len(a), int(a[0])))
    return loops, bad


def boundary_loops(F):
    """Ordered boundary loops of a triangle mesh, longest first.

    Parameters
    ----------
    F : (m, 3) int
        Triangles (indices must be >= 0).

    Returns
    -------
    loops : list of (b_i,) int64
        Vertex indices of each loop in order, oriented like the faces' winding (each
        consecutive pair ``a -> b`` appears in that order in its face), starting at the
        loop's smallest vertex index; sorted by decreasing length.  Empty for a closed mesh.

    Raises
    ------
    InputError
        The boundary is not a set of simple loops (a boundary vertex with other than 2
        boundary edges, e.g. the pinch of a bowtie); the message names those vertices.
    """
    loops, bad = _walk_boundary(F)
    if len(bad):
        raise InputError(f"the boundary is not a set of simple loops: {len(bad)} boundary "
                         f"vertices have other than 2 boundary edges ({_list(bad)}); these are "
                         f"non-manifold pinch points: split or delete the faces around them")
    return loops


def connected_components(F, n_vertices):
    """Edge-connected components of a triangle mesh.

    Parameters
    ----------
    F : (m, 3) int
        Triangles, indices in ``[0, n_vertices)``.
    n_vertices : int
        Number of vertices.

    Returns
    -------
    n_components : int
        Number of components made of faces; vertices used by no face are not counted.
    labels : (n_vertices,) int64
        Component of each vertex, ``0`` the largest (most faces), then by decreasing size;
        ``-1`` for vertices used by no face (report those separately).
    """
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    n = int(n_vertices)
    labels = np.full(n, -1, np.int64)
    if len(F) == 0 or n == 0:
        return 0, labels
    rows = F.reshape(-1)
    cols = np.roll(F, -1, axis=1).reshape(-1)
    g = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    _, lab = _cc(g, directed=False)
    used = np.zeros(n, bool)
    used[rows] = True
    face_lab = lab[F[:, 0]]
    uniq, inv, sizes = np.unique(face_lab, return_inverse=True, return_counts=True)
    rank = np.empty(len(uniq), np.int64)
    rank[np.lexsort((uniq, -sizes))] = np.arange(len(uniq))
    remap = np.full(lab.max() + 1, -1, np.int64)
    remap[uniq] = rank
    labels[used] = remap[lab[used]]
    return len(uniq), labels


# ------------------------------------------------------------------------------------------
# report
# ------------------------------------------------------------------------------------------
@dataclass
class Problem:
    """One kind of problem found in a mesh.

    Attributes
    ----------
    code : str
        Stable identifier, e.g. ``"duplicate_faces"``.
    message : str
        What is wrong and how to fix it, for a user.
    indices : ndarray of int64
        The offending elements (select them in Blender to show the user); edges as (k, 2).
    element : {'vertex', 'face', 'edge'}
        What ``indices`` index.
    """

    code: str
    message: str
    indices: np.ndarray
    element: str
    fix: str = ""
    """The public function of ``core`` that repairs it (``repair_surface``, ``prepare_surface``,
    ``cut_by_plane``...), or ``""``."""

    @property
    def level(self):
        """``"info"`` for several openings (``build_frame`` takes them, one as the base), else
        ``"warning"``."""
        return "info" if self.code == "boundary_loops" else "warning"

    def note(self):
        """This problem as a :class:`core.Note`."""
        return Note(self.message, self.level, self.fix)


def _i(shape=(0,)):
    return field(default_factory=lambda: np.zeros(shape, np.int64))


@dataclass
class SurfaceReport:
    """Everything :func:`validate_surface` found in a mesh (all index arrays int64).

    Face indices refer to the caller's ``F``, vertex indices to its ``V``.
    """

    n_vertices: int = 0
    n_faces: int = 0
    n_components: int = 0
    boundary_loops: list = field(default_factory=list)
    nonmanifold_edges: np.ndarray = _i((0, 2))
    nonmanifold_vertices: np.ndarray = _i()
    duplicate_vertices: np.ndarray = _i((0, 2))
    duplicate_faces: np.ndarray = _i()
    zero_area_faces: np.ndarray = _i()
    degenerate_faces: np.ndarray = _i()
    inconsistent_winding_edges: np.ndarray = _i((0, 2))
    miswound_faces: np.ndarray = _i()
    """Faces wound against their neighbours: the smaller side of each mis-wound region (the
    faces :func:`core.mesh.repair.make_winding_consistent` flips); empty where that cannot be told
    (non-manifold or non-orientable meshes: see ``inconsistent_winding_edges``)."""
    nonfinite_vertices: np.ndarray = _i()
    out_of_range_faces: np.ndarray = _i()
    unreferenced_vertices: np.ndarray = _i()
    component_sizes: np.ndarray = _i()
    """Faces per component, largest first."""
    component_labels: np.ndarray = _i()
    """Component of each vertex (0: largest, -1: in no face)."""

    @property
    def problems(self):
        """list of :class:`Problem`: why this mesh is not a valid bounding surface S."""
        return _problems(self)

    @property
    def is_valid_bounding_surface(self):
        """bool: one component, one boundary loop, manifold, clean, consistently wound, finite."""
        return len(self.problems) == 0

    @property
    def notes(self):
        """Every problem as a :class:`core.Note` (level ``"warning"``; several openings: ``"info"``)."""
        return [p.note() for p in self.problems]

    @property
    def is_valid_with_openings(self):
        """bool: valid but for several openings, which ``build_frame`` takes (one is the base)."""
        return all(p.code == "boundary_loops" for p in self.problems)

    def summary(self):
        """Human-readable multi-line text: counts, loops, and each problem with its fix."""
        loops = ", ".join(str(len(lp)) for lp in self.boundary_loops) or "none"
        lines = [f"{self.n_vertices} vertices, {self.n_faces} faces, "
                 f"{self.n_components} component(s), {len(self.boundary_loops)} boundary "
                 f"loop(s) (sizes: {loops})"]
        probs = self.problems
        if not probs:
            lines.append("valid bounding surface")
        lines += [f"- {p.message}" + (f" (fix: {p.fix})" if p.fix else "") for p in probs]
        return "\n".join(lines)




def _problems(r):
    P = []

    def add(code, idx, element, msg, fix="repair_surface"):
        idx = np.asarray(idx)
        if len(idx):
            P.append(Problem(code, msg, idx, element, fix))

    if r.n_faces == 0:
        P.append(Problem("empty", f"S has no faces ({r.n_vertices} vertices): give a triangle "
                         f"mesh of the ventricle's bounding surface", np.zeros(0, np.int64),
                         "face"))
        return P
    add("out_of_range_faces", r.out_of_range_faces, "face",
        f"{len(r.out_of_range_faces)} faces use vertex indices outside [0, {r.n_vertices}) "
        f"(faces {_list(r.out_of_range_faces)}): the face array does not belong to these "
        f"vertices; re-export the mesh", fix="")
    add("nonfinite_vertices", r.nonfinite_vertices, "vertex",
        f"{len(r.nonfinite_vertices)} vertices have NaN/inf coordinates (vertices "
        f"{_list(r.nonfinite_vertices)}): fix or delete them before building a frame",
        fix="prepare_surface")
    add("degenerate_faces", r.degenerate_faces, "face",
        f"{len(r.degenerate_faces)} faces repeat a vertex index (faces "
        f"{_list(r.degenerate_faces)}): remove them")
    add("zero_area_faces", r.zero_area_faces, "face",
        f"{len(r.zero_area_faces)} faces have zero area (faces {_list(r.zero_area_faces)}): "
        f"remove them")
    add("duplicate_faces", r.duplicate_faces, "face",
        f"{len(r.duplicate_faces)} faces duplicate an earlier face (faces "
        f"{_list(r.duplicate_faces)}): remove them")
    add("duplicate_vertices", r.duplicate_vertices, "vertex",
        f"{len(r.duplicate_vertices)} vertices sit at the same position as an earlier one "
        f"(pairs {_list(r.duplicate_vertices)}): merge them")
    add("unreferenced_vertices", r.unreferenced_vertices, "vertex",
        f"{len(r.unreferenced_vertices)} vertices belong to no face (vertices "
        f"{_list(r.unreferenced_vertices)}): remove them")
    add("nonmanifold_edges", r.nonmanifold_edges, "edge",
        f"{len(r.nonmanifold_edges)} edges are shared by more than two faces (edges "
        f"{_list(r.nonmanifold_edges)}): S must be a manifold surface; remove the "
        f"faces there (repair_surface does not)", fix="prepare_surface")
    add("nonmanifold_vertices", r.nonmanifold_vertices, "vertex",
        f"{len(r.nonmanifold_vertices)} vertices join separate fans of faces, e.g. a bowtie "
        f"(vertices {_list(r.nonmanifold_vertices)}): S must be a manifold surface; "
        f"remove the faces there (repair_surface does not)", fix="prepare_surface")
    if len(r.miswound_faces):
        add("inconsistent_winding", r.miswound_faces, "face",
            f"{len(r.miswound_faces)} faces wound against their neighbours (faces "
            f"{_list(r.miswound_faces)}): rewind them")
    else:
        add("inconsistent_winding", r.inconsistent_winding_edges, "edge",
            f"{len(r.inconsistent_winding_edges)} edges are used twice in the same direction "
            f"(edges {_list(r.inconsistent_winding_edges)}): the winding flips there; rewind them")
    seam = (" (merge the duplicate vertices first: they may be a seam that joins them)"
            if len(r.duplicate_vertices) else "")
    if r.n_components > 1:
        sizes = ", ".join(str(s) for s in r.component_sizes[:MAX_LISTED].tolist())
        P.append(Problem("components",
                         f"S has {r.n_components} separate components (faces per component: "
                         f"{sizes}); keep the largest"
                         + seam, np.flatnonzero(r.component_labels > 0), "vertex", "repair_surface"))
    nl = len(r.boundary_loops)
    if nl == 0 and not len(r.nonmanifold_vertices) and not len(r.nonmanifold_edges):
        P.append(Problem("closed", "S is closed (no boundary loop); cut it at the base",
                         np.zeros(0, np.int64), "vertex", "cut_by_plane"))
    elif nl > 1:
        sizes = ", ".join(str(len(lp)) for lp in r.boundary_loops[:MAX_LISTED])
        P.append(Problem("boundary_loops",
                         f"S has {nl} openings (boundary loops of {sizes} vertices): a frame "
                         f"takes the one holding both septal landmarks as the base and keeps the "
                         f"others as holes; for one opening, cut below the valve rings" + seam,
                         np.concatenate(r.boundary_loops[1:]), "vertex", "cut_by_plane"))
    return P


def validate_surface(V, F):
    """Report what stops a mesh from being a valid bounding surface S.

    Never raises for bad geometry (NaN, out-of-range indices, non-manifold parts, empty
    meshes are all reported); only for arrays of the wrong shape or dtype.

    Parameters
    ----------
    V : (n, 3) float, mm
        Vertex positions.
    F : (m, 3) int
        Triangles.

    Returns
    -------
    SurfaceReport
        ``report.is_valid_bounding_surface``, ``report.problems``, ``report.summary()``.

    Raises
    ------
    InputError
        ``V`` or ``F`` of the wrong shape or dtype.

    Notes
    -----
    Faces with out-of-range indices are left out of every other check.  Degenerate
    (repeated-index) and duplicate faces are left out of the manifold, winding and boundary
    checks so that each problem is reported once.  A face has zero area when its area is at
    most ``ZERO_AREA_REL * (mean edge length)^2``.
    """
    V, F = check_arrays(V, F)
    n, m = len(V), len(F)
    r = SurfaceReport(n_vertices=n, n_faces=m)
    finite = np.isfinite(V).all(axis=1)
    r.nonfinite_vertices = np.flatnonzero(~finite)
    unused = np.ones(n, bool)
    in_range = ((F >= 0) & (F < n)).all(axis=1)
    r.out_of_range_faces = np.flatnonzero(~in_range)
    fid = np.flatnonzero(in_range)
    Fi = F[fid]
    unused[Fi.reshape(-1)] = False
    r.unreferenced_vertices = np.flatnonzero(unused)
    # duplicate vertices (exact positions, finite only)
    fin_idx = np.flatnonzero(finite)
    if len(fin_idx) > 1:
        inv, first = _group_rows(V[fin_idx])
        rep = fin_idx[first[inv]]
        dup = rep != fin_idx
        r.duplicate_vertices = np.stack([rep[dup], fin_idx[dup]], axis=1)
    if len(Fi) == 0:
        return r
    # degenerate / duplicate / zero-area faces
    degen, zero = degenerate_and_zero_area(V, Fi)
    r.degenerate_faces = fid[degen]
    r.zero_area_faces = fid[zero]
    group, first = _group_rows(np.sort(Fi, axis=1))
    dupf = first[group] != np.arange(len(Fi))
    r.duplicate_faces = fid[dupf]
    # components (all in-range faces)
    r.n_components, labels = connected_components(Fi, n)
    r.component_labels = labels
    r.component_sizes = np.bincount(labels[Fi[:, 0]], minlength=r.n_components)
    # manifold / winding / boundary on the clean faces
    clean = ~degen & ~dupf
    (r.nonmanifold_edges, r.nonmanifold_vertices, r.inconsistent_winding_edges,
     r.boundary_loops) = _manifold_checks(Fi[clean], n)
    if len(r.inconsistent_winding_edges) and not (len(r.nonmanifold_edges) or len(r.nonmanifold_vertices)):
        try:
            r.miswound_faces = fid[np.flatnonzero(clean)[_orientation_flips(V, Fi[clean])]]
        except InputError:                    # not orientable: the edges say where
            pass
    return r


def _manifold_checks(F, n):
    """Non-manifold edges and vertices, inconsistently wound edges and boundary loops of
    faces without repeated indices or duplicates."""
    empty = np.zeros((0, 2), np.int64)
    if len(F) == 0:
        return empty, np.zeros(0, np.int64), empty, []
    topo = edge_topology(F)
    edges, count, fe = topo
    he = _half_edges(F)
    fe = fe.reshape(-1)
    forward = (he[:, 0] < he[:, 1]).astype(np.int64)
    nfwd = np.bincount(fe, weights=forward, minlength=len(edges))
    loops, bad = _walk_boundary(F, n, topo)
    nm_vertices = np.union1d(_fan_nonmanifold_vertices(F, he, fe, count), bad)
    return edges[count > 2], nm_vertices, edges[(count == 2) & (nfwd != 1)], loops


def nonmanifold_elements(V, F):
    """Non-manifold edges and vertices of a mesh (repeated-index and duplicate faces ignored).

    A cheaper part of :func:`validate_surface` for callers that only need this.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int, indices in range

    Returns
    -------
    edges : (k, 2) int64
        Edges shared by more than two faces.
    vertices : (j,) int64
        Vertices joining separate fans of faces (or with other than 2 boundary edges).
    """
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    degen = _repeated_index(F)
    group, first = _group_rows(np.sort(F, axis=1))
    clean = ~degen & (first[group] == np.arange(len(F)))
    nm_e, nm_v, _, _ = _manifold_checks(F[clean], len(V))
    return nm_e, nm_v


def _fan_nonmanifold_vertices(F, he, fe, count):
    """Vertices whose incident face corners form more than one fan (wedge).

    Corner ``3 f + k`` (vertex ``F[f, k]``) is joined to the corner of the same vertex in the
    other face across each manifold edge; a manifold vertex has all its corners in one group.
    """
    m = len(F)
    interior = np.flatnonzero(count[fe] == 2)          # half-edges on 2-face edges
    order = np.argsort(fe[interior], kind="stable")
    h = interior[order].reshape(-1, 2)                 # pairs of half-edges per edge
    h1, h2 = h[:, 0], h[:, 1]
    f1, k1 = h1 // 3, h1 % 3
    f2, k2 = h2 // 3, h2 % 3
    s1, e1 = 3 * f1 + k1, 3 * f1 + (k1 + 1) % 3       # corners at start / end of h1
    s2, e2 = 3 * f2 + k2, 3 * f2 + (k2 + 1) % 3
    same = he[h1, 0] == he[h2, 0]                      # same direction (inconsistent winding)
    a = np.concatenate([s1, e1])
    b = np.concatenate([np.where(same, s2, e2), np.where(same, e2, s2)])
    g = sp.coo_matrix((np.ones(len(a)), (a, b)), shape=(3 * m, 3 * m))
    _, lab = _cc(g, directed=False)
    vert = F.reshape(-1)
    keys = np.unique(vert * (int(lab.max()) + 1) + lab)
    nfans = np.bincount(keys // (int(lab.max()) + 1))
    return np.flatnonzero(nfans > 1)


def _orientation_flips(V, F):
    """Bool mask of faces to flip; faces with a repeated index are never flipped."""
    degen = degenerate_and_zero_area(V, F)[0]
    fid = np.flatnonzero(~degen)
    flip = np.zeros(len(F), bool)
    if len(fid):
        flip[fid] = _orient_clean(V, F[fid], fid)
    return flip


def _orient_clean(V, F, fid):
    m = len(F)
    he = _half_edges(F)
    _, count, fe = edge_topology(F)
    fe = fe.reshape(-1)
    h = np.flatnonzero(count[fe] == 2)
    h = h[np.argsort(fe[h], kind="stable")].reshape(-1, 2)
    f1, f2 = h[:, 0] // 3, h[:, 1] // 3
    same = (he[h[:, 0], 0] == he[h[:, 1], 0]).astype(np.int8)   # 1: relative flip needed
    # one BFS from a virtual root (node m) joined to one face of every component
    ncomp, lab = _cc(sp.coo_matrix((np.ones(len(h)), (f1, f2)), shape=(m, m)), directed=False)
    roots = np.full(ncomp, m, np.int64)
    np.minimum.at(roots, lab, np.arange(m))
    rows = np.concatenate([f1, f2, np.full(ncomp, m)])
    cols = np.concatenate([f2, f1, roots])
    data = np.concatenate([same, same, np.zeros(ncomp, np.int8)]).astype(np.int64) + 1
    G = sp.csr_matrix((data, (rows, cols)), shape=(m + 1, m + 1))
    _, pred = breadth_first_order(G, m, directed=True, return_predecessors=True)
    P = pred[:m].astype(np.int64)
    isroot = P == m
    P[isroot] = np.flatnonzero(isroot)          # component roots point at themselves
    par = np.zeros(m, np.int64)
    nr = np.flatnonzero(~isroot)
    keys = np.concatenate([f1 * (m + 1) + f2, f2 * (m + 1) + f1])
    order = np.argsort(keys)
    pos = order[np.searchsorted(keys[order], nr * (m + 1) + P[nr])]
    par[nr] = np.concatenate([same, same])[pos]
    while np.any(P != P[P]):                    # pointer jumping: parity up to the root
        par = par ^ par[P]
        P = P[P]
    bad = (par[f1] ^ par[f2]) != same           # an adjacency the tree could not satisfy
    if bad.any():
        faces = fid[np.unique(np.concatenate([f1[bad], f2[bad]]))]
        err = InputError(f"make_winding_consistent refused: the surface is not orientable "
                         f"(a Moebius-like strip) near faces {_list(faces)}; cut it there")
        err.indices, err.element = faces, "face"
        raise err
    flip = par.astype(bool)
    # overall orientation of each component: outward if closed, else the majority's
    open_face = (count[fe] == 1).reshape(-1, 3).any(axis=1)
    closed = np.ones(ncomp, bool)
    closed[lab[open_face]] = False
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    with np.errstate(invalid="ignore", over="ignore"):
        vol = np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0
    vol = np.where(np.isfinite(vol), vol, 0.0) * np.where(flip, -1.0, 1.0)
    comp_vol = np.bincount(lab, weights=vol, minlength=ncomp)
    nflip = np.bincount(lab, weights=flip, minlength=ncomp)
    size = np.bincount(lab, minlength=ncomp)
    invert = np.where(closed, comp_vol < 0, nflip > size - nflip)
    return flip ^ invert[lab]


def require_bounding_surface(V, F, openings=False):
    """Check that ``(V, F)`` is a valid bounding surface S and return it, or raise.

    Parameters
    ----------
    V : (n, 3) float, mm
    F : (m, 3) int
    openings : bool
        Accept several boundary loops (the openings of an uncut ventricle) and return them all.

    Returns
    -------
    V : (n, 3) float64, C-contiguous
        A copy of the vertices.
    F : (m, 3) int64, C-contiguous
        A copy of the faces.
    loop : (b,) int64
        The boundary loop, oriented along the face winding (with ``openings``: the list of all
        boundary loops, longest first).

    Raises
    ------
    InputError
        One error naming every problem found and its fix; ``err.report`` is the
        :class:`SurfaceReport`.
    """
    V, F = check_arrays(V, F)
    report = validate_surface(V, F)
    probs = [p for p in report.problems if not (openings and p.code == "boundary_loops")]
    if probs:
        head = ("the mesh is not a valid bounding surface S" if len(probs) > 1 else
                "the mesh is not a valid bounding surface S:")
        body = "\n".join(f"- {p.message}" + (f" (fix: {p.fix})" if p.fix else "") for p in probs)
        if len(probs) == 1:
            msg = f"{head} {probs[0].message}"
        else:
            msg = f"{head} ({len(probs)} problems):\n{body}"
        fixes = {p.fix for p in probs}
        err = InputError(msg, fix=probs[0].fix if len(probs) == 1 else
                         (fixes.pop() if len(fixes) == 1 else "prepare_surface"))
        err.report = report
        raise err
    return V, F, (report.boundary_loops if openings else report.boundary_loops[0])




def surface_loop(V, F, name="S"):
    """:func:`as_mesh` of a surface with exactly one boundary loop -> (V, F, loop); else InputError."""
    V, F = as_mesh(V, F, name)
    loops = boundary_loops(F)
    if len(loops) != 1:
        raise InputError(f"{name} must have exactly one boundary loop (the base), it has {len(loops)}; "
                         f"cut it at the base first", fix="cut_by_plane")
    return V, F, loops[0]
