"""Import Atlas: a cohort atlas as coloured meshes with its values, its bull's-eyes as images."""

import os
import shutil
import sys

import bpy
import numpy as np
import pytest

from conftest import REFERENCE_SIZE, draw, expect_error


@pytest.fixture(scope="module")
def atlas_folder(installed, tmp_path_factory):
    """A folder as the atlas step leaves it: ATLAS.npz and its bull's-eyes (2 synthetic hearts)."""
    from blender_install import PKG
    core = sys.modules[PKG + ".core"]
    d = tmp_path_factory.mktemp("atlas")
    manifest = core.synthetic.write_synthetic_cohort(d / "in", 2, seed=2, edge_length=2.5,
                                                     n_strands=8, n_apical_extra=4)
    core.cohort.run_cohort(manifest, str(d / "run"), workers=1, progress=False,
                           settings=core.FrameSettings(voxel_size=2.0))
    atlas = core.cohort.build_atlas(str(d / "run"), bins=12)
    os.makedirs(d / "atlas")
    atlas.save(str(d / "atlas" / "lv.npz"))
    core.cohort.write_bullseyes(atlas, str(d / "atlas" / "lv"))
    return d


def _attr(ob, name):
    a = ob.data.attributes[name]
    out = np.empty(len(a.data), np.int32 if a.data_type == 'INT' else np.float32)
    a.data.foreach_get("value", out)
    return out


def test_import_atlas_creates_the_meshes_with_their_attributes(addon, core, atlas_folder, tmp_path):
    bpy.context.scene.cardiomap.reference_size = REFERENCE_SIZE          # mm; scene unit 1 m
    assert ("operator", "cardiomap.import_atlas") in draw("CARDIOMAP_PT_analysis", bpy.context)
    folder = str(atlas_folder / "atlas")
    assert bpy.ops.cardiomap.import_atlas(filepath=folder) == {'FINISHED'}
    atlas = core.cohort.load_atlas(os.path.join(folder, "lv.npz"))
    coll = bpy.data.collections["CardioMap Atlas lv"]
    meshes = core.cohort.atlas_meshes(atlas)
    assert [m.name for m in meshes] == ["flat", "volume"]
    for mesh in meshes:
        ob = coll.objects[f"lv {mesh.name}"]
        me = ob.data
        co = np.array([tuple(v.co) for v in me.vertices], np.float64)
        np.testing.assert_allclose(co, mesh.V * REFERENCE_SIZE / 1000.0, atol=1e-6)   # m units
        F = np.array([tuple(p.vertices) for p in me.polygons])
        np.testing.assert_array_equal(F, mesh.F)
        for key, values in mesh.point_data.items():
            if key in ("red", "green", "blue"):
                continue
            assert me.attributes[key].domain == 'POINT'
            np.testing.assert_allclose(_attr(ob, key), values, rtol=1e-6, equal_nan=True)
        assert me.attributes["n_material" if mesh.name == "flat" else "fraction"].data_type == \
            ('INT' if mesh.name == "flat" else 'FLOAT')
        rgb = np.empty(4 * len(me.vertices), np.float32)
        me.color_attributes["cardiomap_atlas_color"].data.foreach_get("color_srgb", rgb)
        expect = np.column_stack([mesh.point_data[k] for k in ("red", "green", "blue")]) / 255.0
        np.testing.assert_allclose(rgb.reshape(-1, 4)[:, :3], expect, atol=2e-3)
        mat = me.materials[0]
        assert mat.name == "CardioMap Atlas"
        assert any(n.type == 'ATTRIBUTE' and n.attribute_name == "cardiomap_atlas_color"
                   and n.outputs["Color"].links for n in mat.node_tree.nodes)
        assert ob["cardiomap_atlas_legend"].split("\n")[1:] == list(mesh.legend)
    flat, volume = coll.objects["lv flat"], coll.objects["lv volume"]
    assert volume.location.x > 0 and flat.location.x == 0          # beside, not on top
    legend = coll.objects["lv legend"]
    assert legend.type == 'FONT' and legend.data.body.startswith(core.cohort.atlas_title(atlas))
    assert bpy.context.active_object == flat
    log = draw("CARDIOMAP_PT_analysis", bpy.context)                   # the legend in the panel
    assert ("label", meshes[0].legend[0]) in log
    for m in atlas.measures:                                            # the folder's pictures
        img = bpy.data.images[f"lv bull's-eye {m}"]
        assert img.packed_file is not None and tuple(img.size) == (560, 470)
        assert bpy.path.abspath(img.filepath) == os.path.join(folder, f"lv_bullseye_{m}.png")
        assert f"mean {m} per segment" in img["cardiomap_caption"]
    fraction = _attr(flat, "fraction_any")
    path = str(tmp_path / "atlas.blend")                                # kept in the .blend
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    bpy.ops.wm.open_mainfile(filepath=path)
    np.testing.assert_array_equal(_attr(bpy.data.objects["lv flat"], "fraction_any"), fraction)
    for m in atlas.measures:
        assert bpy.data.images[f"lv bull's-eye {m}"].packed_file is not None


