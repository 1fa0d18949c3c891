"""Small broken and degenerate meshes for the fuzz suite (tests/core/test_fuzz.py).

``small_mesh(rng)`` gives a few-triangle open surface of heart size (a flat grid, a tube, a cup, a
coarse hemisphere or spheroid); ``degrade(V, F, what, rng)`` spoils it in one way (collinear or
coplanar vertices, duplicates, a crumple, NaN, tiny or huge scale, a spike, a fold...).  Everything
is drawn from the numpy generator passed in, so a seed reproduces a case.
"""

import numpy as np

from core import synthetic


def _grid(nx, ny, size):
    x, y = np.meshgrid(np.linspace(0, size, nx + 1), np.linspace(0, size, ny + 1), indexing="ij")
    V = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    idx = np.arange((nx + 1) * (ny + 1)).reshape(nx + 1, ny + 1)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[:-1, 1:].ravel(), idx[1:, 1:].ravel()
    return V, np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])


def _tube(k, h, radius, height, cup):
    t = np.linspace(0, 2 * np.pi, k, endpoint=False)
    V = np.concatenate([np.stack([radius * np.cos(t), radius * np.sin(t), np.full(k, -height * z / h)], 1)
                        for z in range(h + 1)])
    F = []
    for z in range(h):
        for i in range(k):
            a, b = z * k + i, z * k + (i + 1) % k
            F += [[a, b + k, b], [a, a + k, b + k]]
    if cup:
        V = np.concatenate([V, [[0.0, 0, -height * 1.3]]])
        F += [[h * k + i, len(V) - 1, h * k + (i + 1) % k] for i in range(k)]
    return V, np.array(F, np.int64)


def small_mesh(rng):
    """A small open triangle mesh of roughly heart size (mm)."""
    kind = int(rng.integers(6))
    size = float(rng.uniform(20.0, 80.0))
    if kind == 0:
        V, F = _grid(int(rng.integers(1, 6)), int(rng.integers(1, 6)), size)
        V[:, 2] = rng.normal(0, 0.05 * size, len(V))
    elif kind in (1, 2):
        V, F = _tube(int(rng.integers(3, 12)), int(rng.integers(1, 5)), size / 2, size, cup=kind == 2)
    elif kind == 3:
        V, F = synthetic.hemisphere(size / 2, float(rng.uniform(0.15, 0.5)) * size)
    elif kind == 4:
        V, F = synthetic.lv_ellipsoid(edge_length=float(rng.uniform(5.0, 11.0)))
    else:                                   # a single triangle or two
        V = rng.normal(0, size / 3, (4, 3))
        F = np.array([[0, 1, 2]] if rng.random() < 0.5 else [[0, 1, 2], [0, 2, 3]], np.int64)
    return np.asarray(V, float), np.asarray(F, np.int64)


DEGRADE = ["none", "collinear", "flat", "duplicate_vertices", "crumple", "nan", "inf", "tiny", "huge",
           "spike", "fold", "merge_two", "drop_faces", "collapse", "permute", "offset", "noise"]


def degrade(V, F, what, rng):
    """(V, F) spoiled in the way named ``what`` (one of DEGRADE); new arrays."""
    with np.errstate(all="ignore"):            # inf and huge coordinates overflow on purpose
        return _degrade(V.copy(), F.copy(), what, rng)


def _degrade(V, F, what, rng):
    n = len(V)
    if what == "collinear":                           # every vertex on one line
        d = rng.normal(size=3)
        V = np.outer(V @ d, d / np.linalg.norm(d))
    elif what == "flat":                              # every vertex in one plane
        nrm = rng.normal(size=3)
        nrm /= np.linalg.norm(nrm)
        V = V - np.outer(V @ nrm, nrm)
    elif what == "duplicate_vertices":                # some faces use a copy of a vertex
        k = int(rng.integers(1, max(2, n // 4 + 1)))
        pick = rng.choice(n, min(k, n), replace=False)
        V = np.concatenate([V, V[pick]])
        for j, v in enumerate(pick):
            rows = np.flatnonzero((F == v).any(axis=1))
            rows = rows[rng.random(len(rows)) < 0.5]
            F[rows] = np.where(F[rows] == v, n + j, F[rows])
    elif what == "crumple":                           # same topology, random positions
        V = V + rng.normal(0, float(np.ptp(V)) * rng.uniform(0.05, 0.5), V.shape)
    elif what in ("nan", "inf"):
        V[rng.integers(n), rng.integers(3)] = np.nan if what == "nan" else rng.choice([np.inf, -np.inf])
    elif what == "tiny":
        V = V * 10.0 ** -rng.uniform(3, 12)
    elif what == "huge":
        V = V * 10.0 ** rng.uniform(3, 12)
    elif what == "spike":                             # one vertex pulled far out
        V[rng.integers(n)] += rng.normal(size=3) * float(np.ptp(V)) * rng.uniform(2, 50)
    elif what == "fold":                              # mirror half the vertices through a plane
        nrm = rng.normal(size=3)
        nrm /= np.linalg.norm(nrm)
        s = (V - V.mean(axis=0)) @ nrm
        V[s > 0] -= 2 * np.outer(s[s > 0], nrm)
    elif what == "merge_two" and n > 1:               # two vertices at one position
        a, b = rng.choice(n, 2, replace=False)
        V[b] = V[a]
    elif what == "drop_faces" and len(F) > 1:
        F = np.delete(F, rng.choice(len(F), int(rng.integers(1, max(2, len(F) // 3))), replace=False), axis=0)
    elif what == "collapse" and len(F):               # a face squashed to a point
        V[F[rng.integers(len(F))]] = V[F[rng.integers(len(F))][0]]
    elif what == "permute":
        perm = rng.permutation(n)
        V, F = V[np.argsort(perm)], perm[F]
    elif what == "offset":                            # far from the origin
        V = V + rng.normal(size=3) * 10.0 ** rng.uniform(3, 9)
    elif what == "noise":
        V = V * (1 + rng.normal(0, 1e-9, V.shape))
    return V, F
