"""Mesh preparation: from a mesh as it comes to a valid bounding surface S.

- :mod:`.surface`   array checks, topology (edges, boundary loops, components), validation
- :mod:`.repair`    explicit, logged repairs (duplicates, degenerate faces, winding, components)
- :mod:`.holes`     fair filling of small holes (Liepa: minimum-weight triangulation, refine, fair)
- :mod:`.prepare`   one step from a raw exported mesh to a valid S (openings kept, report)
- :mod:`.cut`       exact plane cuts and the proposed base plane below the valves
- :mod:`.cut_landmarks` where the landmarks of the uncut surface go on the cut one
- :mod:`.annuli`    one cutting plane per valve annulus (paper Fig. 20), each cut reported
- :mod:`.remesh`    Taubin smoothing and near-uniform remeshing
- :mod:`.extract`   S from a detailed mesh M (paper §4.2.3: voxelize, dilate, marching cubes)
- :mod:`.slicing`   plane sections of a mesh as ordered polylines
"""

from .annuli import cut_openings, propose_annulus_planes
from .cut import CutInfo, cut_by_plane, propose_base_plane
from .cut_landmarks import landmarks_after_cut
from .extract import ExtractReport, bounding_surface, long_axis
from .holes import fill_hole, loop_perimeter
from .prepare import Opening, PrepareReport, check_heart_size, prepare_surface
from .repair import RepairLog, repair_surface
from .slicing import is_closed, slice_mesh
from .surface import (
                      Problem,
                      SurfaceReport,
                      boundary_loops,
                      check_arrays,
                      connected_components,
                      edge_topology,
                      face_areas,
                      face_normals,
                      nonmanifold_elements,
                      require_bounding_surface,
                      validate_surface,
)

__all__ = ["check_arrays", "edge_topology", "boundary_loops", "connected_components", "face_areas",
           "face_normals", "Problem", "SurfaceReport", "validate_surface", "require_bounding_surface",
           "nonmanifold_elements", "RepairLog", "repair_surface", "CutInfo", "cut_by_plane",
           "propose_base_plane", "fill_hole", "loop_perimeter", "Opening", "PrepareReport",
           "check_heart_size", "prepare_surface", "propose_annulus_planes", "cut_openings",
           "landmarks_after_cut",
           "ExtractReport", "bounding_surface", "long_axis", "slice_mesh", "is_closed"]
