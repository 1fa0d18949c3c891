"""The Prepare panel's operators (ops/prepare.py) and VTK I/O (ops/vtk.py): validate selects
problems, prepare / repair / cut / extract add new objects, empty meshes are refused, Add Cut
Plane offers the consistent rules."""


import bpy
import numpy as np
import pytest

from conftest import (
    ROOT,
    Hearts,
    activate,
    expect_error,
    mesh_object,
    pick,
    snapshot,
    triangles_of as _faces,
    world_mm,
)


def _selected(ob):
    return np.array([v.index for v in ob.data.vertices if v.select])


def test_validate_selects_the_offending_vertices(core, capfd):
    V, F = core.synthetic.lv_ellipsoid(12.0, 11.0, 25.0, 5.0, 2.0)
    V = np.vstack([V, V[:1]])                          # a duplicate of vertex 0 ...
    F = F.copy()
    F[F[:, 0] == 0, 0] = len(V) - 1                    # ... used by some faces instead of 0
    ob = mesh_object("bad", V, F)
    activate(ob)
    assert bpy.ops.cardiomap.validate_surface() == {'FINISHED'}
    assert ob.mode == 'EDIT'
    bpy.ops.object.mode_set(mode='OBJECT')
    report = core.validate_surface(V, F)
    assert not report.is_valid_bounding_surface
    expected = set()
    for p in report.problems:
        if p.element != 'face':
            expected |= set(np.asarray(p.indices).ravel().tolist())
    assert expected and expected <= set(_selected(ob).tolist())
    assert "Warning" in capfd.readouterr().out


def test_validate_accepts_a_good_surface(core):
    hearts = Hearts(core, pick_landmarks=False)
    activate(hearts.S)
    assert bpy.ops.cardiomap.validate_surface() == {'FINISHED'}
    assert hearts.S.mode == 'OBJECT'


def test_repair_adds_a_valid_copy(core):
    V, F = core.synthetic.lv_ellipsoid(12.0, 11.0, 25.0, 5.0, 2.0)
    F2 = np.vstack([F, F[:3]])                          # duplicate faces
    ob = mesh_object("dup", V, F2)
    before = snapshot(ob)
    activate(ob)
    assert bpy.ops.cardiomap.repair_surface() == {'FINISHED'}
    assert snapshot(ob) == before
    new = bpy.data.objects["dup repaired"]
    assert len(new.data.polygons) == len(F)
    Vn = np.array([tuple(v.co) for v in new.data.vertices])
    Fn = np.array([tuple(p.vertices) for p in new.data.polygons])
    assert core.validate_surface(Vn, Fn).is_valid_bounding_surface


def test_cut_plane_then_cut_keeps_the_apex_side(core):
    hearts = Hearts(core, pick_landmarks=False)
    before = snapshot(hearts.S)
    activate(hearts.S)
    assert bpy.ops.cardiomap.add_cut_plane(margin=3.0) == {'FINISHED'}   # mm
    plane = hearts.S.cardiomap.cut_plane
    assert plane is not None
    activate(hearts.S)
    assert bpy.ops.cardiomap.cut_at_plane() == {'FINISHED'}
    cut = bpy.data.objects["S cut"]
    assert cut.cardiomap.role == 'SURFACE'
    V, F = world_mm(cut), np.array([tuple(p.vertices) for p in cut.data.polygons])
    assert core.validate_surface(V, F).is_valid_bounding_surface
    assert len(cut.data.vertices) < len(hearts.S.data.vertices)
    M = np.array(plane.matrix_world)
    mm = bpy.context.scene.unit_settings.scale_length * 1000.0
    assert np.all((V - M[:3, 3] * mm) @ (M[:3, 2] / np.linalg.norm(M[:3, 2])) < 1e-3)
    snap = snapshot(hearts.S)
    assert snap["co"] == before["co"] and snap["n_faces"] == before["n_faces"]


