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

# --- analysis in the reference frame (core.analysis) -----------------------------------
# AHA 17 segments on the LV disk (Cerqueira et al. 2002): radii (in disk units, after the radial
# warp) of the apex cap, of the apical/mid and of the mid/basal ring boundaries.  The standard
# bull's-eye proportions: a cap of 0.2 and three rings of equal width.
AHA_RING_RADII = (0.2, 0.2 + 0.8 / 3, 0.2 + 1.6 / 3)
# Plane-based Cerqueira partition on S: the apex cap is the part of S within this fraction of
# the long axis (apex -> centre of the base) from the apex; the rings split the rest in thirds.
CERQUEIRA_CAP_FRACTION = 0.05
# RV half disk: apical region = within this radius of the apex (1.75, 0); septal vs free wall at
# this fraction of the way from the septal edge x = 1.25 to the arc.
RV_APICAL_RADIUS = 0.4
RV_SEPTAL_FRACTION = 0.5
# transmural layers: number of equal bands of depth d
LAYER_BANDS = 3
# fractal dimension by 3-D box counting of M's surface: box edge lengths, mm
BOX_SIZES_MM = (0.5, 1.0, 2.0, 4.0, 8.0)
BOX_SAMPLES_PER_BOX = 4.0         # surface samples per smallest box edge (density of the sampling)
VOLUME_VOXEL_MM = 0.5             # voxel edge for per-segment volumes of a closed M
SURFACE_SAMPLE_LEVEL = 4          # triangles of S split into LEVEL^2 parts for area shares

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
# peak memory of a build (the memory guard's estimate, core.frame.field.estimate_build_bytes):
# max(2 x grid nodes + BYTES_PER_UNKNOWN x unknowns, BYTES_PER_GRID_NODE x grid nodes) + fixed;
# measured on the real LV at 1.0 / 0.8 / 0.6 / 0.3 mm: 244 / 230-243 / 248-287 / 261 B per unknown (peak RSS)
BYTES_PER_UNKNOWN = 255           # assembly + multigrid setup, per unknown
BYTES_PER_GRID_NODE = 48          # gradient interpolant, per grid node
BUILD_FIXED_BYTES = 2 * 2**20     # independent of the grid: surface, flat map, small temporaries

# --- tracing ------------------------------------------------------------------------------
TRACE_RTOL = 7e-7                 # local error per step, relative to the voxel size (with the
                                  # approximating splines every round-trip figure is below what 1e-6 gave
                                  # with interpolating ones, for 14 % fewer evaluations)
TRACE_MAX_STEP = 8.0              # voxels
TRACE_FIRST_STEP = 4.0            # voxels, first step of a trace towards S (2: 4 % more evaluations)
TRACE_MIN_STEP = 1e-4             # voxels; smaller means the streamline stalls
TRACE_MAX_STEPS = 5000
TRACE_MIN_POINTS_PER_THREAD = 8192   # streamlines.trace: a piece traced whole in one thread, at least
TRACE_RESORT_EVERY = 3            # steps between re-sorts of the live streamlines by cell (cache locality)
TRACE_PREFETCH_AHEAD = 4          # fused numba step: prefetch the nodes of the streamline this many ahead
DEPTH_STOP_GTOL = 1e-12           # mm: the inverse's depth stop is final once |(1-d) s - d L1| is below

# --- progress of the point maps (forward / inverse / transfer with a progress callback) --------
MAP_CHUNK_POINTS = 1024           # points in the first chunk; later chunks are sized by their time
MAP_CHUNK_SECONDS = 0.2           # aim of each chunk's duration (progress and cancel latency)
MAP_CHUNK_MAX_POINTS = 32768      # no chunk is larger (memory of one trace batch)
MAP_CHUNK_MIN_POINTS = 256        # nor smaller (each trace call has a fixed cost per step)

# --- flags of mapped points (bit field, 0 = mapped cleanly) -------------------------------
FLAG_OK = 0
FLAG_OUTSIDE_S = 1        # point lies outside S: clamped to d = 0 at the nearest point of S
FLAG_INSIDE_H = 2         # point lies inside H: clamped to d = 1
FLAG_ABOVE_BASE = 4       # beyond the base (above the rim's surface of closure): projected onto it first
FLAG_STALLED = 8          # streamline stalled (vanishing gradient / step limit)
FLAG_OUTSIDE_DISK = 16    # inverse: (x, y) outside the planar domain, moved onto its edge
FLAG_DEPTH_CLAMPED = 32   # inverse: d outside [0, 1], clamped
FLAG_NONFINITE = 64       # NaN/inf input (or beyond MAX_COORDINATE): output is NaN
FLAG_BEYOND_OPENING = 128  # point lies beyond an inner opening of S (or its streamline left S past the
                           # opening's edge): mapped to the nearest point of S
