"""Defaults and tolerances of the engine, in one place.

Lengths are in millimetres; flat (disk) coordinates are dimensionless.
"""

import numpy as np

# --- frame settings -----------------------------------------------------------------------
DEFAULT_VOXEL_SIZE = 0.5          # mm, Laplace grid spacing
DEFAULT_HEMISPHERE_RADIUS = 5.0   # mm, radius of the inner hemisphere H
DEFAULT_RADIAL_EXPONENT = {"LV": 1.0 / 3.0, "RV": 1.0}   # paper eq. (11)
VENTRICLES = ("LV", "RV")

# --- planar domains (paper §3.2) ----------------------------------------------------------
LV_APEX_UV = np.array([0.0, 0.0])
RV_CENTER_UV = np.array([1.25, 0.0])
RV_APEX_UV = np.array([1.75, 0.0])
RV_LEFT_UV = np.array([1.25, -1.0])    # P_L, lower corner of the half disk
RV_RIGHT_UV = np.array([1.25, 1.0])    # P_R, upper corner of the half disk

# --- tolerances ---------------------------------------------------------------------------
LANDMARK_TOL = 1e-9               # landmarks / boundary placed this exactly in the flat map
SOLVER_RTOL = 1e-10               # relative residual of the Laplace solve
ZERO_AREA_REL = 1e-12             # triangle area below this * (mean edge length)^2 is zero
CUT_SNAP_REL = 0.2                # cut_by_plane: snap vertices this close to the plane onto it
                                  # (x mean edge length)
MIN_FLAT_AREA_REL = 1e-14         # flat triangle of smaller signed area (rel. to domain) counts as failed
RIM_DEVIATION_WARN_REL = 0.15     # a basal rim off its plane by this x the apex depth is worth a warning
                                  # (real rims span several mm and are handled: Cobiveco LV 5.2 mm)
MAX_GRID_BYTES_FRACTION = 0.6     # a grid may use at most this fraction of available memory
BYTES_PER_GRID_NODE = 160         # estimated bytes per voxel node, all arrays of a build

# --- tracing ------------------------------------------------------------------------------
TRACE_RTOL = 1e-6                 # local error per step, relative to the voxel size
TRACE_MAX_STEP = 8.0              # voxels
TRACE_MIN_STEP = 1e-4             # voxels; smaller means the streamline stalls
TRACE_MAX_STEPS = 5000

# --- progress of the point maps (forward / inverse / transfer with a progress callback) --------
MAP_CHUNK_POINTS = 1024           # points in the first chunk; later chunks are sized by their time
MAP_CHUNK_SECONDS = 0.2           # aim of each chunk's duration (progress and cancel latency)
MAP_CHUNK_MAX_POINTS = 32768      # no chunk is larger (memory of one trace batch)
MAP_CHUNK_MIN_POINTS = 256        # nor smaller (each trace call has a fixed cost per step)
MAP_CHUNK_ALIGN = 64              # chunk sizes are multiples of this (same BLAS row blocking: bit-identical)

# --- flags of mapped points (bit field, 0 = mapped cleanly) -------------------------------
FLAG_OK = 0
FLAG_OUTSIDE_S = 1        # point lies outside S: clamped to d = 0 at the nearest point of S
FLAG_INSIDE_H = 2         # point lies inside H: clamped to d = 1
FLAG_ABOVE_BASE = 4       # point lies beyond the base plane: projected onto it first
FLAG_STALLED = 8          # streamline stalled (vanishing gradient / step limit)
FLAG_OUTSIDE_DISK = 16    # inverse: (x, y) outside the planar domain, moved onto its edge
FLAG_DEPTH_CLAMPED = 32   # inverse: d outside [0, 1], clamped
FLAG_NONFINITE = 64       # NaN/inf input: output is NaN
FLAG_NAMES = {
    FLAG_OUTSIDE_S: "outside S",
    FLAG_INSIDE_H: "inside H",
    FLAG_ABOVE_BASE: "beyond the base plane",
    FLAG_STALLED: "streamline stalled",
    FLAG_OUTSIDE_DISK: "outside the planar domain",
    FLAG_DEPTH_CLAMPED: "depth outside [0, 1]",
    FLAG_NONFINITE: "not finite",
}

FRAME_FORMAT_VERSION = 3       # 2: quadratic gradient interpolant (results differ from 1); 3: settings saved
                               # as FrameSettings
FRAME_FORMATS_READ = (2, 3)    # versions load_frame reads (2 and 3 give identical frames)

# --- preparing and checking a surface ------------------------------------------------------
BASE_PLANE_MARGIN = 2.0           # mm: propose_base_plane puts the base this far below the valve rings
REPAIR_MERGE_TOLERANCE = 0.0      # mm: repair_surface merges vertices closer than this (0: coincident only)
SENSITIVITY_TOL = 0.01            # largest acceptable change of the flat map (unit-disk units)

# --- bounding surface extraction (core.mesh.extract, paper §4.2.3) -----------------------------
EXTRACT_DILATION = 1.0            # mm between M and the extracted S (paper: 1.0 mm)
EXTRACT_SMOOTH_ITERATIONS = 10    # Taubin lambda|mu pairs on the marching-cubes surface
EXTRACT_EDGE_FACTOR = 2.0         # default target edge length of S, in voxel sizes (flattening cost
                                  # grows with S)
EXTRACT_REMESH_ITERATIONS = 3     # collapse / flip / relax rounds
REMESH_FLIP_MAX_DIHEDRAL_COS = 0.9   # remeshing flips an edge only between nearly coplanar triangles
EXTRACT_MAX_GRID_NODES = 150_000_000   # about 3 GB of working arrays
EXTRACT_RIM_FLATNESS = 0.03        # M's boundary is a flat base rim if its RMS off-plane < this x M's extent


def describe_flags(flags):
    """Summarise a flag array, e.g. ``"3 outside S, 1 inside H"`` ('' if all clean)."""
    flags = np.asarray(flags)
    parts = [f"{int(np.count_nonzero(flags & bit))} {name}"
             for bit, name in FLAG_NAMES.items() if np.any(flags & bit)]
    return ", ".join(parts)
