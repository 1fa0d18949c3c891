"""Correspondence between hearts: points of one heart's frame carried into another's.

Above :mod:`core.frame` (it uses frames, a frame never uses it).  One name per kind of warp: a
*flat warp* (:class:`FlatWarp`) moves the flat domain (disk / half disk) between two hearts' maps
so that corresponding points meet, either landmark pairs exactly (:func:`landmark_warp`,
:func:`correspondence_warp`) or the whole surfaces (:func:`refine_warp`); the *rim warp*
(:mod:`core.frame.base`, the space near a non-planar rim bent along z) and the *radial warp*
(:mod:`core.frame.align`, the disk's radius) are stages of one heart's frame and live there.

- :mod:`.transfer`        points of one heart into another heart's frame (optionally landmark-steered,
                          optionally refined), landmark pairs and reference landmarks
- :mod:`.flatwarp`        fold-free warps of the flat domain honouring landmark pairs exactly
- :mod:`.flatwarp_coarse` that warp on a triangulation of the landmarks, the apex and rim samples
- :mod:`.flatwarp_mesh`   such a warp re-expressed on a frame's flat mesh (none of its triangles folds)
- :mod:`.refine`          automatic correspondence refinement: the flat warp fitting two hearts
- :mod:`.sequence`        one mesh onto every frame of a sequence (following a shared template)
"""

from .flatwarp import FlatWarp, landmark_warp
from .refine import RefineReport
from .sequence import SequenceTransfer, shared_template, transfer_sequence
from .transfer import (
                       correspondence_warp,
                       landmark_pairs,
                       landmark_reference,
                       reference_warp,
                       refine_warp,
                       transfer,
)

__all__ = ["transfer", "FlatWarp", "landmark_warp", "correspondence_warp", "landmark_pairs",
           "landmark_reference", "reference_warp", "refine_warp", "RefineReport",
           "transfer_sequence", "SequenceTransfer", "shared_template"]
