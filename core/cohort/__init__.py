"""Cohorts: batch mapping of many hearts (resumable, process pool or Dask) and trabeculation atlases.

- :mod:`.manifest`  the manifest CSV (one row per heart) -> :class:`HeartSpec`
- :mod:`.heart`     one heart: surface, landmarks, frame, forward map, outputs (:func:`map_heart`)
- :mod:`.runner`    the batch (:func:`run_cohort`): skip unchanged hearts, executors, progress
- :mod:`.atlas`     atlases across hearts (:func:`build_atlas`), Blender meshes of them
- :mod:`.picture`   the atlas as a PNG (matplotlib)

Command line: ``python -m core.cohort run|atlas ...`` (see :mod:`.__main__`).  Dask, tqdm and
matplotlib are optional dependencies of this room only, imported when used.
"""

from .manifest import HeartSpec, read_manifest, REQUIRED_COLUMNS
from .heart import map_heart, heart_key, estimate_bytes
from .runner import CohortRun, run_cohort
from .atlas import Atlas, build_atlas, load_atlas, group_ratio, write_blender_meshes, DEPTH_BANDS
from .picture import plot_atlas
from .cli import main

__all__ = ["HeartSpec", "read_manifest", "REQUIRED_COLUMNS", "map_heart", "heart_key",
           "estimate_bytes", "CohortRun", "run_cohort", "Atlas", "build_atlas", "load_atlas",
           "group_ratio", "write_blender_meshes", "DEPTH_BANDS", "plot_atlas", "main"]
