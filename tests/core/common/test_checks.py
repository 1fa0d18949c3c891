"""The input validators of the engine: each refuses bad input with a message naming the fix.

core.common.checks (the one validator: check_arrays, require_indices_in_range,
require_finite_vertices, as_mesh, unit_vector, finite_point, positive_mm), and on top of it
degenerate_and_zero_area, nonmanifold_elements, surface_loop, require_bounding_surface, apex_auto
(FrameSettings: test_settings.py).
"""

import ast
from pathlib import Path

import numpy as np
import pytest

from core import InputError, apex_auto, require_bounding_surface, synthetic
from core.common.checks import (
    as_mesh,
    check_arrays,
    finite_point,
    positive_mm,
    require_finite_vertices,
    require_indices_in_range,
    unit_vector,
)
from core.mesh.surface import degenerate_and_zero_area, nonmanifold_elements, surface_loop

QUAD_V = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
QUAD_F = np.array([[0, 1, 2], [0, 2, 3]])


def test_check_arrays_converts_and_copies():
    V = QUAD_V.astype(np.float32)
    F = QUAD_F.astype(np.int32)
    V2, F2 = check_arrays(V, F)
    assert V2.dtype == np.float64 and F2.dtype == np.int64 and V2.flags.c_contiguous
    V2[0, 0] = 9.0
    assert V[0, 0] == 0.0                                            # the caller's array is kept
    Ve, Fe = check_arrays([], [])
    assert Ve.shape == (0, 3) and Fe.shape == (0, 3)


@pytest.mark.parametrize("V, F, match", [
    (np.zeros((4, 2)), QUAD_F, r"vertices must be an \(n, 3\) array.*got shape \(4, 2\)"),
    (QUAD_V, np.zeros((2, 4), int), r"faces must be an \(m, 3\).*shape \(2, 4\).*Triangulate"),
    (QUAD_V.astype(str), QUAD_F, "vertices must be numbers"),
    (QUAD_V, QUAD_F.astype(float), r"faces must be integer vertex indices.*astype\(np.int64\)"),
])
def test_check_arrays_refuses_bad_shapes_and_dtypes(V, F, match):
    with pytest.raises(InputError, match=match):
        check_arrays(V, F)


def test_out_of_range_faces_are_named():
    F = np.array([[0, 1, 2], [0, 2, 7], [-1, 2, 3]])
    with pytest.raises(InputError, match=r"2 faces use vertex indices outside \[0, 4\).*1, 2.*fix it"):
        require_indices_in_range(QUAD_V, F, fix="fix it")
    require_indices_in_range(QUAD_V, QUAD_F)                         # in range: no error


def test_degenerate_and_zero_area_faces():
    V = np.vstack([QUAD_V, [[2.0, 0, 0]]])
    F = np.array([[0, 1, 2], [0, 0, 1], [0, 1, 4], [1, 1, 1]])
    degen, zero = degenerate_and_zero_area(V, F)
    np.testing.assert_array_equal(degen, [False, True, False, True])
    np.testing.assert_array_equal(zero, [False, False, True, False])  # 0-1-4 collinear


def test_nonmanifold_edge_and_vertex():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1],
                  [-1, -1, 0], [-1, 1, 0]])
    F = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])                  # edge 0-1 in three faces
    edges, _ = nonmanifold_elements(V, F)
    np.testing.assert_array_equal(edges, [[0, 1]])
    bowtie = np.array([[0, 1, 2], [0, 5, 6]])                        # two fans meet at vertex 0
    edges, verts = nonmanifold_elements(V, bowtie)
    assert len(edges) == 0 and verts.tolist() == [0]


@pytest.mark.parametrize("V, F, match", [
    (QUAD_V[:2], np.zeros((0, 3), int), r"S is empty \(2 vertices, 0 faces\)"),
    (QUAD_V, [[0, 1, 9]], r"S: 1 faces use vertex indices outside \[0, 4\) \(faces 0\)"),
    (np.where(np.arange(12).reshape(4, 3) == 4, np.nan, QUAD_V), QUAD_F,
     r"S: 1 vertices have NaN/inf coordinates \(vertices 1\)"),
])
def test_as_mesh_refuses_unusable_meshes(V, F, match):
    with pytest.raises(InputError, match=match):
        as_mesh(V, F)