def test_extract_bounding_surface_of_a_detailed_mesh(core):
    V, F = core.synthetic.lv_ellipsoid(a=15, b=13, c=30, edge_length=1.5)
    M = mesh_object("cup", core.synthetic.bumpy(V, F, amplitude=1.5), F)
    bpy.context.scene.unit_settings.scale_length = 0.001
    activate(M)
    assert bpy.ops.cardiomap.extract_surface(voxel_size=1.0, dilation=2.0) == {'FINISHED'}
    S = bpy.data.objects["cup surface"]
    assert S.cardiomap.role == 'SURFACE'
    SV = np.array([tuple(v.co) for v in S.data.vertices])
    SF = np.array([tuple(p.vertices) for p in S.data.polygons])
    assert core.validate_surface(SV, SF).is_valid_bounding_surface


def test_vtk_export_then_import_round_trip(addon, core, hearts, tmp_path):
    activate(hearts.M)
    assert bpy.ops.cardiomap.map_to_reference() == {'FINISHED'}
    result = next(ob for ob in bpy.data.objects if ob.cardiomap.result == 'REFERENCE')
    read = addon.cardiomap_addon.blender.bridge.read_point_attribute
    path = str(tmp_path / "ref.vtp")
    activate(result)
    assert bpy.ops.cardiomap.export_vtk(filepath=path) == {'FINISHED'}
    V, F, pd = core.read_mesh(path, return_point_data=True)
    np.testing.assert_allclose(pd["cardiomap_depth"], read(result.data, "cardiomap_depth"))
    np.testing.assert_allclose(V, world_mm(result), atol=1e-4)
    assert bpy.ops.cardiomap.import_vtk(filepath=path) == {'FINISHED'}
    back = bpy.data.objects["ref"]
    np.testing.assert_allclose(read(back.data, "cardiomap_depth"), pd["cardiomap_depth"])
    np.testing.assert_array_equal(read(back.data, "cardiomap_flag"), pd["cardiomap_flag"])
    # one file unit = one Blender unit (as Blender's own importers); the mesh unit says mm
    np.testing.assert_allclose([tuple(v.co) for v in back.data.vertices], V, atol=1e-4)
    assert addon.cardiomap_addon.blender.bridge.mesh_unit(back, bpy.context.scene)[0] == 1.0
    bridge = addon.cardiomap_addon.blender.bridge
    np.testing.assert_allclose(bridge.mesh_to_arrays(back, bpy.context.scene)[0], V, atol=1e-4)


# --- extraction: the engine decides, its notes are reported ------------------------------------
def test_extract_lets_the_engine_refuse_a_small_dilation_and_reports_notes(core, capfd):
    V, F = core.synthetic.lv_ellipsoid(a=15, b=13, c=30, edge_length=1.5)
    M = mesh_object("cup", core.synthetic.bumpy(V, F, amplitude=1.5), F)
    bpy.context.scene.unit_settings.scale_length = 0.001
    activate(M)
    with pytest.raises(RuntimeError, match="dilation .* must be at least voxel_size"):
        bpy.ops.cardiomap.extract_surface(voxel_size=1.0, dilation=0.5)
    assert "cup surface" not in bpy.data.objects            # not silently raised to 1.0 mm
    M2 = mesh_object("open cup", core.synthetic.bumpy(V, F, amplitude=1.5) + (0, 0, 8.0), F)
    activate(M2)
    capfd.readouterr()
    assert bpy.ops.cardiomap.extract_surface(voxel_size=1.0, dilation=2.0) == {'FINISHED'}
    new = bpy.context.view_layer.objects.active
    assert new.name == "open cup surface" and list(bpy.context.selected_objects) == [new]
    out = capfd.readouterr().out
    assert "Info: Added open cup surface" in out