def test_import_atlas_draws_missing_bullseyes_and_takes_the_npz(addon, core, atlas_folder, tmp_path):
    npz = str(tmp_path / "cohort2.npz")
    shutil.copy(atlas_folder / "atlas" / "lv.npz", npz)
    assert bpy.ops.cardiomap.import_atlas(filepath=npz) == {'FINISHED'}
    atlas = core.cohort.load_atlas(npz)
    for m in atlas.measures:
        assert bpy.data.images[f"cohort2 bull's-eye {m}"].packed_file is not None
    m = atlas.measures[0]                                                # the engine's picture
    direct = str(tmp_path / "direct.png")
    core.bullseye({int(k): float(v) for k, v in zip(atlas.segments, atlas.stats[:, 0, 0])}, direct,
                  title=f"{m}: mean of {len(atlas.ids)} hearts")
    assert bpy.data.images[f"cohort2 bull's-eye {m}"].packed_file.data == open(direct, "rb").read()
    assert len(bpy.data.collections["CardioMap Atlas cohort2"].objects) == 3


def test_import_atlas_refuses_what_is_not_an_atlas(addon, atlas_folder, tmp_path):
    (tmp_path / "empty").mkdir()
    (tmp_path / "x.npz").write_bytes(b"not a zip")
    np.savez(tmp_path / "frame.npz", a=np.zeros(3))
    (tmp_path / "notes.txt").write_text("x")
    for path, words in ((tmp_path / "empty", ["holds no CardioMap atlas", "Import Atlas"]),
                        (atlas_folder / "run", ["is a cohort run", "core.cohort atlas"]),
                        (tmp_path / "x.npz", ["cannot read", "pick the atlas .npz"]),
                        (tmp_path / "frame.npz", ["not a CardioMap atlas", "Import Atlas"]),
                        (tmp_path / "notes.txt", ["is not an atlas (.npz)"]),
                        (tmp_path / "nowhere", ["does not exist"])):
        expect_error(lambda p=str(path): bpy.ops.cardiomap.import_atlas(filepath=p), *words)
    assert not bpy.data.images and not bpy.data.objects


def test_import_an_rv_atlas_half_disk_and_rv_bullseyes(addon, core, tmp_path):
    manifest = core.synthetic.write_synthetic_cohort(tmp_path / "in", 2, seed=3, ventricle="RV",
                                                     edge_length=2.5, n_strands=8, n_apical_extra=4)
    core.cohort.run_cohort(manifest, str(tmp_path / "run"), workers=1, progress=False,
                           settings=core.FrameSettings(voxel_size=2.0))
    atlas = core.cohort.build_atlas(str(tmp_path / "run"), bins=12)
    assert atlas.ventricle == "RV"
    atlas.save(str(tmp_path / "rv.npz"))
    assert bpy.ops.cardiomap.import_atlas(filepath=str(tmp_path / "rv.npz")) == {'FINISHED'}
    flat = bpy.data.objects["rv flat"]
    (mesh,) = [m for m in core.cohort.atlas_meshes(atlas) if m.name == "flat"]
    np.testing.assert_allclose(_attr(flat, "depth_mean"), mesh.point_data["depth_mean"], equal_nan=True)
    assert flat["cardiomap_atlas_legend"].startswith("RV atlas of 2 hearts")
    m = atlas.measures[0]
    direct = str(tmp_path / "direct.png")
    core.bullseye({int(k): float(v) for k, v in zip(atlas.segments, atlas.stats[:, 0, 0])}, direct,
                  title=f"{m}: mean of 2 hearts", partition=core.rv_partition())
    assert bpy.data.images[f"rv bull's-eye {m}"].packed_file.data == open(direct, "rb").read()