def test_surface_loop_needs_exactly_one_boundary():
    V, F, loop = surface_loop(QUAD_V, QUAD_F)
    assert sorted(loop.tolist()) == [0, 1, 2, 3]
    tet_v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    tet_f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    with pytest.raises(InputError, match=r"S_LV must have exactly one boundary loop.*it has 0.*cut_by_plane"):
        surface_loop(tet_v, tet_f, "S_LV")


def test_require_bounding_surface_names_every_problem():
    V, F = synthetic.hemisphere(20.0, 2.0)
    V = V.copy()
    V[3] = np.nan
    F = np.vstack([F, F[:1]])                                        # and a duplicate face
    with pytest.raises(InputError) as err:
        require_bounding_surface(V, F)
    msg = str(err.value)
    assert "not a valid bounding surface" in msg and "problems" in msg
    assert "NaN" in msg or "not finite" in msg
    assert "duplicate" in msg
    assert err.value.report.problems and not err.value.report.is_valid_bounding_surface
    V2, F2, loop = require_bounding_surface(*synthetic.hemisphere(20.0, 2.0))
    assert len(loop) > 0 and V2.dtype == np.float64


def test_apex_rule_one_function_two_ways():
    V, F = synthetic.lv_ellipsoid(a=15, b=13, c=30, edge_length=2.0)
    _, _, loop = surface_loop(V, F)
    a = apex_auto(V, F)
    assert a == apex_auto(V, loop=loop)
    c = V[loop].mean(0)
    assert np.linalg.norm(V[a] - c) == pytest.approx(np.linalg.norm(V - c, axis=1).max(), rel=1e-3)
    with pytest.raises(InputError, match="needs the faces F"):
        apex_auto(V)


def test_unit_vector_and_finite_point():
    n = unit_vector([0, 0, 2], "the plane normal")
    assert n.dtype == np.float64 and n.tolist() == [0.0, 0.0, 1.0]
    for bad in ([0, 0, 0], [1, np.nan, 0], [1, 0], [[1, 0, 0], [0, 1, 0]]):
        with pytest.raises(InputError, match=r"the plane normal must be a finite non-zero 3-vector, got"):
            unit_vector(bad, "the plane normal")
    assert finite_point((1, 2, 3), "origin").tolist() == [1.0, 2.0, 3.0]
    with pytest.raises(InputError, match=r"origin must be a finite 3-vector \(mm\), got \[1.0, inf, 0.0\]"):
        finite_point([1, np.inf, 0], "origin")


@pytest.mark.parametrize("bad", [0, -1.5, np.nan, np.inf, True, "3", None, 10 ** 400])
def test_positive_mm_refuses_what_is_not_a_length(bad):
    with pytest.raises(InputError, match="voxel_size must be a positive number of millimetres"):
        positive_mm("voxel_size", bad)


def test_positive_mm_gives_a_float():
    assert positive_mm("radius", np.int64(3)) == 3.0 and type(positive_mm("radius", 2)) is float
    with pytest.raises(InputError, match="radius must be a positive number"):      # as the generators use it
        synthetic.hemisphere(radius=-1.0)


def test_require_finite_vertices_lists_them():
    V = QUAD_V.copy()
    V[[1, 3], 0] = np.nan
    msg = r"^M: 2 vertices have NaN/inf coordinates \(vertices 1, 3\); fix them$"
    with pytest.raises(InputError, match=msg):
        require_finite_vertices(V, "fix them", what="M")
    require_finite_vertices(QUAD_V, "fix them")


def test_one_validator_no_copies_left():
    """The mesh, 3-vector and length checks live in core/common/checks.py only: no room defines
    its own copy (the near-copies issue 22 found: _unit twice, _positive_mm, _check_arrays...)."""
    names = {"check_arrays", "as_mesh", "require_indices_in_range", "require_finite_vertices",
             "unit_vector", "finite_point", "positive_mm", "finite_real",
             "_unit", "_positive_mm", "_finite_real", "_list"}
    root = Path(__file__).resolve().parents[3] / "core"
    found = [f"{path.relative_to(root)}: {node.name}"
             for path in sorted(root.rglob("*.py")) if path.name != "checks.py"
             for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
             if isinstance(node, ast.FunctionDef) and node.name in names]
    assert not found, "copies of core.common.checks: " + ", ".join(found)
