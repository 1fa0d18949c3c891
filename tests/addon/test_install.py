"""The built zip installs, enables, bundles scipy, excludes dev files, uninstalls cleanly."""

import os
import sys
import zipfile

import bpy

from conftest import PKG, ROOT, install, uninstall


def bundled_packages():
    lines = (ROOT / "requirements-bundle.txt").read_text().splitlines()
    return [ln.split("#")[0].split("==")[0].strip().lower() for ln in lines
            if ln.split("#")[0].strip()]

OPERATORS = ["build_frame", "flatten_surface", "map_to_reference", "transfer",
             "map_to_hemisphere", "set_landmark", "clear_landmarks"]


def test_enabled_with_operators_and_properties(addon):
    assert PKG in bpy.context.preferences.addons
    for name in OPERATORS:
        assert hasattr(bpy.types, f"CARDIOMAP_OT_{name}"), name
    assert hasattr(bpy.types.Object, "cardiomap")
    assert hasattr(bpy.types.Scene, "cardiomap")
    assert hasattr(bpy.types, "CARDIOMAP_PT_main")


def test_numba_cache_in_extension_folder_and_never_imported(addon):
    """register() points the optional numba accelerator's cache at the extension's user folder
    (unless NUMBA_CACHE_DIR was set) and neither imports numba nor creates the folder."""
    # (a checkout in a folder named numba is itself a "numba" package on sys.path: no njit)
    assert not hasattr(sys.modules.get("numba"), "njit") and "llvmlite" not in sys.modules
    folder = os.environ.get("NUMBA_CACHE_DIR")
    assert folder, "register() did not set NUMBA_CACHE_DIR"
    user = bpy.utils.extension_path_user(PKG, path="numba", create=False)
    assert os.path.realpath(folder) == os.path.realpath(user)


def test_zip_holds_engine_addon_and_wheel_only(extension_zip):
    names = zipfile.ZipFile(extension_zip).namelist()
    assert "blender_manifest.toml" in names and "__init__.py" in names
    assert any(n.startswith("core/") for n in names)
    assert any(n.startswith("cardiomap_addon/") for n in names)
    wheels = sorted(n.split("/")[1].split("-")[0].lower() for n in names if n.startswith("wheels/"))
    assert wheels == sorted(bundled_packages()), wheels
    assert all("manylinux" in n for n in names if n.startswith("wheels/"))
    for excluded in ("tests/", "tools/", "bench/", "docs/", "examples/", "data/", ".ci/", ".git"):
        assert not any(n.startswith(excluded) for n in names), excluded
    assert not any("numpy" in n for n in names)
    assert not any("__pycache__" in n for n in names)


def test_scipy_importable_and_bundled_when_expected(addon):
    import scipy.sparse  # noqa: F401  (the engine needs it)
    if os.environ.get("CARDIOMAP_EXPECT_BUNDLED_SCIPY") == "1":
        local = bpy.utils.user_resource("EXTENSIONS", path=".local")
        assert os.path.realpath(sys.modules["scipy"].__file__).startswith(os.path.realpath(local))


def test_uninstall_is_clean_and_reinstall_works(addon, extension_zip):
    ext_dir = os.path.join(bpy.utils.user_resource("EXTENSIONS", path="user_default"), "cardiomap")
    assert os.path.isdir(ext_dir)
    uninstall()
    try:
        assert PKG not in bpy.context.preferences.addons
        assert not os.path.exists(ext_dir)
        assert not hasattr(bpy.types.Object, "cardiomap")
        for name in OPERATORS:
            assert not hasattr(bpy.types, f"CARDIOMAP_OT_{name}"), name
        assert not hasattr(bpy.types, "CARDIOMAP_PT_main")
        assert "cardiomap" not in bpy.utils.cli_commands if hasattr(bpy.utils, "cli_commands") else True
    finally:
        install(extension_zip)
    assert hasattr(bpy.types.Object, "cardiomap")