@pytest.mark.parametrize("rule,kw", [("fraction", {"fraction": 0.6}), ("annulus", {"depth": 8.0})])
def test_add_cut_plane_offers_the_consistent_rules(core, rule, kw):
    hearts = Hearts(core, pick_landmarks=False)
    activate(hearts.S)
    assert bpy.ops.cardiomap.add_cut_plane(rule=rule, **kw) == {'FINISHED'}   # depth in mm
    plane = hearts.S.cardiomap.cut_plane
    M = np.array(plane.matrix_world)
    mm = bpy.context.scene.unit_settings.scale_length * 1000.0
    V = world_mm(hearts.S)
    F = np.array([tuple(p.vertices) for p in hearts.S.data.polygons])
    origin, normal = core.propose_base_plane(V, F, rule=rule, **kw)
    np.testing.assert_allclose(M[:3, 3] * mm, origin, atol=1e-3)
    np.testing.assert_allclose(M[:3, 2] / np.linalg.norm(M[:3, 2]), normal, atol=1e-5)


DATA = ROOT / "data"


def _world(ob):
    co = np.array([tuple(v.co) for v in ob.data.vertices], dtype=np.float64)
    M = np.array(ob.matrix_world)
    return co @ M[:3, :3].T + M[:3, 3]


def test_prepare_surface_on_the_raw_bivme_rv(addon, core):
    path = DATA / "bivme_patient1" / "patient1_RV_ENDOCARDIAL_000.obj"
    V, F = core.read_mesh(path)[:2]
    ob = mesh_object("RV raw", V, F)
    activate(ob)
    # the raw RV: Add Cut Plane says to prepare first, naming the button
    text = expect_error(bpy.ops.cardiomap.add_cut_plane, "Prepare Surface")
    assert "core." not in text
    assert bpy.ops.cardiomap.prepare_surface() == {'FINISHED'}
    new = bpy.data.objects["RV raw prepared"]
    assert new.cardiomap.role == 'SURFACE'
    Vp, Fp, rep = core.prepare_surface(V, F)
    np.testing.assert_allclose(_world(new), Vp, atol=1e-4)
    assert len(core.boundary_loops(_faces(new))) == 2
    # Build Frame with its two openings: septal landmarks on the tricuspid (longest) loop
    loop = core.boundary_loops(_faces(new))[0]
    new.cardiomap.ventricle = 'RV'
    new.cardiomap.voxel_size = 1.5
    assert pick(new, int(loop[0]), "SEPTAL_LEFT") == {'FINISHED'}
    assert pick(new, int(loop[len(loop) // 4]), "SEPTAL_RIGHT") == {'FINISHED'}
    activate(new)
    assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}
    frame = addon.cardiomap_addon.jobs.cache.MEMORY[new.cardiomap.frame_key]
    assert len(frame.openings) == 1


@pytest.mark.parametrize("op", ["repair_surface", "prepare_surface", "add_cut_plane", "validate_surface"])
def test_every_operator_refuses_an_empty_mesh(addon, op):
    ob = mesh_object("empty", np.zeros((0, 3)), np.zeros((0, 3), int))
    activate(ob)
    if op == "validate_surface":
        with pytest.raises(RuntimeError, match="no faces"):
            bpy.ops.cardiomap.validate_surface()
        return
    expect_error(getattr(bpy.ops.cardiomap, op), "empty")


def test_validate_reports_a_miswound_patch_in_one_line(addon, core):
    V, F = core.read_mesh(DATA / "cobiveco_geo2" / "heart_endo_lv.ply")[:2]
    F = np.array(F)
    patch = np.flatnonzero(np.isin(F, F[np.isin(F, [2500]).any(axis=1)]).any(axis=1))
    F[patch] = F[patch][:, ::-1]
    ob = mesh_object("LV", V, F)
    activate(ob)
    assert bpy.ops.cardiomap.validate_surface() == {'FINISHED'}
    me = ob.data
    bpy.ops.object.mode_set(mode='OBJECT')
    sel_faces = sum(p.select for p in me.polygons)
    assert sel_faces == len(patch)                           # just the patch, not 99 % of the mesh
