"""CardioMap engine: a patient-independent reference frame for cardiac ventricles.

numpy + scipy only (no Blender imports). Arrays in, arrays out; lengths in mm. The rooms follow
the method (Paun et al. 2017); lower rooms never import from higher ones:

errors, constants -> what every room shares
common            -> geometry kernels, progress/cancel, process parallelism
io                -> PLY, OBJ, STL, legacy VTK and VTP files (point data carried)
mesh              -> preparation of S: validation, repair, base cut, remeshing, extraction from M
frame             -> one heart's frame: flatten, align, base, field, solver, streamlines, depth,
                     build, automatic landmarks
correspond        -> between hearts: transfer, the flat (landmark) warps, refinement, sequences
synthetic         -> generators: hemisphere, LV/RV-like surfaces, tubes, trabecular networks,
                     synthetic cohorts
analysis          -> AHA segments and other partitions of the disk, layers, per-segment measures,
                     bull's-eye and flat-map pictures
cohort            -> batch mapping of many hearts (python -m core.cohort) and atlases

The public API is ``__all__`` below (documented in docs/api.md); the add-on, the tools and the
benchmarks import only these names.
"""

from . import analysis, cohort, constants, synthetic
from .analysis import (
                 AHA_NAMES,
                 RV_NAMES,
                 aha_partition,
                 aha_segments,
                 area_shares,
                 bullseye,
                 cerqueira_segments,
                 cylinder_top,
                 disk_vs_planes,
                 flat_map,
                 frame_partition,
                 label_points,
                 layers,
                 layers_mm,
                 polygon_partition,
                 ring_sector_partition,
                 rv_partition,
                 rv_segments,
                 segment_measures,
                 surface_labels,
                 surface_view,
)
from .common import nearest_on_surface, points_inside_closed, triangle_min_angles
from .common.accel import set_cache_dir as set_accel_cache_dir
from .correspond import (
                 FlatWarp,
                 RefineReport,
                 SequenceTransfer,
                 correspondence_warp,
                 landmark_pairs,
                 landmark_reference,
                 landmark_warp,
                 reference_warp,
                 refine_warp,
                 shared_template,
                 transfer,
                 transfer_sequence,
)
from .errors import Cancelled, CardioMapError, ComputationError, InputError, MappingWarning, Note
from .frame import (
                 Frame,
                 FrameInputs,
                 FrameReport,
                 FrameSettings,
                 LandmarkInfo,
                 LaplaceSolver,
                 MultigridOptions,
                 Sensitivity,
                 apex_auto,
                 build_frame,
                 check_frame_inputs,
                 conjugate_gradient,
                 landmark_sensitivity,
                 load_frame,
                 lv_septal_from_rv,
                 propose_rv_insertions,
                 septal_snap_tolerance,
)
from .io import (
                 MESH_EXTENSIONS,
                 VtkMesh,
                 check_mesh_file,
                 read_mesh,
                 read_vtk,
                 write_mesh,
                 write_vtk,
                 write_vtp,
)
from .mesh import (
                 CutInfo,
                 ExtractReport,
                 PrepareReport,
                 RepairLog,
                 SurfaceReport,
                 boundary_loops,
                 bounding_surface,
                 check_heart_size,
                 cut_by_plane,
                 cut_openings,
                 landmarks_after_cut,
                 prepare_surface,
                 propose_annulus_planes,
                 propose_base_plane,
                 repair_surface,
                 require_bounding_surface,
                 validate_surface,
)

__all__ = ["CardioMapError", "InputError", "ComputationError", "Cancelled", "MappingWarning", "Note",
           "constants", "synthetic", "cohort",
           "read_mesh", "write_mesh", "check_mesh_file", "read_vtk", "write_vtk", "write_vtp", "VtkMesh",
           "MESH_EXTENSIONS",
           "validate_surface", "require_bounding_surface", "SurfaceReport", "boundary_loops",
           "repair_surface", "RepairLog", "cut_by_plane", "propose_base_plane", "CutInfo",
           "bounding_surface", "ExtractReport", "prepare_surface", "PrepareReport", "check_heart_size",
           "propose_annulus_planes", "cut_openings", "landmarks_after_cut",
           "septal_snap_tolerance", "check_frame_inputs", "FrameInputs", "FrameSettings", "Frame",
           "FrameReport", "build_frame", "load_frame",
           "transfer",
           "apex_auto", "lv_septal_from_rv", "propose_rv_insertions", "landmark_sensitivity",
           "LandmarkInfo", "Sensitivity", "points_inside_closed", "triangle_min_angles",
           "set_accel_cache_dir",
           "analysis", "AHA_NAMES", "RV_NAMES", "aha_segments", "rv_segments", "frame_partition",
           "aha_partition", "rv_partition", "ring_sector_partition", "polygon_partition",
           "label_points", "surface_labels", "layers", "layers_mm", "area_shares",
           "cerqueira_segments", "disk_vs_planes", "segment_measures", "bullseye", "flat_map",
           "cylinder_top", "surface_view",
           "FlatWarp", "landmark_warp", "correspondence_warp", "landmark_pairs", "landmark_reference",
           "reference_warp", "refine_warp", "RefineReport", "nearest_on_surface", "transfer_sequence",
           "SequenceTransfer", "shared_template",
           "LaplaceSolver", "MultigridOptions", "conjugate_gradient"]
