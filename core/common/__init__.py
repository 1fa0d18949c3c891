"""Kernels and plumbing every room uses: geometry on triangle meshes, progress/cancel, processes.

- :mod:`.checks`    the one validator: mesh arrays, indices, finite vertices, 3-vectors, lengths in mm
- :mod:`.geometry`  face normals and areas, vertex normals, triangle angles, signed areas,
  barycentrics, point location in the flat map, segment-triangle intersections, closest points
  on triangles, inside/outside of a closed surface
- :mod:`.nearest`   nearest point of a triangle surface
- :mod:`.progress`  the one progress/cancel wrapper (:func:`reporter`)
- :mod:`.parallel`  fork-based process parallelism for large point sets
"""

from .geometry import (
                       TriangleIndex3D,
                       TriangleLocator2D,
                       barycentric_2d,
                       closest_points_on_triangles,
                       corner_angles,
                       cross_rows,
                       face_areas,
                       face_normals,
                       points_inside_closed,
                       segment_triangle_intersections,
                       signed_areas_2d,
                       triangle_angles,
                       triangle_min_angles,
                       vertex_normals,
)
from .nearest import nearest_on_surface
from .parallel import can_fork, map_in_processes
from .progress import reporter

__all__ = ["cross_rows", "face_normals", "face_areas", "vertex_normals", "corner_angles",
           "triangle_angles", "triangle_min_angles", "signed_areas_2d", "barycentric_2d",
           "TriangleLocator2D", "TriangleIndex3D", "segment_triangle_intersections",
           "closest_points_on_triangles", "points_inside_closed", "nearest_on_surface", "reporter",
           "can_fork", "map_in_processes"]
