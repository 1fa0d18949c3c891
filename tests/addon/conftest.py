"""Test harness of the Blender extension: a temp Blender user dir, the built zip installed.

At import time (before ``import bpy``) BLENDER_USER_RESOURCES points at a temp dir, so nothing
touches the home directory. The session fixture builds the linux-x64 zip with
tools/build_extension.py (Blender's own blender_ext.py, validated) and installs + enables it;
each test starts from an empty factory file (the extension stays enabled).
"""

import atexit
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

_USER = tempfile.mkdtemp(prefix="cardiomap-blender-user-")
os.environ["BLENDER_USER_RESOURCES"] = _USER
atexit.register(shutil.rmtree, _USER, ignore_errors=True)

import bpy  # noqa: E402  (must come after BLENDER_USER_RESOURCES)

ROOT = Path(__file__).resolve().parents[2]
PKG = "bl_ext.user_default.cardiomap"
REPO = "user_default"


def build_zip(out_dir):
    """Build the linux-x64 extension zip into ``out_dir``; return its path."""
    subprocess.run([sys.executable, str(ROOT / "tools" / "build_extension.py"),
                    "--platform", "linux-x64", "--output-dir", str(out_dir)],
                   check=True, stdout=subprocess.DEVNULL)
    zips = sorted(Path(out_dir).glob("cardiomap-*-linux_x64.zip"))
    assert len(zips) == 1, zips
    return zips[0]


def install(zip_path):
    bpy.ops.extensions.package_install_files(filepath=str(zip_path), repo=REPO,
                                             enable_on_install=True)
    # A refused install still returns FINISHED: check that it is enabled.
    assert PKG in bpy.context.preferences.addons, "extension did not install/enable"


def uninstall():
    bpy.ops.extensions.package_uninstall(
        repo_directory=bpy.utils.user_resource("EXTENSIONS", path=REPO), pkg_id="cardiomap")


@pytest.fixture(scope="session")
def extension_zip(tmp_path_factory):
    return build_zip(tmp_path_factory.mktemp("dist"))


@pytest.fixture(scope="session")
def addon(extension_zip):
    """The installed, enabled extension package (``bl_ext.user_default.cardiomap``)."""
    install(extension_zip)
    yield sys.modules[PKG]
    if PKG in bpy.context.preferences.addons:
        uninstall()


@pytest.fixture(scope="session")
def core(addon):
    """The engine as bundled in the installed extension."""
    return sys.modules[PKG + ".core"]


@pytest.fixture(autouse=True)
def empty_file():
    """Each test starts from an empty factory file (the extension stays enabled)."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    yield


def mesh_object(name, V, F, location=(0.0, 0.0, 0.0)):
    """A new mesh object from arrays, made with plain bpy (independent of the add-on's bridge)."""
    me = bpy.data.meshes.new(name)
    me.from_pydata([tuple(v) for v in V], [], [tuple(int(i) for i in f) for f in F])
    me.update()
    ob = bpy.data.objects.new(name, me)
    ob.location = location
    bpy.context.scene.collection.objects.link(ob)
    return ob


def activate(ob):
    for other in bpy.context.view_layer.objects:
        other.select_set(False)
    ob.select_set(True)
    bpy.context.view_layer.objects.active = ob


def snapshot(ob):
    """Everything an operator must not change on an input object."""
    me = ob.data
    co = [tuple(v.co) for v in me.vertices]
    return dict(name=ob.name, mesh=me.name, co=co, n_faces=len(me.polygons),
                attrs=sorted(a.name for a in me.attributes), matrix=[tuple(r) for r in ob.matrix_world],
                role=ob.cardiomap.role,
                landmarks=(ob.cardiomap.septal_left, ob.cardiomap.septal_right, ob.cardiomap.apex))