FLAG_IN_OPENING = 256     # inverse: (x, y) inside a hole of the flat disk (an opening), moved to its edge
MAX_COORDINATE = 1e12    # mm (and flat units): a larger input coordinate of a point map counts as not finite
                          # (distances to it would overflow; nothing real is that far)
FLAG_NAMES = {
    FLAG_OUTSIDE_S: "outside S",
    FLAG_INSIDE_H: "inside H",
    FLAG_ABOVE_BASE: "beyond the base plane",
    FLAG_STALLED: "streamline stalled",
    FLAG_OUTSIDE_DISK: "outside the planar domain",
    FLAG_DEPTH_CLAMPED: "depth outside [0, 1]",
    FLAG_NONFINITE: "not finite",
    FLAG_BEYOND_OPENING: "beyond an inner opening",
    FLAG_IN_OPENING: "inside an opening of the flat disk",
}

FRAME_FORMAT_VERSION = 4       # 2: quadratic gradient interpolant (results differ from 1); 3: settings saved
                               # as FrameSettings; 4: a rim warp that cannot overshoot (warped 2-3 refused)
FRAME_FORMATS_READ = (2, 3, 4)  # versions load_frame reads (2-4 alike for a planar rim; warped 2-3 refused)

# --- preparing and checking a surface ------------------------------------------------------
BASE_PLANE_MARGIN = 2.0           # mm: propose_base_plane puts the base this far below the valve rings
REPAIR_MERGE_TOLERANCE = 0.0      # mm: repair_surface merges vertices closer than this (0: coincident only)
SENSITIVITY_TOL = 0.01            # largest acceptable change of the flat map (unit-disk units)
SENSITIVITY_WARN_GAIN = 3.0       # a landmark whose one-step move changes the flat map this many times
                                  # as much as the landmark itself moves is worth a warning (the
                                  # embedded and shared hearts: at most 1.7)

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

# --- landmark warps of the flat domain (core.correspond.flatwarp, issue 13) ---------------------------
WARP_RIM_TOL = 1e-9               # a flat point this close to the domain's edge lies on it
WARP_RIM_SAMPLES = 128            # samples of the edge in the warp's triangulation (LV; RV: half)
WARP_MIN_SEPARATION = 1e-6        # two landmark points closer than this (flat units) coincide
WARP_MIN_AREA_REL = 1e-9          # a warped triangle keeping less of its area than this is folded
WARP_MIRROR_REL = 0.05            # three landmarks mirrored beyond this (area / edge^2) cross
WARP_STEP_COUNTS = (2, 4, 8, 16, 32, 64)   # steps tried when one piecewise-linear step would fold
WARP_MESH_SNAP = 1e-8             # a landmark this close (flat units) to a flat-mesh vertex is that vertex
WARP_RIM_FOLLOW = 0.2             # landmarks this close to the rim (flat units) make it slide with them
WARP_UNTANGLE_ROUNDS = 8          # rounds of moving vertices of folded flat triangles into their kernels
WARP_RELAX_RINGS = 12             # rings of vertices re-placed around folded flat triangles, at most

# --- consistent base cuts (core.propose_base_plane rule="fraction" / "annulus", issue 13) -----
BASE_CUT_FRACTION = 0.7           # of the apex-to-annulus distance
BASE_CUT_DEPTH = 20.0             # mm below the annulus
# --- preparing raw meshes (core.prepare_surface) ------------------------------------------
HEART_SIZE_MM = (20.0, 300.0)     # plausible extent (largest bounding-box side) of a ventricle, mm
# holes vs openings (core.mesh.holes.classify_loops; prepare_surface fills holes, build_frame refuses them):
# a boundary loop is a HOLE when any of these holds, else an OPENING (a valve annulus, an outflow tract).
# Real openings (data/ after prepare_surface: biv-me LV mitral + aortic, RV tricuspid + pulmonary,
# Cobiveco bases) have >= 24 vertices, >= 0.47 x sqrt(area), >= 0.43 x the longest loop and widths
# >= 3.3 of their own mean edges; a missing triangle has 3 vertices, ~0.1 x sqrt(area), a width of ~0.3
# edges, a slit one triangle wide a width of ~0.9 edges.
HOLE_MAX_PERIMETER_REL = 0.3      # perimeter < this x sqrt(area of S)
HOLE_MAX_PERIMETER_LOOP_REL = 0.1  # (not the longest loop) perimeter < this x the longest loop's perimeter
OPENING_MIN_VERTICES = 8          # fewer vertices: a few missing triangles (one: 3, a vertex's fan: ~6)
OPENING_MIN_WIDTH_EDGES = 1.2     # mean width (2 x area / perimeter of the loop in its best-fit plane) below
                                  # this x the loop's own mean edge length: a slit or crack, not an opening
