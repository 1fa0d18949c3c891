"""Build the CardioMap extension zip and install it into a Blender running from a temporary user folder.

Shared by the add-on tests (tests/addon/conftest.py) and the demo (tools/demo.py):

    from blender_install import use_temporary_user_folder, build_zip, install
    user = use_temporary_user_folder("cardiomap-demo-")   # before the first `import bpy`
    import bpy
    install(build_zip(os.path.join(user, "dist")))        # PKG is then enabled

The temporary user folder keeps your own Blender settings and extensions untouched; it is
deleted when the process ends. ``bpy`` is imported only inside :func:`install` and
:func:`uninstall`, so this module can be imported before the folder is set.
"""

import atexit
import os
import platform as _platform
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

TOOLS = Path(__file__).resolve().parent
REPO = "user_default"                         # Blender's default user extension repository
PKG = f"bl_ext.{REPO}.cardiomap"              # the installed extension's package name

__all__ = ["REPO", "PKG", "BLENDER_ENV", "InstallError", "use_temporary_user_folder", "host_platform",
           "build_zip", "install", "uninstall", "in_blender_env", "run_in_blender_env"]

BLENDER_ENV = "blender-5.0"                   # tools/run_tests.py's environment with the bpy wheel


class InstallError(Exception):
    """Building or installing the extension failed; the message says why."""


def use_temporary_user_folder(prefix="cardiomap-blender-user-"):
    """Point Blender at a fresh user folder (deleted at exit) -> its path. Call before ``import bpy``."""
    if "bpy" in sys.modules:
        raise InstallError("bpy is already imported, so Blender's user folder is already chosen; "
                           "call use_temporary_user_folder() before the first `import bpy`")
    user = tempfile.mkdtemp(prefix=prefix)
    os.environ["BLENDER_USER_RESOURCES"] = user
    atexit.register(shutil.rmtree, user, ignore_errors=True)
    return user


def host_platform():
    """The extension platform tag of this machine (``linux-x64``, ``windows-x64``, ``macos-*``)."""
    if sys.platform.startswith("linux"):
        return "linux-x64"
    if sys.platform == "win32":
        return "windows-x64"
    return "macos-arm64" if _platform.machine() == "arm64" else "macos-x64"


def build_zip(out_dir, platform=None):
    """Build the extension zip for ``platform`` (default: this machine) into ``out_dir`` -> its path.

    Runs tools/build_extension.py (Blender's own blender_ext.py, validated). Raises
    :class:`InstallError` with the tail of its output if it fails or leaves other than one zip.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    proc = subprocess.run([sys.executable, str(TOOLS / "build_extension.py"), "--platform",
                           platform or host_platform(), "--output-dir", str(out_dir)],
                          capture_output=True, text=True)
    zips = sorted(out_dir.glob("cardiomap-*.zip"))
    if proc.returncode != 0 or len(zips) != 1:
        raise InstallError(f"building the extension failed (exit {proc.returncode}, "
                           f"{len(zips)} zips in {out_dir}):\n{proc.stdout[-2000:]}{proc.stderr[-2000:]}")
    return zips[0]


def install(zip_path):
    """Install and enable the extension zip in the running Blender; InstallError if refused."""
    import bpy
    bpy.ops.extensions.package_install_files(filepath=str(zip_path), repo=REPO, enable_on_install=True)
    if PKG not in bpy.context.preferences.addons:        # a refused install still returns FINISHED
        raise InstallError(f"Blender refused to install {Path(zip_path).name}; see the messages above")


def uninstall():
    """Remove the installed extension from the user repository."""
    import bpy
    bpy.ops.extensions.package_uninstall(
        repo_directory=bpy.utils.user_resource("EXTENSIONS", path=REPO), pkg_id="cardiomap")


def in_blender_env(env=BLENDER_ENV):
    """Whether this process runs in tools/run_tests.py's environment ``env`` (its bpy wheel)."""
    import run_tests
    return Path(sys.prefix).resolve() == (run_tests.venv_root() / env).resolve()


def run_in_blender_env(script, argv, env=BLENDER_ENV):
    """Create or update the environment ``env`` (tools/run_tests.py) and run ``script`` with
    ``argv`` in it; return its exit code. What the tools that drive bpy (demo, pictures, renders)
    do when started with any Python."""
    import run_tests
    py = run_tests.ensure_env(env, run_tests.venv_root())
    environ = dict(os.environ)
    environ.pop("PYTHONPATH", None)
    return subprocess.run([str(py), str(Path(script).resolve()), *argv], env=environ).returncode
