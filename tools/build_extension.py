"""Build the CardioMap extension zips (one per platform) with Blender's official build tool.

    python tools/build_extension.py                        # all four platforms -> dist/
    python tools/build_extension.py --platform linux-x64   # one platform (fast, CI)

Steps:
1. download, for each platform, the cp311 wheels of every package pinned in
   ``requirements-bundle.txt`` (scipy; never numpy: Blender ships it) into ``wheels/``;
2. write the ``wheels = [...]`` list of ``blender_manifest.toml`` (in the repository when all
   platforms are built, so the committed manifest always matches a full build; in a staging copy
   otherwise);
3. ``blender_ext.py build --split-platforms`` from a staging copy of the source, then
   ``blender_ext.py validate`` on every zip.

``blender_ext.py`` ships inside the ``bpy`` wheel (``pip install bpy==5.0.1``); it is found
without importing bpy, or given with ``--blender-ext``. Only the standard library is needed.
"""

import argparse
import importlib.util
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MANIFEST = "blender_manifest.toml"
BUNDLE_REQUIREMENTS = ROOT / "requirements-bundle.txt"
DEFAULT_BUNDLE = ["scipy==1.15.3"]

# Blender platform -> pip --platform tags accepted for its wheels (oldest OS Blender 4.2 supports).
PLATFORM_TAGS = {
    "linux-x64": ["manylinux_2_17_x86_64", "manylinux2014_x86_64"],
    "windows-x64": ["win_amd64"],
    "macos-arm64": ["macosx_11_0_arm64", "macosx_12_0_arm64"],
    "macos-x64": ["macosx_10_13_x86_64", "macosx_11_0_x86_64"],
}
# The file-name tag of a wheel -> Blender platform (to pick the wheels a build downloaded).
_WHEEL_PLATFORM = [("manylinux", "linux-x64"), ("win_amd64", "windows-x64"),
                   ("arm64", "macos-arm64"), ("x86_64", "macos-x64")]
# Not copied into the staging folder at all (the manifest's paths_exclude_pattern does the rest);
# nor are virtual environments (.venv*) and pip's metadata of `pip install -e .` (*.egg-info).
_STAGING_SKIP = {".git", "dist", "wheels", "out", "build", "__pycache__", ".pytest_cache"}


def bundle_requirements():
    """Pinned ``name==version`` lines of requirements-bundle.txt (scipy if the file is absent)."""
    if not BUNDLE_REQUIREMENTS.exists():
        return list(DEFAULT_BUNDLE)
    reqs = []
    for line in BUNDLE_REQUIREMENTS.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        if "==" not in line:
            sys.exit(f"requirements-bundle.txt: pin an exact version ('{line}' -> '{line}==X.Y.Z')")
        if line.lower().startswith("numpy"):
            sys.exit("requirements-bundle.txt: never bundle numpy, Blender ships its own")
        reqs.append(line)
    return reqs


def wheel_platform(filename):
    """Blender platform of a wheel file name, or None for a pure-Python wheel."""
    tag = filename[:-len(".whl")].rsplit("-", 1)[-1]
    if tag == "any":
        return None
    for key, platform in _WHEEL_PLATFORM:
        if key in tag:
            return platform
    raise SystemExit(f"wheel {filename}: platform tag '{tag}' is not one Blender supports")


def download_wheels(platforms, wheels_dir):
    """Download the bundled packages' wheels for ``platforms``; return their file names."""
    wheels_dir.mkdir(parents=True, exist_ok=True)
    names = set()
    for platform in platforms:
        for req in bundle_requirements():
            dest = Path(tempfile.mkdtemp(prefix="cardiomap-wheel-"))
            cmd = [sys.executable, "-m", "pip", "download", "--quiet", "--disable-pip-version-check",
                   "--only-binary=:all:", "--no-deps", "--python-version", "3.11",
                   "--implementation", "cp", "--abi", "cp311", "--abi", "abi3", "--abi", "none",
                   "-d", str(dest), req]
            for tag in PLATFORM_TAGS[platform]:
                cmd += ["--platform", tag]
            subprocess.run(cmd, check=True)
            for whl in dest.glob("*.whl"):
                shutil.copy2(whl, wheels_dir / whl.name)
                names.add(whl.name)
            shutil.rmtree(dest)
    return sorted(names)


