"""The biv-me endocardia, cut at the proposed base plane, carry a frame (build_frame).

Septal landmarks: the biv-me RV template is two sheets (free wall and septum) joined at a
seam; after the cut, the two boundary vertices of S_RV where the sheets meet are the RV
insertion points, in the convention's order (Left inferior: the later one along the loop,
which runs counter-clockwise about the RV's long axis).  The LV ones are the boundary vertices
of S_LV closest to them (same patient, same frame, same coordinates).
"""

import os

import numpy as np
import pytest

from core import build_frame
from core.constants import RV_CENTER_UV, RV_LEFT_UV, RV_RIGHT_UV
from core.io.meshio import read_mesh
from core.mesh.cut import cut_by_plane, propose_base_plane
from core.mesh.repair import repair_surface
from core.mesh.surface import connected_components

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "..", "data", "bivme_patient1")


def _read(ventricle, frame):
    return read_mesh(os.path.join(DATA, f"patient1_{ventricle}_ENDOCARDIAL_{frame}.obj"))


def cut_rv_with_insertions(frame):
    """Cut S_RV and the two boundary vertices where the septal and free-wall sheets meet."""
    V, F = _read("RV", frame)
    _, labels = connected_components(F, len(V))
    sheet = labels[F[:, 0]]                             # 0: free wall, 1: septum
    Vr, Fr, log = repair_surface(V, F, steps=("merge_duplicate_vertices",
                                              "make_winding_consistent"))
    assert np.array_equal(log.face_map, np.arange(len(F)))      # faces kept in order
    V2, F2, info = cut_by_plane(Vr, Fr, *propose_base_plane(Vr, Fr))
    loop = info.boundary_loop
    touches = np.zeros((2, len(V2)), bool)
    for s in (0, 1):
        touches[s, F2[sheet[info.face_origin] == s].reshape(-1)] = True
    insertions = loop[touches[0, loop] & touches[1, loop]]
    assert len(insertions) == 2
    return V2, F2, insertions[::-1]


def cut_lv_with_septal(frame, rv_points):
    V, F = _read("LV", frame)
    V2, F2, info = cut_by_plane(V, F, *propose_base_plane(V, F))
    loop = info.boundary_loop
    septal = [int(loop[np.argmin(np.linalg.norm(V2[loop] - p, axis=1))]) for p in rv_points]
    return V2, F2, loop, septal


FRAMES = ("000", "005", "010")


@pytest.mark.parametrize("frame_id", FRAMES)
def test_bivme_lv_frame(frame_id):
    Vrv, _, ins = cut_rv_with_insertions(frame_id)
    V, F, loop, septal = cut_lv_with_septal(frame_id, Vrv[ins])
    frame = build_frame(V, F, ventricle="LV", septal=tuple(septal), voxel_size=1.0)
    uv = frame.surface_uv
    assert uv.shape == (len(V), 2) and np.all(np.isfinite(uv))
    np.testing.assert_allclose(np.linalg.norm(uv[loop], axis=1), 1.0, atol=1e-6)
    assert np.all(np.linalg.norm(uv, axis=1) <= 1.0 + 1e-6)


@pytest.mark.parametrize("frame_id", FRAMES)
def test_bivme_rv_frame(frame_id):
    V, F, ins = cut_rv_with_insertions(frame_id)
    frame = build_frame(V, F, ventricle="RV", septal=(int(ins[0]), int(ins[1])),
                        voxel_size=1.0)
    uv = frame.surface_uv
    assert uv.shape == (len(V), 2) and np.all(np.isfinite(uv))
    np.testing.assert_allclose(uv[ins], [RV_LEFT_UV, RV_RIGHT_UV], atol=1e-6)
    # the boundary lies on the half disk's edge: its arc or its diameter
    from core.mesh.surface import boundary_loops
    loop = boundary_loops(F)[0]
    on_arc = np.abs(np.linalg.norm(uv[loop] - RV_CENTER_UV, axis=1) - 1.0) < 1e-6
    on_diameter = np.abs(uv[loop, 0] - RV_CENTER_UV[0]) < 1e-6
    assert np.all(on_arc | on_diameter)
