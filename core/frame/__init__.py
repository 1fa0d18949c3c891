"""The reference frame of one ventricle, stage by stage as in the paper (Paun et al. 2017 §3).

Mapping between two hearts' frames (transfer, landmark warps, refinement, sequences) is the room
above, :mod:`core.correspond`; nothing here imports it.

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
                      (cutting openings off by annulus planes is :mod:`core.mesh.annuli`)
- :mod:`.build`       :func:`build_frame`, :class:`Frame` (forward / inverse), save / :func:`load_frame`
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
from .settings import FrameSettings
from .solver import LaplaceSolver, MultigridOptions, conjugate_gradient

__all__ = ["FrameSettings", "Frame", "FrameReport", "SolvedField", "build_frame", "load_frame",
           "LandmarkInfo", "Sensitivity", "apex_auto", "lv_septal_from_rv", "propose_rv_insertions",
           "landmark_sensitivity", "septal_snap_tolerance", "FrameInputs", "check_frame_inputs",
           "LaplaceSolver", "MultigridOptions", "conjugate_gradient"]
