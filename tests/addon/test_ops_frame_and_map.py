"""The Frame and Map panels' operators on the small scene (ops/frame.py, ops/mapping.py):
results equal direct engine calls; inputs never change."""

import os

import bpy
import numpy as np
import pytest

from conftest import FRAME, MM_PER_UNIT, REFERENCE_SIZE, activate, snapshot, world_mm

ATOL = 1e-4   # float32 attributes / positions vs float64 engine results


def _result(kind):
    obs = [ob for ob in bpy.data.collections["CardioMap"].objects if ob.cardiomap.result == kind]
    assert len(obs) == 1, [ob.name for ob in obs]
    return obs[0]


def _attrs(addon, ob):
    read = addon.cardiomap_addon.blender.bridge.read_point_attribute
    coords = np.column_stack([read(ob.data, n) for n in ("cardiomap_x", "cardiomap_y",
                                                          "cardiomap_depth")])
    return coords, read(ob.data, "cardiomap_flag")


def _positions(ob):
    return np.array([tuple(v.co) for v in ob.data.vertices])


def _check_result_basics(ob, source):
    assert ob.name in bpy.data.collections["CardioMap"].objects
    assert ob.cardiomap.source == source.name
    assert len(ob.data.vertices) == len(source.data.vertices)
    assert len(ob.data.polygons) == len(source.data.polygons)
    mat = ob.data.materials[0]
    attr_nodes = [n for n in mat.node_tree.nodes if n.type == 'ATTRIBUTE']
    assert attr_nodes and attr_nodes[0].attribute_name == "cardiomap_depth"
    assert any(n.type == 'VALTORGB' for n in mat.node_tree.nodes)


def test_build_frame_caches_in_memory_and_on_disk(addon, hearts):
    cache = addon.cardiomap_addon.jobs.cache
    request = addon.cardiomap_addon.jobs.frame_requests.frame_request
    key = request(bpy.context, hearts.S).key
    path = os.path.join(bpy.utils.extension_path_user(addon.__name__, path="frames"), key + ".npz")
    cache.clear_memory()
    if os.path.exists(path):                                # cold cache for this frame
        os.remove(path)
    activate(hearts.S)
    assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}
    assert hearts.S.cardiomap.frame_key == key and os.path.isfile(path)
    frame, size = cache.MEMORY[key], os.path.getsize(path)
    assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}
    assert cache.MEMORY[key] is frame                      # memory hit: the same object
    cache.clear_memory()
    assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}
    assert cache.MEMORY[key] is not frame                  # loaded from disk, not rebuilt
    assert cache.MEMORY[key].report.timings == frame.report.timings
    assert os.path.getsize(path) == size
    np.testing.assert_array_equal(cache.MEMORY[key].surface_uv, frame.surface_uv)
    assert bpy.ops.cardiomap.clear_frame_cache() == {'FINISHED'}
    assert not os.path.exists(path) and key not in cache.MEMORY
    hearts.S.location.x += 0.1                              # what determines a frame -> new key
    bpy.context.view_layer.update()
    moved = request(bpy.context, hearts.S).key
    hearts.S.location.x -= 0.1
    bpy.context.view_layer.update()
    hearts.S.cardiomap.voxel_size = 1.25                   # mm
    assert len({key, moved, request(bpy.context, hearts.S).key}) == 3


def test_flatten_surface(addon, core, hearts):
    before = snapshot(hearts.S)
    activate(hearts.S)
    assert bpy.ops.cardiomap.flatten_surface() == {'FINISHED'}
    assert snapshot(hearts.S) == before
    ob = _result("FLAT")
    _check_result_basics(ob, hearts.S)
    coords, flags = _attrs(addon, ob)
    uv = hearts.frame(core, "S").surface_uv
    np.testing.assert_allclose(coords[:, :2], uv, atol=ATOL)
    assert np.all(coords[:, 2] == 0) and np.all(flags == 0)
    size = REFERENCE_SIZE
    np.testing.assert_allclose(_positions(ob)[:, :2], uv * size / MM_PER_UNIT, atol=ATOL)


def test_map_to_reference(addon, core, hearts):
    before = [snapshot(ob) for ob in (hearts.S, hearts.M)]
    activate(hearts.M)
    assert bpy.ops.cardiomap.map_to_reference() == {'FINISHED'}
    assert [snapshot(ob) for ob in (hearts.S, hearts.M)] == before
    ob = _result("REFERENCE")
    _check_result_basics(ob, hearts.M)
    coords, flags = _attrs(addon, ob)
    expected, expected_flags = hearts.frame(core, "S").forward(world_mm(hearts.M), return_flags=True)
    np.testing.assert_allclose(coords, expected, atol=ATOL)
    np.testing.assert_array_equal(flags, expected_flags)
    size = REFERENCE_SIZE
    np.testing.assert_allclose(_positions(ob), expected * size / MM_PER_UNIT, atol=ATOL)


