"""CardioMap engine: a patient-independent reference frame for cardiac ventricles.

numpy + scipy only (no Blender imports). Arrays in, arrays out; lengths in mm.
The pipeline, in the paper's words (Paun et al. 2017), one module a stage:

surface      -> validation of the bounding surface S, boundary loops, topology
flatten      -> harmonic map of S onto the unit disk (LV) / half disk (RV)
landmarks    -> rotation/reflection + thin plate splines fixing P_L, P_R, apex
field        -> Laplace's equation between S and the hemisphere H on a voxel grid
streamlines  -> gradient streamlines from a point to S and H
frame        -> build_frame / Frame.forward / Frame.inverse / save / load_frame
transfer     -> map points from one heart's frame into another's
synthetic    -> generators: hemisphere, LV/RV-like surfaces, tubes, trabecular networks
meshio/vtkio -> PLY, OBJ, STL, legacy VTK and VTP files (point data carried)
extract      -> bounding surface S from a detailed mesh M (voxelize, dilate, marching cubes, cut)
autolandmarks-> apex, LV septal landmarks from the RV ones, RV insertion proposal, sensitivity
"""

from .errors import CardioMapError, InputError, ComputationError, Cancelled, MappingWarning
from . import constants
from . import synthetic
from .meshio import read_mesh, write_mesh
from .vtkio import read_vtk, write_vtk, write_vtp, VtkMesh
from .extract import bounding_surface, ExtractReport
from .surface import validate_surface, require_bounding_surface, SurfaceReport
from .frame import Frame, FrameReport, build_frame, load_frame
from .transfer import transfer

__all__ = ["CardioMapError", "InputError", "ComputationError", "Cancelled", "MappingWarning",
           "constants", "synthetic", "read_mesh", "write_mesh", "read_vtk", "write_vtk", "write_vtp",
           "VtkMesh", "bounding_surface", "ExtractReport",
           "validate_surface", "require_bounding_surface", "SurfaceReport",
           "Frame", "FrameReport", "build_frame", "load_frame", "transfer"]
