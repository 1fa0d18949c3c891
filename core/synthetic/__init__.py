"""Synthetic data generators (paper §4.1): bounding surfaces S and detailed meshes M.

All return ``(V, F)``: ``V`` (n, 3) float64 in mm, ``F`` (m, 3) int64.
"""

from .shapes import (hemisphere, hemisphere_landmarks, lv_ellipsoid, lv_ellipsoid_landmarks,
                     rv_crescent, rv_crescent_landmarks, bumpy)
from .slicing import slice_mesh, is_closed
from .tubes import tube_mesh, circumferential_tubes, longitudinal_tubes
from .network import Strand, trabecular_network, trabeculated_ventricle, PART_LABELS

__all__ = ["hemisphere", "hemisphere_landmarks", "lv_ellipsoid", "lv_ellipsoid_landmarks",
           "rv_crescent", "rv_crescent_landmarks", "bumpy", "slice_mesh", "is_closed",
           "tube_mesh", "circumferential_tubes", "longitudinal_tubes", "Strand",
           "trabecular_network", "trabeculated_ventricle", "PART_LABELS"]