PREPARE_MERGE_TOL_REL = 1e-6      # vertices closer than this x the bounding-box diagonal are one (seams)
PREPARE_MAX_AREA_REMOVED = 0.05   # prepare_surface refuses to remove more than this fraction of the area
PREPARE_MAX_NONMANIFOLD_ROUNDS = 6   # rounds of removing the faces at non-manifold elements
AREA_CHANGE_NOTICE = 0.01         # a change of more than this fraction of the area is said first
SEPTAL_ORDER_AMBIGUOUS_DEG = 15.0  # septal pair within this of opposite on the flat boundary: order untold
OUTFLOW_SIDE_MIN_REL = 0.1         # an outflow opening this x the base radius off the septal line tells
                                   # the handedness (biv-me: aortic 1.7, pulmonary 2.5)
SEPTAL_SNAP_MAX_EDGES = 3.0       # septal landmarks snap to the base loop from <= this x its edge length
ON_SURFACE_TOL_REL = 0.1          # forward: outside S by <= this x the voxel size is on S (d = 0, no flag)
ON_SURFACE_EXACT_REL = 1e-3       # forward: inside S within this x the voxel size of S: d = 0 exactly
CUT_REMOVED_WARN = 0.60            # a cut removing more than this share of the area is a warning (the
                                   # shared hearts' cuts below the valve rings remove 13-48 %)

# --- internal numerics of the stages --------------------------------------------------------
FIELD_PAD = 4                     # frame.field: grid layers beyond S (extension + spline support)
FIELD_MIRROR = 12                 # frame.field: layers mirrored above the base (spline edges decay 0.27^k)
FIELD_EXTEND = 4                  # frame.field: layers of extrapolation beyond the domain
RIM_PLANAR_TOL = 1e-9             # frame.base: mm, a rim flatter than this needs no warp
L1_COARSE_SPACING = 2.5           # frame.depth: mm, target spacing of the L1 grid
L1_TOL = 1e-8                     # frame.depth: mm, convergence of the fixed-point iteration
MULTIGRID_MAX_LEVELS = 12         # frame.solver: levels of the aggregation hierarchy, at most
HOLE_REFINE_ROUNDS = 12           # mesh.holes: refinement rounds of a filled hole, at most
HOLE_MAX_VERTICES = 400           # mesh.holes: the triangulation is O(k^3) in time, O(k^2) in memory
EXTRACT_EDT_FRACTION = 0.25       # mesh.extract: band share of the grid above which one full EDT is cheaper
MIN_POINTS_PER_WORKER = 5000      # common.parallel: forked workers only pay off above this
PROGRESS_PIECES_PER_WORKER = 16   # common.parallel: pieces per worker with a progress callback
MIN_ITEMS_PER_THREAD = 2048       # common.parallel: points per interpolation thread, at least

# --- automatic correspondence refinement (core.refine_warp, issue 20) ------------------------
REFINE_STIFFNESS = (3000.0, 1000.0, 300.0, 300.0, 300.0)   # bending weight per round, x data scale
REFINE_POSE_REFIT = (3,)          # re-fit the common (affine) pose before these rounds
REFINE_POSE_LANDMARK_WEIGHT = 0.25   # weight of each landmark pair in the pose fit, x the surface's
REFINE_MIN_AREA_REL = 0.05        # a flat triangle must keep this share of its area (fold margin)
REFINE_RTOL = 1e-10               # relative residual of each round's Jacobi-PCG solve
REFINE_MAXITER = 20000            # PCG iterations allowed per round
REFINE_BACKOFF = 12               # halvings of a folding step before the round is skipped
REFINE_HEIGHT_BINS = 16          # rings of the disk's radius in refine='heights' (height profile)
REFINE_HEIGHT_MIN_SLOPE = 0.1    # the height profile blended with the radius by this share (no flat part)
REFINE_HEIGHT_REVERT_RINGS = 50  # rings of vertices kept at the start where the height remap would fold
