"""Analysis in the reference frame (paper §5.5.4): regions, layers, measures, pictures.

- :mod:`.segments`  AHA 17 segments and RV regions on the planar domain, user partitions (rings x
  sectors, polygons), transmural layers
- :mod:`.sampling`  area-weighted samples of S with flat positions, area shares of regions
- :mod:`.planes`    Cerqueira's plane-based partitions on the 3-D surface, agreement with the disk
- :mod:`.measures`  per-segment and per-layer measures of a detailed mesh M (CSV table)
- :mod:`.pictures`  bull's-eye plot, flat maps of S, M in the cylinder from above (PNG, numpy only,
  drawn by :mod:`.raster`)
"""

from .measures import (
    RegionTable,
    box_counting_dimension,
    is_closed_mesh,
    segment_measures,
)
from .pictures import Layout, bullseye, cylinder_top, flat_map, surface_view
from .planes import (
    agreement,
    cerqueira_segments,
    disk_vs_planes,
    long_axis,
    septal_directions,
)
from .raster import SEGMENT_COLOURS, colormap, read_png, write_png
from .sampling import SurfaceSamples, area_shares, surface_samples
from .segments import (
    AHA_NAMES,
    RV_NAMES,
    Partition,
    PolarPartition,
    PolygonPartition,
    RVPartition,
    aha_partition,
    aha_segments,
    frame_partition,
    label_points,
    layers,
    layers_mm,
    polygon_partition,
    ring_sector_partition,
    rv_partition,
    rv_segments,
    septal_half_angle,
    surface_labels,
    to_bullseye,
)

__all__ = ["AHA_NAMES", "RV_NAMES", "SEGMENT_COLOURS", "Layout", "Partition", "PolarPartition",
           "PolygonPartition", "RVPartition", "RegionTable", "SurfaceSamples", "agreement",
           "aha_partition", "aha_segments", "area_shares", "box_counting_dimension", "bullseye",
           "cerqueira_segments", "colormap", "cylinder_top", "disk_vs_planes", "flat_map",
           "frame_partition", "is_closed_mesh", "label_points", "layers", "layers_mm", "long_axis",
           "polygon_partition", "read_png", "ring_sector_partition", "rv_partition", "rv_segments",
           "segment_measures", "septal_directions", "septal_half_angle", "surface_labels",
           "surface_samples", "surface_view", "to_bullseye", "write_png"]
