"""Synthetic data generators (paper §4.1): bounding surfaces S and detailed meshes M.

All return ``(V, F)``: ``V`` (n, 3) float64 in mm, ``F`` (m, 3) int64.
"""

from .shapes import (hemisphere, hemisphere_landmarks, lv_ellipsoid, lv_ellipsoid_landmarks,
                     rv_crescent, rv_crescent_landmarks, bumpy)

__all__ = ["hemisphere", "hemisphere_landmarks", "lv_ellipsoid", "lv_ellipsoid_landmarks",
           "rv_crescent", "rv_crescent_landmarks", "bumpy"]
