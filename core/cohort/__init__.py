"""Cohorts: batch mapping of many hearts (resumable, process pool or Dask) and trabeculation atlases.

- :mod:`.manifest`  the manifest CSV (one row per heart) -> :class:`HeartSpec`
- :mod:`.heart`     one heart: surface, landmarks, frame, forward map, outputs (:func:`map_heart`)
- :mod:`.runner`    the batch (:func:`run_cohort`): skip unchanged hearts, executors, progress
- :mod:`.atlas`     atlases across hearts (:func:`build_atlas`), Blender meshes of them
- :mod:`.picture`   the atlas as a PNG (matplotlib)

Command line: ``python -m core.cohort run|atlas ...`` (see :mod:`.__main__`).  Dask, tqdm and
matplotlib are optional dependencies of this room only, imported when used.
"""

from .atlas import (
    DEPTH_BANDS,
    Atlas,
    AtlasMesh,
    atlas_meshes,
    atlas_title,
    build_atlas,
    group_ratio,
    load_atlas,
    write_blender_meshes,
)
from .cli import main
from .heart import estimate_bytes, heart_key, map_heart
from .manifest import REQUIRED_COLUMNS, HeartSpec, read_manifest
from .picture import plot_atlas, write_bullseyes
from .runner import CohortRun, run_cohort

__all__ = ["HeartSpec", "read_manifest", "REQUIRED_COLUMNS", "map_heart", "heart_key",
           "estimate_bytes", "CohortRun", "run_cohort", "Atlas", "build_atlas", "load_atlas",
           "group_ratio", "write_blender_meshes", "atlas_meshes", "AtlasMesh", "atlas_title", "DEPTH_BANDS",
           "plot_atlas", "write_bullseyes", "main"]