def test_transfer_onto_target(addon, core, hearts):
    before = [snapshot(ob) for ob in (hearts.S, hearts.M, hearts.T)]
    activate(hearts.M)
    assert bpy.ops.cardiomap.transfer() == {'FINISHED'}
    assert [snapshot(ob) for ob in (hearts.S, hearts.M, hearts.T)] == before
    ob = _result("TRANSFER")
    _check_result_basics(ob, hearts.M)
    moved, flags = core.transfer(world_mm(hearts.M), hearts.frame(core, "S"),
                                 hearts.frame(core, "T"), return_flags=True)
    np.testing.assert_allclose(_positions(ob) * MM_PER_UNIT, moved, atol=1e-3)
    coords, got_flags = _attrs(addon, ob)
    np.testing.assert_array_equal(got_flags, flags)
    expected = hearts.frame(core, "S").forward(world_mm(hearts.M), return_flags=True)[0]
    np.testing.assert_allclose(coords, expected, atol=ATOL)


def test_map_to_hemisphere(addon, core, hearts):
    activate(hearts.M)
    assert bpy.ops.cardiomap.map_to_hemisphere() == {'FINISHED'}
    ob = _result("HEMISPHERE")
    _check_result_basics(ob, hearts.M)
    radius = REFERENCE_SIZE
    VH, FH = core.synthetic.hemisphere(radius, radius / 24)
    left, right, apex = core.synthetic.hemisphere_landmarks(VH, FH)
    hemi = core.build_frame(VH, FH, "LV", (left, right), apex, **FRAME)
    moved = core.transfer(world_mm(hearts.M), hearts.frame(core, "S"), hemi, return_flags=True)[0]
    got = _positions(ob) * MM_PER_UNIT
    np.testing.assert_allclose(got, moved, atol=1e-3)
    _, flags = _attrs(addon, ob)
    clean = flags == 0
    assert clean.sum() > 0.8 * len(flags)
    assert np.all(np.linalg.norm(got[clean], axis=1) <= radius * (1 + 1e-3))   # inside it
    assert np.all(got[clean, 2] <= 1e-3)


def test_flags_become_a_warning(addon, core, hearts, capfd):
    hearts.M.scale = (1.6, 1.6, 1.6)          # M pokes out of S: flagged, kept, warned
    bpy.context.view_layer.update()
    activate(hearts.M)
    assert bpy.ops.cardiomap.map_to_reference() == {'FINISHED'}
    _, flags = _attrs(addon, _result("REFERENCE"))
    assert np.count_nonzero(flags) > 0
    out = capfd.readouterr()
    assert "could not be mapped cleanly" in out.out + out.err


def _rv_surface(core):
    from conftest import mesh_object, pick
    V, F = core.synthetic.rv_crescent(a=10, b=16, c=28, base_height=3, edge_length=1.5)
    left, right, _ = core.synthetic.rv_crescent_landmarks(V, F)
    bpy.context.scene.unit_settings.scale_length = 0.001        # 1 unit = 1 mm
    ob = mesh_object("RV", V, F)
    ob.cardiomap.role, ob.cardiomap.ventricle = 'SURFACE', 'RV'
    ob.cardiomap.voxel_size, ob.cardiomap.hemisphere_radius = 1.0, 2.0
    assert pick(ob, int(left), "SEPTAL_LEFT") == {'FINISHED'}
    assert pick(ob, int(right), "SEPTAL_RIGHT") == {'FINISHED'}
    return ob, V, F, (int(left), int(right))


def test_rv_surface_lies_flat_on_the_half_disk(addon, core):
    ob, V, F, septal = _rv_surface(core)
    activate(ob)
    assert bpy.ops.cardiomap.flatten_surface() == {'FINISHED'}
    coords, _ = _attrs(addon, _result("FLAT"))
    direct = core.build_frame(V, F, "RV", septal, None, voxel_size=1.0, hemisphere_radius=2.0)
    np.testing.assert_allclose(coords[:, :2], direct.surface_uv, atol=ATOL)
    assert coords[:, 0].min() >= core.constants.RV_CENTER_UV[0] - 1e-6


def test_transfer_between_ventricle_types_is_refused(core, hearts):
    rv, *_ = _rv_surface(core)
    bpy.context.scene.unit_settings.scale_length = 0.01
    bpy.context.scene.cardiomap.target = rv
    activate(hearts.M)
    with pytest.raises(RuntimeError, match="same ventricle"):
        bpy.ops.cardiomap.transfer()
    assert not any(ob.cardiomap.result != 'NONE' for ob in bpy.data.objects)
