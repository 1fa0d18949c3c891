"""Area-weighted samples of S with their flat positions, and region shares of S's area."""

from dataclasses import dataclass

import numpy as np

from .. import constants as C
from ..errors import InputError

__all__ = ["SurfaceSamples", "area_shares", "surface_samples", "triangle_areas", "warp"]


@dataclass
class SurfaceSamples:
    """Centroids of the sub-triangles of S: ``points`` (k, 3) mm, ``xy`` (k, 2) flat position
    (radial warp included), ``area`` (k,) mm^2, ``triangle`` (k,) index into the flat faces."""
    points: np.ndarray
    xy: np.ndarray
    area: np.ndarray
    triangle: np.ndarray


def triangle_areas(V, F):
    """(m,) area of each triangle, in V's units squared."""
    V, F = np.asarray(V, float), np.asarray(F, np.int64)
    return 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)


def _sub_barycentrics(level):
    """Centroid barycentrics of the level^2 congruent sub-triangles of a triangle -> (level^2, 3)."""
    out = []
    for i in range(level):
        for j in range(level - i):
            out.append(((i + 1 / 3), (j + 1 / 3)))            # upright
            if i + j < level - 1:
                out.append(((i + 2 / 3), (j + 2 / 3)))        # inverted
    ab = np.array(out) / level
    return np.column_stack([1 - ab.sum(axis=1), ab])


def warp(frame, uv):
    """Aligned flat positions (k, 2) -> final flat positions, through the frame's radial warp."""
    c = np.asarray(frame.centre, float)
    n = float(frame.radial_exponent)
    d = np.asarray(uv, float) - c
    if n == 1.0:
        return c + d
    r = np.linalg.norm(d, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(r > 0, r ** (n - 1.0), 0.0)
    return c + d * s[:, None]


def surface_samples(frame, level=C.SURFACE_SAMPLE_LEVEL):
    """Split every triangle of S into ``level``^2 parts -> :class:`SurfaceSamples`.

    The flat position interpolates the aligned map before the radial warp and warps after, so
    samples near the apex are placed as exactly as the vertices.
    """
    if int(level) < 1:
        raise InputError(f"level must be a positive integer, got {level!r}")
    B = _sub_barycentrics(int(level))
    V, F, uv = frame.flat_vertices, frame.flat_faces, frame.flat_uv
    P = np.einsum("sk,mkd->msd", B, V[F]).reshape(-1, 3)
    xy = warp(frame, np.einsum("sk,mkd->msd", B, uv[F]).reshape(-1, 2))
    area = np.repeat(triangle_areas(V, F) / len(B), len(B))
    return SurfaceSamples(P, xy, area, np.repeat(np.arange(len(F)), len(B)))


def area_shares(frame, partition, level=C.SURFACE_SAMPLE_LEVEL):
    """Share of S's area in each region of a partition -> {label: fraction}."""
    s = surface_samples(frame, level)
    lab = partition.labels(s.xy)
    tot = s.area.sum()
    return {int(k): float(s.area[lab == k].sum() / tot) for k in sorted(partition.names)}
