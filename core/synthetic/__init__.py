"""Synthetic data generators (paper §4.1): bounding surfaces S and detailed meshes M.

All return ``(V, F)``: ``V`` (n, 3) float64 in mm, ``F`` (m, 3) int64.

Bounding surfaces (open, one boundary loop exactly in the base plane z = 0, cavity and apex
at z < 0, apex = vertex 0, normals out of the cavity, near-equilateral triangles):

- :func:`hemisphere` (exact, for the analytic frame test), :func:`lv_ellipsoid` (LV-like
  truncated spheroid), :func:`rv_crescent` (RV-like crescent), each with a ``*_landmarks``
  helper giving ``(i_left, i_right, apex)``; :func:`bumpy` deforms any S into "another heart"
  with the same connectivity; :func:`hemisphere_exact_coords` is the exact frame of the
  concentric-hemispheres case (the analytic reference); :func:`gibou_system` is the voxel Laplace
  system between ellipsoids (the solver's test and benchmark problem).

Detailed meshes M (work on any S, including real ones whose base plane is not z = 0):

- :func:`slice_mesh` (plane sections as ordered polylines) and :func:`tube_mesh`
  (watertight tube around a centreline);
- :func:`circumferential_tubes`, :func:`longitudinal_tubes` (the paper's §4.1 patterns),
  :func:`trabecular_network` (trabeculae, papillary muscles, false tendons) and
  :func:`trabeculated_ventricle` (all of them merged into M).  Every vertex they produce lies
  inside S, below the base plane and outside the hemisphere H.

Cohorts: :func:`synthetic_cohort` / :func:`synthetic_heart` (varying LV/RV shapes and networks,
with a denser apical network planted in the ``"dense"`` group) and
:func:`write_synthetic_cohort` (meshes + manifest for ``python -m core.cohort run``).
"""

from ..mesh.slicing import is_closed, slice_mesh
from .cohort import CohortHeart, synthetic_cohort, synthetic_heart, write_synthetic_cohort
from .laplace import gibou_system
from .network import PART_LABELS, Strand, trabecular_network, trabeculated_ventricle
from .reference import hemisphere_exact_coords
from .shapes import (
                     bumpy,
                     bumpy_limit,
                     hemisphere,
                     hemisphere_landmarks,
                     lv_ellipsoid,
                     lv_ellipsoid_landmarks,
                     rv_crescent,
                     rv_crescent_landmarks,
)
from .tubes import circumferential_tubes, longitudinal_tubes, tube_mesh

__all__ = ["hemisphere", "hemisphere_landmarks", "lv_ellipsoid", "lv_ellipsoid_landmarks",
           "rv_crescent", "rv_crescent_landmarks", "bumpy", "bumpy_limit", "slice_mesh", "is_closed",
           "tube_mesh", "circumferential_tubes", "longitudinal_tubes", "Strand",
           "trabecular_network", "trabeculated_ventricle", "PART_LABELS", "hemisphere_exact_coords",
           "gibou_system", "CohortHeart", "synthetic_cohort", "synthetic_heart", "write_synthetic_cohort"]
