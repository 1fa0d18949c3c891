"""Analysis in the reference frame (paper §5.5.4): regions, layers, measures, pictures.

- :mod:`.segments`  AHA 17 segments and RV regions on the planar domain, user partitions (rings x
  sectors, polygons), transmural layers
- :mod:`.sampling`  area-weighted samples of S with flat positions, area shares of regions
- :mod:`.planes`    Cerqueira's plane-based partitions on the 3-D surface, agreement with the disk
- :mod:`.measures`  per-segment and per-layer measures of a detailed mesh M (CSV table)
"""

from .segments import (AHA_NAMES, RV_NAMES, Partition, PolarPartition, PolygonPartition, RVPartition,
                       aha_partition, ring_sector_partition, polygon_partition, rv_partition,
                       septal_half_angle, label_points, aha_segments, rv_segments, surface_labels,
                       to_bullseye, layers, layers_mm)
from .sampling import SurfaceSamples, surface_samples, area_shares
from .planes import long_axis, cerqueira_segments, agreement, disk_vs_planes
from .measures import RegionTable, segment_measures, box_counting_dimension, is_closed_mesh

__all__ = ["AHA_NAMES", "RV_NAMES", "Partition", "PolarPartition", "PolygonPartition", "RVPartition",
           "aha_partition", "ring_sector_partition", "polygon_partition", "rv_partition",
           "septal_half_angle", "label_points", "aha_segments", "rv_segments", "surface_labels",
           "to_bullseye", "layers", "layers_mm", "SurfaceSamples", "surface_samples", "area_shares",
           "long_axis", "cerqueira_segments", "agreement", "disk_vs_planes",
           "RegionTable", "segment_measures", "box_counting_dimension", "is_closed_mesh"]
