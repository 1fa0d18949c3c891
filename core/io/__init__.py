"""Mesh files: PLY, OBJ, STL (:mod:`.meshio`) and legacy VTK / VTK XML PolyData (:mod:`.vtk`).

``read_mesh`` / ``write_mesh`` choose the format from the file extension; the readers share
their checks and error messages (:mod:`._common`). Point-data arrays travel both ways.
"""

from .meshio import MESH_EXTENSIONS, check_mesh_file, read_mesh, write_mesh
from .vtk import VtkMesh, read_vtk, write_vtk, write_vtp

__all__ = ["read_mesh", "write_mesh", "check_mesh_file", "MESH_EXTENSIONS", "VtkMesh", "read_vtk",
           "write_vtk", "write_vtp"]