def write_wheels_list(manifest_path, wheel_names, platforms):
    """Rewrite the ``wheels`` (and, for a partial build, ``platforms``) lists of a manifest."""
    text = manifest_path.read_text()
    block = "wheels = [\n" + "".join(f'  "./wheels/{n}",\n' for n in wheel_names) + "]"
    text, n = re.subn(r"(?ms)^wheels = \[.*?^\]", block, text)
    if n != 1:
        sys.exit(f"{manifest_path}: no 'wheels = [' ... ']' block to rewrite")
    plats = "platforms = [" + ", ".join(f'"{p}"' for p in platforms) + "]"
    text, n = re.subn(r"(?m)^platforms = \[.*\]$", plats, text)
    if n != 1:
        sys.exit(f"{manifest_path}: no one-line 'platforms = [...]' to rewrite")
    manifest_path.write_text(text)


def find_blender_ext(explicit=None):
    """Paths of Blender's ``blender_ext.py`` and ``tags.py`` inside the installed bpy wheel."""
    if explicit:
        cli = Path(explicit)
        tags = next(cli.parents[3].glob("modules/_bpy_internal/extensions/tags.py"), None)
        return cli, tags
    spec = importlib.util.find_spec("bpy")
    if spec is None or spec.origin is None:
        sys.exit("blender_ext.py not found: install the bpy wheel (pip install bpy==5.0.1) "
                 "or pass --blender-ext PATH/TO/blender_ext.py")
    base = Path(spec.origin).parent
    cli = next(base.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"), None)
    tags = next(base.glob("*/scripts/modules/_bpy_internal/extensions/tags.py"), None)
    if cli is None:
        sys.exit(f"no blender_ext.py under {base}: is this a complete bpy wheel?")
    return cli, tags


def stage_source(staging):
    """Copy the extension source into ``staging`` (without VCS, venvs, outputs)."""
    def ignore(folder, names):
        top = Path(folder) == ROOT
        return [n for n in names if n in _STAGING_SKIP or n.endswith(".egg-info")
                or (top and n.startswith(".venv"))]
    shutil.copytree(ROOT, staging, ignore=ignore)


def build(platforms, output_dir, wheels_dir, blender_ext=None, update_repo_manifest=None):
    """Download wheels, build one zip per platform into ``output_dir``, validate; return the zips."""
    cli, tags = find_blender_ext(blender_ext)
    tag_args = ["--valid-tags", str(tags)] if tags else []
    wheel_names = download_wheels(platforms, wheels_dir)
    for name in wheel_names:
        plat = wheel_platform(name)
        if plat is not None and plat not in platforms:
            sys.exit(f"pip picked {name} for the wrong platform")
    if update_repo_manifest is None:
        update_repo_manifest = set(platforms) == set(PLATFORM_TAGS)
    output_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="cardiomap-build-") as tmp:
        staging = Path(tmp) / "cardiomap"
        stage_source(staging)
        (staging / "wheels").mkdir()
        for name in wheel_names:
            shutil.copy2(wheels_dir / name, staging / "wheels" / name)
        write_wheels_list(staging / MANIFEST, wheel_names, platforms)
        if update_repo_manifest:
            write_wheels_list(ROOT / MANIFEST, wheel_names, platforms)
        before = set(output_dir.glob("*.zip"))
        for old in before:
            if old.name.startswith("cardiomap-"):
                old.unlink()
        subprocess.run([sys.executable, str(cli), "validate", str(staging), *tag_args], check=True)
        subprocess.run([sys.executable, str(cli), "build", "--source-dir", str(staging),
                        "--output-dir", str(output_dir), "--split-platforms", *tag_args],
                       check=True)
    zips = sorted(output_dir.glob("cardiomap-*.zip"))
    if len(zips) != len(platforms):
        sys.exit(f"expected {len(platforms)} zips in {output_dir}, found {[z.name for z in zips]}")
    for z in zips:
        subprocess.run([sys.executable, str(cli), "validate", str(z), *tag_args], check=True)
    return zips


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--platform", action="append", choices=sorted(PLATFORM_TAGS),
                        help="build only this platform (repeatable; default: all four)")
    parser.add_argument("--output-dir", type=Path, default=ROOT / "dist")
    parser.add_argument("--wheels-dir", type=Path, default=ROOT / "wheels")
    parser.add_argument("--blender-ext", help="path of blender_ext.py (default: from the bpy wheel)")
    args = parser.parse_args(argv)
    platforms = args.platform or list(PLATFORM_TAGS)
    for z in build(platforms, args.output_dir.resolve(), args.wheels_dir.resolve(), args.blender_ext):
        print(f"built {z} ({z.stat().st_size / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
