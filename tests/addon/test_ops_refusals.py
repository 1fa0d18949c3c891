"""Bad inputs give an ERROR report naming the problem and leave every object unchanged."""

import os

import bpy
import pytest

from conftest import Hearts, activate, expect_error, pick, snapshot


def _surface_from_primitive(add):
    add()
    ob = bpy.context.active_object
    ob.cardiomap.role = 'SURFACE'
    ob.cardiomap.septal_left, ob.cardiomap.septal_right = 0, 1
    return ob


def test_no_landmarks(core):
    hearts = Hearts(core, pick_landmarks=False)
    activate(hearts.S)
    expect_error(bpy.ops.cardiomap.build_frame, "landmark is not set")
    activate(hearts.M)
    expect_error(bpy.ops.cardiomap.map_to_reference, "landmark is not set")


def test_closed_mesh(addon):
    ob = _surface_from_primitive(lambda: bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=2))
    activate(ob)
    expect_error(bpy.ops.cardiomap.build_frame, "boundary")
    expect_error(bpy.ops.cardiomap.flatten_surface, "boundary")


def test_several_boundary_loops(addon):
    ob = _surface_from_primitive(lambda: bpy.ops.mesh.primitive_cylinder_add(
        vertices=16, end_fill_type='NOTHING'))
    activate(ob)
    # several openings are accepted (one is the base): here the landmarks lie on different ones
    expect_error(bpy.ops.cardiomap.build_frame, "no one of them holds both septal landmarks")


def test_landmark_not_on_boundary_or_not_distinct(core):
    hearts = Hearts(core, pick_landmarks=False)
    apex = int(hearts.landmarks_S[2])               # an interior vertex
    before = snapshot(hearts.S)
    with pytest.raises(RuntimeError, match="from the base edge, farther than.*nearest"):
        pick(hearts.S, apex, "SEPTAL_LEFT")
    with pytest.raises(RuntimeError, match="exactly one vertex"):
        pick(hearts.S, [0, 1], "SEPTAL_LEFT")
    left = int(hearts.landmarks_S[0])
    assert pick(hearts.S, left, "SEPTAL_LEFT") == {'FINISHED'}
    with pytest.raises(RuntimeError, match="distinct"):
        pick(hearts.S, left, "SEPTAL_RIGHT")
    assert hearts.S.cardiomap.septal_right == -1
    assert pick(hearts.S, apex, "APEX") == {'FINISHED'}
    assert not hearts.S.cardiomap.apex_auto and hearts.S.cardiomap.apex == apex
    after = snapshot(hearts.S)
    assert after["co"] == before["co"] and after["n_faces"] == before["n_faces"]


def test_wrong_object_types_are_greyed_out(core):
    hearts = Hearts(core)
    bpy.ops.object.empty_add()
    empty = bpy.context.active_object
    for op in (bpy.ops.cardiomap.build_frame, bpy.ops.cardiomap.flatten_surface,
               bpy.ops.cardiomap.map_to_reference, bpy.ops.cardiomap.transfer,
               bpy.ops.cardiomap.map_to_hemisphere):
        activate(empty)
        assert not op.poll()
    activate(hearts.M)                       # a detailed mesh is not a surface
    assert not bpy.ops.cardiomap.build_frame.poll()
    hearts.M.cardiomap.surface = None        # a detailed mesh without its surface
    assert not bpy.ops.cardiomap.map_to_reference.poll()
    activate(hearts.S)                       # a surface is not a detailed mesh
    assert not bpy.ops.cardiomap.map_to_reference.poll()
    with pytest.raises(RuntimeError, match="poll"):
        bpy.ops.cardiomap.map_to_reference()


def test_transfer_needs_a_target_with_landmarks(core):
    hearts = Hearts(core)
    hearts.T.cardiomap.septal_left = -1
    activate(hearts.M)
    expect_error(bpy.ops.cardiomap.transfer, "T: the septal left landmark is not set")
    bpy.context.scene.cardiomap.target = None
    assert not bpy.ops.cardiomap.transfer.poll()


def test_surface_that_is_not_a_bounding_surface(core):
    hearts = Hearts(core)
    hearts.S.cardiomap.role = 'NONE'            # the picker's filter is UI only
    activate(hearts.M)
    expect_error(bpy.ops.cardiomap.map_to_reference, "S is not a bounding surface")


# --- analysis on an empty mesh, output folders that cannot be used ----------------------------
def test_label_segments_refuses_an_empty_detailed_mesh(core):
    hearts = Hearts(core)
    empty = bpy.data.objects.new("empty M", bpy.data.meshes.new("empty M"))
    bpy.context.scene.collection.objects.link(empty)
    empty.cardiomap.role = 'DETAILED'
    empty.cardiomap.surface = hearts.S
    activate(empty)
    expect_error(bpy.ops.cardiomap.label_segments, "empty M has no vertices")
    assert len(empty.data.attributes) == 0 and not empty.data.color_attributes


def test_measures_and_bullseye_refuse_an_unusable_folder(core, tmp_path):
    hearts = Hearts(core)
    st = bpy.context.scene.cardiomap_analysis
    (tmp_path / "a_file").write_text("x")
    activate(hearts.M)
    for folder in (tmp_path / "a_file", tmp_path / "a_file" / "below"):
        st.directory = str(folder)
        expect_error(bpy.ops.cardiomap.segment_measures, "cannot write to the analysis folder",
                     "change Analysis Folder in the CardioMap Analysis panel")
    st.directory = str(tmp_path / "ok")
    assert bpy.ops.cardiomap.segment_measures() == {'FINISHED'}
    st.column = "area_mm2"
    for folder in (tmp_path / "a_file", "/sys/cardiomap"):
        st.directory = str(folder)
        expect_error(bpy.ops.cardiomap.bullseye, "cannot write to the analysis folder", "Folder")
        assert "cardiomap_bullseye" not in hearts.M
    assert (tmp_path / "a_file").read_text() == "x"
    assert sorted(os.listdir(tmp_path / "ok")) == ["M_AHA-landmarks_segments.csv"]        # no half files
