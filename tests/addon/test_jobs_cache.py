"""The frame cache (jobs/cache.py) and the Preferences it reads: its folder, its size limit, the
default voxel size, files it cannot read or write."""

import os
import subprocess

import bpy
import numpy as np
import pytest

from conftest import Hearts, activate, draw, expect_error


# --- preferences ----------------------------------------------------------------------------
def test_preferences_voxel_size_and_cache_eviction(addon, core, tmp_path):
    """Default voxel size of surfaces that set none, eviction, another cache folder."""
    pkg = addon.cardiomap_addon
    prefs = pkg.blender.settings.preferences(bpy.context)
    assert isinstance(prefs, bpy.types.AddonPreferences)
    assert prefs.default_voxel_size == core.constants.DEFAULT_VOXEL_SIZE
    prefs.default_voxel_size = 0.8
    try:
        bpy.ops.mesh.primitive_plane_add()
        ob = bpy.context.active_object
        ob.cardiomap.role = 'SURFACE'
        settings = pkg.jobs.frame_requests.frame_settings(ob)
        assert abs(settings.voxel_size - 0.8) < 1e-6          # not set on the surface: the default
        ob.cardiomap.voxel_size = 1.5        # a 2 m plane (the scene's unit): lengths are mm
        assert pkg.jobs.frame_requests.frame_settings(ob).voxel_size == 1.5
    finally:
        prefs.default_voxel_size = core.constants.DEFAULT_VOXEL_SIZE
    folder = tmp_path / "frames"
    folder.mkdir()
    for k in range(4):                                  # 4 files of 1000 bytes, oldest first
        path = folder / f"{k}.npz"
        path.write_bytes(b"x" * 1000)
        os.utime(path, (1000 + k, 1000 + k))
    assert pkg.jobs.cache.evict(str(folder), 2500, keep=str(folder / "0.npz")) == 2
    assert sorted(p.name for p in folder.iterdir()) == ["0.npz", "3.npz"]
    prefs.cache_folder = str(tmp_path / "elsewhere")
    try:
        assert pkg.jobs.cache.frames_dir(bpy.context) == str(tmp_path / "elsewhere")
        hearts = Hearts(core)
        pkg.jobs.cache.clear_memory()
        activate(hearts.S)
        assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}
        assert os.listdir(tmp_path / "elsewhere") == [hearts.S.cardiomap.frame_key + ".npz"]
    finally:
        prefs.cache_folder = ""
        pkg.jobs.cache.clear_memory()     # its frame's file is in tmp_path: no later test finds it


# --- the frame cache: corrupt entries rebuilt, unusable folders one line ----------------------
def _prefs(addon):
    return addon.cardiomap_addon.blender.settings.preferences(bpy.context)


def test_a_corrupt_cached_frame_is_dropped_and_rebuilt(addon, core, capfd):
    cache = addon.cardiomap_addon.jobs.cache
    hearts = Hearts(core)
    activate(hearts.S)
    cache.clear_memory()            # built or loaded now: its file is in the default folder
    assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}
    path = cache.frame_path(hearts.S.cardiomap.frame_key, cache.frames_dir(bpy.context))
    good = open(path, "rb").read()
    for damage, op in ((b"not a frame", bpy.ops.cardiomap.build_frame),
                       (good[:len(good) // 2], bpy.ops.cardiomap.flatten_surface),
                       (good[:200] + bytes(len(good) - 200), bpy.ops.cardiomap.build_frame)):
        with open(path, "wb") as fh:
            fh.write(damage)
        cache.clear_memory()
        capfd.readouterr()
        activate(hearts.S)
        assert op() == {'FINISHED'}
        out = capfd.readouterr().out
        notes = [line for line in out.splitlines() if "could not be read" in line]
        assert len(notes) == 1 and notes[0].startswith("Info: S: the cached frame file"), out
        assert "deleted it and built the frame again" in notes[0]
        frame = core.load_frame(path)                    # the file is whole again
        np.testing.assert_array_equal(frame.surface_uv, cache.MEMORY[frame_key(hearts)].surface_uv)


def test_an_unusable_cache_folder_is_one_line_naming_the_preference(addon, core, tmp_path,
                                                                      capfd):
    pkg = addon.cardiomap_addon
    prefs = _prefs(addon)
    hearts = Hearts(core)
    activate(hearts.S)
    assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}     # a frame key for the panel
    (tmp_path / "a_file").write_text("x")
    try:
        for folder in (tmp_path / "a_file", tmp_path / "a_file" / "frames"):
            prefs.cache_folder = str(folder)
            pkg.jobs.cache.clear_memory()
            text = expect_error(bpy.ops.cardiomap.build_frame, "frame cache folder",
                                "change Frame Cache Folder in Edit > Preferences > Add-ons")
            assert len(text.strip().splitlines()) == 1, text
            activate(hearts.M)
            expect_error(bpy.ops.cardiomap.map_to_reference, "Frame Cache Folder")
            activate(hearts.S)
            log = draw("CARDIOMAP_PT_frame", bpy.context)          # draws, never raises
            assert ("operator", "cardiomap.build_frame") in log
            assert bpy.ops.cardiomap.clear_frame_cache() == {'FINISHED'}
        assert (tmp_path / "a_file").read_text() == "x"
        prefs.cache_folder = "/sys"               # exists, but nothing can be written there
        pkg.jobs.cache.clear_memory()
        capfd.readouterr()
        assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}
        warnings = [line for line in capfd.readouterr().out.splitlines() if "Warning" in line]
        assert len(warnings) == 1 and "could not be saved in the cache folder /sys" in warnings[0]
        assert "kept for this session only: change Frame Cache Folder" in warnings[0]
        assert hearts.S.cardiomap.frame_key in pkg.jobs.cache.MEMORY
        activate(hearts.M)                         # mapping reuses the frame kept in memory
        assert bpy.ops.cardiomap.map_to_reference() == {'FINISHED'}
    finally:
        prefs.cache_folder = ""


@pytest.fixture
def full_disk(tmp_path):
    """A 64 kB tmpfs, nearly filled (root with mount rights; skipped elsewhere)."""
    folder = tmp_path / "full"
    folder.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(folder)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a small tmpfs here (needs root)")
    try:
        with open(folder / "filler", "wb") as fh:
            try:
                fh.write(b"x" * 60_000)
            except OSError:
                pass
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], capture_output=True)


def test_a_full_disk_is_one_line_naming_what_to_change(addon, core, full_disk, capfd):
    pkg = addon.cardiomap_addon
    prefs = _prefs(addon)
    hearts = Hearts(core)
    try:
        prefs.cache_folder = str(full_disk)
        pkg.jobs.cache.clear_memory()
        activate(hearts.S)
        capfd.readouterr()
        assert bpy.ops.cardiomap.build_frame() == {'FINISHED'}
        warnings = [line for line in capfd.readouterr().out.splitlines() if "Warning" in line]
        assert len(warnings) == 1 and "No space left on device" in warnings[0], warnings
        assert "change Frame Cache Folder" in warnings[0]
        assert sorted(os.listdir(full_disk)) == ["filler"]          # no partial frame file
    finally:
        prefs.cache_folder = ""
    bpy.context.scene.cardiomap_analysis.directory = str(full_disk)
    activate(hearts.M)
    expect_error(bpy.ops.cardiomap.segment_measures, "No space left on device",
                 "change Analysis Folder in the CardioMap Analysis panel")
    assert sorted(os.listdir(full_disk)) == ["filler"]              # no half CSV


def frame_key(hearts):
    return hearts.S.cardiomap.frame_key
