"""The exact test case of the frame (docs: numerics notes): S = hemisphere of radius 30 mm, H of 5 mm.

Between the two, f = -1.4 + 12 / r solves Laplace's equation with f = -1 on S and +1 on H and
zero flux through the base plane z = 0; its streamlines are radial, so the arc length to H is
r - 5 and the normalized depth is d = (30 - r) / 25.
"""

import numpy as np

R_S, R_H = 30.0, 5.0


def exact_f(r):
    return -1.4 + 12.0 / r


def exact_grad(X):
    """grad f at points X (k, 3) mm (the centre of the hemisphere at the origin)."""
    r = np.linalg.norm(X, axis=1)
    return -12.0 * X / r[:, None] ** 3


def cavity_points(n, r_min=8.0, r_max=26.0, seed=0):
    """n points of the cavity (z < 0) between radii r_min and r_max -> (points, radii, unit dirs)."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d[:, 2] = -np.abs(d[:, 2]) - 0.3
    d /= np.linalg.norm(d, axis=1)[:, None]
    r = rng.uniform(r_min, r_max, n)
    return d * r[:, None], r, d


def grid(h, half):
    """Nodes of a cubic grid of spacing h over [-half, half]^3 -> (X (nx, ny, nz, 3), lo (3,))."""
    n = int(round(2 * half / h)) + 1
    lo = np.full(3, -float(half))
    ax = lo[0] + h * np.arange(n)
    return np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), axis=-1), lo
