"""The reference frame of one ventricle, stage by stage as in the paper (Paun et al. 2017 §3).

- :mod:`.flatten`     harmonic map of S onto the unit disk (LV) / half disk (RV)
- :mod:`.align`       landmarks: rotation/reflection and thin-plate warp fixing P_L, P_R, apex
- :mod:`.tps`         thin plate splines in the plane
- :mod:`.base`        the base plane and the exactly invertible rim warp of a non-planar rim
- :mod:`.field`       Laplace's equation between S and the hemisphere H on a voxel grid
- :mod:`.solver`      PCG with an aggregation-multigrid preconditioner
- :mod:`.streamlines` gradient streamlines to S and H (Dormand-Prince 5(4))
- :mod:`.depth`       arc length to H, the normalized depth d
- :mod:`.settings`    :class:`FrameSettings`: validated, immutable, defaults from constants, cache key
- :mod:`.inputs`      :func:`check_frame_inputs`: what build_frame checks first, for every caller
- :mod:`.orientation` which septal landmark is which (the handedness convention) and its check
- :mod:`.openings`    several openings of S: base loop, temporary closing, holes in the disk, flags
- :mod:`.build`       :func:`build_frame`, :class:`Frame` (forward / inverse), save / :func:`load_frame`
- :mod:`.transfer`    points of one heart into another heart's frame (optionally landmark-steered)
- :mod:`.refine`      automatic correspondence refinement: the flat-domain warp fitting two hearts
- :mod:`.warp`        fold-free warps of the flat domain honouring landmark pairs exactly
- :mod:`.warp_coarse` that warp on a triangulation of the landmarks, the apex and rim samples
- :mod:`.warp_mesh`   such a warp re-expressed on a frame's flat mesh (none of its triangles folds)
- :mod:`.sequence`    one mesh onto every frame of a sequence (following a shared template)
- :mod:`.autolandmarks` apex, LV septal landmarks from the RV, RV insertions, sensitivity
"""

from .align import septal_snap_tolerance
from .autolandmarks import (
                       LandmarkInfo,
                       Sensitivity,
                       apex_auto,
                       landmark_sensitivity,
                       lv_septal_from_rv,
                       propose_rv_insertions,
)
from .build import Frame, FrameReport, SolvedField, build_frame, load_frame
from .inputs import FrameInputs, check_frame_inputs
from .refine import RefineReport
from .sequence import SequenceTransfer, shared_template, transfer_sequence
from .settings import FrameSettings
from .solver import LaplaceSolver, MultigridOptions, conjugate_gradient
from .transfer import (
                       correspondence_warp,
                       landmark_pairs,
                       landmark_reference,
                       reference_warp,
                       refine_warp,
                       transfer,
)
from .warp import FlatWarp, landmark_warp

__all__ = ["FrameSettings", "Frame", "FrameReport", "SolvedField", "build_frame", "load_frame", "transfer",
           "LandmarkInfo", "Sensitivity", "apex_auto", "lv_septal_from_rv", "propose_rv_insertions",
           "landmark_sensitivity", "FlatWarp", "landmark_warp", "correspondence_warp", "landmark_pairs",
           "landmark_reference", "reference_warp", "refine_warp", "RefineReport", "septal_snap_tolerance",
           "FrameInputs", "check_frame_inputs", "LaplaceSolver", "MultigridOptions", "conjugate_gradient",
           "transfer_sequence", "SequenceTransfer", "shared_template"]
