"""Fold-free warps of the planar domain that put landmark points exactly onto their counterparts.

A :class:`FlatWarp` is a piecewise-linear homeomorphism of the disk (LV) or half disk (RV) onto
itself.  It is built on a triangulation whose vertices are the landmark points, the apex (held
fixed) and samples of the domain's edge; each landmark vertex is moved exactly onto its
counterpart, the edge samples slide along the edge (held fixed, or moved piecewise linearly in
arc position between landmark pairs that lie on the edge), and every triangle keeps its
orientation, which is checked: a piecewise-linear map whose triangles all keep their orientation
is one-to-one and fold-free.  The thin curved slivers between the edge polygon and the circle
are mapped ray by ray from the domain centre, so the edge of the domain maps onto itself.

If moving the landmarks in one step would fold a triangle, the warp is a composition of several
smaller steps along the straight paths from each landmark to its counterpart (each step
re-triangulated, each checked), still exactly invertible.  Pairs that are arranged in mirror
image on the two sides (three neighbouring landmarks clockwise on one side and anticlockwise on
the other), edge pairs out of order along the edge, or paths that cannot be followed without a
fold are refused with an :class:`InputError` naming the pairs.  Interior landmarks within
``WARP_RIM_FOLLOW`` of the edge drag it along with them, so that the thin strip between such a
landmark and the rim is not sheared.

Given a flat mesh (a frame's flat map, ``mesh=``), the warp is then re-expressed on that mesh
(:func:`mesh_warp`): piecewise linear on its own triangles, so that none of them folds either.
Triangles the coarse warp would fold (it bends inside them) are repaired by moving their free
vertices into their kernels, else by a local mean-value harmonic re-placement, else by moving
the landmarks in small steps; the landmarks and the rim stay exactly where they go.

>>> import numpy as np
>>> src_xy = np.array([[0.3, 0.2], [-0.2, -0.4]])       # (k, 2) flat positions in the LV disk
>>> tgt_xy = np.array([[0.35, 0.1], [-0.25, -0.35]])    # where they go, same order
>>> w = landmark_warp("LV", src_xy, tgt_xy)
>>> np.allclose(w(src_xy), tgt_xy)
True
>>> q = np.array([[0.1, 0.0], [0.0, 0.5]])
>>> np.allclose(w.inverse(w(q)), q)
True
"""

from .flatwarp_coarse import FlatWarp, coarse_warp, on_rim, rim_parameter, rim_point
from .flatwarp_mesh import mesh_warp

__all__ = ["FlatWarp", "landmark_warp", "mesh_warp", "rim_parameter", "rim_point", "on_rim"]


def landmark_warp(ventricle, sources, targets, names=None, mesh=None):
    """Fold-free warp of the planar domain moving each source point exactly onto its target.

    Parameters
    ----------
    ventricle : "LV" (unit disk) or "RV" (half disk)
    sources, targets : (k, 2) float -- flat positions (after the radial warp, as returned by
        :meth:`core.Frame.forward`); a point on the domain's edge must go to a point on the
        edge (it slides along it), an interior point to an interior point.  The domain centre
        (the apex) is held fixed; so are the RV corners P_L, P_R.
    names : k labels used in messages (default "0", "1", ...).
    mesh : (xy (n, 2), F (m, 3)) or None -- a flat mesh covering the domain (a frame's flat map)
        whose vertices include the sources: the warp is then piecewise linear on that mesh, so
        none of its triangles folds (checked; triangles a coarser warp would fold are relaxed
        locally with the landmarks and the rim held), see :func:`mesh_warp`.

    Returns
    -------
    FlatWarp

    Raises
    ------
    InputError
        Bad arrays, points outside the domain, an edge point paired with an interior one, two
        pairs sharing a point, edge pairs out of order along the edge, pairs arranged in mirror
        image (crossing), or a correspondence that cannot be followed without a fold.
    """
    warp = coarse_warp(ventricle, sources, targets, names)
    return warp if mesh is None else mesh_warp(warp, *mesh)

