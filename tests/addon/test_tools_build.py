"""tools/build_extension.py: platform tags, manifest rewriting, manifest kept in sync."""

import importlib.util
import re

import pytest

from conftest import ROOT

spec = importlib.util.spec_from_file_location("build_extension", ROOT / "tools" / "build_extension.py")
build_extension = importlib.util.module_from_spec(spec)
spec.loader.exec_module(build_extension)


@pytest.mark.parametrize("name, platform", [
    ("scipy-1.15.3-cp311-cp311-manylinux_2_17_x86_64.manylinux2014_x86_64.whl", "linux-x64"),
    ("scipy-1.15.3-cp311-cp311-win_amd64.whl", "windows-x64"),
    ("scipy-1.15.3-cp311-cp311-macosx_12_0_arm64.whl", "macos-arm64"),
    ("scipy-1.15.3-cp311-cp311-macosx_10_13_x86_64.whl", "macos-x64"),
    ("six-1.16.0-py2.py3-none-any.whl", None),
])
def test_wheel_platform(name, platform):
    assert build_extension.wheel_platform(name) == platform


def test_write_wheels_list(tmp_path):
    manifest = tmp_path / "blender_manifest.toml"
    manifest.write_text((ROOT / "blender_manifest.toml").read_text())
    build_extension.write_wheels_list(manifest, ["a-1-cp311-cp311-win_amd64.whl"], ["windows-x64"])
    text = manifest.read_text()
    assert 'wheels = [\n  "./wheels/a-1-cp311-cp311-win_amd64.whl",\n]' in text
    assert 'platforms = ["windows-x64"]' in text
    assert text.count("wheels = [") == 1


def test_committed_manifest_lists_every_bundled_package_for_every_platform():
    text = (ROOT / "blender_manifest.toml").read_text()
    listed = re.findall(r'"\./wheels/([^"]+)"', text)
    for req in build_extension.bundle_requirements():
        name, version = req.split("==")
        mine = [w for w in listed if w.lower().startswith(f"{name.lower()}-{version}-")]
        assert sorted(build_extension.wheel_platform(w) for w in mine) == sorted(
            build_extension.PLATFORM_TAGS), (req, mine)
    assert not any(w.lower().startswith("numpy") for w in listed)
