"""Kernels and plumbing every room uses: geometry on triangle meshes, progress/cancel, processes.

- :mod:`.geometry`  signed areas, barycentrics, point location in the flat map, segment-triangle
  intersections, closest points on triangles, inside/outside of a closed surface
- :mod:`.nearest`   nearest point of a triangle surface
- :mod:`.progress`  the one progress/cancel wrapper (:func:`reporter`)
- :mod:`.parallel`  fork-based process parallelism for large point sets
"""

from .geometry import (signed_areas_2d, barycentric_2d, TriangleLocator2D, TriangleIndex3D,
                       segment_triangle_intersections, closest_points_on_triangles,
                       points_inside_closed)
from .nearest import nearest_on_surface
from .progress import reporter
from .parallel import can_fork, map_in_processes

__all__ = ["signed_areas_2d", "barycentric_2d", "TriangleLocator2D", "TriangleIndex3D",
           "segment_triangle_intersections", "closest_points_on_triangles", "points_inside_closed",
           "nearest_on_surface", "reporter", "can_fork", "map_in_processes"]
